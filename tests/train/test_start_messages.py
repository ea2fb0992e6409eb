"""No silent surprises: the start of a run says what budget runs and warns of a run without updates, the
banner prints values (not config key names), and ``damac-figures`` exits 0 when it succeeds."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from test_app import TINY, compose_cfg, read_rows

from torchrl_damac.train.app import run, to_run_config

#: TINY (4 parallel rollouts of 20 steps, 10 per batch, an update cycle of 4 every 20 env steps) without
#: evaluations or figures, for budgets given by each test
BASE = ["algo=damac", "logger=none", "train.eval_every=0", "train.figures=none",
        *(o for o in TINY if not o.startswith(("train.episodes", "train.eval_every")))]


def _notes(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("damac-train:")]


@pytest.mark.slow  # trains through the app
def test_episodes_rounded_up_to_whole_batches_are_announced(tmp_path, capsys):
    run(to_run_config(compose_cfg([*BASE, "train.episodes=9"])), tmp_path)
    notes = _notes(capsys.readouterr().err)
    assert notes == ["damac-train: train.episodes=9 trains 12: episodes end in batches of env.num_envs=4 "
                     "(use a multiple of 4)"], notes
    assert all(len(line) <= 110 for line in notes)
    assert len(read_rows(tmp_path / "train.csv")) == 12  # what the line said


def test_a_run_whose_buffer_never_holds_a_batch_is_warned_at_its_start(tmp_path, capsys):
    # 8 episodes of 20 steps: 160 transitions, never the 500 of one batch
    run(to_run_config(compose_cfg([*BASE, "train.episodes=8", "train.batch_size=500"])), tmp_path)
    notes = _notes(capsys.readouterr().err)
    assert notes == ["damac-train: warning: this run makes no update: train.batch_size=500 > the 160 "
                     "transitions it collects"], notes
    assert all(len(line) <= 110 for line in notes)
    assert read_rows(tmp_path / "train.csv")[-1]["updates"] == "0"  # as warned


def test_a_run_with_updates_and_whole_batches_says_nothing_and_its_banner_prints_values(tmp_path, capsys):
    run(to_run_config(compose_cfg([*BASE, "train.episodes=8"])), tmp_path)
    out, err = capsys.readouterr()
    assert _notes(err) == [], err
    banner = next(line for line in out.splitlines() if line.startswith("DAMAC ("))
    assert "replay: 4 updates every 20 env steps" in banner, banner
    assert "train." not in banner and "env." not in banner, banner  # values, not the keys that set them
    assert int(read_rows(tmp_path / "train.csv")[-1]["updates"]) > 0


@pytest.mark.slow  # runs damac-figures in a subprocess
def test_damac_figures_exits_0_when_it_succeeds(tmp_path):
    script = Path(sys.executable).with_name("damac-figures")  # the console script: sys.exit(main())
    command = ([str(script)] if script.exists() else
               [sys.executable, "-c",
                "import sys; from torchrl_damac.figures import main; sys.exit(main())"])
    out = subprocess.run([*command, "layout", "--out", str(tmp_path)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "scenarios.png").stat().st_size > 0
