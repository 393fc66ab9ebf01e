"""The ``dynamic_fast`` family: what it promises, checked on independent geometry.

Clearances by coal on pinocchio's geometry placements (tests/escape_geometry.py), at the
unmoved start configuration; times scanned on a grid with the proof that nothing was
missed between samples (a still arm's clearance to a sphere moving at speed v changes
at most at rate v).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from newtonapf.bench.families import get_family
from newtonapf.bench.families.dynamic_fast import ACCELERATION, BANDS
from newtonapf.errors import InputError
from newtonapf.robots import HOME
from newtonapf.scene.build import scene_from_dict
from newtonapf.scene.schema import FIELD_DEFAULTS

RHO0 = FIELD_DEFAULTS[0]
STEP = 0.01  # [s] scan of a sphere's clearance over time


def draws(n: int, params: dict | None = None, seed: int = 11) -> list:
    fam = get_family("dynamic_fast")
    p = fam.check(params or {})
    return [fam.draw(np.random.default_rng(np.random.SeedSequence([seed, i, 0])), p)
            for i in range(n)]


@pytest.fixture(scope="module")
def arms():
    pytest.importorskip("coal")
    from escape_geometry import CoalArm

    return {name: CoalArm(name) for name in ("panda", "iiwa14")}


@pytest.fixture(scope="module")
def sample():
    return draws(10)


def _entry(arm, obstacle: dict) -> tuple[float, float]:
    """(first time the sphere is inside rho0 of the unmoved arm, clearance at t = 0)."""
    from escape_geometry import sphere_center

    q0 = np.array(HOME[arm.name])
    speed = float(np.linalg.norm(obstacle["velocity"]))

    def gap(t: float) -> float:
        return arm.sphere_gap(q0, sphere_center(obstacle, t), obstacle["radius"]) - RHO0

    def first_inside(t0: float, g0: float, t1: float, g1: float) -> float | None:
        """First time in (t0, t1] inside rho0, given g0 > 0; None when proved clear."""
        if g1 <= 0.0 and t1 - t0 < 1e-9:
            return t1
        if g1 > 0.0 and g0 + g1 > speed * (t1 - t0):  # cannot dip between them
            return None
        tm = 0.5 * (t0 + t1)
        gm = gap(tm)
        if gm <= 0.0:
            return first_inside(t0, g0, tm, gm)
        return first_inside(t0, g0, tm, gm) or first_inside(tm, gm, t1, g1)

    start = g_prev = gap(0.0)
    assert start > 0.0
    t_prev = 0.0
    for t in np.arange(STEP, 3.0, STEP):
        g = gap(t)
        hit = first_inside(t_prev, g_prev, t, g)
        if hit is not None:
            return hit, start
        g_prev, t_prev = g, t
    return math.inf, start


def test_spheres_in_one_band_aimed_at_moving_links_entering_in_the_window(arms, sample):
    bands = set()
    for d in sample:
        name = d.meta["robot"]
        arm = arms[name]
        lo, hi = d.meta["band_lo"], d.meta["band_hi"]
        assert [lo, hi] == BANDS[d.meta["band"]]
        bands.add(d.meta["band"])
        obstacles = d.scene["obstacles"]
        assert 1 <= len(obstacles) == d.meta["n_spheres"] <= 3
        aims = d.meta["aims"].split(",")
        robot_joint = {g.name: g.parentJoint for g in arm.gmodel.geometryObjects}
        for o, aim in zip(obstacles, aims, strict=True):
            assert 0.05 <= o["radius"] <= 0.12
            speed = float(np.linalg.norm(o["velocity"]))
            assert lo <= speed <= hi
            assert robot_joint[aim] >= 3  # from the upper arm to the hand
            t_in, start_gap = _entry(arm, o)
            assert start_gap > 0.0  # starts clear
            assert o["center"][2] >= 0.0
            # Arrives (enters the unmoved arm's rho0) 0.5-1.5 s into the run.
            assert 0.5 - 1e-6 <= t_in <= 1.5 + 1e-6
    assert len(bands) >= 2


def test_closest_approach_of_the_unmoved_arm_is_inside_the_forbidden_zone(arms, sample):
    """Each path passes through its aimed link: closest approach below radii + rho0."""
    from escape_geometry import sphere_center

    for d in sample:
        arm = arms[d.meta["robot"]]
        q0 = np.array(HOME[d.meta["robot"]])
        for o in d.scene["obstacles"]:
            ts = np.linspace(0.0, 6.0, 601)
            worst = min(arm.sphere_gap(q0, sphere_center(o, t), o["radius"]) for t in ts)
            assert worst < RHO0


def test_scene_tables_have_the_issue_control_and_pose_goals(sample):
    pin = pytest.importorskip("pinocchio")
    from newtonapf.fields.orientation import quaternion_to_matrix
    from newtonapf.robots import DEFAULT_EE, urdf_path

    robots = set()
    for d in sample:
        name = d.meta["robot"]
        robots.add(name)
        c = d.scene["control"]
        assert c == {"rate": 100.0, "duration": 6.0, "hold": True,
                     "max_joint_acceleration": ACCELERATION[name]}
        goal = d.scene["goal"]
        model = pin.buildModelFromUrdf(urdf_path(name))
        data = model.createData()
        q = np.array([d.meta[f"goal_q{k}"] for k in range(1, 8)])
        pin.forwardKinematics(model, data, q)
        m = pin.updateFramePlacement(model, data, model.getFrameId(DEFAULT_EE[name]))
        np.testing.assert_allclose(goal["position"], m.translation, atol=1e-12)
        if name == "panda":
            np.testing.assert_allclose(quaternion_to_matrix(goal["orientation"]), m.rotation,
                                       atol=1e-12)
        else:
            assert "orientation" not in goal
        scene_from_dict(d.scene)  # the loader accepts it
    assert robots == {"panda", "iiwa14"}
    assert ACCELERATION["panda"] == [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    assert ACCELERATION["iiwa14"] == [10.0] * 7


def test_the_lines_miss_the_base_and_shoulder(sample):
    """No sphere's line crosses the zone of a capsule on joints 0-2 (brute-force line)."""
    from newtonapf.bench.families.spatial import robot_model

    for d in sample:
        robot = robot_model(d.meta["robot"])
        st = robot.state(np.array(HOME[d.meta["robot"]]))
        fixed = np.flatnonzero(robot.link_joint < 3)
        for o in d.scene["obstacles"]:
            c0, v = np.asarray(o["center"]), np.asarray(o["velocity"])
            u = v / np.linalg.norm(v)
            pts = c0[None] + np.linspace(-3.0, 6.0, 9001)[:, None] * u[None]
            for i in fixed:
                a, b = st.seg_a[i], st.seg_b[i]
                s = np.clip((pts - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0, 1)
                d_axis = np.linalg.norm(pts - a - s[:, None] * (b - a), axis=1)
                assert d_axis.min() > robot.radii[i] + o["radius"] + RHO0 - 1e-3


def test_bands_are_drawn_equally_often():
    counts = np.bincount([d.meta["band"] for d in draws(60, seed=5)], minlength=3)
    assert counts.min() >= 10  # 20 each expected; binomial(60, 1/3) >= 10 with p > 0.999


def test_bad_params_name_their_key():
    fam = get_family("dynamic_fast")
    for params, key in [
        ({"bands": [[0.5, 0.2]]}, "family_params.bands[0]"),
        ({"bands": []}, "family_params.bands"),
        ({"arrival": [0.5, 7.0]}, "family_params.arrival"),
        ({"aim_joints": [0, 2]}, "family_params.aim_joints[0]"),
        ({"pose_goals": ["ur5"]}, "family_params.pose_goals[0]"),
        ({"hold": "yes"}, "family_params.hold"),
    ]:
        with pytest.raises(InputError) as e:
            fam.check(params)
        assert e.value.field == key, params


def test_pose_goals_and_acceleration_limits_can_be_switched_off():
    d = draws(4, {"pose_goals": [], "acceleration_limits": False})
    for x in d:
        assert "orientation" not in x.scene["goal"]
        assert "max_joint_acceleration" not in x.scene["control"]
