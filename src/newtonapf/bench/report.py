"""The report of a finished sweep: per-method statistics and ``summary.md``.

A sweep gives one row (a flat dict) per run, as :mod:`newtonapf.bench.task` writes it.
:func:`group_stats` reduces the rows to one :class:`GroupStats` per method, that is per
(variant, grid point), and :func:`summary_markdown` writes them as one Markdown table
with the sweep's identity above it and its failure reasons below.

What the numbers mean, since a reader of the table cannot ask:

- *success*: the row's ``success`` flag (the goal reached, and for control runs with no
  violation), with a 95 % Wilson score interval;
- *iterations* and *time to goal*: over the successful runs only, so that a method that
  stops early by failing does not look fast; ``n/a`` when nothing succeeded. Time to goal
  is the solve's wall time for plan runs and the simulated time for control runs;
- *min clearance*: ``rho - rho0`` [m] over every run that reports one (a failed run that
  still measured it counts: a violation is a violation);
- *violations*: summed; a plan run counts 1 when its min clearance is below 0, a control
  run counts its ticks inside ``rho0``;
- every run is one of three outcomes (:func:`outcome`): *reached* (a success), *missed*
  (it ran to its end without success: a stop reason such as ``stagnation``, or the goal
  reached through a violation) or *failed* (the run itself failed: ``error``,
  ``timeout``, ``nan``, ``refused``).
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from newtonapf.bench.stats import is_missing, percentile, present, wilson_interval
from newtonapf.errors import InputError

Row = Mapping[str, Any]
"""One run of a sweep: column name -> value (None where not applicable)."""


@dataclass(frozen=True)
class GroupStats:
    """Statistics of one method: one variant at one grid point.

    Attributes:
        variant: Variant index in the suite.
        label: The variant's label, e.g. ``"newton"`` or ``"solver.method=gd"``.
        grid: Grid key -> value of this group's grid point; ``{}`` without a grid.
        mode: ``"plan"``, ``"control"``, or ``"mixed"`` if the rows disagree.
        time_basis: Clock of ``time_to_goal_p50``: ``"wall"``, ``"simulated"`` or
            ``"mixed"`` (see :func:`time_basis`).
        runs: Number of runs (rows) in the group.
        successes: Number of successful runs.
        success_rate: ``successes / runs``, a fraction in [0, 1].
        ci_low: Lower end of the 95 % Wilson interval of the success rate (fraction).
        ci_high: Upper end of the 95 % Wilson interval (fraction).
        iterations_p50: Median iterations of the successful runs (control: ticks to the
            goal); None without a successful run that reports them.
        iterations_p90: 90th percentile of the same.
        time_to_goal_p50: Median time to the goal of the successful runs [s]: the
            simulated ``time_to_goal`` for control runs (and plan runs played back among
            moving obstacles), the solve's wall time ``solve_seconds`` for other plan
            runs; None when none is known.
        min_clearance: Smallest ``rho - rho0`` over the runs that report it [m].
        min_clearance_p50: Median of the runs' min clearances [m].
        violations: Sum of the runs' ``violations``.
        failures: Status -> number of runs, for every status other than ``"ok"``: the
            runs that failed.
        reasons: Failure reason -> number of unsuccessful runs (see
            :func:`failure_reason`), missed and failed alike.
    """

    variant: int
    label: str
    grid: dict[str, Any]
    mode: str
    time_basis: str
    runs: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    iterations_p50: float | None
    iterations_p90: float | None
    time_to_goal_p50: float | None
    min_clearance: float | None
    min_clearance_p50: float | None
    violations: int
    failures: dict[str, int]
    reasons: dict[str, int]

    @property
    def failed(self) -> int:
        """Runs that failed (any status but ``"ok"``)."""
        return sum(self.failures.values())

    @property
    def missed(self) -> int:
        """Runs that ran to their end without success."""
        return self.runs - self.successes - self.failed

    @property
    def name(self) -> str:
        """The label with the grid point, e.g. ``newton @ field.rho1=0.1``."""
        if not self.grid:
            return self.label
        point = ", ".join(f"{k}={format_value(v)}" for k, v in self.grid.items())
        return f"{self.label} @ {point}"


# ---------------------------------------------------------------- reading rows


def is_success(row: Row) -> bool:
    """Whether a run succeeded: its ``success`` cell is true (None and NaN are not)."""
    value = row.get("success")
    return not is_missing(value) and bool(value)


OUTCOMES = ("reached", "missed", "failed")
"""The outcomes of a run, as every report counts them."""


def outcome(row: Row) -> str:
    """``reached`` (a success), ``failed`` (a status other than ``ok``) or ``missed``."""
    if is_success(row):
        return "reached"
    status = row.get("status")
    return "failed" if status is not None and status != "ok" else "missed"


def outcome_counts(rows: Iterable[Row]) -> dict[str, int]:
    """Runs per outcome, every one of :data:`OUTCOMES` present (0 when none)."""
    counts = Counter(outcome(r) for r in rows)
    return {k: counts.get(k, 0) for k in OUTCOMES}


def outcome_text(counts: Mapping[str, int]) -> str:
    """``9 reached the goal, 51 missed it, 0 failed``."""
    return (f"{counts['reached']} reached the goal, {counts['missed']} missed it, "
            f"{counts['failed']} failed")


def failure_reason(row: Row) -> str | None:
    """Why a run did not succeed, or None if it did.

    The status for a run that failed (``error``, ``timeout``, ``nan``, ``refused``), else
    the solver's stop reason. A control run that reached the goal through a violation
    says so instead of ``goal``.
    """
    if is_success(row):
        return None
    status = row.get("status")
    if status is not None and status != "ok":
        return str(status)
    reason = row.get("reason")
    if reason is None:
        return "unknown"
    if reason == "goal":
        return "goal reached with violations"
    return str(reason)


def variant_of(row: Row) -> int:
    """The row's variant index (0 when the column is missing)."""
    value = row.get("variant")
    return 0 if is_missing(value) else int(value)


def grid_of(row: Row) -> int:
    """The row's grid index (0 when the column is missing: a suite without a grid)."""
    value = row.get("grid")
    return 0 if is_missing(value) else int(value)


def variant_names(rows: Iterable[Row]) -> dict[int, str]:
    """Variant index -> display name, in variant order.

    The name is the variant's label; a label that two variants share gets ``#index``
    appended so that plots and tables never merge them.
    """
    labels: dict[int, str] = {}
    for row in rows:
        v = variant_of(row)
        if v not in labels:
            label = row.get("label")
            labels[v] = f"variant {v}" if is_missing(label) else str(label)
    counts = Counter(labels.values())
    return {
        v: (f"{label} #{v}" if counts[label] > 1 else label)
        for v, label in sorted(labels.items())
    }


def time_basis(row: Row) -> str:
    """The clock of a run's time to the goal: ``"simulated"`` or ``"wall"``.

    A control run, and a plan run played back among moving obstacles (it has ``ticks``),
    reach the goal in simulated time; any other plan run's time is the solve's wall time.
    """
    simulated = row.get("mode") == "control" or not is_missing(row.get("ticks"))
    return "simulated" if simulated else "wall"


def time_to_goal(row: Row) -> float | None:
    """The run's time to the goal [s]: ``time_to_goal`` if simulated, else ``solve_seconds``.

    See :func:`time_basis`; None when the cell is empty.
    """
    key = "time_to_goal" if time_basis(row) == "simulated" else "solve_seconds"
    value = row.get(key)
    return None if is_missing(value) else float(value)


def _check_grid_keys(rows: Sequence[Row], grid_keys: Sequence[str]) -> None:
    """Raise if a grid key has no ``grid.<key>`` column in any row."""
    if isinstance(grid_keys, str):
        raise InputError("grid_keys", f"must be a sequence of keys, got the string {grid_keys!r}")
    for key in grid_keys:
        column = f"grid.{key}"
        if rows and not any(column in row for row in rows):
            raise InputError("grid_keys", f"no column {column!r} in the rows")


# ---------------------------------------------------------------- statistics


def group_stats(rows: Iterable[Row], grid_keys: Sequence[str]) -> list[GroupStats]:
    """Statistics per (variant, grid point), in variant order then grid order.

    Args:
        rows: The sweep's rows.
        grid_keys: The suite's ``[grid]`` keys (dotted, e.g. ``"field.rho1"``), in the
            suite's order; empty without a grid.

    Returns:
        One :class:`GroupStats` per group that has at least one row.

    Raises:
        InputError: If a grid key has no ``grid.<key>`` column.
    """
    rows = list(rows)
    _check_grid_keys(rows, grid_keys)
    names = variant_names(rows)
    groups: dict[tuple[int, int], list[Row]] = defaultdict(list)
    for row in rows:
        groups[(variant_of(row), grid_of(row))].append(row)
    return [
        _stats(variant, names[variant], members, grid_keys)
        for (variant, _), members in sorted(groups.items())
    ]


def _stats(variant: int, label: str, rows: list[Row], grid_keys: Sequence[str]) -> GroupStats:
    """The statistics of one group's rows."""
    grid = {}
    for key in grid_keys:
        values = [row.get(f"grid.{key}") for row in rows]
        grid[key] = next((v for v in values if not is_missing(v)), None)
    modes = {str(row.get("mode")) for row in rows}
    mode = modes.pop() if len(modes) == 1 else "mixed"
    won = [row for row in rows if is_success(row)]
    bases = {time_basis(row) for row in (won or rows)}
    successes = len(won)
    low, high = wilson_interval(successes, len(rows))
    iterations = [row.get("iterations") for row in won]
    clearances = present(row.get("min_clearance") for row in rows)
    violations = present(row.get("violations") for row in rows)
    failures = Counter(str(row.get("status")) for row in rows if row.get("status") != "ok")
    reasons = Counter(r for r in map(failure_reason, rows) if r is not None)
    return GroupStats(
        variant=variant,
        label=label,
        grid=grid,
        mode=mode,
        time_basis=bases.pop() if len(bases) == 1 else "mixed",
        runs=len(rows),
        successes=successes,
        success_rate=successes / len(rows),
        ci_low=low,
        ci_high=high,
        iterations_p50=percentile(iterations, 50),
        iterations_p90=percentile(iterations, 90),
        time_to_goal_p50=percentile([time_to_goal(row) for row in won], 50),
        min_clearance=float(clearances.min()) if clearances.size else None,
        min_clearance_p50=percentile(clearances, 50),
        violations=int(violations.sum()),
        failures=dict(sorted(failures.items())),
        reasons=dict(sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))),
    )


# ---------------------------------------------------------------- markdown


def format_value(value: Any) -> str:
    """A grid value as written in a table: ``0.1``, ``2``, ``gd``."""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def success_text(stats: GroupStats) -> str:
    """Success rate with its 95 % interval in percent, e.g. ``87.3 % [85.1, 89.2]``."""
    return (
        f"{100 * stats.success_rate:.1f} % "
        f"[{100 * stats.ci_low:.1f}, {100 * stats.ci_high:.1f}]"
    )


def _count(value: float | None) -> str:
    """An iteration statistic: ``n/a``, ``12`` or ``12.5``."""
    if value is None:
        return "n/a"
    return f"{value:.0f}" if float(value).is_integer() else f"{value:.1f}"


def _seconds(value: float | None) -> str:
    """A time [s] to three significant digits, ``n/a`` when unknown."""
    if value is None:
        return "n/a"
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.3g}"


def _millimetres(value: float | None) -> str:
    """A clearance given in [m], written in [mm] to 0.1 mm."""
    return "n/a" if value is None else f"{1e3 * value:.1f}"


def _failures(failures: Mapping[str, int]) -> str:
    """``3 (error 2, timeout 1)``, or ``0``."""
    if not failures:
        return "0"
    by_status = ", ".join(f"{status} {n}" for status, n in failures.items())
    return f"{sum(failures.values())} ({by_status})"


def _cell(text: str) -> str:
    """Table cell text with its pipes escaped."""
    return text.replace("|", "\\|")


def _time_header(bases: set[str]) -> str:
    if bases == {"wall"}:
        return "Time to goal p50 [s, wall]"
    if bases == {"simulated"}:
        return "Time to goal p50 [s, simulated]"
    return "Time to goal p50 [s]"


def _time_cell(stats: GroupStats, mixed: bool) -> str:
    text = _seconds(stats.time_to_goal_p50)
    if mixed and stats.time_to_goal_p50 is not None:
        text += {"wall": " (wall)", "simulated": " (sim.)"}.get(stats.time_basis, " (mixed)")
    return text


def table_markdown(groups: Sequence[GroupStats], grid_keys: Sequence[str]) -> list[str]:
    """The Markdown table of ``groups``: a header, a rule and one line per group."""
    bases = {g.time_basis for g in groups}
    mixed = len(bases) > 1
    header = [
        "Variant", *grid_keys, "Runs", "Success [95 % CI]", "Iterations p50",
        "Iterations p90", _time_header(bases), "Min clearance [mm]",
        "Min clearance p50 [mm]", "Violations", "Missed", "Failed",
    ]
    lines = [
        "| " + " | ".join(_cell(h) for h in header) + " |",
        "|" + "|".join(["---"] * (1 + len(grid_keys)) + ["---:"] * 9 + ["---"]) + "|",
    ]
    for g in groups:
        cells = [
            g.label, *(format_value(g.grid.get(k)) for k in grid_keys), str(g.runs),
            success_text(g), _count(g.iterations_p50), _count(g.iterations_p90),
            _time_cell(g, mixed), _millimetres(g.min_clearance),
            _millimetres(g.min_clearance_p50), str(g.violations), str(g.missed),
            _failures(g.failures),
        ]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines


def _time_note(bases: set[str]) -> str:
    parts = []
    if bases & {"wall", "mixed"}:
        parts.append("for plan runs the wall time of the solve (`solve_seconds`)")
    if bases & {"simulated", "mixed"}:
        parts.append("for control runs (and plans played back among moving obstacles) "
                     "the simulated time to the goal (`time_to_goal`)")
    return " and ".join(parts)


def _reason_lines(groups: Sequence[GroupStats]) -> list[str]:
    """One line per reason a run did not succeed: its total and its count per variant."""
    totals: Counter[str] = Counter()
    for g in groups:
        totals.update(g.reasons)
    if not totals:
        return ["Every run reached the goal."]
    lines = []
    for reason, total in sorted(totals.items(), key=lambda kv: (-kv[1], kv[0])):
        per_variant: Counter[str] = Counter()
        for g in groups:
            per_variant[g.label] += g.reasons.get(reason, 0)
        where = ", ".join(f"{label}: {n}" for label, n in per_variant.items() if n)
        lines.append(f"- `{reason}`: {total} runs ({where})")
    return lines


def _plot_link(plot: str | Path) -> str:
    """A relative file name for a plot (an absolute path is cut to its name)."""
    path = Path(plot)
    name = path.name if path.is_absolute() else path.as_posix()
    return f"![{path.stem}]({name})"


def summary_markdown(
    rows: Iterable[Row],
    *,
    suite_name: str,
    family: str,
    seed: int,
    count: int,
    timeout: float,
    grid_keys: Sequence[str],
    redraws: int,
    scenes_redrawn: int,
    plots: Sequence[str | Path] = (),
    sections: Sequence[str] = (),
) -> str:
    """The sweep's ``summary.md``: identity, one table of every method, failures, plots.

    Args:
        rows: The sweep's rows.
        suite_name: The suite's ``name``.
        family: The scene generator's name.
        seed: The suite's seed.
        count: The suite's scene count (a ``--limit`` run may hold fewer scenes).
        timeout: Time limit per run [s].
        grid_keys: The suite's ``[grid]`` keys in order; empty without a grid.
        redraws: Total number of redraws of refused scenes.
        scenes_redrawn: Number of scenes that needed at least one redraw.
        plots: Plot files to link, relative to the summary (absolute paths are cut to
            their file names).
        sections: Further Markdown lines, before the plots (the global fallback's table:
            :func:`newtonapf.bench.fallback_report.fallback_lines`).

    Returns:
        The Markdown text, ending with a newline.

    Raises:
        InputError: If a grid key has no ``grid.<key>`` column.
    """
    rows = list(rows)
    groups = group_stats(rows, grid_keys)
    scenes = len({row.get("scene") for row in rows})
    variants = len({variant_of(row) for row in rows})
    points = len({grid_of(row) for row in rows})
    of_count = f" (of the suite's {count})" if scenes != count else ""
    shape = f"{scenes} scenes{of_count} x {variants} variants"
    if grid_keys:
        shape += f" x {points} grid points"
    expected = scenes * variants * (points if grid_keys else 1)
    recorded = "" if expected == len(rows) else f" expected, {len(rows)} recorded"
    timeout_text = f"{timeout:g} s" if math.isfinite(timeout) else "no"
    lines = [
        f"# Benchmark `{suite_name}`",
        "",
        f"- Family `{family}`, seed {seed}, {timeout_text} time limit per run.",
        f"- {shape} = {expected} runs{recorded}: {outcome_text(outcome_counts(rows))}.",
        f"- Redraws of refused scenes: {redraws} in total; "
        f"{scenes_redrawn} of {count} scenes needed at least one.",
    ]
    if grid_keys:
        lines.append(f"- Grid: {', '.join(f'`{k}`' for k in grid_keys)}.")
    lines.append("")
    if not groups:
        lines += ["No runs.", ""]
        return "\n".join(lines)
    bases = {g.time_basis for g in groups}
    lines += table_markdown(groups, grid_keys)
    lines += [
        "",
        "Success: the goal reached (control runs: with no violation), with a 95 % Wilson "
        "score interval. Iterations (control: ticks) and time to goal are over the "
        "successful runs only, n/a where none succeeded; time to goal is "
        f"{_time_note(bases)}. Min clearance is `rho - rho0` over the runs that report "
        "one; below 0 is inside the forbidden zone. Violations are summed: a plan run "
        "counts 1 when its min clearance is below 0, a control run its ticks inside "
        "`rho0`. Every run that did not succeed either missed (it ran to its end: a stop "
        "reason below, or the goal reached through a violation) or failed (the run itself: "
        "error, timeout, nan, refused).",
        "",
        "## Why runs did not succeed",
        "",
        *_reason_lines(groups),
        "",
    ]
    lines += sections
    if plots:
        lines += ["## Plots", ""]
        for plot in plots:
            lines += [_plot_link(plot), ""]
    return "\n".join(lines)
