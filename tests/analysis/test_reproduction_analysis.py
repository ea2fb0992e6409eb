"""The reproduction's analysis on synthetic runs with answers worked out by hand: thresholds, censoring,
smoothing, a dip after crossing, Table III's h_rew, rliable's statistics, and marl-eval's layout read back."""
import csv

import numpy as np
import pytest
from omegaconf import OmegaConf

from torchrl_damac.analysis.aggregate import iqm_interval, probability_of_improvement
from torchrl_damac.analysis.marl_eval import read_marl_eval, to_marl_eval, write_marl_eval
from torchrl_damac.analysis.metrics import episodes_to_fraction, highest_reward
from torchrl_damac.analysis.paper_tables import format_episodes, summarise_method, table1_markdown, table3_markdown
from torchrl_damac.analysis.runs import find_runs, method_label, read_run

pytest.importorskip("rliable")


def write_run(root, name, returns, *, algo="damac", beta=1.0, entropy=0.0, seed=0, scenario="bottleneck",
              max_steps=None, per_episode=None, every=100, target=None):
    """A run directory as damac-train leaves it: config.yaml, eval.csv and eval_episodes.csv."""
    path = root / name
    path.mkdir(parents=True)
    algo_cfg = {"name": algo, "beta": beta}
    if algo in ("damac", "maac"):
        algo_cfg["entropy_coeff"] = entropy
    cfg = {"algo": algo_cfg, "seed": seed, "env": {"name": scenario, "max_steps": max_steps}}
    if target is not None:
        cfg["train"] = {"episodes": target}
    OmegaConf.save(OmegaConf.create(cfg), path / "config.yaml")
    episodes = [k * every for k in range(len(returns))]
    with (path / "eval.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "env_steps", "updates", "return", "return_std", "success", "collisions", "lambda"])
        for e, r in zip(episodes, returns):
            w.writerow([e, 200 * e, 0, r, 0.0, 0.5, 0, ""])
    if per_episode is not None:
        with (path / "eval_episodes.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["episode", "env_steps", "eval_episode", "return", "success", "collisions"])
            for e, values in zip(episodes, per_episode):
                for k, v in enumerate(values):
                    w.writerow([e, 200 * e, k, v, 0.5, 0])
    return path


# ----------------------------------------------------------------- thresholds
def test_a_dip_after_the_hold_does_not_undo_the_crossing():
    # window 1; threshold = 0 + 0.95 * (10 - 0) = 9.5: held at 300, 400, 500, then a dip at 600
    episodes = [0, 100, 200, 300, 400, 500, 600, 700]
    returns = [0, 5, 9, 10, 10, 10, 2, 10]
    assert episodes_to_fraction(episodes, returns, 0.95, r_max=10, window=1, hold=3) == 300.0


def test_a_dip_before_the_hold_is_over_moves_the_crossing_later():
    episodes = [0, 100, 200, 300, 400, 500, 600]
    returns = [0, 10, 10, 2, 10, 10, 10]  # above at 100-200 only twice, then at 400-600
    assert episodes_to_fraction(episodes, returns, 0.95, r_max=10, window=1, hold=3) == 400.0


def test_smoothing_decides_the_highest_reward_and_the_crossing():
    returns = [0, 0, 0, 0, 100, 0, 0, 0]  # one lucky evaluation
    assert highest_reward(returns, window=1) == 100.0
    assert highest_reward(returns, window=5) == 20.0  # (0 + 0 + 0 + 0 + 100) / 5
    # window 2: [0, 0, 0, 0, 50, 50, 0, 0]: 50 is held for only two evaluations -> censored with hold 3
    assert episodes_to_fraction(range(8), returns, 0.95, r_max=50, window=2, hold=3) is None
    assert episodes_to_fraction(range(8), returns, 0.95, r_max=50, window=2, hold=2) == 4.0


def test_negative_returns_use_r0_and_censored_seeds_are_counted(tmp_path):
    # seed 0 rises from -100 to -10 (own best -10, threshold -14.5, held from 300); seed 1 never holds
    a = write_run(tmp_path, "a", [-100, -60, -20, -10, -10, -10], seed=0)
    b = write_run(tmp_path, "b", [-100, -10, -100, -10, -100, -100], seed=1)
    cell = summarise_method([read_run(a), read_run(b)], 0.95, None, window=1, hold=3)
    assert cell.highest == [-10.0, -10.0]
    assert cell.episodes_to == [300.0, None]
    assert format_episodes(cell.episodes_to) == "300 (1/2)"
    assert format_episodes([None, None]) == "not reached (0/2)"
    assert format_episodes([100.0, 300.0, 200.0]) == "200 (3/3)"


# -------------------------------------------------------------------- labels
@pytest.mark.parametrize("algo, expected", [
    ({"name": "damac", "beta": 1.0, "entropy_coeff": 0.0}, "DAMAC"),
    ({"name": "damac", "beta": 0.0, "entropy_coeff": 0.0}, "DAMAC (beta=0)"),
    ({"name": "damac", "beta": 1.0, "entropy_coeff": 0.01}, "DAMAC (entropy 0.01)"),
    ({"name": "damac", "beta": 0.0, "entropy_coeff": 0.01}, "DAMAC (beta=0, entropy 0.01)"),
    ({"name": "damac", "beta": 3.0, "entropy_coeff": 0.0}, "DAMAC (beta=3)"),
    ({"name": "maac", "beta": 0.0, "entropy_coeff": 0.01}, "MAAC"),
    ({"name": "mappo", "beta": 1.0}, "MAPPO (+lambda, beta=1)"),
])
def test_method_labels_follow_the_tables(algo, expected):
    assert method_label(algo) == expected


# ------------------------------------------------------------------ rliable
def test_iqm_is_the_mean_of_the_middle_half():
    out = iqm_interval({"m": np.arange(1.0, 9.0)}, reps=500)  # middle half of 1..8: 3, 4, 5, 6
    iqm, low, high = out["m"]
    assert iqm == pytest.approx(4.5)
    assert low <= 4.5 <= high


def test_probability_of_improvement_counts_pairs_and_ties():
    # pairs (x, y): 3>1, 3>2, 3<5, 4>1, 4>2, 4<5 -> 4 of 6
    p, low, high = probability_of_improvement([3.0, 4.0], [1.0, 2.0, 5.0], reps=500)
    assert p == pytest.approx(4 / 6)
    assert 0.0 <= low <= p <= high <= 1.0
    assert probability_of_improvement([1.0, 1.0], [1.0], reps=50)[0] == pytest.approx(0.5)  # ties count half
    assert probability_of_improvement([2.0, 3.0], [0.0, 1.0], reps=50)[0] == 1.0


def test_probability_of_improvement_averages_over_tasks():
    x = np.array([[1.0, 0.0], [1.0, 0.0]])  # better on task 0, worse on task 1
    y = np.array([[0.0, 1.0], [0.0, 1.0]])
    assert probability_of_improvement(x, y, reps=50)[0] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement(x, y[:, :1])


# ------------------------------------------------------------------- tables
def test_table1_cells_and_the_paper_beside_them(tmp_path):
    for seed, top in enumerate((100.0, 300.0)):
        write_run(tmp_path, f"damac{seed}", [0, top, top, top, top], seed=seed)
        write_run(tmp_path, f"maac{seed}", [0, 0, 0, 0, 0], algo="maac", beta=0.0, entropy=0.01, seed=seed)
    runs = find_runs(tmp_path)
    text = table1_markdown(runs, "T", {"bottleneck": {"DAMAC": (2529, 20, 3168)}}, ["DAMAC", "MAAC"],
                           window=1, hold=3, reps=200)
    # DAMAC: highest 100 and 300 -> 200 ± 141.4; both hold 95% of their own best from episode 100
    assert "| DAMAC | 2 | 200 ± 141 | 100 (2/2) | 2529 ± 20 | 3168 |" in text
    assert "| MAAC | 2 | 0 ± 0 | 0 (2/2) | - | - |" in text  # a flat curve is at its own best at once
    assert "| MAAC | 0 [0, 0] | 1.00 [1.00, 1.00] |" in text  # every DAMAC run beats every MAAC run


def test_table1_measures_both_damac_variants_against_every_method(tmp_path):
    write_run(tmp_path, "damac", [0, 100, 100], seed=0)  # the paper's DAMAC: entropy 0
    write_run(tmp_path, "damac_ent", [0, 300, 300], entropy=0.01, seed=0)
    write_run(tmp_path, "maac", [0, 200, 200], algo="maac", beta=0.0, entropy=0.01, seed=0)
    text = table1_markdown(find_runs(tmp_path), "T", {}, ["DAMAC", "DAMAC (entropy 0.01)", "MAAC"],
                           window=1, reps=50)
    assert ("| method | IQM of highest reward [95% CI] | P(DAMAC run > this method's run) [95% CI] | "
            "P(DAMAC (entropy 0.01) run > this method's run) [95% CI] |") in text
    # each row: P(the column's DAMAC run > this row's run); a variant is not measured against itself
    assert "| DAMAC | 100 [100, 100] | - | 1.00 [1.00, 1.00] |" in text
    assert "| DAMAC (entropy 0.01) | 300 [300, 300] | 0.00 [0.00, 0.00] | - |" in text
    assert "| MAAC | 200 [200, 200] | 0.00 [0.00, 0.00] | 1.00 [1.00, 1.00] |" in text


def test_table3_measures_every_beta_against_the_best_mean_over_betas(tmp_path):
    # beta 1 is best (mean highest 100): h_rew = 100, threshold 0 + 0.9 * 100 = 90
    write_run(tmp_path, "b0", [0, 50, 50, 50, 50, 50], beta=0.0)
    write_run(tmp_path, "b1", [0, 20, 95, 100, 100, 100], beta=1.0)
    write_run(tmp_path, "b2", [0, 91, 92, 93, 10, 10], beta=2.0)
    text = table3_markdown(find_runs(tmp_path), "T3", {}, window=1, hold=3)
    assert "### DAMAC: h_rew = 100" in text
    assert "| highest reward | 50 ± 0 | 100 ± 0 | 93 ± 0 |" in text
    assert "| episodes to 90% of h_rew | not reached (0/1) | 200 (1/1) | 100 (1/1) |" in text


def test_unfinished_runs_are_named_in_the_tables(tmp_path):
    write_run(tmp_path, "done", [0, 1, 2, 3, 4], seed=0, target=400)  # last evaluation at episode 400
    write_run(tmp_path, "running", [0, 1, 2], seed=1, target=400)  # still training: last at 200
    runs = find_runs(tmp_path)
    assert [r.finished for r in runs] == [True, False]
    text = table1_markdown(runs, "T", {}, ["DAMAC"], window=1, reps=50)
    assert "**1 of 2 runs are unfinished** and enter as they stand (DAMAC)" in text
    assert "(1 of 2 runs unfinished, as they stand)" in table3_markdown(runs, "T3", {}, window=1)


# ----------------------------------------------------------------- marl-eval
def test_marl_eval_layout_round_trips(tmp_path):
    write_run(tmp_path / "runs", "a", [1.0, 3.0], seed=4, per_episode=[[0.0, 2.0], [3.0, 3.0]])
    write_run(tmp_path / "runs", "b", [5.0, 7.0], algo="coma", beta=0.0, seed=0, scenario="crossing_corridor",
              max_steps=500)
    runs = find_runs(tmp_path / "runs")
    raw = to_marl_eval(runs, default_steps={"crossing_corridor": 400})
    damac = raw["torchrl_damac"]["bottleneck"]["DAMAC"]["run_4"]
    assert damac["step_1"] == {"step_count": 20000, "episode": 100, "return": [3.0, 3.0], "success": [0.5]}
    assert damac["absolute_metrics"]["return"] == [3.0, 3.0]
    coma = raw["torchrl_damac"]["crossing_corridor_500steps"]["COMA"]["run_0"]
    assert coma["step_0"]["return"] == [5.0]  # no eval_episodes.csv: the evaluation's mean
    path = write_marl_eval(runs, tmp_path / "results.json", default_steps={"crossing_corridor": 400})
    back = read_marl_eval(path)
    assert back[("torchrl_damac", "bottleneck", "DAMAC", 4)]["return"].tolist() == [1.0, 3.0]
    assert back[("torchrl_damac", "bottleneck", "DAMAC", 4)]["step_count"].tolist() == [0, 20000]
    assert back[("torchrl_damac", "crossing_corridor_500steps", "COMA", 0)]["absolute_return"] == 7.0


def test_marl_eval_refuses_two_runs_with_one_seed(tmp_path):
    write_run(tmp_path, "a", [1.0], seed=0)
    write_run(tmp_path, "b", [2.0], seed=0)
    with pytest.raises(ValueError, match="two runs of DAMAC on bottleneck with seed 0"):
        to_marl_eval(find_runs(tmp_path))
