"""Spatial scene types: robots from URDF, generated chains, and 3-D obstacles.

Importing this module (``newtonapf.scene`` does) registers the robot types ``urdf`` and
``chain`` and the obstacle types ``sphere``, ``capsule``, ``box``, ``halfspace`` and
``mesh``. pinocchio and coal (the ``spatial`` extra) are imported only when a spatial
robot or a coal obstacle is built, so planar scenes never need them; without them such
a scene fails with one line naming ``robot.type`` (or the obstacle's ``type``).

The goal of a spatial robot is the position of a named frame, optionally with an
orientation (a ``wxyz`` quaternion). See docs/scenes.md for every key.

Default orientation gain. ``u = 0.5 k_att d^2 + 0.5 k_ori theta^2`` (position error d
[m], rotation angle theta [rad]). With

    k_ori = k_att * (goal.tolerance / goal.orientation_tolerance)^2

both tolerances lie on the same level set of the goal potential: a run that is exactly
at the position tolerance pays what it pays exactly at the orientation tolerance, so
neither error is driven far below its tolerance while the other is still outside. The
length ``tolerance / orientation_tolerance`` is a lever arm: theta rotates a point that
far from the frame by ``d``. With the default tolerances (0.01 m, 0.02 rad) it is
0.5 m, about a forearm of the shipped arms, and ``k_ori = 0.25 k_att`` [J/rad^2].
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from newtonapf.errors import InputError, UnknownNameError, keyed
from newtonapf.fields.orientation import OrientationAttraction, quaternion_to_matrix
from newtonapf.kinematics.base import Robot, check_link_count
from newtonapf.scene import schema
from newtonapf.scene.attached import build_attached
from newtonapf.scene.build import (
    BuiltGoal,
    BuiltObstacles,
    BuiltRobot,
    register_obstacle_type,
    register_robot_type,
    spheres_of,
)

EXTRA = "pip install 'newtonapf[spatial]'"

URDF_KEYS = ("type", "model", "urdf", "package_dirs", "q0", "ee_frame", "allowed_collisions",
             "attached")
CHAIN_KEYS = (
    "type", "links", "link_length", "link_radius", "base", "base_orientation", "joint_limit",
    "q0", "ee_frame", "attached",
)
GOAL_KEYS = ("frame", "position", "orientation", "tolerance", "orientation_tolerance", "k_ori")
CHAIN_DEFAULTS = {"link_length": 0.1, "link_radius": 0.02}
"""Defaults of ``robot.link_length`` and ``robot.link_radius`` for chains [m]."""


def _import(module: str, key: str, kind: str) -> ModuleType:
    """A module of the ``spatial`` extra; a one-line InputError on ``key`` without it.

    Args:
        module: The module to import.
        key: Dotted key of the type that needs it, e.g. ``robot.type``.
        kind: The type's name, e.g. ``urdf``.
    """
    try:
        return importlib.import_module(module)
    except ImportError as e:
        cause = e.__cause__ or e
        raise InputError(
            key, f"'{kind}' needs pinocchio and coal, which cannot be imported ({cause}); {EXTRA}"
        ) from None


def quaternion(value: Any, key: str) -> list[float]:
    """A ``wxyz`` quaternion of non-zero norm, normalised.

    Raises:
        InputError: On anything but 4 finite numbers, or a norm below 1e-12.
    """
    q = schema.vector(value, key, 4)
    with keyed({"goal.orientation": key}):  # The rule on the norm is the rotation's.
        quaternion_to_matrix(np.array(q))
    big = max(abs(v) for v in q)  # > 0: the rotation has checked the norm
    n = math.sqrt(sum((v / big) ** 2 for v in q))
    return [v / big / n for v in q]


def _rotation(value: Any, key: str) -> tuple[list[float], np.ndarray]:
    """(normalised quaternion, (3, 3) rotation) of an optional ``wxyz`` key."""
    q = quaternion([1.0, 0.0, 0.0, 0.0] if value is None else value, key)
    return q, quaternion_to_matrix(np.array(q))


def _string(value: Any, key: str) -> str:
    if not isinstance(value, str):
        raise InputError(key, f"must be a string, got {schema.describe(value)}")
    return value


def _file(value: Any, key: str, directory: Path) -> Path:
    """A file name, relative to the scene's folder unless absolute."""
    p = Path(_string(value, key)).expanduser()
    return p if p.is_absolute() else directory / p


# -- robots ------------------------------------------------------------------------------


def _q0(spec: Any, robot: Robot, key: str, named: Mapping[str, np.ndarray]) -> np.ndarray:
    """The start configuration: a name in ``named``, ``"middle"``, or nq angles [rad]."""
    names = {**named, "middle": None}
    if isinstance(spec, str):
        if spec not in names:
            choices = " or ".join(f'"{n}"' for n in names)
            raise InputError(key, f"must be {choices} or {robot.nq} angles [rad], got {spec!r}")
        return robot.middle() if spec == "middle" else np.array(names[spec], dtype=float)
    return np.array(schema.vector(spec, key, robot.nq, "rad"))


def _allowed(value: Any, key: str) -> list[tuple[str, str]]:
    """``[[name_a, name_b], ...]`` checked for shape; names are checked against the robot."""
    if not isinstance(value, (list, tuple)):
        raise InputError(
            key, f"must be an array of [name, name] pairs, got {schema.describe(value)}"
        )
    out = []
    for i, pair in enumerate(value):
        k = f"{key}[{i}]"
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2):
            raise InputError(k, "must be a pair of link or capsule names [name_a, name_b]")
        out.append((_string(pair[0], f"{k}[0]"), _string(pair[1], f"{k}[1]")))
    return out


def _check_names(pairs: list[tuple[str, str]], robot: Any, key: str) -> None:
    """Every name in ``pairs`` is a capsule (geometry) or link name of the robot."""
    valid = set(robot.link_names) | set(robot.link_frames)
    for i, pair in enumerate(pairs):
        for j, name in enumerate(pair):
            if name not in valid:
                raise UnknownNameError(f"{key}[{i}][{j}]", name, valid)


def _rewrap(robot: Any, frame: str, allowed: tuple[tuple[str, str], ...]) -> Any:
    """The same pinocchio model with goal frame ``frame`` and exactly ``allowed`` pairs."""
    pr = importlib.import_module("newtonapf.kinematics.pinocchio_robot")
    out = pr.PinocchioRobot(
        robot.model, robot.collision_model, ee_frame=frame, allowed_pairs=allowed,
        name=robot.name, attached=robot.attached,
    )
    if hasattr(robot, "locked_joints"):  # example-robot-data models
        out.locked_joints = robot.locked_joints
    for attr in ("urdf_path", "package_dirs"):  # the file it came from (MuJoCo loads it)
        if hasattr(robot, attr):
            setattr(out, attr, getattr(robot, attr))
    return out


def _retarget(robot: Any, frame: str, allowed: tuple[tuple[str, str], ...]) -> Any:
    """The robot with goal frame ``frame``: itself when it already has it."""
    return robot if frame == robot.ee_frame else _rewrap(robot, frame, allowed)


def _goal_builder(robot: Any, allowed: tuple[tuple[str, str], ...]) -> Callable[..., BuiltGoal]:
    def build(t: Any, field: Mapping[str, Any], solver: Mapping[str, Any]) -> BuiltGoal:
        return build_spatial_goal(t, field, solver, robot, allowed)

    return build


def build_urdf(t: Mapping[str, Any], key: str, directory: Path) -> BuiltRobot:
    """A :class:`PinocchioRobot` from a ``type = "urdf"`` robot table.

    Exactly one of ``model`` (a shipped or example-robot-data name) and ``urdf`` (a file,
    relative to the scene's folder; ``package_dirs`` resolve its ``package://`` paths).
    What the model itself gets wrong (a joint type, its limits, its geometry) is named
    by the key that gave the model.
    """
    source = f"{key}.model" if isinstance(t, Mapping) and "model" in t else f"{key}.urdf"
    names = {
        "robot.joints": source, "robot.collision": source, "robot.limits": source,
        "robot.name": f"{key}.model", "robot.urdf": f"{key}.urdf",
        "robot.ee_frame": f"{key}.ee_frame", "robot.allowed_pairs": f"{key}.allowed_collisions",
    }
    with keyed(names):
        return _build_urdf(t, key, directory, source)


def _build_urdf(t: Mapping[str, Any], key: str, directory: Path, source: str) -> BuiltRobot:
    t = schema.table(t, key, URDF_KEYS)
    robots = _import("newtonapf.robots", f"{key}.type", "urdf")
    pr = importlib.import_module("newtonapf.kinematics.pinocchio_robot")
    if ("model" in t) == ("urdf" in t):
        raise InputError(
            f"{key}.model",
            f"give exactly one of {key}.model (one of {', '.join(robots.available())}) "
            f"and {key}.urdf (a file)",
        )
    if "package_dirs" in t and "urdf" not in t:
        raise InputError(f"{key}.package_dirs", f"needs {key}.urdf")
    ee = t.get("ee_frame")
    if ee is not None:
        ee = _string(ee, f"{key}.ee_frame")
    extra = _allowed(t.get("allowed_collisions", []), f"{key}.allowed_collisions")
    config: dict[str, Any] = {"type": "urdf"}
    named: dict[str, Any] = {}
    if "model" in t:
        name = _string(t["model"], f"{key}.model")
        if name not in robots.available():
            raise UnknownNameError(f"{key}.model", name, robots.available())
        defaults = tuple(robots.DEFAULT_ALLOWED.get(name, ()))
        if name in robots.SHIPPED:
            # With the model's own pairs; the scene's are checked by name and added below.
            robot = pr.PinocchioRobot.from_urdf(
                robots.urdf_path(name), ee_frame=robots.DEFAULT_EE[name],
                allowed_pairs=defaults,
            )
            named = {"home": robots.home(name)}
        else:
            robot = robots.load_robot(name)
        config["model"] = name
    else:
        path = _file(t["urdf"], f"{key}.urdf", directory)
        dirs_value = t.get("package_dirs", [])
        if not isinstance(dirs_value, (list, tuple)):
            raise InputError(
                f"{key}.package_dirs",
                f"must be an array of folders, got {schema.describe(dirs_value)}",
            )
        dirs = [
            str(_file(d, f"{key}.package_dirs[{i}]", directory))
            for i, d in enumerate(dirs_value)
        ]
        defaults = ()
        robot = pr.PinocchioRobot.from_urdf(path, package_dirs=dirs)
        config["urdf"] = str(path)
        config["package_dirs"] = dirs
    if ee is not None and ee not in robot.frame_names:
        raise UnknownNameError(f"{key}.ee_frame", ee, robot.frame_names)
    attached_cfg = build_attached(t.get("attached", []), robot, f"{key}.attached")
    _check_names(extra, robot, f"{key}.allowed_collisions")
    allowed = (*defaults, *extra)
    if extra or (ee is not None and ee != robot.ee_frame):
        robot = _rewrap(robot, ee or robot.ee_frame, allowed)
    if "q0" not in t and not named:
        raise InputError(f"{key}.q0", f'is required; expected "middle" or {robot.nq} angles [rad]')
    q0_spec = t.get("q0", "home")
    q0 = _q0(q0_spec, robot, f"{key}.q0", named)
    config.update({
        "q0": q0_spec if isinstance(q0_spec, str) else q0.tolist(), "ee_frame": robot.ee_frame,
        "allowed_collisions": [list(p) for p in extra], "attached": attached_cfg,
    })
    return BuiltRobot(robot, q0, config, default_obstacle="sphere",
                      goal=_goal_builder(robot, allowed),
                      keys={"robot.link_length": source, "robot.limits": source})


def build_chain(t: Mapping[str, Any], key: str, directory: Path) -> BuiltRobot:
    """A generated spatial chain (:func:`~newtonapf.kinematics.chain.spatial_chain`)."""
    t = schema.table(t, key, CHAIN_KEYS, required=("links",), what={"links": "an integer >= 2"})
    chain = _import("newtonapf.kinematics.chain", f"{key}.type", "chain")
    n = schema.integer(t["links"], f"{key}.links")
    with keyed({"robot": key}):  # before anything is sized by it
        check_link_count(n)
    length = schema.number(
        t.get("link_length", CHAIN_DEFAULTS["link_length"]), f"{key}.link_length", "m"
    )
    radius = schema.number(
        t.get("link_radius", CHAIN_DEFAULTS["link_radius"]), f"{key}.link_radius", "m"
    )
    base = schema.vector(t.get("base", [0.0, 0.0, 0.0]), f"{key}.base", 3, "m")
    base_q, rot = _rotation(t.get("base_orientation"), f"{key}.base_orientation")
    limit = t.get("joint_limit")
    if limit is not None:
        limit = schema.number(limit, f"{key}.joint_limit", "rad")
    # spatial_chain checks the ranges and the radius against the length.
    with keyed({"robot": key, "robot.R_world_base": f"{key}.base_orientation"}):
        robot = chain.spatial_chain(n, length, radius, base, rot, joint_limit=limit)
    attached_cfg = build_attached(t.get("attached", []), robot, f"{key}.attached")
    ee = t.get("ee_frame")
    if ee is not None:
        ee = _string(ee, f"{key}.ee_frame")
        if ee not in robot.frame_names:
            raise UnknownNameError(f"{key}.ee_frame", ee, robot.frame_names)
        robot = _retarget(robot, ee, ())
    q0_spec = t.get("q0", "straight")
    q0 = _q0(q0_spec, robot, f"{key}.q0", {"straight": np.zeros(n)})
    config = {
        "type": "chain", "links": n, "link_length": length, "link_radius": radius,
        "base": base, "base_orientation": base_q, "joint_limit": limit,
        "q0": q0_spec if isinstance(q0_spec, str) else q0.tolist(), "ee_frame": robot.ee_frame,
        "attached": attached_cfg,
    }
    return BuiltRobot(robot, q0, config, default_obstacle="sphere", goal=_goal_builder(robot, ()))


# -- goal --------------------------------------------------------------------------------


def build_spatial_goal(
    t: Any,
    field: Mapping[str, Any],
    solver: Mapping[str, Any],
    robot: Any,
    allowed: tuple[tuple[str, str], ...],
) -> BuiltGoal:
    """The ``[goal]`` table of a spatial robot: a frame's position and orientation.

    Args:
        t: The table.
        field: The validated ``[field]`` table (for ``k_att``).
        solver: The validated ``[solver]`` table: ``solver.orientation_tolerance`` is the
            default of ``goal.orientation_tolerance`` (one setting, two names).
        robot: The built robot; its goal frame is ``goal.frame`` afterwards.
        allowed: Its allowed self-collision pairs (kept when the frame changes).
    """
    t = schema.table(
        t, "goal", GOAL_KEYS, required=("position",), what={"position": "3 numbers [m]"}
    )
    frame = t.get("frame", robot.ee_frame)
    frame = _string(frame, "goal.frame")
    if frame not in robot.frame_names:
        raise UnknownNameError("goal.frame", frame, robot.frame_names)
    robot = _retarget(robot, frame, allowed)
    position = schema.vector(t["position"], "goal.position", 3, "m")
    tolerance = schema.number(
        t.get("tolerance", schema.GOAL_TOLERANCE), "goal.tolerance", "m", gt=0
    )
    config: dict[str, Any] = {
        "frame": frame, "position": position, "tolerance": tolerance, "orientation": None,
        "orientation_tolerance": None, "k_ori": None,
    }
    if "orientation" not in t:
        for k in ("orientation_tolerance", "k_ori"):
            if k in t:
                raise InputError(f"goal.{k}", "has no effect without goal.orientation")
        return BuiltGoal(robot, config)
    q = quaternion(t["orientation"], "goal.orientation")
    ang_tol = schema.number(
        t.get("orientation_tolerance", solver["orientation_tolerance"]),
        "goal.orientation_tolerance", "rad", gt=0,
    )
    k_ori = t.get("k_ori")
    if k_ori is None:
        k_ori = field["k_att"] * (tolerance / ang_tol) ** 2
    k_ori = schema.number(k_ori, "goal.k_ori", "J/rad^2")
    with keyed({"field.k_ori": "goal.k_ori"}):
        ori = OrientationAttraction(np.array(q), k_ori)
    config.update({"orientation": q, "orientation_tolerance": ang_tol, "k_ori": k_ori})
    return BuiltGoal(robot, config, goal_fields=(ori,), orientation_tolerance=ang_tol)


# -- obstacles ---------------------------------------------------------------------------


def _need_3d(robot: Robot, key: str, kind: str) -> None:
    if robot.dim != 3:
        hint = "; use 'circle'" if kind == "sphere" else ""
        raise InputError(f"{key}.type", f"'{kind}' needs a spatial robot, not {robot.dim}-D{hint}")


def _coal(key: str, kind: str) -> ModuleType:
    return _import("newtonapf.geometry.coal_obstacles", f"{key}.type", kind)


def build_spheres(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`Spheres` group from ``type = "sphere"`` obstacles (radius 0 is a point)."""
    configs = []
    for key, t in entries:
        t = schema.table(t, key, ("type", "center", "radius"), required=("center",),
                         what={"center": "3 numbers [m]"})
        _need_3d(robot, key, "sphere")
        center = schema.vector(t["center"], f"{key}.center", 3, "m")
        radius = schema.number(t.get("radius", 0.0), f"{key}.radius", "m")
        configs.append({"type": "sphere", "center": center, "radius": radius})
    return BuiltObstacles(spheres_of(entries, configs), configs)


def build_capsules(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`Capsules` group: segments ``a``-``b`` with a radius."""
    a, b, r, configs = [], [], [], []
    for key, t in entries:
        t = schema.table(t, key, ("type", "a", "b", "radius"), required=("a", "b"),
                         what={"a": "3 numbers [m]", "b": "3 numbers [m]"})
        _need_3d(robot, key, "capsule")
        pa = schema.vector(t["a"], f"{key}.a", 3, "m")
        pb = schema.vector(t["b"], f"{key}.b", 3, "m")
        radius = schema.number(t.get("radius", 0.0), f"{key}.radius", "m")
        mod = _coal(key, "capsule")
        with keyed({"obstacles.start": f"{key}.a", "obstacles.end": f"{key}.b",
                    "obstacles": key}):
            mod.Capsules(np.array([pa]), np.array([pb]), radius)
        a.append(pa)
        b.append(pb)
        r.append(radius)
        configs.append({"type": "capsule", "a": pa, "b": pb, "radius": radius})
    return BuiltObstacles(mod.Capsules(np.array(a), np.array(b), np.array(r)), configs)


def build_boxes(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`Boxes` group: ``center``, full side lengths ``size``, ``orientation``."""
    centers, halves, rots, configs = [], [], [], []
    for key, t in entries:
        t = schema.table(t, key, ("type", "center", "size", "orientation"),
                         required=("center", "size"),
                         what={"center": "3 numbers [m]", "size": "3 side lengths > 0 [m]"})
        _need_3d(robot, key, "box")
        center = schema.vector(t["center"], f"{key}.center", 3, "m")
        size = schema.vector(t["size"], f"{key}.size", 3, "m", gt=0)
        q, rot = _rotation(t.get("orientation"), f"{key}.orientation")
        centers.append(center)
        halves.append([0.5 * s for s in size])
        rots.append(rot)
        configs.append({"type": "box", "center": center, "size": size, "orientation": q})
    mod = _coal(entries[0][0], "box")
    return BuiltObstacles(mod.Boxes(np.array(centers), np.array(halves), np.array(rots)), configs)


def build_halfspaces(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`HalfSpaces` group: solid ``{x : n . x <= offset}`` (n = unit ``normal``).

    The boundary is given by ``offset`` [m] or by a ``point`` on it, not both.
    """
    normals, offsets, configs = [], [], []
    for key, t in entries:
        t = schema.table(t, key, ("type", "normal", "offset", "point"), required=("normal",),
                         what={"normal": "3 numbers, the outward normal"})
        _need_3d(robot, key, "halfspace")
        n = schema.vector(t["normal"], f"{key}.normal", 3)
        point = offset = None
        if "point" in t:
            point = np.array([schema.vector(t["point"], f"{key}.point", 3, "m")])
        if "offset" in t:
            offset = schema.number(t["offset"], f"{key}.offset", "m")
        mod = _coal(key, "halfspace")
        # HalfSpaces checks the normal and that exactly one of offset and point is given.
        with keyed({"obstacles": key}):
            one = mod.HalfSpaces(np.array([n]), offsets=offset, points=point)
        normals.append(one.normals[0].tolist())
        offsets.append(float(one.offsets[0]))
        configs.append({"type": "halfspace", "normal": normals[-1], "offset": offsets[-1]})
    return BuiltObstacles(mod.HalfSpaces(np.array(normals), offsets=np.array(offsets)), configs)


def build_meshes(
    entries: list[tuple[str, Mapping[str, Any]]], robot: Robot, directory: Path
) -> BuiltObstacles:
    """One :class:`Meshes` group per mesh (each has its own scale), measured by its hull.

    Args:
        entries: ``[(key, table), ...]``.
        robot: The robot.
        directory: Folder that relative ``file`` names resolve against.
    """
    groups, configs = [], []
    for key, t in entries:
        t = schema.table(t, key, ("type", "file", "position", "orientation", "scale"),
                         required=("file",), what={"file": "a mesh file (STL, OBJ, ...)"})
        _need_3d(robot, key, "mesh")
        path = _file(t["file"], f"{key}.file", directory)
        position = schema.vector(t.get("position", [0.0, 0.0, 0.0]), f"{key}.position", 3, "m")
        q, rot = _rotation(t.get("orientation"), f"{key}.orientation")
        scale = schema.scalar_or_vector(t.get("scale", 1.0), f"{key}.scale", 3)
        mod = _coal(key, "mesh")
        # Meshes checks the scale and reads the file (naming `field` when it cannot).
        with keyed({"obstacles": key}):
            groups.append(
                mod.Meshes([path], np.array([position]), rot, scale, field=f"{key}.file")
            )
        configs.append({"type": "mesh", "file": str(path), "position": position,
                        "orientation": q, "scale": scale})
    return BuiltObstacles(groups, configs)


register_robot_type("urdf", build_urdf)
register_robot_type("chain", build_chain)
register_obstacle_type("sphere", build_spheres)
register_obstacle_type("capsule", build_capsules)
register_obstacle_type("box", build_boxes)
register_obstacle_type("halfspace", build_halfspaces)
register_obstacle_type("mesh", build_meshes)

__all__ = [
    "build_boxes",
    "build_capsules",
    "build_chain",
    "build_halfspaces",
    "build_meshes",
    "build_spatial_goal",
    "build_spheres",
    "build_urdf",
    "quaternion",
]
