"""Attachments: tools and held objects as link capsules (``Robot.attach``, ``[[robot.attached]]``).

The attached capsule's world pose is held against pinocchio's own frame placement, its
point Jacobian against finite differences; a box's cover against the box's points; the
self pairs against the adjacency rule written out here; and a held box next to a
sphere against the exact point/box distance, along the planner's and the controller's
joint paths, with and without the attachment.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest
import tomllib

from brute import point_segment_distance
from newtonapf import solve
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.geometry.shapes import Box, Capsule, Sphere
from newtonapf.scene import scene_from_dict

pin = pytest.importorskip("pinocchio")

from newtonapf.control.simulate import simulate  # noqa: E402
from newtonapf.kinematics.pinocchio_robot import PinocchioRobot  # noqa: E402
from newtonapf.robots import load_robot  # noqa: E402
from newtonapf.summary import closest_approach  # noqa: E402


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    t = np.eye(4)
    t[:3, :3] = pin.Quaternion(*(q / np.linalg.norm(q))).matrix()
    t[:3, 3] = rng.uniform(-0.1, 0.1, 3)
    return t


def _frame_pose(robot: PinocchioRobot, q: np.ndarray, frame: str) -> np.ndarray:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(frame)].homogeneous


def _world(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    return t[:3, :3] @ p + t[:3, 3]


# ---------------------------------------------------------------- kinematics


def test_the_attached_capsules_follow_their_frames_as_pinocchio_places_them():
    rng = np.random.default_rng(3)
    robot = load_robot("panda")
    l0 = robot.n_links
    cap = Capsule([0.01, 0.02, 0.0], [0.0, -0.03, 0.12], 0.02)
    ball = Sphere([0.05, 0.0, 0.01], 0.04)
    t_cap, t_ball = _random_pose(rng), _random_pose(rng)
    assert robot.attach("panda_hand_tcp", cap, t_cap, name="tool") == "tool"
    assert robot.attach("panda_link4", ball, t_ball) == "attached_1"
    assert robot.link_names[l0:] == ("tool", "attached_1")
    np.testing.assert_array_equal(robot.radii[l0:], [0.02, 0.04])
    for _ in range(5):
        q = robot.random_configuration(rng)
        s = robot.state(q)
        tf = _frame_pose(robot, q, "panda_hand_tcp") @ t_cap
        np.testing.assert_allclose(s.seg_a[l0], _world(tf, cap.a), atol=1e-12)
        np.testing.assert_allclose(s.seg_b[l0], _world(tf, cap.b), atol=1e-12)
        tb = _frame_pose(robot, q, "panda_link4") @ t_ball
        np.testing.assert_allclose(s.seg_a[l0 + 1], _world(tb, ball.center), atol=1e-12)
        np.testing.assert_allclose(s.seg_b[l0 + 1], _world(tb, ball.center), atol=1e-12)


def test_the_point_jacobian_of_an_attached_capsule_is_the_derivative_of_its_points():
    rng = np.random.default_rng(4)
    robot = load_robot("panda")
    i = robot.n_links
    robot.attach("panda_hand_tcp", Capsule([0.0, 0.0, 0.0], [0.0, 0.05, 0.25], 0.02),
                 _random_pose(rng))
    h = 1e-6
    for _ in range(5):
        q = robot.random_configuration(rng, margin=0.01)
        u = float(rng.uniform())

        def point(qq, u=u):
            s = robot.state(qq)
            return s.seg_a[i] + u * (s.seg_b[i] - s.seg_a[i])

        jac = robot.state(q).point_jacobians(np.array([i]), point(q)[None])[0]
        fd = np.column_stack([(point(q + h * e) - point(q - h * e)) / (2 * h)
                              for e in np.eye(robot.nq)])
        np.testing.assert_allclose(jac, fd, atol=1e-8)
        assert np.abs(jac).max() > 0.1  # the tool moves with the arm


@pytest.mark.parametrize("half", [[0.03, 0.15, 0.05], [0.1, 0.1, 0.01], [0.04, 0.04, 0.04]],
                         ids=["bar", "plate", "cube"])
def test_a_box_is_covered_by_the_capsule_along_its_longest_axis(half):
    rng = np.random.default_rng(5)
    robot = load_robot("panda")
    i = robot.n_links
    half = np.array(half)
    h = np.sort(half)
    rot = pin.Quaternion(*(lambda v: v / np.linalg.norm(v))(rng.normal(size=4))).matrix()
    box = Box([0.0, 0.01, 0.1], half, rot)
    pose = _random_pose(rng)
    robot.attach("panda_hand_tcp", box, pose, name="held")
    # The documented inflation: radius sqrt(h2^2 + h3^2), the axis the longest side.
    assert robot.radii[i] == pytest.approx(math.hypot(h[0], h[1]), rel=1e-6)
    q = robot.random_configuration(rng)
    s = robot.state(q)
    assert np.linalg.norm(s.seg_b[i] - s.seg_a[i]) == pytest.approx(2 * h[2], rel=1e-6)
    t = _frame_pose(robot, q, "panda_hand_tcp") @ pose
    local = rng.uniform(-1, 1, (2000, 3))
    local[:8] = [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    pts = np.array([_world(t, box.center + rot @ (u * half)) for u in local])
    d = point_segment_distance(s.seg_a[i][None], s.seg_b[i][None], pts)
    assert d.max() <= robot.radii[i] * (1 + 1e-9)
    assert d[:8].max() == pytest.approx(robot.radii[i], rel=1e-6)  # the corners touch it


# ---------------------------------------------------------------- pairs


def _adjacent(robot: PinocchioRobot, a: int, b: int) -> bool:
    ja, jb = int(robot.link_joint[a]), int(robot.link_joint[b])
    parents = robot.model.parents
    return ja == jb or parents[ja] == jb or parents[jb] == ja


def test_self_pairs_take_the_attachment_but_not_its_own_and_adjacent_links():
    robot = load_robot("panda")
    i = robot.n_links
    robot.attach("panda_hand_tcp", Sphere([0.0, 0.0, 0.1], 0.03), name="ball")
    partners = {int(b if a == i else a) for a, b in robot.self_pairs if i in (a, b)}
    expected = {k for k in range(i) if not _adjacent(robot, i, k)}
    assert partners == expected
    # Its own link (the hand and link 7, joint 7) and link 6 (the parent joint) are out.
    names = {robot.link_frames[k] for k in partners}
    assert not names & {"panda_hand", "panda_link7", "panda_link6"}
    assert {"panda_link0", "panda_link3", "panda_link5"} <= names
    # allowed_collisions may name it: exactly that pair goes.
    other = PinocchioRobot(robot.model, robot.collision_model, robot.ee_frame,
                           [*robot.allowed_pairs, ("ball", "panda_link5")],
                           attached=robot.attached)
    gone = {tuple(p) for p in robot.self_pairs.tolist()} - {
        tuple(p) for p in other.self_pairs.tolist()}
    assert {other.link_frames[j] for pair in gone for j in pair} == {"ball", "panda_link5"}
    assert len(gone) == sum(f == "panda_link5" for f in robot.link_frames)


def test_allowed_globs_name_the_attachment_and_the_link_it_rides_on_does_not():
    base = {"robot": {"type": "urdf", "model": "panda", "attached": [
        {"type": "sphere", "frame": "panda_hand_tcp", "radius": 0.03, "name": "ball"}]},
        "goal": {"position": [0.5, -0.3, 0.4]},
        "obstacles": [{"type": "sphere", "center": [0.6, 0.6, 0.2], "radius": 0.05}]}
    scene = scene_from_dict({**base, "allowed": [{"link": "ba*", "obstacle": 0}]})
    names = scene.problem.robot.link_names
    assert [names[k] for k in np.flatnonzero(scene.problem.world.allowed[:, 0])] == ["ball"]
    scene = scene_from_dict({**base, "allowed": [{"link": "panda_hand", "obstacle": 0}]})
    allowed = [names[k] for k in np.flatnonzero(scene.problem.world.allowed[:, 0])]
    assert allowed == ["panda_hand_0", "panda_hand_1"]
    # robot.allowed_collisions names it too.
    pairs = {tuple(p) for p in scene.problem.robot.self_pairs.tolist()}
    ball, link5 = names.index("ball"), names.index("panda_link5_0")
    assert (link5, ball) in pairs
    robot = {**base["robot"], "allowed_collisions": [["ball", "panda_link5"]]}
    scene = scene_from_dict({**base, "robot": robot})
    assert (link5, ball) not in {tuple(p) for p in scene.problem.robot.self_pairs.tolist()}
    assert scene.config["robot"]["allowed_collisions"] == [["ball", "panda_link5"]]


# ---------------------------------------------------------------- a held box, kept clear

HALF = np.array([0.02, 0.02, 0.15])  # the held rod: 4 x 4 x 30 cm, along the tcp's z
RADIUS = 0.05


def _rod_scene(attached: bool, control: dict | None = None):
    robot = {"type": "urdf", "model": "panda"}
    if attached:
        robot["attached"] = [{"type": "box", "frame": "panda_hand_tcp", "name": "rod",
                              "size": (2 * HALF).tolist(), "position": [0.0, 0.0, HALF[2]]}]
    home = load_robot("panda")
    q0 = np.array(scene_from_dict({"robot": {"type": "urdf", "model": "panda"},
                                   "goal": {"position": [0.3, 0.0, 0.5]}}).q0)
    tcp = home.state(q0).p_world_ee  # the tcp points down (-z): the rod hangs below it
    goal = tcp + [0.0, -0.45, 0.0]
    post = tcp + [0.0, -0.225, -0.2]  # halfway, across the rod's sweep
    d = {"robot": robot, "goal": {"position": goal.tolist()},
         "obstacles": [{"type": "sphere", "center": post.tolist(), "radius": RADIUS,
                        "name": "post"}],
         "solver": {"max_iterations": 300}}
    if control is not None:
        d["control"] = control
    return scene_from_dict(d), post


def _dense(qs: np.ndarray) -> list[np.ndarray]:
    """The straight joint path through the rows of ``qs``, 20 samples a step."""
    return [qa + t * (qb - qa) for qa, qb in zip(qs[:-1], qs[1:], strict=True)
            for t in np.linspace(0.0, 1.0, 21)] or list(qs)


def _rod_distance(robot: PinocchioRobot, qs: np.ndarray, post: np.ndarray) -> float:
    """Least exact distance from the post's surface to the held box along the joint path."""
    dense = _dense(qs)
    data = robot.model.createData()
    fid = robot.model.getFrameId("panda_hand_tcp")
    best = math.inf
    for q in dense:
        pin.framesForwardKinematics(robot.model, data, q)
        t = data.oMf[fid]
        c = t.rotation.T @ (post - t.translation) - [0.0, 0.0, HALF[2]]  # in the box frame
        best = min(best, float(np.linalg.norm(c - np.clip(c, -HALF, HALF))) - RADIUS)
    return best


def test_the_planner_keeps_a_held_box_clear_of_an_obstacle():
    plain, post = _rod_scene(attached=False)
    bare = solve(plain.problem, plain.q0, plain.settings)
    robot = load_robot("panda")
    assert _rod_distance(robot, bare.q, post) < 0.0  # the rod goes through the post
    held, _ = _rod_scene(attached=True)
    res = solve(held.problem, held.q0, held.settings)
    rho0 = held.problem.rho0
    assert _rod_distance(robot, res.q, post) >= rho0
    assert _rod_distance(robot, res.q, post) < held.config["field"]["rho1"]  # it was near
    closest = closest_approach(res, held.problem)[0]
    assert closest.pair == "rod/obstacles[0] (post)" and closest.clearance > 0.0
    # The compiled kernels took the attachment (the run above was on them).
    assert held.problem._kernel is not None


def test_the_controller_keeps_a_held_box_clear_on_its_compiled_tick():
    control = {"rate": 100, "duration": 3.0, "hold": True}
    robot = load_robot("panda")
    out = {}
    for attached in (False, True):
        scene, post = _rod_scene(attached, control)
        ctl = scene.controller()
        assert ctl.fused is not None  # the compiled tick, fed the robot's capsule tables
        res = simulate(scene.problem, scene.q0, ctl, duration=3.0, hold=True, tolerance=0.01)
        out[attached] = (_rod_distance(robot, np.asarray(res.q), post), res, scene)
    assert out[False][0] < 0.0
    dist, res, scene = out[True]
    assert dist >= scene.problem.rho0 and res.violations == 0
    assert dist < scene.config["field"]["rho1"]


def test_a_goal_that_puts_a_held_ball_inside_an_obstacle_is_refused_naming_it():
    from newtonapf.errors import UnreachableGoalError

    d = {"robot": {"type": "urdf", "model": "panda"}, "goal": {"position": [0.5, -0.3, 0.4]},
         "obstacles": [{"type": "sphere", "center": [0.5, -0.3, 0.285], "radius": 0.05}]}
    scene_from_dict(d)  # the hand alone may go there: 6.5 cm above the sphere
    d["robot"]["attached"] = [{**BALL, "radius": 0.05, "name": "ball"}]
    with pytest.raises(UnreachableGoalError, match="ball \\(radius 0.05 m\\) would be inside"):
        scene_from_dict(d)


# ---------------------------------------------------------------- run time and round trips


def test_attaching_to_a_robot_in_a_world_is_refused_and_a_copy_takes_it():
    scene, _ = _rod_scene(attached=True)
    robot = scene.problem.robot
    with pytest.raises(InputError) as info:
        robot.attach("panda_hand_tcp", Sphere([0.0, 0.0, 0.0], 0.02))
    assert info.value.field == "Robot.attach" and "robot.copy()" in str(info.value)
    with pytest.raises(InputError):
        robot.detach("rod")
    other = robot.copy()
    assert other.link_names == robot.link_names
    np.testing.assert_array_equal(other.self_pairs, robot.self_pairs)
    other.attach("panda_hand_tcp", Sphere([0.0, 0.0, 0.0], 0.02), name="extra")
    assert other.n_links == robot.n_links + 1
    other.detach("extra")
    np.testing.assert_array_equal(other.self_pairs, robot.self_pairs)
    np.testing.assert_array_equal(other.radii, robot.radii)
    # The validated robot table builds the same robot again (fresh problems do that).
    goal = {k: v for k, v in scene.config["goal"].items() if v is not None}
    again = scene_from_dict({"robot": scene.config["robot"], "goal": goal})
    assert again.problem.robot.link_names == robot.link_names
    np.testing.assert_array_equal(again.problem.robot.radii, robot.radii)
    # And so does a fresh problem (the controller's fallback plans in those).
    fresh = scene.fresh_problem()
    assert fresh.robot.link_names == robot.link_names and fresh.robot is not robot
    np.testing.assert_array_equal(fresh.robot.self_pairs, robot.self_pairs)


def test_the_goal_frame_moved_by_the_scene_keeps_the_attachments():
    scene = scene_from_dict({"robot": {"type": "chain", "links": 4, "attached": [
        {"type": "capsule", "frame": "tip", "a": [0, 0, 0], "b": [0.1, 0, 0], "radius": 0.01}]},
        "goal": {"position": [0.25, 0.1, 0.1], "frame": "link_4"}})
    assert scene.problem.robot.ee_frame == "link_4"
    assert scene.problem.robot.link_names[-1] == "attached_0"


# ---------------------------------------------------------------- messages

PANDA = {"robot": {"type": "urdf", "model": "panda"}, "goal": {"position": [0.5, -0.3, 0.4]}}


def _with(entry: dict) -> dict:
    d = copy.deepcopy(PANDA)
    d["robot"]["attached"] = [entry]
    return d


BALL = {"type": "sphere", "frame": "panda_hand_tcp", "radius": 0.03}


@pytest.mark.parametrize("entry, field, words", [
    ({**BALL, "frame": "hand"}, "robot.attached[0].frame", "valid choices: "),
    ({**BALL, "radius": 0.0}, "robot.attached[0].radius", "must be > 0 [m], got 0"),
    ({**BALL, "radius": -0.1}, "robot.attached[0].radius", "must be > 0 [m], got -0.1"),
    ({**BALL, "radius": math.nan}, "robot.attached[0].radius", "must be finite [m], got nan"),
    ({**BALL, "position": [0.0, math.nan, 0.0]}, "robot.attached[0].position[1]",
     "must be finite [m]"),
    ({**BALL, "orientation": [0, 0, 0, 0]}, "robot.attached[0].orientation", "zero norm"),
    ({**BALL, "raduis": 0.03}, "robot.attached[0].raduis",
     "valid choices: frame, name, orientation, position, radius, type"),
    ({**BALL, "size": [0.1, 0.1, 0.1]}, "robot.attached[0].size", "valid choices: "),
    ({"type": "box", "frame": "panda_hand_tcp", "size": [0.1, 0.0, 0.1]},
     "robot.attached[0].size[1]", "must be > 0 [m], got 0"),
    ({"type": "capsule", "frame": "panda_hand_tcp", "a": [0, 0, 0], "radius": 0.02},
     "robot.attached[0].b", "is required; expected 3 numbers [m]"),
    ({**BALL, "type": "cylinder"}, "robot.attached[0].type",
     "valid choices: box, capsule, sphere"),
    ({**BALL, "name": "panda_link3"}, "robot.attached[0].name", "already a link"),
    ({"frame": "panda_hand_tcp", "radius": 0.03}, "robot.attached[0].type",
     "is required; one of sphere, capsule, box"),
])
def test_a_bad_attachment_is_one_line_naming_its_key(entry, field, words):
    with pytest.raises(InputError) as info:
        scene_from_dict(_with(entry))
    assert info.value.field == field, str(info.value)
    assert words in str(info.value) and "\n" not in str(info.value)
    if field.endswith(".frame"):
        assert isinstance(info.value, UnknownNameError)
        assert "panda_hand_tcp" in info.value.choices


def test_planar_chains_refuse_attachments_in_a_scene_and_in_code():
    d = {"robot": {"type": "planar", "links": 3, "link_length": 0.3,
                   "attached": [BALL]}, "goal": {"position": [0.3, 0.5]}}
    with pytest.raises(InputError, match=r"^robot.attached: needs a spatial robot"):
        scene_from_dict(d)
    del d["robot"]["attached"]
    planar = scene_from_dict(d).problem.robot.__class__(0.3, n_links=3)
    with pytest.raises(InputError, match=r"^Robot.attach: a PlanarChain takes no attachments"):
        planar.attach("tip", Sphere([0.0, 0.0], 0.01))


@pytest.mark.parametrize("args, field", [
    (("panda_hand_tcp", Sphere([0.0, 0.0, 0.0], 0.0)), "Robot.attach.shape.radius"),
    (("panda_hand_tcp", Capsule([0.0, 0.0, math.inf], [0, 0, 0], 0.1)), "Robot.attach.shape.a"),
    (("panda_hand_tcp", Box([0, 0, 0], [0.1, 0.1, 0.1], 2 * np.eye(3))),
     "Robot.attach.shape.rotation"),
    (("panda_hand_tcp", "a ball"), "Robot.attach.shape"),
    (("panda_hand_tcp", Sphere([0.0, 0.0, 0.0], 0.1), np.diag([1.0, 1.0, 1.0, 2.0])),
     "Robot.attach.pose"),
    (("panda_hand_tcp", Sphere([0.0, 0.0, 0.0], 0.1), np.eye(3)), "Robot.attach.pose"),
    (("nowhere", Sphere([0.0, 0.0, 0.0], 0.1)), "Robot.attach.frame"),
])
def test_robot_attach_checks_its_arguments(args, field):
    robot = load_robot("panda")
    before = robot.n_links
    with pytest.raises(InputError) as info:
        robot.attach(*args)
    assert info.value.field == field, str(info.value)
    assert robot.n_links == before
    with pytest.raises(UnknownNameError, match="Robot.detach.name"):
        robot.detach("nothing")


# ---------------------------------------------------------------- the docs' example


def _docs_example(name: str) -> dict:
    text = (Path(__file__).resolve().parents[1] / "docs" / "scenes.md").read_text()
    m = re.search(rf"<!-- example: {name} -->\n```toml\n(.*?)```", text, re.S)
    assert m, f"docs/scenes.md has no example {name}"
    return tomllib.loads(m.group(1))


def test_the_docs_held_box_example_plans_and_its_claims_hold():
    d = _docs_example("panda_held_box")
    scene = scene_from_dict(d)
    robot = scene.problem.robot
    assert robot.link_names[-2:] == ("suction", "held_box")
    assert robot.radii[-1] == pytest.approx(math.hypot(0.03, 0.03), rel=1e-6)
    for i in (robot.n_links - 2, robot.n_links - 1):
        partners = {robot.link_frames[int(b if a == i else a)]
                    for a, b in robot.self_pairs if i in (a, b)}
        assert partners == {f"panda_link{k}" for k in range(6)}
    res = solve(scene.problem, scene.q0, scene.settings)
    assert res.converged
    # The goal that puts the cover within rho1 of the table stops short of it.
    d["goal"]["position"] = [0.55, 0.0, 0.45]
    low = scene_from_dict(d)
    res = solve(low.problem, low.q0, low.settings)
    assert not res.converged and res.clearance_links.min() > 0.0
    assert closest_approach(res, low.problem)[0].clearance > 0.0


def test_the_compiled_kernels_agree_with_the_reference_path_on_an_attached_robot(monkeypatch):
    from test_kernels_spatial import compare, make_problem, twins

    rng = np.random.default_rng(8)
    robot = load_robot("panda")
    robot.attach("panda_hand_tcp", Box([0.0, 0.0, 0.1], [0.02, 0.03, 0.1], np.eye(3)),
                 _random_pose(rng), name="held")
    robot.attach("panda_link4", Sphere([0.05, 0.0, 0.0], 0.04), name="pad")
    q0 = np.array([0.2, -0.3, 0.1, -2.0, 0.1, 1.8, 0.6])
    fast, ref = twins(make_problem(robot, q0, rng), monkeypatch)
    held = robot.link_names.index("held")
    rows = 0
    for _ in range(6):
        q = q0 + rng.normal(scale=0.1, size=robot.nq)
        rows += compare(fast, ref, q)
        # The attachment is one of the compiled clearances, as the reference computes it.
        np.testing.assert_allclose(fast.evaluate(q).clearance.links[held],
                                   ref.evaluate(q).clearance.links[held], atol=1e-13)
    assert rows > 0


def test_mujoco_physics_carries_the_attachment_and_sees_its_contacts():
    mujoco = pytest.importorskip("mujoco")
    from newtonapf.control.physics import MujocoPlant

    plain, post = _rod_scene(attached=False)
    bare = solve(plain.problem, plain.q0, plain.settings)
    robot = load_robot("panda")
    # The bare run's configuration where the rod would be deepest in the post.
    q = min(_dense(bare.q), key=lambda qq: _rod_distance(robot, qq[None], post))
    assert _rod_distance(robot, q[None], post) < 0.0
    held, _ = _rod_scene(attached=True)
    plant = MujocoPlant(held.problem, 100.0)
    plant.reset(q)
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "rod")
    assert gid >= 0
    s = held.problem.robot.state(q)
    i = held.problem.robot.link_names.index("rod")
    np.testing.assert_allclose(d.geom_xpos[gid], 0.5 * (s.seg_a[i] + s.seg_b[i]), atol=1e-9)
    touching = {int(g) for c in d.contact[:d.ncon] for g in (c.geom1, c.geom2)}
    assert gid in touching
