"""Benchmark: piecewise-polytopic MPC step on the vehicle case (docs/benchmarks.md).

``piecewise_mpc_vehicle_step``: one on-line step of :class:`PiecewiseMPC` (13 pairs, 26 vertex
LMIs of (3.31c), 13 of (3.42)) with the SDP built once (cvxpy Parameters, no
re-canonicalization), against the baseline of rebuilding the problem for every step (new
controller object + canonicalization + solve). The solver's own time is reported too. The
thesis gives no time for this algorithm.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..bench import register

#: States and velocities visited by a tracking run (heading error up to 180°).
_STATES = (np.array([-np.pi, 0.0, 0.0]), np.array([-1.5, 0.02, 0.3]),
           np.array([-0.3, 0.01, 0.2]), np.array([-0.05, 0.0, 0.02]))
_V = (8.0, 9.0, 12.0, 15.0)


@register("piecewise_mpc_vehicle_step")
def bench_piecewise_vehicle(quick: bool = False) -> dict:
    """Built-once step time vs rebuilt-each-step, vehicle case (K = 5, |S| = 13)."""
    from ..cases.vehicle_yaw import make_controller

    reps = 1 if quick else 3
    mpc = make_controller()
    mpc.step(_STATES[0], _V[0])  # compile once (first solve canonicalizes)
    ours, solver = [], []
    for _ in range(reps):
        mpc.reset()  # the velocity sequence restarts: 15 → 8 m/s is not a transition of S
        for x, v in zip(_STATES, _V, strict=True):
            t0 = time.perf_counter()
            mpc.step(x, v)
            ours.append(time.perf_counter() - t0)
            solver.append(mpc.history[-1]["solve_time"])
    base = []
    for x, v in list(zip(_STATES, _V, strict=True))[: (2 if quick else 4)]:
        t0 = time.perf_counter()
        ctrl = make_controller()
        ctrl.step(x, v)
        base.append(time.perf_counter() - t0)
    med, bmed = statistics.median(ours), statistics.median(base)
    smed = float(np.nanmedian(solver))
    return dict(name="piecewise_mpc_vehicle_step", median_s=med, baseline_median_s=bmed,
                ratio=bmed / med, solver_median_s=smed, wall_over_solver=med / smed,
                target="reported (no thesis time); baseline = rebuild each step",
                note="(3.31)+(3.42), K=5, |S|=13, Clarabel; wall includes the certificate")
