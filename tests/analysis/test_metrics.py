"""The paper's metrics on hand-made curves, with the expected numbers worked out by hand."""
import numpy as np
import pytest

from torchrl_damac.analysis.metrics import episodes_to_fraction, highest_reward, mean_std, summarise_run
from torchrl_damac.analysis.plots import moving_average


def test_moving_average_is_trailing_with_short_windows_at_the_start():
    assert moving_average([1, 3, 5, 7], 2).tolist() == [1.0, 2.0, 4.0, 6.0]
    assert moving_average([2, 4, 6], 5).tolist() == [2.0, 3.0, 4.0]


def test_highest_reward_is_the_max_of_the_smoothed_curve():
    # smoothed with window 2: [0, 5, 5, 0]; a single spike of 10 does not count as 10
    assert highest_reward([0, 10, 0, 0], window=2) == 5.0


def test_episodes_to_fraction_uses_r0_and_needs_a_hold():
    episodes = [0, 100, 200, 300, 400, 500]
    returns = [-100, -12, -100, -10, -5, -5]  # window 1: no smoothing
    # threshold = -100 + 0.9 * (-5 - -100) = -14.5: first at 100, but it drops at 200; holds from 300 on
    assert episodes_to_fraction(episodes, returns, 0.9, r_max=-5, window=1, hold=3) == 300.0
    assert episodes_to_fraction(episodes, returns, 0.9, r_max=-5, window=1, hold=1) == 100.0


def test_a_run_that_never_holds_the_threshold_is_censored():
    assert episodes_to_fraction([0, 1, 2], [0, 1, 0], 0.95, r_max=10, window=1, hold=1) is None


def test_summarise_run_and_mean_std():
    s = summarise_run([0, 10, 20, 30], [0, 4, 8, 8], window=1, hold=2)
    assert (s.highest, s.episodes_to_95, s.first) == (8.0, 20.0, 0.0)
    mean, std = mean_std([1.0, 3.0])
    assert mean == 2.0 and std == pytest.approx(np.sqrt(2.0))
