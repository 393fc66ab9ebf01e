"""Goal configurations for a position (or pose) goal, from the field itself.

A sampling planner in configuration space needs goal configurations, not a goal
position. They come from the attraction alone: Newton's method on ``u_att`` (and the
orientation goal, if any), with no obstacle, self-collision or joint-limit term, from
seeded random starts. Each result is kept only when it reached the goal tolerance and
is a valid configuration of the whole problem (clear of every forbidden zone).
"""

from __future__ import annotations

import copy

import numpy as np

from newtonapf.checks import check_goal_reachable
from newtonapf.geometry.proximity import World
from newtonapf.planning.validity import ConfigurationChecker
from newtonapf.problem import Problem
from newtonapf.solver.run import SolverSettings, solve

IK_ITERATIONS = 100
"""Newton iterations of one goal-configuration attempt (it settles in tens)."""


def attraction_problem(problem: Problem) -> Problem:
    """The goal terms of ``problem`` alone: its robot, no obstacles, no repulsion.

    The goal fields are copies, so the copy keeps its goal if ``problem`` is retargeted.
    """
    robot = problem.robot
    goal_fields = copy.deepcopy(problem.goal_fields)
    return Problem(
        robot, World(robot, [], self_collision=False), goal_fields[0], [],
        rho0=problem.rho0, goal_fields=tuple(goal_fields[1:]),
    )


def wrap_unlimited(q: np.ndarray, unlimited: np.ndarray, center: np.ndarray) -> np.ndarray:
    """``q`` with the joints flagged ``unlimited`` wrapped to within pi of ``center`` [rad].

    A revolute joint without limits has the same pose 2 pi apart: of a goal
    configuration's images, the one nearest the route is the one to aim for.
    """
    out = np.array(q, dtype=float)
    c = np.asarray(center, dtype=float)[unlimited]
    out[unlimited] = c + (out[unlimited] - c + np.pi) % (2.0 * np.pi) - np.pi
    return out


class GoalSampler:
    """Valid goal configurations, one attempt at a time, reproducibly from a seed.

    Args:
        problem: The whole problem (its clearance decides validity).
        checker: The validity checker of ``problem``.
        settings: The run's settings: goal tolerances and the Newton step cap.
        lower: (nq,) lower bounds of the random starts [rad].
        upper: (nq,) upper bounds [rad].
        unlimited: (nq,) joints without limits: a goal configuration's angle is wrapped
            to within pi of the route's last row.
        route: (nq,) the planner's start, or (T, nq) its start route [rad], inside the
            bounds; Newton's random starts lie between one of its rows and a uniform
            draw in the bounds.
        rng: The random starts' generator.

    Attributes:
        attempts: Newton runs made.
        goals: The valid goal configurations found, in order, each (nq,) [rad].
        blocked: Runs that reached the goal at a configuration that is not valid (in
            a forbidden zone or a joint limit's pole).
    """

    def __init__(
        self,
        problem: Problem,
        checker: ConfigurationChecker,
        settings: SolverSettings,
        lower: np.ndarray,
        upper: np.ndarray,
        unlimited: np.ndarray,
        route: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        self.problem = problem
        self.checker = checker
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.unlimited = np.asarray(unlimited, bool)
        self.route = np.array(route, dtype=float).reshape(-1, problem.nq)
        self.rng = rng
        self.ik = attraction_problem(problem)
        # Settle at the attraction's minimum (not merely inside the tolerance): the
        # goal configuration then has the whole tolerance as margin.
        self.settings = SolverSettings(
            method="newton", step="safeguarded", max_step=settings.max_step,
            tolerance=settings.tolerance, orientation_tolerance=settings.orientation_tolerance,
            max_iterations=IK_ITERATIONS, stop_at_goal=False,
        )
        self.tolerance = settings.tolerance
        self.orientation_tolerance = settings.orientation_tolerance
        check_goal_reachable(self.ik, self.tolerance)  # UnreachableGoalError, as solve's
        self.attempts = 0
        self.blocked = 0
        self.goals: list[np.ndarray] = []

    def attempt(self) -> np.ndarray | None:
        """One Newton run from a new start; the goal configuration, or None.

        A result is kept (and appended to :attr:`goals`) when its goal frame is within
        both tolerances and the configuration is valid in the whole problem.
        """
        k = self.attempts
        self.attempts += 1
        if k < self.route.shape[0]:
            # First the route's own rows, last first: Newton from where the field
            # stalled moves the arm least on its way to the goal, and the planner then
            # has the shortest way to find.
            q0 = self.route[-1 - k]
        else:
            # Then a random point between a row of the route and a uniform one: starts
            # near the route curl the arm less (a uniform start often ends in
            # self-collision), far ones reach other branches of the goal's
            # configurations.
            near = self.route[self.rng.integers(self.route.shape[0])]
            far = self.rng.uniform(self.lower, self.upper)
            q0 = near + self.rng.uniform() * (far - near)
        # The goal's reach is checked once, in __init__, not again for every start.
        run = solve(self.ik, q0, self.settings, check_goal=False)
        if run.reason == "interrupted":
            # solve ends a run cleanly on Ctrl-C; the plan must end with it.
            raise KeyboardInterrupt
        q = wrap_unlimited(run.q[-1], self.unlimited, self.route[-1])
        if np.any(q < self.lower) or np.any(q > self.upper):
            return None
        ev = self.checker.evaluation(q)
        pos, ang = self.problem.goal_error(ev.state)
        if not (pos < self.tolerance and ang < self.orientation_tolerance):
            return None
        if not self.checker.is_valid(q):
            self.blocked += 1
            return None
        self.goals.append(q)
        return q
