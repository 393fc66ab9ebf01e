"""A collision-free path in configuration space, from a start to the goal: OMPL, then Newton.

:func:`plan_path` is the whole global planner:

1. Goal configurations from the field (:class:`~newtonapf.planning.goals.GoalSampler`).
2. OMPL from the start to all of them at once (:func:`~newtonapf.planning.ompl_query.query`),
   with the compiled clearance as state validity and the continuous step check as
   motion validity; then OMPL's simplifier.
3. Newton steps on the path's length energy (:func:`~newtonapf.planning.smoothing.newton_smooth`).
4. Every segment of the result checked again, from scratch, by the continuous check.

It works in rounds, so that an easy query stays cheap and a hard one gets what it
needs. Round k wants ``GOALS_FIRST * 2^k`` goal configurations (at most
:data:`GOALS_MAX`) and gives the planner ``CHECKS_FIRST * 2^k`` motion checks, with a
fresh planner seeded from ``solver.seed`` and k. When the start is a route (a stalled
local run), rounds alternate between the route's rows as start states (rounds 1, 3,
...) and the start alone (rounds 2, 4, ...): see :data:`START_ONLY`. Counting checks
instead of seconds keeps a round's outcome independent of the machine's speed: with the
same seed, the same inputs give the same path, unless the budget
``solver.global_time`` (over all rounds, CPU seconds of the planning thread:
:mod:`newtonapf.planning.budget`) runs out first.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from newtonapf.planning.budget import Budget
from newtonapf.planning.goals import GoalSampler
from newtonapf.planning.ompl_query import query
from newtonapf.planning.path import first_unsafe_segment, path_length
from newtonapf.planning.smoothing import coarsen, newton_smooth
from newtonapf.planning.validity import ConfigurationChecker
from newtonapf.problem import Problem
from newtonapf.solver.run import SolverSettings

GOALS_FIRST = 4
"""Goal configurations of the first round; each round doubles it."""

GOALS_MAX = 64
"""Most goal configurations one round hands OMPL."""

IK_TRIES = 4
"""Newton attempts per goal configuration a round wants (many starts end in collision)."""

TURNS = 0.5
"""Turns either way of the start a joint without limits may make.

Half a turn: the box is one turn wide, centred on the start, and holds every pose of
the joint once. A full turn either way also holds routes that swing the long way round,
at a cost: on 30 published ``planar_random`` scenes Newton fails, both solved 27 within
30000 motion checks, with a median of 655 checks and a 3.6 rad path at half a turn, and
1011 checks and a 4.9 rad path at a full turn.
"""

START_STATES = 16
"""Most rows of a start route handed to OMPL as start states."""

START_ONLY = 2
"""Every START_ONLY-th round plans from the route's first row alone.

A stalled route's rows help when the field got most of the way, as in Test 1, whose
path branches off the route; they hurt when the field ran into a pocket, whose rows
then root the tree where the field could not leave. On 3 of the 8 planar_random
scenes the fallback failed in 10 s from the route (2026-12-20, docs/planning.md),
planning from the start alone found a path in 4 to 7 s.
"""

CHECKS_FIRST = 2000
"""Motion checks of the first round's planner; each round doubles it."""

SPACING = 2.0
"""The smoothing's waypoint spacing, in ``solver.max_step`` [rad]."""

BLOCKED_GOAL = 32
"""Configurations at the goal, all invalid and none valid, after which a plan that may
give up (``blocked_goal``) ends ``no_path_found``: the goal is blocked in this world.

In a snapshot of a moving world a sphere can sit on the goal; every goal configuration
then collides, and the plan would spend its whole budget looking for one while the
world moves on. On scene 12 of ``suites/dynamic_fallback.toml`` 39 of 60 Newton runs
reached the goal and all 39 collided; the plan ran 10 s and ended with nothing.
"""

REASONS = ("found", "no_path_found", "cancelled")
""":attr:`GlobalPath.reason`."""


@dataclass(frozen=True)
class GlobalPath:
    """What the global planner found.

    Attributes:
        reason: ``found`` | ``no_path_found`` (nothing within the budget) |
            ``cancelled`` (``stop`` said so).
        path: (K, nq) the path, start to a goal configuration [rad], every segment
            proved clear; None unless found.
        raw: (K0, nq) OMPL's path before any shortening; None unless found.
        seconds: Wall time of the whole plan [s].
        goals: Valid goal configurations found.
        ik_attempts: Newton runs made for them.
        rounds: Rounds run.
        state_checks: State validity checks made.
        motion_checks: Motion (continuous) checks made.
        planner: ``solver.global_planner``.
        seed: ``solver.seed``.
        ompl_planner: OMPL's name of the planner that ran last (``RRTConnect``, ...);
            None when no query ran.
    """

    reason: str
    path: np.ndarray | None
    raw: np.ndarray | None
    seconds: float
    goals: int
    ik_attempts: int
    rounds: int
    state_checks: int
    motion_checks: int
    planner: str
    seed: int
    ompl_planner: str | None = None

    @property
    def found(self) -> bool:
        """Whether there is a path."""
        return self.path is not None

    @property
    def length(self) -> float | None:
        """Joint-space length of the path [rad]; None without one."""
        return None if self.path is None else path_length(self.path)


def joint_box(problem: Problem, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planner's state space: each joint's limits, or one turn for a joint without.

    A joint without limits spans ``[q0 - pi, q0 + pi]`` around the start ``q0`` (see
    :data:`TURNS`), widened to hold the whole route.

    Args:
        problem: The problem.
        q: (nq,) the start, or (T, nq) a route [rad]; it lies in the box.

    Returns:
        ``(lower, upper, unlimited)``: (nq,) bounds [rad] and which joints have no limit
        on either side (their goal configurations are wrapped into [-pi, pi)).
    """
    robot = problem.robot
    nq = robot.nq
    if robot.has_limits:
        lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    else:
        lo, hi = np.full(nq, -np.inf), np.full(nq, np.inf)
    unlimited = ~np.isfinite(lo) & ~np.isfinite(hi)
    q = np.asarray(q, dtype=float).reshape(-1, nq)
    turn = TURNS * 2.0 * np.pi
    lower = np.where(np.isfinite(lo), lo, np.minimum(q[0] - turn, q.min(axis=0)))
    upper = np.where(np.isfinite(hi), hi, np.maximum(q[0] + turn, q.max(axis=0)))
    return lower, upper, unlimited


def start_indices(route: np.ndarray) -> np.ndarray:
    """Up to :data:`START_STATES` rows of a route (T, nq), evenly spaced along its length.

    Spaced by joint-space arc length, not by row: a stalled run's last rows crowd
    together at the stall, and start states there would all grow the planner's tree in
    the one place the field could not leave. The first and last rows are always in.
    """
    steps = np.linalg.norm(np.diff(route, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    if s[-1] <= 0.0:
        return np.array([0])
    marks = np.linspace(0.0, s[-1], min(route.shape[0], START_STATES))
    return np.unique(np.searchsorted(s, marks).clip(0, route.shape[0] - 1))


def plan_path(
    problem: Problem,
    start: np.ndarray,
    settings: SolverSettings,
    stop: Callable[[], bool] | None = None,
    smooth: bool = True,
    blocked_goal: bool = False,
) -> GlobalPath:
    """A clear path from a start to a configuration at the goal, or the reason none.

    Uses ``settings.global_planner``, ``global_time`` [s], ``seed``, the goal
    tolerances and ``max_step`` (the smoothing's waypoint spacing).

    The start may be a route already known to be clear, such as the iterates of a
    stalled local run: OMPL then gets up to :data:`START_STATES` of its rows as start
    states and may branch off at any of them, and the path follows the route up to
    there. (Test 1's local run wraps round the obstacles and stalls beside them; from
    its rows RRTConnect found a path in round 5, after 31 s of CPU: docs/planning.md.)

    Args:
        problem: The problem; its obstacles must stay where they are while it plans
            (plan in a snapshot to plan beside a moving world:
            :mod:`newtonapf.planning.background`).
        start: (nq,) the start [rad], or (T, nq) a route from it whose straight
            segments are all clear.
        settings: The solver settings.
        stop: Called now and then; True cancels the plan (``reason = "cancelled"``).
        smooth: Shorten the simplified path with :func:`newton_smooth`; without it, the
            path is OMPL's alone (the OMPL-only peer of the benchmarks).
        blocked_goal: End ``no_path_found`` at once when :data:`BLOCKED_GOAL` Newton
            runs reached the goal, every one at an invalid configuration, and none at
            a valid one (a planner beside a moving world asks again later).

    Returns:
        The plan; its path starts at the route's first row.
    """
    t0 = time.perf_counter()
    budget = Budget(settings.global_time)
    route = np.array(start, dtype=float).reshape(-1, problem.nq)
    q_start = route[0]
    checker = ConfigurationChecker(problem)
    lower, upper, unlimited = joint_box(problem, route)
    starts = start_indices(route)

    def sampler(rows: np.ndarray) -> GoalSampler:
        """Goal configurations from random starts between ``rows`` and uniform draws.

        Seeded as every plan's: a start-only round's as a plan from the start alone.
        """
        rng = np.random.default_rng(np.random.SeedSequence([settings.seed, 0x60A1]))
        return GoalSampler(problem, checker, settings, lower, upper, unlimited, rows, rng)

    # The route's sampler, and the start-only rounds' own, built at the first such round
    # (most plans end in their first round).
    samplers = [sampler(route[starts])]
    spacing = SPACING * settings.max_step

    def cancelled() -> bool:
        return stop is not None and bool(stop())

    def ended() -> bool:
        return cancelled() or budget.spent()

    ran: list[str] = []

    def done(reason: str, rounds: int, path: np.ndarray | None = None,
             raw: np.ndarray | None = None) -> GlobalPath:
        return GlobalPath(
            reason, path, raw, time.perf_counter() - t0,
            sum(len(g.goals) for g in samplers), sum(g.attempts for g in samplers),
            rounds, checker.states, checker.motions, settings.global_planner, settings.seed,
            ran[-1] if ran else None,
        )

    if not checker.is_valid(q_start):
        return done("no_path_found", 0)
    rounds = 0
    while not budget.spent():
        if cancelled():
            return done("cancelled", rounds)
        want = min(GOALS_FIRST * 2**rounds, GOALS_MAX)
        rounds += 1
        # From the start alone every START_ONLY-th round (with a route to alternate).
        alone = len(starts) > 1 and rounds % START_ONLY == 0
        if alone and len(samplers) == 1:
            samplers.append(sampler(route[:1]))
        roots, goals = (starts[:1], samplers[1]) if alone else (starts, samplers[0])
        tries = 0
        while len(goals.goals) < want and tries < IK_TRIES * want and not ended():
            goals.attempt()
            tries += 1
        if not goals.goals:
            if blocked_goal and sum(g.blocked for g in samplers) >= BLOCKED_GOAL and not any(
                    g.goals for g in samplers):
                return done("no_path_found", rounds)
            continue
        # Nearest first: RRTConnect roots its goal tree at the goals in this order.
        last = route[roots[-1]]
        order = sorted(goals.goals, key=lambda g: float(np.linalg.norm(g - last)))
        found = query(
            checker, lower, upper, [route[i] for i in roots], order,
            settings.global_planner, settings.seed * 1024 + rounds, budget,
            CHECKS_FIRST * 2 ** (rounds - 1), stop, simplify=True,
        )
        ran.append(found.planner)
        if found.path is None or found.simplified is None:
            continue
        # The route up to the start state OMPL set off from, then OMPL's path.
        branch = next(i for i in roots if np.array_equal(route[i], found.path[0]))
        raw = np.concatenate([route[:branch], found.path])
        simplified = np.concatenate(
            [coarsen(checker, route[:branch + 1], spacing)[:-1], found.simplified]
        )
        candidates = [simplified, raw]
        if smooth:
            candidates.insert(0, newton_smooth(checker, simplified, spacing, ended))
        for path in candidates:
            if first_unsafe_segment(problem, path) is None:
                return done("found", rounds, path, raw)
    return done("cancelled" if cancelled() else "no_path_found", rounds)
