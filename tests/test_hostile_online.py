"""Hostile inputs at every on-line entry point (issue "Trust at the edges").

For each law the property is the same: a call either succeeds with a finite result (for the
interpolating controller also ``u ∈ U`` and, for Type1, ``x̂ ∈ Ŝ``), or raises an
:class:`~lpvctrl.errors.LpvError` whose message names the offending argument. A raw builtin
(``ValueError`` from numpy, ``TypeError``, ``IndexError``, ``RuntimeError`` from a solver) or a
NaN in an output fails the test.

Inputs: NaN/±inf, complex (numpy and Python), booleans, strings, ``None``, huge and tiny values,
wrong lengths and shapes, ragged lists, δ off the unit simplex, and plain valid values (so the
success branch is exercised too). Controllers are built once per module. ``CASES`` counts the
examples per entry point; the last test checks that every entry point got its share (and
prints the counts with ``-s``).
"""

from __future__ import annotations

import collections
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lpvctrl as lc
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.errors import LpvError
from lpvctrl.export import type1_reference_step
from lpvctrl.formation import (
    FormationPotential,
    FrameState,
    VehicleParameters,
    external_feedback,
    inverse_control,
)
from lpvctrl.formation.potential import high_level_control
from lpvctrl.interpolation import InterpolatingController, interpolation_design
from lpvctrl.lmi import hinf_state_feedback
from lpvctrl.mpc import MultirateMPC
from lpvctrl.mpc.piecewise import PiecewiseMPC
from lpvctrl.systems import Partition, PiecewisePolytopicSystem

try:  # the time limits need pytest-timeout (declared in the "test" extra)
    import pytest_timeout  # noqa: F401

    pytestmark = [pytest.mark.timeout(120)]
except ImportError:  # pragma: no cover
    pytestmark = []
# the closing count test reads the counter this module fills: one xdist worker runs it all
pytestmark.append(pytest.mark.xdist_group("hostile_online"))

CASES: collections.Counter = collections.Counter()
FAST = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
U_MAX = float(UNSTABLE_U[0])
KB = np.array([[-0.47, -0.53]])


# ------------------------------------------------------------------ strategies
def _scalars():
    """Every kind of entry a hostile caller could put in a vector."""
    return st.one_of(
        st.floats(-10, 10),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308, 1e-320, 1e160, 0.0]),
        st.complex_numbers(max_magnitude=10),
        st.booleans(),
        st.text(max_size=3),
        st.none(),
        st.integers(-(10 ** 400), 10 ** 400),
    )


def hostile_vector(n: int, lo: float = -6.0, hi: float = 6.0):
    """Vectors meant for length ``n``: valid ones in [lo, hi]^n and every kind of hostile."""
    valid = st.lists(st.floats(lo, hi), min_size=n, max_size=n).map(np.array)
    lengths = st.sampled_from(sorted({0, 1, n - 1, n, n + 1, 2 * n} - {-1}))
    return st.one_of(
        valid, valid, valid,
        st.lists(_scalars(), min_size=n, max_size=n),                       # right length
        lengths.flatmap(lambda k: st.lists(st.floats(lo, hi), min_size=k, max_size=k)),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n,
                 max_size=n).map(np.array),
        st.lists(st.complex_numbers(max_magnitude=5), min_size=n, max_size=n).map(np.array),
        st.lists(st.booleans(), min_size=n, max_size=n).map(np.array),
        st.lists(st.sampled_from([1e300, -1e300, 1e308, 1e19, 1e12]), min_size=n, max_size=n),
        st.just(np.zeros((n, 2))), st.just([[0.1] * n, [0.2]]),                  # shape, ragged
        _scalars(),
        st.just("0.1"), st.just(None), st.just({"x": 1}),
    )


def hostile_delta(L: int):
    """δ for L vertices: valid points of the simplex, points off it, and hostile vectors."""
    simplex = st.lists(st.floats(0.0, 1.0), min_size=L, max_size=L).filter(
        lambda v: sum(v) > 1e-3).map(lambda v: np.array(v) / sum(v))
    return st.one_of(simplex, simplex, simplex,
                     st.lists(st.floats(-2, 2), min_size=L, max_size=L),
                     hostile_vector(L, 0.0, 1.0))


def _names_it(exc: Exception, names: tuple[str, ...]) -> bool:
    msg = str(exc)
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9])", msg) for n in names)


def outcome(fn, names: tuple[str, ...]):
    """Run ``fn``: return its result, or None when it raised an LpvError naming one of
    ``names``. Anything else fails the test."""
    try:
        return fn()
    except LpvError as exc:
        assert _names_it(exc, names), f"{type(exc).__name__} does not name {names}: {exc}"
        return None
    except Exception as exc:  # noqa: BLE001 - the point: no raw builtin may escape
        pytest.fail(f"raw {type(exc).__name__} escaped: {exc!r}")


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


def _valid(v, n: int):
    """``v`` as a float (n,) array if it is a plain finite real vector (list or array), else
    None (then it is passed on as the hostile value it is)."""
    if not isinstance(v, (list, np.ndarray)):
        return None
    try:
        a = np.asarray(v)
    except ValueError:
        return None
    if a.dtype.kind not in "iuf" or a.shape != (n,):
        return None
    a = a.astype(float)
    return a if np.all(np.isfinite(a)) else None


def _rows(v, n: int, N: int = 3, offset=0.0):
    """A valid vector tiled to N rows (one per vehicle, plus ``offset``); hostile ones as is."""
    a = _valid(v, n)
    return v if a is None else np.tile(a, (N, 1)) + offset


# ------------------------------------------------------------------ fixtures (built once)
@pytest.fixture(scope="module")
def ip_design():
    plant = unstable_system()
    ka = hinf_state_feedback(plant).K
    return interpolation_design(plant, [ka, ka, ka, KB], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
                                lam=15, nested=True)


@pytest.fixture(scope="module")
def controllers(ip_design):
    # x0 inside S (checked), used to put every controller in a known state before a call
    ics = {m: InterpolatingController(design=ip_design, mode=m) for m in
           ("type1", "type2", "type3")}
    ics["type1-fallback"] = InterpolatingController(design=ip_design, mode="type1",
                                                    outside="type2")
    return ics


X0 = np.array([-1.0, 0.5])


@pytest.fixture(scope="module")
def mpc_plant():
    s = unstable_system()
    return lc.PolytopicSystem(A=list(s.A), B2=list(s.B2), dt=1.0)


@pytest.fixture(scope="module")
def multirate(mpc_plant):
    # a long period: after the first update no SDP is solved, so hostile steps are cheap
    ctl = MultirateMPC(mpc_plant, np.eye(2), np.array([[0.1]]), M=100000, ell=0, u_max=1.0,
                       y_max=[3.0], C_y=[[1.0, 0.0]])
    ctl.reset([-2.0, 1.5])
    ctl.step([-2.0, 1.5])
    return ctl


@pytest.fixture(scope="module")
def robust(multirate):
    return multirate.base


def _corner(rho):
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


@pytest.fixture(scope="module")
def piecewise():
    part = Partition.grid_1d([0.0, 1.0, 2.0])
    pw = PiecewisePolytopicSystem.from_function(part, _corner, C=np.array([[1.0, 0.0]]),
                                                dt=1.0)
    return PiecewiseMPC(pw, np.eye(2), np.array([[0.1]]), 1.0)


VEH = VehicleParameters(a11=-130.0, a12=-3.0, a21=-1.5, a22=-145.0, b1=60.0, b2=80.0)
POT = FormationPotential(np.array([[0.0, 0.0], [-10.0, 5.0], [-10.0, -5.0]]))
FR = FrameState(s_dot=13.0, s_ddot=0.0, c=0.01, dc=0.0)


# ------------------------------------------------------------------ interpolation
@pytest.mark.parametrize("mode", ["type1", "type2", "type3"])
@settings(max_examples=70, **FAST)
@given(x0=hostile_vector(2))
def test_interpolation_reset(controllers, ip_design, mode, x0):
    CASES[f"InterpolatingController[{mode}].reset"] += 1
    ic = controllers[mode]
    xh = outcome(lambda: ic.reset(x0), ("x0",))
    if xh is not None:
        assert _finite(xh)
        np.testing.assert_allclose(ip_design.top.ext.Pi_x @ xh, np.asarray(x0, float),
                                   atol=1e-9)
        assert np.max(ip_design.top.S_hat.A @ xh - ip_design.top.S_hat.b) <= 1e-7


@pytest.mark.parametrize("mode", ["type1", "type2", "type3", "type1-fallback"])
@settings(max_examples=90, **FAST)
@given(x=hostile_vector(2), delta=st.one_of(st.none(), hostile_delta(2)))
def test_interpolation_step(controllers, ip_design, mode, x, delta):
    CASES[f"InterpolatingController[{mode}].step"] += 1
    ic = controllers[mode]
    ic.reset(X0)
    ic.step(X0)
    before = ic.xhat.copy()
    u = outcome(lambda: ic.step(x, delta), ("x", "x_k", "delta_prev"))
    if u is None:
        np.testing.assert_array_equal(ic.xhat, before)       # a refused step changes nothing
        return
    assert _finite(u) and np.abs(u).max() <= U_MAX + 1e-7    # never an input outside U
    lev = ic.active
    assert np.max(lev.S_hat.A @ ic.xhat - lev.S_hat.b) <= 1e-7
    assert _valid(x, 2) is not None                            # only valid states succeed


@settings(max_examples=40, **FAST)
@given(x=hostile_vector(2))
def test_interpolation_first_step_and_distance(controllers, x):
    CASES["InterpolatingController.distance_to_S"] += 1
    ic = controllers["type2"]
    d = outcome(lambda: ic.distance_to_S(x), ("x",))
    if d is not None:
        assert not np.isnan(d)


def test_interpolation_not_initialized(ip_design):
    ic = InterpolatingController(design=ip_design, mode="type1")
    with pytest.raises(lc.NotInitializedError, match="reset"):
        ic.step(X0)


# ------------------------------------------------------------------ exported C law reference
@settings(max_examples=120, **FAST)
@given(x=hostile_vector(2), delta=hostile_delta(2),
       xhat=st.one_of(st.just(None), hostile_vector(8, -2, 2)))
def test_type1_reference_step(controllers, ip_design, x, delta, xhat):
    CASES["type1_reference_step"] += 1
    ic = controllers["type1"]
    xh0 = ic.reset(X0) if xhat is None else xhat
    out = outcome(lambda: type1_reference_step(ip_design.plant.A, ip_design.plant.B2,
                                               ip_design.gains, xh0, x, delta,
                                               S_hat=ip_design.top.S_hat),
                  ("x", "xhat", "delta_prev"))
    if out is not None:
        new, u = out
        assert _finite(new, u) and np.abs(u).max() <= U_MAX + 1e-7


# ------------------------------------------------------------------ Kothare / multirate
@settings(max_examples=15, **FAST)
@given(x=hostile_vector(2, -3, 3))
def test_robust_mpc_solve(robust, x):
    """RobustMPC.solve validates x itself (finite, real, length nx)."""
    CASES["RobustMPC.solve"] += 1
    sol = outcome(lambda: robust.solve(x), ("x",))
    if sol is not None:
        assert _finite(sol.F, sol.Q, sol.gamma)


@settings(max_examples=150, **FAST)
@given(x=hostile_vector(2, -3, 3))
def test_multirate_step(multirate, x):
    CASES["MultirateMPC.step"] += 1
    k = multirate.k
    u = outcome(lambda: multirate.step(x), ("x",))
    if u is None:
        assert multirate.k == k                                 # nothing advanced
    else:
        assert _finite(u) and multirate.k == k + 1


@settings(max_examples=20, **FAST)
@given(x0=hostile_vector(2, -3, 3))
def test_multirate_reset(multirate, x0):
    """Runs after the step tests (file order): a valid reset solves (3.10)."""
    CASES["MultirateMPC.reset"] += 1
    sol = outcome(lambda: multirate.reset(x0), ("x0",))
    if sol is not None:
        assert _finite(sol.F) and _valid(x0, 2) is not None


# ------------------------------------------------------------------ piecewise MPC
@settings(max_examples=40, **FAST)
@given(x=hostile_vector(2, -1, 1), rho=st.one_of(hostile_vector(1, -0.5, 2.5),
                                                 st.floats(-0.5, 2.5), _scalars()))
def test_piecewise_step(piecewise, x, rho):
    CASES["PiecewiseMPC.step"] += 1
    piecewise.reset()
    u = outcome(lambda: piecewise.step(x, rho), ("x", "rho"))
    if u is not None:
        assert _finite(u)


@settings(max_examples=30, **FAST)
@given(ell=st.one_of(st.integers(-3, 5), st.booleans(), st.floats(), st.none(), st.text()))
def test_piecewise_solve_cell_index(piecewise, ell):
    CASES["PiecewiseMPC.solve(ell)"] += 1
    if isinstance(ell, int) and not isinstance(ell, bool) and 0 <= ell < 2:
        return  # a valid index solves an SDP: covered by tests/test_mpc_piecewise.py
    outcome(lambda: piecewise.solve([0.1, 0.0], ell), ("ell",))


# ------------------------------------------------------------------ formation
@settings(max_examples=120, **FAST)
@given(pos=hostile_vector(2, -30, 30), speed=hostile_vector(1, 0.5, 30),
       z3c=hostile_vector(2, -1, 1), vc=hostile_vector(2, -5, 5))
def test_formation_inverse_control(pos, speed, z3c, vc):
    CASES["formation.inverse_control"] += 1
    p, v = _valid(pos, 2), _valid(speed, 1)
    x = pos
    if p is not None and v is not None:   # a valid position and any real speed (also ≤ 0)
        x = np.zeros((3, 6))
        x[:, :2], x[:, 2], x[:, 3] = p, 0.3, v[0]
    elif p is not None:
        x = speed                         # a hostile state array
    uc = outcome(lambda: inverse_control(VEH, x, _rows(z3c, 2), _rows(vc, 2), FR),
                 ("x", "z3c", "vc", "uc"))
    if uc is not None:
        assert _finite(uc) and uc.shape == (3, 2)


@settings(max_examples=80, **FAST)
@given(z2=hostile_vector(2, -10, 10), scale=st.sampled_from([1.0, 1e300, np.nan, 1j]))
def test_formation_external_feedback(z2, scale):
    CASES["formation.external_feedback"] += 1
    J = np.tile(np.array([[0.0, -1.0], [1.0, 0.0]]), (3, 1, 1)) * scale
    w = outcome(lambda: external_feedback(np.eye(2), J, _rows(z2, 2)), ("z2", "JA2", "w"))
    if w is not None:
        assert _finite(w)


@settings(max_examples=80, **FAST)
@given(z1=hostile_vector(2, -50, 50), z2=hostile_vector(2, -10, 10),
       k=st.one_of(st.floats(0.1, 5), _scalars()))
def test_formation_high_level(z1, z2, k):
    CASES["formation.high_level_control+gradient"] += 1
    Z1 = _rows(z1, 2, offset=POT.targets)
    vc = outcome(lambda: high_level_control(POT, Z1, _rows(z2, 2), k=k),
                 ("Z1", "Z2", "k", "positions", "vc"))
    if vc is not None:
        assert _finite(vc) and vc.shape == (3, 2)
    g = outcome(lambda: POT.gradient(Z1), ("positions", "gradient"))
    if g is not None:
        assert _finite(g)


# ------------------------------------------------------------------ PolytopicSystem
def _matrix(n_rows, n_cols):
    valid = st.lists(st.floats(-2, 2), min_size=n_rows * n_cols,
                     max_size=n_rows * n_cols).map(lambda v: np.reshape(v, (n_rows, n_cols)))
    return st.one_of(valid, valid, hostile_vector(n_rows * n_cols).map(
        lambda v: np.reshape(v, (n_rows, n_cols)) if isinstance(v, np.ndarray)
        and v.size == n_rows * n_cols else v),
        st.just(np.zeros((0, 0))), st.just(np.zeros((0, 2, 2))), st.just([]),
        st.just(np.eye(2) * 1j), st.just([np.eye(2), np.eye(3)]))


@settings(max_examples=150, **FAST)
@given(A=_matrix(2, 2), B2=st.one_of(st.none(), _matrix(2, 1)),
       dt=st.one_of(st.none(), st.floats(1e-3, 10), _scalars()))
def test_polytopic_system_construction(A, B2, dt):
    CASES["PolytopicSystem"] += 1
    sys = outcome(lambda: lc.PolytopicSystem(A=A, B2=B2, dt=dt),
                  ("A", "A[0]", "A[1]", "B2", "B2[0]", "B2[1]", "dt"))
    if sys is not None:
        assert sys.nx >= 1 and _finite(*sys.A)
        assert sys.dt is None or (isinstance(sys.dt, float) and sys.dt > 0)
        assert not isinstance(dt, (bool, np.bool_, str))


# ------------------------------------------------------------------ coverage of the run
MIN_CASES = {
    "InterpolatingController[type1].step": 50, "InterpolatingController[type2].step": 50,
    "InterpolatingController[type3].step": 50, "InterpolatingController[type1].reset": 40,
    "type1_reference_step": 60, "MultirateMPC.step": 80, "PiecewiseMPC.step": 20,
    "formation.inverse_control": 60, "formation.external_feedback": 40,
    "formation.high_level_control+gradient": 40, "PolytopicSystem": 80, "RobustMPC.solve": 8,
}


def test_zz_every_entry_point_was_exercised():
    """Runs last (file order): hypothesis really generated cases for every entry point."""
    print("\nhostile cases per entry point:")
    for k, v in sorted(CASES.items()):
        print(f"  {k:48s} {v}")
    if not CASES:
        pytest.skip("run together with the property tests above")
    for k, n in MIN_CASES.items():
        assert CASES[k] >= n, (k, CASES[k])
