"""Quadratic (common-Lyapunov) stability of polytopic / affine LPV families.

Continuous time: find ``W ≻ 0`` with ``A_iᵀ W + W A_i ≺ 0`` at every vertex; discrete time:
``A_iᵀ W A_i − W ≺ 0``. For an affine family ``A(ρ) = A0 + Σ ρ_k A_k`` over a box or polytope of
ρ the vertex conditions are necessary and sufficient for a common W (convexity in ρ). This is
the certificate W of Assumption 2.1 / (2.45) for the internal dynamics of Chapter 2.
"""

from __future__ import annotations

import itertools
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._validation import as_matrix, flag, option, real_number
from ..errors import ArgumentError, DimensionError
from ..systems import as_polytopic
from .core import Certificate, SolveReport, certify, formation_deflated, solve_verified


@dataclass
class QuadraticStability:
    """A verified common Lyapunov matrix ``W`` (``V = eᵀ W e``) for a family of matrices.

    Attributes
    ----------
    W : ndarray
    decay : float
        Certified decay rate: ``A_iᵀW + WA_i ⪯ −2·decay·W`` (continuous) or
        ``A_iᵀ W A_i ⪯ (1 − decay) W`` (discrete), at every vertex.
    lambda_max, lambda_min : float
        Extreme eigenvalues of W.
    certificate : Certificate
    """

    W: np.ndarray
    decay: float
    lambda_max: float
    lambda_min: float
    certificate: Certificate
    report: SolveReport = field(repr=False)

    def __repr__(self) -> str:
        return (f"QuadraticStability(n={self.W.shape[0]}, decay={self.decay:.4g}, "
                f"cond(W)={self.lambda_max / self.lambda_min:.4g}, "
                f"certificate {'ok' if self.certificate.ok else 'FAILED'})")


def affine_vertices(A0, terms: Sequence, bounds: Sequence[tuple[float, float]] | None = None,
                    points=None) -> list[np.ndarray]:
    """Vertices of ``A(ρ) = A0 + Σ_k ρ_k A_k``.

    Parameters
    ----------
    A0 : array
    terms : list of arrays ``A_k``
    bounds : list of (lo, hi), optional
        Box of ρ: all ``2^p`` corners are returned.
    points : (n_points, p) array, optional
        Vertices of a general polytope of ρ instead of a box.

    Returns
    -------
    list of arrays
        ``A(ρ)`` at every corner of the box or at every point, in that order.

    Raises
    ------
    DimensionError
        ``A0`` not a square real finite matrix, a term of another shape, bounds or points of
        the wrong size, or vertices that overflow.
    ArgumentError
        Both or neither of ``bounds`` and ``points`` given, or a list argument of the wrong
        kind.
    """
    A0 = as_matrix(A0, "A0")
    if A0.shape[0] != A0.shape[1]:
        # A(ρ) is a system matrix: its vertices feed the stability LMIs of this module
        raise DimensionError(f"A0 must be square (the system matrix A(ρ)), got shape "
                             f"{A0.shape}")
    terms = _matrix_list(terms, "terms")
    terms = [as_matrix(t, f"terms[{k}]", A0.shape) for k, t in enumerate(terms)]
    if (bounds is None) == (points is None):
        raise ArgumentError("give exactly one of bounds (a box) or points (polytope vertices)")
    if bounds is not None:
        # one (lo, hi) row per parameter: a (p, 2) real finite matrix
        box = as_matrix(bounds, "bounds", (None, 2))
        if box.shape[0] != len(terms):
            raise DimensionError(f"{box.shape[0]} bounds for {len(terms)} parameters")
        pts = list(itertools.product(*[(lo, hi) for lo, hi in box]))
    else:
        pts = as_matrix(points, "points", (None, len(terms)))
        if pts.shape[0] == 0:
            raise DimensionError("points is empty")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
        out = [A0 + sum(r * T for r, T in zip(p, terms, strict=True)) for p in pts]
    if not all(np.all(np.isfinite(V)) for V in out):
        raise DimensionError("the vertices A0 + Σ ρ_k A_k overflow the float range (terms "
                             "and bounds/points too large)")
    return out


def _matrix_list(value, name: str) -> list:
    """A list (or tuple, or 3-D array) of matrices; refuses scalars, strings, dicts, None."""
    if isinstance(value, np.ndarray) and value.ndim == 3:
        return list(value)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise DimensionError(f"{name} must be a list of matrices, got {type(value).__name__}")
    return list(value)


def quadratic_stability(vertices, continuous: bool | str = "auto", decay: float = 0.0,
                        normalize: str = "min_cond", solvers=None) -> QuadraticStability:
    """Find a common Lyapunov matrix for every matrix in ``vertices``.

    Parameters
    ----------
    vertices : list of (n, n) arrays, or a system
        The matrices ``A_i``; or a system — a :class:`~lpvctrl.systems.PolytopicSystem`,
        python-control / scipy.signal state-space models or a list of them (see
        :func:`~lpvctrl.systems.as_polytopic`) — whose vertex state matrices are tested (for a
        closed loop pass ``sys.closed_loop(K)``).
    continuous : bool or "auto"
        Continuous-time (Hurwitz) or discrete-time (Schur) test. ``"auto"`` (default): the
        system's own time domain (``dt``) for a system, continuous time for plain matrices.
        An explicit value that contradicts a system's ``dt`` is refused.
    decay : float
        Required decay rate (see :class:`QuadraticStability`); 0 asks for strict stability
        only (a tiny margin is imposed and verified).
    normalize : {"min_cond", "min_trace"}
        ``W ⪰ I`` and minimize ``λmax(W)`` (best conditioned W, as for (2.45)) or trace(W).
    solvers : list of str, optional
        Conic solver path (default :func:`~lpvctrl.lmi.core.solver_path`).

    Returns
    -------
    QuadraticStability
        The verified ``W``, the certified decay and the extreme eigenvalues of ``W``.

    Raises
    ------
    InfeasibleError
        No common quadratic Lyapunov function exists (to solver accuracy).
    DimensionError
        ``vertices`` empty, not square of one size, or not finite; ``decay`` negative, not
        finite, or ``>= 1`` in discrete time.
    ArgumentError
        ``continuous`` not a bool or ``"auto"``, or contradicting the system's ``dt``; an
        unknown ``normalize``.

    Examples
    --------
    >>> A1 = np.array([[0.5, 0.1], [0.0, 0.6]])
    >>> A2 = np.array([[0.6, 0.0], [0.1, 0.5]])
    >>> q = quadratic_stability([A1, A2], continuous=False)
    >>> q.certificate.ok, q.W.shape
    (True, (2, 2))
    >>> bool(q.lambda_min >= 1 - 1e-6)   # normalized W ⪰ I
    True
    """
    if isinstance(continuous, str) and continuous == "auto":
        continuous = None
    elif not isinstance(continuous, (bool, np.bool_)):
        raise ArgumentError(f"continuous must be True, False or 'auto', got {continuous!r}"[:200])
    if not isinstance(vertices, (list, tuple, np.ndarray, str, bytes)) or (
            isinstance(vertices, (list, tuple)) and len(vertices) > 0
            and not isinstance(vertices[0], (list, tuple, np.ndarray, numbers.Number))):
        # a system (or a list of state-space models): its vertex state matrices
        try:
            sys = as_polytopic(vertices, "vertices", discrete=False)
        except ArgumentError:
            sys = None  # not a system: the matrix-list checks below name the problem
        if sys is not None:
            if continuous is not None and bool(continuous) != (sys.dt is None):
                raise ArgumentError(
                    f"continuous={bool(continuous)} contradicts the system's dt={sys.dt}: "
                    "leave continuous='auto'")
            continuous = sys.dt is None
            vertices = list(sys.A)
    if continuous is None:
        continuous = True
    vertices = _matrix_list(vertices, "vertices")
    if len(vertices) == 0:
        raise DimensionError("vertices is empty")
    V = [as_matrix(A, f"vertices[{i}]") for i, A in enumerate(vertices)]
    n = V[0].shape[0]
    for i, A in enumerate(V):
        if A.shape != (n, n) or n == 0:
            raise DimensionError(f"vertices[{i}] has shape {A.shape}, expected ({n}, {n})")
    continuous = flag(continuous, "continuous")
    option(normalize, "normalize", ("min_cond", "min_trace"))
    decay = real_number(decay, "decay")
    if not (np.isfinite(2.0 * decay) and decay >= 0):  # 2·decay enters the LMI
        raise ArgumentError(f"decay must be >= 0 and finite, got {decay}")
    if not continuous and decay >= 1:
        raise ArgumentError(f"a discrete-time decay must be in [0, 1), got {decay}")
    eps = 1e-6
    W = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [W >> np.eye(n), W << t * np.eye(n)]
    for A in V:
        if continuous:
            L = A.T @ W + W @ A + 2 * decay * W
            cons.append(-(L + L.T) / 2 >> eps * np.eye(n))
        else:
            M = cp.bmat([[(1 - decay) * W, (W @ A).T], [W @ A, W]])
            cons.append((M + M.T) / 2 >> eps * np.eye(2 * n))
    obj = cp.Minimize(t if normalize == "min_cond" else cp.trace(W))
    prob = cp.Problem(obj, cons)

    def check() -> Certificate:
        Wv = 0.5 * (W.value + W.value.T)
        aW = np.abs(Wv)
        mats = {"W>0": Wv}
        # each Lyapunov matrix deflated by the round-off of forming it (the products with A,
        # chains of length 2n, and the terms), so the proof is of the exact matrix
        for i, A in enumerate(V):
            aA = np.abs(A)
            if continuous:
                M = -(A.T @ Wv + Wv @ A + 2 * decay * Wv)
                absM = aA.T @ aW + aW @ aA + 2 * decay * aW
            else:
                M = (1 - decay) * Wv - A.T @ Wv @ A
                absM = (1 - decay) * aW + aA.T @ aW @ aA
            mats[f"lyap[{i}]"] = formation_deflated(M, absM, 2 * n + 4)
        return certify(mats, strict=tuple(mats))

    rep = solve_verified(prob, check, solvers=solvers, what="quadratic stability LMI")
    Wv = 0.5 * (W.value + W.value.T)
    ev = np.linalg.eigvalsh(Wv)
    return QuadraticStability(Wv, decay, float(ev[-1]), float(ev[0]), rep.certificate, rep)
