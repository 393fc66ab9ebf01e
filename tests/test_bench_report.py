"""The benchmark report: Wilson intervals, percentiles, per-method table and plots.

Every sweep here is built by hand with outcomes fixed in advance, so that each count the
report gives can be checked against a tally kept beside the rows, not against the code.
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from newtonapf.bench import plots
from newtonapf.bench.report import (
    GroupStats,
    group_stats,
    outcome,
    outcome_counts,
    outcome_text,
    summary_markdown,
)
from newtonapf.bench.stats import percentile, wilson_interval
from newtonapf.errors import InputError

GRID_KEYS = ("field.rho1", "field.k_att")
RHO1 = (0.1, 0.2)
K_ATT = (1.0, 2.0)
LABELS = ("newton", "solver.method=gd")
N_SCENES = 10

# Successes out of N_SCENES per (variant, grid index); grid index = 2 * i_rho1 + i_k_att.
SUCCESSES = {(0, 0): 9, (0, 1): 7, (0, 2): 10, (0, 3): 4,
             (1, 0): 3, (1, 1): 0, (1, 2): 6, (1, 3): 5}
# Failures that are not a plain stop, per group: scene index -> status.
BROKEN = {(0, 3): {9: "timeout", 8: "error"}, (1, 1): {9: "timeout", 8: "timeout", 7: "nan"}}


def _row(scene: int, variant: int, grid: int, *, mode: str = "plan", **summary) -> dict:
    i, j = divmod(grid, 2)
    row = {
        "id": f"s{scene:06d}-v{variant}-g{grid}", "scene": scene, "variant": variant,
        "grid": grid, "family": "planar_random", "seed": 7, "redraws": 0,
        "label": LABELS[variant], "overrides": json.dumps({}), "mode": mode,
        "status": "ok", "success": False, "reason": "stagnation", "error": None,
        "wall_seconds": 0.5, "scene.n_links": 5 + 5 * (scene % 4),
        "scene.n_obstacles": 3 + scene % 3, "grid.field.rho1": RHO1[i],
        "grid.field.k_att": K_ATT[j], "converged": False, "iterations": None,
        "final_error": 0.1, "min_clearance": None, "violations": 0, "solve_seconds": None,
        "time_to_goal": None,
    }
    row.update(summary)
    return row


def sweep() -> tuple[list[dict], dict]:
    """A 10 x 2 x 4 plan sweep with known outcomes, shuffled; and its tally by group.

    In a group, the first ``SUCCESSES`` scenes succeed with ``iterations = 10 + 3 * scene``
    plus ``100 * variant``; the failures run 1000 iterations, so that letting one into the
    iteration statistics moves them. Clearances are ``(scene - 2) mm`` for variant 1 and
    ``(scene + 1) mm`` for variant 0: two of variant 1's runs per group violate.
    """
    rows, tally = [], {}
    for (v, g), wins in SUCCESSES.items():
        t = {"runs": 0, "successes": 0, "iterations": [], "seconds": [], "clearance": [],
             "violations": 0, "failures": {}, "reasons": {}}
        for s in range(N_SCENES):
            t["runs"] += 1
            status = BROKEN.get((v, g), {}).get(s)
            if status is not None:
                rows.append(_row(s, v, g, status=status, reason=status, error="boom",
                                 final_error=None, violations=None))
                t["failures"][status] = t["failures"].get(status, 0) + 1
                t["reasons"][status] = t["reasons"].get(status, 0) + 1
                continue
            clearance = 1e-3 * (s - 2 if v == 1 else s + 1)
            violated = int(clearance < 0)
            t["clearance"].append(clearance)
            t["violations"] += violated
            if s < wins:
                it, sec = 10 + 3 * s + 100 * v, 0.01 * (s + 1)
                rows.append(_row(s, v, g, success=True, converged=True, reason="goal",
                                 iterations=it, solve_seconds=sec, min_clearance=clearance,
                                 violations=violated))
                t["successes"] += 1
                t["iterations"].append(it)
                t["seconds"].append(sec)
            else:
                rows.append(_row(s, v, g, iterations=1000, solve_seconds=9.0,
                                 min_clearance=clearance, violations=violated))
                t["reasons"]["stagnation"] = t["reasons"].get("stagnation", 0) + 1
        tally[(v, g)] = t
    random.Random(3).shuffle(rows)
    return rows, tally


@pytest.fixture(scope="module")
def rows_tally():
    return sweep()


# ---------------------------------------------------------------- Wilson interval


def _wilson_roots(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson bounds as the roots of (p - pi)^2 = z^2 pi (1 - pi) / n."""
    p = k / n
    a, b, c = 1 + z * z / n, -(2 * p + z * z / n), p * p
    lo, hi = sorted(np.roots([a, b, c]).real)
    return float(lo), float(hi)


def test_wilson_matches_the_textbook_example():
    low, high = wilson_interval(81, 263)
    assert low == pytest.approx(0.2553, abs=5e-5)
    assert high == pytest.approx(0.3662, abs=5e-5)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 5000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_agrees_with_scipy_and_the_quadratic(kn):
    k, n = kn
    low, high = wilson_interval(k, n)
    ci = binomtest(k, n).proportion_ci(method="wilson")
    assert (low, high) == pytest.approx((ci.low, ci.high), abs=1e-12)
    assert (low, high) == pytest.approx(_wilson_roots(k, n), abs=1e-9)
    assert 0.0 <= low <= k / n <= high <= 1.0


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 500).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_narrows_with_more_trials_at_the_same_rate(kn):
    k, n = kn
    low, high = wilson_interval(k, n)
    low4, high4 = wilson_interval(4 * k, 4 * n)
    assert high4 - low4 < high - low


def test_wilson_edges():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    low, high = wilson_interval(0, 20)
    assert low == 0.0 and high == pytest.approx(_wilson_roots(0, 20)[1])
    low, high = wilson_interval(20, 20)
    assert high == 1.0 and low == pytest.approx(_wilson_roots(20, 20)[0])
    # A wider level gives a wider interval.
    assert np.ptp(wilson_interval(30, 40, z=2.576)) > np.ptp(wilson_interval(30, 40))


@pytest.mark.parametrize("k, n, field", [(5, 4, "stats.successes"), (-1, 4, "stats.successes"),
                                         (1, -2, "stats.n"), (1.5, 4, "stats.successes")])
def test_wilson_rejects_bad_counts(k, n, field):
    with pytest.raises(InputError) as err:
        wilson_interval(k, n)
    assert err.value.field == field


def test_wilson_rejects_a_bad_level():
    with pytest.raises(InputError, match="stats.z"):
        wilson_interval(3, 4, z=0.0)


# ---------------------------------------------------------------- percentiles


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.none(), st.just(math.nan),
                       st.floats(-1e6, 1e6, allow_nan=False)), max_size=40),
    st.floats(0, 100),
)
def test_percentile_drops_none_and_nan_like_numpy(values, p):
    kept = [v for v in values if v is not None and not math.isnan(v)]
    got = percentile(values, p)
    if not kept:
        assert got is None
    else:
        assert got == pytest.approx(float(np.percentile(kept, p)), rel=1e-12, abs=1e-9)


def test_percentile_ignores_holes_in_a_known_column():
    assert percentile([None, 1.0, float("nan"), 3.0, 2.0, np.nan], 50) == 2.0
    assert percentile([None, 10, 20], 90) == pytest.approx(19.0)
    assert percentile([None, float("nan")], 50) is None
    assert percentile(iter([]), 50) is None


@pytest.mark.parametrize("p", [-1, 100.5, math.nan])
def test_percentile_rejects_p_outside_0_100(p):
    with pytest.raises(InputError, match="stats.p"):
        percentile([1.0], p)


# ---------------------------------------------------------------- group statistics


def test_groups_split_by_variant_and_grid_point_in_order(rows_tally):
    rows, tally = rows_tally
    groups = group_stats(rows, GRID_KEYS)
    assert [(g.variant, g.grid) for g in groups] == [
        (v, {"field.rho1": RHO1[g // 2], "field.k_att": K_ATT[g % 2]})
        for v in (0, 1) for g in range(4)
    ]
    for g, key in zip(groups, sorted(tally), strict=True):
        t = tally[key]
        assert g.label == LABELS[key[0]]
        assert (g.runs, g.successes) == (t["runs"], t["successes"]), key
        assert g.success_rate == t["successes"] / t["runs"]
        ci = binomtest(t["successes"], t["runs"]).proportion_ci(method="wilson")
        assert (g.ci_low, g.ci_high) == pytest.approx((ci.low, ci.high), abs=1e-12)
        assert g.failures == t["failures"], key
        assert g.reasons == t["reasons"], key
        assert g.violations == t["violations"], key
        assert g.min_clearance == pytest.approx(min(t["clearance"]))
        assert g.min_clearance_p50 == pytest.approx(float(np.median(t["clearance"])))
        if t["successes"]:
            assert g.iterations_p50 == pytest.approx(np.percentile(t["iterations"], 50))
            assert g.iterations_p90 == pytest.approx(np.percentile(t["iterations"], 90))
            assert g.time_to_goal_p50 == pytest.approx(np.median(t["seconds"]))
            assert g.time_basis == "wall"
        else:
            assert g.iterations_p50 is None and g.iterations_p90 is None
            assert g.time_to_goal_p50 is None


def test_a_row_in_the_wrong_group_changes_the_counts(rows_tally):
    rows, _ = rows_tally
    before = {(g.variant, g.grid["field.rho1"], g.grid["field.k_att"]): (g.runs, g.successes)
              for g in group_stats(rows, GRID_KEYS)}
    moved = [dict(r) for r in rows]
    winner = next(r for r in moved if r["variant"] == 0 and r["grid"] == 2 and r["success"])
    winner["grid"] = 1
    winner["grid.field.rho1"], winner["grid.field.k_att"] = RHO1[0], K_ATT[1]
    after = {(g.variant, g.grid["field.rho1"], g.grid["field.k_att"]): (g.runs, g.successes)
             for g in group_stats(moved, GRID_KEYS)}
    assert after[(0, 0.2, 1.0)] == (before[(0, 0.2, 1.0)][0] - 1, before[(0, 0.2, 1.0)][1] - 1)
    assert after[(0, 0.1, 2.0)] == (before[(0, 0.1, 2.0)][0] + 1, before[(0, 0.1, 2.0)][1] + 1)


def test_without_a_grid_each_variant_is_one_group(rows_tally):
    rows, tally = rows_tally
    flat = [{k: v for k, v in r.items() if not k.startswith("grid")} for r in rows]
    groups = group_stats(flat, ())
    assert [(g.label, g.grid, g.runs) for g in groups] == [
        ("newton", {}, 4 * N_SCENES), ("solver.method=gd", {}, 4 * N_SCENES)]
    assert [g.successes for g in groups] == [
        sum(SUCCESSES[(v, g)] for g in range(4)) for v in (0, 1)]


def test_a_missing_grid_column_is_named():
    with pytest.raises(InputError, match="grid.field.rho0"):
        group_stats([_row(0, 0, 0)], ["field.rho0"])


def test_control_time_to_goal_is_simulated_time_not_solve_seconds():
    rows = [
        _row(s, 0, 0, mode="control", success=True, reason="goal", iterations=100 * (s + 1),
             time_to_goal=0.1 * (s + 1), solve_seconds=50.0 + s, ticks=1000, min_clearance=0.01)
        for s in range(5)
    ]
    rows.append(_row(5, 0, 0, mode="control", reason="goal", iterations=120, violations=3,
                     time_to_goal=0.12, solve_seconds=1.0, ticks=1000, min_clearance=-0.002))
    (g,) = group_stats(rows, ())
    assert g.time_to_goal_p50 == pytest.approx(0.3)
    assert g.time_basis == "simulated" and g.mode == "control"
    assert g.violations == 3 and g.min_clearance == pytest.approx(-0.002)
    # Reached, but through the forbidden zone: a failure, and said so.
    assert g.successes == 5 and g.reasons == {"goal reached with violations": 1}


def test_success_is_only_a_true_flag():
    rows = [_row(0, 0, 0, success=True), _row(1, 0, 0, success=None),
            _row(2, 0, 0, success=math.nan), _row(3, 0, 0, success=np.bool_(True))]
    (g,) = group_stats(rows, ())
    assert g.successes == 2


# ---------------------------------------------------------------- summary.md


def _summary(rows, plots_=()):
    return summary_markdown(rows, suite_name="planar_small", family="planar_random", seed=7,
                            count=N_SCENES, timeout=30.0, grid_keys=GRID_KEYS, redraws=5,
                            scenes_redrawn=3, plots=plots_)


def _table(text: str) -> list[list[str]]:
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for ln in lines[2:]]


def test_summary_has_one_row_per_group_with_its_success_text(rows_tally):
    rows, tally = rows_tally
    text = _summary(rows, ["iterations_cdf.png", Path("/tmp/x/clearance_hist.png")])
    body = _table(text)
    assert len(body) == len(SUCCESSES)
    for cells, key in zip(body, sorted(tally), strict=True):
        t = tally[key]
        v, g = key
        ci = binomtest(t["successes"], t["runs"]).proportion_ci(method="wilson")
        rate = 100 * t["successes"] / t["runs"]
        assert cells[:4] == [LABELS[v], f"{RHO1[g // 2]:g}", f"{K_ATT[g % 2]:g}", "10"]
        assert cells[4] == f"{rate:.1f} % [{100 * ci.low:.1f}, {100 * ci.high:.1f}]"
        if t["successes"] == 0:
            assert cells[5:8] == ["n/a", "n/a", "n/a"]
        else:
            assert float(cells[5]) == pytest.approx(np.percentile(t["iterations"], 50))
        assert float(cells[8]) == pytest.approx(1e3 * min(t["clearance"]), abs=0.05)
        assert cells[10] == str(t["violations"])
        failed = sum(t["failures"].values())
        # Missed: ran to their end without success; they are what the reasons list adds
        # to the failed ones, so the table never says "none" above a list of reasons.
        assert cells[11] == str(t["runs"] - t["successes"] - failed)
        assert int(cells[11]) + failed == sum(t["reasons"].values())
        by_status = ", ".join(f"{s} {n}" for s, n in sorted(t["failures"].items()))
        assert cells[12] == (f"{failed} ({by_status})" if failed else "0")
    header = next(ln for ln in text.splitlines() if ln.startswith("| Variant"))
    assert header.endswith("| Violations | Missed | Failed |")
    reached = sum(t["successes"] for t in tally.values())
    failed = sum(sum(t["failures"].values()) for t in tally.values())
    assert (f"10 scenes x 2 variants x 4 grid points = 80 runs: {reached} reached the goal, "
            f"{80 - reached - failed} missed it, {failed} failed.") in text
    assert "5 in total; 3 of 10 scenes" in text
    assert "[s, wall]" in text
    assert "![iterations_cdf](iterations_cdf.png)" in text
    assert "![clearance_hist](clearance_hist.png)" in text


def test_summary_lists_each_failure_reason_with_its_total(rows_tally):
    rows, tally = rows_tally
    text = _summary(rows)
    totals: dict[str, int] = {}
    for t in tally.values():
        for reason, n in t["reasons"].items():
            totals[reason] = totals.get(reason, 0) + n
    reason_lines = [ln for ln in text.splitlines() if ln.startswith("- `")]
    assert len(reason_lines) == len(totals)
    for reason, n in totals.items():
        per_variant = [sum(t["reasons"].get(reason, 0) for (v, _), t in tally.items() if v == i)
                       for i in (0, 1)]
        where = ", ".join(f"{LABELS[i]}: {k}" for i, k in enumerate(per_variant) if k)
        assert f"- `{reason}`: {n} runs ({where})" in reason_lines, reason


def test_summary_says_when_runs_are_missing_and_scenes_were_limited(rows_tally):
    rows, _ = rows_tally
    partial = [r for r in rows if r["id"] != "s000003-v1-g2"]
    text = summary_markdown(partial, suite_name="s", family="planar_random", seed=1,
                            count=1000, timeout=30.0, grid_keys=GRID_KEYS, redraws=0,
                            scenes_redrawn=0)
    assert "10 scenes (of the suite's 1000)" in text
    assert "= 80 runs expected, 79 recorded: " in text
    assert len(_table(text)) == len(SUCCESSES)


def test_summary_of_mixed_modes_names_each_clock():
    rows = [_row(0, 0, 0, success=True, iterations=5, solve_seconds=0.25),
            _row(0, 1, 0, mode="control", success=True, iterations=9, time_to_goal=1.5,
                 solve_seconds=7.0, ticks=900)]
    text = summary_markdown(rows, suite_name="s", family="dynamic", seed=0, count=1,
                            timeout=math.inf, grid_keys=(), redraws=0, scenes_redrawn=0)
    cells = _table(text)
    assert [c[5] for c in cells] == ["0.25 (wall)", "1.5 (sim.)"]
    assert "no time limit" in text


# ---------------------------------------------------------------- plots


def _png(path: Path | None) -> np.ndarray:
    assert path is not None and path.is_file() and path.stat().st_size > 2000
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and min(image.shape[:2]) > 100
    return image


def test_cdf_ends_at_the_success_rate(rows_tally):
    rows, tally = rows_tally
    points = plots.cdf_points(rows)
    assert list(points) == list(LABELS)
    for v, label in enumerate(LABELS):
        x, y = points[label]
        wins = [it for (vv, _), t in tally.items() if vv == v for it in t["iterations"]]
        runs = sum(t["runs"] for (vv, _), t in tally.items() if vv == v)
        np.testing.assert_array_equal(x, np.sort(wins))
        assert y[-1] == pytest.approx(len(wins) / runs)
        assert np.all(np.diff(y) > 0)


def test_heatmap_cells_are_the_per_cell_success_rates(rows_tally):
    rows, tally = rows_tally
    for v in (0, 1):
        grid = plots.heatmap_grid(rows, GRID_KEYS, v)
        assert grid is not None
        assert grid.values0 == list(RHO1) and grid.values1 == list(K_ATT)
        for g in range(4):
            i, j = divmod(g, 2)
            assert grid.runs[i, j] == tally[(v, g)]["runs"]
            assert grid.rate[i, j] == pytest.approx(SUCCESSES[(v, g)] / N_SCENES)
    assert plots.heatmap_grid(rows, GRID_KEYS[:1], 0) is None
    assert plots.heatmap_grid(rows, GRID_KEYS, 5) is None


def test_success_vs_a_few_values_gives_a_point_each(rows_tally):
    rows, _ = rows_tally
    data = plots.success_data(rows, "scene.n_links")
    assert data is not None and data.edges is None and not data.log
    for v, label in enumerate(LABELS):
        curve = data.curves[label]
        np.testing.assert_array_equal(curve.x, [5, 10, 15, 20])
        for x, runs, wins in zip(curve.x, curve.runs, curve.successes, strict=True):
            mine = [r for r in rows if r["variant"] == v and r["scene.n_links"] == x]
            assert runs == len(mine)
            assert wins == sum(bool(r["success"]) for r in mine)


def test_success_vs_many_links_is_binned_on_a_log_axis():
    n_links = [2, 3, 4, 6, 9, 14, 20, 31, 47, 70, 105, 160, 200]
    rows = [_row(s, 0, 0, success=n <= 20, **{"scene.n_links": n})
            for s, n in enumerate(n_links)]
    data = plots.success_data(rows, "scene.n_links", bins=5)
    assert data is not None and data.log
    np.testing.assert_allclose(data.edges, np.geomspace(2, 200, 6))
    curve = data.curves["newton"]
    assert curve.runs.sum() == len(n_links)
    # Bins by hand: [2, 5.02), [5.02, 12.6), [12.6, 31.7), [31.7, 79.6), [79.6, 200].
    np.testing.assert_array_equal(curve.runs, [3, 2, 3, 2, 3])
    np.testing.assert_array_equal(curve.successes, [3, 2, 2, 0, 0])


def test_success_vs_speed_is_binned_linearly():
    speeds = [0.0, 0.05, 0.12, 0.15, 0.18, 0.22, 0.24, 0.26, 0.33, 0.41, 0.5]
    rows = [_row(s, 0, 0, mode="control", success=bool(v < 0.25), **{"scene.max_speed": v})
            for s, v in enumerate(speeds)]
    data = plots.success_data(rows, "scene.max_speed")
    assert data is not None and not data.log
    np.testing.assert_allclose(data.edges, np.linspace(0, 0.5, 6))
    curve = data.curves["newton"]
    np.testing.assert_array_equal(curve.runs, [2, 3, 3, 1, 2])
    np.testing.assert_allclose(curve.rate, [1, 1, 2 / 3, 0, 0])
    np.testing.assert_allclose(curve.x, [0.05, 0.15, 0.25, 0.35, 0.45])


def test_success_vs_a_category():
    rows = [_row(s, 0, 0, success=s % 2 == 0, **{"scene.robot": ["iiwa14", "panda"][s % 2]})
            for s in range(6)]
    data = plots.success_data(rows, "scene.robot")
    assert data.categories == ["iiwa14", "panda"]
    np.testing.assert_array_equal(data.curves["newton"].rate, [1.0, 0.0])


def test_every_plot_writes_a_readable_png(rows_tally, tmp_path):
    rows, _ = rows_tally
    for key in ("scene.n_links", "scene.n_obstacles"):
        _png(plots.success_vs(rows, key, tmp_path, title="t"))
    _png(plots.iterations_cdf(rows, tmp_path, title="t"))
    _png(plots.clearance_histograms(rows, tmp_path, title="t"))
    maps = plots.sensitivity_heatmap(rows, GRID_KEYS, tmp_path, title="t")
    assert [p.name for p in maps] == ["sensitivity_0.png", "sensitivity_1.png"]
    for p in maps:
        _png(p)
    written = plots.write_plots(rows, GRID_KEYS, tmp_path / "all", title="t")
    assert [p.name for p in written] == [
        "success_vs_n_links.png", "success_vs_n_obstacles.png", "iterations_cdf.png",
        "clearance_hist.png", "sensitivity_0.png", "sensitivity_1.png"]


def test_plots_without_their_data_write_nothing(tmp_path):
    one_size = [_row(s, 0, 0, **{"scene.n_links": 7, "scene.n_obstacles": 3})  # all fail
                for s in range(4)]
    assert plots.success_vs(one_size, "scene.n_links", tmp_path, title="t") is None
    assert plots.success_vs(one_size, "scene.max_speed", tmp_path, title="t") is None
    assert plots.iterations_cdf(one_size, tmp_path, title="t") is None
    assert plots.clearance_histograms(one_size, tmp_path, title="t") is None
    assert plots.sensitivity_heatmap(one_size, GRID_KEYS[:1], tmp_path, title="t") == []
    assert plots.sensitivity_heatmap(one_size, (), tmp_path, title="t") == []
    assert plots.write_plots(one_size, (), tmp_path, title="t") == []
    assert list(tmp_path.iterdir()) == []


def test_heatmap_of_a_single_cell_is_skipped(tmp_path):
    rows = [_row(s, 0, 0, success=True) for s in range(3)]
    assert plots.sensitivity_heatmap(rows, GRID_KEYS, tmp_path, title="t") == []


def test_group_stats_is_a_frozen_dataclass(rows_tally):
    g = group_stats(rows_tally[0], GRID_KEYS)[0]
    assert isinstance(g, GroupStats)
    with pytest.raises(AttributeError):
        g.runs = 0  # type: ignore[misc]
    assert g.name == "newton @ field.rho1=0.1, field.k_att=1"


@pytest.mark.parametrize("lo, hi, n", [(-2.0, 10.0, 10), (-0.37, 51.3, 17), (0.0, 4.2, 12)])
def test_no_clearance_bin_straddles_rho0(lo, hi, n):
    edges = plots._clearance_edges(lo, hi, n)
    assert edges[0] <= lo and edges[-1] >= hi
    assert np.any(np.isclose(edges, 0.0, atol=1e-12))
    values = np.array([lo, -1e-6, 0.0, 1e-6, hi])
    counts, _ = np.histogram(values, bins=edges)
    below = np.histogram(values[values < 0], bins=edges)[0]
    # Every bin holds only violations or only safe runs.
    assert np.all((below == 0) | (below == counts))


def test_clearances_drop_holes_and_infinities():
    rows = [_row(0, 0, 0, min_clearance=0.01), _row(1, 0, 0, min_clearance=math.inf),
            _row(2, 0, 0, min_clearance=None), _row(3, 0, 0, min_clearance=-0.002)]
    np.testing.assert_array_equal(plots.clearance_values(rows)["newton"], [0.01, -0.002])


def test_every_run_has_one_outcome_and_the_counts_add_up(rows_tally):
    rows, tally = rows_tally
    counts = outcome_counts(rows)
    assert sum(counts.values()) == len(rows)
    assert counts["reached"] == sum(t["successes"] for t in tally.values())
    assert counts["failed"] == sum(sum(t["failures"].values()) for t in tally.values())
    assert counts["missed"] == sum(t["reasons"].get("stagnation", 0) for t in tally.values())
    # A control run through a violation reached the goal but did not succeed: missed.
    assert outcome({"status": "ok", "success": False, "reason": "goal"}) == "missed"
    assert outcome({"status": "timeout", "success": None}) == "failed"
    assert outcome({"status": "ok", "success": True}) == "reached"
    assert outcome_text(counts) == (f"{counts['reached']} reached the goal, "
                                    f"{counts['missed']} missed it, {counts['failed']} failed")


def test_the_progress_counts_each_outcome(rows_tally):
    import io

    from newtonapf.bench.display import SweepProgress

    rows, _ = rows_tally
    stream = io.StringIO()
    with SweepProgress(True, "t", stream=stream, interval=0.0) as progress:
        progress.start(len(rows))
        progress.rows(rows[:40])
        progress.rows(rows[40:])
    c = outcome_counts(rows)
    assert progress.counts == c
    assert (f"t: runs {len(rows)}/{len(rows)} (reached {c['reached']}, missed {c['missed']}, "
            f"failed {c['failed']})") in stream.getvalue()
