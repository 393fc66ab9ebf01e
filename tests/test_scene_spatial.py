"""Spatial scenes: the shipped ones plan to their goals; every spatial key builds what it says."""

from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("coal")

from newtonapf.fields.orientation import OrientationAttraction  # noqa: E402
from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes  # noqa: E402
from newtonapf.geometry.obstacles import Spheres  # noqa: E402
from newtonapf.robots import DEFAULT_ALLOWED, HOME, load_robot  # noqa: E402
from newtonapf.scene import load_scene, read_toml, scene_from_dict  # noqa: E402
from newtonapf.solver import solve  # noqa: E402
from newtonapf.summary import summarize  # noqa: E402
from test_scene import ROOT, SCENES  # noqa: E402

SPATIAL_SCENES = ["iiwa_spheres", "panda_shelf", "iiwa_pose", "chain20_spheres", "chain50_spheres"]
# chain50_spheres is planned through the command line in test_cli_spatial.py.
API_SCENES = [s for s in SPATIAL_SCENES if s != "chain50_spheres"]


def solved(name: str):
    scene = load_scene(SCENES / f"{name}.toml")
    result = solve(scene.problem, scene.q0, scene.settings)
    return scene, result


def check_plan(scene, result) -> dict[str, Any]:
    """The run reached the goal, clear of every forbidden zone, inside every joint limit."""
    problem = scene.problem
    summary = summarize(result, problem, scene.settings)
    assert result.converged and result.reason == "goal", summary
    assert result.final_error < scene.settings.tolerance
    ori = [f for f in problem.goal_fields if isinstance(f, OrientationAttraction)]
    if ori:
        angle = ori[0].angle(problem.robot.state(result.q[-1]))
        assert angle < scene.settings.orientation_tolerance
        assert summary["final_orientation_error"] == pytest.approx(angle)
    # Clearances re-measured at every iterate, obstacles and self pairs alike.
    for q in result.q:
        c = problem.evaluate(q).clearance
        assert c.pairs.size == 0 or c.pairs.min() > 0
        assert c.self_pairs.size == 0 or c.self_pairs.min() > 0
    assert summary["min_clearance"] > 0
    robot = problem.robot
    assert np.all(result.q >= robot.lower) and np.all(result.q <= robot.upper)
    if robot.has_limits:
        margin = np.minimum(result.q - robot.lower, robot.upper - result.q).min()
        assert summary["joint_limit_margin"] == pytest.approx(margin)
        assert margin > 0
    return summary


@pytest.mark.parametrize("name", API_SCENES)
def test_shipped_scene_plans_to_the_goal(name: str) -> None:
    scene, result = solved(name)
    check_plan(scene, result)
    # Genuinely in the way: some link came within the influence distance rho1 of an
    # obstacle, where the repulsion acts.
    band = scene.config["field"]["rho1"] - scene.config["field"]["rho0"]
    assert result.clearance_links.min() < band


@pytest.mark.parametrize("name", SPATIAL_SCENES)
def test_shipped_scenes_use_the_defaults(name: str) -> None:
    raw = read_toml(SCENES / f"{name}.toml")
    assert "solver" not in raw and "field" not in raw
    scene = load_scene(SCENES / f"{name}.toml")
    assert (scene.settings.method, scene.settings.step) == ("newton", "safeguarded")
    json.dumps(scene.config, allow_nan=False)


def test_pose_scene_has_an_orientation_goal() -> None:
    scene = load_scene(SCENES / "iiwa_pose.toml")
    (ori,) = scene.problem.goal_fields[1:]
    assert isinstance(ori, OrientationAttraction)
    # (w, x, y, z) = (cos 45, 0, sin 45, 0): the flange's z axis along the world's +x.
    np.testing.assert_allclose(ori.R_world_goal[:, 2], [1.0, 0.0, 0.0], atol=1e-6)
    g = scene.config["goal"]
    assert scene.settings.orientation_tolerance == g["orientation_tolerance"] == 0.02
    # The default gain: both tolerances on one level set of the goal potential.
    assert ori.k_ori == g["k_ori"] == pytest.approx(1.0 * (0.01 / 0.02) ** 2)
    kinds = [type(o) for o in scene.problem.world.obstacles]
    assert kinds == [HalfSpaces, Boxes, Capsules]


# --------------------------------------------------------------------------------------
# Robots.
# --------------------------------------------------------------------------------------

IIWA = {"robot": {"type": "urdf", "model": "iiwa14"}, "goal": {"position": [0.5, 0.2, 0.6]}}
# As in the shipped scenes: without these two pairs, which are closer than the
# self-collision rho1 everywhere, the self-collision field holds joint 1 and the elbow.
TOUCHING = [["iiwa_link_0", "iiwa_link_2"], ["iiwa_link_3", "iiwa_link_5"]]


def with_(d: dict[str, Any], **sections: dict[str, Any]) -> dict[str, Any]:
    d = copy.deepcopy(d)
    for name, items in sections.items():
        if isinstance(items, list):
            d[name] = items
        else:
            d.setdefault(name, {}).update(items)
    return d


def test_minimal_urdf_scene_fills_every_default() -> None:
    scene = scene_from_dict(IIWA)
    c = scene.config
    assert c["robot"] == {
        "type": "urdf", "model": "iiwa14", "q0": "home", "ee_frame": "iiwa_link_ee",
        "allowed_collisions": [], "attached": [],
    }
    assert c["goal"] == {
        "frame": "iiwa_link_ee", "position": [0.5, 0.2, 0.6], "tolerance": 0.01,
        "orientation": None, "orientation_tolerance": None, "k_ori": None,
    }
    np.testing.assert_array_equal(scene.q0, HOME["iiwa14"])
    assert len(scene.problem.goal_fields) == 1  # position only
    robot = scene.problem.robot
    # The model's own allowed pairs are kept.
    np.testing.assert_array_equal(robot.self_pairs, load_robot("iiwa14").self_pairs)
    assert DEFAULT_ALLOWED["iiwa14"]
    json.dumps(c, allow_nan=False)


def test_home_poses_point_the_flange_down() -> None:
    for name, frame in (("iiwa14", "iiwa_link_ee"), ("panda", "panda_hand_tcp")):
        robot = load_robot(name)
        state = robot.state(np.array(HOME[name]))
        np.testing.assert_allclose(state.R_world_ee[:, 2], [0.0, 0.0, -1.0], atol=1e-9)
        assert np.all(robot.middle() - robot.lower > 0)
        assert robot.ee_frame == frame


def test_q0_middle_and_angles() -> None:
    robot = load_robot("panda")
    d = with_(IIWA, robot={"model": "panda", "q0": "middle"})
    np.testing.assert_array_equal(scene_from_dict(d).q0, robot.middle())
    q = [0.1, -0.5, 0.0, -2.0, 0.0, 1.8, 0.7]
    d = with_(IIWA, robot={"model": "panda", "q0": q})
    scene = scene_from_dict(d)
    np.testing.assert_array_equal(scene.q0, q)
    assert scene.config["robot"]["q0"] == q


def test_allowed_collisions_add_to_the_model_defaults() -> None:
    base = scene_from_dict(IIWA).problem.world.pairs
    robot = scene_from_dict(IIWA).problem.robot
    before = {(robot.link_names[a], robot.link_names[b]) for a, b in base}
    assert ("iiwa_link_1_0", "iiwa_link_4_0") in before
    assert ("iiwa_link_2_0", "iiwa_link_6_0") in before
    d = with_(IIWA, robot={"allowed_collisions": [["iiwa_link_1", "iiwa_link_4"],
                                                    ["iiwa_link_2_0", "iiwa_link_6"]]})
    scene = scene_from_dict(d)
    robot = scene.problem.robot
    names = {(robot.link_names[a], robot.link_names[b]) for a, b in scene.problem.world.pairs}
    assert ("iiwa_link_1_0", "iiwa_link_4_0") not in names
    assert ("iiwa_link_2_0", "iiwa_link_6_0") not in names
    assert ("iiwa_link_5_0", "iiwa_link_7_0") not in names  # the model defaults stay out
    assert ("iiwa_link_0_0", "iiwa_link_2_0") not in names
    assert len(names) == len(base) - 2


def test_goal_frame_moves_the_goal_and_keeps_the_allowed_pairs() -> None:
    d = with_(IIWA, robot={"allowed_collisions": [["iiwa_link_0", "iiwa_link_2"]]},
              goal={"frame": "iiwa_link_5"})
    scene = scene_from_dict(d)
    robot = scene.problem.robot
    assert robot.ee_frame == "iiwa_link_5" and scene.config["goal"]["frame"] == "iiwa_link_5"
    plain = scene_from_dict(with_(IIWA, robot={"allowed_collisions": [["iiwa_link_0",
                                                                       "iiwa_link_2"]]}))
    np.testing.assert_array_equal(robot.self_pairs, plain.problem.robot.self_pairs)
    # The goal frame's position is pinocchio's placement of that frame.
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, scene.q0)
    fid = model.getFrameId("iiwa_link_5")
    p = pin.updateFramePlacement(model, data, fid).translation
    np.testing.assert_allclose(robot.state(scene.q0).p_world_ee, p, atol=1e-12)


def test_robot_ee_frame_is_the_default_goal_frame() -> None:
    d = with_(IIWA, robot={"ee_frame": "iiwa_link_7"})
    scene = scene_from_dict(d)
    assert scene.problem.robot.ee_frame == "iiwa_link_7"
    assert scene.config["goal"]["frame"] == "iiwa_link_7"


URDF = """<?xml version="1.0"?>
<robot name="three_link">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.03" length="0.2"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <link name="l2">
    <collision><origin xyz="0 0 0.15"/>
      <geometry><mesh filename="package://mypkg/cube.stl" scale="0.2 0.2 1"/></geometry>
    </collision>
  </link>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>
  </joint>
  <link name="l3">
    <collision><origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.03" length="0.15"/></geometry></collision>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l3"/><child link="tip"/><origin xyz="0 0 0.2"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def write_cube_stl(path: Path, half: float = 0.1) -> Path:
    """An ASCII STL cube of side 2 * half centred on the origin (12 triangles)."""
    lines = ["solid cube"]
    for axis, sign in itertools.product(range(3), (-1.0, 1.0)):
        u, v = [k for k in range(3) if k != axis]
        corners = []
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = [0.0, 0.0, 0.0]
            p[axis], p[u], p[v] = sign * half, a * half, b * half
            corners.append(p)
        if sign < 0:
            corners.reverse()
        n = [0.0, 0.0, 0.0]
        n[axis] = sign
        for tri in ((0, 1, 2), (0, 2, 3)):
            lines.append(f"facet normal {n[0]} {n[1]} {n[2]}")
            lines.append(" outer loop")
            lines += [f"  vertex {c[0]} {c[1]} {c[2]}" for c in (corners[i] for i in tri)]
            lines.append(" endloop")
            lines.append("endfacet")
    lines.append("endsolid cube")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_urdf_file_relative_to_the_scene_with_package_dirs(tmp_path: Path) -> None:
    (tmp_path / "pkgs" / "mypkg").mkdir(parents=True)
    write_cube_stl(tmp_path / "pkgs" / "mypkg" / "cube.stl")
    (tmp_path / "arm.urdf").write_text(URDF)
    scene_file = tmp_path / "arm.toml"
    scene_file.write_text(
        '[robot]\ntype = "urdf"\nurdf = "arm.urdf"\npackage_dirs = ["pkgs"]\nq0 = "middle"\n'
        '[goal]\nposition = [0.25, 0.15, 0.6]\n'
    )
    scene = load_scene(scene_file)
    robot = scene.problem.robot
    assert robot.nq == 3 and robot.ee_frame == "tip"
    np.testing.assert_array_equal(robot.upper, [2.0, 2.0, 2.5])
    assert robot.link_frames == ("l1", "l2", "l3")
    # The mesh cover encloses the scaled cube: half-diagonal of its 0.2 x 0.2 cross section.
    assert robot.radii[1] >= math.hypot(0.02, 0.02)
    np.testing.assert_array_equal(scene.q0, np.zeros(3))
    assert scene.config["robot"]["urdf"] == str(tmp_path / "arm.urdf")
    result = solve(scene.problem, scene.q0, scene.settings)
    check_plan(scene, result)


def test_urdf_without_q0_needs_one(tmp_path: Path) -> None:
    from newtonapf.errors import InputError

    (tmp_path / "pkgs" / "mypkg").mkdir(parents=True)
    write_cube_stl(tmp_path / "pkgs" / "mypkg" / "cube.stl")
    (tmp_path / "arm.urdf").write_text(URDF)
    d = {"robot": {"type": "urdf", "urdf": str(tmp_path / "arm.urdf"),
                   "package_dirs": [str(tmp_path / "pkgs")]},
         "goal": {"position": [0.3, 0.2, 0.5]}}
    with pytest.raises(InputError, match=r"robot.q0: is required; expected \"middle\" or 3"):
        scene_from_dict(d)


CHAIN = {
    "robot": {"type": "chain", "links": 6},
    "goal": {"position": [0.3, 0.2, 0.2]},
}


def test_chain_defaults_and_geometry() -> None:
    scene = scene_from_dict(CHAIN)
    c = scene.config["robot"]
    assert c == {
        "type": "chain", "links": 6, "link_length": 0.1, "link_radius": 0.02,
        "base": [0.0, 0.0, 0.0], "base_orientation": [1.0, 0.0, 0.0, 0.0],
        "joint_limit": None, "q0": "straight", "ee_frame": "tip", "attached": [],
    }
    robot = scene.problem.robot
    assert robot.nq == 6 and not robot.has_limits
    np.testing.assert_allclose(robot.state(scene.q0).p_world_ee, [0.6, 0.0, 0.0], atol=1e-12)
    assert scene.config["goal"]["frame"] == "tip"


def test_chain_base_orientation_and_limits() -> None:
    s = math.sqrt(0.5)
    d = with_(CHAIN, robot={"base": [1.0, 2.0, 0.5], "base_orientation": [s, 0.0, -s, 0.0],
                            "joint_limit": 1.2, "link_length": 0.2, "link_radius": 0.05})
    d["goal"]["position"] = [1.5, 2.0, 1.0]
    scene = scene_from_dict(d)
    robot = scene.problem.robot
    # The chain's x axis turned onto the world's z: straight up from the base.
    np.testing.assert_allclose(robot.state(scene.q0).p_world_ee, [1.0, 2.0, 0.5 + 1.2],
                               atol=1e-9)
    np.testing.assert_array_equal(robot.upper, np.full(6, 1.2))
    np.testing.assert_array_equal(robot.lower, np.full(6, -1.2))
    np.testing.assert_allclose(robot.radii, 0.05)


# --------------------------------------------------------------------------------------
# Obstacles.
# --------------------------------------------------------------------------------------


def test_every_obstacle_type_builds_its_group() -> None:
    s = math.sqrt(0.5)
    d = with_(IIWA, obstacles=[
        {"center": [0.0, 0.7, 0.3], "radius": 0.05},  # type defaults to sphere
        {"type": "sphere", "center": [0.0, -0.7, 0.3]},
        {"type": "capsule", "a": [0.6, -0.5, 0.0], "b": [0.6, 0.5, 0.0], "radius": 0.03},
        {"type": "box", "center": [-0.6, 0.0, 0.2], "size": [0.2, 0.4, 0.6],
         "orientation": [s, 0.0, 0.0, s]},
        {"type": "halfspace", "normal": [0.0, 0.0, 2.0], "offset": -0.1},
        {"type": "halfspace", "normal": [-1.0, 0.0, 0.0], "point": [0.9, 0.0, 0.0]},
    ])
    scene = scene_from_dict(d)
    spheres, capsule, box, halves = scene.problem.world.obstacles
    assert isinstance(spheres, Spheres) and isinstance(halves, HalfSpaces)
    np.testing.assert_array_equal(spheres.radii, [0.05, 0.0])
    np.testing.assert_array_equal(capsule.radii, [0.03])
    # size is the full side length; a quarter turn about z swaps the x and y sides.
    np.testing.assert_allclose(box.half_extents, [[0.1, 0.2, 0.3]])
    np.testing.assert_allclose(box.rotations[0] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(halves.normals, [[0, 0, 1], [-1, 0, 0]])
    np.testing.assert_allclose(halves.offsets, [-0.1, -0.9])
    kinds = [o["type"] for o in scene.config["obstacles"]]
    assert kinds == ["sphere", "sphere", "capsule", "box", "halfspace", "halfspace"]
    assert scene.config["obstacles"][4] == {"type": "halfspace", "normal": [0.0, 0.0, 1.0],
                                           "offset": -0.1}


def test_mesh_relative_to_the_scene_measures_like_the_same_box(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    write_cube_stl(tmp_path / "meshes" / "cube.stl")
    s = math.sqrt(0.5)
    pose = {"orientation": [s, 0.0, 0.0, s]}
    mesh = {"type": "mesh", "file": "meshes/cube.stl", "position": [0.45, 0.3, 0.3],
            "scale": [1.0, 2.0, 0.5], **pose}
    box = {"type": "box", "center": [0.45, 0.3, 0.3], "size": [0.2, 0.4, 0.1], **pose}
    path = tmp_path / "mesh.toml"
    path.write_text(
        '[robot]\ntype = "urdf"\nmodel = "iiwa14"\n[goal]\nposition = [0.5, 0.2, 0.6]\n'
        "[[obstacles]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in mesh.items())
        + "[[obstacles]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in box.items())
    )
    scene = load_scene(path)
    m, b = scene.problem.world.obstacles
    assert isinstance(m, Meshes) and isinstance(b, Boxes)
    assert scene.config["obstacles"][0]["file"] == str(tmp_path / "meshes" / "cube.stl")
    robot = scene.problem.robot
    rng = np.random.default_rng(3)
    for _ in range(5):
        st = robot.state(robot.random_configuration(rng))
        rm = m.contacts(st.seg_a, st.seg_b, robot.radii, np.inf, 0)[0]
        rb = b.contacts(st.seg_a, st.seg_b, robot.radii, np.inf, 0)[0]
        np.testing.assert_allclose(rm, rb, atol=1e-6)


# --------------------------------------------------------------------------------------
# Summary.
# --------------------------------------------------------------------------------------


def test_min_clearance_covers_self_collision_pairs() -> None:
    # Without the scene's allowed pairs, iiwa's base and link-2 covers (always within
    # 0.019 m of each other) are the nearest pair of the run.
    # With no obstacles, the summary's exact minimum must be a self pair's, measured
    # exactly (no broad-phase bound) at the iterate where it occurs.
    d = read_toml(SCENES / "iiwa_spheres.toml")
    d["robot"]["allowed_collisions"] = []
    d.pop("obstacles", None)
    d["solver"] = {"max_iterations": 3}
    scene = scene_from_dict(d)
    p = scene.problem
    result = solve(p, scene.q0, scene.settings)
    summary = summarize(result, p, scene.settings)
    exact = min(float(np.min(p.world.proximity(p.robot.state(q), np.inf, np.inf).self_rho))
                for q in result.q) - p.self_rho0
    assert summary["min_clearance"] == pytest.approx(exact, abs=1e-12)
    assert "obstacles[" not in summary["min_clearance_pair"]
    assert summary["final_orientation_error"] is None
    assert summary["parameters"]["k_ori"] is None


def test_position_only_goal_ignores_orientation() -> None:
    scene = scene_from_dict(with_(IIWA, robot={"allowed_collisions": TOUCHING}))
    result = solve(scene.problem, scene.q0, scene.settings)
    summary = summarize(result, scene.problem, scene.settings)
    assert summary["converged"] and summary["final_orientation_error"] is None
    assert summary["joint_limit_margin"] > 0


def test_orientation_goal_is_part_of_convergence() -> None:
    # A loose position tolerance that the start already meets: only the orientation
    # keeps the run going.
    # The goal: the home orientation (a half turn about y) turned 60 degrees about the
    # world's z, i.e. about the flange's own axis, q_z(60 deg) * q_y(180 deg).
    start = load_robot("iiwa14").state(np.array(HOME["iiwa14"])).p_world_ee.tolist()
    goal = [0.0, -0.5, math.sqrt(3) / 2, 0.0]
    d = with_(IIWA, robot={"allowed_collisions": TOUCHING},
              goal={"position": start, "tolerance": 0.05, "orientation": goal,
                    "orientation_tolerance": 0.01})
    scene = scene_from_dict(d)
    pos, ang = scene.problem.goal_error(scene.problem.robot.state(scene.q0))
    assert pos < 1e-12 and ang == pytest.approx(math.pi / 3)
    result = solve(scene.problem, scene.q0, scene.settings)
    summary = summarize(result, scene.problem, scene.settings)
    assert result.iterations > 0 and summary["converged"]
    assert summary["final_orientation_error"] < 0.01
    assert summary["parameters"]["orientation_tolerance"] == 0.01
    assert summary["parameters"]["k_ori"] == pytest.approx((0.05 / 0.01) ** 2)


def test_orientation_tolerance_is_one_setting_under_two_names() -> None:
    s = math.sqrt(0.5)
    d = with_(IIWA, goal={"orientation": [s, 0.0, s, 0.0]})
    # goal.orientation_tolerance defaults to solver.orientation_tolerance ...
    scene = scene_from_dict(with_(d, solver={"orientation_tolerance": 0.05}))
    assert scene.settings.orientation_tolerance == 0.05
    assert scene.config["goal"]["orientation_tolerance"] == 0.05
    assert scene.config["goal"]["k_ori"] == pytest.approx((0.01 / 0.05) ** 2)
    # ... which it sets when given, and an override changes both.
    scene = scene_from_dict(with_(d, goal={"orientation_tolerance": 0.03}))
    assert scene.settings.orientation_tolerance == 0.03
    assert scene.config["solver"]["orientation_tolerance"] == 0.03
    other = scene.with_overrides(orientation_tolerance=0.1)
    assert other.settings.orientation_tolerance == 0.1
    assert other.config["goal"]["orientation_tolerance"] == 0.1
    assert scene.config["goal"]["orientation_tolerance"] == 0.03


# --------------------------------------------------------------------------------------
# docs/scenes.md keeps the defaults of the code.
# --------------------------------------------------------------------------------------

DOC = ROOT / "docs" / "scenes.md"


def doc_defaults(heading: str) -> dict[str, str]:
    """``{key: default cell}`` of the first table after a ``## ``/``### `` heading."""
    lines = DOC.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.lstrip("#").strip() == heading)
    out: dict[str, str] = {}
    header: list[str] | None = None
    for ln in lines[start + 1:]:
        if ln.startswith("#"):
            break
        if not ln.startswith("|"):
            if out:
                break
            continue
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if header is None:
            header = cells
            continue
        if set(cells[0]) <= {"-"}:
            continue
        out[cells[0].strip("`")] = cells[header.index("default")]
    return out


def toml_literal(v: Any) -> str:
    if isinstance(v, bool):
        return f"`{'true' if v else 'false'}`"
    if isinstance(v, str):
        return f'`"{v}"`'
    return f"`{v!r}`"


def test_docs_solver_defaults_are_the_code_defaults() -> None:
    import dataclasses

    from newtonapf.solver.newton import Damping
    from newtonapf.solver.run import SolverSettings

    doc = doc_defaults("`[solver]`")
    for f in dataclasses.fields(SolverSettings):
        if f.name in ("damping", "tolerance"):
            continue
        assert doc[f.name] == toml_literal(f.default), f.name
    doc = doc_defaults("`[solver.damping]`")
    for f in dataclasses.fields(Damping):
        if f.name != "lambda_max":
            assert doc[f.name] == toml_literal(f.default), f.name


def test_docs_field_goal_and_chain_defaults_are_the_code_defaults() -> None:
    from newtonapf.defaults import K_ATT
    from newtonapf.scene import schema
    from newtonapf.scene.spatial import CHAIN_DEFAULTS

    doc = doc_defaults("`[field]`")
    assert (doc["rho0"], doc["rho1"]) == tuple(toml_literal(v) for v in schema.FIELD_DEFAULTS)
    assert doc["k_att"] == toml_literal(K_ATT)
    for heading, defaults in (("`[field.self_collision]`", schema.SELF_COLLISION_DEFAULTS),
                              ("`[field.joint_limits]`", schema.JOINT_LIMIT_DEFAULTS)):
        doc = doc_defaults(heading)
        assert (doc["rho0"], doc["rho1"]) == tuple(toml_literal(v) for v in defaults)
    for heading in ("Planar robots", "Spatial robots (`urdf`, `chain`)"):
        assert doc_defaults(heading)["tolerance"] == toml_literal(schema.GOAL_TOLERANCE)
    doc = doc_defaults('`type = "chain"`: a generated hyper-redundant spatial chain')
    for key, value in CHAIN_DEFAULTS.items():
        assert doc[key] == toml_literal(value)
