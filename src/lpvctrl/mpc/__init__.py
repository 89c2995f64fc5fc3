"""LMI-based robust MPC of Chapter 3.

* :mod:`.kothare` — Kothare et al. Algorithms A (3.10) and B (3.11) with the constraints
  (3.12)–(3.15) and the rate augmentation of Remark 3.2 (3.16): :class:`RobustMPC`.
* :mod:`.multirate` — gain update with computation delay ℓ (3.17)–(3.19), the smooth
  transition (3.20), fault handling and the delay-exact simulation loop.
* :mod:`.piecewise` — MPC for uncertain piecewise-polytopic LPV systems (Theorem 3.5).
"""

from .kothare import MPCSolution, RobustMPC, input_rate_augmentation
from .multirate import GainEvent, MultirateMPC, SimResult, simulate
from .piecewise import PiecewiseMPC, PiecewiseSolution

__all__ = ["GainEvent", "MPCSolution", "MultirateMPC", "PiecewiseMPC", "PiecewiseSolution",
           "RobustMPC", "SimResult", "input_rate_augmentation", "simulate"]
