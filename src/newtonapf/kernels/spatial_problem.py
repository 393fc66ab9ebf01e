"""The compiled evaluator of a serial spatial robot among obstacles of the six kinds.

Spheres, capsules, half-spaces, boxes, convex meshes and point clouds.

:class:`SpatialKernel` packs a :class:`~newtonapf.kinematics.pinocchio_robot.PinocchioRobot`
problem once (joint placements and axes, capsules, obstacles, fields) and calls the
kernels of :mod:`newtonapf.kernels.spatial`. Like the planar evaluator it keeps only
read-only packed arrays, so a Problem may be evaluated from several threads.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from newtonapf.assembly import LazyModel, Model
from newtonapf.fields.joint_limits import JointLimitRepulsion
from newtonapf.fields.repulsion import ObstacleRepulsion
from newtonapf.fields.self_collision import SelfCollisionRepulsion
from newtonapf.kernels import iteration as ki
from newtonapf.kernels import iteration_spatial as kis
from newtonapf.kernels import spatial as ks
from newtonapf.kernels import tick_common as tc
from newtonapf.kernels import validity as kv
from newtonapf.kernels.obstacle_pack import ObstaclePacker
from newtonapf.kernels.planar_problem import _checked, _configuration, _refuse, pack_fields
from newtonapf.kernels.pool import RowPool
from newtonapf.kernels.views import KernelProximity, make_clearance, make_evaluation

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


@cache
def _state_class():
    from newtonapf.kinematics.pinocchio_robot import PinocchioState

    class KernelSpatialState(PinocchioState):
        """A :class:`PinocchioState` whose forward kinematics the kernel computed.

        Joint Jacobians (for code that asks for them) still come from pinocchio, lazily.
        """

        def __init__(self, robot, q, t_world, org, axes, seg_a, seg_b, ee, p_ee, r_ee, orho,
                     srho) -> None:  # noqa: D107 - see the class docstring
            self.kernel_q = q
            self.q = q.view()
            self.q.setflags(write=False)
            self._robot = robot
            t_world.setflags(write=False)
            self.T_world_joint = t_world
            self.kernel_org = org
            self.kernel_axes = axes
            self.kernel_seg_a = seg_a
            self.kernel_seg_b = seg_b
            self.kernel_ee = ee
            self.kernel_orho = orho
            self.kernel_srho = srho
            sa = seg_a.view()
            sb = seg_b.view()
            sa.setflags(write=False)
            sb.setflags(write=False)
            self.seg_a = sa
            self.seg_b = sb
            self.p_world_ee = p_ee
            self.R_world_ee = r_ee
            self._jac = None
            self._frame_jac = None

        def joint_axes(self) -> tuple[np.ndarray, np.ndarray]:
            """See :meth:`PinocchioState.joint_axes`, from the compiled kinematics."""
            return self.kernel_axes.copy(), self.kernel_org.copy()

    return KernelSpatialState


class SpatialKernel:
    """Compiled ``evaluate``, ``model`` and step check of one serial spatial problem.

    Args:
        problem: A :class:`~newtonapf.problem.Problem` that :meth:`supports` accepts.
    """

    def __init__(self, problem: Any) -> None:
        robot = problem.robot
        model = robot.model
        n = robot.nq
        self.problem = problem
        self.robot = robot
        self.nq = n
        self._state = _state_class()
        jp = np.zeros((n, 12))
        jax = np.zeros((n, 4))
        for j in range(1, model.njoints):
            pl = model.jointPlacements[j]
            jp[j - 1, :9] = np.asarray(pl.rotation).reshape(9)
            jp[j - 1, 9:] = np.asarray(pl.translation)
            jm = model.joints[j]
            kind = jm.shortname()
            if kind in _AXES:
                code = _AXES[kind]
                jax[j - 1, code] = 1.0
                jax[j - 1, 3] = code
            else:
                jax[j - 1, :3] = np.asarray(jm.extract().axis, dtype=float)
                jax[j - 1, 3] = 3
        self.jp, self.jax = jp, jax
        self.caps = np.ascontiguousarray(
            np.column_stack((robot._a_local, robot._b_local, robot.radii)), dtype=float
        )
        self.capj = np.asarray(robot.link_joint, dtype=np.int64) - 1
        frame = model.frames[robot.ee_frame_id]
        self.eep = np.concatenate((np.asarray(frame.placement.rotation).reshape(9),
                                   np.asarray(frame.placement.translation),
                                   [robot.ee_joint - 1])).astype(float)
        self.lim = np.ascontiguousarray(np.stack((robot.lower, robot.upper)), dtype=float)
        self.pairs = np.ascontiguousarray(problem.world.pairs, dtype=np.int64).reshape(-1, 2)
        self.fkind, self.fpar, self.flim = pack_fields(problem, n)
        goal = problem.attraction.goal
        jr0 = problem.joint_rho0
        self.sc = np.array([
            problem.attraction.k_att, goal[0], goal[1], goal[2], problem.rho0,
            problem.self_rho0, problem._reach, problem._self_reach,
            1.0 if robot.has_limits else 0.0, 0.0 if jr0 is None else jr0,
            0.0 if jr0 is None else 1.0, robot.ee_joint - 1, robot.ee_joint, 0.0,
            *np.eye(3).reshape(9), 0.0,
        ])
        self._r_goal = None
        self.reach = np.ascontiguousarray(robot._reach, dtype=float)
        self.after = np.ascontiguousarray(robot._after, dtype=float)
        self.support = np.ascontiguousarray(robot._link_support, dtype=float)
        if np.array_equal(self.after, np.triu(np.ones((n, n)), 1)):
            self.sc[ks.SC_AFTER_SERIAL] = 1.0
        self._packer = ObstaclePacker(problem.world.obstacles, cell=problem._reach)
        self._layout = getattr(problem.world, "layout", 0)
        self.hull = self._packer.hull
        self.obst = self._packer.rows(problem.world.obstacles,
                                      allowed=problem.world.allowed)
        self._version = None
        self._sync()
        self._pool = RowPool()

    @staticmethod
    def supports(problem: Any) -> bool:
        """Whether ``problem`` is a serial revolute robot with covered obstacles and fields."""
        if getattr(problem.robot, "dim", None) != 3:
            return False
        try:  # the spatial extra (pinocchio, coal) may not be installed
            from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes
            from newtonapf.kinematics.pinocchio_robot import REVOLUTE, PinocchioRobot
        except ImportError:
            return False
        from newtonapf.geometry.obstacles import Spheres
        from newtonapf.geometry.points import Points

        robot = problem.robot
        if not isinstance(robot, PinocchioRobot) or type(robot).state is not PinocchioRobot.state:
            return False
        if type(robot).motion_bound is not PinocchioRobot.motion_bound:
            return False
        from newtonapf.fields.orientation import OrientationAttraction

        if problem.full_hessian or len(problem.goal_fields) > 2:
            return False
        if len(problem.goal_fields) == 2 and type(problem.goal_fields[1]) is not (
            OrientationAttraction
        ):
            return False
        if problem.attraction.goal.shape != (3,):
            return False
        model = robot.model
        if model.njoints != robot.nq + 1:
            return False
        for j in range(1, model.njoints):
            if model.parents[j] != j - 1 or model.joints[j].idx_v != j - 1:
                return False
            if model.joints[j].shortname() not in REVOLUTE:
                return False
        kinds = (Spheres, Capsules, HalfSpaces, Boxes, Meshes, Points)
        for g in problem.world.obstacles:
            if type(g) not in kinds:
                return False
            if type(g) is Points and g.dim != 3:
                return False
            if type(g) is Spheres and g.centers.shape[1] != 3:
                return False
        known = (ObstacleRepulsion, SelfCollisionRepulsion, JointLimitRepulsion)
        return all(type(f) in known for f in problem.fields[len(problem.goal_fields):])

    def _sync(self) -> None:
        """Re-read the goal and the obstacles if they changed since they were packed.

        The goal after :meth:`Problem.set_goal` (a new position, or a new
        ``R_world_goal`` array of the orientation goal), the obstacles after
        :meth:`World.update` moved them.
        """
        att = self.problem.attraction
        g, sc = att.goal, self.sc
        if (g[0] != sc[ks.SC_GX] or g[1] != sc[ks.SC_GY] or g[2] != sc[ks.SC_GZ]
                or att.k_att != sc[ks.SC_K_ATT]):
            sc[ks.SC_GX], sc[ks.SC_GY], sc[ks.SC_GZ] = g[0], g[1], g[2]
            sc[ks.SC_K_ATT] = att.k_att
        if len(self.problem.goal_fields) == 2:
            ori = self.problem.goal_fields[1]
            if ori.R_world_goal is not self._r_goal or ori.k_ori != sc[ks.SC_K_ORI]:
                self._r_goal = ori.R_world_goal
                sc[ks.SC_K_ORI] = ori.k_ori
                sc[ks.SC_R_GOAL:ks.SC_R_GOAL + 9] = np.asarray(ori.R_world_goal).reshape(9)
        self._sync_obstacles()

    def _sync_obstacles(self) -> None:
        """Re-read the obstacles after :meth:`World.update` moved them (or at the start).

        Only the rows are rewritten (poses, bounding spheres); the hull table stays,
        unless an edit changed the layout (:attr:`World.layout`: an obstacle added,
        removed or resized), which repacks everything.
        """
        world = self.problem.world
        version = getattr(world, "version", 0)
        if version == self._version:
            return
        layout = getattr(world, "layout", 0)
        if layout != self._layout:  # added, removed or resized: the table is repacked
            self._packer = ObstaclePacker(world.obstacles, cell=self.problem._reach)
            self.hull = self._packer.hull
            self._layout = layout
        self.obst = self._packer.rows(world.obstacles, allowed=world.allowed)
        self._version = version

    def kernels(self) -> list:
        """The njit functions this evaluator calls (for the compile notice)."""
        return [ks.evaluate, ks.model, ks.step_check, kv.spatial_state, kv.spatial_motion,
                kis.step]

    def warm_up(self) -> None:
        """Compile (or load) every kernel now, so no run ever times a compilation."""
        q = np.clip(np.zeros(self.nq), self.robot.lower, self.robot.upper)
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
        out = ks.evaluate(
            q, value, self.jp, self.jax, self.caps, self.capj, self.eep, self.lim, self.obst,
            self.hull, self.pairs, self.fkind, self.fpar, self.flim, self.sc,
        )
        if out[-1] < 0:
            _refuse(self.problem, q)
        return self._evaluation(q, out)

    def _evaluation(self, q: np.ndarray, out: tuple):
        """The :class:`Evaluation` of what :func:`newtonapf.kernels.spatial.evaluate` returned."""
        (t_world, org, axes, seg_a, seg_b, ee, p_ee, r_ee, orho, srho, cp, cs, cj, links,
         minimum, u, nrows) = out
        state = self._state(self.robot, q, t_world, org, axes, seg_a, seg_b, ee, p_ee, r_ee,
                            orho, srho)
        state.kernel_rows = int(nrows)
        clearance = make_clearance(cp, cs, cj, self.problem.joint_rho0, links, minimum)
        return make_evaluation(state, KernelProximity(self.problem, state), float(u), clearance)

    def _own(self, ev):
        """``ev``, or a fresh evaluation if another path made it or the world changed size."""
        if (not isinstance(ev.state, self._state)
                or ev.state.kernel_orho.shape[1] != self.problem.world.n_obstacles):
            ev = self.evaluate(ev.state.q, False)
        return ev

    def model(self, ev, hessian: bool = True) -> Model:
        """See :meth:`newtonapf.problem.Problem.model`."""
        self._sync()
        st = self._own(ev).state
        shape = (st.kernel_rows if hessian else 0, self.nq)
        rows, drows = self._pool.zeros(*shape), self._pool.zeros(*shape)
        value, g, h, scale = ks.model(
            st.kernel_q, st.kernel_org, st.kernel_axes, st.kernel_seg_a, st.kernel_seg_b,
            st.kernel_ee, st.kernel_orho, st.kernel_srho, hessian, rows, drows, self.caps,
            self.capj, self.obst, self.hull, self.pairs, self.fkind, self.fpar, self.flim,
            self.sc,
        )
        return Model(float(value), g, rows, drows, None, float(scale), h if hessian else None)

    def iterate(self, ev, cfg: np.ndarray, mem: np.ndarray, par: np.ndarray,
                paper: bool = False) -> tuple:
        """One safeguarded (or, with ``paper``, paper-step) iteration from ``ev`` in one call.

        See :mod:`newtonapf.kernels.iteration_spatial` and
        :meth:`newtonapf.kernels.planar_problem.PlanarKernel.iterate`, whose returns
        these are.
        """
        self._sync()
        start = self._own(ev)
        st = start.state
        c = start.clearance
        arm = (self.jp, self.jax, self.caps, self.capj, self.eep, self.lim, self.obst,
               self.hull, self.pairs, self.fkind, self.fpar, self.flim, self.sc, self.reach,
               self.after, self.support)
        head = (st.kernel_q, st.kernel_org, st.kernel_axes, st.kernel_seg_a, st.kernel_seg_b,
                st.kernel_ee, st.kernel_orho, st.kernel_srho, c.links, c.self_pairs,
                float(ev.value))
        status, cut, safety, checks, lam, value, g, scale, dq, q_end, end = kis.step(
            *head, int(st.kernel_rows), arm, cfg, mem, par, paper)
        model = LazyModel(float(value), g, float(scale),
                          lambda: self.model(start, bool(cfg[tc.CFG_METHOD] == tc.NEWTON)))
        taken = self._evaluation(q_end, end) if status == ki.ACCEPTED else None
        return int(status), int(cut), int(safety), int(checks), float(lam), model, dq, taken

    def step_clear(self, start, dq: np.ndarray, max_evals: int) -> tuple[bool, int]:
        """The conservative advancement of the step check, short of the end point."""
        start = self._own(start)
        st = start.state
        c = start.clearance
        self._sync()
        return ks.step_check(
            st.kernel_q, _checked(dq, self.nq), int(max_evals), st.kernel_org,
            st.kernel_axes, st.kernel_seg_a, st.kernel_seg_b,
            np.array(c.links, dtype=float), np.array(c.self_pairs, dtype=float),
            self.jp, self.jax, self.caps, self.capj, self.eep, self.lim, self.obst,
            self.hull, self.pairs, self.sc, self.reach, self.after, self.support,
        )

    def state_valid(self, q: np.ndarray) -> bool:
        """Whether ``q`` (nq,) [rad] is safe: ``evaluate(q).clearance.safe``, in one call."""
        self._sync()
        return bool(kv.spatial_state(
            _checked(q, self.nq), self.jp, self.jax, self.caps, self.capj, self.eep,
            self.lim, self.obst, self.hull, self.pairs, self.sc,
        ))

    def motion_valid(self, q_a: np.ndarray, q_b: np.ndarray, max_evals: int) -> tuple[bool, int]:
        """Whether the straight segment ``q_a -> q_b`` (nq,) [rad] is clear, in one call.

        See :mod:`newtonapf.kernels.validity`. Returns the answer and the distance
        queries made.
        """
        self._sync()
        valid, evals = kv.spatial_motion(
            _checked(q_a, self.nq), _checked(q_b, self.nq), int(max_evals), self.jp,
            self.jax, self.caps, self.capj, self.eep, self.lim, self.obst, self.hull,
            self.pairs, self.sc, self.reach, self.after, self.support,
        )
        return bool(valid), int(evals)
