"""The one-line messages a user sees: whole sentences, the value given, a hint when it helps."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from newtonapf import SolverSettings
from newtonapf.cli import build_parser, main
from newtonapf.errors import CollisionAtStartError, InputError
from newtonapf.geometry.obstacles import Spheres
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import scene_from_dict

PLANAR = {"robot": {"type": "planar", "links": 3, "link_length": 0.3},
          "goal": {"position": [0.3, 0.5]}}


def _error(d: dict) -> InputError:
    with pytest.raises(InputError) as info:
        scene_from_dict(d)
    return info.value


def test_a_wrong_count_of_radii_says_numbers_and_what_it_got():
    with pytest.raises(InputError) as info:
        Spheres(np.zeros((1, 2)), [0.1, 0.2])
    assert str(info.value) == "obstacles.radius: must be one number [m], got shape (2,)"
    with pytest.raises(InputError, match=r"must be one number or 3 numbers \[m\], got shape \(2,"):
        PlanarChain(0.3, 3, link_radius=[0.1, 0.2])


@pytest.mark.parametrize("where", ["circle", "sphere", "capsule", "link"])
def test_a_negative_radius_says_what_it_got(where):
    if where == "circle":
        err = _error({**PLANAR, "obstacles": [{"center": [1.0, 1.0], "radius": -0.1}]})
        assert err.field == "obstacles[0].radius"
    elif where == "link":
        err = _error({**PLANAR, "robot": {**PLANAR["robot"], "link_radius": [0.0, -0.02, 0.0]}})
        assert err.field == "robot.link_radius"
    else:
        pytest.importorskip("coal")
        obstacle = ({"center": [1.0, 1.0, 1.0], "radius": -0.1} if where == "sphere" else
                    {"type": "capsule", "a": [1, 1, 1], "b": [1, 1, 2], "radius": -0.1})
        err = _error({"robot": {"type": "chain", "links": 3},
                      "goal": {"position": [0.2, 0.0, 0.0]}, "obstacles": [obstacle]})
        assert err.field == "obstacles[0].radius"
    assert err.reason.startswith("must be finite and >= 0 [m], got -0.")


def test_a_start_in_degrees_gets_a_hint_about_units():
    robot = {**PLANAR["robot"], "lower": -2.0, "upper": 2.0, "q0": [90.0, -30.0, 0.0]}
    with pytest.raises(CollisionAtStartError) as info:
        scene_from_dict({**PLANAR, "robot": robot})
    reason = info.value.reason
    assert reason.startswith("joint 1 is at 90 rad, outside its limits [-2, 2] rad")
    assert "look like degrees" in reason and "[1.571, -0.5236, 0]" in reason


def test_a_start_just_outside_a_limit_gets_no_hint():
    robot = {**PLANAR["robot"], "lower": -2.0, "upper": 2.0, "q0": [2.1, 0.0, 0.0]}
    with pytest.raises(CollisionAtStartError) as info:
        scene_from_dict({**PLANAR, "robot": robot})
    assert info.value.reason == "joint 1 is at 2.1 rad, outside its limits [-2, 2] rad"
    # Beyond a full turn, but not within the limits as degrees either: radians are named.
    robot["q0"] = [400.0, 0.0, 0.0]
    with pytest.raises(CollisionAtStartError, match=r"angles are in radians \(a value beyond"):
        scene_from_dict({**PLANAR, "robot": robot})


def test_a_shipped_arm_in_degrees_gets_the_hint():
    pytest.importorskip("pinocchio")
    robot = {"type": "urdf", "model": "iiwa14", "q0": [0, 30, 0, -90, 0, 60, 0]}
    with pytest.raises(CollisionAtStartError, match="look like degrees"):
        scene_from_dict({"robot": robot, "goal": {"position": [0.4, 0.0, 0.6]}})


def test_settings_built_in_python_name_their_own_field():
    with pytest.raises(InputError) as info:
        SolverSettings(tolerance=-1)
    assert info.value.field == "SolverSettings.tolerance"
    with pytest.raises(InputError) as info:
        SolverSettings(orientation_tolerance=math.nan)
    assert info.value.field == "SolverSettings.orientation_tolerance"


def test_the_scene_names_its_own_keys_for_the_same_settings():
    from newtonapf.scene.build import build_settings
    from newtonapf.scene.schema import check_solver

    with pytest.raises(InputError) as info:
        build_settings(check_solver({}), -1.0)
    assert info.value.field == "goal.tolerance"
    err = _error({**PLANAR, "solver": {"orientation_tolerance": -1.0}})
    assert err.field == "solver.orientation_tolerance"
    err = _error({**PLANAR, "goal": {"position": [0.3, 0.5], "tolerance": -1.0}})
    assert err.field == "goal.tolerance"


def _helps() -> list[str]:
    parser = build_parser()
    texts = [parser.format_help()]
    sub = next(a for a in parser._actions if a.dest == "command")
    texts += [p.format_help() for p in sub.choices.values()]
    return texts


def test_help_shows_no_rest_markup(capsys):
    texts = _helps()
    assert len(texts) >= 6
    for text in texts:
        assert "``" not in text and not re.search(r":(class|func|meth|mod):`", text), text
    with pytest.raises(SystemExit) as info:  # argparse prints the help and exits
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "The newtonapf command" in out and "``" not in out
