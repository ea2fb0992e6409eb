"""benchmarks/reproduce.py: a restarted sweep recomputes nothing that finished and resumes what did not;
``--scale smoke`` writes every table and figure."""
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rliable")
pytest.importorskip("hydra_plugins.hydra_joblib_launcher")

from benchmarks import reproduce  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _episodes(run: Path) -> int:
    return len((run / "train.csv").read_text().splitlines()) - 1


@pytest.mark.slow
def test_a_restarted_sweep_recomputes_nothing_that_finished(tmp_path):
    base = ["--scale", "smoke", "--out", str(tmp_path), "--scenarios", "bottleneck", "--seeds", "0",
            "--betas", "1"]
    damac = tmp_path / "runs" / "main" / "bottleneck" / "damac_beta1.0" / "seed0"
    maac = tmp_path / "runs" / "main" / "bottleneck" / "maac_beta0.0" / "seed0"
    reproduce.main(base + ["--methods", "damac", "maac", "--episodes", "2"])
    assert _episodes(damac) == _episodes(maac) == 2
    reproduce.main(base + ["--methods", "damac", "--episodes", "4"])  # the sweep at 4 episodes, half done
    assert (_episodes(damac), _episodes(maac)) == (4, 2)
    ours = lambda run: {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in run.rglob("*")  # noqa: E731
                        if p.is_file() and ".hydra" not in p.parts}  # .hydra/: Hydra notes each invocation
    finished = ours(damac)
    first_eval = maac / "trajectories" / "eval_0000000.npy"
    started = first_eval.stat().st_mtime_ns
    maac_rows = (maac / "train.csv").read_text().splitlines()

    reproduce.main(base + ["--methods", "damac", "maac", "--episodes", "4"])  # the restart

    assert ours(damac) == finished
    assert _episodes(maac) == 4
    assert (maac / "train.csv").read_text().splitlines()[:3] == maac_rows  # continued, not redone
    assert first_eval.stat().st_mtime_ns == started  # a fresh start would have evaluated episode 0 again
    assert "is finished (4 episodes" in (tmp_path / "reproduce.log").read_text()
    assert (tmp_path / "table1.md").exists()


@pytest.mark.slow
def test_smoke_scale_writes_every_table_and_figure(tmp_path):
    reproduce.main(["--scale", "smoke", "--out", str(tmp_path)])
    for name in ("table1.md", "table2.md", "table3.md", "fig2.png", "fig3.png", "fig4.png", "results.json",
                 "bottleneck.gif", "crossing_corridor.gif", "reproduction.md", "verdicts.md"):
        assert (tmp_path / name).stat().st_size > 0, name
    verdicts = (tmp_path / "verdicts.md").read_text()
    assert ("## bottleneck, the paper's preset" in verdicts
            and "## crossing_corridor, the paper's preset" in verdicts)
    assert "| DAMAC over the baselines | DAMAC | MAAC | highest greedy return | 2 vs 2 |" in verdicts

    def rows(text, method):
        return sum(line.startswith(f"| {method} | 2 |") for line in text.splitlines())

    table1 = (tmp_path / "table1.md").read_text()
    for method in reproduce.METHOD_ORDER:
        # both scenarios, both seeds, in each of the paper's metrics, the success threshold and the per-seed
        # statistics
        assert rows(table1, method) == 2 * 3, method
    # two seeds: every cell is the mean, and says so
    assert table1.count("### The paper's metrics") == 2
    assert "| mean " in table1 and not re.search(r"\| IQM -?\d", table1)
    assert "| DAMAC > MAAC | 2 vs 2 |" in table1 and "too few seeds (2 vs 2, < 5)" in table1
    table2 = (tmp_path / "table2.md").read_text()
    assert "25-step episodes" in table2 and all(rows(table2, m) == 3 for m in reproduce.METHOD_ORDER)
    table3 = (tmp_path / "table3.md").read_text()
    assert table3.count("| | beta = 0 | beta = 1 | beta = 2 |") == 4  # two variants on two scenarios
    assert table3.count("| beta = 1 > beta = 0 | 2 vs 2 |") == 4
    # without marl_eval, tests/analysis/test_marl_eval.py skips
    if importlib.util.find_spec("marl_eval") is not None:
        from marl_eval.utils.diagnose_data_errors import DiagnoseData

        checks = DiagnoseData(json.loads((tmp_path / "results.json").read_text())).check_data()
        assert len(checks) == 3, checks  # one environment per task
        assert all(all(c.values()) for c in checks.values()), checks


@pytest.mark.slow
def test_side_by_side_trains_damacs_seeds_in_one_process_into_the_same_layout(tmp_path):
    base = ["--scale", "smoke", "--out", str(tmp_path), "--scenarios", "bottleneck", "--seeds", "0", "1",
            "--betas", "1", "--methods", "damac", "--episodes", "2"]
    commands = reproduce.sweeps(reproduce.SCALES["smoke"], tmp_path, ("bottleneck",),
                                ["damac", "maac", "mappo"], True)
    assert "train.num_seeds=2" in commands[0] and "seed=0" in commands[0]  # DAMAC: one process, two seeds
    assert "method=maac" in commands[1] and "train.num_seeds=2" in commands[1]  # MAAC too
    assert "method=mappo" in commands[2] and "seed=0,1" in commands[2]  # MAPPO: one process per seed
    assert not any("num_seeds" in c for c in commands[2])
    reproduce.main(base + ["--side-by-side"])
    group = tmp_path / "runs" / "main" / "bottleneck" / "damac_beta1.0"
    assert ((group / "checkpoint.pt").exists()
            and _episodes(group / "seed0") == _episodes(group / "seed1") == 2)
    assert "| DAMAC | 2 |" in (tmp_path / "table1.md").read_text()
    ours = lambda: {p: p.read_bytes() for p in group.rglob("*")  # noqa: E731  (Hydra notes each invocation)
                    if p.is_file() and ".hydra" not in p.parts and p.name != "app.log"}
    files = ours()
    reproduce.main(base + ["--side-by-side"])  # the restart: nothing recomputed
    reproduce.main(base)  # nor by one process per seed: each seed's directory holds its finished run
    assert ours() == files
    log = (tmp_path / "reproduce.log").read_text()
    assert log.count("is finished (2 episodes") == 3


@pytest.mark.slow
def test_a_sweep_of_one_process_per_seed_is_not_taken_over_by_side_by_side(tmp_path):
    base = ["--scale", "smoke", "--out", str(tmp_path), "--scenarios", "bottleneck", "--seeds", "0", "1",
            "--betas", "1", "--methods", "damac", "--episodes", "2"]
    reproduce.main(base)
    with pytest.raises(SystemExit, match="a multirun failed"):
        reproduce.main(base + ["--side-by-side", "--episodes", "4"])
    assert "holds a run of its own (one process per seed)" in (tmp_path / "reproduce.log").read_text()


@pytest.mark.parametrize("launcher, extra", [("joblib", ["hydra.launcher.n_jobs=3"]),
                                             ("submitit_slurm_cpu", [])])
def test_a_dry_run_needs_no_out_and_prints_the_commands_as_they_run(tmp_path, monkeypatch, capsys, launcher,
                                                                     extra):
    import shlex

    monkeypatch.chdir(tmp_path)
    reproduce.main(["--scale", "smoke", "--dry-run", "--scenarios", "bottleneck", "--launcher", launcher,
                    "--jobs", "3"])
    lines = capsys.readouterr().out.splitlines()
    assert lines
    for line in lines:
        words = shlex.split(line)
        assert words[:5 + len(extra)] == [sys.executable, "-m", "torchrl_damac.train", "-m",
                                          f"hydra/launcher={launcher}", *extra]
        assert f"hydra.sweep.dir={(tmp_path / 'repro_smoke').resolve() / 'runs'}" in line
    assert not any(tmp_path.iterdir())  # a dry run writes nothing


@pytest.mark.parametrize("argv, message", [
    (["--scale", "smoke"], "reproduce: --out DIR is needed"),
    (["--dry-run"], "reproduce: the following arguments are required: --scale"),
])
def test_a_missing_argument_is_one_line_naming_it(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        reproduce.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.startswith(message) and err.count("\n") == 1, err


@pytest.mark.slow
def test_it_runs_as_a_script_and_as_a_module_alike(tmp_path):
    """``python benchmarks/reproduce.py`` (the docs' command) and ``python -m benchmarks.reproduce`` print the
    same commands, from any working directory for the script."""
    args = ["--scale", "smoke", "--dry-run", "--scenarios", "bottleneck", "--out", str(tmp_path / "out")]
    script = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "reproduce.py"), *args], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    module = subprocess.run([sys.executable, "-m", "benchmarks.reproduce", *args], cwd=ROOT,
                            capture_output=True, text=True, timeout=300)
    assert script.returncode == 0 and module.returncode == 0, script.stderr[-2000:] + module.stderr[-2000:]
    assert script.stdout == module.stdout and "torchrl_damac.train" in script.stdout


def test_the_verdict_scale_runs_the_claims_seeds_and_the_tuned_schedule(capsys):
    import shlex

    reproduce.main(["--scale", "verdict", "--dry-run", "--side-by-side"])
    commands = [dict(w.split("=", 1) for w in shlex.split(line)[4:] if "=" in w)
                for line in capsys.readouterr().out.splitlines()]
    by_methods = {(c["env"], c["hydra.sweep.dir"].rsplit("/", 1)[1], c["method"]): c for c in commands}
    assert sorted(by_methods) == [
        ("bottleneck", "main", "damac,damac_ent"), ("bottleneck", "main", "maac,coma,maddpg"),
        ("bottleneck", "main", "mappo"), ("bottleneck", "tuned", "damac,damac_ent"),
        ("bottleneck", "tuned", "maac,maddpg"),
        # Crossing Corridor: only the methods that learn there
        ("crossing_corridor", "main", "damac_ent"), ("crossing_corridor", "main", "mappo"),
        ("crossing_corridor", "tuned", "damac_ent")]
    for (env, group, methods), c in by_methods.items():
        assert c["algo.beta"] == "0,1" and c["experiment"] == "paper"
        assert c["train.episodes"] == ("1000" if env == "bottleneck" else "1500")
        # the lambda headline: 10 seeds of DAMAC's beta 0 and 1 on Bottleneck; 5 of every other cell
        seeds = c.get("train.num_seeds") or str(len(c["seed"].split(",")))
        headline = env == "bottleneck" and methods.startswith("damac")
        assert seeds == ("10" if headline else "5"), (env, group, methods)
        assert c.get("algo.tau") == ("0.005" if group == "tuned" else None)


def test_seeds_replace_every_cells_seeds_the_headlines_too(capsys):
    """--seeds replaces the verdict scale's 10 DAMAC seeds as well as everyone else's 5 (Table III's beta 2
    cell: 5 seeds of DAMAC), and --betas its betas."""
    import shlex

    reproduce.main(["--scale", "verdict", "--dry-run", "--side-by-side", "--scenarios", "bottleneck",
                    "--methods", "damac", "--seeds", "0", "1", "2", "3", "4", "--betas", "2"])
    commands = [dict(w.split("=", 1) for w in shlex.split(line)[4:] if "=" in w)
                for line in capsys.readouterr().out.splitlines()]
    assert [(c["method"], c["seed"], c["train.num_seeds"], c["algo.beta"]) for c in commands] == [
        ("damac", "0", "5", "2")] * 2  # the paper's preset, then the tuned schedule


def _fake_run(root: Path, algo: str, beta: float, seed: int, returns, env: str = "bottleneck"):
    from omegaconf import OmegaConf

    root.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"algo": {"name": algo, "beta": beta, "entropy_coeff": 0.0},
                                     "seed": seed, "env": {"name": env},
                                     "train": {"episodes": 40 * (len(returns) - 1)}}),
                   root / "config.yaml")
    rows = ["episode,env_steps,updates,return,return_std,success,collisions,lambda"]
    rows += [f"{40 * k},{8000 * k},0,{r},0,{min(1.0, r / 100)},0," for k, r in enumerate(returns)]
    (root / "eval.csv").write_text("\n".join(rows) + "\n")


def test_the_analysis_decides_each_schedule_with_coma_and_mappo_from_the_preset(tmp_path):
    for seed in range(5):
        for group, level in (("main", 10.0), ("tuned", 90.0)):
            _fake_run(tmp_path / "runs" / group / f"damac{seed}", "damac", 1.0, seed,
                      [0.0, level + seed, level + seed])
        _fake_run(tmp_path / "runs" / "main" / f"coma{seed}", "coma", 0.0, seed,
                  [0.0, 50.0 + seed, 50.0 + seed])
        _fake_run(tmp_path / "runs" / "main" / f"maac{seed}", "maac", 0.0, seed,  # no tuned MAAC runs yet
                  [0.0, 20.0 + seed, 20.0 + seed])
        for beta in (0.0, 1.0):  # Crossing Corridor has preset runs only
            _fake_run(tmp_path / "runs" / "main" / f"cc_mappo{beta}_{seed}", "mappo", beta, seed,
                      [0.0, 30.0 + seed, 30.0 + seed], env="crossing_corridor")
    written = reproduce.analyse(tmp_path, reps=100)
    assert tmp_path / "verdicts.md" in written and tmp_path / "table1_tuned.md" in written
    verdicts = (tmp_path / "verdicts.md").read_text()
    preset, tuned = verdicts.split("## bottleneck, the tuned schedule (algo.tau=0.005)")
    row = "| DAMAC over the baselines | DAMAC | COMA | highest greedy return | 5 vs 5 |"
    assert row in preset and row in tuned  # the preset's COMA runs stand in the tuned comparison
    assert preset.split(row)[1].splitlines()[0].endswith("| does not hold |")
    assert tuned.split(row)[1].splitlines()[0].endswith("| holds |")
    summary = (tmp_path / "verdict_summary.md").read_text()
    assert tmp_path / "verdict_summary.md" in written
    [tuned_coma] = [line for line in summary.splitlines()
                    if line.startswith("| bottleneck | the tuned schedule (algo.tau=0.005) | "
                                       "DAMAC over the baselines | DAMAC | COMA |")]
    assert tuned_coma.split(" | ")[7].startswith("**holds**: ")
    maac = "| DAMAC over the baselines | DAMAC | MAAC |"
    assert maac in preset and maac not in tuned  # MAAC is tuned: its preset runs do not stand in
    assert "## crossing_corridor, the paper's preset" in verdicts  # no tuned runs there: no tuned section
    assert "## crossing_corridor, the tuned" not in verdicts


@pytest.mark.parametrize("scale", sorted(reproduce.SCALES))
def test_every_scale_is_written_into_reproduction_md(scale):
    """reproduction.md records the scale as JSON: every scale must serialise (verdict's seeds_by_method is
    keyed by (scenario, method) tuples, which json.dumps refuses)."""
    record = json.loads(json.dumps(reproduce._jsonable(reproduce.SCALES[scale].__dict__)))
    assert record["seeds"] == list(reproduce.SCALES[scale].seeds)
    if reproduce.SCALES[scale].seeds_by_method:
        assert all("/" in key for key in record["seeds_by_method"])
