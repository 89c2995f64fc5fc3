"""The sparse-Schur kernels of the dense IPM (lmi/_kernels.py) against their numpy definitions.

Blocks of random sizes 1..14 with random sparse symmetric ``F_p`` (the structure of the MPC
SDPs: 1–11 nonzeros per block); every kernel is compared with the dense formula it replaces.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba.core.registry import CPUDispatcher

from lpvctrl.lmi import _kernels as kern
from lpvctrl.lmi import ipm


def _sym(rng, n):
    M = rng.normal(size=(n, n))
    return 0.5 * (M + M.T)


def _random_structure(rng, P=None, J=None, max_nnz=6, dense_frac=0.2):
    """Sizes 1..14, a few variables per block, sparse symmetric F_p (some dense)."""
    J = J or int(rng.integers(1, 7))
    P = P or int(rng.integers(1, 12))
    sizes = rng.integers(1, 15, J).astype(np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
    Fp = np.zeros((P, offs[-1]))
    for k, n in enumerate(sizes):
        for p in rng.choice(P, int(rng.integers(0, P + 1)), replace=False):
            if rng.random() < dense_frac:
                M = _sym(rng, n)
            else:
                M = np.zeros((n, n))
                for _ in range(int(rng.integers(1, max_nnz + 1))):
                    a, b = rng.integers(n, size=2)
                    M[a, b] = M[b, a] = rng.normal()
            Fp[p, offs[k]:offs[k + 1]] = M.ravel()
    return sizes, offs, Fp


def _blocks_of(Fp, sizes, offs, p):
    return [Fp[p, offs[k]:offs[k + 1]].reshape(n, n) for k, n in enumerate(sizes)]


def _lower_in_order(H, perm):
    P = H.shape[0]
    Hd = np.zeros((P, P))
    for p in range(P):
        for q in range(P):
            i, j = perm[p], perm[q]
            if i >= j:
                Hd[i, j] = H[p, q]
    return Hd


# -- eigensolver and products --------------------------------------------------------------

@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 14), seed=st.integers(0, 2 ** 32 - 1), kind=st.sampled_from(
    ["random", "spd_graded", "clustered", "diagonal", "rank_one"]))
def test_eig_sym_matches_eigh(n, seed, kind):
    rng = np.random.default_rng(seed)
    A = _sym(rng, n) * 10.0 ** rng.uniform(-4, 4)
    if kind == "spd_graded":       # the scaled duals near the solution: λ over 10 decades
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        A = (Q * 10.0 ** rng.uniform(-8, 2, n)) @ Q.T
    elif kind == "clustered":
        A = np.eye(n) * rng.normal() + 1e-10 * _sym(rng, n)
    elif kind == "diagonal":
        A = np.diag(rng.normal(size=n))
    elif kind == "rank_one":
        v = rng.normal(size=n)
        A = np.outer(v, v)
    w, Vt, e = np.empty(n), np.empty((n, n)), np.empty(n)
    assert kern.eig_sym(A, w, Vt, e)
    ref = np.linalg.eigvalsh(A)
    scale = max(np.abs(ref).max(), 1e-300)
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-13 * n * scale)
    assert np.all(np.diff(w) >= 0)                       # ascending, as eigh
    np.testing.assert_allclose(Vt @ Vt.T, np.eye(n), atol=1e-13 * n)
    np.testing.assert_allclose(Vt.T @ np.diag(w) @ Vt, A, atol=1e-13 * n * scale)


def test_eig_sym_refuses_nan():
    A = np.eye(4)
    A[1, 2] = A[2, 1] = np.nan
    assert not kern.eig_sym(A, np.empty(4), np.empty((4, 4)), np.empty(4))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 14), seed=st.integers(0, 2 ** 32 - 1))
def test_eig_sym_reads_the_lower_triangle_only(n, seed):
    """The NT scaling hands eig_sym only the lower triangle of LsᵀZLs: whatever is above the
    diagonal (here NaN) must not change the result."""
    rng = np.random.default_rng(seed)
    A = _sym(rng, n)
    B = np.tril(A) + np.triu(np.full((n, n), np.nan), 1)
    out = [(np.empty(n), np.empty((n, n)), np.empty(n)) for _ in range(2)]
    assert kern.eig_sym(A, *out[0]) and kern.eig_sym(B, *out[1])
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


@settings(max_examples=100, deadline=None)
@given(n=st.integers(1, 14), seed=st.integers(0, 2 ** 32 - 1), kind=st.sampled_from(
    ["random", "zero_rows", "graded", "diagonal"]))
def test_tridiag_lower_keeps_the_spectrum(n, seed, kind):
    """The step length's tridiagonal form (tred2 without accumulation) has the eigenvalues of
    A, reads only its lower triangle (NaN above), and handles zero rows (tred2's scale = 0)."""
    rng = np.random.default_rng(seed)
    A = _sym(rng, n) * 10.0 ** rng.uniform(-4, 4)
    if kind == "zero_rows":
        z = rng.random(n) < 0.4
        A[z, :] = 0.0
        A[:, z] = 0.0
    elif kind == "graded":
        A = _graded_spd(rng, n, -8, 2) - 10.0 ** rng.uniform(-8, 2) * np.eye(n)
    elif kind == "diagonal":
        A = np.diag(rng.normal(size=n))
    B = np.tril(A) + np.triu(np.full((n, n), np.nan), 1)
    d, e = np.empty(n), np.empty(n)
    kern._tridiag_lower(B, np.empty((n, n)), n, d, e)
    assert e[n - 1] == 0.0
    T = np.diag(d) + np.diag(e[:n - 1], 1) + np.diag(e[:n - 1], -1)
    ref = np.linalg.eigvalsh(A)
    scale = max(np.abs(ref).max(), 1e-300)
    np.testing.assert_allclose(np.linalg.eigvalsh(T), ref, rtol=0, atol=1e-13 * n * scale)


def _graded_spd(rng, n, lo, hi):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (Q * 10.0 ** rng.uniform(lo, hi, n)) @ Q.T


@settings(max_examples=80, deadline=None)
@given(n=st.integers(1, 14), seed=st.integers(0, 2 ** 32 - 1), decades=st.integers(0, 8))
def test_nt_block_matches_the_numpy_scaling_ill_conditioned(n, seed, decades):
    """λ² are the eigenvalues of LsᵀZLs (numpy's Cholesky and eigh) to n·ε·max λ², R⁻¹ is the
    inverse of R and RᵀZR = R⁻¹SR⁻ᵀ = diag(λ) to rounding in units of cond(R), for S and Z
    graded over up to 8 decades (the duals near the solution). The bounds are ~10–40× the
    worst errors of 300 draws (the former kernel's worst errors are of the same size)."""
    rng = np.random.default_rng(seed)
    S = _graded_spd(rng, n, -decades / 2, decades / 2)
    Z = _graded_spd(rng, n, -decades / 2, decades / 2)
    S, Z = 0.5 * (S + S.T), 0.5 * (Z + Z.T)
    R, Ri, lam, ok = kern.nt_block(S, Z)
    assert ok
    eps = np.finfo(float).eps
    Ls = np.linalg.cholesky(S)
    w = np.linalg.eigvalsh(Ls.T @ Z @ Ls)
    np.testing.assert_allclose(lam ** 2, w, rtol=0, atol=100 * n * eps * w.max())
    cR = np.linalg.cond(R)
    np.testing.assert_allclose(Ri @ R, np.eye(n), rtol=0, atol=1000 * n * eps * cR)
    tol = n * eps * cR ** 2 * lam.max()
    np.testing.assert_allclose(Ri @ S @ Ri.T, np.diag(lam), rtol=0, atol=100 * tol)
    np.testing.assert_allclose(R.T @ Z @ R, np.diag(lam), rtol=0, atol=1e4 * tol)


def test_congruence_into_matches_numpy(rng):
    for n in range(1, 15):
        A, Y = rng.normal(size=(n, n)), _sym(rng, n)
        X = np.empty((n, n))
        kern.congruence_into(A, Y, X, np.empty((n, n)))
        np.testing.assert_allclose(X, A @ Y @ A.T, atol=1e-12 * n * np.abs(A).max() ** 2)
        assert np.array_equal(X, X.T)


# -- the plan: nonzero lists and the symbolic factor -------------------------------------

@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_plan_lists_rebuild_the_data_and_cover_the_fill(seed):
    rng = np.random.default_rng(seed)
    sizes, offs, Fp = _random_structure(rng)
    P = Fp.shape[0]
    vidx, voff, eoff, ea, eb, eflat, eflat2, perm, cp_off, cp_idx, rp_off, rp_idx = \
        kern.plan(Fp, sizes, offs)[:12]
    assert sorted(perm) == list(range(P))
    pat = np.eye(P, dtype=bool)
    for k, n in enumerate(sizes):
        slots = range(voff[k], voff[k + 1])
        active = [p for p in range(P) if np.any(Fp[p, offs[k]:offs[k + 1]])]
        assert [vidx[u] for u in slots] == active
        pat[np.ix_(active, active)] = True
        for u in slots:
            M = np.zeros((n, n))
            for e in range(eoff[u], eoff[u + 1]):
                assert ea[e] <= eb[e]
                assert eflat[e] == offs[k] + ea[e] * n + eb[e]
                assert eflat2[e] == offs[k] + eb[e] * n + ea[e]
                M[ea[e], eb[e]] = M[eb[e], ea[e]] = 1.0
            np.testing.assert_array_equal(M != 0, _blocks_of(Fp, sizes, offs, vidx[u])[k] != 0)
    # the factor of any H on that pattern has its nonzeros inside the symbolic one
    A = rng.normal(size=(P, P)) * pat
    H = A @ A.T * pat + P * np.eye(P)
    Hp = H[np.argsort(perm)][:, np.argsort(perm)]
    L = np.linalg.cholesky(Hp)
    sym = np.zeros((P, P), dtype=bool)
    for j in range(P):
        assert cp_idx[cp_off[j]] == j
        sym[cp_idx[cp_off[j]:cp_off[j + 1]], j] = True
        assert np.all(np.diff(cp_idx[cp_off[j] + 1:cp_off[j + 1]]) > 0)
    assert not np.any((np.abs(L) > 1e-12 * np.abs(L).max()) & ~sym)
    for i in range(P):                              # row lists = the transposed pattern
        np.testing.assert_array_equal(rp_idx[rp_off[i]:rp_off[i + 1]],
                                      np.flatnonzero(sym[i, :i]))


def test_min_degree_order_cuts_the_fill_of_an_arrow():
    """An arrow pattern (variable 0 in every block): natural order fills everything, minimum
    degree eliminates the hub last and keeps the factor as sparse as H."""
    P = 30
    Fp = np.zeros((P, P - 1))
    for k in range(P - 1):
        Fp[0, k] = 1.0
        Fp[k + 1, k] = 1.0
    sizes = np.ones(P - 1, dtype=np.int64)
    offs = np.arange(P, dtype=np.int64)
    out = kern.plan(Fp, sizes, offs)
    perm, cp_idx = out[7], out[9]
    assert perm[0] >= P - 2          # among the last two (a tie with the last leaf)
    assert cp_idx.size == 2 * P - 1                 # nnz(L) = nnz(lower H): no fill


@pytest.mark.parametrize("seed", range(8))
def test_sparse_cholesky_and_solve_match_numpy(seed):
    rng = np.random.default_rng(seed)
    sizes, offs, Fp = _random_structure(rng, P=int(rng.integers(2, 40)), J=8, dense_frac=0.0)
    P = Fp.shape[0]
    vidx, voff, *_, perm, cp_off, cp_idx, rp_off, rp_idx = kern.plan(Fp, sizes, offs)[:12]
    pat = np.eye(P, dtype=bool)
    for k in range(sizes.size):
        v = vidx[voff[k]:voff[k + 1]]
        pat[np.ix_(v, v)] = True
    A = rng.normal(size=(P, P)) * pat
    H = (A @ A.T + np.eye(P)) * pat + 1e-3 * np.eye(P)
    H = np.where(pat, H, 0.0) + np.diag(np.abs(H).sum(1))      # diagonally dominant: ≻ 0
    Hd = _lower_in_order(H, perm)
    Lv = np.empty(cp_idx.size)
    assert kern.sparse_cholesky(Hd, cp_off, cp_idx, rp_off, rp_idx, Lv, np.empty(P),
                                np.empty(P, dtype=np.int64))
    assert not np.any(Hd)                                   # reset for the next assembly
    b = rng.normal(size=P)
    x = np.empty(P)
    kern.sparse_solve(Lv, cp_off, cp_idx, perm, b, np.empty(P), x)
    np.testing.assert_allclose(x, np.linalg.solve(H, b), rtol=1e-10, atol=1e-12)
    for bad_value in (-1.0, np.nan):                        # refused, not factored
        bad = H.copy()
        bad[P // 2, P // 2] = bad_value
        assert not kern.sparse_cholesky(_lower_in_order(bad, perm), cp_off, cp_idx, rp_off,
                                        rp_idx, Lv, np.empty(P), np.empty(P, dtype=np.int64))


# -- Schur complement and the Newton operators ------------------------------------------

def _scaling(rng, sizes):
    Ri = [rng.normal(size=(n, n)) + 3 * np.eye(n) for n in sizes]
    return Ri, np.concatenate([R.ravel() for R in Ri]), np.concatenate([R.T.ravel() for R in Ri])


def _values(Fp, vidx, eoff, ea, eb, eflat, eflat2):
    fv = np.empty(ea.size)
    for u in range(vidx.size):
        for e in range(eoff[u], eoff[u + 1]):
            fv[e] = 0.5 * (Fp[vidx[u], eflat[e]] + Fp[vidx[u], eflat2[e]])
    return fv, np.where(ea == eb, fv, 2.0 * fv)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_schur_gram_and_operators_match_dense_definitions(seed):
    """H_pq = Σ_k ⟨G_kp, G_kq⟩, ⟨G_p, V⟩ and Σ dz_p G_p with G_kp = R_k⁻¹F_kpR_k⁻ᵀ, both ways
    of forming G (sparse sym(uvᵀ) sums and the dense congruence)."""
    rng = np.random.default_rng(seed)
    sizes, offs, Fp = _random_structure(rng)
    P, N = Fp.shape
    vidx, voff, eoff, ea, eb, eflat, eflat2, perm, *_ = kern.plan(Fp, sizes, offs)
    fv, fw = _values(Fp, vidx, eoff, ea, eb, eflat, eflat2)
    Ri, Rif, RiTf = _scaling(rng, sizes)
    G = [[Ri[k] @ F @ Ri[k].T for k, F in enumerate(_blocks_of(Fp, sizes, offs, p))]
         for p in range(P)]
    Href = np.array([[sum(np.sum(a * b) for a, b in zip(G[p], G[q], strict=True))
                      for q in range(P)] for p in range(P)])
    Hd = np.zeros((P, P))
    nmax = int(sizes.max())
    gofs = np.concatenate([[0], np.cumsum([(voff[k + 1] - voff[k]) * n * (n + 1) // 2
                                           for k, n in enumerate(sizes)])]).astype(np.int64)
    Gb, w = np.empty(gofs[-1]), [np.empty(nmax * nmax) for _ in range(3)]
    for k, n in enumerate(sizes):
        kern._schur_gram(Rif[offs[k]:offs[k + 1]].reshape(n, n),
                         RiTf[offs[k]:offs[k + 1]].reshape(n, n), voff[k], voff[k + 1], eoff,
                         ea, eb, fv, vidx, perm, Hd, Gb[gofs[k]:gofs[k + 1]], *w)
    Hfull = np.array([[Hd[max(perm[p], perm[q]), min(perm[p], perm[q])] for q in range(P)]
                      for p in range(P)])
    scale = 1e-11 * (1.0 + np.abs(Href).max())
    np.testing.assert_allclose(Hfull, Href, atol=scale)
    # adjoint: out_p = Σ_k ⟨G_kp, V_k⟩ (V_k not symmetric: only its symmetric part counts);
    # operator: Σ_p dz_p G_kp, from the packed G left by _schur_gram
    V = [_sym(rng, n) + rng.normal(size=(n, n)) for n in sizes]
    Vf = np.concatenate([v.ravel() for v in V])
    out = np.empty(P)
    kern._adjoint(Vf, sizes, offs, voff, vidx, Gb, gofs, out, w[0])
    ref = [sum(np.sum(g * v) for g, v in zip(G[p], V, strict=True)) for p in range(P)]
    np.testing.assert_allclose(out, ref, atol=1e-11 * (1.0 + np.abs(ref).max()))
    dz = rng.normal(size=P)
    Op = np.full(N, np.nan)
    kern._operator(dz, sizes, offs, voff, vidx, Gb, gofs, Op, w[0])
    ref = np.concatenate([sum((dz[p] * G[p][k] for p in range(P)), np.zeros((n, n))).ravel()
                          for k, n in enumerate(sizes)])
    np.testing.assert_allclose(Op, ref, atol=1e-11 * (1.0 + np.abs(ref).max()))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_direction_solves_the_newton_system(seed):
    """``_direction`` against the dense Newton system: ``Δz = H⁻¹(⟨G_p, T + R⁻¹rpR⁻ᵀ⟩ − rd_p)``,
    ``ΔZ̃ = T + R⁻¹rpR⁻ᵀ − Σ Δz_p G_p``, ``ΔS̃ = T − ΔZ̃`` (with its refinement step)."""
    rng = np.random.default_rng(seed)
    sizes, offs, Fp = _random_structure(rng)
    P, N = Fp.shape
    pl = kern.plan(Fp, sizes, offs)
    vidx, voff, eoff, ea, eb, eflat, eflat2, perm, cp_off, cp_idx, rp_off, rp_idx = pl[:12]
    fv, _ = _values(Fp, vidx, eoff, ea, eb, eflat, eflat2)
    Ri, Rif, RiTf = _scaling(rng, sizes)
    G = [[Ri[k] @ F @ Ri[k].T for k, F in enumerate(_blocks_of(Fp, sizes, offs, p))]
         for p in range(P)]
    Gflat = np.array([np.concatenate([g.ravel() for g in G[p]]) for p in range(P)])
    H = Gflat @ Gflat.T
    if np.linalg.cond(H) > 1e8:   # the reference solve is only as good as H's condition
        return
    nmax = int(sizes.max())
    gofs = np.concatenate([[0], np.cumsum([(voff[k + 1] - voff[k]) * n * (n + 1) // 2
                                           for k, n in enumerate(sizes)])]).astype(np.int64)
    Hd, Gb = np.zeros((P, P)), np.empty(gofs[-1])
    w = [np.empty(nmax * nmax) for _ in range(3)]
    for k, n in enumerate(sizes):
        kern._schur_gram(Rif[offs[k]:offs[k + 1]].reshape(n, n),
                         RiTf[offs[k]:offs[k + 1]].reshape(n, n), voff[k], voff[k + 1], eoff,
                         ea, eb, fv, vidx, perm, Hd, Gb[gofs[k]:gofs[k + 1]], *w)
    Lv = np.empty(cp_idx.size)
    assert kern.sparse_cholesky(Hd, cp_off, cp_idx, rp_off, rp_idx, Lv, np.empty(P),
                                np.empty(P, dtype=np.int64))
    T = np.concatenate([_sym(rng, n).ravel() for n in sizes])
    rps = np.concatenate([_sym(rng, n).ravel() for n in sizes])
    rd = rng.normal(size=P)
    V = T + rps
    dz_ref = np.linalg.solve(H, Gflat @ V - rd)
    dZ_ref = V - dz_ref @ Gflat
    ws = (np.empty(N), np.empty(nmax * nmax), np.empty(N), np.empty(P), np.empty(P),
          np.empty(P))
    dz, dS, dZ = np.empty(P), np.empty(N), np.empty(N)
    kern._direction(T, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv, cp_off, cp_idx,
                    perm, dz, dS, dZ)
    np.testing.assert_allclose(dz, dz_ref, rtol=0, atol=1e-9 * (1.0 + np.abs(dz_ref).max()))
    np.testing.assert_allclose(dZ, dZ_ref, rtol=0, atol=1e-9 * (1.0 + np.abs(dZ_ref).max()))
    np.testing.assert_array_equal(dS, T - dZ)
    # the same direction with its per-block operators on ranges of blocks (in parallel when
    # numba has threads): the same Newton system, the ranges' sums added in range order
    J = sizes.size
    for cb in ([0, J // 2, J], [0, 1, J - 1, J]):
        cb = np.unique(np.array(cb, dtype=np.int64))
        W = np.empty((cb.size - 1, kern._padded(5 * nmax * nmax)))
        racc = np.empty((cb.size - 1, kern._padded(P)))
        dz2, dS2, dZ2 = np.empty(P), np.empty(N), np.empty(N)
        kern._direction_ranges(cb, T, rps, rd, ws, sizes, offs, voff, vidx, Gb, gofs, Lv,
                               cp_off, cp_idx, perm, dz2, dS2, dZ2, racc, W)
        np.testing.assert_allclose(dz2, dz_ref, rtol=0,
                                   atol=1e-9 * (1.0 + np.abs(dz_ref).max()))
        np.testing.assert_allclose(dZ2, dZ_ref, rtol=0,
                                   atol=1e-9 * (1.0 + np.abs(dZ_ref).max()))
        np.testing.assert_array_equal(dS2, T - dZ2)


def _assert_adjoint_and_operator(rng, n, m, sizes, offs, voff, vidx, Gb, gofs, G, work):
    """The packed G's adjoint ⟨G_p, V⟩ and operator Σ dz_p G_p against the dense G_p."""
    V = rng.normal(size=(n, n))
    out = np.empty(m)
    kern._adjoint(V.ravel(), sizes, offs, voff, vidx, Gb, gofs, out, work)
    ref = np.array([np.sum(g * V) for g in G])
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * (1.0 + np.abs(ref).max()))
    dz = rng.normal(size=m)
    Op = np.full(n * n, np.nan)
    kern._operator(dz, sizes, offs, voff, vidx, Gb, gofs, Op, work)
    ref = sum(d * g for d, g in zip(dz, G, strict=True)).ravel()
    np.testing.assert_allclose(Op, ref, rtol=0, atol=1e-12 * (1.0 + np.abs(ref).max()))


@pytest.mark.parametrize("n", [3, 11])
@pytest.mark.parametrize("m", range(1, 14))
def test_gram_tiles_and_four_row_operators_cover_every_slot(n, m):
    """One block with m = 1..13 variables (every remainder of the 4-row tiles, the tiles that
    cross the diagonal, sparse and dense F_p) against H = [⟨G_p, G_q⟩], ⟨G_p, V⟩, Σ dz_p G_p;
    variables in reverse order so the factor order of H is not the slot order."""
    rng = np.random.default_rng(100 * n + m)
    sizes = np.array([n], dtype=np.int64)
    offs = np.array([0, n * n], dtype=np.int64)
    F = []
    for p in range(m):
        M = np.zeros((n, n))
        if p % 5 == 4:
            M = _sym(rng, n)
        else:
            for _ in range(1 + p % 3):
                a, b = rng.integers(n, size=2)
                M[a, b] = M[b, a] = rng.normal()
        F.append(M)
    Fp = np.array([M.ravel() for M in F])
    vidx, voff, eoff, ea, eb, eflat, eflat2, perm, *_ = kern.plan(Fp, sizes, offs)
    perm = perm[::-1].copy()
    fv, _ = _values(Fp, vidx, eoff, ea, eb, eflat, eflat2)
    Ri = rng.normal(size=(n, n)) + 3 * np.eye(n)
    G = [Ri @ M @ Ri.T for M in F]
    Href = np.array([[np.sum(a * b) for b in G] for a in G])
    npk = n * (n + 1) // 2
    gofs = np.array([0, m * npk], dtype=np.int64)
    Gb, w = np.empty(m * npk), [np.empty(n * n) for _ in range(3)]
    Hd = np.zeros((m, m))
    kern._schur_gram(Ri, Ri.T.copy(), 0, m, eoff, ea, eb, fv, vidx, perm, Hd, Gb, *w)
    assert not np.any(np.triu(Hd, 1))                 # the lower triangle only
    Hfull = np.array([[Hd[max(perm[p], perm[q]), min(perm[p], perm[q])] for q in range(m)]
                      for p in range(m)])
    np.testing.assert_allclose(Hfull, Href, rtol=0, atol=1e-12 * np.abs(Href).max())
    _assert_adjoint_and_operator(rng, n, m, sizes, offs, voff, vidx, Gb, gofs, G, w[0])


def test_steps_equal_the_minimum_of_the_block_steps(rng):
    """Testing each block at the running minimum gives min_k block_max_step(k)."""
    for _ in range(100):
        sizes = rng.integers(1, 15, int(rng.integers(1, 8))).astype(np.int64)
        offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
        loff = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        lam = rng.uniform(0.01, 3.0, loff[-1])
        D = [_sym(rng, n) * rng.uniform(0.01, 5.0) for n in sizes]
        E = [_sym(rng, n) * rng.uniform(0.01, 5.0) for n in sizes]
        Df, Ef = (np.concatenate([x.ravel() for x in X]) for X in (D, E))
        nmax = int(sizes.max())
        sw = tuple(np.empty(nmax * nmax) for _ in range(3)) + tuple(
            np.empty(nmax) for _ in range(4))
        unit = 1.0 / 0.99
        ap, ad = kern._steps_range(0, sizes.size, 1.0 / np.sqrt(lam), loff, Df, Ef, offs,
                                    sizes, unit, sw)
        ref = [min(kern.block_max_step(lam[loff[k]:loff[k + 1]], X[k], unit)
                   for k in range(sizes.size)) for X in (D, E)]
        assert ap == pytest.approx(ref[0], rel=1e-9)
        assert ad == pytest.approx(ref[1], rel=1e-9)


def test_warm_up_compiles_every_kernel(rng):
    """After warm_up a solve adds no compiled signature to the kernels solve_lmi calls (the
    others are compiled into their callers), sparse or dense data, with or without z0."""
    ipm.warm_up()
    kern.warm_up()
    entry = [kern.ipm_iterate, kern.plan, kern.shift_to_interior]
    before = [len(f.signatures) for f in entry]
    assert all(before)
    P = 6
    F0 = [np.eye(3), np.eye(2)] + [np.array([[2.0]])] * P
    Fp = [np.stack([_sym(rng, 3) for _ in range(P)]), np.zeros((P, 2, 2))]
    Fp[1][0] = np.diag([1.0, -1.0])
    Fp += [np.eye(P)[:, p][:, None, None] for p in range(P)]
    blocks = ipm.pack_blocks(F0, Fp)
    ipm.solve_lmi(rng.normal(size=P), blocks)
    ipm.solve_lmi(rng.normal(size=P), blocks, z0=np.zeros(P))
    assert [len(f.signatures) for f in entry] == before
    assert isinstance(kern.ipm_iterate, CPUDispatcher)


def test_sparse_and_dense_structures_give_the_same_solution(rng):
    """A chain of blocks (each sees two variables: a sparse H) gives the same optimum, status
    and iteration count (±1) when its LMIs are packed in another order."""
    P = 12
    F0, Fp = [], []
    for k in range(P - 1):                           # a chain: block k sees z_k, z_k+1
        n = int(rng.integers(1, 5))
        A = np.zeros((P, n, n))
        A[k], A[k + 1] = _sym(rng, n), _sym(rng, n)
        F0.append(np.eye(n))
        Fp.append(A)
    for p in range(P):                               # |z_p| ≤ 2
        for s in (1.0, -1.0):
            e = np.zeros((P, 1, 1))
            e[p] = s
            F0.append(np.array([[2.0]]))
            Fp.append(e)
    c = rng.normal(size=P)
    a = ipm.solve_lmi(c, ipm.pack_blocks(F0, Fp))
    order = rng.permutation(len(F0))
    b = ipm.solve_lmi(c, ipm.pack_blocks([F0[i] for i in order], [Fp[i] for i in order]))
    assert a.status == b.status == "optimal"
    assert a.pobj == pytest.approx(b.pobj, rel=1e-7, abs=1e-9)
    assert abs(a.iterations - b.iterations) <= 1


def test_shift_to_interior_against_eigvalsh(rng):
    """Every block ends with λmin ≥ shift (to rounding) and, when it was already ⪰ 0, is moved
    by exactly shift·I; indefinite blocks by max(0, −λmin) + shift (numpy's eigvalsh)."""
    sizes = np.array([1, 3, 4, 2, 5], dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
    for trial in range(50):
        mats = []
        for n in sizes:
            A = rng.normal(size=(n, n))
            M = A @ A.T if trial % 2 else A + A.T       # definite or indefinite blocks
            mats.append(M * 10.0 ** rng.uniform(-6, 3))
        S = np.concatenate([M.ravel() for M in mats])
        shift = 10.0 ** rng.uniform(-4, -1)
        kern.shift_to_interior(S, sizes, offs, shift)
        for k, (M, n) in enumerate(zip(mats, sizes, strict=True)):
            out = S[offs[k]:offs[k + 1]].reshape(n, n)
            lmin = np.linalg.eigvalsh(M)[0]
            want = shift + max(0.0, -lmin)
            t = np.diag(out - M)
            tol = 1e-9 * max(1.0, np.abs(M).max())
            assert np.allclose(t, t[0], rtol=0, atol=1e-12 * max(1.0, abs(t[0])))
            assert abs(t[0] - want) <= tol or (lmin >= -tol and abs(t[0] - shift) <= tol)
            assert np.linalg.eigvalsh(out)[0] >= shift - 2 * tol


def _pair_reference(S_mats, Z_mats, shift, dual_shift):
    """The definition of :func:`kern.shift_pair_to_interior` in numpy (eigvalsh): per block
    the definiteness correction max(0, −λmin) and the balanced shift of its mean eigenvalue."""
    def parts(mats):
        d = np.array([max(0.0, -np.linalg.eigvalsh(M)[0]) for M in mats])
        t = np.array([np.trace(M) / M.shape[0] for M in mats]) + d
        return d, t
    ds, ts = parts(S_mats)
    dz, tz = parts(Z_mats)
    ms, mz = np.median(ts), np.median(tz)
    a = shift * np.maximum(kern.BALANCE_MIN, np.where(tz > mz, mz / tz, 1.0))
    b = dual_shift * np.maximum(kern.BALANCE_MIN, np.where(ts > ms, ms / ts, 1.0))
    return ds, a, dz, b


def _flat(mats):
    sizes = np.array([M.shape[0] for M in mats], dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
    return np.concatenate([M.ravel() for M in mats]), sizes, offs


def test_shift_pair_to_interior_against_numpy(rng):
    """The balanced warm-start shifts block by block against their numpy definition: a block
    whose partner's mean eigenvalue is k× the median is shifted by shift/k (never below
    BALANCE_MIN·shift), the others by shift; indefinite blocks also by max(0, −λmin)."""
    sizes = (1, 3, 4, 2, 5, 3)
    for trial in range(60):
        S_mats, Z_mats = [], []
        for n in sizes:
            for mats in (S_mats, Z_mats):
                A = rng.normal(size=(n, n))
                M = A @ A.T if trial % 3 else A + A.T       # definite or indefinite blocks
                mats.append(M * 10.0 ** rng.uniform(-8, 6))
        S, sz, offs = _flat(S_mats)
        Z, _, _ = _flat(Z_mats)
        shift, dual_shift = 10.0 ** rng.uniform(-5, -1, size=2)
        kern.shift_pair_to_interior(S, Z, sz, offs, shift, dual_shift)
        ds, a, dz, b = _pair_reference(S_mats, Z_mats, shift, dual_shift)
        for k, n in enumerate(sizes):
            for out, M, d, t in ((S, S_mats[k], ds[k], a[k]), (Z, Z_mats[k], dz[k], b[k])):
                blk = out[offs[k]:offs[k + 1]].reshape(n, n)
                moved = np.diag(blk - M)
                tol = 1e-9 * max(1.0, np.abs(M).max())
                assert np.allclose(blk - np.diag(np.diag(blk)), M - np.diag(np.diag(M)))
                assert np.allclose(moved, moved[0], rtol=0,
                                   atol=1e-15 * max(1.0, np.abs(M).max()))
                # a definite block the Cholesky test accepted is moved by t alone
                assert abs(moved[0] - (d + t)) <= tol or (d <= tol and abs(moved[0] - t) <= tol)
                assert np.linalg.eigvalsh(blk)[0] >= t - 2 * tol
        assert np.all(a <= shift) and np.all(b <= dual_shift)


def test_shift_pair_balances_the_gap_of_a_warm_start():
    """A block whose dual is 10⁴× the others' gets 10⁴× less slack shift, so its share of the
    start's gap ⟨S, Z⟩ is that of the others (a uniform shift gave it 10⁴× theirs)."""
    n = 4
    S_mats = [1e-9 * np.eye(n) for _ in range(5)]            # a solution: S ≈ 0, Z ≻ 0
    Z_mats = [np.eye(n) for _ in range(5)]
    Z_mats[2] = 1e4 * np.eye(n)
    shares = {}
    for name, shift in (("balanced", kern.shift_pair_to_interior), ("uniform", None)):
        S, sizes, offs = _flat(S_mats)
        Z, _, _ = _flat(Z_mats)
        if shift is None:
            kern.shift_to_interior(S, sizes, offs, 1e-3)
            kern.shift_to_interior(Z, sizes, offs, 1e-3)
        else:
            shift(S, Z, sizes, offs, 1e-3, 1e-3)
        shares[name] = np.array([S[o:o + n * n] @ Z[o:o + n * n] for o in offs[:-1]])
    assert shares["uniform"][2] > 1e3 * np.median(shares["uniform"])
    assert shares["balanced"].max() < 2.0 * np.median(shares["balanced"])


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_shift_pair_to_interior_always_ends_definite(data):
    """Any finite symmetric blocks (zero, huge, tiny, indefinite): every block of both factors
    ends positive definite to rounding, λmin ≥ the smallest shift BALANCE_MIN·shift less
    the rounding of a block of its size."""
    sizes = data.draw(st.lists(st.integers(1, 4), min_size=1, max_size=5))
    scale = st.sampled_from([0.0, 1e-300, 1e-12, 1.0, 1e8, 1e150])
    mats = []
    for n in sizes * 2:
        A = np.array(data.draw(st.lists(st.floats(-1, 1), min_size=n * n, max_size=n * n)))
        mats.append((A.reshape(n, n) + A.reshape(n, n).T) * data.draw(scale))
    S_mats, Z_mats = mats[:len(sizes)], mats[len(sizes):]
    S, sz, offs = _flat(S_mats)
    Z, _, _ = _flat(Z_mats)
    kern.shift_pair_to_interior(S, Z, sz, offs, 1e-3, 1e-3)
    for k, n in enumerate(sizes):
        for out, M in ((S, S_mats[k]), (Z, Z_mats[k])):
            blk = out[offs[k]:offs[k + 1]].reshape(n, n)
            assert np.all(np.isfinite(blk))
            rounding = 1e-12 * n * max(np.abs(M).max(), 1e-3)
            assert np.linalg.eigvalsh(blk)[0] >= 1e-3 * kern.BALANCE_MIN - rounding


# -- the low-rank formation of G_p ------------------------------------------------------------

def _star(rng, n, k=None):
    """``u e_bᵀ + e_b uᵀ`` with ``u`` of ``k`` nonzeros (the diagonal among them or not)."""
    b = int(rng.integers(n))
    k = int(rng.integers(1, n + 1)) if k is None else k
    u = np.zeros(n)
    u[rng.choice(n, min(k, n), replace=False)] = rng.normal(size=min(k, n))
    return np.outer(u, np.eye(n)[b]) + np.outer(np.eye(n)[b], u)


def _lowrank_mix(rng, n, m):
    """``m`` F_p of one n×n block: rank-1 (one entry, ``f e_a e_aᵀ``), one star (rank ≤ 2),
    two stars, three stars and full-rank ones, mixed."""
    F = []
    for _ in range(m):
        kind = int(rng.integers(6))
        if kind == 0:
            a, b = rng.integers(n, size=2)
            M = np.zeros((n, n))
            M[a, b] = M[b, a] = rng.normal()
        elif kind == 1:
            a = int(rng.integers(n))
            M = np.zeros((n, n))
            M[a, a] = rng.normal()
        elif kind == 2:
            M = _star(rng, n)
        elif kind == 3:
            M = _star(rng, n) + _star(rng, n)
        elif kind == 4:
            M = _star(rng, n) + _star(rng, n) + _star(rng, n)
        else:
            M = _sym(rng, n)
        F.append(M)
    return F


def _lowrank_rebuild(pl, fv, k, u, n):
    """``Σ_t c_t sym2(x_t, y_t)`` of slot ``u`` of block ``k`` from the plan's factors."""
    toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i, xent_e, xent_w = pl[12:]
    X = np.zeros((xoff[k + 1] - xoff[k], n))
    for v in range(X.shape[0]):
        for e in range(xent_off[xoff[k] + v], xent_off[xoff[k] + v + 1]):
            X[v, xent_i[e]] += xent_w[e] * (fv[xent_e[e]] if xent_e[e] >= 0 else 1.0)
    M = np.zeros((n, n))
    for t in range(toff[u], toff[u + 1]):
        c = tcoef[t] * (fv[tent[t]] if tent[t] >= 0 else 1.0)
        M += 0.5 * c * (np.outer(X[tx[t]], X[ty[t]]) + np.outer(X[ty[t]], X[tx[t]]))
    return M


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1))
def test_lowrank_factors_rebuild_the_data_exactly(seed):
    """Every slot with factors is Σ_t c_t sym2(x_t, y_t) = F_p to rounding, with at most
    LOWRANK_TERMS stars of which one has several entries; a single star of several entries
    always gets factors (rank ≤ 2), an F_p of single entries or of three disjoint stars never."""
    rng = np.random.default_rng(seed)
    J = int(rng.integers(1, 5))
    sizes = rng.integers(1, 13, J).astype(np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
    P = int(rng.integers(1, 10))
    Fp = np.zeros((P, offs[-1]))
    for k, n in enumerate(sizes):
        for p, M in enumerate(_lowrank_mix(rng, int(n), P)):
            Fp[p, offs[k]:offs[k + 1]] = M.ravel()
    pl = kern.plan(Fp, sizes, offs)
    vidx, voff, eoff, ea, eb, eflat, eflat2 = pl[:7]
    toff = pl[12]
    fv, _ = _values(Fp, vidx, eoff, ea, eb, eflat, eflat2)
    for k, n in enumerate(sizes):
        for u in range(voff[k], voff[k + 1]):
            F = Fp[vidx[u], offs[k]:offs[k + 1]].reshape(n, n)
            nt = toff[u + 1] - toff[u]
            assert 0 <= nt <= kern.LOWRANK_TERMS
            if nt:
                np.testing.assert_allclose(_lowrank_rebuild(pl, fv, k, u, n), F, rtol=0,
                                           atol=1e-15 * np.abs(F).max())
            pat = (F != 0)
            rows = [b for b in range(n) if pat[b].any()]
            star = any(not np.delete(np.delete(pat, b, 0), b, 1).any() for b in rows)
            if star and np.count_nonzero(np.triu(pat)) > 1:
                assert nt == 1
            if np.count_nonzero(np.triu(pat)) == 1:
                assert nt == 0


def test_lowrank_factors_of_a_star_and_of_three_stars():
    """The piecewise MPC's pattern u = [e_a; A e_a], v = e_b: one term, one vector of the
    star's entries and the unit centre; three stars on disjoint rows keep the entries."""
    n = 11
    F = np.zeros((2, n, n))
    u = np.zeros(n)
    u[[0, 4, 5, 6, 10]] = [1.0, 0.3, -0.2, 0.7, 2.0]
    F[0] = np.outer(u, np.eye(n)[2]) + np.outer(np.eye(n)[2], u)
    for a, b in ((0, 1), (3, 4), (6, 7)):
        F[1, a, b] = F[1, b, a] = 1.0
    sizes = np.array([n], dtype=np.int64)
    offs = np.array([0, n * n], dtype=np.int64)
    pl = kern.plan(F.reshape(2, -1), sizes, offs)
    toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i = pl[12:20]
    assert list(toff) == [0, 1, 1]
    assert tcoef[0] == 2.0 and tent[0] < 0
    assert sorted(xent_i[xent_off[tx[0]]:xent_off[tx[0] + 1]]) == [0, 4, 5, 6, 10]
    assert list(xent_i[xent_off[ty[0]]:xent_off[ty[0] + 1]]) == [2]
    assert xoff[1] == 2


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(1, 12), m=st.integers(1, 13))
def test_schur_lowrank_equals_the_dense_formation(seed, n, m):
    """One block of size 1..12 with m random rank-1/2, two-star and full-rank F_p: H, the
    packed G (through the adjoint and the operator) equal the dense formation R⁻¹F_pR⁻ᵀ
    (relative 1e-12), and H equals _schur_gram's (the entry-wise formation) as well."""
    rng = np.random.default_rng(seed)
    F = _lowrank_mix(rng, n, m)
    F = [M if np.any(M) else np.eye(n) for M in F]
    Fp = np.array([M.ravel() for M in F])
    sizes = np.array([n], dtype=np.int64)
    offs = np.array([0, n * n], dtype=np.int64)
    pl = kern.plan(Fp, sizes, offs)
    vidx, voff, eoff, ea, eb, eflat, eflat2, perm = pl[:8]
    toff, tcoef, tent, tx, ty, xoff, xent_off, xent_i, xent_e, xent_w = pl[12:]
    fv, _ = _values(Fp, vidx, eoff, ea, eb, eflat, eflat2)
    tcv = np.where(tent >= 0, tcoef * fv[np.maximum(tent, 0)], tcoef)
    xval = np.where(xent_e >= 0, xent_w * fv[np.maximum(xent_e, 0)], xent_w)
    Ri = rng.normal(size=(n, n)) + 3 * np.eye(n)
    G = [Ri @ M @ Ri.T for M in F]
    Href = np.array([[np.sum(a * b) for b in G] for a in G])
    npk = n * (n + 1) // 2
    Gb, w = np.full(m * npk, np.nan), [np.empty(n * n) for _ in range(3)]
    Hd = np.zeros((m, m))
    kern._schur_lowrank(Ri, Ri.T.copy(), 0, m, eoff, ea, eb, fv, vidx, perm, Hd, Gb, *w, toff,
                        tcv, tx, ty, xoff[0], xoff[1], xent_off, xent_i, xval,
                        np.empty(max(1, xoff[1] - xoff[0]) * n))
    assert not np.any(np.triu(Hd, 1))
    Hfull = np.array([[Hd[max(perm[p], perm[q]), min(perm[p], perm[q])] for q in range(m)]
                      for p in range(m)])
    np.testing.assert_allclose(Hfull, Href, rtol=0, atol=1e-12 * np.abs(Href).max())
    Hd2 = np.zeros((m, m))
    kern._schur_gram(Ri, Ri.T.copy(), 0, m, eoff, ea, eb, fv, vidx, perm, Hd2,
                     np.empty(m * npk), *w)
    np.testing.assert_allclose(Hd, Hd2, rtol=0, atol=1e-12 * np.abs(Href).max())
    gofs = np.array([0, m * npk], dtype=np.int64)
    _assert_adjoint_and_operator(rng, n, m, sizes, offs, voff, vidx, Gb, gofs, G, w[0])


@pytest.mark.parametrize("r0, r1, vmax", [(0, 7, 7), (0, 7, 3), (2, 7, 4), (3, 6, 6),
                                          (1, 5, 2), (0, 8, 5)])
def test_gram_lower_row_and_column_ranges(r0, r1, vmax):
    """_gram_lower adds exactly the pairs p ∈ [r0, r1), q ≤ p, q < vmax (odd and even
    limits, tiles that cross them)."""
    rng = np.random.default_rng(r0 + 10 * r1 + 100 * vmax)
    m, npk = 8, 6
    Gb = rng.normal(size=m * npk)
    Gm = Gb.reshape(m, npk)
    vidx = np.arange(m, dtype=np.int64)
    perm = np.arange(m, dtype=np.int64)
    Hd = np.zeros((m, m))
    kern._gram_lower(Gb, 0, m, npk, vidx, perm, Hd, r0, r1, vmax)
    want = np.zeros((m, m))
    for p in range(r0, r1):
        for q in range(min(p + 1, vmax)):
            want[p, q] = Gm[p] @ Gm[q]
    np.testing.assert_allclose(Hd, want, rtol=1e-14, atol=1e-14)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_fp_stats_against_numpy(data):
    """kern.fp_stats against its numpy definition (reduceat and nonzero) on random sparse
    coefficient arrays, NaN and ±inf entries included (a NaN block's amax is NaN)."""
    sizes = np.array(data.draw(st.lists(st.integers(1, 4), min_size=1, max_size=5)),
                     dtype=np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes ** 2)]).astype(np.int64)
    P = data.draw(st.integers(1, 6))
    vals = st.one_of(st.just(0.0), st.just(0.0), st.floats(-1e3, 1e3),
                     st.sampled_from([np.nan, np.inf, -np.inf, 1e-300, -5e-324]))
    Fp = np.array(data.draw(st.lists(vals, min_size=P * int(offs[-1]),
                                     max_size=P * int(offs[-1])))).reshape(P, -1)
    amax, sq, rows, cols, v = kern.fp_stats(Fp, sizes, offs)
    with np.errstate(invalid="ignore", over="ignore"):
        ref_amax = np.maximum.reduceat(np.abs(Fp), offs[:-1], axis=1).max(axis=0)
        ref_sq = np.add.reduceat(Fp * Fp, offs[:-1], axis=1)
    np.testing.assert_array_equal(amax, ref_amax)
    np.testing.assert_allclose(sq, ref_sq, rtol=1e-13, equal_nan=True)
    r, c = np.nonzero(Fp)
    np.testing.assert_array_equal(rows, r)
    np.testing.assert_array_equal(cols, c)
    np.testing.assert_array_equal(v, Fp[r, c])


def test_plan_is_reused_for_the_same_pattern_only(rng):
    """A new Fp array with the pattern of an earlier one reuses its plan (the same structure
    object; it depends on the pattern only) with statistics of its own values; a different
    pattern gets its own plan; either solves to the optimum of a fresh plan bit for bit."""
    sizes = (3, 2, 4)
    F0 = [np.eye(n) for n in sizes]
    Fp = [np.stack([_sym(rng, n) * (rng.random((n, n)) < 0.6) for _ in range(4)])
          for n in sizes]
    Fp = [0.5 * (A + A.transpose(0, 2, 1)) for A in Fp]
    b1 = ipm.pack_blocks(F0, Fp)
    b2 = ipm.pack_blocks(F0, [2.0 * A for A in Fp])             # same pattern, new values
    other = [A.copy() for A in Fp]
    other[0][0] = 0.0                                            # another pattern
    b3 = ipm.pack_blocks(F0, other)
    p1, p2, p3 = ipm._cached(b1), ipm._cached(b2), ipm._cached(b3)
    assert p2[0] is p1[0] and p3[0] is not p1[0]
    np.testing.assert_array_equal(p2[1][1], 4.0 * p1[1][1])     # sq of 2·Fp
    c = rng.normal(size=4)
    ipm._PATTERNS.clear()
    fresh = ipm.pack_blocks(F0, [2.0 * A for A in Fp])
    assert ipm._cached(fresh)[0] is not p1[0]
    a, b = ipm.solve_lmi(c, b2), ipm.solve_lmi(c, fresh)
    assert a.status == b.status and a.iterations == b.iterations
    np.testing.assert_array_equal(a.z, b.z)


def test_unit_definite_is_the_definiteness_of_the_scaled_step(rng):
    """``I + α Λ^{-1/2} D Λ^{-1/2} ≻ 0`` decided by diagonal dominance or the factorization:
    the answer of eigvalsh on dominant, non-dominant definite and indefinite blocks, and
    False on NaN."""
    seen = {"dominant": 0, "factorized": 0, "indefinite": 0}
    for _ in range(600):
        n = int(rng.integers(1, 15))
        lam = rng.uniform(0.01, 3.0, n)
        D = _sym(rng, n) * 10.0 ** rng.uniform(-3, 1)
        cur = float(rng.uniform(0.05, 1.0 / 0.99))
        isq = 1.0 / np.sqrt(lam)
        M = np.eye(n) + cur * D * np.outer(isq, isq)
        lmin = np.linalg.eigvalsh(M)[0]
        if abs(lmin) < 1e-9:
            continue
        off = np.abs(M).sum(axis=1) - np.abs(np.diag(M))
        seen["dominant" if np.all(np.diag(M) > off) else
             "factorized" if lmin > 0 else "indefinite"] += 1
        # D as a block of a flat vector at an offset, isq likewise
        Df = np.concatenate([rng.normal(size=5), D.ravel()])
        isqf = np.concatenate([rng.normal(size=3), isq])
        got = kern._unit_definite(isqf, 3, Df, 5, n, cur, np.empty(n * n))
        assert got == (lmin > 0)
    assert min(seen.values()) >= 20, seen
    D = np.eye(3)
    D[1, 0] = D[0, 1] = np.nan
    assert not kern._unit_definite(np.ones(3), 0, D.ravel(), 0, 3, 0.5, np.empty(9))
