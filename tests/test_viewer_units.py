"""The viewer without a browser: the command, the live loop's rules, replay files, geometry."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("viser")

from newtonapf.cli import main  # noqa: E402
from newtonapf.errors import InputError  # noqa: E402
from newtonapf.geometry.shapes import Capsule, HalfSpace  # noqa: E402
from newtonapf.scene import load_scene  # noqa: E402
from newtonapf.scenes import __path__ as _scenes  # noqa: E402
from newtonapf.viewer.geometry import (  # noqa: E402
    capsule_mesh,
    capsule_pose,
    frame_camera,
    quat_from_matrix,
    quat_z_to,
)
from newtonapf.viewer.live import LiveLoop  # noqa: E402
from newtonapf.viewer.replay import read_trajectory  # noqa: E402
from newtonapf.viewer.server import is_loopback  # noqa: E402

SCENES = list(_scenes)[0]
CROSSING = os.path.join(SCENES, "panda_crossing.toml")
IIWA = os.path.join(SCENES, "iiwa_spheres.toml")


def _matrix(wxyz) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    w, x, y, z = wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def _wait(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return bool(cond())


def test_importing_the_cli_does_not_import_viser():
    code = "import sys, newtonapf.cli; print('viser' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_port_in_use_is_one_line_and_exit_2(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code = main(["view", CROSSING, "--port", str(port)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "not free" in err and str(port) in err


def test_a_network_host_says_anyone_there_can_control_the_scene(capsys):
    with socket.socket() as s:
        s.bind(("0.0.0.0", 0))
        s.listen()
        code = main(["view", CROSSING, "--host", "0.0.0.0", "--port", str(s.getsockname()[1])])
    err = capsys.readouterr().err
    assert code == 2
    assert ("newtonapf: warning: serving on 0.0.0.0, not on loopback: anyone who can reach "
            "it can see the scene, move its obstacles and its goal, and start plans") in err


@pytest.mark.parametrize(("host", "loop"), [("127.0.0.1", True), ("localhost", True),
                                            ("::1", True), ("0.0.0.0", False),
                                            ("192.168.1.4", False)])
def test_loopback_hosts(host, loop):
    assert is_loopback(host) is loop


def test_quaternions_turn_z_onto_the_direction_and_round_trip_matrices():
    rng = np.random.default_rng(3)
    for u in [*rng.normal(size=(20, 3)), np.array([0, 0, -1.0]), np.array([0, 0, 2.0])]:
        r = _matrix(quat_z_to(u))
        assert np.allclose(r @ [0, 0, 1], u / np.linalg.norm(u), atol=1e-12)
    from scipy.spatial.transform import Rotation

    for r in Rotation.random(20, random_state=4).as_matrix():
        assert np.allclose(_matrix(quat_from_matrix(r)), r, atol=1e-12)


def test_the_capsule_mesh_lies_on_the_capsule_and_faces_outwards():
    c = Capsule([0.1, 0.2, 0.3], [0.4, -0.2, 0.6], 0.07)
    v, f = capsule_mesh(0.5 * c.length, c.radius)
    wxyz, p = capsule_pose(c)
    world = v @ _matrix(wxyz).T + p
    ab = c.b - c.a
    t = np.clip((world - c.a) @ ab / (ab @ ab), 0, 1)
    d = np.linalg.norm(world - (c.a + t[:, None] * ab), axis=1)
    assert np.allclose(d, c.radius, atol=1e-12)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    keep = np.linalg.norm(n, axis=1) > 1e-12
    centroid = v[f].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", n[keep], centroid[keep]) > 0)


def test_the_camera_frames_from_outside_every_half_space():
    scene = load_scene(os.path.join(SCENES, "iiwa_pose.toml"))
    robot = scene.problem.robot
    shapes = robot.link_shapes(robot.state(scene.q0)) + [
        s for g in scene.problem.world.obstacles for s in g.shapes()]
    cam = frame_camera(shapes, planar=False)
    walls = [s for s in shapes if isinstance(s, HalfSpace)]
    assert walls
    assert all(w.normal @ cam.position > w.offset for w in walls)


def test_read_trajectory_tells_plan_and_simulate_files_apart(tmp_path):
    plan = tmp_path / "plan.csv"
    plan.write_text("iteration,q1,q2\n0,0.1,0.2\n1,0.3,0.4\n2,0.5,0.6\n")
    sim = tmp_path / "sim.csv"
    sim.write_text("t,q1,q2\n0.0,0.1,0.2\n0.5,0.3,0.4\n")
    p = read_trajectory(plan, 2)
    assert p.t is None and np.allclose(p.q[-1], [0.5, 0.6])
    assert np.allclose(p.times(fps=4.0), [0.0, 0.25, 0.5])
    s = read_trajectory(sim, 2)
    assert np.allclose(s.times(fps=4.0), [0.0, 0.5])
    with pytest.raises(InputError, match="q3"):
        read_trajectory(plan, 3)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1,q2\n0.0,0.1,nan\n")
    with pytest.raises(InputError, match="finite"):
        read_trajectory(bad, 2)


def test_a_dragged_obstacle_leaves_its_script_until_reset():
    scene = load_scene(CROSSING)
    speed = scene.motion.motions[1].velocity(0.0)
    loop = LiveLoop(scene)
    loop.start()
    try:
        assert _wait(lambda: loop.snapshot.t > 0.2, 10)
        drop = np.array([0.3, 0.6, 0.9])
        loop.move_obstacle(0, drop)
        assert _wait(lambda: 0 in loop.dragged, 5)
        a = loop.snapshot
        assert _wait(lambda: loop.snapshot.t > a.t + 0.2, 10)
        b = loop.snapshot
        assert np.allclose(b.references[0], drop)  # stays where it was dropped
        # the other one keeps its script: moved by speed * elapsed scene time
        assert np.allclose(b.references[1] - a.references[1], speed * (b.t - a.t), atol=2e-3)
        loop.reset()
        assert _wait(lambda: not loop.dragged and loop.snapshot.t < 0.1, 5)
        s = loop.snapshot
        # placed at the start of the last tick
        assert np.allclose(s.references[0], scene.motion.motions[0].position(s.t - loop.dt))
    finally:
        loop.stop()
    assert not loop.alive


def test_pause_step_and_method_switch():
    loop = LiveLoop(load_scene(IIWA))
    loop.set_paused(True)
    loop.start()
    try:
        time.sleep(0.2)
        n = loop.controller.ticks
        assert n == 0
        loop.step_once()
        assert _wait(lambda: loop.controller.ticks == 1, 5)
        time.sleep(0.1)
        assert loop.controller.ticks == 1
        loop.set_method("gd")
        assert _wait(lambda: loop.controller.method == "gd", 5)
        assert _wait(lambda: loop.snapshot.method == "gd", 5)
    finally:
        loop.stop()


def test_the_plan_button_plans_a_scene_built_from_a_table():
    """A scene with no file (its config holds None for the goal's orientation) plans."""
    import tomllib

    from newtonapf.scene import scene_from_dict
    from newtonapf.viewer.app import LiveViewer

    with open(IIWA, "rb") as f:
        table = tomllib.load(f)
    scene = scene_from_dict(table)
    assert scene.path is None and scene.config["goal"].get("orientation", 0) is None
    with LiveViewer(scene, port=0) as v:
        assert _wait(lambda: v.loop.snapshot.ticks > 10, 10)
        v.loop.request_plan()
        assert _wait(lambda: v.loop.snapshot.plan_path is not None
                     or "fail" in v.loop.snapshot.plan_status
                     or "error" in v.loop.snapshot.plan_status, 120), v.loop.snapshot
        assert v.loop.snapshot.plan_path is not None, v.loop.snapshot.plan_status


def test_the_plan_button_plans_off_the_loop_thread():
    scene = load_scene(IIWA)
    import threading

    from newtonapf.viewer.app import LiveViewer

    with LiveViewer(scene, port=0) as v:
        # The viewer's own planner, held at its start until the loop is seen ticking:
        # a plan that finished between two snapshots would hide its "planning" status.
        release, real = threading.Event(), v.loop.planner

        def held(*args):
            release.wait(30)
            return real(*args)

        v.loop.planner = held
        assert _wait(lambda: v.loop.snapshot.ticks > 10, 10)
        v.loop.request_plan()
        assert _wait(lambda: v.loop.snapshot.plan_status.startswith("planning"), 10)
        ticks = v.loop.snapshot.ticks
        # The loop runs on while the plan is in progress: it is not on the loop thread.
        assert _wait(lambda: v.loop.snapshot.ticks > ticks + 10, 10), v.loop.snapshot
        release.set()
        assert _wait(lambda: v.loop.snapshot.plan_path is not None, 120), v.loop.snapshot
        s = v.loop.snapshot
        assert "goal" in s.plan_status
        # The path starts at the end effector where the plan started and is a real path.
        assert s.plan_path.shape[1] == 3 and len(s.plan_path) > 2
        assert _wait(lambda: v.drawer.path is not None, 5)
