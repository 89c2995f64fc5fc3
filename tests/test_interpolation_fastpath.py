"""The compiled on-line step and the cached active-set laws agree with the reference path.

Reference: the interpreted step (``ic.compiled = False``) with every QP solved by DAQP
(``qp.use_laws = False``). The fast path must give the same inputs and splits on random
admissible closed loops, return only splits that pass its own checks, and hand every failed
check to the interpreted path (which raises the named error, the state unchanged).
"""

import daqp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpvctrl import ArgumentError, DimensionError, NotInSetError
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.interpolation import (
    InterpolatingController,
    interpolation_design,
    random_admissible_signals,
)
from lpvctrl.interpolation.controller import CHECK_TOL, QP_PRIMAL_TOL
from lpvctrl.lmi import hinf_state_feedback

KB = np.array([[-0.47, -0.53]])


@pytest.fixture(scope="module")
def plant():
    return unstable_system()


@pytest.fixture(scope="module")
def design(plant):
    ka = hinf_state_feedback(plant).K
    return interpolation_design(plant, [ka, ka, ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
                                lam=15, nested=True)


@pytest.fixture(scope="module")
def vertices(design):
    return design.top.region().inner


def _reference_split(qp, x):
    """The QP (4.19) at x by a fresh DAQP solve (no workspace, no law)."""
    bu = qp.bb - qp.R @ x
    xi, _, flag, _ = daqp.solve(qp.H, qp.F @ x, qp.G, bu, qp.blow, qp.sense,
                                primal_tol=QP_PRIMAL_TOL)
    return (qp.E @ x + qp.N @ xi) if flag > 0 else None


def _set_laws(design, on: bool) -> None:
    for lev in design.levels:
        lev.qp.use_laws = on


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(w=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
       shrink=st.floats(0.05, 0.999), far=st.booleans())
def test_law_solution_is_the_qp_optimum(design, vertices, w, shrink, far):
    """At random states of S (a law learned at another random state first), the split of the
    law path equals the fresh DAQP optimum, satisfies Ŝ and Πx x̂ = x."""
    qp = design.top.qp
    rng = np.random.default_rng(int(1e6 * shrink))
    wts = np.asarray(w) + 1e-3
    idx = rng.choice(len(vertices), size=4, replace=False)
    x = shrink * (wts / wts.sum()) @ vertices[idx]
    if far:       # learn the law of the active set of another state first (stale law)
        qp.solve(0.9 * vertices[rng.integers(len(vertices))])
    before = qp.fast_solves
    xh, ok = qp.solve(x)
    assert ok
    ref = _reference_split(qp, x)
    assert ref is not None
    np.testing.assert_allclose(xh, ref, atol=1e-8 * max(1.0, float(np.abs(ref).max())))
    assert float(np.max(design.top.S_hat.A @ xh - design.top.S_hat.b)) <= CHECK_TOL
    np.testing.assert_allclose(design.top.ext.Pi_x @ xh, x, atol=1e-12)
    # a second solve at the same state is answered by the law DAQP just returned
    qp.solve(x)
    assert qp.fast_solves >= before + 1
    np.testing.assert_allclose(qp.v, xh @ design.top.P @ xh, rtol=1e-10, atol=1e-14)


def test_laws_are_used_and_every_law_state_passes_the_kkt_check(design, vertices, rng):
    """Along a slowly moving state the law path answers most solves; each answer satisfies the
    rows of Ŝ and has non-negative multipliers, and infeasible states are never answered."""
    qp = design.top.qp
    k = qp.fast_solves
    a, b = 0.95 * vertices[0], 0.95 * vertices[len(vertices) // 2]
    for t in np.linspace(0.0, 1.0, 200):
        x = (1 - t) * a + t * b
        xh, ok = qp.solve(x)
        assert ok and float(np.max(design.top.S_hat.A @ xh - design.top.S_hat.b)) <= CHECK_TOL
    assert qp.fast_solves - k >= 150
    # states outside S: no law may return a split (DAQP decides: infeasible)
    for v in vertices[:5]:
        xh, ok = qp.solve(1.05 * v)
        assert not ok and xh is None


@pytest.mark.parametrize("mode", ["type1", "type2", "type3"])
def test_compiled_step_agrees_with_the_interpreted_step(plant, design, vertices, mode, rng):
    """Same u and x̂ at every step of random admissible closed loops (two controllers on the
    same states; the reference interpreted and with DAQP only)."""
    fast = InterpolatingController(design=design, mode=mode)
    ref = InterpolatingController(design=design, mode=mode)
    ref.compiled = False
    n_fast = 0
    for _ in range(12):
        x = 0.999 * rng.dirichlet(np.full(len(vertices), 0.3)) @ vertices
        d, w = random_admissible_signals(rng, 40, 2, UNSTABLE_W, 1)
        fast.reset(x)
        _set_laws(design, False)
        ref.reset(x)
        _set_laws(design, True)
        dprev = None
        for k in range(40):
            before = sum(lev.qp.fast_solves for lev in design.levels)
            u = fast.step(x, dprev)
            n_fast += sum(lev.qp.fast_solves for lev in design.levels) > before \
                or mode == "type1"
            _set_laws(design, False)
            u_ref = ref.step(x, dprev)
            _set_laws(design, True)
            np.testing.assert_allclose(u, u_ref, atol=1e-8)
            np.testing.assert_allclose(fast.xhat, ref.xhat, atol=1e-8)
            assert fast.level == ref.level and fast.last.info["level"] == ref.last.info["level"]
            assert abs(u[0]) <= UNSTABLE_U[0] + 1e-9
            m = plant.evaluate(d[k])
            x = m.A @ x + m.B1 @ w[k] + m.B2 @ u
            dprev = d[k]
        assert fast.drops == ref.drops
    assert n_fast >= 0.8 * 12 * 40


def test_compiled_type1_refusals_are_the_interpreted_ones(design):
    """On the compiled path (float64 arrays after the first step) a NaN state, a δ off the
    simplex or a split leaving Ŝ raise the same errors, and leave the controller unchanged."""
    ic = InterpolatingController(design=design, mode="type1")
    x = np.array([0.1, 0.1])
    ic.reset(x)
    ic.step(x)
    xh, k = ic.xhat.copy(), ic.k
    for bad_x, d, err, match in [
        (np.array([np.nan, 0.1]), np.array([0.5, 0.5]), DimensionError, "^x contains NaN"),
        (x, np.array([np.nan, 0.5]), DimensionError, "delta_prev contains NaN"),
        (x, np.array([0.7, 0.7]), ArgumentError, "not in the unit simplex"),
        (np.array([4.9, 4.9]), np.array([0.5, 0.5]), NotInSetError, r"Type1 update \(4.20\)"),
    ]:
        with pytest.raises(err, match=match):
            ic.step(bad_x, d)
        np.testing.assert_array_equal(ic.xhat, xh)
        assert ic.k == k
    u = ic.step(x, np.array([0.5, 0.5]))          # and it goes on
    assert np.isfinite(u).all()


@pytest.mark.parametrize("mode", ["type2", "type3"])
def test_compiled_qp_refusals_are_the_interpreted_ones(design, mode):
    ic = InterpolatingController(design=design, mode=mode)
    x = np.array([0.1, 0.1])
    ic.reset(x)
    ic.step(x)
    xh, k = ic.xhat.copy(), ic.k
    for bad_x, d, err, match in [
        (np.array([np.inf, 0.1]), None, DimensionError, "^x contains NaN or inf"),
        (x, np.array([-0.5, 1.5]), ArgumentError, "not in the unit simplex"),
        (np.array([6.0, 0.0]), None, NotInSetError, "left S"),
        (np.array([1e300, 0.0]), None, NotInSetError, "left S"),
    ]:
        with pytest.raises(err, match=match):
            ic.step(bad_x, d)
        np.testing.assert_array_equal(ic.xhat, xh)
        assert ic.k == k


def test_non_contiguous_and_list_inputs_take_the_interpreted_path(design):
    """A strided view or a list gives the same input as a contiguous array."""
    ic = InterpolatingController(design=design, mode="type2")
    x = np.array([0.2, -0.1])
    ic.reset(x)
    ic.step(x)
    u1 = ic.step(x)
    strided = np.array([[0.2, 9.0], [-0.1, 9.0]])[:, 0]
    assert not strided.flags.c_contiguous
    np.testing.assert_allclose(ic.step(strided), u1, atol=1e-12)
    np.testing.assert_allclose(ic.step([0.2, -0.1]), u1, atol=1e-12)


def test_step_record_is_built_when_read(design):
    ic = InterpolatingController(design=design, mode="type2")
    x = np.array([0.2, -0.1])
    ic.reset(x)
    assert ic.last is None
    ic.step(x)
    u = ic.step(x)
    rec = ic.last
    assert rec is ic.last                           # built once
    assert rec.k == 1 and rec.mode == "type2" and rec.certified
    np.testing.assert_array_equal(rec.u, u)
    assert rec.info["level"] == design.top.n and rec.solve_time > 0
    np.testing.assert_array_equal(rec.info["xhat"], ic.xhat)


@pytest.mark.parametrize("mode", ["type1", "type2"])
def test_controller_contract_form_takes_the_compiled_path(plant, design, vertices, mode, rng):
    """``step(x, delta=δ(k))`` (how lpvctrl.sim.simulate calls a law) gives the inputs of
    ``step(x, delta_prev=δ(k−1))`` on the interpreted path, and is compiled after step 0."""
    fast = InterpolatingController(design=design, mode=mode)
    ref = InterpolatingController(design=design, mode=mode)
    ref.compiled = False
    x = 0.9 * rng.dirichlet(np.full(len(vertices), 0.3)) @ vertices
    d, w = random_admissible_signals(rng, 30, 2, UNSTABLE_W, 1)
    fast.reset(x)
    ref.reset(x)
    calls = {"n": 0}
    kernel = fast._fast_step

    def counted(*a):
        out = kernel(*a)
        calls["n"] += out is not None
        return out

    fast._fast_step = counted
    for k in range(30):
        u = fast.step(x, delta=d[k])
        np.testing.assert_allclose(u, ref.step(x, d[k - 1] if k else None), atol=1e-8)
        m = plant.evaluate(d[k])
        x = m.A @ x + m.B1 @ w[k] + m.B2 @ u
    assert calls["n"] >= 25
    with pytest.raises(ArgumentError, match="not in the unit simplex"):
        fast.step(x, delta=np.array([0.7, 0.7]))


def test_degenerate_active_sets_get_no_law(design):
    """Dependent rows (repeated, or more than the QP's variables) have no unique multipliers:
    no law, DAQP keeps deciding; a well-posed set's law holds its rows with equality."""
    qp = design.top.qp
    r = int(np.argmax(np.linalg.norm(qp.G, axis=1)))
    assert qp._law_of(np.array([r, r])) is None
    assert qp._law_of(np.arange(qp.nxi + 1)) is None
    flat = int(np.argmin(np.linalg.norm(qp.G, axis=1)))   # a row of Πx x̂ alone: G_r = 0
    if np.linalg.norm(qp.G[flat]) < 1e-12:
        assert qp._law_of(np.array([flat])) is None
    law, nA = qp._law_of(np.array([r]))
    assert nA == 1
    rows = law.T[qp.nh + qp.nu + nA:qp.nh + qp.nu + nA + len(qp.bb)]
    np.testing.assert_allclose(rows[r], 0.0, atol=1e-12)     # A_r x̂(x) − b_r ≡ 0
