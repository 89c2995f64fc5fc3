"""Benchmark: campaign speed-up from 1 to 2 local Dask workers on a CPU-bound campaign."""

from __future__ import annotations

import tempfile
import time

from . import campaign as camp
from .bench import register


@register("campaign_workers_1_vs_2")
def bench_campaign(quick: bool = False) -> dict:
    n, steps = (16, 1500) if quick else (32, 4000)
    spec = camp.make_campaign("l2-unstable", n, seed=11, steps=steps)
    times = {}
    for w in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            camp.run_campaign(spec, d, workers=w, chunk_size=2)
            times[w] = time.perf_counter() - t0
    return dict(name="campaign_workers_1_vs_2", median_s=times[2], baseline_median_s=times[1],
                ratio=times[1] / times[2], target="≥ 1.7× (2 workers vs 1)",
                note=f"l2-unstable, {n} runs × {steps} steps, wall time incl. cluster start")
