"""Polytope operations against independent references (scipy linprog, Qhull, closed forms)."""

import matplotlib
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

import lpvctrl as lc
from lpvctrl.errors import DimensionError, InfeasibleError
from lpvctrl.sets import Polytope
from lpvctrl.sets.lp import LinearProgram, linprog_max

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
    with pytest.raises(DimensionError, match="exceeds"):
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
    with pytest.raises(DimensionError, match="out of range"):
        C.project((0, 3))
    with pytest.raises(DimensionError, match="exactly one"):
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
    with pytest.raises(DimensionError, match="positive"):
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
