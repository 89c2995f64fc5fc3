"""Kothare robust MPC, Algorithms A (3.10) and B (3.11), constraints (3.12)–(3.16)."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

import lpvctrl as lc
from lpvctrl.mpc import RobustMPC, input_rate_augmentation

Q1 = np.eye(2)
R = np.array([[0.1]])


def _random_delta(rng, n):
    d = rng.random(n)
    d[rng.integers(n)] += rng.random() * 3  # favour vertices
    return d / d.sum()


def _model(sys, delta):
    A = np.tensordot(delta, np.asarray(sys.A), axes=1)
    B = np.tensordot(delta, np.asarray(sys.B2), axes=1)
    return A, B


def test_unconstrained_lti_matches_riccati():
    """One vertex, no constraints: min γ = x0ᵀ P_are x0 and F = the LQR gain (independent ref)."""
    A = np.array([[1.1, 0.3], [0.0, 0.9]])
    B = np.array([[0.0], [1.0]])
    sys = lc.PolytopicSystem(A=A, B2=B, dt=1.0)
    x0 = np.array([1.0, -2.0])
    sol = RobustMPC(sys, Q1, R).solve(x0)
    P = solve_discrete_are(A, B, Q1, R)
    K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    assert sol.certificate.ok
    assert sol.gamma == pytest.approx(x0 @ P @ x0, rel=2e-3)
    np.testing.assert_allclose(sol.F, K, rtol=2e-2, atol=2e-3)


@pytest.mark.parametrize("u_norm", ["componentwise", "euclidean"])
def test_algorithm_a_constraints_and_decrease(plant, rng, u_norm):
    x0 = np.array([-2.0, 1.5])
    mpc = RobustMPC(plant, Q1, R, u_max=1.0, y_max=[3.0], C_y=[[1.0, 0.0]], u_norm=u_norm)
    sol = mpc.solve(x0)
    assert sol.certificate.ok and sol.status.startswith("optimal")
    assert sol.in_ellipsoid(x0)
    F, P = sol.F, sol.P
    Qi = np.linalg.inv(sol.Q)
    for _ in range(20):  # random admissible parameter sequences, fixed gain
        x = x0.copy()
        for _ in range(40):
            A, B = _model(plant, _random_delta(rng, plant.n_vertices))
            u = F @ x
            assert abs(u[0]) <= 1.0 + 1e-7
            xn = A @ x + B @ u
            assert abs(xn[0]) <= 3.0 + 1e-7
            # (3.7): V(x+) − V(x) ≤ −(xᵀQ1x + uᵀRu)
            assert xn @ P @ xn - x @ P @ x <= -(x @ Q1 @ x + u @ R @ u) + 1e-6 * (1 + x @ P @ x)
            assert xn @ Qi @ xn <= 1 + 1e-7
            x = xn


def test_predicted_constraints_on_ellipsoid_boundary(plant, rng):
    mpc = RobustMPC(plant, Q1, R, u_max=1.0, y_max=[3.0, 2.5], C_y=np.eye(2))
    sol = mpc.solve([-2.0, 1.5])
    L = np.linalg.cholesky(sol.Q)
    for _ in range(500):
        z = rng.normal(size=2)
        z = L @ (z / np.linalg.norm(z))  # on the boundary of E = {zᵀQ⁻¹z ≤ 1}
        assert abs(sol.F @ z)[0] <= 1.0 + 1e-6
        for A, B in zip(plant.A, plant.B2, strict=True):
            y = (A + B @ sol.F) @ z
            assert abs(y[0]) <= 3.0 + 1e-6 and abs(y[1]) <= 2.5 + 1e-6


def test_receding_horizon_gamma_non_increasing(plant, rng):
    """V(x_k) = x_kᵀP_k x_k = γ_k is non-increasing along the closed loop (Theorem 3.3)."""
    mpc = RobustMPC(plant, Q1, R, u_max=1.0)
    x = np.array([-2.0, 1.5])
    gammas = []
    for _ in range(12):
        sol = mpc.solve(x)
        gammas.append(sol.gamma)
        assert 0.99 * sol.gamma <= sol.V(x) <= sol.gamma * (1 + 1e-9)  # (3.10c) active
        A, B = _model(plant, _random_delta(rng, plant.n_vertices))
        x = A @ x + B @ (sol.F @ x)
    g = np.array(gammas)
    assert np.all(np.diff(g) <= 1e-3 * g[:-1] + 1e-6)
    assert g[-1] < 0.5 * g[0]


def test_symmetric_X_less_conservative_than_diagonal():
    A = [np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[1.0, 0.12], [0.0, 0.98]])]
    B = [np.array([[0.0, 0.05], [0.1, 0.1]]), np.array([[0.0, 0.04], [0.12, 0.1]])]
    sys = lc.PolytopicSystem(A=A, B2=B, dt=0.1)
    x0 = np.array([2.0, -1.0])
    kw = dict(u_max=[1.0, 0.8])
    g_sym = RobustMPC(sys, np.eye(2), np.eye(2) * 0.1, **kw).solve(x0).gamma
    g_diag = RobustMPC(sys, np.eye(2), np.eye(2) * 0.1, X_diagonal=True, **kw).solve(x0).gamma
    assert g_sym <= g_diag * (1 + 1e-5)


def test_psd_state_weight_allowed(plant):
    sol = RobustMPC(plant, np.diag([1.0, 0.0]), R, u_max=2.0).solve([1.0, 1.0])
    assert sol.certificate.ok


def test_algorithm_b_structured_uncertainty(rng):
    A = np.array([[1.0, 0.1], [0.0, 0.99]])
    B = np.array([[0.0], [0.0787]])
    Bp = np.array([[0.0], [0.1]])
    Cq = np.array([[0.0, 0.5]])
    usys = lc.UncertainSystem(A, B, Bp, Cq, Dqu=np.array([[0.2]]), blocks=[1],
                              C=np.array([[1.0, 0.0]]), dt=1.0)
    mpc = RobustMPC(usys, np.eye(2), np.array([[0.01]]), u_max=2.0, y_max=1.5)
    assert mpc.algorithm == "B"
    x0 = np.array([1.0, 0.0])
    sol = mpc.solve(x0)
    assert sol.certificate.ok
    F, P = sol.F, sol.P
    for _ in range(20):
        x = x0.copy()
        for _ in range(40):
            d = rng.uniform(-1, 1, size=(1, 1))
            Ad, Bd = usys.perturbed(d)
            u = F @ x
            xn = Ad @ x + Bd @ u
            assert abs(u[0]) <= 2.0 + 1e-7
            assert abs(xn[0]) <= 1.5 + 1e-7
            assert xn @ P @ xn - x @ P @ x <= -(x @ x + 0.01 * u @ u) + 1e-6 * (1 + x @ P @ x)
            x = xn


def test_input_rate_augmentation(plant, rng):
    aug, kw = input_rate_augmentation(plant, Q1, R, u_max=1.0, du_max=0.2)
    mpc = RobustMPC(aug, **kw)
    x, u_prev = np.array([-1.0, 0.8]), np.array([0.0])
    for _ in range(25):
        z = np.concatenate([x, u_prev])
        sol = mpc.solve(z)
        du = sol.F @ z
        assert abs(du[0]) <= 0.2 + 1e-7
        u = u_prev + du
        assert abs(u[0]) <= 1.0 + 1e-7
        A, B = _model(plant, _random_delta(rng, plant.n_vertices))
        x, u_prev = A @ x + B @ u, u
    assert np.linalg.norm(x) < 1.0


def test_dpp_single_build_is_reused(plant):
    mpc = RobustMPC(plant, Q1, R, u_max=1.0, backend="cvxpy")
    prob = mpc.cvxpy_problem
    s1 = mpc.solve([1.0, 0.0])
    s2 = mpc.solve([0.0, 1.0])
    assert mpc.cvxpy_problem is prob and prob.is_dpp()
    assert not np.allclose(s1.F, s2.F)
    assert isinstance(mpc.problem, lc.mpc.KothareProblem) and mpc.problem.sys is plant


# -- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize("kw, match", [
    (dict(Q1=-np.eye(2)), "Q1 must be positive semidefinite"),
    (dict(Q1=np.array([[1.0, 2.0], [0.0, 1.0]])), "Q1 must be symmetric"),
    (dict(R=np.zeros((1, 1))), "R must be positive definite"),
    (dict(Q1=np.eye(3)), r"Q1 has shape \(3, 3\), expected \(2, 2\)"),
    (dict(u_max=[1.0, 2.0]), "u_max has 2 entries, expected 1"),
    (dict(u_max=0.0), "u_max must be positive"),
    (dict(y_max=[-1.0], C_y=[[1.0, 0.0]]), "y_max must be positive"),
    (dict(y_max=[1.0, 1.0], C_y=[[1.0, 0.0]]), "y_max has 2 entries, expected 1"),
    (dict(y_max=[1.0]), "no output matrix"),
    (dict(u_norm="max"), "u_norm must be"),
])
def test_bad_construction(plant, kw, match):
    args = dict(Q1=Q1, R=R)
    args.update(kw)
    # sizes are DimensionError; signs, definiteness, missing C and norm kinds ArgumentError
    err = lc.DimensionError if ("has shape" in match or " entries, " in match) \
        else lc.ArgumentError
    with pytest.raises(err, match=match):
        RobustMPC(plant, **args)


def test_bad_state(plant):
    mpc = RobustMPC(plant, Q1, R, u_max=1.0)
    with pytest.raises(lc.DimensionError, match="x contains NaN"):
        mpc.solve([np.nan, 0.0])
    with pytest.raises(lc.DimensionError, match="x has length 3"):
        mpc.solve([0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        mpc.solve([np.inf, 0.0])
    # γ ∝ ‖x‖² beyond the float range: a named refusal, not an overflow or a false "infeasible"
    for huge in ([1e200, 1.0], [1e300, -1e300]):
        with pytest.raises(lc.ArgumentError, match="x is too large"):
            mpc.solve(huge)
        with pytest.raises(lc.ArgumentError, match="x is too large"):
            RobustMPC(plant, Q1, R, backend="cvxpy").solve(huge)


def test_infeasible_initial_state(plant):
    mpc = RobustMPC(plant, Q1, R, u_max=0.05, y_max=[0.5], C_y=[[1.0, 0.0]])
    with pytest.raises(lc.InfeasibleError) as info:
        mpc.solve([50.0, -40.0])
    assert info.value.status is not None
    assert "infeasible" in str(info.value)


def test_euclidean_output_constraint(plant, rng):
    mpc = RobustMPC(plant, Q1, R, u_max=1.5, y_max=2.5, C_y=np.eye(2), y_norm="euclidean")
    sol = mpc.solve([-1.5, 1.0])
    assert sol.certificate.ok
    L = np.linalg.cholesky(sol.Q)
    for _ in range(300):
        z = rng.normal(size=2)
        z = L @ (z / np.linalg.norm(z))
        for A, B in zip(plant.A, plant.B2, strict=True):
            assert np.linalg.norm((A + B @ sol.F) @ z) <= 2.5 + 1e-6


def test_algorithm_b_multirate_previous_gain():
    A = np.array([[1.0, 0.1], [0.0, 0.99]])
    B = np.array([[0.0], [0.0787]])
    usys = lc.UncertainSystem(A, B, np.array([[0.0], [0.1]]), np.array([[0.0, 0.5]]),
                              C=np.array([[1.0, 0.0]]), dt=1.0)
    base = RobustMPC(usys, np.eye(2), np.array([[0.01]]), u_max=2.0, y_max=1.5)
    F_bar = base.solve([1.0, 0.0]).F
    mr = RobustMPC(usys, np.eye(2), np.array([[0.01]]), u_max=2.0, y_max=1.5, multirate=True)
    sol = mr.solve([0.8, 0.05], F_prev=F_bar)
    names = sol.certificate.margins
    assert sol.certificate.ok and "decrease_prev[0]" in names and "output_prev[0,0]" in names


# -- the dense IPM fast path (backend="ipm") ---------------------------------------------
@pytest.mark.parametrize("kw", [
    dict(u_max=1.0),
    dict(u_max=1.0, y_max=[2.0], C_y=[[1.0, 0.0]]),
    dict(u_max=1.0, u_norm="euclidean", y_max=2.5, C_y=np.eye(2), y_norm="euclidean"),
    dict(u_max=1.0, X_diagonal=True),
])
def test_ipm_backend_agrees_with_cvxpy(plant, kw):
    """Same problem, two solvers: the IPM point is certified and its γ is Clarabel's."""
    fast = RobustMPC(plant, Q1, R, **kw)
    ref = RobustMPC(plant, Q1, R, backend="cvxpy", **kw)
    for x in ([-2.0, 1.5], [0.5, -0.3]):
        a, b = fast.solve(x), ref.solve(x)
        assert a.solver == "IPM" and b.solver != "IPM"
        assert a.certificate.ok
        assert a.gamma == pytest.approx(b.gamma, rel=1e-4)


def test_dense_form_drops_exact_duplicate_lmis():
    """Vertices that differ only in a row the output constraint does not see give the same
    (3.13) LMI once per vertex; the dense form keeps one copy and the solution is unchanged."""
    A1 = np.array([[1.1, 0.2], [0.0, 0.9]])
    A2 = A1.copy()
    A2[1, 0] = 0.3           # the row of x2 differs; y = x1 sees only the first row
    sys = lc.PolytopicSystem(A=[A1, A2], B2=[np.array([[0.0], [1.0]])] * 2, dt=1.0)
    kw = dict(u_max=1.0, y_max=[2.0], C_y=[[1.0, 0.0]])
    fast = RobustMPC(sys, Q1, R, **kw)
    assert fast._dense.duplicates == {"output[0,1]": "output[0,0]"}
    assert "output[0,1]" not in fast._dense.names
    ref = RobustMPC(sys, Q1, R, backend="cvxpy", **kw)
    a, b = fast.solve([1.5, -1.0]), ref.solve([1.5, -1.0])
    assert a.solver == "IPM" and a.certificate.ok
    assert "output[0,1]" in a.certificate.margins      # the certificate checks every copy
    assert a.gamma == pytest.approx(b.gamma, rel=1e-4)


def test_ipm_backend_algorithm_b_and_multirate():
    A = np.array([[1.0, 0.1], [0.0, 0.99]])
    B = np.array([[0.0], [0.0787]])
    usys = lc.UncertainSystem(A, B, np.array([[0.0], [0.1]]), np.array([[0.0, 0.5]]),
                              Dqu=np.array([[0.2]]), blocks=[1], C=np.array([[1.0, 0.0]]), dt=1.0)
    for multirate in (False, True):
        kw = dict(u_max=2.0, y_max=1.5, multirate=multirate)
        fast = RobustMPC(usys, np.eye(2), np.array([[0.01]]), **kw)
        ref = RobustMPC(usys, np.eye(2), np.array([[0.01]]), backend="cvxpy", **kw)
        x = np.array([1.0, 0.0])
        args = (x,)
        if multirate:   # F̄: the (3.11) gain at x, as after a first update
            args = (x, RobustMPC(usys, np.eye(2), np.array([[0.01]]), u_max=2.0,
                                 y_max=1.5).solve(x).F)
        a, b = fast.solve(*args), ref.solve(*args)
        assert a.solver == "IPM" and a.certificate.ok
        assert a.gamma == pytest.approx(b.gamma, rel=1e-4)


def test_ipm_failure_falls_back_to_cvxpy(plant, monkeypatch):
    """An unusable IPM result is recorded and the cvxpy path answers (certified)."""
    import lpvctrl.mpc.kothare as kothare
    from lpvctrl.lmi.ipm import IPMResult

    monkeypatch.setattr(kothare, "solve_lmi", lambda c, g, **kw: IPMResult(
        np.zeros(c.size), "max_iter", 50, solve_time=0.5))
    sol = RobustMPC(plant, Q1, R, u_max=1.0).solve([-2.0, 1.5])
    assert sol.solver != "IPM" and sol.certificate.ok
    # a finite iterate is certified whatever the IPM's status; this one fails the certificate
    assert sol.report.attempts[0][0] == "IPM"
    assert sol.report.attempts[0][1].startswith("max_iter in 50 iterations, worst margin")
    assert sol.report.solve_time > 0.5   # the failed IPM's time is solver time too


def test_ipm_point_failing_certificate_is_not_returned(plant, monkeypatch):
    """A point the IPM calls optimal but that violates the LMIs never reaches the user."""
    import lpvctrl.mpc.kothare as kothare
    from lpvctrl.lmi.ipm import IPMResult

    monkeypatch.setattr(kothare, "solve_lmi",
                        lambda c, g, **kw: IPMResult(np.zeros(c.size), "optimal", 3))
    sol = RobustMPC(plant, Q1, R, u_max=1.0).solve([-2.0, 1.5])
    assert sol.solver != "IPM" and sol.certificate.ok
    assert sol.report.attempts[0][0] == "IPM" and "worst margin" in sol.report.attempts[0][1]


def test_ipm_backend_on_random_problems():
    """Random polytopic plants, weights, bounds and states: both backends agree on feasibility
    and on γ, and the fast path answers most of them itself."""
    rng = np.random.default_rng(1)
    answered, compared = 0, 0
    for _ in range(16):
        n, m, nv = int(rng.integers(2, 6)), int(rng.integers(1, 3)), int(rng.integers(2, 5))
        A0 = rng.normal(size=(n, n))
        A0 *= 1.1 / max(abs(np.linalg.eigvals(A0)))
        B0 = rng.normal(size=(n, m))
        sys = lc.PolytopicSystem(A=[A0 + 0.1 * rng.normal(size=(n, n)) for _ in range(nv)],
                                 B2=[B0 + 0.1 * rng.normal(size=(n, m)) for _ in range(nv)],
                                 dt=1.0)
        kw = dict(u_max=rng.uniform(0.5, 3, size=m))
        if rng.random() < 0.5:
            kw.update(y_max=[rng.uniform(1, 4)], C_y=rng.normal(size=(1, n)))
        Q1, R = np.diag(rng.uniform(0.1, 2, size=n)), np.diag(rng.uniform(0.01, 1, size=m))
        x = rng.normal(size=n) * rng.uniform(0.1, 2)
        out = []
        for backend in ("ipm", "cvxpy"):
            try:
                out.append(RobustMPC(sys, Q1, R, backend=backend, **kw).solve(x))
            except lc.InfeasibleError:
                out.append(None)
        a, b = out
        assert (a is None) == (b is None)
        if a is not None:
            compared += 1
            answered += a.solver == "IPM"
            assert a.certificate.ok
            assert a.gamma == pytest.approx(b.gamma, rel=1e-5)
    assert compared >= 10 and answered >= compared - 2


# -- the IPM's stopping rule, start point and warm start (issue "Real-time LMI MPC") -------
@pytest.fixture(scope="module")
def npp_dense():
    """The NPP (3.10) controller of the benchmarks and its dense IPM data at X0."""
    from lpvctrl.cases import npp
    from lpvctrl.cases.npp_model import npp_polytope

    mpc = RobustMPC(npp_polytope(), npp.Q1, npp.R, **npp.MPC_KW)
    xs = npp.X0 / mpc.problem.Dx
    return mpc, npp, mpc._dense.blocks(xs, mpc.margin_fast * mpc.margin)


def test_ipm_dual_residual_does_not_grow_late(npp_dense):
    """The standing 1e-14·tr(H)/P regularization of the Schur complement grew the dual
    residual 1e-13 → 6e-7 over the last iterations (cond(H) > 1e14), so tol_feas = 1e-8 was
    never met and every NPP solve ended "optimal_inaccurate" after 27–28 iterations; the
    primal update through R ΔS̃ Rᵀ did the same to the primal residual (piecewise MPC)."""
    from lpvctrl.lmi.ipm import solve_lmi
    from lpvctrl.mpc.kothare import IPM_OPTS

    mpc, _, blocks = npp_dense
    res = solve_lmi(mpc._dense.c, blocks, **IPM_OPTS)
    assert res.status == "optimal" and IPM_OPTS["exact_updates"]
    # the former rules (still the default of solve_lmi) end inaccurate on the same data
    old = dict(IPM_OPTS, exact_updates=False, tol_dres=1e-8, loose=1e3)
    assert solve_lmi(mpc._dense.c, blocks, **old).status == "optimal_inaccurate"
    hist = np.array([h[:5] for h in res.history])
    feasible = np.flatnonzero(hist[:, 3] < 1e-8)[0]
    assert np.max(hist[feasible:, 4]) < 1e-9        # dual residual, after the start-up
    assert np.max(hist[feasible:, 3]) < 1e-8        # primal residual stays down
    # the returned dual is the original-scale dual of the data: ⟨F_p, Z⟩ = c_p
    np.testing.assert_allclose(blocks.Fp @ res.Z, mpc._dense.c, atol=1e-6)


def test_ipm_stopping_rule_and_starts_reach_the_same_gamma(npp_dense):
    """The relative-gap stop (1e-6) and the data-scaled start end at the optimum of the strict
    rule to the γ accuracy they promise, in fewer iterations."""
    from lpvctrl.lmi.ipm import solve_lmi

    mpc, _, blocks = npp_dense
    c = mpc._dense.c
    # a reference 1000× stricter in the gap than the on-line rule (the last iterations of the
    # NPP solve reach gap 8.5e-11 with a dual residual of 4e-9: 1e-10 / 1e-9 is not met)
    strict = solve_lmi(c, blocks, tol_gap_abs=1e-12, tol_gap_rel=1e-9, tol_feas=1e-8,
                       exact_updates=True)
    assert strict.status == "optimal"
    for kw in (dict(tol_gap_rel=1e-6), dict(tol_gap_rel=1e-6, start="scaled")):
        res = solve_lmi(c, blocks, tol_gap_abs=1e-9, tol_feas=1e-8, exact_updates=True, **kw)
        assert res.status == "optimal" and res.iterations < strict.iterations
        assert 0 <= res.pobj - strict.pobj <= 1e-5 * strict.pobj


@pytest.mark.parametrize("mode", ["gamma", "primal", "primal-dual", None])
def test_ipm_warm_starts_are_certified_and_agree(npp_dense, monkeypatch, mode):
    """Each warm start along a closed loop of the NPP: every step answered by the IPM,
    certified, and its γ that of the cold-started Clarabel path."""
    import lpvctrl.mpc.kothare as kothare

    mpc, npp, _ = npp_dense
    monkeypatch.setattr(kothare, "IPM_WARM_START", mode)
    fast = RobustMPC(mpc.sys, npp.Q1, npp.R, **npp.MPC_KW)
    ref = RobustMPC(mpc.sys, npp.Q1, npp.R, backend="cvxpy", **npp.MPC_KW)
    x = npp.X0.copy()
    for _ in range(3):
        a = fast.solve(x)
        assert a.solver == "IPM" and a.certificate.ok
        assert a.gamma <= ref.solve(x).gamma * (1 + 1e-5)
        for _ in range(5):
            x = mpc.sys.A[0] @ x + mpc.sys.B2[0] @ (a.F @ x)
    assert (fast._last_ipm is not None) and fast._last_ipm[1].shape == (fast._dense._eye.size,)


def test_cvxpy_ladder_goes_on_after_an_inaccurate_certified_point(npp_dense):
    """At the NPP's x(0) Clarabel's first answer (static regularization) is
    ``optimal_inaccurate`` at a point certified 18.7 % above the optimum; the ladder goes on
    and keeps the tightest certified point (the next variant: within 1.5e-4 of the IPM)."""
    mpc, npp, _ = npp_dense
    ref = RobustMPC(mpc.sys, npp.Q1, npp.R, backend="cvxpy", **npp.MPC_KW)
    a, b = mpc.solve(npp.X0), ref.solve(npp.X0)
    assert a.solver == "IPM" and a.certificate.ok and b.certificate.ok
    assert abs(b.gamma - a.gamma) <= 1e-3 * a.gamma, (a.gamma, b.gamma)
    certified = [m for _, m in b.report.attempts if "worst margin" in m]
    assert len(certified) >= 2, b.report.attempts   # it did not stop at the first one


def test_balanced_warm_start_shifts_on_the_npp_loop(npp_dense, monkeypatch):
    """The every-sample (3.10) loop of the NPP on its first vertex (the multirate benchmark's
    baseline), 120 samples: from the previous solution with the balanced shifts
    (``solve_lmi(shift_rule="balanced")``, the default) every solve is certified at its first
    attempt and the loop takes well under the iterations of the uniform shifts (measured:
    8.8 against 19.4 per solve over 200 samples; from sample ~92 on the uniform rule took
    25–28, the active vertex's dual 1e4× the others' holding the start's gap); the γ of the
    two loops agree to the solver's tolerance."""
    import lpvctrl.mpc.kothare as kothare

    mpc, npp, _ = npp_dense
    orig = kothare.solve_lmi

    def loop(rule):
        its = []

        def spy(c, blocks, **kw):
            res = orig(c, blocks, **kw, shift_rule=rule)
            its.append(res.iterations)
            return res

        monkeypatch.setattr(kothare, "solve_lmi", spy)
        ctl = RobustMPC(mpc.sys, npp.Q1, npp.R, **npp.MPC_KW)
        x, gammas, retries = npp.X0.copy(), [], 0
        for _ in range(120):
            sol = ctl.solve(x)
            assert sol.solver == "IPM" and sol.certificate.ok
            retries += len(sol.report.attempts) > 1
            gammas.append(sol.gamma)
            x = mpc.sys.A[0] @ x + mpc.sys.B2[0] @ (sol.F @ x)
        monkeypatch.setattr(kothare, "solve_lmi", orig)
        return np.array(its[1:]), np.array(gammas), retries

    its_b, gam_b, retries_b = loop("balanced")
    its_u, gam_u, _ = loop("uniform")
    assert retries_b == 0
    assert its_b.sum() < 0.7 * its_u.sum(), (its_b.mean(), its_u.mean())
    assert np.max(np.abs(gam_b - gam_u) / gam_u) < 1e-3


def test_normalized_data_is_the_sdp_scaled_by_the_state(npp_dense, rng):
    """normalized_blocks at (x̂, ẑ, 1/s²) is the scaled SDP's data at (s·x̂, s²·ẑ) divided by
    s² block by block, (3.10c) by the congruence diag(1, 1/s) instead: the feasible sets
    correspond exactly (margins off)."""
    mpc, _, _ = npp_dense
    dense = mpc._dense
    for s in (1e-9, 3e-3, 1.0, 2.5e4):
        x_hat = rng.normal(size=mpc.nx)
        x_hat /= np.linalg.norm(x_hat)
        z_hat = rng.normal(size=dense.n_variables)
        norm = dense.normalized_blocks(x_hat, 0.0, 1.0 / s**2, 0.0)
        orig = dense.blocks(s * x_hat, 0.0)
        for j in range(len(norm.sizes)):
            B = orig.block(j, s**2 * z_hat)
            if j == dense.initial:
                D = np.diag(np.r_[1.0, np.full(mpc.nx, 1.0 / s)])
                B = D @ B @ D
            else:
                B = B / s**2
            np.testing.assert_allclose(norm.block(j, z_hat), B, rtol=1e-12,
                                       atol=1e-12 * np.abs(B).max())


@pytest.mark.parametrize("exponent", [-12.0, -6.0, -2.5, 0.0, 3.0])
def test_gamma_is_quadratic_in_the_state_scale(exponent):
    """Without bounds (3.10) is homogeneous: γ(εx) = ε²·γ(x) exactly. On the unnormalized
    data the IPM's gap test became absolute as γ → 0 (the certified γ of tiny states was off);
    the normalized solve gives the same relative accuracy at every scale."""
    A = [np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[1.0, 0.1], [-0.2, 0.98]])]
    B = [np.array([[0.005], [0.1]])] * 2
    sys = lc.PolytopicSystem(A=A, B2=B, dt=0.1)
    mpc = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]]))
    x = np.array([1.5, -1.0])
    ref = mpc.solve(x)
    eps = 10.0 ** exponent
    sol = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]])).solve(eps * x)
    assert sol.solver == ref.solver == "IPM" and sol.certificate.ok
    assert sol.gamma / eps**2 == pytest.approx(ref.gamma, rel=1e-5)


def test_origin_and_huge_states_get_the_bound_of_their_scale():
    """At x = 0 the bound is that of the tiniest scale (a unit state's γ ≈ 6 was reported
    when x = 0 was solved as x̂ = e₁ with s = 1); at ‖x‖ = 1e150 without bounds the
    normalized SDP is solved (the unnormalized one was declared infeasible)."""
    A = [np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[1.0, 0.1], [-0.2, 0.98]])]
    sys = lc.PolytopicSystem(A=A, B2=[np.array([[0.005], [0.1]])] * 2, dt=0.1)
    mpc = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]]))
    ref = mpc.solve(np.array([1.0, 0.0]))
    zero = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]])).solve(np.zeros(2))
    assert zero.solver == "IPM" and zero.certificate.ok and 0 <= zero.gamma <= 1e-290
    big = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]])).solve(np.array([1e150, 0.0]))
    assert big.solver == "IPM" and big.certificate.ok
    assert big.gamma / 1e300 == pytest.approx(ref.gamma, rel=1e-5)


def test_a_stalled_warm_start_does_not_keep_the_previous_bound():
    """After a solve at x = (1, 0) the warm start at 0 and at 1e-9 stopped ``numerical`` in one
    iteration at the previous point, certified γ = 18.38 (a fresh controller: 1.8e-299 and
    1.8e-17). A certified point that is not optimal no longer ends the solve: the cold start
    runs and the smaller certified γ is kept — the fresh controller's."""
    sys = lc.PolytopicSystem(A=np.array([[1, 0.1], [0, 1.0]]), B2=np.array([[0.005], [0.1]]),
                             dt=0.1)
    mpc = RobustMPC(sys, np.eye(2), np.eye(1), u_max=1.0)
    assert mpc.solve([1.0, 0.0]).gamma > 1.0
    for x in ([0.0, 0.0], [1e-9, 0.0], [1e-6, 0.0], [1.0, 0.0]):
        got = mpc.solve(x)
        ref = RobustMPC(sys, np.eye(2), np.eye(1), u_max=1.0).solve(x)
        assert got.certificate.ok and got.status == "optimal"
        assert got.gamma == pytest.approx(ref.gamma, rel=1e-6), x
    assert RobustMPC(sys, np.eye(2), np.eye(1), u_max=1.0).solve([0.0, 0.0]).gamma <= 1e-290


def test_warm_started_loop_keeps_gamma_decreasing_to_the_origin():
    """Theorem 3.3 along a closed loop that converges to ‖x‖ ~ 1e-20 (the tutorial's plant,
    primal–dual warm start): every step certified by the IPM and γ non-increasing in relative
    terms. On the unnormalized data the warm solves stopped with gap > objective and γ rose by
    60 % between two samples at γ ≈ 1e-7."""
    import lpvctrl.mpc.kothare as kothare

    assert kothare.IPM_WARM_START == "primal-dual"
    m, c = 1.0, 0.2
    sys_c = lc.PolytopicSystem(A=[np.array([[0.0, 1.0], [-k / m, -c / m]]) for k in (0.5, 2.0)],
                               B2=[np.array([[0.0], [1.0 / m]])] * 2, dt=None)
    sys = lc.discretize_polytopic(sys_c, 0.1)
    mpc = RobustMPC(sys, np.diag([1.0, 0.1]), np.array([[0.01]]), u_max=4.0)
    tm = lc.simulate(mpc, sys, np.array([1.5, -1.0]), 100, delta="random-vertex", rng=4)
    g = np.asarray(tm.gamma)
    assert g[-1] < 1e-20 * g[0]
    assert np.all(np.diff(g) <= 1e-4 * g[:-1])


@pytest.mark.parametrize("kw, exc, match", [
    (dict(z0=np.zeros(3)), "DimensionError", "z0 has length 3"),
    (dict(z0=np.full(1, np.nan)), "DimensionError", "z0 contains NaN"),
    (dict(Z0=np.ones(2)), "DimensionError", "Z0 has length 2"),
    (dict(start="cold"), "ArgumentError", "start must be one of"),
    (dict(shift=0.0), "ArgumentError", "shift must be > 0"),
    (dict(dual_shift=-1.0), "ArgumentError", "dual_shift must be > 0"),
    (dict(tol_dres=np.nan), "ArgumentError", "tol_dres must be > 0"),
    (dict(max_iter=0), "ArgumentError", "max_iter"),
    (dict(exact_updates="yes"), "ArgumentError", "exact_updates must be a boolean"),
    (dict(centering="gondzio"), "ArgumentError", "centering must be one of"),
    (dict(centering=["sdpt3"]), "ArgumentError", "centering must be one of"),
    (dict(keep_rel_gap=0.0), "ArgumentError", "keep_rel_gap must be > 0"),
    (dict(keep_rel_gap=np.inf), "ArgumentError", "keep_rel_gap"),
    (dict(keep_rel_gap="0.3"), "ArgumentError", "keep_rel_gap must be a real number"),
])
def test_solve_lmi_validates_its_start_and_stop_arguments(kw, exc, match):
    from lpvctrl import errors
    from lpvctrl.lmi.ipm import pack_blocks, solve_lmi

    blocks = pack_blocks([np.eye(2)], [np.eye(2)[None]])
    with pytest.raises(getattr(errors, exc), match=match):
        solve_lmi(np.ones(1), blocks, **kw)
    with pytest.raises(errors.DimensionError, match="c contains NaN"):
        solve_lmi(np.full(1, np.nan), blocks)


@pytest.mark.parametrize("backend", ["ipm", "cvxpy"])
@pytest.mark.parametrize("sc", [1e-3, 1e-5])
def test_states_in_badly_scaled_units_are_solved(backend, sc):
    """The same plant in the units x_s = T⁻¹x, T = diag(sc, 1/sc): declared infeasible
    ("feasible without u_max") before; the default x_scale now balances the states (powers of
    2, as the H∞ synthesis) once they spread by 2¹⁰, and γ is the well-scaled plant's."""
    A0 = np.array([[1.05, 0.1], [0.05, 0.95]])
    B0 = np.array([[0.1], [1.0]])
    ref = RobustMPC(lc.PolytopicSystem(A=[A0, 0.97 * A0], B2=B0, dt=1), np.eye(2), np.eye(1),
                    u_max=1.0, y_max=[1.0], C_y=[[1.0, 0.0]], backend=backend
                    ).solve(np.array([0.5, 0.5]))
    T = np.diag([sc, 1 / sc])
    Ti = np.linalg.inv(T)
    sys = lc.PolytopicSystem(A=[Ti @ A0 @ T, Ti @ (0.97 * A0) @ T], B2=Ti @ B0, dt=1)
    mpc = RobustMPC(sys, T @ T, np.eye(1), u_max=1.0, y_max=[1.0], C_y=[[sc, 0.0]],
                    backend=backend)
    sol = mpc.solve(Ti @ np.array([0.5, 0.5]))
    assert sol.certificate.ok and sol.gamma >= ref.gamma * (1 - 1e-6)
    assert sol.gamma == pytest.approx(ref.gamma, rel=1e-2)
    d = mpc.problem.Dx
    assert d[0] / d[1] >= 2.0 ** 10 and np.all(np.log2(d) == np.round(np.log2(d)))


def test_well_scaled_plants_keep_unit_state_scaling_and_auto_is_explicit():
    from lpvctrl.mpc import KothareProblem

    sys = lc.PolytopicSystem(A=[np.array([[1.05, 0.1], [0.05, 0.95]])],
                             B2=np.array([[0.1], [1.0]]), dt=1)
    assert np.array_equal(KothareProblem(sys, np.eye(2), np.eye(1)).Dx, np.ones(2))
    auto = KothareProblem(sys, np.eye(2), np.eye(1), x_scale="auto").Dx
    assert np.all(auto > 0) and np.all(np.log2(auto) == np.round(np.log2(auto)))
    with pytest.raises(lc.ArgumentError, match="x_scale must be an array or 'auto'"):
        KothareProblem(sys, np.eye(2), np.eye(1), x_scale="balanced")
