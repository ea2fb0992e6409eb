"""``damac-figures``: each subcommand writes its files, and a bad argument is one line on stderr (naming
the value and what is allowed) with exit status 2."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from torchrl_damac.figures import main
from torchrl_damac.scenario import MAPS_DIR


def png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        assert image.format == "PNG"
        return image.size


def test_help_names_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert all(f"    {command} " in out for command in ("layout", "lambda", "run")), out


def test_layout_writes_scenarios_png(tmp_path, capsys):
    main(["layout", "--out", str(tmp_path / "img"), "--scenarios", "bottleneck", "open_room", "--seed", "3"])
    path = tmp_path / "img" / "scenarios.png"
    width, height = png_size(path)
    assert width > height  # two panels side by side
    assert capsys.readouterr().out == f"scenario layouts written to {path.resolve()}\n"


def test_lambda_writes_one_png_per_scenario_a_map_file_included(tmp_path, capsys):
    map_file = tmp_path / "my_room.txt"
    shutil.copy(MAPS_DIR / "open_room.txt", map_file)
    main(["lambda", "--out", str(tmp_path), "--scenarios", "bottleneck", str(map_file),
          "--connectivity", "4"])
    for name in ("bottleneck", "my_room"):
        png_size(tmp_path / f"lambda_{name}.png")
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out[::2]] == ["bottleneck", "my_room"]  # each path, then its file
    assert out[1] == f"wrote {(tmp_path / 'lambda_bottleneck.png').resolve()}"


def _run_dir_without_checkpoint(tmp_path: Path) -> str:
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "config.yaml").write_text("seed: 0\n")
    return str(tmp_path / "half")


@pytest.mark.parametrize("argv, names", [
    ([], ["choose what to draw: layout, lambda or run"]),
    (["plot"], ["'plot'", "'layout', 'lambda', 'run'"]),
    (["layout", "--scenarios", "nowhere"], ["'nowhere'", "bottleneck, crossing_corridor, open_room"]),
    (["layout", "--scenarios", "maps/nowhere.txt"], ["no map file 'maps/nowhere.txt'"]),
    (["layout", "--seed", "x"], ["--seed", "'x'"]),
    (["lambda", "--resolution", "0"], ["--resolution", "'0' is not allowed: a positive number"]),
    (["lambda", "--connectivity", "6"], ["--connectivity", "6", "4, 8"]),
    (["run"], ["RUN_DIR"]),
    (["run", "{tmp}/no_run"], ["no run directory '{tmp}/no_run'"]),
    (["run", "{half}"], ["'{half}' holds no checkpoint.pt", "damac-train"]),
])
def test_bad_input_is_one_line_naming_it_and_exit_2(argv, names, tmp_path, capsys):
    fill = {"tmp": str(tmp_path), "half": _run_dir_without_checkpoint(tmp_path)}
    with pytest.raises(SystemExit) as exit_:
        main([a.format(**fill) for a in argv])
    assert exit_.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("damac-figures"), err
    assert all(name.format(**fill) in err for name in names), err
    assert not list(tmp_path.glob("**/*.png"))


@pytest.mark.slow  # trains a tiny run through the app
def test_run_redraws_a_runs_figures(tmp_path, capsys):
    from hydra import compose, initialize_config_module

    from torchrl_damac.train.app import run, to_run_config
    from torchrl_damac.train.config import register_configs

    register_configs()
    with initialize_config_module(config_module="torchrl_damac.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "algo=damac", "logger=none", "train.figures=none", "train.episodes=8", "train.eval_every=4",
            "train.checkpoint_every=8", "train.batch_size=32", "train.eval_episodes=2",
            "train.progress=false", "env.num_envs=4", "env.max_steps=20", "train.steps_per_batch=10",
            "train.steps_per_update=20"])
    run(to_run_config(cfg), tmp_path)
    assert not list(tmp_path.glob("*.png"))
    capsys.readouterr()
    main(["run", str(tmp_path)])
    assert {p.name for p in tmp_path.iterdir() if p.suffix in (".png", ".gif")} == {
        "reward_curve.png", "heatmaps.png", "rollout.gif"}
    assert capsys.readouterr().out.splitlines()[-1] == f"figures written to {tmp_path.resolve()}"


@pytest.mark.slow  # starts the console script in a subprocess
def test_the_console_script_exits_0_on_success_and_2_on_bad_input(tmp_path):
    script = Path(sys.executable).with_name("damac-figures")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "torchrl_damac.figures"]
    good = subprocess.run([*command, "layout", "--out", str(tmp_path), "--scenarios", "open_room"],
                          capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    png_size(tmp_path / "scenarios.png")
    bad = subprocess.run([*command, "lambda", "--scenarios", "nowhere"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "'nowhere'" in bad.stderr, bad.stderr
