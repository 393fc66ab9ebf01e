"""Scene families of benchmark suites: determinism, validity, and what each family promises.

Geometry is recomputed here independently of the families: planar forward kinematics by
conftest's plain loop, spatial forward kinematics by pinocchio on a model read afresh
from the URDF, distances by dense sampling of segments.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import fk_joints
from newtonapf.bench.families import FAMILIES, get_family
from newtonapf.bench.families.spatial import home
from newtonapf.errors import InputError, UnknownNameError
from newtonapf.scene.build import scene_from_dict

SAMPLE = 30


def rng_for(seed: int, index: int = 0, attempt: int = 0) -> np.random.Generator:
    """The generator the suite loader gives scene ``index`` of suite ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, index, attempt]))


def sample(name: str, params: dict | None = None, n: int = SAMPLE, seed: int = 7) -> list:
    """``n`` draws of family ``name`` with checked ``params``."""
    fam = get_family(name)
    p = fam.check(params or {})
    return [fam.draw(rng_for(seed, i), p) for i in range(n)]


def is_plain(x: object) -> bool:
    """Whether ``x`` holds only dict (str keys), list, float, int, str and bool."""
    if isinstance(x, dict):
        return all(isinstance(k, str) and is_plain(v) for k, v in x.items())
    if isinstance(x, list):
        return all(is_plain(v) for v in x)
    return type(x) in (float, int, str, bool)


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, n: int = 2001) -> float:
    """Distance from point ``p`` to segment ``a``-``b`` by dense sampling [m]."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return float(np.linalg.norm(a + t * (b - a) - p, axis=1).min())


def accepted(draws: list) -> int:
    """How many of ``draws`` the scene loader builds."""
    n = 0
    for d in draws:
        try:
            scene_from_dict(d.scene)
            n += 1
        except InputError:
            pass
    return n


# --------------------------------------------------------------------------------------
# Registry and parameters
# --------------------------------------------------------------------------------------


def test_registry_names_the_issue_families_and_rejects_others() -> None:
    assert {"planar_random", "spatial_random"} <= set(FAMILIES)
    for name, fam in FAMILIES.items():
        assert get_family(name) is fam and fam.name == name
    with pytest.raises(UnknownNameError) as e:
        get_family("planar_randm", key="family")
    assert e.value.field == "family" and "planar_random" in str(e.value)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_check_fills_defaults_and_is_idempotent(name: str) -> None:
    fam = get_family(name)
    p = fam.check({})
    assert set(p) == set(fam.defaults)
    assert fam.check(p) == p


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_unknown_param_names_its_key_and_lists_valid_ones(name: str) -> None:
    fam = get_family(name)
    with pytest.raises(UnknownNameError) as e:
        fam.check({"lnks": 3})
    assert e.value.field == "family_params.lnks"
    assert e.value.choices == sorted(fam.defaults)
    assert all(k in str(e.value) for k in fam.defaults)


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"links": [20, 10]}, "family_params.links"),
        ({"links": [1, 10]}, "family_params.links[0]"),
        ({"links": 1}, "family_params.links"),
        ({"links": [10.0, 20]}, "family_params.links[0]"),
        ({"links": [10, 20, 30]}, "family_params.links"),
        ({"obstacles": -1}, "family_params.obstacles"),
        ({"obstacles": [-2, 3]}, "family_params.obstacles[0]"),
        ({"radius": [0.1, 0.0]}, "family_params.radius"),
        ({"radius": [-0.1, 0.1]}, "family_params.radius[0]"),
        ({"radius": [0.0, math.nan]}, "family_params.radius[1]"),
        ({"reach": 0.0}, "family_params.reach"),
        ({"reach": math.inf}, "family_params.reach"),
        ({"reach": True}, "family_params.reach"),
        ({"hard_fraction": 1.5}, "family_params.hard_fraction"),
        ({"start": "curled"}, "family_params.start"),
        ({"rho0": 0.2, "rho1": 0.1}, "family_params.rho1"),
        ({"tolerance": 0.0}, "family_params.tolerance"),
    ],
)
def test_planar_bad_params_name_their_key(params: dict, field: str) -> None:
    with pytest.raises(InputError) as e:
        get_family("planar_random").check(params)
    assert e.value.field == field


def test_single_numbers_are_fixed_values() -> None:
    p = get_family("planar_random").check({"links": 12, "obstacles": 4, "radius": 0.05})
    assert p["links"] == [12, 12] and p["obstacles"] == [4, 4] and p["radius"] == [0.05, 0.05]
    for d in sample("planar_random", {"links": 12, "obstacles": 4, "radius": 0.05}, n=5):
        assert d.scene["robot"]["links"] == 12 and d.meta["n_links"] == 12
        assert all(o["radius"] == 0.05 for o in d.scene["obstacles"])


# --------------------------------------------------------------------------------------
# Determinism and plain data, every family
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_same_seed_same_scene_other_seed_other_scene(name: str) -> None:
    fam = get_family(name)
    p = fam.check({})
    a = fam.draw(rng_for(3, 5), p)
    b = fam.draw(rng_for(3, 5), p)
    assert json.dumps(a.scene, sort_keys=True) == json.dumps(b.scene, sort_keys=True)
    assert a.meta == b.meta
    others = [fam.draw(rng_for(3, 5, attempt=1), p), fam.draw(rng_for(4, 5), p),
              fam.draw(rng_for(3, 6), p)]
    for c in others:
        assert c.scene != a.scene


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_draws_are_plain_python_with_flat_meta(name: str) -> None:
    for d in sample(name, n=10):
        assert is_plain(d.scene), d.scene
        json.dumps(d.scene)
        assert all(type(v) in (float, int, str, bool) for v in d.meta.values()), d.meta


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_loader_accepts_most_draws(name: str) -> None:
    # Every family places obstacles clear of the start arm by rho0 plus a margin and
    # keeps the goal out of every obstacle's forbidden zone, so the loader has nothing
    # to refuse by construction; 90 % leaves room for a redraw rule the loader adds
    # later, while a family that ignores the start pose is refused far more often.
    draws = sample(name)
    assert accepted(draws) >= 0.9 * len(draws)


# --------------------------------------------------------------------------------------
# planar_random
# --------------------------------------------------------------------------------------


def planar_start_tip(scene: dict) -> np.ndarray:
    """(2,) the start tip of a planar scene, by conftest's independent FK."""
    r = scene["robot"]
    n = r["links"]
    q = np.r_[math.pi / 2, np.zeros(n - 1)] if r["q0"] == "upright" else np.array(r["q0"])
    return fk_joints(np.full(n, r["link_length"]), np.array(r["base"]), q)[-1]


def test_planar_chain_has_the_drawn_links_and_the_reach() -> None:
    for d in sample("planar_random", {"links": [10, 20], "reach": 2.5}):
        n = d.scene["robot"]["links"]
        assert 10 <= n <= 20 and d.meta["n_links"] == n
        assert n * d.scene["robot"]["link_length"] == pytest.approx(2.5, rel=1e-12)
        assert d.meta["n_obstacles"] == len(d.scene["obstacles"])


def test_hard_planar_scenes_block_the_straight_path() -> None:
    draws = sample("planar_random", {"hard_fraction": 1.0})
    assert all(d.meta["hard"] for d in draws)
    for d in draws:
        tip = planar_start_tip(d.scene)
        goal = np.array(d.scene["goal"]["position"])
        rho0 = d.scene["field"]["rho0"]
        gaps = [
            segment_distance(np.array(o["center"]), tip, goal) - o["radius"]
            for o in d.scene["obstacles"]
        ]
        assert min(gaps) < rho0  # the straight tip path enters a forbidden zone


def test_hard_fraction_sets_the_share_of_hard_scenes() -> None:
    assert not any(d.meta["hard"] for d in sample("planar_random", {"hard_fraction": 0.0}))
    hard = sum(d.meta["hard"] for d in sample("planar_random", n=200))
    # Binomial(200, 0.3): mean 60, sd 6.5; 35..85 is beyond 3.8 sd either side.
    assert 35 <= hard <= 85


def test_planar_goals_and_obstacles_in_the_workspace_around_the_goal() -> None:
    near = 0
    for d in sample("planar_random", {"start": "random"}):
        reach = d.scene["robot"]["links"] * d.scene["robot"]["link_length"]
        goal = np.array(d.scene["goal"]["position"])
        rho0, rho1 = d.scene["field"]["rho0"], d.scene["field"]["rho1"]
        assert 0.2 * reach <= np.linalg.norm(goal) <= reach - d.scene["goal"]["tolerance"]
        for o in d.scene["obstacles"]:
            c, r = np.array(o["center"]), o["radius"]
            assert np.linalg.norm(c) <= reach + r  # within reach of the base
            assert np.linalg.norm(c) > r + rho0  # not on the base
            assert np.linalg.norm(c - goal) >= r + rho1 - 1e-12  # the goal is free
            near += np.linalg.norm(c - goal) <= r + rho1 + 0.3 + 1e-12
    assert near >= SAMPLE  # about half the obstacles are around the goal


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10**6),
       start=st.sampled_from(["upright", "random"]))
def test_planar_any_seed_gives_a_plain_scene_the_loader_builds(
    seed: int, index: int, start: str
) -> None:
    fam = get_family("planar_random")
    d = fam.draw(rng_for(seed, index), fam.check({"start": start, "links": [2, 30]}))
    assert is_plain(d.scene)
    scene = scene_from_dict(d.scene)  # raises on a start in collision or a bad goal
    assert scene.q0.shape == (d.meta["n_links"],)


# --------------------------------------------------------------------------------------
# spatial_random
# --------------------------------------------------------------------------------------


def pinocchio_fk(model_name: str, frame: str, q: np.ndarray) -> np.ndarray:
    """(3,) world position of ``frame`` at ``q``, by pinocchio on the URDF read afresh."""
    pin = pytest.importorskip("pinocchio")
    from newtonapf.robots import urdf_path

    model = pin.buildModelFromUrdf(urdf_path(model_name))
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    fid = model.getFrameId(frame)
    return np.array(pin.updateFramePlacement(model, data, fid).translation)


EE = {"iiwa14": "iiwa_link_ee", "panda": "panda_hand_tcp"}


def test_spatial_goal_is_the_fk_of_a_configuration_within_shrunk_limits() -> None:
    pin = pytest.importorskip("pinocchio")
    from newtonapf.robots import urdf_path

    seen = set()
    for d in sample("spatial_random", {"limit_margin": 0.3}, n=12):
        name = d.meta["robot"]
        seen.add(name)
        q = np.array([d.meta[f"goal_q{k}"] for k in range(1, 8)])
        model = pin.buildModelFromUrdf(urdf_path(name))
        assert np.all(q >= model.lowerPositionLimit[:7] + 0.3 - 1e-12)
        assert np.all(q <= model.upperPositionLimit[:7] - 0.3 + 1e-12)
        np.testing.assert_allclose(
            d.scene["goal"]["position"], pinocchio_fk(name, EE[name], q), atol=1e-12
        )
        assert d.scene["robot"] == {"type": "urdf", "model": name, "q0": "home"}
    assert seen == {"iiwa14", "panda"}


def test_spatial_counts_and_placement() -> None:
    params = {"spheres": [1, 3], "boxes": [1, 2], "sphere_radius": [0.05, 0.1],
              "box_size": [0.06, 0.15]}
    for d in sample("spatial_random", params, n=15):
        spheres = [o for o in d.scene["obstacles"] if o["type"] == "sphere"]
        boxes = [o for o in d.scene["obstacles"] if o["type"] == "box"]
        assert d.meta["n_spheres"] == len(spheres) and d.meta["n_boxes"] == len(boxes)
        assert d.meta["n_obstacles"] == len(spheres) + len(boxes)
        assert 1 <= len(spheres) <= 3 and 1 <= len(boxes) <= 2
        for o in spheres:
            assert 0.05 <= o["radius"] <= 0.1
        for o in boxes:
            assert all(0.06 <= s <= 0.15 for s in o["size"])
            assert set(o) == {"type", "center", "size"}  # axis-aligned
        for o in d.scene["obstacles"]:
            c = np.array(o["center"])
            assert 0.3 <= math.hypot(c[0], c[1]) <= 0.8 and 0.1 <= c[2] <= 1.0


def test_spatial_only_the_robots_asked_for() -> None:
    assert {d.meta["robot"] for d in sample("spatial_random", {"robots": ["panda"]}, n=5)} == {
        "panda"
    }
    with pytest.raises(UnknownNameError) as e:
        get_family("spatial_random").check({"robots": ["ur5"]})
    assert e.value.field == "family_params.robots[0]"
    with pytest.raises(InputError) as e:
        get_family("spatial_random").check({"robots": []})
    assert e.value.field == "family_params.robots"


# --------------------------------------------------------------------------------------
# dynamic
# --------------------------------------------------------------------------------------


def test_dynamic_spheres_move_within_the_speed_range_and_cross_the_way() -> None:
    pytest.importorskip("pinocchio")
    rho1 = 0.13  # the scene default influence distance [m]
    draws = sample("dynamic", {"speed": [0.1, 0.4], "duration": 8.0}, n=12)
    assert get_family("dynamic").mode == "control"
    for d in draws:
        name = d.meta["robot"]
        a = pinocchio_fk(name, EE[name], home(name))  # start of the goal frame
        b = np.array(d.scene["goal"]["position"])
        q = np.array([d.meta[f"goal_q{k}"] for k in range(1, 8)])
        np.testing.assert_allclose(b, pinocchio_fk(name, EE[name], q), atol=1e-12)
        assert d.scene["control"] == {"rate": 100.0, "duration": 8.0}
        spheres = d.scene["obstacles"]
        assert len(spheres) == d.meta["n_spheres"] and 2 <= len(spheres) <= 5
        speeds = [float(np.linalg.norm(o["velocity"])) for o in spheres]
        assert all(0.1 - 1e-12 <= s <= 0.4 + 1e-12 for s in speeds)
        assert d.meta["max_speed"] == pytest.approx(max(speeds))
        assert d.meta["mean_speed"] == pytest.approx(np.mean(speeds))
        # Sampled over the run: the sphere's centre comes within rho1 of the segment
        # from the start to the goal, inside the crossing window [0.5, 0.6 * 8] s.
        times = np.linspace(0.5, 4.8, 861)
        crossing = 0
        for o in spheres:
            c, v = np.array(o["center"]), np.array(o["velocity"])
            gaps = [segment_distance(c + t * v, a, b, n=401) for t in times]
            crossing += min(gaps) < rho1
        assert crossing >= 1
        assert crossing == len(spheres)  # every sphere is aimed at the segment


def test_dynamic_control_keys_and_params() -> None:
    d = sample("dynamic", {"rate": 250.0, "duration": 4.0, "max_joint_velocity": 1.5}, n=1)[0]
    assert d.scene["control"] == {"rate": 250.0, "duration": 4.0, "max_joint_velocity": 1.5}
    scene = scene_from_dict(d.scene)
    assert scene.control.rate == 250.0 and scene.control.max_joint_velocity == 1.5
    assert scene.motion is not None
    fam = get_family("dynamic")
    for params, field in [
        ({"speed": [0.5, 0.1]}, "family_params.speed"),
        ({"speed": [-0.1, 0.1]}, "family_params.speed[0]"),
        ({"spheres": 0}, "family_params.spheres"),
        ({"duration": 0.5}, "family_params.duration"),
        ({"max_joint_velocity": 0.0}, "family_params.max_joint_velocity"),
        ({"crossing": [2.0, 1.0]}, "family_params.crossing"),
    ]:
        with pytest.raises(InputError) as e:
            fam.check(params)
        assert e.value.field == field


def test_dynamic_crossing_window_sets_when_spheres_cross() -> None:
    for d in sample("dynamic", {"crossing": [1.0, 1.0], "speed": [0.3, 0.3]}, n=4):
        name = d.meta["robot"]
        a = pinocchio_fk(name, EE[name], home(name))
        b = np.array(d.scene["goal"]["position"])
        for o in d.scene["obstacles"]:
            c1 = np.array(o["center"]) + np.array(o["velocity"])  # at t = 1 s
            assert segment_distance(c1, a, b) < 1e-3


# --------------------------------------------------------------------------------------
# hyper_redundant
# --------------------------------------------------------------------------------------


def chain_length(robot: dict) -> float:
    """Total length of a chain or planar robot table [m]."""
    return robot["links"] * robot["link_length"]


def test_hyper_links_within_bounds_with_fixed_reach_and_both_kinds() -> None:
    draws = sample("hyper_redundant", {"links": [10, 60], "reach": 1.5}, n=24)
    kinds = {d.meta["kind"] for d in draws}
    assert kinds == {"planar", "spatial"}
    links = [d.meta["n_links"] for d in draws]
    assert all(10 <= n <= 60 for n in links)
    assert len(set(links)) > 5
    for d in draws:
        r = d.scene["robot"]
        assert r["type"] == ("planar" if d.meta["kind"] == "planar" else "chain")
        assert r["links"] == d.meta["n_links"]
        assert chain_length(r) == pytest.approx(1.5, rel=1e-12)
        assert d.meta["n_obstacles"] == len(d.scene["obstacles"])
        if r["type"] == "chain":
            assert 0 < r["link_radius"] <= 0.2 * r["link_length"] + 1e-15  # a thin tube


def test_hyper_links_are_log_uniform() -> None:
    fam = get_family("hyper_redundant")
    p = fam.check({"kind": "planar", "links": [10, 1000]})
    links = [fam.draw(rng_for(11, i), p).meta["n_links"] for i in range(300)]
    # log-uniform over [10, 1000]: P(n < 100) = 1/2; uniform would give 0.09.
    below = sum(n < 100 for n in links)
    assert 120 <= below <= 180


def test_hyper_links_choices_take_precedence() -> None:
    draws = sample("hyper_redundant", {"links_choices": [12, 40], "links": [100, 200]}, n=12)
    assert {d.meta["n_links"] for d in draws} == {12, 40}
    with pytest.raises(InputError) as e:
        get_family("hyper_redundant").check({"links_choices": [10, 1]})
    assert e.value.field == "family_params.links_choices[1]"


def test_hyper_long_chains_are_accepted() -> None:
    # 200 links of 1 cm: with the default self-collision band (rho0 = 0.01 m) links i
    # and i + 2 of the straight start are already too close; the family shrinks it.
    for kind in ("planar", "spatial"):
        fam = get_family("hyper_redundant")
        d = fam.draw(rng_for(5), fam.check({"kind": kind, "links": 200}))
        assert d.meta["kind"] == kind and d.meta["n_links"] == 200
        scene = scene_from_dict(d.scene)
        assert scene.q0.shape == (200,)


def test_hyper_spatial_goal_is_the_tip_of_a_bent_chain() -> None:
    pytest.importorskip("pinocchio")
    fam = get_family("hyper_redundant")
    for i in range(6):
        d = fam.draw(rng_for(9, i), fam.check({"kind": "spatial", "links": [10, 30]}))
        scene = scene_from_dict(d.scene)
        goal = np.array(d.scene["goal"]["position"])
        reach = chain_length(d.scene["robot"])
        # Bent by less than pi in total: the tip is short of the reach, above the floor
        # and away from the straight start's tip.
        assert np.linalg.norm(goal) < reach
        assert goal[2] > 0.0
        assert np.linalg.norm(goal - np.array([0.0, 0.0, reach])) >= 0.2 * reach - 1e-9
        assert scene.problem.robot.nq == d.meta["n_links"]


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(["spatial_random", "hyper_redundant", "dynamic"]),
       seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10**6))
def test_any_seed_gives_a_plain_scene_the_loader_builds(name: str, seed: int, index: int) -> None:
    pytest.importorskip("pinocchio")
    fam = get_family(name)
    params = {"links": [2, 40]} if name == "hyper_redundant" else {}
    d = fam.draw(rng_for(seed, index), fam.check(params))
    assert is_plain(d.scene)
    scene_from_dict(d.scene)  # raises on a start in collision or a goal out of reach
