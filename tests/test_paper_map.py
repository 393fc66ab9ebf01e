"""The paper map (docs/bench/paper_table4/) is the report of its rows; reproduce's second
column is the map's nearest point, and its rows give the map's numbers.

The map's rows were run by ``newtonapf bench suites/paper_table4.toml``; the map is made
again from them here and must be the same text. The nearest point is found again from the
rows, and ``reproduce``'s runs at that setting are held to the rows of that point.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from newtonapf.bench.suite import load_suite
from newtonapf.bench.table import read_parquet
from newtonapf.reproduce import collect, config, tables_markdown
from newtonapf.reproduce.gridmap import (
    GRID_KEYS,
    ROWS,
    Point,
    Setting,
    closest,
    meets_target,
    neighbours,
    points,
    ranked,
    score,
    within,
)
from newtonapf.reproduce.mapplots import QUANTITIES
from newtonapf.reproduce.papermap import MAP, findings, map_markdown
from newtonapf.reproduce.tables import CLOSEST, PAPER_TABLE4

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / config.MAP_FOLDER


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    return read_parquet(FOLDER / "runs.parquet")


@pytest.fixture(scope="module")
def near() -> dict:
    return collect(setting=config.CLOSEST)


def test_the_published_map_is_the_report_of_its_rows(rows: list[dict]) -> None:
    suite = load_suite(ROOT / "suites" / "paper_table4.toml")
    assert [r["id"] for r in rows] == [str(r) for r in suite.runs()]
    # Every row ran with the suite's overrides as the file says them now: a grid value
    # or the variant changed since the sweep fails here.
    assert [json.loads(r["overrides"]) for r in rows] == [suite.overrides(r)
                                                          for r in suite.runs()]
    assert json.loads((FOLDER / "suite.json").read_text())["fingerprint"] == suite.fingerprint()
    files = [r["scene.file"] for r in rows[:: len(suite.grid_points())]]
    assert files == list(suite.params["files"])
    assert sorted(files) == sorted(ROWS)
    text = (FOLDER / MAP).read_text()
    plots = re.findall(r"\]\(([^)]+\.png)\)", text)
    assert plots == [q.file for q in QUANTITIES]
    assert all((FOLDER / p).is_file() for p in plots)
    assert map_markdown(points(rows), plots) == text


def test_the_docs_quote_the_maps_findings(rows: list[dict]) -> None:
    text = (ROOT / "docs" / "reproduction.md").read_text()
    assert "\n".join(findings(points(rows))) in text


def test_reproduce_runs_the_maps_nearest_point(rows: list[dict]) -> None:
    best = closest(points(rows))
    assert best.overrides == config.CLOSEST
    assert {k: best.overrides[k] for k in GRID_KEYS} == best.setting.overrides()
    # It is the least score of all the points that have one.
    assert all(best.score <= p.score for p in points(rows) if p.score is not None)


def test_the_second_column_is_the_maps_rows(rows: list[dict], near: dict) -> None:
    best = closest(points(rows))
    mine = {ROWS[r["scene.file"]]: r for r in rows if r["grid"] == best.grid}
    for (test, method), row in mine.items():
        result = near[test][method].result
        assert result.goal_iteration == row["goal_iteration"], (test, method)
        assert result.iterations == row["iterations"] and result.reason == row["reason"]
        assert result.safety_cuts == row["safety_cuts"]
        # The map was run before Newton's damped-least-squares direction was compiled;
        # the compiled one equals NumPy's to 1e-10, which moves Newton's rows by rounding
        # only: the same counts, Test 2's clearance to 1e-8 relative, and Test 1's, after
        # 5000 fixed steps along a chattering stall, by 0.9 mm (30.4 -> 31.3 mm).
        tol = 2e-3 if (test, method) == ("test1", "newton") else 1e-8 * row[
            "min_clearance_last_link"]
        assert abs(float(result.clearance_last_link.min())
                   - row["min_clearance_last_link"]) <= tol, (test, method)
        assert near[test][method].settings.alpha == pytest.approx(
            row["parameters.alpha"], rel=1e-12)


def test_the_tables_print_the_second_column_and_its_setting(rows: list[dict],
                                                             near: dict) -> None:
    best = closest(points(rows))
    table2, table4 = tables_markdown(near, near)
    header4 = table4.splitlines()[2]
    assert f"{CLOSEST}: iterations" in header4 and f"{CLOSEST}: ratio to Newton" in header4
    assert f"{CLOSEST}: minimum distance (m)" in table2.splitlines()[2]
    for method, label in (("newton", "Newton"), ("gd", "Fixed step gradient descent"),
                          ("momentum", "Gradient descent with momentum")):
        assert _cells(table4, label)[5] == str(best.iterations[method])
    for method, label in (("newton", "Newton"), ("gd", "Gradient descent")):
        # Test 1's Newton clearance: within 2 mm of the map's (see the test above).
        assert abs(float(_cells(table2, label)[3]) - best.clearance[method]) <= 2e-3
    setting = next(ln for ln in table4.splitlines() if ln.startswith(f"{CLOSEST}: "))
    assert f"k_rep={best.setting.k_rep:g}" in setting
    assert f"rho1={best.setting.rho1:g}" in setting
    assert f"alpha[gd]={best.alpha['gd']:g}" in setting


def _cells(table: str, label: str) -> list[str]:
    line = next(ln for ln in table.splitlines() if ln.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip().strip("|").split("|")]


# ---------------------------------------------------------------- the criterion


def _point(grid: int, n: int | None, g: int | None, m: int | None,
           clear: tuple[float, float] = (0.05, 0.04), at: tuple = (0.0025, 0.13, 1.0)) -> Point:
    stops = {k: "goal" if v is not None else "stagnation"
             for k, v in (("newton", n), ("gd", g), ("momentum", m))}
    return Point(grid, Setting(*at), {"newton": 0.02, "gd": 0.01, "momentum": 0.005},
                 {"newton": n, "gd": g, "momentum": m}, stops,
                 {"newton": clear[0], "gd": clear[1]}, {"test2/newton": 0})


def test_score_is_the_sum_of_squared_log_ratios_to_the_paper() -> None:
    assert score(PAPER_TABLE4) == 0.0
    assert score({**PAPER_TABLE4, "gd": 2 * PAPER_TABLE4["gd"]}) == pytest.approx(
        math.log(2) ** 2)
    # A factor below counts as much as the same factor above.
    assert score({**PAPER_TABLE4, "newton": 110}) == pytest.approx(
        score({**PAPER_TABLE4, "newton": 27.5}))
    assert score({**PAPER_TABLE4, "momentum": None}) is None


def test_ranking_takes_the_least_score_and_skips_unreached_points() -> None:
    pts = [_point(0, 55, 18073, None), _point(1, 110, 18073, 7928),
           _point(2, 55, 5000, 7928), _point(3, 60, 18000, 8000)]
    assert [p.grid for p in ranked(pts)] == [3, 1, 2]
    assert closest(pts).grid == 3


def test_the_target_is_25_percent_on_every_count_and_newton_clearer() -> None:
    assert within(68, 55) and within(42, 55) and not within(69, 55) and not within(41, 55)
    assert meets_target(_point(0, 60, 20000, 9000))
    assert not meets_target(_point(0, 60, 20000, 9000, clear=(0.04, 0.05)))
    assert not meets_target(_point(0, 60, 20000, 5000))
    assert not meets_target(_point(0, 60, None, 9000))


def test_neighbours_are_one_step_on_every_axis() -> None:
    grid = [(k, r, s) for k in (1.0, 2.0, 3.0) for r in (0.1, 0.2, 0.3) for s in (1.0, 2.0)]
    pts = [_point(i, 55, 18073, 7928, at=at) for i, at in enumerate(grid)]
    centre = next(p for p in pts if p.setting == Setting(2.0, 0.2, 1.0))
    assert len(neighbours(pts, centre)) == 3 * 3 * 2 - 1
    corner = next(p for p in pts if p.setting == Setting(1.0, 0.1, 1.0))
    assert {p.setting for p in neighbours(pts, corner)} == {
        Setting(k, r, s) for k in (1.0, 2.0) for r in (0.1, 0.2) for s in (1.0, 2.0)
    } - {corner.setting}


def test_each_heat_map_cell_holds_its_own_points_value() -> None:
    from newtonapf.reproduce.mapplots import cube

    grid = [(k, r, s) for k in (1.0, 2.0) for r in (0.1, 0.2, 0.3) for s in (1.0, 2.0)]
    pts = [_point(i, 50 + i, 18073, None if i == 4 else 7928, at=at)
           for i, at in enumerate(grid)]
    values = cube(pts, lambda p: p.iterations["momentum"] and p.iterations["newton"])
    assert values.shape == (2, 3, 2)
    for i, (k, r, s) in enumerate(grid):
        got = values[(1.0, 2.0).index(k), (0.1, 0.2, 0.3).index(r), (1.0, 2.0).index(s)]
        assert math.isnan(got) if i == 4 else got == 50 + i
