"""One benchmark run, as a worker executes it: scene table in, one flat row out.

A :class:`RunSpec` carries the scene as a table (never a built robot: pinocchio and coal
objects are built here, on the worker), the overrides and the run's identity. :func:`run`
builds, solves or simulates, and summarises; whatever happens, it returns a row:

- ``status = "ok"``: the run ended on its own (``reason`` is the solver's or the
  simulation's stop reason; ``success`` says whether it reached the goal safely);
- ``"refused"``: the loader refused the scene with these overrides (``error`` says why);
- ``"nan"``: the run ended in a numerical error;
- ``"timeout"``: it passed its time limit;
- ``"error"``: it raised (``error`` holds the exception, one line).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from newtonapf.bench.executor import error_message
from newtonapf.bench.overrides import run_table, split_run_keys
from newtonapf.errors import InputError

STATUSES = ("ok", "refused", "nan", "timeout", "error")
"""Every ``status`` a row can have."""

TIMING_KEYS = (
    "wall_seconds", "solve_seconds", "seconds_per_iteration", "deadline_misses",
    "latency_us.p50", "latency_us.p99", "latency_us.max",
)
"""Columns measured in wall time: the only ones two runs of one suite may differ in."""


class RunTimeoutError(Exception):
    """A run passed its time limit (raised from the solver's progress callback)."""


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run.

    Attributes:
        id: The run id, ``s<scene>-v<variant>-g<grid>``.
        scene: The scene table.
        overrides: Dotted key -> value (``bench.`` keys included).
        mode: ``plan`` or ``control`` unless ``bench.mode`` says otherwise.
        timeout: Time limit [s].
        identity: Columns copied into the row (scene, variant, grid, family, seed, ...).
    """

    id: str
    scene: dict[str, Any]
    overrides: dict[str, Any]
    mode: str
    timeout: float
    identity: dict[str, Any] = field(default_factory=dict)


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as one level of dotted keys: ``{"a": {"b": 1}} -> {"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{key}."))
        else:
            out[key] = v
    return out


def _deadline(timeout: float) -> Callable[[Any], None]:
    end = time.monotonic() + timeout

    def check(_report: Any = None) -> None:
        if time.monotonic() > end:
            raise RunTimeoutError(f"past its {timeout:g} s limit")

    return check


def _plan(scene: Any, check: Callable[[Any], None]) -> dict[str, Any]:
    from newtonapf.solver.run import solve

    t0 = time.perf_counter()
    result = solve(scene.problem, scene.q0, scene.settings, progress=check)
    seconds = time.perf_counter() - t0
    check()
    return _plan_summary(scene, result, seconds)


def _ompl(scene: Any, check: Callable[[Any], None]) -> dict[str, Any]:
    """OMPL alone from the start: the same validity checks and budget, no field."""
    from newtonapf.planning.choices import require_ompl
    from newtonapf.planning.fallback import plan_globally

    require_ompl("bench.mode")
    t0 = time.perf_counter()
    result = plan_globally(scene.problem, scene.q0, scene.settings, smooth=False, finish=False)
    seconds = time.perf_counter() - t0
    check()
    return _plan_summary(scene, result, seconds)


def _plan_summary(scene: Any, result: Any, seconds: float) -> dict[str, Any]:
    from newtonapf.bench.open_loop import play
    from newtonapf.summary import finite_or_none, summarize

    s = summarize(result, scene.problem, scene.settings)
    s["solve_seconds"] = seconds
    clearance = s["min_clearance"]
    s["violations"] = int(clearance is not None and clearance < 0.0)
    s["success"] = bool(result.converged) and s["violations"] == 0
    if scene.motion is not None:  # a dynamic scene: the path meets the moving obstacles
        p = play(scene, result.q, bool(result.converged))
        s.update({"ticks": p.ticks, "time_to_goal": p.duration if p.reached else None,
                  "violations": p.violations, "min_clearance": finite_or_none(p.min_clearance),
                  "rate": scene.control.rate})
        s["success"] = p.reached and p.violations == 0
    return s


def _control(scene: Any, check: Callable[[Any], None]) -> dict[str, Any]:
    from newtonapf.control.simulate import simulate, simulation_summary

    c = scene.control
    # One tick of a throwaway controller first: the kernels' compile (or cache load) is
    # paid there, not in the first tick of the run, whose latency the summary reports.
    warm = scene.controller()
    warm.step(scene.q0)
    if warm.fallback is not None:
        warm.fallback.close()
    controller = scene.controller()
    t0 = time.perf_counter()
    result = simulate(scene.problem, scene.q0, controller, motion=scene.motion,
                      duration=c.duration, hold=c.hold, tolerance=scene.settings.tolerance,
                      orientation_tolerance=scene.settings.orientation_tolerance,
                      progress=check)
    seconds = time.perf_counter() - t0
    check()
    s = simulation_summary(result)
    s["solve_seconds"] = seconds
    s["iterations"] = (None if result.time_to_goal is None
                       else int(round(result.time_to_goal * result.rate)))
    s["parameters"] = {"method": scene.settings.method}
    s["success"] = bool(result.converged) and result.violations == 0
    return s


def run(spec: RunSpec) -> dict[str, Any]:
    """Build, run and summarise one run; never raises for a failure of the run itself.

    Returns:
        The row: ``spec.identity``, ``id``, ``overrides`` (JSON), ``mode``, ``status``,
        ``success``, ``reason``, ``error``, ``wall_seconds`` and the flattened summary
        (:func:`newtonapf.summary.summarize`, or
        :func:`newtonapf.control.simulate.simulation_summary` for control runs).
    """
    from newtonapf.scene.build import scene_from_dict

    t0 = time.perf_counter()
    row = _head(spec, "ok", None, None)
    mode = row["mode"]
    check = _deadline(spec.timeout)
    try:
        with np.errstate(all="ignore"):
            try:
                scene = scene_from_dict(run_table(spec.scene, spec.overrides),
                                        source=spec.id)
            except InputError as e:
                row.update(status="refused", reason="refused", error=str(e))
                return row
            summary = {"plan": _plan, "ompl": _ompl}.get(mode, _control)(scene, check)
    except RunTimeoutError as e:
        row.update(status="timeout", reason="timeout", error=str(e))
    except Exception as e:  # noqa: BLE001 - a run that raises is a failed row, not a crash
        row.update(status="error", reason="error", error=error_message(e))
    else:
        if summary.get("reason") == "interrupted":  # Ctrl-C inside the solver: stop the sweep
            raise KeyboardInterrupt
        row["success"] = summary.pop("success")
        row["reason"] = summary.get("reason")
        row.update(flatten(summary))
        classify(row, row["reason"])
    finally:
        row["wall_seconds"] = time.perf_counter() - t0
    return row


def failed_row(job: Any, status: str, message: str) -> dict[str, Any]:
    """The row of a run that gave none itself (it raised in the executor, or hung).

    Args:
        job: The :class:`~newtonapf.bench.executor.Job`, whose payload is a :class:`RunSpec`.
        status: ``error`` or ``timeout``.
        message: What happened, one line.
    """
    return {**_head(job.payload, status, status, message), "wall_seconds": None}


def _head(spec: RunSpec, status: str, reason: str | None, error: str | None) -> dict[str, Any]:
    """A row's identity and outcome columns, before any summary: not a success yet."""
    _, run_keys = split_run_keys(spec.overrides)
    return {
        **spec.identity, "id": spec.id, "overrides": json.dumps(spec.overrides, sort_keys=True),
        "mode": run_keys.get("mode", spec.mode), "status": status, "success": False,
        "reason": reason, "error": error,
    }


def classify(row: dict[str, Any], reason: str | None) -> dict[str, Any]:
    """Mark a finished run's row ``nan``, and not a success, when it needs to be.

    That is when it ended in a numerical error or holds a NaN anywhere. Returns the row.
    """
    if reason == "numerical_error" or any(
        isinstance(v, float) and math.isnan(v) for v in row.values()
    ):
        row.update(status="nan", success=False)
    return row
