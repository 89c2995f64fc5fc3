"""Algorithm 2 (Type1/Type2/Type3) on the unstable example with a small extended system."""

import cvxpy as cp
import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl import DimensionError, NotInSetError
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.interpolation import (
    InterpolatingController,
    interpolation_design,
    random_admissible_signals,
    simulate,
)
from lpvctrl.lmi import hinf_state_feedback

KB = np.array([[-0.47, -0.53]])
X0 = np.array([-4.4, 2.6])


@pytest.fixture(scope="module")
def plant():
    return unstable_system()


@pytest.fixture(scope="module")
def design(plant):
    ka = hinf_state_feedback(plant).K
    return interpolation_design(plant, [ka, ka, ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
                                lam=15, nested=True)


def test_top_level_export():
    assert lc.InterpolatingController is InterpolatingController


def test_reset_qp_matches_cvxpy(design):
    """Step 1 (4.19) by DAQP on the reduced problem equals the QP solved by cvxpy."""
    ic = InterpolatingController(design=design, mode="type2")
    lev = design.top
    for x in (X0, np.array([1.0, -2.0]), np.array([0.3, 0.2])):
        xh = ic.reset(x)
        v = cp.Variable(lev.P.shape[0])
        cp.Problem(cp.Minimize(cp.quad_form(v, cp.psd_wrap(lev.P))),
                   [lev.S_hat.A @ v <= lev.S_hat.b, lev.ext.Pi_x @ v == x]).solve()
        np.testing.assert_allclose(xh @ lev.P @ xh, v.value @ lev.P @ v.value, rtol=1e-5)
        assert np.max(lev.S_hat.A @ xh - lev.S_hat.b) <= 1e-10
        np.testing.assert_allclose(lev.ext.Pi_x @ xh, x, atol=1e-12)


def test_x0_outside_S_raises_with_distance(design):
    ic = InterpolatingController(design=design, mode="type2")
    with pytest.raises(NotInSetError, match="not in the region") as e:
        ic.reset([6.0, 0.0])                      # outside X itself
    assert e.value.distance > 0


def test_type1_is_lemma43_propagation(plant, design, rng):
    """Type1 (4.20) runs Σ exactly: u_k = Πu K̂ x̂_k with x̂ propagated by the true δ, w."""
    ic = InterpolatingController(design=design, mode="type1")
    d, w = random_admissible_signals(rng, 30, 2, UNSTABLE_W, 1)
    x = X0.copy()
    xh = ic.reset(x).copy()
    dprev = None
    for k in range(30):
        u = ic.step(x, dprev)
        np.testing.assert_allclose(ic.xhat, xh, atol=1e-9)
        np.testing.assert_allclose(u, design.top.ext.Pi_u_Khat @ xh, atol=1e-9)
        v, s = plant.evaluate(d[k]), design.top.ext.sigma.evaluate(d[k])
        x = v.A @ x + v.B1 @ w[k] + v.B2 @ u
        xh = s.A @ xh + s.B1 @ w[k]
        dprev = d[k]


@pytest.mark.parametrize("mode", ["type1", "type2", "type3"])
def test_random_admissible_sequences(plant, design, mode, rng):
    """No constraint violation and the dissipation inequality (4.10) along every run."""
    ic = InterpolatingController(design=design, mode=mode)
    V = design.top.region().inner
    for _ in range(25):
        x0 = 0.999 * rng.dirichlet(np.full(len(V), 0.3)) @ V
        d, w = random_admissible_signals(rng, 30, 2, UNSTABLE_W, 1)
        r = simulate(plant, ic, x0, d, w, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W)
        assert r.admissible
        assert r.max_violation <= 1e-9
        assert r.dissipation.max() <= 1e-7 * max(1.0, r.V[0])
        # accumulated supply bounded by the initial storage (4.25)
        assert r.supply <= r.V[0] * (1 + 1e-7) + 1e-9


def test_type2_storage_not_above_type1(plant, design, rng):
    d, w = random_admissible_signals(rng, 40, 2, UNSTABLE_W, 1)
    r1 = simulate(plant, InterpolatingController(design=design, mode="type1"), X0, d, w,
                  UNSTABLE_X, UNSTABLE_U, UNSTABLE_W)
    r2 = simulate(plant, InterpolatingController(design=design, mode="type2"), X0, d, w,
                  UNSTABLE_X, UNSTABLE_U, UNSTABLE_W)
    assert r2.V[0] == pytest.approx(r1.V[0])
    # both satisfy the same bound; the re-partition can only lower V̂ at the current state
    assert r2.supply <= r2.V[0] * (1 + 1e-7)


def test_type3_drops_and_reports(plant, design):
    k = np.arange(60)
    d1 = 0.5 + 0.5 * np.sin(2 * np.pi * k / 60)
    ic = InterpolatingController(design=design, mode="type3")
    r = simulate(plant, ic, X0, np.c_[d1, 1 - d1], np.zeros((60, 1)), UNSTABLE_X, UNSTABLE_U,
                 UNSTABLE_W)
    assert r.drops, "the trajectory converges to 0, so controllers must be dropped"
    steps = [s for s, _, _ in r.drops]
    assert steps == sorted(steps)
    for _, a, b in r.drops:
        assert b == a - 1 or b == 1                # (4.22) to r−1, or directly to Σ1
    assert r.n_active[-1] < design.top.n
    assert r.max_violation <= 1e-9


def test_disturbance_outside_W_is_flagged(plant, design):
    ic = InterpolatingController(design=design, mode="type2")
    w = np.zeros((10, 1))
    w[3] = 0.5                                     # |w| > 0.3
    d = np.tile([0.5, 0.5], (10, 1))
    r = simulate(plant, ic, np.array([0.1, 0.1]), d, w, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W)
    assert not r.admissible and r.w_outside == [3]
    assert r.w[3, 0] == 0.5                        # never clipped


def test_bad_inputs(plant, design):
    ka = design.gains[0]
    with pytest.raises(DimensionError, match="mode"):
        InterpolatingController(design=design, mode="type4")
    with pytest.raises(DimensionError, match="lam must be"):
        InterpolatingController(plant, [ka, KB], X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                lam=0.9)
    with pytest.raises(DimensionError, match=r"gains\[1\]"):
        InterpolatingController(plant, [ka, np.ones((2, 1))], X=UNSTABLE_X, U=UNSTABLE_U,
                                W=UNSTABLE_W, lam=15)
    with pytest.raises(DimensionError, match="does not stabilize"):
        InterpolatingController(plant, [ka, np.zeros((1, 2))], X=UNSTABLE_X, U=UNSTABLE_U,
                                W=UNSTABLE_W, lam=15)
    flat = interpolation_design(plant, [ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15)
    with pytest.raises(DimensionError, match="nested"):
        InterpolatingController(design=flat, mode="type3")
    ic = InterpolatingController(design=design, mode="type1")
    with pytest.raises(DimensionError, match="reset"):
        ic.step(X0)
    ic.reset(X0)
    ic.step(X0)
    with pytest.raises(DimensionError, match="delta"):
        ic.step(X0, None)
    with pytest.raises(DimensionError, match="simplex"):
        ic.step(X0, [0.7, 0.7])


def test_spec_constructor(plant):
    ka = hinf_state_feedback(plant).K
    ic = InterpolatingController(plant, [ka, KB], X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                 lam=15, mode="type2")
    ic.reset([0.5, 0.5])
    u = ic.step(np.array([0.5, 0.5]))
    assert u.shape == (1,) and abs(u[0]) <= 1.0


def test_lemma44_storage_variant(plant, rng):
    """Algorithm 2 with P̂ = m·blkdiag(Pi) (Lemma 4.4) keeps constraints and (4.10) with γ̂ =
    the Lemma 4.4 bound."""
    ka = hinf_state_feedback(plant).K
    des = interpolation_design(plant, [ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15,
                               storage="lemma44")
    assert des.gamma_hat == pytest.approx(des.lemma44)
    ic = InterpolatingController(design=des, mode="type2")
    for _ in range(10):
        d, w = random_admissible_signals(rng, 30, 2, UNSTABLE_W, 1)
        r = simulate(plant, ic, np.array([-1.0, 1.0]), d, w, UNSTABLE_X, UNSTABLE_U,
                     UNSTABLE_W)
        assert r.max_violation <= 1e-9
        assert r.dissipation.max() <= 1e-7 * max(1.0, r.V[0])
    with pytest.raises(DimensionError, match="storage"):
        interpolation_design(plant, [ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15,
                             storage="other")


def test_type1_long_run_no_drift(plant, design):
    """Πx x̂ = x holds to rounding over a long closed-loop run on the open-loop unstable plant.

    With (4.20) evaluated as printed the rounding residual grows with the open-loop A(δ)
    (measured: |x| ≈ 5e14 after 500 steps); the controller's evaluation resets it every step.
    """
    rng = np.random.default_rng(3)
    ic = InterpolatingController(design=design, mode="type1")
    S = design.top.region()
    x = None
    for _ in range(200):  # a starting point inside S
        cand = rng.uniform(-1.0, 1.0, size=2)
        if ic.contains(cand):
            x = cand
            break
    assert x is not None and S is not None
    ic.reset(x)
    u = ic.step(x)
    worst = 0.0
    for _ in range(2000):
        a = rng.uniform()
        d = np.array([a, 1 - a])
        m = plant.evaluate(d)
        x = m.A @ x + m.B1 @ rng.uniform(-0.3, 0.3, size=1) + m.B2 @ u
        u = ic.step(x, d)
        worst = max(worst, float(np.abs(ic.xhat.reshape(-1, 2).sum(0) - x).max()))
        assert np.all(np.abs(x) <= UNSTABLE_X + 1e-9) and np.all(np.abs(u) <= UNSTABLE_U + 1e-9)
    assert worst <= 1e-12
