"""A timed trajectory as ``plan --out`` writes it: CSV, or ROS ``JointTrajectory`` JSON.

- CSV: header ``t,q1..qN,qd1..qdN,qdd1..qddN``, one row per sample; seconds, radians,
  rad/s, rad/s^2; every number written with ``repr``, which reads back to the same float.
- ``joint_trajectory``: the fields of ROS 2 ``trajectory_msgs/msg/JointTrajectory``
  (``header``, ``joint_names``, ``points``; each point ``positions``, ``velocities``,
  ``accelerations``, ``effort`` (empty) and ``time_from_start`` as a
  ``builtin_interfaces/Duration`` ``{sec, nanosec}``), so that
  ``rosidl_runtime_py.set_message_fields(JointTrajectory(), doc)`` fills a message.
"""

from __future__ import annotations

import csv
import json
import os
from typing import Any

import numpy as np

from newtonapf.kinematics.base import Robot
from newtonapf.trajectory.retime import Trajectory

FORMATS = ("csv", "joint_trajectory")
"""What ``plan --format`` accepts."""

NANOSECONDS = 1_000_000_000


def joint_names(robot: Robot) -> list[str]:
    """The robot's joint names in ``q`` order: the URDF's, else ``joint_1 .. joint_N``."""
    model = getattr(robot, "model", None)
    if model is not None and model.nq == robot.nq:
        order = sorted(range(1, model.njoints), key=lambda j: model.joints[j].idx_q)
        return [str(model.names[j]) for j in order]
    return [f"joint_{i + 1}" for i in range(robot.nq)]


def duration_msg(t: float) -> dict[str, int]:
    """A time [s] >= 0 as ``builtin_interfaces/Duration``: ``{sec, nanosec}``, rounded to 1 ns."""
    sec, nanosec = divmod(round(float(t) * NANOSECONDS), NANOSECONDS)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def write_csv(path: str | os.PathLike[str], traj: Trajectory) -> None:
    """Write ``t,q1..qN,qd1..qdN,qdd1..qddN``, one row per sample."""
    nq = traj.q.shape[1]
    head = ["t", *(f"{p}{i + 1}" for p in ("q", "qd", "qdd") for i in range(nq))]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for k in range(traj.t.size):
            row = np.concatenate([[traj.t[k]], traj.q[k], traj.qd[k], traj.qdd[k]])
            w.writerow([repr(float(v)) for v in row])


def joint_trajectory(traj: Trajectory, names: list[str]) -> dict[str, Any]:
    """The trajectory as a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` table.

    Args:
        traj: The trajectory.
        names: (nq,) joint names, in ``q`` order (:func:`joint_names`).
    """
    if len(names) != traj.q.shape[1]:
        raise ValueError(f"{len(names)} joint names for {traj.q.shape[1]} joints")
    points = [
        {
            "positions": [float(x) for x in traj.q[k]],
            "velocities": [float(x) for x in traj.qd[k]],
            "accelerations": [float(x) for x in traj.qdd[k]],
            "effort": [],
            "time_from_start": duration_msg(traj.t[k]),
        }
        for k in range(traj.t.size)
    ]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(names),
        "points": points,
    }


def write_joint_trajectory(
    path: str | os.PathLike[str], traj: Trajectory, names: list[str]
) -> None:
    """Write :func:`joint_trajectory` as JSON."""
    doc = joint_trajectory(traj, names)
    with open(path, "w") as fh:
        json.dump(doc, fh, allow_nan=False)
        fh.write("\n")


def write_trajectory(
    path: str | os.PathLike[str], traj: Trajectory, names: list[str], fmt: str = "csv"
) -> None:
    """Write ``traj`` as ``fmt``, one of :data:`FORMATS`."""
    if fmt == "csv":
        write_csv(path, traj)
    elif fmt == "joint_trajectory":
        write_joint_trajectory(path, traj, names)
    else:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
