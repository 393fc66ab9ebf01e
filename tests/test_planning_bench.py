"""The fallback in the benchmarks: the ``solver.fallback`` override, the OMPL-only peer
(``bench.mode = "ompl"``), and the report's global-fallback table."""

from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from newtonapf.bench.fallback_report import fallback_lines, has_global
from newtonapf.bench.report import summary_markdown
from newtonapf.bench.suite import load_suite, suite_from_dict
from newtonapf.bench.sweep import report_text
from newtonapf.bench.task import RunSpec, run
from test_planning_fallback import U_TRAP

ROOT = Path(__file__).resolve().parents[1]


def trap_table() -> dict:
    d = copy.deepcopy(U_TRAP)
    del d["solver"]["fallback"]
    return d


def test_the_fallback_override_and_the_ompl_peer_both_solve_the_trap() -> None:
    alone = run(RunSpec("a", trap_table(), {"solver.method": "newton"}, "plan", 120.0))
    fallback = run(RunSpec("b", trap_table(), {"solver.fallback": "ompl"}, "plan", 120.0))
    peer = run(RunSpec("c", trap_table(), {"bench.mode": "ompl"}, "plan", 120.0))
    assert alone["status"] == "ok" and not alone["success"] and not alone["fallback_used"]
    assert fallback["success"] and fallback["fallback_used"] is True
    assert fallback["parameters.fallback"] == "ompl"
    assert peer["mode"] == "ompl" and peer["success"] and peer["fallback_used"] is False
    for row in (fallback, peer):
        assert row["violations"] == 0 and row["min_clearance"] > 0.0
        assert row["global_path_length"] > 0.0 and row["global_planning_time"] > 0.0
        assert row["path_length"] >= row["global_path_length"] - 1e-9
    # The peer is OMPL alone: its rows are its path, with nothing before or after.
    assert peer["path_length"] == pytest.approx(peer["global_path_length"], rel=1e-12)


def test_the_shipped_random_suites_have_the_fallback_and_its_peer() -> None:
    for name in ("planar_random", "spatial_random"):
        suite = load_suite(ROOT / "suites" / f"{name}.toml")
        overrides = {v.label: v.overrides for v in suite.variants}
        assert overrides["newton+ompl"] == {"solver.method": "newton", "solver.fallback": "ompl"}
        assert overrides["ompl"] == {"bench.mode": "ompl"}


def test_a_suite_refuses_an_unknown_mode_with_the_choices() -> None:
    with pytest.raises(Exception) as e:
        suite_from_dict({"name": "x", "family": "planar_random", "count": 1, "seed": 1,
                         "variants": [{"bench.mode": "rrt"}]})
    assert "plan, control, ompl" in str(e.value)


def rows() -> list[dict]:
    """Three scenes, three variants: Newton alone, Newton with the fallback, OMPL alone."""
    variants = [  # label, mode, fallback, successes, times [s], fallback used
        ("newton", "plan", "none", [True, False, False], [0.01, 0.3, 0.4], [False] * 3),
        ("newton+ompl", "plan", "ompl", [True, True, True], [0.02, 0.5, 0.9],
         [False, True, True]),
        ("ompl", "ompl", "none", [True, True, False], [1.0, 1.2, 0.7], [False] * 3),
    ]
    out = []
    for v, (label, mode, fb, won, seconds, used) in enumerate(variants):
        for scene in range(3):
            out.append({
                "scene": scene, "variant": v, "grid": 0, "label": label, "mode": mode,
                "status": "ok", "success": won[scene], "reason": "goal",
                "solve_seconds": seconds[scene], "path_length": 1.0 + scene + v,
                "parameters.method": "newton", "parameters.fallback": fb,
                "fallback_used": used[scene], "violations": 0, "min_clearance": 0.01,
                "iterations": 10,
            })
    return out


def test_the_report_table_is_computed_from_the_rows() -> None:
    r = rows()
    assert has_global(r) and not has_global([x for x in r if x["variant"] == 0])
    lines = fallback_lines(r)
    text = "\n".join(lines)
    table = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]]
             for ln in lines if ln.startswith("| ") and not ln.startswith("| Variant")}
    runs, success, used, p50, p90, length, alone = table["newton+ompl"]
    assert (runs, used, success) == ("3", "2", "100.0 % [43.9, 100.0]")
    assert float(p50) == pytest.approx(0.5)
    assert float(p90) == pytest.approx(np.percentile([0.02, 0.5, 0.9], 90), rel=1e-2)
    assert float(length) == pytest.approx(3.0)  # paths of 2, 3 and 4 rad
    assert float(alone) == pytest.approx(0.02)  # newton solves scene 0 alone
    assert table["newton"][:2] == ["3", "33.3 % [6.1, 79.2]"]
    assert table["ompl"][2] == "n/a"  # the peer has no fallback to use
    assert float(table["ompl"][3]) == pytest.approx(1.1)  # its two successes
    assert "`newton+ompl` against `ompl`: 3 against 2 successes of 3" in text
    assert "(peer / fallback: 2.2)" in text
    assert "On the 1 scenes `newton` solves alone, `newton+ompl` takes 0.02 s" in text


def test_the_section_is_in_summary_md_only_with_a_fallback_variant() -> None:
    suite = SimpleNamespace(name="s", family=SimpleNamespace(name="planar_random"), seed=1,
                            timeout=60.0, grid_keys=())
    text = report_text(suite, rows(), [])
    assert "## Global fallback" in text
    kw = {"suite_name": "s", "family": "planar_random", "seed": 1, "count": 3,
          "timeout": 60.0, "grid_keys": (), "redraws": 0, "scenes_redrawn": 0}
    assert "## Global fallback" not in summary_markdown(rows(), **kw)  # the caller adds it
    plain = [x for x in rows() if x["variant"] == 0]
    assert "## Global fallback" not in report_text(suite, plain, [])
