"""Passivity-based external feedback (2.26–2.30) and the robustness analysis (2.31–2.36).

Coupled dynamics (2.26): ``ζ̇1 = ζ2``, ``ζ̇2 = vc + 𝒜2 ε3``, ``ε̇3 = 𝒜3 ε3 + ω`` with
``𝒜2 = diag(Jx2ⁱ A2ⁱ)``, ``𝒜3 = diag(Ā3ⁱ)``. The storage functions are (the extraction lost
the calligraphic letters)::

    𝒱(ζ1, ζ2) = V(ζ1) + ½‖ζ2‖²            (2.22)
    𝒲(ε3)     = ½ Σᵢ e3ⁱᵀ Wⁱ e3ⁱ
    S         = 𝒱 + 𝒲                      (2.30)

and the external feedback (2.29) ``wⁱ = −(Wⁱ)⁻¹ (Jx2ⁱ A2ⁱ)ᵀ z2ⁱ`` makes the cross terms cancel:
``Ṡ = −k‖ζ2‖² + ½ Σ e3ᵀ(WĀ3 + Ā3ᵀW)e3 ≤ −k‖ζ2‖² − λ*‖ε3‖²``.

Robustness (2.33–2.36): with perturbations d1, d2 added to ẋ2, ẋ3 (2.31), the loop is strictly
output passive from ``u = [J d1; W d2]`` to ``y = [ζ2; ε3]`` with ``α = min(k, λ*)``; the
L2 gain from d to y is at most ``γ/α`` with ``γ = max{1, vᵢ, λmax(Wⁱ)}`` (singular values of
``Jx2`` are ``v`` and 1), so by the small-gain theorem any ∆ with L2 gain ``γ∆ < α/γ`` keeps
the interconnection stable. The speed bound used for ``γ`` is the top of the certified range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_matrix, as_real_array, real_number
from ..errors import ArgumentError, DimensionError


def external_feedback(W_inv: np.ndarray, JA2: np.ndarray, z2: np.ndarray) -> np.ndarray:
    """``wⁱ = −(Wⁱ)⁻¹ (Jx2ⁱ A2ⁱ)ᵀ z2ⁱ`` (2.29), vectorized: JA2 (N, 2, 2), z2 (N, 2).

    Raises
    ------
    DimensionError
        Wrong shapes, non-real or non-finite data, or an overflowing result.
    """
    W_inv = as_matrix(W_inv, "W_inv", (2, 2))
    J = as_real_array(JA2, "JA2", "array")
    if J.ndim == 2:
        J = J[None]
    if J.ndim != 3 or J.shape[1:] != (2, 2):
        raise DimensionError(f"JA2 has shape {J.shape}, expected (N, 2, 2)")
    if not np.all(np.isfinite(J)):
        raise DimensionError("JA2 contains NaN or inf")
    z2 = as_matrix(z2, "z2", (J.shape[0], 2))
    with np.errstate(over="ignore", invalid="ignore"):
        w = -np.einsum("ij,nkj,nk->ni", W_inv, J, z2)
    if not np.all(np.isfinite(w)):
        raise DimensionError("w is not finite: W_inv, JA2 or z2 are too large (overflow)")
    return w


def storage(V: float, z2: np.ndarray, e3: np.ndarray, W: np.ndarray) -> float:
    """``S = V(ζ1) + ½‖ζ2‖² + ½ Σ e3ᵀ W e3`` (2.30)."""
    return float(V + 0.5 * np.sum(z2 * z2) + 0.5 * np.einsum("ni,ij,nj->", e3, W, e3))


@dataclass(frozen=True)
class RobustnessBound:
    """Small-gain bound of section 2.4: ``γ∆ < α/γ``."""

    alpha: float
    gamma: float
    gamma_delta_max: float
    k: float
    lambda_star: float
    v_max: float
    lambda_max_W: float

    def as_dict(self) -> dict:
        return dict(alpha=self.alpha, gamma=self.gamma, gamma_delta_max=self.gamma_delta_max,
                    k=self.k, lambda_star=self.lambda_star, v_max=self.v_max,
                    lambda_max_W=self.lambda_max_W)


def robustness_bound(k: float, lambda_star: float, v_max, lambda_max_W) -> RobustnessBound:
    """``α = min(k, λ*)`` (2.33), ``γ = max{1, vᵢ, λmax(Wⁱ)}`` (2.36), ``γ∆ < α/γ``.

    Parameters
    ----------
    k : damping gain of (2.23); lambda_star : (2.28), the smallest over the vehicles
    v_max : float or array, speeds bounding ``‖Jx2ⁱ‖`` (e.g. the certified range's top)
    lambda_max_W : float or array, ``λmax(Wⁱ)``

    Raises
    ------
    ArgumentError
        ``k`` or ``lambda_star`` not in ``(0, ∞)``, or ``α/γ`` below the smallest float.
    DimensionError
        ``v_max`` or ``lambda_max_W`` empty or not finite.
    """
    k, lambda_star = real_number(k, "k"), real_number(lambda_star, "lambda_star")
    if not (0 < k < np.inf and 0 < lambda_star < np.inf):
        raise ArgumentError(f"need k > 0 and λ* > 0, got k={k}, λ*={lambda_star}")
    vals = {}
    for name, val in (("v_max", v_max), ("lambda_max_W", lambda_max_W)):
        a = as_real_array(val, name, "number or array")
        if a.size == 0 or not np.all(np.isfinite(a)):
            raise DimensionError(f"{name} must be finite numbers (at least one), got {val!r}"[:200])
        vals[name] = float(np.max(a))
    vm, lw = vals["v_max"], vals["lambda_max_W"]
    alpha = min(float(k), float(lambda_star))
    gamma = max(1.0, vm, lw)
    if not alpha / gamma > 0:
        # a bound γ∆ < 0 claims nothing: α/γ below the smallest float (e.g. λ* = 1e-320,
        # v_max = 4048) is refused rather than returned as 0
        small = "k" if k <= lambda_star else "lambda_star"
        big = "v_max" if vm >= lw else "lambda_max_W"
        raise ArgumentError(f"α/γ = {alpha:.3g}/{gamma:.3g} underflows to 0: {small} too "
                            f"small or {big} too large for a positive bound γ∆ < α/γ")
    return RobustnessBound(alpha=alpha, gamma=gamma, gamma_delta_max=alpha / gamma, k=float(k),
                           lambda_star=float(lambda_star), v_max=vm, lambda_max_W=lw)


@dataclass(frozen=True)
class OutputPerturbation:
    """A perturbation ∆ of Figure 2.4 from ``y = [ζ2; ε3]`` to ``d = [d1; d2]`` (2.31–2.32).

    ``d1ⁱ = g₁ · min(1, vᵢ) · (Jx2ⁱ)⁻¹ z2ⁱ`` and ``d2ⁱ = g₂ · e3ⁱ``. Since
    ``‖(Jx2)⁻¹‖ = max(1, 1/v)``, ``‖d1‖ ≤ g₁‖ζ2‖`` and the L2 gain of ∆ is at most
    ``max(g₁, g₂)``; ∆ is static (zero-state detectable). The ``d1`` channel is the
    destabilizing direction: it enters ``ζ̇2`` as ``J d1 = g₁ min(1, v) ζ2``, i.e. it removes
    damping, and destabilizes the loop once ``g₁`` exceeds ``k``.
    """

    g1: float = 0.0
    g2: float = 0.0

    def __post_init__(self):
        for k in ("g1", "g2"):
            val = real_number(getattr(self, k), k)
            if not np.isfinite(val):
                raise DimensionError(f"{k} must be finite, got {val}")
            object.__setattr__(self, k, val)

    @property
    def gain(self) -> float:
        return max(abs(self.g1), abs(self.g2))

    def __call__(self, x2: np.ndarray, z2: np.ndarray, e3: np.ndarray):
        th, v = x2[:, 0], x2[:, 1]
        s, c = np.sin(th), np.cos(th)
        scale = self.g1 * np.minimum(1.0, v)
        d1 = np.stack([(-s / v * z2[:, 0] + c / v * z2[:, 1]) * scale,
                       (c * z2[:, 0] + s * z2[:, 1]) * scale], -1)
        return d1, self.g2 * e3
