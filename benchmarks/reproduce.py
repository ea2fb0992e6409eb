"""Reproduce the paper's Tables I-III and Figures 2-4 (Saeed, Cullen, Erfani, Alpcan, IJCNN 2021) by
one command.

    python benchmarks/reproduce.py --scale smoke|small|paper --out DIR [--launcher joblib] [--jobs 2]
                                   [--side-by-side]

1. **Runs**, through Hydra multirun of ``damac-train`` with ``resume=auto``: a restart skips every
   finished run and resumes every unfinished one from its checkpoint, so a scale can be carried over
   several sittings (run the same command again). They land in ``DIR/runs/main/<scenario>/<method>_beta<b>/
   seed<k>`` (Tables I and III, Fig. 2-4), ``DIR/runs/long/...`` (Table II: Crossing Corridor with
   longer episodes) and, for a scale with a tuned schedule, ``DIR/runs/tuned/...`` (the off-policy methods
   again under it). ``--launcher`` picks Hydra's launcher: ``joblib`` (local processes, the default),
   ``submitit_local``, ``submitit_slurm`` / ``submitit_slurm_cpu`` (SLURM) or ``ray_local`` (a local Ray
   cluster); the last three need ``pip install 'torchrl_damac[launchers]'``. ``--side-by-side`` trains
   each method and beta's seeds in one process (``train.num_seeds``) into the same directories, for
   every method whose algorithm has replicas (all but MAPPO, which keeps one process per seed); a sweep
   keeps the way it started (a directory of one kind is refused to the other).
2. **Analysis**, from the runs' files only (``--analyse-only`` redoes just this): ``table1.md``,
   ``table2.md``, ``table3.md``, ``fig2.png`` (mean ± std curves), ``fig3.png`` / ``fig4.png`` (heatmaps
   early / middle / late, Crossing Corridor / Bottleneck), ``results.json`` (marl-eval's raw-data
   layout), ``verdicts.md`` (each claim of the paper decided per scenario and schedule,
   :mod:`torchrl_damac.analysis.verdicts`), ``verdict_summary.md`` (the same, one row a claim),
   ``<scenario>.gif`` (a greedy episode of trained DAMAC) and
   ``reproduction.md`` (the command, the scale and the wall time).

Scales (``SCALES`` below says exactly what each runs):

* ``smoke``: tiny runs of every method, for CI (minutes);
* ``small``: sized for about four hours on a 2-core machine;
* ``verdict``: what decides the paper's claims: on Bottleneck every method at beta 0 and 1 (the baselines'
  "+ lambda" rows), 5 seeds (10 for DAMAC's beta 0 / 1, the lambda headline), under the paper's preset
  and under the tuned off-policy schedule (:data:`TUNED`); on Crossing Corridor MAPPO (which learns there)
  and DAMAC with the entropy bonus (not yet shown to learn there: ``corridor_probe`` decides) at beta 0
  and 1, 5 seeds, 1500 episodes; runs in parts over several sittings (``--scenarios`` and ``--methods``
  pick a part);
* ``corridor_probe``: one seed each of MAPPO and DAMAC with the entropy bonus, with and without lambda,
  3000 episodes on Crossing Corridor: the budget at which some method learns there;
* ``paper``: the paper's protocol, 10k episodes and 6 seeds (section V), for a cluster.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

#: the methods of the tables, as ``method=`` names them; DAMAC's two variants also run every beta
DAMAC_METHODS = ("damac", "damac_ent")
BASELINES = ("maac", "coma", "maddpg", "mappo")
#: the tables' row order
METHOD_ORDER = ("DAMAC", "DAMAC (beta=0)", "DAMAC (entropy 0.01)", "DAMAC (beta=0, entropy 0.01)",
                "MAAC", "COMA", "MADDPG", "MAPPO")
SCENARIOS = ("crossing_corridor", "bottleneck")
#: the tuned off-policy schedule, shared by DAMAC, MAAC and MADDPG (the paper tuned each baseline and ended
#: with DAMAC's settings): the paper's preset with these changes, chosen by the decisive experiments
#: (benchmarks/decisive_experiments.sh; benchmarks/RESULTS.md, "What limits the off-policy family").
#: COMA and MAPPO keep their own papers' schedules.
TUNED = ("algo.tau=0.005",)
TUNED_METHODS = ("damac", "damac_ent", "maac", "maddpg")


@dataclass(frozen=True)
class Scale:
    """What one scale runs.

    Attributes:
        seeds: seeds of every method (``seeds_by_scenario`` may give a scenario fewer).
        episodes: training episodes per scenario.
        betas: DAMAC's betas for Table III (0 and 1 are also Table I's DAMAC rows).
        long_steps: Table II's episode length on Crossing Corridor.
        max_steps: episode length per scenario (None: the scenario's own, 400 and 200).
        overrides: Hydra overrides of every run (the experiment preset, budgets).
        long_episodes: Table II's training episodes.
        baseline_betas: the baselines' betas (0: the bare baseline; 1: its "+ lambda" row).
        seeds_by_method: ``{(scenario, method): seeds}``, where a method runs other seeds than its scenario's.
        methods: the ``method=`` names the scale runs (None: all).
        methods_by_scenario: ``{scenario: method names}``, where a scenario runs only some of ``methods``.
        tuned: overrides of a second schedule for :data:`TUNED_METHODS` (``runs/tuned``), or None.
        long_table: whether Table II (Crossing Corridor with longer episodes) runs.
    """

    seeds: tuple[int, ...]
    episodes: dict
    betas: tuple[float, ...]
    long_steps: int
    long_episodes: int
    max_steps: dict = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    seeds_by_scenario: dict = field(default_factory=dict)
    # rliable's resamples per interval (each costs scipy's Mann-Whitney U for P(X > Y))
    bootstrap_reps: int = 2000
    baseline_betas: tuple[float, ...] = (0.0,)
    seeds_by_method: dict = field(default_factory=dict)
    methods: tuple[str, ...] | None = None
    methods_by_scenario: dict = field(default_factory=dict)
    tuned: tuple[str, ...] | None = None
    long_table: bool = True

    def seeds_of(self, scenario: str, method: str | None = None) -> tuple[int, ...]:
        if method is not None and (scenario, method) in self.seeds_by_method:
            return tuple(self.seeds_by_method[(scenario, method)])
        return tuple(self.seeds_by_scenario.get(scenario, self.seeds))


_QUIET = ("logger=none", "train.progress=false")
SCALES = {
    # every method, table and figure from runs of a few episodes on short episodes
    "smoke": Scale(
        seeds=(0, 1), episodes={"crossing_corridor": 4, "bottleneck": 4}, betas=(0.0, 1.0, 2.0),
        long_steps=25, long_episodes=4, max_steps={"crossing_corridor": 20, "bottleneck": 20},
        bootstrap_reps=100,
        overrides=("experiment=quick", "env.num_envs=2", "train.eval_every=2", "train.eval_episodes=2",
                   "train.heatmap_episodes=2", "train.batch_size=16", "train.buffer_size=1000",
                   "train.steps_per_update=10", "train.checkpoint_every=2", "train.figures=none",
                   *_QUIET)),
    # about four hours on two cores (2 runs at a time, one thread each; measured cost per run of about
    # 0.6 core-s per Bottleneck episode and 2.4 per Crossing Corridor episode, averaged over the methods):
    # Bottleneck 3 seeds x 1000 episodes with beta in {0, 1, 2} (30 runs, ~300 core-min); Crossing
    # Corridor and Table II 2 seeds x 100 episodes each (36 runs, ~170 core-min)
    "small": Scale(
        seeds=(0, 1, 2), episodes={"crossing_corridor": 100, "bottleneck": 1000}, betas=(0.0, 1.0, 2.0),
        long_steps=500, long_episodes=100, seeds_by_scenario={"crossing_corridor": (0, 1)},
        overrides=("experiment=paper", "train.eval_every=40", "train.checkpoint_every=100", *_QUIET)),
    # Bottleneck, 1000 episodes (MAPPO, the best method at the small scale, plateaus by then: greedy success
    # 0.96 at 1000 episodes, benchmarks/results/mappo_value): 80 runs under the paper's preset and 60 under
    # the tuned schedule. Measured cost per seed at 1000 episodes, two runs at a time on the 2-core machine:
    # about 15-35 min for the off-policy methods, 6 for COMA, 3 for MAPPO; about 10 h a schedule with
    # --side-by-side (run it again to go on: finished runs are skipped)
    # Crossing Corridor, 1500 episodes: MAPPO learns there (seed 0: greedy success 0.46 at 1000 episodes in
    # 255 s); DAMAC with the entropy bonus is the off-policy candidate, not yet shown to learn there (about
    # 0.5-0.7 episodes/s, some 35-50 min a 1500-episode run; runs at tau 0.001 learned nothing by 800
    # episodes, a tau 0.005 probe of seed 0 reached greedy success 0.06 at most by 1600:
    # benchmarks/results/corridor_probe_damac)
    "verdict": Scale(
        seeds=(0, 1, 2, 3, 4), episodes={"bottleneck": 1000, "crossing_corridor": 1500}, betas=(0.0, 1.0),
        baseline_betas=(0.0, 1.0), long_steps=0, long_episodes=0, long_table=False,
        seeds_by_method={("bottleneck", m): tuple(range(10)) for m in DAMAC_METHODS}, tuned=TUNED,
        methods_by_scenario={"crossing_corridor": ("mappo", "damac_ent")},
        overrides=("experiment=paper", "train.eval_every=40", "train.checkpoint_every=100", *_QUIET)),
    # Crossing Corridor: where does some method reach greedy success >= 0.5? MAPPO took 255 s for 1000
    # episodes of seed 0 there (success 0.46 at 1000); DAMAC's Crossing Corridor episodes cost several times
    # Bottleneck ones
    "corridor_probe": Scale(
        seeds=(0,), episodes={"crossing_corridor": 3000}, betas=(0.0, 1.0), baseline_betas=(0.0, 1.0),
        long_steps=0, long_episodes=0, long_table=False, methods=("damac_ent", "mappo"),
        overrides=("experiment=paper", "train.eval_every=100", "train.checkpoint_every=200", *_QUIET)),
    # section V: 10k episodes, 6 seeds, beta 0..6, Table II at 500 steps
    "paper": Scale(
        seeds=(0, 1, 2, 3, 4, 5), episodes={"crossing_corridor": 10_000, "bottleneck": 10_000},
        betas=(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0), long_steps=500, long_episodes=10_000,
        overrides=("experiment=paper", "train.eval_every=200", "train.checkpoint_every=500", *_QUIET)),
}
_METHOD_DIR = "${env.name}/${hydra:runtime.choices.method}_beta${algo.beta}"
_SUBDIR = f"hydra.sweep.subdir={_METHOD_DIR}/seed${{seed}}"
#: with --side-by-side: one process per method and beta, its seeds in <method dir>/seed<k>/ as
#: train.num_seeds writes them
_GROUP_SUBDIR = f"hydra.sweep.subdir={_METHOD_DIR}"


def sweeps(scale: Scale, out: Path, scenarios=SCENARIOS, methods=None,
           side_by_side: bool = False) -> list[list[str]]:
    """The multirun override lists of a scale: per scenario, DAMAC's variants over every beta and the
    baselines over ``scale.baseline_betas``; then Table II; then, with ``scale.tuned``, the off-policy
    methods again under the tuned schedule (``runs/tuned``). ``methods`` keeps only those ``method=``
    names (within the scale's own). ``side_by_side``: the runs of every method whose algorithm has replicas
    train their seeds in one process each (``train.num_seeds``; the seeds must be consecutive), in the same
    run directories as one process per seed would write; the others stay one process per seed."""
    from torchrl_damac.algorithms import ALGORITHMS
    from torchrl_damac.train.app import method_algorithm

    def keep(names, scenario):
        own = scale.methods_by_scenario.get(scenario)
        return [m for m in names if (methods is None or m in methods)
                and (scale.methods is None or m in scale.methods) and (own is None or m in own)]

    commands = []

    def command(group, names, scenario, episodes, extra, layout):
        commands.append([f"hydra.sweep.dir={out / 'runs' / group}", layout[0], "resume=auto",
                         f"method={','.join(names)}", f"env={scenario}", *layout[1:],
                         f"train.episodes={episodes}", *scale.overrides, *extra])

    def add(group: str, names, scenario, episodes, extra):
        by_seeds: dict[tuple[int, ...], list[str]] = {}
        for name in names:  # methods with the same seeds share a multirun
            by_seeds.setdefault(scale.seeds_of(scenario, name), []).append(name)
        for seeds, same in by_seeds.items():
            together = []
            if side_by_side and len(seeds) > 1:
                together = [m for m in same if ALGORITHMS[method_algorithm(m)].supports_replicas]
                if together and list(seeds) != list(range(seeds[0], seeds[0] + len(seeds))):
                    raise SystemExit(f"reproduce: --side-by-side needs consecutive seeds, got {list(seeds)}")
            if together:
                command(group, together, scenario, episodes, extra,
                        [_GROUP_SUBDIR, f"seed={seeds[0]}", f"train.num_seeds={len(seeds)}"])
            apart = [m for m in same if m not in together]
            if apart:
                command(group, apart, scenario, episodes, extra,
                        [_SUBDIR, "seed=" + ",".join(map(str, seeds))])

    def betas(values):
        return "algo.beta=" + ",".join(f"{b:g}" for b in values)

    def main_group(group: str, scenario: str, names, extra=()):
        steps = scale.max_steps.get(scenario)
        length = [f"env.max_steps={steps}"] if steps else []
        add(group, keep([m for m in DAMAC_METHODS if m in names], scenario), scenario,
            scale.episodes[scenario], [betas(scale.betas), *length, *extra])
        baseline_betas = [betas(scale.baseline_betas)] if scale.baseline_betas != (0.0,) else []
        add(group, keep([m for m in BASELINES if m in names], scenario), scenario, scale.episodes[scenario],
            [*baseline_betas, *length, *extra])

    scenarios = [s for s in scenarios if s in scale.episodes]
    for scenario in scenarios:
        main_group("main", scenario, DAMAC_METHODS + BASELINES)
    if "crossing_corridor" in scenarios and scale.long_table:
        long = [f"env.max_steps={scale.long_steps}"]
        add("long", keep(DAMAC_METHODS, "crossing_corridor"), "crossing_corridor", scale.long_episodes,
            ["algo.beta=0,1", *long])
        add("long", keep(BASELINES, "crossing_corridor"), "crossing_corridor", scale.long_episodes, long)
    if scale.tuned:
        for scenario in scenarios:
            main_group("tuned", scenario, TUNED_METHODS, scale.tuned)
    return commands


def multirun_command(overrides: list[str], launcher: str, jobs: int) -> list[str]:
    """The command that runs one multirun: ``python -m torchrl_damac.train -m`` with the Hydra launcher."""
    launcher_args = [f"hydra/launcher={launcher}"]
    if launcher == "joblib":
        launcher_args.append(f"hydra.launcher.n_jobs={jobs}")
    elif launcher == "ray_local":
        launcher_args.append(f"hydra.launcher.ray.init.num_cpus={jobs}")
    return [sys.executable, "-m", "torchrl_damac.train", "-m", *launcher_args, *overrides]


def launch(commands: list[list[str]], launcher: str, jobs: int, log: Path) -> None:
    """Run each multirun through ``python -m torchrl_damac.train -m`` and the chosen Hydra launcher."""
    for k, overrides in enumerate(commands, 1):
        command = multirun_command(overrides, launcher, jobs)
        print(f"[{k}/{len(commands)}] {shlex.join(command[3:])}", flush=True)
        with log.open("a") as f:
            f.write(f"\n$ {shlex.join(command)}\n")
            f.flush()
            result = subprocess.run(command, stdout=f, stderr=subprocess.STDOUT)
        if result.returncode:
            raise SystemExit(f"reproduce: a multirun failed (exit {result.returncode}); see {log}")


# ------------------------------------------------------------------ analysis
def analyse(out: Path, reps: int = 2000) -> list[Path]:
    """Every table and figure from the runs under ``out/runs`` (it reads only the run directories); returns
    the files written. ``results.json`` holds one marl-eval environment per task (the scales' tasks differ in
    seeds and evaluations, which marl-eval forbids within an environment); whatever its alignment leaves
    out is printed."""
    import warnings

    from torchrl_damac.analysis.marl_eval import MarlEvalWarning, write_marl_eval
    from torchrl_damac.analysis.paper_tables import (PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3,
                                                     table1_markdown, table3_markdown)
    from torchrl_damac.analysis.runs import find_runs

    from torchrl_damac.analysis.verdicts import decide, verdict_markdown, verdict_summary_markdown

    def runs_of(group: str):
        return find_runs(out / "runs" / group) if (out / "runs" / group).exists() else []

    main_runs, long_runs, tuned_runs = runs_of("main"), runs_of("long"), runs_of("tuned")
    if not main_runs:
        raise SystemExit(f"reproduce: no runs under {out / 'runs' / 'main'}; "
                         "run without --analyse-only first")
    every = main_runs + long_runs + tuned_runs
    unfinished = [r for r in every if not r.finished]
    if unfinished:
        print(f"reproduce: {len(unfinished)} of {len(every)} runs are unfinished and enter the "
              "tables as they stand (run the command again to finish them)", flush=True)
    table1_runs = [r for r in main_runs if r.algorithm != "damac" or r.beta in (0.0, 1.0)]
    written = []
    (out / "table1.md").write_text(table1_markdown(table1_runs, "Table I: training efficiency", PAPER_TABLE1,
                                                   METHOD_ORDER, reps=reps))
    written.append(out / "table1.md")
    if long_runs:
        steps = sorted({r.max_steps for r in long_runs})
        (out / "table2.md").write_text(table1_markdown(
            long_runs, f"Table II: Crossing Corridor with {', '.join(map(str, steps))}-step episodes",
            PAPER_TABLE2, METHOD_ORDER, reps=reps))
        written.append(out / "table2.md")
    (out / "table3.md").write_text(table3_markdown([r for r in main_runs if r.algorithm == "damac"],
                                                   "Table III: the effect of beta on DAMAC", PAPER_TABLE3,
                                                   reps=reps))
    written.append(out / "table3.md")
    schedules = {"the paper's preset": main_runs}
    if tuned_runs:  # COMA and MAPPO keep their own schedules: their preset runs stand in the tuned comparison
        # (only theirs: a tuned method whose tuned runs have not run yet is absent, not its preset runs), on
        # the scenarios where tuned runs exist
        from torchrl_damac.train.app import method_algorithm

        tuned = f"the tuned schedule ({' '.join(TUNED)})"
        tuned_algorithms = {method_algorithm(m) for m in TUNED_METHODS}
        tuned_scenarios = {r.scenario for r in tuned_runs}
        schedules[tuned] = tuned_runs + [r for r in main_runs if r.algorithm not in tuned_algorithms
                                         and r.scenario in tuned_scenarios]
        (out / "table1_tuned.md").write_text(table1_markdown(schedules[tuned], f"Table I under {tuned}",
                                                             PAPER_TABLE1, METHOD_ORDER, reps=reps))
        written.append(out / "table1_tuned.md")
    decided = decide(schedules, reps=reps)
    (out / "verdicts.md").write_text(verdict_markdown(decided, "Verdicts: the paper's claims"))
    (out / "verdict_summary.md").write_text(verdict_summary_markdown(decided, "The verdict table"))
    written += [out / "verdicts.md", out / "verdict_summary.md"]
    with warnings.catch_warnings(record=True) as left_out:
        warnings.simplefilter("always", MarlEvalWarning)
        written.append(write_marl_eval(main_runs + long_runs, out / "results.json", per_task=True))
    for w in left_out:
        if issubclass(w.category, MarlEvalWarning):
            print(f"reproduce: results.json: {w.message}", flush=True)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    written += _figures(table1_runs, out)
    return written


def _figures(runs, out: Path) -> list[Path]:

    from torchrl_damac.analysis.plots import plot_heatmaps, plot_method_panels
    from torchrl_damac.envs import get_scenario

    written = []
    panels = {}
    for scenario in SCENARIOS:
        curves = {}
        for method in METHOD_ORDER:
            group = [r for r in runs if r.scenario == scenario and r.method == method]
            if group:
                curves[method] = [(r.episodes, r.returns) for r in sorted(group, key=lambda r: r.seed)]
        if curves:
            panels[scenario.replace("_", " ").title()] = curves
    written.append(plot_method_panels(panels, out / "fig2.png",
                                      "Fig. 2: greedy evaluation return, mean ± std over seeds"))
    for figure, scenario in (("fig3.png", "crossing_corridor"), ("fig4.png", "bottleneck")):
        damac = sorted((r for r in runs if r.scenario == scenario and r.method == "DAMAC"),
                       key=lambda r: r.seed)
        stages = _heatmap_stages(damac)
        if stages:
            positions, labels = zip(*stages)
            written.append(plot_heatmaps(get_scenario(scenario), positions, labels, out / figure,
                                         note=f"DAMAC, {len(damac)} seeds' greedy evaluation episodes "
                                              "together"))
            gif = _greedy_gif(damac[0].path, out / f"{scenario}.gif")
            if gif is not None:
                written.append(gif)
    return written


def _greedy_gif(run_dir: Path, path: Path) -> Path | None:
    """A greedy episode of the run in ``run_dir`` as a GIF at ``path``: its ``rollout.gif``, or one drawn
    from its ``policy.pt`` (runs made with ``train.figures=none``); None if it has neither."""
    if (run_dir / "rollout.gif").exists():
        shutil.copyfile(run_dir / "rollout.gif", path)
        return path
    if not (run_dir / "policy.pt").exists():
        return None
    from torchrl_damac.train.builders import scenario_of
    from torchrl_damac.train.evaluation import greedy_rollout, write_rollout_gif
    from torchrl_damac.train.policy import load_policy, make_run_env, run_config

    cfg = run_config(run_dir)
    env = make_run_env(run_dir, num_envs=1)
    scenario = scenario_of(env)
    return write_rollout_gif(scenario, greedy_rollout(env, load_policy(run_dir), scenario.max_steps,
                                                      cfg.train.eval_seed), path)


def _heatmap_stages(runs) -> list:
    """``[(positions, label)]`` at the first, middle and last evaluation every run has saved."""
    import numpy as np

    from torchrl_damac.analysis.plots import heatmap_stages

    if not runs:
        return []
    files = [sorted((r.path / "trajectories").glob("eval_*.npy")) for r in runs]
    count = min(len(f) for f in files)
    return [(np.concatenate([np.load(f[k]) for f in files]),
             f"{name}: after {int(files[0][k].stem.split('_')[1])} episodes")
            for name, k in heatmap_stages(count)] if count else []


class _OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block): what was wrong and where to read more."""

    def error(self, message):
        self.exit(2, f"reproduce: {message} (python benchmarks/reproduce.py --help lists the options)\n")


def main(argv=None) -> None:
    # the docstring's first sentence, wrapped over two lines there (argparse rewraps it anyway)
    parser = _OneLineParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    parser.add_argument("--scale", choices=sorted(SCALES), required=True)
    parser.add_argument("--out", type=Path, default=None,
                        help="where runs, tables and figures go (needed to run; --dry-run: repro_<scale>)")
    parser.add_argument("--launcher", default="joblib",
                        help="Hydra launcher: joblib (default) | submitit_local | submitit_slurm_cpu | "
                             "ray_local | ...")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="parallel runs (joblib, ray_local)")
    parser.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=list(SCENARIOS))
    parser.add_argument("--methods", nargs="+", choices=DAMAC_METHODS + BASELINES, default=None,
                        help="only these method= names (default: all)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="replace the scale's seeds (every method's and scenario's)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="replace the scale's episodes (every table)")
    parser.add_argument("--betas", type=float, nargs="+", default=None,
                        help="replace the scale's Table III betas")
    parser.add_argument("--side-by-side", action="store_true",
                        help="train each method and beta's seeds in one process (train.num_seeds), "
                             "for every method but MAPPO")
    parser.add_argument("--analyse-only", action="store_true",
                        help="only the tables and figures, from DIR/runs")
    parser.add_argument("--dry-run", action="store_true", help="print the multirun commands and stop")
    args = parser.parse_args(argv)
    scale = SCALES[args.scale]
    if args.seeds:
        scale = replace(scale, seeds=tuple(args.seeds), seeds_by_scenario={}, seeds_by_method={})
    if args.betas:
        scale = replace(scale, betas=tuple(args.betas))
    if args.episodes:
        scale = replace(scale, episodes={k: args.episodes for k in scale.episodes},
                        long_episodes=args.episodes)
    if args.out is None and not args.dry_run:
        parser.error(f"--out DIR is needed: where the runs, tables and figures go, e.g. --out "
                     f"repro_{args.scale}")
    out = (args.out or Path(f"repro_{args.scale}")).resolve()
    commands = sweeps(scale, out, tuple(args.scenarios), args.methods, args.side_by_side)
    if args.dry_run:  # the commands exactly as they would run, launcher included
        for c in commands:
            print(shlex.join(multirun_command(c, args.launcher, args.jobs)))
        return
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if not args.analyse_only:
        launch(commands, args.launcher, args.jobs, out / "reproduce.log")
    run_seconds = time.perf_counter() - start
    written = analyse(out, scale.bootstrap_reps)
    _write_record(out, argv if argv is not None else sys.argv[1:], scale, args, run_seconds, commands)
    print(f"reproduce: runs took {run_seconds / 60:.1f} min; wrote " + ", ".join(p.name for p in written)
          + f" and reproduction.md into {out}")


def _jsonable(value):
    """``value`` with tuple keys joined by "/" and tuples as lists, for ``json.dumps`` (``seeds_by_method``
    is keyed by ``(scenario, method)``)."""
    if isinstance(value, dict):
        return {"/".join(map(str, k)) if isinstance(k, tuple) else k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value


def _write_record(out: Path, argv, scale: Scale, args, run_seconds: float, commands) -> None:
    """``reproduction.md``: the command, the scale, this sitting's wall time, the commit; appended per
    sitting."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent).stdout.strip() or "unknown"
    except OSError:
        commit = "unknown"
    record = out / "reproduction.md"
    if not record.exists():
        record.write_text(f"# Reproduction at scale {args.scale}\n\n"
                          f"Scale: `{json.dumps(_jsonable(scale.__dict__))}`\n\n"
                          "Multirun commands:\n\n"
                          + "".join(f"    damac-train -m {shlex.join(c)}\n" for c in commands)
                          + "\nSittings (each one a run of the command below; finished runs are "
                            "skipped):\n\n")
    with record.open("a") as f:
        what = "analysis only" if args.analyse_only else f"runs {run_seconds / 60:.1f} min wall"
        f.write(f"- `python benchmarks/reproduce.py {shlex.join(argv)}` at commit {commit}, "
                f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {what}\n")


if __name__ == "__main__":
    main()
