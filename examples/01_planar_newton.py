"""Plan a 15-link planar arm to a goal among point obstacles with damped Newton.

Builds the problem in code (no scene file): the robot, the obstacles, the attraction
of eq. 5 and the repulsion of eq. 6 (in its C1 form), then runs the default
safeguarded Newton step and prints what happened.

Run: ``python examples/01_planar_newton.py``
"""

import numpy as np

from newtonapf import Problem, SolverSettings, solve
from newtonapf.defaults import default_k_rep
from newtonapf.fields import (
    Barrier,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain

robot = PlanarChain(link_lengths=0.2, n_links=15)  # [m]
obstacles = Spheres(centers=[(0.2, 0.7), (0.35, 1.0), (0.6, 0.5)], radii=0.0)  # [m]
rho0, rho1 = 0.03, 0.13  # forbidden and influence distances [m]
problem = Problem(
    robot,
    World(robot, [obstacles]),
    PositionAttraction(goal=np.array([0.4, 1.1]), k_att=1.0),
    [
        ObstacleRepulsion(Barrier(rho0, rho1, default_k_rep(1.0, rho0, rho1), "paper_c1")),
        SelfCollisionRepulsion(Barrier(0.01, 0.05, default_k_rep(1.0, 0.01, 0.05), "paper_c1")),
    ],
    rho0=rho0,
    self_rho0=0.01,
)
result = solve(problem, robot.upright(), SolverSettings(tolerance=0.02))
print(f"{result.reason} after {result.iterations} iterations, "
      f"{result.final_error * 1000:.1f} mm from the goal, "
      f"closest approach {result.clearance_links.min() * 1000:.1f} mm beyond rho0")
