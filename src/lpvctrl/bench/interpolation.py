"""Benchmarks of the on-line interpolation controller (docs/benchmarks.md).

Per-step medians of Type1 / Type2 / Type3 along the documented closed-loop trajectory of each
example, against a baseline measured in the same run: the QP (4.21) written in cvxpy and
rebuilt (and solved with its default QP solver) at every step. Targets: Type1 ≤ 10 µs; Type2/3
≤ 50 µs and ≥ 50× faster than the baseline. The thesis's MATLAB times (AMD 4000+) are quoted in
the notes as reference. Each law replays its own closed loop 5 times (2 in quick mode); the
notes give the p99 of the wall time and the median CPU time (``time.process_time``) of the same
steps. The timed call is ``ic.step`` alone: the step's ``StepRecord`` (``ic.last``) is built
when read, which this loop does not do (``lpvctrl.sim.simulate`` does, every step).
"""

from __future__ import annotations

import statistics
import time

from . import register
from .baselines import cvxpy_qp_step

THESIS_TIMES = {
    "pressurizer": (1.7e-4, 1.5e-2, 1.6e-2),
    "unstable-lpv": (2.9e-4, 2.6e-3, 3.1e-3),
}

_CACHE: dict = {}


def _study(case: str, quick: bool):
    key = (case, quick)
    if key not in _CACHE:
        from ..cases import pressurizer, unstable_lpv
        from ..cases.interpolation_study import design_study, simulate_study

        mod = pressurizer if case == "pressurizer" else unstable_lpv
        from ..cases import data

        if case == "pressurizer":
            sys, X, U, W = (data.pressurizer_system(), data.PRESSURIZER_X, data.PRESSURIZER_U,
                            data.PRESSURIZER_W)
        else:
            sys, X, U, W = (data.unstable_system(), data.UNSTABLE_X, data.UNSTABLE_U,
                            data.UNSTABLE_W)
        st = design_study(sys, X, U, W, mod.X0, mod.M_CONTROLLERS, mod.LAMBDA,
                          gamma_b_max=mod.GAMMA_B_MAX, maxfev=40 if quick else 120)
        d, w = mod.signals()
        simulate_study(st, d, w)
        _CACHE[key] = st
    return _CACHE[key]


def _per_step_times(ic, xs, deltas, repeat: int) -> tuple[list[float], list[float]]:
    """Wall (perf_counter) and CPU (process_time) time of every step of ``repeat`` replays."""
    ts, cs = [], []
    wall, cpu = time.perf_counter, time.process_time
    for _ in range(repeat):
        ic.reset(xs[0])
        dprev = None
        for k in range(len(xs) - 1):
            c0 = cpu()
            t0 = wall()
            ic.step(xs[k], dprev)
            t1 = wall()
            cs.append(cpu() - c0)
            ts.append(t1 - t0)
            dprev = deltas[k]
    return ts, cs


def _p99(ts: list[float]) -> float:
    return sorted(ts)[min(len(ts) - 1, int(0.99 * len(ts)))]


def _bench_case(case: str, quick: bool) -> list[dict]:
    from ..interpolation import InterpolatingController

    st = _study(case, quick)

    def trajectory(mode):
        # each law replays its own closed loop: Type1 propagates its extended state with the
        # input it applied (4.20), so the states of another law's loop leave Ŝ (NotInSetError)
        traj = st.sims[mode]
        n = min(len(traj.x) - 1, 60 if quick else 200)
        return traj.x[:n + 1], traj.delta[:n]

    xs, _ = trajectory("type2")
    n_steps = len(xs) - 1
    nb = 5 if quick else 20
    base = []
    for k in range(nb):
        x = xs[k * max(1, n_steps // nb)]
        t0 = time.perf_counter()
        cvxpy_qp_step(st.design.top, x)
        base.append(time.perf_counter() - t0)
    base_med = statistics.median(base)
    out = []
    for mode, target_abs, th in zip(("type1", "type2", "type3"), (10e-6, 50e-6, 50e-6),
                                    THESIS_TIMES[case], strict=True):
        ic = InterpolatingController(design=st.design, mode=mode)
        ts, cs = _per_step_times(ic, *trajectory(mode), repeat=2 if quick else 5)
        med = statistics.median(ts)
        ratio = base_med / med
        ok = med <= target_abs and (mode == "type1" or ratio >= 50)
        out.append(dict(
            name=f"interpolation_{mode}_step_{case}", median_s=med, baseline_median_s=base_med,
            ratio=ratio, p99_s=_p99(ts), cpu_median_s=statistics.median(cs), cpu_p99_s=_p99(cs),
            target=f"<= {target_abs * 1e6:.0f} us" + ("" if mode == "type1" else ", >= 50x"),
            met=bool(ok),
            note=(f"m={st.m}, Shat facets={st.design.top.S_hat.n_constraints}; baseline = cvxpy "
                  f"QP (4.21) rebuilt each step; thesis (MATLAB, AMD 4000+): {th:.1e} s/step"),
            thesis_s=th))
    return out


def _summary_row(case: str, name: str, quick: bool) -> dict:
    """The Type2 row of a case as the headline, with every row kept and listed in the note."""
    rows = _bench_case(case, quick)
    r = dict(rows[1])
    r["name"] = name
    r["rows"] = rows
    r["note"] = "; ".join(f"{x['name']}: {x['median_s'] * 1e6:.1f} us ({x['ratio']:.0f}x, "
                          f"p99 {x['p99_s'] * 1e6:.0f} us, CPU {x['cpu_median_s'] * 1e6:.1f} us)"
                          for x in rows) + "; " + rows[1]["note"]
    return r


@register("interpolation_steps_unstable")
def bench_unstable(quick: bool = False) -> dict:
    """Type1/2/3 per-step medians, unstable example (16-D Σ). Returns the Type2 row + all rows."""
    return _summary_row("unstable-lpv", "interpolation_steps_unstable", quick)


@register("interpolation_steps_pressurizer")
def bench_pressurizer(quick: bool = False) -> dict:
    """Type1/2/3 per-step medians, pressurizer (12-D Σ)."""
    return _summary_row("pressurizer", "interpolation_steps_pressurizer", quick)
