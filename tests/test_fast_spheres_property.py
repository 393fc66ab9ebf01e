"""Property: wherever the escape oracle finds an escape, the controller keeps rho0 (issue 15).

Hypothesis draws ``dynamic_fast`` scenes (the family's own draw, from a seed it picks,
with the family's bounds narrowed only to keep the test short: the Panda, 1-2 spheres,
arrival 0.5-1.0 s into a 2.5 s run at 100 Hz, every speed band up to 1.6 m/s, the maker's
acceleration limits). For each, ``benchmarks/escape_oracle.py`` searches a motion that
keeps every pair outside ``rho0`` within the same limits; where it certifies one
(``escapable``), the controller, as a scene builds it, must keep every link outside
``rho0`` at every tick and at the run's exact minimum. Scenes the oracle leaves
``unknown`` are not evidence either way and are discarded.

The examples are fixed (``derandomize``), few, and the oracle's search is bounded in work
(``max_rollouts``), not in time, so the verdicts do not depend on the machine.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

pytest.importorskip("pinocchio")
pytest.importorskip("coal")

import escape_oracle as eo  # noqa: E402

from newtonapf.bench.families import get_family  # noqa: E402
from newtonapf.bench.overrides import apply_overrides  # noqa: E402

PARAMS = {"robots": ["panda"], "spheres": [1, 2], "arrival": [0.5, 1.0], "duration": 2.5}
"""The family's bounds, narrowed to keep the test short (speeds: all three bands)."""

ORACLE_ROLLOUTS = 1500
"""The oracle's work budget per scene: enough for the direct candidates of these scenes."""


def draw(seed: int) -> dict[str, Any]:
    """The ``dynamic_fast`` scene of ``seed`` under :data:`PARAMS`."""
    fam = get_family("dynamic_fast")
    return fam.draw(np.random.default_rng(seed), fam.check(PARAMS)).scene


def controller_clearance(scene: dict[str, Any], overrides: dict[str, Any]) -> tuple[float, int]:
    """(the run's exact minimum clearance [m], ticks inside rho0) of the scene's controller."""
    from newtonapf.control.simulate import simulate
    from newtonapf.scene.build import scene_from_dict

    sc = scene_from_dict(apply_overrides(scene, overrides), source="property")
    c = sc.control
    r = simulate(sc.problem, sc.q0, sc.controller(), motion=sc.motion, duration=c.duration,
                 hold=c.hold, tolerance=sc.settings.tolerance,
                 orientation_tolerance=sc.settings.orientation_tolerance)
    return float(r.min_clearance), int(r.violations)


def escape_is_kept(seed: int, overrides: dict[str, Any] | None = None) -> None:
    """The property on one seed; ``overrides`` (dotted scene keys) change the controller."""
    scene = draw(seed)
    verdict = eo.classify(scene, budget_s=600.0, seed=0, max_rollouts=ORACLE_ROLLOUTS)
    assume(verdict.verdict == "escapable")
    clearance, violations = controller_clearance(scene, overrides or {})
    assert violations == 0 and clearance > 0.0, (
        f"seed {seed}: the oracle escapes (its motion's least clearance "
        f"{1e3 * verdict.certificate.min_clearance:.1f} mm) but the controller went "
        f"{-1e3 * clearance:.1f} mm inside rho0 in {violations} ticks")


@settings(max_examples=6, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(seed=st.integers(0, 2**32 - 1))
def test_the_controller_keeps_rho0_wherever_the_oracle_escapes(seed):
    escape_is_kept(seed)
