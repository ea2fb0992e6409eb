"""The paper's metrics and the success threshold on hand-made curves, the expected numbers worked out by
hand: a run that never learns, one shorter than the smoothing window, a negative maximum, one that learns
then collapses."""
import numpy as np
import pytest

from torchrl_damac.analysis.metrics import (effective_window, episodes_to_fraction_of_max, highest_reward,
                                            mean_curve, mean_std, moving_average, per_run_highest, smooth,
                                            summarise_times, time_to_success)
from torchrl_damac.analysis.plots import moving_average as plots_moving_average


def test_moving_average_is_trailing_with_short_windows_at_the_start():
    assert moving_average([1, 3, 5, 7], 2).tolist() == [1.0, 2.0, 4.0, 6.0]
    assert moving_average([2, 4, 6], 5).tolist() == [2.0, 3.0, 4.0]
    assert plots_moving_average is moving_average  # the figures smooth as the tables do


def test_the_window_is_clipped_to_the_evaluations_after_the_untrained_one():
    assert effective_window(5, 26) == 5
    assert effective_window(5, 4) == 3  # the small scale's Crossing Corridor: 4 evaluations
    assert effective_window(5, 2) == 1 and effective_window(5, 1) == 1 and effective_window(0, 9) == 1


def test_a_run_shorter_than_the_window_does_not_count_its_untrained_evaluation():
    returns = [-500.0, -100.0, -100.0]  # 3 evaluations, the first untrained
    # unclipped, every window of 5 reaches back to -500: [-500, -300, -233.3]
    assert moving_average(returns, 5).max() == pytest.approx(-700 / 3)
    # clipped to 2: [-500, -300, -100]: the last window holds only trained evaluations
    assert smooth(returns, 5).tolist() == [-500.0, -300.0, -100.0]
    assert highest_reward(returns, window=5) == -100.0


def test_highest_reward_is_the_max_of_the_curve_averaged_over_runs():
    runs = [[0, 10, 0, 0, 0], [0, 0, 0, 10, 0]]  # each run peaks once, at different evaluations
    assert highest_reward(runs, window=1) == 5.0  # the averaged curve [0, 5, 0, 5, 0]
    assert per_run_highest(runs, window=1) == [10.0, 10.0]  # the other reading: each run's own maximum
    assert highest_reward([0, 10, 0, 0], window=2) == 5.0  # one run: [0, 5, 5, 0]


def test_mean_curve_cuts_the_runs_to_their_common_evaluations():
    curve = mean_curve([[0, 100, 200, 300], [0, 100, 200]], [[0, 4, 8, 8], [0, 2, 6]], window=1)
    assert curve.episodes.tolist() == [0, 100, 200]
    assert curve.mean.tolist() == [0.0, 3.0, 7.0]
    highest, std, episode = curve.highest
    assert (highest, episode) == (7.0, 200.0) and std == pytest.approx(np.std([8, 6], ddof=1))
    with pytest.raises(ValueError, match="different episodes"):
        mean_curve([[0, 100], [0, 50]], [[0, 1], [0, 1]])


def test_episodes_to_95_is_read_off_the_averaged_curve():
    episodes = [0, 100, 200, 300, 400]
    curve = mean_curve([episodes, episodes], [[0, 50, 90, 100, 100], [0, 50, 100, 100, 100]], window=1)
    # averaged [0, 50, 95, 100, 100]: the highest is 100, 0.95 x 100 = 95 first at 200
    result = episodes_to_fraction_of_max(curve.episodes, curve.mean, 0.95)
    assert (result.episode, result.threshold, result.reason) == (200.0, 95.0, None) and str(result) == "200"


def test_a_run_that_learns_then_collapses_keeps_its_crossing_and_its_success():
    episodes = [0, 100, 200, 300, 400, 500]
    returns = [0, 50, 100, 100, 20, 0]
    assert highest_reward(returns, window=1) == 100.0
    assert episodes_to_fraction_of_max(episodes, returns, 0.95).episode == 200.0
    success = [0.0, 0.5, 1.0, 1.0, 0.0, 0.0]
    assert time_to_success(episodes, success, 0.5) == time_to_success(episodes, success, 0.5, budget=500)
    assert time_to_success(episodes, success, 0.5).episodes == 100.0
    event = time_to_success(episodes, success, 0.9, wall_time=[0, 10, 20, 30, 40, 50])
    assert (event.episodes, event.censored, event.wall_time) == (200.0, False, 20.0)


def test_a_negative_or_zero_maximum_leaves_the_fraction_undefined():
    episodes = [0, 100, 200]
    result = episodes_to_fraction_of_max(episodes, [-100.0, -80.0, -70.0], 0.95)
    # 0.95 x -70 = -66.5 lies above the maximum: "95% of the highest reward" has no meaning there
    assert result.episode is None and not result.defined and str(result) == "undefined (-70 <= 0)"
    assert not episodes_to_fraction_of_max(episodes, [0.0, 0.0, 0.0]).defined
    result = episodes_to_fraction_of_max(episodes, [1.0, 50.0, 80.0], 0.9, reference=-5.0)
    assert str(result) == "undefined (-5 <= 0)"


def test_a_curve_below_the_reference_is_not_reached():
    # Table III: 0.9 x h_rew = 90 with h_rew = 100 from another beta
    result = episodes_to_fraction_of_max([0, 100, 200], [0.0, 50.0, 80.0], 0.9, reference=100.0)
    assert result.episode is None and result.defined and str(result) == "not reached by 200"


def test_a_run_that_never_learns_is_censored_at_the_budget_not_ranked_fastest():
    episodes, flat = [0, 100, 200, 300], [-50.0, -50.0, -50.0, -50.0]
    assert str(episodes_to_fraction_of_max(episodes, flat)) == "undefined (-50 <= 0)"
    event = time_to_success(episodes, [0.0, 0.1, 0.0, 0.2], 0.5, wall_time=[0, 5, 9, 14], budget=1000)
    assert (event.episodes, event.censored, event.wall_time) == (1000.0, True, 14.0)
    assert time_to_success(episodes, [0.0] * 4, 0.5).episodes == 300.0  # by default its last evaluation


def test_kaplan_meier_median_counts_the_censored_runs():
    # S(t): 3/4 after 100, 1/2 after 300; the two censored runs stay at risk: the median is 300
    summary = summarise_times([100, 300, 1000, 1000], [False, False, True, True])
    assert (summary.median, summary.reached, summary.total) == (300.0, 2, 4) and str(summary) == "300 (2/4)"
    # one of three reached: S stays at 2/3 > 1/2; the median lies beyond the budget (not 100, the
    # median of the runs that got there)
    summary = summarise_times([100, 1000, 1000], [False, True, True])
    assert summary.median is None and str(summary) == "> 1000 (1/3)"
    assert str(summarise_times([1000, 1000], [True, True])) == "> 1000 (0/2)"
    assert str(summarise_times([200, 100, 300], [False] * 3)) == "200 (3/3)"
    assert summarise_times([60, 180], [False, False]).format(" min", 60.0) == "1 min (2/2)"


def test_mean_std():
    mean, std = mean_std([1.0, 3.0])
    assert mean == 2.0 and std == pytest.approx(np.sqrt(2.0))
    assert mean_std([4.0]) == (4.0, 0.0)
