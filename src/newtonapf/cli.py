"""The ``newtonapf`` command: plan, simulate, view, reproduce the paper, or run a benchmark suite.

Exit codes: 0 success (``plan``: the goal was reached; ``simulate``: reached with no
violation), 1 not (including a run that ended in a numerical failure), 2 bad input (one
line on stderr: ``newtonapf: error: <message>``), 130 interrupted by Ctrl-C (SIGINT),
143 by SIGTERM. An interrupted ``plan`` or ``simulate`` still writes its partial
trajectory and summary (``reason = "interrupted"``). Any other exception is a bug and
keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import signal
import sys
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

import numpy as np

from newtonapf import __version__
from newtonapf.errors import NewtonAPFError
from newtonapf.interrupts import is_interrupt
from newtonapf.planning.choices import FALLBACKS
from newtonapf.problem import Problem
from newtonapf.progress import TerminalProgress, wants_progress
from newtonapf.scene import Scene, load_scene
from newtonapf.solver import newton_step, solve
from newtonapf.solver.policies import METHODS, POLICIES
from newtonapf.solver.run import PlanResult, SolverSettings, default_damping
from newtonapf.summary import summarize, write_trajectory_csv
from newtonapf.trajectory.formats import FORMATS
from newtonapf.trajectory.retime import PATH_TOLERANCE

PROG = "newtonapf"

EXIT_SIGINT = 128 + signal.SIGINT
"""Exit code of a run ended by Ctrl-C (130)."""

EXIT_SIGTERM = 128 + signal.SIGTERM
"""Exit code of a run ended by SIGTERM (143)."""

SLOW_RUN = 60.0
"""Estimated run time [s] beyond which ``plan`` says so before solving."""

SLOW_ITERATION = 1.0
"""Estimated time of one iteration [s] beyond which ``plan`` says so before solving."""

TIMINGS = ("toppra", "none")
"""``plan --timing``: time-optimal along the verified path, or the bare iterates."""

PHYSICS = ("none", "mujoco")
"""``simulate --physics``: the kinematic loop, or the arm in MuJoCo."""


class CommandError(Exception):
    """Bad arguments, or a missing optional module; printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that reports usage errors on one line instead of exiting."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage block and exiting."""
        raise CommandError(f"{message} (see '{self.prog} --help')")


def _add_progress_flags(parser: argparse.ArgumentParser) -> None:
    shown = parser.add_mutually_exclusive_group()
    shown.add_argument("--progress", action="store_true",
                       help="show progress on stderr even when it is not a terminal")
    shown.add_argument("--quiet", action="store_true",
                       help="no progress and no notes on stderr (errors still show)")


def plain(text: str) -> str:
    """``text`` for the terminal: reST literals and roles (:class:`X`) lose their markup."""
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text)
    return re.sub(r"``([^`]*)``", r"\1", text)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog=PROG, description=plain(__doc__.splitlines()[0]))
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
    plan.add_argument("--fallback", choices=FALLBACKS,
                      help="override solver.fallback: plan globally with OMPL when the "
                           "field stalls ('ompl', needs newtonapf[planning])")
    plan.add_argument("--out", type=Path, metavar="TRAJ.csv",
                      help="write the trajectory: t,q1..qN,qd1..qdN,qdd1..qddN every "
                           "1/control.rate s, timed along the verified path (see --timing)")
    plan.add_argument("--timing", choices=TIMINGS,
                      help="how --out is timed: toppra (default; time-optimal under the joint "
                           "velocity and acceleration limits) or none (the iterates, "
                           "iteration,q1..qN, no time)")
    plan.add_argument("--format", choices=FORMATS,
                      help="--out as csv (default) or joint_trajectory (JSON with the fields "
                           "of ROS trajectory_msgs/JointTrajectory)")
    plan.add_argument("--path-tolerance", type=float, metavar="RAD",
                      help="largest distance of the timed --out from the verified path, in "
                           f"joint space (default: {PATH_TOLERANCE:g} rad)")
    plan.add_argument("--json", type=Path, metavar="SUMMARY.json",
                      help="write the run summary as JSON")
    plan.add_argument("--plot", type=Path, metavar="DIR", help="write figures to DIR")
    _add_progress_flags(plan)

    sim = sub.add_parser(
        "simulate", help="run the real-time controller in simulated time",
        description="Step the controller in simulated time; obstacles move by the scene.",
    )
    sim.add_argument("scene", type=Path, help="scene file (.toml)")
    sim.add_argument("--rate", type=float, metavar="HZ", help="override control.rate")
    sim.add_argument("--duration", type=float, metavar="S", help="override control.duration")
    sim.add_argument("--max-joint-velocity", type=float, metavar="V",
                     help="override control.max_joint_velocity [rad/s]")
    sim.add_argument("--hold", action="store_true", default=None,
                     help="keep running after the goal, holding it (control.hold)")
    sim.add_argument("--method", choices=METHODS, help="override solver.method")
    sim.add_argument("--physics", choices=PHYSICS, default="none",
                     help="none: the arm is where the command puts it (default); mujoco: "
                          "the arm's dynamics and contacts in MuJoCo (extra 'physics')")
    sim.add_argument("--fallback", choices=FALLBACKS,
                     help="override solver.fallback (the controller's global fallback)")
    sim.add_argument("--out", type=Path, metavar="TRAJ.csv",
                     help="write the commands t,q1..qN,qd1..qdN,qdd1..qddN, one row per "
                     "tick, as CSV")
    sim.add_argument("--json", type=Path, metavar="SUMMARY.json",
                     help="write the run summary as JSON")
    _add_progress_flags(sim)

    view = sub.add_parser(
        "view", help="an interactive 3-D view of a scene in the browser",
        description="Serve a live, draggable 3-D view of a scene (or replay a trajectory) "
                    "to a web browser.",
    )
    view.add_argument("scene", type=Path, help="scene file (.toml)")
    view.add_argument("--port", type=int, default=8080, help="port to serve on (default: 8080)")
    view.add_argument("--host", default="127.0.0.1",
                      help="address to serve on (default: 127.0.0.1, this machine only)")
    view.add_argument("--trajectory", type=Path, metavar="TRAJ.csv",
                      help="replay a 'plan --out' or 'simulate --out' CSV instead of running live")
    view.add_argument("--fps", type=float, default=30.0,
                      help="rows per second of a plan CSV, and screen updates (default: 30)")
    view.add_argument("--screenshot", type=Path, metavar="OUT.png",
                      help="render the page in headless chromium, write a PNG and exit")

    rep = sub.add_parser(
        "reproduce", help="rerun the paper's tests",
        description="Rerun the paper's tests and write tables and figures.",
    )
    rep.add_argument("--out", type=Path, default=Path("reproduction"), metavar="DIR",
                     help="output folder (default: reproduction)")
    rep.add_argument("--quick", action="store_true", help="a short run, for a smoke test")
    _add_progress_flags(rep)

    bench = sub.add_parser(
        "bench", help="run a benchmark suite, serially or on a Dask cluster",
        description="Draw a suite's seeded scenes, run every variant on each (on a loopback "
                    "Dask LocalCluster, an existing scheduler, or serially), and write "
                    "runs.parquet, summary.md and plots. Rerunning with the same --out resumes.",
    )
    bench.add_argument("suite", type=Path,
                       help="suite file (.toml), e.g. suites/planar_random.toml")
    bench.add_argument("--scheduler", metavar="ADDRESS",
                       help="use a running Dask scheduler, e.g. tcp://host:8786")
    bench.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the local cluster (default: the core count); "
                            "1 runs serially in this process, without Dask")
    bench.add_argument("--out", type=Path, metavar="DIR",
                       help="output folder (default: bench-out/<suite name>)")
    bench.add_argument("--limit", type=int, metavar="K",
                       help="keep the first K scenes, with all their variants")
    _add_progress_flags(bench)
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


class _Signals:
    """While active, SIGTERM raises KeyboardInterrupt like Ctrl-C; remembers which came.

    The solver ends a run cleanly on KeyboardInterrupt, so both signals end it the same
    way; the exit code then tells them apart.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._saved: dict[int, Any] = {}

    def __enter__(self) -> _Signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._saved[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave the handlers alone
                break
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._saved.items():
            signal.signal(sig, old)
        self._saved.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received = signum
        raise KeyboardInterrupt

    @property
    def exit_code(self) -> int:
        """130 for SIGINT (or an interrupt that came another way), 143 for SIGTERM."""
        return EXIT_SIGTERM if self.received == signal.SIGTERM else EXIT_SIGINT

    @property
    def name(self) -> str:
        """``SIGTERM`` or ``SIGINT``, for the one line an interrupt prints."""
        return "SIGTERM" if self.received == signal.SIGTERM else "SIGINT"


@contextmanager
def _quiet_numerics() -> Iterator[None]:
    """NumPy's floating-point warnings never reach the terminal.

    Non-finite values are the solver's to detect (it ends the run as
    ``numerical_error``); a RuntimeWarning on top of that only adds noise.
    """
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", module=r"numpy(\.|$)")
        yield


def _check_output_file(flag: str, path: Path) -> None:
    """Refuse, before solving, an output file that cannot be written."""
    if path.is_dir():
        raise CommandError(f"{flag} {path}: is a directory, expected a file name")
    folder = path.parent
    if not folder.is_dir():
        raise CommandError(f"{flag} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CommandError(f"{flag} {path}: permission denied")


def _check_output_dir(flag: str, path: Path) -> None:
    """Refuse, before solving, an output folder that cannot be made or written."""
    if path.exists() and not path.is_dir():
        raise CommandError(f"{flag} {path}: exists and is not a directory")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise CommandError(f"{flag} {path}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CommandError(f"{flag} {path}: permission denied")


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse bad ``--out``, ``--json`` and ``--plot`` paths before anything is solved."""
    files = [(flag, p) for flag, p in (("--out", args.out), ("--json", args.json)) if p]
    for flag, p in files:
        _check_output_file(flag, p)
    if len(files) == 2 and files[0][1].resolve() == files[1][1].resolve():
        raise CommandError(f"--out and --json name the same file {files[0][1]}")
    if args.plot is not None:
        _check_output_dir("--plot", args.plot)


def estimate_iteration(
    problem: Problem, q0: np.ndarray, settings: SolverSettings
) -> tuple[int, float] | None:
    """Active pairs at the start, and the time of one iteration there [s].

    One iteration is timed as ``Problem.evaluate`` + ``Problem.model`` + the Newton solve
    (the model without H for gradient methods); the continuous collision check is left
    out, so this is a lower bound. A slow first call (compiling, caches) is timed again.

    Returns:
        (active obstacle + self pairs, seconds per iteration), or None when the model
        cannot be evaluated there (the solver then reports the failure itself).
    """
    newton = settings.method == "newton"
    damping = settings.damping or default_damping(settings.step)

    def once() -> tuple[int, float]:
        t0 = time.perf_counter()
        ev = problem.evaluate(q0)
        model = problem.model(ev, hessian=newton)
        if newton:
            newton_step(model, damping)
        return len(ev.prox.obstacle) + len(ev.prox.self_contacts), time.perf_counter() - t0

    try:
        pairs, seconds = once()
        if seconds > SLOW_ITERATION or seconds * settings.max_iterations > SLOW_RUN:
            seconds = min(seconds, once()[1])
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return None
    return pairs, seconds


def _print_summary(name: str, summary: dict[str, Any]) -> None:
    def fmt(v: float | None, unit: str, scale: float = 1.0) -> str:
        return "n/a" if v is None else f"{v * scale:.4g} {unit}"

    state = "converged" if summary["converged"] else "did not converge"
    print(f"{name}: {state} ({summary['reason']}) after {summary['iterations']} iterations")
    if summary.get("stall_cause") is not None:
        where = f" ({summary['stall_obstacle']})" if summary.get("stall_obstacle") else ""
        print(f"  stalled by      {summary['stall_cause']}{where}")
    print(f"  final error     {fmt(summary['final_error'], 'm')}")
    if summary.get("final_orientation_error") is not None:
        print(f"  orientation     {fmt(summary['final_orientation_error'], 'rad')}")
    pair = summary.get("min_clearance_pair")
    at = f" ({pair}, iteration {summary['min_clearance_iteration']})" if pair else ""
    print(f"  min clearance   {fmt(summary['min_clearance'], 'm')}{at}")
    if summary.get("joint_limit_margin") is not None:
        print(f"  joint margin    {fmt(summary['joint_limit_margin'], 'rad')}")
    print(f"  time/iteration  {fmt(summary['seconds_per_iteration'], 'ms', 1e3)}")
    if summary.get("fallback_used"):
        p = summary["parameters"]
        found = summary.get("global_path_length")
        path = f"a {found:.4g} rad path" if found is not None else "no path"
        print(f"  global fallback {p['global_planner']}: {path} in "
              f"{fmt(summary['global_planning_time'], 's')}")


def _duration(seconds: float) -> str:
    """A wall time for people: ``12 ms``, ``3.4 s``, ``12 min``, ``5.6 h``."""
    if seconds < 1.0:
        return f"{seconds * 1e3:.2g} ms"
    if seconds < 120.0:
        return f"{seconds:.2g} s"
    if seconds < 7200.0:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.3g} h"


def _note(args: argparse.Namespace, text: str) -> None:
    """One line on stderr, unless ``--quiet``."""
    if not args.quiet:
        print(f"{PROG}: {text}", file=sys.stderr, flush=True)


def check_trajectory_flags(args: argparse.Namespace) -> None:
    """Refuse, before solving, ``--timing``, ``--format`` and ``--path-tolerance`` misused."""
    tol = args.path_tolerance
    given = [(f, v) for f, v in (("--timing", args.timing), ("--format", args.format),
                                 ("--path-tolerance", tol)) if v is not None]
    if given and args.out is None:
        raise CommandError(f"{given[0][0]} {given[0][1]}: needs --out")
    if tol is not None and not (np.isfinite(tol) and tol > 0):
        raise CommandError(f"--path-tolerance: must be a finite number > 0 [rad], got {tol}")
    if args.timing == "none":
        if args.format == "joint_trajectory":
            raise CommandError("--format joint_trajectory: needs a timed trajectory, "
                               "not --timing none (choose --timing toppra or --format csv)")
        if tol is not None:
            raise CommandError("--path-tolerance: needs a timed trajectory, not --timing none")


def write_plan_trajectory(args: argparse.Namespace, scene: Scene, result: PlanResult) -> None:
    """Write ``--out``: the iterates (``--timing none``) or the timed trajectory."""
    if args.timing == "none":
        write_trajectory_csv(args.out, result)
        return
    from newtonapf.trajectory import joint_names, scene_trajectory, write_trajectory

    traj = scene_trajectory(scene, result.q, args.path_tolerance or PATH_TOLERANCE)
    write_trajectory(args.out, traj, joint_names(scene.problem.robot), args.format or "csv")
    _note(args, f"{args.out}: {traj.t.size} samples every {traj.dt * 1e3:.4g} ms, "
                f"{traj.duration:.4g} s, within {traj.deviation:.2g} rad of the verified path")


def cmd_plan(args: argparse.Namespace, signals: _Signals) -> int:
    """Check outputs, load, override, solve, report.

    Returns:
        0 when the goal was reached, 1 when not, 130/143 when interrupted.
    """
    check_outputs(args)
    check_trajectory_flags(args)
    # Fail before the solve, not after it, when plotting is unavailable.
    plot_run = _optional("newtonapf.plotting", "plot_run", "--plot") if args.plot else None
    scene = load_scene(args.scene)
    overrides = {}
    if args.max_iterations is not None:
        overrides["max_iterations"] = args.max_iterations
    if args.fallback is not None:
        overrides["fallback"] = args.fallback
    scene = scene.with_overrides(method=args.method, step=args.step, **overrides)
    problem, settings = scene.problem, scene.settings
    problem.check_start(scene.q0)
    estimate = estimate_iteration(problem, scene.q0, settings)
    if estimate is not None:
        pairs, seconds = estimate
        total = seconds * settings.max_iterations
        if seconds > SLOW_ITERATION or total > SLOW_RUN:
            _note(args, f"{pairs} active pairs at the start, about {_duration(seconds)} per "
                        f"iteration: up to {_duration(total)} for {settings.max_iterations} "
                        "iterations (Ctrl-C stops and keeps the run so far)")
    shown = wants_progress(args.progress, args.quiet)
    with TerminalProgress(shown, settings.max_iterations, scene.name) as progress:
        result = solve(problem, scene.q0, settings, progress if shown else None)
    summary = summarize(result, problem, settings)
    if args.out is not None:
        write_plan_trajectory(args, scene, result)
    if args.json is not None:
        doc = {"scene": scene.name, "path": str(args.scene), **summary}
        args.json.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    if plot_run is not None and result.reason != "interrupted":
        plot_run(scene, result, args.plot)
    _print_summary(scene.name, summary)
    if result.reason == "interrupted":
        return signals.exit_code
    return 0 if result.converged else 1


def _print_simulation(name: str, s: dict[str, Any]) -> None:
    def fmt(v: float | None, unit: str, scale: float = 1.0) -> str:
        return "n/a" if v is None else f"{v * scale:.4g} {unit}"

    if s["converged"]:
        state = "ended at the goal"
    elif s.get("time_to_goal") is not None:
        state = "reached the goal but did not end there"
    else:
        state = "did not reach the goal"
    print(f"{name}: {state} ({s['reason']}) after {s['ticks']} ticks at {s['rate']:g} Hz")
    print(f"  time to goal    {fmt(s['time_to_goal'], 's')}")
    print(f"  final error     {fmt(s['final_error'], 'm')}")
    if s.get("final_orientation_error") is not None:
        print(f"  orientation     {fmt(s['final_orientation_error'], 'rad')}")
    print(f"  time at goal    {fmt(s['time_at_goal'], 's')}")
    print(f"  min clearance   {fmt(s['min_clearance'], 'm')}")
    print(f"  violations      {s['violations']}, recoveries {s['recoveries']}, safe stops "
          f"{s['safe_stops']}, evasions {s['evasions']}, infeasible ticks "
          f"{s['infeasible_ticks']}")
    lim = s["limits"]
    over = sum(a > b * 1.01 for key, peak in (("acceleration", "peak_joint_acceleration"),
                                               ("jerk", "peak_joint_jerk"))
               for a, b in zip(s[peak], lim[key], strict=True))
    print(f"  peak accel      {max(s['peak_joint_acceleration'], default=0.0):.4g} rad/s^2, "
          f"peak jerk {max(s['peak_joint_jerk'], default=0.0):.4g} rad/s^3, joints over a "
          f"limit {over}, most reversals {max(s['velocity_reversals'], default=0)}")
    lat = s["latency_us"]
    print(f"  latency         p50 {fmt(lat['p50'], 'us')}, p99 {fmt(lat['p99'], 'us')}, "
          f"deadline misses {s['deadline_misses']}")
    if "contacts" in s:
        print(f"  physics         contacts {s['contacts']} ticks, "
              f"tracking error {fmt(s.get('tracking_error'), 'rad')}")
    if s.get("fallback_used"):
        print(f"  global fallback route {fmt(s['global_path_length'], 'rad')}, planning "
              f"{fmt(s['global_planning_time'], 's')}, replans {s['replans']}")


def cmd_simulate(args: argparse.Namespace, signals: _Signals) -> int:
    """Check outputs, load, step the controller in simulated time, report.

    Returns:
        0 when the goal was reached with no violation (and, with ``--physics mujoco``,
        no contact), 1 when not, 130/143 when interrupted.
    """
    from newtonapf.control.simulate import simulate, simulation_summary, write_simulation_csv

    args.plot = None
    check_outputs(args)
    for flag, v in (("--rate", args.rate), ("--duration", args.duration),
                    ("--max-joint-velocity", args.max_joint_velocity)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise CommandError(f"{flag}: must be a finite number > 0, got {v}")
    if args.physics == "mujoco":
        _needs("mujoco", "--physics mujoco", "physics")
    scene = load_scene(args.scene)
    if args.fallback is not None:
        scene = scene.with_overrides(fallback=args.fallback)
    control = scene.control
    rate = args.rate or control.rate
    duration = args.duration or control.duration
    hold = control.hold if args.hold is None else args.hold
    method = args.method or scene.settings.method
    problem = scene.problem
    controller = scene.controller(rate, args.max_joint_velocity, method)
    plant = None
    if args.physics == "mujoco":
        from newtonapf.control.physics import MujocoPlant

        plant = MujocoPlant(problem, rate)
    shown = wants_progress(args.progress, args.quiet)
    ticks = int(duration * rate)
    with TerminalProgress(shown, ticks, scene.name) as progress:
        result = simulate(
            problem, scene.q0, controller, motion=scene.motion, duration=duration, hold=hold,
            tolerance=scene.settings.tolerance,
            orientation_tolerance=scene.settings.orientation_tolerance,
            progress=progress if shown else None, plant=plant,
        )
    summary = simulation_summary(result)
    if args.out is not None:
        write_simulation_csv(args.out, result)
    if args.json is not None:
        doc = {"scene": scene.name, "path": str(args.scene), "method": method, **summary}
        args.json.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    _print_simulation(scene.name, summary)
    if result.reason == "interrupted":
        return signals.exit_code
    clean = result.violations == 0 and not summary.get("contacts")
    return 0 if result.converged and clean else 1


def cmd_reproduce(args: argparse.Namespace, signals: _Signals) -> int:
    """Hand over to :func:`newtonapf.reproduce.run`; its int result, if any, is the code.

    Its progress lines go through the terminal reporter. An interrupt that a run inside
    it absorbed (the solver ends a run cleanly on one) is raised again at its next
    progress line, so the whole command stops.
    """
    run = _optional("newtonapf.reproduce", "run", "reproduce")
    shown = wants_progress(args.progress, args.quiet)
    with TerminalProgress(shown) as progress:

        def say(*parts: Any) -> None:
            if signals.received is not None:
                raise KeyboardInterrupt
            progress.line(" ".join(str(p) for p in parts))

        out = run(args.out, args.quick, say)
    if signals.received is not None:
        raise KeyboardInterrupt
    if isinstance(out, dict):  # the results: printed like plan's summary, quick or not
        report = _optional("newtonapf.reproduce", "report_lines", "reproduce")
        print("\n".join(report(out, args.out, args.quick)), flush=True)
    return out if isinstance(out, int) and not isinstance(out, bool) else 0


def _needs(module: str, what: str, extra: str = "bench") -> None:
    """A CommandError naming the extra to install when ``module`` is missing."""
    try:
        importlib.import_module(module)
    except ImportError:
        raise CommandError(f"{what} needs {module}: pip install 'newtonapf[{extra}]'") from None


def cmd_bench(args: argparse.Namespace, signals: _Signals) -> int:
    """Run a suite with :func:`newtonapf.bench.sweep.run_suite`, showing its progress.

    Returns:
        0 when every run has a row (whatever the runs' outcomes), 130/143 when
        interrupted (the rows so far are kept: rerun to resume).
    """
    from newtonapf.bench.display import SweepProgress
    from newtonapf.bench.report import outcome_counts, outcome_text
    from newtonapf.bench.suite import load_suite
    from newtonapf.bench.sweep import run_suite

    for flag, v in (("--workers", args.workers), ("--limit", args.limit)):
        if v is not None and v < 1:
            raise CommandError(f"{flag}: must be an integer >= 1, got {v}")
    if args.scheduler is not None and args.workers is not None:
        raise CommandError("--workers: not with --scheduler (the cluster has its own workers)")
    _needs("pyarrow", "bench")
    if args.scheduler is not None or args.workers != 1:
        _needs("distributed", "bench on a cluster")
    suite = load_suite(args.suite)
    out = args.out if args.out is not None else Path("bench-out") / suite.name
    shown = wants_progress(args.progress, args.quiet)
    with SweepProgress(shown, suite.name) as progress:

        def start(todo: int, done: int, cluster: Any) -> None:
            if done:
                _note(args, f"resuming in {out}: {done} runs done, {todo} to run")
            if cluster is not None:
                where = args.scheduler or f"a local cluster of {cluster.n_workers} workers"
                _note(args, f"running on {where}; dashboard: {cluster.dashboard or 'none'}")
            progress.start(todo)

        result = run_suite(suite, out, workers=args.workers, scheduler=args.scheduler,
                           limit=args.limit, on_start=start, on_rows=progress.rows)
    counts = outcome_text(outcome_counts(result.rows))
    print(f"{suite.name}: {len(result.rows)} runs ({result.ran} run now): {counts}; wrote "
          f"{out / 'runs.parquet'} and {out / 'summary.md'}")
    return 0


def cmd_view(args: argparse.Namespace, signals: _Signals) -> int:
    """Hand over to :func:`newtonapf.viewer.app.run_view` (imported here: viser is optional).

    Returns:
        0 after ``--screenshot``; a served scene runs until interrupted (130/143).
    """
    run_view = _optional("newtonapf.viewer.app", "run_view", "view")
    return run_view(args.scene, host=args.host, port=args.port, trajectory=args.trajectory,
                    fps=args.fps, screenshot=args.screenshot)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Args:
        argv: Arguments without the program name; ``sys.argv[1:]`` when None.
    """
    with _Signals() as signals:
        try:
            with _quiet_numerics():
                args = build_parser().parse_args(argv)
                if args.command == "plan":
                    return cmd_plan(args, signals)
                if args.command == "simulate":
                    return cmd_simulate(args, signals)
                if args.command == "view":
                    return cmd_view(args, signals)
                if args.command == "bench":
                    return cmd_bench(args, signals)
                return cmd_reproduce(args, signals)
        except KeyboardInterrupt:
            print(f"{PROG}: interrupted ({signals.name})", file=sys.stderr)
            return signals.exit_code
        except SystemError as e:  # an interrupt inside numba's dispatcher comes wrapped
            if not is_interrupt(e):
                raise
            print(f"{PROG}: interrupted ({signals.name})", file=sys.stderr)
            return signals.exit_code
        except (NewtonAPFError, CommandError) as e:
            message = str(e)
        except OSError as e:  # Writing an output file, or a plugin reading one.
            where = f"{e.filename}: " if e.filename else ""
            message = f"{where}{e.strerror or e}"
    print(f"{PROG}: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
