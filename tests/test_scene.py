"""Scene files: the shipped paper scenes, defaults, validation messages and the registries."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from newtonapf.defaults import default_k_rep
from newtonapf.errors import CollisionAtStartError, InputError, UnknownNameError
from newtonapf.fields import JointLimitRepulsion, SelfCollisionRepulsion
from newtonapf.scene import (
    OBSTACLE_TYPES,
    ROBOT_TYPES,
    load_scene,
    read_toml,
    register_robot_type,
    scene_from_dict,
)
from newtonapf.scene.build import build_planar
from newtonapf.solver.run import SolverSettings

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
TEST1 = SCENES / "paper_test1.toml"
TEST2 = SCENES / "paper_test2.toml"

# Tables 1 and 3 of Safeea et al. 2020 (obstacle 1 of Table 1 is printed "(0.17,03)").
TABLE1_GOAL = (0.35, 0.2)
TABLE1_OBSTACLES = [
    (0.17, 0.3), (0.2, 0.7), (0.15, 0.9), (0.37, 0.5), (0.6, 0.5), (0.5, 1.2), (0.35, 1.0),
    (0.3, 1.37), (0.3, 1.2), (-0.15, 1.1),
]
TABLE3_GOAL = (0.4, 1.1)
TABLE3_OBSTACLES = [
    (0.2, 0.3), (0.2, 0.7), (0.15, 0.9), (0.37, 0.5), (0.6, 0.5), (0.5, 1.5), (0.35, 1.0),
    (-0.1, 1.3), (0.1, 1.5), (-0.15, 1.1),
]


# --------------------------------------------------------------------------------------
# Bad input, shared with test_cli.py: each case edits the Test 2 scene.
# --------------------------------------------------------------------------------------

DELETE = object()


def base_scene() -> dict[str, Any]:
    """The Test 2 scene as parsed TOML."""
    return read_toml(TEST2)


def edit(d: dict[str, Any], path: tuple, value: Any) -> dict[str, Any]:
    """A copy of ``d`` with the item at ``path`` set (or deleted with DELETE)."""
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        if isinstance(k, str) and k not in node:
            node[k] = {}
        node = node[k]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@dataclasses.dataclass(frozen=True)
class Bad:
    """A bad edit, the dotted key its error must name, and text the message must hold."""

    id: str
    path: tuple
    value: Any
    key: str
    says: tuple[str, ...] = ()
    error: type = InputError
    also: tuple = ()  # further (path, value) edits

    def apply(self, d: dict[str, Any]) -> dict[str, Any]:
        """The scene ``d`` with this case's edits."""
        for path, value in ((self.path, self.value), *self.also):
            d = edit(d, path, value)
        return d


NAN, INF = math.nan, math.inf
BAD_CASES = [
    # Unknown keys, at every level, list the valid keys.
    Bad("unknown-top", ("rbot",), {}, "rbot", ("robot", "goal", "obstacles"), UnknownNameError),
    Bad("unknown-robot", ("robot", "lenght"), 1.0, "robot.lenght", ("link_length", "q0"),
        UnknownNameError),
    Bad("unknown-goal", ("goal", "pos"), [0, 0], "goal.pos", ("position", "tolerance"),
        UnknownNameError),
    Bad("unknown-obstacle", ("obstacles", 2, "centre"), [0, 0], "obstacles[2].centre",
        ("center", "radius"), UnknownNameError),
    Bad("unknown-field", ("field", "rh0"), 0.1, "field.rh0", ("rho0", "k_rep", "repulsion"),
        UnknownNameError),
    Bad("unknown-self", ("field", "self_collision", "gain"), 1.0, "field.self_collision.gain",
        ("enabled", "k"), UnknownNameError),
    Bad("unknown-joint-limits", ("field", "joint_limits", "on"), True,
        "field.joint_limits.on", ("enabled",), UnknownNameError),
    Bad("unknown-solver", ("solver", "tolerance"), 0.1, "solver.tolerance",
        ("method", "step", "max_iterations"), UnknownNameError),
    Bad("unknown-damping", ("solver", "damping", "mu"), 1.0, "solver.damping.mu",
        ("shift",), UnknownNameError),
    # Wrong types; a bool is not a number.
    Bad("string-for-number", ("field", "rho0"), "0.03", "field.rho0", ("number", "string")),
    Bad("bool-for-number", ("field", "rho1"), True, "field.rho1", ("number", "boolean")),
    Bad("float-for-int", ("robot", "links"), 15.0, "robot.links", ("integer",)),
    Bad("bool-for-int", ("solver", "max_iterations"), True, "solver.max_iterations",
        ("integer",)),
    Bad("number-for-bool", ("solver", "stop_at_goal"), 1, "solver.stop_at_goal", ("true",)),
    Bad("string-for-vector", ("goal", "position"), "0.4, 1.1", "goal.position", ("array",)),
    Bad("string-in-vector", ("obstacles", 0, "center"), [0.2, "x"], "obstacles[0].center[1]",
        ("number",)),
    Bad("table-for-table-array", ("obstacles",), {"center": [0, 1]}, "obstacles", ("array",)),
    Bad("number-for-table", ("field",), 1.0, "field", ("table",)),
    Bad("bool-for-enabled", ("field", "self_collision", "enabled"), "yes",
        "field.self_collision.enabled", ("true or false",)),
    # Non-finite numbers (TOML has nan and inf literals).
    Bad("nan-rho1", ("field", "rho1"), NAN, "field.rho1", ("finite",)),
    Bad("inf-goal", ("goal", "position"), [INF, 1.0], "goal.position[0]", ("finite",)),
    Bad("nan-center", ("obstacles", 3, "center"), [0.37, NAN], "obstacles[3].center[1]",
        ("finite",)),
    Bad("inf-alpha", ("solver", "alpha"), INF, "solver.alpha", ("finite",)),
    Bad("nan-damping", ("solver", "damping", "shift"), NAN, "solver.damping.shift", ("finite",)),
    Bad("huge-integer", ("goal", "tolerance"), 10**400, "goal.tolerance", ("finite",)),
    Bad("nan-q0", ("robot", "q0"), [NAN] + [0.0] * 14, "robot.q0[0]", ("finite",)),
    # Out-of-range values.
    Bad("negative-radius", ("obstacles", 3, "radius"), -0.01, "obstacles[3].radius", (">= 0",)),
    Bad("negative-link-radius", ("robot", "link_radius"), -0.01, "robot.link_radius",
        (">= 0",)),
    Bad("zero-length", ("robot", "link_length"), 0.0, "robot.link_length", ("> 0",)),
    Bad("one-link", ("robot", "links"), 1, "robot.links", (">= 2",)),
    Bad("negative-rho0", ("field", "rho0"), -0.01, "field.rho0", (">= 0",)),
    Bad("rho1-equal-rho0", ("field", "rho1"), 0.03, "field.rho1", ("greater than", "0.03")),
    Bad("self-rho1-below", ("field", "self_collision", "rho1"), 0.005,
        "field.self_collision.rho1", ("greater than",)),
    Bad("joint-rho1-below", ("field", "joint_limits", "rho0"), 0.2, "field.joint_limits.rho1",
        ("greater than", "0.2")),
    Bad("zero-k-rep", ("field", "k_rep"), 0.0, "field.k_rep", ("> 0",)),
    Bad("negative-k-att", ("field", "k_att"), -1.0, "field.k_att", ("> 0",)),
    Bad("zero-tolerance", ("goal", "tolerance"), 0.0, "goal.tolerance", ("> 0",)),
    Bad("zero-iterations", ("solver", "max_iterations"), 0, "solver.max_iterations",
        (">= 1",)),
    Bad("beta-one", ("solver", "beta"), 1.0, "solver.beta", ("[0, 1)",)),
    Bad("damping-shift", ("solver", "damping", "shift"), 0.5, "solver.damping.shift", ("> 1",)),
    Bad("limits-crossed", ("robot", "lower"), 2.0, "robot.lower", ("joint 1", "below"),
        also=((("robot", "upper"), [1.0] + [3.0] * 14),)),
    # Wrong lengths and bad start configurations.
    Bad("q0-length", ("robot", "q0"), [0.0, 0.0, 0.0], "robot.q0", ("15",)),
    Bad("link-length-list", ("robot", "link_length"), [0.2, 0.2, 0.2], "robot.link_length",
        ("15",)),
    Bad("base-length", ("robot", "base"), [0.0, 0.0, 0.0], "robot.base", ("2",)),
    Bad("q0-string", ("robot", "q0"), "home", "robot.q0", ("upright", "home")),
    Bad("start-in-collision", ("obstacles", 0, "center"), [0.01, 0.5], "robot.q0",
        ("collision", "rho0"), CollisionAtStartError),
    Bad("start-outside-limits", ("robot", "upper"), 1.0, "robot.q0", ("limits",),
        CollisionAtStartError),
    # Missing required keys.
    Bad("missing-robot", ("robot",), DELETE, "robot", ("required",)),
    Bad("missing-goal", ("goal",), DELETE, "goal", ("required",)),
    Bad("missing-position", ("goal", "position"), DELETE, "goal.position", ("required",)),
    Bad("missing-links", ("robot", "links"), DELETE, "robot.links", ("required",)),
    Bad("missing-center", ("obstacles", 5, "center"), DELETE, "obstacles[5].center",
        ("required",)),
    Bad("missing-robot-type", ("robot", "type"), DELETE, "robot.type", ("required", "planar")),
    # Unknown names list the choices.
    Bad("robot-type", ("robot", "type"), "scara", "robot.type", ("planar",), UnknownNameError),
    Bad("obstacle-type", ("obstacles", 4, "type"), "square", "obstacles[4].type", ("circle",),
        UnknownNameError),
    Bad("method", ("solver", "method"), "bfgs", "solver.method", ("newton", "gd", "momentum"),
        UnknownNameError),
    Bad("step", ("solver", "step"), "big", "solver.step", ("safeguarded", "paper"),
        UnknownNameError),
    Bad("repulsion", ("field", "repulsion"), "coulomb", "field.repulsion",
        ("paper", "paper_c1", "khatib", "paper_c2"), UnknownNameError),
    Bad("hessian", ("field", "hessian"), "exact", "field.hessian", ("paper", "full"),
        UnknownNameError),
]


@pytest.mark.parametrize("case", BAD_CASES, ids=lambda c: c.id)
def test_bad_input_names_the_key_in_one_line(case: Bad) -> None:
    with pytest.raises(case.error) as info:
        scene_from_dict(case.apply(base_scene()))
    err = info.value
    assert err.field == case.key
    message = str(err)
    assert "\n" not in message
    assert message.startswith(f"{case.key}: ")
    for text in case.says:
        assert text in message, message


def test_start_within_joint_limit_rho0_is_refused() -> None:
    # q1 = pi/2 is 0.03 rad below the upper limit: inside joint_limits.rho0 = 0.05, where
    # the barrier is infinite, although inside the hard limit that check_start tests.
    d = edit(base_scene(), ("robot", "upper"), math.pi / 2 + 0.03)
    d = edit(d, ("field", "joint_limits", "rho0"), 0.05)
    with pytest.raises(CollisionAtStartError, match="field.joint_limits.rho0") as info:
        scene_from_dict(d)
    assert info.value.field == "robot.q0"
    # Disabled joint-limit repulsion: only the hard limit counts, and q0 is inside it.
    scene_from_dict(edit(d, ("field", "joint_limits", "enabled"), False))


def test_unknown_key_error_is_a_key_error_with_choices() -> None:
    with pytest.raises(KeyError) as info:
        scene_from_dict(edit(base_scene(), ("field", "rho2"), 0.1))
    assert isinstance(info.value, UnknownNameError)
    assert "rho1" in info.value.choices and "k_rep" in info.value.choices


# --------------------------------------------------------------------------------------
# Files.
# --------------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(InputError, match="no such scene file") as info:
        load_scene(path)
    assert str(path) in str(info.value)


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('[robot]\ntype = "planar"\nlinks = = 3\n')
    with pytest.raises(InputError) as info:
        load_scene(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message and "invalid TOML" in message and "line 3" in message


def test_non_utf8_file(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(InputError, match="UTF-8"):
        load_scene(path)


def test_directory_is_not_a_scene(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="directory"):
        load_scene(tmp_path)


# --------------------------------------------------------------------------------------
# The shipped scenes.
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "goal", "obstacles"),
    [(TEST1, TABLE1_GOAL, TABLE1_OBSTACLES), (TEST2, TABLE3_GOAL, TABLE3_OBSTACLES)],
    ids=["table1", "table3"],
)
def test_paper_scenes_match_the_tables(path: Path, goal, obstacles) -> None:
    scene = load_scene(path)
    p = scene.problem
    assert scene.path == path
    assert p.nq == 15
    np.testing.assert_array_equal(p.robot.link_lengths, np.full(15, 0.2))
    np.testing.assert_array_equal(p.robot.base, [0.0, 0.0])
    np.testing.assert_array_equal(p.robot.radii, np.zeros(15))
    np.testing.assert_array_equal(scene.q0, [math.pi / 2] + [0.0] * 14)
    np.testing.assert_array_equal(p.attraction.goal, goal)
    (spheres,) = p.world.obstacles
    np.testing.assert_array_equal(spheres.centers, obstacles)
    np.testing.assert_array_equal(spheres.radii, np.zeros(10))
    assert p.rho0 == 0.03
    assert scene.config["field"]["rho1"] == 0.13
    assert scene.settings.tolerance == 0.02


def test_paper_scenes_give_no_gains() -> None:
    # The shipped scenes rely on the default gains.
    for path in (TEST1, TEST2):
        raw = read_toml(path)
        assert set(raw["field"]) == {"rho0", "rho1"}
        assert "solver" not in raw


def test_scenes_folder_is_the_package_data() -> None:
    assert SCENES.resolve() == (ROOT / "src" / "newtonapf" / "scenes").resolve()


# --------------------------------------------------------------------------------------
# Defaults and building.
# --------------------------------------------------------------------------------------

MINIMAL = {
    "robot": {"type": "planar", "links": 4, "link_length": 0.25},
    "goal": {"position": [0.5, 0.5]},
}


def test_minimal_scene_fills_every_default() -> None:
    scene = scene_from_dict(MINIMAL)
    c = scene.config
    assert c["name"] == "<dict>"
    assert c["robot"] == {
        "type": "planar", "links": 4, "link_length": 0.25, "base": [0.0, 0.0],
        "q0": "upright", "link_radius": 0.0, "lower": None, "upper": None,
    }
    assert c["goal"] == {"position": [0.5, 0.5], "tolerance": 0.01}
    assert c["obstacles"] == []
    f = c["field"]
    assert (f["rho0"], f["rho1"], f["k_att"]) == (0.03, 0.13, 1.0)
    assert f["repulsion"] == "paper_c2" and f["hessian"] == "paper"
    assert f["k_rep"] == default_k_rep(1.0, 0.03, 0.13)
    assert f["self_collision"] == {
        "enabled": True, "rho0": 0.01, "rho1": 0.05, "k": default_k_rep(1.0, 0.01, 0.05)
    }
    assert f["joint_limits"] == {
        "enabled": True, "rho0": 0.0, "rho1": 0.15, "k": default_k_rep(1.0, 0.0, 0.15)
    }
    defaults = SolverSettings()
    for name, value in c["solver"].items():
        if name != "damping":
            assert value == getattr(defaults, name), name
    assert c["solver"]["damping"] == {}
    assert scene.settings.damping is None  # the step policy's own default
    json.dumps(c, allow_nan=False)


def test_every_solver_setting_is_a_key() -> None:
    # [solver] keys come from SolverSettings itself, so a new setting needs no schema edit.
    defaults = SolverSettings()
    names = [
        f.name for f in dataclasses.fields(SolverSettings) if f.name not in ("damping", "tolerance")
    ]
    solver = {n: getattr(defaults, n) for n in names}
    solver["max_iterations"] = 77
    solver["alpha"] = 1  # an integer is a valid float
    scene = scene_from_dict(edit(MINIMAL, ("solver",), solver))
    assert scene.settings.max_iterations == 77
    assert scene.settings.alpha == 1.0 and isinstance(scene.settings.alpha, float)


def test_fields_follow_the_switches() -> None:
    scene = scene_from_dict(MINIMAL)
    kinds = [type(f) for f in scene.problem.fields]
    assert SelfCollisionRepulsion in kinds
    assert JointLimitRepulsion not in kinds  # no finite limits
    assert scene.problem.world.pairs.shape == (3, 2)

    d = edit(MINIMAL, ("field", "self_collision", "enabled"), False)
    d = edit(d, ("robot", "lower"), -2.0)
    d = edit(d, ("robot", "upper"), [2.0, 2.0, 2.0, 2.0])
    d = edit(d, ("field", "hessian"), "full")
    scene = scene_from_dict(d)
    kinds = [type(f) for f in scene.problem.fields]
    assert SelfCollisionRepulsion not in kinds and JointLimitRepulsion in kinds
    assert scene.problem.world.pairs.shape == (0, 2)
    assert scene.problem.full_hessian
    np.testing.assert_array_equal(scene.problem.robot.lower, np.full(4, -2.0))

    d = edit(d, ("field", "joint_limits", "enabled"), False)
    assert JointLimitRepulsion not in [type(f) for f in scene_from_dict(d).problem.fields]


def test_explicit_gains_and_per_link_values() -> None:
    d = edit(MINIMAL, ("field",), {"k_att": 2.0, "k_rep": 0.5, "repulsion": "khatib",
                                   "self_collision": {"k": 0.25}})
    d = edit(d, ("robot", "link_length"), [0.1, 0.2, 0.3, 0.4])
    d = edit(d, ("robot", "q0"), [0.1, 0.2, 0.3, 0.4])
    scene = scene_from_dict(d)
    obstacle_field, self_field = scene.problem.fields[1:]
    assert obstacle_field.barrier.gain == 0.5 and obstacle_field.barrier.profile == "khatib"
    assert self_field.barrier.gain == 0.25
    assert scene.problem.attraction.k_att == 2.0
    # Unset gains default from the given k_att.
    assert scene.config["field"]["joint_limits"]["k"] == default_k_rep(2.0, 0.0, 0.15)
    np.testing.assert_array_equal(scene.problem.robot.link_lengths, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(scene.q0, [0.1, 0.2, 0.3, 0.4])


def test_obstacle_type_defaults_to_circle_and_order_is_kept() -> None:
    d = edit(MINIMAL, ("obstacles",), [{"center": [1.0, 1.0], "radius": 0.1},
                                       {"type": "circle", "center": [-1.0, 1.0]}])
    scene = scene_from_dict(d)
    (spheres,) = scene.problem.world.obstacles
    np.testing.assert_array_equal(spheres.centers, [[1.0, 1.0], [-1.0, 1.0]])
    np.testing.assert_array_equal(spheres.radii, [0.1, 0.0])
    assert [o["type"] for o in scene.config["obstacles"]] == ["circle", "circle"]


def test_name_defaults_to_the_file_stem(tmp_path: Path) -> None:
    path = tmp_path / "my_scene.toml"
    path.write_text(
        '[robot]\ntype = "planar"\nlinks = 3\nlink_length = 0.2\n[goal]\nposition = [0.1, 0.2]\n'
    )
    assert load_scene(path).name == "my_scene"


# --------------------------------------------------------------------------------------
# Overrides.
# --------------------------------------------------------------------------------------


def test_with_overrides_replaces_and_validates() -> None:
    scene = load_scene(TEST2)
    other = scene.with_overrides(method="gd", step="paper", max_iterations=12, alpha=0.01)
    s = other.settings
    assert (s.method, s.step, s.max_iterations, s.alpha) == ("gd", "paper", 12, 0.01)
    assert s.tolerance == 0.02  # goal.tolerance is kept
    assert other.config["solver"]["method"] == "gd"
    assert scene.settings.method == "newton"  # the original is untouched
    assert scene.config["solver"]["method"] == "newton"
    assert other.problem is scene.problem
    with pytest.raises(UnknownNameError, match="solver.method"):
        scene.with_overrides(method="bfgs")
    with pytest.raises(UnknownNameError, match="solver.max_iter"):
        scene.with_overrides(max_iter=3)
    with pytest.raises(InputError, match="solver.max_iterations"):
        scene.with_overrides(max_iterations=2.5)


def test_damping_override_keeps_the_policy_default_for_other_keys() -> None:
    from newtonapf.solver.run import default_damping

    scene = load_scene(TEST2).with_overrides(step="paper", damping={"shift": 3.0})
    expected = dataclasses.replace(default_damping("paper"), shift=3.0)
    assert scene.settings.damping == expected
    with pytest.raises(InputError, match="solver.damping.shift"):
        scene.with_overrides(damping={"shift": 1.0})


# --------------------------------------------------------------------------------------
# Registries.
# --------------------------------------------------------------------------------------


def test_registered_robot_type_is_dispatched(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def build_short(t, key, directory):
        calls.append((key, directory))
        # 4 x 0.2 m still reaches the goal, 0.71 m away (a shorter arm is refused up front).
        return build_planar({**t, "type": "planar", "link_length": 0.2}, key, directory)

    monkeypatch.setitem(ROBOT_TYPES, "short", build_short)
    scene = scene_from_dict(edit(MINIMAL, ("robot", "type"), "short"))
    assert calls == [("robot", Path.cwd())]
    np.testing.assert_array_equal(scene.problem.robot.link_lengths, np.full(4, 0.2))
    # Unknown types list every registered one.
    with pytest.raises(UnknownNameError, match="planar, short"):
        scene_from_dict(edit(MINIMAL, ("robot", "type"), "long"))


def test_register_refuses_a_taken_name() -> None:
    with pytest.raises(ValueError, match="planar"):
        register_robot_type("planar", build_planar)
    assert "circle" in OBSTACLE_TYPES
