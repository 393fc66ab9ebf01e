"""The per-band table of dynamic_fast (newtonapf.bench.bands), and its published copy."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from newtonapf.bench.bands import (
    band_stats,
    bands_markdown,
    folder_text,
    goal_at_end,
    main,
    read_verdicts,
    table_markdown,
)
from newtonapf.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "docs" / "bench" / "dynamic_fast"


def row(scene: int, band: int = 0, label: str = "before", **kw) -> dict:
    base = {
        "id": f"s{scene:06d}-v0-g0", "scene": scene, "label": label, "status": "ok",
        "scene.band": band, "scene.band_lo": [0.0, 0.5, 1.0][band],
        "scene.band_hi": [0.5, 1.0, 1.6][band], "scene.robot": "panda",
        "scene.tolerance": 0.01, "scene.orientation_tolerance": 0.02, "scene.pose_goal": True,
        "violations": 0, "min_clearance": 0.02, "final_error": 0.001,
        "final_orientation_error": 0.001,
    }
    return {**base, **kw}


def one(rows, verdicts, band=0, method="before"):
    return next(s for s in band_stats(rows, verdicts) if s.band == band and s.method == method)


def test_violations_are_split_by_the_scenes_verdict():
    rows = [row(0, violations=3, min_clearance=-0.004), row(1), row(2, violations=1)]
    s = one(rows, {0: "escapable", 1: "escapable", 2: "unknown"})
    assert (s.scenes, s.escapable, s.unknown) == (3, 2, 1)
    assert (s.violated_escapable, s.violated_unknown) == (1, 1)
    s = one(rows, {0: "unknown", 1: "escapable", 2: "unknown"})
    assert (s.violated_escapable, s.violated_unknown) == (0, 2)
    assert s.worst_penetration == pytest.approx(0.004)


def test_goal_at_end_needs_the_tolerances_and_no_violation():
    assert goal_at_end(row(0))
    assert not goal_at_end(row(0, violations=1))
    assert not goal_at_end(row(0, final_error=0.01))  # strictly inside, as the controller
    assert not goal_at_end(row(0, final_orientation_error=0.03))
    assert goal_at_end(row(0, final_orientation_error=None, **{"scene.pose_goal": False}))
    assert goal_at_end(row(0, final_orientation_error=0.5, **{"scene.pose_goal": False}))
    assert not goal_at_end(row(0, status="timeout"))
    rows = [row(0), row(1, final_error=0.2), row(2), row(3, violations=2)]
    s = one(rows, {0: "escapable", 1: "escapable", 2: "unknown", 3: "escapable"})
    assert s.goal_escapable == 1  # scene 2 reached too, but it is not escapable


def test_bands_and_the_total_line():
    rows = [row(0, 0), row(1, 2, violations=1, min_clearance=-0.01), row(2, 2)]
    verdicts = {0: "escapable", 1: "escapable", 2: "escapable"}
    stats = band_stats(rows, verdicts)
    assert [(s.band, s.band_text, s.scenes) for s in stats] == [
        (0, "0-0.5", 1), (2, "1-1.6", 2), (None, "all", 3)]
    assert stats[0].worst_penetration == 0.0
    assert stats[-1].violated_escapable == 1 and stats[-1].worst_penetration == 0.01


def test_infeasible_ticks_are_summed_or_not_available():
    verdicts = {0: "escapable", 1: "escapable"}
    assert one([row(0), row(1)], verdicts).infeasible_ticks is None
    assert one([row(0, infeasible_ticks=4), row(1, infeasible_ticks=3)],
               verdicts).infeasible_ticks == 7


def test_failed_runs_count_nowhere_and_are_listed():
    rows = [row(0, status="error", violations=None, min_clearance=None), row(1),
            row(2, status="nan", violations=2, min_clearance=-0.1, id="s000002-v0-g0")]
    verdicts = {0: "escapable", 1: "escapable", 2: "escapable"}
    s = one(rows, verdicts)
    assert s.violated_escapable == 0 and s.goal_escapable == 1
    assert s.worst_penetration == 0.0
    assert s.failed == ("s000000-v0-g0", "s000002-v0-g0")
    text = bands_markdown(rows, verdicts, suite_name="x", seed=1)
    assert "did not finish" in text and "s000000-v0-g0" in text


def test_every_scene_needs_a_verdict_and_verdicts_are_the_oracles_words():
    with pytest.raises(InputError) as e:
        band_stats([row(0), row(5)], {0: "escapable"})
    assert "scene 5" in str(e.value)
    with pytest.raises(InputError) as e:
        band_stats([row(0)], {0: "safe"})
    assert e.value.field == "verdicts[0]"


def test_neo_rows_sit_beside_the_controllers_on_their_scenes():
    rows = [row(0), row(1, **{"scene.robot": "iiwa14"})]
    neo = [row(0, label="NEO corrected + v_obs", violations=5, min_clearance=-0.1,
               infeasible_ticks=9)]
    text = bands_markdown(rows, {0: "escapable", 1: "escapable"}, neo, suite_name="x", seed=1)
    panda = text.split("## The 1 Panda scenes")[1]
    assert "| before | 0-0.5 | 1 |" in panda  # the controller on the Panda scene only
    assert "| NEO corrected + v_obs | 0-0.5 | 1 | 1 | 1 of 1 (100 %) |" in panda
    assert "| 100.0 | 9 |" in panda


def test_neo_sphere_pairs_alone_are_counted_when_reported():
    rows = [row(0), row(1)]
    neo = [row(0, label="NEO x", violations=5, sphere_violations=0, min_sphere_clearance=0.01),
           row(1, label="NEO x", violations=5, sphere_violations=2,
               min_sphere_clearance=-0.02)]
    text = bands_markdown(rows, {0: "escapable", 1: "unknown"}, neo, suite_name="x", seed=1)
    assert "- NEO x: 0 of 1 (0 %) escapable runs with a link/sphere pair inside `rho0`; " \
           "worst 20.0 mm." in text
    assert "counting the link/sphere pairs" not in bands_markdown(
        rows, {0: "escapable", 1: "unknown"}, [row(0, label="NEO x")], suite_name="x", seed=1)


def test_read_verdicts_and_the_command(tmp_path):
    (tmp_path / "verdicts.json").write_text(json.dumps(
        {"seed": 3, "verdicts": [{"scene": 0, "verdict": "escapable"}]}))
    assert read_verdicts(tmp_path / "verdicts.json") == ({0: "escapable"}, {"seed": 3})
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(InputError):
        read_verdicts(tmp_path / "bad.json")
    assert main([str(tmp_path / "missing")]) == 2


@pytest.mark.skipif(not (PUBLISHED / "bands.md").is_file(), reason="not published yet")
def test_published_bands_are_the_report_of_their_rows_and_verdicts():
    pytest.importorskip("pyarrow")
    from newtonapf.bench.suite import load_suite
    from newtonapf.bench.table import read_parquet

    assert (PUBLISHED / "bands.md").read_text() == folder_text(PUBLISHED)
    suite = load_suite(ROOT / "suites" / "dynamic_fast.toml")
    verdicts, info = read_verdicts(PUBLISHED / "verdicts.json")
    scenes = sorted({r["scene"] for r in read_parquet(PUBLISHED / "runs.parquet")})
    assert sorted(verdicts) == scenes  # one verdict per scene of the rows
    assert info["seed"] == suite.seed and info["suite"] == suite.name
    neo = read_parquet(PUBLISHED / "neo.parquet")
    assert {r["seed"] for r in neo} == {suite.seed}
    assert {r["scene.robot"] for r in neo} == {"panda"}


def test_acceleration_breaches_are_runs_over_their_own_limit_on_some_joint():
    verdicts = {0: "escapable", 1: "escapable", 2: "escapable"}
    assert one([row(0)], {0: "escapable"}).accel_breaches is None  # NEO without columns
    rows = [row(0, peak_joint_acceleration=[1.0, 9.0], **{"limits.acceleration": [10.0, 10.0]}),
            row(1, peak_joint_acceleration=[10.0, 1.0], **{"limits.acceleration": [10.0, 2.0]}),
            row(2, peak_joint_acceleration=[30.0, 1.0], **{"limits.acceleration": [10.0, 2.0]})]
    s = one(rows, verdicts)
    assert s.accel_breaches == 1 and s.worst_accel_ratio == pytest.approx(3.0)
    assert one(rows[:2], verdicts).accel_breaches == 0  # exactly at the limit is no breach
    text = "\n".join(table_markdown([s]))
    assert "| 1 (3.00) |" in text


def test_slowest_tick_is_the_largest_max_and_p99_of_finished_runs():
    rows = [row(0, **{"latency_us.max": 2500.0, "latency_us.p99": 900.0}),
            row(1, **{"latency_us.max": 700.0, "latency_us.p99": 1200.0}),
            row(2, status="timeout", **{"latency_us.max": 9e6, "latency_us.p99": 9e6})]
    s = one(rows, {0: "escapable", 1: "escapable", 2: "escapable"})
    assert s.slowest_tick == pytest.approx(2.5e-3) and s.worst_p99_tick == pytest.approx(1.2e-3)
    assert "| 2.5, 1.2 |" in "\n".join(table_markdown([s]))
