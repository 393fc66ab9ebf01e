"""The physics check: the arm in MuJoCo (``simulate --physics mujoco``), on real MuJoCo.

The plant is checked against independent references: pinocchio's kinematics of the
same URDF (the joint mapping), coal's signed distances of the URDF's collision
cylinders (the contact count), the scene's motion (the mocap bodies), and the
recorded commanded and measured trajectories (the tracking error).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import coal
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from newtonapf.cli import main
from newtonapf.control.mujoco_urdf import resolve_mesh
from newtonapf.control.physics import MujocoPlant, eval_quintic, quintic
from newtonapf.control.simulate import simulate, simulation_summary
from newtonapf.errors import InputError
from newtonapf.robots import DEFAULT_ALLOWED
from newtonapf.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
READY = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.7853981633974483]  # the Panda's "ready" pose


def free_scene(model: str = "panda", q0=READY, obstacles=()):
    """A shipped robot with the given obstacles (far from the arm at the start)."""
    return scene_from_dict({
        "robot": {"type": "urdf", "model": model, "q0": q0},
        "goal": {"position": [0.4, 0.0, 0.5]},
        "obstacles": list(obstacles),
    })


def run_scene(scene, rate: float, duration: float, hold: bool = False, plant=None):
    plant = plant or MujocoPlant(scene.problem, rate)
    result = simulate(scene.problem, scene.q0, scene.controller(rate), motion=scene.motion,
                      duration=duration, hold=hold, tolerance=scene.settings.tolerance,
                      orientation_tolerance=scene.settings.orientation_tolerance, plant=plant)
    return result, plant


# -- the servo's reference ---------------------------------------------------------------


def test_quintic_meets_both_states_and_is_the_cubic_of_one_jerk_phase():
    rng = np.random.default_rng(3)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 4))
    T = 0.01
    p, v, a = eval_quintic(quintic(p0, v0, a0, p1, v1, a1, T), np.array([0.0, T]))
    np.testing.assert_allclose(p, [p0, p1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, [v0, v1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(a, [a0, a1], rtol=0, atol=1e-8)
    # Two states on one constant-jerk profile: the quintic is that cubic.
    j = rng.normal(size=4) * 100.0
    t = np.linspace(0.0, T, 7)
    cubic = (p0 + v0 * t[:, None] + a0 * t[:, None] ** 2 / 2 + j * t[:, None] ** 3 / 6)
    c1 = (p0 + v0 * T + a0 * T**2 / 2 + j * T**3 / 6, v0 + a0 * T + j * T**2 / 2, a0 + j * T)
    p, v, a = eval_quintic(quintic(p0, v0, a0, *c1, T), t)
    np.testing.assert_allclose(p, cubic, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, a0 + j * t[:, None], rtol=0, atol=1e-8)


# -- the model ------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["panda", "iiwa14"])
def test_mujoco_joints_are_the_robots_joints(model):
    """MuJoCo's body frames at random q equal pinocchio's joint frames of the same URDF."""
    scene = free_scene(model, "home")
    robot = scene.problem.robot
    plant = MujocoPlant(scene.problem, 100.0)
    m, d = plant.model, plant.data
    rng = np.random.default_rng(7)
    # pinocchio names joints; the child link of joint k is the MuJoCo body that carries it.
    bodies = [int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)])
              for n in robot.model.names[1:]]
    for _ in range(5):
        q = rng.uniform(robot.lower, robot.upper)
        d.qpos[plant.qpos_index] = q
        mujoco.mj_kinematics(m, d)
        state = robot.state(q)
        for k, b in enumerate(bodies):
            T = state.T_world_joint[k + 1]
            np.testing.assert_allclose(d.xpos[b], T[:3, 3], rtol=0, atol=1e-9)
            np.testing.assert_allclose(d.xmat[b].reshape(3, 3), T[:3, :3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(plant.measure()[0], q, rtol=0, atol=0)


def prism(radius: float, half: float, n: int = 12) -> tuple[np.ndarray, list[list[int]]]:
    """Vertices (2n, 3) and faces (1-based) of an n-gon prism along z."""
    ang = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])
    v = np.vstack([np.column_stack([ring, np.full(n, -half)]),
                   np.column_stack([ring, np.full(n, half)])])
    faces = [[i + 1, (i + 1) % n + 1, (i + 1) % n + n + 1, i + n + 1] for i in range(n)]
    faces += [list(range(n, 0, -1)), list(range(n + 1, 2 * n + 1))]
    return v, faces


def meshed_panda(tmp_path: Path) -> tuple[dict, np.ndarray]:
    """The shipped Panda with its elbow housing an OBJ mesh MuJoCo loads and its wrist
    housing a PLY mesh it cannot (coal can), both under ``package://fakebot``."""
    meshes = tmp_path / "fakebot" / "meshes"
    meshes.mkdir(parents=True)
    v, faces = prism(0.075, 0.04)
    (meshes / "elbow.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v)
                                      + "".join(f"f {' '.join(map(str, f))}\n" for f in faces))
    w, wf = prism(0.065, 0.045)
    (meshes / "wrist.ply").write_text(
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(w)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(wf)}\nproperty list uchar int vertex_indices\nend_header\n"
        + "".join(f"{x} {y} {z}\n" for x, y, z in w)
        + "".join(f"{len(f)} {' '.join(str(i - 1) for i in f)}\n" for f in wf))
    text = (ROOT / "src/newtonapf/robots/data/panda.urdf").read_text()
    for name, cyl, file in (("panda_link4_elbow", 'radius="0.075" length="0.08"', "elbow.obj"),
                            ("panda_link6_wrist", 'radius="0.065" length="0.09"', "wrist.ply")):
        text, n = re.subn(f'(<collision name="{name}">.*?)<cylinder {cyl}/>',
                          rf'\1<mesh filename="package://fakebot/meshes/{file}"/>', text,
                          count=1, flags=re.S)
        assert n == 1
    urdf = tmp_path / "panda_meshes.urdf"
    urdf.write_text(text)
    allowed = [list(p) for p in DEFAULT_ALLOWED["panda"]]
    robot = {"type": "urdf", "urdf": str(urdf), "package_dirs": [str(tmp_path)],
             "q0": READY, "ee_frame": "panda_hand_tcp", "allowed_collisions": allowed}
    return robot, v


def test_a_urdf_mesh_mujoco_loads_is_that_mesh_and_one_it_cannot_is_the_capsule(tmp_path):
    """Collision meshes come from the package (no download); a mesh MuJoCo has no
    decoder for becomes newtonapf's own capsule of it, which then collides."""
    robot_table, elbow = meshed_panda(tmp_path)
    scene = scene_from_dict({"robot": robot_table, "goal": {"position": [0.4, 0.0, 0.5]},
                             "obstacles": [{"type": "sphere", "center": [3.0, 3.0, 3.0],
                                            "radius": 0.02}]})
    robot = scene.problem.robot
    plant = MujocoPlant(scene.problem, 100.0)
    assert [(f.geometry, f.filename) for f in plant.fallbacks] == [
        ("panda_link6_0", "package://fakebot/meshes/wrist.ply")]
    assert ".ply" in plant.fallbacks[0].cause
    m, d = plant.model, plant.data
    mesh_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "panda_link4_elbow")
    cap = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "panda_link6_0")
    assert m.geom_type[mesh_geom] == mujoco.mjtGeom.mjGEOM_MESH
    assert m.geom_type[cap] == mujoco.mjtGeom.mjGEOM_CAPSULE
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "panda_link6_wrist") == -1
    i = robot.link_names.index("panda_link6_0")
    mid = int(m.geom_dataid[mesh_geom])
    verts = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = rng.uniform(robot.lower, robot.upper)
        d.qpos[plant.qpos_index] = q
        mujoco.mj_kinematics(m, d)
        state = robot.state(q)
        # The mesh: every MuJoCo vertex is one of the OBJ's, where pinocchio puts it.
        T = state.T_world_joint[4]
        world = d.geom_xpos[mesh_geom] + verts @ d.geom_xmat[mesh_geom].reshape(3, 3).T
        expected = elbow @ T[:3, :3].T + T[:3, 3]
        gaps = np.linalg.norm(world[:, None] - expected[None], axis=2).min(axis=1)
        assert len(verts) == len(elbow) and gaps.max() < 1e-6
        # The capsule: newtonapf's own, end to end.
        c = d.geom_xpos[cap]
        half = d.geom_xmat[cap].reshape(3, 3)[:, 2] * m.geom_size[cap][1]
        ends = [c - half, c + half]
        ref = [state.seg_a[i], state.seg_b[i]]
        if np.linalg.norm(ends[0] - ref[0]) > np.linalg.norm(ends[0] - ref[1]):
            ends = ends[::-1]
        np.testing.assert_allclose(ends, ref, rtol=0, atol=1e-9)
        assert m.geom_size[cap][0] == pytest.approx(robot.radii[i], rel=1e-12)
    # The fallback collides: a sphere at the capsule's centre is a contact, held still.
    plant.reset(scene.q0)
    state = robot.state(scene.q0)
    scene.problem.world.update((0.5 * (state.seg_a[i] + state.seg_b[i]))[None])
    plant.apply(scene.q0, np.zeros(7), np.zeros(7), 0.01)
    assert plant.summary()["contacts"] == 1
    contact_geoms = {g for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2)}
    assert cap in contact_geoms


def test_mesh_paths_resolve_as_pinocchio_resolves_them(tmp_path, monkeypatch):
    pkg = tmp_path / "share" / "fakebot"
    (pkg / "meshes").mkdir(parents=True)
    mesh = pkg / "meshes" / "a.stl"
    mesh.write_bytes(b"")
    (pkg / "urdf").mkdir()
    urdf_dir = str(pkg / "urdf")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    name = "package://fakebot/meshes/a.stl"
    assert resolve_mesh(name, urdf_dir, [str(tmp_path / "share")]) == mesh  # holds packages
    assert resolve_mesh(name, urdf_dir, [str(pkg)]) == mesh  # is the package
    assert resolve_mesh(name, urdf_dir, []) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "share"))
    assert resolve_mesh(name, urdf_dir, []) == mesh
    assert resolve_mesh("../meshes/a.stl", urdf_dir, []).resolve() == mesh
    assert resolve_mesh(f"file://{mesh}", urdf_dir, []) == mesh
    assert resolve_mesh("package://fakebot/meshes/b.stl", urdf_dir, [str(pkg)]) is None


def test_gains_follow_the_mass_matrix_and_the_rate():
    scene = free_scene()
    plant = MujocoPlant(scene.problem, 100.0)
    plant.reset(scene.q0)
    g = plant.gains
    full = np.zeros((7, 7))
    mujoco.mj_fullM(plant.model, plant.data, full)
    omega = 2 * np.pi * 100.0 / 20.0
    np.testing.assert_allclose(g.kp, np.diag(full) * omega**2, rtol=1e-12)
    np.testing.assert_allclose(g.kd, 2 * np.diag(full) * omega, rtol=1e-12)
    assert g.bandwidth == pytest.approx(5.0)
    assert g.substeps * g.timestep == pytest.approx(0.01, rel=1e-12)
    assert g.timestep <= 1e-3 and g.timestep * omega <= 0.1
    # The coupled arm has modes faster than each joint on its own.
    assert g.omega_max > omega


def geom_ends(plant, k: int) -> tuple[np.ndarray, np.ndarray]:
    """World (centre, axis half-vector) of obstacle k's MuJoCo geom."""
    m, d = plant.model, plant.data
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"newtonapf_obstacle_{k}")
    return d.geom_xpos[g].copy(), d.geom_xmat[g].reshape(3, 3)[:, 2] * m.geom_size[g][1]


def test_obstacle_geoms_are_the_worlds_shapes_and_move_with_it():
    scene = free_scene(obstacles=[
        {"type": "sphere", "center": [1.0, 1.0, 1.0], "radius": 0.07},
        {"type": "capsule", "a": [1.0, -1.0, 1.0], "b": [1.2, -1.1, 1.3], "radius": 0.05},
        {"type": "box", "center": [-1.0, 1.0, 1.0], "size": [0.1, 0.2, 0.3],
         "orientation": [0.9, 0.1, 0.3, 0.2]},
    ])
    world = scene.problem.world
    plant = MujocoPlant(scene.problem, 100.0)
    plant.reset(scene.q0)
    shift = np.array([0.1, -0.2, 0.05])
    for tick in (0, 1):
        if tick:
            world.update(world.obstacle_positions() + shift)
            plant.apply(scene.q0, np.zeros(7), np.zeros(7), 0.01)
        mujoco.mj_kinematics(plant.model, plant.data)
        sphere, capsule, box = (s for g in world.obstacles for s in g.shapes())
        c, _ = geom_ends(plant, 0)
        np.testing.assert_allclose(c, sphere.center, rtol=0, atol=1e-12)
        c, half = geom_ends(plant, 1)
        ends = sorted([c - half, c + half], key=lambda p: p[0])
        np.testing.assert_allclose(ends, [capsule.a, capsule.b], rtol=0, atol=1e-12)
        c, _ = geom_ends(plant, 2)
        g = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "newtonapf_obstacle_2")
        np.testing.assert_allclose(c, box.center, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.data.geom_xmat[g].reshape(3, 3), box.rotation,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.model.geom_size[g], box.half_extents, rtol=0,
                                   atol=1e-15)
    np.testing.assert_allclose(sphere.center, [1.1, 0.8, 1.05], rtol=0, atol=1e-12)


def test_a_mesh_obstacle_is_refused_on_one_line(tmp_path):
    v = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    faces = ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"]
    cube = tmp_path / "cube.obj"
    cube.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v)
                    + "".join(f"f {f}\n" for f in faces))
    scene = free_scene(obstacles=[
        {"type": "sphere", "center": [1.0, 1.0, 1.0], "radius": 0.07},
        {"type": "mesh", "file": str(cube), "position": [1.0, 1.0, -1.0], "scale": 0.1},
    ])
    with pytest.raises(InputError, match=r"^obstacles\[1\]\.type: .*not mesh$"):
        MujocoPlant(scene.problem, 100.0)


# -- gravity compensation and tracking --------------------------------------------------------


@pytest.mark.parametrize("model", ["panda", "iiwa14"])
def test_an_arm_commanded_to_hold_still_stays_there(model):
    """Gravity is compensated: holding still takes no error at all (without it, the
    5 Hz servo at 100 Hz would sag by gravity / kp, about 1e-2 rad)."""
    scene = free_scene(model, "home")
    plant = MujocoPlant(scene.problem, 100.0)
    q = scene.q0.copy()
    plant.reset(q)
    zero = np.zeros_like(q)
    for k in range(50):
        plant.apply(q, zero, zero, (k + 1) / 100.0)
    q_meas, qd_meas = plant.measure()
    assert np.abs(q_meas - q).max() < 1e-9
    assert np.abs(qd_meas).max() < 1e-8
    assert plant.summary() == {"contacts": 0, "tracking_error": pytest.approx(0.0, abs=1e-9)}
    assert np.abs(plant.data.qfrc_gravcomp).max() > 1.0  # gravity is there to compensate


def test_the_servo_tracks_a_moving_command_with_its_feed_forward():
    """One joint swings 0.6 rad at 1 Hz: with M(q) qdd fed forward the error is a few
    1e-4 rad; a PD alone at 5 Hz would lag by (1 Hz / 5 Hz)^2 * 0.3 rad = 1.2e-2 (seen:
    1.2e-2 without the feed-forward, 2.4e-2 with its sign flipped, 1.0e-2 and 8.7e-3 with
    the reference held at the tick's end or start command instead of the quintic)."""
    scene = free_scene()
    rate = 100.0
    plant = MujocoPlant(scene.problem, rate)
    q0 = scene.q0.copy()
    plant.reset(q0)
    w, amp, e = 2 * np.pi, 0.3, np.eye(7)[0]
    worst = 0.0
    for k in range(100):
        t = (k + 1) / rate
        q = q0 + e * amp * (1 - np.cos(w * t))
        plant.apply(q, e * amp * w * np.sin(w * t), e * amp * w * w * np.cos(w * t), t)
        worst = max(worst, abs(q[0] - plant.measure()[0][0]))
    assert 1e-6 < worst < 1e-3
    assert plant.summary()["tracking_error"] >= worst


# -- contacts --------------------------------------------------------------------------------


def coal_contact(robot, q: np.ndarray, center: np.ndarray, radius: float,
                 within: float = 0.0) -> bool:
    """Whether a sphere is closer than ``within`` [m] to any of the URDF's collision
    cylinders (coal's signed distance: < 0 is an overlap)."""
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, q)
    sphere, at = coal.Sphere(radius), coal.Transform3s(np.eye(3), center)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    for go, placement in zip(robot.collision_model.geometryObjects, gdata.oMg, strict=True):
        tf = coal.Transform3s(placement.rotation, placement.translation)
        if coal.distance(go.geometry, tf, sphere, at, req, res) < within:
            return True
    return False


def test_a_sphere_driven_through_the_arm_is_counted_tick_by_tick():
    """The arm holds still while a sphere at 1 m/s crosses it: MuJoCo's count of contact
    ticks is coal's count of ticks that end in an overlap, plus at most the tick in which
    each of the two overlaps ends (MuJoCo also collides inside a tick, coal at its end)."""
    radius = 0.05
    scene = free_scene(obstacles=[{"type": "sphere", "center": [3.0, 3.0, 3.0],
                                   "radius": radius}])
    robot, world = scene.problem.robot, scene.problem.world
    state = robot.state(scene.q0)
    k = robot.link_names.index("panda_link4_0")
    elbow = 0.5 * (state.seg_a[k] + state.seg_b[k])
    rate = 100.0
    plant = MujocoPlant(scene.problem, rate)
    start = elbow + np.array([0.0, 0.5037, 0.0])  # no tick ends at a tangency
    world.update(start[None])
    q = scene.q0.copy()
    plant.reset(q)
    zero = np.zeros(7)
    overlaps = 0
    for tick in range(1, 101):
        center = start + np.array([0.0, -1.0, 0.0]) * tick / rate
        world.update(center[None])
        plant.apply(q, zero, zero, tick / rate)
        np.testing.assert_allclose(plant.obstacle_positions()[0], center, rtol=0, atol=1e-12)
        overlaps += coal_contact(robot, plant.measure()[0], center, radius)
    contacts = plant.summary()["contacts"]
    assert overlaps >= 15
    assert 0 <= contacts - overlaps <= 2


def test_a_box_through_the_fixed_base_is_a_contact_every_tick():
    """Contacts with the base (a geom of MuJoCo's world body) count too: the pairs are
    explicit, not left to the filters that skip two static bodies."""
    scene = free_scene(obstacles=[{"type": "box", "center": [3.0, 3.0, 3.0],
                                   "size": [0.1, 0.1, 0.1]}])
    scene.problem.world.update(np.array([[-0.05, 0.0, 0.05]]))
    plant = MujocoPlant(scene.problem, 100.0)
    q = scene.q0.copy()
    plant.reset(q)
    for k in range(10):
        plant.apply(q, np.zeros(7), np.zeros(7), (k + 1) / 100.0)
    assert plant.summary()["contacts"] == 10
    g = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "newtonapf_obstacle_0")
    assert any(g in (c.geom1, c.geom2) for c in plant.data.contact[: plant.data.ncon])


def test_robot_geoms_never_touch_each_other_in_mujoco():
    """The always-overlapping covers (robots.DEFAULT_ALLOWED) make no contact forces."""
    scene = free_scene()
    plant = MujocoPlant(scene.problem, 100.0)
    plant.reset(scene.q0)
    mujoco.mj_forward(plant.model, plant.data)
    assert plant.data.ncon == 0
    robot_geoms = {mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, f"{n}_capsule")
                   for n in ("panda_link0", "panda_link1")}
    assert -1 not in robot_geoms
    pairs = {(int(a), int(b)) for a, b in zip(plant.model.pair_geom1, plant.model.pair_geom2,
                                              strict=True)}
    assert not any(a in robot_geoms and b in robot_geoms for a, b in pairs)


def test_a_half_space_is_a_plane_and_counts_contacts():
    scene = scene_from_dict({
        "robot": {"type": "urdf", "model": "iiwa14", "q0": "home"},
        "goal": {"position": [0.4, 0.0, 0.5]},
        "obstacles": [{"type": "halfspace", "normal": [1.0, 0.0, 0.0], "offset": -0.5}],
    })
    plant = MujocoPlant(scene.problem, 100.0)
    plant.reset(scene.q0)
    plant.apply(scene.q0, np.zeros(7), np.zeros(7), 0.01)
    assert plant.summary()["contacts"] == 0
    # The same plane moved through the base: every robot geom behind x = 0.05 touches it.
    plane = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "newtonapf_obstacle_0")
    plant.model.geom_pos[plane] = [0.05, 0.0, 0.0]
    plant.apply(scene.q0, np.zeros(7), np.zeros(7), 0.02)
    assert plant.summary()["contacts"] == 1


def test_an_arm_commanded_through_a_static_sphere_is_a_contact():
    """A deliberately colliding command (no controller, no filter): joint 1 swings the
    arm rest to rest through a sphere on the hand's path. MuJoCo counts at least
    the ticks that coal sees overlapping (the measured arm, which the sphere holds back)
    and at most those within 1 mm of it plus two, and the sphere stops the arm short of its
    command (contact forces act). MuJoCo's count cannot be a constant 0."""
    radius = 0.05
    scene = free_scene(obstacles=[{"type": "sphere", "center": [3.0, 3.0, 3.0],
                                   "radius": radius}])
    robot, world = scene.problem.robot, scene.problem.world
    q0 = scene.q0.copy()
    k = robot.link_names.index("panda_hand_0")
    swing = 1.2  # [rad] of joint 1, over 1 s
    q_mid = q0 + np.eye(7)[0] * swing / 2
    s_mid = robot.state(q_mid)
    world.update((0.5 * (s_mid.seg_a[k] + s_mid.seg_b[k]))[None])  # on the hand's path
    assert not coal_contact(robot, q0, world.obstacle_positions()[0], radius)
    rate = 100.0
    plant = MujocoPlant(scene.problem, rate)
    plant.reset(q0)
    c = quintic(q0, np.zeros(7), np.zeros(7), q0 + np.eye(7)[0] * swing, np.zeros(7),
                np.zeros(7), 1.0)
    p, v, a = eval_quintic(c, np.arange(1, 101) / rate)
    overlaps = touches = 0
    center = world.obstacle_positions()[0]
    for tick in range(100):
        plant.apply(p[tick], v[tick], a[tick], (tick + 1) / rate)
        q = plant.measure()[0]
        overlaps += coal_contact(robot, q, center, radius)
        touches += coal_contact(robot, q, center, radius, within=1e-3)
    contacts = plant.summary()["contacts"]
    assert overlaps >= 10
    # While the arm presses on the sphere, MuJoCo's substeps touch it in ticks whose end
    # state coal finds clear by less than a millimetre (the contact's own give).
    assert overlaps <= contacts <= touches + 2
    assert plant.summary()["tracking_error"] > 0.05


# -- on the shipped dynamic scenes ----------------------------------------------------------


def test_panda_crossing_in_mujoco_reaches_the_goal_without_contact():
    """The shipped crossing at 100 Hz (a 5 Hz servo, the scene's own rate is 1 kHz): the
    arm in MuJoCo follows the command within 0.012 rad (6e-3 measured), with 0 contacts.
    The bound fails when the servo's feed-forward is dropped (0.064) or its sign flipped
    (0.16), when the reference holds a tick's end or start command instead of the quintic
    (0.028, 0.026), and without gravity compensation (0.049)."""
    scene = load_scene(SCENES / "panda_crossing.toml")
    result, plant = run_scene(scene, 100.0, 10.0)
    s = simulation_summary(result)
    assert s["converged"] and s["reason"] == "goal" and s["violations"] == 0
    assert s["contacts"] == 0
    # The tracking error is the recorded command against MuJoCo's measured state.
    assert s["tracking_error"] == pytest.approx(np.abs(result.q_cmd - result.q).max(),
                                                rel=1e-12)
    assert 0.0 < s["tracking_error"] < 0.012
    # The spheres did cross the arm's workspace (the run passed them).
    assert result.t[-1] > 2.0


def test_iiwa_sweep_in_mujoco_holds_the_goal_without_contact_and_the_mocap_follows():
    scene = load_scene(SCENES / "iiwa_sweep.toml")
    rate, motion = 50.0, scene.motion  # a 2.5 Hz servo: a harder test than 1 kHz
    seen = []

    class Recording(MujocoPlant):
        def apply(self, q, qd, qdd, t):
            super().apply(q, qd, qdd, t)
            seen.append((t, self.obstacle_positions(), motion.world.obstacle_positions()))

    plant = Recording(scene.problem, rate)
    result, _ = run_scene(scene, rate, 6.5, hold=True, plant=plant)
    s = simulation_summary(result)
    assert s["converged"] and s["violations"] == 0 and s["contacts"] == 0
    assert 0.0 < s["tracking_error"] < 0.03
    assert len(seen) == result.ticks
    for t, mocap, world in seen:
        expected = motion.motions[0].position(t)
        np.testing.assert_allclose(mocap[0], expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(world[0], expected, rtol=0, atol=1e-12)
    # The sphere went past the arm's plane y = 0 (at t = 3.2 s).
    assert seen[-1][1][0][1] < -0.3


def test_a_sphere_too_fast_to_avoid_is_a_contact_and_the_run_fails(tmp_path, capsys):
    """A 4 m/s sphere at the elbow: the controller cannot get away, MuJoCo sees it."""
    scene = free_scene()
    state = scene.problem.robot.state(scene.q0)
    k = scene.problem.robot.link_names.index("panda_link4_0")
    elbow = 0.5 * (state.seg_a[k] + state.seg_b[k])
    path = tmp_path / "hit.toml"
    path.write_text(
        '[robot]\ntype = "urdf"\nmodel = "panda"\n'
        f"q0 = {READY}\n"
        "[goal]\nposition = [0.3, 0.0, 0.6]\n"
        '[[obstacles]]\ntype = "sphere"\nradius = 0.05\n'
        f"center = {(elbow + [0.0, 0.8, 0.0]).tolist()}\nvelocity = [0.0, -4.0, 0.0]\n"
    )
    js = tmp_path / "s.json"
    code = main(["simulate", str(path), "--physics", "mujoco", "--rate", "100",
                 "--duration", "0.25", "--json", str(js), "--quiet"])
    s = json.loads(js.read_text())
    assert s["contacts"] > 0 and code == 1
    assert f"contacts {s['contacts']} ticks" in capsys.readouterr().out


def test_a_contact_between_ticks_fails_a_run_that_reached_the_goal(tmp_path, capsys):
    """A 50 m/s sphere jumps through the elbow between two ticks at 100 Hz: every tick's
    clearance is positive and the hand holds the goal, but MuJoCo's substeps see the
    contact, and the run exits 1."""
    scene = free_scene()
    robot = scene.problem.robot
    state = robot.state(scene.q0)
    k = robot.link_names.index("panda_link4_0")
    elbow = 0.5 * (state.seg_a[k] + state.seg_b[k])
    path = tmp_path / "between.toml"
    path.write_text(
        '[robot]\ntype = "urdf"\nmodel = "panda"\n'
        f"q0 = {READY}\n"
        f"[goal]\nposition = {state.p_world_ee.tolist()}\n"
        '[[obstacles]]\ntype = "sphere"\nradius = 0.05\n'
        f"center = {(elbow + [0.0, 0.27, 0.0]).tolist()}\nvelocity = [0.0, -50.0, 0.0]\n"
    )
    js = tmp_path / "s.json"
    code = main(["simulate", str(path), "--physics", "mujoco", "--rate", "100", "--hold",
                 "--duration", "0.3", "--json", str(js), "--quiet"])
    s = json.loads(js.read_text())
    assert s["converged"] and s["violations"] == 0 and s["min_clearance"] > 0
    assert s["contacts"] >= 1
    assert code == 1


# -- the CLI -----------------------------------------------------------------------------------


def test_cli_physics_flag_reports_the_plants_keys(tmp_path, capsys):
    js = tmp_path / "s.json"
    code = main(["simulate", str(SCENES / "panda_crossing.toml"), "--physics", "mujoco",
                 "--rate", "100", "--duration", "0.3", "--json", str(js), "--quiet"])
    s = json.loads(js.read_text())
    assert code == 1 and s["reason"] == "duration" and s["ticks"] == 30
    assert s["contacts"] == 0 and 0.0 < s["tracking_error"] < 0.02
    out = capsys.readouterr().out
    assert "physics         contacts 0 ticks, tracking error" in out
    # The default is the kinematic loop: no physics keys, no physics line.
    js2 = tmp_path / "k.json"
    main(["simulate", str(SCENES / "panda_crossing.toml"), "--rate", "100", "--duration", "0.3",
          "--json", str(js2), "--quiet"])
    k = json.loads(js2.read_text())
    assert "contacts" not in k and "tracking_error" not in k
    assert "physics" not in capsys.readouterr().out


@pytest.mark.parametrize("name", ["planar_dynamic", "chain20_spheres"])
def test_cli_refuses_a_robot_mujoco_cannot_model(name, capsys):
    code = main(["simulate", str(SCENES / f"{name}.toml"), "--physics", "mujoco"])
    # A cold kernel cache adds its one-line compile notice first; the error is one line.
    err = "".join(line for line in capsys.readouterr().err.splitlines(keepends=True)
                  if not line.startswith("newtonapf: compiling"))
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("newtonapf: error: robot.type: ")
    with pytest.raises(InputError, match="robot.type"):
        MujocoPlant(load_scene(SCENES / f"{name}.toml").problem, 100.0)


def test_without_mujoco_the_flag_is_one_line_naming_the_extra(tmp_path):
    """Run where ``import mujoco`` fails as it does when it is not installed."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"  # import mujoco -> ImportError
        "try:\n"
        "    import newtonapf.control.physics\n"
        "except ImportError as e:\n"
        "    print(e)\n"
        "from newtonapf.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    # The scene does not exist: the missing extra is reported first, before anything runs.
    r = subprocess.run([sys.executable, "-c", code, "simulate", str(tmp_path / "none.toml"),
                        "--physics", "mujoco"], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stderr == ("newtonapf: error: --physics mujoco needs mujoco: "
                        "pip install 'newtonapf[physics]'\n")
    assert "pip install 'newtonapf[physics]'" in r.stdout  # the API's ImportError says it too
