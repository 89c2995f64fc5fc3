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

import os
import sys
from dataclasses import dataclass

import highspy
import numpy as np
from scipy.optimize import linprog

from ..errors import SolverError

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


_BANNER_DONE = False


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
    """

    total_solves = 0

    def __init__(self, A, b, lb=None, ub=None):
        A = np.asarray(A, dtype=float)
        b = np.asarray(b, dtype=float).reshape(-1)
        if A.ndim != 2 or A.shape[0] != b.shape[0]:
            raise ValueError(f"A has shape {A.shape} and b has {b.shape[0]} entries")
        self.n = A.shape[1]
        self.m = 0
        self.n_solves = 0
        h = _new_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("presolve", "off")
        h.setOptionValue("solver", "simplex")
        # primal simplex: after a cost change the previous basis stays primal feasible
        h.setOptionValue("simplex_strategy", 4)
        # tight tolerances: Algorithm 1 decides c > ε with ε ~ 1e-9
        h.setOptionValue("primal_feasibility_tolerance", LP_TOL)
        h.setOptionValue("dual_feasibility_tolerance", LP_TOL)
        lb = np.full(self.n, -INF) if lb is None else np.asarray(lb, dtype=float)
        ub = np.full(self.n, INF) if ub is None else np.asarray(ub, dtype=float)
        h.addVars(self.n, lb, ub)
        h.changeObjectiveSense(highspy.ObjSense.kMaximize)
        self._h = h
        self._idx = np.arange(self.n, dtype=np.int32)
        self.add_rows(A, b)

    def add_rows(self, A, b) -> None:
        """Append the rows ``A x ≤ b`` to the model (the basis is kept)."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.asarray(b, dtype=float).reshape(-1)
        k = A.shape[0]
        if k == 0:
            return
        if A.shape[1] != self.n:
            raise ValueError(f"rows have {A.shape[1]} columns, expected {self.n}")
        starts = np.arange(0, k * self.n, self.n, dtype=np.int32)
        idx = np.tile(self._idx, k)
        self._h.addRows(k, np.full(k, -INF), b, k * self.n, starts, idx, A.reshape(-1))
        self.m += k

    def set_row_upper(self, j: int, value: float) -> None:
        """Change the right-hand side of row ``j`` (``INF`` removes the row's effect)."""
        self._h.changeRowBounds(int(j), -INF, float(value))

    def maximize(self, c) -> LPResult:
        """Solve ``max cᵀx`` over the current feasible set (warm start from the last basis)."""
        c = np.asarray(c, dtype=float).reshape(-1)
        h = self._h
        h.changeColsCost(self.n, self._idx, c)
        h.run()
        self.n_solves += 1
        LinearProgram.total_solves += 1
        st = h.getModelStatus()
        if st == _MS.kOptimal:
            sol = h.getSolution()
            x = np.array(sol.col_value)
            return LPResult("optimal", float(c @ x), x)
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
            return LPResult("optimal", float(c @ x), x)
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


def linprog_max(c, A, b, lb=None, ub=None) -> LPResult:
    """``max cᵀx`` s.t. ``A x ≤ b`` with :func:`scipy.optimize.linprog` (independent reference).

    A new model every call: the reference for tests and the naive baseline of the benchmark.
    """
    n = len(c)
    bounds = [(None if lb is None else lb[i], None if ub is None else ub[i]) for i in range(n)]
    r = linprog(-np.asarray(c, dtype=float), A_ub=A, b_ub=b, bounds=bounds, method="highs")
    if r.status == 0:
        return LPResult("optimal", float(-r.fun), np.asarray(r.x))
    if r.status == 3:
        return LPResult("unbounded", np.inf, None)
    if r.status == 2:
        return LPResult("infeasible", -np.inf, None)
    raise SolverError(f"linprog failed: {r.message}", status=str(r.status))
