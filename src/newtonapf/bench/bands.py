"""Safety among fast movers, per speed band: runs joined with the escape oracle's verdicts.

The published table of the ``dynamic_fast`` suite (``docs/bench/dynamic_fast/bands.md``).
Its inputs, in one folder:

- ``runs.parquet``: the suite's controller rows, as ``newtonapf bench`` writes them;
- ``verdicts.json``: the escape oracle's verdict per scene
  (``python benchmarks/escape_oracle.py SUITE --out verdicts.json``). A verdict belongs to
  the scene, not to a variant: ``escapable`` means a motion within the scene's limits
  keeps every pair outside ``rho0`` for the whole run; ``unknown`` that none was found;
- ``neo.parquet`` (optional): NEO's rows on the suite's Panda scenes
  (``python benchmarks/compare_neo.py --suite SUITE --out neo.parquet``), with the same
  column names.

Per method (a variant's label) and speed band (the scene's ``scene.band``) it counts:

- *scenes*, and among them the *escapable* ones;
- *violated, escapable* / *violated, unknown*: runs with at least one tick inside
  ``rho0`` (``violations > 0``), among the escapable and the unknown scenes;
- *goal at end*: runs that end within the goal's tolerances (``final_error <
  scene.tolerance``, and ``final_orientation_error < scene.orientation_tolerance`` for a
  pose goal) with no violation, among the escapable scenes;
- *worst penetration*: the deepest any run went inside ``rho0``, ``-min_clearance`` [mm]
  (0 when none did);
- *infeasible ticks*: the sum of the runs' ``infeasible_ticks`` (the safety filter's ticks
  with no command meeting every constraint; NEO's ticks whose QP had no solution), ``n/a``
  for a method whose rows do not report it;
- *acceleration breaches*: runs whose commanded acceleration (``peak_joint_acceleration``,
  the largest change of a joint's commanded velocity in a tick times the rate) passed the
  limit the run was given (``limits.acceleration``) on some joint, and the worst
  ratio of the two (``n/a`` without those columns);
- *slowest tick*: the largest ``latency_us.max`` [ms] of the runs, and the largest
  ``latency_us.p99`` (wall time on the machine that ran them: shared cores make both
  upper figures, and a process's first run includes loading the compiled kernels).

Runs that did not end by themselves (``status`` other than ``ok``) count in none of the
outcome columns and are listed under the table.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from newtonapf.bench.stats import is_missing
from newtonapf.errors import InputError

Row = Mapping[str, Any]
VERDICTS = ("escapable", "unknown")


@dataclass(frozen=True)
class BandStats:
    """One method in one speed band (or over all bands).

    Attributes:
        method: The variant's label.
        band: The band's index, or None for all bands together.
        band_text: ``0-0.5`` [m/s], or ``all``.
        scenes: Runs of the method in the band (one per scene).
        escapable: Of those, scenes the oracle found escapable.
        violated_escapable: Runs with a violation among the escapable scenes.
        violated_unknown: Runs with a violation among the unknown scenes.
        goal_escapable: Escapable scenes whose run ends at the goal with no violation.
        worst_penetration: Deepest ``-min_clearance`` over the runs, >= 0 [m]; None
            when no run reports a clearance.
        infeasible_ticks: Sum of ``infeasible_ticks``; None when no run reports it.
        accel_breaches: Runs over their acceleration limit on some joint; None when no
            run reports its peak acceleration and limits.
        worst_accel_ratio: Largest peak acceleration / limit over the runs [1], or None.
        slowest_tick: Largest ``latency_us.max`` [s], or None.
        worst_p99_tick: Largest ``latency_us.p99`` [s], or None.
        failed: Ids of runs whose status is not ``ok``.
    """

    method: str
    band: int | None
    band_text: str
    scenes: int
    escapable: int
    violated_escapable: int
    violated_unknown: int
    goal_escapable: int
    worst_penetration: float | None
    infeasible_ticks: int | None
    accel_breaches: int | None
    worst_accel_ratio: float | None
    slowest_tick: float | None
    worst_p99_tick: float | None
    failed: tuple[str, ...]

    @property
    def unknown(self) -> int:
        """Scenes the oracle left unknown."""
        return self.scenes - self.escapable


def _ok(row: Row) -> bool:
    return row.get("status") == "ok"


def violated(row: Row) -> bool:
    """Whether a finished run had a tick inside ``rho0``."""
    v = row.get("violations")
    return _ok(row) and not is_missing(v) and int(v) > 0


def goal_at_end(row: Row) -> bool:
    """Whether a finished run ends within the goal's tolerances, with no violation."""
    if not _ok(row) or violated(row):
        return False
    pos, tol = row.get("final_error"), row.get("scene.tolerance")
    if is_missing(pos) or is_missing(tol) or not float(pos) < float(tol):
        return False
    ang = row.get("final_orientation_error")
    if row.get("scene.pose_goal") and not is_missing(ang):
        ang_tol = row.get("scene.orientation_tolerance")
        return not is_missing(ang_tol) and float(ang) < float(ang_tol)
    return True


ACCEL_TOLERANCE = 1e-6
"""Relative slack of :func:`accel_ratio` > 1 before a run counts as a breach (rounding of
``(v[k+1] - v[k]) * rate`` at the limit)."""


def accel_ratio(row: Row) -> float | None:
    """Largest ``peak_joint_acceleration[j] / limits.acceleration[j]`` of a finished run.

    None when the row lacks either column (NEO's rows, or a run that did not finish).
    """
    peak, lim = row.get("peak_joint_acceleration"), row.get("limits.acceleration")
    if not _ok(row) or is_missing(peak) or is_missing(lim):
        return None
    if isinstance(peak, str):
        peak = json.loads(peak)
    if isinstance(lim, str):
        lim = json.loads(lim)
    if not len(peak) or len(peak) != len(lim):
        return None
    return max(float(p) / float(a) for p, a in zip(peak, lim, strict=True))


def band_text(row: Row) -> str:
    """The row's speed band as written in the table, e.g. ``0.5-1`` [m/s]."""
    return f"{float(row['scene.band_lo']):g}-{float(row['scene.band_hi']):g}"


def verdict_of(verdicts: Mapping[int, str], row: Row) -> str:
    """The oracle's verdict on the row's scene.

    Raises:
        InputError: When the scene has no verdict.
    """
    scene = int(row["scene"])
    if scene not in verdicts:
        raise InputError("verdicts", f"no verdict for scene {scene}")
    return verdicts[scene]


def _stats(method: str, band: int | None, text: str, rows: Sequence[Row],
           verdicts: Mapping[int, str]) -> BandStats:
    esc = [r for r in rows if verdict_of(verdicts, r) == "escapable"]
    unk = [r for r in rows if verdict_of(verdicts, r) != "escapable"]
    clear = [float(r["min_clearance"]) for r in rows
             if _ok(r) and not is_missing(r.get("min_clearance"))]
    ticks = [int(r["infeasible_ticks"]) for r in rows
             if not is_missing(r.get("infeasible_ticks"))]
    ratios = [x for x in (accel_ratio(r) for r in rows) if x is not None]
    slow = [float(r["latency_us.max"]) * 1e-6 for r in rows
            if _ok(r) and not is_missing(r.get("latency_us.max"))]
    p99 = [float(r["latency_us.p99"]) * 1e-6 for r in rows
           if _ok(r) and not is_missing(r.get("latency_us.p99"))]
    return BandStats(
        method=method, band=band, band_text=text, scenes=len(rows), escapable=len(esc),
        violated_escapable=sum(violated(r) for r in esc),
        violated_unknown=sum(violated(r) for r in unk),
        goal_escapable=sum(goal_at_end(r) for r in esc),
        worst_penetration=max((max(0.0, -c) for c in clear), default=None),
        infeasible_ticks=sum(ticks) if ticks else None,
        accel_breaches=(sum(x > 1.0 + ACCEL_TOLERANCE for x in ratios) if ratios else None),
        worst_accel_ratio=max(ratios) if ratios else None,
        slowest_tick=max(slow) if slow else None,
        worst_p99_tick=max(p99) if p99 else None,
        failed=tuple(str(r.get("id")) for r in rows if not _ok(r)),
    )


def band_stats(rows: Iterable[Row], verdicts: Mapping[int, str]) -> list[BandStats]:
    """Per method (in first-seen order), one :class:`BandStats` per band and one for all.

    Raises:
        InputError: When a row's scene has no verdict, or a verdict is not one of
            :data:`VERDICTS`.
    """
    for s, v in verdicts.items():
        if v not in VERDICTS:
            raise InputError(f"verdicts[{s}]", f"must be one of {', '.join(VERDICTS)}, got {v!r}")
    by_method: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        by_method[str(r.get("label"))].append(r)
    out = []
    for method, members in by_method.items():
        bands: dict[int, list[Row]] = defaultdict(list)
        for r in members:
            bands[int(r["scene.band"])].append(r)
        for b in sorted(bands):
            out.append(_stats(method, b, band_text(bands[b][0]), bands[b], verdicts))
        out.append(_stats(method, None, "all", members, verdicts))
    return out


def _of(k: int, n: int) -> str:
    """``k of n (p %)``, or ``-`` for ``n = 0``."""
    return "-" if n == 0 else f"{k} of {n} ({100.0 * k / n:.0f} %)"


def table_markdown(stats: Sequence[BandStats]) -> list[str]:
    """The table's lines: a header, a rule and one line per :class:`BandStats`."""
    lines = [
        "| Method | Band [m/s] | Scenes | Escapable | Violated, escapable | Violated, unknown "
        "| Goal at end, no violation (escapable) | Worst penetration [mm] | Infeasible ticks "
        "| Acceleration breaches (worst x limit) | Slowest tick, worst p99 [ms] |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in stats:
        pen = "n/a" if s.worst_penetration is None else f"{1e3 * s.worst_penetration:.1f}"
        ticks = "n/a" if s.infeasible_ticks is None else str(s.infeasible_ticks)
        acc = ("n/a" if s.accel_breaches is None
               else f"{s.accel_breaches} ({s.worst_accel_ratio:.2f})")
        slow = "n/a" if s.slowest_tick is None else f"{1e3 * s.slowest_tick:.1f}"
        if s.worst_p99_tick is not None:
            slow += f", {1e3 * s.worst_p99_tick:.1f}"
        band = "**all**" if s.band is None else s.band_text
        lines.append(
            f"| {s.method} | {band} | {s.scenes} | {s.escapable} "
            f"| {_of(s.violated_escapable, s.escapable)} | {_of(s.violated_unknown, s.unknown)} "
            f"| {_of(s.goal_escapable, s.escapable)} | {pen} | {ticks} | {acc} | {slow} |"
        )
    return lines


def _failed_lines(stats: Sequence[BandStats]) -> list[str]:
    ids = sorted({i for s in stats if s.band is None for i in s.failed})
    if not ids:
        return []
    return ["", f"Runs that did not finish (not counted above): {', '.join(ids)}."]


def sphere_lines(neo_rows: Sequence[Row], verdicts: Mapping[int, str]) -> list[str]:
    """Violations of the link/sphere pairs alone, one line per method that reports them.

    Each line gives the method's runs with a ``sphere_violations > 0`` among the
    escapable scenes, and the deepest ``-min_sphere_clearance`` [mm].
    """
    by_method: dict[str, list[Row]] = defaultdict(list)
    for r in neo_rows:
        if _ok(r) and not is_missing(r.get("sphere_violations")):
            by_method[str(r.get("label"))].append(r)
    lines = []
    for method, rows in by_method.items():
        esc = [r for r in rows if verdict_of(verdicts, r) == "escapable"]
        hit = sum(int(r["sphere_violations"]) > 0 for r in esc)
        worst = max((max(0.0, -float(r["min_sphere_clearance"])) for r in rows
                     if not is_missing(r.get("min_sphere_clearance"))), default=0.0)
        lines.append(f"- {method}: {_of(hit, len(esc))} escapable runs with a link/sphere "
                     f"pair inside `rho0`; worst {1e3 * worst:.1f} mm.")
    return lines


def bands_markdown(
    rows: Sequence[Row],
    verdicts: Mapping[int, str],
    neo_rows: Sequence[Row] = (),
    *,
    suite_name: str,
    seed: int,
    oracle: Mapping[str, Any] | None = None,
) -> str:
    """The ``bands.md`` text: all scenes, then the Panda scenes with NEO beside.

    Args:
        rows: The controller's rows.
        verdicts: Scene -> ``escapable`` | ``unknown``.
        neo_rows: NEO's rows (Panda scenes only), or none.
        suite_name: The suite's name.
        seed: The suite's seed.
        oracle: The oracle's settings to quote (``oracle_seed``, ``max_rollouts``,
            ``budget_s``, ``cut_by_time``), or None.

    Raises:
        InputError: When a scene has no verdict.
    """
    scenes = sorted({int(r["scene"]) for r in rows})
    counts = {v: sum(verdicts.get(s) == v for s in scenes) for v in VERDICTS}
    robots: dict[str, int] = defaultdict(int)
    for s in scenes:
        robots[next(str(r.get("scene.robot")) for r in rows if int(r["scene"]) == s)] += 1
    lines = [
        f"# `{suite_name}`: violations against the escape oracle, per speed band",
        "",
        f"- Suite `{suite_name}`, seed {seed}: {len(scenes)} scenes ("
        + ", ".join(f"{n} {name}" for name, n in sorted(robots.items())) + ").",
        f"- Escape oracle (`benchmarks/escape_oracle.py`): {counts['escapable']} escapable, "
        f"{counts['unknown']} unknown"
        + ("" if oracle is None else
           f" (seed {oracle.get('oracle_seed')}, at most {oracle.get('max_rollouts')} "
           f"candidates and {oracle.get('budget_s'):g} s per scene; "
           f"{oracle.get('cut_by_time', 0)} cut by the time limit)") + ".",
        "",
        "## All scenes",
        "",
        *table_markdown(band_stats(rows, verdicts)),
        *_failed_lines(band_stats(rows, verdicts)),
    ]
    if neo_rows:
        neo_scenes = {int(r["scene"]) for r in neo_rows}
        mine = [r for r in rows if int(r["scene"]) in neo_scenes]
        both = band_stats([*mine, *neo_rows], verdicts)
        lines += [
            "",
            f"## The {len(neo_scenes)} Panda scenes, NEO beside",
            "",
            "NEO (`benchmarks/compare_neo.py --suite`) with its collision-damper rows "
            "rebuilt from the closest point's world-frame Jacobian, without and with the "
            "obstacle's velocity along the normal in the damper's bound; judged on the "
            "same capsules and `rho0` at every tick. Its infeasible ticks are those whose "
            "QP had no solution (the arm held still).",
            "",
            *table_markdown(both),
            *_failed_lines(both),
        ]
        spheres = sphere_lines(neo_rows, verdicts)
        if spheres:
            lines += ["", "NEO does not avoid self-collision; counting the link/sphere pairs "
                      "alone:", "", *spheres]
    lines += [
        "",
        "Violated: runs with at least one tick inside `rho0` (obstacle or self pairs). "
        "Goal at end: the run's last tick within the goal's tolerances, with no violation. "
        "Worst penetration: the deepest any run went inside `rho0`. Each scene's verdict "
        "is the oracle's, the same for every method: `escapable` means a motion within the "
        "scene's joint speed and acceleration limits keeps every pair outside `rho0` for "
        "the whole run (checked densely between ticks); `unknown` means none was found.",
        "",
    ]
    return "\n".join(lines)


def read_verdicts(path: Path | str) -> tuple[dict[int, str], dict[str, Any]]:
    """(scene -> verdict, the file's other keys) of a ``verdicts.json``.

    Raises:
        InputError: On a file that cannot be read or has no ``verdicts`` list.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
        verdicts = {int(v["scene"]): str(v["verdict"]) for v in doc["verdicts"]}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise InputError(str(p), f"is not a verdicts file ({type(e).__name__}: {e})") from None
    return verdicts, {k: v for k, v in doc.items() if k != "verdicts"}


def folder_text(folder: Path | str) -> str:
    """The ``bands.md`` text of a published folder's runs, verdicts and NEO rows.

    The folder is named after its suite (``docs/bench/<suite>``).
    """
    from newtonapf.bench.table import read_parquet

    d = Path(folder)
    for name in ("runs.parquet", "verdicts.json"):
        if not (d / name).is_file():
            raise InputError(str(d), f"has no {name}")
    rows = read_parquet(d / "runs.parquet")
    verdicts, info = read_verdicts(d / "verdicts.json")
    neo = read_parquet(d / "neo.parquet") if (d / "neo.parquet").is_file() else []
    if not rows:
        raise InputError(str(d / "runs.parquet"), "has no rows")
    return bands_markdown(rows, verdicts, neo, suite_name=d.name, seed=int(rows[0]["seed"]),
                          oracle=info)


def main(argv: list[str] | None = None) -> int:
    """``python -m newtonapf.bench.bands DIR``: write ``DIR/bands.md``; exit 2 on bad input."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m newtonapf.bench.bands DIR", file=sys.stderr)
        return 2
    try:
        text = folder_text(args[0])
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args[0]) / "bands.md"
    out.write_text(text)
    print(out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


__all__ = ["BandStats", "accel_ratio", "band_stats", "bands_markdown", "folder_text", "goal_at_end",
           "read_verdicts", "violated"]
