"""``dynamic``: the controller among spheres that cross the way at constant velocity.

The robot (iiwa14 or Panda, picked with the rng) starts at ``"home"``; its goal is the
forward kinematics of a random configuration within the shrunk joint limits, as in
``spatial_random``. Each sphere gets a speed uniform in ``speed`` and a direction uniform
on the sphere of directions, and is aimed at a point drawn on the straight segment from
the start position of the goal frame to the goal, which it passes through at a time
uniform in ``crossing`` (default ``[0.5, 0.6 duration]`` s): it starts at that point less
``v t``. An arm that reaches its goal before a sphere crosses stops there (unless the
scene's ``control.hold``), so ``crossing = [0.1, 1.0]`` makes more encounters. Aim, time and
direction are redrawn until the sphere starts clear of the arm (at the start and at the
goal configuration) by ``rho0`` plus a margin.

The scene's ``[control]`` table has ``rate`` and ``duration``, and
``max_joint_velocity`` only when the parameter is given (the robot's own limits
otherwise).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.bench.families import base, spatial
from newtonapf.bench.families.base import Draw, Family
from newtonapf.errors import InputError
from newtonapf.scene import schema
from newtonapf.scene.schema import FIELD_DEFAULTS

EARLIEST_CROSSING = 0.5
"""Earliest crossing time [s]."""
LATEST_CROSSING = 0.6
"""Latest crossing time, as a fraction of the duration."""

DEFAULTS: dict[str, Any] = {
    "robots": list(spatial.MODELS),
    "spheres": [2, 5],
    "sphere_radius": [0.04, 0.08],
    "speed": [0.0, 0.5],
    "rate": 100.0,
    "duration": 10.0,
    "max_joint_velocity": None,
    "crossing": None,
    "limit_margin": 0.3,
    "tolerance": 0.01,
}


def _optional_speed(value: Any, key: str) -> float | None:
    if value is None:
        return None
    return schema.number(value, key, "rad/s", gt=0.0)


def _optional_window(value: Any, key: str) -> list[float] | None:
    if value is None:
        return None
    return base.real_range("s", ge=0.0)(value, key)


CHECKS: dict[str, base.Checker] = {
    "robots": base.names(spatial.MODELS),
    "spheres": base.count_range(1),
    "sphere_radius": base.real_range("m", gt=0.0),
    "speed": base.real_range("m/s", ge=0.0),
    "rate": base.real("Hz", gt=0.0),
    "duration": base.real("s", gt=0.0),
    "max_joint_velocity": _optional_speed,
    "crossing": _optional_window,
    "limit_margin": base.real("rad", ge=0.0),
    "tolerance": base.real("m", gt=0.0),
}


def relate(p: Mapping[str, Any]) -> None:
    """Rules between keys: the default crossing window ``[0.5, 0.6 duration]`` s is not empty."""
    if p["crossing"] is None and LATEST_CROSSING * p["duration"] < EARLIEST_CROSSING:
        raise InputError(
            "family_params.duration",
            f"must be >= {EARLIEST_CROSSING / LATEST_CROSSING:g} [s] (spheres cross at "
            f"{EARLIEST_CROSSING:g} to {LATEST_CROSSING:g} duration), got {p['duration']:g}",
        )


def unit_vector(rng: np.random.Generator) -> np.ndarray:
    """(3,) a direction uniform on the unit sphere."""
    z = rng.uniform(-1.0, 1.0)
    a = rng.uniform(0.0, 2.0 * math.pi)
    s = math.sqrt(1.0 - z * z)
    return np.array([s * math.cos(a), s * math.sin(a), z])


def draw(rng: np.random.Generator, params: Mapping[str, Any]) -> Draw:
    """One ``dynamic`` scene (see the module's docstring)."""
    p = DYNAMIC.check(params)
    name = p["robots"][int(rng.integers(len(p["robots"])))]
    robot = spatial.robot_model(name)
    start = robot.state(spatial.home(name))
    q_goal, goal = spatial.goal_configuration(rng, robot, p["limit_margin"])
    a, b = start.p_world_ee, goal.p_world_ee
    clearance = FIELD_DEFAULTS[0] + spatial.MARGIN
    window = p["crossing"] or (EARLIEST_CROSSING, LATEST_CROSSING * p["duration"])
    spheres, speeds = [], []
    for _ in range(base.integer(rng, p["spheres"])):
        radius = base.uniform(rng, p["sphere_radius"])
        speed = base.uniform(rng, p["speed"])
        for _ in range(spatial.TRIES):
            v = speed * unit_vector(rng)
            t_cross = base.uniform(rng, window)
            cross = a + rng.uniform(0.0, 1.0) * (b - a)
            center = cross - v * t_cross
            if all(
                spatial.capsule_gap(center, radius, robot, s) > clearance for s in (start, goal)
            ):
                spheres.append({
                    "type": "sphere", "center": center, "radius": radius, "velocity": v,
                })
                speeds.append(speed)
                break
    control: dict[str, Any] = {"rate": p["rate"], "duration": p["duration"]}
    if p["max_joint_velocity"] is not None:
        control["max_joint_velocity"] = p["max_joint_velocity"]
    scene = {
        "name": "dynamic",
        "robot": {"type": "urdf", "model": name, "q0": "home"},
        "goal": {"position": b, "tolerance": p["tolerance"]},
        "obstacles": spheres,
        "control": control,
    }
    meta = {
        "robot": name, "n_spheres": len(spheres),
        "max_speed": max(speeds, default=0.0),
        "mean_speed": float(np.mean(speeds)) if speeds else 0.0,
        **{f"goal_q{k + 1}": v for k, v in enumerate(q_goal)},
    }
    return Draw(base.plain(scene), base.plain(meta))


DYNAMIC = Family("dynamic", DEFAULTS, "control", draw, CHECKS, relate)
