"""benchmarks/comparison_report.py on the app's multirun layout, ``<sweep>/<env>/<algo>_beta<b>/seed<k>/``."""
import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TINY = ["train.episodes=4", "env.num_envs=2", "env.max_steps=20", "train.eval_every=2",
        "train.eval_episodes=2", "train.batch_size=16", "train.buffer_size=1000", "train.steps_per_update=10",
        "train.checkpoint_every=2", "train.progress=false", "train.figures=none", "logger=none"]


def _report_module():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    path = ROOT / "benchmarks" / "comparison_report.py"
    spec = importlib.util.spec_from_file_location("comparison_report", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_report_reads_a_multirun_of_the_app(tmp_path):
    sweep = tmp_path / "sweep"
    made = subprocess.run([sys.executable, "-m", "torchrl_damac.train", "-m", "algo=damac,maac",
                           "algo.beta=0,1", "seed=0", f"hydra.sweep.dir={sweep}", *TINY],
                          capture_output=True, text=True, timeout=600)
    assert made.returncode == 0, made.stderr[-2000:]
    assert (sweep / "bottleneck" / "maac_beta1.0" / "seed0" / "eval.csv").exists()  # the app's layout
    _report_module().main([str(sweep), "--out", str(tmp_path / "report")])
    rows = [line for line in (tmp_path / "report" / "summary.md").read_text().splitlines()
            if line.startswith(("| DAMAC", "| MAAC"))]
    assert [row.split("|")[1:4] for row in rows] == [[" DAMAC ", " 0 ", " 1 "], [" DAMAC ", " 1 ", " 1 "],
                                                     [" MAAC ", " 0 ", " 1 "], [" MAAC ", " 1 ", " 1 "]]
    for name in ("curves.png", "train_curves.png", "heatmaps_by_algorithm.png"):
        assert (tmp_path / "report" / name).stat().st_size > 0, name
