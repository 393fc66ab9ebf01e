"""One scene per row of Tables 2 and 4: ``plan`` on it gives the row of ``results.json``.

``reproduce`` loads the same files, so there is one source of the settings. Full runs
are made of the short rows (Test 2, Newton and safeguarded); the long ones are
compared in quick mode, with ``plan --max-iterations`` at the same cap.
"""

from __future__ import annotations

import fnmatch
import json
import sys
from pathlib import Path

import pytest

from newtonapf.cli import main
from newtonapf.errors import UnknownNameError
from newtonapf.reproduce import collect, config, results_table, rounded
from newtonapf.reproduce.runs import load_row, scene_path
from newtonapf.scene import load_scene

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "newtonapf"
ROWS = [(t, label) for t in config.TESTS for label in config.ROWS[t]]
UNTIMED = {"seconds_per_iteration"}


@pytest.fixture(scope="module")
def quick_results() -> dict:
    """``results.json`` as ``reproduce --quick`` writes it."""
    return results_table(collect(quick=True))


def _plan(path: Path, tmp_path: Path, *extra: str) -> dict:
    out = tmp_path / f"{path.stem}.json"
    code = main(["plan", str(path), "--json", str(out), *extra])
    doc = json.loads(out.read_text())
    assert code == (0 if doc["converged"] else 1)
    return doc


def _same_summary(plan: dict, entry: dict) -> None:
    """Every key of the results.json entry has the same value in plan's summary."""
    for key, value in entry.items():
        if key in UNTIMED or key == "repulsion":
            continue
        assert rounded(plan[key]) == value, key
    assert plan["parameters"]["repulsion"] == entry["repulsion"]


def test_every_row_has_its_scene_file_in_the_source_tree():
    shipped = sorted(p.name for p in (PACKAGE / "scenes" / "paper").glob("*.toml"))
    assert shipped == sorted(config.scene_file(t, label) for t, label in ROWS)
    for test, label in ROWS:
        assert scene_path(test, label).is_file()


@pytest.mark.parametrize(("test", "label"), ROWS)
def test_row_scene_keeps_the_papers_geometry(test, label):
    row = load_row(test, label).config
    base = load_scene(PACKAGE / "scenes" / f"paper_{test}.toml").config
    for key in ("robot", "goal", "obstacles"):
        assert row[key] == base[key], key
    for key in ("rho0", "rho1", "k_att", "k_rep", "self_collision", "joint_limits"):
        assert row["field"][key] == base["field"][key], key


@pytest.mark.parametrize(("test", "label"), ROWS)
def test_row_scene_has_the_step_and_repulsion_of_its_row(test, label):
    s = load_row(test, label)
    if label == "safeguarded":
        # docs/reproduction.md: the default step on eq. 6 made C1, run on to settle.
        assert (s.settings.method, s.settings.step) == ("newton", "safeguarded")
        assert s.config["field"]["repulsion"] == "paper_c1"
        assert s.settings.stop_at_goal is False
    else:
        # The paper's normalised fixed step on eq. 6 exactly as printed.
        assert (s.settings.method, s.settings.step) == (label, "paper")
        assert s.config["field"]["repulsion"] == "paper"
        assert s.settings.stall_window > 200  # longer than the library's default window


def test_test1_rows_share_one_alpha_as_in_the_paper():
    assert load_row("test1", "newton").settings.alpha == load_row("test1", "gd").settings.alpha


@pytest.mark.parametrize("label", ["newton", "safeguarded"])
def test_plan_on_a_short_row_gives_its_results_entry(label, quick_results, tmp_path):
    # These rows end before the quick cap, so the quick entry is the full one.
    plan = _plan(scene_path("test2", label), tmp_path)
    _same_summary(plan, quick_results["test2"][label])


def test_short_rows_give_the_documented_reproduction(quick_results):
    # docs/reproduction.md, Table 4: paper-step Newton reaches the goal at iteration 117;
    # the safeguarded step at 12, then settles within its target of 10 more.
    newton, safe = quick_results["test2"]["newton"], quick_results["test2"]["safeguarded"]
    assert (newton["reason"], newton["goal_iteration"]) == ("goal", 117)
    assert (safe["reason"], safe["goal_iteration"]) == ("settled", 12)
    assert 0 < safe["settle_iterations"] <= 10
    assert newton["parameters"]["k_rep"] == 0.0025  # written rounded, not 0.0025000000000000005


@pytest.mark.parametrize(("test", "label"), [("test1", "newton"), ("test1", "gd"),
                                             ("test2", "gd"), ("test2", "momentum")])
def test_plan_on_a_long_row_at_the_quick_cap_gives_its_quick_entry(
    test, label, quick_results, tmp_path
):
    cap = str(config.QUICK_ITERATIONS)
    plan = _plan(scene_path(test, label), tmp_path, "--max-iterations", cap)
    entry = quick_results[test][label]
    assert entry["iterations"] == config.QUICK_ITERATIONS  # these rows run longer
    _same_summary(plan, entry)


def test_unknown_row_lists_the_rows():
    with pytest.raises(UnknownNameError, match="safeguarded"):
        scene_path("test1", "safeguarded")
    with pytest.raises(UnknownNameError, match="test2"):
        scene_path("test3", "newton")


def test_package_data_ships_the_row_scenes():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = data["tool"]["setuptools"]["package-data"]["newtonapf"]
    for path in (PACKAGE / "scenes" / "paper").glob("*.toml"):
        rel = path.relative_to(PACKAGE).as_posix()
        assert any(fnmatch.fnmatchcase(rel, g) and g.count("/") == rel.count("/")
                   for g in globs), rel
