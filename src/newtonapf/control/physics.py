"""The arm in MuJoCo: joint servos track the controller's command, MuJoCo detects contacts.

:class:`MujocoPlant` is a :class:`~newtonapf.control.simulate.Plant` for
``newtonapf simulate --physics mujoco`` (docs/control.md, "Physics check"):

- the robot is its URDF loaded by MuJoCo as it is, its collision meshes resolved from
  the robot's packages, and a mesh MuJoCo cannot load replaced by newtonapf's own
  capsule of it (:mod:`newtonapf.control.mujoco_urdf`); the robot's attachments
  (``Robot.attach``, ``[[robot.attached]]``) are added as their capsules, on the body of
  the joint that carries them. A link with an ``<inertial>``
  keeps it; the shipped URDFs have none, and MuJoCo derives each link's mass and inertia
  from its collision geoms at 1000 kg/m^3 (``inertiafromgeom``);
- gravity is compensated by MuJoCo's own ``gravcomp`` on every robot body;
- each joint has three actuators: a position servo on the commanded ``q`` (gain
  ``kp``), a velocity servo on the commanded ``qd`` (gain ``kd``), and a motor carrying
  the feed-forward ``M(q) qdd`` of the commanded acceleration through the mass matrix.
  Between two ticks the servo's reference is the quintic through both ticks' commanded
  (q, qd, qdd): the generator's own profile when one jerk phase spans the tick;
- every obstacle is a mocap body (a sphere, capsule or box geom), moved to where the
  world's obstacles are at each tick (linearly in between); half-spaces are planes in
  the world body. Mesh obstacles are refused;
- contacts are MuJoCo's, on explicit pairs (every robot geom with every obstacle geom),
  so robot-robot contacts are never generated. :meth:`MujocoPlant.summary` counts the
  ticks with at least one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from newtonapf.control.mujoco_urdf import Fallback, prepare_urdf
from newtonapf.errors import InputError
from newtonapf.geometry.shapes import Box, Capsule, HalfSpace, Mesh, Shape, Sphere
from newtonapf.problem import Problem

try:  # MuJoCo is the optional ``physics`` extra.
    import mujoco
except ImportError as exc:  # pragma: no cover - exercised in a subprocess without it
    raise ImportError(
        "newtonapf's MuJoCo plant needs mujoco: pip install 'newtonapf[physics]'"
    ) from exc

__all__ = ["BANDWIDTH_RATIO", "ACCURACY", "MAX_TIMESTEP", "MujocoPlant", "ServoGains",
           "eval_quintic", "quintic"]

BANDWIDTH_RATIO = 20.0
"""The servo's natural frequency is ``rate / BANDWIDTH_RATIO`` [Hz]: a tenth of the
command's Nyquist frequency ``rate / 2``, so it follows the generator's smooth profile
without reacting to its sampling (50 Hz at 1 kHz, 5 Hz at 100 Hz)."""

DAMPING_RATIO = 1.0
"""The servo is critically damped: no overshoot of the commanded position."""

MAX_TIMESTEP = 1e-3
"""MuJoCo's timestep [s] is at most this (and a divisor of the tick)."""

ACCURACY = 0.1
"""MuJoCo's timestep ``h`` keeps ``h * omega <= ACCURACY``, ``omega`` the servo's
natural frequency [rad/s]: ten steps a radian of its own motion. The arm's faster
coupled modes (``omega_i`` up to ``sqrt(max eig(M^-1 Kp))``) have the same
eigenvectors in ``M^-1 Kd``, so their damping ratio is ``zeta omega_i / omega >= 1``,
and MuJoCo's ``implicitfast`` integrates that damping implicitly: they are stable for
any ``h < 4 zeta / omega`` (a 40 times larger step)."""


@dataclass(frozen=True)
class ServoGains:
    """The joint servos, from the mass matrix's diagonal at the start configuration.

    Attributes:
        kp: (nq,) position gains ``M_jj omega^2`` [N m/rad].
        kd: (nq,) velocity gains ``2 zeta M_jj omega`` [N m s/rad].
        bandwidth: Natural frequency ``omega / 2 pi`` of each joint on its own [Hz].
        omega_max: Fastest mode ``sqrt(max eig(M^-1 Kp))`` of the coupled arm [rad/s].
        substeps: MuJoCo steps per control tick.
        timestep: MuJoCo's timestep [s], ``1 / (rate * substeps)``.
    """

    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float
    omega_max: float
    substeps: int
    timestep: float


def quintic(p0: np.ndarray, v0: np.ndarray, a0: np.ndarray, p1: np.ndarray,
            v1: np.ndarray, a1: np.ndarray, duration: float) -> np.ndarray:
    """Coefficients of the quintic through two states (position, velocity, acceleration).

    Args:
        p0: (nq,) position at time 0 [rad].
        v0: (nq,) velocity at time 0 [rad/s].
        a0: (nq,) acceleration at time 0 [rad/s^2].
        p1: (nq,) position at ``duration`` [rad].
        v1: (nq,) velocity at ``duration`` [rad/s].
        a1: (nq,) acceleration at ``duration`` [rad/s^2].
        duration: Length of the interval [s], > 0.

    Returns:
        (6, nq) ``c`` with ``p(t) = sum_k c[k] t^k``; it matches all six values, and is
        the cubic itself when the two states lie on one constant-jerk profile.
    """
    t = duration
    dp = p1 - (p0 + v0 * t + 0.5 * a0 * t * t)
    dv = v1 - (v0 + a0 * t)
    da = a1 - a0
    c3 = (10.0 * dp - 4.0 * dv * t + 0.5 * da * t * t) / t**3
    c4 = (-15.0 * dp + 7.0 * dv * t - da * t * t) / t**4
    c5 = (6.0 * dp - 3.0 * dv * t + 0.5 * da * t * t) / t**5
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def eval_quintic(c: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, a), each (T, nq), of :func:`quintic`'s coefficients ``c`` at times ``t`` (T,)."""
    t = np.asarray(t, dtype=float)[:, None]
    k = np.arange(6)
    p = t ** k @ c
    v = (k[1:] * t ** (k[1:] - 1)) @ c[1:]
    a = (k[2:] * (k[2:] - 1) * t ** (k[2:] - 2)) @ c[2:]
    return p, v, a


def _quat(rotation: np.ndarray) -> np.ndarray:
    """(4,) wxyz quaternion of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return q


class MujocoPlant:
    """The problem's arm simulated by MuJoCo, tracking each tick's command.

    Args:
        problem: The problem; its robot must come from a URDF file (``urdf_path``), and
            its world's obstacles are added as mocap bodies (planes for half-spaces).
        rate: Control rate [Hz]: :meth:`apply` advances one tick of ``1 / rate``.
        bandwidth: Servo natural frequency [Hz]; None for ``rate / BANDWIDTH_RATIO``.

    Raises:
        InputError: ``robot.type`` for a robot MuJoCo cannot model here (planar and
            chain robots: no URDF, so no inertias); ``robot.urdf`` when MuJoCo cannot
            load the file or its joints differ from the robot's; ``obstacles[i].type``
            for a mesh obstacle (not modelled yet).
    """

    def __init__(self, problem: Problem, rate: float, bandwidth: float | None = None) -> None:
        robot = problem.robot
        path = getattr(robot, "urdf_path", None)
        if robot.dim != 3 or path is None:
            kind = "a planar chain" if robot.dim == 2 else repr(getattr(robot, "name", "?"))
            raise InputError(
                "robot.type",
                f"--physics mujoco simulates robots loaded from a URDF file (their inertias and "
                f"collision geometry come from it); this robot, {kind}, has none",
            )
        if not (math.isfinite(rate) and rate > 0):
            raise InputError("control.rate", f"must be a finite number > 0 [Hz], got {rate}")
        self.problem = problem
        self.rate = float(rate)
        self.dt = 1.0 / self.rate
        self.bandwidth = self.rate / BANDWIDTH_RATIO if bandwidth is None else float(bandwidth)
        prepared = prepare_urdf(str(path), getattr(robot, "package_dirs", ()))
        try:
            spec = mujoco.MjSpec.from_string(prepared.xml, assets=prepared.assets)
        except Exception as e:  # MuJoCo raises ValueError; report any as one line
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise InputError("robot.urdf", f"MuJoCo cannot load {path}: {first}") from e
        self.assets = prepared.assets
        self.fallbacks = prepared.fallbacks
        """The collision meshes MuJoCo could not load, replaced by newtonapf's capsules."""
        # Keep every geom: with no contact flags, MuJoCo would discard a geom in no pair.
        spec.compiler.discardvisual = False
        names = list(robot.model.names[1:])
        _add_fallback_capsules(spec, robot, prepared.fallbacks)
        _add_link_capsules(spec, robot, [a.name for a in getattr(robot, "attached", ())])
        robot_geoms = [g.name for g in spec.geoms]
        for g in spec.geoms:
            g.contype = 0
            g.conaffinity = 0
        for b in spec.bodies:
            if b.name != "world":
                b.gravcomp = 1.0
        self.shapes = self._add_obstacles(spec, problem)
        obstacle_geoms = [f"newtonapf_obstacle_{i}" for i in range(len(self.shapes))]
        for rg in robot_geoms:
            for og in obstacle_geoms:
                spec.add_pair(geomname1=rg, geomname2=og)
        for name in names:
            joint = f"newtonapf_{name}"
            pos = spec.add_actuator(name=f"{joint}_position", target=name,
                                    trntype=mujoco.mjtTrn.mjTRN_JOINT)
            pos.set_to_position(kp=1.0)
            vel = spec.add_actuator(name=f"{joint}_velocity", target=name,
                                    trntype=mujoco.mjtTrn.mjTRN_JOINT)
            vel.set_to_velocity(kv=1.0)
            spec.add_actuator(name=f"{joint}_feedforward", target=name,
                              trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_motor()
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        try:
            self.model = spec.compile()  # the mesh assets came with from_string
        except Exception as e:
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise InputError("robot.urdf", f"MuJoCo cannot compile {path}: {first}") from e
        m = self.model
        jids = []
        for name in names:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0 or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise InputError("robot.urdf", f"MuJoCo has no hinge joint {name!r} in {path}")
            jids.append(j)
        if m.nv != len(names):
            raise InputError("robot.urdf", f"MuJoCo has {m.nv} degrees of freedom in {path}, "
                             f"the robot {len(names)}")
        self.qpos_index = np.array([m.jnt_qposadr[j] for j in jids])
        self.dof_index = np.array([m.jnt_dofadr[j] for j in jids])
        self.data = mujoco.MjData(m)
        nq = len(names)
        self.gains: ServoGains | None = None
        self._mocap = np.array([
            -1 if isinstance(s, HalfSpace) else m.body_mocapid[mujoco.mj_name2id(
                m, mujoco.mjtObj.mjOBJ_BODY, f"newtonapf_obstacle_{i}")]
            for i, s in enumerate(self.shapes)], dtype=int)
        """(K,) each obstacle's mocap index; -1 for a half-space (a plane in the world)."""
        self._prev = (np.zeros(nq), np.zeros(nq), np.zeros(nq))
        self._obs_prev = np.zeros((len(self.shapes), 3))
        self._t = 0.0
        self._ff = np.zeros(m.nv)
        self._qdd = np.zeros(m.nv)
        self.contact_ticks = 0
        """Ticks with a contact between a robot geom and an obstacle geom."""
        self.tracking_error = 0.0
        """Largest ``|q_cmd - q_meas|`` at a tick's end [rad]."""
        self.peak_torque = np.zeros(nq)
        """(nq,) largest joint torque (servo, feed-forward and gravity compensation) [N m]."""

    # -- the model -----------------------------------------------------------------------

    @staticmethod
    def _add_obstacles(spec, problem: Problem) -> list[Shape]:
        """Add every obstacle of the world (in world order); returns their shapes."""
        world = problem.world
        shapes = [shape for group in world.obstacles for shape in group.shapes()]
        for k, shape in enumerate(shapes):
            if not isinstance(shape, (Sphere, Capsule, Box, HalfSpace)):
                kind = "mesh" if isinstance(shape, Mesh) else type(shape).__name__
                raise InputError(f"obstacles[{k}].type", "--physics mujoco models sphere, "
                                 f"capsule, box and halfspace obstacles, not {kind}")
        ref = world.obstacle_positions()
        for k, shape in enumerate(shapes):
            name = f"newtonapf_obstacle_{k}"
            if isinstance(shape, HalfSpace):
                geom = spec.worldbody.add_geom(
                    name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                    pos=shape.point, quat=_z_quat(shape.normal))
            else:
                body = spec.worldbody.add_body(name=name, mocap=True, pos=ref[k])
                geom = _add_shape(body, shape, ref[k], name)
            geom.contype = 0
            geom.conaffinity = 0
            geom.rgba = [0.8, 0.3, 0.3, 0.5]
        return shapes

    def _servo_gains(self, q: np.ndarray) -> ServoGains:
        """Gains from the mass matrix at ``q`` (see :data:`BANDWIDTH_RATIO`)."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        idx = self.dof_index
        mass = full[np.ix_(idx, idx)]
        diag = np.diag(mass).copy()
        omega = 2.0 * math.pi * self.bandwidth
        kp = diag * omega**2
        kd = 2.0 * DAMPING_RATIO * diag * omega
        fastest = float(np.sqrt(np.max(np.linalg.eigvals(np.linalg.solve(mass, np.diag(kp)))
                                       .real)))
        substeps = max(math.ceil(self.dt / MAX_TIMESTEP - 1e-9),
                       math.ceil(self.dt * omega / ACCURACY - 1e-9), 1)
        return ServoGains(kp, kd, omega / (2.0 * math.pi), fastest, substeps,
                          self.dt / substeps)

    # -- the Plant protocol --------------------------------------------------------------

    def reset(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` [rad], the obstacles where the world has them.

        The servo gains and MuJoCo's timestep are set here, from the mass matrix at ``q``.
        """
        m, d = self.model, self.data
        q = np.array(q, dtype=float)
        mujoco.mj_resetData(m, d)
        d.qpos[self.qpos_index] = q
        self._obs_prev = self._obstacle_positions()
        self._place_obstacles(self._obs_prev)
        g = self._servo_gains(q)
        self.gains = g
        m.opt.timestep = g.timestep
        for j in range(q.size):
            a = 3 * j  # the joint's position, velocity and feed-forward actuators
            m.actuator_gainprm[a, 0] = g.kp[j]
            m.actuator_biasprm[a, 1] = -g.kp[j]
            m.actuator_gainprm[a + 1, 0] = g.kd[j]
            m.actuator_biasprm[a + 1, 2] = -g.kd[j]
        mujoco.mj_forward(m, d)
        self._prev = (q.copy(), np.zeros_like(q), np.zeros_like(q))
        self._t = 0.0
        self.contact_ticks = 0
        self.tracking_error = 0.0
        self.peak_torque = np.zeros_like(q)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """See :class:`~newtonapf.control.simulate.Plant`: MuJoCo's joint state."""
        d = self.data
        return d.qpos[self.qpos_index].copy(), d.qvel[self.dof_index].copy()

    def apply(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, t: float) -> None:
        """Track the command over the tick ending at ``t`` [s] (MuJoCo's substeps).

        The servo's reference is :func:`quintic` from the last command to this one; the
        obstacles move linearly from where they were at the last tick to where the
        world has them now.
        """
        m, d = self.model, self.data
        g = self.gains
        if g is None:
            raise RuntimeError("MujocoPlant.apply before reset")
        q1, v1, a1 = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        span = max(t - self._t, 0.0)
        steps = max(int(round(span / g.timestep)), 1)
        span = steps * g.timestep
        # Substep k runs from t_k = k h: the servo compares the state there with the
        # reference there, and MuJoCo collides the obstacles where they are at t_k.
        times = np.arange(steps) * g.timestep
        p_ref, v_ref, a_ref = eval_quintic(quintic(*self._prev, q1, v1, a1, span), times)
        obs0, obs1 = self._obs_prev, self._obstacle_positions()
        w = (times / span)[:, None, None]
        obs = (1.0 - w) * obs0[None] + w * obs1[None]
        moved = self._mocap >= 0
        mids = self._mocap[moved]
        ctrl = d.ctrl.reshape(-1, 3)
        idx = self.dof_index
        contact = False
        for k in range(steps):
            d.mocap_pos[mids] = obs[k, moved]
            mujoco.mj_step1(m, d)
            # The tick is (t0, t0 + span]: its start state was the last tick's end.
            contact = contact or (k > 0 and d.ncon > 0)
            self._qdd[idx] = a_ref[k]
            mujoco.mj_mulM(m, d, self._ff, self._qdd)
            ctrl[:, 0] = p_ref[k]
            ctrl[:, 1] = v_ref[k]
            ctrl[:, 2] = self._ff[idx]
            mujoco.mj_step2(m, d)
            torque = d.qfrc_actuator[idx] + d.qfrc_gravcomp[idx]
            np.maximum(self.peak_torque, np.abs(torque), out=self.peak_torque)
        d.mocap_pos[mids] = obs1[moved]
        mujoco.mj_fwdPosition(m, d)  # the contacts at the tick's end state
        contact = contact or d.ncon > 0
        self.contact_ticks += int(contact)
        q_meas = d.qpos[self.qpos_index]
        err = float(np.max(np.abs(q1 - q_meas))) if q1.size else 0.0
        self.tracking_error = max(self.tracking_error, err)
        self._prev = (q1.copy(), v1.copy(), a1.copy())
        self._obs_prev = obs1
        self._t += span

    def summary(self) -> dict[str, float | int]:
        """The run's physics keys: ``contacts`` (ticks) and ``tracking_error`` [rad]."""
        return {"contacts": int(self.contact_ticks), "tracking_error": float(self.tracking_error)}

    # -- obstacles -----------------------------------------------------------------------

    def _obstacle_positions(self) -> np.ndarray:
        """(K, 3) the world's obstacle reference points now (NaN rows for half-spaces)."""
        return np.asarray(self.problem.world.obstacle_positions(), dtype=float).reshape(-1, 3)

    def _place_obstacles(self, ref: np.ndarray) -> None:
        """Move every mocap body to its obstacle's reference point ``ref`` (K, 3) [m]."""
        moved = self._mocap >= 0
        self.data.mocap_pos[self._mocap[moved]] = ref[moved]

    def obstacle_positions(self) -> np.ndarray:
        """(K, 3) where MuJoCo's obstacle bodies are now [m] (NaN rows for half-spaces)."""
        out = np.full((len(self.shapes), 3), np.nan)
        for i, mid in enumerate(self._mocap):
            if mid >= 0:
                out[i] = self.data.mocap_pos[mid]
        return out


def _add_fallback_capsules(spec, robot, fallbacks: tuple[Fallback, ...]) -> None:
    """Put the robot's own capsule where each unloadable collision mesh was.

    The capsule is the robot's (``robot.link_names``), in the frame of the joint that
    carries it: MuJoCo's body of that joint (the world body for the fixed base), whose
    frame is pinocchio's joint frame.
    """
    _add_link_capsules(spec, robot, [fb.geometry for fb in fallbacks])


def _add_link_capsules(spec, robot, geometries: list[str]) -> None:
    """Add the robot's capsules of these names (``robot.link_names``) as MuJoCo geoms.

    For the fallbacks of unloadable meshes and for the robot's attachments
    (:meth:`~newtonapf.kinematics.pinocchio_robot.PinocchioRobot.attach`), which the URDF
    does not have: they then collide in MuJoCo, and weigh as a link's geoms do.
    """
    if not geometries:
        return
    state = robot.state(np.zeros(robot.nq))
    bodies = {j.name: j.parent for j in spec.joints}
    for geometry in geometries:
        i = robot.link_names.index(geometry)
        jid = int(robot.link_joint[i])
        T = state.T_world_joint[jid]
        rot, org = T[:3, :3], T[:3, 3]
        a, b = ((p - org) @ rot for p in (state.seg_a[i], state.seg_b[i]))
        body = spec.worldbody if jid == 0 else bodies[robot.model.names[jid]]
        radius = max(float(robot.radii[i]), 1e-9)
        half = 0.5 * float(np.linalg.norm(b - a))
        if half > 1e-12:  # fromto would refuse a short one: the axis as a frame instead
            body.add_geom(name=geometry, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                          size=[radius, half, 0.0], pos=0.5 * (a + b), quat=_z_quat(b - a))
        else:
            body.add_geom(name=geometry, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                          size=[radius, 0.0, 0.0], pos=a)


def _z_quat(axis: np.ndarray) -> np.ndarray:
    """A geom's (4,) wxyz quaternion with its z axis along ``axis`` (3,).

    For a plane, ``axis`` is its normal (the solid is below it); for a capsule, its
    segment.
    """
    z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return _quat(np.column_stack([x, np.cross(z, x), z]))


def _add_shape(body, shape: Sphere | Capsule | Box, ref: np.ndarray, name: str):
    """One obstacle's geom in its mocap body at reference point ``ref``; returns it."""
    if isinstance(shape, Box):
        return body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
                             size=np.asarray(shape.half_extents, dtype=float),
                             pos=shape.center - ref, quat=_quat(shape.rotation))
    if isinstance(shape, Capsule) and shape.length > 0.0:
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                             size=[max(shape.radius, 1e-9), 0.0, 0.0])
        geom.fromto = np.concatenate([shape.a - ref, shape.b - ref])
        return geom
    center = shape.center if isinstance(shape, Sphere) else shape.a
    return body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE,
                         size=[max(shape.radius, 1e-9), 0.0, 0.0], pos=center - ref)
