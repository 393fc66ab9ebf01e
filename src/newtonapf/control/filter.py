"""The velocity-aware safety filter: a QP over the target velocity, moving obstacles in it.

The command law's nominal target ``v_nom`` (docs/control.md) is replaced by the nearest
velocity, in the joint-speed-normalised metric ``sum_i ((v_i - v_nom_i) / vmax_i)^2``,
that meets:

- **hard rows**, one per pair near its forbidden zone (every obstacle pair and self pair
  the fields see): a time-varying control barrier function on ``h = rho - rho0``,

      dh/dt = n . (J_p v - v_obs) >= -gamma h,

  with n the unit normal from the obstacle to the link's closest point p, J_p that
  point's position Jacobian, v_obs the obstacle's velocity (0 for a static obstacle;
  ``(J_a - J_b)`` and no v_obs for a self pair) and gamma the law's gain: a clearance may
  close no faster than the law closes the goal error. A self pair's barrier is on
  ``h = rho - self_rho0 - SELF_MARGIN``: the filter keeps it :data:`SELF_MARGIN` clear
  of its zone, where the track check can still prove a full-speed track within its
  query budget (docs/control.md);
- **soft rows**, one per link and moving sphere near the region the sphere will sweep
  over the prediction horizon T (``control.horizon``): the same barrier on the distance
  ``h_s`` to that swept region (a capsule from the sphere's centre now to where it will be
  at t + T, under constant velocity or along its known path). Inside it ``h_s < 0`` and
  the row asks the link to leave at ``gamma |h_s|``, sideways out of the sphere's way, long
  before the sphere itself is near: the repulsion sees where an obstacle is, these rows
  where it is going;
- the joint speed limits (and each joint's braking room before its limit) as a box.

Rows are softened by exact penalties (:mod:`newtonapf.kernels.qp`): hard rows weigh
:data:`HARD_PENALTY`, soft rows :data:`SOFT_PENALTY`, so when every row can be met the
result meets them all, and when not it is the least-violating velocity, hard rows first.
A tick whose hard rows cannot all be met is counted (``infeasible_ticks``); its command
is never dropped. The filter's output goes through the trajectory generator, so it
stays within the acceleration and jerk limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kernels import qp
from newtonapf.problem import Evaluation, Problem

HARD_PENALTY = 1e4
"""Penalty of a hard row's violation, per unit of normalised speed."""

SOFT_PENALTY = 10.0
"""Penalty of a soft (prediction) row's violation: above any multiplier a feasible
projection of speeds within their limits needs, far below the hard rows'."""

DEFAULT_HORIZON = 0.5
"""Prediction horizon ``control.horizon`` [s]: about the time a 7-DOF arm at 10 rad/s^2
needs to move a link 0.2 m sideways from rest, the width of a 0.1 m sphere's way."""

ROUTE_MARGIN = 0.005
"""Clearance [m] the hard rows keep from an obstacle's zone while a route is followed:
``h = rho - rho0 - ROUTE_MARGIN``. A route's waypoint pulls with no repulsion, so that
only the barrier holds the arm off what blocks it, and it held it ever closer, at
3e-5 m in the blocked route of ``tests/test_control_fallback.py``; there no track
could be proved clear within the check's query budget, not even one leading away, and
the arm stood still through 67 plans in 40 s. With the margin it stays 5 mm clear, the
route is given up, and the method's law lifts it off."""

SELF_MARGIN = 0.008
"""Clearance [m] the filter keeps between a self pair and its zone (``self_rho0``).

The track check proves a self pair by conservative advancement: each distance query
advances the proof by the pair's clearance over a bound on its relative speed, so a pair
held at its zone's edge makes full-speed tracks run out of queries. In scene 29 of
``suites/dynamic_fast.toml`` (a Panda evading a 0.7 m/s sphere) the filter held
``panda_link2``/``panda_link6`` 1.1-1.5 mm from their zone: 68 of the 80 ticks before
the sphere arrived were cut back to a half or a quarter of the target, and the hand
ended 70 mm inside ``rho0``. With this margin the pair stays at least 4.8 mm clear, 40
of those ticks are cut, and the run keeps ``rho0``. A pair inside the margin is asked to
open at ``gamma`` times its depth into it."""

VIOLATION_TOL = 1e-6
"""A hard row violated by more than this (normalised speed [1]) makes the tick infeasible."""


@dataclass(frozen=True)
class FilterResult:
    """What the filter did in one tick.

    Attributes:
        target: (nq,) the filtered target velocity [rad/s].
        hard_rows: Hard rows in the QP.
        soft_rows: Soft (prediction) rows in the QP.
        infeasible: Some hard row could not be met.
        violation: The largest hard row's violation [m/s].
    """

    target: np.ndarray
    hard_rows: int
    soft_rows: int
    infeasible: bool
    violation: float


class SafetyFilter:
    """The QP of the module docstring, for one problem.

    Args:
        problem: The problem.
        vmax: (nq,) joint speed limits [rad/s].
        gamma: Barrier rate [1/s] (the law's gain).
        horizon: Prediction horizon [s]; 0 switches the soft rows off.
    """

    def __init__(self, problem: Problem, vmax: np.ndarray, gamma: float,
                 horizon: float = DEFAULT_HORIZON) -> None:
        self.problem = problem
        self.vmax = np.asarray(vmax, dtype=float)
        self.gamma = float(gamma)
        self.horizon = float(horizon)
        self.weights = 1.0 / self.vmax**2
        self._lam = np.zeros(0)
        self.forecast: dict[int, np.ndarray] = {}
        """Obstacle index -> (K, d) its reference point at K instants from now to
        ``now + horizon``: its known motion (a scene's ``path``). Obstacles not in it are
        predicted at constant velocity."""

    def __call__(self, ev: Evaluation, nominal: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, obstacle_margin: float = 0.0) -> FilterResult:
        """Filter ``nominal`` (nq,) [rad/s] at the evaluation ``ev``, within ``[lo, hi]``.

        ``obstacle_margin`` [m] is the clearance the obstacle rows keep from their zones
        (:data:`ROUTE_MARGIN` while the controller follows a route, else 0).
        """
        problem = self.problem
        world = problem.world
        state = ev.state
        v_obs = world.obstacle_velocities
        prox = ev.prox
        rows, bounds, pen = [], [], []
        hard = 0
        c = prox.obstacle
        if len(c):
            a, b = self._pair_rows(state, c, problem.rho0, v_obs[c.obstacle],
                                   obstacle_margin)
            rows.append(a)
            bounds.append(b)
            hard += a.shape[0]
        s = prox.self_contacts
        if len(s):
            jac = state.point_jacobians(s.link, s.point)
            jac -= state.point_jacobians(s.other_link, s.other_point)
            a = np.einsum("mk,mkn->mn", s.normal, jac)
            b = -self.gamma * (s.rho - problem.self_rho0 - SELF_MARGIN)
            rows.append(a)
            bounds.append(b)
            hard += a.shape[0]
        pen.append(np.full(hard, HARD_PENALTY))
        soft = 0
        if self.horizon > 0.0 and np.any(v_obs):
            a, b = self._sweep_rows(state, v_obs)
            if a.shape[0]:
                rows.append(a)
                bounds.append(b)
                soft = a.shape[0]
                pen.append(np.full(soft, SOFT_PENALTY))
        nq = problem.nq
        if not rows:
            return FilterResult(np.clip(nominal, lo, hi), 0, 0, False, 0.0)
        a = np.concatenate(rows)
        b = np.concatenate(bounds)
        mu = np.concatenate(pen)
        # Rows in units of normalised speed: |a_k * vmax| = 1.
        norm = np.linalg.norm(a * self.vmax[None, :], axis=1)
        keep = norm > 1e-12
        a, b, mu = a[keep] / norm[keep, None], b[keep] / norm[keep], mu[keep]
        hard_kept = int(np.count_nonzero(keep[:hard]))
        lam = self._warm(a.shape[0])
        x = np.empty(nq)
        qp.solve(nominal, self.weights, lo, hi, a, b, mu, lam, x)
        self._lam = lam
        viol = b[:hard_kept] - a[:hard_kept] @ x
        worst = float(np.max(viol * norm[keep][:hard_kept])) if hard_kept else 0.0
        infeasible = bool(hard_kept and np.max(viol) > VIOLATION_TOL)
        return FilterResult(x, hard_kept, a.shape[0] - hard_kept, infeasible, max(worst, 0.0))

    def _warm(self, m: int) -> np.ndarray:
        """The previous tick's multipliers as a warm start (zeros when the rows changed)."""
        lam = self._lam if self._lam.shape[0] == m else np.zeros(m)
        return lam.copy()

    def _pair_rows(self, state, c: Contacts, rho0: float, v_obs: np.ndarray,
                   margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``n^T J v >= n . v_obs - gamma (rho - rho0 - margin)`` of obstacle contacts."""
        jac = state.point_jacobians(c.link, c.point)
        a = np.einsum("mk,mkn->mn", c.normal, jac)
        b = np.einsum("mk,mk->m", c.normal, v_obs) - self.gamma * (c.rho - rho0 - margin)
        return a, b

    def _sweep_rows(self, state, v_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Soft barrier rows on the distance to each moving sphere's swept region."""
        problem = self.problem
        robot = problem.robot
        seg_a, seg_b, radii = state.seg_a, state.seg_b, robot.radii
        reach = max((f.reach for f in problem.fields[len(problem.goal_fields):]),
                    default=problem.rho0)
        rows, bounds = [], []
        nl = seg_a.shape[0]
        for offset, group in _spheres(problem.world):
            idx = np.arange(offset, offset + group.count)
            moving = np.linalg.norm(v_obs[idx], axis=1) > 0.0
            for j_local in np.nonzero(moving)[0]:
                j = idx[j_local]
                for a0, a1 in self._path(j, group.centers[j_local], v_obs[j]):
                    s, t, p, o = closest_between_segments(
                        seg_a, seg_b, np.broadcast_to(a0, seg_a.shape),
                        np.broadcast_to(a1, seg_a.shape))
                    diff = p - o
                    dist = np.linalg.norm(diff, axis=1)
                    h = dist - radii - group.radii[j_local] - problem.rho0
                    # Allowed pairs get no row (World.allowed).
                    near = np.nonzero((h < reach - problem.rho0)
                                      & ~problem.world.allowed[:, j])[0]
                    if not near.size:
                        continue
                    n = diff[near] / np.maximum(dist[near], 1e-12)[:, None]
                    flat = dist[near] < 1e-9  # on the sweep's axis: leave across it
                    if flat.any():
                        n[flat] = _across(a1 - a0, seg_b[near][flat] - seg_a[near][flat])
                    jac = state.point_jacobians(np.arange(nl)[near], p[near])
                    rows.append(np.einsum("mk,mkn->mn", n, jac))
                    bounds.append(n @ v_obs[j] - self.gamma * h[near])
        if not rows:
            return np.zeros((0, problem.nq)), np.zeros(0)
        return np.concatenate(rows), np.concatenate(bounds)

    def _path(self, j: int, center: np.ndarray, v: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """The segments of obstacle j's predicted path over the horizon."""
        pts = self.forecast.get(int(j))
        if pts is not None:
            return [(pts[k], pts[k + 1]) for k in range(pts.shape[0] - 1)]
        return [(center, center + v * self.horizon)]


def _spheres(world) -> list[tuple[int, Spheres]]:
    """(first index, group) of every sphere group, read per tick (World.add may add one)."""
    out, offset = [], 0
    for group in world.obstacles:
        if isinstance(group, Spheres):
            out.append((offset, group))
        offset += group.count
    return out


def _across(axis: np.ndarray, link: np.ndarray) -> np.ndarray:
    """Unit vectors perpendicular to ``axis`` (d,), preferring across each link (m, d)."""
    u = axis / max(float(np.linalg.norm(axis)), 1e-300)
    n = np.empty_like(link)
    for k in range(link.shape[0]):
        cand = link[k] - (link[k] @ u) * u
        if np.linalg.norm(cand) < 1e-9:
            basis = np.eye(u.shape[0])[int(np.argmin(np.abs(u)))]
            cand = basis - (basis @ u) * u
        n[k] = cand / np.linalg.norm(cand)
    return n
