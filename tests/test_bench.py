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


def test_regenerated_table_keeps_the_sections():
    """``lpvctrl bench --markdown docs/benchmarks.md`` replaces the table, not the page: the
    sections that explain the measurements survive a regeneration."""
    from lpvctrl.bench import to_markdown, with_sections

    new = to_markdown({"machine": "m2", "python": "3", "results": [
        dict(name="y", median_s=1.0, baseline_median_s=2.0, ratio=2.0, target="t", note="n")]})
    old = ("# Benchmarks\n\nMachine: m1\n\n| benchmark | a |\n|---|---|\n| x | 1 |\n\n"
           "## Why\n\nmeasured text\n\n## More\n\nmore text\n")
    page = with_sections(new, old)
    assert page.startswith(new) and "| x | 1 |" not in page and "Machine: m1" not in page
    assert page.endswith("## Why\n\nmeasured text\n\n## More\n\nmore text\n")
    assert with_sections(new, None) == new and with_sections(new, "# only a table\n") == new
