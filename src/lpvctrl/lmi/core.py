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
badly conditioned data of the pressurizer (B1 ~ 1e-5, C = 1e3). The margin is *reported*; what
*decides* is a proof.

**What "certified" means.** A matrix passes only when it is proven positive definite: the
Cholesky factorization of ``H − τ(n) I`` (``H`` the Jacobi-scaled matrix, unit diagonal)
succeeds in floating point, with the strictly positive margin
``τ(n) = CERT_FLOOR + 16 n (n+1) u`` (``u`` the unit round-off). A successful floating-point
Cholesky of an ``n × n`` matrix ``G`` proves ``G + ΔG ⪰ 0`` for a perturbation of size
``‖ΔG‖ ≤ n (n+1) u · max diag(G)`` (the classical backward-error bound of the Cholesky
factorization); the factor 16 covers the round-off of the Jacobi scaling, and ``CERT_FLOOR``
is an absolute floor. So ``λmin(H) ≥ τ − ‖ΔH‖ > 0``: there is no negative tolerance anywhere.
That proves the matrix *as computed*. The round-off of computing it from the data and the
decision variables (``A Q + B2 K Q``) is bounded separately, entry by entry, and subtracted from
its diagonal before the proof (:func:`formation_deflated`, :func:`deflate_packed`) by every
certificate of the package — the H∞/ℓ2 BRL (4.3) and ellipsoid constraints, the
quadratic-stability LMIs, the Kothare and piecewise MPC LMIs: when the products cancel, that
round-off exceeds τ(n) by orders of magnitude (docs/lmi.md, "Round-off of forming the LMIs").

**Exact a-posteriori bounds.** With every other decision variable fixed, the LMIs of a
minimum-γ problem are affine in one scalar ``t`` (``γ²`` in the bounded-real lemma (4.3),
``γ`` in (3.10d)): ``M(t) = M(0) + t E`` with ``E ⪰ 0`` diagonal. :func:`exact_bound` computes
the smallest such ``t`` by a Schur complement (a symmetric eigenvalue problem) and returns the
first value above it, on a geometric ladder of relative steps, that passes the proven test. The
reported bound is therefore the smallest value that the returned decision variables provably
satisfy, whatever slack or infeasibility the solver's own ``t`` had.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._validation import as_real_array, count, real_number, solver_list, solver_options
from ..errors import ArgumentError, DimensionError, InfeasibleError, SolverError

#: Margin imposed inside the SDP (``M ⪰ LMI_MARGIN·I`` on the scaled problem).
LMI_MARGIN = 1e-9
#: Absolute floor of the proven positive-definiteness margin τ(n) (Jacobi-scaled units).
CERT_FLOOR = 1e-12
#: Relative steps above the exact minimum tried by :func:`exact_bound` (geometric ladder).
BOUND_STEPS = tuple(10.0 ** -k for k in range(12, 3, -1))
_UNIT_ROUNDOFF = np.finfo(float).eps / 2
_STEPS = np.array(BOUND_STEPS)
#: Relative asymmetry tolerated in a numeric LMI before it is symmetrized for the check.
SYM_TOL = 1e-9

_OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
_INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


def _check_blocks(blocks) -> int:
    """The number of block rows of a lower-triangular block list (every row i has ≥ i+1
    entries); DimensionError naming ``blocks`` otherwise."""
    if isinstance(blocks, (str, bytes)) or not isinstance(blocks, Sequence) or not blocks:
        raise DimensionError(f"blocks must be a non-empty list of block rows, got "
                             f"{type(blocks).__name__}")
    for i, row in enumerate(blocks):
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) < i + 1:
            raise DimensionError(f"blocks[{i}] must be a list of at least {i + 1} blocks (the "
                                 "lower triangle)")
    return len(blocks)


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
    _check_blocks(blocks)

    def convert(b):  # numeric blocks as 2-D arrays (a list has no .T), expressions as given
        if isinstance(b, cp.Expression):
            return b
        return np.atleast_2d(as_real_array(b, "blocks", "matrix"))

    try:
        return cp.bmat(_full_rows(blocks, convert))
    except (TypeError, ValueError, AttributeError) as exc:  # a block of the wrong kind/shape
        raise DimensionError(f"blocks do not form a block matrix: {exc}"[:300]) from None


def _symmetrize_diag(b):
    if isinstance(b, cp.Variable) and b.is_symmetric():
        return b
    return 0.5 * (b + b.T)


def sym_block_np(blocks: Sequence[Sequence]) -> np.ndarray:
    """Numeric twin of :func:`sym_block` (used by certificates).

    Assembled into one preallocated array (``np.block`` costs more than the arithmetic at
    these sizes, and certificates run at every on-line step); every block's shape is checked.

    Raises
    ------
    DimensionError
        (a ``ValueError``) ``blocks`` not a lower-triangular list of lists, a block that is
        not a real finite array, or a block whose shape does not match its row and column.
    """
    n = _check_blocks(blocks)
    for i in range(n):
        for j in range(i + 1):
            a = as_real_array(blocks[i][j], f"blocks[{i}][{j}]", "matrix")
            if a.ndim > 2 or not np.all(np.isfinite(a)):
                raise DimensionError(f"blocks[{i}][{j}] must be a finite matrix")
    return _sym_block_np(blocks)


def _sym_block_np(blocks: Sequence[Sequence]) -> np.ndarray:
    """:func:`sym_block_np` without the argument checks: the kernel the certificates call on
    their own arrays at every on-line step (a NaN there must reach :func:`certify`, which
    fails it, rather than raise).

    One slice assignment per given block into a zero matrix ``A`` (the diagonal blocks as
    ``0.5 b``), then ``A + Aᵀ``: an off-diagonal entry is ``b + 0`` (exact), a diagonal-block
    entry ``0.5 b_ij + 0.5 b_ji`` (exact as ``(b + bᵀ)/2``, no overflow) — the same numbers as
    assigning every block and its transpose, with half the Python-level operations.
    """
    n = len(blocks)
    B = []
    for i in range(n):
        row = blocks[i]
        Bi = []
        for j in range(i + 1):
            b = row[j]
            if type(b) is not np.ndarray or b.ndim != 2:  # the assignment converts the dtype
                b = np.atleast_2d(np.asarray(b, dtype=float))
            Bi.append(b)
        B.append(Bi)
    sizes = [B[i][i].shape[0] for i in range(n)]
    offs = [0] * (n + 1)
    for i in range(n):
        offs[i + 1] = offs[i] + sizes[i]
    A = np.zeros((offs[n], offs[n]))
    for i in range(n):
        oi, ri = offs[i], sizes[i]
        Bi = B[i]
        for j in range(i + 1):
            b, oj, cj = Bi[j], offs[j], sizes[j]
            if b.shape != (ri, cj):
                raise DimensionError(f"blocks[{i}][{j}] has shape {b.shape}, expected "
                                     f"{(ri, cj)}")
            if i == j:
                A[oi:oi + ri, oi:oi + ri] = 0.5 * b
            else:
                A[oi:oi + ri, oj:oj + cj] = b
    return A + A.T


def _sym_block_np_many(block_lists: Sequence[Sequence[Sequence]]) -> list[np.ndarray]:
    """:func:`_sym_block_np` of many block lists, the same numbers, assembled per structure.

    The LMIs of an on-line certificate come in families of one block structure (one per
    vertex and pair of cells); the Python cost is per block, so the lists with the same block
    shapes are assembled together: one stacked assignment per block position into a
    ``(K, n, n)`` array, then ``A + Aᵀ`` once (the entries of :func:`_sym_block_np` exactly).
    Each returned matrix is a contiguous view of its family's array.
    """
    out: list[np.ndarray | None] = [None] * len(block_lists)
    groups: dict[tuple, list[int]] = {}
    conv = []
    for k, blocks in enumerate(block_lists):
        rows = []
        sig = []
        for i in range(len(blocks)):
            row = blocks[i]
            r = []
            for j in range(i + 1):
                b = row[j]
                if type(b) is not np.ndarray or b.ndim != 2:
                    b = np.atleast_2d(np.asarray(b, dtype=float))
                r.append(b)
                sig.append(b.shape)
            rows.append(r)
        conv.append(rows)
        groups.setdefault((len(blocks), *sig), []).append(k)
    for members in groups.values():
        if len(members) == 1:
            out[members[0]] = _sym_block_np(conv[members[0]])
            continue
        first = conv[members[0]]
        n = len(first)
        sizes = [first[i][i].shape[0] for i in range(n)]
        offs = [0] * (n + 1)
        for i in range(n):
            offs[i + 1] = offs[i] + sizes[i]
        for i in range(n):   # the shapes are the group's: checking the first checks all
            for j in range(i + 1):
                if first[i][j].shape != (sizes[i], sizes[j]):
                    raise DimensionError(f"blocks[{i}][{j}] has shape {first[i][j].shape}, "
                                         f"expected {(sizes[i], sizes[j])}")
        A = np.zeros((len(members), offs[n], offs[n]))
        for i in range(n):
            oi, ri = offs[i], sizes[i]
            for j in range(i + 1):
                oj, cj = offs[j], sizes[j]
                S = np.array([conv[k][i][j] for k in members])   # np.stack, at C speed
                A[:, oi:oi + ri, oj:oj + cj] = 0.5 * S if i == j else S
        A = A + A.transpose(0, 2, 1)
        for m, k in enumerate(members):
            out[k] = A[m]
    return out


def lmi_margin(M: np.ndarray) -> float:
    """Jacobi-scaled minimum eigenvalue of a symmetric matrix (same sign as ``λmin(M)``).

    A negative diagonal entry makes the matrix indefinite: −1 is returned (what the Jacobi
    scaling by ``|d|`` gives on that entry). A zero diagonal entry with a zero row and column
    makes it singular: the margin is ``min(0, margin of the rest)``; with a nonzero entry in that
    row it is indefinite and a negative value is returned. The sign is exact in every case.
    """
    M = _square(M, "M")
    if not np.all(np.isfinite(M)):
        return -np.inf
    if M.shape[0] == 0:
        raise DimensionError("M is empty: an LMI needs at least one row")
    scale = max(1.0, float(np.abs(M).max()))
    with np.errstate(over="ignore"):  # m_ij − m_ji of entries near the float max: inf
        asym = float(np.abs(M - M.T).max()) / scale
    if not asym <= SYM_TOL:
        raise ArgumentError(f"M, an LMI matrix, is not symmetric (relative asymmetry "
                            f"{asym:.3g})")
    M = 0.5 * M + 0.5 * M.T  # (M + Mᵀ)/2 overflows near the float max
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
    with np.errstate(over="ignore"):
        H = M * s[:, None] * s[None, :]
    if not np.all(np.isfinite(H)):
        # a scaled off-diagonal entry beyond the float range: |m_ij| > sqrt(m_ii m_jj) by far,
        # so a 2×2 principal minor is negative — indefinite, with no representable margin
        return -np.inf
    return float(np.linalg.eigvalsh(H)[0])


def _square(M, name: str) -> np.ndarray:
    """``M`` as a square float matrix (NaN/inf kept: the callers fail them themselves)."""
    if not (type(M) is np.ndarray and M.dtype == np.float64):  # the fast path of the kernels
        M = as_real_array(M, name, "matrix")
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise DimensionError(f"{name} must be a square matrix, got shape {M.shape}")
    return M


def cert_margin(n: int) -> float:
    """The proven margin ``τ(n) = CERT_FLOOR + 16 n (n+1) u`` for an ``n × n`` LMI."""
    n = count(n, "n", 1, 10**7)
    return CERT_FLOOR + 16.0 * n * (n + 1) * _UNIT_ROUNDOFF


def proven_pd(M: np.ndarray) -> bool:
    """True only when the symmetric matrix ``M`` is *proven* positive definite.

    The test is a floating-point Cholesky factorization of ``H − τ(n) I`` with ``H`` the
    Jacobi-scaled ``M`` (see the module docstring for why its success is a proof). Non-finite,
    asymmetric beyond :data:`SYM_TOL`, or non-positive diagonal entries fail outright.
    """
    if not (type(M) is np.ndarray and M.dtype == np.float64):  # the fast path of the kernels
        M = as_real_array(M, "M", "matrix")
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        return False
    if not np.all(np.isfinite(M)):
        return False
    n = M.shape[0]
    d = np.diag(M)
    if np.any(d <= 0):
        return False
    tau = cert_margin(n)
    if n == 1:
        return True  # a positive 1×1 matrix: its scaled value is exactly 1 > τ
    scale = max(1.0, float(np.abs(M).max()))
    with np.errstate(over="ignore"):
        if not float(np.abs(M - M.T).max()) / scale <= SYM_TOL:
            return False
    s = 1.0 / np.sqrt(d)
    with np.errstate(over="ignore"):
        H = (0.5 * M + 0.5 * M.T) * s[:, None] * s[None, :]
    if not np.all(np.isfinite(H)):  # an overflowing scaled entry: indefinite (lmi_margin)
        return False
    H[np.diag_indices(n)] = 1.0 - tau
    try:
        np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return False
    return True



def formation_deflated(M, absM, depth) -> np.ndarray:
    """An LMI matrix deflated by a bound on the round-off of forming it (see
    :func:`_formation_deflated` for the bound and why a proof of the result proves the exact
    matrix).

    Parameters
    ----------
    M : (n, n) array_like
        The LMI matrix as computed (symmetric).
    absM : (n, n) array_like
        Entrywise bound of what was computed: the computed expressions evaluated on the
        absolute values of their factors, zero at exact copies; non-negative and symmetric.
    depth : int
        Bound on the rounded operations accumulated into one entry (≥ 1).

    Returns
    -------
    (n, n) ndarray
        ``M − diag(s)``; pass it to :func:`proven_pd` / :func:`certify`.

    Raises
    ------
    DimensionError
        ``M`` or ``absM`` not a square real matrix, or of different shapes.
    ArgumentError
        ``absM`` with a negative or NaN entry; ``depth`` not a positive integer (at most
        10⁷).

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[1e12, 1.0], [0.0, 1e12]])
    >>> K = 1.0 - A                    # A + K cancels to [[1, 1], [1, 1]] (exact here)
    >>> M = A + K + 1e-5 * np.eye(2)   # λmin 1e-5, but in general rounded by ~7e-4
    >>> bool(proven_pd(M)), bool(proven_pd(formation_deflated(M, np.abs(A) + np.abs(K), 2)))
    (True, False)
    """
    M = _square(M, "M")
    absM = _square(absM, "absM")
    if absM.shape != M.shape:
        raise DimensionError(f"absM has shape {absM.shape}, M {M.shape}: they must agree")
    if not np.all(absM >= 0):  # NaN fails it too
        raise ArgumentError("absM must be non-negative (a bound of absolute values)")
    depth = count(depth, "depth", 1, 10**7)
    return _formation_deflated(M, absM, depth)


def _formation_deflated(M: np.ndarray, absM: np.ndarray, depth: int,
                        w: np.ndarray | None = None) -> np.ndarray:
    """``M`` minus a diagonal that covers the round-off of *forming* it from its data.

    ``M`` is an LMI matrix computed in floating point from data and decision variables;
    ``absM`` bounds, entry by entry, what was computed: the computed expressions (sums of
    products such as ``A Q + B2 Y``) evaluated on the absolute values of every factor
    (``|A||Q| + |B2||Y|``), zero where ``M`` holds an exact copy (a block ``Q``, data, ``γ``);
    ``depth`` bounds the rounded operations accumulated into one entry (the inner lengths of
    the products along a chain plus the number of terms). The classical bound of
    floating-point sums of products gives ``|M_exact − M| ≤ γ_depth·absM``, with
    ``γ_k = k u / (1 − k u)``. For positive weights ``w``, ``diag(s) + Δ ⪰ 0`` for every
    symmetric ``Δ`` with ``|Δ| ≤ γ_depth·absM`` when ``s_i = γ_depth Σ_j absM_ij w_i / w_j``
    (``W⁻¹(diag(s) + Δ)W⁻¹`` is diagonally dominant, ``W = diag(w)``); ``w_i = sqrt(M_ii)``
    makes ``s_i / M_ii`` the row sums of the Jacobi-scaled bound, invariant under a diagonal
    change of coordinates. So a proof that ``M − diag(s) ≻ 0`` (what
    :func:`proven_pd` proves of the returned matrix) proves ``M_exact ≻ 0``.

    Without it a proof covers only the rounded matrix: when the products cancel
    (``|A + B2 K| ≪ |A| + |B2||K|``) the rounding of ``A Q + B2 K Q`` can exceed the margin
    τ(n), and a γ below the true ℓ2 gain was certified. For well-scaled data ``s_i`` is about
    ``n·depth·u`` of the diagonal, below the floor τ(n) already imposes. ``s`` is rounded up
    (its sums and the subtraction ``m_ii − s_i`` themselves round). ``s_i`` depends only on
    the rows and columns that ``absM`` touches: an LMI affine in ``t`` through exact diagonal
    entries of other rows stays affine. A non-finite ``absM`` or ``s`` gives a matrix that no
    proof passes (NaN on the diagonal); so does a non-positive ``M_ii`` in a touched row.

    ``w`` (optional) gives the weights instead of ``sqrt(M_ii)`` — any positive weights are
    valid. An LMI whose touched rows hold ``t`` (``γ I`` next to ``Q1^½ Q`` in (3.10d)) takes
    them from the matrix at one ``t`` (the solver's γ) so that ``s`` does not depend on ``t``
    and the LMI stays affine in it; a weight that is not positive is replaced by 1.
    """
    n = M.shape[0]
    u = _UNIT_ROUNDOFF
    k = float(depth)
    # γ_k, and (1 + 2ku) for absM itself, computed in floating point (it can sit below the
    # exact sum of absolute values by a factor 1 − γ_k)
    gam = k * u / (1.0 - k * u) * (1.0 + 2.0 * k * u)
    d = np.diag(M)
    touched = absM.any(axis=1) if np.all(np.isfinite(absM)) else np.ones(n, dtype=bool)
    if not touched.any():
        return M
    out = M.copy()
    if w is None:
        if not (np.all(np.isfinite(absM)) and np.all(d[touched] > 0)):
            out[np.diag_indices(n)] = np.nan
            return out
        w = np.where(d > 0, np.sqrt(np.abs(d)), 1.0)
    else:
        if not np.all(np.isfinite(absM)):
            out[np.diag_indices(n)] = np.nan
            return out
        w = np.where((w > 0) & np.isfinite(w), w, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        s = gam * (w * (absM @ (1.0 / w)))
        # round-off of these sums (n + 3 operations per entry) and of m_ii − s_i (with given
        # weights, w_i² is the diagonal at the t where m_ii − s_i + t·e_i is formed later)
        s = s * (1.0 + 2.0 * (n + 4) * u) + 2.0 * u * (np.abs(d) + w * w) * touched
    if not np.all(np.isfinite(s)):
        out[np.diag_indices(n)] = np.nan
        return out
    out[np.diag_indices(n)] -= s
    return out

_CK = None


def _ck():
    """The compiled certificate kernels (numba is imported on first use, so importing this
    module stays as light as before)."""
    global _CK
    if _CK is None:
        from . import _cert_kernels
        _CK = _cert_kernels
    return _CK


def diagonal_coefficient(at0: dict, at1: dict) -> dict | None:
    """The coefficient ``e`` of a scalar ``t`` in LMIs ``M(t) = M(0) + t·diag(e)``.

    ``at0``, ``at1`` are the LMIs built at ``t = 0`` and ``t = 1`` (the other variables at a
    point where the rest cancels exactly, e.g. zero); the result maps each LMI that depends
    on ``t`` to its ``e`` — the ``coefficient`` of :func:`exact_bound` — or is ``None`` when
    some difference is not exactly diagonal with entries ≥ 0 (then the two-build path).
    """
    coef = {}
    for name, M0 in at0.items():
        E = np.asarray(at1[name], dtype=float) - np.asarray(M0, dtype=float)
        e = np.diag(E).copy()
        if np.any(E - np.diag(e)) or np.any(e < 0):
            return None
        if np.any(e):
            coef[name] = e
    return coef


def warm_up_certificate() -> None:
    """Load the compiled certificate kernels (numba's on-disk cache, or compile them) now.

    The first certificate of a process otherwise carries that cost (about a second: numba's
    import and the cache load) into a timed on-line step; the MPC constructors call this.
    """
    _ck().warm_up()


def _pack(mats: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Square float matrices as one flat row-major vector with offsets and sizes."""
    sizes = np.array([M.shape[0] for M in mats], dtype=np.int64)
    offs = np.zeros(sizes.size, dtype=np.int64)
    if sizes.size > 1:
        np.cumsum(sizes[:-1] ** 2, out=offs[1:])
    data = np.concatenate([M.reshape(-1) for M in mats]) if mats else np.zeros(0)
    return data, offs, sizes


def _batch(mats: list[np.ndarray], want_margin: bool) -> tuple[np.ndarray, np.ndarray]:
    """Proof and margin of square float matrices in one compiled call."""
    return _batch_packed(*_pack(mats), want_margin)


def _batch_packed(data: np.ndarray, offs: np.ndarray, sizes: np.ndarray,
                  want_margin: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_batch` of packed matrices.

    The blocks the kernel leaves to the reference (diagonal ≤ 0, asymmetric, overflowing,
    empty, larger than ``MAX_BLOCK``) get :func:`lmi_margin` / :func:`proven_pd` themselves,
    in order, so every rule and every error of the reference applies unchanged.
    """
    ck = _ck()
    proven, margin, status = ck.certify_blocks(data, offs, sizes, CERT_FLOOR, _UNIT_ROUNDOFF,
                                               SYM_TOL, want_margin)
    for k in np.flatnonzero(status == ck.MARGIN_REFERENCE):
        n, o = int(sizes[k]), int(offs[k])
        M = data[o:o + n * n].reshape(n, n)
        if n > ck.MAX_BLOCK:
            proven[k] = proven_pd(M)
        if want_margin:
            margin[k] = lmi_margin(M)
    return proven, margin


def _as_square_list(matrices, name: str) -> list[np.ndarray]:
    """``matrices`` as a list of square float matrices (NaN/inf kept)."""
    if isinstance(matrices, (str, bytes, np.ndarray)) or not isinstance(matrices, Sequence):
        raise ArgumentError(f"{name} must be a list of matrices, got "
                            f"{type(matrices).__name__}")
    return [_square(M, f"{name}[{k}]") for k, M in enumerate(matrices)]


def proven_pd_batch(matrices: Sequence[np.ndarray]) -> np.ndarray:
    """:func:`proven_pd` of many matrices in one compiled call.

    The same test, refusal by refusal (non-finite, asymmetric beyond :data:`SYM_TOL`, a
    diagonal entry ≤ 0, an overflowing scaled entry) and the same arithmetic up to the
    Cholesky factorization itself, whose inner products are ordered differently from LAPACK's;
    its backward-error bound, hence the proof, holds for any order (see
    :mod:`lpvctrl.lmi._cert_kernels`).

    Parameters
    ----------
    matrices : list of (n_k, n_k) array_like
        The matrices (sizes may differ).

    Returns
    -------
    (K,) bool ndarray
        ``proven[k]`` true only when ``matrices[k]`` is proven positive definite.

    Raises
    ------
    ArgumentError
        ``matrices`` not a list.
    DimensionError
        A matrix that is not a square real array.
    """
    mats = _as_square_list(matrices, "matrices")
    if not mats:
        return np.zeros(0, dtype=bool)
    return _batch(mats, False)[0]


def lmi_margin_batch(matrices: Sequence[np.ndarray]) -> np.ndarray:
    """:func:`lmi_margin` of many matrices in one compiled call.

    The margin is the Jacobi-scaled λmin itself (a Householder reduction and bisection on
    Sturm counts, to the round-off of the scaled matrix's norm, like ``eigvalsh``), not a
    bound; matrices with a diagonal entry ≤ 0, an asymmetry or an overflow get
    :func:`lmi_margin` itself.

    Parameters
    ----------
    matrices : list of (n_k, n_k) array_like
        The matrices (sizes may differ).

    Returns
    -------
    (K,) ndarray
        The margins (``-inf`` for a non-finite matrix).

    Raises
    ------
    ArgumentError
        ``matrices`` not a list, or a matrix asymmetric beyond :data:`SYM_TOL`.
    DimensionError
        A matrix that is not a square real array, or an empty one.
    """
    mats = _as_square_list(matrices, "matrices")
    if not mats:
        return np.zeros(0)
    return _batch(mats, True)[1]


@dataclass
class Certificate:
    """Proven positive definiteness of named LMIs at a numeric solution.

    ``ok`` holds when every matrix passed :func:`proven_pd` (no tolerance: strictly positive
    definite with the margin τ(n)). ``margins`` holds the Jacobi-scaled λmin of each matrix,
    for the record (a margin > 0 is necessary, the proof is the Cholesky test).
    """

    margins: dict[str, float] = field(default_factory=dict)
    proven: dict[str, bool] = field(default_factory=dict)
    strict: tuple[str, ...] = ()

    @property
    def worst(self) -> float:
        return min(self.margins.values()) if self.margins else np.inf

    @property
    def worst_name(self) -> str | None:
        return min(self.margins, key=self.margins.get) if self.margins else None

    @property
    def failed(self) -> list[str]:
        """Names of the matrices that are not proven positive definite."""
        return [k for k in self.margins if not self.proven.get(k, False)]

    @property
    def ok(self) -> bool:
        if not self.margins:
            return False  # nothing was checked: nothing is certified
        missing = [n for n in self.strict if n not in self.margins]
        if missing:
            raise KeyError(f"strict LMI names {missing} are not among the checked matrices")
        return not self.failed

    def update(self, other: Certificate) -> None:
        """Merge the matrices of another certificate into this one."""
        self.margins.update(other.margins)
        self.proven.update(other.proven)

    def __repr__(self) -> str:
        return f"Certificate(ok={self.ok}, worst={self.worst:.3e} at {self.worst_name!r})"


def _check_strict(strict) -> None:
    """ArgumentError unless ``strict`` is a list of matrix names."""
    if isinstance(strict, (str, bytes)) or not isinstance(strict, Sequence) or not all(
            isinstance(k, str) for k in strict):
        raise ArgumentError(f"strict must be a list of matrix names, got {strict!r}"[:200])


def certify(matrices: dict[str, np.ndarray], strict: Sequence[str] = ()) -> Certificate:
    """Certificate of a dict of numeric LMI matrices (see :class:`Certificate`).

    ``strict`` names matrices that must be among those checked (all are tested strictly).

    Raises
    ------
    DimensionError
        A matrix of ``matrices`` not square, not real or not finite.
    ArgumentError
        ``matrices`` not a dict ``{name: matrix}``, an asymmetric matrix, ``strict`` not a
        list of names.
    """
    if not isinstance(matrices, dict) or not all(isinstance(k, str) for k in matrices):
        raise ArgumentError(f"matrices must be a dict {{name: matrix}}, got "
                            f"{type(matrices).__name__}")
    _check_strict(strict)
    names = list(matrices)
    mats = [_square(M, f"matrices[{k!r}]") for k, M in matrices.items()]
    if not mats:
        return Certificate({}, {}, tuple(strict))
    # one compiled call for every proof and margin (the numpy functions are the reference)
    proven, margin = _batch(mats, True)
    return Certificate(dict(zip(names, margin.tolist(), strict=True)),
                       dict(zip(names, proven.tolist(), strict=True)), tuple(strict))


def affine_minimum(M0: np.ndarray, M1: np.ndarray) -> float | None:
    """Smallest ``t`` with ``M0 + t (M1 − M0) ⪰ 0``, for ``E = M1 − M0`` diagonal and ⪰ 0.

    ``M0``, ``M1`` are one LMI evaluated at ``t = 0`` and ``t = 1``. With ``I`` the rows where
    ``E > 0`` and ``N`` the rest, the LMI holds iff ``M0[N, N] ≻ 0`` and
    ``t E_I ⪰ W N⁻¹ Wᵀ − G0`` (Schur complement), so ``t* = λmax(E_I^{-1/2}(W N⁻¹ Wᵀ − G0)
    E_I^{-1/2})``. Returns ``-inf`` when ``E = 0`` and ``M0`` is proven definite, ``None``
    when the ``t``-free part is not proven definite (no ``t`` certifies the point).

    Raises
    ------
    DimensionError
        (a ``ValueError``) ``M0``, ``M1`` not finite square matrices of one shape.
    ArgumentError
        (a ``ValueError``) ``E`` not diagonal with non-negative entries (the LMI is not of
        this form). Round-off is allowed entry by entry: ``|E_ij| ≤ 1e-12·max(r_i, r_j)``
        off the diagonal and ``E_ii ≥ −1e-12·r_i``, ``r_i`` the largest magnitude (at least 1)
        in row ``i`` of ``M0`` and ``M1``; diagonal entries within it count as zero.
    """
    M0, M1 = _square(M0, "M0"), _square(M1, "M1")
    if M0.shape != M1.shape or M0.shape[0] == 0:
        raise DimensionError(f"M0 and M1 must be non-empty matrices of one shape, got "
                             f"{M0.shape} and {M1.shape}")
    if not (np.all(np.isfinite(M0)) and np.all(np.isfinite(M1))):
        raise DimensionError("M0 and M1 must be finite")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused below
        M0 = 0.5 * M0 + 0.5 * M0.T
        E = 0.5 * M1 + 0.5 * M1.T - M0
    if not np.all(np.isfinite(E)):
        raise DimensionError("M1 − M0 overflows the float range")
    e = np.diag(E).copy()
    # round-off of E_ij is that of rows i and j, not of the largest entry anywhere: with one
    # global scale, diag(2, 1) → diag(−2e6, 2e18) passed as "E ⪰ 0" (E_00 = −2e6 within
    # 1e-12·2e18) and t* + 1e-6 broke the LMI it was reported for
    row = np.maximum(1.0, np.maximum(np.abs(M0).max(axis=1), np.abs(M1).max(axis=1)))
    tol = 1e-12 * np.maximum(row[:, None], row[None, :])
    off = E - np.diag(e)
    if np.any(np.abs(off) > tol) or np.any(e < -np.diag(tol)):
        raise ArgumentError("M1 − M0 is not diagonal with entries ≥ 0: the LMI is not "
                            "affine in t with a diagonal E ⪰ 0")
    idx = e > np.diag(tol)
    if not idx.any():
        return -np.inf if proven_pd(M0) else None
    rest = ~idx
    G0 = M0[np.ix_(idx, idx)]
    if rest.any():
        N = M0[np.ix_(rest, rest)]
        if not proven_pd(N):
            return None
        W = M0[np.ix_(idx, rest)]
        L = np.linalg.cholesky(0.5 * (N + N.T))
        Z = np.linalg.solve(L, W.T)
        S = Z.T @ Z - G0
    else:
        S = -G0
    r = 1.0 / np.sqrt(e[idx])
    S = 0.5 * (S + S.T) * r[:, None] * r[None, :]
    return float(np.linalg.eigvalsh(S)[-1])


def _diag_coefficients(es, sizes: Sequence[int], name: str) -> list[np.ndarray]:
    """Each ``es[k]`` as a finite non-negative vector of length ``sizes[k]``."""
    out = []
    for k, (e, n) in enumerate(zip(es, sizes, strict=True)):
        if not (type(e) is np.ndarray and e.dtype == np.float64):   # the callers' own arrays
            e = as_real_array(e, f"{name}[{k}]", "vector")
        if e.shape != (n,):
            raise DimensionError(f"{name}[{k}] must be a vector of length {n} (the diagonal "
                                 f"of the coefficient), got shape {e.shape}")
        out.append(e)
    flat = np.concatenate(out) if out else np.zeros(0)
    if not (np.isfinite(flat).all() and (flat >= 0).all()):   # one test for all, then name it
        for k, e in enumerate(out):
            if not np.isfinite(e).all():
                raise DimensionError(f"{name}[{k}] must be finite")
            if (e < 0).any():
                raise ArgumentError(f"{name}[{k}] must be ≥ 0 (the coefficient E = diag(e) of "
                                    "t must be positive semidefinite)")
    return out


def _affine_packed(data, offs, sizes, es: list[np.ndarray] | None,
                   ediag: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The compiled :func:`affine_minimum` of packed ``M0`` with diagonal coefficients ``es``
    (or their concatenation ``ediag``); ``(t, status)`` with the status codes of
    :mod:`lpvctrl.lmi._cert_kernels`."""
    ck = _ck()
    eoffs = np.zeros(sizes.size, dtype=np.int64)
    if sizes.size > 1:
        np.cumsum(sizes[:-1], out=eoffs[1:])
    if ediag is None:
        ediag = np.concatenate(es) if es else np.zeros(0)
    t, status = ck.affine_minima(data, offs, sizes, ediag, eoffs, CERT_FLOOR, _UNIT_ROUNDOFF,
                                 SYM_TOL, 1e-12)
    for k in np.flatnonzero(sizes > ck.MAX_BLOCK):   # the kernel's proof stops there
        n, o = int(sizes[k]), int(offs[k])
        M0 = data[o:o + n * n].reshape(n, n)
        if not np.all(np.isfinite(M0)):
            status[k] = ck.AFFINE_NONFINITE
            continue
        ek = ediag[eoffs[k]:eoffs[k] + n]
        try:
            tk = affine_minimum(M0, M0 + np.diag(ek))
        except np.linalg.LinAlgError:
            tk, status[k] = np.nan, ck.AFFINE_NO_FACTOR
        else:
            status[k] = ck.AFFINE_UNPROVEN if tk is None else ck.AFFINE_OK
        t[k] = np.nan if tk is None else tk
    return t, status


def affine_minimum_batch(M0s: Sequence[np.ndarray], es: Sequence) -> list[float | None]:
    """:func:`affine_minimum` of many LMIs ``M0 + t·diag(e)`` in one compiled call.

    The same decisions (``-inf`` for a proven ``t``-free matrix, ``None`` when the ``t``-free
    part is not proven definite); the Schur complement uses the Cholesky factor of the
    Jacobi-scaled ``t``-free part (better conditioned than the reference's unscaled one, equal
    up to round-off). ``None`` also when that proven part has no floating-point factor (the
    reference raises ``numpy.linalg.LinAlgError`` there).

    Parameters
    ----------
    M0s : list of (n_k, n_k) array_like
        The LMIs at ``t = 0``.
    es : list of (n_k,) array_like
        The diagonals of their coefficients ``E_k = diag(e_k) ⪰ 0``.

    Returns
    -------
    list of float or None
        The smallest ``t`` of each LMI (not itself certified: :func:`exact_bound` certifies).

    Raises
    ------
    ArgumentError
        ``M0s``/``es`` not lists, an entry of ``es`` with a negative entry.
    DimensionError
        ``es`` and ``M0s`` of different lengths, a matrix not square or empty, an ``e`` of the
        wrong length, a non-finite entry.
    """
    mats = _as_square_list(M0s, "M0s")
    if isinstance(es, (str, bytes, np.ndarray)) or not isinstance(es, Sequence):
        raise ArgumentError(f"es must be a list of vectors, got {type(es).__name__}")
    if len(es) != len(mats):
        raise DimensionError(f"es must hold {len(mats)} vectors (one per matrix of M0s), got "
                             f"{len(es)}")
    for k, M in enumerate(mats):
        if M.shape[0] == 0:
            raise DimensionError(f"M0s[{k}] is empty: an LMI needs at least one row")
        if not np.all(np.isfinite(M)):
            raise DimensionError(f"M0s[{k}] must be finite")
    if not mats:
        return []
    data, offs, sizes = _pack(mats)
    t, status = _affine_packed(data, offs, sizes, _diag_coefficients(es, sizes.tolist(), "es"))
    return [float(tk) if st == 0 else None for tk, st in zip(t, status, strict=True)]


@dataclass
class Bound:
    """An exact a-posteriori bound (see :func:`exact_bound`).

    Attributes
    ----------
    value : float
        The certified value of ``t`` (every LMI proven definite there).
    minimum : float
        The exact infimum ``t*`` for the given decision variables (not itself certified).
    certificate : Certificate
        The proof at ``value``.
    """

    value: float
    minimum: float
    certificate: Certificate


def exact_bound(build: Callable[[float], dict[str, np.ndarray]], floor: float = 0.0,
                strict: Sequence[str] = (),
                coefficient: dict[str, np.ndarray] | None = None) -> Bound | None:
    """The smallest certified value of a scalar that enters the LMIs affinely.

    Parameters
    ----------
    build : callable
        ``build(t)`` returns every LMI matrix of the problem (original coordinates) with the
        other decision variables fixed; it must be affine in ``t`` with a diagonal, positive
        semidefinite coefficient (``γ²`` in (4.3), ``γ`` in (3.10d)).
    floor : float
        Lower limit of ``t`` (e.g. 0 for ``γ²``).
    strict : list of str
        Names that must be among the matrices (passed to :func:`certify`).
    coefficient : dict, optional
        ``{name: e}``: the diagonal ``e ≥ 0`` of the coefficient ``E = diag(e)`` of ``t`` in
        each matrix that depends on ``t`` (the other matrices are ``t``-free). Given, ``build``
        is called once, at ``t = 0``, and the LMI at ``t`` is ``build(0)[name] + t·diag(e)``
        — the caller guarantees that this is its LMI (e.g. ``e`` taken from the builder at
        the zero point of the other decision variables: an LMI is affine in its variables
        jointly, so the coefficient of ``t`` is the same at every point). The exact minimum,
        the ladder and the proofs are those of the two-build path, run in compiled batches.

    Returns
    -------
    Bound or None
        ``None`` when no ``t`` certifies the point (its ``t``-free part is not proven
        definite, or no step of :data:`BOUND_STEPS` passes).

    Raises
    ------
    ArgumentError
        ``build`` not callable or not returning a non-empty dict of one set of names,
        ``floor`` not finite, ``strict`` not a list of names, ``coefficient`` not a dict of
        names of ``build(0)`` with non-negative vectors, a coefficient of ``t`` that is not
        diagonal ⪰ 0.
    DimensionError
        A matrix that is not square, real and finite; a coefficient of the wrong length.
    """
    if not callable(build):
        raise ArgumentError(f"build must be a callable t -> {{name: matrix}}, got "
                            f"{type(build).__name__}")
    floor = real_number(floor, "floor")
    if not np.isfinite(floor):
        raise ArgumentError(f"floor must be finite, got {floor}")
    if coefficient is not None:
        return _exact_bound_diagonal(build, floor, strict, coefficient)
    at0, at1 = build(0.0), build(1.0)
    for t, mats in ((0.0, at0), (1.0, at1)):
        if not isinstance(mats, dict) or not mats:
            raise ArgumentError(f"build({t}) must return a non-empty dict {{name: matrix}}, "
                                f"got {type(mats).__name__}")
    if set(at0) != set(at1):
        raise ArgumentError("build(0) and build(1) must return the same matrix names")
    at0 = {k: _square(M, f"build(0)[{k!r}]") for k, M in at0.items()}
    at1 = {k: _square(M, f"build(1)[{k!r}]") for k, M in at1.items()}
    t_star = floor
    varying = {}   # name -> (M0, diag(E)) of the matrices that depend on t
    for k, M0 in at0.items():
        M0 = np.asarray(M0, dtype=float)
        M1 = np.asarray(at1[k], dtype=float)
        tk = affine_minimum(M0, M1)   # also proves the t-free matrices (−inf) or fails (None)
        if tk is None:
            return None
        if tk != -np.inf:
            E = M1 - M0
            e = np.diag(E).copy()
            if np.any(E - np.diag(e)):   # M(t) = M0 + t diag(e) must be the built matrix
                break
            varying[k] = (M0, e)
        t_star = max(t_star, tk)
    else:
        base = max(abs(t_star), np.finfo(float).tiny)
        for step in BOUND_STEPS:
            t = t_star + step * base
            # only the t-dependent matrices change; M0 + t·diag(e) is the LMI at t exactly as
            # the builder forms it (E has exact zeros off its diagonal)
            at_t = {k: M0 + t * np.diag(e) for k, (M0, e) in varying.items()}
            if all(proven_pd(M) for M in at_t.values()):
                mats = {k: at_t.get(k, M0) for k, M0 in at0.items()}
                return Bound(float(t), float(t_star), certify(mats, strict=strict))
        return None
    # the coefficient of t is not exactly diagonal: certify the built matrices at each step
    base = max(abs(t_star), np.finfo(float).tiny)
    for step in BOUND_STEPS:
        t = t_star + step * base
        cert = certify(build(t), strict=strict)
        if cert.ok:
            return Bound(float(t), float(t_star), cert)
    return None


def _exact_bound_diagonal(build, floor: float, strict, coefficient) -> Bound | None:
    """:func:`exact_bound` with the coefficient of ``t`` given: one build, compiled batches.

    The same steps as the two-build path: ``t* = max(floor, max_k t*_k)`` from the exact
    minima of :func:`affine_minimum_batch` (``None`` if a ``t``-free part is not proven), then
    the first ``t`` of the ladder at which every matrix is proven, certified with its margins.
    """
    _check_strict(strict)
    at0 = build(0.0)
    if not isinstance(at0, dict) or not at0 or not all(isinstance(k, str) for k in at0):
        raise ArgumentError(f"build(0.0) must return a non-empty dict {{name: matrix}}, got "
                            f"{type(at0).__name__}")
    if not isinstance(coefficient, dict) or not set(coefficient) <= set(at0):
        extra = sorted(set(coefficient) - set(at0)) if isinstance(coefficient, dict) else None
        raise ArgumentError(f"coefficient must be a dict {{name: diagonal}} over the names of "
                            f"build(0), got {type(coefficient).__name__}"
                            + (f" with unknown names {extra}"[:200] if extra else ""))
    names = list(at0)
    mats = [_square(M, f"build(0)[{k!r}]") for k, M in at0.items()]
    data, offs, sizes = _pack(mats)
    if not sizes.all():
        raise DimensionError(f"build(0)[{names[int(np.argmin(sizes))]!r}] is empty: an LMI "
                             "needs at least one row")
    where = {k: i for i, k in enumerate(names)}
    given = _diag_coefficients([coefficient[k] for k in coefficient],
                               [int(sizes[where[k]]) for k in coefficient], "coefficient")
    # the layout with e on the diagonal positions of each block, exact zeros elsewhere, so
    # data + t·E is entry by entry the reference's M0 + t·diag(e)
    layout = PackedLayout(dict(zip(names, mats, strict=True)),
                          dict(zip(coefficient, given, strict=True)), strict)
    return layout.bound(data, floor)


def _exact_bound_packed(names: Sequence[str], data: np.ndarray, offs: np.ndarray,
                        sizes: np.ndarray, ediag: np.ndarray, E: np.ndarray,
                        varying: np.ndarray, floor: float, strict: tuple) -> Bound | None:
    """The steps of :func:`_exact_bound_diagonal` on matrices already packed (:func:`_pack`).

    ``data`` holds the LMIs at ``t = 0`` (non-empty blocks), ``ediag`` the concatenated
    diagonals of the coefficient (zeros for the ``t``-free blocks), ``E`` the same coefficient
    on the diagonal positions of the packed layout (exact zeros elsewhere) and ``varying`` the
    indices of the blocks that depend on ``t``. A caller whose layout and coefficient do not
    change between calls (the piecewise MPC's on-line certificate) builds them once.
    """
    ck = _ck()
    t, status = _affine_packed(data, offs, sizes, None, ediag)
    bad = np.flatnonzero(status == ck.AFFINE_NONFINITE)
    if bad.size:
        raise DimensionError(f"build(0)[{names[bad[0]]!r}] must be finite")
    if np.any(status != ck.AFFINE_OK):
        return None
    t_star = max(floor, float(t.max()))
    # the t-free blocks are proven already (t* = −inf), each step proves the others (as the
    # two-build path)
    v_offs, v_sizes = offs[varying], sizes[varying]
    base = max(abs(t_star), np.finfo(float).tiny)
    first = ck.first_proven_step(data, E, v_offs, v_sizes, t_star, base, _STEPS, CERT_FLOOR,
                                 _UNIT_ROUNDOFF, SYM_TOL)
    for si, step in enumerate(BOUND_STEPS):
        if 0 <= first and si < first:   # refused by the compiled ladder (the same proofs)
            continue
        if first == -1:
            break
        tv = t_star + step * base
        data_t = data + tv * E
        if first == -2 and not _batch_packed(data_t, v_offs, v_sizes, False)[0].all():
            continue
        proven, margin = _batch_packed(data_t, offs, sizes, True)
        if proven.all():   # the same proofs again: always, the margins come with them
            cert = Certificate(dict(zip(names, margin.tolist(), strict=True)),
                               dict(zip(names, proven.tolist(), strict=True)), tuple(strict))
            return Bound(float(tv), float(t_star), cert)
    return None


class PackedLayout:
    """The packed layout of an on-line certificate whose LMIs keep their names and sizes.

    The matrices of :func:`_exact_bound_packed` in one flat row-major vector (the order of
    :func:`_pack`), with the coefficient of ``t`` written once into that layout: an on-line
    certificate (the Kothare and piecewise MPC's, every sample) builds this once per problem
    and writes each sample's matrices straight into :meth:`view` s of a vector of
    :attr:`total` entries.

    Parameters
    ----------
    ref : dict
        ``{name: square matrix}`` at some point: the names in their order and the sizes.
    coefficient : dict
        ``{name: diagonal}``, the coefficient of ``t`` in the blocks that depend on it (the
        ``coefficient`` of :func:`exact_bound`).
    strict : sequence of str
        The ``strict`` names of :func:`exact_bound`.
    """

    def __init__(self, ref: dict, coefficient: dict, strict: Sequence[str] = ()):
        self.names = list(ref)
        self.sizes = np.array([np.shape(M)[0] for M in ref.values()], dtype=np.int64)
        self.offs = np.zeros(self.sizes.size, dtype=np.int64)
        np.cumsum(self.sizes[:-1] ** 2, out=self.offs[1:])
        self.total = int(np.sum(self.sizes ** 2))
        where = {n: k for k, n in enumerate(self.names)}
        self.varying = np.array([where[n] for n in coefficient], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(self.sizes)])
        self.ediag = np.zeros(int(starts[-1]))
        self.E = np.zeros(self.total)
        for name, e in coefficient.items():
            k = where[name]
            n, o = int(self.sizes[k]), int(self.offs[k])
            self.ediag[starts[k]:starts[k + 1]] = e
            self.E[o:o + n * n:n + 1] = e
        self.strict = tuple(strict)
        self._where = where

    def row_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, cols, diag, sizes)``: the global row and column of every packed entry (the
        rows of all blocks numbered in order), the packed position of each row's diagonal
        entry, and the block sizes (cached; :func:`deflate_packed`)."""
        if getattr(self, "_row_index", None) is None:
            starts = np.concatenate([[0], np.cumsum(self.sizes)]).astype(np.int64)
            rows = np.empty(self.total, dtype=np.int64)
            cols = np.empty(self.total, dtype=np.int64)
            diag = np.empty(int(starts[-1]), dtype=np.int64)
            for k, (n, o) in enumerate(zip(self.sizes.tolist(), self.offs.tolist(),
                                           strict=True)):
                r = np.arange(n)
                rows[o:o + n * n] = starts[k] + np.repeat(r, n)
                cols[o:o + n * n] = starts[k] + np.tile(r, n)
                diag[starts[k]:starts[k + 1]] = o + r * (n + 1)
            self._row_index = (rows, cols, diag, self.sizes.copy())
        return self._row_index

    def view(self, data: np.ndarray, first: str, count: int = 1) -> np.ndarray:
        """The ``(count, n, n)`` view of ``count`` consecutive blocks of one size, from the
        block named ``first``, in the packed vector ``data``."""
        k = self._where[first]
        n, o = int(self.sizes[k]), int(self.offs[k])
        return data[o:o + count * n * n].reshape(count, n, n)

    def bound(self, data: np.ndarray, floor: float = 0.0) -> Bound | None:
        """:func:`exact_bound` of the packed matrices ``data`` (at ``t = 0``): the same steps,
        proofs and margins; ``None`` when no ``t`` certifies them."""
        return _exact_bound_packed(self.names, data, self.offs, self.sizes, self.ediag, self.E,
                                   self.varying, floor, self.strict)


def deflated_build(build: Callable[[float], dict], absm: dict, depth: int,
                   at: dict) -> Callable[[float], dict]:
    """``t -> build(t)`` with every matrix deflated by its formation bound
    (:func:`_formation_deflated`), the weights from the matrices ``at`` one ``t`` (the
    solver's), so that the deflation does not depend on ``t`` — the two-build path of
    :func:`exact_bound` for the on-line certificates."""
    w = {k: np.sqrt(np.abs(np.diag(M))) for k, M in at.items()}
    return lambda t: {k: _formation_deflated(M, absm[k], depth, w[k])
                      for k, M in build(t).items()}


def deflated(mats: dict, absm: dict, depth: int) -> dict:
    """Every matrix of ``mats`` deflated by its formation bound ``absm[name]``
    (:func:`_formation_deflated`, weights from its own diagonal)."""
    return {k: _formation_deflated(M, absm[k], depth) for k, M in mats.items()}

def deflate_packed(layout: PackedLayout, data: np.ndarray, absdata: np.ndarray,
                   weights: np.ndarray, depth: int) -> np.ndarray:
    """:func:`_formation_deflated` of every block of a packed certificate (a copy of ``data``).

    ``absdata`` holds each block's entrywise bound of what was computed (the layout of
    ``data``); ``weights`` the packed matrices whose diagonals give the weights (the LMIs at
    the solver's ``t``, e.g. ``data + t·E``), so the deflation does not depend on ``t``. The
    same ``s`` as :func:`_formation_deflated` block by block (the rounding factor with the
    largest block's size), in one pass over the packed vector: the row sums of
    ``absM_ij / w_j`` by ``bincount`` over the layout's row indices.
    """
    rows, cols, diag, sizes = layout.row_index()
    u = _UNIT_ROUNDOFF
    k = float(depth)
    gam = k * u / (1.0 - k * u) * (1.0 + 2.0 * k * u)   # as _formation_deflated
    wd = weights[diag]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        w = np.sqrt(np.where((wd > 0) & np.isfinite(wd), wd, 1.0))
        sums = np.bincount(rows, weights=absdata / w[cols], minlength=diag.size)
        touched = sums != 0
        d = np.abs(data[diag])
        n = float(sizes.max()) if sizes.size else 1.0
        s = gam * w * sums * (1.0 + 2.0 * (n + 4) * u) + 2.0 * u * (d + w * w) * touched
    out = data.copy()
    bad = ~np.isfinite(s) | ~np.isfinite(sums)
    out[diag] -= np.where(bad, 0.0, s)
    out[diag[bad]] = np.nan          # a non-finite bound proves nothing
    return out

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


def is_solver_panic(exc: BaseException) -> bool:
    """True for the panic of a solver written in Rust (Clarabel).

    pyo3 turns a Rust panic into ``pyo3_runtime.PanicException``, which derives from
    ``BaseException`` — not ``Exception`` — so an ``except Exception`` lets it through (seen with
    LMI data of 1e20 and more, e.g. squared state bounds of 1e10). It is one failed solver
    attempt like any other crash; every other ``BaseException`` (``KeyboardInterrupt``, a
    time limit) must keep propagating, hence the test on the type's name.
    """
    return type(exc).__name__ == "PanicException"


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

    def __repr__(self) -> str:
        cert = ("" if self.certificate is None
                else f", certificate {'ok' if self.certificate.ok else 'FAILED'}")
        its = "" if self.iterations is None else f", iterations={self.iterations}"
        return (f"SolveReport(solver={self.solver}, status={self.status}, "
                f"solve_time={self.solve_time:.3g} s{its}, attempts={len(self.attempts)}"
                f"{cert})")


def solve_verified(problem: cp.Problem, check: Callable[[], Certificate],
                   solvers: Sequence[str] | None = None, what: str = "LMI problem",
                   solver_opts: dict | None = None,
                   ladder: Sequence[tuple[str, dict]] | None = None) -> SolveReport:
    """Solve along the solver path until a solution passes ``check``.

    The one solver ladder of the package: every cvxpy path (H∞ synthesis, the Kothare and
    piecewise MPCs) runs its attempts through here.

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
    solver_opts : dict, optional
        ``{solver: options}`` overriding the defaults of each solver of ``solvers``.
    ladder : sequence of (solver, options), optional
        The attempts in order, each solver's options on top of its defaults (the same solver
        may appear with several variants); replaces ``solvers``/``solver_opts``.

    Raises
    ------
    InfeasibleError
        Every solver reported infeasibility, or returned a solution that failed its check.
    SolverError
        Every solver failed otherwise (exception, NaN, iteration limit).
    """
    if not isinstance(problem, cp.Problem):
        raise ArgumentError(f"problem must be a cvxpy Problem, got {type(problem).__name__}")
    if not callable(check):
        raise ArgumentError(f"check must be a callable returning a Certificate, got "
                            f"{type(check).__name__}")
    if not isinstance(what, str):
        raise ArgumentError(f"what must be a string, got {type(what).__name__}")
    # an empty path is allowed: no attempt, a SolverError (the H∞ ladder's IPM-only rungs)
    solvers = solver_list(solvers, "solvers", allow_empty=True)
    solver_opts = solver_options(solver_opts, "solver_opts")
    rep = SolveReport()
    solvers = solvers if solvers is not None else solver_path()
    worst = None
    infeasible_seen = False
    t_all = time.perf_counter()
    if ladder is None:
        ladder = [(s, (solver_opts or {}).get(s, {})) for s in solvers]
    for s, extra in ladder:
        opts = dict(_SOLVER_OPTS.get(s, {}))
        opts.update(extra)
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
        except BaseException as exc:
            if not is_solver_panic(exc):  # KeyboardInterrupt, SystemExit, a test timeout, …
                raise
            rep.attempts.append((s, f"solver panic: {exc}"))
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
        if not isinstance(cert, Certificate):
            raise ArgumentError(f"check must return a Certificate, got {type(cert).__name__}")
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
            margin=worst, attempts=rep.attempts, solve_time=rep.solve_time,
        )
    else:
        exc = SolverError(f"{what}: every solver failed ({trail})",
                          status=rep.attempts[-1][1] if rep.attempts else None,
                          attempts=rep.attempts, solve_time=rep.solve_time)
    raise exc
