"""Compiled, batched twins of the certificate kernels of :mod:`lpvctrl.lmi.core` (numba).

An on-line certificate proves a few dozen LMI blocks of size ≤ 14 at every step; in numpy the
cost is the fixed cost of each call (≈ 0.3 ms per block for the proof, the margin and the
exact bound), not arithmetic. These kernels run the same tests over all blocks in one call.

Data layout (as :mod:`lpvctrl.lmi._kernels`): block ``k`` of size ``n_k`` occupies ``n_k²``
consecutive entries (row-major) of a flat vector from ``offs[k]``.

What is the same as the numpy reference (:func:`lpvctrl.lmi.core.proven_pd`):

* the refusals: a non-finite entry, a diagonal entry ≤ 0, a relative asymmetry above
  ``sym_tol`` (``max|M − Mᵀ| / max(1, max|M|)``), a Jacobi-scaled entry beyond the float range;
* the arithmetic of the Jacobi scaling, entry by entry: ``((0.5 m_ij + 0.5 m_ji)·s_i)·s_j``
  with ``s = 1/√diag(M)``, the diagonal replaced by ``1 − τ(n)``,
  ``τ(n) = floor + 16 n (n+1) u``;
* the proof: a Cholesky factorization of ``H − τ(n) I`` that runs to completion. The
  backward-error bound ``|ΔA| ≤ γ_{n+1} |R̂ᵀ||R̂|`` of a computed Cholesky factor holds for
  any order of evaluation of its inner products (Higham, *Accuracy and Stability of Numerical
  Algorithms*, Thm 10.3), so a success here proves exactly what a success of LAPACK proves.
  The two can disagree only on matrices whose ``λmin(H) − τ`` is within a few ``n u`` of 0,
  where either answer is a valid proof or a valid refusal.

The margins (λmin of the Jacobi-scaled matrix) come from a Householder reduction to
tridiagonal form and bisection on Sturm counts to the round-off of ``‖H‖``: the same accuracy
class as LAPACK's ``eigvalsh`` (both backward stable), the value itself, not a bound.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Margin status codes of :func:`certify_blocks`.
MARGIN_OK, MARGIN_NONFINITE, MARGIN_REFERENCE = 0, 1, 2
#: Status codes of :func:`affine_minima`.
AFFINE_OK, AFFINE_UNPROVEN, AFFINE_NONFINITE, AFFINE_NO_FACTOR = 0, 1, 2, 3
#: Largest block handled here; larger ones go to the numpy reference (LAPACK is faster there).
MAX_BLOCK = 64
#: Iterations of the Laguerre phase of :func:`_lambda_min` (each a Laguerre point or a
#: bisection step) before plain bisection takes over.
LAGUERRE_ITERATIONS = 40


@njit(cache=True, nogil=True)
def _tau(n, floor, u):
    """``τ(n) = floor + 16 n (n+1) u`` in the operation order of ``core.cert_margin``."""
    return floor + 16.0 * n * (n + 1) * u


@njit(cache=True, nogil=True)
def _cholesky_ok(A, n):
    """In-place lower Cholesky of ``A[:n, :n]``; False as soon as a pivot is not > 0."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:      # also catches NaN
            return False
        d = np.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= A[i, k] * A[j, k]
            A[i, j] = t / d
    return True


@njit(cache=True, nogil=True)
def _tridiagonalize_lower(T, n, d, e, v, p):
    """Householder reduction of the symmetric ``T[:n, :n]`` to tridiagonal form, reading and
    updating only its lower triangle (overwritten): diagonal ``d[:n]``, off-diagonal
    ``e[:n-1]``.

    The Householder reflections ``H = I − 2vvᵀ/vᵀv`` and the rank-2 update
    ``T ← T − v pᵀ − p vᵀ``, with the product ``T v`` and the update on the lower triangle only
    (half the flops of a full update, which differs only in the order of the sums of ``T v``).
    """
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
        # p = 2 T v / vᵀv from the lower triangle (each T_ij, j < i, serves rows i and j)
        for i in range(k + 1, n):
            p[i] = 0.0
        for i in range(k + 1, n):
            vi = v[i]
            t = 0.0
            for j in range(k + 1, i):
                tij = T[i, j]
                t += tij * v[j]
                p[j] += tij * vi
            p[i] += t + T[i, i] * vi
        for i in range(k + 1, n):
            p[i] = 2.0 * p[i] / vv
        K = 0.0
        for i in range(k + 1, n):
            K += v[i] * p[i]
        K /= vv
        for i in range(k + 1, n):
            p[i] -= K * v[i]
        for i in range(k + 1, n):
            for j in range(k + 1, i + 1):
                T[i, j] -= v[i] * p[j] + p[i] * v[j]
    if n >= 2:
        d[n - 2] = T[n - 2, n - 2]
        e[n - 2] = T[n - 1, n - 2]
    d[n - 1] = T[n - 1, n - 1]


@njit(cache=True, nogil=True)
def _sturm_count(d, e, n, mu, pivmin):
    """Number of eigenvalues of the tridiagonal ``(d, e)`` below ``mu`` (Sturm count)."""
    count = 0
    q = d[0] - mu
    for i in range(n):
        if i > 0:
            q = d[i] - mu - e[i - 1] * e[i - 1] / q
        if abs(q) < pivmin:
            q = -pivmin
        if q < 0.0:
            count += 1
    return count


@njit(cache=True, nogil=True)
def _laguerre_point(d, e, n, mu, pivmin):
    """Laguerre's point on ``det(T − μI)`` for ``μ`` below λmin (all pivots of the Sturm
    recurrence positive); NaN otherwise.

    With ``g = Σ 1/(λ_i − μ)`` and ``h = Σ 1/(λ_i − μ)²`` (from the pivots ``q_i`` of the
    recurrence and their first two derivatives in ``μ``) the point is
    ``μ + n / (g + √((n−1)(n h − g²)))``. For a polynomial with real roots Laguerre's
    iteration started left of the smallest root increases monotonically to it, cubically
    near it and in a step or two from far away (where Newton's crawls); the point is only a
    candidate for the bracket of :func:`_lambda_min`, which the Sturm count decides.
    """
    q = d[0] - mu
    if not q > pivmin:
        return np.nan
    dq = -1.0
    d2q = 0.0
    g = -dq / q             # −(log det)' = Σ 1/(λ_i − μ)
    h = (dq / q) ** 2       # −(log det)'' = Σ 1/(λ_i − μ)²
    for i in range(1, n):
        e2 = e[i - 1] * e[i - 1]
        r = 1.0 / q
        qn = d[i] - mu - e2 / q     # the pivot exactly as _sturm_count forms it
        dqn = -1.0 + e2 * dq * r * r
        d2qn = e2 * (d2q * q - 2.0 * dq * dq) * r * r * r
        q, dq, d2q = qn, dqn, d2qn
        if not q > pivmin:
            return np.nan
        a = dq / q
        g -= a
        h += a * a - d2q / q
    if not g > 0.0:
        return np.nan
    # n h ≥ g² (Cauchy–Schwarz); a negative value is round-off
    disc = max((n - 1) * (n * h - g * g), 0.0)
    return mu + n / (g + np.sqrt(disc))


@njit(cache=True, nogil=True)
def _lambda_min(T, n, d, e, v, p):
    """Smallest eigenvalue of the symmetric ``T[:n, :n]`` (overwritten); NaN if not finite.

    Householder tridiagonalization, then a bracket ``[lo, hi]`` with no eigenvalue below
    ``lo`` and at least one below ``hi`` (Sturm counts) from the Gershgorin interval down to
    the round-off of its width — where plain bisection ends too (~55 halvings) — shrunk first
    by Laguerre's points from ``lo`` (:func:`_laguerre_point`, a few probes), then by
    bisection for whatever width is left.
    """
    if n == 1:
        return T[0, 0]
    _tridiagonalize_lower(T, n, d, e, v, p)
    lo = np.inf
    hi = -np.inf
    emax = 0.0
    for i in range(n):
        r = 0.0
        if i > 0:
            r += abs(e[i - 1])
        if i < n - 1:
            r += abs(e[i])
            emax = max(emax, e[i] * e[i])
        lo = min(lo, d[i] - r)
        hi = max(hi, d[i] + r)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return np.nan
    width = max(abs(lo), abs(hi))
    eps = np.finfo(np.float64).eps
    # widen by the round-off of the Gershgorin sums so that [lo, hi] surely holds λmin
    lo -= 4.0 * eps * width + 1e-300
    hi += 4.0 * eps * width + 1e-300
    pivmin = 1e-300 * max(1.0, emax)
    tol = eps * width
    # Laguerre's points from lo (each one a Sturm-counted probe); once they converge, the
    # last step taken again from the new lo lies above λmin and closes the bracket. A point
    # that is refused (above hi, not finite: round-off near a tight cluster) or that lands
    # above λmin is followed by bisection steps until lo moves again.
    fresh = True
    for _ in range(LAGUERRE_ITERATIONS):
        if hi - lo <= tol:
            break
        c = np.nan
        if fresh:
            c = _laguerre_point(d, e, n, lo, pivmin)
            fresh = False
            if c > lo and c - lo < 0.5 * tol:
                c = lo + tol
        if not (lo < c < hi):
            c = 0.5 * (lo + hi)
            if c <= lo or c >= hi:
                break
        if _sturm_count(d, e, n, c, pivmin) >= 1:
            hi = c
            continue
        step = c - lo
        lo = c
        fresh = True
        m = lo + max(step, tol)
        if m < hi:
            if _sturm_count(d, e, n, m, pivmin) >= 1:
                hi = m
            else:
                lo = m
    # bisection for whatever is left (none once Laguerre's points converged)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi or hi - lo <= tol:
            break
        if _sturm_count(d, e, n, mid, pivmin) >= 1:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@njit(cache=True, nogil=True)
def _scaled(M, off, n, sym_tol, H):
    """Write the Jacobi-scaled symmetrized block into ``H[:n, :n]``.

    Returns 0 when it is regular, 1 for a non-finite entry, 2 for a diagonal entry ≤ 0,
    3 for an asymmetry above ``sym_tol``, 4 for a scaled entry beyond the float range (the
    refusals of ``core.proven_pd``, in its order).
    """
    big = 1.0
    for k in range(n * n):
        a = M[off + k]
        if not np.isfinite(a):
            return 1
        big = max(big, abs(a))
    for i in range(n):
        if not M[off + i * n + i] > 0.0:
            return 2
    if n == 1:
        H[0, 0] = 1.0
        return 0
    asym = 0.0
    for i in range(n):
        for j in range(i):
            asym = max(asym, abs(M[off + i * n + j] - M[off + j * n + i]))
    if not asym / big <= sym_tol:
        return 3
    # s_i = 1/√m_ii once per row (the same numbers as forming them per entry)
    sv = np.empty(n)
    for i in range(n):
        sv[i] = 1.0 / np.sqrt(M[off + i * n + i])
    for i in range(n):
        si = sv[i]
        for j in range(i + 1):
            sj = sv[j]
            h = (0.5 * M[off + i * n + j] + 0.5 * M[off + j * n + i]) * si * sj
            if not np.isfinite(h):
                return 4
            H[i, j] = h
            H[j, i] = h
    return 0


@njit(cache=True, nogil=True)
def _factor_shifted(H, n, floor, u, A):
    """The proof on a regular scaled block: Cholesky of ``H − τ(n) I`` (diagonal ``1 − τ``)."""
    if n == 1:
        return True   # a positive 1×1 matrix: its scaled value is exactly 1 > τ
    tau = _tau(n, floor, u)
    for i in range(n):
        for j in range(i + 1):
            A[i, j] = H[i, j]
        A[i, i] = 1.0 - tau
    return _cholesky_ok(A, n)


@njit(cache=True, nogil=True)
def _proven(M, off, n, floor, u, sym_tol, H, A):
    """The proof of :func:`certify_blocks` for one block ``M[off:off + n²]`` (``1 ≤ n ≤
    MAX_BLOCK``), with the caller's work arrays ``H``, ``A`` (≥ n × n)."""
    return _scaled(M, off, n, sym_tol, H) == 0 and _factor_shifted(H, n, floor, u, A)


@njit(cache=True, nogil=True)
def first_proven_step(data, E, offs, sizes, t_star, base, steps, floor, u, sym_tol):
    """Index of the first ``step`` at which every block ``data + (t* + step·base)·E`` is proven
    (the proof of :func:`certify_blocks`), −1 if none: the ladder of ``core.exact_bound`` in
    one call. ``t`` and every entry are formed as numpy forms ``data + t * E``."""
    nmax = 1
    for k in range(sizes.shape[0]):
        nmax = max(nmax, sizes[k])
    if nmax > MAX_BLOCK:
        return -2   # the caller proves the large blocks with the reference
    H = np.empty((nmax, nmax))
    A = np.empty((nmax, nmax))
    M = np.empty(nmax * nmax)
    for si in range(steps.shape[0]):
        t = t_star + steps[si] * base
        ok = True
        for k in range(sizes.shape[0]):
            n = sizes[k]
            o = offs[k]
            for q in range(n * n):
                M[q] = data[o + q] + t * E[o + q]
            if n == 0 or _scaled(M, 0, n, sym_tol, H) != 0 or not _factor_shifted(
                    H, n, floor, u, A):
                ok = False
                break
        if ok:
            return si
    return -1


@njit(cache=True, nogil=True)
def certify_blocks(data, offs, sizes, floor, u, sym_tol, want_margin):
    """Proof and margin of every block.

    Returns ``(proven, margin, status)``: ``proven[k]`` as ``core.proven_pd``; ``margin[k]``
    the Jacobi-scaled λmin where ``status[k] == MARGIN_OK`` (NaN when ``want_margin`` is
    false), ``-inf`` for a non-finite block (``MARGIN_NONFINITE``); ``MARGIN_REFERENCE`` leaves
    the margin (and for a block above :data:`MAX_BLOCK` or empty the proof too) to the numpy
    reference (diagonal ≤ 0, asymmetric, overflowing, empty or large blocks: the rare cases
    with their own rules).
    """
    J = sizes.shape[0]
    proven = np.zeros(J, dtype=np.bool_)
    margin = np.full(J, np.nan)
    status = np.full(J, MARGIN_REFERENCE, dtype=np.int8)
    nmax = 1
    for k in range(J):
        nmax = max(nmax, sizes[k])
    nmax = min(nmax, MAX_BLOCK)
    H = np.empty((nmax, nmax))
    A = np.empty((nmax, nmax))
    d = np.empty(nmax)
    e = np.zeros(nmax)
    v = np.empty(nmax)
    p = np.empty(nmax)
    for k in range(J):
        n = sizes[k]
        if n == 0 or n > MAX_BLOCK:
            continue
        code = _scaled(data, offs[k], n, sym_tol, H)
        if code == 1:
            status[k] = MARGIN_NONFINITE
            margin[k] = -np.inf
            continue
        if code != 0:
            if not want_margin:
                status[k] = MARGIN_OK   # refused, and no margin asked for
            continue
        proven[k] = _factor_shifted(H, n, floor, u, A)
        if want_margin:
            # the margin of core.lmi_margin keeps the scaled diagonal as computed (d·s·s)
            off = offs[k]
            for i in range(n):
                si = 1.0 / np.sqrt(data[off + i * n + i])
                H[i, i] = data[off + i * n + i] * si * si
            lam = _lambda_min(H, n, d, e, v, p)
            if np.isfinite(lam):
                margin[k] = lam
                status[k] = MARGIN_OK
        else:
            status[k] = MARGIN_OK
    return proven, margin, status


@njit(cache=True, nogil=True)
def affine_minima(data, offs, sizes, ediag, eoffs, floor, u, sym_tol, rel_tol):
    """Smallest ``t`` with ``M0 + t·diag(e) ⪰ 0`` for every block (``core.affine_minimum``).

    ``ediag[eoffs[k]:eoffs[k] + n_k]`` is the diagonal coefficient ``e ≥ 0`` of block ``k``.
    Returns ``(t, status)``: ``AFFINE_OK`` with ``t = −inf`` for a block without ``t`` that is
    proven definite, ``AFFINE_UNPROVEN`` when the ``t``-free part is not proven definite,
    ``AFFINE_NONFINITE`` for a non-finite block, ``AFFINE_NO_FACTOR`` when the proven ``t``-free
    part has no floating-point Cholesky factor (then no ``t`` is claimed).

    With ``I`` the rows where ``e > rel_tol·scale`` and ``N`` the rest (Jacobi-scaled,
    ``N = D½ H D½``): ``t* = λmax(E_I^{-1/2}(W D^{-1/2} H⁻¹ D^{-1/2} Wᵀ − G0)E_I^{-1/2})``, the
    Schur complement of the reference with the better-conditioned factor of ``H``.
    """
    J = sizes.shape[0]
    t = np.full(J, np.nan)
    status = np.full(J, AFFINE_OK, dtype=np.int8)
    nmax = 1
    for k in range(J):
        nmax = max(nmax, sizes[k])
    S0 = np.empty((nmax, nmax))
    N = np.empty(nmax * nmax)
    H = np.empty((nmax, nmax))
    Z = np.empty((nmax, nmax))
    S = np.empty((nmax, nmax))
    d = np.empty(nmax)
    e = np.zeros(nmax)
    v = np.empty(nmax)
    p = np.empty(nmax)
    idx = np.empty(nmax, dtype=np.int64)
    rest = np.empty(nmax, dtype=np.int64)
    # work of the proofs below (the proof of certify_blocks, without its per-call arrays)
    PH = np.empty((nmax, nmax))
    PA = np.empty((nmax, nmax))
    rd = np.empty(nmax)
    ri = np.empty(nmax)
    for k in range(J):
        n = sizes[k]
        off = offs[k]
        eo = eoffs[k]
        finite = True
        big = 1.0
        for q in range(n * n):
            a = data[off + q]
            if not np.isfinite(a):
                finite = False
                break
            big = max(big, abs(a))
        for i in range(n):
            if not np.isfinite(ediag[eo + i]):
                finite = False
        if not finite:
            status[k] = AFFINE_NONFINITE
            continue
        for i in range(n):   # max|M1| with M1 = M0 + diag(e)
            big = max(big, abs(data[off + i * n + i] + ediag[eo + i]))
        tol = rel_tol * big
        ni = 0
        nr = 0
        for i in range(n):
            if ediag[eo + i] > tol:
                idx[ni] = i
                ni += 1
            else:
                rest[nr] = i
                nr += 1
        for i in range(n):
            for j in range(n):
                S0[i, j] = 0.5 * data[off + i * n + j] + 0.5 * data[off + j * n + i]
        if ni == 0:
            if n <= MAX_BLOCK and _proven(data, off, n, floor, u, sym_tol, PH, PA):
                t[k] = -np.inf
            else:
                status[k] = AFFINE_UNPROVEN
            continue
        if nr > 0:
            for a in range(nr):
                for b in range(nr):
                    N[a * nr + b] = S0[rest[a], rest[b]]
            if not (nr <= MAX_BLOCK and _proven(N, 0, nr, floor, u, sym_tol, PH, PA)):
                status[k] = AFFINE_UNPROVEN
                continue
            # factor of the Jacobi-scaled N (unit diagonal): H = D^{-1/2} N D^{-1/2}
            # (1/√n_aa and √n_aa formed once per row: the same numbers as per entry)
            for a in range(nr):
                rd[a] = np.sqrt(S0[rest[a], rest[a]])
                ri[a] = 1.0 / rd[a]
            for a in range(nr):
                sa = ri[a]
                for b in range(a + 1):
                    sb = ri[b]
                    H[a, b] = S0[rest[a], rest[b]] * sa * sb
            if not _cholesky_ok(H, nr):
                status[k] = AFFINE_NO_FACTOR
                continue
            # Z = L⁻¹ D^{-1/2} Wᵀ (forward substitution, one column per row of I)
            for c in range(ni):
                for a in range(nr):
                    s = S0[idx[c], rest[a]] / rd[a]
                    for b in range(a):
                        s -= H[a, b] * Z[b, c]
                    Z[a, c] = s / H[a, a]
            for c in range(ni):
                for c2 in range(c + 1):
                    s = 0.0
                    for a in range(nr):
                        s += Z[a, c] * Z[a, c2]
                    S[c, c2] = s - S0[idx[c], idx[c2]]
        else:
            for c in range(ni):
                for c2 in range(c + 1):
                    S[c, c2] = -S0[idx[c], idx[c2]]
        # −(E_I^{-1/2} S E_I^{-1/2}): λmax(S) = −λmin(−S)
        for c in range(ni):
            ri[c] = 1.0 / np.sqrt(ediag[eo + idx[c]])
        for c in range(ni):
            rc = ri[c]
            for c2 in range(c + 1):
                r2 = ri[c2]
                w = -(S[c, c2] * rc * r2)
                H[c, c2] = w
                H[c2, c] = w
        lam = _lambda_min(H, ni, d, e, v, p)
        if not np.isfinite(lam):
            status[k] = AFFINE_NO_FACTOR
            continue
        t[k] = -lam
    return t, status


def warm_up() -> None:
    """Compile the kernels (or load them from numba's on-disk cache) on tiny data."""
    data = np.array([2.0, 0.5, 0.5, 1.0])
    offs = np.zeros(1, dtype=np.int64)
    sizes = np.full(1, 2, dtype=np.int64)
    certify_blocks(data, offs, sizes, 1e-12, 1.1e-16, 1e-9, True)
    affine_minima(data, offs, sizes, np.array([0.0, 1.0]), offs, 1e-12, 1.1e-16, 1e-9, 1e-12)
    first_proven_step(data, np.zeros(4), offs, sizes, 0.0, 1.0, np.array([1e-12]), 1e-12,
                      1.1e-16, 1e-9)
