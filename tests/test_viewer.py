"""The 3-D viewer in a real browser: headless Chromium (the system's) through playwright.

One browser for the module; each test starts its own viewer on a free loopback port.
In CI (``CI`` set) a missing Chromium FAILS these tests; elsewhere it skips them.
"""

from __future__ import annotations

import io
import os
import socket
import threading
import time

import numpy as np
import pytest

viser = pytest.importorskip("viser") if not os.environ.get("CI") else __import__("viser")

from newtonapf.errors import InputError  # noqa: E402
from newtonapf.fields.repulsion import influence_distance  # noqa: E402
from newtonapf.scene import load_scene  # noqa: E402
from newtonapf.scenes import __path__ as _scenes  # noqa: E402
from newtonapf.viewer.app import LiveViewer, ReplayViewer  # noqa: E402
from newtonapf.viewer.draw import OBSTACLE_COLOR  # noqa: E402
from newtonapf.viewer.replay import read_trajectory  # noqa: E402
from newtonapf.viewer.screenshot import find_chromium, launch, open_page  # noqa: E402
from newtonapf.viewer.server import check_port  # noqa: E402

SCENES = os.path.join(list(_scenes)[0])
IIWA = os.path.join(SCENES, "iiwa_spheres.toml")
W, H = 960, 600  # small: software WebGL on a shared machine
EYE, TARGET = np.array([1.6, -1.2, 1.0]), np.array([0.3, 0.3, 0.3])


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium for the module."""
    if find_chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("Chromium is missing in CI: apt-get install -y chromium")
        pytest.skip("Chromium is not installed (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = launch(pw)
        yield b
        b.close()


def _wait(cond, timeout: float, page=None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        if page is not None:
            page.wait_for_timeout(50)
        else:
            time.sleep(0.05)
    return bool(cond())


def _connect(viewer, browser, pin: bool = True):
    """A page on the viewer, its camera pinned unless not ``pin``; (page, client)."""
    page = open_page(browser, viewer.url, W, H)
    n = len(viewer.server.get_clients())
    assert _wait(lambda: len(viewer.server.get_clients()) > n, 30, page), "no websocket client"
    client = max(viewer.server.get_clients().items())[1]
    if not pin:
        return page, client
    client.camera.position, client.camera.look_at = EYE, TARGET
    client.camera.up_direction = (0.0, 0.0, 1.0)
    assert _wait(lambda: np.allclose(client.camera.position, EYE, atol=1e-3), 10, page)
    page.screenshot()  # the first one warms software rendering up
    page.wait_for_timeout(500)
    return page, client


def _rotation(wxyz) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _pixel(camera, p) -> np.ndarray:
    """(u, v) pixel of world point p [m]; viser's camera is OpenCV-like (z forward, y down)."""
    pc = _rotation(camera.wxyz).T @ (np.asarray(p, float) - camera.position)
    f = 0.5 * H / np.tan(0.5 * camera.fov)
    assert pc[2] > 0
    return np.array([0.5 * W + f * pc[0] / pc[2], 0.5 * H + f * pc[1] / pc[2]])


def _shot(page) -> np.ndarray:
    import matplotlib.image as mpimg

    return mpimg.imread(io.BytesIO(page.screenshot()))[..., :3] * 255.0


def _patch(img, uv, r: int = 3) -> np.ndarray:
    u, v = int(round(uv[0])), int(round(uv[1]))
    return img[v - r:v + r + 1, u - r:u + r + 1].reshape(-1, 3)


def _orange(px: np.ndarray) -> np.ndarray:
    """Which pixels are the robot's orange (any shading): red high, blue low."""
    return (px[:, 0] > 120) & (px[:, 0] - px[:, 2] > 90) & (px[:, 1] > 0.3 * px[:, 0])


def _drag(page, camera, start, end, steps: int = 10) -> None:
    a, b = _pixel(camera, start), _pixel(camera, end)
    page.mouse.move(*a)
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(*(a + (b - a) * i / steps))
        page.wait_for_timeout(15)
    page.mouse.up()


def test_page_connects_and_shows_the_robot_where_it_is(browser):
    with LiveViewer(load_scene(IIWA), port=0) as v:
        page, client = _connect(v, browser)
        assert len(v.server.get_clients()) == 1
        v.loop.set_paused(True)
        page.wait_for_timeout(500)
        links = v.loop.snapshot.links
        img = _shot(page)
        assert img.std() > 10  # not blank
        mids = [0.5 * (c.a + c.b) for c in links if c.length > 0.05]
        hits = [_orange(_patch(img, _pixel(client.camera, m))).mean() for m in mids]
        assert np.mean(hits) > 0.6, hits
        # and not everywhere: the top-left corner is background
        assert not _orange(img[5:60, 5:60].reshape(-1, 3)).any()
        page.close()


def _hold_target(scene_path, q, k):
    """An axis and offset that bring obstacle k within rho1 of the arm at q, clear of rho0."""
    scene = load_scene(scene_path)
    problem, world = scene.problem, scene.problem.world
    band = influence_distance(problem) - problem.rho0
    base = world.obstacle_positions()
    best = None
    for axis in range(3):
        for off in np.linspace(-0.35, 0.35, 71):
            if abs(off) < 0.05:
                continue
            p = base.copy()
            p[k, axis] += off
            world.update(p)
            c = problem.evaluate(q).clearance
            if not c.safe:
                continue
            if 0.2 * band < c.pairs[:, k].min() < 0.6 * band and (
                best is None or abs(off) < abs(best[1])
            ):
                best = (axis, off, p[k].copy())
    assert best is not None
    return best


def test_dragging_an_obstacle_moves_the_arm_within_a_second_and_stays_clear(browser):
    with LiveViewer(load_scene(IIWA), port=0) as v:
        page, client = _connect(v, browser)
        page2, client2 = _connect(v, browser)  # a second tab: the drag comes from it
        assert len(v.server.get_clients()) == 2
        # Hold the arm where it is: its own end effector as the goal.
        v.loop.set_paused(True)
        time.sleep(0.1)
        q = v.loop.snapshot.q
        ee = load_scene(IIWA).problem.robot.state(q).p_world_ee
        v.loop.move_goal(ee)
        v.loop.set_paused(False)
        time.sleep(0.6)
        q_rest = v.loop.snapshot.q
        time.sleep(0.5)
        assert np.abs(v.loop.snapshot.q - q_rest).max() < 1e-4  # at rest with no drag
        k = 0
        axis, off, target = _hold_target(IIWA, v.loop.snapshot.q, k)
        img0 = _shot(page)
        gizmo = v.drawer.gizmos[k]
        ref = np.array(gizmo.position)
        grab = ref.copy()
        grab[axis] += 0.75 * v.drawer.gizmo_scale
        drop = grab.copy()
        drop[axis] += off
        seen = []  # every published snapshot from the grab on
        watcher = threading.Event()

        def watch():
            while not watcher.is_set():
                s = v.loop.snapshot
                if not seen or seen[-1] is not s:
                    seen.append(s)
                time.sleep(0.002)

        th = threading.Thread(target=watch)
        th.start()
        _drag(page2, client2.camera, grab, drop)
        assert _wait(lambda: np.allclose(v.loop.snapshot.references[k], target, atol=0.02), 10.0)
        assert _wait(lambda: np.abs(v.loop.snapshot.q - q_rest).max() > 1e-3, 10.0)
        time.sleep(0.5)
        watcher.set()
        th.join()
        assert k in v.loop.dragged
        # Within 1 s of loop time (ticks / rate: the loop's own clock, not the machine's)
        # from the tick the obstacle first moved to the tick the arm had moved.
        t_obstacle = next(s.t for s in seen if np.abs(s.references[k] - ref).max() > 1e-3)
        t_arm = next(s.t for s in seen if np.abs(s.q - q_rest).max() > 1e-3)
        assert t_arm - t_obstacle <= 1.0
        assert min(s.clearance for s in seen) > 0.0
        # The FIRST tab's picture changed where the obstacle now is, to its colour.
        page.wait_for_timeout(300)
        img1 = _shot(page)
        uv = _pixel(client.camera, v.loop.snapshot.references[k])
        before, after = _patch(img0, uv).mean(axis=0), _patch(img1, uv).mean(axis=0)
        assert np.abs(after - before).max() > 30
        assert after[2] > after[0]  # blue obstacle, not background or orange arm
        assert OBSTACLE_COLOR[2] > OBSTACLE_COLOR[0]
        page2.close()
        page.close()


def test_dragging_the_goal_moves_the_end_effector_toward_it(browser):
    robot = load_scene(IIWA).problem.robot
    v = LiveViewer(load_scene(IIWA), port=0)
    v.loop.set_paused(True)  # the arm stays at q0, clear of the spheres and their gizmos
    v.start()
    try:
        page, client = _connect(v, browser)

        def ee():
            return robot.state(v.loop.snapshot.q).p_world_ee

        # At rest, holding its own end effector: the goal gizmo sits there.
        here = ee()
        assert np.allclose(v.loop.snapshot.q, v.loop.q0)
        v.loop.move_goal(here)
        assert _wait(lambda: np.allclose(v.drawer.goal.position, here, atol=1e-6), 2.0)
        page.wait_for_timeout(300)
        # Grab the x arrow (towards the camera, in front of the arm) and pull it 0.1 m.
        grab = here + np.array([0.75 * v.drawer.gizmo_scale, 0.0, 0.0])
        _drag(page, client.camera, grab, grab + np.array([0.1, 0.0, 0.0]))
        assert _wait(lambda: v.loop.snapshot.goal[0] > here[0] + 0.09, 10.0)
        new = np.array(v.loop.snapshot.goal)
        assert np.allclose(new, here + [0.1, 0.0, 0.0], atol=0.02)
        assert np.linalg.norm(ee() - here) < 1e-9  # paused: nothing moved yet
        v.loop.set_paused(False)
        start = np.linalg.norm(ee() - new)
        assert _wait(lambda: np.linalg.norm(ee() - new) < 0.3 * start, 5.0), (
            start, np.linalg.norm(ee() - new))
        step = ee() - here
        assert step @ (new - here) > 0.8 * np.linalg.norm(step) * np.linalg.norm(new - here)
        page.close()
    finally:
        v.close()


def test_replay_shows_the_last_row_at_the_slider_end(browser, tmp_path):
    scene = load_scene(IIWA)
    q0 = scene.q0
    rows = [q0 + s * np.array([0.8, -0.4, 0.3, 0.5, 0.0, 0.3, 0.0]) for s in (0.0, 0.5, 1.0)]
    path = tmp_path / "plan.csv"
    path.write_text("iteration," + ",".join(f"q{i + 1}" for i in range(7)) + "\n" + "".join(
        f"{i}," + ",".join(repr(float(x)) for x in r) + "\n" for i, r in enumerate(rows)))
    traj = read_trajectory(path, 7)
    robot = load_scene(IIWA).problem.robot
    first = robot.link_shapes(robot.state(rows[0]))
    last = robot.link_shapes(robot.state(rows[-1]))
    with ReplayViewer(scene, traj, port=0) as v:
        page, client = _connect(v, browser)
        v.slider.value = 2
        assert _wait(lambda: v.shown == 2, 2.0)
        page.wait_for_timeout(400)
        for h, c in zip(v.drawer.links, last, strict=True):
            assert np.allclose(h.position, 0.5 * (c.a + c.b), atol=1e-9)
        img = _shot(page)
        moved = [(a, b) for a, b in zip(first, last, strict=True)
                 if np.linalg.norm(0.5 * (a.a + a.b) - 0.5 * (b.a + b.b)) > 0.15]
        assert moved
        at_last = [_orange(_patch(img, _pixel(client.camera, 0.5 * (b.a + b.b)))).mean()
                   for _, b in moved]
        assert np.mean(at_last) > 0.6
        page.close()


def test_closing_the_browser_and_the_server_leaves_no_thread_or_port(browser):
    before = {t.ident for t in threading.enumerate()}
    v = LiveViewer(load_scene(IIWA), port=0)
    v.start()
    port = v.server.get_port()
    page, _ = _connect(v, browser)
    page.close()
    assert _wait(lambda: not v.server.get_clients(), 5.0)
    v.close()
    assert not v.loop.alive
    assert _wait(lambda: {t.ident for t in threading.enumerate() if t.is_alive()} <= before, 5.0), [
        t.name for t in threading.enumerate() if t.ident not in before]
    check_port("127.0.0.1", port)  # free again
    with socket.socket() as s, pytest.raises(OSError):
        s.settimeout(1.0)
        s.connect(("127.0.0.1", port))


def test_a_port_in_use_is_refused():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(InputError, match="not free"):
            LiveViewer(load_scene(IIWA), port=s.getsockname()[1])
