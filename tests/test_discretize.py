import numpy as np
import pytest
from scipy.signal import cont2discrete

import lpvctrl as lc


def test_zoh_matches_scipy(rng):
    for _ in range(10):
        A = rng.normal(size=(4, 4))
        B = rng.normal(size=(4, 2))
        Ad, Bd = lc.zoh(A, B, 0.3)
        ref = cont2discrete((A, B, np.eye(4), np.zeros((4, 2))), 0.3, method="zoh")
        np.testing.assert_allclose(Ad, ref[0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(Bd, ref[1], rtol=1e-10, atol=1e-12)


def test_euler():
    Ad, Bd = lc.euler([[0, 1], [-2, -3]], [[0], [1]], 0.1)
    np.testing.assert_allclose(Ad, [[1, 0.1], [-0.2, 0.7]])
    np.testing.assert_allclose(Bd, [[0], [0.1]])


def test_discretize_polytopic_vertexwise():
    sc = lc.PolytopicSystem(A=[[[0, 1], [-1, -1]], [[0, 1], [-2, -1]]], B1=[[1], [0]],
                            B2=[[0], [1]], C=[[1, 0]], dt=None)
    sd = lc.discretize_polytopic(sc, 0.5)
    assert sd.dt == 0.5
    for i in range(2):
        ref = cont2discrete((sc.A[i], np.hstack([sc.B1[i], sc.B2[i]]), sc.C[i],
                             np.zeros((1, 2))), 0.5)
        np.testing.assert_allclose(sd.A[i], ref[0], atol=1e-12)
        np.testing.assert_allclose(sd.B1[i], ref[1][:, :1], atol=1e-12)
        np.testing.assert_allclose(sd.B2[i], ref[1][:, 1:], atol=1e-12)


def _family(v):
    # velocity-scheduled lateral dynamics, nonlinear in v (like (3.57))
    return (np.array([[-2.0 / v, -1 + 0.5 / v**2], [3.0, -4.0 / v]]),
            np.array([[1.0 / v], [2.0]]))


def test_css_agrees_with_scipy_at_corners_and_converges_with_refinement(rng):
    pw = lc.css(_family, lc.Partition.grid_1d(np.linspace(4, 20, 6)), 0.1)
    for j, p in enumerate(pw.partition.points):
        ref = cont2discrete((*_family(p[0]), np.eye(2), np.zeros((2, 1))), 0.1, method="zoh")
        np.testing.assert_allclose(pw.A_corner[j], ref[0], atol=1e-12)
        np.testing.assert_allclose(pw.B_corner[j], ref[1], atol=1e-12)
    samples = rng.uniform(4, 20, size=200)
    errs = []
    for n in (3, 6, 12, 24):
        pw = lc.css(_family, lc.Partition.grid_1d(np.linspace(4, 20, n)), 0.1)
        errs.append(lc.discretize.css_interpolation_error(_family, pw, samples))
    # piecewise-linear interpolation of a smooth family: error ~ h², so halving h quarters it
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False))
    assert errs[-1] < errs[0] / 20


def test_bad_ts():
    with pytest.raises(lc.DimensionError, match="Ts"):
        lc.zoh(np.eye(2), np.ones((2, 1)), 0.0)
    with pytest.raises(lc.DimensionError, match="unknown method"):
        lc.css(_family, lc.Partition.grid_1d([4, 20]), 0.1, method="tustin")
