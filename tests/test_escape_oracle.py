"""The escape oracle (benchmarks/escape_oracle.py): sound, deterministic, and not blind.

Soundness is checked the way a sceptic would: every ``escapable`` motion is replayed and
judged here by coal on pinocchio's geometry placements (tests/escape_geometry.py), at
2 ms, and its limits by finite differences at 1 ms; none of that is the oracle's code.
The oracle's own pieces (distances, kinematics, motions, the integrator, the dense
check) are tested against brute force and against each other.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

pytest.importorskip("pinocchio")
pytest.importorskip("coal")

import escape_oracle as eo  # noqa: E402

from escape_geometry import CoalArm  # noqa: E402
from newtonapf.bench.families import get_family  # noqa: E402
from newtonapf.robots import HOME, load_robot, urdf_path  # noqa: E402

PANDA_ACC = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]


def scene(obstacles: list, robot: str = "panda", duration: float = 3.0, rate: float = 100.0,
          acc=PANDA_ACC, **control) -> dict:
    return {
        "robot": {"type": "urdf", "model": robot, "q0": "home"},
        "goal": {"position": [0.5, 0.0, 0.4]},
        "obstacles": obstacles,
        "control": {"rate": rate, "duration": duration, "hold": True,
                    "max_joint_acceleration": acc, **control},
    }


def aimed(robot: str, link: str, speed: float, radius: float, t_hit: float,
          direction: np.ndarray) -> dict:
    """A sphere whose centre passes the middle of capsule ``link`` at ``t_hit``."""
    r = load_robot(robot)
    st_ = r.state(np.array(HOME[robot]))
    i = r.link_names.index(link)
    p = 0.5 * (st_.seg_a[i] + st_.seg_b[i])
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    return {"type": "sphere", "radius": radius, "center": (p - u * speed * t_hit).tolist(),
            "velocity": (u * speed).tolist()}


@pytest.fixture(scope="module")
def coal_arms():
    return {n: CoalArm(n) for n in ("panda", "iiwa14")}


# --------------------------------------------------------------------------------------
# Distances and kinematics
# --------------------------------------------------------------------------------------


def _brute_segments(p1, q1, p2, q2, k=301):
    s = np.linspace(0, 1, k)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=2)))


coords = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coords, coords, coords).map(np.array)


@settings(max_examples=60, deadline=None)
@given(p1=point, q1=point, p2=point, q2=point, degenerate=st.sampled_from([0, 1, 2, 3]))
def test_segment_distance_is_the_brute_force_minimum(p1, q1, p2, q2, degenerate):
    if degenerate == 1:
        q1 = p1.copy()  # a point and a segment
    elif degenerate == 2:
        q2 = p2 + 0.7 * (q1 - p1)  # parallel
    elif degenerate == 3:
        q1, q2 = p1.copy(), p2.copy()  # two points
    got = float(eo.segment_segment_distance(p1, q1, p2, q2))
    brute = _brute_segments(p1, q1, p2, q2)
    assert got <= brute + 1e-12  # it is a minimum over the segments...
    # ...and the brute grid is within half a grid step of the true one on each side.
    step = 0.5 * (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / 300
    assert got >= brute - step - 1e-12


def test_point_segment_distance_against_brute_force_and_the_compiled_one():
    rng = np.random.default_rng(2)
    p, a, b = (rng.normal(size=(400, 3)) for _ in range(3))
    b[:20] = a[:20]  # points
    got = eo.point_segment_distance(p, a, b)
    s = np.linspace(0, 1, 4001)
    brute = np.linalg.norm(p[:, None] - (a[:, None] + s[None, :, None] * (b - a)[:, None]),
                           axis=2).min(axis=1)
    assert np.all(got <= brute + 1e-12) and np.all(got >= brute - 1e-3)
    compiled = np.array([eo._point_seg(p[k], a[k], b[k]) for k in range(50)])
    np.testing.assert_allclose(compiled, got[:50], atol=1e-13)
    pairs = [eo._seg_seg(a[k], b[k], p[k], a[k + 1]) for k in range(50)]
    np.testing.assert_allclose(pairs, eo.segment_segment_distance(a[:50], b[:50], p[:50],
                                                                   a[1:51]), atol=1e-13)


@pytest.mark.parametrize("name", ["panda", "iiwa14"])
def test_the_arm_is_newtonapfs_capsule_model_by_pinocchio(name):
    """Capsules, radii and self pairs are the controller's; FK three ways agree."""
    arm = eo.Arm(urdf_path(name), [tuple(p) for p in __import__(
        "newtonapf.robots", fromlist=["DEFAULT_ALLOWED"]).DEFAULT_ALLOWED[name]])
    robot = load_robot(name)
    np.testing.assert_allclose(arm.radius, robot.radii, atol=1e-12)
    assert {tuple(p) for p in arm.pairs} == {tuple(p) for p in robot.self_pairs}
    rng = np.random.default_rng(4)
    q = rng.uniform(arm.lower, arm.upper, size=(20, arm.nq))
    a_b, b_b = arm.segments_batch(q)
    for k in range(q.shape[0]):
        a, b = arm.segments(q[k])
        st_ = robot.state(q[k])
        np.testing.assert_allclose(a, st_.seg_a, atol=1e-12)
        np.testing.assert_allclose(b, st_.seg_b, atol=1e-12)
        np.testing.assert_allclose(a_b[k], a, atol=1e-12)
        np.testing.assert_allclose(b_b[k], b, atol=1e-12)


def test_reach_bounds_every_capsule_points_speed():
    """|p_dot| <= sum_j |qdot_j| reach[j, i] for points of capsule i, by finite differences."""
    arm = eo.Arm(urdf_path("panda"))
    rng = np.random.default_rng(5)
    for _ in range(30):
        q = rng.uniform(arm.lower, arm.upper)
        qd = rng.normal(size=arm.nq)
        h = 1e-7
        a0, b0 = arm.segments(q)
        a1, b1 = arm.segments(q + h * qd)
        for s in (0.0, 0.3, 1.0):
            speed = np.linalg.norm((a1 + s * (b1 - a1)) - (a0 + s * (b0 - a0)), axis=1) / h
            assert np.all(speed <= np.abs(qd) @ arm.reach + 1e-5)


def test_the_compiled_search_clearance_is_the_numpy_one():
    fam = get_family("dynamic_fast")
    d = fam.draw(np.random.default_rng(3), fam.check({}))
    o = eo.Oracle(d.scene)
    rng = np.random.default_rng(0)
    q = rng.uniform(o.arm.lower, o.arm.upper, (20, 12, o.arm.nq))
    ticks = np.arange(12) * 9
    c = o._clearance(q, ticks, np.ones(12, bool), np.ones(12, bool))
    a, b = o.arm.segments_batch(q.reshape(-1, o.arm.nq))
    a, b = a.reshape(20, 12, -1, 3), b.reshape(20, 12, -1, 3)
    cen = o.centers[ticks]
    dd = eo.point_segment_distance(cen[None, :, :, None], a[:, :, None], b[:, :, None])
    ref = (dd - o.arm.radius - o.sphere_radius[:, None]).min(axis=(2, 3)) - o.scene.rho0
    i, j = o.arm.pairs.T
    ds = eo.segment_segment_distance(a[:, :, i], b[:, :, i], a[:, :, j], b[:, :, j])
    ref = np.minimum(ref, (ds - o.arm.radius[i] - o.arm.radius[j]).min(axis=2)
                     - o.scene.self_rho0)
    near = ref < 0.02  # exact there; a lower bound of the truth elsewhere
    np.testing.assert_allclose(c[near], ref[near], atol=1e-12)
    assert np.all(c <= ref + 1e-12)


# --------------------------------------------------------------------------------------
# Motions and the integrator
# --------------------------------------------------------------------------------------


def test_motion_is_the_exact_integral_of_its_piecewise_linear_acceleration():
    rng = np.random.default_rng(6)
    accel = rng.uniform(-5, 5, size=(31, 3))
    accel[0] = 0.0
    m = eo.JointMotion(np.array([0.1, -0.2, 0.3]), 0.01, accel)
    t = rng.uniform(0.0, 0.3, size=200)
    h = 1e-6
    np.testing.assert_allclose((m.position(t + h) - m.position(t - h)) / (2 * h), m.velocity(t),
                               atol=1e-6)
    np.testing.assert_allclose((m.velocity(t + h) - m.velocity(t - h)) / (2 * h),
                               m.acceleration(t), atol=1e-4)
    np.testing.assert_allclose(m.position(np.array([0.0]))[0], m.q0)
    np.testing.assert_allclose(m.velocity(np.array([0.0]))[0], 0.0)
    dense = np.linspace(0, 0.3, 300001)
    v = np.abs(m.velocity(dense))
    k = np.minimum((dense / 0.01).astype(int), 29)
    peaks = m.peak_speed()
    assert np.all(v <= peaks[k, np.arange(3)[None].repeat(len(k), 0).T].T + 1e-12)
    np.testing.assert_allclose(np.maximum.reduceat(v, np.searchsorted(dense, np.arange(30) * 0.01)),
                               peaks, atol=1e-5)
    lo, hi = m.position_range()
    qd = m.position(dense)
    np.testing.assert_allclose(lo, qd.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(hi, qd.max(axis=0), atol=1e-9)
    back = eo.JointMotion.from_dict(m.to_dict())
    np.testing.assert_array_equal(back.accel, m.accel)


@pytest.mark.parametrize("jerk", [None, 400.0])
def test_rollouts_keep_every_limit_and_brake_to_rest(jerk):
    rng = np.random.default_rng(7)
    nq, h = 4, 0.01
    lim = eo.Limits(np.array([2.0, 1.0, 2.5, 1.5]), np.array([15.0, 7.5, 10.0, 20.0]),
                    None if jerk is None else np.full(nq, jerk),
                    np.full(nq, -0.6), np.full(nq, 0.6))  # close: the targets would pass them
    n = 64
    reach = 0.0
    targets = rng.uniform(-1, 1, size=(n, 4, nq)) * lim.velocity
    acc, pos, vel = eo.rollout(np.zeros((n, nq)), np.zeros((n, nq)), np.zeros((n, nq)),
                               targets, 10, 150, lim, h)
    for i in range(n):
        m = eo.JointMotion(np.zeros(nq), h, acc[i])
        assert np.all(m.peak_speed() <= lim.velocity * (1 + 1e-9))
        assert np.all(np.abs(m.accel) <= lim.acceleration * (1 + 1e-12))
        if jerk is not None:
            assert np.all(np.abs(np.diff(m.accel, axis=0)) <= jerk * h * (1 + 1e-9))
        lo, hi = m.position_range()
        assert np.all(lo >= lim.lower) and np.all(hi <= lim.upper)
        reach = max(reach, float(np.max(np.maximum(hi / lim.upper, lo / lim.lower))))
        np.testing.assert_allclose(m.vk[-1], 0.0, atol=1e-9)  # braked to rest
        np.testing.assert_allclose(m.qk, pos[i], atol=1e-9)
    assert reach > 0.9  # some joint came close to a limit: the cap was at work
    # It tracks its target: a lone full-speed target is reached and held.
    one = np.zeros((1, 4, nq))
    one[0, :, 0] = lim.velocity[0]
    free = eo.Limits(lim.velocity, lim.acceleration, lim.jerk, np.full(nq, -9.0),
                     np.full(nq, 9.0))
    acc, _, vel = eo.rollout(np.zeros((1, nq)), np.zeros((1, nq)), np.zeros((1, nq)), one, 10,
                             60, free, h)
    assert vel[0, 30, 0] == pytest.approx(lim.velocity[0], rel=1e-9)


# --------------------------------------------------------------------------------------
# The dense check
# --------------------------------------------------------------------------------------


def test_the_certificate_catches_a_pass_between_ticks():
    """A 60 m/s ball crosses the forearm between two ticks: samples alone miss it."""
    sc = scene([aimed("panda", "panda_link5_0", 60.0, 0.02, 0.505, [0, 1, 0])], duration=1.0)
    o = eo.Oracle(sc)
    still = eo.JointMotion(o.scene.q0, o.h, np.zeros((o.ticks + 1, 7)))
    c_obs, _ = o.checker.clearances(still, np.arange(o.ticks + 1) * o.h)
    assert c_obs.min() > 0.0  # every tick is clear...
    cert = o.checker.certify(still)
    assert not cert.ok and cert.reason == "sample" and cert.min_clearance < 0.0  # ...the run is not


def test_the_certificate_rejects_motions_outside_the_limits():
    o = eo.Oracle(scene([], duration=1.0))
    nq = 7
    accel = np.zeros((o.ticks + 1, nq))
    accel[1:21, 1] = 7.5  # joint 2 at its limit for 0.2 s ...
    accel[21:41, 1] = -7.5  # ... and braking
    ok = o.checker.certify(eo.JointMotion(o.scene.q0, o.h, accel))
    assert ok.ok, ok.reason
    fast = accel.copy()
    fast[1:41, 1] *= 1.01
    assert o.checker.certify(eo.JointMotion(o.scene.q0, o.h, fast)).reason == "acceleration"
    long = np.zeros((o.ticks + 1, nq))
    long[1:41, 0] = 15.0  # 4.2 rad/s after 0.3 s: over 2.175
    long[41:81, 0] = -15.0
    assert o.checker.certify(eo.JointMotion(o.scene.q0, o.h, long)).reason == "velocity"
    o2 = eo.Oracle(scene([], duration=2.0))
    limit = np.zeros((o2.ticks + 1, nq))
    limit[1:13, 5] = 20.0  # joint 6 (home pi/2, upper 3.75) to 2.4 rad/s, coasting 1 s
    limit[113:125, 5] = -20.0
    m = eo.JointMotion(o2.scene.q0, o2.h, limit)
    assert m.position(np.linspace(0, 2, 2001))[:, 5].max() > o2.arm.upper[5]
    cert = o2.checker.certify(m)
    assert cert.reason == "joint_limits" and cert.joint_margin < 0.0
    moving = np.zeros((o.ticks + 1, nq))
    moving[1:11, 6] = 5.0  # never brakes: not at rest when the motion ends early
    short = eo.JointMotion(o.scene.q0, o.h, moving[:50])
    assert o.checker.certify(short).reason == "not_at_rest"


def test_the_certificate_checks_self_collision(coal_arms):
    """Folding the wrist onto the forearm: coal sees the self pair enter; so does the check."""
    o = eo.Oracle(scene([], duration=2.0))
    accel = np.zeros((o.ticks + 1, 7))
    accel[1:13, 5] = -20.0  # joint 6 towards its lower limit at 2.4 rad/s...
    accel[60:72, 5] = 20.0  # ...braking 0.6 s later
    m = eo.JointMotion(o.scene.q0, o.h, accel)
    judged = min(coal_arms["panda"].self_gap(m.position(np.array([t]))[0])
                 for t in np.arange(0.0, 2.0, 0.01))
    assert judged < 0.01  # inside the self-collision rho0, by coal
    cert = o.checker.certify(m)
    assert not cert.ok and cert.reason == "sample"
    assert cert.min_self_clearance == pytest.approx(judged - 0.01, abs=1e-9)
    free = eo.Oracle({**scene([], duration=2.0), "field": {"self_collision": {"enabled": False}}})
    assert free.checker.certify(m).ok


# --------------------------------------------------------------------------------------
# Verdicts
# --------------------------------------------------------------------------------------


def _path_center(obstacle: dict, t: float) -> np.ndarray:
    if "path" in obstacle:
        p = np.array(obstacle["path"], float)
        tt = min(t, p[-1, 0])
        return np.array([np.interp(tt, p[:, 0], p[:, k]) for k in (1, 2, 3)])
    return np.asarray(obstacle["center"], float) + t * np.asarray(obstacle["velocity"], float)


def assert_sound(sc: dict, verdict: eo.Verdict, arm: CoalArm) -> None:
    """The motion, judged independently: clear of every pair, within every limit."""
    m = verdict.motion
    control = sc["control"]
    duration = control["duration"]
    robot = load_robot(sc["robot"]["model"])
    vmax = robot.velocity_limit
    amax = np.broadcast_to(np.asarray(control["max_joint_acceleration"], float), (7,))
    np.testing.assert_allclose(m.q0, HOME[sc["robot"]["model"]], atol=1e-12)
    dt = 1e-3
    t = np.arange(0.0, duration + dt / 2, dt)
    q = m.position(t)
    v_fd = np.diff(q, axis=0) / dt
    a_fd = np.diff(q, 2, axis=0) / dt**2
    assert np.all(np.abs(v_fd) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(a_fd) <= amax * (1 + 1e-3))
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    np.testing.assert_allclose(m.velocity(np.array([0.0, duration])), 0.0, atol=1e-9)
    rho0, self_rho0 = 0.03, 0.01
    for tk in np.arange(0.0, duration + 1e-9, 0.002):
        qk = m.position(np.array([tk]))[0]
        for o in sc["obstacles"]:
            assert arm.sphere_gap(qk, _path_center(o, tk), o["radius"]) > rho0, tk
    for tk in np.arange(0.0, duration + 1e-9, 0.02):
        assert arm.self_gap(m.position(np.array([tk]))[0]) > self_rho0


def test_a_slow_sphere_is_escapable_and_the_motion_is_sound(coal_arms):
    sc = scene([aimed("panda", "panda_link5_0", 0.2, 0.08, 1.2, [0.3, 1.0, -0.2])])
    v = eo.classify(sc, budget_s=60, seed=0)
    assert v.verdict == "escapable" and v.certificate.ok
    assert v.certificate.min_clearance > 0.0
    assert_sound(sc, v, coal_arms["panda"])


@pytest.mark.parametrize("index", [1, 6])
def test_escapable_motions_of_family_scenes_are_sound(coal_arms, index):
    fam = get_family("dynamic_fast")
    p = fam.check({"bands": [[1.0, 1.6]]})
    d = fam.draw(np.random.default_rng(np.random.SeedSequence([77, index, 0])), p)
    d.scene["control"]["duration"] = 3.0  # the spheres are gone by then: a shorter check
    v = eo.classify(d.scene, budget_s=60, seed=0)
    assert v.verdict == "escapable"
    assert_sound(d.scene, v, coal_arms[d.meta["robot"]])


def test_a_path_obstacle_is_followed(coal_arms):
    """A sphere on a waypoint path that comes at the elbow, turns and waits there."""
    r = load_robot("iiwa14")
    st_ = r.state(np.array(HOME["iiwa14"]))
    i = r.link_names.index("iiwa_link_4_0")
    elbow = 0.5 * (st_.seg_a[i] + st_.seg_b[i])
    path = [[0.0, *(elbow + [0.6, 0.0, 0.0])], [1.0, *(elbow + [0.05, 0.0, 0.0])],
            [2.5, *(elbow + [0.0, 0.0, 0.05])]]
    sc = scene([{"type": "sphere", "radius": 0.06, "path": path}], robot="iiwa14",
               acc=10.0)
    v = eo.classify(sc, budget_s=60, seed=0)
    assert v.verdict == "escapable"
    assert_sound(sc, v, coal_arms["iiwa14"])


def test_a_sphere_through_the_base_is_unknown():
    """No motion moves the base: a ball through it cannot be escaped."""
    sc = scene([{"type": "sphere", "radius": 0.1, "center": [0.8, 0.0, 0.08],
                 "velocity": [-0.8, 0.0, 0.0]}], duration=2.0)
    v = eo.classify(sc, budget_s=30, seed=0, max_rollouts=3000)
    assert v.verdict == "unknown" and v.motion is None
    assert v.best_clearance < 0.0


def test_a_crush_is_unknown():
    """Two big balls close on the hand from both sides faster than it can leave."""
    r = load_robot("panda")
    st_ = r.state(np.array(HOME["panda"]))
    hand = st_.seg_b[r.link_names.index("panda_hand_0")]
    sc = scene([
        {"type": "sphere", "radius": 0.3, "center": (hand + [0.45, 0, 0]).tolist(),
         "velocity": [-1.5, 0.0, 0.0]},
        {"type": "sphere", "radius": 0.3, "center": (hand - [0.45, 0, 0]).tolist(),
         "velocity": [1.5, 0.0, 0.0]},
    ], duration=1.5)
    v = eo.classify(sc, budget_s=30, seed=0, max_rollouts=3000)
    assert v.verdict == "unknown"


def test_same_seed_same_verdict_and_motion_another_seed_another_search():
    """Scene 10 of the suite is escaped by a random direction: the seed decides which."""
    from newtonapf.bench.draw import draw_scene
    from newtonapf.bench.suite import load_suite

    suite = load_suite(ROOT / "suites" / "dynamic_fast.toml")
    sc = draw_scene(suite.family, suite.params, suite.seed, 10).scene
    a, b, c = (eo.classify(sc, budget_s=300, seed=k) for k in (3, 3, 4))
    assert a.verdict == b.verdict == c.verdict == "escapable"
    assert a.how == b.how and a.rollouts == b.rollouts and "random direction" in a.how
    np.testing.assert_array_equal(a.motion.accel, b.motion.accel)
    assert a.how != c.how and not np.array_equal(a.motion.accel, c.motion.accel)


def test_a_start_inside_the_zone_is_unknown():
    sc = scene([aimed("panda", "panda_link5_0", 0.0, 0.05, 0.0, [1, 0, 0])], duration=1.0)
    v = eo.classify(sc, budget_s=30, seed=0, max_rollouts=2000)
    assert v.verdict == "unknown" and v.best_clearance < 0.0


def test_bad_scenes_name_the_key():
    with pytest.raises(eo.OracleInputError) as e:
        eo.classify(scene([{"type": "box", "center": [1, 0, 0], "size": [0.1] * 3}]))
    assert e.value.field == "obstacles[0].type"
    with pytest.raises(eo.OracleInputError) as e:
        eo.read_scene({"robot": {"type": "planar", "links": 3}})
    assert e.value.field == "robot.type"
    with pytest.raises(eo.OracleInputError) as e:
        eo.read_scene(scene([{"type": "sphere", "radius": 0.1, "loop": True,
                              "path": [[0, 1, 0, 0], [1, 0, 1, 0]]}]))
    assert e.value.field == "obstacles[0].path"


def test_verdicts_json_of_a_suite(tmp_path):
    """The command line writes one verdict per scene, the counts and the settings."""
    import json

    suite = tmp_path / "s.toml"
    suite.write_text((ROOT / "suites" / "dynamic_fast.toml").read_text()
                     .replace("count = 300", "count = 2"))
    out = tmp_path / "v.json"
    assert eo.main([str(suite), "--out", str(out), "--budget", "60"]) == 0
    doc = json.loads(out.read_text())
    assert [r["scene"] for r in doc["verdicts"]] == [0, 1]
    assert all(r["verdict"] in eo.VERDICTS for r in doc["verdicts"])
    assert sum(doc["counts"].values()) == 2 and doc["seed"] == 20261219
    assert not math.isnan(doc["wall_seconds"])
