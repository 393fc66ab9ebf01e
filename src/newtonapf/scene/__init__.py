"""Scene files: a robot, obstacles, a goal, fields and solver settings in one TOML table.

>>> from newtonapf.scene import load_scene
>>> from newtonapf import solve
>>> scene = load_scene("scenes/paper_test2.toml")  # doctest: +SKIP
>>> result = solve(scene.problem, scene.q0, scene.settings)  # doctest: +SKIP

Robot types ``planar`` (:mod:`newtonapf.scene.build`), ``urdf`` and ``chain``
(:mod:`newtonapf.scene.spatial`, which needs the ``spatial`` extra only when such a scene
is built); docs/scenes.md lists every key.
"""

from newtonapf.scene import spatial  # noqa: F401 (registers the spatial types)
from newtonapf.scene.build import (
    OBSTACLE_TYPES,
    ROBOT_TYPES,
    BuiltGoal,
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
    "BuiltGoal",
    "BuiltObstacles",
    "BuiltRobot",
    "Scene",
    "load_scene",
    "read_toml",
    "register_obstacle_type",
    "register_robot_type",
    "scene_from_dict",
]
