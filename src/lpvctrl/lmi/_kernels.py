"""Compiled per-block kernels of the dense interior-point method (:mod:`lpvctrl.lmi.ipm`).

The on-line SDPs have a handful of blocks of size ≤ 14. At that size numpy's batched LAPACK
calls cost a fixed few microseconds per matrix and the exact step length needs the eigenvalues
of every block, even of those a cheap test shows to admit the full step. These kernels loop over
the blocks in compiled code (numba), test each block with its own Cholesky factorization and
call LAPACK's eigenvalue routine only for the blocks that fail the test.

Each kernel is checked against its numpy definition in ``tests/test_lmi_ipm.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _cholesky_into(A, L):
    """Lower Cholesky factor of ``A`` written into ``L``; False when ``A`` is not ≻ 0."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:      # also catches NaN
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, nogil=True)
def _lower_inverse_into(L, Li):
    """Inverse of the lower-triangular ``L`` (forward substitution), written into ``Li``."""
    n = L.shape[0]
    for j in range(n):
        for i in range(n):
            Li[i, j] = 0.0
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            t = 0.0
            for k in range(j, i):
                t -= L[i, k] * Li[k, j]
            Li[i, j] = t / L[i, i]


@njit(cache=True, nogil=True)
def _lambda_min(M, T, d, e):
    """Smallest eigenvalue of the symmetric ``M`` (``T`` is overwritten).

    Householder reduction to tridiagonal form (``d``, ``e``), then bisection on Sturm counts
    from the Gershgorin bound to a relative width of 1e-12; returns the lower end of the last
    interval, so ``λmin ≥`` the result up to the rounding of the reduction.
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            T[i, j] = M[i, j]
    v = np.empty(n)
    p = np.empty(n)
    for k in range(n - 2):
        # reflector that zeroes T[k+2:, k]
        alpha = 0.0
        for i in range(k + 1, n):
            alpha += T[i, k] * T[i, k]
        alpha = np.sqrt(alpha)
        if alpha == 0.0:
            d[k] = T[k, k]
            e[k] = 0.0
            continue
        if T[k + 1, k] > 0.0:
            alpha = -alpha
        for i in range(k + 1, n):
            v[i] = T[i, k]
        v[k + 1] -= alpha
        vv = 0.0
        for i in range(k + 1, n):
            vv += v[i] * v[i]
        if vv == 0.0:
            d[k] = T[k, k]
            e[k] = alpha
            continue
        # T ← H T H on the trailing block, H = I − 2vvᵀ/vᵀv
        for i in range(k + 1, n):
            t = 0.0
            for j in range(k + 1, n):
                t += T[i, j] * v[j]
            p[i] = 2.0 * t / vv
        K = 0.0
        for i in range(k + 1, n):
            K += v[i] * p[i]
        K /= vv
        for i in range(k + 1, n):
            p[i] -= K * v[i]
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                T[i, j] -= v[i] * p[j] + p[i] * v[j]
        d[k] = T[k, k]
        e[k] = alpha
    if n >= 2:
        d[n - 2] = T[n - 2, n - 2]
        e[n - 2] = T[n - 1, n - 2]
    d[n - 1] = T[n - 1, n - 1]
    lo = np.inf
    hi = np.inf
    for i in range(n):
        r = 0.0
        if i > 0:
            r += abs(e[i - 1])
        if i < n - 1:
            r += abs(e[i])
        lo = min(lo, d[i] - r)
        hi = min(hi, d[i])
    tiny = 1e-300
    while hi - lo > 1e-12 * max(abs(lo), abs(hi)) + tiny:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        # Sturm count: number of eigenvalues < mid
        count = 0
        q = d[0] - mid
        if q < 0.0:
            count += 1
        for i in range(1, n):
            if q == 0.0:
                q = tiny
            q = d[i] - mid - e[i - 1] * e[i - 1] / q
            if q < 0.0:
                count += 1
        if count >= 1:
            hi = mid
        else:
            lo = mid
    return lo


@njit(cache=True, nogil=True)
def max_step(lam, D, unit):
    """Largest ``α`` with ``Λ + α D ⪰ 0`` over all blocks, capped at ``unit``.

    ``lam`` (K, n) holds the diagonal ``Λ`` of each block, ``D`` (K, n, n) the symmetric
    direction. A block is reduced to ``M = Λ^{-1/2} D Λ^{-1/2}``; when ``I + unit·M`` has a
    Cholesky factor the block admits the step ``unit``, otherwise its bound ``−1/λmin(M)``
    comes from its smallest eigenvalue. Returns ``inf`` only when ``unit`` is ``inf`` and no block
    bounds the step.
    """
    K, n = lam.shape
    amax = unit
    M = np.empty((n, n))
    T = np.empty((n, n))
    L = np.empty((n, n))
    s = np.empty(n)
    d = np.empty(n)
    e = np.empty(n)
    for k in range(K):
        for i in range(n):
            s[i] = 1.0 / np.sqrt(lam[k, i])
        for i in range(n):
            for j in range(n):
                M[i, j] = s[i] * D[k, i, j] * s[j]
                T[i, j] = unit * M[i, j]
            T[i, i] += 1.0
        if np.isfinite(unit) and _cholesky_into(T, L):
            continue
        lmin = _lambda_min(M, T, d, e)
        if lmin < 0.0:
            a = -1.0 / lmin
            if a < amax:
                amax = a
    return amax


@njit(cache=True, nogil=True)
def nt_scaling(S, Z):
    """Nesterov–Todd scaling per block: ``R``, ``R⁻¹``, ``λ`` with ``RᵀZR = R⁻¹SR⁻ᵀ = diag(λ)``.

    With ``S = LsLsᵀ`` and ``Lsᵀ Z Ls = V diag(λ²) Vᵀ``: ``R = Ls V diag(λ)^{-1/2}`` and
    ``R⁻¹ = diag(λ)^{1/2} Vᵀ Ls⁻¹``. ``ok`` is False when a slack block is not positive
    definite or the scaled dual has a non-positive eigenvalue.
    """
    K, n = S.shape[0], S.shape[1]
    R = np.empty((K, n, n))
    Ri = np.empty((K, n, n))
    lam = np.empty((K, n))
    Ls = np.empty((n, n))
    Lsi = np.empty((n, n))
    for k in range(K):
        if not _cholesky_into(S[k], Ls):
            return R, Ri, lam, False
        w, V = np.linalg.eigh(Ls.T @ Z[k] @ Ls)
        if not w[0] > 0.0:
            return R, Ri, lam, False
        _lower_inverse_into(Ls, Lsi)
        LV = Ls @ V
        VtLi = V.T @ Lsi
        for i in range(n):
            lam[k, i] = np.sqrt(w[i])
        for i in range(n):
            for j in range(n):
                R[k, i, j] = LV[i, j] / np.sqrt(lam[k, j])
                Ri[k, i, j] = np.sqrt(lam[k, i]) * VtLi[i, j]
    return R, Ri, lam, True


@njit(cache=True, nogil=True)
def cholesky_solve(L, b):
    """``x`` with ``L Lᵀ x = b`` (forward then backward substitution)."""
    n = L.shape[0]
    y = np.empty(n)
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * y[k]
        y[i] = t / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, n):
            t -= L[k, i] * x[k]
        x[i] = t / L[i, i]
    return x


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on a tiny problem."""
    S = np.eye(2)[None] * 2.0
    R, _, lam, _ = nt_scaling(S, S)
    max_step(lam, -S, 1.0)
    cholesky_solve(np.eye(2), np.ones(2))


__all__ = ["cholesky_solve", "max_step", "nt_scaling", "warm_up"]
