"""Reproduction of the paper's Tests 1 and 2: runs, tables, figures.

``run(out_dir)`` is what ``newtonapf reproduce`` calls. Each row of Tables 2 and 4 is
one scene file under ``newtonapf/scenes/paper/`` (:mod:`newtonapf.reproduce.config`
names them); docs/reproduction.md explains each choice.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from newtonapf.reproduce import config
from newtonapf.reproduce.runs import Run, run_row

__all__ = ["collect", "report_lines", "results_table", "rounded", "run"]

SIGNIFICANT_DIGITS = 12
"""Significant digits of every float written to ``results.json``."""


def rounded(value: Any, digits: int = SIGNIFICANT_DIGITS) -> Any:
    """``value`` with every float, also inside dicts and lists, cut to ``digits`` digits.

    Binary round-off such as ``0.1 ** 2 / 4 = 0.0025000000000000005`` is dropped, so the
    file shows the value one set (``0.0025``). Ints, bools, strings, None and the
    non-finite floats pass unchanged.
    """
    if isinstance(value, float):
        return float(f"{value:.{digits}g}") if math.isfinite(value) else value
    if isinstance(value, Mapping):
        return {k: rounded(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [rounded(v, digits) for v in value]
    return value


def _summary(r: Run) -> dict:
    from newtonapf.summary import summarize

    s = summarize(r.result, r.scene.problem, r.settings)
    s["repulsion"] = r.scene.config["field"]["repulsion"]
    return s


def _params(r: Run) -> dict:
    f = r.scene.config["field"]
    return {
        "k_att": f["k_att"],
        "k_rep": f["k_rep"],
        "rho0": f["rho0"],
        "rho1": f["rho1"],
        "repulsion": f["repulsion"],
    }


def collect(
    quick: bool = False, progress: Callable[[str], None] | None = None
) -> dict[str, dict[str, Run]]:
    """Solve every row of both tests from its scene file.

    Args:
        quick: Cap every run at :data:`~newtonapf.reproduce.config.QUICK_ITERATIONS`
            iterations (for smoke tests); the numbers are then not the reproduction's.
        progress: Called with one line of progress text now and then.

    Returns:
        ``runs[test][label]``, in the order of :data:`~newtonapf.reproduce.config.ROWS`.
    """
    say = progress or (lambda _msg: None)
    cap = config.QUICK_ITERATIONS if quick else None
    runs: dict[str, dict[str, Run]] = {t: {} for t in config.TESTS}
    for test in config.TESTS:
        for label in config.ROWS[test]:
            say(f"{test}: {label}, scene scenes/paper/{config.scene_file(test, label)}")
            runs[test][label] = run_row(test, label, cap, progress=say)
    return runs


def results_table(runs: Mapping[str, Mapping[str, Run]]) -> dict:
    """The ``results.json`` content: each row's summary, floats to 12 digits.

    Each entry is :func:`newtonapf.summary.summarize` of the run, the same table that
    ``newtonapf plan --json`` writes for the row's scene, plus ``repulsion``.
    """
    return rounded({t: {m: _summary(r) for m, r in rows.items()} for t, rows in runs.items()})


def _alphas(rows: Mapping[str, Run]) -> float | dict[str, float]:
    """The paper-step rows' alpha [rad]: one number when they share it, else by row."""
    alphas = {m: r.settings.alpha for m, r in rows.items() if r.settings.step == "paper"}
    values = set(alphas.values())
    return values.pop() if len(values) == 1 else alphas


def report_lines(results: Mapping[str, Mapping[str, Mapping[str, Any]]], out_dir: Path | str,
                 quick: bool = False) -> list[str]:
    """What ``newtonapf reproduce`` prints when it is done: each row's outcome, the files.

    Args:
        results: The ``results.json`` content (:func:`results_table`).
        out_dir: Where the files were written.
        quick: Whether the runs were capped (``--quick``): said first, since the numbers
            are then not the reproduction's.
    """
    if quick:
        lines = [f"reproduce --quick: the paper's Tests 1 and 2, every run capped at "
                 f"{config.QUICK_ITERATIONS} iterations; these are not the reproduction's numbers"]
    else:
        lines = ["reproduce: the paper's Tests 1 and 2, one run per row of its Tables 2 and 4"]
    for test, rows in results.items():
        for label, s in rows.items():
            state = "reached the goal" if s["converged"] else "did not reach the goal"
            clearance = s.get("min_clearance")
            shown = "n/a" if clearance is None else f"{1e3 * clearance:.1f} mm"
            lines.append(f"  {test} {label:<12} {state} ({s['reason']}) after "
                         f"{s['iterations']} iterations, final error {s['final_error']:.3g} m, "
                         f"min clearance {shown}")
    out = Path(out_dir)
    files = sorted(p.name for p in out.iterdir() if p.is_file()) if out.is_dir() else []
    figures = [f for f in files if f.endswith(".png")]
    others = [f for f in files if not f.endswith(".png")]
    lines.append(f"wrote {out}: {', '.join(others)} and {len(figures)} figures")
    return lines


def run(
    out_dir: Path | str = "reproduction",
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run both tests and write results.json, table2.md, table4.md, PNGs and the GIF.

    Args:
        out_dir: Output directory, created if missing.
        quick: Cap every run at a few hundred iterations (for smoke tests); the
            numbers are then not the reproduction's.
        progress: Called with one line of progress text now and then.

    Returns:
        The ``results.json`` content.
    """
    from newtonapf.reproduce import figures, tables

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _msg: None)
    runs = collect(quick, say)
    results = results_table(runs)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")

    t1, t2 = runs["test1"], runs["test2"]
    ours2 = {m: tables.min_last_link_clearance(r.result) for m, r in t1.items()}
    (out / "table2.md").write_text(
        "# Table 2: minimum rho(15, j) - rho0 of the last link, Test 1\n\n"
        + tables.table2_markdown(ours2, rounded({**_params(t1["newton"]), "alpha": _alphas(t1)}))
    )
    iters, notes = tables.iterations_to_goal({m: r.result for m, r in t2.items()})
    params = {**_params(t2["newton"]), "alpha": _alphas(t2)}
    params["safeguarded repulsion"] = t2["safeguarded"].scene.config["field"]["repulsion"]
    (out / "table4.md").write_text(
        "# Table 4: iterations to the 0.02 m goal tolerance, Test 2\n\n"
        + tables.table4_markdown(iters, notes, rounded(params))
    )
    say("figures")
    scene1 = figures.SceneGeometry.from_problem(
        t1["newton"].scene.problem, t1["newton"].settings.tolerance
    )
    scene2 = figures.SceneGeometry.from_problem(
        t2["newton"].scene.problem, t2["newton"].settings.tolerance
    )
    figures.write_all(
        out,
        {m: r.result for m, r in t1.items()},
        scene1,
        {m: t2[m].result for m in config.METHODS["test2"]},
        scene2,
    )
    say(f"wrote {out}")
    return results
