"""The thesis case studies, each reproducible end to end.

Each case module defines ``NAME`` (the CLI id), ``TITLE`` and ``run(out_dir, quick=False)``
returning a :class:`~lpvctrl.cases.common.CaseResult`; ``run`` writes
``out_dir/summary.json`` and the PNG figures. Modules register themselves in :data:`CASES`
below; nothing case-specific lives outside this package.
"""

from __future__ import annotations

import importlib

#: CLI id → module path, in the order ``reproduce all`` runs them.
CASE_MODULES: dict[str, str] = {}


def register(name: str, module: str) -> None:
    CASE_MODULES[name] = module


def load(name: str):
    """Import the module of case ``name``."""
    if name not in CASE_MODULES:
        known = ", ".join(CASE_MODULES) or "(none yet)"
        raise KeyError(f"unknown case {name!r}; known cases: {known}")
    return importlib.import_module(CASE_MODULES[name])


def available() -> list[str]:
    return list(CASE_MODULES)
