"""Planar serial chains of revolute joints, of any length."""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.kinematics.base import Robot, RobotState, check_link_count
from newtonapf.validation import array, check_limit_order, one_or_n


def _perp(v: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 2) by +90 degrees: ``z x v``."""
    return np.stack((-v[..., 1], v[..., 0]), axis=-1)


class PlanarState(RobotState):
    """A :class:`PlanarChain` at one configuration.

    Attributes:
        p_world_joints: (N + 1, 2) joint positions, base first, end effector last [m].
    """

    def __init__(self, chain: PlanarChain, q: np.ndarray) -> None:
        q = np.array(q, dtype=float)
        q.setflags(write=False)
        self.q = q
        # Joint positions as complex numbers: o_(k+1) = o_k + l_k exp(i theta_k).
        z = np.empty(chain.nq + 1, dtype=complex)
        z[0] = chain.base_c
        np.cumsum(chain.link_lengths * np.exp(1j * np.cumsum(q)), out=z[1:])
        z[1:] += chain.base_c
        joints = z.view(float).reshape(-1, 2)
        joints.setflags(write=False)
        self.p_world_joints = joints
        self.seg_a = joints[:-1]
        self.seg_b = joints[1:]
        self.p_world_ee = joints[-1]
        self._nq = chain.nq

    def point_jacobians(self, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """See :meth:`RobotState.point_jacobians`; column k is ``z x (p - o_k)``."""
        jac = np.empty((points.shape[0], 2, self._nq))
        # z x r = (-r_y, r_x); joint k moves link i only when k <= i.
        mask = np.arange(self._nq)[None, :] <= links[:, None]
        np.subtract(self.seg_a[None, :, 1], points[:, 1:2], out=jac[:, 0])
        np.subtract(points[:, 0:1], self.seg_a[None, :, 0], out=jac[:, 1])
        jac *= mask[:, None, :]
        return jac

    def point_curvature(
        self, links: np.ndarray, points: np.ndarray, forces: np.ndarray
    ) -> np.ndarray:
        """See :meth:`RobotState.point_curvature`.

        For a planar chain ``d2p/dq_k dq_l = -(p - o_max(k, l))`` when both joints move the
        point, so the term is ``w[max(k, l)]`` with ``w_j = -sum_m f_m . (p_m - o_j)``.
        """
        r = points[:, None, :] - self.seg_a[None, :, :]  # (m, N, 2)
        w = -np.einsum("mnd,md->mn", r, forces)
        w *= np.arange(self._nq)[None, :] <= links[:, None]
        idx = np.arange(self._nq)
        return w.sum(axis=0)[np.maximum.outer(idx, idx)]

    def ee_jacobian(self) -> np.ndarray:
        """See :meth:`RobotState.ee_jacobian`."""
        return _perp(self.p_world_ee[None, :] - self.seg_a).T

    def ee_curvature(self, force: np.ndarray) -> np.ndarray:
        """See :meth:`RobotState.ee_curvature`."""
        return self.point_curvature(
            np.array([self._nq - 1]), self.p_world_ee[None], np.asarray(force)[None]
        )


class PlanarChain(Robot):
    """A planar serial chain of N revolute joints.

    Joint angle ``q_i`` is measured from the previous link, ``q_1`` from the world x axis,
    counter-clockwise positive. Upright is ``q = (pi/2, 0, ..., 0)``.

    Args:
        link_lengths: One length for every link, or (N,) lengths [m].
        n_links: Number of links N; required when ``link_lengths`` is a scalar.
        base: (2,) world position of joint 1 [m].
        link_radius: Capsule radius of every link, or (N,) radii [m]; 0 is a segment.
        lower: Optional (N,) lower joint limits [rad].
        upper: Optional (N,) upper joint limits [rad].

    Raises:
        InputError: On a non-positive length, a negative radius, N < 2, non-finite input,
            or inconsistent limits.
    """

    dim = 2

    def __init__(
        self,
        link_lengths: float | np.ndarray,
        n_links: int | None = None,
        base: np.ndarray | tuple[float, float] = (0.0, 0.0),
        link_radius: float | np.ndarray = 0.0,
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
    ) -> None:
        if n_links is not None:
            n_links = check_link_count(n_links)
        lengths = array(link_lengths, "robot.link_length", "m", finite=False)
        if lengths.ndim > 1:
            raise InputError("robot.link_length", f"must be one number or N numbers [m], "
                             f"got shape {lengths.shape}")
        lengths = np.atleast_1d(lengths)
        if lengths.size == 1 and n_links is not None:
            lengths = np.full(n_links, lengths[0])
        if n_links is not None and lengths.size != n_links:
            raise InputError("robot.link_length", f"has {lengths.size} entries, expected {n_links}")
        check_link_count(lengths.size)
        bad = lengths[~(np.isfinite(lengths) & (lengths > 0))]
        if bad.size:
            raise InputError("robot.link_length",
                             f"every length must be finite and > 0 [m], got {bad[0]:g}")
        nq = lengths.size
        with np.errstate(over="ignore"):
            total = float(np.sum(lengths))
        if not np.isfinite(total):
            raise InputError("robot.link_length", f"the total length overflows: {total} [m]")
        base_arr = array(base, "robot.base", "m", shape=(2,))
        radii = array(link_radius, "robot.link_radius", "m")
        if radii.shape not in ((), (1,), (nq,)):
            raise InputError("robot.link_radius", f"must be {one_or_n(nq)} [m], "
                             f"got shape {radii.shape}")
        radii = np.broadcast_to(radii, (nq,)).copy()
        if np.any(radii < 0):
            raise InputError("robot.link_radius",
                             f"must be finite and >= 0 [m], got {radii[radii < 0][0]:g}")
        lo = np.full(nq, -np.inf) if lower is None else array(lower, "robot.lower", "rad",
                                                               finite=False)
        hi = np.full(nq, np.inf) if upper is None else array(upper, "robot.upper", "rad",
                                                              finite=False)
        for name, arr in (("robot.lower", lo), ("robot.upper", hi)):
            if arr.shape != (nq,):
                raise InputError(name, f"must be {nq} numbers [rad]")
        check_limit_order(lo, hi, "robot.lower")
        self.link_lengths = lengths
        self.nq = nq
        self.base = base_arr
        self.base_c = complex(base_arr[0], base_arr[1])
        self.radii = radii
        self.lower = lo
        self.upper = hi
        # Cumulative reach: _reach[k] = total length from joint k to the tip.
        self._cum = np.concatenate(([0.0], np.cumsum(lengths)))
        i, j = np.triu_indices(nq, k=2)
        self.self_pairs = np.stack((i, j), axis=1)

    def reach_bound(self) -> tuple[np.ndarray, float]:
        """See :meth:`Robot.reach_bound`: the base and the sum of the link lengths."""
        return self.base.copy(), float(self._cum[-1])

    def ee_links(self) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`Robot.ee_links`: the last link, whose axis ends at the tip."""
        return np.array([self.nq - 1]), np.zeros(1)

    def upright(self) -> np.ndarray:
        """(N,) the stretched upright configuration ``(pi/2, 0, ..., 0)`` [rad]."""
        q = np.zeros(self.nq)
        q[0] = np.pi / 2
        return q

    def state(self, q: np.ndarray) -> PlanarState:
        """See :meth:`Robot.state`."""
        return PlanarState(self, q)

    def motion_bound(self, dq: np.ndarray, state: RobotState | None = None) -> np.ndarray:
        """See :meth:`Robot.motion_bound`.

        A point of link i is at most ``S_(i+1) - S_k`` from joint k along the chain, where
        S is the cumulative length, so it moves at most ``sum_(k<=i) |dq_k| (S_(i+1) - S_k)``
        from any start. Given the start state, the distance from joint k is at most its
        value there, ``d_ki``, plus what joints k..i can add along the path, ``B_ki``;
        the bound is then ``sum_(k<=i) |dq_k| (d_ki + B_ki)``, far tighter for long
        chains that are curled up. The smaller of the two is returned.
        """
        a = np.abs(np.asarray(dq, dtype=float))
        s = self._cum
        c = np.cumsum(a)
        e = np.cumsum(a * s[:-1])
        loose = s[1:] * c - e
        if state is None:
            return loose
        joints = state.p_world_joints
        diff = joints[:, None, :] - joints[None, :-1, :]  # (N + 1, N): point r, joint k
        dist = np.sqrt(np.einsum("rkd,rkd->rk", diff, diff))
        d = np.maximum(dist[:-1], dist[1:])  # (N, N): link i's endpoints from joint k
        c0 = np.concatenate(([0.0], c[:-1]))
        e0 = np.concatenate(([0.0], e[:-1]))
        b = s[1:, None] * (c[:, None] - c0[None, :]) - (e[:, None] - e0[None, :])
        lower = np.tril(np.ones((self.nq, self.nq)))
        tight = ((d + b) * lower) @ a
        return np.minimum(loose, tight)
