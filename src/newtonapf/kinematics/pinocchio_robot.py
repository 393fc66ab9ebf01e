"""Spatial robots on pinocchio: capsule links from a collision model.

A :class:`PinocchioRobot` wraps a pinocchio ``Model`` (revolute and fixed joints) and a
collision ``GeometryModel``. Every collision geometry becomes one link capsule, rigidly
attached to the geometry's parent joint:

- a cylinder of length ``l`` and radius ``r`` is read as the capsule whose segment is the
  cylinder's axis (length ``l``) and whose radius is ``r``, so it reaches ``r`` beyond
  each end of the cylinder (the convention of the shipped URDFs);
- a capsule is itself; a sphere is a capsule of zero length;
- a box, mesh or convex body is covered by a fitted capsule that encloses all of its
  vertices (axis along their principal direction). It is conservative, not tight.

An attachment (:meth:`PinocchioRobot.attach`, :mod:`newtonapf.kinematics.attachments`)
is one more capsule, on the parent joint of its frame, read the same way.

Frames. ``T_world_joint`` are pinocchio's ``data.oMi``; joint Jacobians are taken in
``LOCAL_WORLD_ALIGNED`` (origin at the joint, axes of the world). Every point Jacobian
is one of those shifted to the point, ``J_p = J_v - skew(p - o_j) J_w``.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Sequence

import numpy as np

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.kinematics.attachments import KEY as ATTACH
from newtonapf.kinematics.attachments import Attachment, Shape, check_pose, check_shape
from newtonapf.kinematics.base import Robot, RobotState
from newtonapf.validation import check_limit_order

try:  # pinocchio is the optional ``spatial`` extra.
    import coal
    import pinocchio as pin
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "newtonapf spatial robots need pinocchio and coal: pip install 'newtonapf[spatial]'"
    ) from exc

REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_BIG = 1e300  # pinocchio's "no limit" is +-max(double)


# -skew(r) = sum_k r_k (-skew(e_k)), so one matrix product builds -skew(r) for many r.
_NEG_SKEW = np.stack([-np.cross(np.eye(3)[k], np.eye(3)).T for k in range(3)]).reshape(3, 9)


def _cross_cols(w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Columns ``w[m, :, k] x r[m]``: (m, 3, n) x (m, 3) -> (m, 3, n), as ``-skew(r) w``."""
    return np.matmul((r @ _NEG_SKEW).reshape(-1, 3, 3), w)


def _fit_capsule(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule enclosing points ``v`` (n, 3): (start, end, radius).

    The axis is the principal direction of the points through their centroid; the
    radius is the largest distance from that line, and the segment is the shortest one
    along the line whose capsule still holds every point.
    """
    c = v.mean(axis=0)
    d = v - c
    if not np.any(d):
        return c.copy(), c.copy(), 0.0
    u = np.linalg.svd(d, full_matrices=False)[2][0]
    t = d @ u
    off = d - t[:, None] * u
    rad = np.sqrt(np.einsum("nd,nd->n", off, off))
    r = float(rad.max())
    s = np.sqrt(np.maximum(r * r - rad * rad, 0.0))
    hi = float(np.max(t - s))
    lo = float(np.min(t + s))
    lo, hi = min(lo, hi), max(lo, hi)
    # A hair of slack against rounding: the cover must never be smaller than the body.
    r += 1e-9 * max(1.0, r)
    return c + lo * u, c + hi * u, r


def _box_vertices(half: np.ndarray) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return signs * half[None, :]


def _capsule_of(go) -> tuple[np.ndarray, np.ndarray, float]:
    """(start, end, radius) of a geometry object's capsule, in its parent joint's frame."""
    g = go.geometry
    rot = np.asarray(go.placement.rotation)
    tr = np.asarray(go.placement.translation)
    if isinstance(g, (coal.Cylinder, coal.Capsule)):
        axis = rot[:, 2] * float(g.halfLength)
        return tr - axis, tr + axis, float(g.radius)
    if isinstance(g, coal.Sphere):
        return tr.copy(), tr.copy(), float(g.radius)
    if isinstance(g, coal.Box):
        local = _box_vertices(np.asarray(g.halfSide, dtype=float))
    elif isinstance(g, coal.Convex):
        local = np.asarray(g.points(), dtype=float)
    elif isinstance(g, coal.BVHModelBase):
        local = np.asarray(g.vertices(), dtype=float)
    else:
        raise InputError(
            "robot.collision",
            f"geometry {go.name!r} is a {type(g).__name__}; supported: cylinder, capsule, "
            "sphere, box, mesh, convex",
        )
    if local.shape[0] == 0:
        raise InputError("robot.collision", f"geometry {go.name!r} has no vertices")
    return _fit_capsule(local @ rot.T + tr)


@contextlib.contextmanager
def _stderr_to(path: str):
    """Send the process's C-level stderr to ``path`` (urdfdom reports causes there)."""
    fd = os.dup(2)
    try:
        with open(path, "w") as sink:
            os.dup2(sink.fileno(), 2)
        yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


def _parse_urdf(path: str, package_dirs: Sequence[str]):
    """(model, collision model) of a URDF file; InputError("robot.urdf", ...) otherwise."""
    if not os.path.isfile(path):
        raise InputError("robot.urdf", f"file not found: {path}")
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "stderr")
        try:
            with _stderr_to(log):
                model = pin.buildModelFromUrdf(path)
        except (ValueError, RuntimeError) as exc:
            with open(log) as fh:
                lines = [ln.strip() for ln in fh if ln.strip()]
            cause = next((ln for ln in lines if "rror" in ln), lines[0] if lines else str(exc))
            cause = cause.replace("Error:", "").strip().rstrip(".")
            raise InputError("robot.urdf", f"{path} is not a valid URDF model ({cause})") from exc
    try:
        gmodel = pin.buildGeomFromUrdf(model, path, pin.COLLISION, package_dirs=list(package_dirs))
    except (ValueError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError("robot.urdf", f"{path}: collision geometry: {first}") from exc
    return model, gmodel


def _joint_kind(shortname: str) -> str:
    """A reader's name for a pinocchio joint type, e.g. ``JointModelPZ`` -> prismatic."""
    for prefix, name in (
        ("JointModelRUB", "continuous (unbounded revolute)"),
        ("JointModelP", "prismatic"),
        ("JointModelFreeFlyer", "floating"),
        ("JointModelPlanar", "planar"),
        ("JointModelSpherical", "spherical"),
    ):
        if shortname.startswith(prefix):
            return f"{name} ({shortname})"
    return shortname


def _unlimited(x: np.ndarray, sign: float) -> np.ndarray:
    x = np.array(x, dtype=float)
    x[np.abs(x) >= _BIG] = sign * np.inf
    return x


class PinocchioState(RobotState):
    """A :class:`PinocchioRobot` at one configuration.

    Forward kinematics runs once, here; joint Jacobians run on first use and are kept.

    Attributes:
        q: (nq,) configuration [rad], read-only.
        seg_a: (L, 3) world start point of each capsule axis [m].
        seg_b: (L, 3) world end point of each capsule axis [m].
        p_world_ee: (3,) world position of the goal frame [m].
        R_world_ee: (3, 3) world orientation of the goal frame.
        T_world_joint: (njoints, 4, 4) world pose of every pinocchio joint (0 = universe).
    """

    def __init__(self, robot: PinocchioRobot, q: np.ndarray) -> None:
        q = np.array(q, dtype=float)
        if q.shape != (robot.nq,):
            raise InputError("robot.q", f"has shape {q.shape}, expected ({robot.nq},)")
        q.setflags(write=False)
        self.q = q
        self._robot = robot
        model, data = robot.model, robot._data
        pin.forwardKinematics(model, data, q)
        t = np.array([m.homogeneous for m in data.oMi])
        t.setflags(write=False)
        self.T_world_joint = t
        tl = t[robot.link_joint]
        rot, org = tl[:, :3, :3], tl[:, :3, 3]
        self.seg_a = np.matmul(rot, robot._a_local[:, :, None])[:, :, 0] + org
        self.seg_b = np.matmul(rot, robot._b_local[:, :, None])[:, :, 0] + org
        for a in (self.seg_a, self.seg_b):
            a.setflags(write=False)
        tee = pin.updateFramePlacement(model, data, robot.ee_frame_id).homogeneous
        self.p_world_ee = tee[:3, 3].copy()
        self.R_world_ee = tee[:3, :3].copy()
        self._jac: np.ndarray | None = None
        self._frame_jac: np.ndarray | None = None

    # -- pinocchio Jacobians -------------------------------------------------------
    def joint_jacobians(self) -> np.ndarray:
        """(njoints, 6, nq) LOCAL_WORLD_ALIGNED Jacobian of every joint (rows v, w).

        Entry 0 (the universe) is zero. Computed once per state.
        """
        if self._jac is None:
            robot = self._robot
            model, data = robot.model, robot._data
            # computeJointJacobians re-runs forward kinematics at self.q, so a Data shared
            # with newer states is never stale here.
            pin.computeJointJacobians(model, data, self.q)
            jac = np.zeros((model.njoints, 6, model.nv))
            for j in range(1, model.njoints):
                jac[j] = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)
            jac.setflags(write=False)
            self._jac = jac
        return self._jac

    def joint_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """((nq, 3), (nq, 3)) world axis ``w_k`` and origin ``o_k`` of each joint coordinate."""
        robot = self._robot
        jac = self.joint_jacobians()
        idx = robot._v_joint  # joint id of every velocity index
        w = jac[idx, 3:, np.arange(robot.nq)]
        o = self.T_world_joint[idx, :3, 3]
        return w, o

    def _point_jacobians_on_joints(self, joints: np.ndarray, points: np.ndarray) -> np.ndarray:
        jac = self.joint_jacobians()[joints]  # (m, 6, nq)
        r = points - self.T_world_joint[joints, :3, 3]
        # J_p = J_v - skew(r) J_w = J_v + J_w x r, column by column.
        return jac[:, :3] + _cross_cols(jac[:, 3:], r)

    def _curvature_on_joints(
        self, joints: np.ndarray, points: np.ndarray, forces: np.ndarray
    ) -> np.ndarray:
        robot = self._robot
        nq = robot.nq
        if joints.size == 0:
            return np.zeros((nq, nq))
        jp = self._point_jacobians_on_joints(joints, points)  # columns w_b x (p - o_b)
        w, _ = self.joint_axes()
        # D[m, :, a] = f_m x w_a = skew(f_m) w_a on the point's support, so that
        # M[a, b] = sum_m D[m, :, a] . jp[m, :, b] = f.(w_a x (w_b x r_b)).
        d = np.matmul(-(forces @ _NEG_SKEW).reshape(-1, 3, 3), w.T)
        d *= robot._support[joints][:, None, :]
        m = d.reshape(-1, nq).T @ jp.reshape(-1, nq)
        # d2p/dq_k dq_l = w_min x (w_max x (p - o_max)): keep a <= b and mirror.
        return m * robot._triu + (m * robot._striu).T

    # -- RobotState ----------------------------------------------------------------
    def point_jacobians(self, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """See :meth:`RobotState.point_jacobians`.

        Args:
            links: (m,) capsule index of each point.
            points: (m, 3) world positions [m].

        Returns:
            (m, 3, nq) position Jacobians [m/rad].
        """
        links = np.asarray(links, dtype=int)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return self._point_jacobians_on_joints(self._robot.link_joint[links], points)

    def point_curvature(
        self, links: np.ndarray, points: np.ndarray, forces: np.ndarray
    ) -> np.ndarray:
        """See :meth:`RobotState.point_curvature`.

        For revolute joints ``k <= l`` both supporting a point ``p`` (chain order),
        ``d2p / dq_k dq_l = w_k x (w_l x (p - o_l))``: joint k turns the lever
        ``w_l x (p - o_l)`` of joint l rigidly (for k = l as well).
        """
        links = np.asarray(links, dtype=int)
        return self._curvature_on_joints(
            self._robot.link_joint[links],
            np.asarray(points, dtype=float).reshape(-1, 3),
            np.asarray(forces, dtype=float).reshape(-1, 3),
        )

    def _ee_frame_jacobian(self) -> np.ndarray:
        if self._frame_jac is None:
            joint = self._robot.ee_joint
            jac = self.joint_jacobians()[joint]
            r = self.p_world_ee - self.T_world_joint[joint, :3, 3]
            out = np.empty((6, self._robot.nq))
            out[:3] = jac[:3] + _cross_cols(jac[None, 3:], r[None])[0]
            out[3:] = jac[3:]
            out.setflags(write=False)
            self._frame_jac = out
        return self._frame_jac

    def ee_jacobian(self) -> np.ndarray:
        """(3, nq) position Jacobian of the goal frame origin [m/rad]."""
        return self._ee_frame_jacobian()[:3].copy()

    def ee_angular_jacobian(self) -> np.ndarray:
        """(3, nq) world angular-velocity Jacobian of the goal frame [1]."""
        return self._ee_frame_jacobian()[3:].copy()

    def ee_curvature(self, force: np.ndarray) -> np.ndarray:
        """(nq, nq) ``force . d2 p_ee / dq2`` for a (3,) gradient at the goal frame."""
        return self._curvature_on_joints(
            np.array([self._robot.ee_joint]), self.p_world_ee[None], np.asarray(force)[None]
        )


class PinocchioRobot(Robot):
    """A spatial robot: a pinocchio model with one capsule per collision geometry.

    Tools and held objects that the URDF does not have are added by :meth:`attach`:
    one more capsule each, after the geometries'.

    Args:
        model: pinocchio ``Model`` whose joints are all revolute (fixed joints are frames).
        collision_model: pinocchio ``GeometryModel`` of the collision geometries.
        ee_frame: Name of the goal frame (a BODY or OP_FRAME frame). None: the last such
            frame of the model.
        allowed_pairs: Pairs of names (a geometry name such as ``"panda_link2_0"`` or a
            link name such as ``"panda_link2"``, meaning all its capsules) that may touch:
            left out of :attr:`self_pairs`. An attachment's name counts as a link name.
        name: Name used in messages.
        attached: Attachments (:meth:`attach`), their capsules after the geometries'.

    Attributes:
        nq: Number of joints.
        dim: 3.
        radii: (L,) capsule radii [m].
        lower: (nq,) lower joint limits [rad] (-inf for none).
        upper: (nq,) upper joint limits [rad] (+inf for none).
        velocity_limit: (nq,) joint speed limits [rad/s] (+inf for none).
        self_pairs: (P, 2) capsule pairs checked for self-collision: all pairs except
            capsules on the same joint or on a parent/child joint pair, minus
            ``allowed_pairs``.
        link_names: (L,) geometry name of each capsule (an attachment's name for its).
        link_frames: (L,) URDF link name of each capsule (an attachment's own name for
            its: a pattern on the link it is attached to does not match it).
        link_joint: (L,) pinocchio joint id carrying each capsule (0 = fixed base).
        ee_frame: Name of the goal frame.
        frame_names: Names valid as ``ee_frame`` (and as an attachment's frame).
        attached: The attachments (:meth:`attach`), their capsules last in link order.

    Raises:
        InputError: On a joint that is not revolute or fixed, on a robot without
            collision geometry, or on a geometry that cannot be covered by a capsule.
        UnknownNameError: On an unknown ``ee_frame`` or name in ``allowed_pairs``.
    """

    dim = 3

    urdf_path: str | None = None
    """The URDF file the robot was read from (for its visual meshes); None when built
    in code."""

    package_dirs: tuple[str, ...] = ()
    """Folders of the URDF's ``package://`` paths, as given to :meth:`from_urdf`."""

    def __init__(
        self,
        model,
        collision_model,
        ee_frame: str | None = None,
        allowed_pairs: Iterable[tuple[str, str]] = (),
        name: str = "robot",
        attached: Iterable[Attachment] = (),
    ) -> None:
        self.name = name
        for j in range(1, model.njoints):
            kind = model.joints[j].shortname()
            if kind not in REVOLUTE:
                raise InputError(
                    "robot.joints",
                    f"joint {model.names[j]!r} is {_joint_kind(kind)}; only revolute (and "
                    "fixed) joints are supported",
                )
        if model.nq != model.nv:  # pragma: no cover - implied by the check above
            raise InputError("robot.joints", "nq != nv: only revolute joints are supported")
        if collision_model.ngeoms == 0:
            raise InputError("robot.collision", f"{name} has no collision geometry")
        self.model = model
        self.collision_model = collision_model
        self._data = model.createData()
        self.nq = int(model.nq)
        self.lower = _unlimited(model.lowerPositionLimit, -1.0)
        self.upper = _unlimited(model.upperPositionLimit, 1.0)
        self.velocity_limit = _unlimited(model.velocityLimit, 1.0)
        check_limit_order(self.lower, self.upper, "robot.limits")

        # Joint id of each velocity index, and which joints support which joint.
        v_joint = np.zeros(self.nq, dtype=int)
        for j in range(1, model.njoints):
            v_joint[model.joints[j].idx_v] = j
        self._v_joint = v_joint
        support = np.zeros((model.njoints, self.nq), dtype=bool)
        for j in range(1, model.njoints):
            for k in model.supports[j]:
                if k > 0:
                    support[j, model.joints[k].idx_v] = True
        self._support = support

        self.frame_names = tuple(
            f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
        )
        if ee_frame is None:
            ee_frame = self.frame_names[-1]
        if ee_frame not in self.frame_names:
            raise UnknownNameError("robot.ee_frame", ee_frame, self.frame_names)
        self.ee_frame = ee_frame
        self.ee_frame_id = self._frame_id(ee_frame)
        self.ee_joint = int(model.frames[self.ee_frame_id].parentJoint)

        self._triu = np.triu(np.ones((self.nq, self.nq)))
        self._striu = np.triu(np.ones((self.nq, self.nq)), 1)
        after = support[v_joint].T.astype(float)
        np.fill_diagonal(after, 0.0)
        self._after = after  # (nq, nq) joint m comes after joint k on a chain
        self._allowed_pairs = tuple(tuple(p) for p in allowed_pairs)
        self._attached: tuple[Attachment, ...] = ()
        for att in attached:  # each checked as attach() checks it
            self._attached = (*self._attached, self._checked(att))
        self._build_links()

    def _frame_id(self, name: str) -> int:
        """Index of the body or operational frame ``name`` (one of :attr:`frame_names`)."""
        kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
        return next(i for i, f in enumerate(self.model.frames) if f.name == name
                    and f.type in kinds)

    def _build_links(self) -> None:
        """The link tables: one capsule per collision geometry, then per attachment."""
        model = self.model
        geoms = list(self.collision_model.geometryObjects)
        caps = [_capsule_of(go) for go in geoms]
        joints = [int(go.parentJoint) for go in geoms]
        names = [go.name for go in geoms]
        frames = [model.frames[go.parentFrame].name for go in geoms]
        for att in self._attached:
            frame = model.frames[self._frame_id(att.frame)]
            t = np.asarray(frame.placement.homogeneous)  # T_joint_frame
            a, b, r = att.capsule()  # in the frame
            caps.append((t[:3, :3] @ a + t[:3, 3], t[:3, :3] @ b + t[:3, 3], r))
            joints.append(int(frame.parentJoint))
            names.append(att.name)
            frames.append(att.name)  # its own link: a glob on the frame's link misses it
        self._a_local = np.array([c[0] for c in caps], dtype=float).reshape(-1, 3)
        self._b_local = np.array([c[1] for c in caps], dtype=float).reshape(-1, 3)
        self.radii = np.array([c[2] for c in caps], dtype=float)
        self.link_joint = np.array(joints, dtype=int)
        self.link_names = tuple(names)
        self.link_frames = tuple(frames)
        self.self_pairs = self._pairs(self._allowed_pairs)
        self._reach = self._reach_table()
        # (nq, L) joint k moves capsule i.
        self._link_support = self._support[self.link_joint].T.astype(float)

    # -- attachments ---------------------------------------------------------------
    @property
    def attached(self) -> tuple[Attachment, ...]:
        """The attachments, in order; their capsules follow the URDF's in link order."""
        return self._attached

    def _checked(self, att: Attachment) -> Attachment:
        if not isinstance(att, Attachment):
            raise InputError("robot.attached", f"must be Attachment records, got "
                             f"{type(att).__name__}")
        return self._attachment(att.frame, att.shape, att.T_frame_object, att.name)

    def _attachment(self, frame: str, shape: Shape, pose, name: str | None) -> Attachment:
        if not isinstance(frame, str) or frame not in self.frame_names:
            raise UnknownNameError(f"{ATTACH}.frame", str(frame), self.frame_names)
        shape = check_shape(shape)
        t = check_pose(pose)
        taken = {go.name for go in self.collision_model.geometryObjects}
        taken |= {self.model.frames[go.parentFrame].name
                  for go in self.collision_model.geometryObjects}
        taken |= {a.name for a in self._attached}
        if name is None:
            k = len(self._attached)
            while f"attached_{k}" in taken:
                k += 1
            name = f"attached_{k}"
        if not isinstance(name, str) or not name:
            raise InputError(f"{ATTACH}.name", f"must be a non-empty string, got {name!r}")
        if name in taken:
            raise InputError(f"{ATTACH}.name", f"{name!r} is already a link or capsule name "
                             "of the robot; names must be unique")
        return Attachment(name, frame, shape, t)

    def attach(self, frame: str, shape: Shape, pose=None, name: str | None = None) -> str:
        """Add a tool or a held object: one more link capsule, rigid with ``frame``.

        The capsule rides on the frame's parent joint, at the frame's placement composed
        with ``pose``. It takes part in obstacle pairs and in self pairs, except with the
        capsules on its own joint and on the parent and child joints (as every capsule),
        and those of :attr:`allowed_pairs` that name it. A sphere or capsule is exact; a
        box is covered conservatively by an enclosing capsule, as the URDF boxes are (see
        :mod:`newtonapf.kinematics.attachments`).

        Attach before building a :class:`~newtonapf.geometry.proximity.World` on the
        robot: the world, its problem, the compiled kernels and a Controller's fused tick
        copy the link tables. On a robot already in a world this raises; take a
        :meth:`copy`, attach to it and build the world (and Controller) again.

        Args:
            frame: A body or operational frame (one of :attr:`frame_names`).
            shape: A :class:`~newtonapf.geometry.shapes.Sphere`, ``Capsule`` or ``Box``,
                its coordinates in the object frame [m]; radius > 0, sides > 0.
            pose: (4, 4) ``T_frame_object`` (or a ``pinocchio.SE3``); None: identity.
            name: Its name (unique among link and capsule names); None: ``attached_k``.

        Returns:
            The attachment's name.

        Raises:
            UnknownNameError: ``Robot.attach.frame`` for an unknown frame (lists them).
            InputError: On a shape, pose or name that is invalid (one line naming it),
                or when the robot is already in a world.
        """
        self._check_unlocked("attach")
        att = self._attachment(frame, shape, pose, name)
        self._attached = (*self._attached, att)
        try:
            self._build_links()
        except Exception:
            self._attached = self._attached[:-1]
            self._build_links()
            raise
        return att.name

    def detach(self, name: str) -> None:
        """Remove the attachment ``name``; the same rule as :meth:`attach` holds.

        Raises:
            UnknownNameError: ``Robot.detach.name`` for a name no attachment has.
            InputError: When the robot is already in a world, or when
                :attr:`allowed_pairs` names the attachment.
        """
        self._check_unlocked("detach")
        names = [a.name for a in self._attached]
        if name not in names:
            raise UnknownNameError("Robot.detach.name", str(name), names)
        keep = self._attached
        self._attached = tuple(a for a in keep if a.name != name)
        try:
            self._build_links()
        except Exception:
            self._attached = keep
            self._build_links()
            raise

    @property
    def allowed_pairs(self) -> tuple[tuple[str, str], ...]:
        """The allowed self-collision pairs, as given (names)."""
        return self._allowed_pairs

    def copy(self) -> PinocchioRobot:
        """The same robot (model, goal frame, allowed pairs, attachments), in no world."""
        out = PinocchioRobot(self.model, self.collision_model, self.ee_frame,
                             self._allowed_pairs, self.name, self._attached)
        for attr in ("urdf_path", "package_dirs", "locked_joints"):
            if attr in self.__dict__:
                setattr(out, attr, getattr(self, attr))
        return out

    # -- construction helpers ------------------------------------------------------
    def _pairs(self, allowed: Iterable[tuple[str, str]]) -> np.ndarray:
        parents = list(self.model.parents)
        lj = self.link_joint
        n = lj.size
        names = {}
        for i, (g, f) in enumerate(zip(self.link_names, self.link_frames, strict=True)):
            names.setdefault(g, set()).add(i)
            names.setdefault(f, set()).add(i)
        skip = set()
        for pair in allowed:
            if len(pair) != 2:
                raise InputError("robot.allowed_pairs", f"each entry must be 2 names, got {pair!r}")
            sets = []
            for nm in pair:
                if nm not in names:
                    raise UnknownNameError("robot.allowed_pairs", nm, names)
                sets.append(names[nm])
            for a in sets[0]:
                for b in sets[1]:
                    skip.add((min(a, b), max(a, b)))
        out = []
        for a in range(n):
            for b in range(a + 1, n):
                ja, jb = lj[a], lj[b]
                if ja == jb or parents[ja] == jb or parents[jb] == ja or (a, b) in skip:
                    continue
                out.append((a, b))
        return np.array(out, dtype=int).reshape(-1, 2)

    def _reach_table(self) -> np.ndarray:
        """(nq, L) bound on the distance from joint k's origin to any point of capsule i.

        The origin of joint m sits ``|t_m|`` from its parent's (``t_m`` the translation of
        its joint placement) whatever the configuration, so a point of capsule i is at
        most ``sum |t_m| + max(|a_i|, |b_i|)`` from joint k's origin, summing over the
        joints m after k on the chain to capsule i's joint.
        """
        model = self.model
        step = np.array([np.linalg.norm(p.translation) for p in model.jointPlacements])
        tip = np.maximum(
            np.linalg.norm(self._a_local, axis=1), np.linalg.norm(self._b_local, axis=1)
        )
        table = np.zeros((self.nq, self.n_links))
        for i, j in enumerate(self.link_joint):
            chain = [k for k in model.supports[int(j)] if k > 0]  # root ... j
            for pos, k in enumerate(chain):
                table[model.joints[k].idx_v, i] = step[chain[pos + 1 :]].sum() + tip[i]
        return table

    # -- Robot ---------------------------------------------------------------------
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        package_dirs: Sequence[str] = (),
        ee_frame: str | None = None,
        allowed_pairs: Iterable[tuple[str, str]] = (),
    ) -> PinocchioRobot:
        """Load a URDF file; its collision elements become the capsules.

        Args:
            path: URDF file.
            package_dirs: Folders holding the packages of ``package://`` mesh paths.
            ee_frame: Goal frame name; None for the last link.
            allowed_pairs: See :class:`PinocchioRobot`.

        Raises:
            InputError: ``robot.urdf`` on a missing or malformed file or a mesh that
                cannot be found.
        """
        path = os.fspath(path)
        if isinstance(package_dirs, str):
            package_dirs = [package_dirs]
        model, gmodel = _parse_urdf(path, package_dirs)
        robot = cls(model, gmodel, ee_frame, allowed_pairs, name=model.name or path)
        robot.urdf_path = os.path.abspath(path)
        robot.package_dirs = tuple(package_dirs)
        return robot

    def state(self, q: np.ndarray) -> PinocchioState:
        """See :meth:`Robot.state`."""
        return PinocchioState(self, q)

    def motion_bound(self, dq: np.ndarray, state: RobotState | None = None) -> np.ndarray:
        """See :meth:`Robot.motion_bound`.

        A point p moves at speed ``|sum_k dq_k w_k x (p - o_k)| <= sum_k |dq_k| d_k(p)``
        along the path, ``d_k(p)`` its distance from joint k's axis. Without a state,
        :meth:`_reach_table` bounds ``d_k <= |p - o_k|`` for every configuration. With the
        start state, ``d_k`` is at most its value there (largest at one of the capsule's
        ends) plus what the joints after k can add along the path,
        ``B_ki = sum_(m after k) |dq_m| R_mi``: joint k turns p about its own axis, and the
        joints before it move p and the axis rigidly together. The smaller bound is
        returned.
        """
        a = np.abs(np.asarray(dq, dtype=float))
        loose = a @ self._reach
        if state is None:
            return loose
        w, o = state.joint_axes()  # (nq, 3) each

        def axis_distance(p):  # (nq, L): |(p - o_k) x w_k|
            r = p[None, :, :] - o[:, None, :]
            along = np.einsum("kld,kd->kl", r, w)
            return np.sqrt(np.maximum(np.einsum("kld,kld->kl", r, r) - along * along, 0.0))

        d = np.maximum(axis_distance(state.seg_a), axis_distance(state.seg_b))
        grow = (self._after * a[None, :]) @ self._reach  # (nq, L) B_ki
        tight = a @ ((d + grow) * self._link_support)
        return np.minimum(loose, tight)

    def reach_bound(self) -> tuple[np.ndarray, float]:
        """See :meth:`Robot.reach_bound`, from the kinematic tree.

        The first joint on the goal frame's chain turns about an axis through its origin,
        which therefore never moves; every later joint origin is ``|t_m|`` from its
        parent's (``t_m`` the translation of its placement) and the goal frame is
        ``|t_frame|`` from its joint's. The ball is centred on that first origin with the
        sum of those lengths as radius. A goal frame on the fixed base is a ball of
        radius 0 at the frame.
        """
        model = self.model
        frame = model.frames[self.ee_frame_id]
        t_frame = np.asarray(frame.placement.translation, dtype=float)
        chain = [int(k) for k in model.supports[self.ee_joint] if k > 0]
        if not chain:
            return t_frame.copy(), 0.0
        # A support chain starts at a child of the universe: its placement is in the world.
        center = np.asarray(model.jointPlacements[chain[0]].translation, dtype=float)
        radius = sum(
            float(np.linalg.norm(model.jointPlacements[k].translation)) for k in chain[1:]
        )
        return center.copy(), radius + float(np.linalg.norm(t_frame))

    def ee_links(self) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`Robot.ee_links`: the capsules on the goal frame's joint."""
        links = np.nonzero(self.link_joint == self.ee_joint)[0]
        p = np.asarray(self.model.frames[self.ee_frame_id].placement.translation, dtype=float)
        offsets = np.empty(links.size)
        for k, i in enumerate(links):
            a, b = self._a_local[i], self._b_local[i]
            ab = b - a
            den = float(ab @ ab)
            t = 0.0 if den <= 1e-30 else min(max(float((p - a) @ ab) / den, 0.0), 1.0)
            offsets[k] = float(np.linalg.norm(p - (a + t * ab)))
        return links, offsets

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """(nq,) uniform configuration at least ``margin`` [rad] inside the limits.

        Unlimited joints are drawn in [-pi, pi].
        """
        lo = np.where(np.isfinite(self.lower), self.lower + margin, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper - margin, np.pi)
        return rng.uniform(lo, hi)

    def middle(self) -> np.ndarray:
        """(nq,) the middle of the joint ranges (0 for unlimited joints) [rad]."""
        lo = np.where(np.isfinite(self.lower), self.lower, 0.0)
        hi = np.where(np.isfinite(self.upper), self.upper, 0.0)
        return 0.5 * (lo + hi)
