"""Shared fixtures and independent reference implementations for the test suite.

Everything here is written without calling the code under test where it would check
itself: forward kinematics is a plain loop over links, distances are brute-force sampled,
Jacobians are central finite differences or complex steps.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import settings

from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kinematics import PlanarChain
from newtonapf.problem import Problem

# Hypothesis draws the same examples on every run (CI starts from a fresh clone, with no
# example database): a property that fails, fails every time and names its example.
# HYPOTHESIS_PROFILE=explore draws new ones.
settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

# --------------------------------------------------------------------------------------
# Independent planar kinematics (works for real and complex q, for complex steps).
# --------------------------------------------------------------------------------------


def fk_joints(lengths: np.ndarray, base: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(N + 1, 2) joint positions by summing l_i (cos, sin) of cumulative angles."""
    n = len(lengths)
    dtype = np.result_type(q, float)
    out = np.zeros((n + 1, 2), dtype=dtype)
    out[0] = base
    angle = 0.0
    for i in range(n):
        angle = angle + q[i]
        out[i + 1, 0] = out[i, 0] + lengths[i] * np.cos(angle)
        out[i + 1, 1] = out[i, 1] + lengths[i] * np.sin(angle)
    return out


def fk_points(
    lengths: np.ndarray, base: np.ndarray, q: np.ndarray, links: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """(m, 2) points at parameter t in [0, 1] along the given links' axes."""
    j = fk_joints(lengths, base, q)
    links = np.asarray(links, dtype=int)
    t = np.asarray(t, dtype=float)
    return j[links] + t[:, None] * (j[links + 1] - j[links])


def fk_path(lengths: np.ndarray, base: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """(T, N + 1, 2) joint positions along many configurations (vectorised, for sampling)."""
    theta = np.cumsum(qs, axis=1)
    steps = lengths[None, :, None] * np.stack((np.cos(theta), np.sin(theta)), axis=2)
    out = np.zeros((qs.shape[0], len(lengths) + 1, 2))
    out[:, 0] = base
    out[:, 1:] = base + np.cumsum(steps, axis=1)
    return out


def link_params(seg_a: np.ndarray, seg_b: np.ndarray, links: np.ndarray, points: np.ndarray):
    """(m,) parameter t of world points lying on the given links' axes."""
    a, b = seg_a[links], seg_b[links]
    ab = b - a
    return np.einsum("md,md->m", points - a, ab) / np.einsum("md,md->m", ab, ab)


# --------------------------------------------------------------------------------------
# Differentiation helpers.
# --------------------------------------------------------------------------------------


def central_fd(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float = 1e-6):
    """Central finite-difference Jacobian of f at x: shape f(x).shape + x.shape."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    out = np.zeros(f0.shape + x.shape)
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = h
        out[(...,) + i] = (np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h)
    return out


def fd_hessian(f: Callable[[np.ndarray], float], x: np.ndarray, h: float = 1e-4):
    """Central second differences of a scalar function (no gradient needed)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei = np.zeros(n)
            ej = np.zeros(n)
            ei[i] = h
            ej[j] = h
            out[i, j] = (
                f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej) + f(x - ei - ej)
            ) / (4 * h * h)
    return out


def complex_step_jacobian(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray):
    """Complex-step Jacobian (exact to rounding) of an analytic f: f(x).shape + (n,)."""
    x = np.asarray(x, dtype=float)
    h = 1e-30
    cols = []
    for i in range(x.size):
        xc = x.astype(complex)
        xc[i] += 1j * h
        cols.append(np.imag(f(xc)) / h)
    return np.stack(cols, axis=-1)


def assert_close(actual, expected, rtol: float, atol: float = 0.0, what: str = ""):
    """Norm-wise comparison: ``|a - e| <= rtol |e| + atol``, with a readable message."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    err = float(np.linalg.norm(actual - expected))
    scale = float(np.linalg.norm(expected))
    assert err <= rtol * scale + atol, f"{what}: |error| = {err:.3e}, |expected| = {scale:.3e}"


# --------------------------------------------------------------------------------------
# Brute-force distances.
# --------------------------------------------------------------------------------------


def sample_segment(a: np.ndarray, b: np.ndarray, k: int) -> np.ndarray:
    """(..., k, d) k evenly spaced points of each segment."""
    s = np.linspace(0.0, 1.0, k)
    return a[..., None, :] + s[:, None] * (b - a)[..., None, :]


def point_segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact axis distance by the textbook projection; broadcasts a, b (..., d), c (..., d)."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    t = np.where(den > 0, np.sum((c - a) * ab, axis=-1) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * ab - c, axis=-1)


def brute_segment_segment(a1, b1, a2, b2, k: int = 401) -> tuple[float, float]:
    """(sampled minimum distance, discretisation bound) between two segments."""
    p = sample_segment(a1, b1, k)
    # The exact point/segment distance from each sample of segment 1 to segment 2 keeps
    # the discretisation on one side only.
    d = point_segment_distance(a2[None], b2[None], p)
    disc = np.linalg.norm(b1 - a1) / (2 * (k - 1))
    return float(d.min()), float(disc)


def chain_clearances(
    chain: PlanarChain,
    qs: np.ndarray,
    centers: np.ndarray,
    obstacle_radii: np.ndarray,
) -> np.ndarray:
    """(T, L, M) exact surface distance of every link to every sphere along configurations."""
    j = fk_path(chain.link_lengths, chain.base, qs)
    a = j[:, :-1, None, :]
    b = j[:, 1:, None, :]
    d = point_segment_distance(a, b, centers[None, None])
    return d - chain.radii[None, :, None] - obstacle_radii[None, None, :]


def chain_self_distances(chain: PlanarChain, qs: np.ndarray, pairs: np.ndarray, k: int = 64):
    """(T, P) self-pair surface distances, brute force: exact point/segment from samples.

    Returns the sampled minimum and the discretisation bound (per link pair, (P,)).
    """
    j = fk_path(chain.link_lengths, chain.base, qs)
    i1, i2 = pairs[:, 0], pairs[:, 1]
    pts = sample_segment(j[:, i1], j[:, i1 + 1], k)  # (T, P, k, 2)
    d = point_segment_distance(j[:, i2, None], j[:, i2 + 1, None], pts).min(axis=2)
    disc = chain.link_lengths[i1] / (2 * (k - 1))
    return d - chain.radii[i1] - chain.radii[i2], disc


def chain_self_distances_exact(chain: PlanarChain, qs: np.ndarray, pairs: np.ndarray):
    """(T, P) self-pair surface distances along configurations, exactly.

    Uses the library's segment/segment closest points, which test_segments checks
    against brute force; sampling instead would need a discretisation margin that turns
    small true clearances into false alarms.
    """
    j = fk_path(chain.link_lengths, chain.base, qs)
    i1, i2 = pairs[:, 0], pairs[:, 1]
    _, _, p1, p2 = closest_between_segments(
        j[:, i1].reshape(-1, 2), j[:, i1 + 1].reshape(-1, 2),
        j[:, i2].reshape(-1, 2), j[:, i2 + 1].reshape(-1, 2),
    )
    d = np.linalg.norm(p1 - p2, axis=1).reshape(qs.shape[0], -1)
    return d - chain.radii[i1] - chain.radii[i2]


# --------------------------------------------------------------------------------------
# Random planar problems.
# --------------------------------------------------------------------------------------


@dataclass
class Scene:
    """A planar problem and the pieces it was built from."""

    chain: PlanarChain
    world: World
    spheres: Spheres
    attraction: PositionAttraction
    obstacle_field: ObstacleRepulsion | None
    self_field: SelfCollisionRepulsion | None
    limit_field: JointLimitRepulsion | None
    problem: Problem
    q0: np.ndarray


def build_problem(
    chain: PlanarChain,
    centers: np.ndarray,
    obstacle_radii: np.ndarray | float,
    goal: np.ndarray,
    q0: np.ndarray,
    *,
    rho0: float = 0.02,
    rho1: float = 0.15,
    k_rep: float = 1e-3,
    k_att: float = 1.0,
    profile: str = "paper_c1",
    self_collision: bool = True,
    self_rho0: float = 0.01,
    self_rho1: float = 0.06,
    limits: tuple[float, float] | None = None,
    full_hessian: bool = False,
) -> Scene:
    """A Problem with obstacle, optional self-collision and optional joint-limit fields."""
    spheres = Spheres(np.asarray(centers, dtype=float), obstacle_radii)
    world = World(chain, [spheres], self_collision=self_collision)
    attraction = PositionAttraction(np.asarray(goal, dtype=float), k_att)
    obstacle_field = ObstacleRepulsion(Barrier(rho0, rho1, k_rep, profile, "obstacles"))
    fields = [obstacle_field]
    self_field = None
    if self_collision:
        self_field = SelfCollisionRepulsion(
            Barrier(self_rho0, self_rho1, k_rep, profile, "self_collision")
        )
        fields.append(self_field)
    limit_field = None
    if limits is not None:
        limit_field = JointLimitRepulsion(
            Barrier(limits[0], limits[1], k_rep, profile, "joint_limits"),
            chain.lower,
            chain.upper,
        )
        fields.append(limit_field)
    problem = Problem(
        chain, world, attraction, fields, rho0=rho0, self_rho0=self_rho0 if self_collision else 0.0,
        full_hessian=full_hessian,
    )
    return Scene(
        chain, world, spheres, attraction, obstacle_field, self_field, limit_field, problem,
        np.asarray(q0, dtype=float),
    )


def random_cluttered_scene(
    rng: np.random.Generator,
    n_links: int = 15,
    n_obstacles: int = 10,
    *,
    link_length: float = 0.1,
    bend: float = 1.8,
    joint_limit: float | None = 2.0,
    full_hessian: bool = False,
    profile: str = "paper_c1",
    min_active: int = 3,
    min_self_active: int = 1,
    kink_margin: float = 2e-3,
) -> Scene:
    """A folded chain with circles placed within the influence distance of its links.

    Rejection-samples a collision-free configuration with at least ``min_self_active``
    self pairs within their influence distance, then adds circles one by one next to
    random links, keeping those that leave the configuration collision free. No active
    distance sits within ``kink_margin`` of rho0 or rho1 (where the profile's derivatives
    jump, so a finite difference would straddle the jump).
    """
    rho0, rho1, self_rho0, self_rho1, lim0, lim1 = 0.02, 0.15, 0.01, 0.06, 0.0, 0.4
    lower = upper = None
    if joint_limit is not None:
        lower = np.full(n_links, -joint_limit)
        upper = np.full(n_links, joint_limit)
    chain = PlanarChain(
        link_length, n_links=n_links, base=rng.uniform(-0.2, 0.2, 2), link_radius=0.01,
        lower=lower, upper=upper,
    )

    def near_kink(x, lo, hi):
        return bool(np.any(x <= lo + kink_margin) or np.any(np.abs(x - hi) < kink_margin))

    far = np.full((1, 2), 1e3)
    for _ in range(5000):
        q0 = rng.uniform(-bend, bend, n_links)
        q0[0] = rng.uniform(-np.pi, np.pi)
        empty = build_problem(chain, far, 0.0, chain.base, q0, self_rho0=self_rho0,
                              self_rho1=self_rho1)
        ev = empty.problem.evaluate(q0)
        srho = empty.world.proximity(ev.state, rho1, np.inf).self_rho
        if not ev.clearance.safe or near_kink(srho, self_rho0, self_rho1):
            continue
        if joint_limit is not None:
            m = np.concatenate((q0 - chain.lower, chain.upper - q0))
            if near_kink(m, lim0, lim1):
                continue
        if (srho < self_rho1).sum() >= min_self_active:
            break
    else:  # pragma: no cover
        raise RuntimeError("could not sample a folded configuration")
    j = fk_joints(chain.link_lengths, chain.base, q0)
    seg_a, seg_b = j[:-1], j[1:]
    centers, radii = [], []
    for _ in range(50 * n_obstacles):
        if len(centers) == n_obstacles:
            break
        link = rng.integers(n_links)
        on = seg_a[link] + rng.uniform(0.05, 0.95) * (seg_b[link] - seg_a[link])
        ang = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(0.0, 0.05)
        gap = rng.uniform(rho0 + 0.01, rho1 + 0.05)
        c = on + (gap + r + chain.radii[link]) * np.array([np.cos(ang), np.sin(ang)])
        rho = point_segment_distance(seg_a, seg_b, c[None]) - chain.radii - r
        if near_kink(rho, rho0, rho1):
            continue
        centers.append(c)
        radii.append(r)
    centers_arr, radii_arr = np.array(centers), np.array(radii)
    goal = chain.base + rng.uniform(-1.0, 1.0, 2)
    scene = build_problem(
        chain, centers_arr, radii_arr, goal, q0, rho0=rho0, rho1=rho1, self_rho0=self_rho0,
        self_rho1=self_rho1, limits=(lim0, lim1) if joint_limit is not None else None,
        full_hessian=full_hessian, profile=profile,
    )
    ev = scene.problem.evaluate(q0)
    active = int((ev.prox.obstacle_rho < rho1).sum())
    if not ev.clearance.safe or active < min_active:  # pragma: no cover
        raise RuntimeError("could not place enough obstacles")
    return scene


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh for every test."""
    return np.random.default_rng(20200417)
