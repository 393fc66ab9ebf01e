"""Closest points and distances against brute-force sampling."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import (
    brute_segment_segment,
    chain_self_distances,
    fk_joints,
    point_segment_distance,
    sample_segment,
)
from newtonapf.geometry.obstacles import Spheres
from newtonapf.geometry.proximity import World
from newtonapf.geometry.segments import closest_between_segments, closest_on_segments_to_points
from newtonapf.kinematics import PlanarChain

TINY = 1e-9
K = 2001  # samples per segment for point/segment brute force

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)


def vec(dim: int):
    return st.lists(coord, min_size=dim, max_size=dim).map(np.array)


@st.composite
def segment(draw, dim: int):
    """A segment, zero-length one time in five."""
    a = draw(vec(dim))
    b = a.copy() if draw(st.integers(0, 4)) == 0 else draw(vec(dim))
    return a, b


@st.composite
def segment_pair(draw, dim: int):
    """Two segments of a named kind: generic, degenerate, parallel, collinear, crossing."""
    kind = draw(
        st.sampled_from(
            ["generic", "degenerate1", "degenerate2", "both_points", "parallel",
             "collinear_overlap", "intersecting", "shared_end"]
        )
    )
    a1, b1 = draw(vec(dim)), draw(vec(dim))
    a2, b2 = draw(vec(dim)), draw(vec(dim))
    u = draw(st.floats(-1.5, 1.5))
    v = draw(st.floats(-1.5, 1.5))
    if kind == "degenerate1":
        b1 = a1.copy()
    elif kind == "degenerate2":
        b2 = a2.copy()
    elif kind == "both_points":
        b1, b2 = a1.copy(), a2.copy()
    elif kind == "parallel":
        b2 = a2 + u * (b1 - a1)
    elif kind == "collinear_overlap":
        # Parameter interval [lo, hi] along segment 1 meeting [0, 1].
        lo = draw(st.floats(-1.5, 1.0))
        hi = draw(st.floats(max(lo, 0.0), 2.5))
        if draw(st.booleans()):
            lo, hi = hi, lo
        a2 = a1 + lo * (b1 - a1)
        b2 = a1 + hi * (b1 - a1)
    elif kind == "intersecting":
        s = draw(st.floats(0.0, 1.0))
        x = a1 + s * (b1 - a1)
        e = b2 - a2
        a2 = x - abs(u) * e
        b2 = x + abs(v) * e
    elif kind == "shared_end":
        a2 = b1.copy()
    return kind, a1, b1, a2, b2


@settings(max_examples=150, deadline=None)
@given(dim=st.sampled_from([2, 3]), data=st.data())
def test_closest_on_segments_to_points_matches_sampling(dim, data):
    segs = data.draw(st.lists(segment(dim), min_size=1, max_size=4))
    pts = np.array(data.draw(st.lists(vec(dim), min_size=1, max_size=4)))
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    t, p = closest_on_segments_to_points(a, b, pts)
    assert np.all((t >= 0) & (t <= 1))
    # p is the point at parameter t, so its distance is attained on the segment.
    np.testing.assert_allclose(p, a[:, None] + t[..., None] * (b - a)[:, None], atol=1e-12)
    d = np.linalg.norm(p - pts[None], axis=-1)
    samples = sample_segment(a, b, K)  # (L, K, d)
    brute = np.linalg.norm(samples[:, None] - pts[None, :, None], axis=-1).min(axis=2)
    disc = np.linalg.norm(b - a, axis=1)[:, None] / (2 * (K - 1))
    assert np.all(d <= brute + TINY), (d, brute)
    assert np.all(d >= brute - disc - TINY), (d, brute, disc)


@settings(max_examples=300, deadline=None)
@given(dim=st.sampled_from([2, 3]), pair=st.data())
def test_closest_between_segments_matches_sampling(dim, pair):
    kind, a1, b1, a2, b2 = pair.draw(segment_pair(dim))
    s, t, p1, p2 = closest_between_segments(a1[None], b1[None], a2[None], b2[None])
    assert 0.0 <= s[0] <= 1.0 and 0.0 <= t[0] <= 1.0
    np.testing.assert_allclose(p1[0], a1 + s[0] * (b1 - a1), atol=1e-12)
    np.testing.assert_allclose(p2[0], a2 + t[0] * (b2 - a2), atol=1e-12)
    d = float(np.linalg.norm(p1[0] - p2[0]))
    brute, disc = brute_segment_segment(a1, b1, a2, b2)
    # Within 1e-6 rad of parallel the parallel branch may overestimate by up to about
    # 1e-6 of the length (pinned in the nearly-parallel test below); exact elsewhere.
    d1, d2 = b1 - a1, b2 - a2
    n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
    cross = np.linalg.norm(np.cross(np.append(d1, 0)[:3], np.append(d2, 0)[:3]))
    near_parallel = n1 > 0 and n2 > 0 and cross <= 2e-6 * n1 * n2
    slack = TINY + (1e-6 * (n1 + n2) if near_parallel else 0.0)
    assert d <= brute + slack, (kind, d, brute)
    assert d >= brute - disc - TINY, (kind, d, brute, disc)
    if kind in ("collinear_overlap", "intersecting", "shared_end"):
        assert d <= slack, (kind, d)


@settings(max_examples=100, deadline=None)
@given(dim=st.sampled_from([2, 3]), pair=st.data())
def test_closest_between_segments_is_symmetric(dim, pair):
    _, a1, b1, a2, b2 = pair.draw(segment_pair(dim))
    _, _, p1, p2 = closest_between_segments(a1[None], b1[None], a2[None], b2[None])
    _, _, q2, q1 = closest_between_segments(a2[None], b2[None], a1[None], b1[None])
    np.testing.assert_allclose(
        np.linalg.norm(p1 - p2), np.linalg.norm(q1 - q2), rtol=1e-9, atol=TINY
    )


def test_closest_between_segments_is_vectorised_pair_by_pair(rng):
    a1, b1, a2, b2 = (rng.normal(size=(50, 3)) for _ in range(4))
    _, _, p1, p2 = closest_between_segments(a1, b1, a2, b2)
    for i in range(50):
        _, _, q1, q2 = closest_between_segments(a1[i:i + 1], b1[i:i + 1], a2[i:i + 1],
                                                b2[i:i + 1])
        np.testing.assert_allclose(p1[i], q1[0], atol=1e-14)
        np.testing.assert_allclose(p2[i], q2[0], atol=1e-14)


def test_parallel_segments_known_distance():
    # Two horizontal unit segments 0.3 apart, overlapping in x: distance exactly 0.3.
    a1, b1 = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    a2, b2 = np.array([[0.5, 0.3]]), np.array([[1.5, 0.3]])
    _, _, p1, p2 = closest_between_segments(a1, b1, a2, b2)
    np.testing.assert_allclose(np.linalg.norm(p1 - p2), 0.3, atol=1e-15)
    # Parallel but disjoint along their axis: distance between the near ends.
    a2, b2 = np.array([[2.0, 0.3]]), np.array([[3.0, 0.3]])
    _, _, p1, p2 = closest_between_segments(a1, b1, a2, b2)
    np.testing.assert_allclose(np.linalg.norm(p1 - p2), np.hypot(1.0, 0.3), atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(dim=st.sampled_from([2, 3]), data=st.data())
def test_sphere_distances_match_sampling(dim, data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n_seg, n_sph = data.draw(st.integers(1, 5)), data.draw(st.integers(1, 5))
    a = rng.uniform(-1, 1, (n_seg, dim))
    b = a + rng.uniform(-1, 1, (n_seg, dim)) * data.draw(st.sampled_from([0.0, 1.0]))
    link_r = rng.uniform(0, 0.1, n_seg)
    centers = rng.uniform(-1.5, 1.5, (n_sph, dim))
    sph_r = rng.uniform(0, 0.2, n_sph)
    rho = Spheres(centers, sph_r).distances(a, b, link_r)
    samples = sample_segment(a, b, K)
    axis = np.linalg.norm(samples[:, None] - centers[None, :, None], axis=-1).min(axis=2)
    brute = axis - link_r[:, None] - sph_r[None]
    disc = np.linalg.norm(b - a, axis=1)[:, None] / (2 * (K - 1))
    assert rho.shape == (n_seg, n_sph)
    assert np.all(rho <= brute + TINY)
    assert np.all(rho >= brute - disc - TINY)


def test_sphere_contacts_agree_with_distances(rng):
    chain = PlanarChain(0.2, n_links=6, link_radius=0.02)
    state = chain.state(rng.uniform(-1, 1, 6))
    spheres = Spheres(rng.uniform(-0.5, 1.0, (8, 2)), rng.uniform(0, 0.1, 8))
    rho, c = spheres.contacts(state.seg_a, state.seg_b, chain.radii, reach=0.3, offset=5)
    np.testing.assert_allclose(
        rho, spheres.distances(state.seg_a, state.seg_b, chain.radii), atol=1e-14
    )
    expected = np.argwhere(rho < 0.3)
    assert len(c) == expected.shape[0] > 0
    np.testing.assert_array_equal(np.stack((c.link, c.obstacle - 5), 1), expected)
    sep = np.linalg.norm(c.point - c.other_point, axis=1)
    np.testing.assert_allclose(c.rho, sep - chain.radii[c.link] - spheres.radii[c.obstacle - 5])
    np.testing.assert_allclose(c.normal * sep[:, None], c.point - c.other_point, atol=1e-15)
    np.testing.assert_allclose(c.kappa, 1 / sep)
    # The control point lies on its link's axis.
    d = point_segment_distance(state.seg_a[c.link], state.seg_b[c.link], c.point)
    np.testing.assert_allclose(d, 0.0, atol=1e-14)


def _self_world(rng, n=12):
    chain = PlanarChain(rng.uniform(0.05, 0.15, n), link_radius=rng.uniform(0, 0.02, n))
    return chain, World(chain, [], self_collision=True)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), bend=st.floats(0.2, 2.5))
def test_world_self_distances_match_brute_force(seed, bend):
    rng = np.random.default_rng(seed)
    chain, world = _self_world(rng)
    q = rng.uniform(-bend, bend, chain.nq)
    state = chain.state(q)
    exact = world.proximity(state, 0.0, np.inf).self_rho  # every pair narrow-phased
    brute, disc = chain_self_distances(chain, q[None], world.pairs, k=401)
    assert np.all(exact <= brute[0] + TINY)
    assert np.all(exact >= brute[0] - disc - TINY)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    bend=st.floats(0.2, 2.5),
    reach=st.sampled_from([0.0, 0.02, 0.1]),
)
def test_broad_phase_self_rho_never_exceeds_true_distance(seed, bend, reach):
    rng = np.random.default_rng(seed)
    chain, world = _self_world(rng)
    q = rng.uniform(-bend, bend, chain.nq)
    prox = world.proximity(chain.state(q), 0.0, reach)
    true = world.proximity(chain.state(q), 0.0, np.inf).self_rho
    assert np.all(prox.self_rho <= true + 1e-12)
    # Pairs within reach are exact and are exactly the self contacts.
    near = true < reach
    np.testing.assert_allclose(prox.self_rho[near], true[near], atol=1e-12)
    got = {(int(a), int(b)) for a, b in zip(prox.self_contacts.link,
                                             prox.self_contacts.other_link, strict=True)}
    assert got == {tuple(map(int, p)) for p in world.pairs[near]}


def test_self_pairs_are_non_adjacent_links():
    chain = PlanarChain(0.1, n_links=6)
    pairs = {tuple(map(int, p)) for p in chain.self_pairs}
    assert pairs == {(i, j) for i in range(6) for j in range(i + 2, 6)}


def test_world_obstacle_rho_matches_exact_distance(rng):
    chain = PlanarChain(0.1, n_links=15, link_radius=0.01)
    q = rng.uniform(-1, 1, 15)
    centers = [rng.uniform(-1, 1, (4, 2)), rng.uniform(-1, 1, (3, 2))]
    radii = [rng.uniform(0, 0.1, 4), rng.uniform(0, 0.1, 3)]
    world = World(chain, [Spheres(c, r) for c, r in zip(centers, radii, strict=True)])
    prox = world.proximity(chain.state(q), 0.2, 0.0)
    j = fk_joints(chain.link_lengths, chain.base, q)
    allc, allr = np.concatenate(centers), np.concatenate(radii)
    exact = point_segment_distance(j[:-1, None], j[1:, None], allc[None]) - 0.01 - allr[None]
    np.testing.assert_allclose(prox.obstacle_rho, exact, atol=1e-12)
    # Obstacle indices run over both groups.
    np.testing.assert_array_equal(
        np.stack((prox.obstacle.link, prox.obstacle.obstacle), 1), np.argwhere(exact < 0.2)
    )


def test_nearly_parallel_segments_overestimate_is_below_one_micron_per_metre(rng):
    # Segments within 1e-6 rad of parallel take the parallel branch (s = 0, then t, then
    # s again), which is exact only for exactly parallel axes: the distance can come out
    # too large by up to |d1| sin(angle). Pin that bound so it cannot grow unnoticed.
    worst = 0.0
    for _ in range(300):
        dim = int(rng.choice([2, 3]))
        a1, b1, a2 = rng.uniform(-2, 2, (3, dim))
        d1 = b1 - a1
        perp = rng.normal(size=dim)
        perp -= (perp @ d1) / (d1 @ d1) * d1
        perp /= np.linalg.norm(perp)
        angle = 10 ** rng.uniform(-9, -5)
        b2 = a2 + (d1 + angle * np.linalg.norm(d1) * perp) * rng.uniform(-1.5, 1.5)
        _, _, p1, p2 = closest_between_segments(a1[None], b1[None], a2[None], b2[None])
        d = float(np.linalg.norm(p1 - p2))
        brute = min(brute_segment_segment(a1, b1, a2, b2)[0],
                    brute_segment_segment(a2, b2, a1, b1)[0])
        scale = np.linalg.norm(d1) + np.linalg.norm(b2 - a2)
        worst = max(worst, (d - brute) / scale)
    assert worst <= 1e-6, worst


def test_sphere_distances_near_contact_are_accurate(rng):
    # Centres within 1e-9..1e-2 m of a link axis, coordinates within 2 m. Active pairs
    # (contacts) must be exact; the all-pairs matrix may lose about half the digits to
    # the expanded |c - a - t ab|^2, which is 1e-7 m at this scale at most.
    worst_all = worst_contact = 0.0
    for _ in range(300):
        a = rng.uniform(-1, 1, (1, 2))
        b = a + rng.uniform(-1, 1, (1, 2))
        n = rng.normal(size=2)
        c = a + rng.uniform() * (b - a) + 10 ** rng.uniform(-9, -2) * n / np.linalg.norm(n)
        exact = point_segment_distance(a[0], b[0], c[0])
        sph = Spheres(c, 0.0)
        worst_all = max(worst_all, abs(sph.distances(a, b, np.zeros(1))[0, 0] - exact))
        rho, con = sph.contacts(a, b, np.zeros(1), reach=0.1, offset=0)
        worst_contact = max(worst_contact, abs(con.rho[0] - exact), abs(rho[0, 0] - exact))
    assert worst_contact <= 1e-14, worst_contact
    assert worst_all <= 1e-7, worst_all
