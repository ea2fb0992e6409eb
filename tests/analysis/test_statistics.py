"""Comparisons of two cells that mean what they say: exact p-values against hand counts, rliable's intervals
and probability of improvement, "IQM" only where it trims, and the verdicts."""
import itertools
import math

import numpy as np
import pytest

from torchrl_damac.analysis.aggregate import (central_interval, compare, mann_whitney_p, permutation_p,
                                              probability_of_improvement, verdict)

pytest.importorskip("rliable")


def _brute_force_two_sided(x, y, statistic):
    """The two-sided p of ``statistic`` over every split of the pooled values into ``|x|`` and ``|y|``,
    counted as scipy counts it: ``2 min(P(T >= t), P(T <= t))``, at most 1."""
    pooled = np.concatenate([x, y])
    observed = statistic(np.asarray(x), np.asarray(y))
    values = []
    for idx in itertools.combinations(range(pooled.size), len(x)):
        mask = np.zeros(pooled.size, bool)
        mask[list(idx)] = True
        values.append(statistic(pooled[mask], pooled[~mask]))
    values = np.array(values)
    eps = 1e-12
    return min(1.0, 2 * min(np.mean(values >= observed - eps), np.mean(values <= observed + eps)))


def _u(a, b):
    return float(sum((ai > bj) + 0.5 * (ai == bj) for ai in a for bj in b))


def test_mann_whitney_3_vs_3_complete_separation_is_exactly_0_1():
    # U = 9 is the largest of C(6, 3) = 20 equally likely rankings; two-sided: 2 / 20
    x, y = [4.0, 5.0, 6.0], [1.0, 2.0, 3.0]
    assert math.comb(6, 3) == 20
    assert mann_whitney_p(x, y) == pytest.approx(2 / 20)
    assert permutation_p(x, y) == pytest.approx(2 / 20)  # the difference of means: also the extreme split
    c = compare(x, y, reps=500)
    assert (c.difference, c.probability) == (3.0, 1.0)
    # rliable's bootstrap interval of P(X > Y) is [1, 1]: every resample keeps the separation
    assert (c.probability_low, c.probability_high) == (1.0, 1.0)
    assert c.p_mann_whitney == pytest.approx(0.1) and c.p_permutation == pytest.approx(0.1)


def test_mann_whitney_with_overlap_and_with_ties_against_a_hand_count():
    # x = 1, 2, 4 against 3, 5, 6: U = 1 (4 > 3); P(U <= 1) = 2 / 20, two-sided 0.2
    assert mann_whitney_p([1.0, 2.0, 4.0], [3.0, 5.0, 6.0]) == pytest.approx(0.2)
    x, y = np.array([1.0, 1.0, 2.0, 3.0]), np.array([1.0, 2.0, 2.0])  # ties: the exact permutation of U
    assert mann_whitney_p(x, y) == pytest.approx(_brute_force_two_sided(x, y, _u))


def test_permutation_p_of_the_difference_of_means_enumerates_every_split():
    x, y = np.array([3.0, 7.0, 8.0, 10.0]), np.array([1.0, 4.0, 6.0])
    expected = _brute_force_two_sided(x, y, lambda a, b: a.mean() - b.mean())
    assert permutation_p(x, y) == pytest.approx(expected)
    assert permutation_p([1.0], [2.0, 3.0]) is None  # scipy's test needs two runs per cell


def test_the_difference_interval_is_rliables_bootstrap():
    c = compare([1.0, 1.0, 1.0], [0.0, 0.0, 0.0], reps=200)
    assert (c.difference, c.difference_low, c.difference_high) == (1.0, 1.0, 1.0)
    c = compare([0.0, 10.0, 20.0], [0.0, 1.0, 2.0], reps=500)
    # the bootstrap means of x lie in [0, 20] and those of y in [0, 2]
    assert -2.0 <= c.difference_low < c.difference == 9.0 < c.difference_high <= 20.0
    assert c.n_x == c.n_y == 3 and (c.mean_x, c.mean_y) == (10.0, 1.0)


def test_iqm_only_where_it_trims():
    out = central_interval({"three": [1.0, 2.0, 30.0], "five": [1.0, 2.0, 3.0, 4.0, 100.0],
                            "eight": np.arange(1.0, 9.0)}, reps=300)
    assert (out["three"].label, out["three"].value) == ("mean", 11.0)  # nothing trimmed below 4
    assert (out["five"].label, out["five"].value) == ("IQM", 3.0)  # int(0.25 x 5) = 1 per side: 2, 3, 4
    assert (out["eight"].label, out["eight"].value) == ("IQM", 4.5)  # 3, 4, 5, 6
    assert out["eight"].low <= 4.5 <= out["eight"].high
    assert out["three"].format() == f"mean 11 [{out['three'].low:.0f}, {out['three'].high:.0f}]"


def test_probability_of_improvement_counts_pairs_and_ties():
    # pairs (x, y): 3>1, 3>2, 3<5, 4>1, 4>2, 4<5 -> 4 of 6
    p, low, high = probability_of_improvement([3.0, 4.0], [1.0, 2.0, 5.0], reps=500)
    assert p == pytest.approx(4 / 6)
    assert 0.0 <= low <= p <= high <= 1.0
    assert probability_of_improvement([1.0, 1.0], [1.0], reps=50)[0] == pytest.approx(0.5)  # ties count half
    x = np.array([[1.0, 0.0], [1.0, 0.0]])  # better on task 0, worse on task 1
    y = np.array([[0.0, 1.0], [0.0, 1.0]])
    assert probability_of_improvement(x, y, reps=50)[0] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(x, y[:, :1])


def test_verdicts():
    high, low = [11.0, 12.0, 13.0, 14.0, 15.0, 16.0], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    separated = compare(high, low, reps=100)  # 6 vs 6 separated: p = 2 / C(12, 6) = 2 / 924
    assert separated.p_mann_whitney == pytest.approx(2 / 924)
    v = verdict(separated)
    assert (v.status, v.direction) == ("holds", ">") and str(v) == "holds: p = 0.002 < 0.05"
    assert verdict(separated, claim="<").status == "does not hold"  # the opposite is significant
    assert verdict(compare(low, high, reps=100)).status == "does not hold"
    far = compare([float(v) for v in range(100, 110)], [float(v) for v in range(10)], reps=100)
    assert str(verdict(far)) == "holds: p < 0.001"  # 2 / C(20, 10), not "p = 0.000"
    # the lambda headline wants 10 seeds: 6 are only a direction, however clear
    v = verdict(separated, min_n=10)
    assert (v.status, v.direction) == ("undecided", ">") and "too few seeds (6 vs 6, < 10)" in v.reason
    v = verdict(compare([4.0, 5.0, 6.0], [1.0, 2.0, 3.0], reps=100))
    assert v.status == "undecided" and "too few seeds (3 vs 3, < 5)" in v.reason
    mixed = compare([1.0, 4.0, 5.0, 8.0, 9.0, 12.0], [2.0, 3.0, 6.0, 7.0, 10.0, 11.0], reps=100)
    v = verdict(mixed)
    assert v.status == "undecided" and v.reason.startswith("p = ") and v.reason.endswith(">= 0.05")
    with pytest.raises(ValueError, match="claim"):
        verdict(mixed, claim="!=")


def test_mann_whitney_with_a_single_run_cell_and_ties_enumerates_the_splits():
    """scipy's permutation method needs two runs a cell; with one, the splits are enumerated here, and they
    agree with scipy wherever scipy can compute it."""
    import numpy as np
    from scipy import stats

    from torchrl_damac.analysis.aggregate import _enumerated_u_p, mann_whitney_p

    assert mann_whitney_p([1.0], [1.0, 2.0]) == 1.0  # a tie with the lower run: U sits in the middle
    assert mann_whitney_p([3.0], [1.0, 2.0]) == 2 / 3  # the top of 3 ranks: one split of 3 on each tail
    for x, y in (([1.0, 2.0, 2.0, 5.0], [2.0, 6.0, 7.0]), ([2.0, 2.0, 3.0], [2.0, 3.0, 3.0, 4.0])):
        exact = stats.PermutationMethod(n_resamples=np.inf)
        want = stats.mannwhitneyu(x, y, alternative="two-sided", method=exact).pvalue
        assert abs(_enumerated_u_p(np.array(x), np.array(y)) - want) < 1e-12


def test_intervals_are_the_same_on_every_call_and_leave_numpy_alone():
    """The bootstrap's resamples come from ``seed`` alone, not from whatever numpy's global generator holds
    (arch draws from it too), and that generator is left where it was."""
    from torchrl_damac.analysis.aggregate import central_interval, compare

    x, y = np.arange(10.0), np.arange(10.0) + 3.0
    first = compare(x, y, reps=300)
    np.random.seed(123)
    np.random.rand(17)
    before = np.random.get_state()[1].copy()
    again = compare(x, y, reps=300)
    assert np.array_equal(np.random.get_state()[1], before)
    assert (again.difference_low, again.probability_low) == (first.difference_low, first.probability_low)
    assert central_interval({"x": x}, reps=300)["x"] == central_interval({"x": x}, reps=300)["x"]


def test_returns_print_whole_in_the_hundreds_and_with_decimals_in_units():
    from torchrl_damac.analysis.aggregate import display_digits

    assert display_digits([144.2, -50.4]) == 0 and display_digits([-20.0, 5.0]) == 0  # Bottleneck's scale
    assert display_digits([8.12, 7.38]) == 2 and display_digits([-0.01, 0.0]) == 2  # a VMAS task's
    assert display_digits([float("nan")]) == 0 and display_digits([]) == 0
