"""Algorithm 2 (Type1/Type2/Type3) on the unstable example with a small extended system."""

import cvxpy as cp
import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl import ArgumentError, DimensionError, NotInitializedError, NotInSetError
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
    with pytest.raises(ArgumentError, match="mode"):
        InterpolatingController(design=design, mode="type4")
    with pytest.raises(ArgumentError, match="outside"):
        InterpolatingController(design=design, mode="type1", outside="clip")
    with pytest.raises(ArgumentError, match="lam must be"):
        InterpolatingController(plant, [ka, KB], X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                lam=0.9)
    with pytest.raises(DimensionError, match=r"gains\[1\]"):
        InterpolatingController(plant, [ka, np.ones((2, 1))], X=UNSTABLE_X, U=UNSTABLE_U,
                                W=UNSTABLE_W, lam=15)
    with pytest.raises(lc.UnstableLoopError, match="unstable at vertex"):
        InterpolatingController(plant, [ka, np.zeros((1, 2))], X=UNSTABLE_X, U=UNSTABLE_U,
                                W=UNSTABLE_W, lam=15)
    # the message names what is missing (it listed every argument before)
    with pytest.raises(ArgumentError, match="^W missing"):
        InterpolatingController(plant, [ka, KB], X=UNSTABLE_X, U=UNSTABLE_U, lam=15)
    with pytest.raises(ArgumentError, match="^X, W missing"):
        InterpolatingController(plant, [ka, KB], U=UNSTABLE_U, lam=15)
    flat = interpolation_design(plant, [ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15)
    with pytest.raises(ArgumentError, match="nested"):
        InterpolatingController(design=flat, mode="type3")
    ic = InterpolatingController(design=design, mode="type1")
    with pytest.raises(NotInitializedError, match=r"reset\(x0\) before step"):
        ic.step(X0)
    with pytest.raises(NotInitializedError, match="reset"):
        ic.storage()
    ic.reset(X0)
    ic.step(X0)
    with pytest.raises(ArgumentError, match="delta"):
        ic.step(X0, None)
    with pytest.raises(ArgumentError, match="simplex"):
        ic.step(X0, [0.7, 0.7])


def test_spec_constructor(plant):
    ka = hinf_state_feedback(plant).K
    ic = InterpolatingController(plant, [ka, KB], X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                 lam=15, mode="type2")
    ic.reset([0.5, 0.5])
    u = ic.step(np.array([0.5, 0.5]))
    # |u| ≤ 1 up to the round-off of the QP's last operation (a few ulps)
    assert u.shape == (1,) and abs(u[0]) <= 1.0 + 8 * np.finfo(float).eps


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
    with pytest.raises(ArgumentError, match="storage"):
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


# ---------------------------------------------------------------- trust at the edges


@pytest.fixture(scope="module")
def design8(plant):
    """The thesis's extended system 7×Ka + Kb, λ = 15 (m = 8, 16-D Σ)."""
    ka = hinf_state_feedback(plant).K
    return interpolation_design(plant, [ka] * 7 + [KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
                                lam=15)


def test_type1_step_outside_S_raises_instead_of_violating_U(design8):
    """Regression: x̂ propagated by (4.20) to a state outside S gave u = −12.5 with |u| ≤ 1."""
    ic = InterpolatingController(design=design8, mode="type1")
    ic.reset([-1.0, 0.5])
    ic.step(np.array([-1.0, 0.5]))
    xh_before = ic.xhat.copy()
    with pytest.raises(NotInSetError, match=r"Type1 update \(4.20\) left Ŝ") as e:
        ic.step([4.9, 4.9], [0.5, 0.5])
    assert e.value.distance > 1.0
    np.testing.assert_array_equal(ic.xhat, xh_before)       # a failed step changes nothing
    assert ic.k == 1
    # Type2 at the same point refuses too
    ic2 = InterpolatingController(design=design8, mode="type2")
    ic2.reset([-1.0, 0.5])
    ic2.step(np.array([-1.0, 0.5]))
    with pytest.raises(NotInSetError, match="left S"):
        ic2.step([4.9, 4.9])


def test_type1_outside_type2_fallback(design8):
    """outside="type2": a δ that is not the true one (here a vertex far from the plant's)
    pushes x̂ out of Ŝ; the QP (4.21) gives a split inside Ŝ and u ∈ U."""
    ic = InterpolatingController(design=design8, mode="type1", outside="type2")
    x = np.array([-1.0, 0.5])
    ic.reset(x)
    ic.step(x)
    with pytest.raises(NotInSetError, match="left S"):      # the fallback cannot help here
        ic.step([4.9, 4.9], [0.5, 0.5])
    assert ic.type1_fallbacks == 0
    # find a state inside S that the Type1 update with δ = [1, 0] maps outside Ŝ
    S = design8.top.S_hat
    rng = np.random.default_rng(0)
    for _ in range(400):
        ic.reset(x)
        ic.step(x)
        cand = rng.uniform(-5, 5, size=2)
        if not ic.contains(cand):
            continue
        xh = np.array([1.0, 0.0]) @ (ic._M @ ic.xhat).reshape(2, -1) + ic._T @ cand
        if np.max(S.A @ xh - S.b) > 1e-6:
            break
    else:
        pytest.fail("no state found whose Type1 update leaves Ŝ")
    u = ic.step(cand, [1.0, 0.0])
    assert ic.type1_fallbacks == 1
    assert abs(u[0]) <= UNSTABLE_U[0] + 1e-9
    assert np.max(S.A @ ic.xhat - S.b) <= 1e-9
    strict = InterpolatingController(design=design8, mode="type1")
    strict.reset(x)
    strict.step(x)
    with pytest.raises(NotInSetError, match="Type1 update"):
        strict.step(cand, [1.0, 0.0])


@pytest.mark.parametrize("mode", ["type1", "type2", "type3"])
@pytest.mark.parametrize("bad, match", [
    ([np.nan, 0.0], "contains NaN"), ([np.inf, 0.0], "contains NaN"),
    (np.array([0.1 + 1e-3j, 0.0]), "must be real"), ([0.1, 0.0, 0.0], "length 3"),
    ([True, False], "booleans"), ("0.1", "string"), (None, "None"),
])
def test_reset_and_step_reject_hostile_states(design, mode, bad, match):
    """Regression: reset([nan, 0]) returned an all-NaN split, step gave u = [nan]."""
    ic = InterpolatingController(design=design, mode=mode)
    with pytest.raises(DimensionError, match="^x0 .*" + match):
        ic.reset(bad)
    ic.reset([0.1, 0.1])
    ic.step(np.array([0.1, 0.1]))
    with pytest.raises(DimensionError, match="^x .*" + match):
        ic.step(bad, [0.5, 0.5])


@pytest.mark.parametrize("mode", ["type1", "type2"])
@pytest.mark.parametrize("bad, match", [
    ([np.nan, np.nan], "delta_prev contains NaN"), ([np.nan, 1.0], "NaN"),
    ([0.5, np.inf], "NaN or inf"), ([0.7, 0.7], "simplex"), ([-0.5, 1.5], "simplex"),
    ([1.0], "length 1"), (np.array([0.5 + 0j, 0.5]), "must be real"),
])
def test_delta_prev_hostile(design, mode, bad, match):
    """Regression: δ = [nan, nan] passed the simplex test (NaN comparisons are False)."""
    ic = InterpolatingController(design=design, mode=mode)
    ic.reset([0.1, 0.1])
    ic.step(np.array([0.1, 0.1]))
    # finite data off the simplex is a domain error, NaN/inf and shapes are DimensionError
    with pytest.raises(ArgumentError if match == "simplex" else DimensionError, match=match):
        ic.step(np.array([0.1, 0.1]), bad)


@pytest.mark.parametrize("v", [1e10, 1e19, 1e300, -1e308])
@pytest.mark.parametrize("mode", ["type1", "type2", "type3"])
def test_huge_states_are_outside_and_keep_the_workspace(design, mode, v):
    """Regression: reset([-1e308, 0]) returned a bogus split and broke the DAQP workspace."""
    ic = InterpolatingController(design=design, mode=mode)
    with pytest.raises(NotInSetError, match="not in the region") as e:
        ic.reset([v, 0.0])
    assert e.value.distance > 1.0
    ic.reset([0.1, 0.1])
    ic.step(np.array([0.1, 0.1]))
    with pytest.raises(NotInSetError):
        ic.step(np.array([v, 0.0]), [0.5, 0.5])
    # the controller still works afterwards
    ic.reset([0.1, 0.1])
    u = ic.step(np.array([0.1, 0.1]))
    assert np.all(np.isfinite(u)) and abs(u[0]) <= 1.0


def test_first_step_at_another_state_is_split_again(design):
    """u is never computed from the split of a different state."""
    ic = InterpolatingController(design=design, mode="type1")
    ref = InterpolatingController(design=design, mode="type1")
    ic.reset([0.1, 0.1])
    u = ic.step(np.array([-0.3, 0.4]))
    ref.reset([-0.3, 0.4])
    np.testing.assert_allclose(u, ref.step(np.array([-0.3, 0.4])), atol=1e-12)
    np.testing.assert_allclose(design.top.ext.Pi_x @ ic.xhat, [-0.3, 0.4], atol=1e-12)
