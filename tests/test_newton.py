"""The damped Newton step (eq. 2) and its damping rule."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag, orth

from conftest import build_problem, random_cluttered_scene
from newtonapf.assembly import Model
from newtonapf.errors import InputError
from newtonapf.kernels.linalg import FIRST_TRIAL, LANCZOS_STEPS, RATIO
from newtonapf.kinematics import PlanarChain
from newtonapf.solver.newton import Damping, newton_step

DAMPINGS = (
    Damping(),
    Damping(shift=3.0, epsilon=0.0, lambda_max=0.0, floor=1e-6),
    Damping(shift=1.5, epsilon=10.0, lambda_max=0.5, floor=1e-3),  # DLS term always on
)


def synthetic_model(rng, nq, blocks, kind, curvature=False):
    """A factored model H = B^T D B with task blocks of the given sizes.

    kind: ``pd`` (every block positive definite), ``indefinite`` (some negative
    curvature, as next to an obstacle) or ``nsd`` (every block negative semidefinite).
    """
    mats = []
    for i, k in enumerate(blocks):
        a = rng.normal(size=(k, k))
        s = a @ a.T + 0.1 * np.eye(k)
        if kind == "nsd" or (kind == "indefinite" and i % 2 == 1):
            s = -s
        if kind == "indefinite" and k > 1 and i % 2 == 0:
            w, v = np.linalg.eigh(s)
            w[0] = -abs(w[0]) - 0.5  # a mixed block, like u'' n n^T + u' kappa (I - n n^T)
            s = (v * w) @ v.T
        mats.append(s)
    d = block_diag(*mats)
    b = rng.normal(size=(sum(blocks), nq))
    y = rng.normal(size=sum(blocks))
    c = None
    if curvature:
        c = rng.normal(size=(nq, nq))
        c = 0.5 * (c + c.T)
    return Model(value=0.0, g=b.T @ y, rows=b, drows=d @ b, curvature=c,
                 scale=float(rng.uniform(0.5, 50.0)))


def reference_spectrum(model):
    """Eigenvalues of H on range(B^T) (low-rank path) or of H (dense path), ascending."""
    h = model.hessian
    if model.curvature is None and model.rows.shape[0] < model.g.size:
        u = orth(model.rows.T)
        return np.linalg.eigvalsh(u.T @ h @ u)
    return np.linalg.eigvalsh(h)


def expected_lambda(damping, w, scale):
    """The rule of :class:`Damping`: a floor, the PD shift, and the DLS term.

    ``lambda = floor s + shift max(0, -mu_min)
    + lambda_max s (1 - (sigma_min / (epsilon s))^2)`` when ``sigma_min < epsilon s``,
    with ``s`` the model's scale and ``sigma_min = min |mu|``.
    """
    lam = damping.floor * scale + damping.shift * max(0.0, -w[0])
    sigma_min = np.abs(w).min()
    eps = damping.epsilon * scale
    if sigma_min < eps:
        lam += damping.lambda_max * scale * (1 - (sigma_min / eps) ** 2)
    return lam


CASES = [
    (15, (2, 2, 1, 2), "pd"),
    (15, (2, 2, 1, 2), "indefinite"),
    (15, (2, 1, 2), "nsd"),
    (60, (2,) * 10, "indefinite"),
    (8, (2,) * 6, "indefinite"),  # K = 12 >= nq: dense path
    (8, (2,) * 6, "pd"),
]


@pytest.mark.parametrize(("nq", "blocks", "kind"), CASES)
@pytest.mark.parametrize("damping", DAMPINGS)
def test_step_equals_dense_solve_with_its_lambda(nq, blocks, kind, damping, rng):
    for _ in range(3):
        model = synthetic_model(rng, nq, blocks, kind)
        step = newton_step(model, damping)
        h = model.hessian
        dense = np.linalg.solve(h + step.damping * np.eye(nq), -model.g)
        np.testing.assert_allclose(step.dq, dense, rtol=1e-8, atol=1e-12 * np.abs(dense).max())


def check_safeguarded_lambda(damping, model, step, extra=0.0):
    """The safeguarded rule: ``lambda_0 + shift t`` with ``t* <= t <= RATIO t*``.

    ``t* = max(0, -mu_min)`` of the dense H from eigvalsh; lambda_0 alone when
    ``H + lambda_0 I`` is positive definite.
    """
    lam0 = damping.floor * model.scale + extra
    t_true = -np.linalg.eigvalsh(model.hessian)[0]
    if t_true < lam0 * (1 - 1e-9):
        np.testing.assert_allclose(step.damping, lam0, rtol=1e-12)
        assert step.bracket is None
        return
    t = (step.damping - lam0) / damping.shift
    assert t >= t_true * (1 - 1e-9), (t, t_true)
    assert t <= RATIO * t_true * (1 + 1e-9), (t, t_true)
    lo, hi = step.bracket
    assert lo <= t_true * (1 + 1e-9) and t_true <= hi * (1 + 1e-9)
    np.testing.assert_allclose(hi, t, rtol=1e-12)


@pytest.mark.parametrize(("nq", "blocks", "kind"), CASES)
@pytest.mark.parametrize("damping", DAMPINGS)
def test_lambda_follows_documented_rule(nq, blocks, kind, damping, rng):
    model = synthetic_model(rng, nq, blocks, kind)
    step = newton_step(model, damping)
    w = reference_spectrum(model)
    if damping.lambda_max == 0.0:
        check_safeguarded_lambda(damping, model, step)
    else:
        expected = expected_lambda(damping, w, model.scale)
        np.testing.assert_allclose(step.damping, expected, rtol=1e-8, atol=1e-12)
    if kind == "pd":
        assert step.damping <= (damping.floor + damping.lambda_max) * model.scale * (1 + 1e-12)
        assert step.damping >= damping.floor * model.scale
    else:
        assert w[0] < 0  # the case is really indefinite
        assert step.damping >= damping.shift * abs(w[0])


def test_reported_spectrum_is_on_span_of_task_rows(rng):
    damping = Damping(lambda_max=0.1)  # > 0: no Cholesky shortcut, a spectrum is reported
    for nq, blocks in ((15, (2, 2, 2, 1)), (15, (2, 2, 1)), (30, (2,) * 8)):
        model = synthetic_model(rng, nq, blocks, "pd")
        step = newton_step(model, damping)
        w = reference_spectrum(model)
        np.testing.assert_allclose((step.mu_min, step.mu_max), (w[0], w[-1]), rtol=1e-9)


def test_no_dls_damping_when_repulsion_dominates_a_well_conditioned_h(rng):
    damping = Damping(lambda_max=0.2)
    for _ in range(5):
        m = synthetic_model(rng, 15, (2, 2, 2, 1), "pd")  # K = 7 of nq = 15
        # Repulsion curvature 1e4 times the goal's, as next to an obstacle.
        model = Model(value=0.0, g=m.g, rows=m.rows, drows=1e4 * m.drows, curvature=None, scale=1.0)
        w = reference_spectrum(model)
        assert w[0] > damping.epsilon * model.scale  # far from singular on the span
        step = newton_step(model, damping)
        np.testing.assert_allclose(step.damping, damping.floor * model.scale, rtol=1e-6)


def test_dls_term_grows_as_smallest_eigenvalue_falls(rng):
    # Two models identical but for the size of one eigenvalue, both positive definite:
    # lambda must rise as sigma_min drops below epsilon * scale, up to lambda_max * scale.
    damping = Damping(epsilon=0.1, lambda_max=0.2, floor=1e-9)
    b = np.linalg.qr(rng.normal(size=(12, 3)))[0].T  # orthonormal rows: H's spectrum is d
    lams = []
    for small in (1.0, 0.08, 0.05, 0.01, 0.0001):
        d = np.diag([small, 2.0, 3.0])
        model = Model(value=0.0, g=b.T @ np.ones(3), rows=b, drows=d @ b, curvature=None, scale=1.0)
        lams.append(newton_step(model, damping).damping)
    lams = np.array(lams)
    assert lams[0] == pytest.approx(1e-9)  # sigma_min above epsilon: floor only
    assert np.all(np.diff(lams) > 0)
    assert lams[-1] == pytest.approx(0.2, rel=1e-6)


@pytest.mark.parametrize(("nq", "blocks", "kind"), [c for c in CASES if c[2] != "pd"])
@pytest.mark.parametrize("damping", DAMPINGS)
def test_damped_hessian_is_positive_definite_for_indefinite_h(nq, blocks, kind, damping, rng):
    model = synthetic_model(rng, nq, blocks, kind)
    h = model.hessian
    assert np.linalg.eigvalsh(h)[0] < 0
    step = newton_step(model, damping)
    mu_min = np.linalg.eigvalsh(h)[0]
    w = np.linalg.eigvalsh(h + step.damping * np.eye(nq))
    assert w[0] > 0
    # The most negative direction ends with curvature lambda - |mu_min|
    # >= (shift - 1) |mu_min|, not ~0.
    np.testing.assert_allclose(w[0], step.damping - abs(mu_min), rtol=1e-6)
    assert w[0] >= (damping.shift - 1) * abs(mu_min) * (1 - 1e-9)
    assert model.g @ step.dq < 0  # a descent direction


@pytest.mark.parametrize("kind", ("pd", "indefinite"))
def test_curvature_path_equals_dense_solve(kind, rng):
    model = synthetic_model(rng, 15, (2, 2, 1), kind, curvature=True)
    step = newton_step(model, Damping())
    h = model.hessian
    w = np.linalg.eigvalsh(h)
    np.testing.assert_allclose((step.mu_min, step.mu_max), (w[0], w[-1]), rtol=1e-9)
    np.testing.assert_allclose(step.damping, expected_lambda(Damping(), w, model.scale),
                               rtol=1e-9)
    dense = np.linalg.solve(h + step.damping * np.eye(15), -model.g)
    np.testing.assert_allclose(step.dq, dense, rtol=1e-8)
    assert np.linalg.eigvalsh(h + step.damping * np.eye(15))[0] > 0


def test_zero_gradient_gives_zero_step(rng):
    model = synthetic_model(rng, 10, (2, 2), "indefinite")
    zero = Model(value=model.value, g=np.zeros(10), rows=model.rows, drows=model.drows)
    step = newton_step(zero, Damping())
    assert np.all(step.dq == 0)
    # Also from a real problem: at the goal with nothing near, g is exactly zero.
    chain = PlanarChain(0.1, n_links=8)
    q = rng.uniform(-0.5, 0.5, 8)
    sc = build_problem(chain, np.array([[40.0, 40.0]]), 0.1, chain.state(q).p_world_ee, q)
    model = sc.problem.model(sc.problem.evaluate(q))
    assert np.all(model.g == 0)
    assert np.all(newton_step(model, Damping()).dq == 0)


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_real_problem_low_rank_step_equals_dense_solve(seed):
    # Few circles, short influence: K < nq so the reduced eigenproblem is used.
    sc = random_cluttered_scene(
        np.random.default_rng(seed), n_links=30, n_obstacles=2, min_active=1,
        min_self_active=0, joint_limit=None, bend=0.5,
    )
    ev = sc.problem.evaluate(sc.q0)
    model = sc.problem.model(ev)
    assert model.curvature is None and 0 < model.rows.shape[0] < 30
    step = newton_step(model, Damping())
    h = model.hessian
    dense = np.linalg.solve(h + step.damping * np.eye(30), -model.g)
    np.testing.assert_allclose(step.dq, dense, rtol=1e-7, atol=1e-12 * np.abs(dense).max())
    assert np.linalg.eigvalsh(h + step.damping * np.eye(30))[0] > 0
    assert model.g @ step.dq < 0


def _rank_deficient_model():
    """Three task rows spanning only two directions (a repeated row), H PD on that span.

    A planar link with two obstacle contacts gives exactly this: its 4 rows lie in a
    3-dimensional space, so B has fewer independent rows than rows.
    """
    r1 = np.zeros(10)
    r1[:4] = 1.0
    r2 = np.zeros(10)
    r2[2:7] = [1.0, -1.0, 2.0, 0.5, 1.0]
    b = np.stack((r1, r1, r2))
    d = np.diag([1.0, 1.0, 1.0])
    g = b.T @ np.array([1.0, 0.5, -1.0])
    return Model(value=0.0, g=g, rows=b, drows=d @ b, curvature=None, scale=1.0)


def test_rank_deficient_rows_keep_step_in_span_of_task_rows():
    model = _rank_deficient_model()
    step = newton_step(model, Damping())
    # Exact reference in an orthonormal basis of range(B^T) (2-dimensional here).
    u = orth(model.rows.T)
    h = u.T @ model.hessian @ u
    ref = -u @ np.linalg.solve(h + step.damping * np.eye(2), u.T @ model.g)
    # A floor-sized lambda amplifies rounding along the null directions of the reduced
    # problem by ~1 / (floor scale): 1e-6 relative is what that leaves.
    np.testing.assert_allclose(step.dq, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())


def test_damping_uses_spectrum_on_span_of_task_rows_when_rows_are_dependent():
    # Dependent rows (two contacts on one planar link) add directions to range(Q) that
    # are outside the span of the task rows; they must not count as a singularity.
    model = _rank_deficient_model()
    damping = Damping(epsilon=0.1, lambda_max=0.1, floor=1e-9)
    w = reference_spectrum(model)  # eigenvalues on range(B^T): 2 of them, both >= 1
    assert w.size == 2 and w[0] > damping.epsilon * model.scale
    step = newton_step(model, damping)
    np.testing.assert_allclose(step.damping, expected_lambda(damping, w, model.scale), rtol=1e-6)


def _near_stretched_step(bend, damping):
    chain = PlanarChain(0.1, n_links=15)
    q = chain.upright()
    q[1:] += bend
    sc = build_problem(chain, np.array([[50.0, 50.0]]), 0.0, np.array([0.7, 0.6]), q,
                       self_collision=False)
    model = sc.problem.model(sc.problem.evaluate(q))
    return model, newton_step(model, damping)


def test_dls_damping_is_full_close_to_the_stretched_pose():
    damping = Damping(lambda_max=0.2)
    for bend in (1e-3, 1e-4, 1e-5, 1e-6):
        model, step = _near_stretched_step(bend, damping)
        assert step.damping == pytest.approx(0.2 * model.scale, rel=1e-3)
        assert np.linalg.norm(step.dq) < 1.0


def test_dls_damping_keeps_growing_as_the_pose_approaches_singular():
    # The rule: damping grows as sigma_min falls. Bends from 1e-6 down to 1e-8 rad bring
    # the chain closer to the stretched (singular) pose, so lambda must not drop.
    damping = Damping(lambda_max=0.2)
    lams, norms = [], []
    for bend in (1e-6, 1e-7, 3e-8, 1e-8):
        model, step = _near_stretched_step(bend, damping)
        lams.append(step.damping / model.scale)
        norms.append(np.linalg.norm(step.dq))
    assert np.all(np.diff(lams) >= -1e-12), lams
    assert max(norms) < 1.0, norms


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"shift": 1.0}, "solver.damping.shift"),
        ({"shift": np.nan}, "solver.damping.shift"),
        ({"epsilon": -0.1}, "solver.damping.epsilon"),
        ({"lambda_max": np.nan}, "solver.damping.lambda_max"),
        ({"floor": 0.0}, "solver.damping.floor"),
        ({"floor": np.inf}, "solver.damping.floor"),
    ],
)
def test_damping_rejects_invalid_parameters(kwargs, key):
    with pytest.raises(InputError) as info:
        Damping(**kwargs)
    assert info.value.field == key
    assert key in str(info.value)


# --------------------------------------------------------------------------------------
# The safeguarded rule (lambda_max = 0): Cholesky tests only, on both backends.
# --------------------------------------------------------------------------------------

SAFEGUARDED = (Damping(lambda_max=0.0), Damping(shift=3.0, lambda_max=0.0, floor=1e-6))
BACKENDS = ("numpy", "numba")


def random_h_model(rng, nq, kind, curvature=False):
    """A model of every kind of H the rule meets: SPD, indefinite, singular (K < nq)."""
    if kind == "spd":
        return synthetic_model(rng, nq, (2,) * (nq // 2 + 1), "pd", curvature)
    if kind == "singular":  # PSD of rank < nq
        return synthetic_model(rng, nq, (2,) * max(1, nq // 4), "pd", curvature)
    if kind == "singular_indefinite":
        return synthetic_model(rng, nq, (2,) * max(1, nq // 4), "indefinite", curvature)
    if kind == "nsd":
        return synthetic_model(rng, nq, (2,) * max(1, nq // 3), "nsd", curvature)
    return synthetic_model(rng, nq, (2,) * (nq // 2 + 1), "indefinite", curvature)


KINDS = ("spd", "indefinite", "singular", "singular_indefinite", "nsd")


def assert_same_step(model, ref, fast):
    """Two steps agree to 1e-9 relative: componentwise, or in the energy norm when
    ``H + lambda I`` is too ill-conditioned for that to mean anything.

    A singular H damped by the floor alone has condition ~1 / floor (1e9 by default):
    two backward-stable solves then differ by ~1e-7 relative along H's null
    directions, which change no active potential. The energy norm
    ``|e|_A = sqrt(e^T A e)`` weighs those by sqrt(lambda) and still sees every error
    that matters; the model decrease g . dq is compared too.
    """
    a = model.hessian + ref.damping * np.eye(model.g.size)
    w = np.linalg.eigvalsh(a)
    e = fast.dq - ref.dq
    if w[-1] <= 1e6 * w[0]:
        np.testing.assert_allclose(fast.dq, ref.dq, rtol=1e-9, atol=1e-9 * np.abs(ref.dq).max())
    else:
        assert np.sqrt(e @ a @ e) <= 1e-9 * np.sqrt(ref.dq @ a @ ref.dq)
    np.testing.assert_allclose(model.g @ fast.dq, model.g @ ref.dq, rtol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("nq", (1, 2, 7, 15, 40, 120))
@pytest.mark.parametrize("damping", SAFEGUARDED)
def test_safeguarded_backends_agree_step_for_step(kind, nq, damping, rng):
    for trial in range(3):
        model = random_h_model(rng, nq, kind, curvature=trial == 2)
        extra = 0.0 if trial == 0 else float(rng.uniform(0, 0.1)) * model.scale
        ref = newton_step(model, damping, extra, backend="numpy")
        fast = newton_step(model, damping, extra, backend="numba")
        np.testing.assert_allclose(fast.damping, ref.damping, rtol=1e-9)
        assert_same_step(model, ref, fast)
        assert fast.factorizations == ref.factorizations
        assert (fast.bracket is None) == (ref.bracket is None)
        if ref.bracket is not None:
            np.testing.assert_allclose(fast.bracket, ref.bracket, rtol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("damping", SAFEGUARDED)
def test_safeguarded_shift_lies_in_documented_bracket(backend, kind, damping, rng):
    for nq in (1, 3, 8, 15, 33, 80):
        for trial in range(2):
            model = random_h_model(rng, nq, kind, curvature=trial == 1)
            extra = float(rng.uniform(0, 1e-3)) * model.scale
            step = newton_step(model, damping, extra, backend=backend)
            check_safeguarded_lambda(damping, model, step, extra)
            h = model.hessian
            lam_eig = np.linalg.eigvalsh(h + step.damping * np.eye(nq))
            assert lam_eig[0] > 0  # positive definite
            mu_min = np.linalg.eigvalsh(h)[0]
            # Never less margin than today's exact rule: lambda - |mu_min| >= (shift - 1)|mu_min|.
            if mu_min < 0:
                assert lam_eig[0] >= (damping.shift - 1) * abs(mu_min) * (1 - 1e-9)
            # The step solves (H + lambda I) dq = -g.
            res = (h + step.damping * np.eye(nq)) @ step.dq + model.g
            assert np.abs(res).max() <= 1e-9 * np.abs(model.g).max()
            assert model.g @ step.dq < 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_safeguarded_positive_definite_h_gets_the_floor(backend, rng):
    damping = Damping(lambda_max=0.0, floor=1e-6)
    for nq in (1, 5, 30):
        model = random_h_model(rng, nq, "spd")
        assert np.linalg.eigvalsh(model.hessian)[0] > 0
        step = newton_step(model, damping, backend=backend)
        assert step.damping == damping.floor * model.scale
        assert step.factorizations == 1 and step.bracket is None
        assert step.mu_min is None and step.mu_max is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_safeguarded_search_is_tight_when_lanczos_spans_everything(backend, rng):
    # Up to LANCZOS_STEPS joints the Krylov space is all of R^nq, the estimate is exact,
    # and the first trial at FIRST_TRIAL times it succeeds: three factorisations in all.
    damping = Damping(lambda_max=0.0)
    for nq in (2, 9, LANCZOS_STEPS):
        for _ in range(4):
            model = random_h_model(rng, nq, "indefinite")
            step = newton_step(model, damping, backend=backend)
            t_true = -np.linalg.eigvalsh(model.hessian)[0]
            t = (step.damping - damping.floor * model.scale) / damping.shift
            assert t_true <= t <= FIRST_TRIAL * t_true * (1 + 1e-9)
            assert step.factorizations == 3


def test_safeguarded_rule_computes_no_spectrum(rng, monkeypatch):
    import newtonapf.solver.newton as newton

    def forbidden(*args, **kwargs):
        raise AssertionError("an eigendecomposition was computed")

    models = [random_h_model(rng, nq, kind) for kind in KINDS for nq in (4, 40)]
    for name in ("_eigh", "_eigvalsh", "_span_basis"):
        monkeypatch.setattr(newton, name, forbidden)
    monkeypatch.setattr(np.linalg, "eigh", forbidden)
    monkeypatch.setattr(np.linalg, "eigvalsh", forbidden)
    damping = Damping(lambda_max=0.0)
    for model in models:
        for backend in BACKENDS:
            assert np.all(np.isfinite(newton_step(model, damping, backend=backend).dq))
    with pytest.raises(AssertionError, match="eigendecomposition"):  # the patch is live
        newton_step(models[1], Damping(lambda_max=0.1), backend="numpy")


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_safeguarded_backends_agree_on_real_problems(seed):
    sc = random_cluttered_scene(np.random.default_rng(seed), n_links=30, n_obstacles=8,
                                joint_limit=None)
    model = sc.problem.model(sc.problem.evaluate(sc.q0))
    damping = Damping(lambda_max=0.0)
    ref = newton_step(model, damping, backend="numpy")
    fast = newton_step(model, damping, backend="numba")
    assert_same_step(model, ref, fast)
    check_safeguarded_lambda(damping, model, ref)


def test_unknown_backend_is_rejected(rng):
    from newtonapf.errors import UnknownNameError

    model = random_h_model(rng, 5, "indefinite")
    with pytest.raises(UnknownNameError):
        newton_step(model, Damping(lambda_max=0.0), backend="fortran")


@pytest.mark.parametrize(("n", "top"), ((60, 1e3), (200, 1e6)))
def test_safeguarded_search_when_lanczos_falls_short(n, top, rng):
    # The lowest eigenvalue -1 sits next to a cluster starting at -0.99, under a spread
    # up to ``top``: 20 Lanczos steps leave it short by a fraction of a percent, the
    # first trial fails, and the search must still end inside its bracket.
    mu = np.concatenate(([-1.0], np.linspace(-0.99, top, n - 1)))
    q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    h = (q * mu) @ q.T
    h = 0.5 * (h + h.T)
    model = Model(value=0.0, g=rng.normal(size=n), rows=np.eye(n), drows=h, scale=1.0)
    damping = Damping(lambda_max=0.0)
    steps = [newton_step(model, damping, backend=b) for b in BACKENDS]
    for step in steps:
        check_safeguarded_lambda(damping, model, step)
        assert step.factorizations > 3  # the first trial failed
        lo, hi = step.bracket
        assert lo < 1.0 / FIRST_TRIAL
    assert_same_step(model, *steps)


@pytest.mark.parametrize("backend", BACKENDS)
def test_safeguarded_non_finite_hessian_raises_a_numerical_error(backend, rng):
    model = random_h_model(rng, 6, "indefinite")
    bad = model.drows.copy()
    bad[0, 0] = np.nan
    broken = Model(value=0.0, g=model.g, rows=model.rows, drows=bad, scale=model.scale)
    with pytest.raises(FloatingPointError):
        newton_step(broken, Damping(lambda_max=0.0), backend=backend)
