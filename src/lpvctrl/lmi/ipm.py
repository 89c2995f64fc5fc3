"""A dense primal–dual interior-point method for small block-diagonal LMI problems.

The on-line SDPs of Chapter 3 — (3.10), (3.11), (3.19) — have few decision variables (22 for
the NPP embedding: ``Q``, ``Y``, ``γ``, ``X``) and a handful of small LMI blocks. A general
conic solver spends most of its time there on sparse-KKT machinery; with few variables the
**Schur-complement** (normal-equation) form of the Newton system is a dense ``P × P``
positive definite matrix and every block operation vectorizes over blocks of equal size.

Problem (primal) and its dual::

    min  cᵀz   s.t.  F_j(z) = F_j0 + Σ_p z_p F_jp ⪰ 0,   j = 1, …, J
    max −Σ_j ⟨F_j0, Z_j⟩   s.t.  Σ_j ⟨F_jp, Z_j⟩ = c_p,   Z_j ⪰ 0

with slack ``S_j`` (``S_j = F_j(z)`` at a primal-feasible point) and gap ``Σ_j ⟨S_j, Z_j⟩``.

Method: infeasible-start path following with the Nesterov–Todd scaling ``W = RRᵀ``,
``Rᵀ Z R = R⁻¹ S R⁻ᵀ = Λ`` diagonal, Mehrotra's predictor–corrector, separate primal and dual
step lengths; the Newton system reduces to ``H Δz = r`` with ``H_pq = Σ_j ⟨G_jp, G_jq⟩``,
``G_jp = R_j⁻¹ F_jp R_j⁻ᵀ``. Blocks are equilibrated (each scaled to unit size), variables
scaled to unit column norm, and blocks padded with an identity to at most two sizes so that
each iteration is a few batched array operations. Step-length fraction and centering exponent
follow SDPT3's rules (Toh, Todd, Tütüncü).

This is a fast first attempt, not an arbiter: it reports ``optimal`` only when residuals and
gap meet the tolerances, ``optimal_inaccurate`` (cvxpy's word) when they meet 1000× looser
ones, and has no infeasibility certificate (a problem without a solution ends as
``max_iter``, ``stalled``, ``numerical`` or ``diverged``). Its callers certify every solution
on the original data and fall back to a general conic solver otherwise.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ._kernels import cholesky_solve, max_step, nt_scaling

#: Statuses whose point is worth certifying.
USABLE = ("optimal", "optimal_inaccurate")
#: |objective| or gap beyond this (equilibrated scale): the iterates diverge.
DIVERGED = 1e12


@dataclass
class BlockGroup:
    """LMI blocks of one size ``n``: ``F0`` (K, n, n), ``Fp`` (K, P, n, n)."""

    F0: np.ndarray
    Fp: np.ndarray

    @property
    def n(self) -> int:
        return self.F0.shape[-1]


@dataclass
class IPMResult:
    """Outcome of :func:`solve_lmi`.

    Attributes
    ----------
    z : (P,) array
        Last primal iterate (the solution when ``status`` is in :data:`USABLE`).
    status : {"optimal", "optimal_inaccurate", "max_iter", "stalled", "numerical", "diverged"}
    iterations : int
    pobj, dobj, gap : float
        Primal and dual objectives and duality gap (original objective scale).
    pres, dres : float
        Relative primal and dual residuals (equilibrated problem).
    solve_time : float
        Wall time, seconds.
    history : list of tuples
        Per iteration ``(pobj, dobj, gap, pres, dres, α_p, α_d, σ)`` (equilibrated scale; the
        step lengths and σ are missing on the last row): the diagnostics of a slow solve.
    """

    z: np.ndarray
    status: str
    iterations: int
    pobj: float = np.nan
    dobj: float = np.nan
    gap: float = np.nan
    pres: float = np.nan
    dres: float = np.nan
    solve_time: float = 0.0
    history: list = field(default_factory=list, repr=False)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def pack_blocks(F0_list, Fp_list) -> BlockGroup:
    """Blocks packed into one group of equal-size blocks.

    Every block is placed on the diagonal of a bin of the largest block size (first fit,
    largest first): a block-diagonal matrix is ⪰ 0 exactly when each diagonal block is, and
    the interior-point iterates stay block-diagonal, so packing leaves the problem unchanged.
    Unused diagonal entries get the constraint ``1 ≥ 0`` (identity in ``F0``, zero in ``Fp``),
    strictly satisfied. One group means one batched array operation per step of the method.
    """
    sizes = [F.shape[0] for F in F0_list]
    n = max(sizes)
    P = Fp_list[0].shape[0]
    bins: list[list[int]] = []
    free: list[int] = []
    for j in sorted(range(len(sizes)), key=lambda j: -sizes[j]):
        for b, room in enumerate(free):
            if sizes[j] <= room:
                bins[b].append(j)
                free[b] -= sizes[j]
                break
        else:
            bins.append([j])
            free.append(n - sizes[j])
    F0 = np.zeros((len(bins), n, n))
    Fp = np.zeros((len(bins), P, n, n))
    for b, members in enumerate(bins):
        o = 0
        for j in members:
            m = sizes[j]
            F0[b, o:o + m, o:o + m] = F0_list[j]
            Fp[b, :, o:o + m, o:o + m] = Fp_list[j]
            o += m
        F0[b, range(o, n), range(o, n)] = 1.0
    return BlockGroup(F0, Fp)


def _equilibrate(c, groups):
    """Unit-size blocks (positive factors) and unit-norm variable columns."""
    out, scales = [], []
    for g in groups:
        s = np.maximum(np.abs(g.F0).max(axis=(1, 2)), np.abs(g.Fp).max(axis=(1, 2, 3)))
        s = 1.0 / np.where(s > 0, s, 1.0)
        scales.append(s)
        out.append(BlockGroup(g.F0 * s[:, None, None], g.Fp * s[:, None, None, None]))
    col = np.sqrt(sum(np.einsum("kpij,kpij->p", g.Fp, g.Fp) for g in out))
    dz = 1.0 / np.where(col > 0, col, 1.0)
    out = [BlockGroup(g.F0, g.Fp * dz[None, :, None, None]) for g in out]
    c = c * dz
    cs = 1.0 / max(float(np.abs(c).max()), 1e-300)
    return c * cs, out, dz, cs, scales


def _congruence_all(Ri: np.ndarray, Fcat: np.ndarray, P: int) -> np.ndarray:
    """``G_p = R⁻¹ F_p R⁻ᵀ`` for every variable, as rows of a (P, K·n·n) array.

    Two batched matrix products per block: ``A = R⁻¹ [F_1 | … | F_P]``, whose rows regrouped
    as a (n·P, n) matrix are the rows of every ``R⁻¹F_p``, and ``A R⁻ᵀ``.
    """
    K, n = Ri.shape[0], Ri.shape[1]
    A = (Ri @ Fcat).reshape(K, n * P, n)
    G = (A @ np.ascontiguousarray(np.swapaxes(Ri, 1, 2))).reshape(K, n, P, n)
    return np.ascontiguousarray(G.transpose(2, 0, 1, 3)).reshape(P, -1)


def _max_steps(lam: np.ndarray, dS: np.ndarray, dZ: np.ndarray,
               unit: float = 1.0) -> tuple[float, float]:
    """Largest α_p, α_d ≤ ``unit`` with Λ + α ΔS̃ ⪰ 0 and Λ + α ΔZ̃ ⪰ 0 (compiled kernel)."""
    return max_step(lam, dS, unit), max_step(lam, dZ, unit)


def solve_lmi(c, group: BlockGroup, *, tol_gap_abs: float = 1e-9,
              tol_gap_rel: float = 1e-8, tol_feas: float = 1e-9,
              max_iter: int = 60, z0=None, shift: float = 0.03) -> IPMResult:
    """Minimize ``cᵀz`` subject to ``F_k(z) ⪰ 0`` for every block ``k`` of the group.

    Parameters
    ----------
    c : (P,) array
    group : BlockGroup
        ``Fp`` symmetric in its last two axes (:func:`pack_blocks` packs blocks of any sizes).
    tol_gap_abs, tol_gap_rel, tol_feas : float
        ``optimal`` when the relative residuals are ≤ ``tol_feas`` and the gap is
        ≤ ``tol_gap_abs`` or ≤ ``tol_gap_rel · max(1, |cᵀz|)`` (equilibrated scale).
    max_iter : int
    z0 : (P,) array, optional
        Initial primal point (default 0). In a receding-horizon loop the previous solution's
        objective variable is a good one (γ changes slowly); the slack starts at ``F(z0)``
        shifted to ``λmin ≥ shift`` (in equilibrated units), the dual at ``ξI``.
    shift : float

    Returns
    -------
    IPMResult
    """
    t0 = time.perf_counter()
    c, (g,), dz_scale, c_scale, _ = _equilibrate(np.asarray(c, dtype=float), [group])
    P = c.size
    K, n = g.F0.shape[0], g.n
    N = K * n
    I = np.eye(n)
    F0n = 1.0 + float(np.abs(g.F0).max())
    cn = 1.0 + float(np.abs(c).max())
    FpF = np.ascontiguousarray(np.swapaxes(g.Fp, 0, 1)).reshape(P, -1)   # rows vec(F_p)
    Fcat = np.ascontiguousarray(g.Fp.transpose(0, 2, 1, 3)).reshape(K, n, -1)
    F0f = g.F0.reshape(-1)
    # SDPT3-style start: z = 0, S = Z = ξI (or S from z0)
    xi = max(10.0, np.sqrt(n))
    z = np.zeros(P)
    S = xi * np.broadcast_to(I, g.F0.shape).copy()
    Z = S.copy()
    if z0 is not None:
        z = np.asarray(z0, dtype=float) / dz_scale
        S = g.F0 + (z @ FpF).reshape(S.shape)
        lmin = np.linalg.eigvalsh(S)[:, 0]
        S = S + (np.maximum(0.0, -lmin) + shift)[:, None, None] * I
    status, hist, res, n_iter, best = "max_iter", [], None, 0, None
    for it in range(1, max_iter + 1):
        n_iter = it
        R, Ri, lam, ok = nt_scaling(S, Z)
        if not ok:
            status = "numerical"
            break
        rp = S - g.F0 - (z @ FpF).reshape(S.shape)
        rd = c - FpF @ Z.reshape(-1)
        gap = float((lam * lam).sum())
        pobj = float(c @ z)
        dobj = -float(F0f @ Z.reshape(-1))
        pres = float(np.abs(rp).max()) / F0n
        dres = float(np.abs(rd).max()) / cn
        res = (pobj, dobj, gap, pres, dres)
        hist.append(res)
        if not np.isfinite(gap + pobj + dobj) or max(abs(pobj), abs(dobj), gap) > DIVERGED:
            status = "diverged"   # an infeasible or unbounded problem (no certificate)
            break
        gtol = max(tol_gap_abs, tol_gap_rel * max(1.0, abs(pobj)))
        if pres <= tol_feas and dres <= tol_feas and gap <= gtol:
            status = "optimal"
            break
        if pres <= 1e3 * tol_feas and dres <= 1e3 * tol_feas and gap <= 1e3 * gtol:
            best = (z.copy(), res)
        mu = gap / N
        RiT = np.swapaxes(Ri, 1, 2)
        Gf = _congruence_all(Ri, Fcat, P)            # rows vec(G_p), G_p = R⁻¹F_pR⁻ᵀ
        H = Gf @ Gf.T
        try:
            cf = np.linalg.cholesky(H + 1e-14 * np.trace(H) / P * np.eye(P))
        except np.linalg.LinAlgError:
            status = "numerical"
            break
        rps = Ri @ rp @ RiT
        Lam = lam[:, :, None] * I
        lsum = lam[:, :, None] + lam[:, None, :]

        def direction(T, Gf=Gf, rps=rps, cf=cf, rd=rd):
            # ΔS + WΔZW = R T Rᵀ with the residual equations; scaled:
            # ΔZ̃ = Ṽ − Σ Δz_p G_p with Ṽ = T + R⁻¹ rp R⁻ᵀ, and ΔS̃ = T − ΔZ̃
            V = T + rps
            dz = cholesky_solve(cf, Gf @ V.reshape(-1) - rd)
            dZ = V - (dz @ Gf).reshape(V.shape)
            # one step of iterative refinement on the dual equation Σ⟨G_p, ΔZ̃⟩ = rd: H is
            # ill-conditioned near the solution, and its error would grow the dual residual
            e = rd - Gf @ dZ.reshape(-1)
            dz2 = cholesky_solve(cf, -e)
            dz = dz + dz2
            dZ = dZ - (dz2 @ Gf).reshape(V.shape)
            return dz, T - dZ, dZ

        # predictor (affine scaling): T = −Λ
        _, dS_a, dZ_a = direction(-Lam)
        ap, ad = _max_steps(lam, dS_a, dZ_a)
        ap, ad = min(1.0, ap), min(1.0, ad)
        gap_aff = float(np.einsum("kij,kij->", Lam + ap * dS_a, Lam + ad * dZ_a))
        expon = max(1.0, 3.0 * min(ap, ad) ** 2)
        sigma = float(np.clip(gap_aff / gap, 0.0, 1.0)) ** expon
        # corrector: Λ∘(ΔS̃+ΔZ̃) = σμI − Λ² − ΔS̃a∘ΔZ̃a, solved entrywise for T
        D = sigma * mu * I - Lam * lam[:, :, None] - _sym(dS_a @ dZ_a)
        dz, dS, dZ = direction(2.0 * D / lsum)
        # a unit test step of 1/0.99: when it is inside the cone both steps are 1 below
        ap, ad = _max_steps(lam, dS, dZ, unit=1.0 / 0.99)
        frac = 0.9 + 0.09 * min(ap, ad, 1.0)
        ap, ad = min(1.0, frac * ap), min(1.0, frac * ad)
        hist[-1] = res + (ap, ad, sigma)
        if ap < 1e-10 and ad < 1e-10:
            status = "stalled"
            break
        z = z + ap * dz
        # add the corrections to S and Z instead of rebuilding them from Λ: R is
        # ill-conditioned near the solution and R Λ Rᵀ would carry its rounding into the
        # residuals
        S = _sym(S + ap * (R @ dS @ np.swapaxes(R, 1, 2)))
        Z = _sym(Z + ad * (RiT @ dZ @ Ri))
    if status != "optimal" and best is not None:
        z, res = best
        status = "optimal_inaccurate"
    out = IPMResult(z * dz_scale, status, n_iter, solve_time=time.perf_counter() - t0,
                    history=hist)
    if res is not None:
        out.pobj, out.dobj, out.gap, out.pres, out.dres = res
        out.pobj, out.dobj, out.gap = (v / c_scale for v in (out.pobj, out.dobj, out.gap))
    return out


__all__ = ["USABLE", "BlockGroup", "IPMResult", "pack_blocks", "solve_lmi"]
