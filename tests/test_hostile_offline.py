"""Hostile inputs at every off-line entry point and every CLI command (issue "Trust at the edges").

The property is the same everywhere: a call either succeeds with a verified, finite result
(checked here against its definition: the closed loop is ``A + B2 K``, the Lyapunov matrix
satisfies its LMI, the invariant set passes :func:`verify_d_invariant`, …) and only for inputs
that are actually valid, or it raises an :class:`~lpvctrl.errors.LpvError`. An argument error
(:class:`DimensionError`, :class:`ArgumentError`, …) must name the offending argument; the
numerical outcomes (:class:`InfeasibleError`, :class:`SolverError`,
:class:`NotConvergedError`) report what failed instead. A raw builtin (``TypeError`` from a
``float()``, ``ValueError`` from numpy/scipy, ``AttributeError``, a Rust ``PanicException`` from
a solver) or a NaN in an output fails the test; pytest-timeout bounds every test (no hang).

The on-line calls are covered by tests/test_hostile_online.py (load_design's file-format
attacks and the Polytope methods in more depth by tests/test_io.py and tests/test_sets_*.py);
here every public off-line name of the packages is listed in ``ENTRY_POINTS`` (or classified
as a returned record), and ``test_every_public_entry_point_is_classified`` fails for a new
public name without a property. The command line is driven in-process through
``lpvctrl.cli.main(argv)`` with every expensive computation replaced by a sentinel.

Every escape found by these properties is fixed in the library and pinned by a deterministic
regression example (``test_fixed_escapes_are_refused_with_the_argument_named``,
``test_offline_escape_is_fixed``, ``test_solver_layer_escape_is_refused``,
``test_cli_regressions``): no input class is excluded from a property because it still
escapes.

``CASES`` counts the examples per entry point; the last test checks that every entry point got
cases and prints the counts (``-s``). The generated cases per test are tabulated in
docs/product.md (kept in step by ``test_docs_table_matches_the_properties``).
"""

from __future__ import annotations

import collections
import dataclasses
import numbers
import os
import re
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import lpvctrl as lc
import lpvctrl.export  # noqa: F401 - lc.export, lc.io below
import lpvctrl.io  # noqa: F401
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.errors import InfeasibleError, LpvError, NotConvergedError, SolverError
from lpvctrl.formation import (
    FormationPotential,
    FormationSetup,
    FrameMotion,
    OutputPerturbation,
    ReferencePath,
    VehicleParameters,
    error_certificate,
    error_matrix,
    lambda_star,
    rho_embedding,
    robustness_bound,
    simulate_formation,
)
from lpvctrl.interpolation import InterpolatingController, interpolation_design
from lpvctrl.lmi import (
    Scaling,
    affine_vertices,
    hinf_state_feedback,
    l2_gain,
    l2_gain_analysis,
    quadratic_stability,
)
from lpvctrl.mpc import (
    KothareProblem,
    MultirateMPC,
    PiecewiseMPC,
    RobustMPC,
    SolverOptions,
    input_rate_augmentation,
)
from lpvctrl.sets.polytope import ZERO_ROW_FLOOR
from lpvctrl.systems import Partition, PiecewisePolytopicSystem, UncertainSystem

# the closing count test reads the counter this module fills: one xdist worker runs it all
pytestmark = [pytest.mark.timeout(120), pytest.mark.xdist_group("hostile_offline")]

CASES: collections.Counter = collections.Counter()
#: Calls that succeeded, per test function (the success branch must be exercised too).
SUCCEEDED: collections.Counter = collections.Counter()
FAST = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.filter_too_much])
#: Numerical outcomes: they report what failed, not an argument name.
NUMERICAL = (InfeasibleError, SolverError, NotConvergedError)
BIG = float(np.sqrt(np.finfo(float).max))  # the largest number whose square is finite


# ------------------------------------------------------------------ outcome checking
def _names_it(exc: Exception, names: tuple[str, ...]) -> bool:
    msg = str(exc)
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9])", msg) for n in names)


def outcome(fn, names: tuple[str, ...]):
    """Run ``fn``: its result, or None when it raised an LpvError (an argument error naming
    one of ``names``). Anything else — also a BaseException such as a solver's Rust panic —
    fails the test."""
    try:
        out = fn()
        SUCCEEDED[sys._getframe(1).f_code.co_name] += 1
        return out
    except NUMERICAL:
        return None
    except LpvError as exc:
        assert _names_it(exc, names), f"{type(exc).__name__} does not name {names}: {exc}"
        return None
    except Exception as exc:  # noqa: BLE001 - the point: no raw builtin may escape
        pytest.fail(f"raw {type(exc).__name__} escaped: {exc!r}"[:600])
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)) or \
                type(exc).__module__.split(".")[0] in ("_pytest", "pytest", "hypothesis"):
            raise
        pytest.fail(f"raw {type(exc).__name__} (a BaseException) escaped: {exc!r}"[:600])


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)


def _has_bool(v) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return True
    if isinstance(v, (list, tuple)):
        return any(_has_bool(x) for x in v)
    return isinstance(v, np.ndarray) and v.dtype.kind == "b"


def _plain(v):
    """``v`` as a finite float array if it is plain real numeric data (list/tuple/ndarray or
    a real scalar), else None."""
    if isinstance(v, (bool, np.bool_)) or _has_bool(v):
        return None
    if not isinstance(v, (list, tuple, np.ndarray, numbers.Real)):
        return None
    try:
        a = np.asarray(v)
    except (ValueError, TypeError):
        return None
    if a.dtype.kind not in "iuf":
        return None
    try:
        a = a.astype(float)
    except OverflowError:
        return None
    return a if np.all(np.isfinite(a)) else None


def _mat(v, shape):
    """``v`` as a (r, c) matrix by the rules of ``as_matrix`` when it is valid data, else None."""
    a = _plain(v)
    if a is None:
        return None
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        a = a.reshape(-1, 1) if shape[1] == 1 and shape[0] != 1 else a.reshape(1, -1)
    if a.ndim != 2 or any(e is not None and s != e for s, e in zip(a.shape, shape, strict=True)):
        return None
    return a


def _real(v) -> bool:
    """A real scalar (not a boolean), finite."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return False
    try:
        return bool(np.isfinite(float(v)))
    except OverflowError:
        return False


def _pos(v) -> bool:
    return _real(v) and float(v) > 0


def _int(v, lo=0, hi=None) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, numbers.Integral):
        iv = int(v)
    elif isinstance(v, (float, np.floating)) and np.isfinite(v) and float(v).is_integer():
        iv = int(v)
    else:
        return False
    return iv >= lo and (hi is None or iv <= hi)


# ------------------------------------------------------------------ strategies
def _scalars():
    """Every kind of scalar a hostile caller could pass."""
    return st.one_of(
        st.floats(-10, 10),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e308, 1e-320, 1e200, 0.0, -0.0]),
        st.complex_numbers(max_magnitude=10),
        st.booleans(),
        st.text(max_size=3),
        st.sampled_from(["1.5", "nan", "", "zoh", "type1"]),
        st.none(),
        st.integers(-(10 ** 400), 10 ** 400),
    )


def hostile_scalar():
    """A scalar option: every scalar kind plus arrays, lists, dicts and 0-d arrays."""
    return st.one_of(_scalars(), st.sampled_from([
        [1.0, 2.0], np.array([1.0]), np.zeros((2, 2)), {"a": 1}, np.float64(0.5),
        np.array(0.5), np.array(["a"]), [], np.nan * np.ones(2)]))


def mostly(valid, hostile, k: int = 3):
    """``valid`` with probability about k/(k+1), else ``hostile``: with several arguments per
    call, all of them are valid together often enough to exercise the success branch."""
    return st.one_of(*([valid] * k), hostile)


def hostile_option(valid):
    return st.one_of(st.sampled_from(list(valid)), st.sampled_from(list(valid)),
                     hostile_scalar(), st.text(max_size=6))


def hostile_flag():
    return st.one_of(st.booleans(), st.booleans(), hostile_scalar())


def matrix(r, c, lo=-2.0, hi=2.0):
    return st.lists(st.floats(lo, hi), min_size=r * c, max_size=r * c).map(
        lambda v: np.reshape(v, (r, c)))


def hostile_matrix(r, c, lo=-2.0, hi=2.0):
    """Valid (r, c) matrices (often) and every kind of hostile one."""
    valid = matrix(r, c, lo, hi)
    n = r * c
    return st.one_of(
        valid, valid, valid,
        valid.map(lambda m: m.tolist()),
        st.lists(_scalars(), min_size=n, max_size=n).map(
            lambda v: [v[i * c:(i + 1) * c] for i in range(r)]),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n).map(
            lambda v: np.reshape(v, (r, c))),
        st.lists(st.complex_numbers(max_magnitude=3), min_size=n, max_size=n).map(
            lambda v: np.reshape(np.array(v), (r, c))),
        st.lists(st.booleans(), min_size=n, max_size=n).map(lambda v: np.reshape(v, (r, c))),
        st.sampled_from([1e300, 1e308, -1e308, 1e-320]).map(lambda s: np.full((r, c), s)),
        st.sampled_from([(r + 1, c), (r, c + 1), (0, 0), (0, c), (2, r, c), (r * c,)]).map(
            lambda sh: np.ones(sh) * 0.5),
        st.just([[0.1] * c] + [[0.2]] * max(r - 1, 1)),                  # ragged
        _scalars(),
        st.sampled_from(["0.1", None, {"x": 1}, [[None] * c] * r, np.array([["a"] * c] * r)]),
    )


def hostile_box(n, valid_bounds):
    """Constraint sets in R^n: valid bounds and polytopes, and hostile ones (unbounded, not
    containing 0, NaN, complex, wrong dimension, strings, huge)."""
    return st.one_of(
        st.sampled_from(valid_bounds),
        st.sampled_from(valid_bounds),
        st.sampled_from([
            lc.Polytope.box(-np.ones(n), np.ones(n)), lc.Polytope.box(-np.ones(n + 1),
                                                                      np.ones(n + 1)),
            (np.eye(n), np.ones(n)),                       # unbounded
            (np.vstack([np.eye(n), -np.eye(n)]), np.r_[np.ones(n), -0.5 * np.ones(n)]),
            (np.vstack([np.eye(n), -np.eye(n)]), np.r_[-np.ones(n), -np.ones(n)]),  # empty
            ([[1.0] * n], [np.nan]), ([[1j] * n], [1.0]), ((1, 2), (3, 4)),
            [-1.0] * n, [0.0] * n, [1.0] * (n + 2), [1e300] * n, [1e-300] * n, [np.nan] * n,
            [1j] * n, "abc", {"a": 1}, [True] * n, np.ones((2, 2)), 10 ** 400,
        ]),
        _scalars(),
    )


SYS = unstable_system()                     # 2 states, 2 joint vertices, B1, B2, C, dt = 1
PLANT = lc.PolytopicSystem(A=list(SYS.A), B2=list(SYS.B2), dt=1.0)   # control-only (MPC)
K_OK = np.array([[-0.47, -0.53]])           # stabilizes both vertices (spectral radius 0.95)
K_A = np.array([[-0.6, -0.8]])              # another stabilizing gain (0.96)
A_C = np.array([[0.0, 1.0], [-2.0, -0.5]])  # Hurwitz
B_C = np.array([[0.0], [1.0]])
CSYS = lc.PolytopicSystem(A=[A_C, 1.1 * A_C], B2=B_C, B1=[[0.1], [0.0]], C=[[1.0, 0.0]],
                          dt=None)
PART = Partition.grid_1d([0.0, 1.0, 2.0])


def _family(rho):
    return A_C * (1.0 + 0.1 * rho), B_C


# ------------------------------------------------------------------ discretization
def hostile_ts():
    return st.one_of(st.floats(1e-3, 5.0), st.floats(1e-3, 5.0), st.just(700.0), hostile_scalar())


@settings(max_examples=150, **FAST)
@given(method=st.sampled_from(["zoh", "euler"]), A=mostly(matrix(2, 2), hostile_matrix(2, 2)),
       B=mostly(st.just(B_C), hostile_matrix(2, 1)), Ts=mostly(st.floats(1e-3, 5.0),
                                                               hostile_ts()))
def test_zoh_euler(method, A, B, Ts):
    CASES[method] += 1
    out = outcome(lambda: getattr(lc, method)(A, B, Ts), ("A", "B", "Ts"))
    if out is None:
        return
    Ad, Bd = out
    Am = _mat(A, (None, None))                                 # only valid inputs succeed
    assert _pos(Ts) and Am is not None and Am.shape[0] == Am.shape[1] >= 1
    Bm = _mat(B, (Am.shape[0], None))
    assert Bm is not None
    assert _finite(Ad, Bd) and Ad.shape == Am.shape and Bd.shape == Bm.shape
    if method == "euler":
        np.testing.assert_allclose(Ad, np.eye(Am.shape[0]) + float(Ts) * Am)
        np.testing.assert_allclose(Bd, float(Ts) * Bm)


@settings(max_examples=80, **FAST)
@given(Ts=mostly(st.floats(1e-3, 5.0), hostile_ts()),
       method=mostly(st.sampled_from(["zoh", "euler"]), hostile_option(["zoh", "euler"])),
       sys=st.sampled_from(["continuous"] * 6 + ["discrete", "junk", "none"]))
def test_discretize_polytopic(Ts, method, sys):
    CASES["discretize_polytopic"] += 1
    s = {"continuous": CSYS, "discrete": SYS, "junk": "CSYS", "none": None}[sys]
    d = outcome(lambda: lc.discretize_polytopic(s, Ts, method), ("Ts", "method", "sys"))
    if d is None:
        return
    assert sys == "continuous" and _pos(Ts) and method in ("zoh", "euler")
    assert d.dt == float(Ts) and _finite(*d.A, *d.B1, *d.B2)
    Ad, Bd = getattr(lc, method)(CSYS.A[1], np.hstack([CSYS.B1[1], CSYS.B2[1]]), Ts)
    np.testing.assert_allclose(d.A[1], Ad)
    np.testing.assert_allclose(d.B2[1], Bd[:, 1:])


def _bad_family(kind):
    return {
        "ok": _family,
        "nan": lambda r: (A_C * np.nan, B_C),
        "complex": lambda r: (A_C * 1j, B_C),
        "string": lambda r: "AB",
        "one": lambda r: (A_C,),
        "list": lambda r: [A_C, B_C],
        "shape": lambda r: (np.eye(3), B_C),
        "grows": lambda r: (np.eye(2 + int(r)), np.ones((2 + int(r), 1))),
        "huge": lambda r: (A_C * 1e300, B_C),
        "none": None,
        "int": 5,
    }[kind]


FAMILIES = ["ok", "ok", "nan", "complex", "string", "one", "list", "shape", "grows", "huge",
            "none", "int"]


@settings(max_examples=80, **FAST)
@given(Ts=mostly(st.floats(1e-3, 5.0), hostile_ts()),
       method=mostly(st.sampled_from(["zoh", "euler"]), hostile_option(["zoh", "euler"])),
       family=mostly(st.just("ok"), st.sampled_from(FAMILIES), 2),
       partition=st.sampled_from(["ok"] * 6 + ["str", "none"]))
def test_css(Ts, method, family, partition):
    CASES["css"] += 1
    part = {"ok": PART, "str": "PART", "none": None}[partition]
    pw = outcome(lambda: lc.css(_bad_family(family), part, Ts, method),
                 ("Ts", "method", "family", "partition"))
    if pw is None:
        return
    assert family in ("ok", "huge") and partition == "ok" and _pos(Ts)
    assert method in ("zoh", "euler")
    assert pw.n_cells == 2 and pw.dt == float(Ts) and _finite(*pw.A_corner, *pw.B_corner)
    Ad, Bd = getattr(lc, method)(*_bad_family(family)(2.0), Ts)
    np.testing.assert_allclose(pw.A_corner[2], Ad)


PW_CSS = lc.css(_family, PART, 0.1)


@settings(max_examples=80, **FAST)
@given(samples=st.one_of(
    st.lists(st.floats(0.0, 2.0), min_size=1, max_size=5),
    st.lists(st.floats(0.0, 2.0), min_size=1, max_size=5).map(lambda v: np.array(v)[:, None]),
    st.lists(st.floats(-5, 5), min_size=1, max_size=3), hostile_matrix(2, 1, 0.0, 2.0),
    hostile_scalar(), st.just([]), st.just(np.full((2, 2), 0.5))),
    family=st.sampled_from(["ok", "ok", "ok", "nan", "shape", "none", "string"]),
    pw=st.sampled_from(["ok", "ok", "junk"]))
def test_css_interpolation_error(samples, family, pw):
    CASES["css_interpolation_error"] += 1
    p = PW_CSS if pw == "ok" else "PW"
    err = outcome(lambda: lc.css_interpolation_error(_bad_family(family), p, samples),
                  ("samples", "samples[0]", "samples[1]", "samples[2]", "family", "pw"))
    if err is None:
        return
    s = _plain(samples)
    assert family == "ok" and pw == "ok" and s is not None and s.size >= 1
    assert s.ndim <= 1 or 1 in s.shape                       # a vector of scalar parameters
    assert np.all((s >= -1e-9) & (s <= 2 + 1e-9)) and np.isfinite(err) and err >= 0


# ------------------------------------------------------------------ PolytopicSystem methods
@settings(max_examples=150, **FAST)
@given(K=st.one_of(hostile_matrix(1, 2), st.just(np.array([[1.5e308, 1.5e308]]))))
def test_closed_loop_and_check_gain(K):
    CASES["PolytopicSystem.closed_loop/check_gain"] += 1
    Km = outcome(lambda: SYS.check_gain(K), ("K",))
    cl = outcome(lambda: SYS.closed_loop(K), ("K",))
    if Km is None:
        assert cl is None
        return
    ref = _mat(K, (1, 2))
    assert ref is not None
    np.testing.assert_array_equal(Km, ref)
    if cl is not None:
        for i in range(SYS.n_vertices):
            np.testing.assert_allclose(cl.A[i], SYS.A[i] + SYS.B2[i] @ ref)
        assert _finite(*cl.A, *cl.C) and cl.nu == 0 and cl.nw == SYS.nw


def hostile_delta(L):
    simplex = st.lists(st.floats(0.0, 1.0), min_size=L, max_size=L).filter(
        lambda v: sum(v) > 1e-3).map(lambda v: np.array(v) / sum(v))
    return st.one_of(simplex, simplex, st.lists(st.floats(-2, 2), min_size=L, max_size=L),
                     hostile_matrix(L, 1, 0.0, 1.0), hostile_scalar())


@settings(max_examples=120, **FAST)
@given(delta=hostile_delta(2), i=st.one_of(st.integers(-2, 3), hostile_scalar()))
def test_vertices_and_evaluate(delta, i):
    CASES["PolytopicSystem.vertex/evaluate"] += 1
    m = outcome(lambda: SYS.evaluate(delta), ("delta",))
    if m is not None:
        d = _plain(delta).ravel()
        assert np.all(d >= -1e-9) and abs(d.sum() - 1) <= 1e-8
        np.testing.assert_allclose(m.A, d[0] * SYS.A[0] + d[1] * SYS.A[1])
        assert _finite(m.A, m.B1, m.B2, m.C, m.D1, m.D2)
    v = outcome(lambda: SYS.vertex(i), ("i", "vertex index i"))
    if v is not None:
        assert _int(i, 0, SYS.n_vertices - 1)
        np.testing.assert_array_equal(v.A, SYS.A[int(i)])
    assert len(list(SYS.vertices())) == SYS.n_vertices


class _FakeSS:
    def __init__(self, A, B, C, D, dt=1.0):
        self.A, self.B, self.C, self.D, self.dt = A, B, C, D, dt


def _statespace_lists():
    import control

    ss = lambda A, dt=1.0: control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]], dt)  # noqa: E731
    good = [ss(SYS.A[0]), ss(SYS.A[1])]
    return {
        "good": good, "continuous": [ss(A_C, 0), ss(1.1 * A_C, 0)],
        "mixed_dt": [ss(SYS.A[0]), ss(SYS.A[1], 0.5)], "dt_true": [ss(SYS.A[0], True)],
        "mixed_dim": [good[0], control.ss(np.eye(3) * 0.5, np.ones((3, 1)), np.ones((1, 3)),
                                          0, 1.0)],
        "complex": [_FakeSS(np.eye(2) * 1j, np.ones((2, 1)), np.ones((1, 2)), [[0.0]])],
        "string": [_FakeSS("ab", np.ones((2, 1)), np.ones((1, 2)), [[0.0]])],
        "1d_B": [_FakeSS(np.eye(2), np.ones(2), np.ones((1, 2)), [[0.0]])],
        "nan": [_FakeSS(np.eye(2) * np.nan, np.ones((2, 1)), np.ones((1, 2)), [[0.0]])],
        "bad_D": [_FakeSS(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.ones((3, 3)))],
        "str_dt": [_FakeSS(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), [[0.0]], "1")],
        "not_ss": [good[0], "x"], "empty": [], "scalar": 5, "string_list": "abc", "none": None,
    }


SS_LISTS = _statespace_lists()


@settings(max_examples=100, **FAST)
@given(which=mostly(st.sampled_from(["good", "continuous"]), st.sampled_from(sorted(SS_LISTS))),
       nw=mostly(st.integers(0, 1), st.one_of(st.integers(-1, 2), hostile_scalar())),
       with_output=mostly(st.booleans(), hostile_flag()))
def test_from_statespace(which, nw, with_output):
    CASES["PolytopicSystem.from_statespace"] += 1
    s = outcome(lambda: lc.PolytopicSystem.from_statespace(SS_LISTS[which], nw=nw,
                                                           with_output=with_output),
                ("systems", "systems[0]", "systems[0].A", "systems[0].B", "systems[0].D",
                 "systems[0].dt", "systems[1]", "systems[1].A", "nw", "with_output", "A",
                 "A[1]", "dt"))
    if s is None:
        return
    assert which in ("good", "continuous") and _int(nw, 0, 1)
    assert isinstance(with_output, (bool, np.bool_))
    assert _finite(*s.A) and s.nw == int(nw) and s.nu == 1 - int(nw)
    assert (s.nz == 1) == bool(with_output)


@settings(max_examples=120, **FAST)
@given(Bp=mostly(matrix(2, 1), hostile_matrix(2, 1)),
       Cq=mostly(matrix(1, 2), hostile_matrix(1, 2)),
       Dqu=mostly(st.one_of(st.none(), matrix(1, 1)), hostile_matrix(1, 1)),
       blocks=mostly(st.sampled_from([None, [1], (1,)]),
                     st.one_of(st.lists(st.integers(-1, 2), max_size=2), hostile_scalar(),
                               st.sampled_from([[1.5], [True], "1", [1, 0]]))),
       C=mostly(st.one_of(st.none(), matrix(1, 2)), hostile_matrix(1, 2)),
       dt=mostly(st.floats(0.01, 10), hostile_ts()))
def test_uncertain_system(Bp, Cq, Dqu, blocks, C, dt):
    CASES["UncertainSystem"] += 1
    u = outcome(lambda: UncertainSystem(list(PLANT.A), list(PLANT.B2), Bp, Cq, Dqu, blocks, C,
                                        dt),
                ("Bp", "Cq", "Dqu", "blocks", "C", "dt"))
    if u is None:
        return
    # a wrong-shaped Bp and Cq that agree with each other are another channel count n_p
    # (e.g. both 2×2): a valid system
    n_p = u.n_p
    assert _mat(Bp, (2, n_p)) is not None and _mat(Cq, (n_p, 2)) is not None and _pos(dt)
    assert Dqu is None or _mat(Dqu, (n_p, 1)) is not None
    assert list(u.blocks) == ([n_p] if blocks is None else list(blocks))
    assert sum(u.blocks) == n_p
    assert _finite(u.Bp, u.Cq, u.Dqu)
    A, B = u.perturbed(np.eye(n_p), [0.5, 0.5])
    assert _finite(A, B)


TRIANGLES = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])


@settings(max_examples=120, **FAST)
@given(points=mostly(st.just(TRIANGLES), st.one_of(
           hostile_matrix(4, 2, -1, 2),
           st.just([[0.0, 0.0], [1e308, 0.0], [-1e308, 1.0], [0.0, 1.0]]),
           st.just([[0, 0], [1, 0], [2, 0], [3, 0]]))),
       cells=mostly(st.sampled_from([[(0, 1, 2), (1, 2, 3)], [(0, 1, 2, 3)], [(0, 1, 3)]]),
                    st.one_of(st.lists(st.lists(st.integers(-1, 5), max_size=4), max_size=3),
                              st.sampled_from([[(0, 1)], [(0, 0, 1)], [(0, 1.5, 2)],
                                               [(True, 1, 2)], "012", []]),
                              hostile_scalar())),
       breakpoints=mostly(st.lists(st.floats(-5, 5), min_size=2, max_size=4).map(sorted),
                          st.one_of(st.lists(st.floats(-5, 5), max_size=4),
                                    hostile_matrix(3, 1),
                                    st.sampled_from([[-1e308, 1e308], [0.0, 1e-320],
                                                     [2.0, 1.0]]))))
def test_partition(points, cells, breakpoints):
    CASES["Partition"] += 1
    p = outcome(lambda: Partition(points, cells), ("points", "cells", "cell"))
    if p is not None:
        pts = _mat(points, (None, 2))
        assert pts is not None and p.n_rho == 2 and p.n_cells == len(cells) >= 1
        for c in p.cells:                           # every corner inside its own cell
            assert np.all(c.A_ineq @ c.corners.T <= c.b_ineq[:, None] + 1e-7 *
                          (1 + np.abs(c.corners).max()))
    g = outcome(lambda: Partition.grid_1d(breakpoints), ("breakpoints",))
    if g is not None:
        bp = _plain(breakpoints).ravel()
        assert np.all(np.diff(bp) > 0) and g.n_cells == len(bp) - 1
        lam = g.weights([0.5 * (bp[0] + bp[1])], 0)
        assert _finite(lam) and abs(lam.sum() - 1) < 1e-12


def _corner(rho):
    return (np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]]),
            np.array([[0.05], [0.2 + 0.05 * rho]]))


GOOD_CORNERS = [_corner(r) for r in (0.0, 1.0, 2.0)]
CORNERS = {
    "good": GOOD_CORNERS, "short": GOOD_CORNERS[:2], "nan": [GOOD_CORNERS[0],
                                                             (np.eye(2) * np.nan, B_C),
                                                             GOOD_CORNERS[2]],
    "shape": [GOOD_CORNERS[0], (np.eye(3), B_C), GOOD_CORNERS[2]],
    "bad_B": [GOOD_CORNERS[0], (np.eye(2), np.ones((3, 1))), GOOD_CORNERS[2]],
    "single": [GOOD_CORNERS[0], (np.eye(2),), GOOD_CORNERS[2]],
    "string": "ABC", "scalar": 5, "none": None, "complex": [(np.eye(2) * 1j, B_C)] * 3,
}


@settings(max_examples=120, **FAST)
@given(corners=mostly(st.just("good"), st.sampled_from(sorted(CORNERS))),
       transitions=mostly(st.sampled_from([None, [(0, 0), (1, 1), (0, 1)], [(1, 0)]]),
                          st.one_of(st.lists(st.tuples(st.integers(-1, 3), st.integers(-1, 3)),
                                             max_size=3),
                                    st.sampled_from([[(0, 1.5)], [(True, 0)], [(0,)], ["ab"]]),
                                    hostile_scalar())),
       C=mostly(st.one_of(st.none(), matrix(1, 2)), hostile_matrix(1, 2)),
       dt=mostly(st.floats(0.01, 10), hostile_ts()),
       Bp=mostly(st.one_of(st.none(), matrix(2, 1, -0.1, 0.1)), hostile_matrix(2, 1)))
# an oracle fault: a (2, 2) C (two outputs of the 2-state system) is valid data
@example(corners="good", transitions=None, C=np.ones((2, 2)) * 0.5, dt=700.0, Bp=None)
def test_piecewise_polytopic_system(corners, transitions, C, dt, Bp):
    CASES["PiecewisePolytopicSystem"] += 1
    Cq = None if Bp is None else np.array([[1.0, 0.0]])
    s = outcome(lambda: PiecewisePolytopicSystem(PART, CORNERS[corners], Bp=Bp, Cq=Cq, C=C,
                                                 transitions=transitions, dt=dt),
                ("partition", "corner_models", "corner_models[0].A", "corner_models[1].A",
                 "corner_models[1].B", "corner_models[1]", "corner_models[0]",
                 "corner_models[0].B", "Bp", "Cq", "C", "transitions", "transition",
                 "transition cell index", "dt"))
    if s is None:
        return
    # any number of outputs: C is (ny, nx)
    assert corners == "good" and _pos(dt) and (C is None or _mat(C, (None, 2)) is not None)
    assert s.transitions and all(0 <= i < 2 and 0 <= j < 2 for i, j in s.transitions)
    A, B = s.evaluate([0.5])
    assert _finite(A, B) and A.shape == (2, 2)


# ------------------------------------------------------------------ LMI toolkit
def hostile_terms():
    return st.one_of(st.just([np.eye(2) * 0.1]), st.just([np.eye(2) * 0.1, np.ones((2, 2))]),
                     st.lists(hostile_matrix(2, 2), min_size=1, max_size=2),
                     st.just(np.ones((1, 2, 2))), hostile_scalar(), st.just("ab"))


@settings(max_examples=150, **FAST)
@given(A0=mostly(matrix(2, 2), hostile_matrix(2, 2)),
       terms=mostly(st.sampled_from([[np.eye(2) * 0.1], [np.ones((2, 2))]]), hostile_terms()),
       bounds=mostly(st.sampled_from([[(0.0, 1.0)], None]), st.one_of(
           st.just([(-1.0, 1.0), (0.0, 2.0)]),
           st.lists(st.tuples(_scalars(), _scalars()), max_size=2),
           st.sampled_from([[(0.0, np.inf)], [(0.0, 1e308)], [(0, 1, 2)], [5.0]]),
           hostile_scalar())),
       points=st.one_of(st.none(), st.none(), st.just([[0.0], [1.0]]),
                        hostile_matrix(3, 1), hostile_matrix(2, 2), st.just(np.zeros((0, 1)))))
def test_affine_vertices(A0, terms, bounds, points):
    CASES["lmi.affine_vertices"] += 1
    V = outcome(lambda: affine_vertices(A0, terms, bounds=bounds, points=points),
                ("A0", "terms", "terms[0]", "terms[1]", "bounds", "points"))
    if V is None:
        return
    A = _mat(A0, (2, 2))
    assert A is not None and (bounds is None) != (points is None)
    T = [np.asarray(t, float) for t in terms]
    if bounds is not None:
        box = _mat(bounds, (None, 2))
        assert box is not None and len(V) == 2 ** len(T)
        first = box[:, 0]
    else:
        pts = _mat(points, (None, len(T)))
        assert pts is not None and len(V) == pts.shape[0] >= 1
        first = pts[0]
    assert all(_finite(v) and v.shape == (2, 2) for v in V)
    np.testing.assert_allclose(V[0], A + sum(r * t for r, t in zip(first, T, strict=True)))


CONT_V = [A_C, np.array([[-1.0, 0.5], [0.0, -2.0]])]       # Hurwitz, common V exists
DISC_V = [np.array([[0.5, 0.1], [0.0, 0.4]]), np.array([[0.3, 0.0], [0.2, 0.6]])]


@settings(max_examples=40, **FAST)
@given(vertices=mostly(st.just("matching"), st.one_of(
           st.lists(hostile_matrix(2, 2), min_size=1, max_size=2),
           st.sampled_from([[np.eye(2), np.eye(3)], [], "AB"]), hostile_scalar())),
       continuous=mostly(st.booleans(), hostile_flag()),
       decay=mostly(st.floats(0.0, 0.2), hostile_scalar()),
       normalize=mostly(st.sampled_from(["min_cond", "min_trace"]),
                        hostile_option(["min_cond", "min_trace"])))
def test_quadratic_stability(vertices, continuous, decay, normalize):
    CASES["lmi.quadratic_stability"] += 1
    # "matching": stable vertices of the kind the flag asks for (so that a W exists)
    matching = isinstance(vertices, str) and vertices == "matching"
    V = (CONT_V if continuous is True else DISC_V) if matching else vertices
    qs = outcome(lambda: quadratic_stability(V, continuous=continuous, decay=decay,
                                             normalize=normalize),
                 ("vertices", "vertices[0]", "vertices[1]", "continuous", "decay", "normalize"))
    if qs is None:
        return
    assert isinstance(continuous, (bool, np.bool_)) and _real(decay) and float(decay) >= 0
    assert normalize in ("min_cond", "min_trace")
    W = qs.W
    assert _finite(W) and qs.certificate.ok and qs.lambda_min >= 1 - 1e-6
    for A in V:                                  # the certified inequality, re-checked here
        A = _mat(A, (None, None))
        M = (A.T @ W + W @ A + 2 * qs.decay * W if continuous
             else A.T @ W @ A - (1 - qs.decay) * W)
        assert np.linalg.eigvalsh(0.5 * (M + M.T)).max() <= 1e-7 * np.abs(W).max()


@pytest.fixture(scope="module")
def hinf_design():
    return hinf_state_feedback(SYS)


def _real_type(v) -> bool:
    """A real scalar type (not a boolean) that converts to a float (NaN/inf allowed)."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        return False
    try:
        float(v)
    except OverflowError:
        return False
    return True


def hostile_scaling():
    """``Scaling`` field triples (built inside the call: the constructor validates) and
    objects that are no Scaling at all."""
    return st.one_of(st.none(), st.just((1.0, 1.0, 1.0)), st.just((3.0, 0.5, 2.0)),
                     st.sampled_from([(np.nan, 1.0, 1.0), (-1.0, 1.0, 1.0), (1.0, 0.0, 1.0),
                                      ("a", 1.0, 1.0), (1.0, True, 1.0), (1e300, 1.0, 1.0),
                                      (1.0, 1.0, 1e-300), (1.0, 1j, 1.0)]),
                     st.sampled_from([1.0, "scaling", (1.0, 1.0), {"sw": 1.0}]))


def _scaling(spec):
    return Scaling(*spec) if isinstance(spec, tuple) and len(spec) == 3 else spec


@settings(max_examples=25, **FAST)
@given(gamma=mostly(st.one_of(st.none(), st.floats(0.7, 5.0)), hostile_scalar()),
       objective=mostly(st.sampled_from([None, "gamma", "logdet", "trace"]),
                        hostile_option(["gamma"])),
       X=mostly(st.sampled_from([None, [5.0, 5.0], 5.0]), hostile_box(2, [[5.0, 5.0]])),
       U=mostly(st.sampled_from([None, [1.0], 1.0]), hostile_box(1, [[1.0]])),
       scaling=mostly(st.none(), hostile_scaling()),
       solvers=mostly(st.none(), st.sampled_from([["CLARABEL"], "CLARABEL", [], ["NOPE"], 5,
                                                  [5]])))
def test_hinf_state_feedback(gamma, objective, X, U, scaling, solvers):
    # tiny state bounds: a correct InfeasibleError, but only after ~10 s of solver ladder
    x = _plain(X) if not isinstance(X, (tuple, lc.Polytope)) else None
    assume(x is None or x.size == 0 or np.abs(x).min() > 1e-6)
    CASES["hinf_state_feedback"] += 1
    d = outcome(lambda: hinf_state_feedback(SYS, gamma=gamma, objective=objective, X=X, U=U,
                                            scaling=_scaling(scaling), solvers=solvers),
                ("gamma", "objective", "X", "U", "scaling", "scaling.sw", "scaling.su",
                 "scaling.sz", "X.A", "X.b", "U.A", "U.b", "solvers"))
    if d is None:
        return
    assert _real(gamma) or gamma is None
    assert scaling is None or (isinstance(scaling, tuple) and all(map(_pos, scaling)))
    assert _finite(d.K, d.P) and d.K.shape == (1, 2) and d.certificate.ok
    assert np.isfinite(d.gamma) and d.gamma > 0
    if gamma is not None:
        assert d.gamma <= float(gamma) * (1 + 1e-9)
    # the certified bound is a bound of the closed loop: the analysis proves it again
    assert l2_gain(SYS, d.K, hint=d) <= d.gamma * (1 + 1e-9)


@settings(max_examples=20, **FAST)
@given(K=st.one_of(st.just("design"), st.sampled_from([K_OK, [[-1.0, -1.0]]]),
                   # invalid data only: a valid gain without a common storage is a correct
                   # InfeasibleError after ~12 s of solver ladder (covered in test_lmi.py)
                   # (K=None is valid: the open loop, unstable here, hence also ~10 s)
                   hostile_matrix(1, 2).filter(lambda v: v is not None and
                                               _mat(v, (1, 2)) is None)),
       hint=st.one_of(st.none(), st.just("design"), st.sampled_from([5, "hint", K_OK])),
       which=st.sampled_from(["l2_gain", "l2_gain_analysis"]))
def test_l2_gain(hinf_design, K, hint, which):
    CASES["l2_gain/l2_gain_analysis"] += 1
    Kv = hinf_design.K if isinstance(K, str) else K
    h = hinf_design if isinstance(hint, str) and hint == "design" else hint
    f = l2_gain if which == "l2_gain" else (lambda s, k, hint: l2_gain_analysis(s, k,
                                                                                 hint=hint).gamma)
    g = outcome(lambda: f(SYS, Kv, hint=h), ("K", "hint"))
    if g is None:
        return
    assert _mat(Kv, (1, 2)) is not None and (h is None or h is hinf_design)
    assert np.isfinite(g) and g > 0
    if isinstance(K, str):
        assert g <= hinf_design.gamma * (1 + 1e-9)


# ------------------------------------------------------------------ Algorithm 1 (4.3)
@pytest.fixture(scope="module")
def invariant():
    return lc.max_d_invariant_set(SYS, K_OK, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)


@settings(max_examples=40, **FAST)
@given(K=mostly(st.sampled_from([K_OK, K_A]),
                 st.one_of(st.none(), hostile_matrix(1, 2, -1.0, 0.0))),
       X=mostly(st.sampled_from([UNSTABLE_X, 5.0, lc.Polytope.box([-5, -5], [5, 5])]),
                hostile_box(2, [UNSTABLE_X])),
       U=mostly(st.sampled_from([None, UNSTABLE_U, 1.0]), hostile_box(1, [UNSTABLE_U])),
       W=mostly(st.sampled_from([None, UNSTABLE_W, 0.3]), hostile_box(1, [UNSTABLE_W])),
       eps=mostly(st.floats(1e-10, 1e-3), hostile_scalar()),
       max_iter=mostly(st.sampled_from([500, 200]), st.one_of(st.integers(1, 50),
                                                             hostile_scalar())))
def test_max_d_invariant_set(K, X, U, W, eps, max_iter):
    CASES["max_d_invariant_set"] += 1
    res = outcome(lambda: lc.max_d_invariant_set(SYS, K, X=X, U=U, W=W, eps=eps,
                                                  max_iter=max_iter),
                  ("K", "X", "U", "W", "eps", "max_iter", "X.A", "X.b", "U.A", "U.b", "W.A",
                   "W.b"))
    if res is None:
        return
    assert _pos(eps) and _int(max_iter, 1) and res.converged
    S = res.set
    assert S.contains(np.zeros(2)) and _finite(S.A, S.b)
    # the returned set is (ε-)invariant and inside the constraints: re-verified here
    viol = lc.verify_d_invariant(S, SYS, K, W=W, X=X, U=U)
    assert np.isfinite(viol) and viol <= float(eps) + 1e-9


@settings(max_examples=60, **FAST)
@given(S=mostly(st.sampled_from(["result", "set"]), st.sampled_from(["wrong_dim", "string",
                                                                     "none"])),
       K=mostly(st.sampled_from([K_OK, K_A]), st.one_of(st.none(),
                                                        hostile_matrix(1, 2, -1.0, 0.0))),
       W=mostly(st.sampled_from([UNSTABLE_W, None]), hostile_box(1, [0.3])),
       X=mostly(st.sampled_from([None, UNSTABLE_X]), hostile_box(2, [UNSTABLE_X])),
       U=mostly(st.sampled_from([None, UNSTABLE_U]), hostile_box(1, [UNSTABLE_U])))
def test_verify_d_invariant(invariant, S, K, W, X, U):
    CASES["verify_d_invariant"] += 1
    s = {"result": invariant, "set": invariant.set, "wrong_dim": lc.Polytope.box([-1], [1]),
         "string": "S", "none": None}[S]
    v = outcome(lambda: lc.verify_d_invariant(s, SYS, K, W=W, X=X, U=U),
                ("S", "K", "W", "X", "U", "X.A", "X.b", "U.A", "U.b", "W.A", "W.b"))
    if v is None:
        return
    assert S in ("result", "set") and isinstance(v, float) and np.isfinite(v)
    if K is K_OK and W is UNSTABLE_W and X is None and U is None:
        assert v <= invariant.eps


# ------------------------------------------------------------------ MPC (Chapter 3)
def mpc_kwargs():
    return st.fixed_dictionaries({}, optional={
        "u_max": mostly(st.sampled_from([1.0, [1.0]]),
                        st.one_of(hostile_scalar(), st.just(1e200))),
        "y_max": mostly(st.just([3.0]), st.one_of(hostile_scalar(), st.just(1e200))),
        "C_y": mostly(st.just([[1.0, 0.0]]), hostile_matrix(1, 2)),
        "u_norm": mostly(st.sampled_from(["componentwise", "euclidean"]),
                         hostile_option(["componentwise", "euclidean"])),
        "y_norm": mostly(st.sampled_from(["componentwise", "euclidean"]),
                         hostile_option(["componentwise", "euclidean"])),
        "X_diagonal": mostly(st.booleans(), hostile_flag()),
        "x_scale": mostly(st.just([1.0, 2.0]), st.one_of(hostile_scalar(),
                                                          st.just([1e200, 1.0]))),
        "u_scale": mostly(st.sampled_from(["auto", [0.5]]), hostile_scalar()),
        "gamma_scale": mostly(st.just(10.0), hostile_scalar()),
        "backend": mostly(st.sampled_from(["cvxpy", "cvxpy", "ipm"]),
                          st.one_of(hostile_scalar(), st.text(max_size=5))),
        "multirate": mostly(st.just(False), hostile_flag()),
        "solvers": mostly(st.just(["CLARABEL"]), st.one_of(
            hostile_scalar(), st.sampled_from(["CLARABEL", [5], [], ["NOPE"]]))),
        "solver_opts": mostly(st.just({"CLARABEL": {}}), st.one_of(
            hostile_scalar(), st.just({"CLARABEL": 5}), st.just({5: {}}))),
    })


def _check_mpc(m, kw):
    """What a constructed RobustMPC may only be built from."""
    for key in ("u_norm", "y_norm"):
        assert kw.get(key, "componentwise") in ("componentwise", "euclidean")
    assert isinstance(kw.get("X_diagonal", False), (bool, np.bool_))
    assert kw.get("backend", "ipm") in ("ipm", "cvxpy")
    assert isinstance(kw.get("multirate", False), (bool, np.bool_))
    assert kw.get("solvers") is None or (isinstance(kw["solvers"], list) and kw["solvers"])
    assert kw.get("solver_opts") is None or isinstance(kw["solver_opts"], dict)
    assert _finite(m.Q1, m.R, m.Dx, m.Du) and np.all(m.Dx > 0) and np.all(m.Du > 0)
    for b in (m.con.u_max, m.con.y_max):
        assert b is None or (_finite(b) and np.all(b > 0) and np.all(b <= BIG))


@settings(max_examples=60, **FAST)
@given(Q1=mostly(st.just(np.eye(2)), st.one_of(hostile_matrix(2, 2, 0.0, 2.0),
                                                st.sampled_from([-np.eye(2),
                                                                 [[1.0, 2.0], [0.0, 1.0]]]))),
       R=mostly(st.just([[0.1]]), st.one_of(hostile_matrix(1, 1, 0.01, 1.0),
                                            st.sampled_from([[[1e308]], [[0.0]]]))),
       kw=mpc_kwargs())
def test_robust_mpc_construction(Q1, R, kw):
    CASES["RobustMPC()"] += 1
    m = outcome(lambda: RobustMPC(PLANT, Q1, R, **kw),
                ("Q1", "R", "u_max", "y_max", "C_y", "u_norm", "y_norm", "X_diagonal",
                 "x_scale", "u_scale", "gamma_scale", "backend", "multirate", "solvers",
                 "solver_opts"))
    if m is not None:
        assert _mat(Q1, (2, 2)) is not None and _mat(R, (1, 1)) is not None
        _check_mpc(m, kw)


_SOLVER_FIELDS = ("backend", "solvers", "solver_opts")


@settings(max_examples=60, **FAST)
@given(Q1=mostly(st.just(np.eye(2)), st.one_of(hostile_matrix(2, 2, 0.0, 2.0),
                                                st.sampled_from([-np.eye(2),
                                                                 [[1.0, 2.0], [0.0, 1.0]]]))),
       R=mostly(st.just([[0.1]]), st.one_of(hostile_matrix(1, 1, 0.01, 1.0),
                                            st.sampled_from([[[1e308]], [[0.0]]]))),
       kw=mpc_kwargs(),
       diagnose=mostly(st.just(True), hostile_flag()))
def test_kothare_problem_and_solver_options(Q1, R, kw, diagnose):
    """The problem description and the solver options, each validated on its own (the
    legacy RobustMPC signature is one call of both)."""
    CASES["KothareProblem/SolverOptions"] += 1
    pkw = {k: v for k, v in kw.items() if k not in _SOLVER_FIELDS}
    skw = {k: v for k, v in kw.items() if k in _SOLVER_FIELDS}
    prob = outcome(lambda: KothareProblem(PLANT, Q1, R, **pkw),
                   ("Q1", "R", "u_max", "y_max", "C_y", "u_norm", "y_norm", "X_diagonal",
                    "x_scale", "u_scale", "gamma_scale", "multirate"))
    if prob is not None:
        assert _mat(Q1, (2, 2)) is not None and _mat(R, (1, 1)) is not None
        _check_mpc(prob, {k: v for k, v in kw.items() if k not in _SOLVER_FIELDS})
        with pytest.raises(dataclasses.FrozenInstanceError):
            prob.Q1 = np.eye(2)
    opts = outcome(lambda: SolverOptions(**skw, diagnose=diagnose),
                   ("backend", "solvers", "solver_opts", "diagnose"))
    if opts is not None:
        assert opts.backend in ("ipm", "cvxpy") and isinstance(opts.diagnose, bool)
        assert opts.solvers is None or len(opts.solvers) > 0


@settings(max_examples=40, **FAST)
@given(M=mostly(st.integers(1, 5), hostile_scalar()),
       ell=mostly(st.integers(0, 1), st.one_of(st.integers(0, 9), hostile_scalar())),
       interpolate=mostly(st.just(False), hostile_flag()),
       previous=mostly(st.sampled_from([None, True, False]), hostile_flag()),
       deadline=mostly(st.one_of(st.none(), st.floats(0.01, 10)), hostile_scalar()),
       injector=mostly(st.sampled_from([None, lambda k: None]),
                       st.sampled_from(["infeasible", 5])),
       extra=st.fixed_dictionaries({}, optional={
           "backend": mostly(st.just("cvxpy"), st.one_of(hostile_scalar(),
                                                         st.just(np.zeros((2, 2))))),
           "solvers": mostly(st.just(["CLARABEL"]), st.one_of(
               hostile_scalar(), st.sampled_from(["CLARABEL", [5], []]))),
           "solver_opts": mostly(st.just({"CLARABEL": {}}), st.one_of(
               hostile_scalar(), st.just({"CLARABEL": 5}))),
           "multirate": hostile_flag(),
           "u_max": mostly(st.just(1.0), hostile_scalar())}))
def test_multirate_construction(M, ell, interpolate, previous, deadline, injector, extra):
    CASES["MultirateMPC()"] += 1
    extra = {"backend": "cvxpy", **extra}
    m = outcome(lambda: MultirateMPC(PLANT, np.eye(2), [[0.1]], M=M, ell=ell,
                                     interpolate=interpolate, previous_gain_lmis=previous,
                                     deadline=deadline, fault_injector=injector, **extra),
                ("M", "ell", "interpolate", "previous_gain_lmis", "deadline",
                 "deadline (seconds)", "fault_injector", "backend", "solvers", "solver_opts",
                 "multirate", "u_max"))
    if m is None:
        return
    assert _int(M, 1) and _int(ell, 0, int(M)) and isinstance(interpolate, (bool, np.bool_))
    assert previous is None or isinstance(previous, (bool, np.bool_))
    assert deadline is None or _pos(deadline)
    assert injector is None or callable(injector)
    assert "multirate" not in extra and m.M == int(M) and m.ell == int(ell)
    _check_mpc(m.base, extra)


@settings(max_examples=80, **FAST)
@given(sys=st.sampled_from(["plant"] * 5 + ["sys", "no_u", "string"]),
       Q1=mostly(st.just(np.eye(2)), hostile_matrix(2, 2)),
       R=mostly(st.just([[0.1]]), hostile_matrix(1, 1)),
       u_max=mostly(st.sampled_from([None, 1.0]), hostile_scalar()),
       du_max=mostly(st.sampled_from([None, 0.2]), hostile_scalar()),
       y_max=mostly(st.sampled_from([None, [3.0]]), hostile_scalar()),
       C_y=mostly(st.just([[1.0, 0.0]]), hostile_matrix(1, 2)),
       upw=mostly(st.none(), hostile_matrix(1, 1)))
def test_input_rate_augmentation(sys, Q1, R, u_max, du_max, y_max, C_y, upw):
    CASES["input_rate_augmentation"] += 1
    s = {"plant": PLANT, "sys": SYS, "no_u": lc.PolytopicSystem(A=list(SYS.A), dt=1.0),
         "string": "PLANT"}[sys]
    out = outcome(lambda: input_rate_augmentation(s, Q1, R, u_max=u_max, du_max=du_max,
                                                  y_max=y_max, C_y=C_y, u_prev_weight=upw),
                  ("sys", "Q1", "R", "u_max", "du_max", "y_max", "C_y", "u_prev_weight"))
    if out is None:
        return
    aug, kw = out
    assert sys in ("plant", "sys") and aug.nx == 3 and aug.nu == 1
    assert _finite(*aug.A, *aug.B2, kw["Q1"], kw["R"])
    for key in ("u_max", "y_max"):
        assert kw[key] is None or (_finite(kw[key]) and np.all(kw[key] > 0))


PW_SYS = PiecewisePolytopicSystem(PART, GOOD_CORNERS, C=np.array([[1.0, 0.0]]), dt=1.0)


@settings(max_examples=40, **FAST)
@given(pw=st.sampled_from(["ok"] * 6 + ["plant", "none"]),
       Q1=mostly(st.just(np.eye(2)), hostile_matrix(2, 2, 0.0, 2.0)),
       R=mostly(st.just([[0.1]]), hostile_matrix(1, 1, 0.01, 1.0)),
       u_max=mostly(st.sampled_from([1.0, [1.0]]), st.one_of(hostile_scalar(),
                                                            hostile_matrix(1, 1))),
       y_max=mostly(st.sampled_from([None, 2.0]), hostile_scalar()),
       C_y=mostly(st.none(), hostile_matrix(1, 2)),
       deadline=mostly(st.one_of(st.none(), st.floats(0.01, 5)), hostile_scalar()),
       opts=st.fixed_dictionaries({}, optional={
           "x_tol": mostly(st.just(1e-9), hostile_scalar()),
           "margin": mostly(st.just(1e-9), hostile_scalar()),
           "solvers": mostly(st.just(["CLARABEL"]), st.one_of(
               hostile_scalar(), st.sampled_from(["CLARABEL", [5], [], ["NOPE"]]))),
           "solver_opts": mostly(st.just({"CLARABEL": {}}), st.one_of(
               hostile_scalar(), st.just({"CLARABEL": 5})))}))
def test_piecewise_mpc_construction(pw, Q1, R, u_max, y_max, C_y, deadline, opts):
    CASES["PiecewiseMPC()"] += 1
    s = {"ok": PW_SYS, "plant": PLANT, "none": None}[pw]
    m = outcome(lambda: PiecewiseMPC(s, Q1, R, u_max, y_max=y_max, C_y=C_y, deadline=deadline,
                                     **opts),
                ("pw_sys", "Q1", "R", "u_max", "y_max", "C_y", "deadline", "x_tol", "margin",
                 "solvers", "solver_opts"))
    if m is None:
        return
    assert pw == "ok" and _mat(Q1, (2, 2)) is not None and _mat(R, (1, 1)) is not None
    assert deadline is None or _pos(deadline)
    assert all(_pos(opts[k]) for k in ("x_tol", "margin") if k in opts)
    assert _finite(m.u_max) and np.all(m.u_max > 0)
    assert m.y_max is None or (_finite(m.y_max) and np.all(m.y_max > 0))


# ------------------------------------------------------------------ interpolation (Chapter 4)
@pytest.fixture(scope="module")
def ip_design():
    return interpolation_design(SYS, [K_A, K_OK], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=2.0,
                                nested=True)


def hostile_gains():
    return st.one_of(
        st.just([K_A, K_OK]), st.just([K_A, K_OK]), st.just([K_A, K_OK]),
        st.sampled_from([[], [K_A, np.eye(2)], [K_A, K_OK * np.nan], [K_A, "x"], [K_A * 1j],
                         [[[0.1, 0.2], [0.3]]], [np.array([[5.0, 5.0]])], np.stack([K_OK] * 2),
                         K_OK, 5, "gains", None, iter([K_OK]), [K_OK, None], [[True, False]]]),
        st.sampled_from([[K_OK], [K_A, K_A, K_OK], (K_A, K_OK)]),
        # invalid data only (a valid gain without a certified ℓ2 gain costs ~12 s to refuse)
        st.lists(hostile_matrix(1, 2).filter(lambda v: _mat(v, (1, 2)) is None), min_size=1,
                 max_size=2))


@settings(max_examples=12, **FAST)
@given(gains=hostile_gains(), lam=mostly(st.just(2.0), st.one_of(hostile_scalar(),
                                                                  st.just(0.5))),
       X=mostly(st.just(UNSTABLE_X), hostile_box(2, [UNSTABLE_X])),
       U=mostly(st.just(UNSTABLE_U), hostile_box(1, [UNSTABLE_U])),
       W=mostly(st.just(UNSTABLE_W), hostile_box(1, [UNSTABLE_W])))
def test_interpolating_controller_from_data(gains, lam, X, U, W):
    CASES["InterpolatingController(sys, gains, ...)"] += 1
    ic = outcome(lambda: InterpolatingController(SYS, gains, X=X, U=U, W=W, lam=lam),
                 ("gains", "gains[0]", "gains[1]", "lam", "X", "U", "W", "X.A", "X.b", "U.A",
                  "U.b", "W.A", "W.b"))
    if ic is None:
        return
    assert _pos(lam) and float(lam) >= 1
    top = ic.design.top
    assert np.isfinite(top.gamma) and top.S_hat.contains(np.zeros(top.ext.sigma.nx))
    assert _finite(*ic.design.gains) and len(ic.design.gains) == len(gains)


@settings(max_examples=60, **FAST)
@given(mode=hostile_option(["type1", "type2", "type3"]), outside=hostile_option(["raise",
                                                                                  "type2"]),
       design=st.sampled_from(["design", "design", "string", "system", "none"]),
       storage=hostile_option(["remark41", "lemma44"]))
def test_interpolating_controller_options(ip_design, mode, outside, design, storage):
    CASES["InterpolatingController(design=...)"] += 1
    d = {"design": ip_design, "string": "design", "system": SYS, "none": None}[design]
    ic = outcome(lambda: InterpolatingController(design=d, mode=mode, outside=outside,
                                                 storage=storage),
                 ("mode", "outside", "design", "sys", "storage"))
    if ic is None:
        return
    assert design == "design" and mode in ("type1", "type2", "type3")
    assert outside in ("raise", "type2") and storage in ("remark41", "lemma44")
    x = ic.reset([0.0, 0.0])
    assert _finite(x) and ic.design is ip_design


# ------------------------------------------------------------------ formation (Chapter 2)
VEH = dict(a11=-130.0, a12=-3.0, a21=-1.5, a22=-145.0, b1=60.0, b2=80.0)
PHYS = dict(m=1500.0, lf=1.2, lr=1.4, cf=5e4, cr=5e4, J=2500.0)
V = VehicleParameters(**VEH)
PATH_POINTS = [[0, 10, 20, 30, 40, 50], [0, 1, 0, -1, 0, 1]]
PATH = ReferencePath(PATH_POINTS, quad_pieces=20)
TARGETS = np.array([[0.0, 0.0], [-10.0, 5.0], [-10.0, -5.0]])
POT = FormationPotential(TARGETS)


@settings(max_examples=120, **FAST)
@given(field=st.sampled_from(sorted(VEH)), value=st.one_of(st.floats(-200, 200),
                                                           hostile_scalar()),
       pfield=st.sampled_from(sorted(PHYS)), pvalue=st.one_of(st.floats(0.1, 1e5),
                                                              hostile_scalar()))
def test_vehicle_parameters(field, value, pfield, pvalue):
    CASES["VehicleParameters"] += 1
    v = outcome(lambda: VehicleParameters(**{**VEH, field: value}), (f"vehicle parameter {field}",
                                                                      field))
    if v is not None:
        assert _real(value) and isinstance(getattr(v, field), float)
        assert _finite(v.A, v.B, *v.affine("A3"))
    p = outcome(lambda: VehicleParameters.from_physical(**{**PHYS, pfield: pvalue}),
                (f"physical parameter {pfield}", pfield, "physical parameters"))
    if p is not None:
        assert _pos(pvalue) and _finite(*(getattr(p, k) for k in VEH))
    outcome(lambda: V.affine(value), ("matrix", "name"))


@settings(max_examples=80, **FAST)
@given(points=st.one_of(st.just(PATH_POINTS), st.just(np.array(PATH_POINTS).T.tolist()),
                        hostile_matrix(2, 4, -5, 5), st.just([[0, 0, 0, 0], [0, 0, 0, 0]]),
                        st.just([[0, 1e308, -1e308, 1e308], [0, 1, 2, 3]]),
                        st.just([[0, 1, 2], [0, 1, 2]])),
       quad=st.one_of(st.integers(1, 30), hostile_scalar(), st.just(10 ** 9)),
       s=st.one_of(st.floats(-10, 80), hostile_scalar()), n=st.one_of(st.integers(2, 50),
                                                                       hostile_scalar()))
def test_reference_path(points, quad, s, n):
    CASES["ReferencePath"] += 1
    p = outcome(lambda: ReferencePath(points, quad_pieces=quad), ("path points", "quad_pieces"))
    if p is not None:
        assert _int(quad, 1) and np.isfinite(p.length) and p.length > 0
        assert _finite(p.evaluate(0.0).p)
    pt = outcome(lambda: PATH.evaluate(s), ("s",))
    if pt is not None:
        assert _plain(s) is not None and _finite(pt.p, pt.phi, pt.c, pt.dc)
    c = outcome(lambda: PATH.curvature(s), ("s",))
    if c is not None:
        assert _real(s) and _finite(*c)
    b = outcome(lambda: PATH.curvature_bound(n), ("n",))
    if b is not None:
        assert _int(n, 2) and np.isfinite(b)


@settings(max_examples=100, **FAST)
@given(vs=st.one_of(st.floats(0, 30), hostile_scalar()), s0=st.one_of(st.floats(0, 10),
                                                                        hostile_scalar()),
       targets=st.one_of(st.just(TARGETS), hostile_matrix(3, 2, -20, 20),
                         st.just([[0.0, 0.0], [0.0, 0.0]])),
       pname=st.sampled_from(["d", "kV", "M", "m"]), pval=st.one_of(st.floats(0.1, 20),
                                                                    hostile_scalar()),
       g=st.one_of(st.floats(-2, 2), hostile_scalar()))
def test_frame_potential_perturbation(vs, s0, targets, pname, pval, g):
    CASES["FrameMotion/FormationPotential/OutputPerturbation"] += 1
    fm = outcome(lambda: FrameMotion(vs=vs, s0=s0), ("vs", "s0"))
    if fm is not None:
        assert _real(vs) and _real(s0) and _finite(fm.s(0.0), fm.s_dot(1.0))
    fp = outcome(lambda: FormationPotential(targets, **{pname: pval}),
                 ("targets", f"potential parameter {pname}", pname))
    if fp is not None:
        assert _mat(targets, (None, 2)) is not None and _pos(pval)
        assert np.isfinite(fp.value(fp.targets + 1.0))
    op = outcome(lambda: OutputPerturbation(g1=g, g2=0.5), ("g1", "g2"))
    if op is not None:
        assert _real(g) and np.isfinite(op.gain)


@settings(max_examples=100, **FAST)
@given(which=st.sampled_from(["params", "path", "motion", "potential", "W", "k", "K",
                              "none"]),
       value=st.one_of(hostile_scalar(), hostile_matrix(2, 2, 0.5, 2.0),
                       st.sampled_from([np.eye(2), -np.eye(2), [0.1, 0.2], [[0, 1], [0, 2]]])))
def test_formation_setup(which, value):
    CASES["FormationSetup"] += 1
    kw = dict(params=V, path=PATH, motion=FrameMotion(), potential=POT, W=np.eye(2))
    if which != "none":
        kw[which] = value
    s = outcome(lambda: FormationSetup(**kw), (which, "k", "W", "K"))
    if s is None:
        return
    assert which in ("W", "k", "K", "none")
    assert _finite(s.W, s.Kmat) and np.linalg.eigvalsh(s.W)[0] > 0 and _pos(s.k)
    if which == "k":
        assert _pos(value)


@settings(max_examples=60, **FAST)
@given(v_min=st.one_of(st.floats(0.5, 5), hostile_scalar()),
       v_max=st.one_of(st.floats(10, 30), hostile_scalar()),
       embedding=hostile_option(["box", "polytope"]),
       n_tangents=st.one_of(st.integers(2, 8), hostile_scalar(), st.just(10 ** 9)),
       W=st.one_of(st.just(np.eye(2)), hostile_matrix(2, 2, 0.5, 2.0)),
       n=st.one_of(st.integers(1, 100), hostile_scalar(), st.just(10 ** 9)),
       vertices=st.one_of(st.none(), hostile_matrix(3, 2, 0.0, 1.0)),
       v=st.one_of(st.floats(0.5, 30), hostile_scalar(), st.just([1.0, 1e-160])))
# 1/v_min² = inf for v_min = 8e-298: a box vertex at inf (now refused, naming v_min)
@example(v_min=8.032840771935095e-298, v_max=10.0, embedding="box", n_tangents=2,
         W=np.eye(2), n=1, vertices=None, v=None)
@example(v_min=8.032840771935095e-298, v_max=10.0, embedding="polytope", n_tangents=2,
         W=np.eye(2), n=1, vertices=None, v=None)
# lambda_star over no vertex: a raw numpy ValueError (now a DimensionError naming vertices)
@example(v_min=1.0, v_max=10.0, embedding="box", n_tangents=2, W=np.eye(2), n=1,
         vertices=np.ones((0, 2)), v=None)
def test_rho_embedding_lambda_star_error_matrix(v_min, v_max, embedding, n_tangents, W, n,
                                                vertices, v):
    CASES["rho_embedding/lambda_star/error_matrix"] += 1
    e = outcome(lambda: rho_embedding(v_min, v_max, embedding, n_tangents),
                ("v_min", "v_max", "embedding", "n_tangents"))
    if e is not None:
        assert _pos(v_min) and _pos(v_max) and float(v_min) < float(v_max)
        assert embedding in ("box", "polytope") and _finite(e) and e.shape[1] == 2
    ls = outcome(lambda: lambda_star(W, V, v_min=1.0, v_max=25.0, n=n, vertices=vertices),
                 ("W", "n", "vertices", "params"))
    if ls is not None:
        assert _mat(W, (2, 2)) is not None and np.isfinite(ls) and _int(n, 1)
    m = outcome(lambda: error_matrix(V, v), ("v",))
    if m is not None:
        assert _plain(v) is not None and np.all(_plain(v) > 0) and _finite(m)


@settings(max_examples=15, **FAST)
@given(params=st.sampled_from(["veh"] * 5 + ["string"]),
       v_min=mostly(st.floats(0.5, 5.0), hostile_scalar()),
       K=mostly(st.sampled_from([None, [0.0, -5.0]]), hostile_matrix(2, 2)),
       normalize=mostly(st.sampled_from(["min_cond", "min_trace"]),
                        hostile_option(["min_cond", "min_trace"])),
       scale=mostly(st.floats(0.1, 10.0), hostile_scalar()))
def test_error_certificate(params, v_min, K, normalize, scale):
    CASES["error_certificate"] += 1
    p = V if params == "veh" else "V"
    c = outcome(lambda: error_certificate(p, v_min=v_min, K=K, normalize=normalize,
                                          scale=scale),
                ("params", "v_min", "K", "normalize", "scale"))
    if c is None:
        return
    assert params == "veh" and _pos(v_min) and _pos(scale)
    assert normalize in ("min_cond", "min_trace")
    assert _finite(c.W) and c.lambda_min > 0 and c.lambda_star > 0


@settings(max_examples=80, **FAST)
@given(k=st.one_of(st.floats(0.1, 5), hostile_scalar()), ls=st.one_of(st.floats(0.1, 5),
                                                                       hostile_scalar()),
       vm=st.one_of(st.floats(1, 30), hostile_scalar(), st.just([]), st.just([1.0, np.nan])),
       lw=st.one_of(st.floats(1, 30), hostile_scalar()))
# α/γ = 1e-320/4048 underflowed to a "bound" γ∆ < 0 (now refused, naming lambda_star)
@example(k=1.0, ls=1e-320, vm=4048.0, lw=1.0)
def test_robustness_bound(k, ls, vm, lw):
    CASES["robustness_bound"] += 1
    r = outcome(lambda: robustness_bound(k, ls, vm, lw),
                ("k", "lambda_star", "v_max", "lambda_max_W"))
    if r is not None:
        assert _pos(k) and _pos(ls) and _plain(vm) is not None and _plain(lw) is not None
        assert _finite(r.alpha, r.gamma, r.gamma_delta_max) and r.gamma_delta_max > 0


SETUP = FormationSetup(params=V, path=PATH, motion=FrameMotion(), potential=POT, W=np.eye(2))
X0 = np.zeros((3, 6))
X0[:, 0], X0[:, 1], X0[:, 3] = TARGETS[:, 0] + 5.0, TARGETS[:, 1], 13.0


@settings(max_examples=60, **FAST)
@given(key=st.sampled_from(["x0", "t_end", "z3c0", "t_eval", "n_eval", "rtol", "atol",
                            "method", "v_floor", "v_ceiling", "max_step", "perturbation",
                            "max_rhs_evals", "setup", "none"]),
       value=st.one_of(hostile_scalar(), hostile_matrix(3, 2, -1, 1),
                       st.sampled_from([[0.0, 0.01, 0.02], [0.02, 0.0], [], "RK23", "bogus",
                                        X0 * np.nan, np.zeros((3, 6)),
                                        OutputPerturbation(0.1, 0.1)])))
def test_simulate_formation(key, value):
    # a valid but absurd estimator state (|z3c| of 1e3 and more) makes the loop stiff: it
    # runs into the evaluation budget after seconds (test_simulation_budget), too slow here
    z = _plain(value) if key == "z3c0" else None
    assume(z is None or z.size == 0 or np.abs(z).max() <= 10)
    CASES["simulate_formation"] += 1
    kw = dict(x0=X0, t_end=0.02, n_eval=3)
    setup = SETUP
    if key == "setup":
        setup = value
    elif key == "t_end" and _real(value) and float(value) > 0.05:
        return                                   # a valid (long) horizon: nothing to refuse
    elif key != "none":
        kw[key] = value
    run = outcome(lambda: simulate_formation(setup, **kw),
                  (key, "initial speed v(0)", "x0", "z3c0"))
    if run is None:
        return
    assert run.status in ("ok", "speed_floor", "speed_ceiling", "failed")
    assert _finite(run.x, run.z3c, run.t)


@pytest.mark.timeout(60)
def test_simulation_budget():
    """A diverging, stiff loop stops at its evaluation budget with NotConvergedError (before,
    the step size collapsed and the call never returned)."""
    z = np.array([[3.9e16, -2.3e16], [1e-99, 3.8e174], [-2.3e16, 9e15]])
    with pytest.raises(NotConvergedError, match="max_rhs_evals"):
        simulate_formation(SETUP, X0, 0.02, z3c0=z, n_eval=3, max_rhs_evals=2000)
    with pytest.raises(lc.ArgumentError, match="t_end"):
        simulate_formation(SETUP, X0, 1e308)
    with pytest.raises(lc.ArgumentError, match="max_step"):
        simulate_formation(SETUP, X0, 1.0, max_step=1e-300)


# ------------------------------------------------------------------ the LMI engine's blocks
def hostile_blocks():
    ok = [[np.eye(2)], [np.ones((1, 2)), np.array([[3.0]])]]
    return st.one_of(
        st.just(ok), st.just(ok), st.just([[np.eye(2)]]),
        st.sampled_from([[], "ab", 5, None, [np.eye(2)], [[np.eye(2)], [np.ones((1, 2))]],
                         [[np.eye(2)], [np.ones((2, 2)), np.array([[3.0]])]],
                         [["ab"]], [[np.eye(2) * 1j]], [[np.eye(2) * np.nan]],
                         [[np.ones((2, 2, 2))]], [[[[True, False], [False, True]]]]]),
        st.lists(st.lists(hostile_matrix(1, 1), min_size=2, max_size=2), min_size=2,
                 max_size=2))


@settings(max_examples=120, **FAST)
@given(blocks=hostile_blocks(), M=st.one_of(matrix(2, 2), hostile_matrix(2, 2),
                                             st.just(np.diag([2.0, 1.0]))),
       M1=st.one_of(st.just("diag"), hostile_matrix(2, 2)),
       n=st.one_of(st.integers(1, 50), hostile_scalar()),
       strict=st.sampled_from([(), ("a",), "a", 5, [1]]))
# E_00 = −2e6 passed as round-off of 0 against the global scale 2e18 (now refused: per row)
@example(blocks=[[np.eye(2)]], M=np.diag([2.0, 1.0]),
         M1=np.diag([-1999999.0, 2.000001e18]), n=None, strict=())
# an oracle fault: 0.5·(a + aᵀ) overflowed at 9e307 (proven_pd's "definite" was right)
@example(blocks=[[np.eye(2)]], M=np.diag([8.98846567431158e+307, 1.0]), M1="diag", n=None,
         strict=())
def test_lmi_building_blocks(blocks, M, M1, n, strict):
    """sym_block(_np), lmi_margin, proven_pd, certify, cert_margin, affine_minimum."""
    import cvxpy as cp

    from lpvctrl.lmi import (
        affine_minimum,
        cert_margin,
        certify,
        lmi_margin,
        proven_pd,
        sym_block,
        sym_block_np,
    )

    CASES["lmi.core building blocks"] += 1
    S = outcome(lambda: sym_block_np(blocks), ("blocks", "blocks[0]", "blocks[1]",
                                              "blocks[0][0]", "blocks[1][0]", "blocks[1][1]",
                                              "block (1, 0)", "block (1, 1)"))
    if S is not None:
        assert _finite(S) and np.array_equal(S, S.T)          # symmetric by construction
        e = outcome(lambda: sym_block(blocks), ("blocks",))
        assert e is not None and e.shape == S.shape and isinstance(e, cp.Expression)
    lm = outcome(lambda: lmi_margin(M), ("M",))
    pd = outcome(lambda: proven_pd(M), ("M",))
    a = _mat(M, (2, 2))
    if pd:                                                    # a proof: λmin > 0 really
        # halves first: a + aᵀ overflows for entries near the float maximum (9e307)
        assert a is not None and np.linalg.eigvalsh(0.5 * a + 0.5 * a.T)[0] > 0
        assert lm is not None and lm > 0
    if lm is not None:
        assert not np.isnan(lm)
    c = outcome(lambda: certify({"a": M}, strict=strict), ("matrices", "strict", "M",
                                                           "matrices['a']"))
    if c is not None:
        assert c.ok == bool(pd) and isinstance(strict, (tuple, list))
    tau = outcome(lambda: cert_margin(n), ("n",))
    if tau is not None:  # τ(n) = CERT_FLOOR + 16 n (n+1) u
        assert _int(n, 1) and tau == pytest.approx(1e-12 + 16 * int(n) * (int(n) + 1) * 2**-53)
    M1v = (np.asarray(M, float) + np.diag([1.0, 0.0]) if isinstance(M1, str) and
           _mat(M, (2, 2)) is not None else M1)
    t = outcome(lambda: affine_minimum(M, M1v), ("M0", "M1"))
    if t is not None and np.isfinite(t):                      # the bound it reports holds
        A0 = 0.5 * a + 0.5 * a.T
        E = 0.5 * (np.asarray(M1v, float) + np.asarray(M1v, float).T) - A0
        top = (t + 1e-6 * max(1.0, abs(t)))
        assert np.linalg.eigvalsh(A0 + top * E)[0] >= -1e-9 * max(1.0, np.abs(A0).max())


@settings(max_examples=40, **FAST)
@given(build=st.sampled_from(["ok", "ok", "not callable", "returns list", "names differ",
                              "nan", "string", "not affine"]),
       floor=mostly(st.just(0.0), hostile_scalar()),
       problem=st.sampled_from(["ok", "ok", "string", None]),
       check=st.sampled_from(["ok", "ok", "none", "not callable"]),
       solvers=mostly(st.none(), st.sampled_from(["CLARABEL", [], ["NOPE"], 5, [5]])),
       opts=mostly(st.none(), st.sampled_from([5, {"CLARABEL": 5}, "x"])))
def test_exact_bound_and_solve_verified(build, floor, problem, check, solvers, opts):
    import cvxpy as cp

    from lpvctrl.lmi import Certificate, certify, exact_bound, solve_verified

    CASES["lmi.exact_bound/solve_verified"] += 1
    M0 = np.diag([1.0, -2.0])
    builds = {
        "ok": lambda t: {"A": M0 + t * np.diag([0.0, 1.0]), "P": np.eye(2)},
        "not callable": 5, "returns list": lambda t: [M0], "names differ":
            lambda t: {f"A{t}": M0}, "nan": lambda t: {"A": M0 * np.nan},
        "string": lambda t: {"A": "M"}, "not affine": lambda t: {"A": M0 + t * np.ones((2, 2))},
    }
    b = outcome(lambda: exact_bound(builds[build], floor=floor), ("build", "floor",
                                                                  "build(0)", "build(1)",
                                                                  "build(0)['A']", "M1"))
    if b is not None:
        assert build == "ok" and _real(floor)
        assert b.value >= 2.0 and b.certificate.ok                # M0 + t E ≻ 0 iff t > 2
    x = cp.Variable()
    prob = {"ok": cp.Problem(cp.Minimize(x), [x >= 1]), "string": "P", None: None}[problem]
    chk = {"ok": lambda: certify({"x": np.array([[float(x.value)]])}), "none": lambda: None,
           "not callable": 3}[check]
    rep = outcome(lambda: solve_verified(prob, chk, solvers=solvers, solver_opts=opts),
                  ("problem", "check", "solvers", "solver_opts"))
    if rep is not None:
        assert problem == "ok" and check == "ok"
        assert isinstance(rep.certificate, Certificate) and rep.certificate.ok
        assert abs(float(x.value) - 1.0) < 1e-6


@settings(max_examples=40, **FAST)
@given(sys=st.sampled_from(["sys", "sys", "string", "no_w", None]),
       K=mostly(st.just(K_OK), hostile_matrix(1, 2)),
       P=mostly(st.just("design"), st.one_of(hostile_matrix(2, 2), st.just(np.zeros((2, 2))),
                                             st.just([[1.0, 2.0], [0.0, 1.0]]))),
       gamma=mostly(st.just("design"), hostile_scalar()))
def test_auto_scaling_and_original_certificate(hinf_design, sys, K, P, gamma):
    from lpvctrl.lmi import auto_scaling, original_certificate

    CASES["lmi.auto_scaling/original_certificate"] += 1
    s = {"sys": SYS, "string": "SYS", "no_w": PLANT, None: None}[sys]
    sc = outcome(lambda: auto_scaling(s), ("sys",))
    if sc is not None:
        assert all(np.isfinite(v) and v > 0 for v in (sc.sw, sc.su, sc.sz))
    Kv, Pv = (hinf_design.K, hinf_design.P) if isinstance(P, str) else (K, P)
    g = hinf_design.gamma if isinstance(gamma, str) else gamma
    c = outcome(lambda: original_certificate(s, Kv, Pv, g), ("sys", "K", "P", "gamma"))
    if c is not None:
        assert sys == "sys" and _pos(g)
        if c.ok:   # a proof of the bounded-real lemma: K stabilizes every vertex
            for v in SYS.vertices():
                assert max(abs(np.linalg.eigvals(v.A + v.B2 @ np.asarray(Kv, float)))) < 1


# ------------------------------------------------------------------ sets: LP, polytopes, plots
@settings(max_examples=80, **FAST)
@given(A=mostly(st.just(np.vstack([np.eye(2), -np.eye(2)])), hostile_matrix(4, 2)),
       b=mostly(st.just(np.ones(4)), hostile_matrix(4, 1)),
       c=mostly(st.just([1.0, 2.0]), hostile_matrix(1, 2)),
       lb=mostly(st.none(), st.sampled_from([[0.0, 0.0], [np.nan, 0.0], "ab", [1.0], [-np.inf,
                                                                                    0.0]])),
       ub=mostly(st.none(), st.sampled_from([[0.5, 0.5], [True, 1.0], [2.0] * 3])))
# found by a local run: max −1e308·(x1 + x2) has the value 4e308 at x = (−6, 2) (inf), where
# the float products of the reference gave inf − inf = NaN
@example(A=np.reshape([-0.5, -1.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0], (4, 2)), b=np.ones(4),
         c=np.full((1, 2), -1e308), lb=None, ub=None)
@example(A=np.ones((0, 2)), b=np.ones((0, 0)), c=[1.0, 2.0], lb=None, ub=[0.5, 0.5])
def test_linear_programs(A, b, c, lb, ub):
    from lpvctrl.sets import LinearProgram, linprog_max

    CASES["sets.LinearProgram/linprog_max"] += 1
    names = ("A", "b", "c", "lb", "ub", "cost c", "rows A")
    r1 = outcome(lambda: LinearProgram(A, b, lb, ub).maximize(c), names)
    r2 = outcome(lambda: linprog_max(c, A, b, lb, ub), names)
    Am, bm, cm = _mat(A, (None, None)), _plain(b), _plain(c)
    for r in (r1, r2):
        if r is None:
            continue
        assert Am is not None and bm is not None and cm is not None
        assert r.status in ("optimal", "unbounded", "infeasible") and not np.isnan(r.value)
        if r.status == "optimal":                  # a feasible maximizer, its value c·x
            # feasibility row by row in units of each row's norm (a row of 1e300 entries
            # with b = −1 is the half-plane aᵀx ≤ −1e-300·‖a‖: x = 0 is feasible to rounding)
            nrm = np.linalg.norm(Am, axis=1)
            nrm[nrm == 0] = 1.0
            An, bn = Am / nrm[:, None], bm.ravel() / nrm
            # (no rows at all: a box-only LP, found by a local run)
            scale = 1e-7 * (1 + np.abs(An).max(initial=0.0) * np.abs(r.x).max()
                            + np.abs(bn).max(initial=0.0))
            assert np.all(An @ r.x <= bn + scale)
            # the reference c·x in extended precision (80-bit: no overflow at 1e308·x), the
            # value ±inf exactly when that exceeds the float range (a cost of −1e308 at
            # x = (−6, 2): 4e308, where the float products give inf − inf = NaN)
            with np.errstate(over="ignore", invalid="ignore"):
                ref = float(cm.ravel() @ r.x)
            if not np.isfinite(ref):
                ref = np.dot(cm.ravel().astype(np.longdouble), r.x.astype(np.longdouble))
            if abs(ref) > np.finfo(float).max:
                assert r.value == (np.inf if ref > 0 else -np.inf)
            else:
                assert r.value == pytest.approx(float(ref), rel=1e-12, abs=1e-300)
    # the two solvers agree on data of ordinary scale (at 1e300 or a cost of 1e-167 the
    # scipy reference's tolerances break down: it then reports infeasible/optimal wrongly)
    ordinary = all(a is not None and a.size and np.all((a == 0) | ((np.abs(a) > 1e-6) &
                                                                  (np.abs(a) < 1e6)))
                   for a in (Am, bm, cm))
    if ordinary and cm.size and np.abs(cm).max() > 0:
        assert (r1 is None) == (r2 is None) and (r1 is None or r1.status == r2.status)
        if r1 is not None and r1.status == "optimal":
            assert abs(r1.value - r2.value) <= 1e-7 * max(1.0, abs(r2.value))


POLY_OPS = ["ctor", "box", "from_bounds", "from_vertices", "contains", "violation", "support",
            "supports", "scale", "intersect", "preimage", "affine_map", "reduce", "issubset",
            "projection", "area", "chebyshev"]


@settings(max_examples=80, **FAST)
@given(op=st.sampled_from(POLY_OPS), a=hostile_matrix(4, 2), v=hostile_matrix(2, 1),
       s=st.one_of(st.floats(0.1, 3.0), hostile_scalar()),
       other=st.sampled_from(["box", "box3", "string", None]))
def test_polytope_entry_points(op, a, v, s, other):
    CASES["sets.Polytope"] += 1
    B = lc.Polytope.box([-1.0, -1.0], [1.0, 1.0])
    o = {"box": lc.Polytope.box([-0.5, -2.0], [2.0, 0.5]), "box3": lc.Polytope.box(
        [-1.0] * 3, [1.0] * 3), "string": "B", None: None}[other]
    names = ("Polytope.A", "Polytope.b", "A", "b", "lb", "ub", "bounds", "V", "x", "d", "D",
             "lam", "other", "M", "t", "tol", "dims", "matrix", "n")
    calls = {
        "ctor": lambda: lc.Polytope(a, v if _mat(v, (2, 1)) is None else [1.0] * 4),
        "box": lambda: lc.Polytope.box(v, s), "from_bounds": lambda: lc.Polytope.from_bounds(v),
        "from_vertices": lambda: lc.Polytope.from_vertices(a),
        "contains": lambda: B.contains(v), "violation": lambda: B.violation(v),
        "support": lambda: B.support(v), "supports": lambda: B.supports(a),
        "scale": lambda: B.scale(s), "intersect": lambda: B.intersect(o),
        "preimage": lambda: B.preimage(a[:2] if isinstance(a, np.ndarray) else a, v),
        "affine_map": lambda: B.affine_map(a[:2] if isinstance(a, np.ndarray) else a, v),
        "reduce": lambda: B.reduce(s), "issubset": lambda: B.issubset(o),
        "projection": lambda: B.projection(matrix=a[:2] if isinstance(a, np.ndarray) else a),
        "area": lambda: lc.Polytope.from_vertices(a).area(),
        "chebyshev": lambda: lc.Polytope(a, [1.0] * 4).chebyshev_ball(),
    }
    out = outcome(calls[op], names)
    if out is None:
        return
    if isinstance(out, lc.Polytope):
        assert _finite(out.A, out.b)
        if not out.is_empty():
            c, r = out.chebyshev_ball()
            assert c is None or (out.contains(c) and np.isfinite(r))
    elif isinstance(out, (float, np.floating)):
        assert not np.isnan(out)
    elif isinstance(out, np.ndarray):
        assert not np.any(np.isnan(out))
    if op == "scale":                                   # λ·B: the support scales by λ
        if float(s) < 1 / ZERO_ROW_FLOOR:
            assert abs(out.support([1.0, 0.0]) - float(s)) <= 1e-9 * max(1.0, float(s))
        else:   # facets beyond 1e15 follow the documented zero-row rule: dropped
            assert out.n_constraints == 0 and out.support([1.0, 0.0]) == np.inf
    if op == "intersect":
        assert out.issubset(B) and out.issubset(o)


@settings(max_examples=40, **FAST)
@given(ax=st.sampled_from(["ax", "ax", "ax", "string", None]),
       sets=st.sampled_from(["ok", "ok", "poly", "string", [5], "3d", []]),
       labels=mostly(st.none(), st.sampled_from(["ab", [5, None], ["a"], [None, None, None]])),
       colors=mostly(st.none(), st.sampled_from([["C0", "nocolor"], 5, ["C0", "C1", "C2"]])),
       bold=mostly(st.none(), st.sampled_from([["yes", False], [True], [True, False]])),
       alpha=mostly(st.just(0.3), hostile_scalar()),
       cmap=mostly(st.just("viridis"), st.sampled_from(["nope", 5, None, ""])),
       result=st.sampled_from(["history", "history", "no_history", "string"]))
@pytest.mark.timeout(120)
def test_plot_sets_and_iterations(plotting, ax, sets, labels, colors, bold, alpha, cmap,
                                  result):
    from lpvctrl.sets import plot_iterations, plot_sets

    CASES["sets.plot_sets/plot_iterations"] += 1
    axis = plotting["ax"] if ax == "ax" else ax
    B = lc.Polytope.box([-1.0, -1.0], [1.0, 1.0])
    S = {"ok": [B, B.scale(0.5)], "poly": B, "string": "S", "3d": [lc.Polytope.box(
        [-1.0] * 3, [1.0] * 3)]}.get(sets, sets) if isinstance(sets, str) else sets
    axis_ok = ax == "ax"
    r = outcome(lambda: plot_sets(axis, S, labels=labels, colors=colors, bold=bold,
                                  alpha=alpha), ("ax", "sets", "sets[0]", "labels", "labels[0]",
                                                 "colors", "colors[1]", "bold", "bold[0]",
                                                 "alpha"))
    if r is not None:                                 # (no sets: nothing to draw)
        assert axis_ok and (sets == "ok" or (isinstance(sets, list) and not sets)) and r is axis
    res = {"history": plotting["history"], "no_history": plotting["result"],
           "string": "R"}[result]
    r = outcome(lambda: plot_iterations(axis, res, cmap=cmap), ("ax", "result", "cmap"))
    if r is not None:
        assert axis_ok and result == "history" and cmap == "viridis"
    plotting["ax"].cla()


@pytest.fixture(scope="module")
def plotting():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    hist = lc.max_d_invariant_set(SYS, K_OK, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                  history=True)
    yield dict(ax=ax, history=hist, result=lc.max_d_invariant_set(SYS, K_OK, X=UNSTABLE_X,
                                                                    U=UNSTABLE_U, W=UNSTABLE_W))
    plt.close(fig)


# ------------------------------------------------------------------ closed-loop simulators
@pytest.fixture(scope="module")
def multirate():
    return MultirateMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0, M=2, ell=1)


def _plant_step(x, u):
    return 0.5 * (SYS.A[0] + SYS.A[1]) @ x + 0.5 * (SYS.B2[0] + SYS.B2[1]) @ u


@settings(max_examples=30, **FAST)
@given(controller=st.sampled_from(["mpc", "mpc", "string", None]),
       step=st.sampled_from(["ok", "ok", "ok", "nan", "short", "string", "not callable"]),
       x0=mostly(st.just([0.3, -0.2]), hostile_matrix(2, 1, -0.5, 0.5)),
       n=mostly(st.integers(0, 3), st.one_of(hostile_scalar(), st.just(10 ** 12))),
       record=mostly(st.sampled_from([None, lambda x: float(x[0])]),
                     st.sampled_from([5, lambda x: "a", lambda x: np.nan])))
def test_mpc_simulate(multirate, controller, step, x0, n, record):
    from lpvctrl.mpc import simulate

    CASES["mpc.simulate"] += 1
    ctrl = {"mpc": multirate, "string": "MPC", None: None}[controller]
    steps = {"ok": _plant_step, "nan": lambda x, u: x * np.nan, "short": lambda x, u: x[:1],
             "string": lambda x, u: "x", "not callable": 5}[step]
    r = outcome(lambda: simulate(ctrl, steps, x0, n, record),
                ("controller", "plant_step", "x0", "n_steps", "record", "record(x)",
                 "plant_step(x_0, u_0)", "plant_step(x_1, u_1)", "plant_step(x_2, u_2)"))
    if r is None:
        return
    assert controller == "mpc" and _int(n, 0) and r.x.shape == (int(n) + 1, 2)
    assert _finite(r.x, r.u, r.F)
    for k in range(int(n)):                       # the trajectory is the plant's, under u
        np.testing.assert_allclose(r.x[k + 1], _plant_step(r.x[k], r.u[k]), atol=1e-12)


@settings(max_examples=60, **FAST)
@given(controller=st.sampled_from(["gain", "gain", "ic", "unstable", "string"]),
       x0=mostly(st.just([0.5, -0.5]), hostile_matrix(2, 1)),
       deltas=mostly(st.just("ok"), st.one_of(hostile_matrix(3, 2, 0.0, 1.0),
                                              st.just([[0.5, 0.6]] * 3))),
       ws=mostly(st.just("ok"), st.one_of(hostile_matrix(3, 1, -0.3, 0.3),
                                          st.just(np.ones((2, 1))))),
       gamma=mostly(st.none(), hostile_scalar()),
       seed=st.integers(0, 5), N=mostly(st.just(3), st.one_of(hostile_scalar(),
                                                              st.just(10 ** 9))),
       vp=mostly(st.just(0.5), hostile_scalar()))
def test_interpolation_simulate(ip_design, controller, x0, deltas, ws, gamma, seed, N, vp):
    from lpvctrl.interpolation import random_admissible_signals, simulate

    CASES["interpolation.simulate/random_admissible_signals"] += 1
    rng = np.random.default_rng(seed)
    sig = outcome(lambda: random_admissible_signals(rng, N, 2, UNSTABLE_W, 1, vp),
                  ("rng", "N", "L", "nw", "W", "vertex_prob"))
    if sig is not None:
        d, w = sig
        assert _int(N, 0) and d.shape == (int(N), 2) and w.shape == (int(N), 1)
        assert np.allclose(d.sum(1), 1) and np.all(np.abs(w) <= float(UNSTABLE_W[0]) + 1e-12)
    dd, ww = random_admissible_signals(np.random.default_rng(seed), 3, 2, UNSTABLE_W, 1)
    D = dd if isinstance(deltas, str) else deltas
    Wv = ww if isinstance(ws, str) else ws
    ctrl = {"gain": K_OK, "ic": InterpolatingController(design=ip_design, mode="type2"),
            "unstable": np.array([[5.0, 5.0]]), "string": "K"}[controller]
    r = outcome(lambda: simulate(SYS, ctrl, x0, D, Wv, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
                                 gamma),
                ("sys", "controller", "x0", "deltas", "ws", "gamma", "K", "x", "x0 ", *(
                    f"deltas[{k}]" for k in range(3))))
    if r is None:
        return
    assert controller in ("gain", "ic", "unstable") and _finite(r.x, r.u)
    assert gamma is None or _real(gamma)
    if controller == "gain":                          # x+ = A(δ)x + B1(δ)w + B2(δ)Kx
        for k in range(len(r.u)):
            v = SYS.evaluate(r.delta[k])
            np.testing.assert_allclose(r.x[k + 1], v.A @ r.x[k] + v.B1 @ r.w[k] + v.B2 @ r.u[k],
                                       atol=1e-12)


# ------------------------------------------------------------------ interpolation design
@pytest.fixture(scope="module")
def ext():
    from lpvctrl.interpolation import extended_system

    return extended_system(SYS, [K_A, K_OK])


@settings(max_examples=60, **FAST)
@given(sys=st.sampled_from(["sys", "sys", "plant", "string"]), gains=hostile_gains(),
       X=mostly(st.just(UNSTABLE_X), hostile_box(2, [UNSTABLE_X])),
       U=mostly(st.just(UNSTABLE_U), hostile_box(1, [UNSTABLE_U])),
       lam=mostly(st.just(2.0), st.one_of(hostile_scalar(), st.just(0.5))),
       gammas=mostly(st.lists(st.floats(0.5, 5), min_size=1, max_size=3), st.one_of(
           hostile_scalar(), st.just([]), st.just([1e300, 1e300]), hostile_matrix(2, 1))),
       Ps=mostly(st.just([np.eye(2), 2 * np.eye(2)]), st.one_of(
           st.sampled_from([[], [np.eye(2), np.eye(3)], "P", 5, [np.eye(2) * 1e308] * 3]),
           st.lists(hostile_matrix(2, 2), min_size=1, max_size=2))))
def test_extended_system_and_lemma44(ext, sys, gains, X, U, lam, gammas, Ps):
    from lpvctrl.interpolation import (
        extended_constraints,
        extended_system,
        lemma44_bound,
        lemma44_storage,
    )

    CASES["interpolation.extended_system/extended_constraints/lemma44"] += 1
    s = {"sys": SYS, "plant": PLANT, "string": "SYS"}[sys]
    e = outcome(lambda: extended_system(s, gains), ("sys", "gains", "gains[0]", "gains[1]",
                                                      "gains[2]"))
    if e is not None:                                  # Σ (4.7): blkdiag(A + B2 Ki)
        assert sys == "sys" and e.m == len(gains)
        K0 = np.asarray(gains[0], float)
        np.testing.assert_allclose(e.sigma.A[0][:2, :2], SYS.A[0] + SYS.B2[0] @ K0)
    H = outcome(lambda: extended_constraints(ext, X, U, lam), ("ext", "X", "U", "lam", "X.A",
                                                                "X.b", "U.A", "U.b"))
    if H is not None:
        assert _pos(lam) and float(lam) >= 1 and _finite(*H) and H[0].shape[1] == 4
    g = outcome(lambda: lemma44_bound(gammas), ("gammas",))
    if g is not None:
        gv = _plain(gammas).ravel()
        assert np.isfinite(g) and gv.min() - 1e-9 <= g <= gv.max() * (1 + 1e-12)
    P = outcome(lambda: lemma44_storage(Ps), ("Ps", "Ps[0]", "Ps[1]"))
    if P is not None:                                 # m · blkdiag(P1..Pm)
        n = _mat(Ps[0], (None, None)).shape[0]
        assert _finite(P) and P.shape == (n * len(Ps), n * len(Ps))
        np.testing.assert_allclose(P[:n, :n], len(Ps) * _mat(Ps[0], (n, n)))


@settings(max_examples=8, **FAST)
@given(which=st.sampled_from(["ext", "ext", "string"]),
       X=mostly(st.none(), st.sampled_from([UNSTABLE_X, "X", [np.nan, 1.0]])),
       lam=mostly(st.none(), hostile_scalar()),
       solvers=mostly(st.just(("CLARABEL",)), st.sampled_from(["CLARABEL", [], 5, ["NOPE"]])))
def test_remark41_gain(ext, which, X, lam, solvers):
    from lpvctrl.interpolation import remark41_gain

    CASES["interpolation.remark41_gain"] += 1
    e = ext if which == "ext" else "ext"
    U = None if X is None else UNSTABLE_U
    g = outcome(lambda: remark41_gain(e, X, U, lam, solvers=solvers),
                ("ext", "X", "U", "lam", "solvers", "X.A", "X.b"))
    if g is None:
        return
    assert which == "ext" and np.isfinite(g.gamma) and g.gamma > 0
    assert l2_gain(ext.sigma, None, hint=g.design) <= g.gamma * (1 + 1e-9)   # re-proven


@settings(max_examples=60, **FAST)
@given(sys=st.sampled_from(["sys", "sys", "sys", "string", "three", "no_w"]),
       K=mostly(st.just(K_OK), hostile_matrix(1, 2, -1.0, 0.0)),
       X=mostly(st.just(UNSTABLE_X), hostile_box(2, [UNSTABLE_X])),
       U=mostly(st.just(UNSTABLE_U), hostile_box(1, [UNSTABLE_U])),
       W=mostly(st.just(UNSTABLE_W), hostile_box(1, [UNSTABLE_W])),
       eps=mostly(st.just(1e-9), hostile_scalar()),
       max_iter=mostly(st.just(300), st.one_of(hostile_scalar(), st.just(10 ** 9))))
def test_invariant_area_2d(invariant, sys, K, X, U, W, eps, max_iter):
    from lpvctrl.interpolation import invariant_area_2d

    CASES["interpolation.invariant_area_2d"] += 1
    s = {"sys": SYS, "string": "SYS", "three": lc.PolytopicSystem(
        A=np.eye(3) * 0.5, B2=np.ones((3, 1)), B1=np.ones((3, 1)), dt=1.0), "no_w": PLANT}[sys]
    a = outcome(lambda: invariant_area_2d(s, K, X, U, W, eps, max_iter),
                ("sys", "K", "X", "U", "W", "eps", "max_iter", "X.A", "X.b", "U.A", "U.b",
                 "W.A", "W.b"))
    if a is None:
        return
    assert sys == "sys" and np.isfinite(a) and a >= 0
    if K is K_OK and X is UNSTABLE_X and U is UNSTABLE_U and W is UNSTABLE_W:
        # the heuristic polygon and the verified Algorithm 1 agree on the area
        assert abs(a - invariant.set.area()) <= 1e-3 * invariant.set.area()


def _hostile_design_args():
    """Argument sets of design_kb/design_kc with at least one invalid entry (a valid call is a
    Nelder–Mead search of seconds; it is covered by the case-study tests)."""
    bad = {"sys": ["SYS", None, PLANT, CSYS], "X": ["X", [np.nan, 1.0], [-1.0, 1.0]],
           "U": [None, [0.0]], "W": ["W", [1j]], "Ka": [None, "K", np.eye(2), [[np.nan, 0.0]]],
           "gamma": [0.0, -1.0, np.nan, "3", True, np.inf], "maxfev": [0, -1, 2.5, "x",
                                                                       10 ** 9, True],
           "must_contain": ["x", [np.nan, 0.0], [1.0, 2.0, 3.0]]}
    return st.sampled_from(sorted(bad)).flatmap(
        lambda k: st.tuples(st.just(k), st.sampled_from(bad[k])))


@settings(max_examples=40, **FAST)
@given(bad=_hostile_design_args(), which=st.sampled_from(["design_kb", "design_kc"]))
@pytest.mark.timeout(60)
def test_design_kb_kc_refuse_before_searching(bad, which):
    from lpvctrl.interpolation import design_ka, design_kb, design_kc

    CASES["interpolation.design_ka/kb/kc"] += 1
    key, value = bad
    kw = dict(sys=SYS, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W, Ka=K_OK, gamma=3.0, maxfev=5,
              must_contain=None)
    kw[key] = value
    if which == "design_kb":
        fn = lambda: design_kb(kw["sys"], kw["X"], kw["U"], kw["W"], kw["Ka"],  # noqa: E731
                               gamma_max=kw["gamma"], maxfev=kw["maxfev"],
                               must_contain=kw["must_contain"])
    else:
        if key == "must_contain":
            return
        fn = lambda: design_kc(kw["sys"], kw["X"], kw["U"], kw["W"], kw["Ka"],  # noqa: E731
                               gamma_hat=kw["gamma"], maxfev=kw["maxfev"])
    with pytest.raises(LpvError) as info:
        fn()
    gname = "gamma_max" if which == "design_kb" else "gamma_hat"
    want = {"gamma": gname}.get(key, key)
    assert want in str(info.value) or (key == "sys" and "sys" in str(info.value)), \
        (key, value, str(info.value))
    if key == "sys":                                  # design_ka: the same refusal
        assert outcome(lambda: design_ka(value), ("sys",)) is None


def test_design_ka_is_the_minimum_gamma_design(hinf_design):
    from lpvctrl.interpolation import design_ka

    CASES["interpolation.design_ka/kb/kc"] += 1
    g = design_ka(SYS)
    assert abs(g.gamma - hinf_design.gamma) <= 1e-6 * hinf_design.gamma
    assert l2_gain(SYS, g.K) <= g.gamma * (1 + 1e-6)


@settings(max_examples=40, **FAST)
@given(nested=mostly(st.just(True), hostile_flag()),
       storage=hostile_option(["remark41", "lemma44"]),
       eps=mostly(st.just(1e-10), hostile_scalar()), lam=mostly(st.just(2.0), hostile_scalar()))
# an array as the storage option (found by a local run: the oracle's own `in` test raised)
@example(nested=True, storage=np.zeros((2, 2)), eps=1e-10, lam=2.0)
def test_interpolation_design_options(ip_design, nested, storage, eps, lam):
    """The options are refused before any computation; the (one, module-scoped) valid design
    is verified: its Ŝ is invariant for Σ and contains the origin."""
    CASES["interpolation.interpolation_design"] += 1
    valid_storage = isinstance(storage, str) and storage in ("remark41", "lemma44")
    hostile = not (isinstance(nested, bool) and valid_storage and
                   _pos(eps) and _pos(lam) and float(lam) >= 1)
    assume(hostile)
    d = outcome(lambda: interpolation_design(SYS, [K_A, K_OK], UNSTABLE_X, UNSTABLE_U,
                                             UNSTABLE_W, lam, nested=nested, storage=storage,
                                             eps=eps), ("nested", "storage", "eps", "lam"))
    assert d is None
    top = ip_design.top
    assert top.S_hat.contains(np.zeros(4)) and np.isfinite(top.gamma)
    viol = lc.verify_d_invariant(top.S_hat, top.ext.sigma, None, W=UNSTABLE_W)
    assert viol <= top.eps + 1e-9


# ------------------------------------------------------------------ formation helpers
FORMATION_HELPERS = ["rotation", "to_frame", "from_frame", "jacobian_x1", "jacobian_x2",
                     "jacobian_t", "output_map", "internal_lyapunov",
                     "internal_dynamics_matrix", "rho", "mu", "mu_prime",
                     "inertial_rhs", "path_frame_rhs"]


@settings(max_examples=200, **FAST)
@given(fn=st.sampled_from(FORMATION_HELPERS),
       p2=st.one_of(hostile_matrix(3, 2, -5, 5), st.just(np.full((3, 2), 1e300))),
       x6=st.one_of(st.just(X0), hostile_matrix(3, 6, 1.0, 5.0), st.just(-X0)),
       s=st.one_of(st.floats(-3, 3), hostile_scalar()),
       pr=st.sampled_from(["V", "V", "V", "string", None]))
def test_formation_helpers(fn, p2, x6, s, pr):
    import lpvctrl.formation as fm

    CASES["formation helpers"] += 1
    P = V if pr == "V" else pr
    u2 = np.zeros((3, 2))
    calls = {
        "rotation": lambda: fm.rotation(s), "to_frame": lambda: fm.to_frame(p2, [1.0, 2.0], s),
        "from_frame": lambda: fm.from_frame(p2, [1.0, 2.0], s),
        "jacobian_x1": lambda: fm.jacobian_x1(s, 0.1), "jacobian_x2": lambda: fm.jacobian_x2(p2),
        "jacobian_t": lambda: fm.jacobian_t(p2, 13.0, s, 0.01, 0.0),
        "output_map": lambda: fm.output_map(p2, [[0.1, 13.0]] * 3, s, 0.01),
        "internal_lyapunov": lambda: fm.internal_lyapunov(P, p2),
        "internal_dynamics_matrix": lambda: fm.internal_dynamics_matrix(P, s),
        "rho": lambda: fm.rho(s), "mu": lambda: fm.mu(p2, 4.0, s if pr == "V" else 0.1),
        "mu_prime": lambda: fm.mu_prime(p2, s if pr == "V" else 4.0, 0.1),
        "inertial_rhs": lambda: fm.inertial_rhs(P, x6, u2),
        "path_frame_rhs": lambda: fm.path_frame_rhs(P, x6, u2, s, 0.01),
    }
    out = outcome(calls[fn], ("phi", "q_K0", "q_K", "p", "s_dot", "s_ddot", "c", "x1", "x2",
                              "z3", "params", "pot", "v", "x", "u", "M", "m", "positions",
                              "x[..., 3] (speed v)", "Jx1", "Jt", "z2", "Vzd", "µ(x)",
                              "the gradient", "the inertial right-hand side",
                              "the path-frame right-hand side", "to_frame", "from_frame"))
    if out is None:
        return
    assert _finite(out)
    if fn == "rotation":                              # orthogonal, det 1
        R = np.asarray(out).reshape(-1, 2, 2)
        assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(2))
        assert np.allclose(np.linalg.det(R), 1.0)
    if fn == "to_frame":                              # from_frame inverts it
        back = fm.from_frame(out, [1.0, 2.0], s)
        assert np.allclose(back, p2, atol=1e-9 * (1 + np.abs(_plain(p2)).max()))


# ------------------------------------------------------------------ saved designs and C export
@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("io")
    (d / "dir.json").mkdir()
    os.mkfifo(d / "fifo.json")
    (d / "file").write_text("x")
    return d


@settings(max_examples=60, **FAST)
@given(obj=st.sampled_from(["sys", "sys", "law", "sched", "scaling", "string_obj", "lambda",
                            "nan_law"]),
       path=mostly(st.sampled_from(["a", "b.json", "sub/c"]),
                   st.sampled_from(["", "dir.json", "fifo.json", "file/x", "a\x00b", 5, None,
                                    "bytes", "."])),
       meta=mostly(st.none(), st.sampled_from([5, "m", {"a": object()}, {"a": np.nan}])),
       cert=mostly(st.none(), st.sampled_from([5, {"sys": SYS}])))
def test_save_and_load_design(scratch, obj, path, meta, cert):
    from lpvctrl.export import GainScheduleLaw, Type1Law
    from lpvctrl.io import check_save_path, load_design, save_design

    CASES["io.save_design/load_design/check_save_path"] += 1
    objs = {"sys": SYS, "law": Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))], [K_OK]),
            "sched": GainScheduleLaw(2, 1, 4, 1), "scaling": Scaling(2.0, 1.0, 0.5),
            "string_obj": "abc", "lambda": lambda: 1,
            "nan_law": Type1Law([np.eye(2) * np.nan], [np.ones((2, 1))], [K_OK])}
    p = scratch / path if isinstance(path, str) and path not in ("", ".", "bytes") and \
        "\x00" not in path else path
    if path == "bytes":   # a bytes path (accepted, decoded), in the scratch folder
        p = os.fsencode(str(scratch / "b"))
    # a message about the path names it by its value ("design file '…/dir.json' is …")
    shown = (f"'{p}", f"'{p}.json'") if isinstance(p, (str, os.PathLike)) else ()
    cp_ = outcome(lambda: check_save_path(p), ("path", *shown))
    saved = outcome(lambda: save_design(objs[obj], p, meta=meta, certified_for=cert),
                    ("path", "meta", "certified_for", "obj", *shown))
    if saved is None:
        return
    assert cp_ is not None and (meta is None or isinstance(meta, dict))
    back = load_design(saved)
    assert type(back) is type(objs[obj])
    if obj == "sys":
        np.testing.assert_array_equal(back.A[1], SYS.A[1])


@settings(max_examples=60, **FAST)
@given(law=st.sampled_from(["type1", "type1", "sched", "design", "sys", "string", "nan_type1",
                            "shape_type1", "str_type1", "empty_type1", "bad_sched"]),
       prefix=mostly(st.none(), st.sampled_from(["", "1a", "a\n", "a" * 21, "é", 5, "ok_x"])),
       out=mostly(st.just("c"), st.sampled_from(["file", "file/sub", "", None, 5, "a\x00b"])),
       dims=mostly(st.just((2, 1, 4, 1)), st.sampled_from([(0, 1, 4, 1), (2, 1, 4, 5),
                                                           (2.5, 1, 4, 1), ("2", 1, 4, 1),
                                                           (True, 1, 4, 1),
                                                           (2, 1, 2 ** 40, 1)])))
def test_c_export_entry_points(scratch, ip_design, law, prefix, out, dims):
    from lpvctrl.export import GainScheduleLaw, Type1Law, export_gain_schedule, export_law

    CASES["export.export_law/export_type1/export_gain_schedule"] += 1
    laws = {"type1": Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))], [K_OK]),
            "sched": GainScheduleLaw(2, 1, 4, 1), "design": ip_design, "sys": SYS,
            "string": "law",
            "nan_type1": Type1Law([np.eye(2) * np.nan], [np.ones((2, 1))], [K_OK]),
            "shape_type1": Type1Law([np.eye(2)], [np.ones((3, 1))], [K_OK]),
            "str_type1": Type1Law("A", [np.ones((2, 1))], [K_OK]),
            "empty_type1": Type1Law([np.eye(2)], [np.ones((2, 1))], []),
            "bad_sched": GainScheduleLaw(2, 1, "4", 1)}
    o = scratch / out if isinstance(out, str) and out and "\x00" not in out else out
    files = outcome(lambda: export_law(laws[law], o, prefix),
                    ("prefix", "out_dir", "law", "A[0]", "gains[0]", "B2[0]", "A_vertices",
                     "gains", "M"))
    if files is not None:
        assert law in ("type1", "sched", "design") and all(f.stat().st_size > 0 for f in files)
        assert prefix is None or files[0].name == f"{prefix}.h"
    g = outcome(lambda: export_gain_schedule(*dims, scratch / "g"), ("nx", "nu", "M", "ell",
                                                                     "nx * nu"))
    if g is not None:
        assert dims == (2, 1, 4, 1) and "#define LPV_GSCHED_NX 2" in g[0].read_text()


@pytest.mark.parametrize("args, word", [
    (("", int, lambda o: {}, lambda d: 0), "kind"), ((5, int, lambda o: {}, lambda d: 0), "kind"),
    (("k", 5, lambda o: {}, lambda d: 0), "cls"), (("k", int, None, lambda d: 0), "encode"),
    (("k", int, lambda o: {}, 5), "decode")])
def test_register_kind_refuses_bad_registrations(args, word):
    from lpvctrl.io import register_dataclass, register_kind

    CASES["io.register_kind/register_dataclass"] += 1
    with pytest.raises(LpvError, match=word):
        register_kind(*args)
    with pytest.raises(LpvError, match="cls must be a dataclass"):
        register_dataclass("k", int)
    with pytest.raises(LpvError, match="exclude"):
        register_dataclass("k", Scaling, exclude="sw")
    with pytest.raises(LpvError, match="exclude names"):
        register_dataclass("k", Scaling, exclude=("nope",))


# ------------------------------------------------------------------ systems: small helpers
@settings(max_examples=80, **FAST)
@given(dt=st.one_of(st.floats(0.01, 10), hostile_scalar(), st.just(None)),
       allow_none=hostile_flag())
def test_check_dt_and_with_dt(dt, allow_none):
    from lpvctrl.systems import check_dt

    CASES["systems.check_dt/with_dt"] += 1
    v = outcome(lambda: check_dt(dt, "dt", allow_none), ("dt", "allow_none"))
    if v is not None:
        assert _pos(dt) and v == float(dt)
    s = outcome(lambda: SYS.with_dt(dt), ("dt",))
    if s is not None:
        # None and 0 are continuous time (python-control's convention)
        assert ((dt is None or dt == 0) and s.dt is None) or s.dt == float(dt)
        np.testing.assert_array_equal(s.A[0], SYS.A[0])


# ------------------------------------------------------------------ command line
def _cli_tree() -> dict[str, object]:
    """Every runnable command of ``lpvctrl`` by its path (``"export c"``), from the parser
    itself: a command added later is missing from ``CLI_KINDS`` and fails the coverage test."""
    import typer

    from lpvctrl.cli import app

    out = {}

    def walk(cmd, path):
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                walk(sub, [*path, name])
        else:
            out[" ".join(path)] = cmd

    walk(typer.main.get_command(app), [])
    return out


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    """``lpvctrl.cli.main`` in-process, with every expensive computation replaced by a sentinel
    (a BaseException, so that no ``except`` can swallow it) that fails the test: a hostile
    argument must be refused before anything runs. Runs in a scratch folder with a directory,
    FIFOs, a plain file, a non-JSON file and a valid saved law."""
    import contextlib
    import io

    import lpvctrl.bench as bench_mod
    import lpvctrl.campaign as camp
    from lpvctrl import cases
    from lpvctrl import cli as cli_mod
    from lpvctrl.export import Type1Law
    from lpvctrl.io import save_design

    class Ran(BaseException):
        pass

    def ran(*a, **k):
        raise Ran("a computation started although an argument was hostile")

    d = tmp_path_factory.mktemp("cli")
    (d / "dir").mkdir()
    (d / "dir.json").mkdir()
    os.mkfifo(d / "fifo")
    os.mkfifo(d / "fifo.json")
    (d / "file").write_text("x")
    (d / "garbage.json").write_text("{not json")
    law = save_design(Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))],
                               [np.array([[-0.1, -0.2]])]), d / "law")

    def run(argv):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = cli_mod.main(list(argv))
        return rc, out.getvalue(), err.getvalue()

    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(d)
        mp.setattr(bench_mod, "run_all", ran)
        mp.setattr(camp, "make_campaign", ran)
        mp.setattr(camp, "run_campaign", ran)
        for name in cases.available():
            mod = cases.load(name)
            mp.setattr(mod, "run", ran)
            if hasattr(mod, "design"):
                mp.setattr(mod, "design", ran)
        yield dict(run=run, dir=d, law=law)


#: Hostile values per kind of argument (each refused before any computation).
BAD_OUT = ["", " ", "fifo", "file", "fifo/sub", "file/sub", "a\x00b"]
BAD_SAVE = ["", " ", "fifo", "fifo/x", "file/sub", "dir", "a\x00b"]  # fifo.json: a FIFO
BAD_FILE = ["", " ", "fifo", "dir", "dir.json", "fifo/x.json", "file/sub.json", "a\x00b"]
BAD_DESIGN_FILE = ["", " ", "missing.json", "dir.json", "fifo.json", "file", "garbage.json",
                   "dir/", "fifo", "a\x00b"]
BAD_PREFIX = ["", " ", "1abc", "a b", "a-b", "é", "x;y", "a\n", "a" * 21, "int;x"]
BAD_NUMBERS = {"--runs": ["nan", "inf", "-1", "0", "1.5", "abc", "", "1" + "0" * 30, "1e400"],
               "--workers": ["-1", "nan", "1000000", "abc", "", "2.5"],
               "--seed": ["-1", "nan", "1.5", "", "-1" + "0" * 30],
               "--chunk-size": ["0", "-3", "nan", "x", "1e3"],
               "--connect-timeout": ["nan", "inf", "-inf", "0", "-1", "abc", "1e400", ""],
               "--scheduler": ["", "tcp://", "http://h:1", "tcp://h:0", "tcp://h:99999", "h",
                               "tcp://h:-1"]}
#: (command, argument kind) -> how to build argv from a hostile value, and the name the
#: one-line error must contain (None: the value's own option, taken from argv).
CLI_KINDS = {
    ("reproduce", "CASE"): (lambda v: ["reproduce", "--out", "o", v], "CASE"),
    ("reproduce", "--out"): (lambda v: ["reproduce", "unstable-lpv", "--out", v], "--out"),
    ("reproduce", "option"): (lambda v: ["reproduce", "unstable-lpv", v], None),
    ("design", "CASE"): (lambda v: ["design", "--save", "d.json", v], "CASE"),
    ("design", "--save"): (lambda v: ["design", "pressurizer", "--save", v], "--save"),
    ("design", "missing"): (lambda v: ["design", v], "--save"),
    ("export c", "DESIGN_FILE"): (lambda v: ["export", "c", "--out", "c", v], "DESIGN_FILE"),
    ("export c", "--out"): (lambda v: ["export", "c", "law.json", "--out", v], "--out"),
    ("export c", "--prefix"): (lambda v: ["export", "c", "law.json", "--prefix", v],
                               "--prefix"),
    ("campaign", "CASE"): (lambda v: ["campaign", "--out", "camp", v], "CASE"),
    ("campaign", "--out"): (lambda v: ["campaign", "l2-unstable", "--out", v], "--out"),
    **{("campaign", k): (lambda v, k=k: ["campaign", "l2-unstable", k, v, "--out", "camp"], k)
       for k in BAD_NUMBERS},
    ("bench", "--json"): (lambda v: ["bench", "--json", v], "--json"),
    ("bench", "--markdown"): (lambda v: ["bench", "--markdown", v], "--markdown"),
    ("bench", "option"): (lambda v: ["bench", v], None),
    ("", "option"): (lambda v: [v], None),
}


def _taken_names() -> set[str]:
    from lpvctrl import cases
    from lpvctrl.campaign import available_campaigns

    return {"all", *cases.available(), *available_campaigns()}


CLI_TAKEN = _taken_names()


@st.composite
def hostile_command(draw):
    command, kind = draw(st.sampled_from(sorted(CLI_KINDS)))
    build, _ = CLI_KINDS[(command, kind)]
    if kind == "CASE":      # an unknown name (never one that would run), or an empty one
        value = draw(st.one_of(st.sampled_from(["", " ", "ALL", "vehicle-yaw" if command ==
                                                "design" else "npp-", "-"]),
                               st.text(max_size=8).filter(lambda s: s not in CLI_TAKEN)))
    elif kind == "missing":
        value = draw(st.sampled_from(["pressurizer", "formation"]))
    elif kind == "option":  # an option no command has (click: "No such option")
        value = draw(st.sampled_from(["--bogus", "--out=", "-x", "--quick=3"]))
    elif kind in BAD_NUMBERS:
        value = draw(st.sampled_from(BAD_NUMBERS[kind]))
    elif kind == "DESIGN_FILE":
        value = draw(st.sampled_from(BAD_DESIGN_FILE))
    elif kind == "--prefix":
        value = draw(st.sampled_from(BAD_PREFIX))
    elif kind == "--save":
        value = draw(st.sampled_from(BAD_SAVE))
    elif command == "bench":
        value = draw(st.sampled_from(BAD_FILE))
    else:
        value = draw(st.sampled_from(BAD_OUT))
    argv = build(value)
    if kind in ("CASE", "DESIGN_FILE") and value.startswith("-"):
        argv = [*argv[:-1], "--", value]  # a positional (last) that looks like an option
    return command, kind, value, argv


def _check_refusal(rc, out, err, argv, name):
    """Exit code 2, nothing on stdout, one ``error:`` line on stderr naming ``name``."""
    assert "Traceback" not in out + err, (argv, out, err)
    assert rc == 2, (argv, rc, out, err)
    assert out == "", (argv, out)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
    assert name in lines[0], (argv, name, lines[0])


@settings(max_examples=150, **FAST)
@given(cmd=hostile_command())
def test_cli_hostile_arguments(cli, cmd):
    command, kind, value, argv = cmd
    CASES[f"cli {command}".strip()] += 1
    name = CLI_KINDS[(command, kind)][1]
    if name is None:
        name = value.split("=")[0]
    rc, out, err = cli["run"](argv)
    _check_refusal(rc, out, err, argv, name)


def test_cli_regressions(cli):
    """One deterministic example per CLI escape found by the property (each was an exit code
    0/1, a traceback, a multi-line or stdout message, or an unnamed argument)."""
    cases = {
        # click's rich error box: five lines on a terminal-width panel, not naming the
        # argument on one line
        ("campaign", "l2-unstable", "--runs", "nan"): "--runs",
        ("campaign", "l2-unstable", "--runs", "1e400"): "--runs",
        # "unknown campaign ''" wrapped over two lines at 80 columns, on stdout, no "CASE"
        ("campaign", "--out", "camp", ""): "CASE",
        # a prefix with a trailing newline passed `re.match(... $)`: exit 0, files "a\n.h"
        ("export", "c", "law.json", "--prefix", "a\n", "--out", "c"): "--prefix",
        # a 10⁴-character prefix: a raw OSError (file name too long), exit 1, traceback
        ("export", "c", "law.json", "--prefix", "a" * 10_000): "--prefix",
        # a case without a design: on stdout and without naming CASE
        ("design", "vehicle-yaw", "--save", "d.json"): "CASE",
        # (already refused before, kept pinned) a NUL byte, a FIFO as design file, a FIFO
        # as the benchmark's JSON output (writing it would block after a minutes-long run)
        ("reproduce", "unstable-lpv", "--out", "a\x00b"): "--out",
        ("export", "c", "fifo.json"): "DESIGN_FILE",
        ("bench", "--json", "fifo"): "--json",
    }
    for argv, name in cases.items():
        _check_refusal(*cli["run"](argv), argv, name)


def test_cli_valid_paths_still_work(cli, tmp_path):
    """The cheapest valid calls: --version, --help, and a real C export of the saved law."""
    rc, out, err = cli["run"](["--version"])
    assert rc == 0 and out.startswith("lpvctrl ") and err == ""
    for path in _cli_tree():
        rc, out, err = cli["run"]([*path.split(), "--help"])
        assert rc == 0 and "Usage" in out and err == "", path
    rc, out, err = cli["run"](["export", "c", str(cli["law"]), "--out", str(tmp_path),
                               "--prefix", "ok_law"])
    assert rc == 0 and err == "" and (tmp_path / "ok_law.c").stat().st_size > 0


@pytest.mark.timeout(120)
def test_cli_subprocess_smoke(tmp_path):
    """The installed entry point path (``python -m lpvctrl.cli``): a refused argument is one
    line on stderr and exit code 2 in a real process too."""
    import subprocess

    src = os.path.dirname(os.path.dirname(os.path.abspath(lc.__file__)))  # this lpvctrl
    env = {**os.environ, "COLUMNS": "60",   # narrow: a wrapped message would show here
           "PYTHONPATH": os.pathsep.join([src, *filter(None, [os.environ.get("PYTHONPATH")])])}
    for argv, name in ((["campaign", "l2-unstable", "--runs", "abc"], "--runs"),):
        r = subprocess.run([sys.executable, "-m", "lpvctrl.cli", *argv], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=100)
        _check_refusal(r.returncode, r.stdout, r.stderr, argv, name)


def test_every_cli_command_is_exercised():
    """Every command of the parser has hostile kinds in CLI_KINDS (a new command fails here)."""
    covered = {c for c, _ in CLI_KINDS}
    assert set(_cli_tree()) <= covered, set(_cli_tree()) - covered


# ------------------------------------------------------------------ fixed escapes: the rest
def _box_lp(b):
    from lpvctrl.sets import LinearProgram

    return LinearProgram(np.vstack([np.eye(2), -np.eye(2)]), b * np.ones(4))


#: One deterministic example per defect these properties found (and this change fixed) in
#: the LMI engine, the sets, the interpolation and formation helpers, io and the C export:
#: (call, check) where check is the word the LpvError must contain, or a callable that must
#: hold of the result (a wrong answer, not an exception, was the defect).
OFFLINE_ESCAPES = {
    # a wrong answer: HiGHS' primal simplex calls the box |x| <= 2^20 unbounded
    "LP box 2^20 unbounded": (lambda: _box_lp(2.0 ** 20).maximize([1.0, 0.0]),
                              lambda r: r.status == "optimal" and r.value == 2.0 ** 20),
    "Polytope.box support inf": (lambda: lc.Polytope.box([-1e7] * 2, [1e7] * 2).support(
        [1.0, 0.0]), lambda v: v == 1e7),
    # linprog's scaled objective: value inf for a cost of 1e20 at a finite maximizer
    "linprog_max value inf": (lambda: lc.sets.linprog_max(
        [0.0, 1e20], np.vstack([np.eye(2), -np.eye(2)]), np.ones(4), None, [0.5, 0.5]),
        lambda r: r.value == 5e19),
    # NaN margins: (M + Mᵀ)/2 overflowing, a subnormal diagonal scaled to inf
    "lmi_margin 1e308": (lambda: lc.lmi.lmi_margin(np.full((2, 2), 1e308)),
                         lambda v: not np.isnan(v)),
    "lmi_margin subnormal": (lambda: lc.lmi.lmi_margin([[2e-311, 1.0], [1.0, 2e-311]]),
                             lambda v: v < 0),
    "sym_block_np 1e308": (lambda: lc.lmi.sym_block_np([[np.array([[1e308]])]]),
                           lambda M: np.all(np.isfinite(M))),
    # raw builtins
    "sym_block list block": (lambda: lc.lmi.sym_block([[np.eye(1)], [[[0.0]], [[0.0]]]]),
                             lambda e: e.shape == (2, 2)),                # AttributeError
    "proven_pd str": (lambda: lc.lmi.proven_pd("M"), "M"),                    # ValueError
    "certify str": (lambda: lc.lmi.certify({"a": "M"}), "matrices['a']"),     # ValueError
    "cert_margin str": (lambda: lc.lmi.cert_margin("3"), "n"),                # TypeError
    "affine_minimum ValueError": (lambda: lc.lmi.affine_minimum(np.eye(2), np.ones((2, 2))),
                                  "M1"),                                   # plain ValueError
    "exact_bound int": (lambda: lc.lmi.exact_bound(5), "build"),              # TypeError
    "solve_verified str": (lambda: lc.lmi.solve_verified("P", lambda: None),
                           "problem must be"),
    "verify_d_invariant K 1e308": (lambda: lc.verify_d_invariant(
        lc.Polytope.box([-1.0] * 2, [1.0] * 2), SYS, [[1e308, 1e308]]), "K"),   # inf
    "plot_sets ax str": (lambda: lc.sets.plot_sets("ax", [lc.Polytope.box([-1.0] * 2,
                                                                          [1.0] * 2)]), "ax"),
    "Polytope.affine_map message": (lambda: lc.Polytope.box([-1.0] * 2, [1.0] * 2).affine_map(
        np.ones((2, 2))), "M"),
    "Polytope.intersect message": (lambda: lc.Polytope.box([-1.0] * 2, [1.0] * 2).intersect(
        lc.Polytope.box([-1.0] * 3, [1.0] * 3)), "other"),
    "lemma44_bound overflow": (lambda: lc.interpolation.lemma44_bound([1e200, 1e200]),
                               lambda g: g == pytest.approx(1e200)),
    "lemma44_storage str": (lambda: lc.interpolation.lemma44_storage("P"), "Ps"),
    "random_admissible_signals N": (lambda: lc.interpolation.random_admissible_signals(
        np.random.default_rng(0), -1, 2, [0.3], 1), "N"),                      # ValueError
    "interpolation.simulate x0": (lambda: lc.interpolation.simulate(
        SYS, K_OK, "x0", [[1.0, 0.0]], [[0.0]], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W), "x0"),
    "interpolation.simulate gamma": (lambda: lc.interpolation.simulate(
        SYS, K_OK, [0.1, 0.0], [[1.0, 0.0]], [[0.0]], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W,
        gamma=1e200), "gamma"),                                            # OverflowError
    "invariant_area_2d eps": (lambda: lc.interpolation.invariant_area_2d(
        SYS, K_OK, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, eps="x"), "eps"),       # TypeError
    "design_kb maxfev": (lambda: lc.interpolation.design_kb(
        SYS, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, K_OK, maxfev="x"), "maxfev"),
    "mpc.simulate n_steps str": (lambda: lc.mpc.simulate(
        MultirateMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0), _plant_step, [0.1, 0.0], "2"),
        "n_steps"),                                                        # int("2") = 2
    "check_dt allow_none str": (lambda: lc.systems.check_dt(None, "dt", "no"), "allow_none"),
    "rotation str": (lambda: lc.formation.rotation("a"), "phi"),           # numpy TypeError
    "path_frame_rhs v=0": (lambda: lc.formation.path_frame_rhs(
        V, np.zeros((1, 6)), np.zeros((1, 2)), 13.0, 0.0), "v"),           # inf/NaN output
    "mu overflow": (lambda: lc.formation.mu([1e308]), "µ(x)"),             # inf output
    "error_certificate scale": (lambda: error_certificate(V, scale=1e308), "scale"),  # "W"
    "ReferencePath spline overflow": (lambda: ReferencePath(np.reshape(
        [0.0, 1.3407807929942597e154, 0.0, 1.34078079299426e145, 0.0, 0.0, 0.0, 0.0], (2, 4)),
        quad_pieces=1), "path points"),                                    # scipy ValueError
    "export prefix newline": (lambda: lc.export.export_gain_schedule(
        2, 1, 4, 1, "/tmp/lpvctrl-never-written", prefix="a\n"), "prefix"),  # accepted
    "export gain schedule 2.5": (lambda: lc.export.export_gain_schedule(
        2.5, 1, 4, 1, "/tmp/lpvctrl-never-written"), "nx"),                # int(2.5) = 2
    "register_dataclass int": (lambda: lc.io.register_dataclass("k", int), "cls"),
    "Scaling str": (lambda: Scaling(1.0, "a", 1.0), "scaling.su"),
    "linprog_max empty cost": (lambda: __import__("lpvctrl.sets", fromlist=["x"]).linprog_max(
        np.ones((0, 0)), np.ones((0, 0)), np.ones((0, 0))), "cost c"),     # scipy ValueError
    "extended_constraints lam 3.6e307": (lambda: __import__(
        "lpvctrl.interpolation", fromlist=["x"]).extended_constraints(__import__(
            "lpvctrl.interpolation", fromlist=["x"]).extended_system(SYS, [K_A, K_OK]),
        UNSTABLE_X, UNSTABLE_U, 3.595386269724632e307), "lam"),         # inf in (4.17b)
    "RobustMPC Q1 1e308": (lambda: RobustMPC(PLANT, np.full((2, 2), 1e308), [[0.1]]), "Q1"),
}


@pytest.mark.parametrize("key", sorted(OFFLINE_ESCAPES))
def test_offline_escape_is_fixed(key):
    fn, check = OFFLINE_ESCAPES[key]
    if callable(check):
        assert check(fn()), key
        return
    with pytest.raises(LpvError) as info:
        fn()
    assert check in str(info.value), str(info.value)


# ------------------------------------------------------------------ fixed escapes: H∞, MPC
#: One deterministic example per escape found (and fixed) in lmi/hinf.py, lmi/core.py,
#: mpc/kothare.py and mpc/piecewise.py: (call, word the message must contain).
SOLVER_LAYER_ESCAPES = {
    "hinf sys str": (lambda: hinf_state_feedback("sys"), "sys"),                 # AttributeError
    "l2_gain sys str": (lambda: l2_gain("sys", K_OK), "sys"),
    "l2_gain_analysis None": (lambda: l2_gain_analysis(None, K_OK), "sys"),
    "gamma str": (lambda: hinf_state_feedback(SYS, gamma="abc", objective="trace",
                                              X=UNSTABLE_X), "gamma"),          # ValueError
    "gamma complex": (lambda: hinf_state_feedback(SYS, gamma=1j, objective="trace",
                                                  X=UNSTABLE_X), "gamma"),      # TypeError
    "gamma list": (lambda: hinf_state_feedback(SYS, gamma=[1.0], objective="trace",
                                               X=UNSTABLE_X), "gamma"),
    "gamma bigint": (lambda: hinf_state_feedback(SYS, gamma=10 ** 400, objective="trace",
                                                 X=UNSTABLE_X), "gamma"),       # OverflowError
    "gamma numeric str": (lambda: hinf_state_feedback(SYS, gamma="1.5", objective="trace",
                                                      X=UNSTABLE_X), "gamma"),  # accepted
    "gamma bool": (lambda: hinf_state_feedback(SYS, gamma=True, objective="trace",
                                               X=UNSTABLE_X), "gamma"),         # accepted
    "gamma huge": (lambda: hinf_state_feedback(SYS, gamma=1e300, objective="trace",
                                               X=UNSTABLE_X), "gamma"),         # OverflowError
    "gamma inf": (lambda: hinf_state_feedback(SYS, gamma=np.inf, objective="trace",
                                              X=UNSTABLE_X), "gamma"),          # solver panic
    "X squared overflows": (lambda: hinf_state_feedback(SYS, X=[1e300, 1e300]), "X"),
    "scaling float": (lambda: hinf_state_feedback(SYS, scaling=1.0), "scaling"),
    "scaling str field": (lambda: Scaling("a", 1.0, 1.0), "scaling.sw"),        # TypeError
    "objective array": (lambda: hinf_state_feedback(SYS, objective=np.zeros(2)), "objective"),
    "hinf solvers str": (lambda: hinf_state_feedback(SYS, solvers="CLARABEL"), "solvers"),
    "original_certificate P": (lambda: lc.lmi.original_certificate(SYS, K_OK, "P", 1.0), "P"),
    "mpc backend array": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0,
                                            backend=np.zeros(2)), "backend"),   # ValueError
    "mpc multirate str": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0,
                                            multirate="no"), "multirate"),      # accepted
    "mpc solvers int": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0, solvers=5),
                        "solvers"),                                             # TypeError
    "mpc solvers str": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0,
                                          solvers="CLARABEL"), "solvers"),      # letters
    "mpc solvers unknown": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0,
                                              solvers=["NOPE"]), "solvers"),
    "mpc solver_opts int": (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_max=1.0,
                                              solver_opts=5), "solver_opts"),  # AttributeError
    "rate aug without input": (lambda: input_rate_augmentation(
        lc.PolytopicSystem(A=list(SYS.A), dt=1.0), np.eye(2), np.zeros((0, 0))),
        "sys"),  # TypeError
    "rate aug sys str": (lambda: input_rate_augmentation("PLANT", np.eye(2), [[0.1]]), "sys"),
    "pw u_max str": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], "abc"), "u_max"),
    "pw u_max complex": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1j), "u_max"),
    "pw u_max bigint": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 10 ** 400), "u_max"),
    "pw u_max numeric str": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], "1.5"),
                             "u_max"),
    "pw u_max bool": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], True), "u_max"),
    "pw y_max huge": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, y_max=1e200),
                      "y_max"),                                                 # OverflowError
    "pw deadline str": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, deadline="1"),
                        "deadline"),
    "pw deadline bool": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, deadline=True),
                         "deadline"),
    "pw x_tol None": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, x_tol=None),
                      "x_tol"),
    "pw x_tol str": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, x_tol="a"),
                     "x_tol"),
    "pw margin str": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, margin="x"),
                      "margin"),
    "pw solvers int": (lambda: PiecewiseMPC(PW_SYS, np.eye(2), [[0.1]], 1.0, solvers=5),
                       "solvers"),
    "pw Q1 overflow": (lambda: PiecewiseMPC(PW_SYS, np.full((2, 2), 1e308), [[0.1]], 1.0),
                       "Q1"),                                                   # overflow
}


@pytest.mark.parametrize("key", sorted(SOLVER_LAYER_ESCAPES))
def test_solver_layer_escape_is_refused(key):
    fn, word = SOLVER_LAYER_ESCAPES[key]
    with pytest.raises(LpvError) as info:
        fn()
    assert word in str(info.value), str(info.value)


@pytest.mark.timeout(60)
def test_huge_state_bounds_do_not_panic_the_solver():
    """State bounds of 1e12 make Clarabel panic (a pyo3 ``PanicException``, a BaseException
    that ``except Exception`` let through): now one failed attempt of the ladder, and the
    design is certified by another rung (the bounds are inactive)."""
    d = hinf_state_feedback(SYS, X=[1e12, 1e12])
    assert d.certificate.ok and np.isfinite(d.gamma)


def test_solver_panic_is_one_failed_attempt(monkeypatch):
    """solve_verified turns a solver's panic into a SolverError; other BaseExceptions pass."""
    import cvxpy as cp

    from lpvctrl.lmi.core import solve_verified

    class PanicException(BaseException):  # the name pyo3 gives a Rust panic
        pass

    x = cp.Variable()
    prob = cp.Problem(cp.Minimize(x), [x >= 1])
    monkeypatch.setattr(cp.Problem, "solve", lambda self, **k: (_ for _ in ()).throw(
        PanicException("index out of bounds")))
    with pytest.raises(SolverError, match="solver panic: index out of bounds"):
        solve_verified(prob, lambda: None, solvers=["CLARABEL"])
    monkeypatch.setattr(cp.Problem, "solve", lambda self, **k: (_ for _ in ()).throw(
        KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        solve_verified(prob, lambda: None, solvers=["CLARABEL"])


# ------------------------------------------------------------------ regression examples
def test_fixed_escapes_are_refused_with_the_argument_named(tmp_path):
    """One deterministic example per escape fixed with this module (the properties above
    find them too, but not on every run)."""
    cases = [
        (lambda: lc.zoh(A_C, B_C, "abc"), "Ts"),
        (lambda: lc.zoh(A_C, B_C, True), "Ts"),
        (lambda: lc.euler(A_C, B_C, 10 ** 400), "Ts"),
        (lambda: lc.zoh(np.eye(2) * 10.0, B_C, 700.0), "overflows"),
        (lambda: lc.discretize_polytopic("sys", 0.1), "sys"),
        (lambda: lc.discretize_polytopic(CSYS, 0.1, method=[1]), "method"),
        (lambda: lc.css(None, PART, 0.1), "family"),
        (lambda: lc.css(_family, "PART", 0.1), "partition"),
        (lambda: lc.css(_bad_family("grows"), PART, 0.1), "family"),
        (lambda: lc.css_interpolation_error(_family, PW_CSS, 0.5 * np.ones((2, 2))), "samples"),
        (lambda: lc.css_interpolation_error(_family, PW_CSS, ["a"]), "samples"),
        (lambda: SYS.closed_loop([[1.5e308, 1.5e308]]), "K"),
        (lambda: lc.PolytopicSystem.from_statespace(SS_LISTS["complex"]), "systems[0].A"),
        (lambda: lc.PolytopicSystem.from_statespace(SS_LISTS["1d_B"]), "systems[0].B"),
        (lambda: lc.PolytopicSystem.from_statespace(SS_LISTS["good"], with_output=np.ones(2)),
         "with_output"),
        (lambda: PiecewisePolytopicSystem(PART, GOOD_CORNERS, transitions=5, dt=1.0),
         "transitions"),
        (lambda: PiecewisePolytopicSystem(PART, GOOD_CORNERS, transitions=[], dt=1.0),
         "transitions"),
        (lambda: PiecewisePolytopicSystem.from_function(PART, None, dt=1.0), "model"),
        (lambda: Partition.grid_1d([-1e308, 1e308]), "points"),
        (lambda: lc.PolytopicSystem(A=[[True, 0.5], [0.0, 1.0]], dt=1.0), "A"),
        (lambda: affine_vertices(A_C, 5, bounds=[(0, 1)]), "terms"),
        (lambda: affine_vertices(A_C, [A_C], bounds=[(0, np.inf)]), "bounds"),
        (lambda: affine_vertices(A_C, [A_C * 1e307], bounds=[(0, 100.0)]), "overflow"),
        (lambda: quadratic_stability(5), "vertices"),
        (lambda: quadratic_stability(CONT_V, decay="abc"), "decay"),
        (lambda: quadratic_stability(CONT_V, continuous=np.ones(2)), "continuous"),
        (lambda: quadratic_stability(CONT_V, normalize=np.ones(2)), "normalize"),
        (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], u_norm=np.ones(2)), "u_norm"),
        (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], X_diagonal="no"), "X_diagonal"),
        (lambda: RobustMPC(PLANT, np.eye(2), [[0.1]], y_max=1e200, C_y=[[1.0, 0.0]]),
         "y_max"),
        (lambda: MultirateMPC(PLANT, np.eye(2), [[0.1]], solvers="CLARABEL"), "solvers"),
        (lambda: MultirateMPC(PLANT, np.eye(2), [[0.1]], multirate=True), "multirate"),
        (lambda: MultirateMPC(PLANT, np.eye(2), [[0.1]], backend=np.zeros(2)), "backend"),
        (lambda: InterpolatingController(SYS, 5, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W,
                                         lam=2.0), "gains"),
        (lambda: VehicleParameters(**{**VEH, "a11": "1"}), "a11"),
        (lambda: VehicleParameters.from_physical(**{**PHYS, "lf": 1e308}), "physical"),
        (lambda: ReferencePath(PATH_POINTS, quad_pieces=1e308), "quad_pieces"),
        (lambda: ReferencePath([[0, 1e308, -1e308, 1e308], [0, 1, 2, 3]]), "path points"),
        (lambda: FormationPotential(TARGETS, d="abc"), "d"),
        (lambda: FormationPotential([[0, 0], [1]]), "targets"),
        (lambda: FormationSetup(params=V, path=PATH, motion=FrameMotion(), potential=POT,
                                W=np.eye(2), k="1"), "k"),
        (lambda: FormationSetup(params="V", path=PATH, motion=FrameMotion(), potential=POT,
                                W=np.eye(2)), "params"),
        (lambda: rho_embedding(1.0, 25.0, np.ones(2)), "embedding"),
        (lambda: lambda_star("W", V), "W"),
        (lambda: robustness_bound("1", 1.0, 25.0, 2.0), "k"),
        (lambda: error_matrix(V, 1e-160), "v"),
        (lambda: simulate_formation(SETUP, X0, 0.02, method="bogus"), "method"),
        (lambda: simulate_formation(SETUP, X0, 0.02, t_eval=[]), "t_eval"),
        (lambda: simulate_formation(SETUP, X0, 0.02, n_eval=10 ** 9), "n_eval"),
        (lambda: lc.max_d_invariant_set(SYS, K_OK, X=UNSTABLE_X, eps=10 ** 400), "eps"),
    ]
    for k, (fn, word) in enumerate(cases):
        with pytest.raises(LpvError) as info:
            fn()
            pytest.fail(f"case {k} ({word!r}) was accepted")
        assert word in str(info.value), (k, word, str(info.value))


# ------------------------------------------------------------------ coverage of the public API
#: The packages whose public names this module must cover (``__all__``, or for the modules
#: without one every public callable they define).
PUBLIC_MODULES = ["lpvctrl", "lpvctrl.systems", "lpvctrl.discretize", "lpvctrl.lmi",
                  "lpvctrl.sets", "lpvctrl.mpc", "lpvctrl.interpolation", "lpvctrl.formation",
                  "lpvctrl.io", "lpvctrl.export"]
#: Public name -> the ``CASES`` key of the property (or regression test) exercising it here.
ENTRY_POINTS = {
    "lpvctrl.zoh": "zoh", "lpvctrl.euler": "euler",
    "lpvctrl.discretize_polytopic": "discretize_polytopic", "lpvctrl.css": "css",
    "lpvctrl.css_interpolation_error": "css_interpolation_error",
    "lpvctrl.hinf_state_feedback": "hinf_state_feedback",
    "lpvctrl.l2_gain": "l2_gain/l2_gain_analysis",
    "lpvctrl.l2_gain_analysis": "l2_gain/l2_gain_analysis",
    "lpvctrl.quadratic_stability": "lmi.quadratic_stability",
    "lpvctrl.Partition": "Partition", "lpvctrl.PiecewisePolytopicSystem":
        "PiecewisePolytopicSystem", "lpvctrl.UncertainSystem": "UncertainSystem",
    "lpvctrl.Polytope": "sets.Polytope", "lpvctrl.max_d_invariant_set": "max_d_invariant_set",
    "lpvctrl.verify_d_invariant": "verify_d_invariant", "lpvctrl.RobustMPC": "RobustMPC()",
    "lpvctrl.PiecewiseMPC": "PiecewiseMPC()",
    "lpvctrl.mpc.KothareProblem": "KothareProblem/SolverOptions",
    "lpvctrl.mpc.SolverOptions": "KothareProblem/SolverOptions",
    "lpvctrl.InterpolatingController": "InterpolatingController(sys, gains, ...)",
    "lpvctrl.systems.check_dt": "systems.check_dt/with_dt",
    "lpvctrl.lmi.affine_minimum": "lmi.core building blocks",
    "lpvctrl.lmi.cert_margin": "lmi.core building blocks",
    "lpvctrl.lmi.certify": "lmi.core building blocks",
    "lpvctrl.lmi.lmi_margin": "lmi.core building blocks",
    "lpvctrl.lmi.proven_pd": "lmi.core building blocks",
    "lpvctrl.lmi.sym_block": "lmi.core building blocks",
    "lpvctrl.lmi.sym_block_np": "lmi.core building blocks",
    "lpvctrl.lmi.exact_bound": "lmi.exact_bound/solve_verified",
    "lpvctrl.lmi.solve_verified": "lmi.exact_bound/solve_verified",
    "lpvctrl.lmi.Scaling": "hinf_state_feedback",
    "lpvctrl.lmi.auto_scaling": "lmi.auto_scaling/original_certificate",
    "lpvctrl.lmi.original_certificate": "lmi.auto_scaling/original_certificate",
    "lpvctrl.lmi.affine_vertices": "lmi.affine_vertices",
    "lpvctrl.sets.LinearProgram": "sets.LinearProgram/linprog_max",
    "lpvctrl.sets.linprog_max": "sets.LinearProgram/linprog_max",
    "lpvctrl.sets.plot_iterations": "sets.plot_sets/plot_iterations",
    "lpvctrl.sets.plot_sets": "sets.plot_sets/plot_iterations",
    "lpvctrl.mpc.MultirateMPC": "MultirateMPC()",
    "lpvctrl.mpc.input_rate_augmentation": "input_rate_augmentation",
    "lpvctrl.mpc.simulate": "mpc.simulate",
    "lpvctrl.interpolation.interpolation_design": "interpolation.interpolation_design",
    "lpvctrl.interpolation.design_ka": "interpolation.design_ka/kb/kc",
    "lpvctrl.interpolation.design_kb": "interpolation.design_ka/kb/kc",
    "lpvctrl.interpolation.design_kc": "interpolation.design_ka/kb/kc",
    "lpvctrl.interpolation.invariant_area_2d": "interpolation.invariant_area_2d",
    "lpvctrl.interpolation.extended_constraints":
        "interpolation.extended_system/extended_constraints/lemma44",
    "lpvctrl.interpolation.extended_system":
        "interpolation.extended_system/extended_constraints/lemma44",
    "lpvctrl.interpolation.lemma44_bound":
        "interpolation.extended_system/extended_constraints/lemma44",
    "lpvctrl.interpolation.lemma44_storage":
        "interpolation.extended_system/extended_constraints/lemma44",
    "lpvctrl.interpolation.remark41_gain": "interpolation.remark41_gain",
    "lpvctrl.interpolation.random_admissible_signals":
        "interpolation.simulate/random_admissible_signals",
    "lpvctrl.interpolation.simulate": "interpolation.simulate/random_admissible_signals",
    "lpvctrl.formation.error_certificate": "error_certificate",
    "lpvctrl.formation.error_matrix": "rho_embedding/lambda_star/error_matrix",
    "lpvctrl.formation.lambda_star": "rho_embedding/lambda_star/error_matrix",
    "lpvctrl.formation.rho_embedding": "rho_embedding/lambda_star/error_matrix",
    "lpvctrl.formation.OutputPerturbation": "FrameMotion/FormationPotential/OutputPerturbation",
    "lpvctrl.formation.FrameMotion": "FrameMotion/FormationPotential/OutputPerturbation",
    "lpvctrl.formation.FormationPotential": "FrameMotion/FormationPotential/OutputPerturbation",
    "lpvctrl.formation.robustness_bound": "robustness_bound",
    "lpvctrl.formation.ReferencePath": "ReferencePath",
    "lpvctrl.formation.FormationSetup": "FormationSetup",
    "lpvctrl.formation.simulate_formation": "simulate_formation",
    "lpvctrl.formation.VehicleParameters": "VehicleParameters",
    **{f"lpvctrl.formation.{n}": "formation helpers" for n in FORMATION_HELPERS},
    "lpvctrl.io.register_kind": "io.register_kind/register_dataclass",
    "lpvctrl.io.register_dataclass": "io.register_kind/register_dataclass",
    "lpvctrl.io.check_save_path": "io.save_design/load_design/check_save_path",
    "lpvctrl.io.save_design": "io.save_design/load_design/check_save_path",
    "lpvctrl.io.load_design": "io.save_design/load_design/check_save_path",
    "lpvctrl.export.export_law": "export.export_law/export_type1/export_gain_schedule",
    "lpvctrl.export.export_type1": "export.export_law/export_type1/export_gain_schedule",
    "lpvctrl.export.export_gain_schedule":
        "export.export_law/export_type1/export_gain_schedule",
    "lpvctrl.export.Type1Law": "export.export_law/export_type1/export_gain_schedule",
    "lpvctrl.export.GainScheduleLaw": "export.export_law/export_type1/export_gain_schedule",
}
#: Covered by tests/test_hostile_online.py (the on-line calls and the system constructor).
ONLINE = {"lpvctrl.PolytopicSystem", "lpvctrl.formation.inverse_control",
          "lpvctrl.formation.external_feedback", "lpvctrl.export.type1_reference_step"}
#: Not entry points: results and records the library returns (their constructors are
#: called by the library on validated data), a Protocol, a no-argument query.
#: Entry points whose hostile-input tests live in the module of their feature.
COVERED_ELSEWHERE = {
    # tests/test_lmi_formation.py::test_hostile_arguments_are_refused_naming_them
    "lpvctrl.lmi.formation_deflated",
    # tests/test_sim_contract.py::test_simulate_validates_its_arguments (and the contract test)
    "lpvctrl.simulate", "lpvctrl.StateFeedback", "lpvctrl.Tracking", "lpvctrl.SampledPlant",
    # tests/test_export_c.py::test_type1_law_of_a_design_and_only_of_a_design
    "lpvctrl.export.type1_law",
    # tests/test_sets_projection.py (a non-Polytope is refused)
    "lpvctrl.sets.plot_polytope",
    # tests/test_plotting.py::test_plot_ellipsoid_refuses_bad_arguments
    "lpvctrl.sets.plot_ellipsoid",
    # tests/test_sign_convention.py
    "lpvctrl.systems.check_loop_stable",
    # tests/test_interop.py (hostile systems and gains)
    "lpvctrl.as_gain", "lpvctrl.as_polytopic", "lpvctrl.closed_loop",
    # tests/test_formation_controller.py::test_controller_validates_its_arguments
    "lpvctrl.formation.FormationController", "lpvctrl.formation.vehicle_plant",
    "lpvctrl.formation.perturbation_signal",
}
NOT_ENTRY_POINTS = {
    "lpvctrl.Controller", "lpvctrl.StepRecord", "lpvctrl.Trajectory",
    "lpvctrl.HinfDesign", "lpvctrl.lmi.Bound", "lpvctrl.lmi.Certificate",
    "lpvctrl.lmi.SolveReport", "lpvctrl.lmi.QuadraticStability", "lpvctrl.lmi.solver_path",
    "lpvctrl.sets.InvariantSetResult", "lpvctrl.sets.ProjectionResult",
    "lpvctrl.mpc.GainEvent", "lpvctrl.mpc.MPCSolution", "lpvctrl.mpc.PiecewiseSolution",
    "lpvctrl.mpc.SimResult", "lpvctrl.interpolation.InterpolationDesign",
    "lpvctrl.interpolation.GainDesign", "lpvctrl.interpolation.ExtendedSystem",
    "lpvctrl.interpolation.SimulationResult", "lpvctrl.formation.ErrorCertificate",
    "lpvctrl.formation.FrameState", "lpvctrl.formation.RobustnessBound",
    "lpvctrl.formation.FormationRun", "lpvctrl.formation.Potential",
    "lpvctrl.systems.VertexModel", "lpvctrl.systems.Cell",
}


def _public_names() -> dict[int, str]:
    """Every public callable of PUBLIC_MODULES (errors excluded), by object, first name."""
    import importlib
    import inspect

    out: dict[int, str] = {}
    for m in PUBLIC_MODULES:
        mod = importlib.import_module(m)
        names = getattr(mod, "__all__", None)
        if names is None:
            names = [n for n, o in vars(mod).items() if not n.startswith("_")
                     and getattr(o, "__module__", None) == m]
        for n in names:
            o = getattr(mod, n)
            if not callable(o) or (inspect.isclass(o) and issubclass(o, BaseException)):
                continue
            out.setdefault(id(o), f"{m}.{n}")
    return out


def test_every_public_entry_point_is_classified():
    """A new public function fails here until it has a hostile property (or is classified)."""
    names = set(_public_names().values())
    tables = set(ENTRY_POINTS) | ONLINE | NOT_ENTRY_POINTS | COVERED_ELSEWHERE
    assert not names - tables, f"public names without a hostile-input property: " \
                               f"{sorted(names - tables)}"
    assert not tables - names, f"stale names in the coverage tables: {sorted(tables - names)}"


def _max_examples(test) -> int | None:
    s = getattr(test, "_hypothesis_internal_use_settings", None)
    return None if s is None else s.max_examples


#: The docs table (docs/product.md, "Trust at the edges") lists these tests.
DOC_PAGE = os.path.join(os.path.dirname(__file__), os.pardir, "docs", "product.md")


def test_docs_table_matches_the_properties():
    """Every row of the table in docs/product.md names a test of this module and its
    max_examples; every property test of the module is in the table."""
    text = open(DOC_PAGE, encoding="utf-8").read()
    rows = re.findall(r"^\| `(test_\w+)` \| ([^|]+) \| (\d+|regression) \|", text, re.M)
    assert rows, "no table rows found in docs/product.md"
    here = {n: f for n, f in globals().items() if n.startswith("test_") and callable(f)}
    documented = set()
    for name, _, n in rows:
        assert name in here, f"docs/product.md names {name}, which is not in this module"
        want = _max_examples(here[name])
        assert str(want) == n or (want is None and n == "regression"), (name, want, n)
        documented.add(name)
    properties = {n for n, f in here.items() if _max_examples(f) is not None}
    assert properties <= documented, sorted(properties - documented)


def test_zz_every_entry_point_was_exercised():
    """Runs last (file order): every ENTRY_POINTS key got generated cases (a key whose
    property did not run, or ran no example, fails); prints the counts (``-s``)."""
    print("\nhostile cases per entry point:")
    for k, v in sorted(CASES.items()):
        print(f"  {k:60s} {v}")
    print("calls that succeeded (verified), per test:")
    for k, v in sorted(SUCCEEDED.items()):
        print(f"  {k:48s} {v}")
    if not CASES:
        pytest.skip("run together with the property tests above")
    keys = set(ENTRY_POINTS.values()) | {f"cli {c}".strip() for c, _ in CLI_KINDS}
    missing = sorted(k for k in keys if CASES[k] == 0)
    assert not missing, f"no hostile case ran for {missing}"
