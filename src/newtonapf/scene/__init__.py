"""Scene files: a robot, obstacles, a goal, fields and solver settings in one TOML table.

>>> from newtonapf.scene import load_scene
>>> from newtonapf import solve
>>> scene = load_scene("scenes/paper_test2.toml")  # doctest: +SKIP
>>> result = solve(scene.problem, scene.q0, scene.settings)  # doctest: +SKIP
"""

from newtonapf.scene.build import (
    OBSTACLE_TYPES,
    ROBOT_TYPES,
    BuiltObstacles,
    BuiltRobot,
    Scene,
    register_obstacle_type,
    register_robot_type,
    scene_from_dict,
)
from newtonapf.scene.load import load_scene, read_toml

__all__ = [
    "OBSTACLE_TYPES",
    "ROBOT_TYPES",
    "BuiltObstacles",
    "BuiltRobot",
    "Scene",
    "load_scene",
    "read_toml",
    "register_obstacle_type",
    "register_robot_type",
    "scene_from_dict",
]
