"""The ``newtonapf`` command: plan a scene, or reproduce the paper's results.

Exit codes: 0 success (``plan``: the goal was reached), 1 ``plan`` did not reach the goal,
2 bad input (one line on stderr: ``newtonapf: error: <message>``). Any other exception is a
bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from newtonapf import __version__
from newtonapf.errors import NewtonAPFError
from newtonapf.scene import load_scene
from newtonapf.solver import solve
from newtonapf.solver.policies import METHODS, POLICIES
from newtonapf.summary import summarize, write_trajectory_csv

PROG = "newtonapf"


class CommandError(Exception):
    """Bad arguments, or a missing optional module; printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that reports usage errors on one line instead of exiting."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage block and exiting."""
        raise CommandError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=_Parser
    )

    plan = sub.add_parser("plan", help="solve one scene file", description="Solve a scene.")
    plan.add_argument("scene", type=Path, help="scene file (.toml)")
    plan.add_argument("--method", choices=METHODS, help="override solver.method")
    plan.add_argument("--step", choices=POLICIES, help="override solver.step")
    plan.add_argument("--max-iterations", type=int, metavar="N",
                      help="override solver.max_iterations")
    plan.add_argument("--out", type=Path, metavar="TRAJ.csv",
                      help="write the joint trajectory as CSV")
    plan.add_argument("--json", type=Path, metavar="SUMMARY.json",
                      help="write the run summary as JSON")
    plan.add_argument("--plot", type=Path, metavar="DIR", help="write figures to DIR")

    rep = sub.add_parser(
        "reproduce", help="rerun the paper's tests",
        description="Rerun the paper's tests and write tables and figures.",
    )
    rep.add_argument("--out", type=Path, default=Path("reproduction"), metavar="DIR",
                     help="output folder (default: reproduction)")
    rep.add_argument("--quick", action="store_true", help="a short run, for a smoke test")
    return parser


def _optional(module: str, attr: str, what: str) -> Any:
    """A function of a module that may not exist yet; a CommandError when it does not."""
    try:
        found = getattr(importlib.import_module(module), attr, None)
    except ImportError as e:
        raise CommandError(f"{what} needs {module}, which cannot be imported ({e})") from None
    if found is None:
        raise CommandError(f"{what} needs {module}.{attr}, which does not exist")
    return found


def _print_summary(name: str, summary: dict[str, Any]) -> None:
    def fmt(v: float | None, unit: str, scale: float = 1.0) -> str:
        return "n/a" if v is None else f"{v * scale:.4g} {unit}"

    state = "converged" if summary["converged"] else "did not converge"
    print(f"{name}: {state} ({summary['reason']}) after {summary['iterations']} iterations")
    print(f"  final error     {fmt(summary['final_error'], 'm')}")
    if summary.get("final_orientation_error") is not None:
        print(f"  orientation     {fmt(summary['final_orientation_error'], 'rad')}")
    print(f"  min clearance   {fmt(summary['min_clearance'], 'm')}")
    if summary.get("joint_limit_margin") is not None:
        print(f"  joint margin    {fmt(summary['joint_limit_margin'], 'rad')}")
    print(f"  time/iteration  {fmt(summary['seconds_per_iteration'], 'ms', 1e3)}")


def cmd_plan(args: argparse.Namespace) -> int:
    """Load, override, solve, report; 0 when the goal was reached, else 1."""
    # Fail before the solve, not after it, when plotting is unavailable.
    plot_run = _optional("newtonapf.plotting", "plot_run", "--plot") if args.plot else None
    scene = load_scene(args.scene)
    overrides = {}
    if args.max_iterations is not None:
        overrides["max_iterations"] = args.max_iterations
    scene = scene.with_overrides(method=args.method, step=args.step, **overrides)
    result = solve(scene.problem, scene.q0, scene.settings)
    summary = summarize(result, scene.problem, scene.settings)
    if args.out is not None:
        write_trajectory_csv(args.out, result)
    if args.json is not None:
        doc = {"scene": scene.name, "path": str(args.scene), **summary}
        args.json.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    if plot_run is not None:
        plot_run(scene, result, args.plot)
    _print_summary(scene.name, summary)
    return 0 if result.converged else 1


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Hand over to :func:`newtonapf.reproduce.run`; its int result, if any, is the code."""
    run = _optional("newtonapf.reproduce", "run", "reproduce")

    def progress(*parts: Any) -> None:
        print(" ".join(str(p) for p in parts), file=sys.stderr, flush=True)

    out = run(args.out, args.quick, progress)
    return out if isinstance(out, int) and not isinstance(out, bool) else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Args:
        argv: Arguments without the program name; ``sys.argv[1:]`` when None.
    """
    try:
        args = build_parser().parse_args(argv)
        if args.command == "plan":
            return cmd_plan(args)
        return cmd_reproduce(args)
    except (NewtonAPFError, CommandError) as e:
        message = str(e)
    except OSError as e:  # Writing an output file, or a plugin reading one.
        where = f"{e.filename}: " if e.filename else ""
        message = f"{where}{e.strerror or e}"
    print(f"{PROG}: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
