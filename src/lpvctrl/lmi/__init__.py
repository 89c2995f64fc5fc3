"""LMI toolkit: verified engine, H∞ synthesis, ℓ2 gains, quadratic stability."""

from .core import (
    CERT_FLOOR,
    LMI_MARGIN,
    Bound,
    Certificate,
    SolveReport,
    affine_minimum,
    cert_margin,
    certify,
    exact_bound,
    formation_deflated,
    lmi_margin,
    proven_pd,
    solve_verified,
    solver_path,
    sym_block,
    sym_block_np,
)
from .hinf import (
    HinfDesign,
    Scaling,
    auto_scaling,
    hinf_state_feedback,
    l2_gain,
    l2_gain_analysis,
    original_certificate,
)
from .stability import QuadraticStability, affine_vertices, quadratic_stability

__all__ = [
    "CERT_FLOOR", "LMI_MARGIN", "Bound", "Certificate", "SolveReport", "affine_minimum",
    "cert_margin", "certify", "exact_bound", "formation_deflated", "lmi_margin",
    "proven_pd",
    "solve_verified", "solver_path", "sym_block", "sym_block_np", "HinfDesign", "Scaling",
    "auto_scaling", "hinf_state_feedback", "l2_gain", "l2_gain_analysis", "original_certificate",
    "QuadraticStability", "affine_vertices", "quadratic_stability",
]
