"""Benchmarks of Algorithm 1 and of the LP engine on the 16-D extended system of the unstable
example (docs/sets.md).

Ours (:func:`lpvctrl.sets.max_d_invariant_set`: warm-started HiGHS model, only new rows
re-checked, redundancy removal of new rows) against the naive prototype
(:func:`lpvctrl.bench.baselines.naive_max_d_invariant_set`: ``scipy.optimize.linprog`` per LP,
every row re-checked every pass, one final reduction), same machine, same run. The extended
system is built by :func:`lpvctrl.bench.baselines.reference_extended_system`.
"""

from __future__ import annotations

import time

import numpy as np

from ..sets import Polytope
from . import register
from .baselines import naive_max_d_invariant_set, reference_extended_system


def unstable_extended_case(lam: float = 15.0, n_good: int = 7):
    """(system Σ, X̂, W, Π_x) of the unstable example with ``n_good × Ka + Kb`` (thesis 4.7.2)."""
    from ..cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
    from ..lmi import hinf_state_feedback

    sys = unstable_system()
    Ka = hinf_state_feedback(sys).K
    Kb = hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X, U=UNSTABLE_U).K
    ext, Xh, Pi = reference_extended_system(sys, [Ka] * n_good + [Kb], UNSTABLE_X, UNSTABLE_U, lam)
    return ext, Xh, UNSTABLE_W, Pi


@register("max_d_invariant_set_16d")
def bench_invariant_16d(quick: bool = False) -> dict:
    """Algorithm 1 on the 16-D extended unstable example vs the naive prototype.

    Ours is timed as called by users (including the final exact verification); the naive
    prototype has no verification.
    """
    from ..sets import max_d_invariant_set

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
    from ..sets import linprog_max, max_d_invariant_set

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
