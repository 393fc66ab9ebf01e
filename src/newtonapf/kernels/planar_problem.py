"""The compiled evaluator of a planar problem: packs the problem once, calls the kernels.

A :class:`PlanarKernel` is what :func:`newtonapf.kernels.compile_problem` returns for a
planar chain among circles with built-in fields. It keeps only read-only packed
arrays and allocates every result afresh, so one Problem may be evaluated from several
threads at once (the kernels release the GIL).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from newtonapf.assembly import LazyModel, Model
from newtonapf.errors import InputError
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.kernels import barrier as kb
from newtonapf.kernels import iteration as ki
from newtonapf.kernels import iteration_planar as kip
from newtonapf.kernels import planar as kp
from newtonapf.kernels import tick_common as tc
from newtonapf.kernels import validity as kv
from newtonapf.kernels.pool import RowPool
from newtonapf.kernels.views import KernelProximity, make_clearance, make_evaluation
from newtonapf.kinematics.planar import PlanarState
from newtonapf.validation import check_configuration


def _configuration(problem: Any, q: Any) -> np.ndarray:
    """A (nq,) float copy of q, or the reference path's InputError.

    The kernels index without bounds checks, so a wrong length is refused here; the
    kernel flags a non-finite q (``nrows = -1``), refused by :func:`_refuse`.
    """
    try:
        out = np.array(q, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or out.shape != (problem.nq,):
        check_configuration(problem, q)  # raises the typed error
        raise InputError("q", f"expected ({problem.nq},) angles [rad]")  # pragma: no cover
    return out


def _refuse(problem: Any, q: np.ndarray) -> None:
    """Raise the reference path's InputError for a non-finite q."""
    check_configuration(problem, q)
    raise InputError("q", "must be finite numbers [rad]")  # pragma: no cover


def _checked(dq: np.ndarray, nq: int) -> np.ndarray:
    """A (nq,) float copy of a joint step, or InputError (the kernels do not bound-check)."""
    dq = np.array(dq, dtype=float)
    if dq.shape != (nq,):
        raise InputError("step", f"has shape {dq.shape}, expected ({nq},)")
    return dq


def pack_fields(problem: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The problem's repulsion fields as the kernels read them.

    Returns:
        kinds: (F,) ``OBSTACLE``, ``SELF`` or ``LIMITS`` of :mod:`newtonapf.kernels.planar`.
        params: (F, 4) each barrier packed by :func:`newtonapf.kernels.barrier.pack`.
        limits: (F, 2, n) lower and upper joint limits of a joint-limit field, else 0.
    """
    kinds, pars, lims = [], [], []
    for f in problem.fields[len(problem.goal_fields):]:
        lim = np.zeros((2, n))
        if type(f) is ObstacleRepulsion:
            kinds.append(kp.OBSTACLE)
        elif type(f) is SelfCollisionRepulsion:
            kinds.append(kp.SELF)
        else:
            kinds.append(kp.LIMITS)
            lim = np.stack((f.lower, f.upper))
        pars.append(kb.pack(f.barrier))
        lims.append(lim)
    return (
        np.array(kinds, dtype=np.int64),
        np.array(pars, dtype=float).reshape(-1, 4),
        np.array(lims, dtype=float).reshape(-1, 2, n),
    )


class KernelPlanarState(PlanarState):
    """A :class:`PlanarState` whose joint positions the kernel computed.

    It answers every :class:`~newtonapf.kinematics.base.RobotState` question through
    :class:`PlanarState`'s own methods; it also keeps the kernel's raw distances for
    the model.
    """

    def __init__(self, nq: int, q: np.ndarray, joints: np.ndarray, orho: np.ndarray,
                 srho: np.ndarray) -> None:  # noqa: D107 - see the class docstring
        # The public arrays are read-only views; the kernels get the writable originals
        # (numba compiles a separate specialisation for read-only arrays).
        self.kernel_q = q
        self.kernel_joints = joints
        self.q = q.view()
        self.q.setflags(write=False)
        joints_ro = joints.view()
        joints_ro.setflags(write=False)
        self.p_world_joints = joints_ro
        self.seg_a = joints[:-1]
        self.seg_b = joints[1:]
        self.p_world_ee = joints[-1]
        self._nq = nq
        self.kernel_orho = orho
        self.kernel_srho = srho


class PlanarKernel:
    """Compiled ``evaluate``, ``model`` and step check of one planar problem.

    Args:
        problem: A :class:`~newtonapf.problem.Problem` that :func:`supports` accepts.
    """

    def __init__(self, problem: Any) -> None:
        robot = problem.robot
        n = robot.nq
        self.problem = problem
        self.nq = n
        self.chain = np.ascontiguousarray(
            np.stack((robot.link_lengths, robot.radii, robot.lower, robot.upper)), dtype=float
        )
        self.base = np.array(robot.base, dtype=float)
        self.cum = np.concatenate(([0.0], np.cumsum(robot.link_lengths)))
        self.obst = np.zeros((0, 3))
        self._version = None
        self._pool = RowPool()
        self.pairs = np.ascontiguousarray(problem.world.pairs, dtype=np.int64).reshape(-1, 2)
        self.fkind, self.fpar, self.flim = pack_fields(problem, n)
        goal = problem.attraction.goal
        self.sc = np.array([
            problem.attraction.k_att, goal[0], goal[1], problem.rho0, problem.self_rho0,
            problem._reach, problem._self_reach, 1.0 if robot.has_limits else 0.0,
            0.0 if problem.joint_rho0 is None else problem.joint_rho0,
            0.0 if problem.joint_rho0 is None else 1.0,
        ])
        self._sync()

    def _sync(self) -> None:
        """Re-read the goal and the obstacles if they changed since they were packed.

        The goal after :meth:`Problem.set_goal` (or any new ``attraction.goal``), the
        obstacles after :meth:`World.update` moved them.
        """
        att = self.problem.attraction
        goal, sc = att.goal, self.sc
        if goal[0] != sc[kp.GOAL_X] or goal[1] != sc[kp.GOAL_Y] or att.k_att != sc[kp.K_ATT]:
            sc[kp.GOAL_X], sc[kp.GOAL_Y], sc[kp.K_ATT] = goal[0], goal[1], att.k_att
        world = self.problem.world
        version = getattr(world, "version", 0)
        if version == self._version:
            return
        centers = [g.centers for g in world.obstacles]
        radii = [g.radii for g in world.obstacles]
        if centers:
            cols = [np.concatenate(centers), np.concatenate(radii)]
            if world.allowed.any():  # the flags of newtonapf.kernels.planar.ALLOWED
                cols.append(world.allowed.T.astype(float))
            self.obst = np.ascontiguousarray(np.column_stack(cols), dtype=float)
        self._version = version

    @staticmethod
    def supports(problem: Any) -> bool:
        """Whether every part of ``problem`` is one the planar kernels cover."""
        from newtonapf.geometry.obstacles import Spheres
        from newtonapf.kinematics.planar import PlanarChain

        if type(problem.robot) is not PlanarChain or problem.full_hessian:
            return False
        if len(problem.goal_fields) != 1 or problem.attraction.goal.shape != (2,):
            return False
        if not all(type(g) is Spheres for g in problem.world.obstacles):
            return False
        known = (ObstacleRepulsion, SelfCollisionRepulsion, JointLimitRepulsion)
        return all(type(f) in known for f in problem.fields[1:])

    def kernels(self) -> list:
        """The njit functions this evaluator calls (for the compile notice)."""
        return [kp.evaluate, kp.model, kp.step_check, kv.planar_state, kv.planar_motion,
                kip.step]

    def warm_up(self) -> None:
        """Compile (or load) every kernel now, so no run ever times a compilation."""
        q = np.zeros(self.nq)
        ev = self.evaluate(q, True)
        self.model(ev, True)
        self.model(ev, False)
        self.step_clear(ev, np.zeros(self.nq), 1)
        self.motion_valid(q, q, 1)
        self.state_valid(q)
        ki.warm_up(self, ev)

    def evaluate(self, q: np.ndarray, value: bool = True):
        """See :meth:`newtonapf.problem.Problem.evaluate`."""
        q = _configuration(self.problem, q)
        self._sync()
        out = kp.evaluate(q, value, self.chain, self.base, self.obst, self.pairs, self.fkind,
                          self.fpar, self.flim, self.sc)
        if out[-1] < 0:
            _refuse(self.problem, q)
        return self._evaluation(q, out)

    def _evaluation(self, q: np.ndarray, out: tuple):
        """The :class:`Evaluation` of what :func:`newtonapf.kernels.planar.evaluate` returned."""
        joints, orho, srho, cp, cs, cj, links, minimum, u, nrows = out
        state = KernelPlanarState(self.nq, q, joints, orho, srho)
        state.kernel_rows = int(nrows)
        clearance = make_clearance(cp, cs, cj, self.problem.joint_rho0, links, minimum)
        prox = KernelProximity(self.problem, state)
        return make_evaluation(state, prox, float(u), clearance)

    def model(self, ev, hessian: bool = True) -> Model:
        """See :meth:`newtonapf.problem.Problem.model`."""
        st = ev.state
        self._sync()
        if not isinstance(st, KernelPlanarState) or st.kernel_orho.shape[1] != self.obst.shape[0]:
            st = self.evaluate(st.q, False).state  # another path's, or before World.add
        shape = (st.kernel_rows if hessian else 0, self.nq)
        rows, drows = self._pool.zeros(*shape), self._pool.zeros(*shape)
        value, g, h, scale = kp.model(
            st.kernel_q, st.kernel_joints, st.kernel_orho, st.kernel_srho, hessian, rows, drows,
            self.chain, self.obst, self.pairs, self.fkind, self.fpar, self.flim, self.sc,
        )
        return Model(float(value), g, rows, drows, None, float(scale),
                     h if hessian else None)

    def iterate(self, ev, cfg: np.ndarray, mem: np.ndarray, par: np.ndarray,
                paper: bool = False) -> tuple:
        """One safeguarded (or, with ``paper``, paper-step) iteration from ``ev`` in one call.

        See :mod:`newtonapf.kernels.iteration_planar`.

        ``cfg``, ``mem`` and ``par`` are those of :mod:`newtonapf.kernels.iteration`;
        ``mem`` and ``par`` are updated in place.

        Returns:
            ``(status, halvings, safety_cuts, checks, lambda, model, dq, end)``: the
            model at ``ev`` (a :class:`~newtonapf.assembly.LazyModel`: its rows and H
            are computed again if asked for), the step (nq,) [rad] and the
            :class:`Evaluation` at its end (None unless ``status`` is ``ACCEPTED``).
        """
        self._sync()
        start = ev
        st = ev.state
        if not isinstance(st, KernelPlanarState) or st.kernel_orho.shape[1] != self.obst.shape[0]:
            start = self.evaluate(st.q, False)
            st = start.state
        c = start.clearance
        status, cut, safety, checks, lam, value, g, scale, dq, q_end, end = kip.step(
            st.kernel_q, st.kernel_joints, st.kernel_orho, st.kernel_srho, c.links,
            c.self_pairs, float(ev.value), int(st.kernel_rows), self.chain, self.base,
            self.cum, self.obst, self.pairs, self.fkind, self.fpar, self.flim, self.sc, cfg,
            mem, par, paper,
        )
        model = LazyModel(float(value), g, float(scale),
                          lambda: self.model(start, bool(cfg[tc.CFG_METHOD] == tc.NEWTON)))
        taken = self._evaluation(q_end, end) if status == ki.ACCEPTED else None
        return int(status), int(cut), int(safety), int(checks), float(lam), model, dq, taken

    def step_clear(self, start, dq: np.ndarray, max_evals: int) -> tuple[bool, int]:
        """The conservative advancement of the step check, short of the end point."""
        st = start.state
        self._sync()
        if not isinstance(st, KernelPlanarState) or st.kernel_orho.shape[1] != self.obst.shape[0]:
            start = self.evaluate(st.q, False)
            st = start.state
        c = start.clearance
        return kp.step_check(
            st.kernel_q, _checked(dq, self.nq), int(max_evals), st.kernel_joints,
            np.array(c.links, dtype=float), np.array(c.self_pairs, dtype=float), self.chain,
            self.base, self.cum, self.obst, self.pairs, self.sc,
        )

    def state_valid(self, q: np.ndarray) -> bool:
        """Whether ``q`` (nq,) [rad] is safe: ``evaluate(q).clearance.safe``, in one call."""
        self._sync()
        return bool(kv.planar_state(_checked(q, self.nq), self.chain, self.base, self.obst,
                                    self.pairs, self.sc))

    def motion_valid(self, q_a: np.ndarray, q_b: np.ndarray, max_evals: int) -> tuple[bool, int]:
        """Whether the straight segment ``q_a -> q_b`` (nq,) [rad] is clear, in one call.

        See :mod:`newtonapf.kernels.validity`. Returns the answer and the distance
        queries made.
        """
        self._sync()
        valid, evals = kv.planar_motion(
            _checked(q_a, self.nq), _checked(q_b, self.nq), int(max_evals), self.chain,
            self.base, self.cum, self.obst, self.pairs, self.sc,
        )
        return bool(valid), int(evals)
