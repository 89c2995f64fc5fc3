"""Every ```python block of docs/*.md runs and checks its own result (so the examples cannot rot).

One pytest parameter per block, id ``file.md:line`` (the line of the opening fence). Each block
is executed in a fresh namespace with the Agg backend. A block whose first line is the comment
``# doc: no-run`` is skipped (only for fragments that cannot run, e.g. a pseudo-signature).
Every other block must contain at least one ``assert``, so the example can fail.
"""

from __future__ import annotations

import ast
import re
import textwrap
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
NO_RUN = "# doc: no-run"
_OPEN = re.compile(r"^(\s*)```python\s*$")

#: Method pages that must carry at least one runnable example.
METHOD_PAGES = ("systems.md", "lmi.md", "sets.md", "mpc.md", "piecewise_mpc.md",
                "interpolation.md", "formation.md", "product.md")


def collect_blocks(docs: Path = DOCS) -> list[tuple[str, int, str]]:
    """``(file name, 1-based line of the opening fence, source)`` of every python block."""
    blocks = []
    for md in sorted(docs.glob("*.md")):
        lines = md.read_text(encoding="utf-8").splitlines()
        i = 0
        while i < len(lines):
            m = _OPEN.match(lines[i])
            if not m:
                i += 1
                continue
            start, body = i + 1, []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            if i == len(lines):
                raise ValueError(f"{md.name}:{start}: unterminated ```python block")
            blocks.append((md.name, start, textwrap.dedent("\n".join(body)) + "\n"))
            i += 1
    return blocks


BLOCKS = collect_blocks()


def _is_no_run(src: str) -> bool:
    first = src.lstrip("\n").splitlines()[0].strip() if src.strip() else ""
    return first == NO_RUN


def test_blocks_found():
    assert BLOCKS, "no ```python blocks found in docs/*.md"


@pytest.mark.parametrize("page", METHOD_PAGES)
def test_every_method_page_has_a_runnable_example(page):
    runnable = [b for b in BLOCKS if b[0] == page and not _is_no_run(b[2])]
    assert runnable, f"docs/{page} has no runnable ```python example"


@pytest.mark.parametrize("file, line, src", BLOCKS, ids=[f"{f}:{n}" for f, n, _ in BLOCKS])
def test_doc_example(file, line, src):
    if _is_no_run(src):
        pytest.skip(f"{file}:{line} is marked '{NO_RUN}'")
    import matplotlib

    matplotlib.use("Agg")
    tree = ast.parse(src, filename=f"{file}:{line}")
    assert any(isinstance(node, ast.Assert) for node in ast.walk(tree)), (
        f"{file}:{line}: an example must end with at least one assert that checks its result")
    exec(compile(src, f"{file}:{line}", "exec"), {"__name__": "__docs__"})
    import matplotlib.pyplot as plt

    plt.close("all")
