"""Benchmark of Algorithm 1 on the 16-D extended system of the unstable example (SPEC §6).

Ours (:func:`lpvctrl.sets.max_d_invariant_set`: warm-started HiGHS model, only new rows
re-checked, redundancy removal of new rows) against the naive prototype of SPEC §2.3
(:func:`naive_max_d_invariant_set`: ``scipy.optimize.linprog`` per LP, every row re-checked every
pass, one final reduction), same machine, same run.

The extended system (4.7)–(4.8) and its constraints (4.17) are built by a small private helper,
:func:`_extended_system`, only for this benchmark and the tests: state ``x̂ = [x̂_1; …; x̂_m]``,
vertex matrices ``blkdiag(A_i + B2_i K_j)``, disturbance ``B1_i / m`` into every block,
constraints ``Σ x̂_j ∈ X``, ``Σ K_j x̂_j ∈ U``, ``x̂_j ∈ λX``, ``K_j x̂_j ∈ λU``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.linalg import block_diag
from scipy.optimize import linprog

from ..bench import register
from ..systems import PolytopicSystem
from .polytope import Polytope, _dedupe, _normalize


def _extended_system(sys: PolytopicSystem, gains, X, U, lam: float):
    """Extended autonomous system Σ and its constraint polytope X̂ (4.7), (4.17)."""
    gains = [np.atleast_2d(np.asarray(K, dtype=float)) for K in gains]
    m = len(gains)
    nx = sys.nx
    A = [block_diag(*[Ai + B2i @ K for K in gains]) for Ai, B2i in zip(sys.A, sys.B2, strict=True)]
    B1 = [np.vstack([B1i / m] * m) for B1i in sys.B1]
    ext = PolytopicSystem(A=A, B1=B1, dt=sys.dt)
    Xp = Polytope.coerce(X, nx, "X")
    Up = Polytope.coerce(U, sys.nu, "U")
    Pi_x = np.hstack([np.eye(nx)] * m)
    Pi_u = np.hstack(gains)
    rows = [Xp.A @ Pi_x, Up.A @ Pi_u]
    rhs = [Xp.b, Up.b]
    for j, K in enumerate(gains):
        E = np.zeros((nx, m * nx))
        E[:, j * nx:(j + 1) * nx] = np.eye(nx)
        rows += [Xp.A @ E, Up.A @ K @ E]
        rhs += [lam * Xp.b, lam * Up.b]
    return ext, Polytope(np.vstack(rows), np.concatenate(rhs)), Pi_x


def _lp_max(c, A, b):
    r = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * len(c), method="highs")
    if r.status != 0:
        raise RuntimeError(f"linprog: {r.message}")
    return -r.fun


def naive_max_d_invariant_set(Acl, B1, w_bound, H, h, eps=1e-9, max_iter=500):
    """Naive prototype of SPEC §2.3: scipy ``linprog`` per LP, every row re-checked each pass.

    ``w_bound`` is the symmetric box bound of w. Returns ``(A, b, passes, n_lps)`` after a final
    redundancy removal (one linprog per row).
    """
    H, h = _normalize(np.asarray(H, float), np.asarray(h, float))
    H, h = _dedupe(H, h)
    n_lps = 0
    t = 0
    while t < max_iter:
        t += 1
        cmax = -np.inf
        newA, newb = [], []
        for j in range(H.shape[0]):
            for Ai, Bi in zip(Acl, B1, strict=True):
                g = H[j] @ Ai
                s = float(np.abs(H[j] @ Bi) @ w_bound)
                c = _lp_max(g, H, h) + s - h[j]
                n_lps += 1
                cmax = max(cmax, c)
                if c > eps:
                    newA.append(g)
                    newb.append(h[j] - s)
        if cmax <= eps:
            break
        A2, b2 = _normalize(np.array(newA), np.array(newb))
        H, h = _dedupe(np.vstack([H, A2]), np.concatenate([h, b2]))
    keep = np.ones(H.shape[0], dtype=bool)
    for j in range(H.shape[0]):
        others = keep.copy()
        others[j] = False
        hb = h.copy()
        v = _lp_max(H[j], np.vstack([H[others], H[j]]), np.append(h[others], h[j] + 1.0))
        n_lps += 1
        if v <= hb[j] + 1e-9:
            keep[j] = False
    return H[keep], h[keep], t, n_lps


def unstable_extended_case(lam: float = 15.0, n_good: int = 7):
    """(system Σ, X̂, W, Π_x) of the unstable example with ``n_good × Ka + Kb`` (SPEC §3.2)."""
    from ..cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
    from ..lmi import hinf_state_feedback

    sys = unstable_system()
    Ka = hinf_state_feedback(sys).K
    Kb = hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X, U=UNSTABLE_U).K
    ext, Xh, Pi = _extended_system(sys, [Ka] * n_good + [Kb], UNSTABLE_X, UNSTABLE_U, lam)
    return ext, Xh, UNSTABLE_W, Pi


@register("max_d_invariant_set_16d")
def bench_invariant_16d(quick: bool = False) -> dict:
    """Algorithm 1 on the 16-D extended unstable example vs the naive prototype (SPEC §6)."""
    from .invariance import max_d_invariant_set

    ext, Xh, W, _ = unstable_extended_case()
    repeat = 1 if quick else 3
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = max_d_invariant_set(ext, X=Xh, W=W, verify=False)
        times.append(time.perf_counter() - t0)
    ours = float(np.median(times))
    t0 = time.perf_counter()
    Hn, hn, passes, n_naive = naive_max_d_invariant_set(list(ext.A), list(ext.B1), np.asarray(W),
                                                        Xh.A, Xh.b)
    base = time.perf_counter() - t0
    naive_set = Polytope(Hn, hn)
    same = bool(naive_set.equals(res.set, tol=1e-6))
    return dict(name="max_d_invariant_set_16d", median_s=ours, baseline_median_s=base,
                ratio=base / ours, target="≥ 10×",
                note=(f"ours {res.n_lps} LPs, {res.set.n_constraints} facets, {res.iterations} "
                      f"iterations; naive {n_naive} LPs, {Hn.shape[0]} facets, {passes} passes; "
                      f"same set: {same}"),
                ours_lps=res.n_lps, naive_lps=n_naive, facets=res.set.n_constraints,
                naive_facets=int(Hn.shape[0]), iterations=res.iterations, naive_passes=passes,
                same_set=same)
