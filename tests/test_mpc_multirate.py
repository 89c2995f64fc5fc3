"""Multirate gain update (3.17)–(3.19), smooth transition (3.20), fault handling."""

import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl.bench.baselines import cvxpy_robust_mpc
from lpvctrl.mpc import MultirateMPC, RobustMPC, simulate
from lpvctrl.mpc.multirate import REUSED

Q1 = np.eye(2)
R = np.array([[0.1]])
U_MAX, Y_MAX = 1.0, 3.0
KW = dict(u_max=U_MAX, y_max=[Y_MAX], C_y=[[1.0, 0.0]])
X0 = np.array([-2.0, 1.5])


def _lpv_step(plant, rng):
    def step(x, u):
        d = rng.random(plant.n_vertices)
        d[rng.integers(plant.n_vertices)] += 2.0
        d /= d.sum()
        A = np.tensordot(d, np.asarray(plant.A), axes=1)
        B = np.tensordot(d, np.asarray(plant.B2), axes=1)
        return A @ x + B @ u
    return step


def _check_constraints(res):
    assert np.all(np.abs(res.u) <= U_MAX + 1e-7)
    assert np.all(np.abs(res.x[1:, 0]) <= Y_MAX + 1e-7)


def test_index_convention_without_interpolation(plant, rng):
    ctl = MultirateMPC(plant, Q1, R, M=4, ell=2, **KW)
    res = simulate(ctl, _lpv_step(plant, rng), X0, 12)
    avail = {k: s.F for k, s in ctl.solutions}
    F0 = ctl.initial.F
    # k = 0, 1: initial (3.10) gain; the gain computed from x_0 runs from k = 2 on
    np.testing.assert_allclose(res.F[0], F0)
    np.testing.assert_allclose(res.F[1], F0)
    for k in range(2, 6):
        np.testing.assert_allclose(res.F[k], avail[2])
    for k in range(6, 10):
        np.testing.assert_allclose(res.F[k], avail[6])
    assert [e.k for e in ctl.events] == [0, 4, 8]
    _check_constraints(res)


def test_index_convention_with_interpolation(plant, rng):
    M, ell = 5, 2
    ctl = MultirateMPC(plant, Q1, R, M=M, ell=ell, interpolate=True, **KW)
    res = simulate(ctl, _lpv_step(plant, rng), X0, 11)
    sols = dict(ctl.solutions)
    F_prev, F_new = ctl.initial.F, sols[ell].F
    for i in range(M):
        w = 0.0 if i <= ell else (i - ell) / (M - ell)
        np.testing.assert_allclose(res.F[i], F_prev + w * (F_new - F_prev), atol=1e-12)
    # next period: F(k−M) fully in force at its start
    np.testing.assert_allclose(res.F[M], F_new)
    _check_constraints(res)


def test_previous_gain_lmis_hold(plant, rng):
    """(3.19c–e): the ellipsoid of F(k) is invariant, constraints hold, under F̄ too."""
    mpc = RobustMPC(plant, Q1, R, multirate=True, **KW)
    F_bar = RobustMPC(plant, Q1, R, **KW).solve(X0).F
    x = np.array([-1.5, 1.0])
    sol = mpc.solve(x, F_prev=F_bar)
    assert sol.certificate.ok
    assert any(k.startswith("decrease_prev") for k in sol.certificate.margins)
    assert any(k.startswith("input_prev") for k in sol.certificate.margins)
    L = np.linalg.cholesky(sol.Q)
    Qi = np.linalg.inv(sol.Q)
    for _ in range(300):
        z = rng.normal(size=2)
        z = L @ (z / np.linalg.norm(z))
        lam = rng.random()
        F = lam * sol.F + (1 - lam) * F_bar  # every convex combination (3.20)
        assert abs(F @ z)[0] <= U_MAX + 1e-6
        for A, B in zip(plant.A, plant.B2, strict=True):
            zn = (A + B @ F) @ z
            assert abs(zn[0]) <= Y_MAX + 1e-6
            assert zn @ Qi @ zn <= 1 + 1e-6


def test_missing_previous_gain(plant):
    mpc = RobustMPC(plant, Q1, R, multirate=True, **KW)
    with pytest.raises(lc.ArgumentError, match="needs the previous gain"):
        mpc.solve(X0)
    with pytest.raises(lc.DimensionError, match=r"F_prev has shape"):
        mpc.solve(X0, F_prev=np.zeros((2, 2)))


@pytest.mark.parametrize("policy", [dict(M=1, ell=0), dict(M=2, ell=2),
                                    dict(M=6, ell=2, interpolate=True)])
def test_fault_injection_keeps_constraints(plant, policy):
    """A fraction of the solves fail (every kind of fault): constraints still hold."""
    rng = np.random.default_rng(7)
    kinds = ["infeasible", "exception", "inaccurate", "deadline"]
    faults = {}

    def injector(k):
        if rng.random() < 0.4:
            faults[k] = kinds[len(faults) % 4]
            return faults[k]
        return None

    ctl = MultirateMPC(plant, Q1, R, fault_injector=injector, **policy, **KW)
    res = simulate(ctl, _lpv_step(plant, np.random.default_rng(3)), X0, 30 * policy["M"] // 2 + 20)
    _check_constraints(res)
    fault_ks = [e.k for e in res.events if e.kind == "fault"]
    assert set(faults) <= set(fault_ks)  # every injected fault recorded (real ones too)
    # the error class is a field: callers never parse the reason text
    expected = {"infeasible": "InfeasibleError", "exception": "FaultInjected",
                "inaccurate": "InfeasibleError", "deadline": "deadline"}
    by_k = {e.k: e for e in res.events if e.kind == "fault"}
    for k, kind in faults.items():
        assert by_k[k].error == expected[kind], (k, kind, by_k[k])
    assert all(e.error is None for e in res.events if e.kind == "update")
    assert len(fault_ks) >= 3 and len(fault_ks) < len(res.events)
    assert np.linalg.norm(res.x[-1]) < np.linalg.norm(X0)


@pytest.mark.parametrize("answer", ["bogus", 1, "", "Infeasible", ["deadline"]])
def test_an_unknown_fault_is_refused_not_ignored(plant, answer):
    """An injector answering anything else than None or a known fault ran an ordinary update
    and counted no fault."""
    from lpvctrl.mpc.multirate import INJECTED_FAULTS

    assert INJECTED_FAULTS == ("infeasible", "exception", "inaccurate", "deadline")
    ctl = MultirateMPC(plant, Q1, R, M=2, ell=1, fault_injector=lambda k: answer, **KW)
    x = np.array(X0, dtype=float)
    ctl.reset(x)
    with pytest.raises(lc.ArgumentError, match="fault_injector"):
        for _ in range(6):
            x = plant.A[0] @ x + plant.B2[0] @ ctl.step(x)


def test_deadline_keeps_initial_gain(plant, rng):
    ctl = MultirateMPC(plant, Q1, R, M=2, ell=1, deadline=1e-9, **KW)
    res = simulate(ctl, _lpv_step(plant, rng), X0, 8)
    # k = 0 reuses the (3.10) solution at x0 (nothing computed); k = 2, 4, 6 miss the deadline
    assert len(ctl.events) == 4 and ctl.n_faults == 3
    assert ctl.events[0].kind == "update" and ctl.events[0].reason == REUSED
    assert all("deadline" in e.reason and e.error == "deadline" for e in ctl.events[1:])
    for F in res.F:
        np.testing.assert_allclose(F, ctl.initial.F)
    _check_constraints(res)


def test_lyapunov_bound_non_increasing_every_step_and_multirate(plant, rng):
    """V(x_k) = x_kᵀP x_k with P of the gain in force: non-increasing (Theorems 3.3/3.4)."""
    for policy in (dict(M=1, ell=0), dict(M=4, ell=2, interpolate=True)):
        ctl = MultirateMPC(plant, Q1, R, **policy, **KW)
        res = simulate(ctl, _lpv_step(plant, rng), X0, 16)
        # between updates: the latest available solution's P bounds a decreasing V
        sols = ctl.solutions
        for j, (k_av, sol) in enumerate(sols):
            k_end = sols[j + 1][0] if j + 1 < len(sols) else len(res.u)
            V = [sol.V(res.x[k]) for k in range(k_av, k_end + 1)]
            assert np.all(np.diff(V) <= 1e-6 * (1 + V[0]))


@pytest.mark.parametrize("kw, match", [
    (dict(M=0), "M must be"), (dict(M=2, ell=3), "ell must satisfy"),
    (dict(M=2, ell=2, interpolate=True), "needs M > ell"), (dict(deadline=-1.0), "deadline"),
    (dict(M=2.5), "M must be an integer"), (dict(M=True), "M must be an integer"),
    (dict(ell=-1), "ell must be >= 0"), (dict(interpolate="no"), "interpolate must be True"),
    (dict(deadline=float("nan")), "deadline"), (dict(deadline="1"), "deadline"),
    (dict(fault_injector=3), "fault_injector must be callable"),
    (dict(previous_gain_lmis=1), "previous_gain_lmis must be True"),
])
def test_bad_policy(plant, kw, match):
    with pytest.raises(lc.ArgumentError, match=match):
        MultirateMPC(plant, Q1, R, **kw)


def test_policy_318_gain_applied_from_k_plus_ell(plant, rng):
    """(3.18), M = ℓ = 2: the gain computed from x_k runs on [k+2, k+4)."""
    ctl = MultirateMPC(plant, Q1, R, M=2, ell=2, **KW)
    res = simulate(ctl, _lpv_step(plant, rng), X0, 10)
    sols = dict(ctl.solutions)
    assert sorted(sols) == [0, 2, 4, 6, 8]
    np.testing.assert_allclose(res.F[0], ctl.initial.F)
    np.testing.assert_allclose(res.F[1], ctl.initial.F)
    for k in (2, 4, 6, 8):
        np.testing.assert_allclose(res.F[k], sols[k].F)
        np.testing.assert_allclose(res.F[k + 1], sols[k].F)
        # it was computed from x_{k−2} with F̄ = the gain running then
        np.testing.assert_allclose(sols[k].x, res.x[k - 2])
        np.testing.assert_allclose(sols[k].F_prev, res.F[k - 2])
    _check_constraints(res)


@pytest.mark.parametrize("policy", [dict(M=1, ell=0), dict(M=3, ell=1, interpolate=True)])
def test_first_update_reuses_the_initial_solution_exactly(plant, policy):
    """At k = 0 the update problem is (3.10)/(3.19) at x0 with F̄ = F(3.10 at x0); its optimum
    is the initial solution. Check against solving it for real."""
    ctl = MultirateMPC(plant, Q1, R, **policy, **KW)
    ctl.reset(X0)
    ctl.step(X0)
    assert ctl.events[0].reason == REUSED
    mpc = ctl.update_mpc
    args = (X0, ctl.initial.F) if mpc.multirate else (X0,)
    real = cvxpy_robust_mpc(mpc).solve(*args)
    assert real.gamma == pytest.approx(ctl.initial.gamma, rel=1e-4)


def test_online_calls_validated(plant):
    """step() before reset() is NotInitializedError; NaN/complex/huge states are refused
    without advancing the controller."""
    ctl = MultirateMPC(plant, Q1, R, M=3, ell=1, **KW)
    with pytest.raises(lc.NotInitializedError, match=r"reset\(x0\) before step"):
        ctl.step(X0)
    with pytest.raises(lc.NotInitializedError, match="reset"):
        ctl.gain(0)
    with pytest.raises(RuntimeError):          # NotInitializedError is still a RuntimeError
        ctl.step(X0)
    with pytest.raises(lc.DimensionError, match="^x0 contains NaN"):
        ctl.reset([np.nan, 0.0])
    with pytest.raises(lc.InfeasibleError, match=r"x0 = \[100.0, 0.0\]"):
        ctl.reset([100.0, 0.0])
    ctl.reset(X0)
    ctl.step(X0)
    for bad, match in (([np.nan, 0.0], "^x contains NaN"), ([np.inf, 1.0], "^x contains NaN"),
                       (np.array([1.0 + 2j, 0.0]), "^x must be real"), ([1.0], "^x has length"),
                       ([True, False], "^x must be real numbers"), ("ab", "^x must be a real"),
                       (-1.7e308 * np.sign(ctl.running_gain[0]), "too large")):
        k = ctl.k
        with pytest.raises(lc.DimensionError, match=match):
            ctl.step(bad)
        assert ctl.k == k
    u = ctl.step(X0)
    assert np.all(np.isfinite(u))
    with pytest.raises(lc.ArgumentError, match="current period"):
        ctl.gain(ctl.k + 10)
    with pytest.raises(lc.ArgumentError, match="k must be an integer"):
        ctl.gain(True)


@pytest.mark.parametrize("mode", ["primal", "primal-dual"])
def test_warm_started_319_updates_are_certified(plant, rng, monkeypatch, mode):
    """(3.19) warm-started from the previous (3.19) IPM point (z, and Z): every update is the
    IPM's, certified, and its γ is that of the cold-started solve at the same x and F̄."""
    import lpvctrl.mpc.kothare as kothare

    monkeypatch.setattr(kothare, "IPM_WARM_START", mode)
    ctl = MultirateMPC(plant, Q1, R, M=3, ell=1, **KW)
    cold = RobustMPC(plant, Q1, R, multirate=True, **KW)
    step = _lpv_step(plant, rng)
    x = X0.copy()
    ctl.reset(x)
    seen = []
    orig = kothare.RobustMPC.solve

    def spy(self, x, F_prev=None, **kw):
        sol = orig(self, x, F_prev, **kw)
        if self.multirate:
            seen.append((np.array(x), np.array(F_prev), sol))
        return sol

    monkeypatch.setattr(kothare.RobustMPC, "solve", spy)
    for _ in range(10):
        x = step(x, ctl.step(x))
    monkeypatch.setattr(kothare.RobustMPC, "solve", orig)
    monkeypatch.setattr(kothare, "IPM_WARM_START", None)
    assert len(seen) >= 3
    assert ctl.update_mpc._last_ipm is not None
    for xk, Fk, sol in seen:
        assert sol.solver == "IPM" and sol.certificate.ok
        assert sol.gamma == pytest.approx(cold.solve(xk, F_prev=Fk).gamma, rel=1e-5)


def test_319_updates_warm_start_from_the_kept_iterate(plant, monkeypatch):
    """IPM_WARM_KEEP_MULTIRATE: with M ≥ IPM_WARM_KEEP_MIN_M a (3.19) update starts from the
    previous update's last iterate of relative gap ≥ 0.3, M samples old, not from its
    solution — fewer iterations over the warm updates of a loop (the NPP's LPV model at
    M = 2 … 20: 11.8 → 10.5, docs/lmi.md), every update certified; the per-sample (3.10)
    solves and updates one sample apart keep the solution."""
    import lpvctrl.mpc.kothare as kothare

    assert kothare.IPM_WARM_KEEP is None and kothare.IPM_WARM_KEEP_MULTIRATE == 0.3
    assert kothare.IPM_WARM_KEEP_MIN_M == 2
    for M, want in ((1, None), (2, 0.3), (4, 0.3), (20, 0.3)):   # updates M samples apart
        ctl = MultirateMPC(plant, Q1, R, M=M, ell=1, **KW)
        assert ctl.update_mpc.warm_keep == want and ctl.base.warm_keep is None

    def loop(keep):
        monkeypatch.setattr(kothare, "IPM_WARM_KEEP_MULTIRATE", keep)
        its = []
        orig = kothare.solve_lmi

        def spy(c, blocks, **kw):
            res = orig(c, blocks, **kw)
            if "z0" in kw:
                its.append(res.iterations)
            return res

        monkeypatch.setattr(kothare, "solve_lmi", spy)
        solve = kothare.RobustMPC.solve

        def certified(self, x, F_prev=None, **kw):
            sol = solve(self, x, F_prev, **kw)
            assert sol.solver == "IPM" and sol.certificate.ok
            return sol

        monkeypatch.setattr(kothare.RobustMPC, "solve", certified)
        ctl = MultirateMPC(plant, Q1, R, M=8, ell=1, **KW)
        step = _lpv_step(plant, np.random.default_rng(11))
        x = X0.copy()
        ctl.reset(x)
        for _ in range(64):
            x = step(x, ctl.step(x))
        monkeypatch.setattr(kothare, "solve_lmi", orig)
        monkeypatch.setattr(kothare.RobustMPC, "solve", solve)
        assert len(its) >= 6 and all(e.kind == "update" for e in ctl.events)
        return np.array(its)

    base, kept = loop(None), loop(0.3)
    assert kept.sum() < base.sum(), (kept, base)



@pytest.mark.parametrize("M", [1, 4])
def test_reset_repeats_a_fresh_controllers_run(plant, M):
    """A second run after reset(x0) gives a fresh controller's inputs bit for bit: neither
    the (3.10) nor the (3.19) solves warm-start from the previous run (they did: the second
    run's inputs differed by 0.065 on the NPP at M = 5)."""
    def run(ctl):
        step = _lpv_step(plant, np.random.default_rng(5))
        x = X0.copy()
        ctl.reset(x)
        us = []
        for _ in range(16):
            us.append(ctl.step(x))
            x = step(x, us[-1])
        return np.array(us)

    ctl = MultirateMPC(plant, Q1, R, M=M, ell=min(2, M - 1) if M > 1 else 1, **KW)
    first, second = run(ctl), run(ctl)
    fresh = run(MultirateMPC(plant, Q1, R, M=M, ell=min(2, M - 1) if M > 1 else 1, **KW))
    np.testing.assert_array_equal(first, fresh)
    np.testing.assert_array_equal(second, fresh)


def _uncertain_plant():
    A = np.array([[1.0, 0.1], [0.0, 0.99]])
    return lc.UncertainSystem(A, np.array([[0.0], [0.0787]]), np.array([[0.0], [0.1]]),
                              np.array([[0.0, 0.5]]), Dqu=np.array([[0.2]]), blocks=[1],
                              C=np.array([[1.0, 0.0]]), dt=1.0)


@pytest.mark.parametrize("case", ["A", "B (Λ, T multipliers)", "Euclidean u and y"])
def test_lifted_point_is_feasible_for_the_first_update(plant, case):
    """DenseBackend.lifted_point: the (3.10) solution at x0 lifted into (3.19)'s layout with
    F̄ = its own gain Y Q⁻¹ keeps Q, Y, γ, X (Λ, T), sets the F̄ family's multipliers to the
    gain family's and copies the gain family's duals into the F̄ family; every block of the
    (3.19) data at the lifted point equals its (3.10) counterpart (the F̄ family's the gain
    family's), so the point is as feasible."""
    sys, kw = {
        "A": (plant, KW),
        "B (Λ, T multipliers)": (_uncertain_plant(), KW),
        "Euclidean u and y": (plant, dict(u_max=U_MAX, u_norm="euclidean", y_max=Y_MAX,
                                          y_norm="euclidean", C_y=[[1.0, 0.0]])),
    }[case]
    base = RobustMPC(sys, Q1, R, **kw)
    upd = RobustMPC(sys, Q1, R, multirate=True, **kw)
    sol = base.solve(X0)
    assert sol.solver == "IPM"
    z, Z, s = base._last_ipm
    Fs = (sol.F * (1.0 / upd.problem.Du)[:, None]) * upd.problem.Dx[None, :]
    d10, d19 = base._dense, upd._dense
    d19.set_previous_gain(Fs)
    zl, Zl = d19.lifted_point(d10, z, Z)
    assert zl.shape == (d19.n_variables,) and Zl.shape == (int(d19._offsets[-1]),)
    x_hat = X0 / base.problem.Dx / s
    b10 = d10.normalized_blocks(x_hat, 0.0, 1.0 / s ** 2, 0.0)
    b19 = d19.normalized_blocks(x_hat, 0.0, 1.0 / s ** 2, 0.0)
    where = {name: j for j, name in enumerate(d10.names)}
    assert any("_prev" in name for name in d19.names)
    for j, lmi in enumerate(d19.lmis):
        k = where[lmi.name.replace("_prev", "", 1) if lmi.family == "_prev" else lmi.name]
        A, B = b19.block(j, zl), b10.block(k, z)
        np.testing.assert_allclose(A, B, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(B).max()))
        o, n = int(d19._offsets[j]), int(d19._packed.sizes[j])
        ok = int(d10._offsets[k])
        np.testing.assert_array_equal(Zl[o:o + n * n], Z[ok:ok + n * n])


def test_first_update_starts_from_the_initial_solution_lifted(monkeypatch):
    """The first computed (3.19) update of an M = 20 loop on the NPP starts from the reset's
    (3.10) point lifted (19 instead of 30 IPM iterations, docs/lmi.md), is certified, and its
    γ is that of the cold-started solve at the same x and F̄."""
    import lpvctrl.mpc.kothare as kothare
    from lpvctrl.cases import npp
    from lpvctrl.cases.npp_model import npp_polytope

    sys = npp_polytope()
    orig = kothare.solve_lmi
    calls = []

    def spy(c, blocks, **kw):
        res = orig(c, blocks, **kw)
        calls.append((blocks.F0.size, "z0" in kw, res.iterations))
        return res

    monkeypatch.setattr(kothare, "solve_lmi", spy)
    ctl = MultirateMPC(sys, npp.Q1, npp.R, M=20, ell=2, interpolate=True, **npp.MPC_KW)
    x = npp.X0.copy()
    ctl.reset(x)
    n10 = calls[-1][0]
    for _ in range(21):
        u = ctl.step(x)
        x = sys.A[0] @ x + sys.B2[0] @ u
    monkeypatch.setattr(kothare, "solve_lmi", orig)
    first = [cl for cl in calls if cl[0] != n10][0]
    assert first[1], "the first (3.19) update was not warm-started"
    k, sol = ctl.solutions[-1]
    assert sol.solver == "IPM" and sol.certificate.ok and sol.F_prev is not None
    cold = RobustMPC(sys, npp.Q1, npp.R, multirate=True, **npp.MPC_KW)
    calls.clear()
    monkeypatch.setattr(kothare, "solve_lmi", spy)
    ref = cold.solve(sol.x, F_prev=sol.F_prev)
    assert not calls[0][1] and first[2] < calls[0][2], (first, calls[0])
    assert sol.gamma == pytest.approx(ref.gamma, rel=1e-5)


def test_cvxpy_319_keeps_the_tightest_certified_point():
    """(3.19) on the cvxpy backend at a state of the NPP loop: Clarabel's first answer is
    ``optimal`` but its exact bound is 13.6 % above the IPM's γ (a point at the boundary of a
    γ-free LMI); the ladder goes on (variants, then the robust margin) and keeps the tightest
    certified point (1.3 % above)."""
    from lpvctrl.cases import npp
    from lpvctrl.cases.npp_model import npp_polytope

    sys = npp_polytope()
    x = np.array([-8.53305745, -4.63290197, -1.42434193, -0.1591205])
    F_prev = RobustMPC(sys, npp.Q1, npp.R, **npp.MPC_KW).solve(x).F
    kw = dict(npp.MPC_KW, multirate=True)
    a = RobustMPC(sys, npp.Q1, npp.R, **kw).solve(x, F_prev)
    b = RobustMPC(sys, npp.Q1, npp.R, **dict(kw, backend="cvxpy")).solve(x, F_prev)
    assert a.solver == "IPM" and a.certificate.ok and b.certificate.ok
    assert a.gamma * (1 - 1e-4) <= b.gamma <= 1.05 * a.gamma, (a.gamma, b.gamma)
