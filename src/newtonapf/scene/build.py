"""Build engine objects from a scene table: robot, obstacles, fields, problem and settings.

Robot and obstacle types are registries: a type is a name and a builder that checks its
own keys (with the helpers of :mod:`newtonapf.scene.schema`) and makes the engine object.
Only ``planar`` robots and ``circle`` obstacles are built in here; other modules add more
with :func:`register_robot_type` and :func:`register_obstacle_type`, as
:mod:`newtonapf.scene.spatial` does for URDF robots, chains and 3-D obstacles.

A robot builder may also bring its own goal builder (:attr:`BuiltRobot.goal`), for goal
keys beyond a position and a tolerance (a goal frame, an orientation).
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from newtonapf import checks
from newtonapf.control.motion import WorldMotion
from newtonapf.defaults import default_k_rep
from newtonapf.errors import InputError, JointLimitWarning, UnknownNameError, keyed
from newtonapf.fields.attraction import PositionAttraction
from newtonapf.fields.barrier import Barrier
from newtonapf.fields.field import Field
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.geometry.allowed import allowed_mask, check_names
from newtonapf.geometry.obstacles import ObstacleSet, Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.base import Robot, check_link_count
from newtonapf.kinematics.planar import PlanarChain
from newtonapf.problem import Problem
from newtonapf.scene import schema
from newtonapf.scene.motion import (
    REFERENCE_KEY,
    ControlSettings,
    MotionSpec,
    check_control,
    motion_keys,
    split_motion,
)
from newtonapf.solver.newton import Damping
from newtonapf.solver.run import SolverSettings, default_damping

if TYPE_CHECKING:
    from newtonapf.control import Controller


@dataclass(frozen=True, eq=False)
class BuiltGoal:
    """What a goal builder returns.

    Attributes:
        robot: The robot to plan with: the built one, or a copy with the goal frame the
            ``[goal]`` table names.
        config: The ``[goal]`` table, validated, with defaults filled; it has at least
            ``position`` [m] and ``tolerance`` [m].
        goal_fields: Goal terms besides the position attraction (an orientation).
        orientation_tolerance: Goal tolerance on the orientation [rad], which becomes
            ``solver.orientation_tolerance``; None without an orientation goal.
    """

    robot: Robot
    config: dict[str, Any]
    goal_fields: tuple[Field, ...] = ()
    orientation_tolerance: float | None = None


GoalBuilder = Callable[[Any, Mapping[str, Any], Mapping[str, Any]], BuiltGoal]
"""``(goal table, field table, solver table) -> BuiltGoal``; the field and solver tables
are validated with every default filled (gains too)."""


@dataclass(frozen=True, eq=False)
class BuiltRobot:
    """What a robot builder returns.

    Attributes:
        robot: The robot.
        q0: (nq,) start configuration [rad].
        config: The ``[robot]`` table, validated, with defaults filled.
        default_obstacle: Obstacle type of an ``[[obstacles]]`` entry without ``type``.
        goal: Builds the ``[goal]`` table; None for the plain one (``position`` of
            ``robot.dim`` numbers and ``tolerance``, see :func:`schema.check_goal`).
        keys: Default keys of the robot's constructor -> the scene's keys, where they
            differ (``robot.link_length`` -> ``robot.urdf`` for a URDF robot): the start
            check names them (see :func:`newtonapf.errors.keyed`).
    """

    robot: Robot
    q0: np.ndarray
    config: dict[str, Any]
    default_obstacle: str
    goal: GoalBuilder | None = None
    keys: Mapping[str, str] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class BuiltObstacles:
    """What an obstacle builder returns for a run of obstacles of its type.

    Attributes:
        obstacles: One group holding all of them, in order; or several groups, in order,
            whose counts add up to the run's length (for kinds that need one group per
            obstacle).
        configs: Each obstacle's table, validated, with defaults filled.
    """

    obstacles: ObstacleSet | Sequence[ObstacleSet]
    configs: list[dict[str, Any]]


RobotBuilder = Callable[[Mapping[str, Any], str, Path], BuiltRobot]
"""``(table, key, directory) -> BuiltRobot``; directory resolves relative file names."""

ObstacleBuilder = Callable[[list[tuple[str, Mapping[str, Any]]], Robot, Path], BuiltObstacles]
"""``([(key, table), ...], robot, directory) -> BuiltObstacles``, keys like
``"obstacles[3]"``; directory resolves relative file names."""

ROBOT_TYPES: dict[str, RobotBuilder] = {}
OBSTACLE_TYPES: dict[str, ObstacleBuilder] = {}


def register_robot_type(name: str, builder: RobotBuilder, replace: bool = False) -> None:
    """Make ``robot.type = name`` build with ``builder``.

    Raises:
        ValueError: If ``name`` is taken and ``replace`` is False.
    """
    if name in ROBOT_TYPES and not replace:
        raise ValueError(f"robot type {name!r} is already registered")
    ROBOT_TYPES[name] = builder


def register_obstacle_type(name: str, builder: ObstacleBuilder, replace: bool = False) -> None:
    """Make ``obstacles[i].type = name`` build with ``builder``.

    Raises:
        ValueError: If ``name`` is taken and ``replace`` is False.
    """
    if name in OBSTACLE_TYPES and not replace:
        raise ValueError(f"obstacle type {name!r} is already registered")
    OBSTACLE_TYPES[name] = builder


PLANAR_KEYS = ("type", "links", "link_length", "base", "q0", "link_radius", "lower", "upper")


def build_planar(t: Mapping[str, Any], key: str, directory: Path) -> BuiltRobot:
    """A :class:`PlanarChain` from a ``type = "planar"`` robot table."""
    if isinstance(t, Mapping) and "attached" in t:
        raise InputError(f"{key}.attached", 'needs a spatial robot (robot.type = "urdf" or '
                         '"chain"); a planar chain takes no attachments')
    t = schema.table(
        t, key, PLANAR_KEYS, required=("links", "link_length"),
        what={"links": "an integer >= 2", "link_length": "a number or one per link [m]"},
    )
    n = schema.integer(t["links"], f"{key}.links")
    with keyed({"robot": key}):  # before anything is sized by it
        check_link_count(n)
    lengths = schema.scalar_or_vector(t["link_length"], f"{key}.link_length", n, "m")
    base = schema.vector(t.get("base", [0.0, 0.0]), f"{key}.base", 2, "m")
    radius = schema.scalar_or_vector(t.get("link_radius", 0.0), f"{key}.link_radius", n, "m")
    limits = {}
    for name, sign in (("lower", -1), ("upper", 1)):
        v = t.get(name)
        if v is not None:
            v = schema.scalar_or_vector(v, f"{key}.{name}", n, "rad", allow_inf=sign)
        limits[name] = v
    lower, upper = (
        None if v is None else np.array(np.broadcast_to(v, (n,)), dtype=float)
        for v in (limits["lower"], limits["upper"])
    )
    with keyed({"robot": key}):  # PlanarChain checks lengths, radii and limit order.
        robot = PlanarChain(
            lengths, n_links=n, base=base, link_radius=radius, lower=lower, upper=upper
        )
    q0_spec = t.get("q0", "upright")
    if isinstance(q0_spec, str):
        if q0_spec != "upright":
            raise InputError(
                f"{key}.q0", f'must be "upright" or {n} angles [rad], got {q0_spec!r}'
            )
        q0 = robot.upright()
    else:
        q0_spec = schema.vector(q0_spec, f"{key}.q0", n, "rad")
        q0 = np.array(q0_spec)
    config = {
        "type": "planar", "links": n, "link_length": lengths, "base": base, "q0": q0_spec,
        "link_radius": radius, **limits,
    }
    return BuiltRobot(robot, q0, config, default_obstacle="circle")


def build_circles(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`Spheres` group from ``type = "circle"`` obstacles (radius 0 is a point)."""
    configs = []
    for key, t in entries:
        t = schema.table(
            t, key, ("type", "center", "radius"), required=("center",),
            what={"center": "2 numbers [m]"},
        )
        if robot.dim != 2:
            raise InputError(f"{key}.type", f"'circle' needs a planar robot, not {robot.dim}-D")
        center = schema.vector(t["center"], f"{key}.center", 2, "m")
        radius = schema.number(t.get("radius", 0.0), f"{key}.radius", "m")
        configs.append({"type": "circle", "center": center, "radius": radius})
    return BuiltObstacles(spheres_of(entries, configs), configs)


def spheres_of(entries: list[tuple[str, Mapping[str, Any]]], configs: list[dict]) -> Spheres:
    """One :class:`Spheres` group from parsed ``center``/``radius`` tables.

    Each entry is checked by the constructor under its own key (``obstacles[3].radius``).
    """
    for (key, _), c in zip(entries, configs, strict=True):
        with keyed({"obstacles": key}):
            Spheres(np.array([c["center"]]), c["radius"])
    return Spheres(
        np.array([c["center"] for c in configs]), np.array([c["radius"] for c in configs])
    )


register_robot_type("planar", build_planar)
register_obstacle_type("circle", build_circles)


def _robot(t: Any, directory: Path) -> BuiltRobot:
    if not isinstance(t, Mapping):
        raise InputError("robot", f"must be a table, got {schema.describe(t)}")
    if "type" not in t:
        raise InputError("robot.type", f"is required; one of {', '.join(sorted(ROBOT_TYPES))}")
    kind = schema.choice(t["type"], "robot.type", ROBOT_TYPES)
    return ROBOT_TYPES[kind](t, "robot", directory)


OBSTACLE_KEYS = ("name",)
"""Keys every obstacle takes besides ``type``, whatever its type (taken out before its
type's builder sees the table, like the motion keys)."""


def _obstacles(
    value: Any, built: BuiltRobot, directory: Path
) -> tuple[list[ObstacleSet], list[dict[str, Any]], dict[int, MotionSpec], list[str | None]]:
    """Obstacle groups, one per run of consecutive obstacles of one type (keeps the order).

    Motion keys (``velocity``, ``path``, ``loop``) and ``name`` are taken out first (see
    :mod:`newtonapf.scene.motion`), so each type's builder sees the obstacle at t = 0;
    the third result maps obstacle indices to their motions, the fourth is each
    obstacle's name (None without one).
    """
    if not isinstance(value, list):
        raise InputError(
            "obstacles", f"must be an array of tables ([[obstacles]]), got {schema.describe(value)}"
        )
    runs: list[tuple[str, list[tuple[str, Mapping[str, Any]]]]] = []
    for i, t in enumerate(value):
        key = f"obstacles[{i}]"
        if not isinstance(t, Mapping):
            raise InputError(key, f"must be a table, got {schema.describe(t)}")
        kind = schema.choice(t.get("type", built.default_obstacle), f"{key}.type", OBSTACLE_TYPES)
        if runs and runs[-1][0] == kind:
            runs[-1][1].append((key, t))
        else:
            runs.append((kind, [(key, t)]))
    groups, configs = [], []
    specs: dict[int, MotionSpec] = {}
    names: list[str | None] = []
    index = 0
    for kind, entries in runs:
        stripped = []
        for key, t in entries:
            name = t.get("name")
            if name is not None and not isinstance(name, str):
                raise InputError(f"{key}.name", f"must be a string, got {schema.describe(name)}")
            names.append(name)
            t = {k: v for k, v in t.items() if k not in OBSTACLE_KEYS}
            rest, spec = split_motion(t, key, kind, built.robot.dim)
            if spec is not None:
                specs[index] = spec
            stripped.append((key, rest))
            index += 1
        entries = stripped
        out = _build_run(kind, entries, built.robot, directory)
        if isinstance(out.obstacles, ObstacleSet):
            groups.append(out.obstacles)
        else:
            groups.extend(out.obstacles)
        configs.extend(out.configs)
    for i, spec in specs.items():
        configs[i] = {**configs[i], **spec.config()}
    for i, name in enumerate(names):
        if name is not None:
            configs[i] = {**configs[i], "name": name}
    check_names(names)
    return groups, configs, specs, names


def _build_run(
    kind: str, entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """A run of obstacles built by its type's builder.

    The builder sees the tables without their motion keys, so an unknown key it finds is
    re-raised with those keys among the valid choices: they are valid too.
    """
    try:
        return OBSTACLE_TYPES[kind](entries, robot, directory)
    except UnknownNameError as err:
        is_key = err.field in {f"{key}.{err.name}" for key, _ in entries}
        extra = [k for k in (*motion_keys(kind), *OBSTACLE_KEYS) if k not in err.choices]
        if not (is_key and extra):
            raise
        raise UnknownNameError(err.field, err.name, [*err.choices, *extra]) from None


def _fill_gains(field: dict[str, Any]) -> None:
    """Default every absent gain to :func:`newtonapf.defaults.default_k_rep`."""
    k_att = field["k_att"]
    if field["k_rep"] is None:
        field["k_rep"] = float(default_k_rep(k_att, field["rho0"], field["rho1"]))
    for name in ("self_collision", "joint_limits"):
        sub = field[name]
        if sub["k"] is None:
            sub["k"] = float(default_k_rep(k_att, sub["rho0"], sub["rho1"]))


KEYS = {
    "field.gain": "field.k_rep",
    "field.self_collision.gain": "field.self_collision.k",
    "field.joint_limits.gain": "field.joint_limits.k",
    "field.k_ori": "goal.k_ori",
}
"""Default keys of the engine's constructors -> scene keys, where they differ (see
:func:`newtonapf.errors.keyed`)."""


def build_problem(
    robot: Robot,
    obstacles: list[ObstacleSet],
    goal: Mapping[str, Any],
    field: Mapping[str, Any],
    goal_fields: tuple[Field, ...] = (),
    allowed: np.ndarray | None = None,
    names: Sequence[str | None] | None = None,
) -> Problem:
    """The problem from a robot, obstacle groups and validated, filled goal and field tables.

    ``goal_fields`` are goal terms besides the position attraction (see
    :class:`BuiltGoal`); ``allowed`` (L, M) and ``names`` (M,) are the world's allowed
    pairs and obstacle names (see :class:`World`).
    """
    repulsion = field["repulsion"]
    self_cfg, jl_cfg = field["self_collision"], field["joint_limits"]
    world = World(robot, obstacles, self_collision=self_cfg["enabled"], allowed=allowed,
                  names=names)
    with keyed(KEYS), warnings.catch_warnings():
        if not jl_cfg["enabled"]:  # the scene said so: no need to warn
            warnings.simplefilter("ignore", JointLimitWarning)
        fields: list[Field] = [
            ObstacleRepulsion(
                Barrier(field["rho0"], field["rho1"], field["k_rep"], repulsion, name="field")
            )
        ]
        if self_cfg["enabled"]:
            fields.append(SelfCollisionRepulsion(Barrier(
                self_cfg["rho0"], self_cfg["rho1"], self_cfg["k"], repulsion,
                name="field.self_collision",
            )))
        if jl_cfg["enabled"] and robot.has_limits:
            fields.append(JointLimitRepulsion(
                Barrier(jl_cfg["rho0"], jl_cfg["rho1"], jl_cfg["k"], repulsion,
                        name="field.joint_limits"),
                robot.lower, robot.upper,
            ))
        return Problem(
            robot, world, PositionAttraction(np.array(goal["position"]), field["k_att"]),
            fields, rho0=field["rho0"], self_rho0=self_cfg["rho0"],
            full_hessian=field["hessian"] == "full", goal_fields=goal_fields,
        )


SETTINGS_KEYS = {
    "SolverSettings.tolerance": "goal.tolerance",
    "SolverSettings.orientation_tolerance": "solver.orientation_tolerance",
}
""":class:`SolverSettings` fields -> the scene keys that give them."""


def build_settings(solver: Mapping[str, Any], tolerance: float) -> SolverSettings:
    """Solver settings from a validated ``[solver]`` table and the goal tolerance [m].

    An empty ``damping`` table leaves the damping to the step policy; keys given override
    that policy's default.
    """
    rest = {k: v for k, v in solver.items() if k != "damping"}
    damping = None
    if solver["damping"]:
        damping = dataclasses.replace(default_damping(solver["step"]), **solver["damping"])
    with keyed(SETTINGS_KEYS):
        return SolverSettings(**rest, damping=damping, tolerance=tolerance)


@dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene, ready to solve: ``solve(scene.problem, scene.q0, scene.settings)``.

    Attributes:
        name: Display name.
        path: The file it was read from, None when built from a table.
        problem: The planning problem.
        q0: (nq,) start configuration [rad], checked clear of every forbidden zone.
        settings: Solver settings.
        config: The validated scene table with every default filled.
        motion: How the obstacles move (``velocity``/``path`` keys), None when static.
        control: The ``[control]`` table, every default filled.
    """

    name: str
    path: Path | None
    problem: Problem
    q0: np.ndarray
    settings: SolverSettings
    config: dict[str, Any]
    motion: WorldMotion | None = None
    control: ControlSettings = ControlSettings()

    def controller(
        self,
        rate: float | None = None,
        max_joint_velocity: float | None = None,
        method: str | None = None,
    ) -> Controller:
        """A :class:`~newtonapf.control.Controller` for this scene, from its ``[control]`` table.

        Args:
            rate: Control rate [Hz]; None for ``control.rate``.
            max_joint_velocity: Joint speed limit [rad/s]; None for
                ``control.max_joint_velocity`` (or the robot's own).
            method: ``newton`` | ``gd`` | ``momentum``; None for ``solver.method``.

        With ``solver.fallback = "ompl"`` it has the global fallback
        (:class:`~newtonapf.control.route.RouteFallback`, ``control.stall_time``), which
        plans in problems of its own built from :attr:`config`.
        """
        from newtonapf.control import Controller

        c = self.control
        fallback = None
        if self.settings.fallback != "none":
            from newtonapf.control.route import RouteFallback

            fallback = RouteFallback(self.problem, self.fresh_problem, self.settings,
                                     c.stall_time)
        return Controller(
            self.problem, rate=c.rate if rate is None else rate,
            max_joint_velocity=c.max_joint_velocity if max_joint_velocity is None
            else max_joint_velocity,
            method=method or self.settings.method,
            max_joint_acceleration=c.max_joint_acceleration, beta=self.settings.beta,
            max_joint_jerk=c.max_joint_jerk, gain=c.gain, law=c.law, filter=c.filter,
            horizon=c.horizon, fallback=fallback,
        )

    def fresh_problem(self) -> Problem:
        """A new problem of this scene, sharing nothing with :attr:`problem` (t = 0)."""
        # The config holds None for the keys a scene left out (a spatial goal's
        # orientation...) and a path obstacle's start point: loadable drops both.
        table = {k: v for k, v in self.config.items() if k != "control"}
        return scene_from_dict(loadable(table), self.name, self.path).problem

    def with_overrides(
        self, method: str | None = None, step: str | None = None, **solver_kw: Any
    ) -> Scene:
        """A copy with some ``[solver]`` keys replaced, validated like the scene's own.

        Args:
            method: ``newton`` | ``gd`` | ``momentum``; None keeps the scene's.
            step: ``safeguarded`` | ``paper``; None keeps the scene's.
            **solver_kw: Other ``[solver]`` keys; ``damping`` may be a table of
                ``[solver.damping]`` keys or a :class:`Damping`.

        Raises:
            InputError: On an unknown key or an invalid value.
        """
        solver = copy.deepcopy(self.config["solver"])
        if method is not None:
            solver["method"] = method
        if step is not None:
            solver["step"] = step
        damping = solver_kw.pop("damping", None)
        if isinstance(damping, Damping):
            damping = dataclasses.asdict(damping)
        if damping is not None:
            solver["damping"] = {**solver["damping"], **damping}
        solver.update(solver_kw)
        solver = schema.check_solver(solver)
        config = copy.deepcopy(self.config)
        config["solver"] = solver
        goal = config["goal"]
        if goal.get("orientation_tolerance") is not None:  # the same setting, kept in step
            goal["orientation_tolerance"] = solver["orientation_tolerance"]
        settings = build_settings(solver, goal["tolerance"])
        return dataclasses.replace(self, settings=settings, config=config)


def loadable(config: Mapping[str, Any]) -> dict[str, Any]:
    """A normalised config (:attr:`Scene.config`) as a table the loader takes again.

    The config writes None for the keys a scene left out (a position goal's
    ``goal.orientation``, ``control.max_joint_velocity``...) and an obstacle on a
    ``path`` with the point the path starts at (``center``...); the loader refuses both
    (TOML has no None; a path replaces that key) and takes their absence for the same
    scene. Returns a deep copy without them.
    """
    def strip(v: Any) -> Any:
        if isinstance(v, Mapping):
            return {k: strip(x) for k, x in v.items() if x is not None}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return copy.deepcopy(v)

    table = strip(config)
    for obstacle in table.get("obstacles", []):
        if isinstance(obstacle, dict) and "path" in obstacle:
            obstacle.pop(REFERENCE_KEY.get(obstacle.get("type"), ""), None)
    return table


def scene_from_dict(
    d: Mapping[str, Any], source: str = "<dict>", path: Path | None = None
) -> Scene:
    """Validate a scene table and build it.

    Args:
        d: The scene, as TOML would parse it.
        source: Where it came from; the default name when it has none.
        path: The file it was read from; relative file names resolve against its folder.

    Returns:
        The scene, its start configuration checked.

    Raises:
        InputError: On any invalid key or value (one line naming the dotted key).
        UnknownNameError: On an unknown key, type or name (lists the valid ones).
        CollisionAtStartError: When the start is inside a forbidden zone.
    """
    t = schema.check_top(d, source)
    directory = path.parent if path is not None else Path.cwd()
    built = _robot(t["robot"], directory)
    groups, obstacle_cfgs, specs, names = _obstacles(t.get("obstacles", []), built, directory)
    allowed_cfg = schema.check_allowed(t.get("allowed", []))
    field = schema.check_field(t.get("field", {}))
    _fill_gains(field)
    solver = schema.check_solver(t.get("solver", {}))
    if built.goal is None:
        bg = BuiltGoal(built.robot, schema.check_goal(t["goal"], built.robot.dim))
    else:
        bg = built.goal(t["goal"], field, solver)
    goal = bg.config
    if bg.orientation_tolerance is not None:
        solver["orientation_tolerance"] = bg.orientation_tolerance
    name = t.get("name", Path(source).stem if path is not None else source)
    allowed = allowed_mask(bg.robot, names,
                           [(a["link"], a["obstacle"]) for a in allowed_cfg])
    problem = build_problem(bg.robot, groups, goal, field, bg.goal_fields, allowed, names)
    settings = build_settings(solver, goal["tolerance"])
    with np.errstate(all="ignore"):  # An overflow is diagnosed below, by key.
        problem.check_start(built.q0)
    checks.check_goal_reachable(problem, goal["tolerance"])
    checks.check_start_finite(problem, built.q0, {**KEYS, **built.keys})
    control = check_control(t.get("control", {}), problem.nq)
    motion = None
    if specs:
        start = problem.world.obstacle_positions()
        motion = WorldMotion(problem.world, {
            i: spec.motion(start[i], f"obstacles[{i}]") for i, spec in specs.items()
        })
        motion.apply(0.0)
    config = {
        "name": name, "robot": built.config, "goal": goal, "obstacles": obstacle_cfgs,
        "field": field, "solver": solver, "control": dataclasses.asdict(control),
        "allowed": allowed_cfg,
    }
    return Scene(name, path, problem, built.q0, settings, config, motion, control)


__all__ = [
    "OBSTACLE_TYPES",
    "ROBOT_TYPES",
    "BuiltGoal",
    "BuiltObstacles",
    "BuiltRobot",
    "GoalBuilder",
    "ObstacleBuilder",
    "RobotBuilder",
    "Scene",
    "build_problem",
    "build_settings",
    "register_obstacle_type",
    "register_robot_type",
    "scene_from_dict",
]
