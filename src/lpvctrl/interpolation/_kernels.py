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
def _times_T(AT, v, out):  # pragma: no cover - compiled
    """``out = A v`` from ``AT = Aᵀ`` (C order): column by column, so that the inner loop runs
    over independent rows (vectorized; each row's sum in the order of j, as a row loop)."""
    for i in range(out.shape[0]):
        out[i] = 0.0
    for j in range(v.shape[0]):
        vj = v[j]
        for i in range(out.shape[0]):
            out[i] += AT[j, i] * vj


@njit(cache=True, nogil=True)
def _affine_T(AT, v, out):  # pragma: no cover - compiled
    """``out = A [v; 1]`` from ``AT = Aᵀ`` (C order, the constant column of ``A`` as row
    ``len(v)`` of ``AT``; only the first ``len(out)`` rows of ``A``): the constant first, then
    column by column in the order of j, as :func:`_times_T`."""
    n = v.shape[0]
    for i in range(out.shape[0]):
        out[i] = AT[n, i]
    for j in range(n):
        vj = v[j]
        for i in range(out.shape[0]):
            out[i] += AT[j, i] * vj


@njit(cache=True, nogil=True)
def type1_step(MT, SAbT, KuT, xhat, x, d, m, tol, xh, u):  # pragma: no cover - compiled
    """(4.20) as ``x̂_k = Σ_j δ_j M_j x̂_{k−1} + [x_k; …; x_k]/m``, its Ŝ test and ``u_k``.

    Transposed data (C order): ``MT = [M_1; …; M_L]ᵀ``, ``SAbT = [A_Ŝ | −(b_Ŝ + tol)]ᵀ``,
    ``KuT = (Πu K̂)ᵀ``. Writes ``xh`` and ``u``; returns ``(status, worst row violation)``
    (``worst ≤ 0`` passes; NaN-safe, a NaN residual is +inf).
    """
    st = _inputs_ok(x, d, tol)
    if st != OK:
        return st, np.inf
    N = xh.shape[0]
    nx = x.shape[0]
    y = np.empty(MT.shape[1])
    _times_T(MT, xhat, y)
    for i in range(N):
        xh[i] = x[i % nx] / m
    for l in range(d.shape[0]):
        dl = d[l]
        o = l * N
        for i in range(N):
            xh[i] += dl * y[o + i]
    nS = SAbT.shape[1]
    r = np.empty(nS)
    _affine_T(SAbT, xh, r)
    worst = -np.inf
    for i in range(nS):
        s = r[i]
        if not s <= worst:
            worst = s if s == s else np.inf
    _times_T(KuT, xh, u)
    if not worst <= 0.0:
        return OUTSIDE, worst
    return OK, worst


@njit(cache=True, nogil=True)
def qp_law_step(lawT, N, nu, nA, x, d, dtol, ptol, lamtol, xh, u):  # pragma: no cover
    """The QP (4.19)/(4.21) on a known active set, every output affine in ``[x; 1]``.

    ``lawT`` is the transpose (C order) of the stack, with ``nx + 1`` columns, of ``[Q, q]``
    (``x̂ = Q x + q``, N rows), ``[Πu K̂ Q, Πu K̂ q]`` (u, nu rows), ``[Λ, λ0]`` (the
    multipliers, nA rows), ``[A_Ŝ Q, A_Ŝ q − b_Ŝ]`` (``A_Ŝ x̂ − b_Ŝ``, one row per facet) and
    ``W`` with ``V̂(x̂) = [x; 1]ᵀ W [x; 1]`` (the last nx + 1 rows). The split is the optimum at
    x iff every row of Ŝ holds within ``ptol`` and ``λ ≥ −lamtol`` (the KKT conditions of a
    strictly convex QP). Writes ``xh`` and ``u``; returns ``(status, worst row violation,
    min λ, V̂)``; NaN-safe (a NaN residual is +inf, a NaN multiplier −inf).
    """
    st = _inputs_ok(x, d, dtol)
    if st != OK:
        return st, np.inf, 0.0, np.nan
    nx = x.shape[0]
    nrow = lawT.shape[1] - nx - 1
    y = np.empty(nrow)
    _affine_T(lawT, x, y)
    for i in range(N):
        xh[i] = y[i]
    for i in range(nu):
        u[i] = y[N + i]
    lam_min = np.inf
    for i in range(N + nu, N + nu + nA):
        s = y[i]
        if not s >= lam_min:
            lam_min = s if s == s else -np.inf
    worst = -np.inf
    for i in range(N + nu + nA, nrow):
        s = y[i]
        if not s <= worst:
            worst = s if s == s else np.inf
    v = 0.0
    for i in range(nx + 1):
        yi = x[i] if i < nx else 1.0
        for j in range(nx + 1):
            yj = x[j] if j < nx else 1.0
            v += lawT[j, nrow + i] * yi * yj
    if not worst <= ptol:
        return OUTSIDE, worst, lam_min, v
    if not lam_min >= -lamtol:
        return NOT_OPTIMAL, worst, lam_min, v
    return OK, worst, lam_min, v


def warm_up() -> None:
    """Compile the kernels (or load them from numba's on-disk cache) on tiny data."""
    z1 = np.zeros(1)
    type1_step(np.zeros((1, 1)), np.zeros((2, 1)), np.zeros((1, 1)), z1, z1, np.ones(1), 1.0,
               1e-9, np.zeros(1), np.zeros(1))
    qp_law_step(np.zeros((2, 5)), 1, 1, 0, z1, np.ones(1), 1e-9, 1e-11, 1e-9, np.zeros(1),
                np.zeros(1))
