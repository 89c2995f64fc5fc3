"""Compiled on-line steps of the interpolating controller (numba), used by :mod:`.controller`.

One call per step replaces the ~10 small numpy calls of the interpreted step (each costs a
few µs of dispatch, far more than its arithmetic: a 84 × 16 product is ~1300 multiply-adds).
Each kernel also performs the checks of the step on the data it produced — the rows of Ŝ on the
returned split, the signs of the multipliers of the active set, the finiteness of ``x`` and
the simplex test of ``δ`` — and reports a status instead of raising: on any status but
:data:`OK` the caller takes the interpreted path, which decides (and raises the named error).

The kernels are imported on first use (importing numba costs ~0.5 s), and cached on disk.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: The step was computed and every check passed.
OK = 0
#: ``x`` has a NaN or an infinite entry.
BAD_X = 1
#: ``δ`` is not in the unit simplex (or has a NaN).
BAD_DELTA = 2
#: A row of Ŝ is violated by the split beyond the tolerance (or a value is NaN).
OUTSIDE = 3
#: A multiplier of the active set is negative beyond the tolerance: not the optimum.
NOT_OPTIMAL = 4


@njit(cache=True, nogil=True)
def _inputs_ok(x, d, tol):  # pragma: no cover - compiled
    """0 if ``x`` is finite and ``d`` (empty: not given) in the unit simplex, else a status."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return BAD_X
    nd = d.shape[0]
    if nd:
        s = 0.0
        for i in range(nd):
            v = d[i]
            # written so that NaN fails (the form of lpvctrl._validation.check_simplex)
            if not (v >= -tol and v <= 1.0 + tol):
                return BAD_DELTA
            s += v
        if not abs(s - 1.0) <= tol * max(1, nd):
            return BAD_DELTA
    return OK


@njit(cache=True, nogil=True)
def _rows_worst(SAb, xh):  # pragma: no cover - compiled
    """``max_i (A_i x̂ − b_i)`` for ``SAb = [A | −b]``; NaN-safe (NaN gives +inf)."""
    n = xh.shape[0]
    worst = -np.inf
    for i in range(SAb.shape[0]):
        s = SAb[i, n]
        for j in range(n):
            s += SAb[i, j] * xh[j]
        if not s <= worst:
            worst = s if s == s else np.inf
    return worst


@njit(cache=True, nogil=True)
def _times(K, xh, u):  # pragma: no cover - compiled
    """``u = K x̂`` into ``u``."""
    for i in range(K.shape[0]):
        s = 0.0
        for j in range(xh.shape[0]):
            s += K[i, j] * xh[j]
        u[i] = s


@njit(cache=True, nogil=True)
def type1_step(M, SAb, Ku, xhat, x, d, m, tol, xh, u):  # pragma: no cover - compiled
    """(4.20) as ``x̂_k = Σ_j δ_j M_j x̂_{k−1} + [x_k; …; x_k]/m``, its Ŝ test and ``u_k``.

    ``M`` stacks the L blocks ``M_j`` (L·N × N); ``SAb = [A_Ŝ | −(b_Ŝ + tol)]``. Writes
    ``xh`` and ``u``; returns ``(status, worst row violation)`` (``worst ≤ 0`` passes).
    """
    st = _inputs_ok(x, d, tol)
    if st != OK:
        return st, np.inf
    N = xh.shape[0]
    nx = x.shape[0]
    for i in range(N):
        xh[i] = x[i % nx] / m
    for l in range(d.shape[0]):
        dl = d[l]
        o = l * N
        for i in range(N):
            s = 0.0
            for j in range(N):
                s += M[o + i, j] * xhat[j]
            xh[i] += dl * s
    worst = _rows_worst(SAb, xh)
    _times(Ku, xh, u)
    if not worst <= 0.0:
        return OUTSIDE, worst
    return OK, worst


@njit(cache=True, nogil=True)
def qp_law_step(law, nA, SAb, PK, x, d, dtol, ptol, lamtol, xh, u):  # pragma: no cover
    """The QP (4.19)/(4.21) on a known active set: ``x̂ = Q x + q``, ``λ = Λ x + λ0``.

    ``law = [[Q, q], [Λ, λ0]]`` (N + nA rows, nx + 1 columns) is the solution of the KKT
    system of the active set, affine in x; it is the optimum at x iff x̂ satisfies every row of
    Ŝ (``SAb = [A_Ŝ | −b_Ŝ]``, within ``ptol``) and ``λ ≥ −lamtol`` (the KKT conditions of a
    strictly convex QP). ``PK = [P̂; Πu K̂]``. Writes ``xh`` and ``u``; returns
    ``(status, worst row violation, min λ, V̂(x̂) = x̂ᵀP̂x̂)``.
    """
    st = _inputs_ok(x, d, dtol)
    if st != OK:
        return st, np.inf, 0.0, np.nan
    N = xh.shape[0]
    nx = x.shape[0]
    for i in range(N):
        s = law[i, nx]
        for j in range(nx):
            s += law[i, j] * x[j]
        xh[i] = s
    lam_min = np.inf
    for a in range(nA):
        s = law[N + a, nx]
        for j in range(nx):
            s += law[N + a, j] * x[j]
        if not s >= lam_min:
            lam_min = s if s == s else -np.inf
    worst = _rows_worst(SAb, xh)
    v = 0.0
    for i in range(N):
        s = 0.0
        for j in range(N):
            s += PK[i, j] * xh[j]
        v += xh[i] * s
    nu = u.shape[0]
    for i in range(nu):
        s = 0.0
        for j in range(N):
            s += PK[N + i, j] * xh[j]
        u[i] = s
    if not worst <= ptol:
        return OUTSIDE, worst, lam_min, v
    if not lam_min >= -lamtol:
        return NOT_OPTIMAL, worst, lam_min, v
    return OK, worst, lam_min, v


def warm_up() -> None:
    """Compile the kernels (or load them from numba's on-disk cache) on tiny data."""
    z1, z2 = np.zeros(1), np.zeros((1, 2))
    type1_step(np.zeros((1, 1)), z2, np.zeros((1, 1)), z1, z1, np.ones(1), 1.0, 1e-9,
               np.zeros(1), np.zeros(1))
    qp_law_step(z2, 0, z2, np.zeros((2, 1)), z1, np.ones(1), 1e-9, 1e-11, 1e-9, np.zeros(1),
                np.zeros(1))
