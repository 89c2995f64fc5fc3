"""The benchmark package: every module loads, and the registry matches docs/benchmarks.md."""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"


def test_every_benchmark_module_loads_and_the_table_order_is_kept():
    """Each module of BENCH_MODULES is found (none reported "not measured"), and the
    registered names are the rows of docs/benchmarks.md, in its order (the table is
    generated from this registry)."""
    from lpvctrl import bench

    bench._load_all()
    assert not bench.MISSING, bench.MISSING
    assert all(m.startswith("lpvctrl.bench.") for m in bench.BENCH_MODULES)
    rows = [m.group(1) for m in re.finditer(r"^\| (\w+) \|", DOCS.read_text(encoding="utf-8"),
                                            re.MULTILINE) if m.group(1) != "benchmark"]
    assert list(bench.BENCHMARKS) == rows


def test_markdown_of_a_result():
    from lpvctrl.bench import to_markdown

    md = to_markdown({"machine": "m", "python": "3", "results": [
        dict(name="x", median_s=2e-6, baseline_median_s=None, ratio=None, target="t", note="n")]})
    assert "| x | 2.0 µs | — | — | t | n |" in md
