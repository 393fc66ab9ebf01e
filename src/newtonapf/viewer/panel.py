"""The GUI panel: live readouts, and the buttons that drive the live loop."""

from __future__ import annotations

import numpy as np
import viser

from newtonapf.solver.directions import METHODS
from newtonapf.viewer.live import LiveLoop, Snapshot


def _fmt(x: float, unit: str, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if not np.isfinite(x) else f"{x * scale:.{digits}g} {unit}"


def readout(s: Snapshot, screen_rate: float) -> str:
    """The panel's text for one snapshot (markdown)."""
    state = "paused" if s.paused else "running"
    lines = [
        f"**{state}**, t = {s.t:.2f} s, {s.ticks} ticks",
        f"- min clearance: **{_fmt(s.clearance, 'mm', 1e3)}** ({s.nearest})",
        f"- goal error: {_fmt(s.goal_error, 'mm', 1e3)}"
        + (f", {_fmt(s.orientation_error, 'rad')}" if s.orientation_error else ""),
        f"- latency p50 / p99: {_fmt(s.latency_p50, 'us', 1e6)} / {_fmt(s.latency_p99, 'us', 1e6)}",
        f"- tick rate: {s.rate:.0f} Hz, screen: {screen_rate:.0f} Hz",
        f"- recoveries: {s.recoveries}",
    ]
    if s.plan_status:
        lines.append(f"- plan: {s.plan_status}")
    return "\n".join(lines)


class LivePanel:
    """Readouts and controls of a live scene.

    Args:
        server: The viser server.
        loop: The live loop the buttons drive.
        on_zones: Called with True/False when the zones checkbox changes.
    """

    def __init__(self, server: viser.ViserServer, loop: LiveLoop, on_zones=None) -> None:
        gui = server.gui
        self.loop = loop
        self.text = gui.add_markdown("starting...")
        self.pause = gui.add_button("Pause")
        self.step = gui.add_button("Step", disabled=True)
        self.reset = gui.add_button("Reset")
        self.method = gui.add_dropdown("Method", METHODS, initial_value=loop.method)
        self.plan = gui.add_button("Plan from here")
        self.zones = gui.add_checkbox("Show rho0 / rho1 zones", initial_value=False)

        @self.pause.on_click
        def _(_) -> None:
            loop.set_paused(not loop.paused)
            self.pause.label = "Resume" if loop.paused else "Pause"
            self.step.disabled = not loop.paused

        @self.step.on_click
        def _(_) -> None:
            loop.step_once()

        @self.reset.on_click
        def _(_) -> None:
            loop.reset()

        @self.method.on_update
        def _(_) -> None:
            loop.set_method(self.method.value)

        @self.plan.on_click
        def _(_) -> None:
            loop.request_plan()

        @self.zones.on_update
        def _(_) -> None:
            if on_zones is not None:
                on_zones(bool(self.zones.value))

    def show(self, s: Snapshot, screen_rate: float) -> None:
        """Update the readouts."""
        self.text.content = readout(s, screen_rate)
