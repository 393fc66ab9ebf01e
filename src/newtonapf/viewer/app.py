"""The viewer put together: a live or replay scene on a viser server, and the command."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from newtonapf.errors import InputError
from newtonapf.fields.repulsion import influence_distance
from newtonapf.scene import load_scene
from newtonapf.scene.build import Scene, loadable, scene_from_dict
from newtonapf.solver import solve
from newtonapf.viewer.draw import SceneDrawer, on_move
from newtonapf.viewer.geometry import Camera, bounds, frame_camera, quat_from_matrix
from newtonapf.viewer.live import LiveLoop
from newtonapf.viewer.panel import LivePanel
from newtonapf.viewer.replay import Trajectory, read_trajectory
from newtonapf.viewer.screenshot import capture, check_available
from newtonapf.viewer.server import is_loopback, start_server, url

PANEL_RATE = 10.0
"""Panel text updates per second [Hz]."""

NETWORK_WARNING = ("serving on {host}, not on loopback: anyone who can reach it can see the "
                   "scene, move its obstacles and its goal, and start plans")
"""What ``view`` says on stderr when ``--host`` is not a loopback address."""


def _obstacle_shapes(scene: Scene) -> list:
    return [s for group in scene.problem.world.obstacles for s in group.shapes()]


def _goal_wxyz(scene: Scene) -> np.ndarray | None:
    rot = next((f.R_world_goal for f in scene.problem.goal_fields if hasattr(f, "R_world_goal")),
               None)
    return None if rot is None else quat_from_matrix(rot)


class _Viewer:
    """What live and replay viewers share: the server, the drawing, the render thread."""

    def __init__(self, scene: Scene, host: str, port: int, fps: float, gizmos: bool) -> None:
        if not (np.isfinite(fps) and fps > 0):
            raise InputError("--fps", f"must be a finite number > 0, got {fps}")
        self.scene = scene
        self.host = host
        self.fps = float(fps)
        self.frame_rate = max(self.fps, 30.0)  # the screen never updates below 30 Hz
        self.planar = scene.problem.robot.dim == 2
        robot = scene.problem.robot
        links = robot.link_shapes(robot.state(scene.q0))
        obstacles = _obstacle_shapes(scene)
        self.camera: Camera = frame_camera(links + obstacles, self.planar)
        self.server = start_server(host, port)
        try:
            self.server.initial_camera.position = self.camera.position
            self.server.initial_camera.look_at = self.camera.look_at
            self.server.initial_camera.up = self.camera.up
            self.drawer = SceneDrawer(
                self.server, links, obstacles, scene.problem.world.obstacle_positions(),
                self.planar, bounds(links + obstacles), gizmos=gizmos,
            )
            self.drawer.add_goal(scene.problem.attraction.goal, _goal_wxyz(scene),
                                 rotatable=_goal_wxyz(scene) is not None)
        except BaseException:
            self.server.stop()
            raise
        self._stop = threading.Event()
        self._render: threading.Thread | None = None
        self.screen_rate = 0.0
        """Screen updates sent per second [Hz], measured."""

    @property
    def url(self) -> str:
        """The page's address."""
        return url(self.server, self.host)

    def point_cameras(self) -> None:
        """Put every connected client's camera where the scene is framed."""
        for client in self.server.get_clients().values():
            client.camera.position = self.camera.position
            client.camera.look_at = self.camera.look_at
            client.camera.up_direction = self.camera.up

    def _frame(self) -> None:
        """Draw one screen update (in the render thread)."""

    def _render_loop(self) -> None:
        period = 1.0 / self.frame_rate
        deadline = time.perf_counter()
        frames: list[float] = []
        while not self._stop.is_set():
            self._frame()
            now = time.perf_counter()
            frames = [f for f in frames if now - f < 1.0] + [now]
            self.screen_rate = len(frames) / max(min(1.0, now - frames[0]), period)
            deadline += period
            self._stop.wait(max(deadline - time.perf_counter(), 0.0))
            if time.perf_counter() - deadline > 0.5:
                deadline = time.perf_counter()

    def start(self) -> None:
        """Start the render thread."""
        self._render = threading.Thread(target=self._render_loop, name="newtonapf-render",
                                        daemon=True)
        self._render.start()

    def close(self) -> None:
        """Stop every thread and the server, releasing the port."""
        self._stop.set()
        if self._render is not None:
            self._render.join(5.0)
        self.server.stop()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LiveViewer(_Viewer):
    """A live scene: the controller runs; obstacles and the goal can be dragged.

    Args:
        scene: The scene (its problem is driven by the live loop's thread).
        host: Address to serve on; loopback by default.
        port: Port; 0 for a free one.
        fps: Screen updates per second [Hz] (at least 30 are sent).
        method: Controller method; the scene's when None.
    """

    def __init__(self, scene: Scene, host: str = "127.0.0.1", port: int = 8080,
                 fps: float = 30.0, method: str | None = None) -> None:
        super().__init__(scene, host, port, fps, gizmos=True)
        self._plan_scene: Scene | None = None
        self.loop = LiveLoop(scene, method=method, publish_rate=2 * self.frame_rate,
                             planner=self._plan)
        for k, gizmo in self.drawer.gizmos.items():
            on_move(gizmo, lambda p, _w, k=k: self.loop.move_obstacle(k, p))
        on_move(self.drawer.goal, lambda p, w: self.loop.move_goal(p, w))
        problem = scene.problem
        self.drawer.add_zones(_obstacle_shapes(scene), problem.rho0, influence_distance(problem))
        self.panel = LivePanel(self.server, self.loop, on_zones=self.drawer.show_zones)
        self._drawn = None
        self._path = None
        self._panel_at = 0.0

    def _plan(self, q, references, goal, rotation):
        """Solve from the live state on a problem of its own (never the loop's)."""
        if self._plan_scene is None:
            s = self.scene
            # The config holds None for the keys the scene left out (a position goal's
            # orientation...), which the loader refuses: loadable drops them.
            self._plan_scene = (load_scene(s.path) if s.path is not None
                                else scene_from_dict(loadable(s.config), s.name))
        scene = self._plan_scene
        problem = scene.problem
        problem.world.update(references, np.zeros_like(references))
        problem.set_goal(goal, rotation)
        result = solve(problem, q, scene.settings)
        robot = problem.robot
        path = np.array([robot.state(x).p_world_ee for x in result.q])
        state = "reached the goal" if result.converged else "did not reach the goal"
        return path, f"{state} ({result.reason}), {result.q.shape[0] - 1} iterations"

    def _frame(self) -> None:
        s = self.loop.snapshot
        if s is None:
            return
        if s is not self._drawn:
            with self.server.atomic():
                self.drawer.set_links(s.links)
                self.drawer.set_obstacles(s.references)
                self.drawer.set_goal(s.goal)
                if s.plan_path is not self._path:
                    self.drawer.set_path(s.plan_path)
                    self._path = s.plan_path
            self._drawn = s
        now = time.perf_counter()
        if now - self._panel_at >= 1.0 / PANEL_RATE:
            self.panel.show(s, self.screen_rate)
            self._panel_at = now

    def start(self, run: bool = True) -> None:
        """Start the render thread, and the live loop unless ``run`` is False."""
        if run:
            self.loop.start()
        super().start()

    def point_cameras(self) -> None:
        """Frame every client's camera; start the loop if it waits for a client."""
        super().point_cameras()
        if not self.loop.alive:
            self.loop.start()

    def close(self) -> None:
        """Stop the loop, the render thread and the server."""
        self.loop.stop()
        super().close()


class ReplayViewer(_Viewer):
    """A trajectory file played back: a slider, play and pause, the end-effector path.

    Args:
        scene: The scene the trajectory was made in.
        trajectory: The rows to show.
        host: Address to serve on.
        port: Port; 0 for a free one.
        fps: Rows per second of a ``plan`` file, and screen updates (at least 30).
    """

    def __init__(self, scene: Scene, trajectory: Trajectory, host: str = "127.0.0.1",
                 port: int = 8080, fps: float = 30.0) -> None:
        super().__init__(scene, host, port, fps, gizmos=False)
        self.trajectory = trajectory
        self.times = trajectory.times(self.fps)
        robot = scene.problem.robot
        self.robot = robot
        self.drawer.set_path(np.array([robot.state(q).p_world_ee for q in trajectory.q]))
        gui = self.server.gui
        last = trajectory.q.shape[0] - 1
        kind = "simulate" if trajectory.t is not None else f"plan, {self.fps:g} rows/s"
        self.text = gui.add_markdown(f"**replay** of {Path(trajectory.source).name} ({kind})")
        self.slider = gui.add_slider("Row", min=0, max=max(last, 1), step=1, initial_value=0,
                                     disabled=last == 0)
        self.play = gui.add_button("Play")
        self.playing = False
        self._clock = 0.0  # play time [s] of the row on show
        self.shown = -1
        """Row drawn last."""

        @self.play.on_click
        def _(_) -> None:
            if not self.playing and int(self.slider.value) >= last:
                self.slider.value = 0
            self.playing = not self.playing
            self.play.label = "Pause" if self.playing else "Play"

    def _frame(self) -> None:
        last = self.trajectory.q.shape[0] - 1
        want = min(int(self.slider.value), last)
        if self.playing:
            if want != self.shown:  # the user moved the slider: play on from there
                self._clock = float(self.times[want])
            self._clock += 1.0 / self.frame_rate
            want = int(np.searchsorted(self.times, self._clock, side="right") - 1)
            want = int(np.clip(want, 0, last))
            if want >= last:
                self.playing = False
                self.play.label = "Play"
            self.slider.value = want
        if want != self.shown:
            self._show(want)

    def _show(self, i: int) -> None:
        q = self.trajectory.q[i]
        state = self.robot.state(q)
        motion = self.scene.motion
        with self.server.atomic():
            if motion is not None and motion.moving and self.trajectory.t is not None:
                motion.apply(float(self.trajectory.t[i]))
                self.drawer.set_obstacles(self.scene.problem.world.obstacle_positions())
            self.drawer.set_links(self.robot.link_shapes(state))
        t = f"t = {self.trajectory.t[i]:.3f} s" if self.trajectory.t is not None else f"row {i}"
        self.text.content = (f"**replay** of {Path(self.trajectory.source).name}: {t}, "
                             f"row {i + 1} of {self.trajectory.q.shape[0]}")
        self.shown = i


def run_view(
    scene_path: str | os.PathLike[str],
    host: str = "127.0.0.1",
    port: int = 8080,
    trajectory: str | os.PathLike[str] | None = None,
    fps: float = 30.0,
    screenshot: str | os.PathLike[str] | None = None,
) -> int:
    """What ``newtonapf view`` does: serve a scene until interrupted, or take a picture.

    Returns:
        0 after a screenshot; a served scene runs until Ctrl-C or SIGTERM (raised as
        KeyboardInterrupt, which the command line turns into its exit code).

    Raises:
        InputError: On a bad scene, trajectory, fps or port (the command exits 2).
    """
    if screenshot is not None:
        out = Path(screenshot)
        if out.is_dir() or not out.parent.is_dir():
            raise InputError("--screenshot", f"{out}: not a file in an existing folder")
        check_available()  # before the scene is loaded and the server started
    scene = load_scene(scene_path)
    traj = read_trajectory(trajectory, scene.problem.nq) if trajectory is not None else None
    if not is_loopback(host):
        print(f"newtonapf: warning: {NETWORK_WARNING.format(host=host)}", file=sys.stderr,
              flush=True)
    if traj is not None:
        viewer: _Viewer = ReplayViewer(scene, traj, host, port, fps)
    else:
        viewer = LiveViewer(scene, host, port, fps)
    if screenshot is not None and isinstance(viewer, LiveViewer):
        viewer.start(run=False)  # the scene starts moving once the browser shows it
    else:
        viewer.start()
    try:
        if screenshot is not None:
            if traj is not None:  # the picture shows the end of the trajectory
                viewer.slider.value = traj.q.shape[0] - 1
            capture(viewer.url, screenshot, ready=lambda: bool(viewer.server.get_clients()),
                    prepare=viewer.point_cameras)
            print(f"wrote {screenshot}")
            return 0
        print(f"newtonapf: {scene.name} at {viewer.url} (Ctrl-C stops)", flush=True)
        while True:
            time.sleep(0.5)
    finally:
        viewer.close()
