"""Head-to-head of newtonapf's controller and roboticstoolbox's NEO on Panda scenes.

Usage (in the ``compare`` environment, which has roboticstoolbox):

    python benchmarks/compare_neo.py scenes/panda_crossing.toml [SCENE ...]
        [--rates 100 1000] [--duration S] [--hold] [--skip-newtonapf]
    python benchmarks/compare_neo.py --suite suites/dynamic_fast.toml \
        --out docs/bench/dynamic_fast/neo.parquet [--limit N] [--workers 2]
        [--variants corrected_static corrected]

**Suite mode** (``--suite``): NEO over a suite's drawn scenes (the Panda's; other robots
are skipped: NEO's model is roboticstoolbox's Panda), each variant at the scene's own
``control.rate``, ``duration``, ``hold`` and limits, judged at every tick exactly as
newtonapf's controller is judged: on newtonapf's capsule model with the scene's spheres
moved to the tick's time, obstacle and self pairs, each less its own ``rho0``
(``Problem.evaluate(q).clearance``; a tick at or below 0 is a violation; the run's
minimum re-measured exactly as ``newtonapf.control.simulate`` does). It writes one row
per (scene, variant) with the bench's column names (``scene``, ``variant``, ``label``,
``scene.*``, ``status``, ``violations``, ``min_clearance``, ``final_error``,
``final_orientation_error``, ``time_to_goal``, ``infeasible_ticks``: the ticks whose QP
had no solution, ...), the rows :mod:`newtonapf.bench.bands` reads beside the
controller's, plus ``sphere_violations`` and ``min_sphere_clearance``: the same over the
link/sphere pairs alone (NEO's dampers do not look at self pairs).

For each scene file and each rate, it runs NEO as shipped, NEO with corrected dampers
(``neo_baseline.py``) and newtonapf's ``newtonapf.control.Controller`` with
``method="newton"``, from the same start to the same goal pose with the same joint
velocity limits, stepped headless in simulated time (``q += qdot / rate``). Every
trajectory is judged twice at every tick, with the spheres moved to that tick's time:

- on newtonapf's capsule model of the Panda (``Problem.evaluate(q).clearance`` of a
  problem with ``rho0 = 0``, so its pairs are surface distances);
- on roboticstoolbox's own collision shapes (cylinders and spheres of every link and
  the hand), by coal's signed distance.

It prints one markdown table per scene: reached, time to goal, both minimum distances
(negative = penetration), ticks without a command (QP failure for NEO) and the compute
per tick, p50 and p99, with the machine and versions.

The scene is read here with tomllib for NEO's side: ``robot`` (``model = "panda"``,
``q0``), ``goal`` (``position`` and ``orientation`` wxyz: NEO's servo needs a pose;
``tolerance``, ``orientation_tolerance``), sphere ``obstacles`` with ``center``,
``radius`` and either ``velocity = [vx, vy, vz]`` or ``path = [[t, x, y, z], ...]``
(``loop``), and ``[control]`` (``duration``, ``max_joint_velocity``,
``max_joint_acceleration``, ``hold``; ``rate`` is replaced by ``--rates``). Keys it does
not need (``field``, ``solver``, ``name``) are left to newtonapf's own loader.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neo_baseline import (  # noqa: E402
    VARIANTS,
    MovingSphere,
    Scenario,
    goal_errors,
    run_neo,
)

from newtonapf.errors import InputError, UnknownNameError  # noqa: E402
from newtonapf.fields.orientation import quaternion_to_matrix  # noqa: E402

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


PANDA_QDLIM = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
"""(7,) the Panda URDF's joint speed limits [rad/s], the default of both controllers."""

OBSTACLE_KEYS = ("type", "center", "radius", "velocity", "path", "loop")
CONTROL_KEYS = ("rate", "duration", "max_joint_velocity", "max_joint_acceleration", "hold")
GOAL_FRAME = "panda_hand_tcp"


# ---------------------------------------------------------------------------------------
# The scene, NEO's side.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneSpec:
    """What both controllers are given, read from one scene file.

    Attributes:
        name: Display name.
        path: The file.
        q0: (7,) start [rad].
        T_world_goal: (4, 4) goal pose of ``panda_hand_tcp``.
        tolerance: Position tolerance [m].
        orientation_tolerance: Rotation-angle tolerance [rad].
        spheres: The obstacles.
        duration: Simulated time limit [s].
        max_joint_velocity: (7,) [rad/s].
        max_joint_acceleration: (7,) [rad/s^2] or None.
        hold: Run the whole duration.
    """

    name: str
    path: Path
    q0: np.ndarray
    T_world_goal: np.ndarray
    tolerance: float
    orientation_tolerance: float
    spheres: tuple[MovingSphere, ...]
    duration: float
    max_joint_velocity: np.ndarray
    max_joint_acceleration: np.ndarray | None
    hold: bool

    def scenario(self, rate: float) -> Scenario:
        """The scenario of ``neo_baseline`` at ``rate`` [Hz]."""
        return Scenario(
            q0=self.q0, T_world_goal=self.T_world_goal, spheres=self.spheres, rate=rate,
            duration=self.duration, max_joint_velocity=self.max_joint_velocity,
            max_joint_acceleration=self.max_joint_acceleration, tolerance=self.tolerance,
            orientation_tolerance=self.orientation_tolerance, hold=self.hold,
        )


def _number(v: Any, key: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(key, "must be a finite number")
    if positive and v <= 0:
        raise InputError(key, "must be > 0")
    return float(v)


def _vector(v: Any, key: str, n: int) -> np.ndarray:
    if not isinstance(v, list) or len(v) != n:
        raise InputError(key, f"must be an array of {n} numbers")
    return np.array([_number(x, f"{key}[{i}]") for i, x in enumerate(v)])


def _per_joint(v: Any, key: str) -> np.ndarray:
    """A positive number or 7 of them."""
    if isinstance(v, list):
        out = _vector(v, key, 7)
        if np.any(out <= 0):
            raise InputError(key, "must be > 0")
        return out
    return np.full(7, _number(v, key, positive=True))


def _check_keys(t: Mapping[str, Any], key: str, allowed: Sequence[str]) -> None:
    for k in t:
        if k not in allowed:
            raise UnknownNameError(f"{key}.{k}", k, allowed)


def _path(v: Any, key: str, loop: bool) -> np.ndarray:
    if not isinstance(v, list) or len(v) < 2:
        raise InputError(key, "must be an array of at least 2 waypoints [t, x, y, z]")
    p = np.array([_vector(w, f"{key}[{i}]", 4) for i, w in enumerate(v)])
    if p[0, 0] != 0.0:
        raise InputError(f"{key}[0]", "the first waypoint's time must be 0")
    if np.any(np.diff(p[:, 0]) <= 0):
        raise InputError(key, "waypoint times must strictly increase")
    if loop and not np.array_equal(p[0, 1:], p[-1, 1:]):
        raise InputError(key, "with loop = true the last waypoint must equal the first")
    return p


def _sphere(t: Any, i: int) -> MovingSphere:
    key = f"obstacles[{i}]"
    if not isinstance(t, dict):
        raise InputError(key, "must be a table")
    _check_keys(t, key, OBSTACLE_KEYS)
    kind = t.get("type", "sphere")
    if kind != "sphere":
        raise InputError(f"{key}.type", f"NEO's side takes spheres only, not {kind!r}")
    if "velocity" in t and "path" in t:
        raise InputError(key, "give either velocity or path, not both")
    loop = t.get("loop", False)
    if not isinstance(loop, bool):
        raise InputError(f"{key}.loop", "must be true or false")
    if loop and "path" not in t:
        raise InputError(f"{key}.loop", "needs a path")
    radius = _number(t.get("radius", 0.0), f"{key}.radius")
    if radius < 0:
        raise InputError(f"{key}.radius", "must be >= 0")
    if "path" in t:
        path = _path(t["path"], f"{key}.path", loop)
        return MovingSphere(path[0, 1:].copy(), radius, path=path, loop=loop)
    if "center" not in t:
        raise InputError(f"{key}.center", "is required")
    center = _vector(t["center"], f"{key}.center", 3)
    vel = _vector(t["velocity"], f"{key}.velocity", 3) if "velocity" in t else None
    return MovingSphere(center, radius, velocity=vel)


def spec_from_dict(d: Mapping[str, Any], path: Path) -> SceneSpec:
    """Read the parts of a scene table that NEO's side needs.

    Raises:
        InputError: On a value NEO's side cannot run (one line naming the dotted key).
        UnknownNameError: On an unknown obstacle or control key.
    """
    from newtonapf.robots import home as robot_home

    robot = d.get("robot", {})
    if robot.get("type") != "urdf" or robot.get("model") != "panda":
        raise InputError("robot.model", "the NEO comparison runs the Panda only "
                         "(robot.type = 'urdf', robot.model = 'panda')")
    q0 = robot.get("q0", "home")
    q0 = robot_home("panda") if q0 == "home" else _vector(q0, "robot.q0", 7)
    goal = d.get("goal", {})
    if goal.get("frame", GOAL_FRAME) != GOAL_FRAME:
        raise InputError("goal.frame", f"the NEO comparison uses {GOAL_FRAME!r}")
    if "position" not in goal or "orientation" not in goal:
        raise InputError("goal.orientation", "NEO's servo needs a pose: give position and "
                         "orientation (w, x, y, z)")
    t_goal = np.eye(4)
    t_goal[:3, 3] = _vector(goal["position"], "goal.position", 3)
    t_goal[:3, :3] = quaternion_to_matrix(goal["orientation"])
    control = d.get("control", {})
    _check_keys(control, "control", CONTROL_KEYS)
    hold = control.get("hold", False)
    if not isinstance(hold, bool):
        raise InputError("control.hold", "must be true or false")
    acc = control.get("max_joint_acceleration")
    spheres = tuple(_sphere(t, i) for i, t in enumerate(d.get("obstacles", [])))
    return SceneSpec(
        name=str(d.get("name", path.stem)),
        path=path,
        q0=q0,
        T_world_goal=t_goal,
        tolerance=_number(goal.get("tolerance", 0.01), "goal.tolerance", positive=True),
        orientation_tolerance=_number(goal.get("orientation_tolerance", 0.02),
                                      "goal.orientation_tolerance", positive=True),
        spheres=spheres,
        duration=_number(control.get("duration", 10.0), "control.duration", positive=True),
        max_joint_velocity=(PANDA_QDLIM.copy() if "max_joint_velocity" not in control
                            else _per_joint(control["max_joint_velocity"],
                                            "control.max_joint_velocity")),
        max_joint_acceleration=(None if acc is None
                                else _per_joint(acc, "control.max_joint_acceleration")),
        hold=hold,
    )


def read_spec(path: str | os.PathLike[str]) -> SceneSpec:
    """:func:`spec_from_dict` of a TOML file."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            d = tomllib.load(f)
    except OSError as e:
        raise InputError(str(p), f"cannot read the scene file ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(str(p), f"is not valid TOML ({e})") from None
    return spec_from_dict(d, p)


# ---------------------------------------------------------------------------------------
# Judging.
# ---------------------------------------------------------------------------------------


def judge_capsules(spec: SceneSpec, t: np.ndarray, q: np.ndarray) -> float:
    """Smallest surface distance on newtonapf's Panda capsules to the spheres [m].

    At every tick, a problem with the spheres moved to that tick's time, no fields and
    ``rho0 = 0``: its ``clearance.pairs`` are the link/sphere surface distances.
    """
    from newtonapf.fields import PositionAttraction
    from newtonapf.geometry.obstacles import Spheres
    from newtonapf.geometry.proximity import World
    from newtonapf.problem import Problem
    from newtonapf.robots import load_robot

    if not spec.spheres:
        return math.inf
    robot = load_robot("panda")
    radii = np.array([s.radius for s in spec.spheres])
    goal = PositionAttraction(spec.T_world_goal[:3, 3].copy())

    def problem_at(centers: np.ndarray) -> Problem:
        world = World(robot, [Spheres(centers, radii)], self_collision=False)
        return Problem(robot, world, goal, [], rho0=0.0)

    def centers_at(tk: float) -> np.ndarray:
        return np.array([s.center_at(tk) for s in spec.spheres])

    # Move the spheres in place when the world can (World.update); else rebuild per tick.
    shared = problem_at(centers_at(0.0))
    in_place = hasattr(shared.world, "update")
    best = math.inf
    for tk, qk in zip(t, q, strict=True):
        if in_place:
            shared.world.update(centers_at(float(tk)), np.zeros((len(radii), 3)))
            problem = shared
        else:
            problem = problem_at(centers_at(float(tk)))
        best = min(best, float(problem.evaluate(qk, value=False).clearance.pairs.min()))
    return best


def judge_rtb(spec: SceneSpec, t: np.ndarray, q: np.ndarray) -> float:
    """Smallest signed distance on roboticstoolbox's Panda shapes to the spheres [m]."""
    import roboticstoolbox as rtb
    import spatialmath as sm
    from neo_baseline import make_spheres, rtb_min_distance

    panda = rtb.models.Panda()
    obstacles = make_spheres(spec.spheres)
    best = math.inf
    for tk, qk in zip(t, q, strict=True):
        for s, obs in zip(spec.spheres, obstacles, strict=True):
            obs.T = sm.SE3(*s.center_at(float(tk))).A
        panda.q = qk
        panda._update_link_tf(qk)  # what Robot.closest_point does before measuring
        panda.update()
        best = min(best, rtb_min_distance(panda, obstacles))
    return best


# ---------------------------------------------------------------------------------------
# newtonapf's side.
# ---------------------------------------------------------------------------------------


@dataclass
class Row:
    """One line of the table."""

    method: str
    rate: float
    reached: bool | None = None
    time_to_goal: float | None = None
    min_capsules: float = math.nan
    min_rtb: float = math.nan
    no_command: int | None = None
    p50_us: float = math.nan
    p99_us: float = math.nan
    cpu_p50_us: float = math.nan
    note: str = ""


def move_obstacles(world: Any, centers: np.ndarray, velocities: np.ndarray) -> None:
    """Put the world's spheres at ``centers`` (M, 3) [m] moving at ``velocities`` [m/s].

    ``World.update(positions, velocities)`` moves every obstacle's reference point (a
    sphere's centre) in place between ticks (issue 7, item 1).
    """
    world.update(centers, velocities)


def run_newtonapf(spec: SceneSpec, rate: float) -> tuple[Row, np.ndarray, np.ndarray] | Row:
    """newtonapf's controller on the scene at ``rate``, or a row saying why not."""
    row = Row("newtonapf newton", rate)
    try:
        from newtonapf.control import Controller  # noqa: F401  (is it there yet?)
    except ImportError as e:
        row.note = f"newtonapf.control.Controller is not available yet ({e})"
        return row
    from newtonapf.scene import load_scene

    try:
        scene = load_scene(spec.path)
    except InputError as e:
        row.note = f"newtonapf cannot load the scene: {e}"
        return row
    return step_newtonapf(spec, scene.problem, rate)


def step_newtonapf(
    spec: SceneSpec, problem: Any, rate: float
) -> tuple[Row, np.ndarray, np.ndarray]:
    """Step ``newtonapf.control.Controller`` on ``problem``, moving its spheres by ``spec``.

    The loop is NEO's (:func:`neo_baseline.run_neo`): tick k at ``t = k / rate``, the
    spheres moved to t, the goal checked, then one command integrated for the tick. One
    tick of a throwaway controller runs first, untimed.
    """
    from newtonapf.control import Controller
    from newtonapf.robots import load_robot

    row = Row("newtonapf newton", rate)
    kwargs: dict[str, Any] = {"rate": rate, "max_joint_velocity": spec.max_joint_velocity,
                              "method": "newton"}
    if spec.max_joint_acceleration is not None:
        kwargs["max_joint_acceleration"] = spec.max_joint_acceleration
    # Warm-up on a throwaway controller (compiled kernels, caches): not a tick's compute.
    Controller(problem, **kwargs).step(np.asarray(spec.q0, float))
    ctrl = Controller(problem, **kwargs)
    robot = load_robot("panda")
    dt = 1.0 / rate
    n_ticks = int(round(spec.duration * rate))
    q = np.asarray(spec.q0, float).copy()
    ts, qs, lat, cpu = [0.0], [q.copy()], [], []
    time_to_goal = None
    no_cmd = 0
    for k in range(n_ticks + 1):
        tk = k * dt
        centers = np.array([s.center_at(tk) for s in spec.spheres]).reshape(-1, 3)
        vels = np.array([s.velocity_at(tk) for s in spec.spheres]).reshape(-1, 3)
        if spec.spheres:
            move_obstacles(problem.world, centers, vels)
        st = robot.state(q)
        t_tcp = np.eye(4)
        t_tcp[:3, :3], t_tcp[:3, 3] = st.R_world_ee, st.p_world_ee
        pos, ang = goal_errors(t_tcp, spec.T_world_goal)
        at_goal = pos < spec.tolerance and ang < spec.orientation_tolerance
        if at_goal and time_to_goal is None:
            time_to_goal = tk
        if (at_goal and not spec.hold) or k == n_ticks:
            break
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        qdot = ctrl.step(q)
        lat.append((time.perf_counter_ns() - t0) / 1e3)
        cpu.append((time.thread_time_ns() - c0) / 1e3)
        qdot = None if qdot is None else np.asarray(qdot, float)
        if qdot is None or not np.all(np.isfinite(qdot)):
            no_cmd += 1
            qdot = np.zeros(7)
        q = q + qdot * dt
        ts.append((k + 1) * dt)
        qs.append(q.copy())
    row.note = f"recoveries {ctrl.recoveries}"
    row.reached = time_to_goal is not None
    row.time_to_goal = time_to_goal
    row.no_command = no_cmd
    row.p50_us = float(np.percentile(lat, 50)) if lat else math.nan
    row.p99_us = float(np.percentile(lat, 99)) if lat else math.nan
    row.cpu_p50_us = float(np.percentile(cpu, 50)) if cpu else math.nan
    return row, np.array(ts), np.array(qs)


# ---------------------------------------------------------------------------------------
# The table.
# ---------------------------------------------------------------------------------------


def neo_rows(spec: SceneSpec, rate: float) -> list[Row]:
    """Both NEO variants at ``rate``, judged on both geometries."""
    rows = []
    for variant in VARIANTS:
        run = run_neo(spec.scenario(rate), variant)
        rows.append(Row(
            method=f"NEO {variant.replace('_', ' ')}", rate=rate, reached=run.reached,
            time_to_goal=run.time_to_goal, min_capsules=judge_capsules(spec, run.t, run.q),
            min_rtb=run.min_distance_rtb, no_command=run.no_command_ticks,
            p50_us=run.latency(50), p99_us=run.latency(99), cpu_p50_us=run.latency(50, cpu=True),
            note=(f"final error {run.final_error * 1e3:.1f} mm, "
                  f"{math.degrees(run.final_orientation_error):.2f} deg"),
        ))
    return rows


def _fmt(x: float | None, scale: float = 1.0, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x * scale:.{digits}f}"


def table(spec: SceneSpec, rows: Sequence[Row]) -> str:
    """The markdown table of one scene."""
    lines = [
        f"### {spec.name} (`{spec.path.name}`)",
        "",
        "| method | rate [Hz] | reached | time to goal [s] | min distance, capsules [mm] "
        "| min distance, rtb shapes [mm] | ticks without a command | p50 [us] | p99 [us] "
        "| CPU p50 [us] | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        reached = "-" if r.reached is None else ("yes" if r.reached else "no")
        lines.append(
            f"| {r.method} | {r.rate:g} | {reached} | {_fmt(r.time_to_goal, digits=2)} "
            f"| {_fmt(r.min_capsules, 1e3)} | {_fmt(r.min_rtb, 1e3)} "
            f"| {'-' if r.no_command is None else r.no_command} | {_fmt(r.p50_us, digits=0)} "
            f"| {_fmt(r.p99_us, digits=0)} | {_fmt(r.cpu_p50_us, digits=0)} | {r.note} |"
        )
    return "\n".join(lines)


def machine() -> str:
    """One line naming the machine and the versions."""
    from importlib.metadata import PackageNotFoundError, version

    from bench_planar import cpu_name

    cpu = cpu_name(platform.machine())
    names = ("numpy", "roboticstoolbox-python", "spatialgeometry", "qpsolvers", "quadprog",
             "coal", "pin")
    vers = []
    for n in names:
        try:
            vers.append(f"{n} {version(n)}")
        except PackageNotFoundError:
            vers.append(f"{n} -")
    return f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, " + ", ".join(
        vers)


# ---------------------------------------------------------------------------------------
# Suite mode.
# ---------------------------------------------------------------------------------------

SUITE_VARIANTS = ("corrected_static", "corrected")
"""NEO variants run over a suite by default: the corrected rows without and with the
obstacle's velocity in the bound."""

VARIANT_LABELS = {
    "as_shipped": "NEO as shipped",
    "corrected": "NEO corrected + v_obs",
    "corrected_static": "NEO corrected, no v_obs",
}


def judge_scene(
    table: Mapping[str, Any], t: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Per-tick clearances and the run's exact minima on newtonapf's model of the scene.

    Args:
        table: The scene table.
        t: (T,) tick times [s].
        q: (T, 7) configurations [rad].

    Returns:
        lower: (T,) the smallest clearance ``rho - rho0`` at each tick over obstacle and
            self pairs (lower bounds for pairs the broad phase finds far) [m];
        minimum: the exact minimum of it over the run [m];
        spheres: (T,) the same over the link/sphere pairs alone [m];
        sphere_minimum: its exact minimum [m].
    """
    from newtonapf.scene.build import scene_from_dict
    from newtonapf.summary import exact_clearances, exact_run_minimum

    scene = scene_from_dict(dict(table), source="neo judge")
    problem, motion = scene.problem, scene.motion
    lower = np.empty(len(t))
    spheres = np.empty(len(t))
    for k, (tk, qk) in enumerate(zip(t, q, strict=True)):
        if motion is not None:
            motion.apply(float(tk))
        c = problem.evaluate(np.asarray(qk, float), value=False).clearance
        lower[k] = c.minimum
        spheres[k] = float(c.pairs.min()) if c.pairs.size else math.inf
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def at(k: int) -> tuple[np.ndarray, np.ndarray]:
        if k not in cache:
            if motion is not None:
                motion.apply(float(t[k]))
            cache[k] = exact_clearances(problem, np.asarray(q[k], float))
        return cache[k]

    def smallest(a: np.ndarray) -> float:
        return float(a.min()) if a.size else math.inf

    every = exact_run_minimum(lower, lambda k: (min(smallest(at(k)[0]), smallest(at(k)[1])),
                                                None))
    only = exact_run_minimum(spheres, lambda k: (smallest(at(k)[0]), None))
    return lower, every.clearance, spheres, only.clearance


def neo_suite_row(job: tuple[dict[str, Any], dict[str, Any], str, int]) -> dict[str, Any]:
    """One suite row: NEO's ``variant`` on one drawn scene, judged (see the docstring)."""
    identity, table, variant, index = job
    row: dict[str, Any] = {**identity, "variant": index, "label": VARIANT_LABELS[variant],
                           "mode": "neo", "status": "ok", "error": None}
    t0 = time.perf_counter()
    try:
        spec = spec_from_dict(table, Path(identity["id"]))
        rate = float(table.get("control", {}).get("rate", 1000.0))
        run = run_neo(spec.scenario(rate), variant)
        lower, minimum, spheres, sphere_minimum = judge_scene(table, run.t, run.q)
    except Exception as e:  # noqa: BLE001 - a run that raises is a failed row
        row.update(status="error", reason="error", success=False,
                   error=f"{type(e).__name__}: {e}".splitlines()[0])
        row["wall_seconds"] = time.perf_counter() - t0
        return row
    violations = int(np.count_nonzero(lower <= 0.0))
    # The commanded velocity of each tick (q += qdot / rate), from rest; its change per
    # tick times the rate is the commanded acceleration, as the controller's rows count it.
    qd = np.vstack([np.zeros((1, run.q.shape[1])), np.diff(run.q, axis=0) * rate])
    row["peak_joint_acceleration"] = [float(x) for x in
                                      np.abs(np.diff(qd, axis=0)).max(axis=0) * rate]
    if spec.max_joint_acceleration is not None:
        row["limits.acceleration"] = [float(x) for x in spec.max_joint_acceleration]
    row.update(
        reason="goal" if run.reached else "duration",
        success=bool(run.reached) and violations == 0,
        converged=bool(run.reached), time_to_goal=run.time_to_goal,
        final_error=float(run.final_error),
        final_orientation_error=float(run.final_orientation_error),
        min_clearance=float(minimum) if math.isfinite(minimum) else None,
        violations=violations, infeasible_ticks=int(run.no_command_ticks),
        sphere_violations=int(np.count_nonzero(spheres <= 0.0)),
        min_sphere_clearance=(float(sphere_minimum) if math.isfinite(sphere_minimum)
                              else None),
        ticks=int(len(run.t) - 1), min_distance_rtb=float(run.min_distance_rtb),
        rate=rate, **{"latency_us.p50": run.latency(50), "latency_us.p99": run.latency(99),
                "latency_us.max": run.latency(100)},
        wall_seconds=time.perf_counter() - t0,
    )
    return row


def run_suite(path: str, out: str, limit: int | None, variants: Sequence[str],
              workers: int) -> int:
    """NEO's rows over a suite's Panda scenes, written to ``out`` (parquet).

    Each finished row is appended to ``out`` + ``.jsonl`` first, so an interrupted run
    resumes where it stopped (rows already there are not run again); the parquet is
    written from it at the end, in (scene, variant) order.
    """
    from newtonapf.bench.scene_loop import RowLog, drawn_scenes, map_jobs
    from newtonapf.bench.table import write_parquet

    suite, drawn = drawn_scenes(path, limit)
    n = len(drawn)
    log = RowLog(out + ".jsonl")
    done = log.rows
    jobs, ids = [], []
    skipped = 0
    for d in drawn:
        i = d.index
        if d.scene.get("robot", {}).get("model") != "panda":
            skipped += 1
            continue
        identity = {"scene": i, "grid": 0, "family": suite.family.name, "seed": suite.seed,
                    "redraws": d.redraws, **{f"scene.{k}": v for k, v in d.meta.items()}}
        for v_index, variant in enumerate(variants):
            run_id = f"s{i:06d}-neo-{variant}"
            ids.append(run_id)
            if run_id not in done:
                jobs.append(({**identity, "id": run_id}, d.scene, variant, v_index))
    t0 = time.perf_counter()
    for row in map_jobs(neo_suite_row, jobs, workers):
        log.append(row)
        print(f"{row['id']}: {row['status']}, {row.get('violations')} violations, "
              f"{row.get('wall_seconds', 0.0):.0f} s", file=sys.stderr, flush=True)
    rows = sorted((done[i] for i in ids), key=lambda r: (r["scene"], r["variant"]))
    write_parquet(rows, Path(out))
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"{out}: {len(rows)} NEO runs on {n - skipped} Panda scenes of {n} ({skipped} "
          f"skipped: not a Panda; {len(jobs)} run now), {failed} failed, "
          f"{time.perf_counter() - t0:.0f} s. Machine: {machine()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Print one table per scene, or write a suite's NEO rows; exit 2 on a bad scene."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenes", nargs="*", help="scene TOML files (Panda, sphere obstacles)")
    p.add_argument("--suite", help="run NEO over this suite's Panda scenes (with --out)")
    p.add_argument("--out", help="the suite mode's parquet file")
    p.add_argument("--limit", type=int, default=None, help="the suite's first N scenes")
    p.add_argument("--workers", type=int, default=1, help="suite mode: processes")
    p.add_argument("--variants", nargs="+", default=list(SUITE_VARIANTS),
                   choices=list(VARIANTS), help="suite mode: NEO variants")
    p.add_argument("--rates", type=float, nargs="+", default=[100.0, 1000.0],
                   help="control rates [Hz] (default 100 1000)")
    p.add_argument("--duration", type=float, default=None,
                   help="override control.duration [s]")
    p.add_argument("--hold", action="store_true",
                   help="run the whole duration, holding the goal (control.hold = true)")
    p.add_argument("--skip-newtonapf", action="store_true", help="NEO's rows only")
    args = p.parse_args(argv)
    if args.suite is not None:
        if args.out is None or args.scenes:
            print("error: --suite takes --out and no scene files", file=sys.stderr)
            return 2
        return run_suite(args.suite, args.out, args.limit, args.variants, args.workers)
    if not args.scenes:
        print("error: give scene files, or --suite with --out", file=sys.stderr)
        return 2
    try:
        specs = [read_spec(s) for s in args.scenes]
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"Machine: {machine()}")
    print("Min distances judged at every tick (negative = penetration). p50 and p99: the "
          "controller's wall-clock compute per tick; CPU p50: its thread CPU time, which a "
          "shared machine inflates less.\n")
    for spec in specs:
        if args.duration is not None:
            spec = dataclasses.replace(spec, duration=args.duration)
        if args.hold:
            spec = dataclasses.replace(spec, hold=True)
        rows: list[Row] = []
        for rate in args.rates:
            rows.extend(neo_rows(spec, rate))
            if not args.skip_newtonapf:
                out = run_newtonapf(spec, rate)
                if isinstance(out, Row):
                    rows.append(out)
                else:
                    row, t, q = out
                    row.min_capsules = judge_capsules(spec, t, q)
                    row.min_rtb = judge_rtb(spec, t, q)
                    rows.append(row)
        print(table(spec, rows))
        print(flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
