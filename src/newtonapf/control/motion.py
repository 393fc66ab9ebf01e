"""Obstacle motion over time: a constant velocity, or a piecewise-linear path.

Whoever drives the control loop moves the obstacles; these are the motions a scene
describes (``obstacles[i].velocity``, ``obstacles[i].path``, ``obstacles[i].loop``).
Each obstacle is translated rigidly: its reference point (see
:meth:`newtonapf.geometry.obstacles.ObstacleSet.positions`) follows the motion.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.proximity import World


class Motion(ABC):
    """The trajectory of one obstacle's reference point."""

    @abstractmethod
    def position(self, t: float) -> np.ndarray:
        """(d,) reference point at time ``t`` [s] -> [m]."""

    @abstractmethod
    def velocity(self, t: float) -> np.ndarray:
        """(d,) its velocity at time ``t`` [m/s] (the right-hand value at a waypoint)."""


@dataclass(frozen=True)
class ConstantVelocity(Motion):
    """``p(t) = p0 + v t``.

    Attributes:
        start: (d,) reference point at t = 0 [m].
        speed: (d,) velocity [m/s].
    """

    start: np.ndarray
    speed: np.ndarray

    def position(self, t: float) -> np.ndarray:
        """See :meth:`Motion.position`."""
        return self.start + self.speed * t

    def velocity(self, t: float) -> np.ndarray:
        """See :meth:`Motion.velocity`."""
        return self.speed.copy()


class PathMotion(Motion):
    """Piecewise-linear waypoints; the last one is held, or the path repeats.

    Args:
        times: (K,) waypoint times [s], starting at 0 and strictly increasing.
        points: (K, d) waypoints [m].
        loop: Repeat with period ``times[-1]``; the last waypoint must equal the first.
        key: Key prefix for error messages.

    Raises:
        InputError: On times that do not start at 0 or do not increase, non-finite values,
            or a loop whose ends differ.
    """

    def __init__(
        self, times: np.ndarray, points: np.ndarray, loop: bool = False, key: str = "path"
    ) -> None:
        t = np.asarray(times, dtype=float)
        p = np.asarray(points, dtype=float)
        if t.ndim != 1 or t.size < 1 or p.shape[0] != t.size or p.ndim != 2:
            raise InputError(key, "must be a list of [t, x, y(, z)] waypoints")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise InputError(key, "must be finite numbers")
        if t[0] != 0.0:
            raise InputError(key, f"the first waypoint's time must be 0, got {t[0]}")
        if np.any(np.diff(t) <= 0.0):
            raise InputError(key, "waypoint times must strictly increase")
        if loop:
            if t.size < 2:
                raise InputError(key, "a looping path needs at least two waypoints")
            if not np.allclose(p[-1], p[0], rtol=0.0, atol=1e-12):
                raise InputError(key, "with loop = true the last waypoint must equal the first")
        self.times, self.points, self.loop = t, p, bool(loop)

    def _local(self, t: float) -> float:
        if self.loop:
            return float(t % self.times[-1])
        return float(t)

    def _segment(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                           self.times.size - 2))

    def position(self, t: float) -> np.ndarray:
        """See :meth:`Motion.position`."""
        t = self._local(t)
        if self.times.size == 1 or t >= self.times[-1]:
            return self.points[-1].copy()
        k = self._segment(t)
        w = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return (1.0 - w) * self.points[k] + w * self.points[k + 1]

    def velocity(self, t: float) -> np.ndarray:
        """See :meth:`Motion.velocity`."""
        t = self._local(t)
        if self.times.size == 1 or t >= self.times[-1]:
            return np.zeros(self.points.shape[1])
        k = self._segment(t)
        return (self.points[k + 1] - self.points[k]) / (self.times[k + 1] - self.times[k])


class WorldMotion:
    """The motions of a world's obstacles; :meth:`apply` moves them to time ``t``.

    Args:
        world: The world whose obstacles move.
        motions: Obstacle index -> its motion; obstacles not named stay put.
    """

    def __init__(self, world: World, motions: dict[int, Motion]) -> None:
        self.world = world
        self.motions = dict(motions)
        for i in self.motions:
            if not 0 <= i < world.n_obstacles:
                raise InputError(f"obstacles[{i}]", "no such obstacle")
        self._base = world.obstacle_positions()

    @property
    def moving(self) -> bool:
        """Whether any obstacle moves."""
        return bool(self.motions)

    def forecast(self, t: float, horizon: float, samples: int = 9) -> dict[int, np.ndarray]:
        """The known future of every obstacle on a path: its reference point over the horizon.

        Args:
            t: Now [s].
            horizon: How far ahead [s].
            samples: Instants from ``t`` to ``t + horizon``, evenly spaced.

        Returns:
            Obstacle index -> (samples, d) reference points [m], for obstacles moving along
            a :class:`PathMotion` (the others move at their constant velocity, which the
            filter predicts from the world's velocities itself).
        """
        times = t + np.linspace(0.0, horizon, samples)
        return {i: np.array([m.position(float(s)) for s in times])
                for i, m in self.motions.items() if isinstance(m, PathMotion)}

    def apply(self, t: float) -> None:
        """Move every obstacle to its place at time ``t`` [s], with its velocity."""
        if not self.motions:
            return
        p = self._base.copy()
        v = np.zeros_like(p)
        v[np.isnan(p).any(axis=1)] = 0.0
        for i, m in self.motions.items():
            p[i] = m.position(t)
            v[i] = m.velocity(t)
        self.world.update(p, v)
