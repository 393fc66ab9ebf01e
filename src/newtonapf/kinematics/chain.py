"""A generated hyper-redundant spatial chain, built directly as a pinocchio model."""

from __future__ import annotations

import numpy as np

from newtonapf.errors import InputError
from newtonapf.kinematics.base import check_link_count
from newtonapf.kinematics.pinocchio_robot import PinocchioRobot, coal, pin
from newtonapf.validation import array, real


def spatial_chain(
    n_links: int,
    link_length: float = 0.1,
    link_radius: float = 0.02,
    base: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
    R_world_base: np.ndarray | None = None,
    joint_limit: float | None = None,
    velocity_limit: float = np.inf,
) -> PinocchioRobot:
    """A serial chain of N revolute joints about alternating axes y, z, y, z, ...

    Every link extends ``link_length`` along its local x axis, so at q = 0 the chain is
    straight along the base's x axis and every joint bends it (pitch, yaw, pitch, ...).
    Link i is the capsule from joint i to joint i + 1. The goal frame ``tip`` is at the
    end of the last link.

    Args:
        n_links: Number of links N = number of joints, >= 2.
        link_length: Length of every link [m], > 0.
        link_radius: Capsule radius of every link [m], >= 0 and below half the length
            (else links i and i + 2 would touch when straight).
        base: (3,) world position of joint 1 [m].
        R_world_base: (3, 3) world orientation of the base; identity when None.
        joint_limit: Symmetric limit ``|q_i| <= joint_limit`` [rad]; None for none.
        velocity_limit: Joint speed limit [rad/s].

    Raises:
        InputError: On any invalid argument.
    """
    n_links = check_link_count(n_links)
    link_length = real(link_length, "robot.link_length", "m", gt=0)
    link_radius = real(link_radius, "robot.link_radius", "m", ge=0)
    if not link_radius < 0.5 * link_length:
        raise InputError(
            "robot.link_radius",
            f"must be below link_length / 2 = {0.5 * link_length:g} [m], got {link_radius:g}",
        )
    base = array(base, "robot.base", "m", shape=(3,))
    rot = np.eye(3) if R_world_base is None else array(
        R_world_base, "robot.R_world_base", shape=(3, 3)
    )
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or (np.linalg.det(rot) < 0):
        raise InputError("robot.R_world_base", "must be a 3x3 rotation matrix")
    if joint_limit is not None:
        joint_limit = real(joint_limit, "robot.joint_limit", "rad", gt=0)
    velocity_limit = real(velocity_limit, "robot.velocity_limit", "rad/s", gt=0, finite=False)

    lim = np.inf if joint_limit is None else float(joint_limit)
    big = np.finfo(float).max
    lo = np.array([-big if np.isinf(lim) else -lim])
    hi = np.array([big if np.isinf(lim) else lim])
    vel = np.array([big if np.isinf(velocity_limit) else float(velocity_limit)])
    effort = np.array([big])

    model = pin.Model()
    model.name = f"spatial_chain_{n_links}"
    gmodel = pin.GeometryModel()
    step = pin.SE3(np.eye(3), np.array([link_length, 0.0, 0.0]))
    half = pin.SE3(pin.utils.rotate("y", np.pi / 2), np.array([0.5 * link_length, 0.0, 0.0]))
    parent = 0
    placement = pin.SE3(rot, base)
    for i in range(n_links):
        joint_model = pin.JointModelRY() if i % 2 == 0 else pin.JointModelRZ()
        jid = model.addJoint(parent, joint_model, placement, f"joint_{i + 1}", effort, vel, lo, hi)
        model.addJointFrame(jid)
        fid = model.addBodyFrame(f"link_{i + 1}", jid, pin.SE3.Identity(), -1)
        # coal's capsule axis is its local z: turn it onto the link's x axis.
        gmodel.addGeometryObject(
            pin.GeometryObject(
                f"link_{i + 1}_0", jid, fid, half, coal.Capsule(link_radius, link_length)
            )
        )
        parent, placement = jid, step
    model.addFrame(pin.Frame("tip", parent, step, pin.FrameType.OP_FRAME))
    return PinocchioRobot(model, gmodel, ee_frame="tip", name=model.name)
