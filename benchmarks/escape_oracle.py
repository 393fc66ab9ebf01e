"""The escape oracle: is there ANY joint motion that keeps the arm clear of the moving spheres?

A clairvoyant, sufficient test of a dynamic scene. It knows every sphere's whole motion
(constant ``velocity``, or a ``path`` of waypoints, looping or held) and searches for a
joint motion from the start configuration, at rest, within the joint velocity,
acceleration (and jerk) limits the controller is given, that keeps every link/sphere
pair outside ``rho0``, every checked self pair outside the self-collision ``rho0``, and
every joint within its limits, for the whole run ``[0, control.duration]``. It answers:

- ``escapable``, with the motion it found (:class:`JointMotion`, replayable at any time
  ``t``) and the certificate of the dense check that proved it;
- ``unknown``: no motion was found within the search's budget. That is not a proof
  that none exists: the test is sufficient, not necessary.

Usage::

    python benchmarks/escape_oracle.py suites/dynamic_fast.toml \
        --out docs/bench/dynamic_fast/verdicts.json [--limit N] [--workers 2]
    python benchmarks/escape_oracle.py scene.toml [...]     # one line per scene

From Python (the hypothesis test of the controller is a few lines on this)::

    verdict = classify(scene_table, budget_s=20.0, seed=0)
    verdict.verdict        # "escapable" | "unknown"
    verdict.motion.position(t)

**Limits.** Joint speed limits: ``control.max_joint_velocity`` (one number or one per
joint), else the URDF's. Acceleration: ``control.max_joint_acceleration``; without it the
controller may change a joint's velocity by its whole speed range in one tick, so the
oracle allows ``vmax * rate``. Jerk: ``control.max_joint_jerk`` when the scene gives it.
A motion's acceleration is piecewise linear between knots at the control ticks
``t_k = k / rate`` (continuous), so its jerk is piecewise constant and never above
``2 amax * rate``; at 100 Hz that is below the makers' jerk limits of both shipped arms
(Panda 3000 vs 3750 rad/s^3 on its tightest joint, iiwa14 2000 vs 5000), so the motions
also respect the limits a jerk-limited controller uses by default.

**Candidates** (all from rest at ``q0``; every one ends braking to rest and holding):

1. *Direct*: a target joint velocity ``v* = s u`` at full speed (the fastest joint at
   its limit) along a direction ``u``, tracked at the acceleration limits for a hold
   time ``D`` (0.05-2 s), then braking to rest. Directions: each joint alone (both signs),
   the joint-space gradient of each sphere's distance at its closest approach to the
   unmoved arm (away from it) and their sum, and seeded random Gaussian directions.
2. *Beam*: a receding-horizon beam search over stages of ``stage_s`` (0.1 s). Each kept
   state is expanded by targets (continue, each joint pushed to ±full speed, the
   distance gradients at the state, random directions); each expansion is scored by the
   run's minimum clearance of "this stage, then brake to rest and hold", which is
   always a complete motion, and the best ``beam`` expansions are kept.

A joint heading for its limit has its target capped at the speed it can still brake
from. During the search the clearance is taken at the ticks (forward kinematics from
pinocchio's own joint placements and the same distances, compiled with numba in
:func:`_kernel`; self pairs every ``self_every``-th tick, a pair counted at a cheap
midpoint bound where that clears it by 2 cm), and exactly while the arm is at rest (the
distance from a still capsule axis to a sphere's straight path is a segment-segment
distance). A candidate must clear every pair by ``search_margin`` at the ticks; the best
four of each batch are certified, best first, and the first that passes is the answer.

**Certificate (the guarantee).** A candidate is ``escapable`` only when the dense check
passes, on geometry of its own: forward kinematics by pinocchio (``forwardKinematics``,
``oMi``) at every sample, the URDF's collision cylinders read as capsules (axis and
radius, the project's convention; spheres as zero-length capsules), and closed-form
distances written here (point-segment for the spheres' centres, segment-segment for
self pairs). The samples are every tick, bisected where needed: between two samples
``t0 < t1`` every distance changes at most at the rate
``L = max_i sum_j |qdot_j|max R_ji + max |v_sphere|`` (twice the arm's part for self
pairs; ``R_ji`` bounds the distance from joint j's origin to any point of capsule i, by
the chain's fixed offsets; ``|qdot_j|max`` is the exact peak over the interval, and
every interval lies within one piece), so ``c(t0) + c(t1) > L (t1 - t0)`` proves the
clearance positive on the whole interval; otherwise the interval is split, down to
``2^-14`` of a tick. Joint limits are checked exactly on the cubic between ticks, the
velocity at its exact peak in each tick, the acceleration at its knots (it is linear
between them) and the jerk per tick. So an ``escapable`` motion keeps every pair outside
``rho0`` at every instant of the run, not only at the samples (up to floating point,
~1e-12 m). It is checked on the controller's capsule model, not on the robot's meshes.

**Determinism.** The search is a fixed sequence of batches drawn from
``numpy.random.default_rng(seed)``; ``max_rollouts`` bounds it in work, so the same seed
gives the same verdict and motion from run to run (across machines, up to floating-point
ties in the ranking of candidates). ``budget_s`` is a wall-clock safety net on top (a
verdict cut by it says so in ``Verdict.cut_by_time``, and is no longer reproducible).

**Cost.** About 0.3-3 s for a scene the direct candidates escape, up to the work budget
(12000 candidates, 10-60 s on a loaded 2-core machine) for an ``unknown`` one; the
first call compiles the search kernel (10-60 s, then cached on disk).

Self pairs: every capsule pair except those on one joint or on a parent/child joint
pair, less the model's allowed pairs (``newtonapf.robots.DEFAULT_ALLOWED`` plus the
scene's ``robot.allowed_collisions``), when ``field.self_collision.enabled`` (default).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # tiny products: threads only contend

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Mapping, Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import newtonapf.kernels  # noqa: E402, F401  (chooses numba's cache directory first)

VERDICTS = ("escapable", "unknown")
"""The oracle's two answers."""

DEFAULT_RHO0 = 0.03
"""``field.rho0`` when the scene gives none [m] (newtonapf.scene.schema.FIELD_DEFAULTS)."""
DEFAULT_SELF_RHO0 = 0.01
"""``field.self_collision.rho0`` when the scene gives none [m]."""
DEFAULT_RATE = 1000.0
DEFAULT_DURATION = 10.0
JOINT_MARGIN = 0.02
"""How far inside its limits a joint is kept by the candidates [rad] (the check asks 0)."""
BISECTIONS = 14
"""Halvings of a tick the dense check may use around a close pass."""


# ---------------------------------------------------------------------------------------
# The scene, read here.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SphereTrack:
    """One moving sphere: constant velocity, a waypoint path (held or looping), or still.

    Attributes:
        radius: [m].
        center: (3,) centre at t = 0 [m].
        velocity: (3,) [m/s], or None.
        path: (K, 4) waypoints ``(t, x, y, z)`` [s, m], piecewise-linear, or None.
        loop: The path repeats with period ``path[-1, 0]``.
    """

    radius: float
    center: np.ndarray
    velocity: np.ndarray | None = None
    path: np.ndarray | None = None
    loop: bool = False

    def centers(self, t: np.ndarray) -> np.ndarray:
        """(T, 3) centres at times ``t`` (T,) [s]."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if self.path is not None:
            tau = self._local(t)
            return np.stack([np.interp(tau, self.path[:, 0], self.path[:, k])
                             for k in (1, 2, 3)], axis=1)
        if self.velocity is not None:
            return self.center[None, :] + t[:, None] * self.velocity[None, :]
        return np.repeat(self.center[None, :], t.size, axis=0)

    def _local(self, t: np.ndarray) -> np.ndarray:
        period = float(self.path[-1, 0])
        if self.loop and period > 0.0:
            return np.mod(t, period)
        return np.minimum(t, period)

    @property
    def max_speed(self) -> float:
        """Largest speed of the centre over all time [m/s]."""
        if self.path is not None:
            seg = np.diff(self.path, axis=0)
            return float(np.max(np.linalg.norm(seg[:, 1:], axis=1) / seg[:, 0]))
        if self.velocity is not None:
            return float(np.linalg.norm(self.velocity))
        return 0.0

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """(B,) times in ``[t0, t1]``, both included, between which the centre moves straight."""
        if self.path is None or t1 <= t0:
            return np.array([t0, max(t0, t1)])
        times = self.path[:, 0]
        if self.loop and times[-1] > 0.0:
            period = float(times[-1])
            first = math.floor(t0 / period)
            last = math.floor(t1 / period)
            inner = np.concatenate([times + n * period for n in range(first, last + 1)])
        else:
            inner = times
        inner = inner[(inner > t0) & (inner < t1)]
        return np.concatenate([[t0], inner, [t1]])


@dataclass(frozen=True)
class OracleScene:
    """What the oracle needs of a scene, read from its table by :func:`read_scene`.

    Attributes:
        name: Display name.
        model: Shipped model name, or None for a URDF file.
        urdf: The URDF file.
        q0: (nq,) start [rad] (at rest).
        spheres: The moving spheres.
        rho0: Forbidden distance of link/sphere pairs [m].
        self_collision: Whether self pairs are checked.
        self_rho0: Forbidden distance of self pairs [m].
        allowed: Name pairs that may touch (left out of the self pairs).
        rate: Control rate [Hz]: the knots of a motion's acceleration are its ticks.
        duration: The run [s].
        max_joint_velocity: (nq,) [rad/s], or None for the URDF's.
        max_joint_acceleration: (nq,) [rad/s^2], or None (the controller's: unlimited).
        max_joint_jerk: (nq,) [rad/s^3], or None.
    """

    name: str
    model: str | None
    urdf: str
    q0: np.ndarray | None
    spheres: tuple[SphereTrack, ...]
    rho0: float
    self_collision: bool
    self_rho0: float
    allowed: tuple[tuple[str, str], ...]
    rate: float
    duration: float
    max_joint_velocity: np.ndarray | float | None
    max_joint_acceleration: np.ndarray | float | None
    max_joint_jerk: np.ndarray | float | None


class OracleInputError(ValueError):
    """A scene the oracle cannot read: the message names the key."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.field = key
        self.reason = reason


def _num(v: Any, key: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise OracleInputError(key, "must be a finite number")
    if positive and v <= 0:
        raise OracleInputError(key, "must be > 0")
    return float(v)


def _vec(v: Any, key: str, n: int) -> np.ndarray:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise OracleInputError(key, f"must be an array of {n} numbers")
    return np.array([_num(x, f"{key}[{i}]") for i, x in enumerate(v)])


def _limit(v: Any, key: str) -> np.ndarray | float | None:
    if v is None:
        return None
    if isinstance(v, list | tuple):
        out = np.array([_num(x, f"{key}[{i}]", positive=True) for i, x in enumerate(v)])
        return out
    return _num(v, key, positive=True)


def _sphere(t: Any, i: int) -> SphereTrack:
    key = f"obstacles[{i}]"
    if not isinstance(t, Mapping):
        raise OracleInputError(key, "must be a table")
    if t.get("type", "sphere") != "sphere":
        raise OracleInputError(f"{key}.type", f"the oracle takes spheres only, not "
                               f"{t.get('type')!r}")
    radius = _num(t.get("radius", 0.0), f"{key}.radius")
    if radius < 0:
        raise OracleInputError(f"{key}.radius", "must be >= 0")
    loop = bool(t.get("loop", False))
    if "path" in t:
        rows = t["path"]
        if not isinstance(rows, list) or not rows:
            raise OracleInputError(f"{key}.path", "must be an array of [t, x, y, z]")
        path = np.array([_vec(w, f"{key}.path[{k}]", 4) for k, w in enumerate(rows)])
        if path[0, 0] != 0.0 or np.any(np.diff(path[:, 0]) <= 0):
            raise OracleInputError(f"{key}.path", "times must start at 0 and increase")
        if loop and not np.allclose(path[-1, 1:], path[0, 1:], rtol=0.0, atol=1e-12):
            raise OracleInputError(f"{key}.path", "with loop = true the last waypoint must "
                                   "equal the first")
        if path.shape[0] == 1:
            return SphereTrack(radius, path[0, 1:].copy())
        return SphereTrack(radius, path[0, 1:].copy(), path=path, loop=loop)
    center = _vec(t.get("center"), f"{key}.center", 3)
    vel = _vec(t["velocity"], f"{key}.velocity", 3) if "velocity" in t else None
    return SphereTrack(radius, center, velocity=vel)


def read_scene(scene: Mapping[str, Any] | str | os.PathLike[str]) -> OracleScene:
    """The oracle's view of a scene table (as TOML parses it) or of a scene file.

    Raises:
        OracleInputError: On what the oracle cannot take (a robot that is not a URDF,
            an obstacle that is not a sphere, a malformed value), naming the key.
    """
    directory = Path(".")
    if not isinstance(scene, Mapping):
        path = Path(scene)
        import tomllib

        with path.open("rb") as f:
            scene = tomllib.load(f)
        directory = path.parent
    robot = scene.get("robot", {})
    if robot.get("type") != "urdf":
        raise OracleInputError("robot.type", "the oracle runs URDF robots only")
    model = robot.get("model")
    if model is not None:
        from newtonapf import robots

        urdf = robots.urdf_path(model)
        allowed = tuple(tuple(p) for p in robots.DEFAULT_ALLOWED[model])
    elif "urdf" in robot:
        urdf = str((directory / robot["urdf"]).resolve())
        allowed = ()
    else:
        raise OracleInputError("robot.model", "give a shipped model or a urdf file")
    allowed = allowed + tuple(tuple(p) for p in robot.get("allowed_collisions", []))
    q0 = robot.get("q0", "home")
    if isinstance(q0, str):
        if q0 != "home" or model is None:
            raise OracleInputError("robot.q0", "must be 'home' (shipped models) or angles")
        from newtonapf.robots import HOME

        q0 = np.array(HOME[model], dtype=float)
    else:
        q0 = np.array([_num(x, f"robot.q0[{i}]") for i, x in enumerate(q0)])
    fld = scene.get("field", {})
    sc = fld.get("self_collision", {})
    control = scene.get("control", {})
    return OracleScene(
        name=str(scene.get("name", "scene")),
        model=model,
        urdf=urdf,
        q0=q0,
        spheres=tuple(_sphere(t, i) for i, t in enumerate(scene.get("obstacles", []))),
        rho0=_num(fld.get("rho0", DEFAULT_RHO0), "field.rho0"),
        self_collision=bool(sc.get("enabled", True)),
        self_rho0=_num(sc.get("rho0", DEFAULT_SELF_RHO0), "field.self_collision.rho0"),
        allowed=allowed,
        rate=_num(control.get("rate", DEFAULT_RATE), "control.rate", positive=True),
        duration=_num(control.get("duration", DEFAULT_DURATION), "control.duration",
                      positive=True),
        max_joint_velocity=_limit(control.get("max_joint_velocity"),
                                  "control.max_joint_velocity"),
        max_joint_acceleration=_limit(control.get("max_joint_acceleration"),
                                      "control.max_joint_acceleration"),
        max_joint_jerk=_limit(control.get("max_joint_jerk"), "control.max_joint_jerk"),
    )


# ---------------------------------------------------------------------------------------
# Distances, written here.
# ---------------------------------------------------------------------------------------


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points to segments, broadcast over leading axes.

    Args:
        p: (..., 3) points [m].
        a: (..., 3) segment starts [m].
        b: (..., 3) segment ends [m].

    Returns:
        (...,) ``min_s |p - a - s (b - a)|`` over ``s`` in [0, 1] [m].
    """
    ab = b - a
    ap = p - a
    den = np.einsum("...k,...k->...", ab, ab)
    s = np.einsum("...k,...k->...", ap, ab) / np.where(den > 0.0, den, 1.0)
    s = np.clip(np.where(den > 0.0, s, 0.0), 0.0, 1.0)
    return np.linalg.norm(ap - s[..., None] * ab, axis=-1)


def segment_segment_distance(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> np.ndarray:
    """Distances between segments ``p1 q1`` and ``p2 q2``, broadcast over leading axes.

    The closest parameters minimise ``|p1 + s d1 - p2 - t d2|`` over the unit square:
    the unconstrained ``s`` clamped, ``t`` from it, and ``s`` re-solved when ``t`` was
    clamped (Ericson, Real-Time Collision Detection, 5.1.9), which is exact for a convex
    quadratic over a box. Degenerate (point) segments are handled.

    Returns:
        (...,) distances [m].
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...k,...k->...", d1, d1)
    e = np.einsum("...k,...k->...", d2, d2)
    f = np.einsum("...k,...k->...", d2, r)
    c = np.einsum("...k,...k->...", d1, r)
    b = np.einsum("...k,...k->...", d1, d2)
    eps = 1e-18
    a_ok, e_ok = a > eps, e > eps
    a_s = np.where(a_ok, a, 1.0)
    e_s = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    s = np.where(denom > 1e-18 * np.maximum(a * e, eps),
                 np.clip((b * f - c * e) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0), np.where(t > 1.0,
                 np.clip((b - c) / a_s, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # One of the segments is a point.
    s = np.where(a_ok, s, 0.0)
    t = np.where(a_ok, t, np.clip(f / e_s, 0.0, 1.0))
    t = np.where(e_ok, t, 0.0)
    s = np.where(e_ok | ~a_ok, s, np.clip(-c / a_s, 0.0, 1.0))
    gap = r + s[..., None] * d1 - t[..., None] * d2
    return np.linalg.norm(gap, axis=-1)


# ---------------------------------------------------------------------------------------
# The search's compiled clearance (FK and the same distances, one configuration at a time).
# ---------------------------------------------------------------------------------------


@njit(cache=True)
def _point_seg(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:  # pragma: no cover
    """Distance from point ``p`` to segment ``a b`` (3,) [m] (compiled)."""
    den = 0.0
    dot = 0.0
    for k in range(3):
        u = b[k] - a[k]
        den += u * u
        dot += (p[k] - a[k]) * u
    s = min(1.0, max(0.0, dot / den)) if den > 0.0 else 0.0
    out = 0.0
    for k in range(3):
        d = p[k] - a[k] - s * (b[k] - a[k])
        out += d * d
    return math.sqrt(out)


@njit(cache=True)
def _seg_seg(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray,
             q2: np.ndarray) -> float:  # pragma: no cover
    """Distance between segments ``p1 q1`` and ``p2 q2`` (compiled; see
    :func:`segment_segment_distance`)."""
    a = e = f = c = b = 0.0
    for k in range(3):
        d1, d2, r = q1[k] - p1[k], q2[k] - p2[k], p1[k] - p2[k]
        a += d1 * d1
        e += d2 * d2
        f += d2 * r
        c += d1 * r
        b += d1 * d2
    eps = 1e-18
    if a <= eps and e <= eps:
        s = t = 0.0
    elif a <= eps:
        s = 0.0
        t = min(1.0, max(0.0, f / e))
    elif e <= eps:
        t = 0.0
        s = min(1.0, max(0.0, -c / a))
    else:
        den = a * e - b * b
        s = min(1.0, max(0.0, (b * f - c * e) / den)) if den > 1e-18 * a * e else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = min(1.0, max(0.0, -c / a))
        elif t > 1.0:
            t = 1.0
            s = min(1.0, max(0.0, (b - c) / a))
    out = 0.0
    for k in range(3):
        g = p1[k] - p2[k] + s * (q1[k] - p1[k]) - t * (q2[k] - p2[k])
        out += g * g
    return math.sqrt(out)


@njit(cache=True)
def _kernel(q, centers, obs_on, self_on, parents, jq, m_rot, m_tr, axes, cap_joint,
            a_loc, b_loc, cap_r, sph_r, pairs, half, rho0, self_rho0, out):  # pragma: no cover
    """Least clearance of every configuration ``q[n, t]`` into ``out[n, t]`` (compiled).

    Forward kinematics from pinocchio's joint placements (``R_j = R_parent M_j Rot``,
    Rodrigues), then the sphere pairs where ``obs_on[t]`` and the self pairs where
    ``self_on[t]`` (a pair whose midpoint bound clears it by 2 cm counts at the bound).
    """
    n_cfg, n_t, _ = q.shape
    nj = parents.shape[0]
    n_cap = cap_joint.shape[0]
    rot = np.zeros((nj, 3, 3))
    org = np.zeros((nj, 3))
    ends_a = np.empty((n_cap, 3))
    ends_b = np.empty((n_cap, 3))
    x = np.empty((3, 3))
    rq = np.empty((3, 3))
    for k in range(3):
        rot[0, k, k] = 1.0
    for n in range(n_cfg):
        for t in range(n_t):
            if not (obs_on[t] or self_on[t]):
                out[n, t] = np.inf
                continue
            for j in range(1, nj):
                p = parents[j]
                for r in range(3):
                    acc = org[p, r]
                    for k in range(3):
                        acc += rot[p, r, k] * m_tr[j, k]
                        x[r, k] = (rot[p, r, 0] * m_rot[j, 0, k] + rot[p, r, 1] * m_rot[j, 1, k]
                                   + rot[p, r, 2] * m_rot[j, 2, k])
                    org[j, r] = acc
                ux, uy, uz = axes[j, 0], axes[j, 1], axes[j, 2]
                th = q[n, t, jq[j]]
                sn, cs = math.sin(th), math.cos(th)
                cc = 1.0 - cs
                rq[0, 0] = cs + ux * ux * cc
                rq[0, 1] = ux * uy * cc - uz * sn
                rq[0, 2] = ux * uz * cc + uy * sn
                rq[1, 0] = uy * ux * cc + uz * sn
                rq[1, 1] = cs + uy * uy * cc
                rq[1, 2] = uy * uz * cc - ux * sn
                rq[2, 0] = uz * ux * cc - uy * sn
                rq[2, 1] = uz * uy * cc + ux * sn
                rq[2, 2] = cs + uz * uz * cc
                for r in range(3):
                    for k in range(3):
                        rot[j, r, k] = x[r, 0] * rq[0, k] + x[r, 1] * rq[1, k] + x[r, 2] * rq[2, k]
            for i in range(n_cap):
                j = cap_joint[i]
                for r in range(3):
                    ea = org[j, r]
                    eb = org[j, r]
                    for k in range(3):
                        ea += rot[j, r, k] * a_loc[i, k]
                        eb += rot[j, r, k] * b_loc[i, k]
                    ends_a[i, r] = ea
                    ends_b[i, r] = eb
            best = np.inf
            if obs_on[t]:
                for m in range(centers.shape[1]):
                    for i in range(n_cap):
                        d = _point_seg(centers[t, m], ends_a[i], ends_b[i])
                        best = min(best, d - cap_r[i] - sph_r[m] - rho0)
            if self_on[t]:
                for k in range(pairs.shape[0]):
                    i, j = pairs[k, 0], pairs[k, 1]
                    pad = cap_r[i] + cap_r[j] + self_rho0
                    mm = 0.0
                    for r in range(3):
                        dm = 0.5 * (ends_a[i, r] + ends_b[i, r] - ends_a[j, r] - ends_b[j, r])
                        mm += dm * dm
                    lb = math.sqrt(mm) - half[i] - half[j] - pad
                    if lb < best:
                        if lb < 0.02:
                            lb = _seg_seg(ends_a[i], ends_b[i], ends_a[j], ends_b[j]) - pad
                        best = min(best, lb)
            out[n, t] = best




# ---------------------------------------------------------------------------------------
# The arm, read from the URDF by pinocchio.
# ---------------------------------------------------------------------------------------


class Arm:
    """A URDF arm: pinocchio's model, its collision cylinders as capsules, and bounds.

    Args:
        urdf: The URDF file.
        allowed: Pairs of names (geometry or link names) that may touch.

    Attributes:
        nq: Joints.
        lower, upper: (nq,) joint limits [rad].
        velocity: (nq,) the URDF's speed limits [rad/s].
        parent: (L,) pinocchio joint id carrying each capsule (0: the fixed base).
        a_local, b_local: (L, 3) capsule axis ends in the carrying joint's frame [m].
        radius: (L,) capsule radii [m].
        names: (L,) geometry names.
        pairs: (P, 2) self pairs checked.
        reach: (nq, L) bound on the distance from joint j's origin to any point of
            capsule i [m] (0 where joint j does not carry capsule i).
        base_reach: Bound on the distance from the world origin to any capsule point [m].
    """

    def __init__(self, urdf: str, allowed: Sequence[tuple[str, str]] = ()) -> None:
        import pinocchio as pin

        self._pin = pin
        self.model = pin.buildModelFromUrdf(urdf)
        self.data = self.model.createData()
        gmodel = pin.buildGeomFromUrdf(self.model, urdf, pin.COLLISION)
        m = self.model
        self.nq = int(m.nq)
        self.lower = np.array(m.lowerPositionLimit, dtype=float)
        self.upper = np.array(m.upperPositionLimit, dtype=float)
        self.velocity = np.array(m.velocityLimit, dtype=float)
        self.joint_q = np.array([m.joints[j].idx_q for j in range(1, m.njoints)])
        self.parents = list(m.parents)
        self.axes = []
        for j in range(1, m.njoints):
            kind = m.joints[j].shortname()
            axis = {"JointModelRX": (1.0, 0, 0), "JointModelRY": (0, 1.0, 0),
                    "JointModelRZ": (0, 0, 1.0)}.get(kind)
            if kind == "JointModelRevoluteUnaligned":
                axis = np.array(m.joints[j].extract().axis, dtype=float)
            if axis is None:
                raise OracleInputError("robot.joints", f"joint {m.names[j]!r} is {kind}; the "
                                       "oracle reads revolute joints only")
            axis = np.array(axis, dtype=float)
            self.axes.append(axis / np.linalg.norm(axis))
        self.placements = [(np.array(p.rotation), np.array(p.translation))
                           for p in m.jointPlacements]
        a, b, r, parent, names, frames = [], [], [], [], [], []
        for go in gmodel.geometryObjects:
            g = go.geometry
            rot = np.array(go.placement.rotation)
            tr = np.array(go.placement.translation)
            kind = type(g).__name__
            if kind in ("Cylinder", "Capsule"):
                half = rot[:, 2] * float(g.halfLength)
                a.append(tr - half)
                b.append(tr + half)
            elif kind == "Sphere":
                a.append(tr.copy())
                b.append(tr.copy())
            else:
                raise OracleInputError("robot.collision", f"geometry {go.name!r} is a {kind}; "
                                       "the oracle reads cylinders, capsules and spheres")
            r.append(float(g.radius))
            parent.append(int(go.parentJoint))
            names.append(go.name)
            frames.append(m.frames[go.parentFrame].name)
        self.a_local, self.b_local = np.array(a), np.array(b)
        self._k = [np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
                   for u in self.axes]
        self.radius = np.array(r)
        self.parent = np.array(parent, dtype=int)
        self._carried = [np.flatnonzero(self.parent == j) for j in range(m.njoints)]
        self.names = tuple(names)
        self.pairs = self._pairs(frames, allowed)
        self.reach, self.base_reach = self._reach()
        nj = m.njoints
        self.kernel_args = (
            np.array(self.parents, dtype=np.int64),
            np.concatenate([[0], self.joint_q]).astype(np.int64),
            np.array([r for r, _ in self.placements]),
            np.array([t for _, t in self.placements]),
            np.array([np.zeros(3), *self.axes]).reshape(nj, 3),
            self.parent.astype(np.int64),
            np.ascontiguousarray(self.a_local), np.ascontiguousarray(self.b_local),
            self.radius.copy(),
        )
        self.half = 0.5 * np.linalg.norm(self.b_local - self.a_local, axis=1)

    def _pairs(self, frames: Sequence[str], allowed: Sequence[tuple[str, str]]) -> np.ndarray:
        """Every capsule pair not on one joint or on a parent/child pair, less ``allowed``."""
        index: dict[str, set[int]] = {}
        for i, (g, f) in enumerate(zip(self.names, frames, strict=True)):
            index.setdefault(g, set()).add(i)
            index.setdefault(f, set()).add(i)
        skip = set()
        for x, y in allowed:
            for i in index.get(x, ()):
                for j in index.get(y, ()):
                    skip.add((min(i, j), max(i, j)))
        out = []
        n = self.parent.size
        for i in range(n):
            for j in range(i + 1, n):
                ji, jj = self.parent[i], self.parent[j]
                if ji == jj or self.parents[ji] == jj or self.parents[jj] == ji:
                    continue
                if (i, j) not in skip:
                    out.append((i, j))
        return np.array(out, dtype=int).reshape(-1, 2)

    def _reach(self) -> tuple[np.ndarray, float]:
        step = np.array([np.linalg.norm(t) for _, t in self.placements])
        tip = np.maximum(np.linalg.norm(self.a_local, axis=1),
                         np.linalg.norm(self.b_local, axis=1))
        table = np.zeros((self.nq, self.parent.size))
        base = 0.0
        for i, j in enumerate(self.parent):
            chain = []
            k = int(j)
            while k > 0:
                chain.append(k)
                k = self.parents[k]
            chain.reverse()  # root ... j
            for pos, k in enumerate(chain):
                table[self.joint_q[k - 1], i] = step[chain[pos + 1:]].sum() + tip[i]
            base = max(base, step[chain].sum() + tip[i])
        return table, float(base)

    def segments(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(L, 3), (L, 3) world capsule axis ends at ``q`` (nq,), by pinocchio's FK."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        rot = np.empty((len(self.parents), 3, 3))
        org = np.empty((len(self.parents), 3))
        for j, m in enumerate(self.data.oMi):
            rot[j], org[j] = m.rotation, m.translation
        r, o = rot[self.parent], org[self.parent]
        return (np.einsum("lij,lj->li", r, self.a_local) + o,
                np.einsum("lij,lj->li", r, self.b_local) + o)

    def segments_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, L, 3), (N, L, 3) axis ends at configurations ``q`` (N, nq).

        The same kinematics as :meth:`segments` (pinocchio's joint placements and axes),
        composed in NumPy over the batch: ``R_j = R_parent M_j Rot(axis_j, q_j)`` with
        ``Rot = I + sin K + (1 - cos) K^2`` (Rodrigues), each product one matrix product
        over the whole batch. The search uses it; the certificate uses :meth:`segments`.
        """
        q = np.asarray(q, dtype=float)
        n = q.shape[0]
        njoints = len(self.parents)
        rot = np.empty((njoints, n, 3, 3))
        org = np.empty((njoints, n, 3))
        rot[0] = np.eye(3)
        org[0] = 0.0
        for j in range(1, njoints):
            p = self.parents[j]
            m_rot, m_tr = self.placements[j]
            x = (rot[p].reshape(-1, 3) @ m_rot).reshape(n, 3, 3)  # R_parent M_j
            org[j] = org[p] + rot[p] @ m_tr
            k = self._k[j - 1]
            xk = (x.reshape(-1, 3) @ k).reshape(n, 3, 3)
            xkk = (x.reshape(-1, 3) @ (k @ k)).reshape(n, 3, 3)
            qj = q[:, self.joint_q[j - 1]][:, None, None]
            rot[j] = x + np.sin(qj) * xk + (1.0 - np.cos(qj)) * xkk
        a = np.empty((n, self.parent.size, 3))
        b = np.empty_like(a)
        for j in range(njoints):
            sel = self._carried[j]
            if sel.size == 0:
                continue
            r = rot[j]  # (N, 3, 3)
            a[:, sel] = np.einsum("nij,lj->nli", r, self.a_local[sel]) + org[j][:, None]
            b[:, sel] = np.einsum("nij,lj->nli", r, self.b_local[sel]) + org[j][:, None]
        return a, b

    def ee_like_point(self, q: np.ndarray) -> np.ndarray:
        """(3,) the end of the last capsule at ``q`` [m] (for tests and messages)."""
        _, b = self.segments(q)
        return b[-1]


# ---------------------------------------------------------------------------------------
# Motions.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JointMotion:
    """A joint motion from rest: acceleration piecewise linear between knots ``t_k = k h``.

    ``a(t) = a_k + (a_{k+1} - a_k) tau / h`` on ``[t_k, t_{k+1}]``, integrated exactly
    from ``q(0) = q0``, ``qdot(0) = 0``. After the last knot the motion holds its last
    position at rest (every motion the oracle returns ends at rest).

    Attributes:
        q0: (nq,) start [rad].
        h: Knot spacing [s] (the control tick).
        accel: (K + 1, nq) accelerations at the knots [rad/s^2].
    """

    q0: np.ndarray
    h: float
    accel: np.ndarray
    qk: np.ndarray = field(init=False, repr=False)
    vk: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        a = np.asarray(self.accel, dtype=float)
        h = float(self.h)
        v = np.zeros_like(a)
        v[1:] = np.cumsum((a[:-1] + a[1:]) * (h / 2.0), axis=0)
        dq = v[:-1] * h + (2.0 * a[:-1] + a[1:]) * (h * h / 6.0)
        q = np.empty_like(a)
        q[0] = self.q0
        q[1:] = self.q0 + np.cumsum(dq, axis=0)
        object.__setattr__(self, "accel", a)
        object.__setattr__(self, "qk", q)
        object.__setattr__(self, "vk", v)

    @property
    def ticks(self) -> int:
        """Number of pieces K."""
        return self.accel.shape[0] - 1

    @property
    def end_time(self) -> float:
        """Time of the last knot [s]."""
        return self.ticks * self.h

    def _piece(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.clip(np.floor(t / self.h).astype(int), 0, max(self.ticks - 1, 0))
        tau = np.clip(t - k * self.h, 0.0, self.h)
        after = t >= self.end_time
        return k, tau, after

    def position(self, t: np.ndarray | float) -> np.ndarray:
        """(T, nq) positions at times ``t`` (T,) [s] -> [rad]."""
        k, tau, after = self._piece(t)
        a0, a1 = self.accel[k], self.accel[k + 1]
        tt = tau[:, None]
        q = (self.qk[k] + self.vk[k] * tt + a0 * tt**2 / 2.0
             + (a1 - a0) * tt**3 / (6.0 * self.h))
        return np.where(after[:, None], self.qk[-1], q)

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """(T, nq) velocities at times ``t`` [rad/s] (0 after the end)."""
        k, tau, after = self._piece(t)
        a0, a1 = self.accel[k], self.accel[k + 1]
        tt = tau[:, None]
        v = self.vk[k] + a0 * tt + (a1 - a0) * tt**2 / (2.0 * self.h)
        return np.where(after[:, None], 0.0, v)

    def acceleration(self, t: np.ndarray | float) -> np.ndarray:
        """(T, nq) accelerations at times ``t`` [rad/s^2] (0 after the end)."""
        k, tau, after = self._piece(t)
        a0, a1 = self.accel[k], self.accel[k + 1]
        a = a0 + (a1 - a0) * (tau / self.h)[:, None]
        return np.where(after[:, None], 0.0, a)

    def peak_speed(self) -> np.ndarray:
        """(K, nq) exact largest ``|qdot|`` on each piece [rad/s]."""
        a0, a1, v0 = self.accel[:-1], self.accel[1:], self.vk[:-1]
        peak = np.maximum(np.abs(v0), np.abs(self.vk[1:]))
        da = a1 - a0
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(da != 0.0, -a0 * self.h / da, -1.0)
        inside = (tau > 0.0) & (tau < self.h)
        v_ext = v0 + a0 * tau + da * tau**2 / (2.0 * self.h)
        return np.where(inside, np.maximum(peak, np.abs(v_ext)), peak)

    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(nq,), (nq,) exact least and largest position of each joint over the motion."""
        a0, a1, v0, q0 = self.accel[:-1], self.accel[1:], self.vk[:-1], self.qk[:-1]
        h = self.h
        lo = self.qk.min(axis=0)
        hi = self.qk.max(axis=0)
        # qdot(tau) = v0 + a0 tau + (a1 - a0) tau^2 / (2h) = 0: the interior extrema.
        qa = (a1 - a0) / (2.0 * h)
        disc = a0 * a0 - 4.0 * qa * v0
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.maximum(disc, 0.0))
            roots = [np.where(np.abs(qa) > 1e-300, (-a0 + s * sq) / (2.0 * qa),
                              np.where(a0 != 0.0, -v0 / a0, -1.0)) for s in (-1.0, 1.0)]
        for tau in roots:
            ok = (disc >= 0.0) & (tau > 0.0) & (tau < h)
            tau = np.where(ok, tau, 0.0)
            qt = q0 + v0 * tau + a0 * tau**2 / 2.0 + (a1 - a0) * tau**3 / (6.0 * h)
            lo = np.minimum(lo, np.where(ok, qt, np.inf).min(axis=0))
            hi = np.maximum(hi, np.where(ok, qt, -np.inf).max(axis=0))
        return lo, hi

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (trailing zero knots dropped); :meth:`from_dict` reads it back."""
        nz = np.flatnonzero(np.any(self.accel != 0.0, axis=1))
        last = int(nz[-1]) + 1 if nz.size else 1
        return {"q0": self.q0.tolist(), "h": self.h, "ticks": self.ticks,
                "accel": self.accel[: last + 1].tolist()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> JointMotion:
        """The motion of :meth:`to_dict`."""
        a = np.array(d["accel"], dtype=float)
        full = np.zeros((int(d["ticks"]) + 1, a.shape[1]))
        full[: a.shape[0]] = a[: full.shape[0]]
        return cls(np.array(d["q0"], dtype=float), float(d["h"]), full)


# ---------------------------------------------------------------------------------------
# Limits and the integrator of candidates.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Limits:
    """Per-joint limits a motion must keep.

    Attributes:
        velocity: (nq,) [rad/s].
        acceleration: (nq,) [rad/s^2].
        jerk: (nq,) [rad/s^3] or None (then only the knots' spacing bounds it).
        lower, upper: (nq,) joint limits [rad].
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None
    lower: np.ndarray
    upper: np.ndarray


def limits_of(scene: OracleScene, arm: Arm) -> Limits:
    """The scene's limits, filled from the URDF (velocity) and the controller's rule."""
    nq = arm.nq

    def per_joint(v: np.ndarray | float | None, default: np.ndarray | None) -> np.ndarray | None:
        if v is None:
            return default
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            return np.full(nq, float(a))
        if a.shape != (nq,):
            raise OracleInputError("control", f"a limit must be one number or {nq} numbers")
        return a

    vel = per_joint(scene.max_joint_velocity, arm.velocity)
    acc = per_joint(scene.max_joint_acceleration, vel * scene.rate)
    jerk = per_joint(scene.max_joint_jerk, None)
    return Limits(vel, acc, jerk, arm.lower.copy(), arm.upper.copy())


def _ceiling(c: np.ndarray, v: np.ndarray, a: np.ndarray, h: float,
             jerk: np.ndarray | None) -> np.ndarray:
    """Largest next knot ``b`` keeping ``qdot <= c`` over the tick and, for ``b > 0``,
    leaving room to bring the acceleration back to 0 below ``c`` (elementwise)."""
    delta = c - v
    delta = np.where(np.abs(delta) < 1e-12, 0.0, delta)  # at the ceiling, up to rounding
    rest = delta - a * h / 2.0
    if jerk is None:
        up = rest / h
    else:
        up = jerk * (-h + np.sqrt(h * h + 2.0 * np.maximum(rest, 0.0) / jerk))
    with np.errstate(divide="ignore", invalid="ignore"):
        peak = np.where((a > 0.0) & (delta > 0.0), a - a * a * h / (2.0 * delta), -np.inf)
    return np.where(rest >= 0.0, up, peak)


def next_accel(v: np.ndarray, a: np.ndarray, target: np.ndarray, lim: Limits,
               h: float) -> np.ndarray:
    """The next knot's acceleration tracking the target velocity at the limits.

    Args:
        v, a: (N, nq) velocity and acceleration at this knot.
        target: (N, nq) target velocity [rad/s], within the speed limits.
        lim: The limits.
        h: Knot spacing [s].

    Returns:
        (N, nq) acceleration at the next knot [rad/s^2].
    """
    a = np.where(np.abs(a) < 1e-9, 0.0, a)  # rounding left by a landing
    up = target >= v
    ceil = np.where(up, target, lim.velocity)
    floor = np.where(up, -lim.velocity, target)
    hi = _ceiling(ceil, v, a, h, lim.jerk)
    lo = -_ceiling(-floor, -v, -a, h, lim.jerk)
    amax = lim.acceleration
    hi = np.clip(hi, -amax, amax)
    lo = np.clip(lo, -amax, amax)
    want = np.where(target > v, amax, np.where(target < v, -amax, 0.0))
    # Bounds that cannot both hold: keep the one on the side the target lies.
    b = np.where(lo > hi, np.where(up, hi, lo), np.clip(want, lo, np.maximum(lo, hi)))
    if lim.jerk is not None:
        b = np.clip(b, a - lim.jerk * h, a + lim.jerk * h)
    return b


def cap_for_limits(q: np.ndarray, target: np.ndarray, lim: Limits, h: float) -> np.ndarray:
    """``target`` with each joint's speed towards its limit capped to what it can brake from."""
    room_up = lim.upper - JOINT_MARGIN - q
    room_lo = q - (lim.lower + JOINT_MARGIN)
    a = lim.acceleration
    cap_up = np.sqrt(2.0 * a * np.maximum(room_up, 0.0)) - 2.0 * a * h
    cap_lo = np.sqrt(2.0 * a * np.maximum(room_lo, 0.0)) - 2.0 * a * h
    return np.clip(target, -np.maximum(cap_lo, 0.0), np.maximum(cap_up, 0.0))


def rollout(
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    targets: np.ndarray,
    stage_ticks: int,
    ticks: int,
    lim: Limits,
    h: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate candidates tick by tick: stage targets, then braking to rest.

    Args:
        q, v, a: (N, nq) state at the first knot.
        targets: (N, S, nq) target velocity of each stage [rad/s]; after S stages, 0.
        stage_ticks: Ticks per stage.
        ticks: Ticks to integrate (from the first knot).
        lim: The limits.
        h: Knot spacing [s].

    Returns:
        accel: (N, ticks + 1, nq) knot accelerations (row 0 is ``a``).
        q_knots: (N, ticks + 1, nq) positions at the knots.
        v_knots: (N, ticks + 1, nq) velocities at the knots.
    """
    n, s_count, nq = targets.shape
    acc = np.zeros((n, ticks + 1, nq))
    pos = np.empty((n, ticks + 1, nq))
    vel = np.zeros((n, ticks + 1, nq))
    acc[:, 0], pos[:, 0], vel[:, 0] = a, q, v
    q, v, a = q.copy(), v.copy(), a.copy()
    for k in range(ticks):
        s = k // stage_ticks
        target = targets[:, s] if s < s_count else np.zeros((n, nq))
        target = cap_for_limits(q, target, lim, h)
        b = next_accel(v, a, target, lim, h)
        q = q + v * h + (2.0 * a + b) * (h * h / 6.0)
        v = v + (a + b) * (h / 2.0)
        a = b
        acc[:, k + 1], pos[:, k + 1], vel[:, k + 1] = b, q, v
        if s >= s_count and not (np.any(np.abs(v) > 1e-12) or np.any(np.abs(a) > 1e-9)):
            pos[:, k + 2:] = q[:, None, :]
            vel[:, k + 2:] = v[:, None, :]
            break
    return acc, pos, vel


# ---------------------------------------------------------------------------------------
# The dense check: the certificate.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Certificate:
    """What the dense check of one motion found.

    Attributes:
        ok: Every check passed.
        reason: ``ok``, or the first check that failed.
        min_clearance: Smallest link/sphere clearance over the samples, ``d - rho0`` [m].
        min_self_clearance: Smallest self clearance over the samples [m] (inf: none).
        samples: Configurations measured (ticks plus bisections).
        peak_velocity: Largest ``|qdot_j| / vmax_j`` [1].
        peak_acceleration: Largest ``|qddot_j| / amax_j`` [1].
        peak_jerk: Largest ``|jerk_j| / jmax_j`` [1], or the largest jerk [rad/s^3]
            when no jerk limit is given.
        joint_margin: Least distance of any joint from its limits [rad].
    """

    ok: bool
    reason: str
    min_clearance: float
    min_self_clearance: float
    samples: int
    peak_velocity: float
    peak_acceleration: float
    peak_jerk: float
    joint_margin: float


class Checker:
    """The dense check of motions in one scene (see the module docstring)."""

    def __init__(self, scene: OracleScene, arm: Arm, lim: Limits) -> None:
        self.scene, self.arm, self.lim = scene, arm, lim
        self.sphere_radius = np.array([s.radius for s in scene.spheres])
        self.sphere_speed = max((s.max_speed for s in scene.spheres), default=0.0)

    def clearances(self, motion: JointMotion, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle and self clearances (T,), (T,) at ``times`` (T,) [s], by pinocchio FK [m].

        Obstacle: ``min |c_m - S_i| - r_i - r_m - rho0`` over spheres m and capsules i;
        self: ``min dist(S_i, S_j) - r_i - r_j - rho0_self`` over the checked pairs
        (inf without them).
        """
        times = np.asarray(times, dtype=float)
        q = motion.position(times)
        segs = [self.arm.segments(qk) for qk in q]
        a = np.array([s[0] for s in segs])
        b = np.array([s[1] for s in segs])
        arm, scene = self.arm, self.scene
        c_obs = np.full(times.size, np.inf)
        if scene.spheres:
            centers = np.stack([s.centers(times) for s in scene.spheres], axis=1)  # (T, M, 3)
            d = point_segment_distance(centers[:, :, None], a[:, None], b[:, None])
            c_obs = (d - arm.radius - self.sphere_radius[:, None]).min(axis=(1, 2)) - scene.rho0
        c_self = np.full(times.size, np.inf)
        if scene.self_collision and arm.pairs.size:
            i, j = arm.pairs[:, 0], arm.pairs[:, 1]
            d = segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j])
            c_self = (d - arm.radius[i] - arm.radius[j]).min(axis=1) - scene.self_rho0
        return c_obs, c_self

    def _rates(self, motion: JointMotion, peaks: np.ndarray, t0: np.ndarray,
               t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (I,), (I,) on how fast the obstacle and self clearances change on each
        interval ``[t0, t1]``; every interval lies within one piece of the motion."""
        mid = 0.5 * (t0 + t1)
        k = np.clip(np.floor(mid / motion.h).astype(int), 0, max(motion.ticks - 1, 0))
        vpk = np.where((mid < motion.end_time)[:, None], peaks[k], 0.0)  # (I, nq)
        link = (vpk @ self.arm.reach).max(axis=1)  # bound on any capsule point's speed
        return link + self.sphere_speed, 2.0 * link

    def _grid(self, motion: JointMotion) -> np.ndarray:
        """Sample times: the motion's knots within the run, the run's ticks after them."""
        end = self.scene.duration
        knots = np.arange(motion.ticks + 1) * motion.h
        knots = knots[knots < end - 1e-12]
        tail_start = max(motion.end_time, 0.0)
        tail = np.arange(tail_start, end, 1.0 / self.scene.rate) if tail_start < end else []
        return np.unique(np.concatenate([knots, tail, [end]]))

    def certify(self, motion: JointMotion) -> Certificate:
        """The dense check of ``motion`` over the scene's whole run."""
        lim, scene = self.lim, self.scene
        peaks = motion.peak_speed()
        nq = self.arm.nq
        pv = float(np.max(peaks / lim.velocity)) if motion.ticks else 0.0
        pa = float(np.max(np.abs(motion.accel) / lim.acceleration))
        da = np.abs(np.diff(motion.accel, axis=0)) / motion.h
        pj = (float(np.max(da / lim.jerk)) if lim.jerk is not None else float(da.max())) \
            if motion.ticks else 0.0
        lo, hi = motion.position_range()
        margin = float(min(np.min(lo - lim.lower), np.min(lim.upper - hi)))
        head = dict(peak_velocity=pv, peak_acceleration=pa, peak_jerk=pj, joint_margin=margin)
        tol = 1.0 + 1e-9
        reason = "ok"
        if motion.accel.shape[1] != nq:
            reason = "joints"
        elif scene.q0 is not None and not np.allclose(motion.q0, scene.q0, atol=1e-12):
            reason = "start"
        elif pv > tol:
            reason = "velocity"
        elif pa > tol:
            reason = "acceleration"
        elif lim.jerk is not None and pj > tol:
            reason = "jerk"
        elif margin < 0.0:
            reason = "joint_limits"
        elif motion.end_time < scene.duration and np.any(np.abs(motion.vk[-1]) > 1e-9):
            reason = "not_at_rest"
        if reason != "ok":
            return Certificate(False, reason, math.nan, math.nan, 0, **head)
        times = self._grid(motion)
        c_obs, c_self = self.clearances(motion, times)
        samples = times.size
        worst = [float(c_obs.min()), float(c_self.min())]
        if worst[0] <= 0.0 or worst[1] <= 0.0:
            return Certificate(False, "sample", *worst, samples, **head)
        # Intervals not yet proved clear, refined level by level.
        t0, t1 = times[:-1], times[1:]
        o0, o1, s0, s1 = c_obs[:-1], c_obs[1:], c_self[:-1], c_self[1:]
        for depth in range(BISECTIONS + 1):
            r_obs, r_self = self._rates(motion, peaks, t0, t1)
            dt = t1 - t0
            bad = ~((o0 + o1 > r_obs * dt) & (s0 + s1 > r_self * dt))
            if not bad.any():
                return Certificate(True, "ok", *worst, samples, **head)
            if depth == BISECTIONS:
                break
            t0, t1, o0, o1, s0, s1 = (x[bad] for x in (t0, t1, o0, o1, s0, s1))
            tm = 0.5 * (t0 + t1)
            om, sm = self.clearances(motion, tm)
            samples += tm.size
            worst = [min(worst[0], float(om.min())), min(worst[1], float(sm.min()))]
            if worst[0] <= 0.0 or worst[1] <= 0.0:
                return Certificate(False, "sample", *worst, samples, **head)
            t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
            o0, o1 = np.concatenate([o0, om]), np.concatenate([om, o1])
            s0, s1 = np.concatenate([s0, sm]), np.concatenate([sm, s1])
        return Certificate(False, "bisection", *worst, samples, **head)


# ---------------------------------------------------------------------------------------
# The search.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verdict:
    """The oracle's answer for one scene.

    Attributes:
        verdict: ``escapable`` or ``unknown``.
        motion: The motion found (``escapable``), else None.
        certificate: Its dense check (``escapable``), else the last failed one or None.
        how: Which candidate family found it (``direct ...``, ``beam ...``), or ``-``.
        best_clearance: The search's best run-minimum clearance at the ticks [m].
        rollouts: Candidates integrated and scored.
        seconds: Wall time [s].
        cut_by_time: The wall-clock budget ended the search before its work budget.
    """

    verdict: str
    motion: JointMotion | None
    certificate: Certificate | None
    how: str
    best_clearance: float
    rollouts: int
    seconds: float
    cut_by_time: bool = False

    def to_dict(self, with_motion: bool = False) -> dict[str, Any]:
        """JSON-able summary (the motion too with ``with_motion``)."""
        out: dict[str, Any] = {
            "verdict": self.verdict, "how": self.how,
            "best_clearance": _finite(self.best_clearance), "rollouts": self.rollouts,
            "seconds": round(self.seconds, 3), "cut_by_time": self.cut_by_time,
        }
        if self.certificate is not None:
            c = self.certificate
            out["certificate"] = {
                "ok": c.ok, "reason": c.reason, "min_clearance": _finite(c.min_clearance),
                "min_self_clearance": _finite(c.min_self_clearance), "samples": c.samples,
                "peak_velocity": c.peak_velocity, "peak_acceleration": c.peak_acceleration,
                "peak_jerk": c.peak_jerk, "joint_margin": c.joint_margin,
            }
        if with_motion and self.motion is not None:
            out["motion"] = self.motion.to_dict()
        return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass
class _Batch:
    """Scored candidates: their knot accelerations from ``k0`` and run-minimum clearance."""

    accel: np.ndarray  # (N, ticks + 1, nq)
    q: np.ndarray  # (N, ticks + 1, nq)
    v: np.ndarray  # (N, ticks + 1, nq)
    score: np.ndarray  # (N,)
    stage_min: np.ndarray  # (N,) clearance over the first stage only


class Oracle:
    """The escape search of one scene (see the module docstring).

    Args:
        scene: A scene table, a scene file, or an :class:`OracleScene`.
        stage_s: Beam stage length [s].
        beam: States kept per stage.
        search_margin: Clearance a candidate must keep at every tick [m].
        self_every: Self pairs are scored at every ``self_every``-th tick in the search.
    """

    def __init__(
        self,
        scene: Mapping[str, Any] | str | os.PathLike[str] | OracleScene,
        stage_s: float = 0.1,
        beam: int = 6,
        search_margin: float = 0.004,
        self_every: int = 5,
    ) -> None:
        self.scene = scene if isinstance(scene, OracleScene) else read_scene(scene)
        self.arm = Arm(self.scene.urdf, self.scene.allowed)
        if self.scene.q0 is None or self.scene.q0.shape != (self.arm.nq,):
            raise OracleInputError("robot.q0", f"must be {self.arm.nq} angles")
        self.lim = limits_of(self.scene, self.arm)
        self.checker = Checker(self.scene, self.arm, self.lim)
        self.h = 1.0 / self.scene.rate
        self.ticks = int(round(self.scene.duration * self.scene.rate))
        self.stage_ticks = max(1, int(round(stage_s / self.h)))
        self.beam = beam
        self.margin = search_margin
        self.self_every = self_every
        times = np.arange(self.ticks + 1) * self.h
        self.times = times
        m = len(self.scene.spheres)
        self.centers = (np.stack([s.centers(times) for s in self.scene.spheres], axis=1)
                        if m else np.zeros((self.ticks + 1, 0, 3)))
        self.sphere_radius = self.checker.sphere_radius
        reach = (self.arm.base_reach + self.arm.radius.max()
                 + (self.sphere_radius.max() if m else 0.0) + self.scene.rho0 + 0.05)
        self.danger = (np.linalg.norm(self.centers, axis=2) < reach).any(axis=1) if m \
            else np.zeros(self.ticks + 1, dtype=bool)
        self.rollouts = 0

    # -- scoring -------------------------------------------------------------------------
    def _clearance(self, q: np.ndarray, ticks: np.ndarray, obs: np.ndarray,
                   own: np.ndarray) -> np.ndarray:
        """(N, T) clearance of configurations ``q`` (N, T, nq) at tick indices ``ticks`` (T,).

        Sphere pairs are measured at the columns ``obs`` (T,) bool, self pairs at ``own``;
        inf elsewhere. A self pair whose cheap bound (midpoints' distance less the
        half-lengths) clears it by 2 cm, or exceeds the smaller clearance already found,
        counts at that bound. Compiled (:func:`_compiled`), the same kinematics as
        :meth:`Arm.segments_batch`.
        """
        arm, sc = self.arm, self.scene
        own = own & bool(sc.self_collision and arm.pairs.size)
        out = np.empty(q.shape[:2])
        m = len(sc.spheres)
        centers = (np.ascontiguousarray(self.centers[ticks]) if m
                   else np.zeros((ticks.size, 0, 3)))
        _kernel(np.ascontiguousarray(q), centers, obs & (m > 0), own, *arm.kernel_args,
                    self.sphere_radius if m else np.zeros(0), arm.pairs.astype(np.int64),
                    arm.half, sc.rho0, sc.self_rho0, out)
        return out

    def _hold_clearance(self, q: np.ndarray, k_stop: np.ndarray) -> np.ndarray:
        """(N,) exact least clearance of still configurations ``q`` (N, nq) from tick
        ``k_stop`` (N,) to the end of the run, against every sphere's path."""
        arm, sc = self.arm, self.scene
        a, b = arm.segments_batch(q)  # (N, L, 3)
        out = np.full(q.shape[0], np.inf)
        end = self.scene.duration
        t0 = k_stop * self.h
        for s in sc.spheres:
            if s.path is None:  # one straight piece from t0 to the end
                c0, c1 = s.centers(t0), s.centers(np.full(t0.size, end))
                d = segment_segment_distance(a, b, c0[:, None], c1[:, None])
                out = np.minimum(out, (d - arm.radius - s.radius).min(axis=1) - sc.rho0)
                continue
            for n in range(q.shape[0]):
                c = s.centers(s.breakpoints(float(t0[n]), end))
                d = segment_segment_distance(a[n][None], b[n][None], c[:-1, None], c[1:, None])
                out[n] = min(out[n], float((d - arm.radius - s.radius).min()) - sc.rho0)
        if sc.self_collision and arm.pairs.size:
            i, j = arm.pairs[:, 0], arm.pairs[:, 1]
            d = segment_segment_distance(a[:, i], b[:, i], a[:, j], b[:, j])
            out = np.minimum(out, (d - arm.radius[i] - arm.radius[j]).min(axis=1)
                             - sc.self_rho0)
        return out

    def _score(self, k0: int, accel: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run-minimum clearance of rollouts from tick ``k0`` (with the hold), and of their
        first stage alone (N,), (N,)."""
        n, t1, nq = q.shape
        moving = np.any(q[:, 1:] != q[:, :-1], axis=2)  # (N, t1 - 1)
        last_move = np.where(moving.any(axis=1),
                             t1 - 1 - np.argmax(moving[:, ::-1], axis=1), 0)  # knot index
        k_stop = k0 + last_move
        horizon = int(last_move.max()) + 1
        rel = np.arange(horizon)
        ticks = k0 + rel
        obs = self.danger[ticks]
        own = (rel % self.self_every == 0) | (rel == horizon - 1)
        c = self._clearance(q[:, :horizon], ticks, obs, own)
        c = np.where(rel[None, :] <= last_move[:, None], c, np.inf)
        hold = self._hold_clearance(q[np.arange(n), last_move], k_stop)
        first = rel <= self.stage_ticks
        stage = c[:, first].min(axis=1)
        stage = np.minimum(stage, np.where(last_move <= self.stage_ticks, hold, np.inf))
        self.rollouts += n
        return np.minimum(c.min(axis=1), hold), stage

    # -- directions ----------------------------------------------------------------------
    def _full_speed(self, u: np.ndarray) -> np.ndarray:
        """(N, nq) directions scaled so that the fastest joint runs at its speed limit."""
        r = np.max(np.abs(u) / self.lim.velocity, axis=1, keepdims=True)
        return np.where(r > 0.0, u / np.where(r > 0.0, r, 1.0), 0.0)

    def _gradients(self, q: np.ndarray, k0: int) -> np.ndarray:
        """(M + 1, nq) joint-space gradients of each sphere's least distance to the arm
        frozen at ``q``, at that sphere's closest approach after tick ``k0``, and their
        normalised sum (directions that move the arm away)."""
        arm, sc = self.arm, self.scene
        nq = arm.nq
        if not sc.spheres:
            return np.zeros((0, nq))
        eps = 1e-5
        qs = np.concatenate([q[None], q + eps * np.eye(nq), q - eps * np.eye(nq)])
        a, b = arm.segments_batch(qs)  # (1 + 2nq, L, 3)
        future = self.centers[k0:]  # (T, M, 3)
        d0 = point_segment_distance(future[:, :, None, :], a[0][None, None], b[0][None, None])
        gap0 = d0 - arm.radius - self.sphere_radius[:, None]  # (T, M, L)
        out = []
        for m in range(len(sc.spheres)):
            t_idx, link = np.unravel_index(np.argmin(gap0[:, m]), gap0[:, m].shape)
            c = future[t_idx, m]
            d = point_segment_distance(c[None], a[:, link], b[:, link])
            g = (d[1:1 + nq] - d[1 + nq:]) / (2 * eps)
            norm = np.linalg.norm(g)
            out.append(g / norm if norm > 0 else g)
        out.append(np.sum(out, axis=0))
        return np.array(out)

    # -- families ------------------------------------------------------------------------
    def _direct(self, rng: np.random.Generator, n_random: int) -> tuple[np.ndarray, list[str]]:
        """(D, nq) full-speed directions of the direct candidates, and their names."""
        nq = self.arm.nq
        eye = np.eye(nq)
        grads = self._gradients(self.scene.q0, 0)
        dirs = [eye, -eye, grads, rng.normal(size=(n_random, nq))]
        names = ([f"joint {j + 1} +" for j in range(nq)] + [f"joint {j + 1} -" for j in range(nq)]
                 + [f"away from sphere {m}" for m in range(grads.shape[0] - 1)]
                 + (["away from all spheres"] if grads.shape[0] else [])
                 + [f"random direction {k}" for k in range(n_random)])
        return self._full_speed(np.concatenate(dirs)), names

    def _run_stage(self, k0: int, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                   targets: np.ndarray) -> _Batch:
        ticks = self.ticks - k0
        acc, pos, vel = rollout(q, v, a, targets, self.stage_ticks, ticks, self.lim, self.h)
        score, stage = self._score(k0, acc, pos)
        return _Batch(acc, pos, vel, score, stage)

    def classify(
        self, budget_s: float = 30.0, seed: int = 0, max_rollouts: int = 12000
    ) -> Verdict:
        """Search for an escape; certify the best candidates until one passes.

        Args:
            budget_s: Wall-clock safety net [s].
            seed: Seed of the random directions.
            max_rollouts: Work budget: candidates integrated and scored.
        """
        t_start = time.perf_counter()
        rng = np.random.default_rng(seed)
        self.rollouts = 0
        nq = self.arm.nq
        q0 = self.scene.q0
        best = -math.inf
        failed: Certificate | None = None
        tried: set[bytes] = set()

        def out_of_time() -> bool:
            return time.perf_counter() - t_start > budget_s

        def certify(accel_full: np.ndarray, how: str) -> Verdict | None:
            nonlocal failed
            key = np.round(accel_full, 9).tobytes()
            if key in tried:
                return None
            tried.add(key)
            motion = JointMotion(q0.copy(), self.h, accel_full)
            cert = self.checker.certify(motion)
            if cert.ok:
                return Verdict("escapable", motion, cert, how, best, self.rollouts,
                               time.perf_counter() - t_start)
            failed = cert
            return None

        def try_direct(b: _Batch, names: Sequence[str]) -> Verdict | None:
            nonlocal best
            best = max(best, float(b.score.max()))
            for i in np.argsort(-b.score)[:4]:
                if b.score[i] <= self.margin or out_of_time():
                    break
                got = certify(b.accel[i].copy(), names[i])
                if got is not None:
                    return got
            return None

        # 1. Direct: one full-speed target held for D, then brake.
        dirs, kinds = self._direct(rng, n_random=48)
        holds = np.array([0.05, 0.1, 0.2, 0.3, 0.5, 0.8, 1.2, 2.0])
        stages = np.maximum(1, np.round(holds / (self.stage_ticks * self.h)).astype(int))
        s_max = int(stages.max())
        for d0 in range(0, dirs.shape[0], 16):
            if out_of_time() or self.rollouts >= max_rollouts:
                break
            block = dirs[d0:d0 + 16]
            targets = np.zeros((block.shape[0] * stages.size, s_max, nq))
            names = []
            for k in range(block.shape[0]):
                for n_st in stages:
                    names.append(f"direct: {kinds[d0 + k]}, held "
                                 f"{n_st * self.stage_ticks * self.h:g} s")
            for i, n_st in enumerate(stages):
                targets[i::stages.size, :n_st] = block[:, None, :]
            b = self._run_stage(0, np.repeat(q0[None], targets.shape[0], 0),
                                np.zeros_like(targets[:, 0]), np.zeros_like(targets[:, 0]),
                                targets)
            got = try_direct(b, names)
            if got is not None:
                return got
        # 2. Beam over stages: expand, score "stage then brake", keep the best.
        states = [(np.zeros((1, nq)), q0.copy(), np.zeros(nq), np.zeros(nq), math.inf)]
        k0 = 0
        n_stage = 0
        last_danger = int(np.flatnonzero(self.danger)[-1]) if self.danger.any() else 0
        while k0 < min(self.ticks, last_danger + 1):
            if out_of_time() or self.rollouts >= max_rollouts:
                break
            expansions = []
            for prefix, q, v, a, pmin in states:
                tg = [v[None], self._full_speed(self._gradients(q, k0))]
                push = np.repeat(v[None], 2 * nq, 0)
                push[np.arange(nq), np.arange(nq)] = self.lim.velocity
                push[nq + np.arange(nq), np.arange(nq)] = -self.lim.velocity
                tg += [push, self._full_speed(rng.normal(size=(12, nq)))]
                tg = np.concatenate(tg)
                expansions.append((prefix, q, v, a, pmin, tg))
            targets = np.concatenate([e[5] for e in expansions])[:, None, :]
            owner = np.concatenate([np.full(e[5].shape[0], i) for i, e in enumerate(expansions)])
            qs = np.array([expansions[i][1] for i in owner])
            vs = np.array([expansions[i][2] for i in owner])
            as_ = np.array([expansions[i][3] for i in owner])
            b = self._run_stage(k0, qs, vs, as_, targets)
            pmins = np.array([expansions[i][4] for i in owner])
            b.score = np.minimum(b.score, pmins)
            best = max(best, float(b.score.max()))
            for i in np.argsort(-b.score)[:4]:
                if b.score[i] <= self.margin or out_of_time():
                    break
                prefix = expansions[owner[i]][0]
                full = np.zeros((self.ticks + 1, nq))
                full[:k0 + 1] = prefix[:k0 + 1] if prefix.shape[0] > 1 else 0.0
                full[k0:] = b.accel[i]
                how = f"beam ({n_stage + 1} stages of {self.stage_ticks * self.h:g} s)"
                got = certify(full, how)
                if got is not None:
                    return got
            # Keep the states whose stage itself is clear, ranked by their completed score.
            alive = np.flatnonzero(np.minimum(b.stage_min, pmins) > self.margin)
            if alive.size == 0:
                break
            keep = alive[np.argsort(-b.score[alive])[: self.beam]]
            k1 = k0 + self.stage_ticks
            new_states = []
            for i in keep:
                prefix = expansions[owner[i]][0]
                full = np.zeros((k1 + 1, nq))
                if prefix.shape[0] > 1:
                    full[:k0 + 1] = prefix[:k0 + 1]
                m = min(self.stage_ticks, b.accel.shape[1] - 1)
                full[k0:k0 + m + 1] = b.accel[i, : m + 1]
                new_states.append((full, b.q[i, m], b.v[i, m], b.accel[i, m],
                                   min(float(np.minimum(b.stage_min[i], pmins[i])), math.inf)))
            states = new_states
            k0 = k1
            n_stage += 1
        return Verdict("unknown", None, failed, "-", best, self.rollouts,
                       time.perf_counter() - t_start, cut_by_time=out_of_time())


def classify(
    scene: Mapping[str, Any] | str | os.PathLike[str],
    budget_s: float = 30.0,
    seed: int = 0,
    max_rollouts: int = 12000,
) -> Verdict:
    """:meth:`Oracle.classify` of one scene (a table, a file or an :class:`OracleScene`)."""
    return Oracle(scene).classify(budget_s=budget_s, seed=seed, max_rollouts=max_rollouts)


# ---------------------------------------------------------------------------------------
# The command line.
# ---------------------------------------------------------------------------------------


def _job(args: tuple[int, dict[str, Any], float, int, int, bool]) -> dict[str, Any]:
    index, table, budget, seed, max_rollouts, with_motion = args
    v = classify(table, budget_s=budget, seed=seed, max_rollouts=max_rollouts)
    print(f"scene {index}: {v.verdict} ({v.how}; {v.rollouts} candidates, {v.seconds:.1f} s)",
          file=sys.stderr, flush=True)
    return {"scene": index, **v.to_dict(with_motion)}


def machine() -> str:
    """One line naming the machine and the versions."""
    from importlib.metadata import PackageNotFoundError, version

    from bench_planar import cpu_name

    cpu = cpu_name(platform.machine())
    vers = []
    for n in ("numpy", "pin"):
        try:
            vers.append(f"{n} {version(n)}")
        except PackageNotFoundError:
            vers.append(f"{n} -")
    return f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, " + \
        ", ".join(vers)


def main(argv: list[str] | None = None) -> int:
    """Classify a suite's scenes (write verdicts JSON) or scene files (print a line each)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("inputs", nargs="+", help="a suite TOML (with --out) or scene TOML files")
    p.add_argument("--out", help="verdicts JSON of a suite")
    p.add_argument("--limit", type=int, default=None, help="the suite's first N scenes")
    p.add_argument("--budget", type=float, default=60.0, help="wall-clock cap per scene [s]")
    p.add_argument("--max-rollouts", type=int, default=12000, help="work budget per scene")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--motions", action="store_true", help="store the motions in the JSON")
    args = p.parse_args(argv)
    if args.out is not None:
        if len(args.inputs) != 1:
            print("error: --out takes one suite file", file=sys.stderr)
            return 2
        from newtonapf.bench.scene_loop import drawn_scenes, map_jobs

        suite, drawn = drawn_scenes(args.inputs[0], args.limit)
        jobs = [(d.index, d.scene, args.budget, args.seed, args.max_rollouts, args.motions)
                for d in drawn]
        t0 = time.perf_counter()
        rows = list(map_jobs(_job, jobs, args.workers))
        counts = {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}
        doc = {
            "suite": suite.name, "family": suite.family.name, "seed": suite.seed,
            "scenes": len(rows), "oracle_seed": args.seed, "budget_s": args.budget,
            "max_rollouts": args.max_rollouts, "counts": counts,
            "cut_by_time": sum(bool(r["cut_by_time"]) for r in rows),
            "machine": machine(), "wall_seconds": round(time.perf_counter() - t0, 1),
            "verdicts": rows,
        }
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
        print(f"{args.out}: {counts} in {doc['wall_seconds']} s ({machine()})")
        return 0
    for path in args.inputs:
        try:
            v = classify(path, budget_s=args.budget, seed=args.seed,
                         max_rollouts=args.max_rollouts)
        except (OracleInputError, OSError) as e:
            print(f"error: {path}: {e}", file=sys.stderr)
            return 2
        c = v.certificate
        extra = "" if c is None else f", certified min clearance {c.min_clearance * 1e3:.1f} mm"
        print(f"{path}: {v.verdict} ({v.how}; {v.rollouts} rollouts, {v.seconds:.1f} s{extra})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
