"""PiecewiseMPC backend="ipm": the dense IPM on the data of ``_lmi_family`` vs Clarabel.

Both backends solve the same SDP (3.31) with (3.42)/(3.43) and send their point through the
same certificate (exact γ); the γ they return must agree, the IPM's must be certified, and a
bad IPM point must fall back to the certified cvxpy path (counted).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError, InfeasibleError
from lpvctrl.lmi.ipm import IPMResult
from lpvctrl.mpc.piecewise import BOUND_SCALE_FLOOR, PiecewiseMPC
from lpvctrl.systems import Partition, PiecewisePolytopicSystem

U_MAX = 1.0
#: Largest relative γ difference IPM vs Clarabel accepted (measured max in the docs).
GAMMA_RTOL = 1e-4
#: Over the whole state / ρ space (hypothesis) the IPM's certified γ is at most this far above
#: Clarabel's: it found x = (0.277, 0.0099), ℓ = 1 at 1.6e-4 (the IPM ends "optimal_inaccurate"
#: on a stalled dual residual); docs/benchmarks.md.
GAMMA_RTOL_ANY = 1e-3
#: The vehicle case (test_vehicle_ipm_matches_clarabel).
VEHICLE_GAMMA_RTOL = 1e-3


def corner(rho):
    """The 2-state model of tests/test_mpc_piecewise.py (open-loop unstable for ρ > 0)."""
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


def make_sys():
    part = Partition.grid_1d([0.0, 1.0, 2.0])
    return PiecewisePolytopicSystem.from_function(
        part, corner, C=np.array([[1.0, 0.0]]), dt=1.0,
        Bp=np.array([[0.05, 0.0], [0.0, 0.05]]), Cq=np.array([[1.0, 0.0], [0.0, 0.0]]),
        Dqu=np.array([[0.0], [0.5]]), blocks=(1, 1))


def _pair(**kw):
    args = (make_sys(), np.diag([1.0, 0.1]), np.array([[0.1]]), U_MAX)
    return PiecewiseMPC(*args, backend="ipm", **kw), PiecewiseMPC(*args, backend="cvxpy", **kw)


@pytest.fixture(scope="module")
def pair():
    return _pair()


@pytest.fixture(scope="module")
def pair_y():
    return _pair(y_max=1.2)


def _agree(ipm, ref, x, ell):
    a, b = ipm.solve(x, ell), ref.solve(x, ell)
    assert a.certificate.ok and b.certificate.ok
    return a, b, abs(a.gamma - b.gamma) / abs(b.gamma)


def test_ipm_matches_clarabel_on_random_states(pair):
    ipm, ref = pair
    rng = np.random.default_rng(7)
    n_ipm0 = ipm.n_ipm
    worst = 0.0
    for _ in range(100):
        # states over three decades of size inside the feasible region (the normalization
        # x̂ = x/s is exercised)
        x = rng.uniform(-1.0, 1.0, 2) * 10.0 ** rng.uniform(-3.0, 0.0)
        ell = int(rng.integers(2))
        a, _, rel = _agree(ipm, ref, x, ell)
        worst = max(worst, rel)
        assert a.solver in ("IPM", "CLARABEL")
    assert worst <= GAMMA_RTOL, worst
    # the fast path answered (almost) every solve, small states included; the rest fell
    # back, certified
    assert ipm.n_ipm - n_ipm0 >= 95


def test_small_states_are_solved_at_the_bound_floor(ipm_results):
    """‖x‖ < BOUND_SCALE_FLOOR·u_max: the IPM answers with the bounds of that scale (tighter
    and inactive there), certified on the true problem; its γ is the optimum of the problem
    at the floor's bounds (Clarabel there) and within GAMMA_RTOL of Clarabel on the true
    bounds too, down to ‖x‖ = 1e-9."""
    ipm, ref = _pair()
    seen = ipm_results(ipm)     # the IPM's solutions (the controller keeps a warm iterate)
    for x in (np.array([3e-4, -2e-4]), np.array([-2e-6, 1e-6]), np.array([4e-10, 7e-10])):
        assert np.linalg.norm(x) < BOUND_SCALE_FLOOR * U_MAX
        sol = ipm.solve(x, 1)
        assert sol.solver == "IPM" and sol.certificate.ok
        s = float(np.linalg.norm(x))
        sb = BOUND_SCALE_FLOOR * U_MAX
        # the proof holds for the true bounds too: the LMIs at (u_max/s)² ⪰ those at (u_max/sb)²
        g_hat = sol.gamma / s ** 2
        vals = ipm._dense.values(seen[-1].z)
        assert ipm.certify_current(x / s, 1, s, vals=vals).ok
        assert ipm.certify_current(x / s, 1, s, vals=vals, sb=sb).ok
        assert ipm._cert_gamma <= g_hat * (1 + 1e-12)
        # Clarabel on the floor's bounds (the same normalized problem): the optimum
        ref.x_par.value, ref.sel_par.value = x / s, np.eye(ref.sys.n_cells)[1]
        ref.u2_par.value, ref.is2_par.value = (U_MAX / sb) ** 2, 1.0 / sb ** 2
        ref.problem.solve(solver="CLARABEL")
        g_ref = s ** 2 * float(ref.gv.value)
        assert abs(sol.gamma - g_ref) <= GAMMA_RTOL * g_ref, (x, sol.gamma, g_ref)
    assert ipm.n_fallbacks == 0 and ipm.n_ipm == 3


def test_ipm_output_constraint_and_componentwise_bound(pair_y):
    ipm, ref = pair_y
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = rng.uniform(-0.8, 0.8, 2)
        a, _, rel = _agree(ipm, ref, x, int(rng.integers(2)))
        assert a.solver == "IPM"
        assert rel <= GAMMA_RTOL
    vec = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), np.array([U_MAX]),
                       backend="ipm")
    ref_vec = PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), np.array([U_MAX]),
                           backend="cvxpy")
    a, _, rel = _agree(vec, ref_vec, np.array([0.5, -0.2]), 0)
    assert a.solver == "IPM" and rel <= GAMMA_RTOL


def test_ipm_data_is_the_lmi_family(pair):
    """F0 + Σ z_p F_p equals the family evaluated at a random z (affine data, one source)."""
    ipm, _ = pair
    dense = ipm._dense
    rng = np.random.default_rng(1)
    z = rng.normal(size=dense.P)
    x_hat, ell, s = np.array([0.6, -0.8]), 1, 2.0
    blocks = dense.blocks(x_hat, ell, (U_MAX / s) ** 2, 1.0 / s ** 2)
    vals = dense.values(z)
    mats = ipm._numeric_lmis(x_hat, ell, s, vals=vals)
    sizes = blocks.sizes
    offs = blocks.offsets
    flat = blocks.F0 + z @ blocks.Fp
    margin = np.concatenate([np.full(int(n) ** 2, ipm.margin) * np.eye(int(n)).ravel()
                             for n in sizes])
    flat = flat + margin
    by_name = {}
    for k, name in enumerate(dense.names):
        n = int(sizes[k])
        by_name[name] = flat[offs[k]:offs[k] + n * n].reshape(n, n)
    for name, M in mats.items():
        if name in by_name:
            np.testing.assert_allclose(by_name[name], M, atol=1e-12, err_msg=name)
    assert set(mats) <= set(by_name)


def test_fallback_on_garbage_ipm_point(monkeypatch):
    ipm, ref = _pair()
    bad = lambda c, blocks, z0: IPMResult(z=np.full(c.size, 3.0), status="optimal",  # noqa: E731
                                          iterations=1)
    monkeypatch.setattr(ipm, "_ipm_solve", bad)
    x = np.array([0.7, -0.2])
    sol = ipm.solve(x, 0)
    assert sol.certificate.ok and sol.solver == "CLARABEL"
    assert ipm.n_fallbacks == 1 and ipm.n_ipm == 0
    assert "worst margin" in ipm.ipm_log[-1]
    assert abs(sol.gamma - ref.solve(x, 0).gamma) <= 1e-6 * sol.gamma
    # a non-finite iterate falls back too, and through step() the record says "fresh"
    nan = lambda c, blocks, z0: IPMResult(z=np.full(c.size, np.nan), status="numerical",  # noqa: E731
                                          iterations=3)
    monkeypatch.setattr(ipm, "_ipm_solve", nan)
    ipm.step(x, 0.5)
    assert ipm.n_fallbacks == 2 and ipm.last.mode == "fresh"
    assert "numerical" in ipm.ipm_log[-1]


def test_backend_validated():
    with pytest.raises(ArgumentError, match="backend must be 'ipm' or 'cvxpy'"):
        PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), U_MAX, backend="mosek")


def test_vehicle_ipm_matches_clarabel():
    from lpvctrl.cases import vehicle_yaw as vy

    ipm, ref = vy.make_controller(backend="ipm"), vy.make_controller(backend="cvxpy")
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(20):
        # heading errors up to π (a reference step), small β and r
        x = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-0.05, 0.05),
                      rng.uniform(-0.3, 0.3)])
        _, _, rel = _agree(ipm, ref, x, int(rng.integers(5)))
        worst = max(worst, rel)
    # the covering reading of (3.61) (σ = 0.754, near the feasibility boundary 0.797) leaves a
    # thin feasible set: with the former margin 1e-6 the IPM's certified γ was up to 9.7e-4
    # above Clarabel's (x = (0.072, 0.016, −0.135), ℓ = 1); with 1e-9 the two are within
    # 3.8e-4 on these states (Clarabel above), docs/piecewise_mpc.md "Margins"
    assert worst <= VEHICLE_GAMMA_RTOL, worst
    assert ipm.n_ipm >= 18


def test_ipm_bound_non_increasing_on_lpv_model(pair):
    """Theorem 3.6 along a closed loop on the LPV model, every sample answered by the IPM."""
    ipm, _ = pair
    rng = np.random.default_rng(5)
    pw, unc = ipm.sys, ipm.sys.uncertainty
    x = np.array([1.0, -0.5])
    ipm.reset()
    n0 = ipm.n_ipm
    gam = []
    for rho in 1.0 + 0.9 * np.sin(0.7 * np.arange(14)):  # crosses the boundary ρ = 1
        u = ipm.step(x, rho)
        assert np.linalg.norm(u) <= U_MAX * (1 + 1e-7)
        A, B = pw.evaluate([rho], ipm.cell_prev)
        D = np.diag(rng.uniform(-1, 1, unc.n_p))
        x = A @ x + B @ u + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
        gam.append(ipm.history[-1]["gamma"])
    gam = np.array(gam)
    assert ipm.n_ipm - n0 == 14
    assert np.all(np.diff(gam) <= 1e-6 * gam[:-1] + 1e-12)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example(x=(0.875, 0.03125), mag=-0.5, rho_prev=2.0, rho=0.0)   # 1.6e-4, found by hypothesis
@example(x=(1.0, 1.0), mag=0.0, rho_prev=1.0, rho=1.0)          # infeasible for both
@given(x=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), mag=st.floats(-3.0, 0.0),
       rho_prev=st.floats(0.0, 2.0), rho=st.floats(0.0, 2.0))
def test_backends_agree_over_states_and_rho(pair, x, mag, rho_prev, rho):
    """Randomized agreement: at any state (three decades) and any ρ(k−1), ρ(k) both backends
    return certified solutions with the same γ, and the IPM's gain F_ℓj meets |u| ≤ u_max."""
    ipm, ref = pair
    x = np.array(x) * 10.0 ** mag
    assume(np.linalg.norm(x) > 1e-6)
    ell = ipm.select_cell(rho_prev, None)
    j = ipm.select_cell(rho, ell)
    try:
        b = ref.solve(x, ell)
    except InfeasibleError:
        # outside the feasible region (e.g. x = (1, 1)): the IPM backend must not find a
        # certified point either (it falls back to the same cvxpy path, which refuses)
        with pytest.raises(InfeasibleError):
            ipm.solve(x, ell)
        return
    a = ipm.solve(x, ell)
    assert a.certificate.ok and b.certificate.ok
    rel = abs(a.gamma - b.gamma) / abs(b.gamma)
    assert rel <= GAMMA_RTOL_ANY, (rel, a.solver)
    assert a.ell == b.ell == ell
    assert np.linalg.norm(a.F[(ell, j)] @ x) <= U_MAX * (1 + 1e-7)
    # the cost bound of (3.28) at the state it was solved at: V(x) ≤ γ
    assert a.V(x, ell) <= a.gamma * (1 + 1e-7)


def test_step_time_is_the_whole_step(pair, monkeypatch):
    """StepRecord.solve_time covers the whole on-line step (here a cell selection made slow),
    not just the solve; history keeps both and the answering solver."""
    ipm, _ = pair
    ipm.reset()
    orig = ipm.select_cell

    def slow(rho, ell):
        time.sleep(0.05)
        return orig(rho, ell)

    monkeypatch.setattr(ipm, "select_cell", slow)
    t0 = time.perf_counter()
    ipm.step(np.array([0.4, -0.3]), 0.5)
    outer = time.perf_counter() - t0
    rec, h = ipm.last, ipm.history[-1]
    assert rec.mode == "fresh"
    assert h["step_time"] == rec.solve_time
    assert h["wall"] + 0.09 <= rec.solve_time <= outer   # two selections at k = 0
    assert h["solver"] in ("IPM", "CLARABEL")


def test_vehicle_step_timing_summary():
    """Deadline misses, median / p99 and the fallback rate of the vehicle summary."""
    from lpvctrl.cases.vehicle_yaw import TS, step_timing

    t = np.array([0.05, 0.2, 0.01, 0.3, 0.02])
    fresh = np.array([True, True, False, True, False])
    s = step_timing(t, fresh, n_fallbacks=1, n_ipm=2)
    assert s["deadline_s"] == TS == 0.1
    assert s["deadline_misses"] == 2 and s["deadline_misses_solved"] == 2
    assert s["n_solved"] == 3 and s["n_steps"] == 5
    assert s["step_time_median_s"] == pytest.approx(0.05)
    assert s["solved_step_time_median_s"] == pytest.approx(0.2)
    assert s["step_time_p99_s"] == pytest.approx(np.percentile(t, 99))
    assert s["fallback_rate"] == pytest.approx(1 / 3)
    assert step_timing([], [], 0, 0)["step_time_median_s"] is None


@pytest.mark.parametrize("dual", [False, True])
def test_warm_start_certified_and_agrees_along_a_loop(monkeypatch, dual):
    """warm_start=True (the previous IPM point's z, and its dual Z with IPM_WARM_DUAL) along a
    closed loop: every sample answered by the IPM, certified, γ that of Clarabel."""
    import lpvctrl.mpc.piecewise as piecewise

    monkeypatch.setattr(piecewise, "IPM_WARM_DUAL", dual)
    ipm, ref = _pair(warm_start=True)
    rng = np.random.default_rng(3)
    pw, unc = ipm.sys, ipm.sys.uncertainty
    x = np.array([0.9, -0.4])
    seen = []
    spy = ipm._ipm_solve

    def record(c, blocks, z0, Z0=None):
        seen.append((z0 is not None, Z0 is not None))
        return spy(c, blocks, z0, Z0)

    monkeypatch.setattr(ipm, "_ipm_solve", record)
    for rho in 1.0 + 0.9 * np.sin(0.7 * np.arange(8)):
        u = ipm.step(x, rho)
        assert ipm.history[-1]["solver"] == "IPM"
        a, _, rel = _agree(ipm, ref, x, ipm.cell_prev)
        assert a.solver == "IPM" and rel <= GAMMA_RTOL
        A, B = pw.evaluate([rho], ipm.cell_prev)
        D = np.diag(rng.uniform(-1, 1, unc.n_p))
        x = A @ x + B @ u + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
    assert ipm.n_fallbacks == 0
    assert seen[0] == (False, False) and all(s == (True, dual) for s in seen[1:])


def _warm_loop(monkeypatch, keep, n=12, ref=None):
    """A warm-started closed loop with ``IPM_WARM_KEEP = keep``: the iterations of its
    solves, the certified γ and the points the next samples started from (each sample's γ
    checked against the cvxpy controller ``ref`` at the same state, when given)."""
    import lpvctrl.mpc.piecewise as piecewise

    monkeypatch.setattr(piecewise, "IPM_WARM_KEEP", keep)
    ipm, _ = _pair(warm_start=True)
    its, starts, kept = [], [], []
    spy = ipm._ipm_solve

    def record(c, blocks, z0, Z0=None):
        res = spy(c, blocks, z0, Z0)
        its.append(res.iterations)
        starts.append(None if z0 is None else np.array(z0))
        kept.append(res)
        return res

    monkeypatch.setattr(ipm, "_ipm_solve", record)
    rng = np.random.default_rng(3)
    pw, unc = ipm.sys, ipm.sys.uncertainty
    x, gam, scale = np.array([0.9, -0.4]), [], []
    for rho in 1.0 + 0.9 * np.sin(0.7 * np.arange(n)):
        ell = ipm.cell_prev
        u = ipm.step(x, rho)
        if ref is not None and ell is not None:     # the same state, solved by Clarabel
            want = ref.solve(x, ell)
            assert abs(ipm.last.gamma - want.gamma) <= GAMMA_RTOL * want.gamma
        assert ipm.history[-1]["solver"] == "IPM" and ipm.last.info["certificate"].ok
        assert ipm.last.mode == "fresh"
        gam.append(ipm.last.gamma)
        scale.append(float(np.linalg.norm(x)))
        A, B = pw.evaluate([rho], ipm.cell_prev)
        D = np.diag(rng.uniform(-1, 1, unc.n_p))
        x = A @ x + B @ u + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
    assert ipm.n_fallbacks == 0
    return np.array(its), np.array(gam), starts, kept, np.array(scale)


def test_warm_start_from_the_kept_iterate(monkeypatch):
    """IPM_WARM_KEEP: the next sample starts from the last iterate with a relative gap
    ≥ 0.3 (rescaled to its normalization), not from the solution; the loop takes fewer
    iterations (the vehicle benchmark: 17 → 12, docs/lmi.md), each sample certified with
    Clarabel's γ."""
    its0, _, _, _, _ = _warm_loop(monkeypatch, None)
    its, _, starts, kept, s = _warm_loop(monkeypatch, 0.3, ref=_pair()[1])
    assert its[1:].sum() < its0[1:].sum()
    for k in range(1, len(its)):
        prev = kept[k - 1]
        assert prev.z_warm is not prev.z   # a kept iterate, not the solution
        np.testing.assert_allclose(starts[k], (s[k - 1] / s[k]) ** 2 * prev.z_warm,
                                   rtol=1e-12)


@pytest.mark.parametrize("backend", ["ipm", "cvxpy"])
def test_active_floor_bounds_fall_back_to_the_true_bounds(monkeypatch, backend):
    """When the bounds of the floor's scale are active (here forced: a floor of 1e3·u_max
    leaves (u_max/s_b)² ≈ 1e-6, infeasible), solve retries with the true bounds: the same
    certified γ as without the floor."""
    import lpvctrl.mpc.piecewise as pwm

    x = np.array([0.3, -0.2])
    ipm, ref = _pair()
    ctl = ipm if backend == "ipm" else ref
    want = ctl.solve(x, 1)
    monkeypatch.setattr(pwm, "BOUND_SCALE_FLOOR", 1e3)
    got = ctl.solve(x, 1)
    assert got.certificate.ok
    assert abs(got.gamma - want.gamma) <= GAMMA_RTOL * want.gamma
