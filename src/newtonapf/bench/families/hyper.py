"""``hyper_redundant``: planar and spatial chains of 10 to 200 links among obstacles.

Scene i is a planar chain or a spatial one (``kind``; with ``"both"`` the rng picks),
with N links drawn log-uniformly from ``links`` (or uniformly from ``links_choices``
when that is given) and a total length ``reach`` whatever N, so the links get shorter
as N grows. Both start straight up.

- Planar: a ``planar_random`` scene with N links, segments, no hard obstacle.
- Spatial: the chain of ``scenes/chain20_spheres.toml`` (axes y, z, y, ...; base turned
  so the chain points up; ``|q_i| <= joint_limit``), capsules of radius
  ``min(0.02, 0.2 link_length)``: a thin tube. Its goal is the tip's forward kinematics
  at a smooth random bend: a total bend uniform in [1, 3] rad (< pi, so the chain never
  crosses itself) split over the joints with a sparse Dirichlet law (a few strong
  bends), each joint at least ``joint_limits.rho1`` inside its limit. Spheres are
  placed half around the goal, half in the upper half of the reach ball, clear of the
  chain at its start and at its goal by ``rho0`` plus a margin.

The self-collision band shrinks with the links, ``rho0 = min(0.01, link_length / 4)`` and
``rho1 = min(0.05, link_length / 2)`` [m] (the scene defaults up to 20 links of 0.1 m):
at the defaults, links i and i + 2 of a straight chain of 200 links of 0.01 m would
already be inside ``rho0`` of each other and the loader would refuse every start.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from newtonapf.bench.families import base, planar, spatial
from newtonapf.bench.families.base import Draw, Family
from newtonapf.scene.schema import FIELD_DEFAULTS, JOINT_LIMIT_DEFAULTS

UP = (math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0)
"""Base orientation ``wxyz`` that turns the chain's x axis up (+z)."""
BEND = (1.0, 3.0)
"""Total bend of a spatial goal configuration [rad]."""
SPARSITY = 0.3
"""Dirichlet concentration of the bend over the joints (< 1: a few strong bends)."""
SHELL = (0.2, 1.0)
"""Distance of free spheres from the base, as fractions of the reach."""

DEFAULTS: dict[str, Any] = {
    "kind": "both",
    "links": [10, 200],
    "links_choices": [],
    "reach": 2.0,
    "obstacles": [3, 8],
    "radius": [0.02, 0.1],
    "joint_limit": 2.0,
    "tolerance": 0.02,
}

CHECKS: dict[str, base.Checker] = {
    "kind": base.one_of(("planar", "spatial", "both")),
    "links": base.count_range(2),
    "links_choices": base.integers(2),
    "reach": base.real("m", gt=0.0),
    "obstacles": base.count_range(0),
    "radius": base.real_range("m", ge=0.0),
    "joint_limit": base.real("rad", gt=JOINT_LIMIT_DEFAULTS[1]),
    "tolerance": base.real("m", gt=0.0),
}


def self_band(link_length: float) -> dict[str, float]:
    """``[field.self_collision]`` rho0 and rho1 for links of ``link_length`` [m]."""
    return {"rho0": min(0.01, 0.25 * link_length), "rho1": min(0.05, 0.5 * link_length)}


def link_radius(link_length: float) -> float:
    """Capsule radius of a spatial chain's links [m]: a thin tube."""
    return min(0.02, 0.2 * link_length)


@functools.lru_cache(maxsize=64)
def chain_model(n: int, link_length: float, joint_limit: float) -> Any:
    """The scene builder's model of the upright chain (a :class:`PinocchioRobot`), cached."""
    from newtonapf.fields.orientation import quaternion_to_matrix
    from newtonapf.kinematics.chain import spatial_chain
    from newtonapf.scene.spatial import quaternion

    rot = quaternion_to_matrix(np.array(quaternion(list(UP), "robot.base_orientation")))
    return spatial_chain(
        n, link_length, link_radius(link_length), (0.0, 0.0, 0.0), rot, joint_limit=joint_limit
    )


def bent_configuration(rng: np.random.Generator, n: int, limit: float) -> np.ndarray:
    """(n,) a smooth bend [rad]: summed ``|q_i|`` in :data:`BEND`, ``|q_i| < limit``."""
    total = base.uniform(rng, BEND)
    share = rng.dirichlet(np.full(n, SPARSITY))
    sign = rng.choice([-1.0, 1.0], size=n)
    return np.clip(sign * total * share, -limit, limit)


def _spatial(rng: np.random.Generator, n: int, p: Mapping[str, Any]) -> tuple[dict, int]:
    reach = p["reach"]
    length = reach / n
    robot = chain_model(n, length, p["joint_limit"])
    start = robot.state(np.zeros(n))
    inner = p["joint_limit"] - JOINT_LIMIT_DEFAULTS[1]
    for _ in range(spatial.TRIES):
        goal = robot.state(bent_configuration(rng, n, inner))
        low = min(goal.seg_a[:, 2].min(), goal.seg_b[:, 2].min())
        far = np.linalg.norm(goal.p_world_ee - start.p_world_ee) >= planar.MIN_TRAVEL * reach
        if low >= 0.0 and far:
            break
    target = goal.p_world_ee
    clear_start = FIELD_DEFAULTS[0] + spatial.MARGIN
    clear_goal = FIELD_DEFAULTS[1]

    def make(i: int):
        def around(rng: np.random.Generator) -> tuple[dict, np.ndarray, float]:
            r = base.uniform(rng, p["radius"])
            if i % 2 == 0:
                d = r + clear_goal + rng.uniform(0.0, planar.NEAR_GOAL)
                c = target + d * _direction(rng)
            else:
                shell = rng.uniform(SHELL[0] ** 3, SHELL[1] ** 3) ** (1.0 / 3.0)  # by volume
                c = _direction(rng, up=True) * reach * shell
            return {"type": "sphere", "center": c, "radius": r}, c, r

        return around

    obstacles = []
    for i in range(base.integer(rng, p["obstacles"])):
        for _ in range(spatial.TRIES):
            table, c, r = make(i)(rng)
            if (spatial.capsule_gap(c, r, robot, start) > clear_start
                    and spatial.capsule_gap(c, r, robot, goal) > clear_start
                    and np.linalg.norm(c - target) >= r + clear_goal):
                obstacles.append(table)
                break
    scene = {
        "name": "hyper_redundant",
        "robot": {
            "type": "chain", "links": n, "link_length": length,
            "link_radius": link_radius(length), "base": [0.0, 0.0, 0.0],
            "base_orientation": list(UP), "joint_limit": p["joint_limit"], "q0": "straight",
        },
        "goal": {"position": target, "tolerance": p["tolerance"]},
        "field": {"self_collision": self_band(length)},
        "obstacles": obstacles,
    }
    return scene, len(obstacles)


def _direction(rng: np.random.Generator, up: bool = False) -> np.ndarray:
    """(3,) a unit vector uniform on the sphere (on its upper half with ``up``)."""
    z = rng.uniform(0.0 if up else -1.0, 1.0)
    a = rng.uniform(0.0, 2.0 * math.pi)
    s = math.sqrt(1.0 - z * z)
    return np.array([s * math.cos(a), s * math.sin(a), z])


def _planar(rng: np.random.Generator, n: int, p: Mapping[str, Any]) -> tuple[dict, int]:
    d = planar.draw(rng, {
        "links": n, "reach": p["reach"], "start": "upright", "obstacles": p["obstacles"],
        "radius": p["radius"], "hard_fraction": 0.0, "tolerance": p["tolerance"],
        "link_radius": 0.0,
    })
    scene = dict(d.scene)
    scene["name"] = "hyper_redundant"
    scene["field"] = {**scene["field"], "self_collision": self_band(p["reach"] / n)}
    return scene, d.meta["n_obstacles"]


def draw(rng: np.random.Generator, params: Mapping[str, Any]) -> Draw:
    """One ``hyper_redundant`` scene (see the module's docstring)."""
    p = HYPER_REDUNDANT.check(params)
    kind = p["kind"]
    if kind == "both":
        kind = "planar" if rng.random() < 0.5 else "spatial"
    if p["links_choices"]:
        n = int(p["links_choices"][int(rng.integers(len(p["links_choices"])))])
    else:
        n = base.log_integer(rng, p["links"])
    scene, m = (_planar if kind == "planar" else _spatial)(rng, n, p)
    return Draw(base.plain(scene), {"n_links": n, "kind": kind, "n_obstacles": m})


HYPER_REDUNDANT = Family("hyper_redundant", DEFAULTS, "plan", draw, CHECKS)
