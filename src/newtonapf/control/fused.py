"""The controller's tick in one compiled call, where the kernels cover the problem.

:class:`FusedTick` packs what a :class:`~newtonapf.control.Controller` needs once (the
problem's arrays from its compiled evaluator, the limits, the law's and the filter's
settings, the check's tables) and runs each tick through
:func:`newtonapf.kernels.tick_planar.tick` or :func:`newtonapf.kernels.tick_spatial.tick`:
the same tick as the controller's Python one
(its reference), with no Python in between. Python objects (the evaluation, the report)
are built only when asked for (:meth:`FusedTick.evaluation`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from newtonapf.kernels import tick_common as tc

FORECAST_SAMPLES = 9
"""Instants of a forecast path (as :meth:`newtonapf.control.motion.WorldMotion.forecast`)."""


def fused_for(controller: Any) -> FusedTick | None:
    """The fused tick of a controller, or None when the kernels do not cover it.

    Covered: the tracking law (with or without the filter) on a problem with a compiled
    evaluator, planar (:class:`~newtonapf.kernels.planar_problem.PlanarKernel`) or spatial
    (:class:`~newtonapf.kernels.spatial_problem.SpatialKernel`).
    """
    if controller.law != "tracking":
        return None
    kernel = getattr(controller.problem, "_kernel", None)
    from newtonapf.kernels.planar_problem import PlanarKernel
    from newtonapf.kernels.spatial_problem import SpatialKernel

    if isinstance(kernel, (PlanarKernel, SpatialKernel)):
        return FusedTick(controller, kernel)
    return None


class FusedTick:
    """One controller's compiled tick (see the module docstring).

    Args:
        controller: The controller it runs for (its settings are read once, here).
        kernel: The problem's compiled evaluator (planar or spatial).
    """

    def __init__(self, controller: Any, kernel: Any) -> None:
        from newtonapf.control.check import joint_room
        from newtonapf.kernels import tick_planar, tick_spatial
        from newtonapf.kernels.planar_problem import PlanarKernel

        self.planar = isinstance(kernel, PlanarKernel)
        self._tick = tick_planar.tick if self.planar else tick_spatial.tick
        problem = controller.problem
        self.problem = problem
        self.kernel = kernel
        nq = problem.nq
        lim = controller.limits
        self.vmax, self.amax, self.jmax = (np.ascontiguousarray(x, dtype=float)
                                           for x in (lim.velocity, lim.acceleration, lim.jerk))
        room = joint_room(problem)
        self.has_room = room is not None
        if room is None:
            self.room_lo, self.room_hi = np.full(nq, -np.inf), np.full(nq, np.inf)
        else:
            self.room_lo = np.ascontiguousarray(room[0], dtype=float)
            self.room_hi = np.ascontiguousarray(room[1], dtype=float)
        self.reach = np.ascontiguousarray(controller.checker.reach, dtype=float)
        self.relative = np.ascontiguousarray(controller.checker.relative, dtype=float)
        from newtonapf.solver.directions import METHODS

        filt = controller.filter
        damping = controller.stepper.direction.damping if controller.method == "newton" \
            else None
        cfg = np.zeros(tc.CFG_SIZE)
        cfg[tc.CFG_DT] = controller.dt
        cfg[tc.CFG_GAIN] = controller.gain
        cfg[tc.CFG_MAX_EVALS] = controller.max_evals
        cfg[tc.CFG_METHOD] = METHODS.index(controller.method)
        cfg[tc.CFG_BETA] = getattr(controller.stepper.direction, "beta", 0.0)
        if damping is not None:
            cfg[tc.CFG_SHIFT], cfg[tc.CFG_FLOOR] = damping.shift, damping.floor
        if filt is not None:
            from newtonapf.control.filter import (
                HARD_PENALTY,
                ROUTE_MARGIN,
                SELF_MARGIN,
                SOFT_PENALTY,
            )

            cfg[tc.CFG_FILTER] = 1.0
            cfg[tc.CFG_GAMMA] = filt.gamma
            cfg[tc.CFG_HORIZON] = filt.horizon
            cfg[tc.CFG_HARD], cfg[tc.CFG_SOFT] = HARD_PENALTY, SOFT_PENALTY
            cfg[tc.CFG_SELF_MARGIN] = SELF_MARGIN
            cfg[tc.CFG_ROUTE_MARGIN] = ROUTE_MARGIN
            cfg[tc.CFG_SWEEP_REACH] = max(
                (f.reach for f in problem.fields[len(problem.goal_fields):]),
                default=problem.rho0)
        self.cfg = cfg
        self.filter = filt
        self.mem = np.zeros(nq + 2)
        self.nlam = np.zeros(1, dtype=np.int64)
        self._size(problem.world.n_obstacles)
        self.target = np.zeros(nq)
        self.info = np.zeros(6)
        self.raw: tuple | None = None
        self._q = np.zeros(nq)

    def _size(self, m: int) -> None:
        """The arrays sized by the number of obstacles ``m`` (again after World.add/remove)."""
        nq, problem = self.problem.nq, self.problem
        self.lam = np.zeros(max(1, nq * m + len(problem.world.pairs)
                                + m * nq * (FORECAST_SAMPLES - 1)) + 2 * nq)
        self.nlam[0] = 0
        self.forecast = np.zeros((m, FORECAST_SAMPLES, problem.robot.dim))
        self.has_forecast = np.zeros(m, dtype=np.bool_)

    def reset(self) -> None:
        """Forget the direction's memory and the filter's multipliers."""
        self.mem[:] = 0.0
        self.nlam[0] = 0

    def _forecast(self) -> None:
        """Copy the filter's forecast (a dict of known paths) into the packed arrays."""
        self.has_forecast[:] = False
        fc = self.filter.forecast if self.filter is not None else {}
        for j, pts in fc.items():
            if pts.shape[0] == FORECAST_SAMPLES:
                self.forecast[j] = pts
                self.has_forecast[j] = True

    def step(self, q: np.ndarray, cmd: np.ndarray,
             route: np.ndarray | None = None) -> tuple[str, int, int, bool]:
        """Run one tick at ``q``, advancing ``cmd`` (3, nq) in place.

        With ``route`` (nq,) [rad], the fallback's waypoint, the displacement target is
        the way to it instead of the method's direction, as in the Python tick.

        Returns:
            ``(kind, cuts, checks, infeasible)``.
        """
        k = self.kernel
        k._sync()
        if self.forecast.shape[0] != self.problem.world.n_obstacles:
            self._size(self.problem.world.n_obstacles)  # World.add or remove since
        self._q[:] = q
        if self.filter is not None:
            self._forecast()
        vel = np.ascontiguousarray(self.problem.world.obstacle_velocities, dtype=float)
        self.cfg[tc.CFG_ROUTE] = 0.0 if route is None else 1.0
        if route is not None:
            self.target[:] = route
        if self.planar:
            self.raw = self._tick(
                self._q, k.chain, k.base, k.cum, k.obst, k.pairs, k.fkind, k.fpar, k.flim,
                k.sc, vel, self.forecast, self.has_forecast, self.cfg, self.vmax, self.amax,
                self.jmax, self.room_lo, self.room_hi, self.has_room, self.reach,
                self.relative, cmd, self.mem, self.lam, self.nlam, self.target, self.info,
            )
        else:
            self.raw = self._tick(
                self._q, k.jp, k.jax, k.caps, k.capj, k.eep, k.lim, k.obst, k.hull, k.pairs,
                k.fkind, k.fpar, k.flim, k.sc, k.reach, k.after, k.support, vel,
                self.forecast, self.has_forecast, self.cfg, self.vmax, self.amax, self.jmax,
                self.room_lo, self.room_hi, self.has_room, self.relative, cmd, self.mem,
                self.lam, self.nlam, self.target, self.info,
            )
        info = self.info
        return _KINDS[int(info[0])], int(info[1]), int(info[2]), bool(info[3] > 0.0)

    def evaluation(self):
        """The :class:`~newtonapf.problem.Evaluation` at the last tick's start (built now)."""
        from newtonapf.kernels.views import KernelProximity, make_clearance, make_evaluation

        q = self._q.copy()
        if self.planar:
            from newtonapf.kernels.planar_problem import KernelPlanarState

            joints, orho, srho, cp, cs, margins, links, minimum, u, nrows = self.raw
            state = KernelPlanarState(self.problem.nq, q, joints, orho, srho)
        else:
            (t_world, org, axes, seg_a, seg_b, ee, p_ee, r_ee, orho, srho, cp, cs, margins,
             links, minimum, u, nrows) = self.raw
            state = self.kernel._state(self.kernel.robot, q, t_world, org, axes, seg_a, seg_b,
                                       ee, p_ee, r_ee, orho, srho)
        state.kernel_rows = int(nrows)
        clearance = make_clearance(cp, cs, margins, self.problem.joint_rho0, links, minimum)
        return make_evaluation(state, KernelProximity(self.problem, state), float(u), clearance)

    def clearance_minimum(self) -> float:
        """The smallest clearance at the last tick's start [m]."""
        return float(self.raw[7] if self.planar else self.raw[14])

    def goal_error(self) -> float:
        """The goal frame's position error at the last tick's start [m]."""
        p = self.raw[0][-1] if self.planar else self.raw[6]
        return float(np.linalg.norm(p - self.problem.attraction.goal))


_KINDS = ("nominal", "cut", "safe_stop", "evade", "recovery", "failure")
