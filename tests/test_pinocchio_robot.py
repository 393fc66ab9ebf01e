"""PinocchioRobot: kinematics and derivatives against finite differences and pinocchio,
motion bounds against dense sampling, the fields on a spatial robot through Problem, an
end-to-end plan, and bad input."""

from __future__ import annotations

import sys
import types

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from newtonapf.errors import InputError, UnknownNameError
from newtonapf.fields import (
    Barrier,
    JointLimitRepulsion,
    ObstacleRepulsion,
    PositionAttraction,
    SelfCollisionRepulsion,
)
from newtonapf.geometry.coal_obstacles import Boxes, Capsules, HalfSpaces, Meshes
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.kinematics.chain import spatial_chain
from newtonapf.kinematics.pinocchio_robot import PinocchioRobot, _fit_capsule
from newtonapf.problem import Problem
from newtonapf.robots import DEFAULT_ALLOWED, SHIPPED, available, load_robot, urdf_path
from newtonapf.solver import solve

H = 1e-6


@pytest.fixture(scope="module")
def iiwa() -> PinocchioRobot:
    return load_robot("iiwa14")


@pytest.fixture(scope="module")
def panda() -> PinocchioRobot:
    return load_robot("panda")


@pytest.fixture(scope="module")
def chain20() -> PinocchioRobot:
    return spatial_chain(20, joint_limit=2.5)


@pytest.fixture(scope="module", params=["iiwa", "panda", "chain20"])
def robot(request, iiwa, panda, chain20) -> PinocchioRobot:
    return {"iiwa": iiwa, "panda": panda, "chain20": chain20}[request.param]


# -- independent helpers ----------------------------------------------------------------


def fixed_points(robot, state, rng, m):
    """m random points rigidly attached to random capsules: (links, world points, local)."""
    links = rng.integers(0, robot.n_links, m)
    t = rng.uniform(0.0, 1.0, m)
    p = state.seg_a[links] + t[:, None] * (state.seg_b[links] - state.seg_a[links])
    p = p + rng.normal(0.0, 0.05, (m, 3))
    tj = state.T_world_joint[robot.link_joint[links]]
    local = np.einsum("mji,mj->mi", tj[:, :3, :3], p - tj[:, :3, 3])
    return links, p, local


def world_points(robot, q, links, local):
    """Forward kinematics of link-fixed points through pinocchio's data.oMi."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    out = np.empty((len(links), 3))
    for k, (link, x) in enumerate(zip(links, local, strict=True)):
        out[k] = data.oMi[int(robot.link_joint[link])].act(x)
    return out


def fd_columns(f, q, h=H):
    """(..., nq) central differences of f at q."""
    cols = [(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(q.size)]
    return np.stack(cols, axis=-1)


def assert_close(actual, expected, rtol, atol=0.0, what=""):
    err = float(np.linalg.norm(np.asarray(actual) - np.asarray(expected)))
    scale = float(np.linalg.norm(expected))
    assert err <= rtol * scale + atol, f"{what}: |error| = {err:.3e}, |expected| = {scale:.3e}"


# -- kinematics ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_point_jacobians_match_finite_differences(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    state = robot.state(q)
    links, p, local = fixed_points(robot, state, rng, 12)
    np.testing.assert_allclose(world_points(robot, q, links, local), p, atol=1e-12)
    jac = state.point_jacobians(links, p)
    fd = fd_columns(lambda x: world_points(robot, x, links, local), q)
    assert_close(jac, fd, 1e-8, 1e-10, "point Jacobians")


@pytest.mark.parametrize("seed", [0, 1])
def test_point_curvature_matches_fd_of_jacobian_transpose_force(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    state = robot.state(q)
    links, p, local = fixed_points(robot, state, rng, 8)
    f = rng.normal(size=(8, 3))

    def jtf(x):
        pts = world_points(robot, x, links, local)
        return np.einsum("mdn,md->n", robot.state(x).point_jacobians(links, pts), f)

    curv = state.point_curvature(links, p, f)
    np.testing.assert_allclose(curv, curv.T, atol=1e-14)
    assert_close(curv, fd_columns(jtf, q), 1e-7, 1e-9, "point curvature")


def test_ee_jacobians_and_curvature(robot):
    rng = np.random.default_rng(5)
    q = robot.random_configuration(rng)
    state = robot.state(q)
    # Independent implementation: pinocchio's own frame Jacobian.
    ref = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    np.testing.assert_allclose(state.ee_jacobian(), ref[:3], atol=1e-12)
    np.testing.assert_allclose(state.ee_angular_jacobian(), ref[3:], atol=1e-12)
    assert_close(
        state.ee_jacobian(),
        fd_columns(lambda x: robot.state(x).p_world_ee, q),
        1e-8,
        1e-10,
        "ee Jacobian",
    )

    def rot_fd(x):  # world angular velocity from the rotation's finite difference
        return np.stack(
            [
                pin.log3(robot.state(x + H * e).R_world_ee @ robot.state(x - H * e).R_world_ee.T)
                / (2 * H)
                for e in np.eye(x.size)
            ],
            axis=-1,
        )

    assert_close(state.ee_angular_jacobian(), rot_fd(q), 1e-8, 1e-10, "angular Jacobian")
    f = rng.normal(size=3)
    assert_close(
        state.ee_curvature(f),
        fd_columns(lambda x: robot.state(x).ee_jacobian().T @ f, q),
        1e-7,
        1e-9,
        "ee curvature",
    )


def test_segments_match_pinocchio_geometry_placements(robot):
    rng = np.random.default_rng(7)
    q = robot.random_configuration(rng)
    state = robot.state(q)
    gm = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata)
    for i, go in enumerate(gm.geometryObjects):
        m = gdata.oMg[i]
        half = go.geometry.halfLength * m.rotation[:, 2]
        np.testing.assert_allclose(state.seg_a[i], m.translation - half, atol=1e-12)
        np.testing.assert_allclose(state.seg_b[i], m.translation + half, atol=1e-12)
        assert robot.radii[i] == go.geometry.radius


def test_state_q_is_read_only(iiwa):
    state = iiwa.state(np.zeros(7))
    with pytest.raises(ValueError):
        state.q[0] = 1.0
    with pytest.raises(InputError, match="robot.q"):
        iiwa.state(np.zeros(6))


def test_limits_come_from_the_urdf(iiwa, panda):
    deg = np.pi / 180
    np.testing.assert_allclose(iiwa.upper, np.array([170, 120, 170, 120, 170, 120, 175]) * deg)
    np.testing.assert_allclose(iiwa.lower, -iiwa.upper)
    np.testing.assert_allclose(
        iiwa.velocity_limit, np.array([85, 85, 100, 75, 130, 135, 135]) * deg, rtol=1e-9
    )
    assert panda.lower[3] == -3.0718 and panda.upper[3] == -0.0698
    np.testing.assert_allclose(panda.velocity_limit, [2.175] * 4 + [2.61] * 3)
    chain = spatial_chain(4)
    assert np.all(np.isinf(chain.lower)) and np.all(np.isinf(chain.velocity_limit))
    assert not chain.has_limits


# -- self-collision pairs -----------------------------------------------------------------


def test_self_pairs_skip_same_and_adjacent_joints(robot):
    parents = list(robot.model.parents)
    lj = robot.link_joint
    got = {tuple(p) for p in robot.self_pairs.tolist()}
    for a in range(robot.n_links):
        for b in range(a + 1, robot.n_links):
            adjacent = lj[a] == lj[b] or parents[lj[a]] == lj[b] or parents[lj[b]] == lj[a]
            if adjacent:
                assert (a, b) not in got
    non_adjacent = {
        (a, b)
        for a in range(robot.n_links)
        for b in range(a + 1, robot.n_links)
        if not (lj[a] == lj[b] or parents[lj[a]] == lj[b] or parents[lj[b]] == lj[a])
    }

    def members(name):
        # A name is one capsule (geometry name) or every capsule of a link (frame name).
        return {i for i in range(robot.n_links)
                if name in (robot.link_names[i], robot.link_frames[i])}

    allowed = DEFAULT_ALLOWED.get(robot.name, ())
    removed = {(min(a, b), max(a, b)) for x, y in allowed for a in members(x) for b in members(y)}
    assert all(members(x) and members(y) for x, y in allowed)
    assert got == non_adjacent - removed


def test_allowed_pairs_by_link_and_geometry_name():
    path = urdf_path("panda")
    base = PinocchioRobot.from_urdf(path)
    by_link = PinocchioRobot.from_urdf(path, allowed_pairs=[("panda_link3", "panda_link5")])
    by_geom = PinocchioRobot.from_urdf(path, allowed_pairs=[("panda_link5_0", "panda_link3_1")])
    names = base.link_names
    pairs = {(names[a], names[b]) for a, b in base.self_pairs}
    link_pairs = {(names[a], names[b]) for a, b in by_link.self_pairs}
    geom_pairs = {(names[a], names[b]) for a, b in by_geom.self_pairs}
    removed = {(f"panda_link3_{i}", f"panda_link5_{j}") for i in (0, 1) for j in (0, 1)}
    assert pairs - link_pairs == removed
    assert pairs - geom_pairs == {("panda_link3_1", "panda_link5_0")}
    with pytest.raises(UnknownNameError, match="panda_link3_1"):
        PinocchioRobot.from_urdf(path, allowed_pairs=[("panda_link3", "nope")])


def test_default_allowed_pairs_overlap_everywhere(iiwa, panda):
    """The shipped exceptions are pairs no configuration can separate."""
    rng = np.random.default_rng(3)
    for robot, name in ((iiwa, "iiwa14"), (panda, "panda")):
        full = PinocchioRobot.from_urdf(urdf_path(name), ee_frame=robot.ee_frame)
        idx = [
            k
            for k, (a, b) in enumerate(full.self_pairs)
            if {full.link_names[a], full.link_names[b]} in [set(p) for p in DEFAULT_ALLOWED[name]]
        ]
        world = World(full, [])
        for _ in range(200):
            rho = world.proximity(full.state(full.random_configuration(rng)), 0.0, 0.0).self_rho
            assert np.all(rho[idx] < 0)


# -- motion bound --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_motion_bound_holds_along_dense_paths(robot, seed):
    rng = np.random.default_rng(100 + seed)
    q = robot.random_configuration(rng)
    dq = rng.normal(size=robot.nq) * rng.uniform(0.05, 1.0)
    ts = np.linspace(0.0, 1.0, 201)
    s = np.linspace(0.0, 1.0, 9)
    start = robot.state(q)
    p0 = start.seg_a[:, None] + s[None, :, None] * (start.seg_b - start.seg_a)[:, None]
    moved = np.zeros(robot.n_links)
    speed = np.zeros(robot.n_links)
    prev = p0
    for t in ts[1:]:
        st_t = robot.state(q + t * dq)
        p = st_t.seg_a[:, None] + s[None, :, None] * (st_t.seg_b - st_t.seg_a)[:, None]
        moved = np.maximum(moved, np.linalg.norm(p - p0, axis=2).max(axis=1))
        speed = np.maximum(speed, np.linalg.norm(p - prev, axis=2).max(axis=1) / ts[1])
        prev = p
    loose = robot.motion_bound(dq)
    tight = robot.motion_bound(dq, start)
    assert np.all(tight <= loose + 1e-15)
    # The chord over one sample step is a lower bound of the top speed along it.
    assert np.all(speed <= tight * (1 + 1e-9) + 1e-12)
    assert np.all(moved <= tight * (1 + 1e-9) + 1e-12)


def test_motion_bound_counts_distal_joints_moving_points_off_an_axis(iiwa):
    """At q = 0 the wrist lies on the A1 axis; A6 swings it off while A1 turns it."""
    q = np.zeros(7)
    dq = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 1.5, 0.0])
    start = iiwa.state(q)
    bound = iiwa.motion_bound(dq, start)
    ts = np.linspace(0.0, 1.0, 401)
    ends = np.array([np.r_[iiwa.state(q + t * dq).seg_a, iiwa.state(q + t * dq).seg_b] for t in ts])
    speed = np.linalg.norm(np.diff(ends, axis=0), axis=2).max(axis=0) / ts[1]
    speed = np.maximum(speed[: iiwa.n_links], speed[iiwa.n_links :])
    assert np.all(speed <= bound * (1 + 1e-9) + 1e-12)
    assert speed[-1] > 2.0 * 1.5 * 0.05  # the flange capsule did swing out and around


def test_motion_bound_is_exact_for_one_joint(robot):
    """Turning one joint, the start-state bound is the speed of the farthest axis end."""
    rng = np.random.default_rng(9)
    q = robot.random_configuration(rng)
    start = robot.state(q)
    for k in rng.choice(robot.nq, 3, replace=False):
        dq = np.zeros(robot.nq)
        dq[k] = 1e-6
        end = robot.state(q + dq)
        v = (
            np.maximum(
                np.linalg.norm(end.seg_a - start.seg_a, axis=1),
                np.linalg.norm(end.seg_b - start.seg_b, axis=1),
            )
            / 1e-6
        )
        np.testing.assert_allclose(robot.motion_bound(dq, start) / 1e-6, v, rtol=1e-4, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_configuration_free_bound_holds_from_any_start(seed):
    robot = load_robot("iiwa14")
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    dq = rng.normal(size=robot.nq)
    start, end = robot.state(q), robot.state(q + dq * 1e-3)
    # Speed at t = 0 by a short chord, for both axis ends of every capsule.
    v = (
        np.maximum(
            np.linalg.norm(end.seg_a - start.seg_a, axis=1),
            np.linalg.norm(end.seg_b - start.seg_b, axis=1),
        )
        / 1e-3
    )
    assert np.all(v <= robot.motion_bound(dq) * (1 + 1e-3))


# -- fitted capsules for non-cylinder geometry -------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40))
def test_fitted_capsule_holds_every_vertex(seed, n):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3)) * rng.uniform(0.01, 1.0, 3) + rng.normal(size=3)
    a, b, r = _fit_capsule(v)
    ab = b - a
    t = np.clip((v - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
    d = np.linalg.norm(v - (a + t[:, None] * ab), axis=1)
    assert np.all(d <= r * (1 + 1e-12) + 1e-12)


# -- fields on a spatial robot, through Problem -------------------------------------------------

RHO0, RHO1 = 0.02, 0.12
SELF_RHO0, SELF_RHO1 = 0.0, 0.04


def _obstacle_sets(kind, rng, state, radii):
    """Obstacles of one kind placed 0.04-0.10 m from random capsules of ``state``."""
    n = 2 if kind == "capsules" else 4
    links = rng.integers(0, len(radii), n)
    t = rng.uniform(0.1, 0.9, n)
    on = state.seg_a[links] + t[:, None] * (state.seg_b[links] - state.seg_a[links])
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    gap = rng.uniform(RHO0 + 0.02, RHO1 - 0.02, n)
    size = rng.uniform(0.03, 0.08, n)
    if kind == "spheres":
        return Spheres(on + (radii[links] + gap + size)[:, None] * u, size)
    if kind == "capsules":
        c = on + (radii[links] + gap + size)[:, None] * u
        axis = np.cross(u, rng.normal(size=(n, 3)))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        return Capsules(c - 0.05 * axis, c + 0.05 * axis, size)
    if kind == "halfspaces":
        # A plane below the lowest capsule point, facing up: a floor under a random tilt.
        n_vec = np.array([0.0, 0.0, 1.0]) + 0.2 * rng.normal(size=3)
        n_vec /= np.linalg.norm(n_vec)
        h = np.minimum(state.seg_a @ n_vec, state.seg_b @ n_vec) - radii
        return HalfSpaces(n_vec[None], [h.min() - rng.uniform(RHO0 + 0.02, RHO1 - 0.02)])
    half = rng.uniform(0.03, 0.08, (n, 3))
    c = on + (radii[links] + gap + np.linalg.norm(half, axis=1))[:, None] * u
    rot = np.stack([pin.exp3(rng.normal(size=3)) for _ in range(n)])
    return Boxes(c, half, rot)


def _problem(robot, kind, seed, full=False):
    """A Problem with several fields active, at a start clear of every forbidden zone."""
    rng = np.random.default_rng(seed)
    # The long chain folds onto itself at random angles; keep it within +-0.5 rad.
    margin = 2.0 if robot.nq > 10 else 0.02
    for _ in range(200):
        q = robot.random_configuration(rng, margin=margin)
        state = robot.state(q)
        obstacles = _obstacle_sets(kind, rng, state, robot.radii)
        world = World(robot, [obstacles])
        fields = [
            ObstacleRepulsion(Barrier(RHO0, RHO1, 1e-3, name="obstacles")),
            SelfCollisionRepulsion(Barrier(SELF_RHO0, SELF_RHO1, 1e-3, name="self_collision")),
            JointLimitRepulsion(
                Barrier(0.0, 0.6, 1e-3, name="joint_limits"), robot.lower, robot.upper
            ),
        ]
        goal = state.p_world_ee + rng.normal(0, 0.2, 3)
        pb = Problem(
            robot,
            world,
            PositionAttraction(goal),
            fields,
            rho0=RHO0,
            self_rho0=SELF_RHO0,
            full_hessian=full,
        )
        ev = pb.evaluate(q)
        obs = ev.prox.obstacle_rho
        srho = ev.prox.self_rho
        margins = np.concatenate(pb.fields[-1].margins(q))
        near_kink = (
            np.any(np.abs(obs - RHO1) < 2e-3)
            or np.any(np.abs(srho - SELF_RHO1) < 2e-3)
            or np.any(np.abs(margins - 0.6) < 2e-3)
        )
        if ev.clearance.safe and not near_kink and (obs < RHO1).sum() >= 2:
            return pb, q
    raise RuntimeError("no scene")  # pragma: no cover


KINDS = ["spheres", "capsules", "boxes", "halfspaces"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", ["iiwa", "chain20"])
def test_problem_gradient_matches_fd_of_potential(kind, name, iiwa, chain20):
    robot = {"iiwa": iiwa, "chain20": chain20}[name]
    pb, q = _problem(robot, kind, seed=11)
    ev = pb.evaluate(q)
    g = pb.model(ev).g
    fd = fd_columns(lambda x: np.array(pb.evaluate(x).value), q)
    assert_close(g, fd, 1e-6, 1e-9, f"gradient ({kind})")


def _frozen_gradient(pb, ev, x):
    """Gradient at x of the potential with every active closest point held fixed.

    Control points move rigidly with their links, witnesses stay put (or move with the
    other link of a self pair); a witness with kappa = 0 is a fixed plane.
    """
    robot = pb.robot
    state_x = robot.state(x)
    g = np.zeros(robot.nq)
    for f in pb.fields:
        if isinstance(f, (ObstacleRepulsion, SelfCollisionRepulsion)):
            c = ev.prox.obstacle if isinstance(f, ObstacleRepulsion) else ev.prox.self_contacts
            keep = c.rho < f.barrier.rho1
            for k in np.nonzero(keep)[0]:
                link, other = int(c.link[k]), int(c.other_link[k])
                p = _move(robot, ev.state, state_x, link, c.point[k])
                o = (
                    c.other_point[k]
                    if other < 0
                    else _move(robot, ev.state, state_x, other, c.other_point[k])
                )
                s0 = np.linalg.norm(c.point[k] - c.other_point[k])
                off = s0 - c.rho[k]  # the radii
                if c.kappa[k] == 0.0:
                    n = c.normal[k]
                    rho = n @ (p - o) - off
                else:
                    n = (p - o) / np.linalg.norm(p - o)
                    rho = np.linalg.norm(p - o) - off
                du = f.barrier.derivatives(np.array([rho]))[1][0]
                jac = state_x.point_jacobians(np.array([link]), p[None])[0]
                if other >= 0:
                    jac = jac - state_x.point_jacobians(np.array([other]), o[None])[0]
                g += du * jac.T @ n
        else:
            t = f.terms(state_x, None)
            if t is not None:
                g += np.einsum("mkn,mk->n", t.jac, t.grad)
    return g


def _move(robot, s0, s1, link, p):
    j = int(robot.link_joint[link])
    t0, t1 = s0.T_world_joint[j], s1.T_world_joint[j]
    return t1[:3, :3] @ (t0[:3, :3].T @ (p - t0[:3, 3])) + t1[:3, 3]


@pytest.mark.parametrize("kind", KINDS)
def test_full_hessian_matches_fd_with_closest_points_fixed(kind, iiwa):
    pb, q = _problem(iiwa, kind, seed=21, full=True)
    ev = pb.evaluate(q)
    model = pb.model(ev)
    assert len(ev.prox.obstacle) + len(ev.prox.self_contacts) >= 2
    np.testing.assert_allclose(_frozen_gradient(pb, ev, q), model.g, atol=1e-12)
    fd = fd_columns(lambda x: _frozen_gradient(pb, ev, x), q, h=1e-6)
    assert_close(model.hessian, 0.5 * (fd + fd.T), 1e-6, 1e-9, f"full Hessian ({kind})")


def test_face_contact_has_zero_curvature_and_matches_plane_model(iiwa):
    """A box face seen by the arm: kappa is 0, and the Hessian is the fixed-plane one."""
    q = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0])
    state = iiwa.state(q)
    top = max(state.seg_a[:, 2].max(), state.seg_b[:, 2].max()) + 0.095 + 0.06
    box = Boxes([[0.3, 0.0, top + 0.5]], [[0.6, 0.6, 0.5]])
    world = World(iiwa, [box], self_collision=False)
    pb = Problem(
        iiwa,
        world,
        PositionAttraction(state.p_world_ee + 0.1),
        [ObstacleRepulsion(Barrier(RHO0, RHO1, 1e-3))],
        rho0=RHO0,
        full_hessian=True,
    )
    ev = pb.evaluate(q)
    c = ev.prox.obstacle
    assert len(c) >= 1 and np.all(c.kappa == 0.0)
    np.testing.assert_allclose(c.normal, np.tile([0.0, 0.0, -1.0], (len(c), 1)), atol=1e-9)
    fd = fd_columns(lambda x: _frozen_gradient(pb, ev, x), q)
    assert_close(pb.model(ev).hessian, 0.5 * (fd + fd.T), 1e-6, 1e-9, "face Hessian")


def test_meshes_equal_boxes_of_the_same_shape(iiwa, tmp_path):
    """A cube mesh scaled to a box's sides measures as that box does, at a real scene."""
    cube = tmp_path / "cube.obj"
    v = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    faces = ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"]
    cube.write_text(
        "".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {f}\n" for f in faces)
    )
    pb_box, q = _problem(iiwa, "boxes", seed=11)
    boxes = pb_box.world.obstacles[0]
    state = iiwa.state(q)
    for k in range(boxes.count):
        sl = slice(k, k + 1)
        one = Boxes(boxes.centers[sl], boxes.half_extents[sl], boxes.rotations[sl], exact_margin=10)
        mesh = Meshes(
            [cube],
            boxes.centers[sl],
            boxes.rotations[sl],
            scale=2 * boxes.half_extents[k],
            exact_margin=10,
        )
        r1, c1 = one.contacts(state.seg_a, state.seg_b, iiwa.radii, RHO1, 0)
        r2, c2 = mesh.contacts(state.seg_a, state.seg_b, iiwa.radii, RHO1, 0)
        np.testing.assert_allclose(r2, r1, atol=1e-8)
        np.testing.assert_allclose(c2.kappa, c1.kappa, atol=1e-8)
        np.testing.assert_allclose(c2.point, c1.point, atol=1e-6)


# -- end to end ------------------------------------------------------------------------------------


def _check_run(pb, res, dense=4):
    assert res.converged, (res.reason, res.final_error)
    assert res.clearance_links.min() > 0
    assert res.clearance_self.min() > 0
    assert res.joint_margin.min() >= 0
    robot = pb.robot
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    # Between iterates too: the continuous check must have kept every step clear.
    for a, b in zip(res.q[:-1], res.q[1:], strict=True):
        for t in np.linspace(0, 1, dense + 2)[1:-1]:
            assert pb.evaluate(a + t * (b - a)).clearance.safe


def test_iiwa_reaches_goal_among_spheres(iiwa):
    q0 = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0])
    centers = [[0.55, -0.3, 0.4], [0.35, -0.3, 0.8], [0.05, -0.55, 0.25], [0.75, -0.5, 0.65]]
    spheres = Spheres(np.array(centers), np.array([0.07, 0.08, 0.06, 0.07]))
    fields = [
        ObstacleRepulsion(Barrier(0.02, 0.1, 1e-3, name="obstacles")),
        SelfCollisionRepulsion(Barrier(0.0, 0.015, 1e-3, name="self_collision")),
        JointLimitRepulsion(Barrier(0.0, 0.15, 1e-3, name="joint_limits"), iiwa.lower, iiwa.upper),
    ]
    goal = np.array([0.3, -0.55, 0.35])
    pb = Problem(iiwa, World(iiwa, [spheres]), PositionAttraction(goal), fields, rho0=0.02)
    res = solve(pb, q0)
    _check_run(pb, res)
    assert np.linalg.norm(res.p_ee[-1] - goal) < 0.01
    # The spheres were in the way: some link came within the influence distance.
    assert res.clearance_links.min() < 0.1 - 0.02


# -- names and bad input ----------------------------------------------------------------------


def test_load_robot_names_and_defaults(iiwa, panda):
    assert SHIPPED == ("iiwa14", "panda")
    assert iiwa.ee_frame == "iiwa_link_ee" and panda.ee_frame == "panda_hand_tcp"
    assert iiwa.nq == 7 and panda.nq == 7 and iiwa.dim == 3
    np.testing.assert_allclose(iiwa.state(np.zeros(7)).p_world_ee, [0, 0, 1.306], atol=1e-12)
    np.testing.assert_allclose(
        load_robot("panda", ee_frame="panda_link8").state(np.zeros(7)).p_world_ee,
        [0.088, 0, 0.926],
        atol=1e-12,
    )
    assert available()[:2] == ["iiwa14", "panda"]


def test_unknown_robot_lists_names():
    with pytest.raises(UnknownNameError) as err:
        load_robot("ur5")
    assert err.value.field == "robot.name"
    assert {"iiwa14", "panda"} <= set(err.value.choices)
    with pytest.raises(UnknownNameError):
        load_robot("erd:panda")  # example-robot-data is not installed here


def test_unknown_frame_lists_frames():
    with pytest.raises(UnknownNameError) as err:
        load_robot("iiwa14", ee_frame="tool0")
    assert err.value.field == "robot.ee_frame"
    assert "iiwa_link_ee" in err.value.choices and "iiwa_link_3" in err.value.choices
    assert "iiwa_joint_3" not in err.value.choices  # joint frames are not goal frames


MINIMAL = """<robot name="r">
  <link name="base"/>
  <joint name="j1" type="{kind}">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.1"/><geometry>{geometry}</geometry></collision>
  </link>
</robot>
"""
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
CYL = '<cylinder radius="0.05" length="0.2"/>'


@pytest.mark.parametrize(
    "text",
    [
        "this is not xml",
        "<robot name='r'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='missing'/></joint></robot>",
        MINIMAL.format(kind="revolute", limit="", geometry=CYL),  # revolute without limit
        MINIMAL.format(kind="revolute", limit=LIMIT, geometry=CYL).replace("0.1", "zero.1"),
    ],
)
def test_malformed_urdf_is_one_line_input_error(tmp_path, text):
    path = tmp_path / "broken.urdf"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        PinocchioRobot.from_urdf(path)
    assert err.value.field == "robot.urdf"
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_missing_urdf_and_missing_mesh(tmp_path):
    with pytest.raises(InputError, match="robot.urdf: file not found"):
        PinocchioRobot.from_urdf(tmp_path / "none.urdf")
    path = tmp_path / "mesh.urdf"
    mesh = '<mesh filename="package://nopkg/meshes/x.stl"/>'
    path.write_text(MINIMAL.format(kind="revolute", limit=LIMIT, geometry=mesh))
    with pytest.raises(InputError) as err:
        PinocchioRobot.from_urdf(path, package_dirs=[str(tmp_path)])
    assert err.value.field == "robot.urdf" and "\n" not in str(err.value)


def test_unsupported_joint_is_rejected(tmp_path):
    path = tmp_path / "prismatic.urdf"
    path.write_text(MINIMAL.format(kind="prismatic", limit=LIMIT, geometry=CYL))
    with pytest.raises(InputError, match="'j1' is prismatic.*only revolute"):
        PinocchioRobot.from_urdf(path)


def test_box_sphere_and_mesh_links_get_covering_capsules(tmp_path):
    box = '<box size="0.1 0.2 0.4"/>'
    path = tmp_path / "box.urdf"
    path.write_text(MINIMAL.format(kind="revolute", limit=LIMIT, geometry=box))
    robot = PinocchioRobot.from_urdf(path)
    a, b = robot._a_local[0], robot._b_local[0]
    # The long box axis is z: the capsule lies along it and holds the 8 corners.
    assert abs(abs((b - a)[2]) - np.linalg.norm(b - a)) < 1e-9
    corners = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.1, 0.1) for z in (-0.2, 0.2)])
    corners += [0, 0, 0.1]
    ab = b - a
    t = np.clip((corners - a) @ ab / (ab @ ab), 0, 1)
    assert np.all(np.linalg.norm(corners - (a + t[:, None] * ab), axis=1) <= robot.radii[0] + 1e-12)
    path.write_text(
        MINIMAL.format(kind="revolute", limit=LIMIT, geometry='<sphere radius="0.07"/>')
    )
    robot = PinocchioRobot.from_urdf(path)
    assert robot.radii[0] == 0.07 and np.allclose(robot._a_local, robot._b_local)


def test_example_robot_data_is_optional_and_locks_other_joints(tmp_path, monkeypatch):
    """With a stand-in example_robot_data module: names appear, non-revolute joints lock."""
    text = MINIMAL.format(kind="revolute", limit=LIMIT, geometry=CYL).replace(
        "</robot>",
        '<joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>'
        '<origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>' + LIMIT + "</joint>"
        '<link name="l2"><collision><geometry><box size="0.05 0.05 0.05"/></geometry>'
        "</collision></link></robot>",
    )
    path = tmp_path / "toy.urdf"
    path.write_text(text)

    def load(name):
        model = pin.buildModelFromUrdf(str(path))
        cmodel = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION)
        return types.SimpleNamespace(model=model, collision_model=cmodel, q0=np.array([0.2, 0.1]))

    fake = types.ModuleType("example_robot_data")
    fake.ROBOTS = {"toy": object}
    fake.load = load
    monkeypatch.setitem(sys.modules, "example_robot_data", fake)
    assert "erd:toy" in available()
    robot = load_robot("erd:toy")
    assert robot.nq == 1 and robot.n_links == 2 and robot.locked_joints == ("slide",)
    # The slide is locked at 0.1 m: the box link sits there.
    state = robot.state(np.zeros(1))
    np.testing.assert_allclose(state.p_world_ee, [0.1, 0.0, 0.4], atol=1e-12)
    with pytest.raises(UnknownNameError, match="erd:toy"):
        load_robot("erd:nope")
