"""Behaviour of the search directions, seen only through the public API.

These tests are a safety net for a rewrite of the solver's internals: they read what a
run did from :class:`PlanResult` (the recorded ``q``) and recompute what it should have
done from ``Problem.evaluate`` and ``Problem.model`` at each recorded iterate. Nothing
here touches the step objects themselves.

- Momentum follows ``v <- beta v + s``, differs from gradient descent, and at beta = 0 is
  gradient descent, under both step policies. ``s`` is, today:
  ``paper``: the unit descent direction, ``dq = alpha v``;
  ``safeguarded``: ``-g``, and ``v`` the previous accepted step, then capped at
  ``max_step`` per joint and halved.
  Under the safeguarded policy momentum's trial step is ``beta v + s`` with s gradient
  descent's own trial step, so beta = 0 is gradient descent exactly; a momentum step
  that points uphill is retried along s alone instead of ending the run.
- Under ``paper`` every Newton and gradient step has length exactly alpha, or
  ``alpha 2^-k`` when the continuous check cut it k times.
- The first paper-step Newton step is ``-alpha unit((H + lambda I)^-1 g)``, with g from
  an independent finite-difference gradient of an independently written potential.
- ``Model.scale`` is the trace of the goal fields' joint-space Hessian alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import fk_joints, point_segment_distance
from newtonapf import PlanResult, Problem, SolverSettings, solve
from newtonapf.fields import Barrier, ObstacleRepulsion, OrientationAttraction, PositionAttraction
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics import PlanarChain
from newtonapf.scene import load_scene, read_toml, scene_from_dict

SCENES = Path(__file__).resolve().parents[1] / "scenes"

# --------------------------------------------------------------------------------------
# A small planar problem: 5 links of 0.2 m, no joint limits (so no clamp ever clips a
# step), one point obstacle whose repulsion is active along the way (so g is not the
# attraction's alone), far enough that no step needs a safety cut.
# --------------------------------------------------------------------------------------

Q0 = np.array([1.2, 0.3, -0.2, 0.4, 0.1])
"""(5,) bent start [rad]."""


def momentum_problem() -> Problem:
    """5-link chain, goal (0.35, 0.55) m, one point obstacle active near the arm."""
    robot = PlanarChain(0.2, n_links=5)
    world = World(robot, [Spheres(np.array([[0.05, 0.45]]), np.array([0.0]))],
                  self_collision=False)
    repulsion = ObstacleRepulsion(Barrier(0.02, 0.2, 2e-3, "paper_c1", "field"))
    return Problem(robot, world, PositionAttraction(np.array([0.35, 0.55])), [repulsion],
                   rho0=0.02)


def gradients(problem: Problem, q: np.ndarray) -> np.ndarray:
    """(T, nq) the joint-space gradient g at each recorded configuration."""
    return np.array([problem.model(problem.evaluate(x), hessian=False).g for x in q])


def unit(v: np.ndarray) -> np.ndarray:
    """v / |v| (v != 0)."""
    return v / np.linalg.norm(v)


def run(problem: Problem, **kw) -> PlanResult:
    """A run that never stops at the goal within its few iterations (tiny tolerance)."""
    kw.setdefault("tolerance", 1e-9)
    kw.setdefault("max_iterations", 40)
    return solve(problem, Q0, SolverSettings(**kw))


def test_the_momentum_problem_exercises_repulsion():
    # The momentum tests below would pass with a g that dropped the repulsion if the
    # obstacle were never in range: make sure it is, along the recorded runs.
    problem = momentum_problem()
    r = run(problem, method="momentum", step="paper")
    active = [problem.evaluate(q).prox.obstacle_rho.min() < 0.2 for q in r.q]
    assert sum(active) >= 5, sum(active)


@pytest.mark.parametrize("beta", [0.0, 0.5, 0.9])
def test_paper_momentum_follows_v_beta_v_plus_unit_descent(beta):
    problem = momentum_problem()
    alpha = 0.02
    r = run(problem, method="momentum", step="paper", alpha=alpha, beta=beta)
    assert r.iterations >= 30 and r.safety_cuts == 0
    v = np.diff(r.q, axis=0) / alpha  # dq_t = alpha v_t
    s = -np.array([unit(g) for g in gradients(problem, r.q[:-1])])
    np.testing.assert_allclose(v[0], s[0], atol=1e-10)
    expected = beta * v[:-1] + s[1:]
    np.testing.assert_allclose(v[1:], expected, atol=1e-10)
    if beta > 0:
        # The memory really is carried: steps grow well beyond alpha.
        assert np.linalg.norm(v, axis=1).max() > 1.0 + beta


def test_paper_momentum_at_beta_zero_is_gradient_descent():
    problem = momentum_problem()
    gd = run(problem, method="gd", step="paper")
    mom = run(problem, method="momentum", step="paper", beta=0.0)
    assert gd.iterations == mom.iterations
    np.testing.assert_allclose(mom.q, gd.q, atol=1e-12)


@pytest.mark.parametrize("step, beta", [("paper", 0.9), ("safeguarded", 0.5)])
def test_momentum_differs_from_gradient_descent(step, beta):
    problem = momentum_problem()
    gd = run(problem, method="gd", step=step, max_iterations=15)
    mom = run(problem, method="momentum", step=step, beta=beta, max_iterations=15)
    n = min(gd.iterations, mom.iterations)
    assert n >= 10
    gap = np.linalg.norm(mom.q[: n + 1] - gd.q[: n + 1], axis=1)
    assert gap.max() > 0.05, gap.max()


def _halvings(taken: np.ndarray, trial: np.ndarray) -> float:
    """log2(|trial| / |taken|), for a taken step parallel to the full trial step."""
    return float(np.log2(np.linalg.norm(trial) / np.linalg.norm(taken)))


@pytest.mark.parametrize("beta", [0.0, 0.3, 0.5, 0.9])
def test_safeguarded_momentum_follows_beta_previous_step_plus_gd_step(beta):
    # d = beta * (previous accepted step) + s, s = -g scaled to a peak of max_step (gd's
    # trial step), capped at max_step per joint, then halved until u decreases: the step
    # taken is d_capped * 2^-k. When no halving of d lowers u, the velocity is forgotten
    # and the step retried from s alone (prev = 0 for that step).
    problem = momentum_problem()
    max_step = 0.2
    r = run(problem, method="momentum", step="safeguarded", beta=beta, max_step=max_step,
            max_iterations=25)
    assert r.iterations >= 10
    dq = np.diff(r.q, axis=0)
    g = gradients(problem, r.q[:-1])
    prev = np.zeros_like(dq[0])
    halvings, restarts = [], 0

    def trial(prev, gt):
        s = -gt * (max_step / float(np.max(np.abs(gt))))
        d = beta * prev + s
        return d * min(1.0, max_step / float(np.max(np.abs(d))))

    for t in range(r.iterations):
        if np.linalg.norm(dq[t]) < 1e-7:
            break  # rounding of q itself dominates such small steps
        for candidate in (prev, np.zeros_like(prev)):
            d = trial(candidate, g[t])
            k = _halvings(dq[t], d)
            if abs(k - round(k)) < 1e-6 and np.allclose(dq[t], d * 0.5 ** round(k),
                                                        rtol=1e-8, atol=1e-12):
                break
        else:
            raise AssertionError(f"step {t} is neither beta v + s nor s, halved")
        restarts += candidate is not prev and bool(np.any(prev))
        halvings.append(round(k))
        prev = dq[t]
    assert len(halvings) >= 10
    if beta == 0.0:
        assert restarts == 0
    # Every accepted step lowers the potential (the safeguard).
    assert np.all(np.diff(r.potential) < 0)


def test_safeguarded_momentum_does_not_stagnate_where_the_gradient_descends():
    problem = momentum_problem()
    r = run(problem, method="momentum", step="safeguarded", beta=0.9, tolerance=0.01,
            max_iterations=400)
    if r.reason == "stagnation":
        # Stagnation must mean a minimum: no descent left along -g.
        g = problem.model(problem.evaluate(r.q[-1]), hessian=False).g
        assert np.linalg.norm(g) < 1e-6, (r.iterations, r.final_error)
    assert r.converged


def test_safeguarded_momentum_at_beta_zero_is_gradient_descent():
    problem = momentum_problem()
    gd = run(problem, method="gd", step="safeguarded", max_iterations=25)
    mom = run(problem, method="momentum", step="safeguarded", beta=0.0, max_iterations=25)
    assert gd.iterations == mom.iterations
    np.testing.assert_allclose(mom.q, gd.q, atol=1e-12)


def test_safeguarded_momentum_at_beta_zero_steps_along_minus_g():
    # At beta = 0 both methods step along -g.
    problem = momentum_problem()
    for method, kw in (("gd", {}), ("momentum", {"beta": 0.0})):
        r = run(problem, method=method, step="safeguarded", max_iterations=10, **kw)
        g = gradients(problem, r.q[:-1])
        for dq, gt in zip(np.diff(r.q, axis=0), g, strict=True):
            np.testing.assert_allclose(unit(dq), -unit(gt), atol=1e-8, err_msg=method)


# --------------------------------------------------------------------------------------
# Paper policy: fixed step lengths.
# --------------------------------------------------------------------------------------


def step_lengths(r: PlanResult) -> np.ndarray:
    """(T,) |q_(t+1) - q_t| from the recorded configurations [rad]."""
    return np.linalg.norm(np.diff(r.q, axis=0), axis=1)


def cut_counts(lengths: np.ndarray, alpha: float) -> np.ndarray:
    """(T,) k with ``length = alpha 2^-k``; fails if a length is not of that form."""
    k = np.log2(alpha / lengths)
    kr = np.round(k)
    np.testing.assert_allclose(lengths, alpha * 0.5**kr, rtol=1e-10, atol=1e-13)
    assert np.all(kr >= 0)
    return kr.astype(int)


def paper_run(method: str, alpha: float, max_iterations: int) -> PlanResult:
    """Paper Test 2 with the paper step."""
    scene = load_scene(SCENES / "paper_test2.toml")
    s = scene.with_overrides(method=method, step="paper", alpha=alpha,
                             max_iterations=max_iterations).settings
    return solve(scene.problem, scene.q0, s)


@pytest.mark.parametrize("method", ["newton", "gd"])
def test_paper_steps_have_length_alpha_without_cuts(method):
    alpha = 0.02
    r = paper_run(method, alpha, 150)
    assert r.safety_cuts == 0 and r.iterations >= 80
    np.testing.assert_allclose(step_lengths(r), alpha, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.step_norm[1:], alpha, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method, alpha", [("newton", 0.16), ("gd", 0.04)])
def test_paper_steps_cut_for_safety_are_alpha_times_a_power_of_two(method, alpha):
    # Steps well above the reproduction's alpha (0.028 and 0.014 rad) move the arm so far
    # that the continuous check must shorten some of them near the obstacles.
    r = paper_run(method, alpha, 120)
    assert r.safety_cuts > 0
    k = cut_counts(step_lengths(r), alpha)
    np.testing.assert_allclose(r.step_norm[1:], alpha * 0.5**k, rtol=1e-10, atol=1e-13)
    # Each halving is one counted safety cut, and the un-cut steps are exactly alpha.
    assert int(k.sum()) == r.safety_cuts
    assert np.count_nonzero(k == 0) > 0 and np.count_nonzero(k > 0) > 0
    np.testing.assert_allclose(step_lengths(r)[k == 0], alpha, rtol=0, atol=1e-12)
    # A cut is only ever made for safety: the recorded clearances stay positive.
    assert np.all(r.clearance_links > 0)


def test_paper_steps_clipped_by_a_joint_limit_are_no_longer_than_alpha():
    # The clamp clips a step's end into the limits: such a step may be shorter than
    # alpha, never longer; every other step is exactly alpha.
    lim = 0.5
    robot = PlanarChain(0.5, 2, lower=[-lim, -2.5], upper=[lim, 2.5])
    problem = Problem(robot, World(robot, [], self_collision=False),
                      PositionAttraction(np.array([0.0, 1.0])), [], rho0=0.0)
    alpha = 0.05
    r = solve(problem, np.zeros(2), SolverSettings(step="paper", alpha=alpha,
                                                   max_iterations=60, tolerance=1e-9))
    lengths = step_lengths(r)
    at_limit = np.isclose(np.abs(r.q[1:, 0]), lim, rtol=0, atol=1e-12)
    clipped = at_limit & ~np.isclose(lengths, alpha, rtol=0, atol=1e-12)
    assert clipped.any()  # the case is exercised
    assert np.all(lengths <= alpha + 1e-12)
    np.testing.assert_allclose(lengths[~at_limit], alpha, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------
# The first Newton step against an independent gradient.
# --------------------------------------------------------------------------------------


def paper_c2(rho: np.ndarray, rho0: float, rho1: float, k: float) -> np.ndarray:
    """Eq. 6 plus its C1 and C2 terms, written out again: 0 beyond rho1."""
    c = 1.0 / (rho1 - rho0)
    y = rho - rho1
    u = k * (1.0 / (rho - rho0) - c) + k * c * c * y - k * c**3 * y * y
    return np.where(rho < rho1, u, 0.0)


def scene_potential(q: np.ndarray, cfg: dict) -> float:
    """Test 2's potential by this file's own kinematics and distances.

    Attraction plus point-obstacle repulsion; self-collision terms are out of range at
    the start (checked against the library's value by the caller).
    """
    robot, field = cfg["robot"], cfg["field"]
    n = robot["links"]
    lengths = np.full(n, robot["link_length"]) if np.ndim(robot["link_length"]) == 0 \
        else np.asarray(robot["link_length"])
    joints = fk_joints(lengths, np.asarray(robot["base"], dtype=float), q)
    goal = np.asarray(cfg["goal"]["position"], dtype=float)
    u = 0.5 * field["k_att"] * float(np.sum((joints[-1] - goal) ** 2))
    for ob in cfg["obstacles"]:
        c = np.asarray(ob["center"], dtype=float)
        rho = point_segment_distance(joints[:-1], joints[1:], c[None]) - ob["radius"]
        u += float(paper_c2(rho, field["rho0"], field["rho1"], field["k_rep"]).sum())
    return u


def test_first_paper_newton_step_uses_an_independent_gradient():
    scene = load_scene(SCENES / "paper_test2.toml")
    cfg = scene.config
    assert cfg["field"]["repulsion"] == "paper_c2"
    problem, q0 = scene.problem, scene.q0
    u = lambda q: scene_potential(q, cfg)  # noqa: E731
    ev0 = problem.evaluate(q0)
    assert u(q0) == pytest.approx(ev0.value, rel=1e-12)
    assert u(q0) > 0.5 * cfg["field"]["k_att"] * np.sum((ev0.state.p_world_ee
                                                          - cfg["goal"]["position"]) ** 2)
    h = 1e-6
    eye = np.eye(q0.size)
    g_fd = np.array([(u(q0 + h * e) - u(q0 - h * e)) / (2 * h) for e in eye])
    model = problem.model(ev0)
    np.testing.assert_allclose(model.g, g_fd, rtol=1e-6, atol=1e-8)

    alpha = 0.02
    r = solve(problem, q0, scene.with_overrides(step="paper", alpha=alpha,
                                                max_iterations=1).settings)
    lam = float(r.damping[1])
    hess = model.hessian + lam * eye
    assert np.linalg.eigvalsh(hess)[0] > 0  # the damped matrix is positive definite
    expected = -alpha * unit(np.linalg.solve(hess, g_fd))
    np.testing.assert_allclose(r.q[1] - q0, expected, rtol=0, atol=1e-7)
    # It is a descent step: u falls to first order (and not by gradient descent's step).
    assert float(g_fd @ (r.q[1] - q0)) < -0.1 * alpha * np.linalg.norm(g_fd)
    assert np.linalg.norm(unit(r.q[1] - q0) + unit(g_fd)) > 0.1


# --------------------------------------------------------------------------------------
# Model.scale: the goal fields' trace alone.
# --------------------------------------------------------------------------------------


def fd_jacobian(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite-difference Jacobian of a vector function f at q."""
    cols = [(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)]
    return np.stack(cols, axis=-1)


def gained_scene(factor: float, k_att: float = 1.0):
    """Test 2 with its repulsion gains (all three fields) multiplied by ``factor``."""
    data = read_toml(SCENES / "paper_test2.toml")
    base = scene_from_dict(data, source="test2").config["field"]
    field = data.setdefault("field", {})
    field["k_att"] = k_att
    field["k_rep"] = factor * base["k_rep"] * k_att
    field["self_collision"] = {"k": factor * base["self_collision"]["k"] * k_att}
    return scene_from_dict(data, source="test2")


def test_scale_is_the_attraction_trace_while_repulsion_is_active():
    q = np.array([1.3, 0.25, -0.1, 0.2, 0.15, -0.3, 0.1, 0.2, -0.2, 0.3, 0.1, -0.4,
                  0.2, 0.1, 0.3])
    lengths = np.full(15, 0.2)  # the scene's links [m], base at the origin
    jac = fd_jacobian(lambda x: fk_joints(lengths, np.zeros(2), x)[-1], q)
    scales, grads = [], []
    for k_att, factor in ((1.0, 1.0), (1.0, 10.0), (2.5, 1.0)):
        scene = gained_scene(factor, k_att)
        cfg = scene.config
        assert np.allclose(cfg["robot"]["link_length"], 0.2)
        ev = scene.problem.evaluate(q)
        assert ev.clearance.safe
        model = scene.problem.model(ev)
        e = ev.state.p_world_ee - np.asarray(cfg["goal"]["position"])
        # Repulsion is active here: u and g are not the attraction's alone.
        u_att = 0.5 * k_att * float(e @ e)
        assert ev.value > u_att * (1 + 1e-3)
        g_att = k_att * jac.T @ e
        assert np.linalg.norm(model.g - g_att) > 1e-2 * np.linalg.norm(g_att)
        np.testing.assert_allclose(model.scale, k_att * np.sum(jac**2), rtol=1e-8)
        scales.append(model.scale)
        grads.append(model.g)
    # Ten times the repulsion changes g, not the scale; the attraction gain does.
    assert np.linalg.norm(grads[1] - grads[0]) > 1e-2 * np.linalg.norm(grads[0])
    assert scales[1] == pytest.approx(scales[0], rel=1e-12)
    assert scales[2] == pytest.approx(2.5 * scales[0], rel=1e-12)


def rotvec(r: np.ndarray) -> np.ndarray:
    """(3,) rotation vector of a rotation matrix near identity (first order is enough)."""
    return 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])


def test_scale_adds_the_orientation_trace():
    pytest.importorskip("pinocchio")
    from newtonapf.kinematics.chain import spatial_chain

    robot = spatial_chain(5, link_length=0.2, link_radius=0.02)
    q = np.array([0.3, -0.4, 0.5, 0.2, -0.6])
    st = robot.state(q)
    k_att, k_ori = 1.5, 0.7
    mid = 0.5 * (st.seg_a[2] + st.seg_b[2])
    sphere = Spheres((mid + [0.0, 0.0, 0.12])[None], np.array([0.03]))
    goal = OrientationAttraction(np.array([1.0, 0.0, 0.0, 0.0]), k_ori)

    def problem(k_rep: float) -> Problem:
        return Problem(robot, World(robot, [sphere], self_collision=False),
                       PositionAttraction(st.p_world_ee + [0.2, 0.1, -0.1], k_att),
                       [ObstacleRepulsion(Barrier(0.01, 0.2, k_rep))], rho0=0.01,
                       goal_fields=(goal,))

    jp = fd_jacobian(lambda x: robot.state(x).p_world_ee, q)
    r0 = st.R_world_ee
    jw = fd_jacobian(lambda x: rotvec(robot.state(x).R_world_ee @ r0.T), q)
    expected = k_att * np.sum(jp**2) + k_ori * np.sum(jw**2)
    out = []
    for k_rep in (1e-3, 1e-2):
        pb = problem(k_rep)
        ev = pb.evaluate(q)
        assert ev.clearance.safe and ev.prox.obstacle_rho.min() < 0.2  # repulsion active
        model = pb.model(ev)
        np.testing.assert_allclose(model.scale, expected, rtol=1e-7)
        out.append(model)
    assert np.linalg.norm(out[1].g - out[0].g) > 1e-3 * np.linalg.norm(out[0].g)
