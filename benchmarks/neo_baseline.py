"""NEO (Haviland and Corke, RA-L 2021), as roboticstoolbox ships it, stepped headless.

The baseline of issue 7's head-to-head. NEO is set up as roboticstoolbox's
``examples/neo.py`` sets it up, and every piece of it is roboticstoolbox's own function,
called here, not copied:

- the end-effector twist of ``rtb.p_servo(Te, Tep, gain=0.5, threshold=0.01)``;
- the QP over ``x = (qdot, slack)`` (7 + 6): ``Q = diag(0.01 I_7, I_6 / e)``, the
  equality ``[jacobe(q), I_6] x = v``, the linear term ``-jacobm(q)`` (manipulability),
  joint velocity dampers ``joint_velocity_damper(ps=0.05, pi=0.9)``, collision dampers
  with ``di = 0.3 m``, ``ds = 0.05 m``, ``xi = 1.0`` from ``panda_link1`` to
  ``panda_hand``, bounds ``+-qdlim`` on qdot and ``+-10`` on the slack;
- solved by quadprog through ``qpsolvers.solve_qp``.

Two variants of the collision damper:

- ``as_shipped``: ``Robot.link_collision_damper``. Its row for a link shape is the
  obstacle normal (world frame) dotted with ``jacobe(q, end=link, tool=shape.T)``: the
  velocity of the shape's origin, expressed in the shape's own frame;
- ``corrected``: :func:`corrected_damper`, the same constraint with the row
  ``n^T J_p`` from the world-frame (``jacob0``) Jacobian of the closest point itself, so
  that ``-row . qdot`` is the distance rate (``tests/test_neo_dampers.py`` checks both
  against finite differences of the distance). Its bound carries the obstacle's
  velocity along the normal, ``b = xi (d - ds) / (di - ds) + n . v_obs`` (as rtb's own
  damper does with ``shape.v``): the row is ``n . (J qdot - v_obs) >= -xi (d - ds) /
  (di - ds)`` with n from the obstacle to the link, the full distance rate;
- ``corrected_static``: the same rows with the obstacle's velocity left out of the
  bound, ``b = xi (d - ds) / (di - ds)``: NEO's damper as its paper writes it, for an
  obstacle at rest (the damper then sees where an obstacle is, not where it goes).

Where ``examples/neo.py`` and the installed library disagree, the example's intent is
kept and said so: the example calls ``joint_velocity_damper(ps, pi, n)`` positionally,
which roboticstoolbox 1.5's signature ``(q, ps, pi, n, gain)`` reads as ``q = ps``; here
the keywords are passed. The slack weight ``1 / e`` uses the example's error
``sum |t| + sum |rpy| * pi / 180`` (its rpy is already in radians: the orientation
weighs little), unchanged. A QP that fails (infeasible: quadprog raises or qpsolvers
returns None) leaves the tick without a command: the arm is then held still (qdot = 0)
for that tick, and the tick is counted.

The end-effector frame: roboticstoolbox's ``Panda().fkine(q)`` ends at ``panda_link8``
plus the hand's flange rotation (-45 deg about z) and its 0.1034 m tool; newtonapf's goal
frame ``panda_hand_tcp`` (``src/newtonapf/robots/data/panda.urdf``) is that same frame.
:data:`T_RTBEE_TCP` is the identity; :func:`ee_transform_error` measures it (FK of both at
random q agrees to ~1e-15 m and rad; both bases are the world origin).

Nothing runs at import, and roboticstoolbox is imported only when a run is built, so this
module can be imported where roboticstoolbox is not installed.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from newtonapf.errors import UnknownNameError

VARIANTS = ("as_shipped", "corrected", "corrected_static")

T_RTBEE_TCP = np.eye(4)
"""(4, 4) pose of newtonapf's ``panda_hand_tcp`` in roboticstoolbox's end-effector frame.

Found by comparing ``rtb.models.Panda().fkine(q)`` with newtonapf's FK of
``panda_hand_tcp`` (``load_robot("panda")``) at random q within the limits:
``inv(T_rtb) @ T_tcp`` is the identity to ~1e-15 (:func:`ee_transform_error`).
"""

QR = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4])
"""(7,) roboticstoolbox's ``Panda().qr``, the start of ``examples/neo.py`` [rad]."""

# The constants of examples/neo.py.
SERVO_GAIN = 0.5
SERVO_THRESHOLD = 0.01
QDOT_WEIGHT = 0.01  # Y, the joint velocity weight [1]
JOINT_PS = 0.05  # [rad] closest approach to a joint limit
JOINT_PI = 0.9  # [rad] influence angle of the joint damper
COLLISION_DI = 0.3  # [m] influence distance of the collision damper
COLLISION_DS = 0.05  # [m] stopping distance of the collision damper
COLLISION_XI = 1.0  # damper gain [1/s]
SLACK_BOUND = 10.0
N_JOINTS = 7


def _rtb() -> tuple[Any, Any, Any, Any]:
    """(roboticstoolbox, spatialmath, spatialgeometry, qpsolvers), imported on first use."""
    import qpsolvers
    import roboticstoolbox
    import spatialgeometry
    import spatialmath

    return roboticstoolbox, spatialmath, spatialgeometry, qpsolvers


# ---------------------------------------------------------------------------------------
# Obstacles and scenario.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MovingSphere:
    """A sphere translated rigidly: a constant velocity, a waypoint path, or at rest.

    Args:
        center: (3,) centre at t = 0 [m] (ignored with a path: its first waypoint is).
        radius: Radius [m].
        velocity: (3,) constant velocity [m/s], or None.
        path: (K, 4) waypoints ``(t, x, y, z)`` [s, m], times from 0 strictly
            increasing, piecewise-linear, the last one held after its time; or None.
        loop: Repeat the path with its last time as the period.
    """

    center: np.ndarray
    radius: float
    velocity: np.ndarray | None = None
    path: np.ndarray | None = None
    loop: bool = False

    def _path_time(self, path: np.ndarray, t: float) -> float:
        period = float(path[-1, 0])
        if self.loop and period > 0.0:
            return t % period
        return min(t, period)

    def center_at(self, t: float) -> np.ndarray:
        """(3,) centre at time ``t`` [s] [m]."""
        if self.path is not None:
            s = self._path_time(self.path, t)
            return np.array([np.interp(s, self.path[:, 0], self.path[:, k]) for k in (1, 2, 3)])
        if self.velocity is not None:
            return np.asarray(self.center, float) + t * np.asarray(self.velocity, float)
        return np.asarray(self.center, float).copy()

    def velocity_at(self, t: float) -> np.ndarray:
        """(3,) velocity at time ``t`` [s] [m/s]: the current segment's on a path."""
        if self.path is not None:
            times = self.path[:, 0]
            if not self.loop and t >= times[-1]:
                return np.zeros(3)
            s = self._path_time(self.path, t)
            k = int(np.clip(np.searchsorted(times, s, side="right") - 1, 0, len(times) - 2))
            dt = times[k + 1] - times[k]
            return (self.path[k + 1, 1:4] - self.path[k, 1:4]) / dt
        if self.velocity is not None:
            return np.asarray(self.velocity, float).copy()
        return np.zeros(3)


@dataclass(frozen=True)
class Scenario:
    """One Panda run: start, goal pose, moving spheres, limits, rate and duration.

    Args:
        q0: (7,) start [rad].
        T_world_goal: (4, 4) goal pose of newtonapf's ``panda_hand_tcp``.
        spheres: The obstacles.
        rate: Control rate [Hz].
        duration: Simulated time limit [s].
        max_joint_velocity: (7,) joint speed limits [rad/s].
        max_joint_acceleration: (7,) joint acceleration limits [rad/s^2], or None.
        tolerance: Goal position tolerance [m].
        orientation_tolerance: Goal rotation-angle tolerance [rad].
        hold: Run the whole duration (holding the goal) instead of stopping at it.
    """

    q0: np.ndarray
    T_world_goal: np.ndarray
    spheres: tuple[MovingSphere, ...]
    rate: float
    duration: float
    max_joint_velocity: np.ndarray
    max_joint_acceleration: np.ndarray | None = None
    tolerance: float = 0.01
    orientation_tolerance: float = 0.02
    hold: bool = False


def goal_errors(T_world_tcp: np.ndarray, T_world_goal: np.ndarray) -> tuple[float, float]:
    """(position error [m], rotation angle [rad]) between two (4, 4) poses."""
    pos = float(np.linalg.norm(T_world_tcp[:3, 3] - T_world_goal[:3, 3]))
    r = T_world_tcp[:3, :3].T @ T_world_goal[:3, :3]
    ang = math.acos(float(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
    return pos, ang


# ---------------------------------------------------------------------------------------
# Dampers.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DamperRow:
    """One collision-damper row: ``row . qdot <= b``.

    Attributes:
        link: The roboticstoolbox link.
        shape: The link's collision shape the row is for.
        distance: Signed distance of that shape to the obstacle [m].
        row: (7,) the row.
        b: The bound [m/s].
    """

    link: Any
    shape: Any
    distance: float
    row: np.ndarray
    b: float


def damper_pairs(panda: Any, obstacle: Any, di: float, start: Any, end: Any) -> list[tuple]:
    """The (link, shape, d, p_link, p_obstacle) within ``di``, in rtb's damper order.

    ``Robot.link_collision_damper`` stacks one row per collision shape of each link on
    the path from ``start`` to ``end`` that is within ``di`` of the obstacle; this walks
    the same path in the same order (transforms must be current).
    """
    links, _, _ = panda.get_path(start=start, end=end)
    out = []
    for link in links:
        for shape in link.collision:
            d, p_link, p_obs = shape.closest_point(obstacle, di)
            if d is not None:
                out.append((link, shape, float(d), np.asarray(p_link), np.asarray(p_obs)))
    return out


def point_jacobian(panda: Any, q: np.ndarray, link: Any, p_world: np.ndarray) -> np.ndarray:
    """(3, 7) world-frame velocity Jacobian of a point fixed to ``link`` [m/rad].

    ``jacob0(q, end=link)`` gives the link origin's linear (rows 0-2) and angular (rows
    3-5) velocity in the world frame; the point moves with ``v + w x (p - o)``. Columns
    of joints after ``link`` are zero.
    """
    j0 = np.asarray(panda.jacob0(q, end=link))
    o = np.asarray(panda.fkine(q, end=link).A)[:3, 3]
    r = np.asarray(p_world, float) - o
    jp = j0[:3] + np.cross(j0[3:].T, r).T  # column j: v_j + w_j x r
    out = np.zeros((3, N_JOINTS))
    out[:, : jp.shape[1]] = jp
    return out


def corrected_damper(
    panda: Any,
    obstacle: Any,
    q: np.ndarray,
    obstacle_velocity: np.ndarray,
    di: float = COLLISION_DI,
    ds: float = COLLISION_DS,
    xi: float = COLLISION_XI,
    start: Any = None,
    end: Any = None,
) -> list[DamperRow]:
    """NEO's collision damper with rows from the closest point's world-frame Jacobian.

    For each link shape within ``di``: ``n = (p_obstacle - p_link) / d`` (world frame),
    row ``n^T J_p(q)`` with ``J_p`` the :func:`point_jacobian` of the closest point on
    the link, ``b = xi (d - ds) / (di - ds) + n . v_obstacle``. Then ``-row . qdot +
    n . v_obstacle`` is the rate of ``d``, and the row keeps it above
    ``-xi (d - ds) / (di - ds)``, the damper NEO's paper states. Transforms must be
    current (:meth:`NeoController.update_transforms`).

    Args:
        panda: roboticstoolbox Panda.
        obstacle: spatialgeometry shape.
        q: (7,) configuration [rad].
        obstacle_velocity: (3,) the obstacle's linear velocity [m/s].
        di: Influence distance [m].
        ds: Stopping distance [m].
        xi: Gain [1/s].
        start: First link (rtb ``Link``).
        end: Last link.

    Returns:
        One row per shape within ``di``, in rtb's order.
    """
    rows = []
    for link, shape, d, p_link, p_obs in damper_pairs(panda, obstacle, di, start, end):
        gap = p_obs - p_link
        if abs(d) < 1e-9 or np.linalg.norm(gap) < 1e-12:
            continue  # touching exactly: no normal; the neighbouring shapes still act
        n = gap / d  # for d < 0 coal's points swap sides, and the sign of d restores n
        row = n @ point_jacobian(panda, q, link, p_link)
        b = xi * (d - ds) / (di - ds) + float(n @ obstacle_velocity)
        rows.append(DamperRow(link, shape, d, row, b))
    return rows


# ---------------------------------------------------------------------------------------
# The controller.
# ---------------------------------------------------------------------------------------


@dataclass
class NeoTick:
    """What one controller tick produced.

    Attributes:
        qdot: (7,) joint velocity command [rad/s], or None when the QP failed.
        arrived: ``p_servo``'s own arrival flag.
        n_collision_rows: Collision damper rows in the QP.
    """

    qdot: np.ndarray | None
    arrived: bool
    n_collision_rows: int


class NeoController:
    """NEO on roboticstoolbox's Panda, one QP per tick.

    Args:
        variant: ``as_shipped``, ``corrected`` or ``corrected_static`` (see the module
            docstring).
        T_world_goal: (4, 4) goal pose of newtonapf's ``panda_hand_tcp``.
        max_joint_velocity: (7,) speed bounds of the QP [rad/s].
        max_joint_acceleration: (7,) acceleration limits [rad/s^2] or None; when given,
            the bounds also keep ``|qdot - qdot_prev| <= a / rate``.
        rate: Control rate [Hz] (used only with an acceleration limit).
    """

    def __init__(
        self,
        variant: str,
        T_world_goal: np.ndarray,
        max_joint_velocity: np.ndarray,
        max_joint_acceleration: np.ndarray | None = None,
        rate: float = 100.0,
    ) -> None:
        if variant not in VARIANTS:
            raise UnknownNameError("variant", variant, VARIANTS)
        rtb, sm, _, qp = _rtb()
        self._rtb, self._sm, self._qp = rtb, sm, qp
        self.variant = variant
        self.panda = rtb.models.Panda()
        self.start = self.panda.link_dict["panda_link1"]
        self.end = self.panda.link_dict["panda_hand"]
        # rtb's end-effector pose that puts panda_hand_tcp at the goal.
        self.Tep = np.asarray(T_world_goal, float) @ np.linalg.inv(T_RTBEE_TCP)
        self.qd_max = np.asarray(max_joint_velocity, float)
        self.qdd_max = (None if max_joint_acceleration is None
                        else np.asarray(max_joint_acceleration, float))
        self.dt = 1.0 / float(rate)
        self.qd_prev = np.zeros(N_JOINTS)

    def update_transforms(self, q: np.ndarray) -> None:
        """Move the links' collision shapes to ``q``, as ``Robot.closest_point`` does.

        ``examples/neo.py`` leaves this to swift's ``env.step``; headless, the
        controller does it (and it is timed with the tick).
        """
        self.panda.q = q
        self.panda._update_link_tf(q)
        self.panda.update()

    def collision_rows(
        self, q: np.ndarray, obstacles: Sequence[Any], velocities: Sequence[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(A (R, 7), b (R,)) of the collision dampers for every obstacle."""
        a_rows: list[np.ndarray] = []
        b_rows: list[np.ndarray] = []
        for obs, v in zip(obstacles, velocities, strict=True):
            if self.variant == "as_shipped":
                obs.v = np.r_[v, 0.0, 0.0, 0.0]
                a, b = self.panda.link_collision_damper(
                    obs, q, COLLISION_DI, COLLISION_DS, COLLISION_XI,
                    start=self.start, end=self.end,
                )
                if a is not None and b is not None:
                    a_rows.append(np.atleast_2d(a))
                    b_rows.append(np.atleast_1d(np.asarray(b, float)))
            else:
                seen = np.zeros(3) if self.variant == "corrected_static" else v
                rows = corrected_damper(self.panda, obs, q, seen, start=self.start,
                                        end=self.end)
                if rows:
                    a_rows.append(np.array([r.row for r in rows]))
                    b_rows.append(np.array([r.b for r in rows]))
        if not a_rows:
            return np.zeros((0, N_JOINTS)), np.zeros(0)
        return np.vstack(a_rows), np.concatenate(b_rows)

    def step(
        self, q: np.ndarray, obstacles: Sequence[Any], velocities: Sequence[np.ndarray]
    ) -> NeoTick:
        """One tick of NEO at ``q`` (7,) [rad] among ``obstacles`` (spatialgeometry).

        Args:
            q: (7,) configuration [rad].
            obstacles: spatialgeometry shapes at their current poses.
            velocities: (3,) linear velocity of each [m/s].
        """
        n = N_JOINTS
        panda, rtb, qp = self.panda, self._rtb, self._qp
        self.update_transforms(q)
        te = panda.fkine(q)
        e_tep = te.inv() * self._sm.SE3(self.Tep, check=False)
        e = float(np.sum(np.abs(np.r_[e_tep.t, e_tep.rpy() * np.pi / 180])))
        v, arrived = rtb.p_servo(te, self.Tep, SERVO_GAIN, SERVO_THRESHOLD)

        big_q = np.eye(n + 6)
        big_q[:n, :n] *= QDOT_WEIGHT
        big_q[n:, n:] = (1.0 / max(e, 1e-12)) * np.eye(6)
        aeq = np.c_[panda.jacobe(q), np.eye(6)]
        beq = np.asarray(v, float).reshape(6)

        ain = np.zeros((n + 6, n + 6))
        bin_ = np.zeros(n + 6)
        ain[:n, :n], bin_[:n] = panda.joint_velocity_damper(q=q, ps=JOINT_PS, pi=JOINT_PI, n=n)
        c_a, c_b = self.collision_rows(q, obstacles, velocities)
        if c_a.shape[0]:
            ain = np.r_[ain, np.c_[c_a, np.zeros((c_a.shape[0], 6))]]
            bin_ = np.r_[bin_, c_b]
        c = np.r_[-np.asarray(panda.jacobm(q)).reshape(n), np.zeros(6)]

        lo, hi = -self.qd_max, self.qd_max
        if self.qdd_max is not None:
            lo = np.maximum(lo, self.qd_prev - self.qdd_max * self.dt)
            hi = np.minimum(hi, self.qd_prev + self.qdd_max * self.dt)
        lb = np.r_[lo, -SLACK_BOUND * np.ones(6)]
        ub = np.r_[hi, SLACK_BOUND * np.ones(6)]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x = qp.solve_qp(big_q, c, ain, bin_, aeq, beq, lb=lb, ub=ub, solver="quadprog")
        except ValueError:  # quadprog: "constraints are inconsistent, no solution"
            x = None
        if x is None or not np.all(np.isfinite(x)):
            self.qd_prev = np.zeros(n)
            return NeoTick(None, bool(arrived), int(c_a.shape[0]))
        self.qd_prev = np.asarray(x[:n], float)
        return NeoTick(self.qd_prev.copy(), bool(arrived), int(c_a.shape[0]))


# ---------------------------------------------------------------------------------------
# Runs.
# ---------------------------------------------------------------------------------------


@dataclass
class NeoRun:
    """One NEO run, stepped in simulated time.

    Attributes:
        variant: One of :data:`VARIANTS`.
        rate: Control rate [Hz].
        reached: The goal pose was reached within the tolerances.
        time_to_goal: Simulated time at the first tick within the tolerances [s], or None.
        final_error: Position error of panda_hand_tcp at the last tick [m].
        final_orientation_error: Rotation angle to the goal at the last tick [rad].
        min_distance_rtb: Smallest signed distance over the ticks between rtb's collision
            shapes (links and hand) and the spheres [m]; negative = penetration.
        no_command_ticks: Ticks whose QP failed (the arm was held still).
        servo_arrived: ``p_servo``'s own arrival flag was raised at some tick.
        latency_us: (ticks,) wall-clock compute of each tick [us] (transforms, servo,
            dampers, QP).
        cpu_us: (ticks,) the same in this thread's CPU time [us]: on a shared machine,
            the part of the wall time that is not waiting for a core.
        t: (T,) tick times [s], row 0 at t = 0.
        q: (T, 7) configurations [rad].
    """

    variant: str
    rate: float
    reached: bool
    time_to_goal: float | None
    final_error: float
    final_orientation_error: float
    min_distance_rtb: float
    no_command_ticks: int
    servo_arrived: bool
    latency_us: np.ndarray = field(repr=False)
    cpu_us: np.ndarray = field(repr=False)
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)

    def latency(self, pct: float, cpu: bool = False) -> float:
        """Percentile ``pct`` of the per-tick compute [us], wall-clock or CPU time."""
        a = self.cpu_us if cpu else self.latency_us
        return float(np.percentile(a, pct)) if a.size else math.nan


def make_spheres(spheres: Sequence[MovingSphere]) -> list[Any]:
    """spatialgeometry spheres at t = 0."""
    _, sm, sg, _ = _rtb()
    return [sg.Sphere(radius=s.radius, pose=sm.SE3(*s.center_at(0.0))) for s in spheres]


def rtb_min_distance(panda: Any, obstacles: Sequence[Any]) -> float:
    """Smallest signed distance of any of rtb's link or hand shapes to any obstacle [m].

    Covers every link (``panda_link0`` .. ``panda_link8``) and the gripper's links
    (``panda_hand``): ``Robot.closest_point`` alone skips the gripper. Transforms must be
    current.
    """
    links = [*panda.links, *(link for g in panda.grippers for link in g.links)]
    best = math.inf
    for obs in obstacles:
        for link in links:
            for shape in link.collision:
                d, _, _ = shape.closest_point(obs, math.inf)
                if d is not None:
                    best = min(best, float(d))
    return best


def tcp_pose(panda: Any, q: np.ndarray) -> np.ndarray:
    """(4, 4) world pose of newtonapf's ``panda_hand_tcp`` from rtb's FK."""
    return np.asarray(panda.fkine(q).A) @ T_RTBEE_TCP


def run_neo(scenario: Scenario, variant: str) -> NeoRun:
    """Step NEO through ``scenario`` headless, integrating ``q += qdot / rate``.

    Tick k is at ``t = k / rate``: the spheres are moved to t, NEO is given q and their
    velocities, the command (zero without one) is held for the tick. One tick of a
    throwaway controller runs first, untimed. The run stops at the
    first tick within both goal tolerances (unless ``hold``) or at the duration.
    """
    ctrl = NeoController(variant, scenario.T_world_goal, scenario.max_joint_velocity,
                         scenario.max_joint_acceleration, scenario.rate)
    _, sm, _, _ = _rtb()
    obstacles = make_spheres(scenario.spheres)
    # Warm-up on a throwaway controller: first-use costs (coal objects, caches) are not
    # a tick's compute.
    NeoController(variant, scenario.T_world_goal, scenario.max_joint_velocity).step(
        np.asarray(scenario.q0, float), make_spheres(scenario.spheres),
        [s.velocity_at(0.0) for s in scenario.spheres])
    dt = 1.0 / scenario.rate
    n_ticks = int(round(scenario.duration * scenario.rate))
    q = np.asarray(scenario.q0, float).copy()
    ts, qs, lat, cpu = [0.0], [q.copy()], [], []
    min_d = math.inf
    time_to_goal = None
    no_cmd = 0
    servo_arrived = False
    pos_err = ang_err = math.nan
    for k in range(n_ticks + 1):
        t = k * dt
        velocities = []
        for s, obs in zip(scenario.spheres, obstacles, strict=True):
            obs.T = sm.SE3(*s.center_at(t)).A
            velocities.append(s.velocity_at(t))
        ctrl.update_transforms(q)
        min_d = min(min_d, rtb_min_distance(ctrl.panda, obstacles))
        pos_err, ang_err = goal_errors(tcp_pose(ctrl.panda, q), scenario.T_world_goal)
        at_goal = pos_err < scenario.tolerance and ang_err < scenario.orientation_tolerance
        if at_goal and time_to_goal is None:
            time_to_goal = t
        if (at_goal and not scenario.hold) or k == n_ticks:
            break
        t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        tick = ctrl.step(q, obstacles, velocities)
        lat.append((time.perf_counter_ns() - t0) / 1e3)
        cpu.append((time.thread_time_ns() - c0) / 1e3)
        servo_arrived |= tick.arrived
        if tick.qdot is None:
            no_cmd += 1
            qdot = np.zeros(N_JOINTS)
        else:
            qdot = tick.qdot
        q = q + qdot * dt
        ts.append((k + 1) * dt)
        qs.append(q.copy())
    return NeoRun(
        variant=variant, rate=scenario.rate, reached=time_to_goal is not None,
        time_to_goal=time_to_goal, final_error=pos_err, final_orientation_error=ang_err,
        min_distance_rtb=min_d, no_command_ticks=no_cmd, servo_arrived=servo_arrived,
        latency_us=np.array(lat), cpu_us=np.array(cpu), t=np.array(ts), q=np.array(qs),
    )


def ee_transform_error(n: int = 5, seed: int = 0) -> float:
    """Largest entry of ``inv(T_rtb T_RTBEE_TCP) T_tcp - I`` over ``n`` random q.

    ``T_rtb`` is roboticstoolbox's ``fkine``, ``T_tcp`` newtonapf's ``panda_hand_tcp``;
    a small value confirms :data:`T_RTBEE_TCP`.
    """
    from newtonapf.robots import load_robot

    rtb, _, _, _ = _rtb()
    panda = rtb.models.Panda()
    robot = load_robot("panda")
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n):
        q = rng.uniform(robot.lower, robot.upper)
        st = robot.state(q)
        t_tcp = np.eye(4)
        t_tcp[:3, :3], t_tcp[:3, 3] = st.R_world_ee, st.p_world_ee
        diff = np.linalg.inv(tcp_pose(panda, q)) @ t_tcp - np.eye(4)
        worst = max(worst, float(np.abs(diff).max()))
    return worst
