"""``spatial_random``: iiwa14 and Panda among random spheres and boxes, goals from FK.

Scene i picks one of ``robots`` with the rng, starts at its ``"home"`` pose and aims the
goal frame at the forward kinematics of a configuration drawn uniformly within the
joint limits shrunk by ``limit_margin``: reachable by construction. A goal configuration
is redrawn while it is in self-collision (within ``field.self_collision.rho0`` of an
allowed-to-check capsule pair) or puts a capsule below the floor plane ``z = 0``.
Obstacles are placed 0.3-0.8 m from the base axis at heights 0.1-1.0 m, clear of the
arm's capsules both at the start and at the goal configuration by ``rho0`` plus a margin
(a box counts as its bounding sphere), so the start is accepted and the goal pose is free.

The robot models are the scene builder's own (:class:`PinocchioRobot` from the shipped
URDF, with the model's allowed pairs and end-effector frame), built once per process.
Self-collision is left to the scene default (enabled), as in the shipped scenes.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from newtonapf.bench.families import base
from newtonapf.bench.families.base import Draw, Family
from newtonapf.scene.schema import FIELD_DEFAULTS, SELF_COLLISION_DEFAULTS

MODELS = ("iiwa14", "panda")
"""The shipped models a family may pick."""
RADIAL = (0.3, 0.8)
"""Obstacle centre distance from the base axis [m]."""
HEIGHT = (0.1, 1.0)
"""Obstacle centre height [m]."""
MARGIN = 0.02
"""Clearance of obstacles from the arm beyond ``rho0`` [m], at the start and at the goal."""
TRIES = 200
"""Rejection-sampling attempts per goal configuration or obstacle."""

DEFAULTS: dict[str, Any] = {
    "robots": list(MODELS),
    "spheres": [2, 6],
    "sphere_radius": [0.04, 0.12],
    "boxes": [0, 2],
    "box_size": [0.05, 0.2],
    "limit_margin": 0.3,
    "tolerance": 0.01,
}

CHECKS: dict[str, base.Checker] = {
    "robots": base.names(MODELS),
    "spheres": base.count_range(0),
    "sphere_radius": base.real_range("m", gt=0.0),
    "boxes": base.count_range(0),
    "box_size": base.real_range("m", gt=0.0),
    "limit_margin": base.real("rad", ge=0.0),
    "tolerance": base.real("m", gt=0.0),
}


@functools.cache
def robot_model(name: str) -> Any:
    """The scene builder's model of a shipped robot (a :class:`PinocchioRobot`), cached.

    Args:
        name: ``"iiwa14"`` or ``"panda"``.
    """
    from newtonapf import robots
    from newtonapf.kinematics.pinocchio_robot import PinocchioRobot

    return PinocchioRobot.from_urdf(
        robots.urdf_path(name), ee_frame=robots.DEFAULT_EE[name],
        allowed_pairs=robots.DEFAULT_ALLOWED[name],
    )


def home(name: str) -> np.ndarray:
    """(7,) the model's ``"home"`` pose [rad] (:func:`newtonapf.robots.home`)."""
    from newtonapf.robots import home as robot_home

    return robot_home(name)


def self_clear(robot: Any, state: Any, rho0: float) -> bool:
    """Whether every checked capsule pair is more than ``rho0`` [m] apart at ``state``.

    Measured exactly by the world's own self-collision distances (no broad phase).
    """
    from newtonapf.geometry.proximity import World

    gaps = World(robot, []).proximity(state, math.inf, math.inf).self_rho
    return bool(gaps.size == 0 or gaps.min() > rho0)


def above_floor(robot: Any, state: Any) -> bool:
    """Whether every capsule but the base's lies above ``z = 0`` at ``state``."""
    moving = robot.link_joint > 0
    low = np.minimum(state.seg_a[:, 2], state.seg_b[:, 2]) - robot.radii
    return bool(low[moving].min() >= 0.0)


def goal_configuration(
    rng: np.random.Generator, robot: Any, margin: float
) -> tuple[np.ndarray, Any]:
    """A goal configuration and its state: uniform within the limits less ``margin``.

    Redrawn (at most :data:`TRIES` times, then the last is kept) while it is in
    self-collision or below the floor.

    Args:
        rng: The draw's generator.
        robot: A :class:`PinocchioRobot`.
        margin: Shrinks every joint range at both ends [rad]; capped at a quarter of it.

    Returns:
        q: (nq,) the configuration [rad].
        state: The robot's state there (``state.p_world_ee`` is the goal position).
    """
    span = robot.upper - robot.lower
    m = np.minimum(margin, 0.25 * np.where(np.isfinite(span), span, 2.0 * math.pi))
    lo = np.where(np.isfinite(robot.lower), robot.lower + m, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper - m, math.pi)
    for _ in range(TRIES):
        q = rng.uniform(lo, hi)
        state = robot.state(q)
        if above_floor(robot, state) and self_clear(robot, state, SELF_COLLISION_DEFAULTS[0]):
            break
    return q, state


def capsule_gap(center: np.ndarray, radius: float, robot: Any, state: Any) -> float:
    """Least distance from a ball to the robot's capsules at ``state`` [m] (< 0: overlap)."""
    d = base.point_segment_distance(center, state.seg_a, state.seg_b) - robot.radii
    return float(d.min() - radius)


def workspace_point(rng: np.random.Generator) -> np.ndarray:
    """(3,) a point 0.3-0.8 m from the base axis (uniform in area), 0.1-1.0 m high."""
    r = math.sqrt(rng.uniform(RADIAL[0] ** 2, RADIAL[1] ** 2))
    a = rng.uniform(0.0, 2.0 * math.pi)
    return np.array([r * math.cos(a), r * math.sin(a), rng.uniform(*HEIGHT)])


def place(
    rng: np.random.Generator,
    robot: Any,
    states: Sequence[Any],
    clearance: float,
    make: Any,
) -> Any:
    """One obstacle drawn by ``make`` that clears the robot at every state, or None.

    Args:
        rng: The draw's generator.
        robot: The robot.
        states: Robot states the obstacle must clear (start, goal).
        clearance: Least gap to every capsule [m].
        make: ``rng -> (obstacle table, centre (3,), bounding radius)``.
    """
    for _ in range(TRIES):
        table, center, bound = make(rng)
        if all(capsule_gap(center, bound, robot, s) > clearance for s in states):
            return table
    return None


def sphere_maker(radius: Sequence[float]) -> Any:
    """``make`` for :func:`place`: a sphere of radius uniform in ``radius`` [m]."""

    def make(rng: np.random.Generator) -> tuple[dict[str, Any], np.ndarray, float]:
        r = base.uniform(rng, radius)
        c = workspace_point(rng)
        return {"type": "sphere", "center": c, "radius": r}, c, r

    return make


def box_maker(size: Sequence[float]) -> Any:
    """``make`` for :func:`place`: an axis-aligned box, each side uniform in ``size`` [m]."""

    def make(rng: np.random.Generator) -> tuple[dict[str, Any], np.ndarray, float]:
        s = np.array([base.uniform(rng, size) for _ in range(3)])
        c = workspace_point(rng)
        return {"type": "box", "center": c, "size": s}, c, 0.5 * float(np.linalg.norm(s))

    return make


def draw(rng: np.random.Generator, params: Mapping[str, Any]) -> Draw:
    """One ``spatial_random`` scene (see the module's docstring)."""
    p = SPATIAL_RANDOM.check(params)
    name = p["robots"][int(rng.integers(len(p["robots"])))]
    robot = robot_model(name)
    start = robot.state(home(name))
    q_goal, goal = goal_configuration(rng, robot, p["limit_margin"])
    clearance = FIELD_DEFAULTS[0] + MARGIN
    obstacles = []
    for count, make in (
        (base.integer(rng, p["spheres"]), sphere_maker(p["sphere_radius"])),
        (base.integer(rng, p["boxes"]), box_maker(p["box_size"])),
    ):
        for _ in range(count):
            table = place(rng, robot, (start, goal), clearance, make)
            if table is not None:
                obstacles.append(table)
    n_spheres = sum(o["type"] == "sphere" for o in obstacles)
    scene = {
        "name": "spatial_random",
        "robot": {"type": "urdf", "model": name, "q0": "home"},
        "goal": {"position": goal.p_world_ee, "tolerance": p["tolerance"]},
        "obstacles": obstacles,
    }
    meta = {
        "robot": name, "n_spheres": n_spheres, "n_boxes": len(obstacles) - n_spheres,
        "n_obstacles": len(obstacles),
        **{f"goal_q{k + 1}": v for k, v in enumerate(q_goal)},
    }
    return Draw(base.plain(scene), base.plain(meta))


SPATIAL_RANDOM = Family("spatial_random", DEFAULTS, "plan", draw, CHECKS)
