"""Benchmark: per-step time of the exported C Type1 law (4.20) against the Python law."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..export import export_type1
from . import median_time, register

_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "lpv_type1.h"
int main(void) {
    static double xh[LPV_TYPE1_M * LPV_TYPE1_NX], x[LPV_TYPE1_NX], d[LPV_TYPE1_NV];
    double u[LPV_TYPE1_NU], acc = 0.0, ts[15];
    struct timespec a, b;
    int rep, k, j;
    for (j = 0; j < LPV_TYPE1_M * LPV_TYPE1_NX; ++j) xh[j] = 0.01 * (j + 1);
    for (rep = 0; rep < 15; ++rep) {
        lpv_type1_init(xh);
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (k = 0; k < 100000; ++k) {
            for (j = 0; j < LPV_TYPE1_NX; ++j) x[j] = 0.001 * ((k + j) % 7);
            d[0] = (k % 11) / 10.0;
            for (j = 1; j < LPV_TYPE1_NV; ++j) d[j] = (1.0 - d[0]) / (LPV_TYPE1_NV - 1);
            lpv_type1_step(x, d, u);
            acc += u[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        ts[rep] = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    }
    for (j = 1; j < 15; ++j) /* insertion sort, then the median of 15 repetitions */
        for (k = j; k > 0 && ts[k - 1] > ts[k]; --k) {
            double t = ts[k]; ts[k] = ts[k - 1]; ts[k - 1] = t;
        }
    printf("%.9g %g\n", ts[7] / 100000.0, acc);
    return 0;
}
"""


@register("type1_step_exported_c")
def bench_type1_c(quick: bool = False) -> dict:
    gcc = shutil.which("gcc")
    if gcc is None:
        return dict(name="type1_step_exported_c", median_s=None, baseline_median_s=None,
                    ratio=None, target="≤ 1 µs", note="not measured: gcc not installed")
    from ..cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
    from ..interpolation import InterpolatingController, interpolation_design
    from ..lmi import hinf_state_feedback

    sys = unstable_system()
    Ka = hinf_state_feedback(sys).K
    Kb = hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X, U=UNSTABLE_U).K
    gains = [Ka] * 7 + [Kb]  # the 16-D extended system of the unstable example (m = 8)
    with tempfile.TemporaryDirectory() as d:
        files = export_type1(sys.A, sys.B2, gains, d)
        (Path(d) / "main.c").write_text(_DRIVER)
        exe = Path(d) / "bench"
        subprocess.run([gcc, "-std=c99", "-O2", "-o", str(exe), str(Path(d) / "main.c"),
                        str(files[1])], check=True, capture_output=True)
        c_step = float(subprocess.run([str(exe)], check=True, capture_output=True,
                                      text=True).stdout.split()[0])
    des = interpolation_design(sys, gains, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15)
    ic = InterpolatingController(design=des, mode="type1")
    x0 = np.array([0.3, -0.2])
    ic.reset(x0)
    ic.step(x0)
    delta = np.array([0.4, 0.6])
    py_step = median_time(lambda: ic.step(x0, delta), repeat=300 if quick else 3000, warmup=20)
    return dict(name="type1_step_exported_c", median_s=c_step, baseline_median_s=py_step,
                ratio=py_step / c_step, target="≤ 1 µs (C); baseline: the Python Type1 step",
                note="unstable example, m = 8 (16-D extended state), gcc -O2, median of 15 × 1e5 "
                     "steps")
