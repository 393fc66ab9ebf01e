"""The world at one instant, copied: what a background plan plans in.

A controller's world moves between ticks (``World.update``), and its problem's kernels
keep scratch state: a planning thread must never read either. It plans in a problem of
its own, built once from the same scene, into which a :class:`WorldSnapshot` copies
where the obstacles and the goal were when the plan was asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.problem import Problem


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class WorldSnapshot:
    """Copies of the obstacles' positions and of the goal, taken at one instant.

    Attributes:
        positions: (M, d) every obstacle's reference point [m]
            (:meth:`~newtonapf.geometry.proximity.World.obstacle_positions`; NaN rows
            for groups that cannot move), read-only.
        goal: (d,) the goal position [m], read-only.
        R_world_goal: (3, 3) the goal orientation, or None without an orientation goal.
        version: The world's :attr:`~newtonapf.geometry.proximity.World.version` then.
    """

    positions: np.ndarray
    goal: np.ndarray
    R_world_goal: np.ndarray | None
    version: int

    @classmethod
    def take(cls, problem: Problem) -> WorldSnapshot:
        """Copy the world and goal of ``problem`` as they are now (cheap: a few arrays)."""
        rotation = next(
            (np.array(f.R_world_goal) for f in problem.goal_fields
             if isinstance(f, OrientationAttraction)), None,
        )
        return cls(
            _frozen(problem.world.obstacle_positions()),
            _frozen(problem.attraction.goal),
            None if rotation is None else _frozen(rotation),
            int(problem.world.version),
        )

    def apply(self, problem: Problem) -> None:
        """Move the obstacles and the goal of ``problem`` (a private copy) to the snapshot.

        Raises:
            InputError: When ``problem`` has a different number of obstacles or a
                different dimension than the world the snapshot was taken of.
        """
        if problem.world.obstacle_positions().shape != self.positions.shape:
            raise InputError(
                "snapshot", f"has {self.positions.shape[0]} obstacles in "
                f"{self.positions.shape[1]}-D; the problem has "
                f"{problem.world.n_obstacles} in {problem.robot.dim}-D",
            )
        problem.world.update(np.array(self.positions))
        problem.set_goal(np.array(self.goal), None if self.R_world_goal is None
                         else np.array(self.R_world_goal))
