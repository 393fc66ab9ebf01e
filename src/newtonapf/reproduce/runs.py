"""Runs of the paper's tests with the parameters of :mod:`.config`."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from newtonapf.reproduce import config
from newtonapf.scene.build import Scene, scene_from_dict
from newtonapf.solver.run import PlanResult, SolverSettings, solve

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Run:
    """One method on one test.

    Attributes:
        test: ``test1`` or ``test2``.
        label: ``newton``, ``gd``, ``momentum`` or ``safeguarded``.
        scene: The scene as run (with its repulsion profile).
        settings: The solver settings used.
        result: The recorded run.
    """

    test: str
    label: str
    scene: Scene
    settings: SolverSettings
    result: PlanResult


def scene_path(test: str) -> Path:
    """Path of the shipped scene file of ``test``."""
    return Path(str(resources.files("newtonapf") / "scenes" / config.SCENES[test]))


def load(test: str, profile: str) -> Scene:
    """The test's scene with the repulsion profile replaced by ``profile``."""
    path = scene_path(test)
    data = tomllib.loads(path.read_text())
    data.setdefault("field", {})["repulsion"] = profile
    return scene_from_dict(data, source=str(path))


def run_paper(
    test: str,
    method: str,
    alpha: float,
    max_iterations: int | None = None,
    progress: Progress | None = None,
) -> Run:
    """A paper-step run (eqs. 7-9) of ``method`` with fixed step ``alpha`` [rad]."""
    scene = load(test, config.PAPER_PROFILE)
    settings = SolverSettings(
        method=method,
        step="paper",
        alpha=alpha,
        tolerance=scene.settings.tolerance,
        max_iterations=max_iterations or config.MAX_ITERATIONS[test],
        stall_window=config.STALL_WINDOW,
    )
    report = None
    if progress is not None:

        def report(it: int, err: float) -> None:
            progress(f"{test} {method}: iteration {it}, error {err:.4f} m")

    result = solve(scene.problem, scene.q0, settings, progress=report)
    return Run(test, method, scene, settings, result)


def run_safeguarded(max_iterations: int | None = None) -> Run:
    """Test 2 with the default safeguarded Newton, run on past the tolerance to settle."""
    scene = load("test2", config.SAFEGUARDED_PROFILE)
    settings = SolverSettings(
        method="newton",
        step="safeguarded",
        tolerance=scene.settings.tolerance,
        max_iterations=max_iterations or config.SETTLE_LIMIT,
        stop_at_goal=False,
    )
    result = solve(scene.problem, scene.q0, settings)
    return Run("test2", "safeguarded", scene, settings, result)
