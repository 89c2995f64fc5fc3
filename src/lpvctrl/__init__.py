"""lpvctrl — constrained and robust control of linear parameter-varying systems.

The public API (see docs/) is re-exported here.
"""

from .discretize import css, css_interpolation_error, discretize_polytopic, euler, zoh
from .errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    LpvError,
    NotConvergedError,
    NotInitializedError,
    NotInSetError,
    SolverError,
)
from .interpolation import InterpolatingController
from .lmi import HinfDesign, hinf_state_feedback, l2_gain, l2_gain_analysis, quadratic_stability
from .mpc import PiecewiseMPC, RobustMPC
from .sets import Polytope, max_d_invariant_set, verify_d_invariant
from .sim import (
    Controller,
    SampledPlant,
    StateFeedback,
    StepRecord,
    Tracking,
    Trajectory,
    simulate,
)
from .systems import Partition, PiecewisePolytopicSystem, PolytopicSystem, UncertainSystem

__version__ = "0.1.0"

__all__ = [
    "__version__", "css", "css_interpolation_error", "discretize_polytopic", "euler", "zoh",
    "ArgumentError", "DimensionError", "NotInitializedError",
    "InfeasibleError", "LpvError", "NotConvergedError", "NotInSetError", "SolverError",
    "HinfDesign", "hinf_state_feedback", "l2_gain", "l2_gain_analysis", "quadratic_stability",
    "Partition", "PiecewisePolytopicSystem", "PolytopicSystem", "UncertainSystem",
    "Polytope", "max_d_invariant_set", "verify_d_invariant", "RobustMPC", "PiecewiseMPC",
    "InterpolatingController", "Controller", "SampledPlant", "StateFeedback", "StepRecord",
    "Tracking", "Trajectory", "simulate",
]
