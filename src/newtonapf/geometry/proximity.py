"""All distances the engine needs at one configuration, computed once."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from newtonapf.errors import InputError
from newtonapf.geometry.allowed import check_names, match_links, obstacle_index
from newtonapf.geometry.contacts import Contacts
from newtonapf.geometry.edits import set_radius, set_rotation, set_size, without
from newtonapf.geometry.obstacles import ObstacleSet
from newtonapf.geometry.segments import closest_between_segments
from newtonapf.kinematics.base import Robot, RobotState


@dataclass(frozen=True)
class Proximity:
    """Distances at one configuration.

    Attributes:
        obstacle_rho: (L, M) surface distance of every link to every obstacle [m]; an
            obstacle kind may return a lower bound (never an over-estimate) for pairs
            far beyond reach; inf for an allowed pair (see :attr:`World.allowed`).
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
        allowed: (L, M) True where link i may touch obstacle j: the pair is ignored
            everywhere (potential, checks, clearances; see
            :mod:`newtonapf.geometry.allowed`). None: no pair is allowed.
        names: (M,) each obstacle's name, None for one without; :meth:`allow` takes them.

    Raises:
        InputError: On an ``allowed`` of the wrong shape, or ``names`` of the wrong length
            or with a name given twice.
    """

    def __init__(
        self, robot: Robot, obstacles: list[ObstacleSet], self_collision: bool = True,
        allowed: np.ndarray | None = None, names: Sequence[str | None] | None = None,
    ) -> None:
        self.robot = robot
        robot.mark_in_world()  # the tables below are copies: attach() refuses from now on
        self.obstacles = list(obstacles)
        self.n_obstacles = sum(o.count for o in self.obstacles)
        shape = (robot.n_links, self.n_obstacles)
        self.names: list[str | None] = [None] * self.n_obstacles if names is None else list(names)
        """(M,) each obstacle's name, None for one without."""
        if len(self.names) != self.n_obstacles:
            raise InputError("World.names", f"must have {self.n_obstacles} entries, one per "
                             f"obstacle, got {len(self.names)}")
        check_names(self.names, "World.names")
        self.allowed = np.zeros(shape, dtype=bool)
        """(L, M) the allowed link/obstacle pairs (True: ignored)."""
        if allowed is not None:
            a = np.asarray(allowed)
            if a.shape != shape or a.dtype != bool:
                raise InputError("World.allowed", f"must be an {shape} boolean array (links, "
                                 f"obstacles), got {a.dtype} {a.shape}")
            self.allowed = a.copy()
        pairs = robot.self_pairs if self_collision else np.zeros((0, 2), dtype=int)
        self.pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        self._pi, self._pj = self.pairs[:, 0].copy(), self.pairs[:, 1].copy()
        self._bound_sum: np.ndarray | None = None
        self.obstacle_velocities = np.zeros((self.n_obstacles, robot.dim))
        """(M, d) each obstacle's velocity [m/s], for the motion-aware step check."""
        self.version = 0
        """Incremented by every :meth:`update` and every edit, so cached copies of the
        obstacles can resync."""
        self.layout = 0
        """Incremented by every edit that changes more than poses (:meth:`add`,
        :meth:`remove`, :meth:`set_radius`, :meth:`set_size`): a compiled copy repacks."""

    def label(self, j: int) -> str:
        """Obstacle ``j`` for messages: ``obstacles[j]``, with its name if it has one."""
        name = self.names[j] if 0 <= j < len(self.names) else None
        return f"obstacles[{j}]" if name is None else f"obstacles[{j}] ({name})"

    # ------------------------------------------------------------ run-time edits

    def _locate(self, obstacle: int | str, key: str) -> tuple[int, int, int]:
        """(global index, group index, index in the group) of ``obstacle``."""
        j = obstacle_index(obstacle, self.names, key)
        offset = 0
        for g, group in enumerate(self.obstacles):
            if j < offset + group.count:
                return j, g, j - offset
            offset += group.count
        raise AssertionError("unreachable: obstacle_index checked the range")

    def _edited(self, layout: bool) -> None:
        self.version += 1
        self.layout += int(layout)

    def add(self, group: ObstacleSet, names: Sequence[str | None] | None = None) -> None:
        """Append an obstacle group (a sensor saw something new), between solves or ticks.

        Its obstacles get the next indices, no velocity and no allowed pair. A
        :class:`~newtonapf.control.Controller` sizes its arrays by the number of obstacles:
        build a new one after :meth:`add` or :meth:`remove`.

        Args:
            group: The group; of the robot's dimension.
            names: (count,) their names, None for none.

        Raises:
            InputError: On a group of another dimension, or names of the wrong length or
                already taken.
        """
        if getattr(group, "dim", self.robot.dim) != self.robot.dim:
            raise InputError("World.add", f"the group is {group.dim}-D, the robot "
                             f"{self.robot.dim}-D")
        new = [None] * group.count if names is None else list(names)
        if len(new) != group.count:
            raise InputError("World.add.names", f"must have {group.count} entries, got "
                             f"{len(new)}")
        check_names([*self.names, *new], "World.names")
        self.obstacles.append(group)
        self.names.extend(new)
        self.n_obstacles += group.count
        self.allowed = np.hstack((self.allowed, np.zeros((self.robot.n_links, group.count),
                                                         dtype=bool)))
        self.obstacle_velocities = np.vstack(
            (self.obstacle_velocities, np.zeros((group.count, self.robot.dim))))
        self._edited(layout=True)

    def remove(self, obstacle: int | str) -> None:
        """Remove one obstacle (by index or name); later ones move down by one index.

        Raises:
            InputError: On an unknown obstacle, or one in a mesh group of several.
        """
        j, g, k = self._locate(obstacle, "World.remove")
        rest = without(self.obstacles[g], k)
        if rest is None:
            del self.obstacles[g]
        else:
            self.obstacles[g] = rest
        del self.names[j]
        self.n_obstacles -= 1
        self.allowed = np.delete(self.allowed, j, axis=1)
        self.obstacle_velocities = np.delete(self.obstacle_velocities, j, axis=0)
        self._edited(layout=True)

    def set_radius(self, obstacle: int | str, radius: float) -> None:
        """A sphere's, circle's or capsule's new radius [m] (by index or name).

        Raises:
            InputError: On another kind or a radius not finite and >= 0.
        """
        _, g, k = self._locate(obstacle, "World.set_radius")
        set_radius(self.obstacles[g], k, radius)
        self._edited(layout=True)

    def set_size(self, obstacle: int | str, size: Sequence[float]) -> None:
        """A box's new FULL side lengths (3,) [m] along its own axes (by index or name).

        Raises:
            InputError: On another kind or sides not finite and > 0.
        """
        _, g, k = self._locate(obstacle, "World.set_size")
        set_size(self.obstacles[g], k, size)
        self._edited(layout=True)

    def set_rotation(self, obstacle: int | str, rotation: np.ndarray) -> None:
        """A box's or capsule's new orientation ``R_world_obstacle`` (3, 3) (index or name).

        A box turns about its centre; a capsule's axis becomes the rotation's z axis,
        about its midpoint.

        Raises:
            InputError: On a kind that cannot turn or a matrix that is not a rotation.
        """
        _, g, k = self._locate(obstacle, "World.set_rotation")
        set_rotation(self.obstacles[g], k, rotation)
        self._edited(layout=False)

    def allow(self, link: str, obstacle: int | str) -> None:
        """Allow the pairs of the links ``link`` names (a name or glob) with one obstacle.

        Args:
            link: A link capsule's name or its URDF link's name, or an fnmatch glob.
            obstacle: The obstacle's index or name.

        Raises:
            InputError: On a link or obstacle that none matches (with the valid choices).
        """
        if not isinstance(link, str):
            raise InputError("World.allow.link", f"must be a link name or glob, got {link!r}")
        links = match_links(self.robot, link, "World.allow.link")
        self.allowed[links, obstacle_index(obstacle, self.names, "World.allow.obstacle")] = True
        self.version += 1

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
        any_allowed = bool(self.allowed.any())
        for group in self.obstacles:
            rho, c = group.contacts(state.seg_a, state.seg_b, radii, reach, offset)
            if any_allowed:
                # An allowed pair is infinitely far: no field, check or minimum sees it.
                mask = self.allowed[:, offset:offset + group.count]
                if mask.any():
                    rho = np.where(mask, np.inf, rho)
                    if len(c):
                        c = c.take(~self.allowed[c.link, c.obstacle])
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
