"""An interrupt that C code wrapped (numba's dispatcher) still ends a run cleanly.

A Ctrl-C that lands in a Python callback of numba's dispatcher (it unpickles cached
constants) surfaces as ``SystemError`` with the KeyboardInterrupt as its cause. The
solver, the simulation and the CLI must read that as the interrupt it is.
"""

from __future__ import annotations

import numpy as np
import pytest

from newtonapf.control import Controller
from newtonapf.control.simulate import simulate
from newtonapf.interrupts import is_interrupt
from newtonapf.scene import load_scene
from newtonapf.solver import solve


def _wrapped() -> SystemError:
    """A SystemError raised by C code around a KeyboardInterrupt, as numba raises it."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as k:
            raise SystemError("returned a result with an exception set") from k
    except SystemError as e:
        return e


def test_is_interrupt_follows_the_cause_chain() -> None:
    assert is_interrupt(KeyboardInterrupt())
    assert is_interrupt(_wrapped())
    outer = RuntimeError("outer")
    outer.__cause__ = _wrapped()
    assert is_interrupt(outer)
    assert not is_interrupt(SystemError("a real one"))
    assert not is_interrupt(None)
    loop = ValueError("self-caused")
    loop.__context__ = loop
    assert not is_interrupt(loop)


class _OneInterrupt:
    """A progress callback that is hit by one wrapped interrupt, at its first call."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, report: object) -> None:
        self.calls += 1
        if self.calls == 1:
            raise _wrapped()


def test_solve_ends_cleanly_on_a_wrapped_interrupt() -> None:
    scene = load_scene("scenes/paper_test2.toml")
    result = solve(scene.problem, scene.q0, scene.settings, progress=_OneInterrupt())
    assert result.reason == "interrupted"
    assert result.iterations == 1 and np.all(np.isfinite(result.q))


def test_solve_does_not_swallow_a_real_system_error() -> None:
    scene = load_scene("scenes/paper_test2.toml")

    def real(report: object) -> None:
        raise SystemError("not an interrupt")  # every call: the loop's and the final one

    with pytest.raises(SystemError, match="not an interrupt"):
        solve(scene.problem, scene.q0, scene.settings, progress=real)


def test_simulate_ends_cleanly_on_a_wrapped_interrupt(monkeypatch: pytest.MonkeyPatch) -> None:
    import newtonapf.control.simulate as sim

    scene = load_scene("scenes/planar_dynamic.toml")
    monkeypatch.setattr(sim, "PROGRESS_PERIOD", 0.0)  # report at the first tick
    ctl = Controller(scene.problem, rate=scene.control.rate)
    result = simulate(scene.problem, scene.q0, ctl, motion=scene.motion, duration=1.0,
                      progress=_OneInterrupt())
    assert result.reason == "interrupted" and 1 <= result.ticks < 1000
