"""The live loop: the controller stepped in real time in a thread of its own.

The loop thread owns the problem: it alone steps the controller, moves the obstacles
and the goal, and reads forward kinematics. Everyone else (gizmo drags, GUI buttons,
the render thread) talks to it through requests it applies at the start of its next
tick, and reads what it publishes (:class:`Snapshot`, replaced whole, never mutated).

Scripted motion and drags: an obstacle with a scene motion (``velocity``, ``path``)
follows it in real time until a client drags it. From then on it has LEFT its script:
it stays where it was dropped, with velocity 0, until **reset** puts every obstacle
back on its script at t = 0.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from newtonapf.control.motion import WorldMotion
from newtonapf.errors import NewtonAPFError
from newtonapf.fields.orientation import OrientationAttraction
from newtonapf.geometry.shapes import Capsule
from newtonapf.problem import Problem
from newtonapf.scene.build import Scene

LATENCY_WINDOW = 2.0
"""Seconds of ticks that the latency percentiles and the achieved rate are taken over."""

CATCH_UP = 0.1
"""A loop this far behind its schedule [s] gives the lost ticks up instead of racing."""


@dataclass(frozen=True)
class Snapshot:
    """What the loop looked like at one tick, for drawing and the panel.

    Attributes:
        t: Scene time [s] (advances only while running).
        ticks: Ticks stepped since the start or the last reset.
        q: (nq,) configuration [rad].
        links: The link capsules at ``q``.
        references: (M, d) obstacle reference points [m] (NaN rows: fixed).
        goal: (d,) goal position [m].
        clearance: Smallest ``rho - rho0`` [m].
        nearest: What that clearance is between, e.g. ``"panda_link7 / obstacle 2"``.
        goal_error: Position error of the goal frame [m].
        orientation_error: Its orientation error [rad] (0 without an orientation goal).
        latency_p50: Median compute time of a tick over the last window [s].
        latency_p99: Its 99th percentile [s].
        rate: Ticks per second achieved over the last window [Hz].
        recoveries: Ticks that started inside a forbidden zone.
        paused: Whether the loop is paused.
        method: The controller's method.
        plan_status: What the last "plan" did.
        plan_path: (K, d) the planner's end-effector path [m], or None.
    """

    t: float
    ticks: int
    q: np.ndarray
    links: list[Capsule]
    references: np.ndarray
    goal: np.ndarray
    clearance: float
    nearest: str
    goal_error: float
    orientation_error: float
    latency_p50: float
    latency_p99: float
    rate: float
    recoveries: int
    paused: bool
    method: str
    plan_status: str = ""
    plan_path: np.ndarray | None = field(default=None, repr=False)


def _orientation(problem: Problem) -> OrientationAttraction | None:
    return next((f for f in problem.goal_fields if isinstance(f, OrientationAttraction)), None)


def nearest_pair(problem: Problem, ev) -> str:
    """Which link and obstacle (or two links) hold the smallest clearance of ``ev``."""
    c = ev.clearance
    robot = problem.robot
    best, text = np.inf, "none"
    if c.pairs.size:
        li, oi = np.unravel_index(int(np.argmin(c.pairs)), c.pairs.shape)
        best, text = float(c.pairs[li, oi]), f"{robot.link_name(int(li))} / obstacle {oi + 1}"
    if c.self_pairs.size and float(c.self_pairs.min()) < best:
        a, b = problem.world.pairs[int(np.argmin(c.self_pairs))]
        text = f"{robot.link_name(int(a))} / {robot.link_name(int(b))} (self)"
    return text


class LiveLoop:
    """The scene's controller at ``control.rate`` in real time, in a background thread.

    Args:
        scene: The scene; its problem is owned by the loop thread from :meth:`start` on.
        method: Controller method; the scene's ``solver.method`` when None.
        publish_rate: Snapshots per second [Hz] (the screen's rate, or more).
        planner: Called as ``planner(q, references, goal, wxyz)`` in a thread of its
            own by :meth:`request_plan`; returns the end-effector path (K, d) [m] and a
            status line. None disables planning.
    """

    def __init__(self, scene: Scene, method: str | None = None, publish_rate: float = 60.0,
                 planner=None) -> None:
        self.scene = scene
        self.problem = scene.problem
        self.robot = self.problem.robot
        self.world = self.problem.world
        self.motion: WorldMotion | None = scene.motion
        self.rate = float(scene.control.rate)
        self.dt = 1.0 / self.rate
        self.method = method or scene.settings.method
        self.publish_period = 1.0 / publish_rate
        self.planner = planner
        self.q0 = np.array(scene.q0, dtype=float)
        self.start_references = self.world.obstacle_positions()
        self.start_goal = np.array(self.problem.attraction.goal, dtype=float)
        ori = _orientation(self.problem)
        self.start_rotation = None if ori is None else np.array(ori.R_world_goal)
        self.oriented = ori is not None
        self._lock = threading.Lock()
        self._moves: dict[int, np.ndarray] = {}
        self._goal_move: tuple[np.ndarray, np.ndarray | None] | None = None
        self._steps = 0
        self._reset = False
        self._new_method: str | None = None
        self._plan_wanted = False
        self.paused = False
        self.dragged: set[int] = set()
        """Obstacles that have left their scripted motion (see the module's rule)."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._plan_thread: threading.Thread | None = None
        self._plan_status = ""
        self._plan_path: np.ndarray | None = None
        n = int(max(self.rate * LATENCY_WINDOW, 10))
        self._latency: deque[float] = deque(maxlen=n)
        self._stamps: deque[float] = deque(maxlen=n)
        self.snapshot: Snapshot | None = None
        self.failure: BaseException | None = None
        self._build_controller()
        self.q = self.q0.copy()
        self.t = 0.0
        self._publish(self.problem.evaluate(self.q))

    # Requests, from any thread ------------------------------------------------------

    def move_obstacle(self, k: int, position: np.ndarray) -> None:
        """Put obstacle ``k``'s reference point at ``position`` (d or 3,) [m] next tick."""
        with self._lock:
            self._moves[k] = np.asarray(position, dtype=float)[: self.robot.dim].copy()

    def move_goal(self, position: np.ndarray, wxyz: np.ndarray | None = None) -> None:
        """Retarget the goal (and its orientation, when it has one) next tick."""
        p = np.asarray(position, dtype=float)[: self.robot.dim].copy()
        with self._lock:
            self._goal_move = (p, None if wxyz is None or not self.oriented else np.array(wxyz))

    def set_paused(self, paused: bool) -> None:
        """Pause or resume the controller (the loop keeps applying drags)."""
        self.paused = bool(paused)

    def step_once(self) -> None:
        """Step one tick while paused."""
        with self._lock:
            self._steps += 1

    def reset(self) -> None:
        """Back to the start: q0, t = 0, obstacles on their scripts, the scene's goal."""
        with self._lock:
            self._reset = True

    def set_method(self, method: str) -> None:
        """Rebuild the controller with another method (newton, gd, momentum)."""
        with self._lock:
            self._new_method = method

    def request_plan(self) -> None:
        """Plan from the current state in another thread; its path shows when done."""
        with self._lock:
            self._plan_wanted = True

    # The loop -------------------------------------------------------------------------

    def start(self) -> None:
        """Start the loop thread."""
        self._thread = threading.Thread(target=self._run, name="newtonapf-live", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop thread (and wait for a plan in progress, up to ``timeout``)."""
        self._stop.set()
        for th in (self._thread, self._plan_thread):
            if th is not None:
                th.join(timeout)

    @property
    def alive(self) -> bool:
        """Whether the loop thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _build_controller(self) -> None:
        self.controller = self.scene.controller(self.rate, method=self.method)

    def _apply_requests(self) -> bool:
        """Apply what other threads asked for; whether to step one tick while paused."""
        with self._lock:
            moves, self._moves = self._moves, {}
            goal, self._goal_move = self._goal_move, None
            reset, self._reset = self._reset, False
            method, self._new_method = self._new_method, None
            plan, self._plan_wanted = self._plan_wanted, False
            step = self._steps > 0
            self._steps = max(self._steps - 1, 0)
        if reset:
            self.q = self.q0.copy()
            self.t = 0.0
            self.dragged.clear()
            self.world.update(self.start_references, np.zeros_like(self.start_references))
            self.problem.set_goal(self.start_goal, self.start_rotation)
            self._plan_path, self._plan_status = None, ""
            self._build_controller()
        if method is not None and method != self.method:
            self.method = method
            self._build_controller()
        if moves:
            p = self.world.obstacle_positions()
            v = self.world.obstacle_velocities.copy()
            for k, pos in moves.items():
                if np.all(np.isfinite(p[k])):
                    p[k] = pos
                    v[k] = 0.0
                    self.dragged.add(k)
            self.world.update(p, v)
        if goal is not None:
            self.problem.set_goal(goal[0], goal[1])
        if plan:
            self._start_plan()
        return step

    def _script(self) -> None:
        """Obstacles still on their scripts go to their place at time t."""
        if self.motion is None or not self.motion.moving:
            return
        p = self.world.obstacle_positions()
        v = self.world.obstacle_velocities.copy()
        for i, m in self.motion.motions.items():
            if i not in self.dragged:
                p[i] = m.position(self.t)
                v[i] = m.velocity(self.t)
        self.world.update(p, v)

    def _tick(self) -> None:
        self._script()
        qdot = self.controller.step(self.q)
        self.q = self.q + qdot * self.dt
        self.t += self.dt
        self._latency.append(self.controller.last.latency)
        self._stamps.append(time.perf_counter())

    def _run(self) -> None:
        try:
            deadline = time.perf_counter()
            published = 0.0
            while not self._stop.is_set():
                step = self._apply_requests()
                if not self.paused or step:
                    self._tick()
                now = time.perf_counter()
                if now - published >= self.publish_period:
                    self._publish(self.problem.evaluate(self.q))
                    published = now
                deadline += self.dt
                wait = deadline - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                elif wait < -CATCH_UP:
                    deadline = time.perf_counter()
        except (NewtonAPFError, ArithmeticError, ValueError) as exc:  # shown in the panel
            self.failure = exc
            self._plan_status = f"loop stopped: {exc}"
            self._publish(self.problem.evaluate(self.q))

    def _stats(self) -> tuple[float, float, float]:
        lat = np.array(self._latency)
        stamps = np.array(self._stamps)
        p50, p99 = (np.percentile(lat, [50, 99]) if lat.size else (np.nan, np.nan))
        rate = 0.0
        if stamps.size >= 2 and time.perf_counter() - stamps[-1] < 0.5:
            rate = (stamps.size - 1) / (stamps[-1] - stamps[0])
        return float(p50), float(p99), float(rate)

    def _publish(self, ev) -> None:
        p50, p99, rate = self._stats()
        pos, ang = self.problem.goal_error(ev.state)
        self.snapshot = Snapshot(
            t=self.t, ticks=self.controller.ticks, q=self.q.copy(),
            links=self.robot.link_shapes(ev.state), references=self.world.obstacle_positions(),
            goal=np.array(self.problem.attraction.goal, dtype=float),
            clearance=float(ev.clearance.minimum), nearest=nearest_pair(self.problem, ev),
            goal_error=pos, orientation_error=ang, latency_p50=p50, latency_p99=p99,
            rate=rate, recoveries=self.controller.recoveries, paused=self.paused,
            method=self.method, plan_status=self._plan_status, plan_path=self._plan_path,
        )

    # Planning -------------------------------------------------------------------------

    def _start_plan(self) -> None:
        if self.planner is None:
            self._plan_status = "planning is not available"
            return
        if self._plan_thread is not None and self._plan_thread.is_alive():
            return
        ori = _orientation(self.problem)
        args = (self.q.copy(), self.world.obstacle_positions(),
                np.array(self.problem.attraction.goal, dtype=float),
                None if ori is None else np.array(ori.R_world_goal))
        self._plan_status = "planning..."

        def work() -> None:
            try:
                path, status = self.planner(*args)
            except (NewtonAPFError, ArithmeticError, ValueError) as exc:
                path, status = None, f"plan failed: {exc}"
            self._plan_path, self._plan_status = path, status

        self._plan_thread = threading.Thread(target=work, name="newtonapf-plan", daemon=True)
        self._plan_thread.start()
