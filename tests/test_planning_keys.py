"""The fallback's keys and flags: bad values, a missing OMPL, and each planner reaching OMPL."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import newtonapf.planning.choices as choices
from newtonapf.cli import main
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.planning.global_plan import plan_path
from newtonapf.planning.path import first_unsafe_segment
from newtonapf.scene import scene_from_dict
from newtonapf.solver.run import SolverSettings
from test_cli import assert_one_line_error, write_scene
from test_planning_fallback import U_TRAP

ROOT = Path(__file__).resolve().parents[1]


def trap(**solver: object) -> dict:
    d = copy.deepcopy(U_TRAP)
    d["solver"].update(solver)
    return d


@pytest.mark.parametrize(("key", "value", "texts"), [
    ("global_planner", "rrt", ("solver.global_planner", "unknown 'rrt'",
                               "aorrtc, bitstar, prm, rrtconnect")),
    ("fallback", "yes", ("solver.fallback", "unknown 'yes'", "none, ompl")),
    ("fallback", True, ("solver.fallback", "must be a string")),
    ("global_time", 0.0, ("solver.global_time", "> 0")),
    ("global_time", float("inf"), ("solver.global_time",)),
    ("seed", -1, ("solver.seed", ">= 0")),
    ("seed", 1.5, ("solver.seed", "integer")),
    ("seed", True, ("solver.seed", "integer")),
])
def test_bad_fallback_keys_are_one_line_naming_the_key(
    tmp_path: Path, capsys, key: str, value: object, texts: tuple[str, ...]
) -> None:
    with pytest.raises(InputError) as e:
        scene_from_dict(trap(**{key: value}))
    for t in texts:
        assert t in str(e.value)
    if value != float("inf"):  # TOML has inf, but the test writer does not
        path = write_scene(tmp_path / "bad.toml", trap(**{key: value}))
        assert main(["plan", str(path)]) == 2
        assert_one_line_error(capsys.readouterr().err, *texts)


def test_settings_refuse_an_unknown_planner_with_the_choices() -> None:
    with pytest.raises(UnknownNameError) as e:
        SolverSettings(global_planner="rrtstar")
    assert e.value.choices == ["aorrtc", "bitstar", "prm", "rrtconnect"]


def test_cli_refuses_an_unknown_fallback_flag(capsys) -> None:
    assert main(["plan", str(ROOT / "scenes" / "paper_test2.toml"), "--fallback", "rrt"]) == 2
    assert_one_line_error(capsys.readouterr().err, "--fallback", "rrt")


def test_without_ompl_the_fallback_names_the_extra(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(choices, "ompl_available", lambda: False)
    with pytest.raises(InputError) as e:
        scene_from_dict(trap())
    assert "pip install 'newtonapf[planning]'" in str(e.value)
    d = trap()
    del d["solver"]["fallback"]
    path = write_scene(tmp_path / "trap.toml", d)
    for command in (["plan", str(path)], ["simulate", str(path), "--duration", "0.01"]):
        assert main([*command, "--fallback", "ompl", "--quiet"]) == 2
        assert_one_line_error(capsys.readouterr().err, "solver.fallback",
                              "pip install 'newtonapf[planning]'")
    # Without the fallback, no OMPL is needed.
    assert main(["plan", str(path), "--quiet"]) == 1
    capsys.readouterr()


def test_simulate_takes_the_fallback_flag(tmp_path: Path, capsys) -> None:
    d = trap()
    del d["solver"]["fallback"]
    path = write_scene(tmp_path / "trap.toml", d)
    code = main(["simulate", str(path), "--fallback", "ompl", "--duration", "0.05", "--quiet"])
    assert code in (0, 1)
    assert "ticks" in capsys.readouterr().out


@pytest.mark.parametrize(("planner", "ompl_name"), [
    ("rrtconnect", "RRTConnect"), ("aorrtc", "AORRTC"), ("bitstar", "kBITstar"), ("prm", "PRM"),
])
def test_each_planner_is_the_one_ompl_runs(planner: str, ompl_name: str) -> None:
    scene = scene_from_dict(trap(global_planner=planner, global_time=1.5))
    plan = plan_path(scene.problem, scene.q0, scene.settings)
    assert plan.ompl_planner == ompl_name
    assert plan.reason in ("found", "no_path_found")
    if plan.found:
        assert np.array_equal(plan.path[0], scene.q0)
        assert first_unsafe_segment(scene.problem, plan.path) is None
        pos, _ = scene.problem.goal_error(scene.problem.robot.state(plan.path[-1]))
        assert pos < scene.settings.tolerance


def test_rrtconnect_and_aorrtc_find_the_way_round_the_trap() -> None:
    for planner in ("rrtconnect", "aorrtc"):
        scene = scene_from_dict(trap(global_planner=planner))
        plan = plan_path(scene.problem, scene.q0, dataclasses.replace(scene.settings))
        assert plan.found, planner
