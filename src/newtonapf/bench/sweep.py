"""A whole suite: draw its scenes, run what is not done yet, write the table and report.

This is ``newtonapf bench`` without the terminal: :func:`run_suite` is what the command
calls, and what a script calls to run a suite from Python.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from newtonapf.bench.draw import DrawnScene, draw_scene
from newtonapf.bench.executor import Cluster, Job, JobFunction, execute
from newtonapf.bench.journal import Journal
from newtonapf.bench.overrides import run_table, split_run_keys
from newtonapf.bench.suite import RunId, Suite, SuiteError
from newtonapf.bench.task import RunSpec, failed_row
from newtonapf.bench.task import run as run_task
from newtonapf.errors import InputError


@dataclass(frozen=True)
class SweepResult:
    """A finished (or resumed) sweep.

    Attributes:
        rows: Every run's row within the limit, in run-id order.
        out_dir: Where the table, report and plots are.
        ran: Runs executed by this call (the rest were already in the folder).
        files: The files written (runs.parquet, summary.md, plots).
    """

    rows: list[dict[str, Any]]
    out_dir: Path
    ran: int
    files: list[Path]


def check_overrides(suite: Suite, scene0: DrawnScene) -> None:
    """Build the first scene with every variant and grid point.

    A refusal that names an override's key is the suite file's mistake; any other is
    the scene's, and becomes a refused row when that run runs.

    Raises:
        SuiteError: Naming the variant or grid key, e.g.
            ``variants[1]."solver.method": unknown 'foo'; valid choices: gd, momentum, newton``.
    """
    from newtonapf.scene.build import scene_from_dict

    for v, variant in enumerate(suite.variants):
        for point in suite.grid_points():
            overrides = {**variant.overrides, **point}
            scene_keys, _ = split_run_keys(overrides)
            try:
                scene_from_dict(run_table(scene0.scene, overrides), source="scene 0")
            except InputError as e:
                key = next((k for k in scene_keys
                            if e.field == k or e.field.startswith(k + ".")
                            or e.field.startswith(k + "[")), None)
                if key is None:
                    continue  # the scene, not the key: a refused row at run time
                where = (f'variants[{v}]."{key}"' if key in variant.overrides
                         else f'grid."{key}"[{suite.grid[key].index(point[key])}]')
                raise SuiteError(where, e.reason) from None


def specs(suite: Suite, scene: DrawnScene, runs: list[RunId]) -> list[Job]:
    """The jobs of one drawn scene's runs."""
    meta = {f"scene.{k}": v for k, v in scene.meta.items()}
    points = suite.grid_points()
    jobs = []
    for r in runs:
        point = points[r.grid]
        identity = {
            "scene": r.scene, "variant": r.variant, "grid": r.grid,
            "family": suite.family.name, "seed": suite.seed, "redraws": scene.redraws,
            "label": suite.variants[r.variant].label, **meta,
            **{f"grid.{k}": v for k, v in point.items()},
        }
        spec = RunSpec(str(r), scene.scene, suite.overrides(r), suite.family.mode,
                       suite.timeout, identity)
        jobs.append(Job(str(r), spec, suite.timeout))
    return jobs


def run_suite(
    suite: Suite,
    out_dir: Path | str | None = None,
    *,
    workers: int | None = 1,
    scheduler: str | None = None,
    limit: int | None = None,
    on_start: Callable[[int, int, Cluster | None], None] | None = None,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
    job: JobFunction = run_task,
    report: bool = True,
    grace: float = 5.0,
) -> SweepResult:
    """Run a suite, resuming from ``out_dir`` when it holds some of its rows.

    Args:
        suite: The suite.
        out_dir: Output folder; None for ``bench-out/<suite name>``.
        workers: 1 for a serial run in this process (no Dask); N > 1 (or None for the
            core count) for a loopback ``LocalCluster`` of N worker processes.
        scheduler: Address of a running Dask scheduler to use instead.
        limit: Keep the first ``limit`` scenes, all their variants and grid points.
        on_start: Called once before running, with (runs to do, runs already done,
            the cluster or None).
        on_rows: Called with each batch of finished rows.
        job: The job function (a module-level function of a :class:`RunSpec`);
            :func:`newtonapf.bench.task.run` unless testing the machinery.
        report: Write summary.md and the plots (runs.parquet is always written).
        grace: Seconds past a run's ``timeout`` before a cluster restarts its worker
            (a run normally stops itself at its timeout; this catches one that hangs).

    Returns:
        The rows and the files written.
    """
    out = Path(out_dir) if out_dir is not None else Path("bench-out") / suite.name
    journal = Journal(out, suite)
    all_runs = list(suite.runs(limit))
    todo: dict[int, list[RunId]] = {}
    for r in all_runs:
        if str(r) not in journal.rows:
            todo.setdefault(r.scene, []).append(r)
    jobs: list[Job] = []
    for index, runs in todo.items():
        scene = draw_scene(suite.family, suite.params, suite.seed, index)
        if not jobs:  # the first scene: a bad override fails before the others are drawn
            try:
                check_overrides(suite, scene)
            except SuiteError as e:
                raise SuiteError(f"{suite.source}: {e.field}", e.reason) from None
        jobs.extend(specs(suite, scene, runs))
    cluster = None
    if jobs and (scheduler is not None or workers != 1):
        cluster = Cluster(workers, scheduler)
    try:
        if on_start is not None:
            on_start(len(jobs), len(all_runs) - len(jobs), cluster)

        def keep(rows: list[dict[str, Any]]) -> None:
            journal.append(rows)
            if on_rows is not None:
                on_rows(rows)

        execute(jobs, job, cluster=cluster, on_rows=keep, fail_row=failed_row, grace=grace)
    finally:
        if cluster is not None:
            cluster.close()
    rows = [journal.rows[str(r)] for r in all_runs]
    files = write_outputs(suite, rows, out, report)
    return SweepResult(rows, out, len(jobs), files)


def write_outputs(suite: Suite, rows: list[dict[str, Any]], out: Path, report: bool) -> list[Path]:
    """runs.parquet, and with ``report`` summary.md and the plots."""
    from newtonapf.bench.table import write_parquet

    files = [write_parquet(rows, out / "runs.parquet")]
    if not report:
        return files
    from newtonapf.bench.plots import write_plots

    title = f"{suite.name} ({suite.family.name}, seed {suite.seed})"
    plots = write_plots(rows, suite.grid_keys, out, title=title)
    (out / "summary.md").write_text(report_text(suite, rows, [p.name for p in plots]))
    return [*files, out / "summary.md", *plots]


def report_text(suite: Suite, rows: list[dict[str, Any]], plots: list[str]) -> str:
    """The ``summary.md`` of a suite's rows, with links to the plot files named."""
    from newtonapf.bench.fallback_report import fallback_lines
    from newtonapf.bench.report import summary_markdown

    by_scene = {r["scene"]: r.get("redraws") or 0 for r in rows}
    return summary_markdown(
        rows, suite_name=suite.name, family=suite.family.name, seed=suite.seed,
        count=len(by_scene), timeout=suite.timeout, grid_keys=suite.grid_keys,
        redraws=sum(by_scene.values()), scenes_redrawn=sum(1 for v in by_scene.values() if v),
        plots=plots, sections=fallback_lines(rows),
    )
