"""Benchmark of Algorithm 1 on the 16-D extended system of the unstable example (bench).

Ours (:func:`lpvctrl.sets.max_d_invariant_set`: warm-started HiGHS model, only new rows
re-checked, redundancy removal of new rows) against the naive prototype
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


def _naive_reduce(H, h):
    keep = np.ones(H.shape[0], dtype=bool)
    n = 0
    for j in range(H.shape[0]):
        others = keep.copy()
        others[j] = False
        v = _lp_max(H[j], np.vstack([H[others], H[j]]), np.append(h[others], h[j] + 1.0))
        n += 1
        if v <= h[j] + 1e-9:
            keep[j] = False
    return H[keep], h[keep], n


def naive_max_d_invariant_set(Acl, B1, w_bound, H, h, eps=1e-9, max_iter=500):
    """Naive prototype: scipy ``linprog`` per LP, every row re-checked each pass.

    Each pass checks every row of ``S_{t−1}`` at every vertex (one ``linprog`` each), appends
    the violated pre-image rows and removes redundant rows (one ``linprog`` per row).
    ``w_bound`` is the symmetric box bound of w. Returns ``(A, b, passes, n_check_lps,
    n_lps)``.
    """
    H, h = _normalize(np.asarray(H, float), np.asarray(h, float))
    H, h = _dedupe(H, h)
    H, h, n_lps = _naive_reduce(H, h)
    n_check = 0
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
                n_check += 1
                cmax = max(cmax, c)
                if c > eps:
                    newA.append(g)
                    newb.append(h[j] - s)
        if cmax <= eps:
            break
        A2, b2 = _normalize(np.array(newA), np.array(newb))
        H, h = _dedupe(np.vstack([H, A2]), np.concatenate([h, b2]))
        H, h, nr = _naive_reduce(H, h)
        n_lps += nr
    return H, h, t, n_check, n_lps + n_check


def unstable_extended_case(lam: float = 15.0, n_good: int = 7):
    """(system Σ, X̂, W, Π_x) of the unstable example with ``n_good × Ka + Kb`` (thesis 4.7.2)."""
    from ..cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
    from ..lmi import hinf_state_feedback

    sys = unstable_system()
    Ka = hinf_state_feedback(sys).K
    Kb = hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X, U=UNSTABLE_U).K
    ext, Xh, Pi = _extended_system(sys, [Ka] * n_good + [Kb], UNSTABLE_X, UNSTABLE_U, lam)
    return ext, Xh, UNSTABLE_W, Pi


@register("max_d_invariant_set_16d")
def bench_invariant_16d(quick: bool = False) -> dict:
    """Algorithm 1 on the 16-D extended unstable example vs the naive prototype.

    Ours is timed as called by users (including the final exact verification); the naive
    prototype has no verification.
    """
    from .invariance import max_d_invariant_set

    ext, Xh, W, _ = unstable_extended_case()
    repeat = 1 if quick else 5
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = max_d_invariant_set(ext, X=Xh, W=W)
        times.append(time.perf_counter() - t0)
    ours = float(np.median(times))
    t0 = time.perf_counter()
    Hn, hn, passes, n_check, n_naive = naive_max_d_invariant_set(
        list(ext.A), list(ext.B1), np.asarray(W), Xh.A, Xh.b)
    base = time.perf_counter() - t0
    same = bool(Polytope(Hn, hn).equals(res.set, tol=1e-6))
    return dict(name="max_d_invariant_set_16d", median_s=ours, baseline_median_s=base,
                ratio=base / ours, target="≥ 10×",
                note=(f"ours {res.n_lps} LPs (+{res.n_verify_lps} verification), "
                      f"{res.set.n_constraints} facets, {res.iterations} iterations, "
                      f"algorithm alone {res.wall_time:.3f} s; naive linprog {n_naive} LPs "
                      f"({n_check} checks), {Hn.shape[0]} facets, {passes - 1} iterations; "
                      f"same set: {same}"),
                ours_lps=res.n_lps, ours_verify_lps=res.n_verify_lps, naive_lps=n_naive,
                naive_check_lps=n_check, facets=res.set.n_constraints,
                naive_facets=int(Hn.shape[0]), iterations=res.iterations,
                naive_iterations=passes - 1, algorithm_s=res.wall_time, same_set=same)


@register("lp_highspy_vs_linprog")
def bench_lp_engine(quick: bool = False) -> dict:
    """One support-function LP on the 16-D, 88-facet set: warm highspy model vs linprog."""
    from .invariance import max_d_invariant_set
    from .lp import linprog_max

    ext, Xh, W, _ = unstable_extended_case()
    S = max_d_invariant_set(ext, X=Xh, W=W).set
    rng = np.random.default_rng(0)
    C = rng.normal(size=(100 if quick else 400, S.dim))
    lp = S._model()
    t0 = time.perf_counter()
    v1 = np.array([lp.value(c) for c in C])
    ours = (time.perf_counter() - t0) / len(C)
    m = len(C) // 4
    t0 = time.perf_counter()
    v2 = np.array([linprog_max(c, S.A, S.b).value for c in C[:m]])
    base = (time.perf_counter() - t0) / m
    err = float(np.max(np.abs(v1[:m] - v2)))
    return dict(name="lp_highspy_vs_linprog", median_s=ours, baseline_median_s=base,
                ratio=base / ours, target="reported (engine choice)",
                note=f"mean per LP, random costs, max |Δ value| = {err:.1e}", max_abs_diff=err)
