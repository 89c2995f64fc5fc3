import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl.cases.data import pressurizer_system, unstable_system


def test_joint_vertices_and_evaluation():
    sys = unstable_system()
    assert sys.n_vertices == 2 and (sys.nx, sys.nu, sys.nw, sys.nz) == (2, 1, 1, 1)
    m = sys.evaluate([0.25, 0.75])
    np.testing.assert_allclose(m.A, 0.25 * sys.A[0] + 0.75 * sys.A[1])
    np.testing.assert_allclose(m.B2, 0.25 * sys.B2[0] + 0.75 * sys.B2[1])
    np.testing.assert_allclose(m.D1, [[0.15]])  # -0.3*0.25 + 0.3*0.75
    # constant B1 broadcast to every vertex
    assert sys.B1[0] is not None and np.array_equal(sys.B1[0], sys.B1[1])
    assert isinstance(sys.A, tuple)


def test_absent_signals_are_none():
    s = lc.PolytopicSystem(A=np.eye(2), dt=1)
    assert s.B1 is None and s.B2 is None and s.C is None and s.D1 is None and s.D2 is None
    assert s.nu == s.nw == s.nz == 0
    s = lc.PolytopicSystem(A=np.eye(2), B2=np.ones((2, 1)), C=np.eye(2), dt=1.0)
    assert s.D2 is not None and s.D2[0].shape == (2, 1) and s.D1 is None


def test_closed_loop():
    sys = unstable_system()
    K = np.array([[-1.0, -0.5]])
    cl = sys.closed_loop(K)
    assert cl.nu == 0
    np.testing.assert_allclose(cl.A[1], sys.A[1] + sys.B2[1] @ K)


@pytest.mark.parametrize("kwargs, match", [
    (dict(A=[np.eye(2), np.eye(2)], B2=[np.ones((2, 1))] * 3), "B2 has 3 vertices"),
    (dict(A=np.ones((2, 3))), r"A\[0\] has shape \(2, 3\), expected \(2, 2\)"),
    (dict(A=np.eye(2), B2=np.ones((3, 1))), r"B2 has shape \(3, 1\), expected \(2, any\)"),
    (dict(A=[np.eye(2), np.eye(2)], B2=[np.ones((2, 1)), np.ones((2, 2))]),
     r"B2\[1\] has shape \(2, 2\), expected \(2, 1\)"),
    (dict(A=np.eye(2), C=np.ones((1, 3))), r"C has shape \(1, 3\), expected \(any, 2\)"),
    (dict(A=[[np.nan, 0], [0, 1]]), "NaN or inf"),
    (dict(A=np.eye(2), B1=np.ones((2, 1)), C=np.ones((1, 2)), D1=np.ones((2, 1))),
     r"D1 has shape \(2, 1\), expected \(1, 1\)"),
    (dict(A=np.eye(2), D1=np.ones((1, 1))), "D1/D2 given without C"),
    (dict(A=np.zeros((0, 0))), r"the state dimension nx is 0"),
    (dict(A=np.zeros((0, 2, 2))), "empty array of vertices"),
    (dict(A=[]), "empty list of vertices"),
    (dict(A=np.eye(2) * (1 + 1j)), r"A\[0\] must be real"),
    (dict(A=np.eye(2), B2=np.array([[1j], [0.0]])), "B2 must be real"),
    (dict(A=[np.eye(2), np.array([[1, 0], [0, 1j]], dtype=object)]), r"A\[1\] must be real"),
    (dict(A=[[True, False], [False, True]]), r"A\[0\] must be real numbers"),
    (dict(A="eye"), r"A\[0\] must be a real numeric matrix"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(lc.DimensionError, match=match):
        lc.PolytopicSystem(**kwargs, dt=1.0)


@pytest.mark.parametrize("dt, match", [
    (-1, "dt must be a positive"), (-1e-300, "dt must be a positive"), (True, "boolean"),
    (False, "boolean"), (np.bool_(True), "boolean"), (float("nan"), "dt must be a positive"),
    (float("inf"), "dt must be a positive"), ("1", "dt must be a positive"),
    (1j, "dt must be a positive"),
])
def test_bad_dt(dt, match):
    """Regression: dt=True was accepted as 1.0."""
    with pytest.raises(lc.ArgumentError, match=match):
        lc.PolytopicSystem(A=np.eye(2), dt=dt)
    with pytest.raises(lc.ArgumentError, match=match):
        lc.UncertainSystem(A=np.eye(2), B=np.ones((2, 1)), Bp=np.eye(2), Cq=np.eye(2), dt=dt)
    part = lc.Partition.grid_1d([0.0, 1.0])
    with pytest.raises(lc.ArgumentError, match=match if dt is not None else "None"):
        lc.PiecewisePolytopicSystem(part, [(np.eye(2), np.ones((2, 1)))] * 2, dt=dt)


def test_dt_has_no_default():
    """Regression: a forgotten dt made a continuous model silently discrete with Ts = 1 s."""
    with pytest.raises(lc.ArgumentError, match="dt is required: the sampling time in seconds, "
                                                "or None / 0 for a continuous-time model"):
        lc.PolytopicSystem(A=np.eye(2))
    with pytest.raises(lc.ArgumentError, match="dt is required: the sampling time in seconds"):
        lc.UncertainSystem(A=np.eye(2), B=np.ones((2, 1)), Bp=np.eye(2), Cq=np.eye(2))
    # with_dt keeps requiring an explicit value; 0 is continuous time (python-control)
    s = lc.PolytopicSystem(A=np.eye(2), dt=0.5)
    assert s.with_dt(0).dt is None and s.with_dt(None).dt is None and s.with_dt(2).dt == 2.0
    assert lc.systems.check_dt(0) is None and lc.systems.check_dt(-0.0) is None
    with pytest.raises(lc.ArgumentError, match="got 0 \\(continuous time\\)"):
        lc.systems.check_dt(0, allow_none=False)


def test_piecewise_refuses_continuous_time_and_bad_indices():
    part = lc.Partition.grid_1d([0.0, 1.0, 2.0])
    models = [(np.eye(2), np.ones((2, 1)))] * 3
    with pytest.raises(lc.ArgumentError, match="dt must be a positive sampling time, got None"):
        lc.PiecewisePolytopicSystem(part, models, dt=None)
    with pytest.raises(lc.ArgumentError, match="integer"):
        lc.PiecewisePolytopicSystem(part, models, transitions=[(0, 1.5)], dt=1.0)
    # 0-d arrays pass an ndarray check but have no len(): named, not a raw TypeError
    with pytest.raises(lc.ArgumentError, match="transitions must be a list"):
        lc.PiecewisePolytopicSystem(part, models, transitions=np.array(0.5), dt=1.0)
    with pytest.raises(lc.ArgumentError, match="must be a pair of cell indices"):
        lc.PiecewisePolytopicSystem(part, models, transitions=[np.array(1)], dt=1.0)
    pw = lc.PiecewisePolytopicSystem(part, models, dt=1.0)
    with pytest.raises(lc.ArgumentError, match="cell = 5 is not a cell index"):
        pw.evaluate(0.5, cell=5)
    with pytest.raises(lc.ArgumentError, match="cell must be an integer"):
        pw.evaluate(0.5, cell=True)
    with pytest.raises(lc.ArgumentError, match="integer"):
        lc.Partition([[0.0], [1.0]], [(0, 1.5)])
    with pytest.raises(lc.DimensionError, match="rho must be real"):
        part.locate(0.5 + 1j)
    with pytest.raises(lc.ArgumentError, match="out of range"):
        unstable_system().vertex(2)


def test_dimension_error_is_value_error():
    with pytest.raises(ValueError):
        lc.PolytopicSystem(A=np.ones((2, 3)), dt=1.0)


@pytest.mark.parametrize("delta", [[0.5, 0.6], [-0.1, 1.1], [1.0]])
def test_evaluate_rejects_non_simplex(delta):
    # a wrong length is a DimensionError, a finite δ off the simplex an ArgumentError
    with pytest.raises(lc.DimensionError if len(delta) == 1 else lc.ArgumentError, match="delta"):
        pressurizer_system().evaluate(delta)


def test_bad_gain_shape():
    with pytest.raises(lc.DimensionError, match=r"K has shape \(2, 2\), expected \(1, 2\)"):
        unstable_system().closed_loop(np.eye(2))


def test_from_statespace():
    control = pytest.importorskip("control")
    s1 = control.ss([[0.9, 0.1], [0, 0.8]], [[0.1, 1.0], [0.2, 0.0]], [[1.0, 0.0]],
                    [[0.0, 0.5]], dt=0.1)
    s2 = control.ss([[0.7, 0.1], [0, 0.8]], [[0.3, 1.0], [0.2, 0.0]], [[1.0, 1.0]],
                    [[0.0, 0.5]], dt=0.1)
    sys = lc.PolytopicSystem.from_statespace([s1, s2], nw=1)
    assert sys.dt == 0.1 and sys.nw == 1 and sys.nu == 1 and sys.n_vertices == 2
    np.testing.assert_allclose(sys.B1[1], [[0.3], [0.2]])
    np.testing.assert_allclose(sys.D2[0], [[0.5]])
    s3 = control.ss([[0.7, 0.1], [0, 0.8]], [[0.3, 1.0], [0.2, 0.0]], [[1.0, 1.0]],
                    [[0.0, 0.5]], dt=0.2)
    with pytest.raises(lc.ArgumentError, match="different dt"):
        lc.PolytopicSystem.from_statespace([s1, s3], nw=1)
    # a single model is one vertex; dt = 0 and dt = False are continuous time
    one = lc.PolytopicSystem.from_statespace(s1)
    assert one.n_vertices == 1 and one.nu == 2 and one.nw == 0
    c0 = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    assert c0.dt == 0 and lc.PolytopicSystem.from_statespace([c0]).dt is None
    with pytest.raises(lc.DimensionError, match="nw=3 but systems has 2 inputs"):
        lc.PolytopicSystem.from_statespace(s1, nw=3)
    with pytest.raises(lc.ArgumentError, match="systems must be a StateSpace model or a list"):
        lc.PolytopicSystem.from_statespace(5)


def test_uncertain_system():
    u = lc.UncertainSystem(A=np.eye(3), B=np.ones((3, 1)), Bp=np.diag([0.2, 0.2, 1.0]),
                           Cq=np.diag([0, 0.5, 0.1]), Dqu=[[0.3], [0], [0]], blocks=[1, 1, 1],
                           dt=1.0)
    D = u.block_diag_delta([[[0.5]], [[-1.0]], [[0.2]]])
    A, B = u.perturbed(D)
    np.testing.assert_allclose(A, np.eye(3) + u.Bp @ D @ u.Cq)
    with pytest.raises(lc.ArgumentError, match=r"Delta\[0\] has norm 1.5 > 1"):
        u.block_diag_delta([[[1.5]], [[0.0]], [[0.0]]])
    with pytest.raises(lc.DimensionError, match=r"blocks=\[1, 1\] sum to 2, but p"):
        lc.UncertainSystem(A=np.eye(3), B=np.ones((3, 1)), Bp=np.eye(3), Cq=np.eye(3),
                           blocks=[1, 1], dt=1.0)


def test_partition_1d_lookup_weights_and_adjacency():
    part = lc.Partition.grid_1d([4, 7, 10, 13, 16, 20])
    assert part.n_cells == 5
    assert len(part.adjacency()) == 13  # (3.60): (i,i), (i,i±1)
    assert part.locate(8.5) == 1
    assert part.locate(10.0) == 1 and part.locate(10.0, previous=2) == 2  # tie rule
    lam = part.weights(8.5, 1)
    np.testing.assert_allclose(lam, [0.5, 0.5])
    with pytest.raises(lc.NotInSetError, match="outside"):
        part.locate(25.0)


def test_partition_2d_box_and_simplex_weights(rng):
    part = lc.Partition.grid([0, 1, 2], [0, 1])
    assert part.n_cells == 2
    for _ in range(20):
        r = rng.uniform([0, 0], [2, 1])
        c = part.locate(r)
        lam = part.weights(r, c)
        pts = part.cells[c].corners
        np.testing.assert_allclose(lam @ pts, r, atol=1e-12)
        assert np.all(lam >= 0) and abs(lam.sum() - 1) < 1e-12
    tri = lc.Partition([[0, 0], [1, 0], [0, 1], [1, 1]], [(0, 1, 2), (1, 2, 3)])
    r = np.array([0.2, 0.3])
    lam = tri.weights(r, tri.locate(r))
    np.testing.assert_allclose(lam @ tri.cells[0].corners, r, atol=1e-12)


def test_from_statespace_unspecified_dt():
    control = pytest.importorskip("control")
    s = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], True)
    with pytest.raises(lc.ArgumentError, match="unspecified sampling time"):
        lc.PolytopicSystem.from_statespace([s])


def test_partition_narrow_box_and_duplicates():
    part = lc.Partition.grid([1000.0, 1000.005], [0.0, 1e-9])
    assert part.cells[0].is_box
    lam = part.weights([1000.0025, 0.5e-9], 0)
    np.testing.assert_allclose(lam, 0.25, atol=1e-6)  # multilinear: centre → equal weights
    with pytest.raises(lc.ArgumentError, match="twice"):
        lc.Partition([[0, 0], [1, 0], [0, 1]], [(0, 1, 1)])


def test_partition_general_cell_nnls_weights():
    # a pentagon: neither simplex nor box
    pts = [[0, 0], [2, 0], [3, 1], [1, 2], [-1, 1]]
    part = lc.Partition(pts, [(0, 1, 2, 3, 4)])
    r = np.array([1.0, 0.8])
    lam = part.weights(r, part.locate(r))
    assert np.all(lam >= 0) and abs(lam.sum() - 1) < 1e-12
    np.testing.assert_allclose(lam @ np.array(pts, dtype=float), r, atol=1e-6)
