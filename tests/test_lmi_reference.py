"""The LMI core against independent references, on random families (seed printed on failure).

* LTI H∞ state feedback: the certified γ is never below the closed-loop H∞ norm (frequency
  sweep, a lower bound of the norm) and within 1e-4 of the optimal level γ* of the game Riccati
  equation.
* Polytopic H∞ state feedback: the certified γ is never below the exact finite-horizon lifted
  gain of vertex sequences, agrees with an own cvxpy bounded-real LMI, ``l2_gain`` of the
  design's closed loop never raises, and every instance declared infeasible is infeasible for an
  independent formulation (not even quadratically stabilizable).
* Unconstrained Kothare MPC on an LTI plant equals LQR: γ = xᵀPx with P from the DARE.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla

import lpvctrl as lc
from lmi_reference import (
    cvxpy_brl_gamma,
    hinf_norm,
    kothare_instance,
    lifted_gain,
    lti_instance,
    polytopic_instance,
    riccati_gamma,
)
from lpvctrl.lmi import affine_minimum, cert_margin, certify, exact_bound, proven_pd
from lpvctrl.lmi.hinf import brl_bound

SEEDS = range(25)


# -- the proof behind "certified" ------------------------------------------------------------
def test_proven_pd_has_no_negative_tolerance():
    rng = np.random.default_rng(0)
    for n in (2, 5, 12):
        V = np.linalg.qr(rng.standard_normal((n, n)))[0]
        for lam_min in (-1e-10, -1e-15, 0.0, 10 * cert_margin(n), 1e-3):
            w = np.linspace(1.0, 2.0, n)
            w[0] = lam_min
            M = (V * w) @ V.T
            M = 0.5 * (M + M.T)
            # diag(M) ≤ 2, so λmin of the Jacobi-scaled matrix is ≥ λmin(M) / 2 when > 0
            assert proven_pd(M) == (lam_min > 0), (n, lam_min)
            assert certify({"M": M}).ok == (lam_min > 0)
    assert not proven_pd(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    assert not proven_pd(np.zeros((0, 0)))
    assert not proven_pd(np.diag([1.0, 0.0]))


def test_affine_minimum_against_bisection():
    rng = np.random.default_rng(1)
    for _ in range(20):
        n, k = 4, 2
        L = rng.standard_normal((n + k, n + k))
        M0 = L @ L.T
        M0[n:, n:] = 0.0            # the t-block starts at zero: t* > 0 if coupled
        e = np.zeros(n + k)
        e[n:] = rng.uniform(0.5, 2.0, k)
        M1 = M0 + np.diag(e)
        t = affine_minimum(M0, M1)
        lo, hi = 0.0, 1e6
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if np.linalg.eigvalsh(M0 + mid * np.diag(e))[0] >= 0:
                hi = mid
            else:
                lo = mid
        assert t == pytest.approx(hi, rel=1e-9)
        b = exact_bound(lambda s, M0=M0, e=e: {"M": M0 + s * np.diag(e)})
        assert b is not None and b.value >= b.minimum and b.value <= b.minimum * (1 + 1e-4)
        assert np.linalg.eigvalsh(M0 + b.value * np.diag(e))[0] > 0


def test_scalar_closed_form_gain():
    # x+ = a x + b w, z = c x: ‖T‖∞ = |c b| / (1 − |a|) for 0 ≤ a < 1 (peak at ω = 0)
    a, b, c = 0.7, 0.5, 2.0
    sys = lc.PolytopicSystem(A=[[[a]]], B1=[[[b]]], C=[[[c]]], dt=1.0)
    g = lc.l2_gain(sys)
    exact = abs(c * b) / (1 - a)
    assert exact <= g <= exact * (1 + 1e-6)


# -- LTI: Riccati game and frequency sweep ---------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_lti_hinf_against_riccati_and_sweep(seed):
    A, B1, B2, C, D1, D2 = lti_instance(seed)
    sys = lc.PolytopicSystem(A=[A], B2=[B2], B1=[B1], C=[C], D1=[D1], D2=[D2], dt=1.0)
    des = lc.hinf_state_feedback(sys)
    assert des.certificate.ok
    norm = hinf_norm(A + B2 @ des.K, B1, C + D2 @ des.K, D1)
    # the sweep is a lower bound of the norm, the certified γ an upper bound: no tolerance
    assert norm <= des.gamma, f"seed {seed}: ‖T‖∞ {norm!r} > certified {des.gamma!r}"
    g_star, _ = riccati_gamma(A, B1, B2, C, D1, D2)
    assert des.gamma >= g_star * (1 - 1e-8), f"seed {seed}: below the optimum γ* {g_star}"
    assert des.gamma <= g_star * (1 + 1e-4), f"seed {seed}: γ {des.gamma} vs γ* {g_star}"


# -- polytopic: lifted gain, own cvxpy BRL, l2_gain ------------------------------------------
def _quadratically_stabilizable(d) -> str:
    """Status of the independent test ∃Q ≻ 0, Y: [[Q, (AQ+BY)ᵀ], [AQ+BY, Q]] ≻ 0 (Clarabel)."""
    nx, nu = d["A"][0].shape[0], d["B2"][0].shape[1]
    Q = cp.Variable((nx, nx), symmetric=True)
    Y = cp.Variable((nu, nx))
    cons = [Q >> np.eye(nx)]
    for A, B in zip(d["A"], d["B2"], strict=True):
        M = cp.bmat([[Q, (A @ Q + B @ Y).T], [A @ Q + B @ Y, Q]])
        cons.append(0.5 * (M + M.T) >> 1e-6 * np.eye(2 * nx))
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver="CLARABEL")
    return prob.status


@pytest.mark.parametrize("seed", SEEDS)
def test_polytopic_hinf_against_references(seed):
    d = polytopic_instance(seed)
    sys = lc.PolytopicSystem(**d, dt=1.0)
    try:
        des = lc.hinf_state_feedback(sys)
    except lc.InfeasibleError:
        # declared infeasible: an independent formulation must agree (no quadratically
        # stabilizing gain at all, so no H∞ level either)
        assert _quadratically_stabilizable(d) == cp.INFEASIBLE, (
            f"seed {seed}: declared infeasible but it is quadratically stabilizable")
        return
    assert des.certificate.ok
    K = des.K
    Acl = [A + B @ K for A, B in zip(d["A"], d["B2"], strict=True)]
    Ccl = [C + D @ K for C, D in zip(d["C"], d["D2"], strict=True)]
    rng = np.random.default_rng(seed)
    nv = len(Acl)
    seqs = [[i] * 40 for i in range(nv)] + [list(rng.integers(0, nv, 40)) for _ in range(6)]
    lift = max(lifted_gain(Acl, d["B1"], Ccl, d["D1"], s) for s in seqs)
    assert lift <= des.gamma, f"seed {seed}: lifted gain {lift} > certified {des.gamma}"
    own = cvxpy_brl_gamma(Acl, d["B1"], Ccl, d["D1"])
    assert own <= des.gamma * (1 + 1e-6) and des.gamma <= own * (1 + 1e-4), (seed, own)
    # the design's own closed loop never fails the analysis, with or without its hint
    g = lc.l2_gain(sys, K)
    assert lift <= g <= des.gamma * (1 + 1e-6), (seed, g, des.gamma)
    assert lc.l2_gain(sys, K, hint=des) == pytest.approx(des.gamma, rel=1e-9)


def test_polytopic_seed_4_feasible_problem_is_solved():
    """The reported case: γ = 116.478 is feasible, the first formulation's solvers give up."""
    sys = lc.PolytopicSystem(**polytopic_instance(4), dt=1.0)
    des = lc.hinf_state_feedback(sys)
    assert des.gamma == pytest.approx(116.478, rel=1e-4)
    assert brl_bound(sys, des.K, des.P) is not None


def test_badly_scaled_plants_are_solved_or_explained():
    A, B1, B2, C, D1, D2 = lti_instance(0)
    # a diagonal similarity with a 1e6 spread: exactly the same closed-loop norms
    T = np.diag(2.0 ** np.arange(0, 20 * A.shape[0], 20)[: A.shape[0]])
    Ti = np.linalg.inv(T)
    ref = lc.hinf_state_feedback(
        lc.PolytopicSystem(A=[A], B2=[B2], B1=[B1], C=[C], D1=[D1], D2=[D2], dt=1.0))
    sys = lc.PolytopicSystem(A=[Ti @ A @ T], B2=[Ti @ B2], B1=[Ti @ B1], C=[C @ T], D1=[D1],
                             D2=[D2], dt=1.0)
    des = lc.hinf_state_feedback(sys)
    assert des.gamma == pytest.approx(ref.gamma, rel=1e-4)


# -- Kothare = LQR ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_unconstrained_kothare_equals_lqr(seed):
    A, B, Q1, R, x = kothare_instance(seed)
    P = sla.solve_discrete_are(A, B, Q1, R)
    opt = float(x @ P @ x)
    sol = lc.RobustMPC(lc.PolytopicSystem(A=[A], B2=[B], dt=1.0), Q1, R).solve(x)
    assert sol.certificate.ok
    # a certified upper bound of the worst-case cost: never below the optimum
    assert sol.gamma >= opt * (1 - 1e-9), f"seed {seed}"
    assert sol.gamma <= opt * (1 + 1e-4), f"seed {seed}: γ/x'Px − 1 = {sol.gamma / opt - 1:.2e}"
    Acl = A + B @ sol.F
    assert max(abs(np.linalg.eigvals(Acl))) < 1
    cost = float(x @ sla.solve_discrete_lyapunov(Acl.T, Q1 + sol.F.T @ R @ sol.F) @ x)
    F_lqr = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    assert (np.linalg.norm(sol.F - F_lqr) <= 1e-3 * np.linalg.norm(F_lqr)
            or cost <= opt * (1 + 1e-4)), f"seed {seed}"
    assert opt * (1 - 1e-9) <= cost <= sol.gamma * (1 + 1e-9)


def test_reported_bounds_are_the_smallest_certified():
    """At the reported γ the point is proven; at 0.999·γ it is not (H∞ and Kothare)."""
    from lpvctrl.cases.data import unstable_system
    from lpvctrl.lmi.hinf import original_certificate

    sys = unstable_system()
    des = lc.hinf_state_feedback(sys)
    assert original_certificate(sys, des.K, des.P, des.gamma).ok
    assert not original_certificate(sys, des.K, des.P, 0.999 * des.gamma).ok
    mpc = lc.RobustMPC(sys, np.eye(2), np.eye(1))      # unconstrained: no multipliers
    x = np.array([1.0, -0.5])
    sol = mpc.solve(x)
    for g, proven in ((sol.gamma, True), (0.999 * sol.gamma, False)):
        assert certify(mpc._numeric_lmis(x, sol.Q, sol.Y, g, {})[0]).ok == proven
