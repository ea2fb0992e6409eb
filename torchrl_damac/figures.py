"""``damac-figures``: the one command that draws the package's figures, one subcommand per kind.

* ``layout``: the scenario layouts (the paper's Fig. 1), ``DIR/scenarios.png``
  (:func:`torchrl_damac.envs.figures.write_layouts`);
* ``lambda``: the lambda field of one goal and a suggested path, ``DIR/lambda_<scenario>.png``
  (:func:`torchrl_damac.domain.figures.write_lambda_figures`);
* ``run``: a training run's ``reward_curve.png``, ``heatmaps.png`` and ``rollout.gif``, redrawn in its
  directory from its files (:func:`torchrl_damac.train.figures.redraw`).

Also ``python -m torchrl_damac.figures``. A bad argument is one line on stderr, naming the value and what
is allowed, and exit status 2. The drawing modules are imported only by the subcommand that needs them.
"""
from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["build_parser", "main"]

PROG = "damac-figures"
EXAMPLES = """examples:
  damac-figures layout --out docs/img
  damac-figures lambda --out /tmp/figs --scenarios bottleneck --resolution 0.125
  damac-figures run outputs/bottleneck/damac_beta1.0/seed0/<date>"""
LAYOUT = ("Draw walls, spawn areas (filled), goal areas (hatched) and one sampled episode start of each "
          "scenario, side by side, into DIR/scenarios.png.")
LAMBDA = ("Draw lambda for one goal over each scenario's map, with the walls and the suggested shortest path "
          "from a start (the spawn area's top-left corner) to that goal (the goal area's bottom-right), into "
          "DIR/lambda_<scenario>.png; the path is also printed.")
RUN = ("Redraw reward_curve.png, heatmaps.png and rollout.gif (a greedy episode of the policy in "
       "checkpoint.pt) in each run directory of damac-train, from its config.yaml and checkpoint.pt; "
       "training state is only read.")


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line (what is wrong, what is allowed), not the usage and a line."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _scenario(value: str):
    """A scenario name of :data:`~torchrl_damac.scenario.SCENARIOS`, or a map file's path (its Scenario)."""
    from .scenario import SCENARIOS, MapFileError, Scenario

    if value in SCENARIOS:
        return value
    if Path(value).suffix or "/" in value:  # meant as a map file
        try:
            return Scenario.from_file(value)
        except MapFileError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    known = ", ".join(sorted(SCENARIOS))
    raise argparse.ArgumentTypeError(f"unknown scenario {value!r}: choose from {known} or give a map file")


def _positive(value: str) -> float:
    """A number > 0 (the grid's cell side)."""
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not number > 0:
        raise argparse.ArgumentTypeError(f"{value!r} is not allowed: a positive number")
    return number


def _run_dir(value: str) -> Path:
    from .train.figures import check_run_dir

    try:
        return check_run_dir(value)
    except FileNotFoundError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _layout(args) -> None:
    from .envs.figures import write_layouts

    path = write_layouts(args.out, args.scenarios, seed=args.seed)
    print(f"scenario layouts written to {path.resolve()}")


def _lambda(args) -> None:
    from .domain.figures import write_lambda_figures

    for path, description in write_lambda_figures(args.out, args.scenarios, resolution=args.resolution,
                                                   connectivity=args.connectivity):
        print(description)
        print(f"wrote {path.resolve()}")


def _run(args) -> None:
    from .train.figures import redraw

    for run_dir in args.run_dirs:
        print(f"figures written to {redraw(run_dir).resolve()}")


def _add_out_and_scenarios(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("docs/img"), metavar="DIR",
                        help="output folder (default: docs/img)")
    parser.add_argument("--scenarios", nargs="+", type=_scenario, default=None, metavar="SCENARIO",
                        help="scenario names or map files (default: every named map)")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``damac-figures``: subcommands ``layout``, ``lambda`` and ``run``."""
    parser = _Parser(prog=PROG, description="Draw the figures of torchrl_damac: the scenario layouts, the "
                     "lambda fields, or a training run's figures.", epilog=EXAMPLES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", title="subcommands", metavar="{layout,lambda,run}")

    layout = commands.add_parser("layout", description=LAYOUT,
                                 help="the scenario layouts (paper Fig. 1): DIR/scenarios.png")
    _add_out_and_scenarios(layout)
    layout.add_argument("--seed", type=int, default=0, help="seed of the sampled episode start (default: 0)")
    layout.set_defaults(handler=_layout)

    field = commands.add_parser("lambda", description=LAMBDA,
                                help="lambda and a suggested path: DIR/lambda_<scenario>.png")
    _add_out_and_scenarios(field)
    field.add_argument("--resolution", type=_positive, default=None,
                       help="grid cell side in world units (default: the map's cell)")
    field.add_argument("--connectivity", type=int, default=8, choices=(4, 8),
                       help="grid moves: 4 (sides) or 8 (sides and diagonals; default)")
    field.set_defaults(handler=_lambda)

    run = commands.add_parser("run", description=RUN,
                              help="redraw a run's curve, heatmaps and GIF in RUN_DIR")
    run.add_argument("run_dirs", nargs="+", type=_run_dir, metavar="RUN_DIR", help="run directories")
    run.set_defaults(handler=_run)
    return parser


def main(argv=None) -> None:
    """Parse ``argv`` (default: the command line) and draw. Returns nothing: a console script exits with
    what its function returns, so a returned value would be a nonzero exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.error("choose what to draw: layout, lambda or run")
    args.handler(args)


if __name__ == "__main__":
    main()
