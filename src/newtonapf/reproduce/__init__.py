"""Reproduction of the paper's Tests 1 and 2: runs, tables, figures.

``run(out_dir)`` is what ``newtonapf reproduce`` calls. Every parameter is in
:mod:`newtonapf.reproduce.config`; docs/reproduction.md explains each choice.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from newtonapf.reproduce import config
from newtonapf.reproduce.runs import Run, run_paper, run_safeguarded

__all__ = ["run"]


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
    cap = 300 if quick else None
    runs: dict[str, dict[str, Run]] = {t: {} for t in config.TESTS}
    for test in config.TESTS:
        for method in config.METHODS[test]:
            alpha = config.ALPHA[test] if test == "test1" else config.ALPHA[test][method]
            say(f"{test}: {method}, paper step alpha = {alpha} rad")
            runs[test][method] = run_paper(test, method, alpha, cap, say)
    say("test2: safeguarded Newton, run on until it settles")
    runs["test2"]["safeguarded"] = run_safeguarded(cap)

    results = {t: {m: _summary(r) for m, r in runs[t].items()} for t in config.TESTS}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")

    t1, t2 = runs["test1"], runs["test2"]
    ours2 = {m: tables.min_last_link_clearance(r.result) for m, r in t1.items()}
    (out / "table2.md").write_text(
        "# Table 2: minimum rho(15, j) - rho0 of the last link, Test 1\n\n"
        + tables.table2_markdown(ours2, {**_params(t1["newton"]), "alpha": config.ALPHA["test1"]})
    )
    iters, notes = tables.iterations_to_goal({m: r.result for m, r in t2.items()})
    params = {**_params(t2["newton"]), "alpha": config.ALPHA["test2"]}
    params["safeguarded repulsion"] = config.SAFEGUARDED_PROFILE
    (out / "table4.md").write_text(
        "# Table 4: iterations to the 0.02 m goal tolerance, Test 2\n\n"
        + tables.table4_markdown(iters, notes, params)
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
