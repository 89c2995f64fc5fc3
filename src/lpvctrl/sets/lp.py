"""Fast repeated small linear programs over a fixed polyhedron ``{x | A x ≤ b}``.

Algorithm 1 (thesis 4.3), redundancy removal and support-function refinement all solve many
LPs that share the feasible set and differ only in the cost (and occasionally in one row
bound, or by appended rows). :class:`LinearProgram` keeps **one** HiGHS model (``highspy``) and
changes only costs, row bounds or appends rows, so every solve warm-starts from the previous
basis and no model is rebuilt.

Measured on this project's 16-D extended system (see ``lpvctrl bench``): a warm-started
``highspy`` solve of a 16-variable, ~100-row LP takes tens of µs, whereas
``scipy.optimize.linprog(method="highs")`` rebuilds and re-validates the model each call and
costs ~1–3 ms; hence ``highspy`` is the engine and :func:`linprog_max` (scipy) is kept as the
independent reference (tests) and as the naive baseline (benchmark).
"""

from __future__ import annotations

import numbers
import os
import sys
from dataclasses import dataclass

import highspy
import numpy as np
from scipy.optimize import linprog

from .._validation import as_real_array
from ..errors import ArgumentError, DimensionError, SolverError

#: HiGHS treats bounds of magnitude ≥ this as infinite.
INF = highspy.kHighsInf

_MS = highspy.HighsModelStatus

#: Primal/dual feasibility tolerance given to HiGHS (its default, 1e-7, is coarser than ε).
LP_TOL = 1e-10


@dataclass
class LPResult:
    """Outcome of one maximization ``max cᵀx`` over ``{A x ≤ b}``.

    Attributes
    ----------
    status : {"optimal", "unbounded", "infeasible"}
    value : float
        Optimal value; ``+inf`` when unbounded, ``-inf`` when infeasible.
    x : ndarray or None
        A maximizer (None unless optimal).
    """

    status: str
    value: float
    x: np.ndarray | None

    def __repr__(self) -> str:
        at = "" if self.x is None else f", n={len(self.x)}"
        return f"LPResult(status={self.status!r}, value={self.value:.6g}{at})"


_BANNER_DONE = False


def _dot(c: np.ndarray, x: np.ndarray) -> float:
    """``cᵀx``, ±inf when it exceeds the float range but never NaN.

    Formed as ``max|c| · ((c / max|c|)ᵀ x)``: the products of a cost of 1e308 at ``|x| > 1``
    would overflow with opposite signs (inf − inf = NaN); scaled, only the final product can
    overflow, to an infinity of the right sign (the callers check it: verify_d_invariant
    refuses it naming K)."""
    with np.errstate(over="ignore", invalid="ignore"):
        v = float(c @ x)
        if np.isfinite(v):  # the ordinary case, bit for bit the plain product
            return v
        cmax = float(np.max(np.abs(c)))
        return float(cmax * float((c / cmax) @ x))


def _complex(value) -> bool:
    try:
        return bool(np.iscomplexobj(value))
    except (TypeError, ValueError):  # ragged nesting: as_real_array names the problem
        return False


def _real(value, name: str, ndim: int) -> np.ndarray:
    """``value`` as a real float array of ``ndim`` dimensions (1-D: flattened), finite.

    The rules of :func:`lpvctrl._validation.as_real_array`: booleans, strings (also ``"1.5"``),
    complex numbers, ``None`` and ragged nesting are refused, not converted.
    """
    if _complex(value):  # the message of this module since before as_real_array
        raise DimensionError(f"{name} is complex; expected real numbers")
    arr = as_real_array(value, name, "array")
    arr = np.atleast_2d(arr) if ndim == 2 else arr.reshape(-1)
    if arr.ndim != ndim:
        raise DimensionError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} contains NaN or inf")
    return arr


def _bounds(value, name: str, n: int, default: float) -> np.ndarray:
    """Variable bounds: ``None`` → all ``default``; ±inf allowed, NaN not."""
    if value is None:
        return np.full(n, default)
    if _complex(value):
        raise DimensionError(f"{name} is complex; expected real numbers")
    arr = as_real_array(value, name, "vector").reshape(-1)
    if arr.shape[0] != n:
        raise DimensionError(f"{name} has length {arr.shape[0]}, expected {n}")
    if np.any(np.isnan(arr)):
        raise DimensionError(f"{name} contains NaN")
    return arr


def _new_highs():
    """A Highs instance; the first one of a process prints a licence banner on the C-level
    stdout, which would land in the middle of CLI output and reports: it goes to /dev/null."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return highspy.Highs()
    _BANNER_DONE = True
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            return highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _unit_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows divided by their own norm unless already unit (to rounding) or zero.

    The norm is taken after division by the largest entry, so it neither under- nor
    overflows. Returns the rows, offsets and the positive factors they were divided by.
    """
    big = np.max(np.abs(A), axis=1) if A.size else np.zeros(A.shape[0])
    safe = np.where(big > 0, big, 1.0)
    As = A / safe[:, None]
    ns = np.linalg.norm(As, axis=1)
    with np.errstate(over="ignore"):
        nrm = big * ns
    unit = (big == 0) | (np.abs(nrm - 1.0) <= 1e-12)
    if unit.all():
        return A, b, np.ones(A.shape[0])
    A = A.copy()
    b = b.copy()
    scale = np.ones(A.shape[0])
    r = ~unit
    A[r] = As[r] / ns[r, None]
    with np.errstate(over="ignore"):
        b[r] = b[r] / safe[r] / ns[r]
        scale[r] = safe[r] * ns[r]
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(scale))):
        bad = int(np.flatnonzero(~(np.isfinite(b) & np.isfinite(scale)))[0])
        raise DimensionError(f"row {bad} of A is too small (or large) for its offset b[{bad}]: "
                             "the normalized offset leaves the float range")
    return A, b, scale


class LinearProgram:
    """A reusable HiGHS model of ``{x ∈ Rⁿ | A x ≤ b, lb ≤ x ≤ ub}``; maximize many costs.

    Parameters
    ----------
    A : (m, n) array
    b : (m,) array
    lb, ub : (n,) arrays, optional
        Variable bounds (default: free).

    Attributes
    ----------
    n_solves : int
        Number of LPs solved with this model.
    total_solves : int
        Class-wide count of LPs solved by all models (for LP-count reports).

    Notes
    -----
    Scale invariance: HiGHS drops matrix entries below ``1e-9`` and treats reduced costs below
    its dual tolerance as zero, so a row ``1e-12·aᵀx ≤ 1e-12·b`` or a cost ``1e-12·c`` would
    be solved as if it were zero. Every row that is not of unit norm is therefore passed to
    HiGHS divided by its own norm (:meth:`set_row_upper` takes the bound of the row *as
    given* and divides it the same way), and a cost with ``max|c|`` outside ``[1e-3, 1e3]``
    is divided by ``max|c|`` (the maximizer is unchanged; the value is ``cᵀx`` with the
    original ``c``). Unit rows and well-scaled costs are passed unchanged.
    """

    total_solves = 0

    def __init__(self, A, b, lb=None, ub=None):
        A = _real(A, "A", 2)
        b = _real(b, "b", 1)
        if A.shape[0] != b.shape[0]:
            raise DimensionError(f"A has shape {A.shape} and b has {b.shape[0]} entries")
        if A.shape[1] == 0:
            raise DimensionError(f"A has shape {A.shape}: an LP needs at least one variable")
        lb = _bounds(lb, "lb", A.shape[1], -INF)
        ub = _bounds(ub, "ub", A.shape[1], INF)
        if np.any(lb > ub):
            raise ArgumentError("lb exceeds ub for some variable")
        self.n = A.shape[1]
        self.m = 0
        self.n_solves = 0
        self._row_scale = np.ones(0)  # HiGHS row j = (given row j) / _row_scale[j]
        h = _new_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("presolve", "off")
        h.setOptionValue("solver", "simplex")
        # primal simplex: after a cost change the previous basis stays primal feasible
        h.setOptionValue("simplex_strategy", 4)
        # tight tolerances: Algorithm 1 decides c > ε with ε ~ 1e-9
        h.setOptionValue("primal_feasibility_tolerance", LP_TOL)
        h.setOptionValue("dual_feasibility_tolerance", LP_TOL)
        h.addVars(self.n, lb, ub)
        h.changeObjectiveSense(highspy.ObjSense.kMaximize)
        self._h = h
        self._idx = np.arange(self.n, dtype=np.int32)
        self.add_rows(A, b)

    def add_rows(self, A, b) -> None:
        """Append the rows ``A x ≤ b`` to the model (the basis is kept)."""
        A = _real(A, "A", 2)
        b = _real(b, "b", 1)
        k = A.shape[0]
        if k == 0 and b.shape[0] == 0:
            return
        if A.shape[1] != self.n:
            raise DimensionError(f"rows A have {A.shape[1]} columns, expected {self.n}")
        if b.shape[0] != k:
            raise DimensionError(f"A has {k} rows and b has {b.shape[0]} entries")
        A, b, scale = _unit_rows(A, b)
        starts = np.arange(0, k * self.n, self.n, dtype=np.int32)
        idx = np.tile(self._idx, k)
        self._h.addRows(k, np.full(k, -INF), b, k * self.n, starts, idx, A.reshape(-1))
        self._row_scale = np.concatenate([self._row_scale, scale])
        self.m += k

    def set_row_upper(self, j: int, value: float) -> None:
        """Change the right-hand side of row ``j`` (``INF`` removes the row's effect)."""
        if isinstance(j, bool | np.bool_) or not isinstance(j, numbers.Integral) or \
                not 0 <= j < self.m:
            raise ArgumentError(f"row index j = {j!r} out of range 0..{self.m - 1}")
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real) or \
                np.isnan(value) or value == -np.inf:
            raise ArgumentError(f"row bound value must be a real number or +inf, got {value!r}")
        value = float(value)
        scale = self._row_scale[j]
        if scale != 1.0:
            value = value / scale
        self._h.changeRowBounds(int(j), -INF, value)

    def maximize(self, c) -> LPResult:
        """Solve ``max cᵀx`` over the current feasible set (warm start from the last basis)."""
        c = _real(c, "c", 1)
        if c.shape[0] != self.n:
            raise DimensionError(f"cost c has length {c.shape[0]}, expected {self.n}")
        h = self._h
        cmax = float(np.max(np.abs(c)))
        # a tiny (huge) cost would be under (over) the dual tolerance scale: divide it out
        cs = c / cmax if cmax > 0 and not 1e-3 <= cmax <= 1e3 else c
        h.changeColsCost(self.n, self._idx, cs)
        h.run()
        self.n_solves += 1
        LinearProgram.total_solves += 1
        st = h.getModelStatus()
        if st == _MS.kUnbounded:
            # measured: the primal simplex (strategy 4, kept for its warm starts) reports a
            # bounded LP "unbounded" when its offsets are ≥ ~1e6 (the box |x| ≤ 2^20, max x1).
            # An unbounded answer is confirmed by the dual simplex from scratch.
            h.setOptionValue("simplex_strategy", 1)
            h.clearSolver()
            h.run()
            h.setOptionValue("simplex_strategy", 4)
            st = h.getModelStatus()
        if st == _MS.kOptimal:
            sol = h.getSolution()
            x = np.array(sol.col_value)
            return LPResult("optimal", _dot(c, x), x)
        if st == _MS.kUnbounded:
            return LPResult("unbounded", np.inf, None)
        if st == _MS.kInfeasible:
            return LPResult("infeasible", -np.inf, None)
        # ambiguous status (e.g. unbounded-or-infeasible, numerical trouble): retry from scratch
        h.clearSolver()
        h.run()
        st = h.getModelStatus()
        if st == _MS.kOptimal:
            x = np.array(h.getSolution().col_value)
            return LPResult("optimal", _dot(c, x), x)
        if st == _MS.kUnbounded:
            return LPResult("unbounded", np.inf, None)
        if st in (_MS.kInfeasible, _MS.kUnboundedOrInfeasible):
            # decide feasibility with a zero cost
            h.changeColsCost(self.n, self._idx, np.zeros(self.n))
            h.run()
            st0 = h.getModelStatus()
            if st0 == _MS.kInfeasible:
                return LPResult("infeasible", -np.inf, None)
            if st0 == _MS.kOptimal:
                return LPResult("unbounded", np.inf, None)
        raise SolverError(f"HiGHS returned status {h.modelStatusToString(st)!r}",
                          status=h.modelStatusToString(st))

    def value(self, c) -> float:
        """Shorthand: the optimal value of ``max cᵀx`` (±inf for unbounded/infeasible)."""
        return self.maximize(c).value

    def __repr__(self) -> str:
        return f"LinearProgram(n={self.n}, rows={self.m}, solves={self.n_solves}, engine=HiGHS)"


def linprog_max(c, A, b, lb=None, ub=None) -> LPResult:
    """``max cᵀx`` s.t. ``A x ≤ b`` with :func:`scipy.optimize.linprog` (independent reference).

    A new model every call: the reference for tests and the naive baseline of the benchmark.
    Rows are divided by their own norms first, as in :class:`LinearProgram`: HiGHS (behind
    ``linprog``) drops matrix entries below 1e-9, so a row ``7.8e-10·x₁ ≤ 0`` was solved as
    ``0 ≤ 0`` and an infeasible maximizer returned.
    """
    c = _real(c, "c", 1)
    A = _real(A, "A", 2)
    b = _real(b, "b", 1)
    n = len(c)
    if n == 0:  # scipy's linprog raises a raw ValueError on an empty cost
        raise DimensionError("cost c is empty: the LP needs at least one variable")
    if A.shape != (b.shape[0], n):
        raise DimensionError(f"A has shape {A.shape}, expected ({b.shape[0]}, {n}) for "
                             f"{b.shape[0]} offsets b and {n} costs c")
    lb = None if lb is None else _bounds(lb, "lb", n, -np.inf)
    ub = None if ub is None else _bounds(ub, "ub", n, np.inf)
    bounds = [(None if lb is None or not np.isfinite(lb[i]) else lb[i],
               None if ub is None or not np.isfinite(ub[i]) else ub[i]) for i in range(n)]
    A, b, _ = _unit_rows(A, b)
    r = linprog(-c, A_ub=A, b_ub=b, bounds=bounds, method="highs")
    if r.status == 0:
        # the value of the returned maximizer (-r.fun is the solver's, scaled: inf for a cost
        # of 1e20 and a finite x)
        x = np.asarray(r.x)
        return LPResult("optimal", _dot(c, x), x)
    if r.status == 3:
        return LPResult("unbounded", np.inf, None)
    if r.status == 2:
        return LPResult("infeasible", -np.inf, None)
    raise SolverError(f"linprog failed: {r.message}", status=str(r.status))
