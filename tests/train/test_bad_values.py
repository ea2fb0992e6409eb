"""Every bad value fails with one ``damac-train:`` line on stderr and exit status 2, before a run
directory is written; a bad resume (a damaged, empty or other run's checkpoint, an override of what
defines the run) leaves the run it names as it was."""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_app import TINY, compose_cfg

from torchrl_damac.train.app import run, to_run_config
from torchrl_damac.train.resume import resumed_config

pytestmark = pytest.mark.slow  # each case launches the app in a subprocess (31-47 s each)

#: tiny runs of 8 episodes (algo= named, so that the app adds no default method to the command line)
TINY_ = [*(o for o in TINY if not o.startswith("train.episodes")), "train.figures=none"]
DAMAC = ["algo=damac", "logger=csv", *TINY_]
MADDPG = ["algo=maddpg", "logger=none", *TINY_]


def _app(cwd, *overrides):
    return subprocess.run([sys.executable, "-m", "torchrl_damac.train", *overrides], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def finished_runs(tmp_path_factory):
    """A finished damac run and a finished maddpg run (8 episodes each), trained once for every case."""
    root = tmp_path_factory.mktemp("finished")
    run(to_run_config(compose_cfg([*DAMAC, "train.episodes=8"])), root / "damac")
    run(to_run_config(compose_cfg([*MADDPG, "train.episodes=8"])), root / "maddpg")
    return root


def _files(run_dir: Path, *, hydra_too: bool) -> dict:
    """Every file of a run directory and a hash of its bytes (without Hydra's own files, which a
    ``resume=auto`` command, run in the directory, writes again)."""
    return {p.relative_to(run_dir).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(run_dir.rglob("*")) if p.is_file()
            and (hydra_too or (".hydra" not in p.relative_to(run_dir).parts and p.suffix != ".log"))}


def _corrupt(run_dir, maddpg):
    data = (run_dir / "checkpoint.pt").read_bytes()
    (run_dir / "checkpoint.pt").write_bytes(data[: len(data) // 2])  # a write cut short


def _empty(run_dir, maddpg):
    (run_dir / "checkpoint.pt").write_bytes(b"")


def _other_algorithm(run_dir, maddpg):
    shutil.copy(maddpg / "checkpoint.pt", run_dir / "checkpoint.pt")


# (command line, with {run} for the old run's copy; how to damage that copy first; stderr's line starts with)
CASES = {
    "spawn area too small": (["algo=damac", "env=bottleneck", "env.n_agents=100"], None,
                             "damac-train: config env.n_agents=100 is not allowed: must be <= 23 "
                             "(what bottleneck's "),
    "lr inf": (["algo=damac", "algo.lr_actor=inf"], None,
               "damac-train: config algo.lr_actor=inf is not allowed: must be a finite number > 0"),
    "lr nan": (["algo=damac", "algo.lr_critic=nan"], None,
               "damac-train: config algo.lr_critic=nan is not allowed: must be a finite number > 0"),
    "lr 0": (["algo=maac", "algo.lr_actor=0"], None, "damac-train: config algo.lr_actor=0.0 is not allowed"),
    "lr < 0": (["algo=damac", "algo.lr_critic=-0.001"], None,
               "damac-train: config algo.lr_critic=-0.001 is not"),
    "corrupt checkpoint": (["resume={run}", "train.episodes=16"], _corrupt,
                           "damac-train: resume='{run}': checkpoint.pt is damaged ("),
    "corrupt checkpoint, resume=auto": (["resume=auto", "hydra.run.dir={run}", *DAMAC, "train.episodes=16"],
                                        _corrupt, "damac-train: resume='{run}': checkpoint.pt is damaged ("),
    "empty checkpoint": (["resume={run}", "train.episodes=16"], _empty,
                         "damac-train: resume='{run}': checkpoint.pt is empty"),
    "other algorithm's checkpoint": (["resume={run}", "train.episodes=16"], _other_algorithm,
                                     "damac-train: resume='{run}': checkpoint.pt holds algo.name='maddpg', "
                                     "not this run's 'damac'"),
    **{f"resume with {key}": (["resume={run}", f"{key}={new}", "train.episodes=16"], None,
                              f"damac-train: config {key}={shown} is not allowed on resume: "
                              f"the run has {old}")
       for key, new, shown, old in [("env.name", "crossing_corridor", "'crossing_corridor'", "'bottleneck'"),
                                    ("env.num_envs", "2", "2", "4"), ("env.n_agents", "2", "2", "None"),
                                    ("algo.name", "maac", "'maac'", "'damac'"), ("seed", "1", "1", "0"),
                                    ("algo.beta", "2", "2.0", "1.0")]},
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_value_is_one_line_exit_2_and_writes_nothing(tmp_path, finished_runs, case):
    command, damage, message = CASES[case]
    old = tmp_path / "old"
    shutil.copytree(finished_runs / "damac", old)
    if damage:
        damage(old, finished_runs / "maddpg")
    resume_auto = "resume=auto" in command
    before = _files(old, hydra_too=not resume_auto)
    out = _app(tmp_path, *(part.replace("{run}", str(old)) for part in command))
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(message.replace("{run}", str(old))), out.stderr
    assert len(lines[0].replace(str(old), "<dir>")) <= 110, lines[0]
    # no new run directory
    assert not (tmp_path / "outputs").exists(), list((tmp_path / "outputs").rglob("*"))
    assert _files(old, hydra_too=not resume_auto) == before  # the old run as it was


def test_a_resume_may_restate_what_defines_the_run(finished_runs):
    cfg = resumed_config(str(finished_runs / "damac"), ["seed=0", "algo.beta=1.0", "train.episodes=16"])
    assert (cfg.seed, cfg.algo.beta, cfg.train.episodes) == (0, 1.0, 16)
    with pytest.raises(ValueError, match=r"^config seed=3 is not allowed on resume: the run has 0$"):
        resumed_config(str(finished_runs / "damac"), ["seed=3"])


def test_shared_networks_with_seeds_side_by_side_name_both_keys():
    expected = (r"config algo.share_params=True is not allowed: with train.num_seeds=2: "
                r".*algo.share_params=false or train.num_seeds=1")
    with pytest.raises(ValueError, match=expected):
        to_run_config(compose_cfg(["algo.share_params=true", "train.num_seeds=2"]))
