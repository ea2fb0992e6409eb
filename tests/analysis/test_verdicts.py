"""The verdict table: which claims each set of cells tests, and the verdict each kind of data gets."""
import csv
import gzip
import math

import numpy as np
import pytest

from torchrl_damac.analysis.runs import find_runs, read_run
from torchrl_damac.analysis.verdicts import (METRICS, decide, paper_claims, verdict_markdown,
                                            verdict_summary_markdown)

pytest.importorskip("rliable")


def _cell(write_run, root, name, level, seeds, *, algo="damac", beta=1.0, entropy=0.0, success=None):
    """``seeds`` runs whose greedy return rises to ``level + seed`` (distinct values: no ties)."""
    for seed in range(seeds):
        returns = [0.0] + [level + seed] * 5
        write_run(root, f"{name}/seed{seed}", returns, algo=algo, beta=beta, entropy=entropy, seed=seed,
                  success=success)


def _results(root, **kwargs):
    return decide({"preset": find_runs(root)}, reps=200, **kwargs)


def _by(results, x, y, metric):
    [r] = [r for r in results if r.claim.x == x and r.claim.y == y and r.metric.name == metric]
    return r


def test_claims_cover_the_papers_comparisons_of_the_cells_present():
    labels = ["DAMAC", "DAMAC (beta=0)", "DAMAC (beta=2)", "DAMAC (entropy 0.01)",
              "DAMAC (beta=3, entropy 0.01)", "MAAC", "MAAC (+lambda, beta=1)", "COMA", "MAPPO",
              "MAPPO (+lambda, beta=1)"]
    claims = {(c.family, c.x, c.y, c.min_seeds) for c in paper_claims(labels)}
    assert claims == {
        ("DAMAC over the baselines", "DAMAC", "MAAC", 5), ("DAMAC over the baselines", "DAMAC", "COMA", 5),
        ("DAMAC over the baselines", "DAMAC", "MAPPO", 5),
        ("DAMAC over the baselines", "DAMAC (entropy 0.01)", "MAAC", 5),
        ("DAMAC over the baselines", "DAMAC (entropy 0.01)", "COMA", 5),
        ("DAMAC over the baselines", "DAMAC (entropy 0.01)", "MAPPO", 5),
        ("beta = 1 over beta = 0", "DAMAC", "DAMAC (beta=0)", 10),
        # each variant against its own other betas only (DAMAC's beta=0 is the headline above)
        ("Table III: beta = 1 over other betas", "DAMAC", "DAMAC (beta=2)", 5),
        ("Table III: beta = 1 over other betas", "DAMAC (entropy 0.01)", "DAMAC (beta=3, entropy 0.01)", 5),
        ("lambda helps other algorithms", "MAAC (+lambda, beta=1)", "MAAC", 5),
        ("lambda helps other algorithms", "MAPPO (+lambda, beta=1)", "MAPPO", 5),
    }


def test_five_separated_seeds_hold_and_the_reverse_does_not(tmp_path, write_run):
    _cell(write_run, tmp_path, "damac", 100.0, 5)
    _cell(write_run, tmp_path, "maac", 10.0, 5, algo="maac", beta=0.0)
    _cell(write_run, tmp_path, "coma", 1000.0, 5, algo="coma", beta=0.0)
    results = _results(tmp_path)
    ahead = _by(results, "DAMAC", "MAAC", "highest greedy return")
    # complete separation, 5 vs 5: exact two-sided p = 2 / C(10, 5)
    assert ahead.comparison.p_mann_whitney == pytest.approx(2 / math.comb(10, 5))
    assert ahead.verdict.status == "holds"
    assert ahead.comparison.difference == pytest.approx(90.0)
    behind = _by(results, "DAMAC", "COMA", "highest greedy return")
    assert behind.verdict.status == "does not hold" and behind.verdict.direction == "<"


def test_too_few_seeds_give_a_direction_only(tmp_path, write_run):
    _cell(write_run, tmp_path, "damac", 100.0, 5)
    _cell(write_run, tmp_path, "damac_b0", 10.0, 5, beta=0.0)
    _cell(write_run, tmp_path, "maddpg", 10.0, 3, algo="maddpg", beta=0.0)
    results = _results(tmp_path)
    headline = _by(results, "DAMAC", "DAMAC (beta=0)", "highest greedy return")
    assert headline.comparison.p_mann_whitney < 0.05  # significant, but the headline needs 10 seeds a cell
    assert headline.verdict.status == "undecided" and headline.verdict.direction == ">"
    assert _by(results, "DAMAC", "MADDPG", "highest greedy return").verdict.status == "undecided"


def test_episodes_to_success_count_censored_seeds_last(tmp_path, write_run):
    reached = [0.0, 0.2, 0.6, 0.7, 0.8, 0.9]  # success >= 0.5 from the third evaluation (episode 200)
    _cell(write_run, tmp_path, "damac", 100.0, 5, success=reached)
    _cell(write_run, tmp_path, "maac", 100.0, 5, algo="maac", beta=0.0,
          success=[0.0, 0.1, 0.2, 0.3, 0.4, 0.4])
    result = _by(_results(tmp_path), "DAMAC", "MAAC", "episodes to greedy success >= 0.5")
    # every DAMAC seed at 200, every MAAC seed censored at its budget of 500: fewer episodes is better
    assert result.verdict.status == "holds" and result.verdict.direction == ">"
    assert result.metric.show(result.x_runs) == "200 (5/5)"
    assert result.metric.show(result.y_runs) == "> 500 (0/5)"
    assert result.comparison.p_mann_whitney == pytest.approx(2 / math.comb(10, 5))
    table = verdict_markdown([result])
    assert "| DAMAC over the baselines | DAMAC | MAAC | episodes to greedy success >= 0.5 | 5 vs 5 |" in table
    # the effect is in episodes, X - Y: 200 - 501 (a censored seed counts as its budget + 1)
    assert "| -301 [-301, -301] |" in table


def test_the_table_has_a_row_per_claim_and_metric(tmp_path, write_run):
    _cell(write_run, tmp_path, "damac", 100.0, 2)
    _cell(write_run, tmp_path, "mappo", 50.0, 2, algo="mappo", beta=0.0)
    _cell(write_run, tmp_path, "mappo_l", 60.0, 2, algo="mappo", beta=1.0)
    results = _results(tmp_path)
    assert len(results) == 2 * len(METRICS)  # DAMAC > MAPPO, MAPPO + lambda > MAPPO
    table = verdict_markdown(results)
    assert table.count("| lambda helps other algorithms | MAPPO (+lambda, beta=1) | MAPPO |") == len(METRICS)
    assert "## bottleneck, preset" in table and "Budget: 500 episodes" in table


def test_the_summary_has_a_row_per_claim_and_a_column_per_metric(tmp_path, write_run):
    _cell(write_run, tmp_path, "damac", 100.0, 5)
    _cell(write_run, tmp_path, "maac", 10.0, 5, algo="maac", beta=0.0)
    _cell(write_run, tmp_path, "coma", 1000.0, 5, algo="coma", beta=0.0)
    summary = verdict_summary_markdown(_results(tmp_path))
    header = next(line for line in summary.splitlines() if line.startswith("| scenario |"))
    assert header.endswith("| " + " | ".join(m.name for m in METRICS) + " |")
    rows = [line.split(" | ") for line in summary.splitlines() if line.startswith("| bottleneck |")]
    assert [(r[3], r[4], r[5], r[6]) for r in rows] == [("DAMAC", "MAAC", "5 vs 5", "500"),
                                                       ("DAMAC", "COMA", "5 vs 5", "500")]
    p = f"{2 / math.comb(10, 5):.3f}"
    assert rows[0][7] == f"**holds**: 90 [88, 92], p {p}"  # highest greedy return: 100-104 against 10-14
    assert rows[1][7] == f"**does not hold**: -900 [-902, -898], p {p}"
    assert rows[0][8].startswith("undecided") and rows[0][9].startswith("undecided")  # success: no data


def test_a_p_value_below_a_thousandth_is_not_printed_as_zero(tmp_path, write_run):
    _cell(write_run, tmp_path, "damac", 100.0, 10)
    _cell(write_run, tmp_path, "damac_b0", 10.0, 10, beta=0.0)
    [result] = [r for r in _results(tmp_path) if r.metric.name == "highest greedy return"]
    assert result.comparison.p_mann_whitney == pytest.approx(2 / math.comb(20, 10))  # 1.1e-5
    assert "| < 0.001 | < 0.001 | holds |" in verdict_markdown([result])
    assert "**holds**: 90 [87, 93], p < 0.001" in verdict_summary_markdown([result])


def test_wall_time_is_read_from_a_compressed_train_csv(tmp_path, write_run):
    path = write_run(tmp_path, "run", [0.0, 1.0, 2.0])
    rows = [{"episode": e, "wall_time": 10.0 * e} for e in (50, 100, 150, 200)]
    with gzip.open(path / "train.csv.gz", "wt", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["episode", "wall_time"])
        writer.writeheader()
        writer.writerows(rows)
    np.testing.assert_array_equal(read_run(path).wall_time, [0.0, 1000.0, 2000.0])
