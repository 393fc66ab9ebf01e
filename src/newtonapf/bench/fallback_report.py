"""The global fallback's section of ``summary.md``: success, time to solution, path length.

It appears when a sweep has a variant with the fallback (``solver.fallback = "ompl"``) or
the OMPL-only peer (``bench.mode = "ompl"``), and answers what the fallback is for:

- *success* with its 95 % Wilson interval, and how many runs used the fallback;
- *time to solution* p50 and p90: the solve's wall time (``solve_seconds``: the local
  run, then the fallback when it ran) over the successful runs;
- *path length* p50: the joint-space length of the successful runs' rows [rad];
- *time where Newton solves alone*: the median time over the scenes that the reference
  variant (Newton with no fallback, the first such) solves: the fallback starts only on
  a stall, so there it should change nothing but noise.

Below the table, each fallback variant is set against each OMPL-only variant: success,
and the ratio of the median times to solution.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

from newtonapf.bench.report import Row, grid_of, is_success, variant_names, variant_of
from newtonapf.bench.stats import is_missing, percentile, wilson_interval


def is_fallback(row: Row) -> bool:
    """Whether a row ran with the global fallback enabled."""
    return row.get("parameters.fallback") == "ompl"


def is_peer(row: Row) -> bool:
    """Whether a row is the OMPL-only peer (``bench.mode = "ompl"``)."""
    return row.get("mode") == "ompl"


def is_reference(row: Row) -> bool:
    """Whether a row is a plain Newton plan run, with no fallback."""
    return (row.get("mode") == "plan" and row.get("parameters.method") == "newton"
            and row.get("parameters.fallback") in ("none", None))


def has_global(rows: Sequence[Row]) -> bool:
    """Whether the sweep has a fallback or an OMPL-only variant."""
    return any(is_fallback(r) or is_peer(r) for r in rows)


def _seconds(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}"


def _times(rows: Sequence[Row]) -> list[float | None]:
    return [None if is_missing(r.get("solve_seconds")) else float(r["solve_seconds"])
            for r in rows]


def fallback_lines(rows: Sequence[Row]) -> list[str]:
    """The section's Markdown lines (empty when :func:`has_global` is false)."""
    rows = list(rows)
    if not has_global(rows):
        return []
    names = variant_names(rows)
    groups: dict[tuple[int, int], list[Row]] = defaultdict(list)
    for row in rows:
        groups[(variant_of(row), grid_of(row))].append(row)
    keys = sorted(groups)
    reference = next((k for k in keys if all(is_reference(r) for r in groups[k])), None)
    alone = ({r.get("scene") for r in groups[reference] if is_success(r)}
             if reference is not None else set())
    ref_name = names[reference[0]] if reference is not None else None

    def label(key: tuple[int, int]) -> str:
        grids = {grid_of(r) for r in rows}
        return names[key[0]] + (f" (grid {key[1]})" if len(grids) > 1 else "")

    header = [
        "Variant", "Runs", "Success [95 % CI]", "Fallback used", "Time to solution p50 [s]",
        "Time to solution p90 [s]", "Path length p50 [rad]",
        f"Time p50 where `{ref_name}` solves alone [s]" if ref_name else
        "Time p50 where Newton solves alone [s]",
    ]
    lines = [
        "## Global fallback",
        "",
        "| " + " | ".join(header) + " |",
        "|---|" + "---:|" * (len(header) - 1),
    ]
    p50: dict[tuple[int, int], float | None] = {}
    for key in keys:
        members = groups[key]
        won = [r for r in members if is_success(r)]
        low, high = wilson_interval(len(won), len(members))
        rate = len(won) / len(members)
        times = _times(won)
        p50[key] = percentile(times, 50)
        on_alone = _times([r for r in won if r.get("scene") in alone])
        used = sum(1 for r in members if r.get("fallback_used") is True)
        cells = [
            label(key), str(len(members)), _success(rate, low, high),
            str(used) if not is_peer(members[0]) else "n/a",
            _seconds(p50[key]), _seconds(percentile(times, 90)),
            _seconds(percentile([r.get("path_length") for r in won], 50)),
            _seconds(percentile(on_alone, 50)) if alone else "n/a",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Time to solution is the solve's wall time (`solve_seconds`: the local run, then "
        "the fallback when it ran; for the OMPL-only peer, goal configurations, planning "
        "and OMPL's simplifier) over the successful runs; path length is the joint-space "
        "length of their rows. The last column is the median time over the "
        f"{len(alone)} scenes the plain Newton variant solves alone."
        if alone else
        "Time to solution is the solve's wall time over the successful runs.",
        "",
    ]
    for f in (k for k in keys if all(is_fallback(r) for r in groups[k])):
        for peer in (k for k in keys if all(is_peer(r) for r in groups[k])):
            a, b = p50[f], p50[peer]
            ratio = f"{b / a:.3g}" if a and b else "n/a"
            won_f = sum(map(is_success, groups[f]))
            won_p = sum(map(is_success, groups[peer]))
            lines.append(
                f"- `{label(f)}` against `{label(peer)}`: {won_f} against {won_p} successes "
                f"of {len(groups[f])}; median time to solution {_seconds(a)} s against "
                f"{_seconds(b)} s (peer / fallback: {ratio})."
            )
        if reference is not None:
            ref_alone = percentile(
                _times([r for r in groups[reference] if is_success(r)]), 50)
            f_alone = percentile(
                _times([r for r in groups[f] if is_success(r) and r.get("scene") in alone]), 50)
            lines.append(
                f"- On the {len(alone)} scenes `{label(reference)}` solves alone, `{label(f)}` "
                f"takes {_seconds(f_alone)} s (median) against {_seconds(ref_alone)} s."
            )
    lines.append("")
    return lines


def _success(rate: float, low: float, high: float) -> str:
    """As :func:`newtonapf.bench.report.success_text`: ``87.3 % [85.1, 89.2]``."""
    return f"{100 * rate:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"

