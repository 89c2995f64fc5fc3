"""The γ of H∞ synthesis and ℓ2 analysis against references built here, independently.

* soundness: a certified γ is never below the H∞ norm of a vertex's closed loop (an LTI
  system is one member of the polytope); the norm's reference is a frequency sweep, which
  gives a lower bound of ``‖T_zw‖∞`` (every sampled frequency does);
* tightness: :func:`lpvctrl.l2_gain` is the *quadratic* ℓ2 gain (smallest γ of a common
  storage), whose reference is the bounded-real LMI solved by Clarabel without a margin, to
  1e-9, in coordinates scaled by hand (two scalings that must agree to 1e-7).

Defect guarded: under ``exact_updates=True`` the dense IPM of :mod:`lpvctrl.lmi.hinf` ran on
the data as given with the absolute margin ``LMI_MARGIN·I``; the pressurizer's ℓ2 analysis
came out ``optimal`` at γ = 0.119142 against the minimum 0.118913 (2e-3 above it).
"""

import functools

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import lpvctrl as lc
import lpvctrl.lmi.ipm as ipm
from lpvctrl.cases.data import pressurizer_system, unstable_system
from lpvctrl.errors import InfeasibleError
from lpvctrl.lmi.hinf import IPM_MARGIN_COST, Scaling


def _vertex_hinf_lower(A, B, C, D, n=4001):
    """A lower bound of ``‖C (zI − A)⁻¹ B + D‖∞``: a sweep of ``[0, π]`` refined at its peak."""
    from scipy.optimize import minimize_scalar

    def gain(om):
        G = C @ np.linalg.solve(np.exp(1j * om) * np.eye(A.shape[0]) - A, B) + D
        return float(np.linalg.norm(G, 2))

    w = np.linspace(0.0, np.pi, n)
    vals = [gain(om) for om in w]
    k = int(np.argmax(vals))
    r = minimize_scalar(lambda om: -gain(om), bounds=(w[max(k - 1, 0)], w[min(k + 1, n - 1)]),
                        method="bounded", options={"xatol": 1e-12})
    return max(vals[k], -float(r.fun))


def _vertex_norms(sys, K):
    out = []
    for v in sys.vertices():
        A = v.A + v.B2 @ K
        C = v.C + v.D2 @ K
        out.append(_vertex_hinf_lower(A, v.B1, C, v.D1))
    return out


def _quadratic_gain(sys, K, t, sz, sw):
    """Smallest γ of a common storage (BRL in ``Q``, no margin), Clarabel to 1e-9.

    In the coordinates ``x = diag(t) x̃``, ``z̃ = sz z``, ``w = sw w̃`` (γ̃ = sz sw γ).
    """
    nx = sys.nx
    T, Ti = np.diag(t), np.diag(1.0 / np.asarray(t, dtype=float))
    Q = cp.Variable((nx, nx), symmetric=True)
    g2 = cp.Variable()
    cons = [Q >> 0]
    for v in sys.vertices():
        A = Ti @ (v.A + v.B2 @ K) @ T
        C = sz * (v.C + v.D2 @ K) @ T
        B, D = sw * Ti @ v.B1, sz * sw * v.D1
        nw, nz = B.shape[1], C.shape[0]
        M = cp.bmat([[Q, np.zeros((nx, nw)), Q @ A.T, Q @ C.T],
                     [np.zeros((nw, nx)), g2 * np.eye(nw), B.T, D.T],
                     [A @ Q, B, Q, np.zeros((nx, nz))],
                     [C @ Q, D, np.zeros((nz, nx)), np.eye(nz)]])
        cons.append(0.5 * (M + M.T) >> 0)
    prob = cp.Problem(cp.Minimize(g2), cons)
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9,
               max_iter=500)
    assert prob.status == "optimal"
    return float(np.sqrt(g2.value)) / (sz * sw)


#: Hand scalings of the reference: (t, sz, sw) pairs per case (z of the pressurizer is 1e3 x1,
#: its w enters with 1e-4 … 7e-8; unscaled, Clarabel fails on it or stops 3 % low).
REFERENCE_SCALINGS = {
    "pressurizer": (([1.0, 100.0], 1e-3, 1e4), ([1.0, 30.0], 1e-3, 1e4)),
    "unstable": (([1.0, 1.0], 1.0, 1.0), ([1.0, 2.0], 0.5, 1.0)),
}
CASES = {"pressurizer": pressurizer_system, "unstable": unstable_system}


def _reference(name, sys, K):
    refs = [_quadratic_gain(sys, K, *sc) for sc in REFERENCE_SCALINGS[name]]
    assert abs(refs[0] - refs[1]) <= 1e-7 * refs[0], refs   # the reference is trustworthy
    return min(refs)


@pytest.fixture(params=[True, False], ids=["exact_updates", "former_updates"])
def update_rule(request, monkeypatch):
    """Every IPM solve of the H∞ ladder under one update rule."""
    monkeypatch.setattr(ipm, "solve_lmi",
                        functools.partial(ipm.solve_lmi, exact_updates=request.param))
    return request.param


@pytest.mark.parametrize("name", ["pressurizer", "unstable"])
def test_gamma_is_sound_and_l2_gain_is_the_quadratic_minimum(name, update_rule):
    sys = CASES[name]()
    d = lc.hinf_state_feedback(sys)
    ref = _reference(name, sys, d.K)
    # sound: the certified γ bounds every vertex's H∞ norm and the quadratic minimum
    assert max(_vertex_norms(sys, d.K)) <= ref * (1 + 1e-9)
    assert d.gamma >= ref * (1 - 1e-7)
    # the synthesis's γ is the minimum for its own gain (it was minimized over K and P)
    assert d.gamma <= ref * (1 + 1e-6)
    # tight: the analysis of the closed loop is the minimum too (defect: 0.119142 vs 0.118913)
    g = lc.l2_gain(sys, d.K)
    assert ref * (1 - 1e-7) <= g <= ref * (1 + 1e-6)


@pytest.mark.parametrize("name", ["pressurizer", "unstable"])
def test_l2_gain_of_the_dense_ipm_alone_is_tight(name):
    # solvers=[]: no conic solver to fall back on, the IPM's point itself must be the minimum
    sys = CASES[name]()
    K = lc.hinf_state_feedback(sys).K
    ref = _reference(name, sys, K)
    a = lc.l2_gain_analysis(sys, K, solvers=[])
    assert a.report.solver == "IPM" and a.certificate.ok
    assert ref * (1 - 1e-7) <= a.gamma <= ref * (1 + 1e-6)


def test_ipm_optimal_is_refused_when_the_margin_costs_the_objective():
    # the data as given (scaling 1): the margin LMI_MARGIN·I costs the pressurizer's γ² 6e-3;
    # the point is certified (sound) but not called optimal, so the ladder would go on
    sys = pressurizer_system()
    K = lc.hinf_state_feedback(sys).K
    ref = _reference("pressurizer", sys, K)
    a = lc.l2_gain_analysis(sys, K, scaling=Scaling(), solvers=[])
    assert a.certificate.ok and a.gamma >= ref * (1 - 1e-7)
    assert a.report.status == "optimal_inaccurate"
    msg = a.report.attempts[0][1]
    cost = float(msg.split("margin cost ")[1].split()[0])
    assert cost > 1e3 * IPM_MARGIN_COST, msg
    # the automatic scaling (w by 2^13, z by 2^-10) is what makes the margin cheap
    b = lc.l2_gain_analysis(sys, K, solvers=[])
    assert b.report.status == "optimal" and b.gamma <= ref * (1 + 1e-6)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31 - 1), log_c=st.floats(-3.0, 3.0), log_b=st.floats(-4.0, 0.0))
# γ ≈ 3201 at the edge of a common storage: every IPM rung ends numerical or diverged, and
# the first one's certified point was 2.6× (once 8.5e-4) above the others' (the ladder kept
# it); it now goes on through the rungs while no point is optimal and keeps the best
@example(seed=367, log_c=1.0, log_b=0.0)
# 9e-5 between the scaled and unscaled gains when the corrector's refinement was skipped
# below 1 % of the dual tolerance (measured, not adopted: docs/lmi.md)
@example(seed=2901, log_c=-2.0, log_b=-4.0)
# 8.2e-5 with the predictor's direction unrefined (3.5e-9 refined; docs/lmi.md)
@example(seed=2901, log_c=1.0, log_b=-4.0)
# 5.7e-3: the first rung's point, `optimal` for the margined problem at a margin cost of
# 2.8e-2, stopped the IPM phase; the γ-linear rung on the scaled data is within 3e-9
@example(seed=2901, log_c=1.9140625, log_b=-4.0)
def test_certified_gain_is_sound_and_unit_free(seed, log_c, log_b):
    # random stable polytopes with w and z in any units: γ never below a vertex's H∞ norm,
    # and γ of (b·w → c·z) is b·c·γ — the SDP's margin must not depend on the units (before
    # the fix: up to 13× on 80 seeds, 9 % at pole radius 0.95; now ≤ 4e-7)
    rng = np.random.default_rng(seed)
    A = [rng.normal(size=(2, 2)) for _ in range(2)]
    A = [0.8 * a / max(abs(np.linalg.eigvals(a))) for a in A]
    A = [A[0], A[0] + 0.05 * (A[1] - A[0])]   # close vertices: a common storage exists
    B1 = rng.normal(size=(2, 1))
    C = rng.normal(size=(1, 2))
    b, c = 10.0 ** log_b, 10.0 ** log_c

    def system(sb, sc):
        return lc.PolytopicSystem(A=A, B1=sb * B1, C=sc * C, D1=np.zeros((1, 1)), dt=1.0)

    try:
        g1 = lc.l2_gain(system(1.0, 1.0))
    except InfeasibleError:
        return   # no common quadratic storage: nothing is claimed
    gbc = lc.l2_gain(system(b, c))
    lower = max(_vertex_hinf_lower(a, B1, C, np.zeros((1, 1)), n=801) for a in A)
    assert g1 >= lower * (1 - 1e-9)
    assert gbc >= b * c * lower * (1 - 1e-9)
    assert abs(gbc / (b * c) - g1) <= 1e-5 * g1
