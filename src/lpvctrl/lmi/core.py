"""The verified LMI engine.

Every LMI is assembled from its lower-triangular blocks (the upper part is the transpose, so the
matrix is symmetric by construction — cvxpy's ``>>`` would otherwise constrain only the
symmetric part), solved along a solver path, and **re-verified**: the minimum eigenvalue of each
LMI at the returned numbers is computed in numpy. A solution whose check fails is never
returned; :class:`~lpvctrl.errors.InfeasibleError` / :class:`~lpvctrl.errors.SolverError`
carry the solver statuses and the worst margin instead.

The margin of a symmetric matrix ``M`` is ``λmin(D^{-1/2} M D^{-1/2})`` with ``D = diag(M)``
(Jacobi scaling). A congruence preserves the inertia, so its sign is exactly the sign of
``λmin(M)``, while its size is independent of how the rows are scaled — which matters for the
badly conditioned data of the pressurizer (B1 ~ 1e-5, C = 1e3).
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from ..errors import InfeasibleError, SolverError

#: Margin imposed inside the SDP (``M ⪰ LMI_MARGIN·I`` on the scaled problem).
LMI_MARGIN = 1e-9
#: A returned LMI passes the check when its Jacobi-scaled λmin is ≥ −CERT_TOL.
CERT_TOL = 1e-7
#: Relative asymmetry tolerated in a numeric LMI before it is symmetrized for the check.
SYM_TOL = 1e-9

_OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
_INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


def _full_rows(blocks: Sequence[Sequence], convert) -> list[list]:
    """Rows of the symmetric block matrix whose lower triangle is ``blocks``.

    ``convert`` maps a given block to the type being assembled; diagonal blocks are
    symmetrized, upper blocks are the transposes of the lower ones.
    """
    n = len(blocks)
    rows = []
    for i in range(n):
        row = []
        for j in range(n):
            if j < i:
                row.append(convert(blocks[i][j]))
            elif j == i:
                row.append(_symmetrize_diag(convert(blocks[i][i])))
            else:
                row.append(convert(blocks[j][i]).T)
        rows.append(row)
    return rows


def sym_block(blocks: Sequence[Sequence]) -> cp.Expression:
    """Symmetric block matrix from its lower triangle.

    Parameters
    ----------
    blocks : list of lists
        ``blocks[i][j]`` for ``j <= i`` (entries with ``j > i`` are ignored and may be omitted
        or ``None``). Each block is a numpy array or a cvxpy expression.

    Returns
    -------
    cvxpy.Expression
        ``[[B00, B10ᵀ, …], [B10, B11, …], …]``, symmetric by construction.
    """
    return cp.bmat(_full_rows(blocks, lambda b: b))


def _symmetrize_diag(b):
    if isinstance(b, cp.Variable) and b.is_symmetric():
        return b
    return 0.5 * (b + b.T)


def sym_block_np(blocks: Sequence[Sequence]) -> np.ndarray:
    """Numeric twin of :func:`sym_block` (used by certificates)."""
    return np.block(_full_rows(blocks, lambda b: np.atleast_2d(np.asarray(b, dtype=float))))


def lmi_margin(M: np.ndarray) -> float:
    """Jacobi-scaled minimum eigenvalue of a symmetric matrix (same sign as ``λmin(M)``).

    A negative diagonal entry makes the matrix indefinite: −1 is returned (what the Jacobi
    scaling by ``|d|`` gives on that entry). A zero diagonal entry with a zero row and column
    makes it singular: the margin is ``min(0, margin of the rest)``; with a nonzero entry in that
    row it is indefinite and a negative value is returned. The sign is exact in every case.
    """
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        return -np.inf
    scale = max(1.0, float(np.abs(M).max()))
    asym = float(np.abs(M - M.T).max()) / scale
    if asym > SYM_TOL:
        raise ValueError(f"LMI matrix is not symmetric (relative asymmetry {asym:.3g})")
    M = 0.5 * (M + M.T)
    d = np.diag(M).copy()
    if np.any(d < 0):
        return -1.0
    zero = d == 0
    if np.any(zero):
        off = float(np.abs(M[zero]).max())
        if off > 0:  # a zero diagonal with a nonzero entry in its row: indefinite
            return -off / scale
        keep = ~zero
        return min(0.0, lmi_margin(M[np.ix_(keep, keep)])) if keep.any() else 0.0
    s = 1.0 / np.sqrt(d)
    return float(np.linalg.eigvalsh(M * s[:, None] * s[None, :])[0])


@dataclass
class Certificate:
    """Margins of named LMIs at a numeric solution.

    ``ok`` holds when every margin is ≥ −tol and every matrix named in ``strict`` is positive
    definite (margin > 0), e.g. a Lyapunov matrix.
    """

    margins: dict[str, float] = field(default_factory=dict)
    tol: float = CERT_TOL
    strict: tuple[str, ...] = ()

    @property
    def worst(self) -> float:
        return min(self.margins.values()) if self.margins else np.inf

    @property
    def worst_name(self) -> str | None:
        return min(self.margins, key=self.margins.get) if self.margins else None

    @property
    def ok(self) -> bool:
        if not self.margins:
            return False  # nothing was checked: nothing is certified
        missing = [n for n in self.strict if n not in self.margins]
        if missing:
            raise KeyError(f"strict LMI names {missing} are not among the checked matrices")
        if any(self.margins[n] <= 0 for n in self.strict):
            return False
        return self.worst >= -self.tol

    def __repr__(self) -> str:
        return f"Certificate(ok={self.ok}, worst={self.worst:.3e} at {self.worst_name!r})"


def certify(matrices: dict[str, np.ndarray], tol: float = CERT_TOL,
            strict: Sequence[str] = ()) -> Certificate:
    """Certificate of a dict of numeric LMI matrices (see :class:`Certificate`)."""
    return Certificate({k: lmi_margin(M) for k, M in matrices.items()}, tol, tuple(strict))


def default_solver_path() -> list[str]:
    """MOSEK first when importable and licensed, then Clarabel, then SCS."""
    path = []
    if importlib.util.find_spec("mosek") is not None and "MOSEK" in cp.installed_solvers():
        try:  # a licence check costs one tiny solve; skip MOSEK when unlicensed
            x = cp.Variable()
            cp.Problem(cp.Minimize(x), [x >= 0]).solve(solver="MOSEK")
            path.append("MOSEK")
        except Exception:  # noqa: BLE001 - any licence/installation failure means "not usable"
            pass
    installed = cp.installed_solvers()
    path += [s for s in ("CLARABEL", "SCS") if s in installed]
    return path


_SOLVER_OPTS = {
    "CLARABEL": dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, max_iter=500),
    "SCS": dict(eps_abs=1e-9, eps_rel=1e-9, max_iters=200_000),
    "MOSEK": {},
}

_SOLVER_PATH: list[str] | None = None


def solver_path() -> list[str]:
    global _SOLVER_PATH
    if _SOLVER_PATH is None:
        _SOLVER_PATH = default_solver_path()
    return list(_SOLVER_PATH)


@dataclass
class SolveReport:
    """What happened on the way to a verified solution."""

    solver: str | None = None
    status: str | None = None
    solve_time: float = 0.0  # the solver's own reported time, s
    wall_time: float = 0.0
    attempts: list[tuple[str, str]] = field(default_factory=list)
    certificate: Certificate | None = None
    iterations: int | None = None


def solve_verified(problem: cp.Problem, check: Callable[[], Certificate],
                   solvers: Sequence[str] | None = None, what: str = "LMI problem",
                   solver_opts: dict | None = None) -> SolveReport:
    """Solve along the solver path until a solution passes ``check``.

    Parameters
    ----------
    problem : cvxpy.Problem
    check : callable
        Called after a solve with an OK status; reads the variables' values and returns the
        :class:`Certificate` in the problem's original coordinates.
    solvers : list of str, optional
        Solver path (default :func:`solver_path`).
    what : str
        Name of the problem for error messages.

    Raises
    ------
    InfeasibleError
        Every solver reported infeasibility, or returned a solution that failed its check.
    SolverError
        Every solver failed otherwise (exception, NaN, iteration limit).
    """
    rep = SolveReport()
    solvers = list(solvers) if solvers is not None else solver_path()
    worst = None
    infeasible_seen = False
    t_all = time.perf_counter()
    for s in solvers:
        opts = dict(_SOLVER_OPTS.get(s, {}))
        if solver_opts:
            opts.update(solver_opts.get(s, {}))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                problem.solve(solver=s, **opts)
        except cp.error.SolverError as exc:
            rep.attempts.append((s, f"solver error: {exc}"))
            continue
        except Exception as exc:  # noqa: BLE001 - a crashing solver is one failed attempt
            rep.attempts.append((s, f"{type(exc).__name__}: {exc}"))
            continue
        status = problem.status
        stats = problem.solver_stats
        rep.solve_time += float(getattr(stats, "solve_time", 0.0) or 0.0)
        if status in _INFEASIBLE_STATUSES:
            infeasible_seen = True
            rep.attempts.append((s, status))
            continue
        if status not in _OK_STATUSES:
            rep.attempts.append((s, str(status)))
            continue
        try:
            cert = check()
        except (TypeError, ValueError, np.linalg.LinAlgError) as exc:
            rep.attempts.append((s, f"{status}, check failed to evaluate: {exc}"))
            continue
        rep.attempts.append((s, f"{status}, worst margin {cert.worst:.3e}"))
        if cert.ok:
            rep.solver, rep.status, rep.certificate = s, status, cert
            rep.wall_time = time.perf_counter() - t_all
            return rep
        worst = cert.worst if worst is None else max(worst, cert.worst)
    rep.wall_time = time.perf_counter() - t_all
    trail = "; ".join(f"{s}: {st}" for s, st in rep.attempts)
    if infeasible_seen or worst is not None:
        exc = InfeasibleError(
            f"{what} is infeasible or its solution failed verification ({trail})",
            status=rep.attempts[-1][1] if rep.attempts else None,
            margin=worst,
        )
    else:
        exc = SolverError(f"{what}: every solver failed ({trail})",
                          status=rep.attempts[-1][1] if rep.attempts else None,
                          attempts=rep.attempts)
    exc.solve_time = rep.solve_time   # the solvers' own time spent on the failed attempts
    raise exc
