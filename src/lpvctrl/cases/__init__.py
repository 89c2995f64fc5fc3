"""The thesis case studies, each reproducible end to end.

Each case module defines ``NAME`` (the CLI id), ``TITLE`` and ``run(out_dir, quick=False)``
returning a :class:`~lpvctrl.cases.common.CaseResult`; ``run`` writes
``out_dir/summary.json`` and the PNG figures. They are listed in :data:`CASE_MODULES`;
nothing case-specific lives outside this package.
"""

from __future__ import annotations

import importlib
import importlib.util

#: CLI id → module path, in the order ``reproduce all`` runs them. A case whose module is not
#: installed (not built yet) is not offered.
_ALL_CASES: dict[str, str] = {
    "pressurizer": "lpvctrl.cases.pressurizer",
    "unstable-lpv": "lpvctrl.cases.unstable_lpv",
    "vehicle-yaw": "lpvctrl.cases.vehicle_yaw",
    "npp": "lpvctrl.cases.npp",
    "formation": "lpvctrl.cases.formation",
}
CASE_MODULES: dict[str, str] = {
    k: v for k, v in _ALL_CASES.items() if importlib.util.find_spec(v) is not None
}


def load(name: str):
    """Import the module of case ``name``."""
    if name not in CASE_MODULES:
        known = ", ".join(CASE_MODULES) or "(none yet)"
        raise KeyError(f"unknown case {name!r}; known cases: {known}")
    return importlib.import_module(CASE_MODULES[name])


def available() -> list[str]:
    return list(CASE_MODULES)
