"""Runs of the paper's tests, each from its row scene in ``newtonapf/scenes/paper/``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from newtonapf.errors import UnknownNameError
from newtonapf.reproduce import config
from newtonapf.scene import Scene, load_scene, read_toml, scene_from_dict
from newtonapf.solver.run import PlanResult, SolverSettings, solve

Progress = Callable[[str], None]
"""Takes one line of progress text."""

PROGRESS_EVERY = 500
"""Iterations between two progress lines of one run."""


@dataclass(frozen=True)
class Run:
    """One row of a test.

    Attributes:
        test: ``test1`` or ``test2``.
        label: ``newton``, ``gd``, ``momentum`` or ``safeguarded``.
        scene: The scene as run (its settings include any override).
        settings: The solver settings used.
        result: The recorded run.
    """

    test: str
    label: str
    scene: Scene
    settings: SolverSettings
    result: PlanResult


def scene_path(test: str, label: str) -> Path:
    """Path of the shipped scene of one row, e.g. ``.../scenes/paper/test2_gd.toml``.

    Args:
        test: ``test1`` or ``test2``.
        label: One of ``config.ROWS[test]``.

    Raises:
        UnknownNameError: For a test or row that the reproduction does not have.
    """
    if test not in config.ROWS:
        raise UnknownNameError("reproduce.test", test, config.TESTS)
    if label not in config.ROWS[test]:
        raise UnknownNameError(f"reproduce.{test}", label, config.ROWS[test])
    folder = resources.files("newtonapf").joinpath(*config.SCENE_DIR)
    return Path(str(folder / config.scene_file(test, label)))


def load_row(test: str, label: str, overrides: Mapping[str, Any] | None = None) -> Scene:
    """The row's scene, with every setting of the reproduction (see :func:`scene_path`).

    Args:
        test: ``test1`` or ``test2``.
        label: One of ``config.ROWS[test]``.
        overrides: Dotted keys applied to the file's table first, as ``newtonapf bench``
            applies a suite's (:func:`newtonapf.bench.overrides.run_table`, so
            ``bench.alpha_scale`` scales the row's alpha); None for the file as written.
    """
    path = scene_path(test, label)
    if not overrides:
        return load_scene(path)
    from newtonapf.bench.overrides import run_table

    return scene_from_dict(run_table(read_toml(path), overrides), source=str(path), path=path)


def _reporter(test: str, label: str, progress: Progress) -> Callable[[Any], None]:
    """A solver progress callback that passes one line every :data:`PROGRESS_EVERY` steps.

    The solver calls it with a progress report (``report.iteration``, ``report.error``
    [m], among others) about every 0.1 s; only the first report past each multiple of
    :data:`PROGRESS_EVERY` iterations becomes a line.
    """
    last = [0]

    def report(r: Any) -> None:
        block = int(r.iteration) // PROGRESS_EVERY
        if block > last[0]:
            last[0] = block
            progress(f"{test} {label}: iteration {r.iteration}, error {r.error:.4f} m")

    return report


def run_row(
    test: str,
    label: str,
    max_iterations: int | None = None,
    alpha: float | None = None,
    progress: Progress | None = None,
    setting: Mapping[str, Any] | None = None,
) -> Run:
    """Solve one row as its scene file says, optionally capped or with another alpha.

    Args:
        test: ``test1`` or ``test2``.
        label: One of ``config.ROWS[test]``.
        max_iterations: Replaces the file's ``solver.max_iterations`` (quick mode).
        alpha: Replaces the file's ``solver.alpha`` [rad] (the alpha search).
        progress: Called with one line of text now and then.
        setting: Overrides of a grid point of the paper map, by the suite's dotted keys
            (see :func:`load_row`), such as :data:`~newtonapf.reproduce.config.CLOSEST`.

    Returns:
        The run.
    """
    scene = load_row(test, label, setting)
    overrides: dict[str, Any] = {}
    if max_iterations is not None:
        overrides["max_iterations"] = max_iterations
    if alpha is not None:
        overrides["alpha"] = alpha
    if overrides:
        scene = scene.with_overrides(**overrides)
    callback = None if progress is None else _reporter(test, label, progress)
    result = solve(scene.problem, scene.q0, scene.settings, progress=callback)
    return Run(test, label, scene, scene.settings, result)


def run_paper(
    test: str,
    method: str,
    alpha: float,
    max_iterations: int | None = None,
    progress: Progress | None = None,
) -> Run:
    """A paper-step run (eqs. 7-9) of ``method`` with the fixed step ``alpha`` [rad].

    Every other setting is the row's scene file's.
    """
    return run_row(test, method, max_iterations, alpha, progress)
