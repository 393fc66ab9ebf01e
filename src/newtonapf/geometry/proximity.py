"""All distances the engine needs at one configuration, computed once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.obstacles import ObstacleSet
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kinematics.base import Robot, RobotState


@dataclass(frozen=True)
class Proximity:
    """Distances at one configuration.

    Attributes:
        obstacle_rho: (L, M) surface distance of every link to every obstacle [m]; an
            obstacle kind may return a lower bound (never an over-estimate) for pairs
            far beyond reach.
        obstacle: Link/obstacle pairs within the obstacle influence distance.
        self_rho: (P,) surface distance of every self-collision pair [m]; a lower bound
            (never an over-estimate) for pairs the broad phase found far apart.
        self_contacts: Self-collision pairs within the self-collision influence distance.
    """

    obstacle_rho: np.ndarray
    obstacle: Contacts
    self_rho: np.ndarray
    self_contacts: Contacts


class World:
    """The robot's surroundings: obstacle groups and the self-collision pairs.

    Args:
        robot: The robot.
        obstacles: Obstacle groups.
        self_collision: Whether link pairs are checked against each other.
    """

    def __init__(
        self, robot: Robot, obstacles: list[ObstacleSet], self_collision: bool = True
    ) -> None:
        self.robot = robot
        self.obstacles = list(obstacles)
        self.n_obstacles = sum(o.count for o in self.obstacles)
        pairs = robot.self_pairs if self_collision else np.zeros((0, 2), dtype=int)
        self.pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        self._pi, self._pj = self.pairs[:, 0].copy(), self.pairs[:, 1].copy()
        self._bound_sum: np.ndarray | None = None
        self.obstacle_velocities = np.zeros((self.n_obstacles, robot.dim))
        """(M, d) each obstacle's velocity [m/s], for the motion-aware step check."""
        self.version = 0
        """Incremented by every :meth:`update`, so cached copies of the obstacles can resync."""

    def obstacle_positions(self) -> np.ndarray:
        """(M, d) every obstacle's reference point [m] (see :meth:`ObstacleSet.positions`).

        A group that cannot move (half-spaces) gives NaN rows.
        """
        rows = []
        for group in self.obstacles:
            if group.movable:
                rows.append(np.asarray(group.positions(), dtype=float))
            else:
                rows.append(np.full((group.count, self.robot.dim), np.nan))
        return np.concatenate(rows) if rows else np.zeros((0, self.robot.dim))

    def update(
        self, positions: np.ndarray | None = None, velocities: np.ndarray | None = None
    ) -> None:
        """Move the obstacles in place between ticks, without rebuilding the world.

        Args:
            positions: (M, d) new reference points [m]; rows of groups that cannot move
                (NaN rows from :meth:`obstacle_positions`) must stay NaN or unchanged.
            velocities: (M, d) their velocities [m/s], read by the controller's step check;
                rows of fixed groups must be 0.

        Raises:
            InputError: On a wrong shape, a non-finite value, or a fixed obstacle asked to move.
        """
        m, dim = self.n_obstacles, self.robot.dim
        if velocities is not None:
            v = np.asarray(velocities, dtype=float)
            if v.shape != (m, dim) or not np.all(np.isfinite(v)):
                raise InputError("velocities", f"must be ({m}, {dim}) finite numbers [m/s]")
            fixed = self._fixed_rows()
            if np.any(v[fixed] != 0.0):
                raise InputError("velocities", "a half-space cannot move")
            self.obstacle_velocities = v.copy()
        self.version += 1
        if positions is None:
            return
        p = np.asarray(positions, dtype=float)
        if p.shape != (m, dim):
            raise InputError("positions", f"must be ({m}, {dim}) numbers [m]")
        offset = 0
        for group in self.obstacles:
            rows = p[offset:offset + group.count]
            offset += group.count
            if not group.movable:
                if np.all(np.isnan(rows)):
                    continue
                raise InputError("positions", "a half-space cannot move")
            if not np.all(np.isfinite(rows)):
                raise InputError("positions", "must be finite numbers [m]")
            group.set_positions(rows)

    def _fixed_rows(self) -> np.ndarray:
        """(M,) which obstacles belong to groups that cannot move."""
        return np.concatenate(
            [np.full(g.count, not g.movable) for g in self.obstacles]
        ) if self.obstacles else np.zeros(0, dtype=bool)

    def proximity(self, state: RobotState, reach: float, self_reach: float) -> Proximity:
        """Distances at ``state``; closest points only for pairs within reach.

        Args:
            state: The robot at one configuration.
            reach: Obstacle pairs with ``rho < reach`` [m] get closest points.
            self_reach: Self pairs with ``rho < self_reach`` [m] get closest points.
        """
        radii = self.robot.radii
        dim = state.seg_a.shape[1]
        rhos, parts, offset = [], [], 0
        for group in self.obstacles:
            rho, c = group.contacts(state.seg_a, state.seg_b, radii, reach, offset)
            rhos.append(rho)
            parts.append(c)
            offset += group.count
        if rhos:
            obstacle_rho = rhos[0] if len(rhos) == 1 else np.concatenate(rhos, axis=1)
        else:
            obstacle_rho = np.zeros((radii.shape[0], 0))
        self_rho, self_contacts = self._self(state, self_reach)
        return Proximity(
            obstacle_rho, Contacts.concatenate(parts, dim), self_rho, self_contacts
        )

    def _self(self, state: RobotState, reach: float) -> tuple[np.ndarray, Contacts]:
        dim = state.seg_a.shape[1]
        if self.pairs.shape[0] == 0:
            return np.zeros(0), Contacts.empty(dim)
        a, b = state.seg_a, state.seg_b
        radii = self.robot.radii
        i, j = self._pi, self._pj
        if self._bound_sum is None:
            # Capsules are rigid: each one's bounding-sphere radius never changes.
            bound = 0.5 * np.linalg.norm(b - a, axis=1) + radii
            self._bound_sum = bound[i] + bound[j]
        mid = 0.5 * (a + b)
        sq = np.einsum("ld,ld->l", mid, mid)
        d2 = sq[i] + sq[j] - 2.0 * np.einsum("pd,pd->p", mid[i], mid[j])
        # Bounding-sphere lower bound; only pairs that might be within reach get the
        # exact segment/segment test.
        lower = np.sqrt(np.maximum(d2, 0.0)) - self._bound_sum
        rho = lower.copy()
        near = np.nonzero(lower < reach)[0]
        if near.size == 0:
            return rho, Contacts.empty(dim)
        ii, jj = i[near], j[near]
        _, _, p1, p2 = closest_between_segments(a[ii], b[ii], a[jj], b[jj])
        diff = p1 - p2
        s = np.sqrt(np.einsum("pd,pd->p", diff, diff))
        rho[near] = s - radii[ii] - radii[jj]
        act = rho[near] < reach
        safe = np.maximum(s[act], 1e-300)
        contacts = Contacts(
            link=ii[act],
            point=p1[act],
            other_point=p2[act],
            normal=diff[act] / safe[:, None],
            rho=rho[near][act],
            kappa=1.0 / safe,
            other_link=jj[act],
            obstacle=np.full(int(act.sum()), -1),
        )
        return rho, contacts
