"""The continuous check of a control tick: the tick, then the arm braking to rest.

A tick is accepted only when its *track* (:mod:`newtonapf.kernels.otg`: the tick toward
its target velocity, then the jerk-limited braking profile from the tick's end state to
rest) is proved clear:

- during the tick, of every obstacle, the moving ones with their travel over the tick
  (``|v_j| t``: the obstacles' Euclidean speed, as in :func:`newtonapf.solver.safety.
  moving_step_is_safe`);
- for the whole track, tick and braking, of the static obstacles, of the self pairs and
  of the joint limits (and the joint-limit barrier's pole). Among moving obstacles
  stopping is not always the safe choice; there the velocity-aware filter and the evade
  rule decide (see docs/control.md).

The proof is conservative advancement along a curved joint path. From a configuration
on the track at time t with clearances c, each joint j still travels at most ``S_j``
(its total variation to the end, exact from the track), so every point of link i moves
at most ``D_i = robot.motion_bound(S, state)_i`` (a bound that holds for any path with
those variations); when every clearance exceeds the motion that could close it, the
rest is proved at once. Otherwise the check advances by the time ``tau`` in which no
pair can close its clearance at the track's peak joint speeds, re-measures there, and
goes on. Joint limits are exact: each joint's extreme positions on its track.

A self pair's distance changes only through the joints that move one of its links and
not the other, so its bound counts only those (:attr:`TrackChecker.relative`): two
covers of neighbouring links that always stay close are not a reason to refuse a tick.
With the arm at rest or slow and far from everything, the first bound proves the whole
track from the tick's own evaluation, with no further distance query.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.kernels import otg
from newtonapf.problem import Evaluation, Problem

MIN_ADVANCE = 1e-7
"""Advancement step [s] below which the track counts as touching a forbidden zone."""


@dataclass(frozen=True)
class TrackCheck:
    """The verdict on one track.

    Attributes:
        safe: Proved clear.
        evals: Distance queries made beyond the tick's own evaluation.
        blocker: What refused it: ``""`` when safe, ``obstacle`` (a static obstacle),
            ``moving`` (a moving obstacle during the tick), ``self``, ``joint_limit`` or
            ``budget`` (not proved within the query budget).
    """

    safe: bool
    evals: int
    blocker: str = ""


def joint_room(problem: Problem) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) positions [rad] a track must stay within, or None without limits.

    With a joint-limit field the barrier's pole (``joint_rho0``) is a forbidden zone,
    entered at the pole itself; without one a joint may rest on its limit.
    """
    robot = problem.robot
    if not robot.has_limits:
        return None
    pole = problem.joint_rho0
    if pole is None:
        return robot.lower, robot.upper
    # Strictly inside the pole: a hair's breadth keeps a track that ends on it refused.
    eps = 1e-12 + 1e-12 * np.abs(robot.upper - robot.lower)
    return robot.lower + pole + eps, robot.upper - pole - eps


class TrackChecker:
    """Proves tracks of one problem clear; holds the robot's configuration-free tables.

    Args:
        problem: The problem (its world may change between checks).

    Attributes:
        reach: (nq, L) ``reach[k, i]`` bounds how far any point of link i moves per
            radian of joint k, from any configuration (``robot.motion_bound`` of a unit
            step).
        relative: (nq, P) the same for self pair p's RELATIVE motion: only joints that
            move one of its links and not the other change its distance (the joints
            that move both move them rigidly together), so ``S @ relative`` bounds how
            much a self pair's distance can change when joint j travels ``S_j``.
    """

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        robot = problem.robot
        nq = problem.nq
        self.reach = np.stack([robot.motion_bound(np.eye(nq)[k]) for k in range(nq)])
        pairs = problem.world.pairs
        ra, rb = self.reach[:, pairs[:, 0]], self.reach[:, pairs[:, 1]]
        self.relative = np.where(ra > 0, 0.0, rb) + np.where(rb > 0, 0.0, ra)

    def check(
        self,
        start: Evaluation,
        track: np.ndarray,
        nseg: np.ndarray,
        t_tick: float,
        t_rest: float,
        moving: np.ndarray,
        speeds: np.ndarray,
        max_evals: int = 12,
    ) -> TrackCheck:
        """Whether a tick's track is clear (see the module docstring).

        Args:
            start: The safe evaluation at the track's start configuration.
            track: (nq, K, 5) the track's segments (:func:`newtonapf.kernels.otg.build_track`).
            nseg: (nq,) segments per joint.
            t_tick: The tick's length [s]: moving obstacles count until then.
            t_rest: Time [s] at which the track is at rest.
            moving: (M,) which obstacles move this tick.
            speeds: (M,) their Euclidean speeds [m/s].
            max_evals: Distance queries allowed beyond ``start``.
        """
        problem = self.problem
        robot, world = problem.robot, problem.world
        nq = problem.nq
        room = joint_room(problem)
        if room is not None:
            lo, hi = np.empty(nq), np.empty(nq)
            otg.extent(track, nseg, lo, hi)
            if np.any(lo < room[0]) or np.any(hi > room[1]):
                return TrackCheck(False, 0, "joint_limit")
        static = ~moving
        any_moving = bool(moving.any())
        s_all, s_tick, peak = np.empty(nq), np.empty(nq), np.empty(nq)
        q = np.empty(nq)
        p0 = world.obstacle_positions() if any_moving else None
        v = world.obstacle_velocities
        t, c, state, evals = 0.0, start.clearance, start.state, 0
        try:
            while True:
                otg.variation(track, nseg, t, np.inf, s_all)
                d_all = robot.motion_bound(s_all, state)
                in_tick = any_moving and t < t_tick
                ok = _static_clear(c, static, d_all) and _self_clear(c, s_all @ self.relative)
                if ok and in_tick:
                    otg.variation(track, nseg, t, t_tick, s_tick)
                    d_tick = robot.motion_bound(s_tick, state)
                    ok = _moving_clear(c, moving, d_tick, speeds * (t_tick - t))
                if ok:
                    return TrackCheck(True, evals)
                # Advance by the time in which nothing can close its clearance.
                otg.peak_speed(track, nseg, t, peak)
                rate = peak @ self.reach  # configuration-free: linear in the speeds
                tau, blocker = _time_to_contact(c, static, moving if in_tick else None, speeds,
                                                peak @ self.relative, rate)
                if tau <= MIN_ADVANCE:
                    return TrackCheck(False, evals, blocker)
                if evals >= max_evals:
                    return TrackCheck(False, evals, "budget")
                t += tau
                if t >= t_rest:
                    return TrackCheck(True, evals)
                otg.sample(track, nseg, t, q)
                if any_moving:
                    world.update(p0 + min(t, t_tick) * v)
                ev = problem.evaluate(q, value=False)
                evals += 1
                c, state = ev.clearance, ev.state
                blocker = _inside(c, moving, any_moving and t < t_tick)
                if blocker:
                    return TrackCheck(False, evals, blocker)
        finally:
            if any_moving and evals:
                world.update(p0)


def _static_clear(c, static: np.ndarray, d: np.ndarray) -> bool:
    if not c.pairs.size or not static.any():
        return True
    cs = c.links if static.all() else c.pairs[:, static].min(axis=1)
    return bool(np.all(cs > d))


def _moving_clear(c, moving: np.ndarray, d: np.ndarray, travel: np.ndarray) -> bool:
    if not c.pairs.size or not moving.any():
        return True
    cm = c.pairs[:, moving]
    return bool(np.all(cm > d[:, None] + travel[moving][None, :]))


def _self_clear(c, d: np.ndarray) -> bool:
    if not c.self_pairs.size:
        return True
    return bool(np.all(c.self_pairs > d))


def _time_to_contact(c, static, moving, speeds, self_rate, rate) -> tuple[float, str]:
    """Smallest time [s] after which some pair could reach its zone, and which kind."""
    tau, blocker = np.inf, "obstacle"
    with np.errstate(divide="ignore", invalid="ignore"):
        if c.pairs.size and static.any():
            cs = c.pairs[:, static].min(axis=1)
            m = rate > 0
            if m.any():
                tau = float(np.min(cs[m] / rate[m]))
        if moving is not None and c.pairs.size and moving.any():
            r = rate[:, None] + speeds[moving][None, :]
            cm = c.pairs[:, moving]
            m = r > 0
            if m.any():
                x = float(np.min(cm[m] / r[m]))
                if x < tau:
                    tau, blocker = x, "moving"
        if c.self_pairs.size:
            r = self_rate
            m = r > 0
            if m.any():
                x = float(np.min(c.self_pairs[m] / r[m]))
                if x < tau:
                    tau, blocker = x, "self"
    return tau, blocker


def _inside(c, moving: np.ndarray, in_tick: bool) -> str:
    """Which kind of pair that counts at this point of the track is inside its zone, or "".

    Moving obstacles count only during the tick; joints are checked exactly elsewhere.
    """
    if c.self_pairs.size and c.self_pairs.min() <= 0.0:
        return "self"
    if c.pairs.size:
        static = ~moving
        if static.any() and c.pairs[:, static].min() <= 0.0:
            return "obstacle"
        if in_tick and moving.any() and c.pairs[:, moving].min() <= 0.0:
            return "moving"
    return ""
