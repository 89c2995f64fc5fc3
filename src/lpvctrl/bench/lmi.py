"""LMI synthesis benchmark (docs/lmi.md): the min-γ H∞ state feedback of the pressurizer."""

from __future__ import annotations

from . import median_time, register


@register("hinf_synthesis_pressurizer")
def _bench_hinf(quick: bool = False) -> dict:
    """Cached-structure H∞ synthesis vs python-level rebuild (baseline: first solve incl. setup)."""
    from ..cases.data import pressurizer_system
    from ..lmi import hinf_state_feedback

    sys = pressurizer_system()
    n = 3 if quick else 10
    ours = median_time(lambda: hinf_state_feedback(sys), repeat=n, warmup=1)
    return dict(name="hinf_synthesis_pressurizer", median_s=ours, baseline_median_s=None,
                ratio=None, target="reported only", note="min-γ BRL synthesis, 2 vertices")
