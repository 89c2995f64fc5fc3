"""Interpolation-based constrained H∞ control (thesis Chapter 4: 4.4–4.6)."""

from .controller import InterpolatingController, InterpolationDesign, interpolation_design
from .designs import GainDesign, design_ka, design_kb, design_kc, invariant_area_2d
from .extended import (
    ExtendedSystem,
    extended_constraints,
    extended_system,
    lemma44_bound,
    lemma44_storage,
    remark41_gain,
)
from .simulate import SimulationResult, random_admissible_signals, simulate

__all__ = [
    "InterpolatingController", "InterpolationDesign", "interpolation_design", "GainDesign",
    "design_ka", "design_kb", "design_kc", "invariant_area_2d", "ExtendedSystem",
    "extended_constraints", "extended_system", "lemma44_bound", "lemma44_storage",
    "remark41_gain", "SimulationResult", "random_admissible_signals", "simulate",
]
