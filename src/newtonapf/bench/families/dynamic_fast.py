"""``dynamic_fast``: fast spheres aimed at the arm's own links, with acceleration limits on.

The robot (iiwa14 or Panda, picked with the rng) starts at ``"home"``; its goal is the
forward kinematics of a random configuration within the shrunk joint limits, as in
``spatial_random``: a pose (position and orientation, wxyz) for the robots named in
``pose_goals`` (the Panda by default: NEO's servo needs one), a position otherwise.

Each scene draws one speed band from ``bands`` (each equally likely; default 0-0.5,
0.5-1.0 and 1.0-1.6 m/s, 1.6 m/s being ISO 13855's walking speed) and 1-3 spheres of
radius 0.05-0.12 m, each with a speed uniform in that band. Each sphere is aimed at a
point on the arm: a capsule drawn uniformly among those carried by the joints
``aim_joints`` (default 3-7: from the upper arm to the hand), and a point drawn
uniformly on its axis at the start configuration. The base's and the shoulder's
capsules (joints 0-2) are left out by default: they lie on or next to the axes of the
joints that carry them, so turning those joints hardly moves them, and a sphere aimed
there cannot be escaped by any motion. For the same reason the sphere's whole line
must miss their zones (``rho0`` and the sphere's radius around them) too.

The sphere moves at constant velocity along a direction uniform on the sphere of
directions, its centre passing through the aimed point. Its *arrival* is the first
time it enters the forbidden zone (``rho0``) of the unmoved arm: uniform in ``arrival``
(0.5-1.5 s), whatever its speed, so every band leaves the arm the same time to react.
Along the line, each capsule's zone is one interval (the distance from a point moving
on a line to a segment is convex); the entry is the start of the earliest, found on a
5 mm grid and refined by golden section and bisection. The centre passes the aimed
point ``depth / speed`` later. Speed, direction, arrival and aim are redrawn together
until the sphere starts above the floor plane (centre ``z >= 0``) and clear by ``rho0``
plus 5 mm of the unmoved arm (a very slow sphere starts too close to its entry) and of
the arm at the goal configuration (so that the loader accepts the goal).

The scene's ``[control]`` table: ``rate`` (100 Hz), ``duration`` (6 s), ``hold``
(true: the run lasts the whole duration) and, with ``acceleration_limits``, the
maker's joint acceleration limits in ``max_joint_acceleration`` (Franka's for the
Panda: 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2; 10 rad/s^2 for the iiwa14). Joint speed
limits are the URDF's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.bench.families import base, spatial
from newtonapf.bench.families.base import Draw, Family
from newtonapf.bench.families.dynamic import unit_vector
from newtonapf.errors import InputError
from newtonapf.scene import schema
from newtonapf.scene.schema import FIELD_DEFAULTS

ACCELERATION: dict[str, list[float]] = {
    "panda": [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    "iiwa14": [10.0] * 7,
}
"""Joint acceleration limits [rad/s^2] per shipped robot: Franka's datasheet for the Panda;
KUKA publishes none for the iiwa14, which gets 10 rad/s^2 on every joint."""

BANDS = [[0.0, 0.5], [0.5, 1.0], [1.0, 1.6]]
"""Default speed bands [m/s]."""

DEFAULTS: dict[str, Any] = {
    "robots": list(spatial.MODELS),
    "spheres": [1, 3],
    "sphere_radius": [0.05, 0.12],
    "aim_joints": [3, 7],
    "bands": BANDS,
    "arrival": [0.5, 1.5],
    "rate": 100.0,
    "duration": 6.0,
    "hold": True,
    "acceleration_limits": True,
    "pose_goals": ["panda"],
    "limit_margin": 0.3,
    "tolerance": 0.01,
    "orientation_tolerance": 0.02,
}


def _bands(value: Any, key: str) -> list[list[float]]:
    """Checker of a non-empty array of ``[lo, hi]`` speed bands [m/s], ``0 <= lo < hi``."""
    if not isinstance(value, (list, tuple)) or not value:
        raise InputError(key, f"must be a non-empty array of [lo, hi] bands [m/s], got "
                         f"{schema.describe(value)}")
    out = []
    for i, band in enumerate(value):
        lo, hi = base.real_range("m/s", ge=0.0)(band, f"{key}[{i}]")
        if not hi > lo:
            raise InputError(f"{key}[{i}]", f"must be [lo, hi] with lo < hi, got [{lo:g}, {hi:g}]")
        out.append([lo, hi])
    return out


def _robot_names(value: Any, key: str) -> list[str]:
    """Checker of an array (possibly empty) of shipped model names."""
    if not isinstance(value, (list, tuple)):
        raise InputError(key, f"must be an array of {', '.join(spatial.MODELS)}; got "
                         f"{schema.describe(value)}")
    return [schema.choice(v, f"{key}[{i}]", spatial.MODELS) for i, v in enumerate(value)]


def _flag(value: Any, key: str) -> bool:
    return schema.boolean(value, key)


CHECKS: dict[str, base.Checker] = {
    "robots": base.names(spatial.MODELS),
    "spheres": base.count_range(1),
    "sphere_radius": base.real_range("m", gt=0.0),
    "aim_joints": base.count_range(1),
    "bands": _bands,
    "arrival": base.real_range("s", gt=0.0),
    "rate": base.real("Hz", gt=0.0),
    "duration": base.real("s", gt=0.0),
    "hold": _flag,
    "acceleration_limits": _flag,
    "pose_goals": _robot_names,
    "limit_margin": base.real("rad", ge=0.0),
    "tolerance": base.real("m", gt=0.0),
    "orientation_tolerance": base.real("rad", gt=0.0),
}


def relate(p: Mapping[str, Any]) -> None:
    """Rules between keys: every sphere arrives within the run."""
    if p["arrival"][1] >= p["duration"]:
        raise InputError(
            "family_params.arrival",
            f"must end before the duration {p['duration']:g} [s], got {p['arrival'][1]:g}",
        )


def quaternion_wxyz(r: np.ndarray) -> list[float]:
    """(4,) the unit quaternion (w, x, y, z) of a (3, 3) rotation matrix, ``w >= 0``."""
    import pinocchio as pin

    x, y, z, w = np.asarray(pin.Quaternion(np.asarray(r, float)).coeffs(), float)
    q = np.array([w, x, y, z])
    return list(q if w >= 0.0 else -q)


def aim_point(
    rng: np.random.Generator, robot: Any, state: Any, joints: list[int]
) -> tuple[np.ndarray, int]:
    """A point on a capsule's axis at ``state``: (3,) [m], and the capsule's index.

    The capsule is uniform among those carried by joints ``joints[0]..joints[1]``
    (pinocchio joint ids, 1 = the first joint), the point uniform along its axis.

    Raises:
        InputError: Naming ``family_params.aim_joints`` when no capsule qualifies.
    """
    lo, hi = joints
    moving = np.flatnonzero((robot.link_joint >= lo) & (robot.link_joint <= hi))
    if moving.size == 0:
        raise InputError("family_params.aim_joints",
                         f"no capsule of the robot is carried by joints {lo}-{hi}")
    i = int(moving[rng.integers(moving.size)])
    s = rng.uniform(0.0, 1.0)
    return state.seg_a[i] + s * (state.seg_b[i] - state.seg_a[i]), i


START_MARGIN = 0.005
"""A sphere starts clear of the unmoved arm's forbidden zone by this much [m]."""
REACH = 3.0
"""How far back along its line the entry into the arm's zone is looked for [m]."""
GRID = 0.005
"""Spacing of the first search for the entry [m]."""


def _gaps(robot: Any, state: Any, points: np.ndarray, pad: float) -> np.ndarray:
    """(L, M) gaps: each point's (M, 3) distance to each capsule less its radius and ``pad``.

    All in [m], at ``state``.
    """
    from newtonapf.geometry.segments import closest_on_segments_to_points

    _, closest = closest_on_segments_to_points(state.seg_a, state.seg_b, points)
    return np.linalg.norm(closest - points[None], axis=2) - robot.radii[:, None] - pad


def entry_depth(
    robot: Any, state: Any, aim: np.ndarray, direction: np.ndarray, pad: float
) -> float:
    """How far before the aimed point a sphere moving along ``direction`` enters the zone.

    The depth is in [m]. The centre passes ``aim - s direction``, ``s`` from
    :data:`REACH` down to 0; the zone of capsule i is where its gap (axis distance less
    its radius and ``pad``: the sphere's radius plus ``rho0``) is <= 0, an interval in
    ``s`` since the gap is convex along a line. The result is the largest ``s`` inside
    any of them.

    Args:
        robot: The robot.
        state: The unmoved arm's state.
        aim: (3,) a point inside the zone [m].
        direction: (3,) unit direction of motion.
        pad: Sphere radius plus ``rho0`` [m].
    """
    s = np.arange(0.0, REACH + GRID, GRID)
    gaps = _gaps(robot, state, aim[None] - s[:, None] * direction[None], pad)  # (L, S)
    n = gaps.shape[0]
    rows = np.arange(n)

    def gap(x: np.ndarray) -> np.ndarray:  # (L,) each capsule's gap at its own s
        return _gaps(robot, state, aim[None] - x[:, None] * direction[None], pad)[rows, rows]

    k = np.argmin(gaps, axis=1)
    lo, hi = s[np.maximum(k - 1, 0)], s[np.minimum(k + 1, s.size - 1)]
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(30):  # each capsule's least gap, by golden section
        x1, x2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
        left = gap(x1) < gap(x2)
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
    s_min = 0.5 * (lo + hi)
    inside = (gap(s_min) <= 0.0) & (gap(np.full(n, REACH)) > 0.0)
    if not inside.any():
        return 0.0
    lo, hi = s_min, np.full(n, REACH)  # gap(lo) <= 0 < gap(hi): the interval's far end
    for _ in range(42):
        mid = 0.5 * (lo + hi)
        into = gap(mid) <= 0.0
        lo, hi = np.where(into, mid, lo), np.where(into, hi, mid)
    return float(hi[inside].max())


def misses(
    robot: Any, state: Any, aim: np.ndarray, direction: np.ndarray, pad: float,
    capsules: np.ndarray,
) -> bool:
    """Whether the whole line through ``aim`` along ``direction`` stays out of the zones.

    The zones are those of ``capsules`` (indices) at ``state``: distance to the axis
    greater than the capsule's radius plus ``pad`` [m], exactly (segment-segment
    distance to the line cut at :data:`REACH` either side, beyond the arm's reach).
    """
    from newtonapf.geometry.segments import closest_between_segments

    if capsules.size == 0:
        return True
    n = capsules.size
    a = np.repeat((aim - REACH * direction)[None], n, 0)
    b = np.repeat((aim + REACH * direction)[None], n, 0)
    _, _, p1, p2 = closest_between_segments(state.seg_a[capsules], state.seg_b[capsules], a, b)
    gap = np.linalg.norm(p1 - p2, axis=1) - robot.radii[capsules] - pad
    return bool(gap.min() > 0.0)


def draw(rng: np.random.Generator, params: Mapping[str, Any]) -> Draw:
    """One ``dynamic_fast`` scene (see the module's docstring)."""
    p = DYNAMIC_FAST.check(params)
    name = p["robots"][int(rng.integers(len(p["robots"])))]
    robot = spatial.robot_model(name)
    start = robot.state(spatial.home(name))
    q_goal, goal_state = spatial.goal_configuration(rng, robot, p["limit_margin"])
    band_index = int(rng.integers(len(p["bands"])))
    band = p["bands"][band_index]
    rho0 = FIELD_DEFAULTS[0]
    fixed = np.flatnonzero(robot.link_joint < p["aim_joints"][0])
    spheres, speeds, arrivals, passes, aims = [], [], [], [], []
    for _ in range(base.integer(rng, p["spheres"])):
        radius = base.uniform(rng, p["sphere_radius"])
        for _ in range(spatial.TRIES):
            speed = base.uniform(rng, band)
            u = unit_vector(rng)
            t_arrive = base.uniform(rng, p["arrival"])
            aim, link = aim_point(rng, robot, start, p["aim_joints"])
            if speed <= 0.0:
                continue
            if not misses(robot, start, aim, u, radius + rho0, fixed):
                continue
            depth = entry_depth(robot, start, aim, u, radius + rho0)
            t_pass = t_arrive + depth / speed
            center = aim - u * speed * t_pass
            gap = min(spatial.capsule_gap(center, radius, robot, st) for st in (start, goal_state))
            if center[2] >= 0.0 and gap > rho0 + START_MARGIN:
                spheres.append({
                    "type": "sphere", "center": center, "radius": radius,
                    "velocity": u * speed,
                })
                speeds.append(speed)
                arrivals.append(t_arrive)
                passes.append(t_pass)
                aims.append(robot.link_names[link])
                break
    control: dict[str, Any] = {"rate": p["rate"], "duration": p["duration"], "hold": p["hold"]}
    if p["acceleration_limits"]:
        control["max_joint_acceleration"] = ACCELERATION[name]
    goal: dict[str, Any] = {"position": goal_state.p_world_ee, "tolerance": p["tolerance"]}
    pose = name in p["pose_goals"]
    if pose:
        goal["orientation"] = quaternion_wxyz(goal_state.R_world_ee)
        goal["orientation_tolerance"] = p["orientation_tolerance"]
    scene = {
        "name": "dynamic_fast",
        "robot": {"type": "urdf", "model": name, "q0": "home"},
        "goal": goal,
        "obstacles": spheres,
        "control": control,
    }
    meta = {
        "robot": name, "n_spheres": len(spheres), "band": band_index,
        "band_lo": band[0], "band_hi": band[1],
        "max_speed": max(speeds, default=0.0),
        "min_speed": min(speeds, default=0.0),
        "first_arrival": min(arrivals) if arrivals else None,
        "last_arrival": max(arrivals) if arrivals else None,
        "last_pass": max(passes) if passes else None,
        "aims": ",".join(aims), "pose_goal": pose, "tolerance": p["tolerance"],
        "orientation_tolerance": p["orientation_tolerance"],
        **{f"goal_q{k + 1}": v for k, v in enumerate(q_goal)},
    }
    return Draw(base.plain(scene), base.plain(meta))


DYNAMIC_FAST = Family("dynamic_fast", DEFAULTS, "control", draw, CHECKS, relate)
