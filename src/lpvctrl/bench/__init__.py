"""Benchmarks: every speed figure measured against a baseline in the same run.

Each benchmark is a function returning a dict with at least ``name``, ``median_s`` (ours),
``baseline_median_s`` (the baseline), ``ratio`` (baseline/ours, > 1 is faster than baseline)
and ``target``. Register new ones in :data:`BENCHMARKS` with :func:`register`, in a module of
this package listed in :data:`BENCH_MODULES` (one module per area).

This package is a product layer, like the command line: it imports the library and the case
studies, and no library module imports it. The naive reference implementations the benchmarks
measure against live in :mod:`lpvctrl.bench.baselines`.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable

BENCHMARKS: dict[str, Callable[..., dict]] = {}
#: Benchmark modules that were not found (reported in the results, never skipped silently).
MISSING: list[str] = []

#: Modules holding ``@register``-ed benchmarks, in the order of the results table; the ones not
#: present are reported as not measured.
BENCH_MODULES = (
    "lpvctrl.bench.lmi",
    "lpvctrl.bench.sets",
    "lpvctrl.bench.interpolation",
    "lpvctrl.bench.mpc",
    "lpvctrl.bench.formation",
    "lpvctrl.bench.export",
    "lpvctrl.bench.campaign",
    "lpvctrl.bench.startup",
)


def _load_all() -> None:
    import importlib
    import importlib.util

    for m in BENCH_MODULES:
        try:
            found = importlib.util.find_spec(m) is not None
        except ModuleNotFoundError:
            found = False
        if found:
            importlib.import_module(m)
        else:
            MISSING.append(m)


def register(name: str):
    def deco(f):
        BENCHMARKS[name] = f
        return f

    return deco


def median_time(f: Callable[[], object], repeat: int = 50, warmup: int = 3) -> float:
    """Median wall time of ``f()`` over ``repeat`` calls, after ``warmup`` calls."""
    for _ in range(warmup):
        f()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def run_all(quick: bool = False, progress: Callable[[str], None] | None = None,
            only: list[str] | None = None) -> dict:
    _load_all()
    out = {"machine": platform.platform(), "python": platform.python_version(), "results": []}
    for name, f in BENCHMARKS.items():
        if only and name not in only:
            continue
        if progress:
            progress(f"bench {name} …")
        out["results"].append(f(quick=quick))
    for m in MISSING:
        out["results"].append(dict(name=m, median_s=None, baseline_median_s=None, ratio=None,
                                   target="", note="not measured: module not present"))
    return out


def with_sections(table: str, previous: str | None) -> str:
    """``table`` (:func:`to_markdown`) followed by the hand-written sections of ``previous``.

    ``docs/benchmarks.md`` is the generated table followed by sections (``## …``) that
    explain the measurements; regenerating the table keeps them (everything from the first
    line starting with ``## `` on) instead of overwriting the page with the table alone.

    Parameters
    ----------
    table : str
        The new table page of :func:`to_markdown`.
    previous : str or None
        The page being replaced (None: no such file).

    Returns
    -------
    str
        The new page.
    """
    if not previous:
        return table
    lines = previous.splitlines(keepends=True)
    for k, line in enumerate(lines):
        if line.startswith("## "):
            return table + "\n" + "".join(lines[k:])
    return table


def to_markdown(results: dict) -> str:
    lines = [
        "# Benchmarks", "",
        f"Machine: `{results['machine']}`, Python {results['python']}. "
        "Regenerate with `make bench` (or `lpvctrl bench --json out/bench.json "
        "--markdown docs/benchmarks.md`).", "",
        "| benchmark | ours (median) | baseline (median) | ratio | target | note |",
        "|---|---|---|---|---|---|",
    ]

    def fmt(t):
        if t is None:
            return "—"
        if t < 1e-6:
            return f"{t * 1e9:.0f} ns"
        return f"{t * 1e6:.1f} µs" if t < 1e-3 else f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"

    for r in results["results"]:
        ratio = "—" if r.get("ratio") is None else f"{r['ratio']:.1f}×"
        lines.append(f"| {r['name']} | {fmt(r.get('median_s'))} | "
                     f"{fmt(r.get('baseline_median_s'))} | {ratio} | {r.get('target', '')} | "
                     f"{r.get('note', '')} |")
    return "\n".join(lines) + "\n"
