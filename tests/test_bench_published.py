"""The published benchmark tables (docs/bench/) are what `newtonapf bench` makes of their rows.

Each folder holds a sweep's runs.parquet, summary.md and plots, copied from a
`newtonapf bench` run. The report is made again from the parquet rows and must be the
same text, so a table in the docs cannot drift from the rows beside it, and the rows
must be the suite's: the ids of its first scenes, every variant, its family and seed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from newtonapf.bench.suite import load_suite
from newtonapf.bench.sweep import report_text
from newtonapf.bench.table import read_parquet

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = sorted(p for p in (ROOT / "docs" / "bench").glob("*") if p.is_dir())


def test_the_issue_tables_are_published() -> None:
    assert {"planar_random", "spatial_random"} <= {p.name for p in PUBLISHED}


@pytest.mark.parametrize("folder", PUBLISHED, ids=[p.name for p in PUBLISHED])
def test_published_summary_is_the_report_of_its_rows(folder: Path) -> None:
    suite = load_suite(ROOT / "suites" / f"{folder.name}.toml")
    rows = read_parquet(folder / "runs.parquet")
    scenes = sorted({r["scene"] for r in rows})
    assert scenes == list(range(len(scenes)))
    published = {r["variant"] for r in rows}
    want = [str(r) for r in suite.runs(limit=len(scenes)) if r.variant in published]
    assert [r["id"] for r in rows] == want
    # Only the global fallback's variants may be missing (added to the suites after this
    # sweep was published; docs/planning.md#benchmarks).
    missing = {v.label for i, v in enumerate(suite.variants) if i not in published}
    assert missing <= {"newton+ompl", "ompl"}
    assert {r["family"] for r in rows} == {suite.family.name}
    assert {r["seed"] for r in rows} == {suite.seed}
    text = (folder / "summary.md").read_text()
    plots = re.findall(r"\]\(([^)]+\.png)\)", text)
    assert plots and all((folder / p).is_file() for p in plots)
    assert report_text(suite, rows, plots) == text


@pytest.mark.parametrize("name", ["planar_random", "spatial_random", "dynamic"])
def test_a_fallback_suite_draws_its_parent_suites_scenes(name: str) -> None:
    """``<suite>_fallback`` is the parent's scenes with the fallback's variants only."""
    parent = load_suite(ROOT / "suites" / f"{name}.toml")
    child = load_suite(ROOT / "suites" / f"{name}_fallback.toml")
    assert (child.family.name, child.seed, child.params, child.timeout, child.count) == \
        (parent.family.name, parent.seed, parent.params, parent.timeout, parent.count)
    variants = {v.label: v.overrides for v in child.variants}
    if name == "dynamic":  # the controller without and with the fallback
        plain = next(v.overrides for v in parent.variants if v.label == "controller newton")
        assert variants == {"controller newton": plain,
                            "controller newton+ompl": {**plain, "solver.fallback": "ompl"}}
    else:
        assert variants == {v.label: v.overrides for v in parent.variants
                            if v.label in ("newton", "newton+ompl", "ompl")}
