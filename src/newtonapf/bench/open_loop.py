"""A planned path played back among moving obstacles: the planner's side of a dynamic run.

The planner solves the scene with its obstacles frozen where they are at t = 0, then the
path is executed open loop: its iterates are joined by straight joint-space segments,
each timed so that no joint exceeds its velocity limit, and sampled at the control rate
while the obstacles move. Every sample is measured exactly (every pair's closest points),
so a moving obstacle that runs into the path shows as a violation. This is what a
reactive controller is compared against in the ``dynamic`` family.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from newtonapf.control.controller import default_velocity_limits
from newtonapf.scene.build import Scene
from newtonapf.summary import exact_clearances


@dataclass(frozen=True)
class Playback:
    """The path's execution among the moving obstacles.

    Attributes:
        ticks: Samples taken (row 0 at t = 0).
        duration: Time the path takes at the velocity limits [s].
        min_clearance: Smallest exact clearance ``rho - rho0`` over samples and pairs [m].
        violations: Samples with a clearance at or below 0.
        reached: The path ends at the goal within the scene's duration.
    """

    ticks: int
    duration: float
    min_clearance: float
    violations: int
    reached: bool


def path_times(q: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Arrival time at each iterate when every segment runs at the velocity limits.

    Args:
        q: (T + 1, nq) the path [rad].
        vmax: (nq,) joint speed limits [rad/s].

    Returns:
        (T + 1,) times [s], 0 first.
    """
    seg = np.max(np.abs(np.diff(q, axis=0)) / vmax, axis=1) if len(q) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(seg)])


def play(scene: Scene, q: np.ndarray, converged: bool) -> Playback:
    """Execute ``q`` at the scene's control rate among its moving obstacles.

    Args:
        scene: The scene (its ``motion`` moves the obstacles; the world is left at t = 0).
        q: (T + 1, nq) the planned path [rad].
        converged: Whether the path ends at the goal.
    """
    control, problem = scene.control, scene.problem
    vmax = np.broadcast_to(
        default_velocity_limits(problem.robot) if control.max_joint_velocity is None
        else np.asarray(control.max_joint_velocity, dtype=float), (problem.nq,))
    times = path_times(q, vmax)
    total = float(times[-1])
    end = min(total, control.duration)
    n = int(math.floor(end * control.rate + 1e-9)) + 1
    worst, violations = math.inf, 0
    try:
        for k in range(n):
            t = k / control.rate
            if scene.motion is not None:
                scene.motion.apply(t)
            qt = np.array([np.interp(t, times, q[:, j]) for j in range(problem.nq)])
            obstacle, self_pairs = exact_clearances(problem, qt)
            c = min(float(np.min(obstacle, initial=math.inf)),
                    float(np.min(self_pairs, initial=math.inf)))
            worst = min(worst, c)
            violations += int(c <= 0.0)
    finally:
        if scene.motion is not None:
            scene.motion.apply(0.0)
    return Playback(n, total, worst, violations, converged and total <= control.duration)
