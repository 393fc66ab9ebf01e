"""The paper's Tables 2 and 4 as markdown, with our numbers beside the published ones.

Method keys follow :mod:`newtonapf.reproduce.runs`: ``newton``, ``gd``, ``momentum`` and
``safeguarded`` (Newton's direction with the safeguarded step policy, which the paper
does not have). Keys the paper has no row for are added below its rows with ``n/a``.

Our numbers may come in two columns: ``Ours``, the reproduction's own setting, and
:data:`CLOSEST` (``Ours (closest grid setting)``), the same rows at the grid point of the
paper map nearest the paper (docs/reproduction.md), each with its parameter line under
the table.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from newtonapf.solver.run import PlanResult

PAPER_TABLE2: dict[str, float] = {"gd": 0.0356, "newton": 0.0540}
"""Table 2: minimum ``rho(15, j) - rho0`` of Test 1 [m], by method key."""

PAPER_TABLE4: dict[str, int] = {"newton": 55, "gd": 18073, "momentum": 7928}
"""Table 4: iterations to the 0.02 m goal tolerance in Test 2, by method key."""

LABELS: dict[str, str] = {
    "newton": "Newton",
    "gd": "Fixed step gradient descent",
    "momentum": "Gradient descent with momentum",
    "safeguarded": "Newton, safeguarded step (ours only)",
}
"""Row labels, by method key; the Table 2 label of ``gd`` is ``Gradient descent``."""

CLOSEST = "Ours (closest grid setting)"
"""Title of the second column of ours: the rows at the paper map's nearest grid point."""


def _label(key: str, table: int) -> str:
    if table == 2 and key == "gd":
        return "Gradient descent"
    return LABELS.get(key, key)


def _order(paper: Mapping[str, Any], ours: Mapping[str, Any]) -> list[str]:
    """The paper's rows in its order, then ours that it lacks, in the order given."""
    return [*paper, *(k for k in ours if k not in paper)]


def _format(value: Any) -> str:
    """A number as ``%g``; anything else as ``str``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value:g}"
    return str(value)


def parameter_line(params: Mapping[str, Any] | None, head: str = "Parameters") -> str:
    """``Parameters: k_att=1, k_rep=0.0025, ...`` (numbers as ``%g``), or ``""``.

    A value that is itself a mapping, such as one alpha per method, becomes one entry
    per key: ``alpha[newton]=0.028284, alpha[gd]=0.014142``.

    Args:
        params: Name to value; values may be strings that carry their own units, or
            mappings of such values.
        head: The line's first word(s), before the colon.
    """
    if not params:
        return ""
    parts = []
    for k, v in params.items():
        if isinstance(v, Mapping):
            parts += [f"{k}[{sub}]={_format(x)}" for sub, x in v.items()]
        else:
            parts.append(f"{k}={_format(v)}")
    return f"{head}: " + ", ".join(parts)


def _join(
    rows: list[list[str]],
    params: Mapping[str, Any] | None,
    closest_params: Mapping[str, Any] | None = None,
) -> str:
    lines = ["| " + " | ".join(r) + " |" for r in rows]
    lines.insert(1, "|" + "|".join("---" for _ in rows[0]) + "|")
    text = "\n".join(lines) + "\n"
    for line in (parameter_line(params), parameter_line(closest_params, CLOSEST)):
        text += f"\n{line}\n" if line else ""
    return text


def table2_markdown(
    ours: Mapping[str, float],
    params: Mapping[str, Any] | None = None,
    closest: Mapping[str, float] | None = None,
    closest_params: Mapping[str, Any] | None = None,
) -> str:
    """Table 2: minimum clearance of the last link over Test 1, paper and ours.

    Args:
        ours: Method key to our minimum ``rho(15, j) - rho0`` [m] over the run and all j.
        params: Parameters printed in one line under the table.
        closest: The same at the closest grid setting, a column :data:`CLOSEST`; None
            for no such column.
        closest_params: That setting, printed in a line ``Ours (closest grid setting):``.

    Returns:
        A markdown table ``Method | Paper (m) | Ours (m) [| Ours (closest...) (m)]`` and
        the parameter lines.
    """
    columns = [ours] if closest is None else [ours, closest]
    titles = ["Ours", CLOSEST][: len(columns)]
    rows = [["Method", "Paper: minimum distance (m)",
             *(f"{t}: minimum distance (m)" for t in titles)]]
    for key in _order(PAPER_TABLE2, ours):
        paper = f"{PAPER_TABLE2[key]:.4f}" if key in PAPER_TABLE2 else "n/a"
        mine = [f"{c[key]:.4f}" if key in c else "not run" for c in columns]
        rows.append([_label(key, 2), paper, *mine])
    return _join(rows, params, closest_params if closest is not None else None)


def _ratio(value: int | None, ref: int | None) -> str:
    if value is None or not ref:
        return "n/a"
    return f"{value / ref:.1f}"


def _iterations(ours: Mapping[str, int | None], notes: Mapping[str, str], key: str) -> str:
    if key not in ours:
        return "not run"
    if ours[key] is None:
        return f"not reached ({notes.get(key, 'no reason given')})"
    return str(ours[key])


def table4_markdown(
    ours: Mapping[str, int | None],
    notes: Mapping[str, str],
    params: Mapping[str, Any] | None = None,
    closest: tuple[Mapping[str, int | None], Mapping[str, str]] | None = None,
    closest_params: Mapping[str, Any] | None = None,
) -> str:
    """Table 4: iterations to the goal in Test 2, paper and ours, with ratios to Newton.

    Ratios divide by the same source's ``newton`` row (the paper's 55 for the paper's
    column, our ``newton`` for ours); with no reached ``newton`` of ours they print n/a.

    Args:
        ours: Method key to our iterations to the goal tolerance, None when not reached.
        notes: Method key to why a run did not reach the goal, printed as
            ``not reached (reason)``; a missing reason prints ``not reached (no reason
            given)``.
        params: Parameters printed in one line under the table.
        closest: ``(ours, notes)`` at the closest grid setting, two columns
            :data:`CLOSEST`; None for no such columns.
        closest_params: That setting, printed in a line ``Ours (closest grid setting):``.

    Returns:
        A markdown table and the parameter lines.
    """
    columns = [(ours, notes)] if closest is None else [(ours, notes), closest]
    titles = ["Ours", CLOSEST][: len(columns)]
    rows = [["Method", "Paper: iterations", "Paper: ratio to Newton",
             *(f"{t}: {what}" for t in titles for what in ("iterations", "ratio to Newton"))]]
    paper_ref = PAPER_TABLE4["newton"]
    for key in _order(PAPER_TABLE4, ours):
        paper = PAPER_TABLE4.get(key)
        mine = []
        for counts, why in columns:
            mine += [_iterations(counts, why, key), _ratio(counts.get(key), counts.get("newton"))]
        rows.append([
            _label(key, 4),
            "n/a" if paper is None else str(paper),
            _ratio(paper, paper_ref),
            *mine,
        ])
    return _join(rows, params, closest_params if closest is not None else None)


def min_last_link_clearance(result: PlanResult) -> float:
    """Our Table 2 entry: the smallest ``rho(last, j) - rho0`` over the run and all j [m]."""
    return float(result.clearance_last_link.min())


def iterations_to_goal(
    results: Mapping[str, PlanResult],
) -> tuple[dict[str, int | None], dict[str, str]]:
    """Our Table 4 entries and notes from recorded runs.

    Args:
        results: Method key to run.

    Returns:
        ``ours``: method key to the first iteration within the goal tolerance, or None.
        ``notes``: for every run that did not reach it, why it stopped and where.
    """
    ours: dict[str, int | None] = {}
    notes: dict[str, str] = {}
    for key, r in results.items():
        if r.goal_iteration >= 0:
            ours[key] = r.goal_iteration
        else:
            ours[key] = None
            notes[key] = (f"stopped by {r.reason} after {r.iterations} iterations, "
                          f"{r.final_error:.3f} m from the goal")
    return ours, notes
