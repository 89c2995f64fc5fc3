"""Benchmarks of the robust MPC, each against a baseline measured in the same run.

* ``kothare_step_npp`` — the whole (3.10) step on the NPP embedding (4 states, 5 vertices,
  both constraint families: data update, dense IPM, certificate), median and p99 over the
  200 states of 4 receding-horizon loops on the LPV model (each a run: its first solve is
  ``reset``'s, from the off-line templates of ``RobustMPC.prepare_cold_starts``, built
  before the loops and reported), vs a fresh
  :class:`~lpvctrl.mpc.RobustMPC` on the cvxpy backend for every step (problem validated, SDP
  and cvxpy problem built and canonicalized, solved by Clarabel) on a subset of the same
  states (target ≤ 5 ms median, p99 ≤ 10 ms, ≥ 25×); the cached cvxpy problem solved by
  Clarabel and the solver's own reported time are reported beside them.
* ``multirate_amortized_npp`` — compute per sample of the (3.20) policy with M = 20, ℓ = 2
  vs the every-step policy (3.10), 200 samples of a closed loop on the LPV model (target
  ≥ 25×), and the (3.19)/(3.10) solve-time ratio (target ≤ 1.5, the thesis's 1.2 s / 0.8 s).
* ``piecewise_mpc_vehicle_step`` — the whole on-line step of :class:`~lpvctrl.mpc.PiecewiseMPC`
  with ``backend="ipm"`` (dense IPM, certificate on the original data, counted cvxpy/Clarabel
  fallback) on the vehicle case (13 pairs, 26 vertex LMIs of (3.31c), 13 of (3.42)), median
  and p99 over the solved states of 8 closed loops on the LPV model (200 states), deadline
  misses against Ts = 0.1 s; each loop's first solve starts from the case's off-line
  templates (``PiecewiseMPC.prepare_cold_starts``, built before the loops, its time reported);
  baseline: rebuilding the cvxpy problem for every step (new
  controller + canonicalization + Clarabel) on a subset of the same states; the cached cvxpy
  problem (backend ``"cvxpy"``) is reported beside it; the same loops run again with the
  IPM's opt-in parallel ranges (``lpvctrl.lmi.ipm.set_parallel(True)``,
  :data:`PARALLEL_THREADS` numba threads), reported as ``parallel_*`` and ``met_parallel``.
  The thesis gives no time for this algorithm.

Thesis reference (3.5.1, P4 2.4 GHz, MATLAB LMI Control Toolbox): (3.10) 0.7–1.02 s, mean
0.8 s; (3.19) 1.1–1.4 s, mean 1.2 s per gain computation.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from . import register
from .baselines import cvxpy_robust_mpc

#: Threads of the opt-in parallel IPM path the benchmarks measure beside the default.
PARALLEL_THREADS = 2


def _parallel(fn) -> tuple:
    """``(fn(), layer, threads)`` with the IPM's parallel ranges on (``set_parallel(True)``,
    :data:`PARALLEL_THREADS` numba threads), restored after; ``layer`` None: not available
    here (the ranges then ran as one)."""
    import numba

    from ..lmi import ipm

    n, was = numba.get_num_threads(), ipm.set_parallel(True)
    numba.set_num_threads(min(PARALLEL_THREADS, numba.config.NUMBA_NUM_THREADS))
    try:
        layer, threads = ipm.parallel_layer(), numba.get_num_threads()
        return fn(), layer, threads
    finally:
        numba.set_num_threads(n)
        ipm.set_parallel(was)


def _npp():
    from ..cases import npp
    from ..cases.npp_model import npp_polytope

    return npp, npp_polytope()


#: Closed loops of the Kothare benchmark: factors on the NPP initial state x(0) of (3.53)
#: (the transient and mirror images of it; all inside the region the (3.10) SDP is feasible).
_KOTHARE_RUNS = (1.0, 0.6, -0.8, 0.3)


def _kothare_closed_loops(mpc, sys, x0, n_steps):
    """(3.10) receding-horizon loops on the LPV model with a random vertex combination per
    step: per solved state ``(x, wall time of the whole step, solver time, iterations)``."""
    rng = np.random.default_rng(0)
    out = []
    for f in _KOTHARE_RUNS:
        x = f * np.asarray(x0, dtype=float)
        for k in range(n_steps):
            t0 = time.perf_counter()
            # each loop is a run: its first solve is reset's (no warm start from the previous
            # loop; the off-line templates of prepare_cold_starts)
            sol = mpc.reset(x) if k == 0 else mpc.solve(x)
            wall = time.perf_counter() - t0
            out.append((x.copy(), wall, sol.report.solve_time, sol.report.iterations or 0))
            lam = rng.dirichlet(np.ones(sys.n_vertices))
            A = np.tensordot(lam, sys.A, axes=1)
            B = np.tensordot(lam, sys.B2, axes=1)
            x = A @ x + B @ (sol.F @ x)
    return out


@register("kothare_step_npp")
def bench_kothare_step(quick: bool = False) -> dict:
    from ..mpc import RobustMPC

    npp, sys = _npp()
    n_steps = 10 if quick else 50          # 4 loops: ≥ 200 states in the full run
    mpc = RobustMPC(sys, npp.Q1, npp.R, **npp.MPC_KW)
    mpc.solve(npp.X0)                      # the first solve builds the dense data
    # off-line: the templates each loop's first solve (reset) starts from
    table = mpc.prepare_cold_starts(npp.COLD_START_SCALES)
    pts = _kothare_closed_loops(mpc, sys, npp.X0, n_steps)
    walls = np.array([p[1] for p in pts])
    solver = np.array([p[2] for p in pts])
    iters = [p[3] for p in pts]
    cached = cvxpy_robust_mpc(mpc)   # the same SDP as a cached cvxpy problem (Clarabel)
    cached.solve(pts[0][0])          # its first solve canonicalizes
    n_sub = 3 if quick else 20
    sub = np.linspace(0, len(pts) - 1, n_sub).astype(int)
    clar = []
    for i in sub:
        t0 = time.perf_counter()
        cached.solve(pts[i][0])
        clar.append(time.perf_counter() - t0)
    rebuild = []
    for i in sub[:: max(1, n_sub // 6)]:
        t0 = time.perf_counter()
        cvxpy_robust_mpc(mpc).solve(pts[i][0])   # a fresh RobustMPC, backend="cvxpy"
        rebuild.append(time.perf_counter() - t0)
    ours = float(np.median(walls))
    p99 = float(np.percentile(walls, 99))
    ratio_solver = float(np.median(walls[solver > 0] / solver[solver > 0]))
    base = statistics.median(rebuild)
    return dict(
        name="kothare_step_npp", median_s=ours, baseline_median_s=base, ratio=base / ours,
        p99_s=p99, n_states=len(pts), solver_reported_median_s=float(np.median(solver)),
        wall_over_solver_time=ratio_solver,
        cached_cvxpy_clarabel_median_s=statistics.median(clar),
        ipm_iterations_median=statistics.median(iters),
        first_solve_iterations=[iters[i] for i in range(0, len(iters), n_steps)],
        cold_start_templates=len(table), cold_start_table_s=table.build_time,
        target="≤ 5 ms median, p99 ≤ 10 ms, ≥ 25× faster than rebuild",
        met=bool(ours <= 0.005 and p99 <= 0.010 and base / ours >= 25),
        note=(f"(3.10)+(3.13)+(3.15), 5 vertices; whole step (data update, dense IPM, "
              f"certificate) over {len(pts)} states of {len(_KOTHARE_RUNS)} closed loops on "
              f"the LPV model; p99 {p99 * 1e3:.1f} ms; {statistics.median(iters):.0f} IPM "
              f"iterations (median), each loop's first solve (reset) from the off-line "
              f"templates ({len(table)} solves, {table.build_time:.1f} s before the loops): "
              f"{[iters[i] for i in range(0, len(iters), n_steps)]} iterations; "
              f"wall/solver = {ratio_solver:.2f}; cached cvxpy+Clarabel "
              f"{statistics.median(clar) * 1e3:.1f} ms on {n_sub} of the states; baseline: "
              f"cvxpy problem rebuilt and solved (Clarabel) per step on {len(rebuild)} states; "
              "thesis (3.10): 0.7–1.02 s, mean 0.8 s (P4 2.4 GHz, LMI Control Toolbox)"),
    )


@register("multirate_amortized_npp")
def bench_multirate(quick: bool = False) -> dict:
    from ..mpc.multirate import REUSED, MultirateMPC

    npp, sys = _npp()
    n_steps = 40 if quick else 200

    def closed_loop(**policy):
        ctl = MultirateMPC(sys, npp.Q1, npp.R, **policy, **npp.MPC_KW)
        x = npp.X0.copy()
        ctl.reset(x)
        t_ctl = 0.0
        for _ in range(n_steps):
            t0 = time.perf_counter()
            u = ctl.step(x)
            t_ctl += time.perf_counter() - t0
            x = sys.A[0] @ x + sys.B2[0] @ u
        ups = [e for e in ctl.events if e.kind == "update" and e.reason != REUSED]
        t319 = np.mean([e.solve_time for e in ups]) if ups else float("nan")
        return t_ctl / n_steps, t319

    every, t310 = closed_loop(M=1, ell=0)
    multi, t319 = closed_loop(M=20, ell=2, interpolate=True)
    return dict(
        name="multirate_amortized_npp", median_s=multi, baseline_median_s=every,
        ratio=every / multi,
        target="amortized per sample ≥ 25× below every-step; (3.19)/(3.10) ≤ 1.5",
        met=bool(multi <= every / 25 and t319 / t310 <= 1.5),
        solve_time_310_mean_s=t310, solve_time_319_mean_s=t319,
        note=(f"(3.20) M=20, ℓ=2 vs (3.10) every step, {n_steps} samples on the LPV model; "
              f"(3.19)/(3.10) solve-time ratio {t319 / t310:.2f} (target ≤ 1.5: thesis "
              "1.2 s / 0.8 s)"),
    )


#: Closed loops of the piecewise benchmark: initial heading errors (rad) and the phase of the
#: velocity profile of each run (:func:`lpvctrl.cases.vehicle_yaw.velocity`, 8 … 19.5 m/s).
_PW_RUNS = ((np.pi, 0.0), (-np.pi / 2, 7.5), (2.5, 15.0), (-1.5, 22.5), (1.0, 3.0),
            (-2.8, 11.0), (0.6, 18.0), (-0.4, 26.0))


def _piecewise_trajectory(mpc, quick: bool):
    """Closed loops of the vehicle controller on its LPV model (3.21a) with random admissible
    ∆(k): per solved step the state, ℓ, ρ and the whole on-line step time."""
    from ..cases import vehicle_yaw as vy

    rng = np.random.default_rng(0)
    runs = _PW_RUNS[:2] if quick else _PW_RUNS   # bench_piecewise_vehicle reports this count
    n_steps = 10 if quick else 25
    pw, unc = mpc.sys, mpc.sys.uncertainty
    out = []
    for e0, phase in runs:
        mpc.reset()
        x = np.array([e0, 0.01, 0.1])
        for k in range(n_steps):
            v = float(vy.velocity(phase + k * vy.TS))
            u = mpc.step(x, v)
            rec, h = mpc.last, mpc.history[-1]
            if rec.mode == "fresh":
                out.append(dict(x=x.copy(), ell=h["ell"], rho=v, step_time=rec.solve_time,
                                solver=h["solver"]))
            A, B = pw.evaluate([v], mpc.cell_prev)
            D = np.diag(rng.uniform(-1.0, 1.0, unc.n_p))
            x = A @ x + B @ u + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
    return out


@register("piecewise_mpc_vehicle_step")
def bench_piecewise_vehicle(quick: bool = False) -> dict:
    """Whole on-line step of :class:`~lpvctrl.mpc.PiecewiseMPC` (backend ``"ipm"``) over the
    solved states of closed loops on the vehicle's LPV model (K = 5, |S| = 13; ≥ 200 states),
    median and p99, against the per-step cvxpy rebuild and the cached cvxpy/Clarabel problem
    on a subset of the same states (same run)."""
    from ..cases.vehicle_yaw import COLD_START_SCALES, TS, make_controller

    mpc = make_controller(backend="ipm")
    # off-line, as in the case: the templates each loop's first solve starts from (quick:
    # the middle scale only, as the case's quick run)
    table = mpc.prepare_cold_starts(COLD_START_SCALES[1:2] if quick else COLD_START_SCALES)
    pts = _piecewise_trajectory(mpc, quick)
    n_fb, n_ipm = mpc.n_fallbacks, mpc.n_ipm
    # the same loops with the opt-in parallel ranges: another rounding (two ranges' sums),
    # so the states agree to the solver's tolerance, not bit for bit
    pts2, layer, threads = _parallel(lambda: _piecewise_trajectory(mpc, quick))
    t2 = np.array([p["step_time"] for p in pts2])
    # relative to the loops' largest state (near the origin a relative error is meaningless)
    dx = max((float(np.linalg.norm(a["x"] - b["x"])) for a, b in zip(pts, pts2, strict=False)),
             default=np.nan) / max(float(np.linalg.norm(p["x"])) for p in pts)
    n_runs = 2 if quick else len(_PW_RUNS)
    ipm_t = np.array([p["step_time"] for p in pts])
    # the cached cvxpy problem (backend "cvxpy") and the rebuild-each-step baseline at evenly
    # spaced states of the same trajectory (each costs seconds: a subset)
    n_cached, n_rebuild = (3, 1) if quick else (20, 4)
    ref = make_controller(backend="cvxpy")
    ref.solve(pts[0]["x"], pts[0]["ell"])        # the first solve canonicalizes
    cached, inter, gam_rel = [], [], []
    for i in np.linspace(0, len(pts) - 1, n_cached).astype(int):
        t0 = time.perf_counter()
        sol = ref.solve(pts[i]["x"], pts[i]["ell"])
        cached.append(time.perf_counter() - t0)
        # the same state by the IPM right after: the fair ratio on a machine whose load drifts
        t0 = time.perf_counter()
        ours = mpc.solve(pts[i]["x"], pts[i]["ell"])
        inter.append(time.perf_counter() - t0)
        gam_rel.append(abs(ours.gamma - sol.gamma) / abs(sol.gamma))
    rebuild = []
    for i in np.linspace(0, len(pts) - 1, n_rebuild).astype(int):
        t0 = time.perf_counter()
        make_controller(backend="cvxpy").solve(pts[i]["x"], pts[i]["ell"])
        rebuild.append(time.perf_counter() - t0)
    med = float(np.median(ipm_t))
    p99 = float(np.percentile(ipm_t, 99))
    bmed = float(np.median(rebuild))
    cmed = float(np.median(cached))
    misses = int(np.sum(ipm_t > TS))
    return dict(
        name="piecewise_mpc_vehicle_step", median_s=med, baseline_median_s=bmed,
        ratio=bmed / med, p99_s=p99, n_states=len(pts), deadline_misses=misses,
        ipm_fallbacks=n_fb, ipm_answered=n_ipm, cached_cvxpy_median_s=cmed,
        cached_cvxpy_over_ipm=cmed / med, gamma_rel_diff_max=float(max(gam_rel)),
        ipm_interleaved_median_s=float(np.median(inter)),
        cold_start_templates=len(table), cold_start_table_s=table.build_time,
        cached_cvxpy_over_ipm_interleaved=cmed / float(np.median(inter)),
        parallel_median_s=float(np.median(t2)), parallel_p99_s=float(np.percentile(t2, 99)),
        parallel_ratio=bmed / float(np.median(t2)), parallel_layer=layer,
        parallel_threads=threads, parallel_states=len(pts2), parallel_state_rel_diff_max=dx,
        parallel_deadline_misses=int(np.sum(t2 > TS)),
        met_parallel=bool(np.median(t2) <= 0.010 and np.percentile(t2, 99) <= 0.020
                          and bmed / np.median(t2) >= 40),
        target="≤ 10 ms median, p99 ≤ 20 ms, ≥ 40× faster than rebuild",
        met=bool(med <= 0.010 and p99 <= 0.020 and bmed / med >= 40),
        note=(f"(3.31)+(3.42), K=5, |S|=13, {len(pts)} solved states of {n_runs} closed loops "
              "on the LPV model; whole step (IPM + certificate + fallback); "
              f"p99 {p99 * 1e3:.0f} ms, {misses} steps > Ts = {TS} s (one range; opt-in "
              f"parallel ranges, ipm.set_parallel(True), {threads} threads, "
              f"{layer or 'unavailable'}: {np.median(t2) * 1e3:.1f} ms, p99 "
              f"{np.percentile(t2, 99) * 1e3:.0f} ms, {int(np.sum(t2 > TS))} > Ts, states within "
              f"{dx:.0e}), each loop's first solve "
              f"from the off-line templates ({len(table)} solves, {table.build_time:.1f} s "
              f"before the loops); {n_fb} cvxpy fallbacks of "
              f"{n_fb + n_ipm} solves; cached cvxpy+Clarabel {cmed * 1e3:.0f} ms "
              f"({cmed / float(np.median(inter)):.2f}× the IPM solve interleaved on the same "
              f"{n_cached} states), rebuild {n_rebuild} states; "
              f"max γ rel. diff IPM vs Clarabel {max(gam_rel):.1e}"))
