"""PiecewiseMPC: Theorem 3.5 (3.31), Prop. 3.1 (3.42, corrected 3.43), policy (3.29)."""

from __future__ import annotations

import numpy as np
import pytest

from lpvctrl.errors import ArgumentError, DimensionError, InfeasibleError, NotInSetError
from lpvctrl.lmi import certify
from lpvctrl.mpc.piecewise import BOUND_SCALE_FLOOR, FaultEvent, PiecewiseMPC, count_lmis
from lpvctrl.systems import Partition, PiecewisePolytopicSystem

U_MAX = 1.0


def corner(rho):
    """A 2-state, 1-input discrete model, open-loop unstable for ρ > 0."""
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


def make_sys(unc=True, transitions=None):
    part = Partition.grid_1d([0.0, 1.0, 2.0])
    kw = dict(C=np.array([[1.0, 0.0]]), transitions=transitions, dt=1.0)
    if unc:
        kw.update(Bp=np.array([[0.05, 0.0], [0.0, 0.05]]), Cq=np.array([[1.0, 0.0], [0.0, 0.0]]),
                  Dqu=np.array([[0.0], [0.5]]), blocks=(1, 1))
    return PiecewisePolytopicSystem.from_function(part, corner, **kw)


@pytest.fixture(scope="module")
def mpc():
    return PiecewiseMPC(make_sys(), np.diag([1.0, 0.1]), np.array([[0.1]]), U_MAX)


@pytest.fixture(scope="module")
def mpc_y():
    return PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), U_MAX, y_max=1.2)


def _sqrtm(Q):
    w, V = np.linalg.eigh(Q)
    return V @ np.diag(np.sqrt(w)) @ V.T


def test_solution_certified_and_independent_checks(mpc, rng):
    x = np.array([0.8, -0.3])
    sol = mpc.solve(x, 1)
    assert sol.certificate.ok
    assert set(sol.F) == set(mpc.S)
    # (3.31b): V_ℓ(x) ≤ γ
    assert sol.V(x, 1) <= sol.gamma * (1 + 1e-6)
    P = sol.P
    unc = mpc.sys.uncertainty
    for (i, j), F in sol.F.items():
        # (3.42) independently: max over the ellipsoid E(Q_i) of |F x| = ‖F Q_i^½‖
        assert np.linalg.norm(F @ _sqrtm(sol.Q[i]), 2) <= U_MAX * (1 + 1e-6)
        # (3.34) decrease for random ρ in P_j, random admissible ∆ and random x
        lo, hi = mpc.sys.partition.cells[j].corners.ravel()
        for _ in range(20):
            rho = rng.uniform(lo, hi)
            A, B = mpc.sys.evaluate([rho], j)
            D = np.diag(rng.uniform(-1, 1, 2))
            z = rng.normal(size=2)
            u = F @ z
            zn = A @ z + B @ u + unc.Bp @ D @ (unc.Cq @ z + unc.Dqu @ u)
            lhs = zn @ P[j] @ zn - z @ P[i] @ z
            rhs = -(z @ mpc.Q1 @ z + u @ mpc.R @ u)
            assert lhs <= rhs + 1e-6 * (z @ P[i] @ z)


def test_output_constraint_corrected_343(mpc_y, rng):
    x = np.array([0.9, 0.2])
    sol = mpc_y.solve(x, 0)
    unc = mpc_y.sys.uncertainty
    C = mpc_y.C_y
    assert any(k.startswith("3.43") for k in sol.certificate.margins)
    for (i, j), F in sol.F.items():
        Qh = _sqrtm(sol.Q[i])
        lo, hi = mpc_y.sys.partition.cells[j].corners.ravel()
        for _ in range(30):
            rho = rng.uniform(lo, hi)
            A, B = mpc_y.sys.evaluate([rho], j)
            d = rng.normal(size=2)
            z = Qh @ (d / np.linalg.norm(d))  # on the boundary of E(Q_i)
            D = np.diag(rng.choice([-1.0, 1.0], 2))
            u = F @ z
            y = C @ (A @ z + B @ u + unc.Bp @ D @ (unc.Cq @ z + unc.Dqu @ u))
            assert np.linalg.norm(y) <= 1.2 * (1 + 1e-6)


def _model_loop(ctrl, x0, rhos, rng):
    pw, unc = ctrl.sys, ctrl.sys.uncertainty
    x = np.array(x0, float)
    ctrl.reset()
    us, gam = [], []
    for rho in rhos:
        u = ctrl.step(x, rho)
        A, B = pw.evaluate([rho], ctrl.cell_prev)
        D = np.diag(rng.uniform(-1, 1, unc.n_p))
        x = A @ x + B @ u + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
        us.append(float(np.linalg.norm(u)))
        gam.append(ctrl.history[-1]["gamma"])
    return np.array(us), np.array(gam), x


def test_bound_non_increasing_and_input_bound_on_lpv_model(mpc, rng):
    rhos = 1.0 + 0.9 * np.sin(0.7 * np.arange(14))  # crosses the boundary ρ = 1
    us, gam, x = _model_loop(mpc, [1.0, -0.5], rhos, rng)
    assert np.all(us <= U_MAX * (1 + 1e-7))
    fresh = np.array([h["fresh"] for h in mpc.history])
    assert fresh.all()
    # Theorem 3.6: the previous solution stays feasible, so γ_{k+1} ≤ γ_k
    assert np.all(np.diff(gam) <= 1e-6 * gam[:-1] + 1e-12)
    assert gam[-1] < 0.5 * gam[0]
    assert {h["j"] for h in mpc.history} == {0, 1}


def test_fault_injection_keeps_constraints(rng, monkeypatch):
    ctrl = PiecewiseMPC(make_sys(), np.diag([1.0, 0.1]), np.array([[0.1]]), U_MAX)
    real = ctrl.solve
    frng = np.random.default_rng(3)
    calls = {"n": 0}

    def flaky(x, ell):
        calls["n"] += 1
        if calls["n"] > 1 and frng.random() < 0.4:
            raise InfeasibleError("injected fault", status="injected")
        return real(x, ell)

    monkeypatch.setattr(ctrl, "solve", flaky)
    rhos = 1.0 + 0.9 * np.sin(0.5 * np.arange(16))
    us, gam, x = _model_loop(ctrl, [1.0, -0.5], rhos, rng)
    assert len(ctrl.events) >= 3
    assert all(isinstance(e, FaultEvent) and e.kind == "infeasible" for e in ctrl.events)
    assert np.all(us <= U_MAX * (1 + 1e-7))
    assert np.linalg.norm(x) < 1.0


def test_first_solve_failure_raises_with_status(monkeypatch):
    ctrl = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), U_MAX)

    def broken(x, ell):
        raise InfeasibleError("injected", status="injected")

    monkeypatch.setattr(ctrl, "solve", broken)
    with pytest.raises(InfeasibleError, match="initial state"):
        ctrl.step([0.5, 0.0], 0.5)


def test_infeasible_initial_state():
    # open-loop unstable, tiny input bound, far state: no invariant ellipsoid fits
    ctrl = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), 1e-3)
    with pytest.raises(InfeasibleError) as ei:
        ctrl.step([50.0, 50.0], 1.5)
    assert ei.value.status


def test_tie_rule_and_first_sample(mpc):
    assert mpc.select_cell(1.0, None) == 0  # lowest index at k = 0
    assert mpc.select_cell(1.0, 1) == 1  # keep the previous cell on the boundary
    assert mpc.select_cell(1.5, 0) == 1
    mpc.reset()
    mpc.step([0.1, 0.0], 1.5)  # ρ(−1) = ρ(0)
    assert mpc.history[-1]["ell"] == mpc.history[-1]["j"] == 1


def test_transition_outside_S():
    ctrl = PiecewiseMPC(make_sys(transitions=[(0, 0), (1, 1)]), np.eye(2),
                        np.array([[0.1]]), U_MAX)
    ctrl.step([0.1, 0.0], 0.5)
    with pytest.raises(NotInSetError, match="transition set S"):
        ctrl.step([0.1, 0.0], 1.5)


def test_zero_state_and_tiny_state(mpc):
    mpc.reset()
    u = mpc.step([0.0, 0.0], 0.5)
    assert np.all(u == 0.0) and mpc.kept.certificate.ok
    u = mpc.step([1e-12, 0.0], 0.5)  # below x_tol: the last certified solution is kept
    assert mpc.history[-1]["skipped"] and not mpc.events


def test_zero_state_gets_the_bound_of_the_tiniest_scale():
    """x = 0 was solved as a unit state x̂ = e₁ with s = 1: the vehicle's γ = 120.19 (at
    ‖x‖ = 1e-9: 1.0e-16). Now s is the smallest scale, as RobustMPC's, warm or fresh."""
    from lpvctrl.cases import vehicle_yaw as vy

    mpc = vy.make_controller(backend="ipm")
    assert mpc.solve(np.array([0.3, 0.01, 0.1]), 2).gamma > 1.0
    warm = mpc.solve(np.zeros(3), 2)
    fresh = vy.make_controller(backend="ipm").solve(np.zeros(3), 2)
    for sol in (warm, fresh):
        assert sol.certificate.ok and 0 <= sol.gamma <= 1e-290
    tiny = mpc.solve(np.array([1e-9, 0.0, 0.0]), 2)
    assert tiny.gamma < 1e-15 and tiny.gamma > warm.gamma


def test_deadline_fault():
    ctrl = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), U_MAX, deadline=1e-9)
    ctrl.step([0.5, 0.0], 0.5)  # late first solution is used (nothing to fall back on)
    ctrl.step([0.4, 0.0], 0.5)
    kinds = [e.kind for e in ctrl.events]
    assert kinds == ["deadline", "deadline"]
    assert not ctrl.history[-1]["fresh"]


def test_no_uncertainty_system():
    ctrl = PiecewiseMPC(make_sys(unc=False), np.eye(2), np.array([[1.0]]), 2.0, y_max=[3.0])
    sol = ctrl.solve([1.0, 1.0], 0)
    assert sol.certificate.ok
    assert not any(k.startswith("Lam") for k in sol.certificate.margins)


def test_componentwise_input_bound():
    ctrl = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), [0.7])
    sol = ctrl.solve([0.5, 0.5], 0)
    for (i, _j), F in sol.F.items():
        assert np.abs(F @ _sqrtm(sol.Q[i])).max() <= 0.7 * (1 + 1e-6)


def test_count_lmis():
    c = count_lmis(make_sys())
    assert c == {"3.31b": 1, "3.31c": 8, "3.42": 4, "3.31b+3.31c": 9, "pairs": 4}


@pytest.mark.parametrize("kw, match", [
    (dict(Q1=np.eye(3)), "Q1 has shape"),
    (dict(R=np.eye(2)), "R has shape"),
    (dict(R=np.array([[0.0]])), "R must be positive definite"),
    (dict(R=np.array([[-1.0]])), "R must be positive definite"),
    (dict(Q1=np.diag([1.0, -1.0])), "Q1 must be positive semidefinite"),
    (dict(Q1=np.array([[1.0, 2.0], [0.0, 1.0]])), "Q1 must be symmetric"),
    (dict(u_max=0.0), "u_max must be positive"),
    (dict(u_max=-1.0), "u_max must be positive"),
    (dict(u_max=[1.0, 2.0]), "u_max has length"),
    (dict(y_max=-1.0), "y_max must be positive"),
    (dict(y_max=[1.0, 1.0]), "y_max has length"),
    (dict(deadline=0.0), "deadline"),
])
def test_bad_input(kw, match):
    args = dict(Q1=np.eye(2), R=np.array([[1.0]]), u_max=1.0)
    args.update(kw)
    # sizes are DimensionError; signs, definiteness and deadlines are domains
    err = DimensionError if ("has shape" in match or "has length" in match) else ArgumentError
    with pytest.raises(err, match=match):
        PiecewiseMPC(make_sys(), **args)


def test_bad_input_missing_output_matrix():
    part = Partition.grid_1d([0.0, 1.0, 2.0])
    pw = PiecewisePolytopicSystem.from_function(part, corner, dt=1.0)
    with pytest.raises(ArgumentError, match="no output matrix"):
        PiecewiseMPC(pw, np.eye(2), np.eye(1), 1.0, y_max=1.0)
    with pytest.raises(ArgumentError, match="PiecewisePolytopicSystem"):
        PiecewiseMPC("not a system", np.eye(2), np.eye(1), 1.0)


def test_bad_online_input(mpc):
    mpc.reset()
    with pytest.raises(DimensionError, match="NaN"):
        mpc.step([np.nan, 0.0], 0.5)
    with pytest.raises(DimensionError, match="x has length"):
        mpc.step([0.1, 0.0, 0.0], 0.5)
    with pytest.raises(NotInSetError, match="outside the partition"):
        mpc.step([0.1, 0.0], 2.5)
    with pytest.raises(ArgumentError, match="ell must be a cell index"):
        mpc.solve([0.1, 0.0], 7)


@pytest.mark.parametrize("x, rho, match", [
    ([np.inf, 0.0], 0.5, "^x contains NaN"),
    (np.array([0.1 + 0.5j, 0.0]), 0.5, "^x must be real"),
    ([True, False], 0.5, "^x must be real numbers"),
    ("0.1", 0.5, "^x must be a real"),
    ([1e160, 0.0], 0.5, "^x is too large"),
    ([0.1, 0.0], np.nan, "^rho contains NaN"),
    ([0.1, 0.0], 0.5 + 0j, "^rho must be real"),
    ([0.1, 0.0], [0.5, 0.5], "^rho has length 2"),
    ([0.1, 0.0], True, "^rho must be real numbers"),
    ([0.1, 0.0], None, "^rho must be a real"),
])
def test_step_rejects_hostile_arguments(mpc, x, rho, match):
    mpc.reset()
    with pytest.raises(DimensionError, match=match):
        mpc.step(x, rho)
    assert mpc.k == 0 and not mpc.history


@pytest.mark.parametrize("ell", [True, 1.0, -1, 2, "0", None])
def test_solve_rejects_bad_cell_index(mpc, ell):
    """ell=True was accepted as cell 1 (bool is an int)."""
    with pytest.raises(ArgumentError, match="ell must be a cell index"):
        mpc.solve([0.1, 0.0], ell)


@pytest.mark.parametrize("ell", [True, 1.0, -1, 2, "0"])
def test_select_cell_rejects_bad_cell_index(mpc, ell):
    with pytest.raises(ArgumentError, match="ell must be a cell index"):
        mpc.select_cell(0.5, ell)


def test_gamma_is_the_exact_certified_bound(mpc):
    """γ is proven at its value and not at 0.999·γ: the smallest bound of the returned point."""
    x = np.array([0.8, -0.3])
    sol = mpc.solve(x, 1)
    assert sol.certificate.ok
    assert sol.gamma <= sol.gamma_solver * (1 + 1e-6)
    s = float(np.linalg.norm(x))
    sb = max(s, BOUND_SCALE_FLOOR * float(np.min(mpc.u_max)))
    g_hat = sol.gamma / s ** 2
    assert certify(mpc._numeric_lmis(x / s, 1, s, g=g_hat, sb=sb)).ok
    assert not certify(mpc._numeric_lmis(x / s, 1, s, g=0.999 * g_hat, sb=sb)).ok
