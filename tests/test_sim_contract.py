"""The one on-line contract (lpvctrl.sim): every law through the same 50-step loop."""

from __future__ import annotations

import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.interpolation import interpolation_design
from lpvctrl.mpc import MultirateMPC
from lpvctrl.systems import Partition

N = 50
KB = np.array([[-0.47, -0.53]])
U_MAX = 1.0


def _corner(rho):
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


@pytest.fixture(scope="module")
def lpv():
    return unstable_system()


@pytest.fixture(scope="module")
def mpc_plant(lpv):
    return lc.PolytopicSystem(A=list(lpv.A), B2=list(lpv.B2), dt=1.0)


@pytest.fixture(scope="module")
def design(lpv):
    ka = lc.hinf_state_feedback(lpv).K
    return interpolation_design(lpv, [ka, ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15,
                                nested=True)


@pytest.fixture(scope="module")
def pw_sys():
    return lc.PiecewisePolytopicSystem.from_function(
        Partition.grid_1d([0.0, 1.0, 2.0]), _corner, C=np.array([[1.0, 0.0]]), dt=1.0)


def _interp(mode):
    def make(fx):
        return (lc.InterpolatingController(design=fx["design"], mode=mode), fx["lpv"],
                np.array([-2.0, 1.5]), dict(w=UNSTABLE_W))
    return make


def _robust(fx):
    return (lc.RobustMPC(fx["mpc_plant"], np.eye(2), np.array([[0.1]]), u_max=U_MAX),
            fx["mpc_plant"], np.array([-1.0, 0.8]), {})


def _multirate(fx):
    return (MultirateMPC(fx["mpc_plant"], np.eye(2), np.array([[0.1]]), M=5, ell=2,
                         u_max=U_MAX), fx["mpc_plant"], np.array([-1.0, 0.8]), {})


def _piecewise(fx):
    rho = 1.0 + np.sin(np.arange(N) / 6.0)  # a slowly varying ρ(k) ∈ [0, 2]
    return (lc.PiecewiseMPC(fx["pw_sys"], np.diag([1.0, 0.1]), np.array([[0.1]]), U_MAX),
            fx["pw_sys"], np.array([1.0, -0.5]), dict(rho=rho[:, None]))


def _feedback(fx):
    ka = lc.hinf_state_feedback(fx["lpv"])
    return lc.StateFeedback(ka, gamma=ka.gamma), fx["lpv"], np.array([0.5, -0.2]), \
        dict(w=UNSTABLE_W)


def _formation(fx):
    # two vehicles of the thesis on its path, 50 samples of 0.1 s: a short horizon
    from lpvctrl.cases.formation import TARGETS, W_THESIS, X0, thesis_setup
    from lpvctrl.formation import FormationController, vehicle_plant

    setup = thesis_setup(W=W_THESIS, targets=TARGETS[:2])
    return (FormationController(setup, bound=1.0 / 252.0), vehicle_plant(setup, 2, Ts=0.1),
            X0[:2].ravel(), dict(continuous=True))


LAWS = {"type1": _interp("type1"), "type2": _interp("type2"), "type3": _interp("type3"),
        "kothare": _robust, "multirate": _multirate, "piecewise": _piecewise,
        "feedback": _feedback, "formation": _formation}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_every_law_through_the_same_loop(law, lpv, mpc_plant, design, pw_sys):
    fx = dict(lpv=lpv, mpc_plant=mpc_plant, design=design, pw_sys=pw_sys)
    ctrl, plant, x0, signals = LAWS[law](fx)
    assert isinstance(ctrl, lc.Controller)
    tr = lc.simulate(ctrl, plant, x0, N, rng=7, **signals)
    assert isinstance(tr, lc.Trajectory) and tr.n == N and len(tr.records) == N
    assert tr.x.shape == (N + 1, len(x0)) and np.all(np.isfinite(tr.x))
    assert [r.k for r in tr.records] == list(range(N))
    levels = {lv.n: lv for lv in design.levels}
    for k, rec in enumerate(tr.records):
        assert rec.certified, (law, k)
        np.testing.assert_array_equal(rec.u, tr.u[k])
        assert rec.solve_time >= 0.0
        if law.startswith("type"):
            # set membership at every step (Lemma 4.5): the split x̂_k of the active level
            # lies in its Ŝ and sums to x_k, and u_k ∈ U
            lev = levels[rec.info["level"]]
            xh = rec.info["xhat"]
            assert np.max(lev.S_hat.A @ xh - lev.S_hat.b) <= 1e-7, (law, k)
            np.testing.assert_allclose(lev.ext.Pi_x @ xh, tr.x[k], atol=1e-9)
            assert np.all(np.abs(tr.u[k]) <= UNSTABLE_U * (1 + 1e-9)), (law, k)
            assert rec.gamma <= design.gamma_hat * (1 + 1e-12)
        elif law == "feedback":
            assert rec.gamma == pytest.approx(ctrl.gamma)
        elif law == "formation":
            # the dynamic inverse is exact (2.21) and the storage S (2.30) does not increase
            # from sample to sample (Ṡ ≤ −k‖ζ2‖² − λ*‖ε3‖²); the model rate is ≤ 0 too
            assert rec.mode == "hierarchical" and rec.gamma == pytest.approx(1.0 / 252.0)
            assert rec.info["inversion_residual"] <= 1e-9, (k, rec.info)
            assert rec.info["Sdot_model"] <= 0.0, (k, rec.info)
            if k:
                assert rec.info["S"] <= tr.records[k - 1].info["S"] * (1 + 1e-9), k
            np.testing.assert_allclose(rec.info["z3c"].ravel(), tr.xc[k], atol=0)
        else:
            # the certificate of the solution in force is proven, and its input bound holds
            cert = rec.info["certificate"]
            assert cert is not None and cert.ok and not cert.failed, (law, k)
            assert np.all(np.abs(tr.u[k]) <= U_MAX * (1 + 1e-7)), (law, k)
            if "Q" in rec.info and rec.mode in ("kothare", "fresh"):
                # x_k lies in the invariant ellipsoid of the solution computed at x_k
                xq = tr.x[k] @ np.linalg.solve(rec.info["Q"], tr.x[k])
                assert xq <= 1 + 1e-7, (law, k, xq)
    if law == "formation":
        assert tr.status == "ok" and tr.xc.shape == (N + 1, 4)
        assert tr.records[-1].info["S"] < 0.9 * tr.records[0].info["S"]
        return
    assert tr.max_violation(U=UNSTABLE_U if law.startswith("type") else U_MAX) <= 1e-7
    if law in ("kothare", "multirate", "piecewise"):
        # Theorem 3.2 / 3.6: the certified bound never increases along the closed loop
        g = tr.gamma
        assert np.all(np.diff(g) <= 1e-6 * np.maximum(1.0, g[:-1])), (law, g)


def test_kothare_keeps_a_certified_solution_on_a_solver_fault(mpc_plant, monkeypatch):
    mpc = lc.RobustMPC(mpc_plant, np.eye(2), np.array([[0.1]]), u_max=U_MAX)
    real, calls = mpc.solve, []

    def flaky(x, F_prev=None):
        calls.append(1)
        if len(calls) % 3 == 0:
            raise lc.SolverError("injected fault", status="injected")
        return real(x, F_prev)

    monkeypatch.setattr(mpc, "solve", flaky)
    tr = lc.simulate(mpc, mpc_plant, [-1.0, 0.8], 30)
    kept = [r for r in tr.records if r.mode == "kept"]
    assert kept and all(r.fallbacks and "SolverError" in r.fallbacks[0] for r in kept)
    assert tr.n_fallbacks == len(kept)
    assert np.all(np.abs(tr.u) <= U_MAX * (1 + 1e-7))


def test_kothare_fault_outside_the_kept_ellipsoid_raises(mpc_plant, monkeypatch):
    mpc = lc.RobustMPC(mpc_plant, np.eye(2), np.array([[0.1]]), u_max=U_MAX)
    mpc.reset([-1.0, 0.8])
    mpc.step([-1.0, 0.8])
    monkeypatch.setattr(mpc, "solve", lambda x, F_prev=None: (_ for _ in ()).throw(
        lc.InfeasibleError("injected", status="injected")))
    with pytest.raises(lc.InfeasibleError, match="outside the kept solution's invariant"):
        mpc.step([50.0, 50.0])
    with pytest.raises(lc.NotInitializedError, match="reset"):
        lc.RobustMPC(mpc_plant, np.eye(2), np.array([[0.1]]), u_max=U_MAX).step([0.1, 0.0])


def test_mpc_solution_input(mpc_plant):
    sol = lc.RobustMPC(mpc_plant, np.eye(2), np.array([[0.1]]), u_max=U_MAX).solve([-1, 0.8])
    np.testing.assert_allclose(sol.u, sol.F @ np.array([-1.0, 0.8]))


def test_interpolation_simulate_is_a_view_of_sim(lpv, design):
    """The Chapter 4 monitors from the records equal a hand-written loop with delta_prev."""
    rng = np.random.default_rng(3)
    d, w = lc.interpolation.random_admissible_signals(rng, 30, lpv.n_vertices, UNSTABLE_W,
                                                      lpv.nw)
    x0 = np.array([-2.0, 1.5])
    res = lc.interpolation.simulate(lpv, lc.InterpolatingController(design=design,
                                                                     mode="type1"),
                                    x0, d, w, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W)
    ic = lc.InterpolatingController(design=design, mode="type1")
    ic.reset(x0)
    x, d_prev = x0.copy(), None
    for k in range(30):
        u = ic.step(x, d_prev)
        np.testing.assert_allclose(u, res.u[k], rtol=0, atol=1e-12)
        v = lpv.evaluate(d[k])
        x = v.A @ x + v.B1 @ w[k] + v.B2 @ u
        d_prev = d[k]
    np.testing.assert_allclose(x, res.x[-1], rtol=0, atol=1e-12)
    assert res.dissipation.max() <= 1e-7 * max(1.0, res.V[0])


def test_simulate_validates_its_arguments(mpc_plant, lpv):
    ctrl = lc.StateFeedback(np.array([[-0.5, -1.0]]))
    with pytest.raises(lc.ArgumentError, match="plant must be"):
        lc.simulate(ctrl, "plant", [0.0, 0.0], 5)
    with pytest.raises(lc.ArgumentError, match="n must be"):
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], -1)
    with pytest.raises(lc.DimensionError, match="x0"):
        lc.simulate(ctrl, mpc_plant, [0.0, np.nan], 5)
    with pytest.raises(lc.DimensionError, match="delta has 3 rows"):
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], 5, delta=np.full((3, 2), 0.5))
    with pytest.raises(lc.ArgumentError, match=r"delta\[0\]"):  # off the simplex
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], 5, delta=np.full((5, 2), 0.7))
    with pytest.raises(lc.ArgumentError, match="named signals"):
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], 5, delta="sine")
    with pytest.raises(lc.ArgumentError, match="no disturbance input"):
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], 5, w=0.1)
    with pytest.raises(lc.ArgumentError, match="Ts must be"):
        lc.SampledPlant(lambda t, x, u, w: -x, 0.0, 2)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("bad", [np.full(2, np.nan), np.array([np.inf, 0.0]), np.zeros(3),
                                 "x", None])
def test_a_bad_derivative_of_the_plant_is_refused_not_integrated(bad, mpc_plant):
    # a NaN derivative made solve_ivp shrink its step forever (the run never returned); a
    # wrong length failed inside it as a raw ValueError
    plant = lc.SampledPlant(lambda t, x, u, w: bad, 0.1, 2)
    ctrl = lc.StateFeedback([[-1.0, -0.5]])
    with pytest.raises(lc.DimensionError, match="rhs"):
        lc.simulate(ctrl, plant, [0.5, 0.5], 3)
    with pytest.raises(lc.DimensionError, match="rhs"):
        plant(np.array([0.5, 0.5]), np.zeros(1), 0)
    events = lc.SampledPlant(lambda t, x, u, w: bad, 0.1, 2, events={"x1": lambda t, x: 1.0})
    with pytest.raises(lc.DimensionError, match="rhs"):
        lc.simulate(ctrl, events, [0.5, 0.5], 3)


@pytest.mark.parametrize("bad", ["a", [np.nan], [[1.0], [2.0]], None])
def test_a_disturbance_callable_returning_no_real_vector_is_named(bad):
    sys = lc.PolytopicSystem(A=np.eye(2) * 0.9, B2=np.ones((2, 1)), B1=np.ones((2, 1)), dt=0.1)
    with pytest.raises(lc.DimensionError, match="w at sample 0"):
        lc.simulate(lc.StateFeedback([[-0.1, -0.1]]), sys, [0.5, 0.5], 5, w=lambda k, x: bad)


def test_a_sample_time_other_than_the_plants_is_refused():
    # Ts = 0.5 on a plant with dt = 0.1 returned t = [0, 0.5, 1, 1.5] for steps of 0.1 s
    sys = lc.PolytopicSystem(A=np.eye(2) * 0.9, B2=np.ones((2, 1)), dt=0.1)
    sf = lc.StateFeedback([[-0.1, -0.1]])
    with pytest.raises(lc.ArgumentError, match="contradicts the plant's sample time 0.1"):
        lc.simulate(sf, sys, [0.5, 0.5], 3, Ts=0.5)
    plant = lc.SampledPlant(lambda t, x, u, w: -x, 0.2, 2)
    with pytest.raises(lc.ArgumentError, match="sample time 0.2"):
        lc.simulate(sf, plant, [0.5, 0.5], 3, Ts=0.1)
    np.testing.assert_allclose(lc.simulate(sf, sys, [0.5, 0.5], 3, Ts=0.1).t,
                               [0.0, 0.1, 0.2, 0.3])
    # a callable plant has no sample time of its own: Ts labels t
    tr = lc.simulate(sf, lambda x, u, k: 0.5 * x, [0.5, 0.5], 2, Ts=0.5)
    np.testing.assert_allclose(tr.t, [0.0, 0.5, 1.0])


def test_a_sampled_plant_needs_a_state():
    with pytest.raises(lc.ArgumentError, match="nx must be >= 1"):
        lc.SampledPlant(lambda t, x, u, w: x, 0.1, 0)


def test_sampled_plant_matches_the_exact_discretization():
    """ẋ = Ax + Bu under a ZOH equals the zoh model (scipy's expm) at the samples."""
    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[0.0], [1.0]])
    plant = lc.SampledPlant(lambda t, x, u, w: A @ x + B @ u, 0.1, 2, rtol=1e-11, atol=1e-13)
    Ad, Bd = lc.zoh(A, B, 0.1)
    sysd = lc.PolytopicSystem(A=[Ad], B2=[Bd], dt=0.1)
    K = np.array([[-1.0, -0.8]])
    a = lc.simulate(lc.StateFeedback(K), plant, [1.0, 0.0], 40)
    b = lc.simulate(lc.StateFeedback(K), sysd, [1.0, 0.0], 40)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    np.testing.assert_allclose(a.t, b.t)
    assert "Trajectory(n=40" in repr(a) and "StateFeedback(nu=1" in repr(a.records and
                                                                      lc.StateFeedback(K))


def test_continuous_mode_validates_its_arguments(mpc_plant):
    ctrl = lc.StateFeedback(np.array([[-0.5, -1.0]]))
    plant = lc.SampledPlant(lambda t, x, u, w: -x + np.r_[0.0, u[0]], 0.1, 2)
    with pytest.raises(lc.ArgumentError, match="need a SampledPlant"):
        lc.simulate(ctrl, mpc_plant, [0.0, 0.0], 5, continuous=True)
    with pytest.raises(lc.ArgumentError, match="ContinuousController; StateFeedback has no"):
        lc.simulate(ctrl, plant, [0.0, 0.0], 5, continuous=True)
    with pytest.raises(lc.ArgumentError, match="continuous must be True or False"):
        lc.simulate(ctrl, plant, [0.0, 0.0], 5, continuous="yes")
    with pytest.raises(lc.DimensionError, match="times must be strictly increasing"):
        lc.simulate(ctrl, plant, [0.0, 0.0], times=[0.0, 0.2, 0.1])
    with pytest.raises(lc.DimensionError, match="times has 3 entries"):
        lc.simulate(ctrl, plant, [0.0, 0.0], 5, times=[0.0, 0.1, 0.2])
    with pytest.raises(lc.ArgumentError, match="n .* is required"):
        lc.simulate(ctrl, plant, [0.0, 0.0])
    with pytest.raises(lc.ArgumentError, match="method must be one of"):
        lc.SampledPlant(lambda t, x, u, w: -x, 0.1, 2, method="euler")
    with pytest.raises(lc.ArgumentError, match="events"):
        lc.SampledPlant(lambda t, x, u, w: -x, 0.1, 2, events={"floor": 3.0})


def test_sampled_plant_event_ends_the_run_at_the_last_full_sample():
    """ẋ = −1 from x = 1 crosses the event x = 0.45 in the interval [0.5, 0.6]: the run keeps
    the samples up to t = 0.5 and says why it ended; non-uniform ``times`` are the t axis."""
    plant = lc.SampledPlant(lambda t, x, u, w: np.array([-1.0]), 0.1, 1,
                            events={"x_floor": lambda t, x: x[0] - 0.45})
    ctrl = lc.StateFeedback(np.zeros((1, 1)))
    times = np.r_[0.0, 0.05, np.arange(1, 11) * 0.1]
    tr = lc.simulate(ctrl, plant, [1.0], times=times)
    assert tr.status == "x_floor" and tr.n == 6 and len(tr.records) == 6
    np.testing.assert_allclose(tr.t, times[:7])
    np.testing.assert_allclose(tr.x[:, 0], 1.0 - times[:7], atol=1e-9)
    full = lc.simulate(ctrl, lc.SampledPlant(plant.rhs, 0.1, 1), [1.0], times=times)
    assert full.status == "ok" and full.n == 11
