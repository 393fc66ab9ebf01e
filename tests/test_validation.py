"""Validation written once: typed errors from every entry point, impossible goals up front."""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from newtonapf.checks import check_goal_reachable
from newtonapf.cli import main
from newtonapf.errors import (
    CollisionAtStartError,
    InputError,
    NewtonAPFError,
    UnknownNameError,
    keyed,
)
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    OrientationAttraction,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.planar import PlanarChain
from newtonapf.problem import Problem
from newtonapf.scene import load_scene, read_toml, scene_from_dict
from newtonapf.validation import check_configuration
from test_cli import assert_one_line_error, write_scene

SCENES = Path(__file__).resolve().parents[1] / "src" / "newtonapf" / "scenes"
TEST2 = SCENES / "paper_test2.toml"


# -- keyed ----------------------------------------------------------------------------------


def test_keyed_renames_the_longest_matching_key_and_keeps_the_error() -> None:
    names = {"robot": "arm", "robot.lower": "arm.min", "field.gain": "field.k_rep"}
    cases = [
        (InputError("robot.lower[2]", "x"), "arm.min[2]"),
        (InputError("robot.lowerish", "x"), "arm.lowerish"),
        (InputError("robot", "x"), "arm"),
        (InputError("field.gain", "x"), "field.k_rep"),
        (InputError("field.gains", "x"), "field.gains"),  # not a prefix at a boundary
        (InputError("goal.position", "x"), "goal.position"),
    ]
    names_idx = {"obstacles": "obstacles[6]"}
    for err, want in [
        (InputError("obstacles.radius", "x"), "obstacles[6].radius"),
        (InputError("obstacles[6].file", "x"), "obstacles[6].file"),  # already the scene's
    ]:
        with pytest.raises(InputError) as info, keyed(names_idx):
            raise err
        assert err.field == want
    for err, want in cases:
        with pytest.raises(InputError) as info, keyed(names):
            raise err
        assert info.value is err and err.field == want
        assert str(err) == f"{want}: x" and err.args == (f"{want}: x",)


def test_keyed_keeps_subclass_data() -> None:
    with pytest.raises(UnknownNameError) as info, keyed({"field": "field.self_collision"}):
        Barrier(0.01, 0.05, 1.0, profile="cubic")
    assert info.value.field == "field.self_collision.repulsion"
    assert info.value.choices == ["khatib", "paper", "paper_c1", "paper_c2"]
    assert "cubic" in str(info.value)
    with pytest.raises(CollisionAtStartError) as info2, keyed({"robot": "r"}):
        raise CollisionAtStartError("robot.q0", "in collision", -0.5)
    assert info2.value.field == "r.q0" and info2.value.clearance == -0.5


def test_scene_rules_come_from_the_constructors() -> None:
    # One rule, one message: the scene's key with the constructor's wording.
    d = read_toml(TEST2)
    d["field"]["self_collision"] = {"rho0": 0.02, "rho1": 0.02}
    with pytest.raises(InputError) as scene_err:
        scene_from_dict(d)
    with pytest.raises(InputError) as api_err:
        Barrier(0.02, 0.02, 1.0, name="field.self_collision")
    assert scene_err.value.field == api_err.value.field == "field.self_collision.rho1"
    assert scene_err.value.reason.replace(" [m]", "") == api_err.value.reason
    # The gain's Python name is renamed to the scene's key.
    d = read_toml(TEST2)
    d["field"]["self_collision"] = {"k": -1.0}
    with pytest.raises(InputError) as err:
        scene_from_dict(d)
    assert err.value.field == "field.self_collision.k" and "> 0" in err.value.reason


# -- problem-level checks -------------------------------------------------------------------


def _planar(n: int = 3) -> PlanarChain:
    return PlanarChain(1.0, n_links=n)


def test_3d_goal_on_a_planar_chain_is_a_typed_error() -> None:
    robot = _planar()
    with pytest.raises(InputError) as info:
        Problem(robot, World(robot, []), PositionAttraction(np.zeros(3)), [], rho0=0.0)
    assert info.value.field == "goal.position" and "2-D" in info.value.reason


def test_3d_spheres_in_a_planar_world_are_a_typed_error() -> None:
    robot = _planar()
    world = World(robot, [Spheres(np.array([[5.0, 0.0, 0.0]]), 0.1)])
    with pytest.raises(InputError) as info:
        Problem(robot, world, PositionAttraction(np.zeros(2)), [], rho0=0.0)
    assert info.value.field == "Problem.world.obstacles[0]"
    assert "3-D" in info.value.reason and "2-D" in info.value.reason
    # The same world in 2-D is accepted.
    world = World(robot, [Spheres(np.array([[5.0, 0.0]]), 0.1)])
    Problem(robot, world, PositionAttraction(np.zeros(2)), [], rho0=0.0)


def test_orientation_goal_needs_a_spatial_robot() -> None:
    robot = _planar()
    with pytest.raises(InputError, match="goal.orientation"):
        Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [], rho0=0.0,
                goal_fields=(OrientationAttraction(np.array([1.0, 0.0, 0.0, 0.0])),))


@pytest.mark.parametrize("rho0", [0.0, 0.1])
def test_problem_rho0_must_match_its_obstacle_barrier(rho0: float) -> None:
    robot = _planar()
    field = ObstacleRepulsion(Barrier(0.03, 0.13, 1e-3))
    with pytest.raises(InputError) as info:
        Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [field], rho0=rho0)
    assert info.value.field == "Problem.rho0" and "0.03" in info.value.reason
    Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [field], rho0=0.03)


def test_problem_self_rho0_must_match_its_self_collision_barrier() -> None:
    robot = _planar()
    field = SelfCollisionRepulsion(Barrier(0.01, 0.05, 1e-3))
    att = PositionAttraction(np.zeros(2))
    with pytest.raises(InputError) as info:
        Problem(robot, World(robot, []), att, [field], rho0=0.0, self_rho0=0.0)
    assert info.value.field == "Problem.self_rho0" and "0.01" in info.value.reason
    Problem(robot, World(robot, []), att, [field], rho0=0.0, self_rho0=0.01)


@pytest.mark.parametrize("rho0", [math.nan, math.inf, -0.01])
def test_problem_rho0_must_be_a_finite_number(rho0: Any) -> None:
    robot = _planar()
    with pytest.raises(NewtonAPFError):
        Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [], rho0=rho0)


def test_joint_limit_field_must_have_one_limit_per_joint() -> None:
    robot = PlanarChain(1.0, n_links=3, lower=[-2.0] * 3, upper=[2.0] * 3)
    field = JointLimitRepulsion(Barrier(0.0, 0.1, 1e-3), [-2.0] * 4, [2.0] * 4)
    with pytest.raises(InputError, match="JointLimitRepulsion.lower"):
        Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [field], rho0=0.0)


@pytest.mark.parametrize(
    "q", [[0.0, math.nan, 0.0], [0.0, 0.0, math.inf], [0.0, 0.0], ["a", 0.0, 0.0]]
)
def test_bad_configurations_are_typed_errors(q: list[Any]) -> None:
    robot = _planar()
    problem = Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [], rho0=0.0)
    with pytest.raises(InputError) as info:
        check_configuration(problem, q, "q")
    assert info.value.field == "q"
    if all(isinstance(v, float) for v in q):  # problem.check_start parses with float()
        with pytest.raises(InputError) as info:
            problem.check_start(q)
        assert info.value.field == "robot.q0"


@pytest.mark.parametrize("q", [[0.0, math.nan, 0.0], [0.0, 0.0]])
def test_problem_evaluate_refuses_bad_configurations(q: list[float]) -> None:
    robot = _planar()
    problem = Problem(robot, World(robot, []), PositionAttraction(np.zeros(2)), [], rho0=0.0)
    try:
        problem.evaluate(np.array(q))
    except InputError:
        return
    raise AssertionError("evaluate accepted a bad configuration")


# -- reach bounds ---------------------------------------------------------------------------


def test_planar_reach_is_the_sum_of_lengths_and_is_attained(rng: np.random.Generator) -> None:
    lengths = rng.uniform(0.1, 0.5, 6)
    robot = PlanarChain(lengths, base=(0.3, -0.2))
    center, radius = robot.reach_bound()
    np.testing.assert_allclose(center, [0.3, -0.2])
    np.testing.assert_allclose(radius, lengths.sum(), rtol=1e-14)
    # Straight, the tip is exactly that far; bent, never farther.
    tip = robot.state(np.array([0.7] + [0.0] * 5)).p_world_ee
    np.testing.assert_allclose(np.linalg.norm(tip - center), radius, rtol=1e-12)
    for q in rng.uniform(-np.pi, np.pi, (200, 6)):
        assert np.linalg.norm(robot.state(q).p_world_ee - center) <= radius * (1 + 1e-12)


@pytest.mark.parametrize("name", ["iiwa14", "panda", "chain"])
def test_spatial_reach_bounds_every_sampled_configuration(name: str) -> None:
    from newtonapf.kinematics.chain import spatial_chain
    from newtonapf.robots import load_robot

    robot = spatial_chain(8, 0.15, 0.02) if name == "chain" else load_robot(name)
    center, radius = robot.reach_bound()
    rng = np.random.default_rng(7)
    far = max(
        np.linalg.norm(robot.state(robot.random_configuration(rng)).p_world_ee - center)
        for _ in range(500)
    )
    assert far <= radius
    if name == "chain":  # straight, the chain attains it: 8 links of 0.15 m
        np.testing.assert_allclose(radius, 1.2, rtol=1e-12)
        tip = robot.state(np.zeros(8)).p_world_ee
        np.testing.assert_allclose(np.linalg.norm(tip - center), radius, rtol=1e-12)


@pytest.mark.parametrize("name", ["iiwa14", "panda"])
def test_ee_link_offsets_match_the_geometry(name: str) -> None:
    from newtonapf.robots import load_robot

    robot = load_robot(name)
    links, offsets = robot.ee_links()
    assert links.size >= 1
    state = robot.state(robot.random_configuration(np.random.default_rng(3)))
    p = state.p_world_ee
    for i, e in zip(links, offsets, strict=True):
        a, b = state.seg_a[i], state.seg_b[i]
        t = np.clip((p - a) @ (b - a) / max((b - a) @ (b - a), 1e-30), 0.0, 1.0)
        np.testing.assert_allclose(np.linalg.norm(p - (a + t * (b - a))), e, atol=1e-9)


# -- impossible goals -----------------------------------------------------------------------


def _test2(goal: list[float], **robot: Any) -> dict[str, Any]:
    d = read_toml(TEST2)
    d["goal"]["position"] = goal
    d["robot"].update(robot)
    return d


def test_goal_beyond_reach_is_refused_just_inside_is_not() -> None:
    # Test 2: 15 links of 0.2 m from [0, 0], goal tolerance 0.02 m.
    with pytest.raises(InputError) as info:
        scene_from_dict(_test2([3.03, 0.0]))
    assert info.value.field == "goal.position" and "reach of 3 m" in info.value.reason
    scene_from_dict(_test2([3.01, 0.0]))  # within the tolerance of the reach


def test_goal_near_an_obstacle_is_refused_by_rho0_plus_link_radius() -> None:
    # Obstacle 4 (index 3) is the point [0.37, 0.5]; rho0 = 0.03, tolerance 0.02.
    with pytest.raises(InputError) as info:
        scene_from_dict(_test2([0.375, 0.5]))
    assert info.value.field == "goal.position" and "obstacles[3]" in info.value.reason
    scene_from_dict(_test2([0.382, 0.5]))  # 12 mm away: a point 32 mm away is within tolerance
    # A link radius of 5 mm widens the zone by as much.
    with pytest.raises(InputError, match="obstacles.3."):
        scene_from_dict(_test2([0.382, 0.5], link_radius=0.005))
    # Inside an obstacle is the same case.
    d = _test2([0.0, 1.5])
    d["obstacles"].append({"center": [0.0, 1.5], "radius": 0.1})
    with pytest.raises(InputError, match="obstacles.10."):
        scene_from_dict(d)


def test_spatial_goal_inside_a_sphere_is_refused() -> None:
    d = read_toml(SCENES / "iiwa_spheres.toml")
    d["obstacles"] = [*d["obstacles"], {"center": [0.5, -0.4, 0.3], "radius": 0.05}]
    d["goal"]["position"] = [0.5, -0.4, 0.3]
    with pytest.raises(InputError) as info:
        scene_from_dict(d)
    assert info.value.field == "goal.position" and "iiwa_link_7" in info.value.reason
    d = read_toml(SCENES / "iiwa_spheres.toml")
    d["goal"]["position"] = [0.0, 0.0, 1.5]  # 1.34 m above joint 1, reach 1.15 m
    with pytest.raises(InputError, match="out of reach"):
        scene_from_dict(d)


def test_api_problem_with_an_unreachable_goal_is_not_refused() -> None:
    robot = _planar()  # 3 m
    problem = Problem(robot, World(robot, []), PositionAttraction(np.array([10.0, 0.0])), [],
                      rho0=0.0)
    problem.check_start(robot.upright())
    with pytest.raises(InputError):  # only when the scene layer asks
        check_goal_reachable(problem, 0.01)


# -- non-finite start -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        (("field", "k_att"), 1e308, "field.k_att"),
        (("field", "k_rep"), 1e308, "field.k_rep"),
        (("robot", "link_length"), 1e200, "robot.link_length"),
    ],
)
def test_non_finite_start_names_the_key(path: tuple[str, str], value: float, key: str) -> None:
    d = read_toml(TEST2)
    d[path[0]][path[1]] = value
    if path[1] == "link_length":
        d["goal"]["position"] = [1e199, 1e199]  # in reach, so that the start check decides
    with pytest.raises(InputError) as info:
        scene_from_dict(d)
    assert info.value.field == key and "non-finite" in info.value.reason
    # A large but harmless value passes.
    d[path[0]][path[1]] = 1e3 if path[1] != "link_length" else 0.2
    d["goal"]["position"] = [0.4, 1.1]
    scene_from_dict(d)


def test_non_finite_start_names_a_chain_gain() -> None:
    d = read_toml(SCENES / "chain20_spheres.toml")
    # Every joint 3.1 rad from its limits, 0.1 rad outside the band's rho0: k / x^2 overflows.
    d.setdefault("field", {})["joint_limits"] = {"k": 1e308, "rho0": 3.0, "rho1": 3.2}
    d["robot"]["joint_limit"] = 3.1
    with pytest.raises(InputError) as info:
        scene_from_dict(d)
    assert info.value.field == "field.joint_limits.k"


# -- the command line -----------------------------------------------------------------------


CLI_CASES = [
    (("goal", "position"), [10.0, 0.0], "goal.position", "out of reach"),
    (("goal", "position"), [0.375, 0.5], "goal.position", "obstacles[3]"),
    (("field", "k_att"), 1e308, "field.k_att", "non-finite"),
    (("robot", "link_length"), 1e200, "robot.link_length", "non-finite"),
    (("field", "rho1"), 0.02, "field.rho1", "greater than"),
    (("robot", "lower"), 1.0, "robot.lower", "joint 1"),
    (("field", "self_collision"), {"rho0": 0.05, "rho1": 0.04}, "field.self_collision.rho1",
     "greater than"),
    (("field", "k_rep"), 0.0, "field.k_rep", "> 0"),
    (("solver", "alpha"), 1e308, "solver.alpha", "at most pi"),
    (("solver", "max_step"), 3.2, "solver.max_step", "at most pi"),
]


@pytest.mark.parametrize(("path", "value", "key", "says"), CLI_CASES,
                         ids=[c[2] + "-" + c[3] for c in CLI_CASES])
def test_plan_bad_scene_exits_2_with_one_line_naming_the_key(
    path: tuple[str, str], value: Any, key: str, says: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    d = read_toml(TEST2)
    d.setdefault(path[0], {})[path[1]] = value
    if path == ("robot", "lower"):
        d["robot"]["upper"] = 0.5
    if path == ("robot", "link_length"):
        d["goal"]["position"] = [1e199, 1e199]
    out = tmp_path / "t.csv"
    assert main(["plan", str(write_scene(tmp_path / "bad.toml", d)), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err, f"newtonapf: error: {key}: ", says)
    assert captured.out == "" and not out.exists()


# -- random bad values ----------------------------------------------------------------------

NEVER_VALID = st.one_of(
    st.just(math.nan), st.text(max_size=3), st.just([math.nan]), st.dictionaries(
        st.text(max_size=2), st.integers(), max_size=1
    ),
)
BAD = st.one_of(
    NEVER_VALID,
    st.sampled_from([math.inf, -math.inf, -1.0, 0.0, -1e-9, 1e308, True, None, 10**400]),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.lists(st.lists(st.floats(-2, 2), max_size=3), max_size=3),
    st.floats(),
)


def _ctors() -> dict[str, tuple[Any, dict[str, Any]]]:
    from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces
    from newtonapf.kinematics.chain import spatial_chain

    return {
        "Barrier": (Barrier, {"rho0": 0.03, "rho1": 0.13, "gain": 1.0, "profile": "paper"}),
        "PlanarChain": (PlanarChain, {
            "link_lengths": [0.2, 0.2, 0.2], "base": [0.0, 0.0], "link_radius": 0.01,
            "lower": [-2.0] * 3, "upper": [2.0] * 3,
        }),
        "Spheres": (Spheres, {"centers": [[0.1, 0.2]], "radii": [0.1]}),
        "PositionAttraction": (PositionAttraction, {"goal": [0.1, 0.2], "k_att": 1.0}),
        "OrientationAttraction": (OrientationAttraction, {"goal": [1.0, 0, 0, 0], "k_ori": 1.0}),
        "JointLimitRepulsion": (JointLimitRepulsion, {
            "barrier": Barrier(0.0, 0.1, 1.0), "lower": [-1.0, -1.0], "upper": [1.0, 1.0],
        }),
        "spatial_chain": (spatial_chain, {
            "n_links": 3, "link_length": 0.1, "link_radius": 0.02, "base": [0.0, 0.0, 0.0],
            "R_world_base": None, "joint_limit": 1.0, "velocity_limit": 1.0,
        }),
        "Capsules": (Capsules, {"starts": [[0.0, 0, 0]], "ends": [[1.0, 0, 0]], "radii": 0.1}),
        "HalfSpaces": (HalfSpaces, {"normals": [[0.0, 0, 1]], "offsets": [0.0]}),
        "Boxes": (Boxes, {"centers": [[0.0, 0, 0]], "half_extents": [[0.1, 0.1, 0.1]],
                          "rotations": None, "exact_margin": 0.2}),
    }


CTORS = _ctors()
SLOTS = [(name, arg) for name, (_, kw) in CTORS.items() for arg in kw]


@settings(max_examples=300, deadline=None)
@given(slot=st.sampled_from(SLOTS), value=BAD, never_valid=NEVER_VALID, which=st.booleans())
def test_constructors_raise_only_typed_errors(
    slot: tuple[str, str], value: Any, never_valid: Any, which: bool
) -> None:
    name, arg = slot
    ctor, kw = CTORS[name]
    kw = {**kw, arg: value if which else never_valid}
    try:
        ctor(**kw)
    except NewtonAPFError:
        return
    if not which and arg not in ("profile",):
        # nan, a string, [nan] or a table is valid for no argument (but a profile name
        # that happens to be valid is drawn only as text, so allow a success there).
        raise AssertionError(f"{name}({arg}={never_valid!r}) was accepted")


def _leaves(d: Any, prefix: tuple = ()) -> list[tuple]:
    """Paths of every value in a parsed scene (tables recursed, arrays as one value)."""
    if isinstance(d, dict):
        out = [prefix] if prefix else []
        for k, v in d.items():
            out += _leaves(v, (*prefix, k))
        return out
    if isinstance(d, list) and d and all(isinstance(x, dict) for x in d):
        out = [prefix]
        for i, x in enumerate(d):
            out += _leaves(x, (*prefix, i))
        return out
    return [prefix]


SCENE_FILES = ["paper_test2.toml", "chain20_spheres.toml", "iiwa_spheres.toml"]
BASES = {name: read_toml(SCENES / name) for name in SCENE_FILES}
SCENE_SLOTS = [(name, path) for name in SCENE_FILES for path in _leaves(BASES[name])]
TOML_BAD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e308, 1e-300, True, "x", 7]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.dictionaries(st.sampled_from(["a", "rho0", "center"]), st.floats(), max_size=2),
    st.floats(),
)


def _set(d: dict[str, Any], path: tuple, value: Any) -> None:
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(slot=st.sampled_from(SCENE_SLOTS), value=TOML_BAD)
def test_scene_loader_raises_only_typed_errors(slot: tuple[str, tuple], value: Any) -> None:
    name, path = slot
    d = copy.deepcopy(BASES[name])
    _set(d, path, value)
    with tempfile.TemporaryDirectory() as tmp:
        file = write_scene(Path(tmp) / name, d)
        try:
            load_scene(file)
        except NewtonAPFError as err:
            assert "\n" not in str(err)


# -- spatial constructors through the scene -------------------------------------------------

PRISMATIC_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <joint name="j1" type="prismatic">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <collision><geometry><cylinder radius="0.03" length="0.2"/></geometry></collision>
  </link>
</robot>
"""


def test_model_errors_are_named_by_the_key_that_gave_the_model(tmp_path: Path) -> None:
    (tmp_path / "slider.urdf").write_text(PRISMATIC_URDF)
    d = {"robot": {"type": "urdf", "urdf": "slider.urdf", "q0": [0.0]},
         "goal": {"position": [0.0, 0.0, 0.1]}}
    file = write_scene(tmp_path / "s.toml", d)
    with pytest.raises(InputError) as info:
        load_scene(file)
    assert info.value.field == "robot.urdf" and "prismatic" in info.value.reason


def test_3d_obstacles_in_a_planar_world_are_a_typed_error() -> None:
    from newtonapf.geometry.coal_obstacles import Capsules

    robot = _planar()
    caps = Capsules(np.array([[5.0, 0.0, 0.0]]), np.array([[6.0, 0.0, 0.0]]), 0.1)
    with pytest.raises(InputError, match=r"Problem.world.obstacles\[0\]: Capsules are 3-D"):
        Problem(robot, World(robot, [caps]), PositionAttraction(np.zeros(2)), [], rho0=0.0)


def test_huge_but_finite_directions_are_normalised_without_overflow() -> None:
    from newtonapf.fields.orientation import quaternion_to_matrix
    from newtonapf.geometry.coal_obstacles import HalfSpaces

    np.testing.assert_allclose(quaternion_to_matrix(np.array([1e300, 0.0, 0.0, 1e300])),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    hs = HalfSpaces(np.array([[0.0, 1e300, 1e300]]), offsets=np.array([0.5]))
    np.testing.assert_allclose(hs.normals, [[0.0, math.sqrt(0.5), math.sqrt(0.5)]])
    d = read_toml(SCENES / "chain20_spheres.toml")
    d["robot"]["base_orientation"] = [1e300, 0.0, 0.0, 1e300]
    scene = scene_from_dict(d)
    np.testing.assert_allclose(scene.config["robot"]["base_orientation"],
                               [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])


def test_link_counts_are_bounded_before_anything_is_sized() -> None:
    from newtonapf.kinematics.chain import spatial_chain

    for make in (lambda n: PlanarChain(0.1, n_links=n), lambda n: spatial_chain(n)):
        for n in (10**12, -3, 1):
            with pytest.raises(InputError, match="robot.links"):
                make(n)
    d = read_toml(TEST2)
    d["robot"]["links"] = 10**12
    with pytest.raises(InputError, match="robot.links"):
        scene_from_dict(d)
