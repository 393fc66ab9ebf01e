"""The compiled spatial path: its forward kinematics against pinocchio, everything else
against the NumPy reference path (``NEWTONAPF_KERNELS=numpy``), and its fall-backs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import assert_close
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    OrientationAttraction,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.problem import Problem
from newtonapf.robots import load_robot
from newtonapf.solver import SolverSettings, solve
from newtonapf.solver.safety import step_is_safe
from test_kernels_planar import rebuild

PROFILES = ("paper", "paper_c1", "khatib", "paper_c2")


@pytest.fixture(scope="module")
def robots():
    """The three serial robots the kernels cover, with a bent start pose each."""
    return {
        "iiwa14": (load_robot("iiwa14"), np.array([0.3, 0.6, -0.2, -1.2, 0.4, 0.8, 0.1])),
        "panda": (load_robot("panda"), np.array([0.2, -0.3, 0.1, -2.0, 0.1, 1.8, 0.6])),
        "chain": (spatial_chain(12, joint_limit=2.5), np.full(12, 0.25)),
    }


def obstacles_near(robot, q, rng, kinds=("sphere", "capsule", "halfspace")):
    """Spheres and capsules 4-12 cm outside random capsules at q (and >= 4 cm from all),
    and a floor 10 cm below the arm."""
    st = robot.state(q)
    lo = float(min(st.seg_a[:, 2].min(), st.seg_b[:, 2].min()) - robot.radii.max())

    def place(make, m):
        kept = []
        for _ in range(200 * m):
            if len(kept) == m:
                break
            i = rng.integers(robot.n_links)
            p = st.seg_a[i] + rng.uniform() * (st.seg_b[i] - st.seg_a[i])
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            c = p + (robot.radii[i] + 0.03 + rng.uniform(0.04, 0.12)) * u
            cand = make(c)
            if cand.distances(st.seg_a, st.seg_b, robot.radii).min() > 0.07:
                kept.append(c)
        return np.array(kept)

    groups = []
    off = np.array([0.05, -0.04, 0.03])
    for kind in kinds:
        if kind == "sphere":
            c = place(lambda c: Spheres(c[None], 0.03), 6)
            groups.append(Spheres(c, np.full(len(c), 0.03)))
        elif kind == "capsule":
            a = place(lambda c: Capsules(c[None], c[None] + off, [0.02]), 3)
            groups.append(Capsules(a, a + off, np.full(len(a), 0.02)))
        else:
            groups.append(HalfSpaces([[0.0, 0.0, 1.0]], [lo - 0.1]))
    return groups


def make_problem(robot, q, rng, profile="paper_c1", kinds=("sphere", "capsule", "halfspace"),
                 limits=True, extra_goal=()):
    """A safe problem among obstacles near the arm, or None if the start is unsafe."""
    for _ in range(20):
        world = World(robot, obstacles_near(robot, q, rng, kinds))
        fields = [ObstacleRepulsion(Barrier(0.03, 0.13, 2e-3, profile)),
                  SelfCollisionRepulsion(Barrier(0.01, 0.05, 1e-3, profile))]
        if limits and robot.has_limits:
            fields.append(JointLimitRepulsion(Barrier(0.0, 0.3, 1e-3, profile),
                                              robot.lower, robot.upper))
        goal = robot.state(q).p_world_ee + np.array([0.2, 0.2, -0.1])
        p = Problem(robot, world, PositionAttraction(goal), fields, 0.03, 0.01,
                    goal_fields=tuple(extra_goal))
        if p.evaluate(q).clearance.safe:
            return p
    raise RuntimeError("no safe start")  # pragma: no cover


def twins(problem, monkeypatch):
    fast = rebuild(problem, monkeypatch, "numba")
    ref = rebuild(problem, monkeypatch, "numpy")
    assert fast._kernel is not None and ref._kernel is None
    return fast, ref


def compare(fast, ref, q):
    ef, er = fast.evaluate(q), ref.evaluate(q)
    assert ef.clearance.safe == er.clearance.safe
    # The issue's bar is 1e-9 relative: a barrier near its pole amplifies the distances'
    # last-bit differences (1e-13 m) into the value.
    assert ef.value == pytest.approx(er.value, rel=1e-9)
    for a, b in ((ef.clearance.pairs, er.clearance.pairs),
                 (ef.clearance.self_pairs, er.clearance.self_pairs),
                 (ef.clearance.joints, er.clearance.joints),
                 (ef.clearance.links, er.clearance.links)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(ef.state.p_world_ee, er.state.p_world_ee, atol=1e-13)
    if not er.clearance.safe:
        return 0
    mf, mr = fast.model(ef), ref.model(er)
    # The same potential as evaluate's, so the same 1e-9 bar (1e-12 failed once at 1.3e-12).
    assert mf.value == pytest.approx(mr.value, rel=1e-9)
    assert_close(mf.g, mr.g, 1e-10, 1e-15, "g")
    assert_close(mf.hessian, mr.hessian, 1e-9, 1e-15, "H")
    assert mf.rows.shape == mr.rows.shape
    assert mf.scale == pytest.approx(mr.scale, rel=1e-12)
    assert_close(fast.model(ef, False).g, mr.g, 1e-10, 1e-15, "g without H")
    return mr.rows.shape[0]


@pytest.mark.parametrize("name", ["iiwa14", "panda", "chain"])
def test_forward_kinematics_matches_pinocchio(name, robots):
    robot, q0 = robots[name]
    rng = np.random.default_rng(1)
    p = make_problem(robot, q0, rng, kinds=("halfspace",))
    kernel = p._kernel
    assert kernel is not None
    data = robot.model.createData()
    for _ in range(10):
        q = robot.random_configuration(rng)
        st = kernel.evaluate(q).state
        pin.forwardKinematics(robot.model, data, q)
        pin.computeJointJacobians(robot.model, data, q)
        for j in range(1, robot.model.njoints):
            np.testing.assert_allclose(st.T_world_joint[j], data.oMi[j].homogeneous,
                                       atol=1e-12)
            # The world axis is the angular part of the joint's own Jacobian column.
            jac = pin.getJointJacobian(robot.model, data, j, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(st.kernel_axes[j - 1], jac[3:, j - 1], atol=1e-12)
        oMf = pin.updateFramePlacement(robot.model, data, robot.ee_frame_id)
        np.testing.assert_allclose(st.p_world_ee, oMf.translation, atol=1e-12)
        np.testing.assert_allclose(st.R_world_ee, oMf.rotation, atol=1e-12)
        ref = robot.state(q)
        np.testing.assert_allclose(st.seg_a, ref.seg_a, atol=1e-12)
        np.testing.assert_allclose(st.seg_b, ref.seg_b, atol=1e-12)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name", ["iiwa14", "panda", "chain"])
def test_spatial_paths_agree_at_random_configurations(name, profile, robots, monkeypatch):
    robot, q0 = robots[name]
    rng = np.random.default_rng(hash((name, profile)) % 2**32)
    fast, ref = twins(make_problem(robot, q0, rng, profile), monkeypatch)
    rows, tried = 0, 0
    for _ in range(40):
        q = q0 + rng.normal(0.0, 0.05, q0.shape)
        if ref.evaluate(q).clearance.safe:
            rows = max(rows, compare(fast, ref, q))
            tried += 1
        if tried == 6:
            break
    assert tried >= 3
    assert rows > 3 + 3  # obstacle or self terms were active, not the goal alone
    if robot.has_limits:
        # Joints inside the limit field's band (rho1 = 0.3 rad), at both ends.
        q = q0.copy()
        q[1] = robot.upper[1] - 0.1
        q[3] = robot.lower[3] + 0.2
        er = ref.evaluate(q)
        if er.clearance.safe:
            compare(fast, ref, q)
            limit_field = next(f for f in ref.fields if isinstance(f, JointLimitRepulsion))
            terms = limit_field.terms(er.state, er.prox)
            assert terms is not None and terms.jac.shape[0] == 2


@pytest.mark.parametrize("step", ["paper", "safeguarded"])
@pytest.mark.parametrize("name", ["iiwa14", "chain"])
def test_spatial_runs_are_identical_on_both_paths(name, step, robots, monkeypatch):
    robot, q0 = robots[name]
    fast, ref = twins(make_problem(robot, q0, np.random.default_rng(5)), monkeypatch)
    # 20 iterations: the chain's run stalls at a stationary point at about 25, where
    # steps of 1e-8 rad are accepted or not on differences of rounding in u.
    s = SolverSettings(step=step, max_iterations=20)
    # The drawn goal may be out of the chain's reach: the paths are compared all the same.
    rf, rr = solve(fast, q0, s, check_goal=False), solve(ref, q0, s, check_goal=False)
    assert (rf.iterations, rf.reason, rf.safety_cuts) == (rr.iterations, rr.reason,
                                                          rr.safety_cuts)
    assert_close(rf.q, rr.q, 1e-9, 1e-12, "iterates")


@pytest.mark.parametrize("name", ["iiwa14", "chain"])
def test_spatial_step_check_verdicts_agree(name, robots, monkeypatch):
    robot, q0 = robots[name]
    rng = np.random.default_rng(9)
    fast, ref = twins(make_problem(robot, q0, rng), monkeypatch)
    ef, er = fast.evaluate(q0), ref.evaluate(q0)
    seen = set()
    for scale in (0.01, 0.1, 0.4, 1.0):
        for _ in range(4):
            dq = rng.normal(0.0, scale, q0.shape)
            okf, _, nf = step_is_safe(fast, ef, dq)
            okr, _, nr = step_is_safe(ref, er, dq)
            assert (okf, nf) == (okr, nr)
            seen.add(okf)
    assert seen == {True, False}


def test_spatial_rejects_sweeping_through_a_thin_capsule(monkeypatch):
    """A bare segment crossed by the chain's tip mid-step, clear at both ends."""
    robot = spatial_chain(3, link_length=0.3, link_radius=0.0)
    q0 = np.array([0.0, -0.8, 0.0])  # joints 1 and 3 pitch (about y), joint 2 yaws
    dq = np.array([0.0, 1.6, 0.0])
    mid = robot.state(q0 + 0.5 * dq)
    p = mid.seg_a[2] + 0.5 * (mid.seg_b[2] - mid.seg_a[2])
    rod = Capsules([p - [0.0, 0.2, 0.0]], [p + [0.0, 0.2, 0.0]], [0.0])
    world = World(robot, [rod], self_collision=False)
    field = ObstacleRepulsion(Barrier(0.01, 0.05, 1e-3))
    problem = Problem(robot, world, PositionAttraction(np.array([0.5, 0.0, 0.5])), [field],
                      0.01)
    fast, ref = twins(problem, monkeypatch)
    for pr in (fast, ref):
        assert pr.evaluate(q0).clearance.safe and pr.evaluate(q0 + dq).clearance.safe
        assert not pr.evaluate(q0 + 0.5 * dq, value=False).clearance.safe
        ok, end, _ = step_is_safe(pr, pr.evaluate(q0), dq)
        assert not ok and end is None


def test_unsupported_spatial_problems_fall_back(robots):
    robot, q0 = robots["iiwa14"]
    rng = np.random.default_rng(3)
    p = make_problem(robot, q0, rng, kinds=("sphere",))
    assert p._kernel is not None
    box = Boxes([[2.0, 2.0, 2.0]], [[0.1, 0.1, 0.1]])
    boxed = Problem(robot, World(robot, [*p.world.obstacles, box]), p.attraction,
                    p.fields[1:], p.rho0, p.self_rho0)
    assert boxed._kernel is not None  # boxes are compiled now (tests/test_kernels_convex.py)
    full = Problem(robot, p.world, p.attraction, p.fields[1:], p.rho0, p.self_rho0,
                   full_hessian=True, goal_fields=(OrientationAttraction(np.eye(3)),))
    assert full._kernel is None
    assert np.isfinite(full.evaluate(q0).value)


def test_orientation_goal_on_both_paths(robots, monkeypatch):
    """The orientation goal's value, g, H and scale, at goals far and near (log3 branches)."""
    robot, q0 = robots["iiwa14"]
    rng = np.random.default_rng(11)
    base = make_problem(robot, q0, rng, kinds=("sphere",))
    r_now = robot.state(q0).R_world_ee

    def rot(axis, angle):
        return pin.exp3(np.asarray(axis, float) / np.linalg.norm(axis) * angle)

    # Near 0, below pi/2, above pi/2 (the symmetric-part branch) and near pi.
    for angle in (1e-8, 0.7, 2.2, np.pi - 1e-3):
        goal = rot([0.3, -0.5, 0.8], angle).T @ r_now  # R_now R_goal^T = rot(angle)
        ori = OrientationAttraction(goal, k_ori=0.7)
        p = Problem(robot, base.world, base.attraction, base.fields[1:], base.rho0,
                    base.self_rho0, goal_fields=(ori,))
        fast, ref = twins(p, monkeypatch)
        for q in (q0, q0 + rng.normal(0.0, 0.02, q0.shape)):
            compare(fast, ref, q)
            assert fast.goal_error(fast.evaluate(q).state) == pytest.approx(
                ref.goal_error(ref.evaluate(q).state), rel=1e-12, abs=1e-14)
    s = SolverSettings(max_iterations=20)
    # The drawn goal may be out of the chain's reach: the paths are compared all the same.
    rf, rr = solve(fast, q0, s, check_goal=False), solve(ref, q0, s, check_goal=False)
    assert rf.iterations == rr.iterations
    assert_close(rf.q, rr.q, 1e-9, 1e-12, "iterates with an orientation goal")


def test_set_goal_is_seen_by_the_compiled_path(robots, monkeypatch):
    robot, q0 = robots["iiwa14"]
    base = make_problem(robot, q0, np.random.default_rng(14), kinds=("sphere",))
    p = Problem(robot, base.world, base.attraction, base.fields[1:], base.rho0,
                base.self_rho0, goal_fields=(OrientationAttraction(np.eye(3)),))
    fast, ref = twins(p, monkeypatch)
    before = fast.evaluate(q0).value
    p.set_goal(p.attraction.goal + np.array([0.05, -0.1, 0.02]),
               np.array([0.9, 0.1, -0.3, 0.2]))
    compare(fast, ref, q0)
    assert fast.evaluate(q0).value != pytest.approx(before)
