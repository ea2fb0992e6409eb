"""The reproduction's tables on synthetic runs with answers worked out by hand: the paper's metrics beside the
success threshold, true "mean"/"IQM" labels, the claims' statistics, Table III's h_rew, unfinished runs."""
import pytest

from torchrl_damac.analysis.paper_tables import summarise_method, table1_markdown, table3_markdown
from torchrl_damac.analysis.runs import find_runs, method_label, read_run

pytest.importorskip("rliable")


# -------------------------------------------------------------------- labels
@pytest.mark.parametrize("algo, expected", [
    ({"name": "damac", "beta": 1.0, "entropy_coeff": 0.0}, "DAMAC"),
    ({"name": "damac", "beta": 0.0, "entropy_coeff": 0.0}, "DAMAC (beta=0)"),
    ({"name": "damac", "beta": 1.0, "entropy_coeff": 0.01}, "DAMAC (entropy 0.01)"),
    ({"name": "damac", "beta": 0.0, "entropy_coeff": 0.01}, "DAMAC (beta=0, entropy 0.01)"),
    ({"name": "damac", "beta": 3.0, "entropy_coeff": 0.0}, "DAMAC (beta=3)"),
    ({"name": "maac", "beta": 0.0, "entropy_coeff": 0.01}, "MAAC"),
    ({"name": "mappo", "beta": 1.0}, "MAPPO (+lambda, beta=1)"),
    ({"name": "mappo", "beta": 1.0, "lambda_shaping": "potential"}, "MAPPO (+lambda potential, beta=1)"),
])
def test_method_labels_follow_the_tables(algo, expected):
    assert method_label(algo) == expected


# ------------------------------------------------------------------- tables
@pytest.mark.slow  # bootstrap statistics
def test_table1_reads_the_paper_metrics_off_the_averaged_curve(tmp_path, write_run):
    for seed, top in enumerate((100.0, 300.0)):
        write_run(tmp_path, f"damac{seed}", [0, top, top, top, top], seed=seed, success=[0, 0.5, 1, 1, 1])
        write_run(tmp_path, f"maac{seed}", [0, 0, 0, 0, 0], algo="maac", beta=0.0, entropy=0.01, seed=seed,
                  success=[0.0] * 5)
    runs = find_runs(tmp_path)
    text = table1_markdown(runs, "T", {"bottleneck": {"DAMAC": (2529, 20, 3168)}}, ["DAMAC", "MAAC"],
                           window=1, reps=200)
    # DAMAC: the averaged curve [0, 200, 200, 200, 200], its maximum 200 at episode 100 with the std of
    # (100, 300) there, 141; 0.95 x 200 = 190 first reached at 100
    assert "| DAMAC | 2 | 200 ± 141 | 100 | 2529 ± 20 | 3168 |" in text
    # MAAC never learns: its maximum 0 leaves the fraction undefined (it used to be "fastest", at 0)
    assert "| MAAC | 2 | 0 ± 0 | undefined (0 <= 0) | - | - |" in text
    # success >= 0.5 at 100 and >= 0.9 at 200 for both DAMAC seeds; MAAC censored at its last evaluation
    assert "| DAMAC | 2 | 100 (2/2) | - | 200 (2/2) | - |" in text
    assert "| MAAC | 2 | > 400 (0/2) | - | > 400 (0/2) | - |" in text
    # two seeds: the mean, labelled so
    assert "| DAMAC | 2 | 200 ± 141 | mean 200 [100, 300] |" in text and "IQM 200" not in text
    # 2 vs 2 separated: exact p = 2 / C(4, 2); too few seeds for a verdict
    assert ("| DAMAC > MAAC | 2 vs 2 | 200 [100, 300] | 1.00 [1.00, 1.00] | 0.333 | 0.333 | X > Y | "
            "undecided: too few seeds (2 vs 2, < 5): a direction only |") in text


def test_table1_labels_the_iqm_and_gives_wall_time_where_there_are_four_seeds(tmp_path, write_run):
    for seed in range(4):
        write_run(tmp_path, f"damac{seed}", [0, 10 * seed, 10 * seed], seed=seed, success=[0, 0, 0.6],
                  wall_time=[0, 60, 120 + 60 * seed])
    text = table1_markdown(find_runs(tmp_path), "T", {}, ["DAMAC"], window=1, reps=200)
    # per-seed highest 0, 10, 20, 30: the IQM keeps 10 and 20
    assert "| DAMAC | 4 | 15 ± 13 | IQM 15 [" in text
    # success >= 0.5 at episode 200 for every seed, after 2, 3, 4 and 5 minutes: Kaplan-Meier median 3 min
    assert "| DAMAC | 4 | 200 (4/4) | 3 min (4/4) | > 200 (0/4) | > 5 min (0/4) |" in text


def test_table1_measures_both_damac_variants_against_every_method(tmp_path, write_run):
    write_run(tmp_path, "damac", [0, 100, 100], seed=0)  # the paper's DAMAC: entropy 0
    write_run(tmp_path, "damac_ent", [0, 300, 300], entropy=0.01, seed=0)
    write_run(tmp_path, "maac", [0, 200, 200], algo="maac", beta=0.0, entropy=0.01, seed=0)
    text = table1_markdown(find_runs(tmp_path), "T", {}, ["DAMAC", "DAMAC (entropy 0.01)", "MAAC"],
                           window=1, reps=50)
    claims = [line.split(" | ")[0] for line in text.splitlines()
              if line.startswith("| ") and " > " in line.split(" | ")[0]]
    assert claims == ["| DAMAC > DAMAC (entropy 0.01)", "| DAMAC > MAAC", "| DAMAC (entropy 0.01) > MAAC"]
    # one seed each: no permutation p, a direction only
    assert ("| DAMAC > MAAC | 1 vs 1 | -100 [-100, -100] | 0.00 [0.00, 0.00] | 1.000 | - | X < Y | undecided"
            in text)


def test_table3_measures_every_beta_against_the_best_over_betas(tmp_path, write_run):
    # beta 1 is best (its curve's maximum 100): h_rew = 100, threshold 0.9 x 100 = 90
    write_run(tmp_path, "b0", [0, 50, 50, 50, 50, 50], beta=0.0)
    write_run(tmp_path, "b1", [0, 20, 95, 100, 100, 100], beta=1.0)
    write_run(tmp_path, "b2", [0, 91, 92, 93, 10, 10], beta=2.0)  # learns, then collapses
    text = table3_markdown(find_runs(tmp_path), "T3", {}, window=1, reps=50)
    assert "### DAMAC: h_rew = 100" in text
    assert "| highest reward (max of the mean curve ± std) | 50 ± 0 | 100 ± 0 | 93 ± 0 |" in text
    assert "| episodes to 90% of h_rew | not reached by 500 | 200 | 100 |" in text
    assert "| episodes to success >= 0.5 | 0 (1/1) | 0 (1/1) | 0 (1/1) |" in text
    assert "| beta = 1 > beta = 0 | 1 vs 1 |" in text and "| beta = 1 > beta = 2 | 1 vs 1 |" in text


def test_table3_is_undefined_where_the_best_over_betas_is_negative(tmp_path, write_run):
    write_run(tmp_path, "b0", [-100, -80, -70], beta=0.0)
    write_run(tmp_path, "b1", [-100, -90, -85], beta=1.0)
    paper = {"bottleneck": {0: (2424, 149, 7136), 1: (2529, 205, 2744)}}
    text = table3_markdown(find_runs(tmp_path), "T3", paper, window=1, reps=50)
    assert "### DAMAC: h_rew = -70" in text
    assert "| episodes to 90% of h_rew | undefined (-70 <= 0) | undefined (-70 <= 0) |" in text
    assert "| paper: episodes to 90% | 7136 | 2744 |" in text


def test_a_cell_is_cut_to_the_evaluations_all_its_seeds_have(tmp_path, write_run):
    a = write_run(tmp_path, "a", [0, 10, 20, 30], seed=0)
    b = write_run(tmp_path, "b", [0, 30], seed=1)  # still training
    cell = summarise_method([read_run(a), read_run(b)], window=5)
    assert cell.curve.episodes.tolist() == [0, 100] and cell.curve.window == 1
    # per seed, over its own evaluations: a smoothed over min(5, 4 - 1) = 3, [0, 5, 10, 20]; b unsmoothed
    assert cell.highest == [20.0, 30.0]


def test_unfinished_runs_are_named_in_the_tables(tmp_path, write_run):
    write_run(tmp_path, "done", [0, 1, 2, 3, 4], seed=0, target=400)  # last evaluation at episode 400
    write_run(tmp_path, "running", [0, 1, 2], seed=1, target=400)  # still training: last at 200
    runs = find_runs(tmp_path)
    assert [r.finished for r in runs] == [True, False]
    text = table1_markdown(runs, "T", {}, ["DAMAC"], window=1, reps=50)
    assert "**1 of 2 runs are unfinished** and enter as they stand (DAMAC)" in text
    assert "(1 of 2 runs unfinished, as they stand)" in table3_markdown(runs, "T3", {}, window=1, reps=50)


def test_read_run_takes_per_episode_success_and_wall_time(tmp_path, write_run):
    path = write_run(tmp_path, "a", [1.0, 2.0], per_episode=[[0.0, 2.0], [1.0, 3.0]], success=[0.0, 1.0])
    run = read_run(path)
    assert run.episode_success.tolist() == [[0.0, 0.0], [1.0, 1.0]] and run.wall_time is None
    (path / "train.csv").write_text("episode,wall_time\n40,10.0\n80,25.0\n100,31.0\n120,40.0\n")
    assert read_run(path).wall_time.tolist() == [0.0, 31.0]  # at episodes 0 and 100
    with_column = write_run(tmp_path, "b", [1.0, 2.0], wall_time=[0.0, 7.5])
    assert read_run(with_column).wall_time.tolist() == [0.0, 7.5]  # eval.csv's own column first
