"""``planar_random``: a planar chain among random circles, goals among the obstacles.

The chain has N links of total length ``reach`` with its base at the origin. Its start is
upright, or a random bend whose joint angles after the first add up to less than pi in
absolute value, so the start never crosses itself. Obstacles are circles in the arm's
workspace disk, clear of the start chain by ``rho0`` plus a margin (the loader would
refuse the start otherwise), half of them near the goal; the goal lies in the reachable
annulus, at least ``rho1`` from every obstacle's surface. A ``hard_fraction`` of scenes
put one more obstacle on the straight segment from the start tip to the goal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.bench.families import base
from newtonapf.bench.families.base import Draw, Family

START_MARGIN = 0.02
"""Extra clearance of every obstacle from the start chain beyond ``rho0`` [m]."""
GOAL_ANNULUS = (0.25, 0.9)
"""Goal distance from the base, as fractions of the reach."""
OBSTACLE_ANNULUS = (0.1, 1.0)
"""Obstacle centre distance from the base, as fractions of the reach."""
MIN_TRAVEL = 0.2
"""Least distance from the start tip to the goal, as a fraction of the reach."""
NEAR_GOAL = 0.3
"""Obstacles near the goal are at most this far beyond ``rho1`` from it [m]."""
TRIES = 200
"""Rejection-sampling attempts per placement."""
TOTAL_BEND = 2.5
"""Bound of the summed absolute joint angles 2..N of a random start [rad] (< pi)."""

DEFAULTS: dict[str, Any] = {
    "links": [10, 20],
    "reach": 3.0,
    "start": "upright",
    "obstacles": [5, 15],
    "radius": [0.0, 0.1],
    "hard_fraction": 0.3,
    "tolerance": 0.02,
    "rho0": 0.03,
    "rho1": 0.13,
    "link_radius": 0.0,
}

CHECKS: dict[str, base.Checker] = {
    "links": base.count_range(2),
    "reach": base.real("m", gt=0.0),
    "start": base.one_of(("upright", "random")),
    "obstacles": base.count_range(0),
    "radius": base.real_range("m", ge=0.0),
    "hard_fraction": base.real("", ge=0.0, le=1.0),
    "tolerance": base.real("m", gt=0.0),
    "rho0": base.real("m", ge=0.0),
    "rho1": base.real("m", gt=0.0),
    "link_radius": base.real("m", ge=0.0),
}


def chain_points(q: np.ndarray, link_length: float) -> np.ndarray:
    """Joint positions of a planar chain with its base at the origin.

    Args:
        q: (N,) joint angles [rad], each relative to the previous link.
        link_length: Length of every link [m].

    Returns:
        (N + 1, 2) positions of joints 1..N and of the tip [m].
    """
    theta = np.cumsum(q)
    steps = link_length * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def random_start(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n,) a random start [rad]: joint 1 in [0, pi], the bend of the rest under pi."""
    q = np.empty(n)
    q[0] = rng.uniform(0.0, math.pi)
    q[1:] = rng.uniform(-1.0, 1.0, n - 1) * (TOTAL_BEND / (n - 1))
    return q


def _disk_point(rng: np.random.Generator, r_lo: float, r_hi: float) -> np.ndarray:
    """(2,) a point uniform in area in the annulus ``r_lo <= |p| <= r_hi`` [m]."""
    r = math.sqrt(rng.uniform(r_lo**2, r_hi**2))
    a = rng.uniform(0.0, 2.0 * math.pi)
    return np.array([r * math.cos(a), r * math.sin(a)])


class _Placer:
    """Accepts obstacle circles clear of the start chain and of the goal."""

    def __init__(self, points: np.ndarray, goal: np.ndarray, p: Mapping[str, Any]) -> None:
        self.a, self.b = points[:-1], points[1:]
        self.goal = goal
        self.start_clear = p["rho0"] + p["link_radius"] + START_MARGIN
        self.goal_clear = p["rho1"] + p["link_radius"]

    def ok(self, center: np.ndarray, radius: float) -> bool:
        if base.point_segment_distance(center, self.a, self.b).min() < radius + self.start_clear:
            return False
        return bool(np.linalg.norm(center - self.goal) >= radius + self.goal_clear)


def draw(rng: np.random.Generator, params: Mapping[str, Any]) -> Draw:
    """One ``planar_random`` scene (see the module's docstring)."""
    p = PLANAR_RANDOM.check(params)
    n = base.integer(rng, p["links"])
    reach = p["reach"]
    link_length = reach / n
    upright = p["start"] == "upright"
    q0 = np.r_[math.pi / 2, np.zeros(n - 1)] if upright else random_start(rng, n)
    points = chain_points(q0, link_length)
    tip = points[-1]
    m = base.integer(rng, p["obstacles"])
    hard = bool(rng.random() < p["hard_fraction"]) and m >= 1  # the blocker is one of the m

    goal, blocker = None, None
    for _ in range(TRIES):
        g = _disk_point(rng, GOAL_ANNULUS[0] * reach, GOAL_ANNULUS[1] * reach)
        if np.linalg.norm(g - tip) < MIN_TRAVEL * reach:
            continue
        if not hard:
            goal = g
            break
        radius = base.uniform(rng, p["radius"])
        center = tip + rng.uniform(0.35, 0.65) * (g - tip)
        if _Placer(points, g, p).ok(center, radius):
            goal, blocker = g, (center, radius)
            break
    if goal is None:  # no goal with a blocker fits (a tiny reach): an easy scene
        hard = False
        goal = _disk_point(rng, GOAL_ANNULUS[0] * reach, GOAL_ANNULUS[1] * reach)

    placer = _Placer(points, goal, p)
    circles = [blocker] if blocker is not None else []
    for i in range(m - len(circles)):
        radius = base.uniform(rng, p["radius"])
        for _ in range(TRIES):
            if i % 2 == 0:  # around the goal
                d = radius + placer.goal_clear + rng.uniform(0.0, NEAR_GOAL)
                a = rng.uniform(0.0, 2.0 * math.pi)
                center = goal + d * np.array([math.cos(a), math.sin(a)])
            else:
                center = _disk_point(
                    rng, OBSTACLE_ANNULUS[0] * reach, OBSTACLE_ANNULUS[1] * reach
                )
            if placer.ok(center, radius):
                circles.append((center, radius))
                break

    scene = {
        "name": "planar_random",
        "robot": {
            "type": "planar",
            "links": n,
            "link_length": link_length,
            "base": [0.0, 0.0],
            "q0": "upright" if upright else q0,
            "link_radius": p["link_radius"],
        },
        "goal": {"position": goal, "tolerance": p["tolerance"]},
        "field": {"rho0": p["rho0"], "rho1": p["rho1"]},
        "obstacles": [{"type": "circle", "center": c, "radius": r} for c, r in circles],
    }
    meta = {"n_links": n, "n_obstacles": len(circles), "hard": hard, "robot": "planar"}
    return Draw(base.plain(scene), base.plain(meta))


def relate(p: Mapping[str, Any]) -> None:
    """Rules between keys: ``rho1 > rho0``."""
    base.check_band(p, "rho0", "rho1")


PLANAR_RANDOM = Family("planar_random", DEFAULTS, "plan", draw, CHECKS, relate)
