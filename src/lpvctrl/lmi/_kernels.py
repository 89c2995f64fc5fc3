"""Compiled core of the dense interior-point method of :mod:`lpvctrl.lmi.ipm` (numba).

The on-line SDPs have a few dozen LMI blocks of size ≤ 14 and a few dozen to ~150 variables,
and the ``F_p`` restricted to a block are very sparse (1–11 nonzeros). At that size the cost
of a numpy implementation is the fixed cost of each call, not arithmetic, so the whole
iteration runs here, block by block over blocks of their own sizes (no padding), with hand
loops into buffers allocated once per solve (no BLAS call, no allocation per iteration):

* the Nesterov–Todd scaling of each block from its Cholesky factor (row-oriented, every dot
  product over two contiguous rows) and one symmetric eigendecomposition (Householder
  tridiagonalization on the transpose + implicit QL, :func:`eig_sym`); ``R⁻ᵀ`` by back
  substitution, without forming ``Ls⁻¹``;
* the Schur complement ``H_pq = Σ_j ⟨G_jp, G_jq⟩``, ``G_jp = R_j⁻¹F_jpR_j⁻ᵀ`` formed from the
  nonzero lists of the ``F_jp`` (:func:`plan`) as a sum of ``sym(uvᵀ)`` terms (the dense
  congruence for dense ``F_jp``), or, when ``F_jp`` is one or two *stars* ``u e_bᵀ + e_b uᵀ``
  (:func:`_lowrank`), from ``a = R⁻¹u`` and ``R⁻¹e_b`` in one pass per star
  (:func:`_schur_lowrank`); packed so each ``H_pq`` is one contiguous dot product, the
  dots computed in register tiles of 4×2 rows (:func:`_gram_lower`);
* its Cholesky factor in a fixed fill-reducing order with the symbolic pattern computed once
  (:func:`plan`): the block-sparse Schur complement of the piecewise MPC is ~25 % dense and
  its factor ~20× cheaper than the dense one;
* the Newton directions from the same packed ``G``: ``Σ_p⟨G_p, V⟩`` and ``Σ_p Δz_p G_p`` are
  ``p_k·n(n+1)/2`` multiply–adds per block, fewer than the congruences ``⟨F_p, R⁻ᵀVR⁻¹⟩``,
  ``R⁻¹(Σ_p Δz_p F_p)R⁻ᵀ`` (1.5 n³ each) on this data (measured: 2.6× on the directions);
* the step lengths: a block whose ``I + αM`` has a Cholesky factor at the running minimum
  ``α`` does not shorten the step (tested on flat buffers, :func:`_unit_definite`), the others
  get ``−1/λmin(M)`` from a tridiagonal reduction and bisection on Sturm counts.

The per-block stages (NT scaling, Schur complement, the directions' operators, step lengths,
corrector, updates) work on a range of blocks; a large SDP's blocks are split into ranges of
about equal work (:func:`lpvctrl.lmi.ipm.block_chunks`) that run in parallel on numba's
threads (the ``_par_*`` wrappers, one ``prange`` iteration per range, each with its own work
rows and Schur accumulator, padded so no two ranges write one cache line), with the same
arithmetic on one thread or many.

Per-call costs matter at this size: a call with a dozen (n, n) views costs ~0.3 µs of
reference counting, more than the arithmetic of a 3×3 block, which is why the step test works
on flat vectors by index arithmetic (docs/lmi.md, "Per-iteration kernels").

Data layout: every block ``k`` of size ``n_k`` occupies ``n_k²`` consecutive entries (row-major)
of a flat vector from ``offs[k]``; ``Fp`` is (P, N) with one such vector per variable.
Each kernel is checked against its numpy definition in ``tests/test_lmi_ipm.py`` and
``tests/test_ipm_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Status codes of :func:`ipm_iterate` (names in :mod:`lpvctrl.lmi.ipm`; 1, optimal_inaccurate,
#: is decided by the caller from the best iterate).
OPTIMAL, MAX_ITER, STALLED, NUMERICAL, DIVERGED_CODE = 0, 2, 3, 4, 5
#: |objective| or gap beyond this (equilibrated scale): the iterates diverge.
DIVERGED = 1e12
#: LLVM flags of the product and dot-product loops: reassociation lets it vectorize the
#: reductions (measured 4–10× on the n ≤ 14 loops; without it every ``s += a[i]·b[i]`` is a
#: serial chain). Not ``fastmath=True``: that also assumes no NaN/inf, and the definiteness
#: tests (``not s > 0``) and ``np.isfinite`` checks must see them.
FM = {"reassoc", "contract"}


# -- small dense kernels ---------------------------------------------------------------------

@njit(cache=True, nogil=True, fastmath=FM)
def _cholesky_into(A, L):
    """Lower Cholesky factor of ``A`` written into ``L``; False when ``A`` is not ≻ 0.

    Row by row (Cholesky–Banachiewicz): ``L[i, j] = (A[i, j] − ⟨L[i, :j], L[j, :j]⟩)/L[j, j]``
    with both rows contiguous views, so every dot product is one vectorized reduction
    (measured ~2× faster at n = 11–14 than the column-oriented loop over strided ``L[i, k]``
    it replaces). Single-threaded on purpose: LAPACK's ``dpotrf`` is multi-threaded at
    P ≈ 150, and on a machine whose cores are shared its threads spin — measured 6–10× the
    wall time of this loop (docs/benchmarks.md).
    """
    n = A.shape[0]
    for i in range(n):
        Li = L[i]
        for j in range(i):
            Lj = L[j]
            s = 0.0
            for k in range(j):
                s += Li[k] * Lj[k]
            Li[j] = (A[i, j] - s) / Lj[j]
        s = 0.0
        for k in range(i):
            s += Li[k] * Li[k]
        s = A[i, i] - s
        if not s > 0.0:      # also catches NaN
            return False
        Li[i] = np.sqrt(s)
        for j in range(i + 1, n):
            Li[j] = 0.0
    return True


@njit(cache=True, nogil=True, fastmath=FM)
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


@njit(cache=True, nogil=True, fastmath=FM, inline="always")
def _tred2(W, n, d, e, acc):
    """EISPACK ``tred2``'s Householder reduction on ``W`` (the transpose, rows contiguous),
    ``d`` preset to ``W[:, n−1]``, shared by :func:`eig_sym` and :func:`_tridiag_lower`.

    With ``acc`` it also stores what the accumulation of the transformations reads (row
    ``i`` of ``W`` and ``d[i] = h``); those stores touch no entry the reduction reads later,
    so its arithmetic is the same either way: the iterates of both saved MPC problems and
    3000 random eigendecompositions are bit-identical to the two former copies. Inlined
    (numba ``inline="always"``): a call per block with its array arguments would cost more
    than the reduction of a 3×3 block.
    """
    for i in range(n - 1, 0, -1):
        scale = 0.0
        h = 0.0
        for k in range(i):
            scale += abs(d[k])
        if scale == 0.0:
            e[i] = d[i - 1]
            for j in range(i):
                d[j] = W[j, i - 1]
                if acc:
                    W[j, i] = 0.0
                    W[i, j] = 0.0
        else:
            for k in range(i):
                d[k] /= scale
                h += d[k] * d[k]
            f = d[i - 1]
            g = np.sqrt(h)
            if f > 0:
                g = -g
            e[i] = scale * g
            h = h - f * g
            d[i - 1] = f - g
            for j in range(i):
                e[j] = 0.0
            for j in range(i):
                f = d[j]
                if acc:
                    W[i, j] = f
                Wj = W[j]
                g = e[j] + Wj[j] * f
                for k in range(j + 1, i):
                    g += Wj[k] * d[k]
                    e[k] += Wj[k] * f
                e[j] = g
            f = 0.0
            for j in range(i):
                e[j] /= h
                f += e[j] * d[j]
            hh = f / (h + h)
            for j in range(i):
                e[j] -= hh * d[j]
            for j in range(i):
                f = d[j]
                g = e[j]
                Wj = W[j]
                for k in range(j, i):
                    Wj[k] -= (f * e[k] + g * d[k])
                d[j] = Wj[i - 1]
                if acc:
                    Wj[i] = 0.0
        if acc:
            d[i] = h


@njit(cache=True, nogil=True, fastmath=FM)
def _tridiag_lower(A, W, n, d, e):
    """Householder tridiagonal form of the symmetric ``A`` (lower triangle read): diagonal
    ``d[:n]``, off-diagonal ``e[:n-1]`` (``e[i]`` couples ``i`` and ``i+1``), ``W`` n×n work.

    The reduction of :func:`eig_sym` (:func:`_tred2`, EISPACK ``tred2`` on the transpose,
    contiguous rows) without accumulating the transformations: measured ~3× faster at n = 14 than
    a reduction updating the full trailing block (the certificate kernels keep a
    lower-triangle one of their own, :func:`lpvctrl.lmi._cert_kernels._tridiagonalize_lower`).
    """
    for i in range(n):
        for j in range(n):
            W[i, j] = A[j, i]
    for j in range(n):
        d[j] = W[j, n - 1]
        e[j] = 0.0
    _tred2(W, n, d, e, False)
    for j in range(n):
        d[j] = W[j, j]
    for i in range(1, n):          # tred2's e[i] couples i−1 and i
        e[i - 1] = e[i]
    e[n - 1] = 0.0


@njit(cache=True, nogil=True)
def _lambda_min_ws(M, T, d, e, v, p):
    """:func:`lambda_min` with caller-provided work arrays (``T`` n×n; ``d, e, v, p`` ≥ n)."""
    n = M.shape[0]
    _tridiag_lower(M, T, n, d, e)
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
        # is there an eigenvalue below mid? The first negative Sturm pivot answers it, the
        # full count is not needed (bisection on the smallest eigenvalue only)
        below = False
        q = d[0] - mid
        if q < 0.0:
            below = True
        i = 1
        while not below and i < n:
            if q == 0.0:
                q = tiny
            q = d[i] - mid - e[i - 1] * e[i - 1] / q
            if q < 0.0:
                below = True
            i += 1
        if below:
            hi = mid
        else:
            lo = mid
    return lo


@njit(cache=True, nogil=True)
def lambda_min(M):
    """Smallest eigenvalue of the symmetric ``M`` (a lower bound to rounding).

    Householder reduction to tridiagonal form, then bisection on Sturm counts from the
    Gershgorin bound to a relative width of 1e-12; the lower end of the last interval is
    returned.
    """
    n = M.shape[0]
    return _lambda_min_ws(M, np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n),
                          np.empty(n))


@njit(cache=True, nogil=True)
def _hypot(a, b):
    """``√(a² + b²)``; libm's ``hypot`` only where the squares could over- or underflow."""
    r = np.sqrt(a * a + b * b)
    if r == 0.0 or r > 1e300 or r < 1e-150:
        return np.hypot(a, b)
    return r


@njit(cache=True, nogil=True, fastmath=FM)
def eig_sym(A, w, Vt, e):
    """Eigendecomposition ``A = Vᵀ diag(w) V`` of the symmetric ``A`` (n ≤ ~20), in place.

    Householder tridiagonalization with accumulation, then the implicit QL iteration with
    Wilkinson shifts (EISPACK ``tred2``/``tql2``); ``w`` ascending, the rows of ``Vt`` the
    orthonormal eigenvectors, ``e`` (≥ n) work. Only the lower triangle of ``A`` is read
    (``tred2``'s convention; the NT scaling forms only that half). ``tred2`` runs on the
    transpose so its inner loops walk contiguous rows. At n = 11 this is ~3× faster than LAPACK's
    ``dsyevd`` through numba (call and workspace overhead) and ~2.5× faster than a cyclic
    Jacobi sweep (docs/benchmarks.md). Returns False when the QL iteration does not converge
    (NaN or inf data).
    """
    n = A.shape[0]
    # tred2 on W = Vᵀ: EISPACK's loops run down the columns of the lower triangle; on the
    # transpose they run along contiguous rows (the same operations in the same order, so
    # the same rounding), and the eigenvectors come out by rows without a transposition
    W = Vt
    d = w
    for i in range(n):
        for j in range(n):
            W[i, j] = A[j, i]
    for j in range(n):
        d[j] = W[j, n - 1]
    # tred2: Householder reduction, W accumulates the transformations (by rows)
    _tred2(W, n, d, e, True)
    for i in range(n - 1):
        W[i, n - 1] = W[i, i]
        W[i, i] = 1.0
        h = d[i + 1]
        Wi1 = W[i + 1]
        if h != 0.0:
            for k in range(i + 1):
                d[k] = Wi1[k] / h
            for j in range(i + 1):
                Wj = W[j]
                g = 0.0
                for k in range(i + 1):
                    g += Wi1[k] * Wj[k]
                for k in range(i + 1):
                    Wj[k] -= g * d[k]
        for k in range(i + 1):
            Wi1[k] = 0.0
    for j in range(n):
        d[j] = W[j, n - 1]
        W[j, n - 1] = 0.0
    W[n - 1, n - 1] = 1.0
    e[0] = 0.0
    V = W                # eigenvectors by rows from here: the QL rotations are contiguous
    # tql2: implicit QL on the tridiagonal (d, e)
    for i in range(1, n):
        e[i - 1] = e[i]
    e[n - 1] = 0.0
    f = 0.0
    tst1 = 0.0
    eps = 2.0 ** -52
    ok = True
    for l in range(n):  # noqa: E741 (EISPACK's name)
        tst1 = max(tst1, abs(d[l]) + abs(e[l]))
        m = l
        while m < n - 1:
            if abs(e[m]) <= eps * tst1:
                break
            m += 1
        if m > l:
            it = 0
            while True:
                it += 1
                g = d[l]
                p = (d[l + 1] - g) / (2.0 * e[l])
                r = _hypot(p, 1.0)
                if p < 0:
                    r = -r
                d[l] = e[l] / (p + r)
                d[l + 1] = e[l] * (p + r)
                dl1 = d[l + 1]
                h = g - d[l]
                for i in range(l + 2, n):
                    d[i] -= h
                f += h
                p = d[m]
                c = 1.0
                c2 = c
                c3 = c
                el1 = e[l + 1]
                s = 0.0
                s2 = 0.0
                for i in range(m - 1, l - 1, -1):
                    c3 = c2
                    c2 = c
                    s2 = s
                    g = c * e[i]
                    h = c * p
                    r = _hypot(p, e[i])
                    e[i + 1] = s * r
                    s = e[i] / r
                    c = p / r
                    p = c * d[i] - s * g
                    d[i + 1] = h + s * (c * g + s * d[i])
                    for k in range(n):
                        h = V[i + 1, k]
                        V[i + 1, k] = s * V[i, k] + c * h
                        V[i, k] = c * V[i, k] - s * h
                p = -s * s2 * c3 * el1 * e[l] / dl1
                e[l] = s * p
                d[l] = c * p
                if not abs(e[l]) > eps * tst1:
                    break
                if it >= 60:
                    ok = False
                    break
        d[l] = d[l] + f
        e[l] = 0.0
    # ascending, as numpy's eigh (the NT scaling's λ order is then the old one)
    for i in range(n - 1):
        k = i
        p = d[i]
        for j in range(i + 1, n):
            if d[j] < p:
                k = j
                p = d[j]
        if k != i:
            d[k] = d[i]
            d[i] = p
            for j in range(n):
                p = V[i, j]
                V[i, j] = V[k, j]
                V[k, j] = p
    for i in range(n):
        if not np.isfinite(d[i]):
            ok = False
    return ok


@njit(cache=True, nogil=True, fastmath=FM, inline="always")
def _product_into(A, Y, B, n):
    """``B = A Y`` of n×n matrices by rows (contiguous inner loop); inlined, so the callers'
    compiled arithmetic is that of the loop written in place."""
    for i in range(n):
        for j in range(n):
            B[i, j] = 0.0
        for k in range(n):
            a = A[i, k]
            for j in range(n):
                B[i, j] += a * Y[k, j]


@njit(cache=True, nogil=True, fastmath=FM)
def congruence_into(A, Y, X, B):
    """``X = A Y Aᵀ`` for a symmetric ``Y`` (all n×n; ``B`` work); ``X`` exactly symmetric.

    ``B = AY`` by rows (contiguous inner loop), then the upper triangle of ``B Aᵀ`` from row
    dots, mirrored: 1.5 n³ multiply–adds.
    """
    n = A.shape[0]
    _product_into(A, Y, B, n)
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += B[i, k] * A[j, k]
            X[i, j] = s
            X[j, i] = s


@njit(cache=True, nogil=True, fastmath=FM, inline="always")
def _nt_into(S, Z, R, Ri, RiT, lam, Ls, Lsi, C, B, Vt, w, e, need_R):
    """NT scaling of one block into caller buffers (see :func:`nt_block`); False on failure.

    ``R`` itself only with ``need_R`` (the iteration's exact updates never read it: 1.3 % of
    an iteration on the vehicle), ``R⁻¹`` and ``R⁻ᵀ`` always. Inlined (numba
    ``inline="always"``) into :func:`_nt_range`: a call per block with its thirteen array
    views cost 1.4 % of an iteration on the vehicle's 58 blocks.

    The triangular factor is exploited and every inner loop runs along contiguous rows:
    ``B = LsᵀZ`` (rows of ``Z``), the lower triangle of ``C = B Ls`` (the only part
    :func:`eig_sym` reads), ``R = Ls V Λ^{-1/2}`` by rows, and ``R⁻ᵀ = Ls⁻ᵀ V Λ^{1/2}`` by
    back substitution on the rows of ``V Λ^{1/2}`` (no explicit ``Ls⁻¹``: ``n²(n−1)/2``
    multiply–adds instead of ``n³/6 + n²(n+1)/2``). ``Lsi`` holds ``V Λ^{±1/2}`` (work).
    """
    n = S.shape[0]
    if not _cholesky_into(S, Ls):
        return False
    # B = Lsᵀ Z  (row i of Lsᵀ is column i of Ls: entries k ≥ i)
    for i in range(n):
        Bi = B[i]
        for j in range(n):
            Bi[j] = 0.0
    for k in range(n):
        Zk = Z[k]
        for i in range(k + 1):
            a = Ls[k, i]
            Bi = B[i]
            for j in range(n):
                Bi[j] += a * Zk[j]
    # the lower triangle of C = B Ls: C[i, :i+1] = Σ_k B[i, k]·Ls[k, :min(k, i)+1]
    for i in range(n):
        Ci = C[i]
        Bi = B[i]
        for j in range(i + 1):
            Ci[j] = 0.0
        for k in range(n):
            a = Bi[k]
            Lk = Ls[k]
            for j in range(min(k, i) + 1):
                Ci[j] += a * Lk[j]
    if not eig_sym(C, w, Vt, e):
        return False
    if not w[0] > 0.0:
        return False
    for i in range(n):
        lam[i] = np.sqrt(w[i])
    # R = Ls · (V Λ^{-1/2}) by rows; Lsi ← V Λ^{-1/2} (row k: entries Vt[j, k]·λ_j^{-1/2})
    for j in range(n):
        sj = 1.0 / np.sqrt(lam[j])
        Vj = Vt[j]
        for k in range(n):
            Lsi[k, j] = Vj[k] * sj
    for i in range(n if need_R else 0):
        Rr = R[i]
        for j in range(n):
            Rr[j] = 0.0
        Lr = Ls[i]
        for k in range(i + 1):
            a = Lr[k]
            Vk = Lsi[k]
            for j in range(n):
                Rr[j] += a * Vk[j]
    # R⁻ᵀ = Ls⁻ᵀ (V Λ^{1/2}): row i = (row i of VΛ^{1/2} − Σ_{k>i} Ls[k, i]·row k) / Ls[i, i]
    for j in range(n):
        sj = np.sqrt(lam[j])
        Vj = Vt[j]
        for k in range(n):
            Lsi[k, j] = Vj[k] * sj
    for i in range(n - 1, -1, -1):
        Ti = RiT[i]
        Vi = Lsi[i]
        for j in range(n):
            Ti[j] = Vi[j]
        for k in range(i + 1, n):
            a = Ls[k, i]
            Tk = RiT[k]
            for j in range(n):
                Ti[j] -= a * Tk[j]
        d = 1.0 / Ls[i, i]
        for j in range(n):
            Ti[j] *= d
    for i in range(n):
        for j in range(n):
            Ri[j, i] = RiT[i, j]
    return True


@njit(cache=True, nogil=True)
def nt_block(S, Z):
    """NT scaling of one block: ``R``, ``R⁻¹``, ``λ`` with ``RᵀZR = R⁻¹SR⁻ᵀ = diag(λ)``.

    With ``S = LsLsᵀ`` and ``Lsᵀ Z Ls = V diag(λ²) Vᵀ``: ``R = Ls V diag(λ)^{-1/2}`` and
    ``R⁻¹ = diag(λ)^{1/2} Vᵀ Ls⁻¹``. ``ok`` is False when ``S`` is not positive definite or
    the scaled dual has a non-positive eigenvalue.
    """
    n = S.shape[0]
    R = np.empty((n, n))
    Ri = np.empty((n, n))
    lam = np.empty(n)
    ok = _nt_into(S, Z, R, Ri, np.empty((n, n)), lam, np.empty((n, n)), np.empty((n, n)),
                  np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty(n),
                  np.empty(n), True)
    return R, Ri, lam, ok


@njit(cache=True, nogil=True, fastmath=FM)
def _max_step_ws(isq, D, cur, M, T, L, d, e, v, p):
    """Largest ``α ≤ cur`` with ``Λ + αD ⪰ 0`` (``isq = λ^{-1/2}``), caller work arrays."""
    n = isq.size
    # the Cholesky test reads the lower triangle only; M is formed when it fails
    for i in range(n):
        ci = cur * isq[i]
        Ti = T[i]
        Di = D[i]
        for j in range(i + 1):
            Ti[j] = ci * Di[j] * isq[j]
        Ti[i] += 1.0
    if _cholesky_into(T, L):
        return cur
    for i in range(n):
        for j in range(n):
            M[i, j] = isq[i] * D[i, j] * isq[j]
    lmin = _lambda_min_ws(M, T, d, e, v, p)
    return min(cur, -1.0 / lmin) if lmin < 0.0 else cur


@njit(cache=True, nogil=True)
def block_max_step(lam, D, unit):
    """Largest ``α ≤ unit`` with ``diag(lam) + α D ⪰ 0`` for one block.

    With ``M = Λ^{-1/2} D Λ^{-1/2}``: when ``I + unit·M`` has a Cholesky factor the answer is
    ``unit``, otherwise ``−1/λmin(M)``.
    """
    n = lam.size
    isq = 1.0 / np.sqrt(lam)
    return _max_step_ws(isq, D, unit, np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
                        np.empty(n), np.empty(n), np.empty(n), np.empty(n))


@njit(cache=True, nogil=True)
def _blk(x, offs, sizes, k):
    """Block ``k`` of a flat vector as an (n, n) view."""
    n = sizes[k]
    return x[offs[k]:offs[k] + n * n].reshape(n, n)


@njit(cache=True, nogil=True)
def _sq(buf, n):
    """The first ``n²`` entries of a work vector as an (n, n) view."""
    return buf[:n * n].reshape(n, n)


# -- the symbolic plan: nonzero lists and the fill-reducing order of H --------------------

@njit(cache=True, nogil=True)
def _min_degree(A):
    """Minimum-degree elimination order of the symmetric pattern ``A`` (modified in place).

    Ties go to the lowest index (deterministic). ``O(P³)`` on a boolean matrix: ~1 ms at
    P = 154, once per LMI structure.
    """
    P = A.shape[0]
    alive = np.ones(P, dtype=np.bool_)
    deg = np.zeros(P, dtype=np.int64)
    order = np.empty(P, dtype=np.int64)
    nb = np.empty(P, dtype=np.int64)
    for i in range(P):
        A[i, i] = False
        for j in range(P):
            if A[i, j]:
                deg[i] += 1
    for step in range(P):
        best = -1
        for i in range(P):
            if alive[i] and (best < 0 or deg[i] < deg[best]):
                best = i
        order[step] = best
        alive[best] = False
        m = 0
        for j in range(P):
            if alive[j] and A[best, j]:
                nb[m] = j
                m += 1
        for a in range(m):
            for b in range(m):
                if a != b:
                    A[nb[a], nb[b]] = True
        for a in range(m):
            t = 0
            for j in range(P):
                if alive[j] and A[nb[a], j]:
                    t += 1
            deg[nb[a]] = t
    return order


@njit(cache=True, nogil=True)
def _symbolic(A, perm):
    """Pattern of the Cholesky factor of ``A`` (bool, symmetric) in the order ``perm``.

    ``perm[p]`` is the position of variable ``p``. Returns ``(cp_off, cp_idx, rp_off, rp_idx,
    flops)``: column ``j`` of ``L`` has rows ``cp_idx[cp_off[j]:cp_off[j+1]]`` (the diagonal
    first, then ascending), row ``j`` has columns ``rp_idx[rp_off[j]:rp_off[j+1]]`` (< j,
    ascending); ``flops`` = Σ_j |column j|².
    """
    P = A.shape[0]
    B = np.zeros((P, P), dtype=np.bool_)
    for i in range(P):
        for j in range(P):
            if A[i, j]:
                B[perm[i], perm[j]] = True
    rows = np.empty(P, dtype=np.int64)
    nnz = 0
    flops = 0
    for j in range(P):
        m = 0
        for i in range(j + 1, P):
            if B[i, j]:
                rows[m] = i
                m += 1
        for a in range(m):
            for b in range(a + 1, m):
                B[rows[b], rows[a]] = True
        nnz += m + 1
        flops += (m + 1) * (m + 1)
    cp_off = np.zeros(P + 1, dtype=np.int64)
    cp_idx = np.empty(nnz, dtype=np.int64)
    rp_off = np.zeros(P + 1, dtype=np.int64)
    rp_idx = np.empty(nnz - P, dtype=np.int64)
    t = 0
    for j in range(P):
        cp_idx[t] = j
        t += 1
        for i in range(j + 1, P):
            if B[i, j]:
                cp_idx[t] = i
                t += 1
        cp_off[j + 1] = t
    t = 0
    for i in range(P):
        for j in range(i):
            if B[i, j]:
                rp_idx[t] = j
                t += 1
        rp_off[i + 1] = t
    return cp_off, cp_idx, rp_off, rp_idx, flops


#: Largest number of stars (:func:`_lowrank`) of an ``F_p`` restricted to a block that takes the
#: low-rank formation of ``G_p``; an ``F_p`` that needs more keeps the entry-wise one.
LOWRANK_TERMS = 2


@njit(cache=True, nogil=True)
def _lowrank(eoff, ea, eb, voff, sizes, maxt):
    """Low-rank factors of the ``F_kp``, fixed with the pattern (part of :func:`plan`).

    Each slot's nonzero pattern is covered greedily by *stars*, the uncovered entries of one
    row ``b`` of the symmetric ``F`` (the row with most of them first, ties to the lowest
    index), which writes ``F_p = Σ_t c_t sym2(x_t, y_t)``, ``sym2(x, y) = (xyᵀ + yxᵀ)/2``,
    exactly (no eigendecomposition, no rounding): a star of one entry ``f`` is ``c = 2f``
    (``c = f`` on the diagonal) with unit ``x = e_a``, ``y = e_b``; a star of several is
    ``c = 2``, ``y = e_b``, ``x = F[:, b]`` with its diagonal entry halved (rank ≤ 2). A slot
    takes the low-rank formation when it needs at most ``maxt`` stars and one of them has
    several entries (a slot of single entries gains nothing: its terms are its entries).

    Returns ``(toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i, xent_e, xent_w)``: terms
    ``toff[u]:toff[u+1]`` of slot ``u`` (none: the entry-wise formation), each
    ``c = tcoef·f̃[tent]`` (``tcoef`` when ``tent < 0``) with vectors ``tx``, ``ty`` local to
    the block; vectors ``xoff[k]:xoff[k+1]`` of block ``k``, vector ``v`` with the entries
    ``xent_off[v]:xent_off[v+1]``, component ``xent_i`` of value ``xent_w·f̃[xent_e]``
    (``xent_w`` when ``xent_e < 0``: the unit vectors, shared by the block's slots).
    """
    J = sizes.size
    ns = eoff.size - 1
    ne = ea.size
    nmax = 1
    for k in range(J):
        nmax = max(nmax, sizes[k])
    # pass 1: the star of every entry (its centre) and the number of stars of every slot
    deg = np.zeros(nmax, dtype=np.int64)
    cov = np.zeros(ne, dtype=np.bool_)
    cen = np.empty(ne, dtype=np.int64)
    nterm = np.zeros(ns, dtype=np.int64)
    for u in range(ns):
        e0, e1 = eoff[u], eoff[u + 1]
        left = e1 - e0
        t = 0
        multi = False
        while left > 0 and t <= maxt:
            for i in range(nmax):
                deg[i] = 0
            for e in range(e0, e1):
                if not cov[e]:
                    deg[ea[e]] += 1
                    if eb[e] != ea[e]:
                        deg[eb[e]] += 1
            b = 0
            for i in range(nmax):
                if deg[i] > deg[b]:
                    b = i
            multi = multi or deg[b] > 1
            for e in range(e0, e1):
                if not cov[e] and (ea[e] == b or eb[e] == b):
                    cov[e] = True
                    cen[e] = b
                    left -= 1
            t += 1
        if left == 0 and t <= maxt and multi:
            nterm[u] = t
    # pass 2: terms and vectors
    toff = np.zeros(ns + 1, dtype=np.int64)
    for u in range(ns):
        toff[u + 1] = toff[u] + nterm[u]
    nt = toff[ns]
    tcoef = np.empty(nt)
    tent = np.empty(nt, dtype=np.int64)
    tx = np.empty(nt, dtype=np.int64)
    ty = np.empty(nt, dtype=np.int64)
    cap = ne + nmax * J
    xoff = np.zeros(J + 1, dtype=np.int64)
    xent_off = np.zeros(cap + 1, dtype=np.int64)
    xent_i = np.empty(cap, dtype=np.int64)
    xent_e = np.empty(cap, dtype=np.int64)
    xent_w = np.empty(cap)
    unit = np.empty(nmax, dtype=np.int64)
    nv = 0
    nx = 0
    for k in range(J):
        for i in range(nmax):
            unit[i] = -1
        v0 = nv
        for u in range(voff[k], voff[k + 1]):
            if nterm[u] == 0:
                continue
            tt = toff[u]
            e0, e1 = eoff[u], eoff[u + 1]
            for e in range(e0, e1):
                b = cen[e]
                first = True             # the star's first entry emits its term
                for e2 in range(e0, e):
                    if cen[e2] == b:
                        first = False
                if not first:
                    continue
                m = 0
                for e2 in range(e, e1):
                    if cen[e2] == b:
                        m += 1
                if m == 1:
                    a = ea[e] if eb[e] == b else eb[e]
                    tcoef[tt] = 1.0 if ea[e] == eb[e] else 2.0
                    tent[tt] = e
                    ends = (a, b)
                else:
                    a = -1
                    tcoef[tt] = 2.0
                    tent[tt] = -1
                    tx[tt] = nv - v0
                    for e2 in range(e, e1):
                        if cen[e2] == b:
                            i = ea[e2] if eb[e2] == b else eb[e2]
                            xent_i[nx], xent_e[nx] = i, e2
                            xent_w[nx] = 0.5 if i == b else 1.0
                            nx += 1
                    nv += 1
                    xent_off[nv] = nx
                    ends = (b, b)
                for w in ends:
                    if unit[w] < 0:
                        unit[w] = nv - v0
                        xent_i[nx], xent_e[nx], xent_w[nx] = w, -1, 1.0
                        nx += 1
                        nv += 1
                        xent_off[nv] = nx
                if a >= 0:
                    tx[tt] = unit[a]
                ty[tt] = unit[b]
                tt += 1
        xoff[k + 1] = nv
    return (toff, tcoef, tent, tx, ty, xoff, xent_off[:nv + 1].copy(), xent_i[:nx].copy(),
            xent_e[:nx].copy(), xent_w[:nx].copy())


@njit(cache=True, nogil=True)
def plan(Fp, sizes, offs):
    """The fixed structure of the iteration, computed once per LMI data pattern.

    Returns ``(vidx, voff, eoff, ea, eb, eflat, eflat2, perm, cp_off, cp_idx, rp_off,
    rp_idx, toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i, xent_e, xent_w)``:

    * slots ``voff[k]:voff[k+1]`` of block ``k`` are its variables with a nonzero ``F_p``
      (``vidx[slot]``, ascending), and entries ``eoff[slot]:eoff[slot+1]`` that variable's
      nonzero upper-triangle positions ``(ea, eb)``, ``a ≤ b``, at flat indices ``eflat``
      (``a·n + b`` from the block's offset) and ``eflat2`` (the mirrored ``b·n + a``);
    * ``perm[p]``: the position of variable ``p`` in the Cholesky factor of ``H`` (minimum
      degree when it saves ≥ 10 % of the factor's work, else the natural order) and the
      factor's symbolic pattern (:func:`_symbolic`);
    * the low-rank factors of the ``F_kp`` that have them (:func:`_lowrank`).
    """
    P, N = Fp.shape
    J = sizes.size
    pat = np.zeros((P, P), dtype=np.bool_)
    for p in range(P):
        pat[p, p] = True
    nslot = 0
    nent = 0
    for k in range(J):
        n, o = sizes[k], offs[k]
        for p in range(P):
            m = 0
            for a in range(n):
                for b in range(a, n):
                    if Fp[p, o + a * n + b] != 0.0 or Fp[p, o + b * n + a] != 0.0:
                        m += 1
            if m > 0:
                nslot += 1
                nent += m
    vidx = np.empty(nslot, dtype=np.int64)
    voff = np.zeros(J + 1, dtype=np.int64)
    eoff = np.zeros(nslot + 1, dtype=np.int64)
    ea = np.empty(nent, dtype=np.int64)
    eb = np.empty(nent, dtype=np.int64)
    eflat = np.empty(nent, dtype=np.int64)
    eflat2 = np.empty(nent, dtype=np.int64)
    s = 0
    t = 0
    for k in range(J):
        n, o = sizes[k], offs[k]
        for p in range(P):
            m = 0
            for a in range(n):
                for b in range(a, n):
                    if Fp[p, o + a * n + b] != 0.0 or Fp[p, o + b * n + a] != 0.0:
                        ea[t] = a
                        eb[t] = b
                        eflat[t] = o + a * n + b
                        eflat2[t] = o + b * n + a
                        t += 1
                        m += 1
            if m > 0:
                vidx[s] = p
                s += 1
                eoff[s] = t
        voff[k + 1] = s
        for u in range(voff[k], s):
            for w in range(voff[k], s):
                pat[vidx[u], vidx[w]] = True
    natural = np.arange(P)
    c0 = _symbolic(pat, natural)
    order = _min_degree(pat.copy())
    perm = np.empty(P, dtype=np.int64)
    for i in range(P):
        perm[order[i]] = i
    c1 = _symbolic(pat, perm)
    if not c1[4] <= 0.9 * c0[4]:
        perm, c1 = natural, c0
    lr = _lowrank(eoff, ea, eb, voff, sizes, LOWRANK_TERMS)
    return (vidx, voff, eoff, ea, eb, eflat, eflat2, perm, c1[0], c1[1], c1[2], c1[3],
            lr[0], lr[1], lr[2], lr[3], lr[4], lr[5], lr[6], lr[7], lr[8], lr[9])


@njit(cache=True, nogil=True)
def fp_stats(Fp, sizes, offs):
    """What equilibration and the start need of ``Fp`` (P, N), in one pass over it.

    Returns ``(amax, sq, rows, cols, vals)``: per block ``k`` the largest ``|F_kp|`` over
    every ``p`` (J,), the squared norms ``‖F_kp‖²`` (P, J), and the nonzeros in the order of
    ``np.nonzero`` (row by row). A NaN entry makes its block's ``amax`` NaN (as numpy's
    reductions do). The numpy version (``reduceat`` and ``nonzero``) took 0.5–0.9 ms on the
    (25, 2377) data of (3.19), computed again at every update (a new ``F̄``, new values).
    """
    P = Fp.shape[0]
    J = sizes.size
    amax = np.zeros(J)
    sq = np.zeros((P, J))
    nnz = 0
    for p in range(P):
        for k in range(J):
            m = amax[k]
            t = 0.0
            for i in range(offs[k], offs[k + 1]):
                v = Fp[p, i]
                if v != 0.0:
                    nnz += 1
                    a = abs(v)
                    if a != a or m != m:
                        m = np.nan
                    elif a > m:
                        m = a
                    t += v * v
            amax[k] = m
            sq[p, k] += t
    rows = np.empty(nnz, dtype=np.int64)
    cols = np.empty(nnz, dtype=np.int64)
    vals = np.empty(nnz)
    e = 0
    for p in range(P):
        for i in range(Fp.shape[1]):
            v = Fp[p, i]
            if v != 0.0:
                rows[e] = p
                cols[e] = i
                vals[e] = v
                e += 1
    return amax, sq, rows, cols, vals


# -- the sparse Schur complement and its factor ---------------------------------------------

@njit(cache=True, nogil=True, fastmath=FM)
def sparse_cholesky(Hd, cp_off, cp_idx, rp_off, rp_idx, Lv, acc, ptr):
    """Left-looking Cholesky of ``H`` on the symbolic pattern of :func:`_symbolic`.

    ``Hd`` (P, P) holds the lower triangle of ``H`` in factor order; its pattern entries are
    read and reset to 0 (ready for the next assembly). ``Lv[cp_off[j]:cp_off[j+1]]`` receives
    column ``j`` of ``L`` on the rows ``cp_idx``. False when ``H`` is not ≻ 0 (or NaN).
    """
    P = Hd.shape[0]
    for j in range(P):
        ptr[j] = cp_off[j] + 1
    for j in range(P):
        c0, c1 = cp_off[j], cp_off[j + 1]
        for t in range(c0, c1):
            i = cp_idx[t]
            acc[i] = Hd[i, j]
            Hd[i, j] = 0.0
        for r in range(rp_off[j], rp_off[j + 1]):
            k = rp_idx[r]
            t = ptr[k]            # the position of row j in column k
            ptr[k] = t + 1
            ljk = Lv[t]
            for u in range(t, cp_off[k + 1]):
                acc[cp_idx[u]] -= Lv[u] * ljk
        d = acc[j]
        if not d > 0.0:           # also catches NaN
            return False
        d = np.sqrt(d)
        Lv[c0] = d
        for t in range(c0 + 1, c1):
            Lv[t] = acc[cp_idx[t]] / d
    return True


@njit(cache=True, nogil=True, fastmath=FM)
def sparse_solve(Lv, cp_off, cp_idx, perm, b, y, out):
    """``out`` with ``H out = b`` from the factor of :func:`sparse_cholesky` (``y`` work)."""
    P = b.size
    for p in range(P):
        y[perm[p]] = b[p]
    for j in range(P):
        c0 = cp_off[j]
        yj = y[j] / Lv[c0]
        y[j] = yj
        for t in range(c0 + 1, cp_off[j + 1]):
            y[cp_idx[t]] -= Lv[t] * yj
    for j in range(P - 1, -1, -1):
        c0 = cp_off[j]
        s = y[j]
        for t in range(c0 + 1, cp_off[j + 1]):
            s -= Lv[t] * y[cp_idx[t]]
        y[j] = s / Lv[c0]
    for p in range(P):
        out[p] = y[perm[p]]


@njit(cache=True, nogil=True, fastmath=FM)
def _schur_gram(Ri, RiT, s0, s1, eoff, ea, eb, fv, vidx, perm, Hd, Gb, Fb, B, C):
    """``H_pq += ⟨G_p, G_q⟩`` for the slots ``s0:s1`` of one block, ``G_p = R⁻¹F_pR⁻ᵀ``.

    ``G_p`` is formed packed in ``Gb`` (the upper triangle by rows, off-diagonal entries
    ×√2, so ``⟨G_p, G_q⟩`` is one contiguous dot product): from its nonzero entries as
    ``Σ f·sym(uvᵀ)`` with ``u, v`` rows of ``R⁻ᵀ`` (``m̃·n²`` multiply–adds) when ``F_p`` has
    ``m̃ < 1.5n`` upper-triangle nonzeros, else by the dense congruence (1.5 n³; work ``Fb``,
    ``B``, ``C``). Both sum the same products, so the rounding is that of ``Ri @ F_p @ Ri.T``.

    The Gram form is kept on purpose: the algebraically equal pairwise sum
    ``tr(F_p W F_q W)``, ``W = R⁻ᵀR⁻¹``, needs ~3× fewer operations on the vehicle data but
    its rounding is ``ε‖R⁻¹‖⁴`` instead of ``ε‖R⁻¹‖²‖G‖``: near the solution (ill-conditioned
    ``R``) the computed ``H`` lost definiteness and the solve ended ``numerical`` 7
    iterations early (docs/benchmarks.md).
    """
    _form_entries(Ri, RiT, s0, s0, s1, eoff, ea, eb, fv, Gb, Fb, B, C)
    n = Ri.shape[0]
    _gram_lower(Gb, s0, s1, n * (n + 1) // 2, vidx, perm, Hd, 0, s1 - s0, s1 - s0)


@njit(cache=True, nogil=True, fastmath=FM)
def _form_entries(Ri, RiT, s0, u0, u1, eoff, ea, eb, fv, Gb, Fb, B, C):
    """The packed ``G_p`` of the slots ``u0:u1`` (rows from slot ``s0``) from their nonzero
    entries (:func:`_schur_gram`)."""
    n = Ri.shape[0]
    npk = n * (n + 1) // 2
    r2 = np.sqrt(2.0)
    for u in range(u0, u1):
        g = Gb[(u - s0) * npk:(u - s0 + 1) * npk]
        m = eoff[u + 1] - eoff[u]
        if 2 * m < 3 * n:
            for t in range(npk):
                g[t] = 0.0
            for e in range(eoff[u], eoff[u + 1]):
                a, b, f = ea[e], eb[e], fv[e]
                ra = RiT[a]
                rb = RiT[b]
                fs = f * r2           # the √2 of the packed off-diagonal, folded in
                t0 = 0
                for i in range(n):
                    # row i of the packed upper triangle: entries (i, i:n), the diagonal
                    # first, then the off-diagonal (i, i+1:n) already ×√2
                    row = g[t0 + 1:t0 + n - i]
                    if a == b:
                        g[t0] += f * ra[i] * ra[i]
                        fi = fs * ra[i]
                        for jj in range(n - i - 1):
                            row[jj] += fi * ra[i + 1 + jj]
                    else:
                        g[t0] += 2.0 * f * ra[i] * rb[i]
                        fu = fs * ra[i]
                        fw_ = fs * rb[i]
                        for jj in range(n - i - 1):
                            row[jj] += fu * rb[i + 1 + jj] + fw_ * ra[i + 1 + jj]
                    t0 += n - i
        else:
            F = _sq(Fb, n)
            for e in range(n * n):
                Fb[e] = 0.0
            for e in range(eoff[u], eoff[u + 1]):
                F[ea[e], eb[e]] = fv[e]
                F[eb[e], ea[e]] = fv[e]
            X = _sq(B, n)
            congruence_into(Ri, F, X, _sq(C, n))
            t = 0
            for i in range(n):
                g[t] = X[i, i]
                t += 1
                for j in range(i + 1, n):
                    g[t] = X[i, j] * r2
                    t += 1


@njit(cache=True, nogil=True, fastmath=FM)
def _schur_lowrank(Ri, RiT, s0, s1, eoff, ea, eb, fv, vidx, perm, Hd, Gb, Fb, B, C, toff, tcv,
                   tx, ty, x0, x1, xent_off, xent_i, xval, X):
    """:func:`_schur_gram` with the low-rank formation of the slots that have factors.

    The block's vectors are mapped once, ``X[v] = R⁻¹x_v = Σ_i x_vi·(row i of R⁻ᵀ)`` (``X``
    work, ≥ (x1 − x0)·n), then ``G_p = Σ_t c_t sym2(a_t, b_t)`` packed (diagonal
    ``c·a_i b_i``, off-diagonal ``√2·c·(a_i b_j + b_i a_j)/2``): one pass over the packed
    triangle per star instead of one per entry of ``F_p`` (terms and vectors of
    :func:`_lowrank`, values ``tcv`` and ``xval``). The other slots are formed from their
    entries; ``H`` then from the packed dots, as there.
    """
    n = Ri.shape[0]
    npk = n * (n + 1) // 2
    r2 = np.sqrt(2.0)
    nc = x1 - x0
    for v in range(nc):
        xr = X[v * n:(v + 1) * n]
        for j in range(n):
            xr[j] = 0.0
        for e in range(xent_off[x0 + v], xent_off[x0 + v + 1]):
            w = xval[e]
            ri = RiT[xent_i[e]]
            for j in range(n):
                xr[j] += w * ri[j]
    for u in range(s0, s1):
        m = eoff[u + 1] - eoff[u]
        if toff[u + 1] == toff[u] and 2 * m >= 3 * n:
            _form_entries(Ri, RiT, s0, u, u + 1, eoff, ea, eb, fv, Gb, Fb, B, C)
            continue
        g = Gb[(u - s0) * npk:(u - s0 + 1) * npk]
        for t in range(npk):
            g[t] = 0.0
        # the entries of F_p, unless it has factors; a call per slot to _form_entries ate
        # the gain (measured on the vehicle, docs/lmi.md), inlined by numba as well
        for e in range(eoff[u], eoff[u + 1] if toff[u + 1] == toff[u] else eoff[u]):
            a, b, f = ea[e], eb[e], fv[e]
            ra = RiT[a]
            rb = RiT[b]
            fs = f * r2
            t0 = 0
            for i in range(n):
                row = g[t0 + 1:t0 + n - i]
                if a == b:
                    g[t0] += f * ra[i] * ra[i]
                    fi = fs * ra[i]
                    for jj in range(n - i - 1):
                        row[jj] += fi * ra[i + 1 + jj]
                else:
                    g[t0] += 2.0 * f * ra[i] * rb[i]
                    fu = fs * ra[i]
                    fw_ = fs * rb[i]
                    for jj in range(n - i - 1):
                        row[jj] += fu * rb[i + 1 + jj] + fw_ * ra[i + 1 + jj]
                t0 += n - i
        for t in range(toff[u], toff[u + 1]):
            c = tcv[t]
            ra = X[tx[t] * n:(tx[t] + 1) * n]
            rb = X[ty[t] * n:(ty[t] + 1) * n]
            t0 = 0
            if tx[t] == ty[t]:
                fs = c * r2
                for i in range(n):
                    row = g[t0 + 1:t0 + n - i]
                    g[t0] += c * ra[i] * ra[i]
                    fi = fs * ra[i]
                    for jj in range(n - i - 1):
                        row[jj] += fi * ra[i + 1 + jj]
                    t0 += n - i
            else:
                fs = c * (0.5 * r2)
                for i in range(n):
                    row = g[t0 + 1:t0 + n - i]
                    g[t0] += c * ra[i] * rb[i]
                    fu = fs * ra[i]
                    fw_ = fs * rb[i]
                    for jj in range(n - i - 1):
                        row[jj] += fu * rb[i + 1 + jj] + fw_ * ra[i + 1 + jj]
                    t0 += n - i
    _gram_lower(Gb, s0, s1, npk, vidx, perm, Hd, 0, s1 - s0, s1 - s0)


@njit(cache=True, nogil=True)
def _hadd(Hd, i, j, t):
    """``H_ij += t`` into the lower triangle (factor order) of ``Hd``."""
    if i >= j:
        Hd[i, j] += t
    else:
        Hd[j, i] += t


@njit(cache=True, nogil=True, fastmath=FM)
def _gram_lower(Gb, s0, s1, npk, vidx, perm, Hd, r0, r1, vmax):
    """``H_pq += ⟨G_p, G_q⟩`` for the slots ``s0:s1`` (packed rows in ``Gb``): rows
    ``p = s0+r0 … s0+r1−1`` against ``q ≤ p`` with ``q < s0+vmax``.

    Register tiles of 4 rows ``G_p`` × 2 rows ``G_q``: each loaded element serves 4 or 2
    products and the 8 sums of a tile share one loop (one horizontal reduction per sum per
    tile): measured 1.5× the one-dot-per-pair loop on the vehicle data (0.35 → 0.23 ms).
    The tiles across the diagonal (or past ``vmax``) compute a few products that are dropped.
    """
    m = s1 - s0
    u = r0
    while u + 3 < r1:
        g0 = Gb[u * npk:(u + 1) * npk]
        g1 = Gb[(u + 1) * npk:(u + 2) * npk]
        g2 = Gb[(u + 2) * npk:(u + 3) * npk]
        g3 = Gb[(u + 3) * npk:(u + 4) * npk]
        i0 = perm[vidx[s0 + u]]
        i1 = perm[vidx[s0 + u + 1]]
        i2 = perm[vidx[s0 + u + 2]]
        i3 = perm[vidx[s0 + u + 3]]
        for v in range(0, min(u + 4, vmax), 2):
            v1 = min(v + 1, m - 1)        # a valid row to load when v + 1 is dropped
            h0 = Gb[v * npk:(v + 1) * npk]
            h1 = Gb[v1 * npk:(v1 + 1) * npk]
            a00 = 0.0
            a01 = 0.0
            a10 = 0.0
            a11 = 0.0
            a20 = 0.0
            a21 = 0.0
            a30 = 0.0
            a31 = 0.0
            for e in range(npk):
                y0 = h0[e]
                y1 = h1[e]
                a00 += g0[e] * y0
                a01 += g0[e] * y1
                a10 += g1[e] * y0
                a11 += g1[e] * y1
                a20 += g2[e] * y0
                a21 += g2[e] * y1
                a30 += g3[e] * y0
                a31 += g3[e] * y1
            j0 = perm[vidx[s0 + v]]
            j1 = perm[vidx[s0 + v1]]
            b1 = v + 1 < vmax
            if v <= u:
                _hadd(Hd, i0, j0, a00)
            if v + 1 <= u and b1:
                _hadd(Hd, i0, j1, a01)
            if v <= u + 1:
                _hadd(Hd, i1, j0, a10)
            if v + 1 <= u + 1 and b1:
                _hadd(Hd, i1, j1, a11)
            if v <= u + 2:
                _hadd(Hd, i2, j0, a20)
            if v + 1 <= u + 2 and b1:
                _hadd(Hd, i2, j1, a21)
            _hadd(Hd, i3, j0, a30)
            if b1:
                _hadd(Hd, i3, j1, a31)
        u += 4
    while u < r1:                         # the last rows, one dot per pair
        g0 = Gb[u * npk:(u + 1) * npk]
        i0 = perm[vidx[s0 + u]]
        for v in range(min(u + 1, vmax)):
            h = Gb[v * npk:(v + 1) * npk]
            a0 = 0.0
            for e in range(npk):
                a0 += g0[e] * h[e]
            _hadd(Hd, i0, perm[vidx[s0 + v]], a0)
        u += 1


# -- the operators of the Newton system -----------------------------------------------------

@njit(cache=True, nogil=True, fastmath=FM)
def _block_dots(y, Gb, og, s0, s1, npk, vidx, out):
    """``out[vidx[u]] += ⟨G_u, y⟩`` for the slots ``s0:s1`` of one block (rows from ``og``).

    Four rows per pass over ``y``: each loaded ``y[e]`` serves four sums.
    """
    u = s0
    while u + 3 < s1:
        o = og + (u - s0) * npk
        ga = Gb[o:o + npk]
        gb = Gb[o + npk:o + 2 * npk]
        gc = Gb[o + 2 * npk:o + 3 * npk]
        gd = Gb[o + 3 * npk:o + 4 * npk]
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for e in range(npk):
            ye = y[e]
            a0 += ga[e] * ye
            a1 += gb[e] * ye
            a2 += gc[e] * ye
            a3 += gd[e] * ye
        out[vidx[u]] += a0
        out[vidx[u + 1]] += a1
        out[vidx[u + 2]] += a2
        out[vidx[u + 3]] += a3
        u += 4
    while u < s1:
        o = og + (u - s0) * npk
        g = Gb[o:o + npk]
        acc = 0.0
        for e in range(npk):
            acc += g[e] * y[e]
        out[vidx[u]] += acc
        u += 1


@njit(cache=True, nogil=True, fastmath=FM)
def _block_combine(dz, Gb, og, s0, s1, npk, vidx, a):
    """``a = Σ_u dz[vidx[u]]·G_u`` (packed) for the slots ``s0:s1`` of one block.

    Four rows per update: one load and store of ``a[e]`` per four products.
    """
    for e in range(npk):
        a[e] = 0.0
    u = s0
    while u + 3 < s1:
        o = og + (u - s0) * npk
        ga = Gb[o:o + npk]
        gb = Gb[o + npk:o + 2 * npk]
        gc = Gb[o + 2 * npk:o + 3 * npk]
        gd = Gb[o + 3 * npk:o + 4 * npk]
        da = dz[vidx[u]]
        db = dz[vidx[u + 1]]
        dc = dz[vidx[u + 2]]
        dd = dz[vidx[u + 3]]
        for e in range(npk):
            a[e] += (da * ga[e] + db * gb[e]) + (dc * gc[e] + dd * gd[e])
        u += 4
    while u < s1:
        d = dz[vidx[u]]
        o = og + (u - s0) * npk
        g = Gb[o:o + npk]
        for e in range(npk):
            a[e] += d * g[e]
        u += 1


@njit(cache=True, nogil=True, fastmath=FM)
def _pack_sym(Y, o, n, y):
    """Pack block ``Y[o:o+n²]`` as ``y``: diagonal, off-diagonal ``(Y_ij + Y_ji)/√2``."""
    ir2 = 1.0 / np.sqrt(2.0)
    t = 0
    for i in range(n):
        y[t] = Y[o + i * n + i]
        t += 1
        for j in range(i + 1, n):
            y[t] = (Y[o + i * n + j] + Y[o + j * n + i]) * ir2
            t += 1


@njit(cache=True, nogil=True, fastmath=FM)
def _adjoint(Y, sizes, offs, voff, vidx, Gb, gofs, out, Yp):
    """``out_p = Σ_k ⟨G_kp, Y_k⟩`` from the packed ``G`` of :func:`_schur_gram` (``Yp`` work).

    ``Y_k`` is packed the same way (off-diagonal ``(Y_ij + Y_ji)/√2``), then one contiguous
    dot product per variable of the block: ``p_k·n(n+1)/2`` multiply–adds, fewer than a
    congruence ``R⁻ᵀY R⁻¹`` (1.5 n³) whenever ``p_k < 3n`` — on the MPC data always.
    """
    for p in range(out.size):
        out[p] = 0.0
    _adjoint_range(0, sizes.size, Y, sizes, offs, voff, vidx, Gb, gofs, out, Yp)


@njit(cache=True, nogil=True, fastmath=FM)
def _adjoint_range(k0, k1, Y, sizes, offs, voff, vidx, Gb, gofs, out, Yp):
    """``out_p += Σ_k ⟨G_kp, Y_k⟩`` over the blocks ``k0:k1`` (:func:`_adjoint`)."""
    for k in range(k0, k1):
        if voff[k + 1] == voff[k]:
            continue
        n = sizes[k]
        npk = n * (n + 1) // 2
        _pack_sym(Y, offs[k], n, Yp)
        _block_dots(Yp[:npk], Gb, gofs[k], voff[k], voff[k + 1], npk, vidx, out)


@njit(cache=True, nogil=True, fastmath=FM)
def _operator(dz, sizes, offs, voff, vidx, Gb, gofs, out, Ap):
    """``out_k = Σ_p dz_p G_kp`` (symmetric) from the packed ``G`` (``Ap`` work)."""
    _operator_range(0, sizes.size, dz, sizes, offs, voff, vidx, Gb, gofs, out, Ap)


@njit(cache=True, nogil=True, fastmath=FM)
def _operator_range(k0, k1, dz, sizes, offs, voff, vidx, Gb, gofs, out, Ap):
    """:func:`_operator` on the blocks ``k0:k1``."""
    ir2 = 1.0 / np.sqrt(2.0)
    for k in range(k0, k1):
        n, o = sizes[k], offs[k]
        npk = n * (n + 1) // 2
        a = Ap[:npk]
        _block_combine(dz, Gb, gofs[k], voff[k], voff[k + 1], npk, vidx, a)
        t = 0
        for i in range(n):
            out[o + i * n + i] = a[t]
            t += 1
            for j in range(i + 1, n):
                out[o + i * n + j] = a[t] * ir2
                out[o + j * n + i] = a[t] * ir2
                t += 1


@njit(cache=True, nogil=True, fastmath=FM)
def _direction(T, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv, cp_off, cp_idx, perm,
               dz, dS, dZ):
    """``(Δz, ΔS̃, ΔZ̃)`` of the scaled Newton system for the right-hand side ``T``, in place.

    ``ΔZ̃ = Ṽ − Σ Δz_p G_p`` with ``Ṽ = T + R⁻¹rpR⁻ᵀ`` and ``ΔS̃ = T − ΔZ̃``; one step of iterative
    refinement on the dual equation ``Σ⟨G_p, ΔZ̃⟩ = rd`` (``H`` is ill-conditioned near the
    solution, and its error would grow the dual residual). The predictor's direction is
    refined too: unrefined (it only sets σ and the corrector's second-order term) it saved
    3.8 % of a piecewise iteration but moved an ill-conditioned H∞ gain by 8e-5 (docs/lmi.md).
    """
    V, Yp, Op, r, dz2, y = ws
    N = T.size
    P = rd.size
    for i in range(N):
        V[i] = T[i] + rps[i]
    _adjoint(V, sizes, offs, voff, vidx, Gb, gofs, r, Yp)
    for p in range(P):
        r[p] -= rd[p]
    sparse_solve(Lv, cp_off, cp_idx, perm, r, y, dz)
    _operator(dz, sizes, offs, voff, vidx, Gb, gofs, Op, Yp)
    for i in range(N):
        dZ[i] = V[i] - Op[i]
    _adjoint(dZ, sizes, offs, voff, vidx, Gb, gofs, r, Yp)
    for p in range(P):
        r[p] = -(rd[p] - r[p])
    sparse_solve(Lv, cp_off, cp_idx, perm, r, y, dz2)
    _operator(dz2, sizes, offs, voff, vidx, Gb, gofs, Op, Yp)
    for p in range(P):
        dz[p] += dz2[p]
    for i in range(N):
        dZ[i] -= Op[i]
        dS[i] = T[i] - dZ[i]


@njit(cache=True, nogil=True, fastmath=FM)
def _adjoint_into(c, cb, Y, sizes, offs, voff, vidx, Gb, gofs, racc, W):
    """Range ``c``'s ``Σ⟨G_p, Y⟩`` into a zeroed ``racc[c]`` (:func:`_adjoint_range`)."""
    acc = racc[c]
    for p in range(acc.size):
        acc[p] = 0.0
    _adjoint_range(cb[c], cb[c + 1], Y, sizes, offs, voff, vidx, Gb, gofs, acc, W[c])


@njit(cache=True, nogil=True)
def _range_sum(racc, p):
    """``Σ_c racc[c, p]`` in range order."""
    t = racc[0, p]
    for c in range(1, racc.shape[0]):
        t += racc[c, p]
    return t


@njit(cache=True, nogil=True, parallel=True)
def _par_dir_rhs(cb, T, rps, V, sizes, offs, voff, vidx, Gb, gofs, racc, W):
    """Ranges in parallel: ``V = T + R⁻¹rpR⁻ᵀ`` and their ``Σ⟨G_p, V⟩`` into ``racc[c]``."""
    for c in prange(cb.size - 1):
        for i in range(offs[cb[c]], offs[cb[c + 1]]):
            V[i] = T[i] + rps[i]
        _adjoint_into(c, cb, V, sizes, offs, voff, vidx, Gb, gofs, racc, W)


@njit(cache=True, nogil=True, parallel=True)
def _par_dir_dual(cb, dz, V, Op, dZ, sizes, offs, voff, vidx, Gb, gofs, racc, W):
    """Ranges in parallel: ``ΔZ̃ = V − Σ Δz_p G_p`` and their ``Σ⟨G_p, ΔZ̃⟩`` into
    ``racc[c]``."""
    for c in prange(cb.size - 1):
        _operator_range(cb[c], cb[c + 1], dz, sizes, offs, voff, vidx, Gb, gofs, Op, W[c])
        for i in range(offs[cb[c]], offs[cb[c + 1]]):
            dZ[i] = V[i] - Op[i]
        _adjoint_into(c, cb, dZ, sizes, offs, voff, vidx, Gb, gofs, racc, W)


@njit(cache=True, nogil=True, parallel=True)
def _par_dir_refine(cb, dz2, T, Op, dZ, dS, sizes, offs, voff, vidx, Gb, gofs, W):
    """Ranges in parallel: the refinement ``ΔZ̃ −= Σ Δz2_p G_p`` and ``ΔS̃ = T − ΔZ̃``."""
    for c in prange(cb.size - 1):
        _operator_range(cb[c], cb[c + 1], dz2, sizes, offs, voff, vidx, Gb, gofs, Op, W[c])
        for i in range(offs[cb[c]], offs[cb[c + 1]]):
            dZ[i] -= Op[i]
            dS[i] = T[i] - dZ[i]


@njit(cache=True, nogil=True, fastmath=FM)
def _direction_ranges(cb, T, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv, cp_off,
                      cp_idx, perm, dz, dS, dZ, racc, W):
    """:func:`_direction` with its per-block operators on the ranges ``cb`` in parallel; the
    ranges' sums ``Σ⟨G_p, ·⟩`` are added in range order (``racc`` (ranges, ≥ P) work)."""
    V, Yp, Op, r, dz2, y = ws
    P = rd.size
    acc = racc[:, :P]
    _par_dir_rhs(cb, T, rps, V, sizes, offs, voff, vidx, Gb, gofs, acc, W)
    for p in range(P):
        r[p] = _range_sum(acc, p) - rd[p]
    sparse_solve(Lv, cp_off, cp_idx, perm, r, y, dz)
    _par_dir_dual(cb, dz, V, Op, dZ, sizes, offs, voff, vidx, Gb, gofs, acc, W)
    for p in range(P):
        r[p] = -(rd[p] - _range_sum(acc, p))
    sparse_solve(Lv, cp_off, cp_idx, perm, r, y, dz2)
    _par_dir_refine(cb, dz2, T, Op, dZ, dS, sizes, offs, voff, vidx, Gb, gofs, W)
    for p in range(P):
        dz[p] += dz2[p]


@njit(cache=True, nogil=True, fastmath=FM)
def _unit_definite(isq, io, D, do, n, cur, T):
    """Whether ``I + cur·M``, ``M = Λ^{-1/2} D Λ^{-1/2}``, is positive definite: strictly
    diagonally dominant, else with a Cholesky factor (in ``T``).

    ``D`` is read at ``D[do + i·n + j]`` (a block of a flat vector), ``isq`` from ``io``, and
    ``T`` is a flat work vector: index arithmetic on flat arrays instead of (n, n) views and
    calls with a dozen array arguments, whose reference counting cost ~0.3 µs per block —
    more than the factorization of the 3×3 and 4×4 blocks (measured 3× faster at n = 3, 1.7×
    at n = 11–14).
    """
    for i in range(n):
        ci = cur * isq[io + i]
        for j in range(i + 1):
            T[i * n + j] = ci * D[do + i * n + j] * isq[io + j]
        T[i * n + i] += 1.0
    # strict diagonal dominance with a positive diagonal (Gershgorin's discs) proves the
    # definiteness in n² operations: most blocks at the running step pass it and skip the
    # factorization (3.4 % of a piecewise iteration, the same step lengths); the relative
    # 1e-12 keeps the sums' rounding out of the decision; NaN fails it
    dominant = True
    for i in range(n):
        r = 0.0
        for j in range(i):
            r += abs(T[i * n + j])
        for k in range(i + 1, n):
            r += abs(T[k * n + i])
        if not T[i * n + i] > r * (1.0 + 1e-12):
            dominant = False
            break
    if dominant:
        return True
    for i in range(n):
        for j in range(i + 1):
            s = T[i * n + j]
            for k in range(j):
                s -= T[i * n + k] * T[j * n + k]
            if j < i:
                T[i * n + j] = s / T[j * n + j]
            else:
                if not s > 0.0:      # also catches NaN
                    return False
                T[i * n + i] = np.sqrt(s)
    return True


@njit(cache=True, nogil=True, fastmath=FM)
def _block_step(isq, io, D, do, n, cur, sw):
    """Largest ``α ≤ cur`` with ``Λ + αD ⪰ 0`` for the block at ``do`` (as :func:`_max_step_ws`)."""
    M, T, L, d, e, v, p = sw
    if _unit_definite(isq, io, D, do, n, cur, T):
        return cur
    Mk = _sq(M, n)
    for i in range(n):
        for j in range(n):
            Mk[i, j] = isq[io + i] * D[do + i * n + j] * isq[io + j]
    lmin = _lambda_min_ws(Mk, _sq(T, n), d, e, v, p)
    return min(cur, -1.0 / lmin) if lmin < 0.0 else cur


@njit(cache=True, nogil=True)
def _steps_range(k0, k1, isq, loff, dS, dZ, offs, sizes, unit, sw):
    """Primal and dual step lengths ``≤ unit`` of the blocks ``k0:k1``: the smallest block
    step for ``ΔS̃`` and for ``ΔZ̃``.

    Each block is tested at the running minimum: a block whose ``I + αM`` is definite there
    cannot lower it, so the eigenvalue bound is computed only for the blocks that do.
    """
    ap, ad = unit, unit
    for k in range(k0, k1):
        n, o, lo = sizes[k], offs[k], loff[k]
        ap = _block_step(isq, lo, dS, o, n, ap, sw)
        ad = _block_step(isq, lo, dZ, o, n, ad, sw)
    return ap, ad


# -- the per-block stages of an iteration, over a range of blocks ----------------------------
#
# Each stage reads and writes only its blocks' parts of the flat vectors (and, for the Schur
# complement, its own accumulator), so the ranges of a fixed partition of the blocks
# (:func:`lpvctrl.lmi.ipm.block_chunks`) run in parallel (the ``_par_*`` wrappers, one
# numba ``prange`` iteration per range) with the same arithmetic as one after the other:
# the result depends on the partition, never on the number of threads. Work rows: ``W``
# five ``nmax²`` buffers, ``V`` four ``nmax`` vectors, ``X`` the low-rank vectors.

@njit(cache=True, nogil=True)
def _padded(m):
    """``m`` rounded up to whole 16-double (128-byte) units, plus one."""
    return (m + 15) // 16 * 16 + 16


@njit(cache=True, nogil=True)
def _work(W, V):
    """The work buffers of one range: ``(w1, …, w5, v1, …, v4)`` from its rows."""
    m = W.size // 5
    q = V.size // 4
    return (W[:m], W[m:2 * m], W[2 * m:3 * m], W[3 * m:4 * m], W[4 * m:],
            V[:q], V[q:2 * q], V[2 * q:3 * q], V[3 * q:])


@njit(cache=True, nogil=True, fastmath=FM)
def _nt_range(k0, k1, S, Z, R, Ri, RiT, lam, offs, sizes, loff, W, V, need_R):
    """NT scalings of the blocks ``k0:k1`` (:func:`_nt_into`, ``R`` with ``need_R``); False
    at the first failure."""
    w1, w2, w3, w4, w5, v1, v2, v3, v4 = _work(W, V)
    for k in range(k0, k1):
        n = sizes[k]
        if not _nt_into(_blk(S, offs, sizes, k), _blk(Z, offs, sizes, k),
                        _blk(R, offs, sizes, k), _blk(Ri, offs, sizes, k),
                        _blk(RiT, offs, sizes, k), lam[loff[k]:loff[k + 1]],
                        _sq(w1, n), _sq(w2, n), _sq(w3, n), _sq(w4, n), _sq(w5, n), v1, v2,
                        need_R):
            return False
    return True


@njit(cache=True, nogil=True, fastmath=FM)
def _schur_range(k0, k1, rp, rps, Ri, RiT, lam, Lamf, isq, offs, sizes, loff, voff, eoff, ea,
                 eb, fv, vidx, perm, Hd, Gb, gofs, toff, tcv, tx, ty, xoff, xent_off, xent_i,
                 xval, W, V, Xw):
    """The blocks ``k0:k1``'s part of an iteration's Schur stage: ``R⁻¹ rp R⁻ᵀ``, ``Λ`` (flat
    and ``Λ^{-1/2}``), the packed ``G_kp`` and their Gram sums added into ``Hd``."""
    w1, w2, w3, w4, w5, v1, v2, v3, v4 = _work(W, V)
    for k in range(k0, k1):
        n, o = sizes[k], offs[k]
        Rik = _blk(Ri, offs, sizes, k)
        Rpk = _sq(w1, n)
        rpk = _blk(rp, offs, sizes, k)
        for i in range(n):            # the symmetric part (rp is symmetric to rounding)
            for j in range(n):
                Rpk[i, j] = 0.5 * (rpk[i, j] + rpk[j, i])
        congruence_into(Rik, Rpk, _blk(rps, offs, sizes, k), _sq(w2, n))
        for i in range(n * n):
            Lamf[o + i] = 0.0
        for i in range(n):
            Lamf[o + i * n + i] = lam[loff[k] + i]
            isq[loff[k] + i] = 1.0 / np.sqrt(lam[loff[k] + i])
        if voff[k + 1] == voff[k]:
            continue
        _schur_lowrank(Rik, _blk(RiT, offs, sizes, k), voff[k], voff[k + 1], eoff, ea, eb, fv,
                       vidx, perm, Hd, Gb[gofs[k]:gofs[k + 1]], w3, w2, w4, toff, tcv, tx, ty,
                       xoff[k], xoff[k + 1], xent_off, xent_i, xval, Xw)


@njit(cache=True, nogil=True, fastmath=FM)
def _corrector_range(k0, k1, dSa, dZa, lam, Tv, sigma, mu, offs, sizes, loff, W):
    """The corrector's right-hand side of the blocks ``k0:k1``:
    ``Λ∘(ΔS̃+ΔZ̃) = σμI − Λ² − ΔS̃a∘ΔZ̃a`` solved entrywise for ``T``."""
    m = W.size // 5
    w1 = W[:m]
    for k in range(k0, k1):
        n, o, lo = sizes[k], offs[k], loff[k]
        SZ = _sq(w1, n)
        dSk = _blk(dSa, offs, sizes, k)
        dZk = _blk(dZa, offs, sizes, k)
        _product_into(dSk, dZk, SZ, n)
        for i in range(n):
            for j in range(n):
                Dij = -0.5 * (SZ[i, j] + SZ[j, i])
                if i == j:
                    Dij += sigma * mu - lam[lo + i] * lam[lo + i]
                Tv[o + i * n + j] = 2.0 * Dij / (lam[lo + i] + lam[lo + j])


@njit(cache=True, nogil=True, fastmath=FM)
def _update_range(k0, k1, S, Z, dS, dZ, dSo, R, RiT, ap, ad, exact_updates, offs, sizes, W):
    """``S += α_p ΔS``, ``Z += α_d R⁻ᵀ ΔZ̃ R⁻¹`` on the blocks ``k0:k1`` (``ΔS`` the unscaled
    ``dSo`` with ``exact_updates``, else ``R ΔS̃ Rᵀ``)."""
    m = W.size // 5
    w1 = W[:m]
    w2 = W[m:2 * m]
    for k in range(k0, k1):
        n, o = sizes[k], offs[k]
        X = _sq(w1, n)
        if exact_updates:
            for i in range(n):
                for j in range(n):
                    S[o + i * n + j] += ap * 0.5 * (dSo[o + i * n + j] + dSo[o + j * n + i])
        else:
            congruence_into(_blk(R, offs, sizes, k), _blk(dS, offs, sizes, k), X, _sq(w2, n))
            for i in range(n * n):
                S[o + i] += ap * w1[i]
        congruence_into(_blk(RiT, offs, sizes, k), _blk(dZ, offs, sizes, k), X, _sq(w2, n))
        for i in range(n * n):
            Z[o + i] += ad * w1[i]


@njit(cache=True, nogil=True, parallel=True)
def _par_nt(cb, S, Z, R, Ri, RiT, lam, offs, sizes, loff, W, V, okc, need_R):
    """:func:`_nt_range` on the ranges ``cb[c]:cb[c+1]`` in parallel (``okc[c]`` each)."""
    for c in prange(cb.size - 1):
        okc[c] = _nt_range(cb[c], cb[c + 1], S, Z, R, Ri, RiT, lam, offs, sizes, loff, W[c],
                           V[c], need_R)


@njit(cache=True, nogil=True, parallel=True)
def _par_schur(cb, rp, rps, Ri, RiT, lam, Lamf, isq, offs, sizes, loff, voff, eoff, ea, eb,
               fv, vidx, perm, Hall, Gb, gofs, toff, tcv, tx, ty, xoff, xent_off, xent_i, xval,
               W, V, X):
    """:func:`_schur_range` on the ranges in parallel, range ``c`` into ``Hall[c]``."""
    for c in prange(cb.size - 1):
        _schur_range(cb[c], cb[c + 1], rp, rps, Ri, RiT, lam, Lamf, isq, offs, sizes, loff,
                     voff, eoff, ea, eb, fv, vidx, perm, Hall[c], Gb, gofs, toff, tcv, tx, ty,
                     xoff, xent_off, xent_i, xval, W[c], V[c], X[c])


@njit(cache=True, nogil=True, parallel=True)
def _par_steps(cb, isq, loff, dS, dZ, offs, sizes, unit, W, V, apc, adc):
    """:func:`_steps_range` on the ranges in parallel (``apc[c]``, ``adc[c]`` each)."""
    for c in prange(cb.size - 1):
        w1, w2, w3, w4, w5, v1, v2, v3, v4 = _work(W[c], V[c])
        apc[c], adc[c] = _steps_range(cb[c], cb[c + 1], isq, loff, dS, dZ, offs, sizes, unit,
                                      (w1, w2, w3, v1, v2, v3, v4))


@njit(cache=True, nogil=True, parallel=True)
def _par_corrector(cb, dSa, dZa, lam, Tv, sigma, mu, offs, sizes, loff, W):
    """:func:`_corrector_range` on the ranges in parallel."""
    for c in prange(cb.size - 1):
        _corrector_range(cb[c], cb[c + 1], dSa, dZa, lam, Tv, sigma, mu, offs, sizes, loff,
                         W[c])


@njit(cache=True, nogil=True, parallel=True)
def _par_update(cb, S, Z, dS, dZ, dSo, R, RiT, ap, ad, exact_updates, offs, sizes, W):
    """:func:`_update_range` on the ranges in parallel."""
    for c in prange(cb.size - 1):
        _update_range(cb[c], cb[c + 1], S, Z, dS, dZ, dSo, R, RiT, ap, ad, exact_updates, offs,
                      sizes, W[c])


@njit(cache=True, nogil=True)
def _steps_of(cb, isq, loff, dS, dZ, offs, sizes, unit, W, V, apc, adc):
    """The step lengths of all blocks: one range in this thread, or the ranges in parallel
    and the smallest of theirs."""
    if cb.size == 2:
        w1, w2, w3, w4, w5, v1, v2, v3, v4 = _work(W[0], V[0])
        return _steps_range(0, sizes.size, isq, loff, dS, dZ, offs, sizes, unit,
                            (w1, w2, w3, v1, v2, v3, v4))
    _par_steps(cb, isq, loff, dS, dZ, offs, sizes, unit, W, V, apc, adc)
    return apc.min(), adc.min()


# -- the iteration ---------------------------------------------------------------------------

@njit(cache=True, nogil=True, fastmath=FM)
def ipm_iterate(c, F0, Fp, sizes, offs, z, S, Z, tol_gap_abs, tol_gap_rel, tol_feas,
                max_iter, hist, vidx, voff, eoff, ea, eb, eflat, eflat2, perm, cp_off, cp_idx,
                rp_off, rp_idx, toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i, xent_e,
                xent_w, tol_dres, loose, exact_updates, fscale, zscale, expon_min, keep_rel,
                z_keep, Z_keep, cb):
    """Mehrotra predictor–corrector iterations from ``(z, S, Z)`` (equilibrated data).

    The equilibrated ``F_p`` are ``fscale ⊙ Fp[p] · zscale[p]`` (the block factors per entry
    and the column scales of :func:`lpvctrl.lmi.ipm._equilibrate`): only their nonzeros are
    read, so ``Fp`` is passed as given and never scaled densely (P·N entries, 0.5 M on the
    piecewise MPC, where the dense scaling cost more than two iterations). ``F0``, ``c``, ``z``,
    ``S``, ``Z`` are equilibrated. ``z``, ``S``, ``Z`` are updated in place. ``hist``
    (max_iter, 8) receives per iteration ``(pobj, dobj, gap, pres, dres, α_p, α_d, σ)``. The
    structure arguments are those of :func:`plan` on the pattern of ``Fp``. Returns
    ``(status, iterations, best_z, best_res, has_best, has_keep)``: ``best`` is the last
    iterate within ``loose``× the tolerances. ``tol_dres`` is the dual-residual tolerance
    (``tol_feas`` when negative). ``exact_updates``: regularize ``H`` only when its
    factorization fails, and update ``S`` by the unscaled primal Newton step (see the
    comments below); otherwise the former rules. ``expon_min``: the centering
    ``σ = (gap_aff/gap)^e`` with ``e = max(expon_min, 3·min(α_p, α_d)²)`` of the affine
    steps — 1 is SDPT3's safeguard (a short affine step gives ``e ≈ 1``, more centering), 3
    Mehrotra's exponent.
    ``keep_rel ≥ 0``: ``z_keep`` (P,), ``Z_keep`` (N,) receive the last iterate whose gap is
    ``≥ keep_rel·max(1, |cᵀz|)`` (the warm start of the next solve, :func:`solve_lmi`); the
    sixth returned value ``has_keep`` says whether one was stored (``keep_rel < 0``: never).
    ``cb``: the partition of the blocks into ranges ``cb[c]:cb[c+1]`` whose per-block stages
    run in parallel (``[0, J]``: one range, in this thread; see the ``_par_*`` stages).
    """
    P = c.size
    J = sizes.size
    N = F0.size
    n_total = 0
    nmax = 1
    for k in range(J):
        n_total += sizes[k]
        nmax = max(nmax, sizes[k])
    nm2 = nmax * nmax
    F0n = 1.0 + np.abs(F0).max()
    cn = 1.0 + np.abs(c).max()
    # the values of the nonzero lists (symmetrized), f̃ = o·F[a, b] for the inner products
    ne = ea.size
    fv = np.empty(ne)
    fw = np.empty(ne)
    for u in range(vidx.size):
        p = vidx[u]
        for e in range(eoff[u], eoff[u + 1]):
            fv[e] = 0.5 * (Fp[p, eflat[e]] + Fp[p, eflat2[e]]) * fscale[eflat[e]] * zscale[p]
            fw[e] = fv[e] if ea[e] == eb[e] else 2.0 * fv[e]
    # the low-rank factors' values (terms c_t and vectors x_v) from the same f̃
    tcv = np.empty(tcoef.size)
    for t in range(tcoef.size):
        tcv[t] = tcoef[t] * fv[tent[t]] if tent[t] >= 0 else tcoef[t]
    xval = np.empty(xent_w.size)
    for e in range(xent_w.size):
        xval[e] = xent_w[e] * fv[xent_e[e]] if xent_e[e] >= 0 else xent_w[e]
    ncmax = 1
    for k in range(J):
        ncmax = max(ncmax, xoff[k + 1] - xoff[k])
    nch = cb.size - 1
    # the work rows of each range of blocks (one per range: the ranges may run in parallel),
    # each padded to whole 128-byte pairs of cache lines: rows sharing a line were written
    # by both threads (false sharing; the Schur stage on two threads was no faster)
    Wb = np.empty((nch, _padded(5 * nm2)))
    Vb = np.empty((nch, _padded(4 * nmax)))
    Xb = np.empty((nch, _padded(ncmax * nmax)))
    okc = np.empty(nch, dtype=np.bool_)
    racc = np.empty((nch, _padded(P)))        # the ranges' Σ⟨G_p, ·⟩ of the directions
    apc = np.empty(nch)
    adc = np.empty(nch)
    # the packed G_kp of every block (kept for the directions)
    gofs = np.zeros(J + 1, dtype=np.int64)
    for k in range(J):
        gofs[k + 1] = gofs[k] + (voff[k + 1] - voff[k]) * sizes[k] * (sizes[k] + 1) // 2
    Gb = np.empty(gofs[J])
    loff = np.empty(J + 1, dtype=np.int64)
    loff[0] = 0
    for k in range(J):
        loff[k + 1] = loff[k] + sizes[k]
    # per-iteration state, allocated once
    R = np.empty(N)
    Ri = np.empty(N)
    RiT = np.empty(N)
    lam = np.empty(n_total)
    isq = np.empty(n_total)
    Lamf = np.zeros(N)          # Λ as a flat block-diagonal vector
    rp = np.empty(N)
    rd = np.empty(P)
    rps = np.empty(N)
    Tv = np.empty(N)
    dz = np.empty(P)
    dSa = np.empty(N)
    dZa = np.empty(N)
    dS = np.empty(N)
    dZ = np.empty(N)
    # one Schur accumulator per range (the ranges' sums are added into Hd = Hall[0])
    Hall = np.zeros((nch, P, P))
    Hd = Hall[0]
    # Hd's pattern entries before a factorization (its only nonzeros): a copy of the
    # nnz(L) values instead of the P×P matrix (3061 vs 23716 on the vehicle, 0.1 ms)
    Hc = np.empty(cp_idx.size if exact_updates else 0)
    dSo = np.empty(N if exact_updates else 0)            # the unscaled primal correction
    Lv = np.empty(cp_idx.size)
    acc = np.empty(P)
    ptr = np.empty(P, dtype=np.int64)
    ws = (np.empty(N), np.empty(nm2), np.empty(N), np.empty(P), np.empty(P), np.empty(P))
    best_z = z.copy()
    best_res = np.zeros(5)
    has_best = False
    has_keep = False
    status = MAX_ITER
    n_iter = 0
    res = np.zeros(5)
    for it in range(1, max_iter + 1):
        n_iter = it
        if nch == 1:
            ok = _nt_range(0, J, S, Z, R, Ri, RiT, lam, offs, sizes, loff, Wb[0], Vb[0],
                           not exact_updates)
        else:
            _par_nt(cb, S, Z, R, Ri, RiT, lam, offs, sizes, loff, Wb, Vb, okc, not exact_updates)
            ok = okc.all()
        if not ok:
            status = NUMERICAL
            break
        # residuals rp = S − F0 − Σ z_p F_p, rd = c − ⟨F_p, Z⟩ from the nonzero lists
        for i in range(N):
            rp[i] = S[i] - F0[i]
        for p in range(P):
            rd[p] = 0.0
        for u in range(vidx.size):
            p = vidx[u]
            zp = z[p]
            rdp = 0.0
            for e in range(eoff[u], eoff[u + 1]):
                rp[eflat[e]] -= zp * fv[e]
                if eflat2[e] != eflat[e]:
                    rp[eflat2[e]] -= zp * fv[e]
                rdp += fw[e] * Z[eflat[e]]
            rd[p] += rdp
        for p in range(P):
            rd[p] = c[p] - rd[p]
        gap = 0.0
        for i in range(n_total):
            gap += lam[i] * lam[i]
        pobj = c @ z
        dobj = -(F0 @ Z)
        pres = np.abs(rp).max() / F0n
        dres = np.abs(rd).max() / cn
        res[0], res[1], res[2], res[3], res[4] = pobj, dobj, gap, pres, dres
        hist[it - 1, :5] = res
        if not np.isfinite(gap + pobj + dobj) or max(abs(pobj), abs(dobj), gap) > DIVERGED:
            status = DIVERGED_CODE
            break
        if keep_rel >= 0.0 and gap >= keep_rel * max(1.0, abs(pobj)):
            z_keep[:] = z
            Z_keep[:] = Z
            has_keep = True
        gtol = max(tol_gap_abs, tol_gap_rel * max(1.0, abs(pobj)))
        dtol = tol_feas if tol_dres < 0.0 else tol_dres
        if pres <= tol_feas and dres <= dtol and gap <= gtol:
            status = OPTIMAL
            break
        if pres <= loose * tol_feas and dres <= loose * dtol and gap <= loose * gtol:
            best_z[:] = z
            best_res[:] = res
            has_best = True
        mu = gap / n_total
        # Schur complement H (lower triangle, factor order) and R⁻¹ rp R⁻ᵀ, block by block
        if nch == 1:
            _schur_range(0, J, rp, rps, Ri, RiT, lam, Lamf, isq, offs, sizes, loff, voff, eoff,
                         ea, eb, fv, vidx, perm, Hd, Gb, gofs, toff, tcv, tx, ty, xoff,
                         xent_off, xent_i, xval, Wb[0], Vb[0], Xb[0])
        else:
            _par_schur(cb, rp, rps, Ri, RiT, lam, Lamf, isq, offs, sizes, loff, voff, eoff, ea,
                       eb, fv, vidx, perm, Hall, Gb, gofs, toff, tcv, tx, ty, xoff, xent_off,
                       xent_i, xval, Wb, Vb, Xb)
            # the other ranges' sums into Hd, in range order (their accumulators reset: only
            # pattern entries are ever written)
            for r in range(1, nch):
                Hr = Hall[r]
                for j in range(P):
                    for t in range(cp_off[j], cp_off[j + 1]):
                        i = cp_idx[t]
                        Hd[i, j] += Hr[i, j]
                        Hr[i, j] = 0.0
        # with exact_updates, regularize only when the factorization fails: near the solution
        # cond(H) exceeds 1e14, a standing δ = 1e-14·tr(H)/P then dominates its smallest
        # eigenvalues, one refinement step no longer removes δΔz from the dual equation, and
        # the dual residual grew 1e-13 → 6e-7 over the last iterations (docs/lmi.md)
        okh = False
        if exact_updates:
            for j in range(P):   # the factorization consumes Hd
                for t in range(cp_off[j], cp_off[j + 1]):
                    Hc[t] = Hd[cp_idx[t], j]
            okh = sparse_cholesky(Hd, cp_off, cp_idx, rp_off, rp_idx, Lv, acc, ptr)
            if not okh:
                for j in range(P):
                    for t in range(cp_off[j], cp_off[j + 1]):
                        Hd[cp_idx[t], j] = Hc[t]
        if not okh:
            tr = 0.0
            for p in range(P):
                tr += Hd[p, p]
            for p in range(P):
                Hd[p, p] += 1e-14 * tr / P
            okh = sparse_cholesky(Hd, cp_off, cp_idx, rp_off, rp_idx, Lv, acc, ptr)
        if not okh:
            status = NUMERICAL
            break
        # predictor (affine scaling): T = −Λ
        for i in range(N):
            Tv[i] = -Lamf[i]
        if nch == 1:
            _direction(Tv, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv, cp_off, cp_idx,
                       perm, dz, dSa, dZa)
        else:
            _direction_ranges(cb, Tv, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv,
                              cp_off, cp_idx, perm, dz, dSa, dZa, racc, Wb)
        ap, ad = _steps_of(cb, isq, loff, dSa, dZa, offs, sizes, 1.0, Wb, Vb, apc, adc)
        gap_aff = 0.0
        for i in range(N):
            gap_aff += (Lamf[i] + ap * dSa[i]) * (Lamf[i] + ad * dZa[i])
        expon = max(expon_min, 3.0 * min(ap, ad) ** 2)
        sigma = min(1.0, max(0.0, gap_aff / gap)) ** expon
        # corrector: Λ∘(ΔS̃+ΔZ̃) = σμI − Λ² − ΔS̃a∘ΔZ̃a, solved entrywise for T
        if nch == 1:
            _corrector_range(0, J, dSa, dZa, lam, Tv, sigma, mu, offs, sizes, loff, Wb[0])
            _direction(Tv, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv, cp_off, cp_idx,
                       perm, dz, dS, dZ)
        else:
            _par_corrector(cb, dSa, dZa, lam, Tv, sigma, mu, offs, sizes, loff, Wb)
            _direction_ranges(cb, Tv, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv,
                              cp_off, cp_idx, perm, dz, dS, dZ, racc, Wb)
        # a unit test step of 1/0.99: when it is inside the cone both steps are 1 below
        ap, ad = _steps_of(cb, isq, loff, dS, dZ, offs, sizes, 1.0 / 0.99, Wb, Vb, apc, adc)
        frac = 0.9 + 0.09 * min(ap, ad, 1.0)
        ap, ad = min(1.0, frac * ap), min(1.0, frac * ad)
        hist[it - 1, 5] = ap
        hist[it - 1, 6] = ad
        hist[it - 1, 7] = sigma
        if ap < 1e-10 and ad < 1e-10:
            status = STALLED
            break
        for p in range(P):
            z[p] += ap * dz[p]
        # add the corrections to S and Z instead of rebuilding them from Λ: R is
        # ill-conditioned near the solution and R Λ Rᵀ would carry its rounding into the
        # residuals. With exact_updates the primal correction is the unscaled
        # ΔS = Σ Δz_p F_p − rp (the primal Newton equation, exact): R ΔS̃ Rᵀ carried
        # cond(R)²·eps into rp, 1e-13 → 7e-7 in one late iteration of the piecewise MPC
        if exact_updates:
            for i in range(N):
                dSo[i] = -rp[i]
            for u in range(vidx.size):
                dzp = dz[vidx[u]]
                for e in range(eoff[u], eoff[u + 1]):
                    dSo[eflat[e]] += dzp * fv[e]
                    if eflat2[e] != eflat[e]:
                        dSo[eflat2[e]] += dzp * fv[e]
        if nch == 1:
            _update_range(0, J, S, Z, dS, dZ, dSo, R, RiT, ap, ad, exact_updates, offs, sizes,
                          Wb[0])
        else:
            _par_update(cb, S, Z, dS, dZ, dSo, R, RiT, ap, ad, exact_updates, offs, sizes, Wb)
    return status, n_iter, best_z, best_res, has_best, has_keep


@njit(cache=True, nogil=True)
def _definite_parts(S, sizes, offs, d, t):
    """Per block ``k`` of ``S``: ``d[k] = max(0, −λmin)`` (0 when the block has a Cholesky
    factor: a warm start's slack and dual are definite in most blocks, and the eigenvalue
    bound of all 58 blocks of the piecewise MPC cost ~0.5 ms per call) and ``t[k]`` the mean
    eigenvalue ``tr/n`` of the block plus ``d[k]·I``."""
    nmax = 1
    for k in range(sizes.size):
        nmax = max(nmax, sizes[k])
    L = np.empty(nmax * nmax)
    for k in range(sizes.size):
        n, o = sizes[k], offs[k]
        B = S[o:o + n * n].reshape(n, n)
        if _cholesky_into(B, L[:n * n].reshape(n, n)):
            d[k] = 0.0
        else:
            d[k] = max(0.0, -lambda_min(B.copy()))
        tr = 0.0
        for i in range(n):
            tr += B[i, i]
        t[k] = tr / n + d[k]


@njit(cache=True, nogil=True)
def _add_identity(S, sizes, offs, t):
    for k in range(sizes.size):
        n, o = sizes[k], offs[k]
        for i in range(n):
            S[o + i * n + i] += t[k]


@njit(cache=True, nogil=True)
def shift_to_interior(S, sizes, offs, shift):
    """Add ``(max(0, −λmin) + shift)·I`` to each block of ``S`` (in place)."""
    J = sizes.size
    d, t = np.empty(J), np.empty(J)
    _definite_parts(S, sizes, offs, d, t)
    for k in range(J):
        d[k] += shift
    _add_identity(S, sizes, offs, d)


#: The smallest factor of :func:`shift_pair_to_interior`'s balanced shifts: a block's shift is
#: at least this fraction of the nominal one (a guard; the MPC loops' factors were ≥ 1e-5).
BALANCE_MIN = 1e-6


@njit(cache=True, nogil=True)
def shift_pair_to_interior(S, Z, sizes, offs, shift, dual_shift):
    """Shift a warm start's slack ``S`` and dual ``Z`` into the interior, block by block, with
    shifts balanced by the size of the other factor of each block's product (in place).

    Block ``k`` of ``S`` gets ``(max(0, −λmin(S_k)) + a_k)·I`` and block ``k`` of ``Z``
    ``(max(0, −λmin(Z_k)) + b_k)·I`` with ``a_k = shift·min(1, m_Z/t_Z,k)``,
    ``b_k = dual_shift·min(1, m_S/t_S,k)``: ``t_k`` is the mean eigenvalue ``tr/n`` of the
    (definite) block, ``m`` the median of ``t_k`` over the blocks, and each factor is at least
    :data:`BALANCE_MIN`. A uniform shift adds ``shift·tr(Z_k)`` to block ``k``'s share of the
    gap ``⟨S, Z⟩``: from a solution whose active blocks have duals 10⁴× the others, that block
    then held almost the whole gap (the start far from the central path) and the next solve
    took 25–28 iterations instead of 7–10 (docs/lmi.md). Blocks whose other factor is of the
    median size or smaller keep the nominal shifts.
    """
    J = sizes.size
    ds, ts, dz, tz = np.empty(J), np.empty(J), np.empty(J), np.empty(J)
    _definite_parts(S, sizes, offs, ds, ts)
    _definite_parts(Z, sizes, offs, dz, tz)
    ms, mz = np.median(ts), np.median(tz)
    for k in range(J):
        fs = mz / tz[k] if tz[k] > mz else 1.0
        fz = ms / ts[k] if ts[k] > ms else 1.0
        ds[k] += shift * max(BALANCE_MIN, fs)
        dz[k] += dual_shift * max(BALANCE_MIN, fz)
    _add_identity(S, sizes, offs, ds)
    _add_identity(Z, sizes, offs, dz)


def warm_up(parallel: bool = False) -> None:
    """Compile (or load from the numba cache) every kernel on small problems.

    The three ways of forming ``G_p`` (low-rank factors and entries in a 2×2 block, a dense
    3×3 one) and both orders (natural and minimum degree) are exercised, so an on-line first
    call compiles nothing. ``parallel``: also run the two-range path once (it starts the
    threading layer's threads; compiled either way).
    """
    sizes = np.array([2, 1], dtype=np.int64)
    offs = np.array([0, 4, 5], dtype=np.int64)
    F0 = np.array([1.0, 0.0, 0.0, 1.0, 1.0])
    Fp = np.array([[1.0, 0.0, 0.0, 0.5, -1.0], [0.5, 0.25, 0.25, 0.0, 0.0]])
    S = F0.copy()
    shift_to_interior(S, sizes, offs, 0.1)
    shift_pair_to_interior(S, F0.copy(), sizes, offs, 0.1, 0.1)
    ipm_iterate(np.array([1.0, 0.0]), F0, Fp, sizes, offs, np.zeros(2), S.copy(),
                np.array([1.0, 0.0, 0.0, 1.0, 1.0]), 1e-9, 1e-8, 1e-9, 2, np.zeros((2, 8)),
                *plan(Fp, sizes, offs), -1.0, 1e3, False, np.ones(5), np.ones(2), 1.0, -1.0,
                np.empty(2), np.empty(5), np.array([0, 2], dtype=np.int64))
    rng = np.random.default_rng(0)
    sizes = np.array([3, 1, 1, 1], dtype=np.int64)
    offs = np.array([0, 9, 10, 11, 12], dtype=np.int64)
    A = rng.normal(size=(3, 3, 3))
    Fp = np.zeros((3, 12))
    Fp[:, :9] = (A + A.transpose(0, 2, 1)).reshape(3, 9)
    Fp[0, 9] = Fp[1, 10] = Fp[2, 11] = 1.0
    F0 = np.concatenate([np.eye(3).ravel(), np.ones(3)])
    for cb in ([0, 4], [0, 1, 4]) if parallel else ([0, 4],):
        ipm_iterate(np.ones(3), F0, Fp, sizes, offs, np.zeros(3), F0.copy(), F0.copy(), 1e-9,
                    1e-8, 1e-9, 2, np.zeros((2, 8)), *plan(Fp, sizes, offs), 1e-6, 10.0, True,
                    np.ones(12), np.ones(3), 3.0, 0.5, np.empty(3), np.empty(12),
                    np.array(cb, dtype=np.int64))
    # the minimum-degree branch of plan: a path of 1×1 blocks (a sparse, chordal H)
    P = 8
    Fp = np.zeros((P, P - 1))
    for k in range(P - 1):
        Fp[k, k] = 1.0
        Fp[k + 1, k] = -1.0
    plan(Fp, np.ones(P - 1, dtype=np.int64), np.arange(P, dtype=np.int64))
    fp_stats(Fp, np.ones(P - 1, dtype=np.int64), np.arange(P, dtype=np.int64))
    eig_sym(np.eye(2), np.empty(2), np.empty((2, 2)), np.empty(2))
    nt_block(np.eye(2), np.eye(2))
    block_max_step(np.ones(2), np.eye(2), 1.0)


__all__ = ["BALANCE_MIN", "block_max_step", "cholesky_solve", "congruence_into", "eig_sym",
           "fp_stats", "ipm_iterate", "lambda_min", "nt_block", "plan", "shift_pair_to_interior",
           "shift_to_interior", "sparse_cholesky", "sparse_solve", "warm_up"]
