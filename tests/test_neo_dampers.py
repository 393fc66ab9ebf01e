"""NEO's collision dampers against finite differences of the distance, and the harness.

The damper tests need roboticstoolbox (the ``compare`` environment,
``.venv-compare``); the main suite skips them. The scene-parsing tests of
``benchmarks/compare_neo.py`` run everywhere.

A damper row ``r`` for a link shape at distance ``d`` from an obstacle is meant to give
the distance rate: ``d_dot = -r . qdot + n . v_obstacle``. So ``-r`` must be the gradient
of ``d(q)``, which is measured here by central differences of coal's distance between
the very shape and the obstacle, with the arm's transforms updated at each q.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from newtonapf.errors import InputError, UnknownNameError

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import compare_neo  # noqa: E402
import neo_baseline as nb  # noqa: E402

SCENE = ROOT / "src" / "newtonapf" / "scenes" / "panda_crossing.toml"
H = 1e-6  # [rad] central-difference step


def _rtb():
    rtb = pytest.importorskip("roboticstoolbox")
    pytest.importorskip("qpsolvers")
    pytest.importorskip("quadprog")
    sm = pytest.importorskip("spatialmath")
    sg = pytest.importorskip("spatialgeometry")
    warnings.filterwarnings("ignore", module="roboticstoolbox")
    return rtb, sm, sg


@pytest.fixture(scope="module")
def ctrl():
    _rtb()
    return nb.NeoController("corrected", np.eye(4), np.full(7, 2.0))


def _cases(ctrl, n_configs: int, seed: int):
    """(q, obstacle) pairs: a sphere 0.12-0.28 m from a random link on NEO's path."""
    _, sm, sg = _rtb()
    panda = ctrl.panda
    links, _, _ = panda.get_path(start=ctrl.start, end=ctrl.end)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_configs):
        q = rng.uniform(panda.qlim[0], panda.qlim[1])
        link = links[rng.integers(len(links))]
        p = np.asarray(panda.fkine(q, end=link).A)[:3, 3]
        u = rng.normal(size=3)
        center = p + u / np.linalg.norm(u) * rng.uniform(0.12, 0.28)
        out.append((q, sg.Sphere(radius=0.05, pose=sm.SE3(*center))))
    return out


def _distance(ctrl, shape, obstacle, q) -> float:
    ctrl.update_transforms(q)
    return float(shape.closest_point(obstacle, math.inf)[0])


def _fd_gradient(ctrl, shape, obstacle, q) -> np.ndarray:
    g = np.zeros(7)
    for j in range(7):
        e = np.zeros(7)
        e[j] = H
        g[j] = (_distance(ctrl, shape, obstacle, q + e)
                - _distance(ctrl, shape, obstacle, q - e)) / (2 * H)
    ctrl.update_transforms(q)
    return g


def _row_errors(ctrl, variant: str, n_configs: int = 12, seed: int = 3):
    """Relative gradient errors and sign disagreements of every damper row."""
    panda = ctrl.panda
    rng = np.random.default_rng(seed + 100)
    rel, wrong_sign = [], []
    for q, obs in _cases(ctrl, n_configs, seed):
        ctrl.update_transforms(q)
        pairs = nb.damper_pairs(panda, obs, nb.COLLISION_DI, ctrl.start, ctrl.end)
        if variant == "as_shipped":
            obs.v = np.zeros(6)
            a, _ = panda.link_collision_damper(obs, q, nb.COLLISION_DI, nb.COLLISION_DS,
                                               nb.COLLISION_XI, start=ctrl.start, end=ctrl.end)
            rows = [] if a is None else list(np.atleast_2d(a))
            shapes = [p[1] for p in pairs]
        else:
            got = nb.corrected_damper(panda, obs, q, np.zeros(3), start=ctrl.start, end=ctrl.end)
            rows, shapes = [r.row for r in got], [r.shape for r in got]
        assert len(rows) == len(shapes)
        for row, shape in zip(rows, shapes, strict=True):
            g = _fd_gradient(ctrl, shape, obs, q)
            if np.linalg.norm(g) < 1e-3:  # a shape the joints barely move
                continue
            rel.append(np.linalg.norm(row + g) / np.linalg.norm(g))
            dq = rng.normal(size=7)
            wrong_sign.append(np.sign(row @ dq) != np.sign(-g @ dq))
    return np.array(rel), np.array(wrong_sign)


def test_corrected_rows_are_minus_the_distance_gradient(ctrl):
    rel, wrong = _row_errors(ctrl, "corrected")
    assert rel.size >= 50
    # Measured: median 1.7e-10, max 1.6e-9 over 189 rows (coal's sphere/cylinder distances
    # are exact; the error is the central difference's).
    assert np.median(rel) < 1e-4
    assert rel.max() < 1e-3
    assert not wrong.any()


def test_shipped_rows_are_not_the_distance_gradient(ctrl):
    rel, wrong = _row_errors(ctrl, "as_shipped")
    assert rel.size >= 50
    # Measured (roboticstoolbox 1.5.0, these seeds, 189 rows): median relative error 1.35,
    # max 5.2, and the predicted rate has the wrong sign for 47 % of the rows along random
    # joint velocities. rtb's row is n . jacobe(q, end=link, tool=shape.T): the velocity
    # of the shape's origin in the shape's own frame, dotted with a world-frame normal.
    assert np.median(rel) > 0.3
    assert wrong.mean() > 0.2


def test_corrected_bound_carries_the_obstacle_velocity(ctrl):
    """``-row . qdot + (b - xi (d - ds) / (di - ds))`` is d_dot with both moving."""
    _, sm, _ = _rtb()
    panda = ctrl.panda
    rng = np.random.default_rng(7)
    checked = 0
    for q, obs in _cases(ctrl, 6, seed=11):
        qdot = rng.normal(size=7)
        v = rng.normal(size=3)
        c0 = np.asarray(obs.T)[:3, 3].copy()
        ctrl.update_transforms(q)
        rows = nb.corrected_damper(panda, obs, q, v, start=ctrl.start, end=ctrl.end)
        for r in rows:
            d = []
            for s in (H, -H):  # both move for time s
                obs.T = sm.SE3(*(c0 + s * v)).A
                d.append(_distance(ctrl, r.shape, obs, q + s * qdot))
            fd = (d[0] - d[1]) / (2 * H)
            obs.T = sm.SE3(*c0).A
            damper = nb.COLLISION_XI * (r.distance - nb.COLLISION_DS) / (
                nb.COLLISION_DI - nb.COLLISION_DS)
            pred = -r.row @ qdot + (r.b - damper)
            assert pred == pytest.approx(fd, rel=1e-4, abs=1e-6)
            checked += 1
        ctrl.update_transforms(q)
    assert checked >= 10


def test_vobs_row_is_the_distance_rate_and_the_static_row_misses_it(ctrl):
    """Both suite variants' rows through the controller's own wiring (collision_rows).

    ``corrected`` (with v_obs): ``n . (J qdot - v_obs) >= -xi (d - ds) / (di - ds)`` with
    n from the obstacle to the link, so ``-row . qdot + (b - damper)`` is the central
    difference of the distance with arm and obstacle both moving. ``corrected_static``:
    the same rows, the bound without ``n . v_obs``; its prediction is the rate with the
    obstacle still, and misses the moving one's by exactly ``n . v_obs``.
    """
    _, sm, _ = _rtb()
    with_v = nb.NeoController("corrected", np.eye(4), np.full(7, 2.0))
    static = nb.NeoController("corrected_static", np.eye(4), np.full(7, 2.0))
    rng = np.random.default_rng(19)
    checked = 0
    for q, obs in _cases(ctrl, 6, seed=23):
        qdot, v = rng.normal(size=7), rng.normal(size=3)
        c0 = np.asarray(obs.T)[:3, 3].copy()
        for c in (with_v, static):
            c.update_transforms(q)
        a_v, b_v = with_v.collision_rows(q, [obs], [v])
        a_s, b_s = static.collision_rows(q, [obs], [v])
        np.testing.assert_allclose(a_s, a_v, atol=1e-12)
        ctrl.update_transforms(q)
        rows = nb.corrected_damper(ctrl.panda, obs, q, np.zeros(3), start=ctrl.start,
                                   end=ctrl.end)
        assert len(rows) == a_v.shape[0]
        for k, r in enumerate(rows):
            damper = nb.COLLISION_XI * (r.distance - nb.COLLISION_DS) / (
                nb.COLLISION_DI - nb.COLLISION_DS)
            d_moving, d_still = [], []
            for s in (H, -H):
                obs.T = sm.SE3(*(c0 + s * v)).A
                d_moving.append(_distance(ctrl, r.shape, obs, q + s * qdot))
                obs.T = sm.SE3(*c0).A
                d_still.append(_distance(ctrl, r.shape, obs, q + s * qdot))
            fd_moving = (d_moving[0] - d_moving[1]) / (2 * H)
            fd_still = (d_still[0] - d_still[1]) / (2 * H)
            assert -a_v[k] @ qdot + (b_v[k] - damper) == pytest.approx(fd_moving, rel=1e-4,
                                                                        abs=1e-6)
            assert -a_s[k] @ qdot + (b_s[k] - damper) == pytest.approx(fd_still, rel=1e-4,
                                                                        abs=1e-6)
            n_dot_v = b_v[k] - b_s[k]
            assert abs(n_dot_v) > 1e-3  # the obstacle moves along the normal: they differ
            assert fd_moving - fd_still == pytest.approx(n_dot_v, rel=1e-4, abs=1e-6)
            checked += 1
        ctrl.update_transforms(q)
    assert checked >= 8


def test_rtb_end_effector_is_newtonapf_tcp():
    _rtb()
    assert nb.ee_transform_error(n=5, seed=1) < 1e-9


def test_corrected_neo_keeps_its_stopping_distance_from_a_static_sphere():
    """A sphere on the straight way to the goal: the damper holds d >= ds (0.05 m)."""
    _rtb()
    spec = compare_neo.read_spec(SCENE)
    sphere = nb.MovingSphere(np.array([0.55, -0.1, 0.22]), 0.05)
    sc = nb.Scenario(spec.q0, spec.T_world_goal, (sphere,), rate=100.0, duration=2.0,
                     max_joint_velocity=spec.max_joint_velocity)
    run = nb.run_neo(sc, "corrected")
    assert run.no_command_ticks == 0
    assert run.min_distance_rtb > nb.COLLISION_DS - 0.005
    # The sphere is in the way: without it the arm passes through its centre region.
    free = nb.run_neo(nb.Scenario(spec.q0, spec.T_world_goal, (), rate=100.0, duration=2.0,
                                  max_joint_velocity=spec.max_joint_velocity), "corrected")
    obstacles = nb.make_spheres((sphere,))
    free_ctrl = nb.NeoController("corrected", spec.T_world_goal, spec.max_joint_velocity)
    closest = math.inf
    for qk in free.q:
        free_ctrl.update_transforms(qk)
        closest = min(closest, nb.rtb_min_distance(free_ctrl.panda, obstacles))
    assert closest < nb.COLLISION_DS


# --------------------------------------------------------------------------------------
# The harness's scene parsing (no roboticstoolbox needed).
# --------------------------------------------------------------------------------------


def test_panda_crossing_is_neo_example():
    spec = compare_neo.read_spec(SCENE)
    # examples/neo.py: start at rtb's qr, spheres of 5 cm at -0.2 m/s in y.
    np.testing.assert_allclose(spec.q0, [0, -0.3, 0, -2.2, 0, 2.0, math.pi / 4], atol=1e-12)
    assert [s.radius for s in spec.spheres] == [0.05, 0.05]
    np.testing.assert_allclose(spec.spheres[0].center_at(1.5), [0.52, 0.1, 0.3], atol=1e-12)
    np.testing.assert_allclose(spec.spheres[1].center_at(2.0), [0.1, -0.05, 0.65], atol=1e-12)
    np.testing.assert_allclose(spec.spheres[1].velocity_at(3.0), [0, -0.2, 0])
    # Goal: (0.6, -0.2, 0.0) with the hand's orientation at qr, Rx(pi) Ry(0.1).
    np.testing.assert_allclose(spec.T_world_goal[:3, 3], [0.6, -0.2, 0.0])
    c, s = math.cos(0.1), math.sin(0.1)
    r_expected = np.diag([1.0, -1.0, -1.0]) @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    np.testing.assert_allclose(spec.T_world_goal[:3, :3], r_expected, atol=1e-9)
    np.testing.assert_allclose(spec.max_joint_velocity, [2.175] * 4 + [2.61] * 3)
    assert spec.duration == 20.0 and not spec.hold


def test_goal_orientation_matches_rtb_fkine_at_qr():
    rtb, _, _ = _rtb()
    spec = compare_neo.read_spec(SCENE)
    panda = rtb.models.Panda()
    np.testing.assert_allclose(spec.T_world_goal[:3, :3], panda.fkine(panda.qr).R, atol=1e-9)


def test_path_motion_interpolates_holds_and_loops():
    path = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [3.0, 1.0, 2.0, 0.0]])
    s = nb.MovingSphere(path[0, 1:], 0.1, path=path)
    np.testing.assert_allclose(s.center_at(0.5), [0.5, 0, 0])
    np.testing.assert_allclose(s.center_at(2.0), [1.0, 1.0, 0])
    np.testing.assert_allclose(s.center_at(9.0), [1.0, 2.0, 0])  # held
    np.testing.assert_allclose(s.velocity_at(0.5), [1, 0, 0])
    np.testing.assert_allclose(s.velocity_at(2.0), [0, 1, 0])
    np.testing.assert_allclose(s.velocity_at(9.0), [0, 0, 0])
    loop = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 0.0, 0.0], [2.0, 0.0, 0.0, 0.0]])
    sl = nb.MovingSphere(loop[0, 1:], 0.1, path=loop, loop=True)
    np.testing.assert_allclose(sl.center_at(2.5), [1.0, 0, 0])
    np.testing.assert_allclose(sl.velocity_at(3.5), [-2, 0, 0])


def _scene(**obstacle):
    return {
        "robot": {"type": "urdf", "model": "panda"},
        "goal": {"position": [0.5, 0.0, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0]},
        "obstacles": [{"type": "sphere", "radius": 0.05, **obstacle}],
    }


@pytest.mark.parametrize(
    ("obstacle", "key"),
    [
        ({"center": [0.5, 0, 0.5], "velocity": [0, 1, 0],
          "path": [[0, 0.5, 0, 0.5], [1, 0.5, 1, 0.5]]}, "obstacles[0]"),
        ({"path": [[0, 0.5, 0, 0.5], [1, 0.5, 1, 0.5]], "loop": True}, "obstacles[0].path"),
        ({"path": [[0.5, 0.5, 0, 0.5], [1, 0.5, 1, 0.5]]}, "obstacles[0].path[0]"),
        ({"path": [[0, 0.5, 0, 0.5], [0, 0.5, 1, 0.5]]}, "obstacles[0].path"),
        ({"center": [0.5, 0, 0.5], "velocity": [0, 1]}, "obstacles[0].velocity"),
        ({"type": "box", "center": [0.5, 0, 0.5]}, "obstacles[0].type"),
        ({"center": [0.5, 0, 0.5], "loop": True}, "obstacles[0].loop"),
    ],
)
def test_bad_motion_keys_name_the_key(obstacle, key):
    with pytest.raises(InputError) as e:
        compare_neo.spec_from_dict(_scene(**obstacle), Path("x.toml"))
    assert e.value.field == key


def test_a_pose_goal_is_required_and_control_keys_are_checked():
    d = _scene(center=[0.5, 0, 0.5])
    del d["goal"]["orientation"]
    with pytest.raises(InputError) as e:
        compare_neo.spec_from_dict(d, Path("x.toml"))
    assert e.value.field == "goal.orientation"
    d = _scene(center=[0.5, 0, 0.5])
    d["control"] = {"rate": 100, "speed": 1.0}
    with pytest.raises(UnknownNameError) as e2:
        compare_neo.spec_from_dict(d, Path("x.toml"))
    assert e2.value.field == "control.speed"
    d["control"] = {"max_joint_velocity": 1.5, "max_joint_acceleration": [5.0] * 7,
                    "hold": True}
    spec = compare_neo.spec_from_dict(d, Path("x.toml"))
    np.testing.assert_allclose(spec.max_joint_velocity, np.full(7, 1.5))
    np.testing.assert_allclose(spec.max_joint_acceleration, np.full(7, 5.0))
    assert spec.hold


def test_capsule_judge_is_the_smallest_surface_distance_at_each_tick():
    pytest.importorskip("pinocchio")
    from newtonapf.robots import load_robot

    spec = compare_neo.read_spec(SCENE)
    robot = load_robot("panda")
    rng = np.random.default_rng(5)
    t = np.array([0.0, 1.0, 1.9, 2.5])
    q = spec.q0 + rng.normal(scale=0.2, size=(t.size, 7))
    expected = math.inf
    for tk, qk in zip(t, q, strict=True):
        st = robot.state(qk)
        a, b = np.asarray(st.seg_a), np.asarray(st.seg_b)
        for sphere in spec.spheres:
            c = sphere.center_at(tk)
            ab = b - a
            s = np.clip(np.einsum("ld,ld->l", c - a, ab)
                        / np.maximum(np.einsum("ld,ld->l", ab, ab), 1e-300), 0.0, 1.0)
            axis = np.linalg.norm(c - a - s[:, None] * ab, axis=1)
            expected = min(expected, float(np.min(axis - robot.radii - sphere.radius)))
    got = compare_neo.judge_capsules(spec, t, q)
    assert got == pytest.approx(expected, abs=1e-9)
    # At the start pose the spheres pass through the arm's plane: the judge sees it.
    frozen = compare_neo.judge_capsules(spec, np.linspace(0, 4, 81), np.tile(spec.q0, (81, 1)))
    assert frozen < 0.0


# --------------------------------------------------------------------------------------
# Suite mode: NEO's rows judged as the controller's are.
# --------------------------------------------------------------------------------------


def _suite_scene(duration: float = 3.0) -> dict:
    """A dynamic_fast scene (Panda, pose goal, acceleration limits), shortened."""
    from newtonapf.bench.families import get_family

    fam = get_family("dynamic_fast")
    p = fam.check({"robots": ["panda"], "bands": [[1.0, 1.6]]})
    d = fam.draw(np.random.default_rng(np.random.SeedSequence([5, 0, 0])), p)
    d.scene["control"]["duration"] = duration
    return d.scene


def test_the_suite_judge_is_the_controllers_measure_checked_by_coal():
    pytest.importorskip("coal")
    from escape_geometry import CoalArm
    from newtonapf.robots import HOME

    table = _suite_scene()
    q0 = np.array(HOME["panda"])
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    q = np.tile(q0, (t.size, 1))
    lower, minimum, spheres, sphere_minimum = compare_neo.judge_scene(table, t, q)
    arm = CoalArm("panda")
    own = arm.self_gap(q0) - 0.01
    exact = np.array([min(min(arm.sphere_gap(q0, np.asarray(o["center"]) + tk * np.asarray(
        o["velocity"]), o["radius"]) for o in table["obstacles"]) - 0.03, own) for tk in t])
    assert exact.min() < 0.0  # the still arm is hit: the judge must see it
    assert minimum == pytest.approx(exact.min(), abs=1e-9)
    assert np.all(lower <= exact + 1e-9)  # lower bounds...
    close = exact < 0.005
    np.testing.assert_allclose(lower[close], exact[close], atol=1e-9)  # ...exact in contact
    assert np.count_nonzero(lower <= 0.0) == np.count_nonzero(exact <= 0.0)
    assert sphere_minimum == pytest.approx(exact.min(), abs=1e-9)  # the spheres' pass
    assert np.all(spheres >= lower)
    assert np.max(lower) <= own + 1e-9  # the still arm's self pairs bound every tick


def test_a_suite_row_has_the_bench_columns():
    _rtb()
    table = _suite_scene(duration=0.3)
    row = compare_neo.neo_suite_row(({"id": "s000000-neo-corrected", "scene": 0,
                                      "scene.band": 2}, table, "corrected", 1))
    assert row["status"] == "ok", row["error"]
    assert row["label"] == "NEO corrected + v_obs" and row["variant"] == 1
    assert row["ticks"] == 30 and row["scene.band"] == 2
    for key in ("violations", "min_clearance", "final_error", "final_orientation_error",
                "infeasible_ticks", "time_to_goal", "success", "sphere_violations",
                "min_sphere_clearance"):
        assert key in row
    assert row["violations"] >= 0 and row["infeasible_ticks"] >= 0
