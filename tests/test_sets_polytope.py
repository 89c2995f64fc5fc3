"""Polytope operations against independent references (scipy linprog, Qhull, closed forms)."""

import matplotlib
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

import lpvctrl as lc
from lpvctrl.errors import ArgumentError, DimensionError, InfeasibleError, LpvError
from lpvctrl.sets import Polytope
from lpvctrl.sets.lp import LinearProgram, linprog_max
from lpvctrl.sets.polytope import ZERO_ROW_FLOOR, reduce_rows

matplotlib.use("Agg")


def random_polytope(rng, n, m):
    """Bounded random polytope containing the unit-ish ball around 0."""
    A = rng.normal(size=(m, n))
    b = rng.uniform(0.5, 2.0, size=m)
    P = Polytope(A, b) & Polytope.box(-3 * np.ones(n), 3 * np.ones(n))
    return P


def test_top_level_names():
    assert lc.Polytope is Polytope
    assert callable(lc.max_d_invariant_set) and callable(lc.verify_d_invariant)


def test_rows_normalized_and_zero_rows():
    P = Polytope(A=[[3.0, 4.0], [0.0, 0.0], [-2.0, 0.0]], b=[10.0, 1.0, 4.0])
    assert np.allclose(np.linalg.norm(P.A, axis=1), 1.0)
    assert P.n_constraints == 2
    assert np.allclose(P.b, [2.0, 2.0])
    E = Polytope(A=[[0.0, 0.0]], b=[-1.0])
    assert E.is_empty()


def test_box_contains_support():
    P = Polytope.box([-1, -2], [1, 2])
    assert [0.5, 1.0] in P
    assert [1.0 + 1e-6, 0.0] not in P
    assert P.contains([1.0 + 1e-10, 0.0])
    assert not P.contains([1.0 + 1e-10, 0.0], tol=0.0)
    assert np.array_equal(P.contains(np.array([[0, 0], [2, 0]])), [True, False])
    assert P.support([1, 1]) == pytest.approx(3.0)
    assert P.support([-1, 0.5]) == pytest.approx(2.0)
    with pytest.raises(ArgumentError, match="exceeds"):
        Polytope.box([1, 0], [0, 1])
    with pytest.raises(DimensionError, match="length 3, expected 2"):
        P.contains([1, 2, 3])


def test_support_matches_linprog(rng):
    for _ in range(5):
        P = random_polytope(rng, 4, 12)
        for _ in range(10):
            d = rng.normal(size=4)
            ref = linprog_max(d, P.A, P.b).value
            assert P.support(d) == pytest.approx(ref, abs=1e-9)


def test_lp_statuses():
    lp = LinearProgram(np.array([[1.0, 0.0]]), [1.0])
    assert lp.maximize([0.0, 1.0]).status == "unbounded"
    r = lp.maximize([1.0, 0.0])
    assert r.status == "optimal" and r.value == pytest.approx(1.0)
    lp2 = LinearProgram(np.array([[1.0, 0.0], [-1.0, 0.0]]), [1.0, -2.0])
    assert lp2.maximize([0.0, 1.0]).status == "infeasible"
    assert lp.n_solves == 2


def test_chebyshev_ball_empty_bounded():
    P = Polytope.box([-1, -3], [1, 3])
    c, r = P.chebyshev_ball()
    assert r == pytest.approx(1.0) and abs(c[0]) < 1e-9
    E = Polytope.box([0, 0], [1, 1]) & Polytope.box([2, 2], [3, 3])
    assert E.is_empty()
    assert E.chebyshev_ball()[1] == -np.inf
    H = Polytope([[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0])  # strip: unbounded
    assert not H.is_bounded()
    assert P.is_bounded()
    # lower-dimensional but non-empty
    seg = Polytope([[1.0, 0], [-1, 0], [0, 1], [0, -1]], [0, 0, 1, 1])
    assert not seg.is_empty()
    assert seg.chebyshev_ball()[1] == pytest.approx(0.0, abs=1e-12)


def test_reduce_removes_exactly_redundant_rows(rng):
    P = Polytope.box([-1, -1], [1, 1])
    Q = Polytope(np.vstack([P.A, [[1.0, 1.0], [1.0, 1.0], [1.0, -1.0]]]),
                 np.concatenate([P.b, [5.0, 6.0, 1.0]]))
    R = Q.reduce()
    assert R.n_constraints == 5 and R.is_minimal
    assert R.equals(Q)
    for _ in range(5):
        P = random_polytope(rng, 3, 15)
        R = P.reduce()
        assert R.equals(P)
        # every remaining row is necessary: dropping it enlarges the set (checked with linprog)
        for j in range(R.n_constraints):
            others = np.delete(np.arange(R.n_constraints), j)
            v = linprog_max(R.A[j], np.vstack([R.A[others], R.A[j]]),
                            np.append(R.b[others], R.b[j] + 1)).value
            assert v > R.b[j] + 1e-9
        # and Qhull agrees on the facet count
        assert R.n_constraints == len(ConvexHull(R.vertices()).equations) or \
            R.n_constraints == len(np.unique(np.round(ConvexHull(R.vertices()).equations, 8),
                                             axis=0))


def test_intersection_preimage_affine_map(rng):
    P = Polytope.box([-1, -1], [1, 1])
    Q = Polytope.box([0, 0], [2, 2])
    I = P & Q
    assert I.equals(Polytope.box([0, 0], [1, 1]))
    M = np.array([[2.0, 1.0], [0.0, 1.0]])
    t = np.array([0.5, -1.0])
    img = P.affine_map(M, t)
    pre = img.preimage(M, t)
    assert pre.equals(P)
    for _ in range(50):
        x = rng.uniform(-1, 1, size=2)
        assert M @ x + t in img
    assert img.area() == pytest.approx(abs(np.linalg.det(M)) * 4.0)
    with pytest.raises(DimensionError, match="invertible"):
        P.affine_map([[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(DimensionError, match="R\\^2 and R\\^3"):
        P & Polytope.box([-1] * 3, [1] * 3)
    # pre-image under a rectangular map (R^3 -> R^2)
    N = rng.normal(size=(2, 3))
    R3 = P.preimage(N)
    for _ in range(20):
        x = rng.normal(size=3)
        assert (x in R3) == (N @ x in P)


def test_equality_and_subset():
    P = Polytope.box([-1, -1], [1, 1])
    assert P.equals(Polytope.from_vertices([[-1, -1], [1, -1], [1, 1], [-1, 1]]))
    assert not P.equals(Polytope.box([-1, -1], [1, 1.001]))
    assert Polytope.box([-0.5, -0.5], [0.5, 0.5]) <= P
    assert not P <= Polytope.box([-0.5, -0.5], [0.5, 0.5])


def test_vertices_area_2d(rng):
    P = Polytope.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0.5]])
    V = P.vertices()
    assert len(V) == 4
    assert P.area() == pytest.approx(2.0)
    for _ in range(5):
        pts = rng.normal(size=(20, 2))
        P = Polytope.from_vertices(pts)
        assert P.area() == pytest.approx(ConvexHull(pts).volume, rel=1e-9)
    with pytest.raises(DimensionError, match="2-D"):
        Polytope.box([0] * 3, [1] * 3).area()
    with pytest.raises(InfeasibleError, match="non-empty"):
        (Polytope.box([0, 0], [1, 1]) & Polytope.box([2, 2], [3, 3])).vertices()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 5))
def test_projection_matches_vertex_enumeration(seed, n):
    rng = np.random.default_rng(seed)
    P = random_polytope(rng, n, 3 * n)
    V = P.vertices()
    Pi = rng.normal(size=(2, n))
    ref = ConvexHull(V @ Pi.T).volume
    pr = P.projection(matrix=Pi, tol=1e-10)
    assert pr.converged
    assert pr.inner_area == pytest.approx(ref, rel=1e-8)
    assert pr.outer_area == pytest.approx(ref, rel=1e-8)
    assert pr.inner_area <= pr.outer_area + 1e-9
    # membership in the projection by one LP agrees with the polygon
    proj = pr.polytope
    for y in rng.normal(scale=2.0, size=(20, 2)):
        inside = P.projection_contains(y, matrix=Pi)
        d = proj.violation(y)
        if abs(d) > 1e-6:
            assert inside == (d < 0)


def test_project_coordinates():
    C = Polytope.box([-1, -2, -3], [1, 2, 3])
    S = C.project((0, 2))
    assert S.equals(Polytope.box([-1, -3], [1, 3]))
    assert C.projection((1, 2)).area == pytest.approx(24.0)
    assert C.projection_contains([0.9, 2.9], dims=(0, 2))
    assert not C.projection_contains([1.1, 0.0], dims=(0, 2))
    with pytest.raises(ArgumentError, match="out of range"):
        C.project((0, 3))
    with pytest.raises(ArgumentError, match="exactly one"):
        C.project()


def test_scale_and_plot():
    import matplotlib.pyplot as plt

    P = Polytope.box([-1, -1], [1, 1])
    assert (2 * P).equals(Polytope.box([-2, -2], [2, 2]))
    fig, ax = plt.subplots()
    patch = P.plot(ax, color="C1", label="S")
    Polytope.box([-1] * 3, [1] * 3).plot(ax, dims=(0, 1), color="C2")
    assert patch.get_label() == "S"
    assert len(ax.patches) == 2
    plt.close(fig)


def test_lp_add_rows_and_row_bounds(rng):
    A = np.vstack([np.eye(3), -np.eye(3)])
    lp = LinearProgram(A, np.ones(6))
    assert lp.value([1, 1, 1]) == pytest.approx(3.0)
    lp.add_rows([[1.0, 1.0, 1.0]], [1.5])
    assert lp.m == 7 and lp.value([1, 1, 1]) == pytest.approx(1.5)
    lp.set_row_upper(6, 10.0)
    assert lp.value([1, 1, 1]) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="columns"):
        lp.add_rows([[1.0, 1.0]], [1.0])
    # agrees with scipy after many warm-started cost changes
    P = random_polytope(rng, 6, 20)
    lp = LinearProgram(P.A, P.b)
    for _ in range(30):
        c = rng.normal(size=6)
        assert lp.value(c) == pytest.approx(linprog_max(c, P.A, P.b).value, abs=1e-9)


def test_coerce_and_repr():
    H = np.vstack([np.eye(2), -np.eye(2)])
    assert Polytope.coerce((H, [1, 2, 1, 2]), 2, "X") == Polytope.box([-1, -2], [1, 2])
    assert Polytope.coerce([1, 2], 2, "X") == Polytope.box([-1, -2], [1, 2])
    assert Polytope.coerce(3.0, 2, "X") == Polytope.box([-3, -3], [3, 3])
    with pytest.raises(DimensionError, match="X lives in R\\^3"):
        Polytope.coerce(Polytope.box([-1] * 3, [1] * 3), 2, "X")
    with pytest.raises(ArgumentError, match="positive"):
        Polytope.coerce([1, -2], 2, "X")
    assert "dim=2" in repr(Polytope.box([-1, -2], [1, 2]))
    with pytest.raises(ValueError, match="positive"):
        Polytope.box([-1, -2], [1, 2]).scale(0.0)


def test_is_bounded_cases(rng):
    assert not Polytope([[1.0, 0.0]], [1.0]).is_bounded()
    assert not Polytope([[-1.0, 0], [0, -1], [-1, -1]], [0, 0, -1]).is_bounded()   # quadrant
    assert not Polytope([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], [1] * 4).is_bounded()
    assert Polytope([[1.0, 1], [-1, 0], [0, -1]], [1, 0, 0]).is_bounded()            # triangle
    for _ in range(10):
        P = random_polytope(rng, 3, 8)
        assert P.is_bounded()
        Q = Polytope(rng.normal(size=(6, 3)), rng.uniform(0.5, 1, size=6))
        finite = all(np.isfinite(Q.support(s * e)) for e in np.eye(3) for s in (1, -1))
        assert Q.is_bounded() == finite


# ---------------------------------------------------------------------- trust at the edges
def test_small_norm_rows_are_not_dropped():
    """Issue "Trust at the edges" #3: rows are normalized by their own norm only."""
    P = Polytope([[1e-12, 0], [-1e3, 0], [0, 1e3], [0, -1e3]], [1e-12, 1e4, 1e3, 1e3])
    assert P.n_constraints == 4
    assert not P.contains([5, 0]) and P.contains([1, 0]) and P.contains([-10, 1])
    assert P.is_bounded()
    assert P.support([1, 0]) == pytest.approx(1.0)
    B = np.vstack([np.eye(2), -np.eye(2)])
    Q = Polytope(1e-20 * B, 1e-20 * np.ones(4))
    assert Q.equals(Polytope.box([-1, -1], [1, 1]), tol=1e-12)
    assert Q.is_bounded() and not Q.contains([2, 0]) and Q.area() == pytest.approx(4.0)


def test_zero_row_rule():
    # exactly zero rows: the sign of b decides (exactly, no tolerance)
    assert Polytope([[0.0, 0.0], [1.0, 0.0]], [0.0, 1.0]).n_constraints == 1
    assert Polytope([[0.0, 0.0], [1.0, 0.0]], [-1e-300, 1.0]).is_empty()
    E = Polytope([[0.0, 0.0], [1.0, 0.0]], [-5.0, 1.0])
    assert E.is_empty() and not E.contains([0, 0])
    marker = ~np.any(E.A != 0, axis=1)
    assert marker.sum() == 1 and E.b[marker][0] == -1.0  # the canonical marker 0ᵀx ≤ −1
    # beyond the floor: a facet farther than 1/ZERO_ROW_FLOOR is a zero row ...
    far = 10.0 / ZERO_ROW_FLOOR
    assert Polytope([[1.0, 0.0], [0.0, 1.0]], [far, 1.0]).n_constraints == 1
    assert Polytope([[1.0, 0.0], [0.0, 1.0]], [-far, 1.0]).is_empty()
    assert Polytope([[1e-300, 0.0]], [1.0]).n_constraints == 0
    assert Polytope([[1e-300, 0.0]], [-1.0]).is_empty()
    # ... but a tiny row with a tiny offset is an ordinary facet, whatever its magnitude
    for c in (1e-300, 5e-324, 1e300):
        P = Polytope([[c, c], [-1.0, 0.0], [0.0, -1.0]], [c, 0.0, 0.0])
        assert P.n_constraints == 3
        assert np.allclose(np.linalg.norm(P.A, axis=1), 1.0)
        assert P.area() == pytest.approx(0.5)
    # b = 0 with a tiny row: a half-plane through the origin, never a zero row
    assert Polytope([[1e-300, 0.0]], [0.0]).n_constraints == 1
    # huge offsets overflowing when divided by a subnormal row: a zero row, not inf
    Z = Polytope([[5e-324, 0.0], [-1.0, 0.0]], [1e300, 1.0])
    assert Z.n_constraints == 1 and np.all(np.isfinite(Z.b))


def _points_away_from_facets(A, b, pts, margin=1e-6):
    nrm = np.linalg.norm(A, axis=1)
    slack = (pts @ A.T - b) / nrm
    return pts[np.all(np.abs(slack) > margin, axis=1)]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 7), n=st.integers(1, 3),
       log_c=st.floats(-15, 15), zero_b=st.booleans())
def test_row_scaling_leaves_set_unchanged(seed, m, n, log_c, zero_b):
    """Scaling any row of (A, b) by c ∈ [1e-15, 1e15] gives the same set (membership,
    boundedness, emptiness) and the same normalized rows; a scaled row is never dropped."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n))
    b = rng.uniform(-0.3, 2.0, size=m)
    j = int(rng.integers(m))
    if zero_b:
        b[j] = 0.0
    c = 10.0 ** log_c
    A2, b2 = A.copy(), b.copy()
    A2[j] *= c
    b2[j] *= c
    P, Q = Polytope(A, b), Polytope(A2, b2)
    # no row of ordinary data is ever dropped (parallel rows may merge: n = 1)
    assert Q.n_constraints == P.n_constraints
    if n > 1:
        assert P.n_constraints == m
    aj = A[j] / np.linalg.norm(A[j])
    assert np.min(np.linalg.norm(Q.A - aj, axis=1)) < 1e-12  # the scaled row is present
    order_p = np.lexsort(np.column_stack([P.A, P.b]).T)
    order_q = np.lexsort(np.column_stack([Q.A, Q.b]).T)
    assert np.allclose(P.A[order_p], Q.A[order_q], rtol=0, atol=1e-12)
    assert np.allclose(P.b[order_p], Q.b[order_q], rtol=1e-12, atol=1e-12)
    pts = _points_away_from_facets(A, b, rng.uniform(-4, 4, size=(200, n)))
    assert np.array_equal(P.contains(pts), Q.contains(pts))
    assert np.array_equal(P.contains(pts), np.all(pts @ A.T <= b, axis=1))
    assert P.is_bounded() == Q.is_bounded()
    assert P.is_empty() == Q.is_empty()


def test_reduce_rows_is_scale_invariant():
    """A tiny irredundant row survives redundancy removal (tolerance relative to ‖a_j‖)."""
    B = Polytope.box([-1, -1], [1, 1])
    A = np.vstack([B.A, [[1e-12, 0.0]]])
    b = np.append(B.b, 0.5e-12)                 # x1 ≤ 0.5: irredundant
    assert reduce_rows(A, b).tolist() == [False, True, True, True, True]
    R = Polytope(A, b).reduce()
    assert R.equals(Polytope.box([-1, -1], [0.5, 1]))
    # unnormalized rows: the same decision as for their normalized copies
    A3 = np.vstack([B.A * 1e-9, [[3e-9, 3e-9]]])
    b3 = np.append(B.b * 1e-9, [30e-9])          # x1 + x2 ≤ 10: redundant
    assert reduce_rows(A3, b3).tolist() == [True] * 4 + [False]
    # zero rows: dropped when 0 ≤ b, kept (the set is empty) otherwise
    assert reduce_rows(np.vstack([B.A, [[0.0, 0.0]]]), np.append(B.b, 1.0))[-1] == False  # noqa: E712
    with pytest.raises(InfeasibleError, match="infeasible"):
        reduce_rows(np.vstack([B.A, [[1.0, 0.0]]]), np.append(B.b, -3.0))
    with pytest.raises(ArgumentError, match="tol must be a finite non-negative"):
        reduce_rows(B.A, B.b, tol=-1e-9)
    with pytest.raises(DimensionError, match="b has length 3, expected 4"):
        reduce_rows(B.A, [1, 1, 1])
    with pytest.raises(ArgumentError, match="candidates"):
        reduce_rows(B.A, B.b, candidates=[7])
    with pytest.raises(DimensionError, match="lp must be a LinearProgram"):
        reduce_rows(B.A, B.b, lp=LinearProgram(B.A[:2], B.b[:2]))


@pytest.mark.parametrize("V, match", [
    ([[0, 0], [1, 1], [2, 2]], "V is not full-dimensional.*dimension 1 < 2"),
    ([[0, 0], [1, 1], [2, 2], [3, 3 + 1e-14]], "V is not full-dimensional"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "V is not full-dimensional.*2 < 3"),
    ([[1.0, 2.0]], "V has 1 point"),
    ([[0, 0], [1, 0]], "V has 2 point"),
    ([[3.0], [3.0]], "V is not full-dimensional"),
    (np.zeros((0, 2)), "V has shape \\(0, 2\\)"),
    ([], "V has shape"),
    ([[0, 0], [1, np.nan], [0, 1]], "V contains NaN"),
    ([[0, 0], [1, np.inf], [0, 1]], "V contains NaN or inf"),
    (np.array([[0, 0], [1, 0], [0, 1j]]), "V is complex"),
    (np.array([[0, 0], [1, 0], [0, 1]], dtype=complex), "V is complex"),
    ([[0, 0], [1, 0], [0, "a"]], "V must be a real numeric matrix"),
])
def test_from_vertices_bad_inputs(V, match):
    """Issue #10: degenerate or bad point sets raise DimensionError naming V (never Qhull)."""
    with pytest.raises(DimensionError, match=match):
        Polytope.from_vertices(V)


def test_from_vertices_1d_and_tiny_but_full():
    assert Polytope.from_vertices([[3.0], [1.0], [2.0]]).equals(Polytope.box([1.0], [3.0]))
    T = Polytope.from_vertices(1e-8 * np.array([[0, 0], [1, 0], [0, 1]]))
    assert T.area() == pytest.approx(0.5e-16, rel=1e-9)


@pytest.mark.parametrize("A, b, match", [
    ([[1.0, 0.0], [0.0, 1.0]], [1.0], "Polytope.b has length 1, expected 2"),
    ([[1.0, np.nan]], [1.0], "Polytope.A contains NaN"),
    ([[1.0, 0.0]], [np.inf], "Polytope.b contains NaN or inf"),
    (np.array([[1.0 + 2j, 0.0]]), [1.0], "Polytope.A is complex"),
    ([[1.0, 0.0]], np.array([1.0 + 0j]), "Polytope.b is complex"),
    (np.zeros((2, 0)), np.ones(2), "needs n >= 1 columns"),
    (np.ones((2, 2, 2)), np.ones(2), "Polytope.A must be 2-D"),
    ([[1.0, 0.0]], [[1.0, 2.0]], "Polytope.b has length 2, expected 1"),
])
def test_constructor_rejects_bad_data(A, b, match):
    with pytest.raises(DimensionError, match=match):
        Polytope(A, b)


def test_box_and_bounds_validation():
    with pytest.raises(ArgumentError, match="lb = \\[1.0, 0.0\\] exceeds upper bound ub"):
        Polytope.box([1, 0], [0, 1])
    with pytest.raises(DimensionError, match="lb contains NaN"):
        Polytope.box([np.nan, 0], [1, 1])
    with pytest.raises(DimensionError, match="ub contains NaN or inf"):
        Polytope.box([0, 0], [1, np.inf])
    with pytest.raises(DimensionError, match="ub is complex"):
        Polytope.box([0, 0], np.array([1, 1j]))
    with pytest.raises(DimensionError, match="lb has length 2 and ub has length 3"):
        Polytope.box([0, 0], [1, 1, 1])
    with pytest.raises(DimensionError, match="lb and ub are empty"):
        Polytope.box([], [])
    assert Polytope.box(-1, [1, 2]).equals(Polytope.box([-1, -1], [1, 2]))
    assert Polytope.box([2, 2], [2, 3]).is_minimal  # a degenerate box is still a box
    with pytest.raises(ArgumentError, match="bounds must be non-negative"):
        Polytope.from_bounds([1, -1])
    with pytest.raises(DimensionError, match="bounds has length 2, expected 1 or n = 3"):
        Polytope.from_bounds([1, 1], n=3)
    with pytest.raises(ArgumentError, match="n must be at least 1"):
        Polytope.from_bounds(1.0, n=0)
    with pytest.raises(ArgumentError, match="n must be an integer"):
        Polytope.from_bounds(1.0, n=True)
    with pytest.raises(DimensionError, match="X.A is complex"):
        Polytope.coerce((np.eye(2) * (1 + 0j), [1, 1]), 2, "X")


def test_membership_and_support_validation():
    P = Polytope.box([-1, -2], [1, 2])
    for bad, match in (([1, 2, 3], "x has length 3, expected 2"), ([np.nan, 0], "x contains NaN"),
                       ([np.inf, 0], "x contains NaN or inf"), (np.array([1j, 0]), "x is complex"),
                       (np.zeros((3, 3)), "x has shape \\(3, 3\\), expected \\(any, 2\\)"),
                       (np.array([[0, 0], [np.nan, 0]]), "x contains NaN")):
        with pytest.raises(DimensionError, match=match):
            P.contains(bad)
    with pytest.raises(DimensionError, match="x contains NaN"):
        _ = [np.nan, 0.0] in P
    with pytest.raises(DimensionError, match="x has length 1"):
        P.violation([0.0])
    for tol, match in ((-1e-9, "tol must be a finite non-negative number"),
                       (np.nan, "tol must be a finite"), (np.inf, "tol must be a finite"),
                       (True, "tol must be a real number"), ("1e-9", "tol must be a real")):
        with pytest.raises(ArgumentError, match=match):
            P.contains([0, 0], tol=tol)
    assert P.contains([1.0, 0.0], tol=np.float64(0.0))
    for meth in (P.support, P.support_point):
        with pytest.raises(DimensionError, match="d has length 3, expected 2"):
            meth([1, 0, 0])
        with pytest.raises(DimensionError, match="d contains NaN"):
            meth([np.nan, 0])
        with pytest.raises(DimensionError, match="d is complex"):
            meth(np.array([1 + 1j, 0]))
    with pytest.raises(DimensionError, match="D has shape"):
        P.supports(np.ones((2, 3)))
    with pytest.raises(DimensionError, match="t contains NaN"):
        P.preimage(np.eye(2), [np.nan, 0])
    with pytest.raises(DimensionError, match="M is complex"):
        P.affine_map(np.eye(2) * 1j)
    with pytest.raises(DimensionError, match="A @ M overflows"):
        Polytope([[1.0, 1.0]], [1.0]).preimage(np.full((2, 2), 1.5e308))


def test_operations_validate_their_arguments():
    P = Polytope.box([-1, -1], [1, 1])
    with pytest.raises(ArgumentError, match="other must be a Polytope"):
        P & 3
    with pytest.raises(ArgumentError, match="other must be a Polytope"):
        P.intersect(np.eye(2))
    with pytest.raises(DimensionError, match="R\\^2 and R\\^3"):
        P.intersect(Polytope.box([-1] * 3, [1] * 3))
    with pytest.raises(ArgumentError, match="other must be a Polytope"):
        P.issubset((np.eye(2), [1, 1]))
    with pytest.raises(ArgumentError, match="other must be a Polytope"):
        P.equals("box")
    with pytest.raises(ArgumentError, match="tol must be a finite non-negative"):
        P.issubset(P, tol=-1.0)
    with pytest.raises(ArgumentError, match="tol must be a finite"):
        P.equals(P, tol=np.nan)
    with pytest.raises(ArgumentError, match="tol must be a finite non-negative"):
        Polytope(P.A, P.b).reduce(tol=-1.0)
    with pytest.raises(ArgumentError, match="tol must be a finite"):
        P.is_empty(tol=np.nan)
    for lam in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ArgumentError, match="scale factor lam must be finite and positive"):
            P.scale(lam)
    with pytest.raises(ArgumentError, match="scale factor lam must be a real number"):
        P * (1 + 1j)
    with pytest.raises(DimensionError, match="lam \\* b overflows"):
        Polytope.box([-1e14], [1e14]).scale(1e300)
    # offsets pushed beyond 1/ZERO_ROW_FLOOR follow the zero-row rule
    assert Polytope.box([-1], [1]).scale(1e20).n_constraints == 0
    assert (np.float64(2.0) * P).equals(Polytope.box([-2, -2], [2, 2]))


def test_projection_arguments():
    C = Polytope.box([-1, -2, -3], [1, 2, 3])
    with pytest.raises(ArgumentError, match="dims entry must be an integer"):
        C.project((0.5, 1))
    with pytest.raises(ArgumentError, match="dims entry must be an integer"):
        C.project((True, 2))
    with pytest.raises(ArgumentError, match="repeat a coordinate"):
        C.project((1, 1))
    with pytest.raises(DimensionError, match="matrix must have rank 2"):
        C.projection(matrix=[[1, 0, 0], [2, 0, 0]])
    with pytest.raises(DimensionError, match="matrix contains NaN"):
        C.projection(matrix=[[1, 0, np.nan], [0, 1, 0]])
    with pytest.raises(ArgumentError, match="tol must be a finite"):
        C.projection((0, 1), tol=np.nan)
    with pytest.raises(ArgumentError, match="tol must be a finite non-negative"):
        C.project((0, 1), tol=-1.0)
    with pytest.raises(ArgumentError, match="max_directions must be at least 8"):
        C.projection((0, 1), max_directions=0)
    with pytest.raises(ArgumentError, match="tol must be a finite non-negative"):
        C.projection_contains([0, 0], dims=(0, 1), tol=-1.0)
    with pytest.raises(DimensionError, match="y has length 3, expected 2"):
        C.projection_contains([0, 0, 0], dims=(0, 1))
    with pytest.raises(DimensionError, match="y contains NaN"):
        C.projection_violation([np.nan, 0], dims=(0, 1))


def test_vertices_volume_need_bounded_sets():
    with pytest.raises(InfeasibleError, match="unbounded"):
        Polytope([[1.0]], [1.0]).vertices()
    with pytest.raises(InfeasibleError, match="unbounded"):
        Polytope([[1.0]], [1.0]).volume()
    with pytest.raises(InfeasibleError, match="empty"):
        Polytope([[1.0], [-1.0]], [1.0, -2.0]).volume()
    assert Polytope.box([-1], [2]).volume() == pytest.approx(3.0)


def test_support_is_scale_invariant():
    """A tiny cost is not lost under HiGHS's dual tolerance; a tiny LP row is not dropped."""
    P = Polytope.box([-1, -2], [1, 2])
    for c in (1e-300, 1e-12, 1.0, 1e12, 1e300):
        assert P.support([c, c]) == pytest.approx(3.0 * c, rel=1e-12)
    lp = LinearProgram(np.array([[1e-12, 0], [-1, 0], [0, 1], [0, -1]]), [0.5e-12, 1, 1, 1])
    assert lp.value([1, 0]) == pytest.approx(0.5)
    lp.set_row_upper(0, 1.5e-12)                 # bounds are given in the row's own scale
    assert lp.value([1, 0]) == pytest.approx(1.5)
    with pytest.raises(DimensionError, match="row 0 of A is too small"):
        LinearProgram([[5e-324, 0.0]], [1e300])


def test_lp_validation():
    with pytest.raises(DimensionError, match="A has shape \\(2, 2\\) and b has 3"):
        LinearProgram(np.eye(2), [1, 1, 1])
    with pytest.raises(DimensionError, match="A contains NaN"):
        LinearProgram([[np.nan, 0.0]], [1.0])
    with pytest.raises(DimensionError, match="b is complex"):
        LinearProgram(np.eye(2), np.array([1, 1j]))
    with pytest.raises(DimensionError, match="lb has length 1, expected 2"):
        LinearProgram(np.eye(2), [1, 1], lb=[0.0])
    lp = LinearProgram(np.eye(2), [1, 1])
    with pytest.raises(DimensionError, match="cost c has length 3, expected 2"):
        lp.maximize([1, 0, 0])
    with pytest.raises(DimensionError, match="c contains NaN"):
        lp.maximize([np.nan, 0])
    with pytest.raises(DimensionError, match="c is complex"):
        lp.maximize(np.array([1j, 0]))
    with pytest.raises(ArgumentError, match="row index j = 2 out of range"):
        lp.set_row_upper(2, 1.0)
    with pytest.raises(ArgumentError, match="row bound value"):
        lp.set_row_upper(0, np.nan)
    with pytest.raises(DimensionError, match="A has 1 rows and b has 2"):
        lp.add_rows([[1.0, 0.0]], [1.0, 2.0])
    with pytest.raises(DimensionError, match="A has shape \\(1, 2\\), expected \\(1, 3\\)"):
        linprog_max([1, 0, 0], [[1.0, 0.0]], [1.0])
    with pytest.raises(LpvError):
        linprog_max([1, np.inf], np.eye(2), [1, 1])


@pytest.mark.parametrize("tiny", [7.778007210457703e-10, 1e-12, 1e-200])
def test_tiny_rows_are_constraints_in_both_lp_engines(tiny):
    """A row ``tiny·x₁ ≤ 0`` is ``x₁ ≤ 0`` (HiGHS drops matrix entries below 1e-9: unscaled,
    ``linprog`` returned x = (1, 0), value 1, violating it; found by the hostile suite)."""
    A = np.array([[1.0, 0.0], [tiny, 0.0], [0.0, 0.0], [0.0, 1.0]])
    b = np.array([1.0, 0.0, 0.0, 0.0])
    for r in (linprog_max([1.0, 2.0], A, b), LinearProgram(A, b).maximize([1.0, 2.0])):
        assert r.status == "optimal" and r.value == pytest.approx(0.0, abs=1e-12)
        assert r.x[0] <= 1e-12 and r.x[1] <= 1e-12
