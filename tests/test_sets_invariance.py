"""Algorithm 1 (maximal d-invariant set) and its exact verification."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lpvctrl as lc
from lpvctrl.bench.baselines import naive_max_d_invariant_set, reference_extended_system
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    LpvError,
    NotConvergedError,
    NotInSetError,
)
from lpvctrl.sets import Polytope, max_d_invariant_set, verify_d_invariant


@pytest.fixture(scope="module")
def unstable_gains():
    sys = unstable_system()
    Ka = lc.hinf_state_feedback(sys).K
    Kb = lc.hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X,
                                U=UNSTABLE_U).K
    return sys, Ka, Kb


def _diag_sys(a1, a2, B1=None):
    A = np.diag([a1, a2])
    return lc.PolytopicSystem(A=[A, -A], B1=B1, dt=1.0)


def test_closed_form_lti_maximal_set():
    """x+ = ±diag(.5, −.5) x + w, |w_i| ≤ 0.1, X = {|x1+x2| ≤ 1} ∩ box(10).

    Rows cₖᵀx ≤ 1 − Σ_{j<k} 0.1‖cⱼ‖₁ with cₖ = (Aᵀ)ᵏ(1, 1): the maximal d-invariant set is
    {|x1 + x2| ≤ 1, |x1 − x2| ≤ 1.6} (all later rows are redundant); area 3.2.
    """
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    X = Polytope(np.vstack([[[1, 1], [-1, -1]], np.eye(2), -np.eye(2)]),
                 [1, 1, 10, 10, 10, 10])
    res = max_d_invariant_set(sys, X=X, W=[0.1, 0.1])
    expected = Polytope([[1, 1], [-1, -1], [1, -1], [-1, 1]], [1, 1, 1.6, 1.6])
    assert res.converged
    assert res.set.equals(expected, tol=1e-9)
    assert res.set.n_constraints == 4
    assert res.set.area() == pytest.approx(3.2)
    assert res.violation <= res.eps
    # without disturbance the second pair is |x1 − x2| ≤ 2
    res0 = max_d_invariant_set(sys, X=X)
    assert res0.set.equals(Polytope([[1, 1], [-1, -1], [1, -1], [-1, 1]], [1, 1, 2, 2]))


def test_closed_form_box_invariant_itself():
    """x+ = diag(a) x + w with x̄(1 − |a|) ≥ w̄: X itself is the maximal d-invariant set."""
    sys = lc.PolytopicSystem(A=[np.diag([0.9, -0.5]), np.diag([0.5, 0.8])], B1=np.eye(2), dt=1.0)
    res = max_d_invariant_set(sys, X=[1.0, 2.0], W=[0.1, 0.4])
    assert res.set.equals(Polytope.box([-1, -2], [1, 2]))
    assert res.iterations == 0 and res.passes == 1


def test_unstable_example_ka_kb(unstable_gains):
    sys, Ka, Kb = unstable_gains
    ra = max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    rb = max_d_invariant_set(sys, K=Kb, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    # prototype measurements: Ka 8 facets / 2 iterations, Kb 12 facets / 4
    assert (ra.set.n_constraints, ra.iterations) == (8, 2)
    assert (rb.set.n_constraints, rb.iterations) == (12, 4)
    for r, K in ((ra, Ka), (rb, Kb)):
        assert r.converged and r.violation <= r.eps
        v = verify_d_invariant(r.set, sys, K=K, W=UNSTABLE_W, X=UNSTABLE_X, U=UNSTABLE_U)
        assert v <= r.eps
        assert r.cmax_history[-1] <= r.eps and all(c > r.eps for c in r.cmax_history[:-1])
        assert len(r.facet_counts) == r.passes + 1
    assert rb.set.area() > 2 * ra.set.area()
    # a strictly smaller set is not invariant-maximal; a shrunken copy fails verification
    bigger = ra.set.scale(1.05)
    assert verify_d_invariant(bigger, sys, K=Ka, W=UNSTABLE_W, X=UNSTABLE_X,
                              U=UNSTABLE_U) > 1e-3


def test_simulation_stays_in_set(unstable_gains, rng):
    sys, _, Kb = unstable_gains
    S = max_d_invariant_set(sys, K=Kb, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W).set
    V = S.vertices()
    for _ in range(20):
        lam = rng.dirichlet(np.ones(len(V)))
        x = lam @ V
        for _ in range(40):
            d = rng.uniform()
            m = sys.evaluate([d, 1 - d])
            w = rng.choice([-0.3, 0.3]) * rng.uniform(0.5, 1.0)
            u = Kb @ x
            assert abs(u[0]) <= 1 + 1e-9 and np.all(np.abs(x) <= 5 + 1e-9)
            x = m.A @ x + m.B2 @ u + m.B1[:, 0] * w
            assert S.contains(x, tol=1e-7)


def test_extended_16d_matches_naive(unstable_gains):
    sys, Ka, Kb = unstable_gains
    ext, Xh, Pi = reference_extended_system(sys, [Ka] * 7 + [Kb], UNSTABLE_X, UNSTABLE_U, 15.0)
    assert ext.nx == 16 and Xh.dim == 16
    res = max_d_invariant_set(ext, X=Xh, W=UNSTABLE_W)
    # prototype measurements: 88 facets, 6 iterations
    assert (res.set.n_constraints, res.iterations) == (88, 6)
    assert verify_d_invariant(res.set, ext, W=UNSTABLE_W, X=Xh) <= res.eps
    proj = res.set.projection(matrix=Pi)
    assert proj.converged and proj.inner_area == pytest.approx(proj.outer_area, rel=1e-9)
    # S = Πx Ŝ contains the set of Kb alone... and is contained in X
    Sb = max_d_invariant_set(sys, K=Kb, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W).set
    assert Sb.issubset(proj.polytope, tol=1e-7)
    assert proj.polytope.issubset(Polytope.from_bounds(UNSTABLE_X), tol=1e-7)


def test_naive_prototype_agrees_small(unstable_gains):
    sys, _, Kb = unstable_gains
    res = max_d_invariant_set(sys, K=Kb, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    cl = sys.closed_loop(Kb)
    H = np.vstack([np.eye(2), -np.eye(2), Kb, -Kb])
    h = np.array([5, 5, 5, 5, 1, 1.0])
    Hn, hn, passes, _, _ = naive_max_d_invariant_set(list(cl.A), list(cl.B1), UNSTABLE_W, H, h)
    assert Polytope(Hn, hn).equals(res.set, tol=1e-8)
    assert passes == res.passes


def _random_stable_case(seed, nx):
    """Random contractive polytopic closed loop, optionally with a gain and input bounds."""
    rng = np.random.default_rng(seed)
    L = int(rng.integers(1, 4))
    with_K = bool(rng.integers(0, 2))
    Acl = []
    for _ in range(L):
        M = rng.normal(size=(nx, nx))
        Acl.append(rng.uniform(0.3, 0.95) * M / np.linalg.norm(M, 2))
    B1 = [rng.normal(size=(nx, 1)) for _ in range(L)]
    Xp = Polytope.from_bounds(rng.uniform(1.0, 3.0, size=nx))
    Xp = Xp & Polytope(rng.normal(size=(2, nx)), rng.uniform(0.8, 2.0, size=2))
    W = np.array([0.02 * float(rng.uniform(0.5, 1.0))])
    if with_K:
        B2 = [rng.normal(size=(nx, 1)) for _ in range(L)]
        K = rng.normal(size=(1, nx))
        A = [a - b @ K for a, b in zip(Acl, B2, strict=True)]   # so that A + B2 K = Acl
        sys = lc.PolytopicSystem(A=A, B2=B2, B1=B1, dt=1.0)
        U = np.array([float(rng.uniform(0.5, 2.0))])
        return sys, K, Xp, U, W, Acl
    return lc.PolytopicSystem(A=Acl, B1=B1, dt=1.0), None, Xp, None, W, Acl


def _facet_point(S, j, rng):
    """A point in the relative interior of facet j: mean of maximizers of perturbed normals."""
    pts = []
    for _ in range(6):
        d = S.A[j] + 1e-3 * rng.normal(size=S.dim)
        _, x = S.support_point(d)
        if abs(S.A[j] @ x - S.b[j]) < 1e-9:
            pts.append(x)
    if not pts:
        pts = [S.support_point(S.A[j])[1]]
    return np.mean(pts, axis=0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 100_000), nx=st.integers(2, 3))
def test_random_stable_loops_invariant_and_maximal(seed, nx):
    sys, K, Xp, U, W, Acl = _random_stable_case(seed, nx)
    res = max_d_invariant_set(sys, K=K, X=Xp, U=U, W=W)
    S = res.set
    assert res.converged and res.violation <= res.eps
    assert verify_d_invariant(S, sys, K=K, W=W, X=Xp, U=U) <= res.eps
    S0 = Xp if K is None else Xp & Polytope(np.vstack([K, -K]), np.concatenate([U, U]))
    # maximality: a point just outside any facet either violates X ∩ {Kx ∈ U} or has, for some
    # vertex and extreme disturbance, a successor outside S
    rng = np.random.default_rng(seed)
    delta = 1e-5
    for j in range(S.n_constraints):
        x = _facet_point(S, j, rng) + delta * S.A[j]
        assert x not in S
        out_S0 = S0.violation(x) > 0
        succ_out = any(S.violation(Ai @ x + Bi @ w) > 0
                       for Ai, Bi in zip(Acl, sys.B1, strict=True) for w in (-W, W))
        assert out_S0 or succ_out
    # and random points of S stay in S under random vertex/disturbance steps
    V = S.vertices()
    for _ in range(20):
        x = rng.dirichlet(np.ones(len(V))) @ V
        d = rng.dirichlet(np.ones(len(Acl)))
        Am = sum(di * Ai for di, Ai in zip(d, Acl, strict=True))
        Bm = sum(di * Bi for di, Bi in zip(d, sys.B1, strict=True))
        x2 = Am @ x + Bm @ rng.uniform(-W, W)
        assert S.contains(x2, tol=1e-8)


def test_progress_callback_and_result_fields():
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    X = Polytope(np.vstack([[[1, 1], [-1, -1]], np.eye(2), -np.eye(2)]), [1, 1, 10, 10, 10, 10])
    calls = []
    res = max_d_invariant_set(sys, X=X, W=[0.1, 0.1], progress=lambda *a: calls.append(a))
    assert len(calls) == res.passes
    assert res.n_lps > 0 and res.n_verify_lps > 0
    assert len(res.cmax_history) == res.passes


def test_polytopic_W_lp_tightening_matches_box():
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    X = Polytope(np.vstack([[[1, 1], [-1, -1]], np.eye(2), -np.eye(2)]), [1, 1, 10, 10, 10, 10])
    Wbox = Polytope.box([-0.1, -0.1], [0.1, 0.1])
    # the same box with a redundant extra row: not recognized as a box -> LP tightening
    Wpoly = Polytope(np.vstack([Wbox.A, [[1.0, 1.0]]]), np.append(Wbox.b, 1.0))
    r1 = max_d_invariant_set(sys, X=X, W=Wbox)
    r2 = max_d_invariant_set(sys, X=X, W=Wpoly)
    assert r1.set.equals(r2.set, tol=1e-9)
    # a genuinely polytopic W (a diamond |w1| + |w2| ≤ 0.1) gives a larger set than the box
    Wd = Polytope([[1, 1], [1, -1], [-1, 1], [-1, -1]], [0.1] * 4)
    r3 = max_d_invariant_set(sys, X=X, W=Wd)
    assert r1.set.issubset(r3.set) and r3.set.area() > r1.set.area() + 1e-6
    assert verify_d_invariant(r3.set, sys, W=Wd, X=X) <= r3.eps


# ---------------------------------------------------------------------------- bad input
def test_bad_inputs(unstable_gains):
    sys, Ka, _ = unstable_gains
    with pytest.raises(NotInSetError, match="W does not contain the origin"):
        max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, U=UNSTABLE_U,
                            W=Polytope.box([0.1], [0.3]))
    with pytest.raises(NotInSetError, match="X does not contain the origin"):
        max_d_invariant_set(sys, K=Ka, X=Polytope.box([1, 1], [2, 2]), U=UNSTABLE_U)
    with pytest.raises(NotInSetError, match="U does not contain the origin"):
        max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, U=Polytope.box([0.5], [1]))
    with pytest.raises(ArgumentError, match="unbounded"):
        max_d_invariant_set(sys, K=Ka, X=Polytope([[1.0, 0], [-1, 0]], [5, 5]))
    with pytest.raises(DimensionError, match="K has shape"):
        max_d_invariant_set(sys, K=np.ones((2, 2)), X=UNSTABLE_X)
    with pytest.raises(InfeasibleError, match="X is empty"):
        max_d_invariant_set(sys, K=Ka, X=Polytope.box([-1, -1], [1, 1]) &
                            Polytope.box([2, 2], [3, 3]))
    with pytest.raises(ArgumentError, match="X \\(state constraint set\\) is required"):
        max_d_invariant_set(sys, K=Ka)
    with pytest.raises(DimensionError, match="W lives in R\\^2"):
        max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, W=Polytope.box([-1, -1], [1, 1]))
    with pytest.raises(ArgumentError, match=r"continuous-time \(dt=None\): discretize first"):
        max_d_invariant_set(sys.with_dt(None), K=Ka, X=UNSTABLE_X)
    with pytest.raises(ArgumentError, match="U given but K is None"):
        max_d_invariant_set(sys, X=UNSTABLE_X, U=UNSTABLE_U)


def test_empty_intersection():
    sys = _diag_sys(0.5, 0.5)
    # X ∩ {Kx ∈ U} empty although X and U each contain 0 is impossible; with X not containing 0
    X = Polytope([[1.0, 0], [-1, 0], [0, 1], [0, -1]], [1, -0.5, 1, 1])
    with pytest.raises(ValueError, match="origin") as ei:
        max_d_invariant_set(sys, X=X)
    assert ei.value.distance == pytest.approx(0.5)


def test_unstable_loop_shrinks():
    sys = lc.PolytopicSystem(A=np.diag([1.5, 0.5]), dt=1.0)
    with pytest.raises(InfeasibleError, match="shrinks"):
        max_d_invariant_set(sys, X=[1.0, 1.0])


def test_disturbance_too_large_empties():
    sys = lc.PolytopicSystem(A=np.diag([0.9, 0.5]), B1=np.eye(2), dt=1.0)
    # x̄(1 − a) = 0.1 < w̄ = 0.5: no d-invariant set
    with pytest.raises(InfeasibleError, match="empty"):
        max_d_invariant_set(sys, X=[1.0, 1.0], W=[0.5, 0.05])


def test_not_converged_carries_last_set():
    sys = lc.PolytopicSystem(A=np.array([[0.99, 0.1], [-0.1, 0.99]]), dt=1.0)
    with pytest.raises(NotConvergedError, match="did not converge") as ei:
        max_d_invariant_set(sys, X=[1.0, 1.0], max_iter=2)
    r = ei.value.result
    assert isinstance(r.set, Polytope) and len(r.cmax_history) == 2 and not r.converged


def test_verify_detects_non_invariant():
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    S = Polytope.box([-1, -1], [1, 1])
    # |0.5 x| + 0.6 > 1 at the corners
    v = verify_d_invariant(S, sys, W=[0.6, 0.6])
    assert v == pytest.approx(0.1)
    assert verify_d_invariant(S, sys, W=[0.4, 0.4]) == pytest.approx(-0.1)
    with pytest.raises(DimensionError, match="S lives in R\\^3"):
        verify_d_invariant(Polytope.box([-1] * 3, [1] * 3), sys)
    with pytest.raises(InfeasibleError, match="empty"):
        verify_d_invariant(Polytope.box([0, 0], [1, 1]) & Polytope.box([2, 2], [3, 3]), sys)


def test_history_and_plots(unstable_gains, tmp_path):
    import matplotlib.pyplot as plt

    from lpvctrl.sets import plot_iterations, plot_sets

    sys, Ka, Kb = unstable_gains
    rb = max_d_invariant_set(sys, K=Kb, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W, history=True)
    assert len(rb.set_history) == rb.iterations + 1
    for big, small in zip(rb.set_history, rb.set_history[1:], strict=False):
        assert small.issubset(big)
    assert rb.set_history[-1].equals(rb.set)
    ra = max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    fig, (a1, a2) = plt.subplots(1, 2)
    plot_iterations(a1, rb)
    plot_sets(a2, [ra.set, rb.set], labels=["$S_a$", "$S_b$"], bold=[False, True],
              trajectory=np.zeros((3, 2)))
    fig.savefig(tmp_path / "sets.png")
    assert (tmp_path / "sets.png").stat().st_size > 1000
    plt.close(fig)
    with pytest.raises(ValueError, match="history=True"):
        plot_iterations(a1, ra)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_only_new_rows_same_set_as_naive(seed):
    """Re-checking only the rows of the previous pass gives the naive algorithm's set."""
    sys, K, Xp, U, W, Acl = _random_stable_case(seed, 2)
    res = max_d_invariant_set(sys, K=K, X=Xp, U=U, W=W, certify=bool(seed % 2))
    H, h = Xp.A, Xp.b
    if K is not None:
        H, h = np.vstack([H, K, -K]), np.concatenate([h, U, U])
    Hn, hn, passes, _, _ = naive_max_d_invariant_set(Acl, list(sys.B1), W, H, h)
    assert Polytope(Hn, hn).equals(res.set, tol=1e-8)
    assert passes == res.passes


def test_progress_true_prints(capsys):
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    X = Polytope(np.vstack([[[1, 1], [-1, -1]], np.eye(2), -np.eye(2)]), [1, 1, 10, 10, 10, 10])
    res = max_d_invariant_set(sys, X=X, W=[0.1, 0.1], progress=True)
    err = capsys.readouterr().err
    assert err.count("Algorithm 1: pass") == res.passes


def test_inputs_as_tuples_and_polytopes(unstable_gains):
    sys, Ka, _ = unstable_gains
    H = np.vstack([np.eye(2), -np.eye(2)])
    r1 = max_d_invariant_set(sys, K=Ka, X=(H, [5, 5, 5, 5]), U=Polytope.box([-1], [1]),
                             W=([[1.0], [-1.0]], [0.3, 0.3]))
    r2 = max_d_invariant_set(sys, K=Ka, X=5.0, U=1.0, W=0.3)
    assert r1.set == r2.set
    with pytest.raises(DimensionError, match="no control input"):
        max_d_invariant_set(lc.PolytopicSystem(A=np.eye(2) * 0.5, dt=1.0), K=[[1.0, 0.0]], X=1.0)
    with pytest.raises(ArgumentError, match="no disturbance input"):
        max_d_invariant_set(lc.PolytopicSystem(A=np.eye(2) * 0.5, dt=1.0), X=1.0, W=0.1)
    with pytest.raises(ArgumentError, match="W is unbounded"):
        max_d_invariant_set(sys, K=Ka, X=5.0, W=Polytope([[1.0]], [0.3]))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_verify_equals_brute_force_linprog(seed):
    """verify_d_invariant (LPs skipped by weak duality) equals the all-rows linprog maximum."""
    from lpvctrl.sets.lp import linprog_max

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 4))
    S = Polytope(rng.normal(size=(3 * n, n)), rng.uniform(0.5, 2, size=3 * n)) & \
        Polytope.from_bounds(np.full(n, 2.0))
    S = S.reduce()
    A = [rng.uniform(0.5, 1.3) * rng.normal(size=(n, n)) / np.sqrt(n) for _ in range(2)]
    B1 = [rng.normal(size=(n, 1)) for _ in range(2)]
    sys = lc.PolytopicSystem(A=A, B1=B1, dt=1.0)
    w = float(rng.uniform(0.0, 0.3))
    ref = max(linprog_max(a @ Ai, S.A, S.b).value + abs(a @ Bi[:, 0]) * w - b
              for Ai, Bi in zip(A, B1, strict=True) for a, b in zip(S.A, S.b, strict=True))
    Xb = Polytope.from_bounds(np.full(n, 1.5))
    ref = max(ref, max(linprog_max(a, S.A, S.b).value - b for a, b in zip(Xb.A, Xb.b,
                                                                          strict=True)))
    assert verify_d_invariant(S, sys, W=[w], X=Xb) == pytest.approx(ref, abs=1e-9)


def test_extended_12d_projection_and_membership(unstable_gains, rng):
    """5×Ka + Kb (12-D): verified set, exact projection, membership in Πx Ŝ by one LP."""
    sys, Ka, Kb = unstable_gains
    ext, Xh, Pi = reference_extended_system(sys, [Ka] * 5 + [Kb], UNSTABLE_X, UNSTABLE_U, 15.0)
    res = max_d_invariant_set(ext, X=Xh, W=UNSTABLE_W)
    assert ext.nx == 12 and res.violation <= res.eps
    pr = res.set.projection(matrix=Pi)
    assert pr.converged and pr.gap <= 1e-8
    S = pr.polytope
    for y in rng.uniform(-3, 3, size=(30, 2)):
        d = S.violation(y)
        if abs(d) > 1e-7:
            assert res.set.projection_contains(y, matrix=Pi) == (d < 0)
    # every vertex of the projected polygon is the image of a point of Ŝ
    for v in pr.inner:
        assert res.set.projection_violation(v, matrix=Pi) <= 1e-8


def test_benchmarks_run_quick():
    from lpvctrl.bench import BENCHMARKS, _load_all

    _load_all()
    assert "max_d_invariant_set_16d" in BENCHMARKS and "lp_highspy_vs_linprog" in BENCHMARKS
    r = BENCHMARKS["max_d_invariant_set_16d"](quick=True)
    assert r["same_set"] and r["facets"] == r["naive_facets"] == 88
    assert r["iterations"] == r["naive_iterations"] == 6
    assert r["ours_lps"] < r["naive_lps"]
    assert r["baseline_median_s"] > 0 and r["median_s"] > 0


def test_pressurizer_badly_scaled_data():
    """B1 ~ 1e-5 with |w2| ≤ 1.5e4: tightening and LPs stay accurate; result verifies."""
    from lpvctrl.cases.data import PRESSURIZER_U, PRESSURIZER_W, PRESSURIZER_X, pressurizer_system

    sys = pressurizer_system()
    K = lc.hinf_state_feedback(sys).K
    res = max_d_invariant_set(sys, K=K, X=PRESSURIZER_X, U=PRESSURIZER_U, W=PRESSURIZER_W)
    assert res.converged and res.violation <= res.eps
    assert verify_d_invariant(res, sys, K=K, W=PRESSURIZER_W, X=PRESSURIZER_X,
                              U=PRESSURIZER_U) <= res.eps
    # independent check of the tightening: σ_W(B1ᵀa) = Σ |(B1ᵀa)_k| w̄_k at every vertex
    S = res.set
    for Ai, B1i, B2i in zip(sys.A, sys.B1, sys.B2, strict=True):
        Acl = Ai + B2i @ K
        for a, b in zip(S.A, S.b, strict=True):
            assert S.support(a @ Acl) + np.abs(a @ B1i) @ PRESSURIZER_W <= b + res.eps
    with pytest.raises(ArgumentError, match="S must be a Polytope"):
        verify_d_invariant(np.eye(2), sys, K=K)


# ---------------------------------------------------------------------- trust at the edges
_LTI_X = (np.vstack([[[1, 1], [-1, -1]], np.eye(2), -np.eye(2)]),
          np.array([1, 1, 10, 10, 10, 10.0]))


@pytest.mark.parametrize("kw, match", [
    ({"max_iter": 0}, "max_iter must be at least 1, got 0"),
    ({"max_iter": -3}, "max_iter must be at least 1, got -3"),
    ({"max_iter": True}, "max_iter must be an integer, got True"),
    ({"max_iter": 2.0}, "max_iter must be an integer, got 2.0"),
    ({"max_iter": "5"}, "max_iter must be an integer"),
    ({"eps": 0.0}, "eps must be a finite positive number, got 0.0"),
    ({"eps": -1e-9}, "eps must be a finite positive number"),
    ({"eps": np.nan}, "eps must be a finite positive number"),
    ({"eps": np.inf}, "eps must be a finite positive number"),
    ({"eps": 1j}, "eps must be a real number"),
    ({"reduce_every": 0}, "reduce_every must be at least 1"),
    ({"shrink_tol": 1.0}, "shrink_tol must be in \\[0, 1\\)"),
    ({"shrink_tol": np.nan}, "shrink_tol must be in \\[0, 1\\)"),
    ({"progress": 3}, "progress must be None, a bool or a callable"),
    ({"certify": "yes"}, "certify must be a bool"),
    ({"verify": None}, "verify must be a bool"),
])
def test_option_validation(kw, match):
    """Issue #8: max_iter ≤ 0 was an IndexError, eps = 0 a plain ValueError."""
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    with pytest.raises(ArgumentError, match=match):
        max_d_invariant_set(sys, X=_LTI_X, W=[0.1, 0.1], **kw)


def test_max_iter_one_and_numpy_options():
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    with pytest.raises(NotConvergedError, match="did not converge in 1 passes") as ei:
        max_d_invariant_set(sys, X=_LTI_X, W=[0.1, 0.1], max_iter=1)
    assert len(ei.value.result.cmax_history) == 1
    res = max_d_invariant_set(sys, X=_LTI_X, W=[0.1, 0.1], max_iter=np.int64(50),
                              eps=np.float64(1e-9), certify=np.bool_(False))
    assert res.converged and res.eps == 1e-9


@settings(max_examples=12, deadline=None)
@given(log_c=st.floats(-15, 15), row=st.integers(0, 5), which=st.sampled_from("XW"))
def test_algorithm1_row_scaling_invariant(log_c, row, which):
    """Scaling one row of X (or of W) by c ∈ [1e-15, 1e15] gives the same maximal set."""
    sys = _diag_sys(0.5, -0.5, B1=np.eye(2))
    H, h = _LTI_X
    HW, hW = np.vstack([np.eye(2), -np.eye(2)]), np.full(4, 0.1)
    c = 10.0 ** log_c
    if which == "X":
        H, h = H.copy(), h.copy()
        H[row] *= c
        h[row] *= c
    else:
        HW, hW = HW.copy(), hW.copy()
        HW[row % 4] *= c
        hW[row % 4] *= c
    res = max_d_invariant_set(sys, X=(H, h), W=(HW, hW))
    expected = Polytope([[1, 1], [-1, -1], [1, -1], [-1, 1]], [1, 1, 1.6, 1.6])
    assert res.converged and res.set.equals(expected, tol=1e-9)
    assert res.set.n_constraints == 4 and res.iterations == 1


def test_verify_arguments(unstable_gains):
    sys, Ka, _ = unstable_gains
    S = max_d_invariant_set(sys, K=Ka, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W).set
    with pytest.raises(ArgumentError, match="S must be a Polytope"):
        verify_d_invariant((S.A, S.b), sys, K=Ka)
    with pytest.raises(ArgumentError, match="sys must be a PolytopicSystem"):
        verify_d_invariant(S, "sys", K=Ka)
    with pytest.raises(ArgumentError, match="sys must be a PolytopicSystem"):
        max_d_invariant_set(np.eye(2), X=1.0)
    with pytest.raises(DimensionError, match="K has shape"):
        verify_d_invariant(S, sys, K=np.ones((1, 3)))
    with pytest.raises(DimensionError, match="W contains NaN"):
        verify_d_invariant(S, sys, K=Ka, W=[np.nan])
    with pytest.raises(DimensionError, match="W.A is complex"):
        verify_d_invariant(S, sys, K=Ka, W=(np.array([[1j], [-1]]), [0.3, 0.3]))
    with pytest.raises(InfeasibleError, match="W is empty"):
        verify_d_invariant(S, sys, K=Ka, W=Polytope([[1.0], [-1.0]], [-1.0, 0.5]))
    with pytest.raises(DimensionError, match="X lives in R\\^3"):
        verify_d_invariant(S, sys, K=Ka, X=Polytope.box([-1] * 3, [1] * 3))
    with pytest.raises(ArgumentError, match="U given but K is None"):
        verify_d_invariant(S, sys, U=UNSTABLE_U)
    for err in (ArgumentError, DimensionError, InfeasibleError):
        assert issubclass(err, LpvError)


def test_plot_arguments(unstable_gains):
    import matplotlib.pyplot as plt

    from lpvctrl.sets import plot_iterations, plot_sets

    P = Polytope.box([-1, -1], [1, 1])
    fig, ax = plt.subplots()
    try:
        with pytest.raises(ArgumentError, match="sets\\[1\\] must be a Polytope"):
            plot_sets(ax, [P, "box"])
        with pytest.raises(ArgumentError, match="sets must be a sequence"):
            plot_sets(ax, P)
        with pytest.raises(DimensionError, match="labels has 1 entries for 2 sets"):
            plot_sets(ax, [P, P], labels=["a"])
        with pytest.raises(ArgumentError, match="trajectory has shape"):
            plot_sets(ax, [P], trajectory=np.zeros((3, 3)))
        with pytest.raises(ArgumentError, match="sets\\[0\\] is 3-D"):
            plot_sets(ax, [Polytope.box([-1] * 3, [1] * 3)])
        with pytest.raises(ArgumentError, match="result must be an InvariantSetResult"):
            plot_iterations(ax, P)
    finally:
        plt.close(fig)


@pytest.mark.parametrize("s", [1e-1, 1e-3, 1e-5])
def test_badly_scaled_states_are_solved_or_explained(s):
    """The same loop in the coordinates x_s = T⁻¹x, T = diag(s, 1/s): the set is the same
    (8 facets, one pass) down to s = 1e-3; at 1e-5 its LPs lose the digits and the verified
    result fails its check — a SolverError that names the scaling, not an InfeasibleError that
    calls the set empty (before), and never a returned set."""
    from lpvctrl.errors import SolverError

    A0 = np.array([[1.05, 0.1], [0.05, 0.95]])
    B0, B1 = np.array([[0.1], [1.0]]), np.array([[1.0], [1.0]])
    T = np.diag([s, 1 / s])
    Ti = np.linalg.inv(T)
    sys = lc.PolytopicSystem(A=[Ti @ A0 @ T, Ti @ (0.97 * A0) @ T], B2=Ti @ B0, B1=Ti @ B1,
                             C=T, D2=np.zeros((2, 1)), dt=1)
    K = lc.hinf_state_feedback(sys).K
    kw = dict(X=Polytope.box([-1 / s, -s], [1 / s, s]), U=Polytope.box([-1.0], [1.0]),
              W=Polytope.box([-0.05], [0.05]))
    try:
        res = lc.max_d_invariant_set(sys, K, **kw)
    except SolverError as exc:
        assert s < 1e-3 and "badly scaled" in str(exc) and exc.status == "verify"
        return
    assert res.violation <= 1e-9 and res.set.A.shape == (8, 2)
    assert lc.verify_d_invariant(res.set, sys, K, W=kw["W"]) <= 1e-9
