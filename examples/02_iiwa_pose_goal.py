"""Move a KUKA iiwa 14 to a full pose goal between two spheres, built in code.

The same engine as the planar example: only the kinematics (pinocchio, from the
shipped URDF) and the goal (a position plus a wxyz quaternion) differ. Needs the
``spatial`` extra: ``pip install '.[spatial]'``.

Run: ``python examples/02_iiwa_pose_goal.py``
"""

import numpy as np

from newtonapf import Problem, SolverSettings, solve
from newtonapf.defaults import default_k_rep
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    OrientationAttraction,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.robots import load_robot

robot = load_robot("iiwa14")  # goal frame: the flange, iiwa_link_ee
q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0])  # [rad]
spheres = Spheres(centers=[(0.35, 0.3, 0.7), (0.35, -0.3, 0.7)], radii=[0.06, 0.06])  # [m]
rho0, rho1 = 0.03, 0.13  # [m]
fields = [
    ObstacleRepulsion(Barrier(rho0, rho1, default_k_rep(1.0, rho0, rho1))),
    SelfCollisionRepulsion(Barrier(0.01, 0.05, default_k_rep(1.0, 0.01, 0.05))),
    JointLimitRepulsion(
        Barrier(0.0, 0.15, default_k_rep(1.0, 0.0, 0.15)), robot.lower, robot.upper
    ),
]
# Flange at (0.5, 0.0, 0.6) pointing down: 180 deg about x, as a (w, x, y, z) quaternion.
orientation = OrientationAttraction(goal=np.array([0.0, 1.0, 0.0, 0.0]), k_ori=0.25)
problem = Problem(
    robot,
    World(robot, [spheres]),
    PositionAttraction(goal=np.array([0.5, 0.0, 0.6])),
    fields,
    rho0=rho0,
    self_rho0=0.01,
    goal_fields=(orientation,),
)
result = solve(problem, q0, SolverSettings(tolerance=0.01, orientation_tolerance=0.02))
print(f"{result.reason} after {result.iterations} iterations: "
      f"{result.final_error * 1000:.1f} mm, {np.degrees(result.orientation_error[-1]):.2f} deg "
      f"from the goal; closest approach {result.clearance_links.min() * 1000:.1f} mm beyond rho0; "
      f"joint margin {result.joint_margin.min():.3f} rad")
