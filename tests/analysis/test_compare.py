"""damac-compare: any set of runs grouped by the config keys that differ, and what it writes."""
import json
import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf

pytest.importorskip("rliable")

from torchrl_damac.analysis.compare import compare_runs, group_runs, main  # noqa: E402


def _set(run_dir, **keys):
    """Set dotted config keys of a fake run (``algo.tau=0.005``)."""
    cfg = OmegaConf.load(run_dir / "config.yaml")
    for key, value in keys.items():
        OmegaConf.update(cfg, key.replace("__", "."), value)
    OmegaConf.save(cfg, run_dir / "config.yaml")


@pytest.fixture
def tau_sweep(tmp_path, write_run):
    """A multirun of DAMAC at tau 0.001 and 0.005, 5 seeds each (0.005 learns: its returns are higher), and
    settings that must not split the groups (threads, the logger)."""
    root = tmp_path / "multirun"
    for tau, level in ((0.001, 0.0), (0.005, 100.0)):
        for seed in range(5):
            run = write_run(root, f"tau{tau}/seed{seed}", [-100.0, level + seed, level + 2 * seed],
                            seed=seed, target=200, success=[0.0, 0.5 * (level > 0), 0.6 * (level > 0)])
            _set(run, algo__tau=tau, train__threads=1 + seed % 2, logger__backend="csv" if seed else "none")
    return root


def test_groups_are_the_keys_that_differ(tau_sweep):
    groups = group_runs([tau_sweep])
    assert groups.keys == ["algo.tau"]  # seed, train.threads and logger.* tell runs apart, not groups
    assert list(groups.groups) == ["algo.tau=0.001", "algo.tau=0.005"]
    assert [r.seed for r in groups.groups["algo.tau=0.005"]] == [0, 1, 2, 3, 4]
    assert groups.baseline == "algo.tau=0.001"
    assert {r.method for r in groups.runs} == set(groups.groups)  # the tables name the groups


def test_keys_the_algorithm_implies_do_not_label_groups(tmp_path, write_run):
    for name, clip in (("damac", None), ("maddpg", 0.5)):
        for seed in range(2):
            run = write_run(tmp_path, f"{name}/seed{seed}", [0.0, 1.0], algo=name, seed=seed)
            _set(run, algo__max_grad_norm=clip)
    assert group_runs([tmp_path]).keys == ["algo.name"]  # max_grad_norm comes with the algorithm


def test_by_overrides_the_keys_and_bad_keys_and_clashes_are_refused(tau_sweep, tmp_path, write_run):
    with pytest.raises(ValueError, match="two runs of group 'algo.name=damac' on bottleneck with seed 0"):
        group_runs([tau_sweep], by=["algo.name"])  # tau no longer tells the seeds apart
    with pytest.raises(ValueError, match="no run has the config key 'algo.nope'"):
        group_runs([tau_sweep], by=["algo.nope"])
    with pytest.raises(ValueError, match="holds no run of damac-train"):
        group_runs([tmp_path / "empty"])
    with pytest.raises(ValueError, match="baseline 'x' is not a group"):
        group_runs([tau_sweep], baseline="x")


def test_compare_writes_tables_curves_statistics_and_marl_eval(tau_sweep, tmp_path):
    groups, written = compare_runs([tau_sweep], tmp_path / "out", reps=200)
    assert [p.name for p in written] == ["comparison.md", "curves.png", "results.json", "runs.csv"]
    text = (tmp_path / "out" / "comparison.md").read_text()
    # the summary: 5 seeds a group; final return of tau 0.005 = mean(100 + 2 s) = 104
    row = next(line for line in text.splitlines() if line.startswith("| algo.tau=0.005 | 0, 1, 2, 3, 4 |"))
    final = np.mean([100 + 2 * s for s in range(5)])
    assert f"{final:.0f} ± {np.std([100 + 2 * s for s in range(5)], ddof=1):.0f}" in row
    # against the baseline: 5 vs 5 complete separation, exact Mann-Whitney p = 2 / C(10, 5) = 0.008
    verdict = next(line for line in text.splitlines()
                   if line.startswith("| X better than the baseline") and "highest greedy return" in line)
    assert "5 vs 5" in verdict and "0.008" in verdict and verdict.rstrip(" |").endswith("holds")
    marl = json.loads((tmp_path / "out" / "results.json").read_text())
    assert set(marl["torchrl_damac_bottleneck"]["bottleneck"]) == {"algo.tau=0.001", "algo.tau=0.005"}
    assert len((tmp_path / "out" / "runs.csv").read_text().splitlines()) == 11


def test_budgets_that_differ_are_not_compared(tau_sweep, tmp_path):
    for seed in range(5):
        _set(tau_sweep / f"tau0.005/seed{seed}", train__episodes=400)
    compare_runs([tau_sweep], tmp_path / "out", reps=100)
    text = (tmp_path / "out" / "comparison.md").read_text()
    assert "X better than the baseline" not in text
    assert "Not compared with the baseline (another training budget" in text


def test_the_cli_says_one_line_for_a_wrong_directory(tmp_path):
    result = subprocess.run([sys.executable, "-m", "torchrl_damac.analysis.compare", str(tmp_path / "nope"),
                             "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"damac-compare: {tmp_path / 'nope'} holds no run of "
                                                  "damac-train (a directory with config.yaml and eval.csv)"]
    assert not (tmp_path / "out").exists()


def test_the_cli_prints_what_it_wrote(tau_sweep, tmp_path, capsys):
    main([str(tau_sweep), "--out", str(tmp_path / "out"), "--reps", "100"])
    out = capsys.readouterr().out
    assert out.startswith("damac-compare: 10 runs in 2 groups (algo.tau); wrote ")
    assert (tmp_path / "out" / "curves.png").stat().st_size > 10_000
