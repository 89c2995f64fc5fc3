"""Compiled core of the dense interior-point method of :mod:`lpvctrl.lmi.ipm` (numba).

The on-line SDPs have a few dozen LMI blocks of size ≤ 14 and a few dozen variables. At that
size the cost of a numpy implementation is the fixed cost of each call, not arithmetic, so the
whole iteration runs here, block by block over blocks of their own sizes (no padding):

* the Nesterov–Todd scaling of each block from its Cholesky factor and one symmetric
  eigendecomposition;
* the Schur complement ``H = GGᵀ`` with ``G_p = R⁻¹F_pR⁻ᵀ`` from two matrix products per block;
* the step lengths: a block whose ``I + αM`` has a Cholesky factor admits the step, the others
  get ``−1/λmin(M)`` from a tridiagonal reduction and bisection on Sturm counts.

Data layout: every block ``k`` of size ``n_k`` occupies ``n_k²`` consecutive entries (row-major)
of a flat vector from ``offs[k]``; ``Fp`` is (P, N) with one such vector per variable.
Each kernel is checked against its numpy definition in ``tests/test_lmi_ipm.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Status codes of :func:`ipm_iterate` (names in :mod:`lpvctrl.lmi.ipm`; 1, optimal_inaccurate,
#: is decided by the caller from the best iterate).
OPTIMAL, MAX_ITER, STALLED, NUMERICAL, DIVERGED_CODE = 0, 2, 3, 4, 5
#: |objective| or gap beyond this (equilibrated scale): the iterates diverge.
DIVERGED = 1e12


@njit(cache=True, nogil=True)
def _dot_rows(L, i, j, m):
    """``Σ_{k<m} L[i, k]·L[j, k]`` with four independent accumulators.

    A single accumulator makes the loop latency-bound (one fused multiply-add waits for the
    previous one); four chains let the CPU overlap them without ``fastmath`` (which would also
    license dropping the NaN test of :func:`_cholesky_into`).
    """
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k = 0
    while k + 3 < m:
        s0 += L[i, k] * L[j, k]
        s1 += L[i, k + 1] * L[j, k + 1]
        s2 += L[i, k + 2] * L[j, k + 2]
        s3 += L[i, k + 3] * L[j, k + 3]
        k += 4
    while k < m:
        s0 += L[i, k] * L[j, k]
        k += 1
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, nogil=True)
def _cholesky_into(A, L):
    """Lower Cholesky factor of ``A`` written into ``L``; False when ``A`` is not ≻ 0.

    Also the factorization of the Schur complement (P ≈ 150 for the piecewise MPC): LAPACK's
    ``dpotrf`` is multi-threaded there, and on a machine whose cores are shared its threads
    spin — measured 6–10× the wall time of this single-threaded loop (docs/benchmarks.md).
    """
    n = A.shape[0]
    for j in range(n):
        s = A[j, j] - _dot_rows(L, j, j, j)
        if not s > 0.0:      # also catches NaN
            return False
        d = np.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            L[i, j] = (A[i, j] - _dot_rows(L, i, j, j)) / d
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


@njit(cache=True, nogil=True)
def lambda_min(M):
    """Smallest eigenvalue of the symmetric ``M`` (a lower bound to rounding).

    Householder reduction to tridiagonal form, then bisection on Sturm counts from the
    Gershgorin bound to a relative width of 1e-12; the lower end of the last interval is
    returned.
    """
    n = M.shape[0]
    T = M.copy()
    d = np.empty(n)
    e = np.zeros(n)
    v = np.empty(n)
    p = np.empty(n)
    for k in range(n - 2):
        alpha = 0.0
        for i in range(k + 1, n):
            alpha += T[i, k] * T[i, k]
        alpha = np.sqrt(alpha)
        d[k] = T[k, k]
        if alpha == 0.0:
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
        e[k] = alpha
        if vv == 0.0:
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
        count = 0            # eigenvalues below mid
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
def block_max_step(lam, D, unit):
    """Largest ``α ≤ unit`` with ``diag(lam) + α D ⪰ 0`` for one block.

    With ``M = Λ^{-1/2} D Λ^{-1/2}``: when ``I + unit·M`` has a Cholesky factor the answer is
    ``unit``, otherwise ``−1/λmin(M)``.
    """
    n = lam.size
    M = np.empty((n, n))
    T = np.empty((n, n))
    for i in range(n):
        si = 1.0 / np.sqrt(lam[i])
        for j in range(n):
            M[i, j] = si * D[i, j] / np.sqrt(lam[j])
            T[i, j] = unit * M[i, j]
        T[i, i] += 1.0
    if _cholesky_into(T, np.empty((n, n))):
        return unit
    lmin = lambda_min(M)
    return min(unit, -1.0 / lmin) if lmin < 0.0 else unit


@njit(cache=True, nogil=True)
def nt_block(S, Z):
    """NT scaling of one block: ``R``, ``R⁻¹``, ``λ`` with ``RᵀZR = R⁻¹SR⁻ᵀ = diag(λ)``.

    With ``S = LsLsᵀ`` and ``Lsᵀ Z Ls = V diag(λ²) Vᵀ``: ``R = Ls V diag(λ)^{-1/2}`` and
    ``R⁻¹ = diag(λ)^{1/2} Vᵀ Ls⁻¹``. ``ok`` is False when ``S`` is not positive definite or
    the scaled dual has a non-positive eigenvalue.
    """
    n = S.shape[0]
    Ls = np.empty((n, n))
    R = np.empty((n, n))
    Ri = np.empty((n, n))
    lam = np.empty(n)
    if not _cholesky_into(S, Ls):
        return R, Ri, lam, False
    w, V = np.linalg.eigh(Ls.T @ Z @ Ls)
    if not w[0] > 0.0:
        return R, Ri, lam, False
    Lsi = np.empty((n, n))
    _lower_inverse_into(Ls, Lsi)
    LV = Ls @ V
    VtLi = V.T @ Lsi
    for i in range(n):
        lam[i] = np.sqrt(w[i])
    for i in range(n):
        for j in range(n):
            R[i, j] = LV[i, j] / np.sqrt(lam[j])
            Ri[i, j] = np.sqrt(lam[i]) * VtLi[i, j]
    return R, Ri, lam, True


@njit(cache=True, nogil=True)
def _blk(x, offs, sizes, k):
    """Block ``k`` of a flat vector as an (n, n) view."""
    n = sizes[k]
    return x[offs[k]:offs[k] + n * n].reshape(n, n)


@njit(cache=True, nogil=True)
def _direction(T, rps, G, Lh, rd):
    """``(Δz, ΔS̃, ΔZ̃)`` of the scaled Newton system for the right-hand side ``T``.

    ``ΔZ̃ = Ṽ − Σ Δz_p G_p`` with ``Ṽ = T + R⁻¹rpR⁻ᵀ`` and ``ΔS̃ = T − ΔZ̃``; one step of iterative
    refinement on the dual equation ``Σ⟨G_p, ΔZ̃⟩ = rd`` (``H`` is ill-conditioned near the
    solution, and its error would grow the dual residual).
    """
    V = T + rps
    dz = cholesky_solve(Lh, G @ V - rd)
    dZ = V - dz @ G
    dz2 = cholesky_solve(Lh, -(rd - G @ dZ))
    dz += dz2
    dZ -= dz2 @ G
    return dz, T - dZ, dZ


@njit(cache=True, nogil=True)
def _loc_mv(Gl, lo, offs, sizes, vidx, voff, V, P):
    """``Σ_k G_k V_k`` (a P-vector) from the per-block rows ``G_k`` (p_k × n_k², at ``lo[k]``)
    of the variables of block ``k`` only."""
    out = np.zeros(P)
    for k in range(sizes.size):
        nn = sizes[k] * sizes[k]
        o, g0 = offs[k], lo[k]
        for q in range(voff[k + 1] - voff[k]):
            t = 0.0
            r = g0 + q * nn
            for e in range(nn):
                t += Gl[r + e] * V[o + e]
            out[vidx[voff[k] + q]] += t
    return out


@njit(cache=True, nogil=True)
def _loc_vm(Gl, lo, offs, sizes, vidx, voff, dz, N):
    """``Σ_p dz_p G_p`` (an N-vector), the transpose of :func:`_loc_mv`."""
    out = np.zeros(N)
    for k in range(sizes.size):
        nn = sizes[k] * sizes[k]
        o, g0 = offs[k], lo[k]
        for q in range(voff[k + 1] - voff[k]):
            d = dz[vidx[voff[k] + q]]
            r = g0 + q * nn
            for e in range(nn):
                out[o + e] += d * Gl[r + e]
    return out


@njit(cache=True, nogil=True)
def _direction_sparse(T, rps, Gl, lo, offs, sizes, vidx, voff, Lh, rd):
    """:func:`_direction` with the block-local rows of ``G``."""
    P, N = rd.size, T.size
    V = T + rps
    dz = cholesky_solve(Lh, _loc_mv(Gl, lo, offs, sizes, vidx, voff, V, P) - rd)
    dZ = V - _loc_vm(Gl, lo, offs, sizes, vidx, voff, dz, N)
    dz2 = cholesky_solve(Lh, -(rd - _loc_mv(Gl, lo, offs, sizes, vidx, voff, dZ, P)))
    dz += dz2
    dZ -= _loc_vm(Gl, lo, offs, sizes, vidx, voff, dz2, N)
    return dz, T - dZ, dZ


@njit(cache=True, nogil=True)
def _steps(lam, loff, dS, dZ, offs, sizes, unit):
    """Primal and dual step lengths ``≤ unit``: the smallest :func:`block_max_step` of all
    blocks for ``ΔS̃`` and for ``ΔZ̃``."""
    ap, ad = unit, unit
    for k in range(sizes.size):
        lk = lam[loff[k]:loff[k + 1]]
        ap = min(ap, block_max_step(lk, _blk(dS, offs, sizes, k), unit))
        ad = min(ad, block_max_step(lk, _blk(dZ, offs, sizes, k), unit))
    return ap, ad


@njit(cache=True, nogil=True)
def ipm_iterate(c, F0, Fp, sizes, offs, z, S, Z, tol_gap_abs, tol_gap_rel, tol_feas,
                max_iter, hist, vidx, voff, sparse, tol_dres=-1.0, loose=1e3,
                exact_updates=False):
    """Mehrotra predictor–corrector iterations from ``(z, S, Z)`` (equilibrated data).

    ``z``, ``S``, ``Z`` are updated in place. ``hist`` (max_iter, 8) receives per iteration
    ``(pobj, dobj, gap, pres, dres, α_p, α_d, σ)``. ``vidx[voff[k]:voff[k+1]]`` lists the
    variables that appear in block ``k`` (all of them, in order, for dense data); with
    ``sparse`` the Schur complement is accumulated block by block over those variables only
    (``H[v_k, v_k] += G_k G_kᵀ``), otherwise ``H = GGᵀ`` at once. Returns ``(status,
    iterations, best_z, best_res, has_best)``: ``best`` is the last iterate within ``loose``×
    the tolerances. ``tol_dres`` is the dual-residual tolerance (``tol_feas`` when negative).
    ``exact_updates``: regularize ``H`` only when its factorization fails, and update ``S``
    by the unscaled primal Newton step (see the comments below); otherwise the former rules.
    """
    P = c.size
    J = sizes.size
    N = F0.size
    n_total = 0
    for k in range(J):
        n_total += sizes[k]
    F0n = 1.0 + np.abs(F0).max()
    cn = 1.0 + np.abs(c).max()
    # Fcat: block k as (n, p_k·n), row l = [F_v1[l, :], …, F_vpk[l, :]] over its variables
    Fcat = np.empty(_fcat_size(sizes, voff))
    fo = np.empty(J + 1, dtype=np.int64)
    fo[0] = 0
    for k in range(J):
        n, o = sizes[k], offs[k]
        pk = voff[k + 1] - voff[k]
        fo[k + 1] = fo[k] + pk * n * n
        for l in range(n):
            for q in range(pk):
                p = vidx[voff[k] + q]
                for j in range(n):
                    Fcat[fo[k] + l * pk * n + q * n + j] = Fp[p, o + l * n + j]
    # the same data as rows p_k × n² per block (the residuals of the sparse path)
    Floc = np.empty(fo[J])
    if sparse:
        for k in range(J):
            nn, o = sizes[k] * sizes[k], offs[k]
            for q in range(voff[k + 1] - voff[k]):
                p = vidx[voff[k] + q]
                for e in range(nn):
                    Floc[fo[k] + q * nn + e] = Fp[p, o + e]
    Gl = np.empty(fo[J])
    R = np.empty(N)
    Ri = np.empty(N)
    lam = np.empty(n_total)
    loff = np.empty(J + 1, dtype=np.int64)
    loff[0] = 0
    for k in range(J):
        loff[k + 1] = loff[k] + sizes[k]
    # dense path: H = GGᵀ over the full rows (absent variables stay 0 in a block);
    # sparse path: only the block-local rows Gl
    G = np.zeros((P if not sparse else 0, N))
    Lamf = np.zeros(N)          # Λ as a flat block-diagonal vector
    best_z = z.copy()
    best_res = np.zeros(5)
    has_best = False
    status = MAX_ITER
    n_iter = 0
    res = np.zeros(5)
    for it in range(1, max_iter + 1):
        n_iter = it
        ok = True
        for k in range(J):
            n, o, lo = sizes[k], offs[k], loff[k]
            Rk, Rik, lk, okk = nt_block(_blk(S, offs, sizes, k).copy(),
                                        _blk(Z, offs, sizes, k).copy())
            if not okk:
                ok = False
                break
            R[o:o + n * n] = Rk.ravel()
            Ri[o:o + n * n] = Rik.ravel()
            lam[lo:lo + n] = lk
        if not ok:
            status = NUMERICAL
            break
        if sparse:
            rp = S - F0 - _loc_vm(Floc, fo, offs, sizes, vidx, voff, z, N)
            rd = c - _loc_mv(Floc, fo, offs, sizes, vidx, voff, Z, P)
        else:
            rp = S - F0 - z @ Fp
            rd = c - Fp @ Z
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
        # G_p = R⁻¹F_pR⁻ᵀ and R⁻¹ rp R⁻ᵀ, block by block
        rps = np.empty(N)
        if sparse:
            H = np.zeros((P, P))
        for k in range(J):
            n, o = sizes[k], offs[k]
            pk = voff[k + 1] - voff[k]
            Rik = _blk(Ri, offs, sizes, k)
            A = Rik @ Fcat[fo[k]:fo[k + 1]].reshape(n, pk * n)
            B = A.reshape(n * pk, n) @ Rik.T          # row i·p_k + q is row i of G_vq
            if not sparse:
                for i in range(n):
                    for q in range(pk):
                        G[vidx[voff[k] + q], o + i * n:o + (i + 1) * n] = B[i * pk + q]
            elif pk > 0:
                Gk = Gl[fo[k]:fo[k + 1]].reshape(pk, n * n)
                for i in range(n):
                    for q in range(pk):
                        Gk[q, i * n:(i + 1) * n] = B[i * pk + q]
                Hk = Gk @ Gk.T
                for a in range(pk):
                    va = vidx[voff[k] + a]
                    for b in range(pk):
                        H[va, vidx[voff[k] + b]] += Hk[a, b]
            rps[o:o + n * n] = (Rik @ _blk(rp, offs, sizes, k) @ Rik.T).ravel()
            Lamf[o:o + n * n] = 0.0
            for i in range(n):
                Lamf[o + i * n + i] = lam[loff[k] + i]
        if not sparse:
            H = G @ G.T
        # regularize only when the factorization fails: near the solution cond(H) exceeds
        # 1e14, a standing δ = 1e-14·tr(H)/P then dominates its smallest eigenvalues, one
        # refinement step no longer removes δΔz from the dual equation, and the dual residual
        # grew 1e-13 → 6e-7 over the last iterations (docs/benchmarks.md)
        Lh = np.empty((P, P))
        okh = exact_updates and _cholesky_into(H, Lh)
        if not okh:
            tr = 0.0
            for p in range(P):
                tr += H[p, p]
            for p in range(P):
                H[p, p] += 1e-14 * tr / P
            okh = _cholesky_into(H, Lh)
        if not okh:
            status = NUMERICAL
            break
        # predictor (affine scaling): T = −Λ
        if sparse:
            _, dSa, dZa = _direction_sparse(-Lamf, rps, Gl, fo, offs, sizes, vidx, voff, Lh,
                                            rd)
        else:
            _, dSa, dZa = _direction(-Lamf, rps, G, Lh, rd)
        ap, ad = _steps(lam, loff, dSa, dZa, offs, sizes, 1.0)
        gap_aff = (Lamf + ap * dSa) @ (Lamf + ad * dZa)
        expon = max(1.0, 3.0 * min(ap, ad) ** 2)
        sigma = min(1.0, max(0.0, gap_aff / gap)) ** expon
        # corrector: Λ∘(ΔS̃+ΔZ̃) = σμI − Λ² − ΔS̃a∘ΔZ̃a, solved entrywise for T
        T = np.empty(N)
        for k in range(J):
            n, o, lo = sizes[k], offs[k], loff[k]
            SZ = _blk(dSa, offs, sizes, k) @ _blk(dZa, offs, sizes, k)
            for i in range(n):
                for j in range(n):
                    Dij = -0.5 * (SZ[i, j] + SZ[j, i])
                    if i == j:
                        Dij += sigma * mu - lam[lo + i] * lam[lo + i]
                    T[o + i * n + j] = 2.0 * Dij / (lam[lo + i] + lam[lo + j])
        if sparse:
            dz, dS, dZ = _direction_sparse(T, rps, Gl, fo, offs, sizes, vidx, voff, Lh, rd)
        else:
            dz, dS, dZ = _direction(T, rps, G, Lh, rd)
        # a unit test step of 1/0.99: when it is inside the cone both steps are 1 below
        ap, ad = _steps(lam, loff, dS, dZ, offs, sizes, 1.0 / 0.99)
        frac = 0.9 + 0.09 * min(ap, ad, 1.0)
        ap, ad = min(1.0, frac * ap), min(1.0, frac * ad)
        hist[it - 1, 5] = ap
        hist[it - 1, 6] = ad
        hist[it - 1, 7] = sigma
        if ap < 1e-10 and ad < 1e-10:
            status = STALLED
            break
        z += ap * dz
        # add the corrections to S and Z instead of rebuilding them from Λ: R is
        # ill-conditioned near the solution and R Λ Rᵀ would carry its rounding into the
        # residuals. The primal correction is the unscaled ΔS = Σ Δz_p F_p − rp (the primal
        # Newton equation, exact): R ΔS̃ Rᵀ carried cond(R)²·eps into rp, 1e-13 → 7e-7 in one
        # late iteration of the piecewise MPC, and that iterate failed tol_feas
        if exact_updates and sparse:
            dSo = _loc_vm(Floc, fo, offs, sizes, vidx, voff, dz, N) - rp
        elif exact_updates:
            dSo = dz @ Fp - rp
        for k in range(J):
            n, o = sizes[k], offs[k]
            Rk = _blk(R, offs, sizes, k)
            Rik = _blk(Ri, offs, sizes, k)
            if not exact_updates:
                Sk = _blk(S, offs, sizes, k) + ap * (Rk @ _blk(dS, offs, sizes, k) @ Rk.T)
            Zk = _blk(Z, offs, sizes, k) + ad * (Rik.T @ _blk(dZ, offs, sizes, k) @ Rik)
            for i in range(n):
                for j in range(n):
                    if exact_updates:
                        S[o + i * n + j] += ap * 0.5 * (dSo[o + i * n + j]
                                                        + dSo[o + j * n + i])
                    else:
                        S[o + i * n + j] = 0.5 * (Sk[i, j] + Sk[j, i])
                    Z[o + i * n + j] = 0.5 * (Zk[i, j] + Zk[j, i])
    return status, n_iter, best_z, best_res, has_best


@njit(cache=True, nogil=True)
def _fcat_size(sizes, voff):
    t = 0
    for k in range(sizes.size):
        t += (voff[k + 1] - voff[k]) * sizes[k] * sizes[k]
    return t


@njit(cache=True, nogil=True)
def shift_to_interior(S, sizes, offs, shift):
    """Add ``(max(0, −λmin) + shift)·I`` to each block of ``S`` (in place)."""
    for k in range(sizes.size):
        n, o = sizes[k], offs[k]
        lmin = lambda_min(S[o:o + n * n].reshape(n, n).copy())
        t = max(0.0, -lmin) + shift
        for i in range(n):
            S[o + i * n + i] += t


def warm_up() -> None:
    """Compile (or load from the numba cache) every kernel on a one-variable problem."""
    sizes = np.array([2, 1], dtype=np.int64)
    offs = np.array([0, 4, 5], dtype=np.int64)
    F0 = np.array([1.0, 0.0, 0.0, 1.0, 1.0])
    Fp = np.array([[1.0, 0.0, 0.0, 0.5, -1.0]])
    S = F0.copy()
    shift_to_interior(S, sizes, offs, 0.1)
    vidx = np.zeros(2, dtype=np.int64)
    voff = np.array([0, 1, 2], dtype=np.int64)
    for sparse in (False, True):
        ipm_iterate(np.array([1.0]), F0, Fp, sizes, offs, np.zeros(1), S.copy(),
                    np.array([1.0, 0.0, 0.0, 1.0, 1.0]), 1e-9, 1e-8, 1e-9, 2, np.zeros((2, 8)),
                    vidx, voff, sparse)


__all__ = ["block_max_step", "cholesky_solve", "ipm_iterate", "lambda_min", "nt_block",
           "shift_to_interior", "warm_up"]
