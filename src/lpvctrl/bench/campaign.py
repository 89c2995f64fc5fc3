"""Benchmark: campaign speed-up from 1 to 2 local Dask workers on a CPU-bound campaign."""

from __future__ import annotations

import tempfile
import time

from .. import campaign as camp
from . import register


@register("campaign_workers_1_vs_2")
def bench_campaign(quick: bool = False) -> dict:
    """Wall time of the campaign itself on an already started LocalCluster (start-up, which
    does not grow with the campaign, is excluded and reported separately)."""
    from distributed import Client, LocalCluster

    n, steps = (16, 6000) if quick else (48, 15000)
    spec = camp.make_campaign("l2-unstable", n, seed=11, steps=steps)
    times, startup = {}, {}
    for w in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        startup[w] = time.perf_counter() - t0
        try:
            client.run(lambda: __import__("lpvctrl.campaign"))  # warm imports on every worker
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                camp.run_campaign(spec, d, client=client, chunk_size=2)
                times[w] = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
    return dict(name="campaign_workers_1_vs_2", median_s=times[2], baseline_median_s=times[1],
                ratio=times[1] / times[2], target="≥ 1.7× (2 workers vs 1)",
                note=f"l2-unstable, {n} runs × {steps} steps; cluster start-up excluded "
                     f"({startup[1]:.1f} s / {startup[2]:.1f} s)")
