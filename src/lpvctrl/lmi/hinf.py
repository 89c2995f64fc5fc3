"""H∞ state-feedback synthesis and ℓ2-gain analysis of polytopic systems.

Discrete bounded-real lemma (SPEC §2.2, thesis 1.4 and (4.3)) imposed at every joint vertex
with a common ``Q = P⁻¹`` and ``Y = K Q``::

    [[Q,        0,    (A Q + B2 Y)ᵀ, (C Q + D2 Y)ᵀ],
     [0,        γ² I,  B1ᵀ,           D1ᵀ          ],
     [A Q+B2 Y, B1,    Q,             0            ],
     [C Q+D2 Y, D1,    0,             I            ]]  ⪰ 0

which certifies ``V(x+) − V(x) ≤ γ² wᵀw − zᵀz`` with ``V = xᵀPx`` for every δ in the simplex.

Conditioning: the data are scaled before the SDP (``w = s_w w̃``, ``u = s_u ũ``, ``z̃ = s_z z``);
the solution maps back exactly by the congruence ``Q = s_z² Q̃``, ``K = s_u K̃``,
``γ = γ̃ / (s_w s_z)``, and the certificate is evaluated on the *original* data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._validation import as_hrep
from ..errors import DimensionError, InfeasibleError
from ..systems import PolytopicSystem
from .core import (
    LMI_MARGIN,
    Certificate,
    SolveReport,
    certify,
    solve_verified,
    sym_block,
    sym_block_np,
)

#: Relative γ inflations tried when the minimum-γ point fails its check by round-off.
GAMMA_INFLATION = (0.0, 1e-7, 1e-6, 1e-5, 1e-4)


@dataclass
class Scaling:
    """Signal scalings of the SDP: ``w = sw·w̃``, ``u = su·ũ``, ``z̃ = sz·z``."""

    sw: float = 1.0
    su: float = 1.0
    sz: float = 1.0


@dataclass
class HinfDesign:
    """A verified H∞ state-feedback design (or ℓ2 analysis when ``K`` is given as data).

    Attributes
    ----------
    K : (nu, nx) array or None
        Gain, ``u = K x`` (None for an autonomous system).
    gamma : float
        Certified ℓ2-gain bound from w to z.
    P : (nx, nx) array
        Lyapunov/storage matrix, ``V(x) = xᵀPx``.
    certificate : Certificate
        Margins of every vertex LMI and of ``P ≻ 0`` in the original coordinates.
    report : SolveReport
    scaling : Scaling
    """

    K: np.ndarray | None
    gamma: float
    P: np.ndarray
    certificate: Certificate
    report: SolveReport = field(repr=False)
    scaling: Scaling = field(repr=False)

    @property
    def Q(self) -> np.ndarray:
        return np.linalg.inv(self.P)


def _norm_max(mats) -> float:
    if mats is None:
        return 0.0
    return max(float(np.linalg.norm(m, 2)) for m in mats)


def auto_scaling(sys: PolytopicSystem) -> Scaling:
    """Scalars that bring ``B1, B2, [C, D1, D2]`` to the size of ``A`` (powers of 2)."""
    na = max(_norm_max(sys.A), 1e-12)

    def p2(x):
        return float(2.0 ** np.round(np.log2(x))) if x > 0 and np.isfinite(x) else 1.0

    nb1, nb2 = _norm_max(sys.B1), _norm_max(sys.B2)
    sw = p2(na / nb1) if nb1 > 0 else 1.0
    su = p2(na / nb2) if nb2 > 0 else 1.0
    nz = 0.0
    if sys.C is not None:
        for i in range(sys.n_vertices):
            parts = [sys.C[i]]
            if sys.D1 is not None:
                parts.append(sys.D1[i] * sw)
            if sys.D2 is not None:
                parts.append(sys.D2[i] * su)
            nz = max(nz, float(np.linalg.norm(np.hstack(parts), 2)))
    sz = p2(na / nz) if nz > 0 else 1.0
    return Scaling(sw, su, sz)


def _brl_blocks(A, B1, B2, C, D1, D2, Q, Y, g, nw, nz, lib):
    """Lower-triangular blocks of the BRL at one vertex (works for cvxpy and numpy)."""
    nx = A.shape[0]
    AQ = A @ Q + (B2 @ Y if B2 is not None else 0)
    blocks = [[Q]]
    if nw:
        blocks.append([np.zeros((nw, nx)), g * np.eye(nw)])
    row3 = [AQ] + ([B1] if nw else []) + [Q]
    blocks.append(row3)
    if nz:
        CQ = C @ Q + (D2 @ Y if D2 is not None else 0)
        row4 = [CQ] + ([D1] if nw else []) + [np.zeros((nz, nx)), np.eye(nz)]
        blocks.append(row4)
    return blocks


def _scaled(sys: PolytopicSystem, s: Scaling):
    """Vertex data of the scaled system as lists."""
    n = sys.n_vertices
    get = lambda t, i, f: None if t is None else t[i] * f  # noqa: E731
    return [
        (sys.A[i], get(sys.B1, i, s.sw), get(sys.B2, i, s.su), get(sys.C, i, s.sz),
         get(sys.D1, i, s.sz * s.sw), get(sys.D2, i, s.sz * s.su))
        for i in range(n)
    ]


def original_certificate(sys: PolytopicSystem, K, P, gamma: float) -> Certificate:
    """Check the BRL at every joint vertex for given ``K, P, γ`` on the original data."""
    Q = np.linalg.inv(P)
    Q = 0.5 * (Q + Q.T)
    Y = None if K is None else K @ Q
    mats = {"P>0": P}
    for i, v in enumerate(sys.vertices()):
        blocks = _brl_blocks(v.A, v.B1, v.B2 if K is not None else None, v.C, v.D1,
                             v.D2 if K is not None else None, Q, Y, gamma**2, sys.nw, sys.nz, np)
        mats[f"BRL[{i}]"] = sym_block_np(blocks)
    return certify(mats, strict=("P>0",))


def _hinf_core(sys: PolytopicSystem, K_fixed=None, gamma=None, objective=None, X=None, U=None,
               scaling: Scaling | None = None, solvers=None, what="H-infinity synthesis"):
    if not sys.is_discrete:
        raise DimensionError("H∞ synthesis here is for discrete-time systems (dt is None)")
    if sys.nw == 0:
        raise DimensionError("the system has no disturbance input w (B1 is None)")
    if sys.nz == 0:
        raise DimensionError("the system has no performance output z (C is None)")
    if K_fixed is not None:
        K_fixed = sys.check_gain(K_fixed)
        cl = sys.closed_loop(K_fixed)
        synth = False
    else:
        cl = sys
        synth = sys.nu > 0
    s = scaling or auto_scaling(cl)
    for name in ("sw", "su", "sz"):
        val = getattr(s, name)
        if not (np.isfinite(val) and val > 0):
            raise DimensionError(f"scaling.{name} must be positive and finite, got {val}")
    if not synth:
        s = Scaling(s.sw, 1.0, s.sz)
    nx, nw, nz = cl.nx, cl.nw, cl.nz
    Q = cp.Variable((nx, nx), symmetric=True)
    Y = cp.Variable((cl.nu, nx)) if synth else None
    g = cp.Variable(nonneg=True) if gamma is None else None
    if gamma is not None:
        gamma = float(gamma)
        if not gamma > 0:
            raise DimensionError(f"gamma must be positive, got {gamma}")
    g_val = (gamma * s.sw * s.sz) ** 2 if gamma is not None else None
    cons = [Q >> LMI_MARGIN * np.eye(nx)]
    for (A, B1, B2, C, D1, D2) in _scaled(cl, s):
        blocks = _brl_blocks(A, B1, B2 if synth else None, C, D1, D2 if synth else None, Q, Y,
                             g if g is not None else g_val, nw, nz, cp)
        M = sym_block(blocks)
        cons.append(M >> LMI_MARGIN * np.eye(M.shape[0]))
    # ellipsoid E = {x | xᵀ Q⁻¹ x ≤ 1} (original Q = sz² Q̃) inside X, and K E inside U
    if X is not None:
        H, h = as_hrep(X, nx, "X")
        if np.any(h <= 0):
            raise DimensionError("X must contain the origin in its interior (some b <= 0)")
        for k in range(H.shape[0]):
            cons.append(s.sz**2 * (H[k] @ Q @ H[k]) <= h[k] ** 2)
    if U is not None:
        if not synth:
            raise DimensionError("U constrains u = Kx and needs a synthesis problem")
        Hu, hu = as_hrep(U, cl.nu, "U")
        if np.any(hu <= 0):
            raise DimensionError("U must contain the origin in its interior (some b <= 0)")
        for k in range(Hu.shape[0]):
            row = (Hu[k:k + 1] @ Y)
            cons.append(sym_block([[np.array([[hu[k] ** 2 / (s.sz * s.su) ** 2]])], [row.T, Q]])
                        >> 0)
    if objective is None:
        if g is None:
            raise DimensionError("with gamma fixed an objective is needed ('logdet' or 'trace')")
        obj = cp.Minimize(g)
    elif objective == "logdet":
        obj = cp.Maximize(cp.log_det(Q))
    elif objective == "trace":
        obj = cp.Maximize(cp.trace(Q))
    elif objective == "gamma":
        obj = cp.Minimize(g)
    else:
        raise DimensionError(f"unknown objective {objective!r}; use 'gamma', 'logdet' or 'trace'")
    if objective in ("logdet", "trace") and X is None and U is None and g is not None:
        raise DimensionError(f"objective {objective!r} is unbounded without X or U")
    prob = cp.Problem(obj, cons)
    result = {}

    def check() -> Certificate:
        Qs = 0.5 * (Q.value + Q.value.T)
        Qo = s.sz**2 * Qs
        Ko = K_fixed if K_fixed is not None else (
            s.su * (Y.value @ np.linalg.inv(Qs)) if synth else None)
        gs = float(g.value) if g is not None else g_val
        gam0 = np.sqrt(max(gs, 0.0)) / (s.sw * s.sz)
        P = np.linalg.inv(Qo)
        P = 0.5 * (P + P.T)
        best = None
        for infl in GAMMA_INFLATION if gamma is None else (0.0,):
            gam = gam0 * (1 + infl)
            cert = original_certificate(sys, Ko, P, gam)
            if best is None or cert.worst > best[1].worst:
                best = (gam, cert)
            if cert.ok:
                best = (gam, cert)
                break
        if X is not None or U is not None:  # the ellipsoid constraints, on the original data
            extra = {}
            if X is not None:
                for k in range(H.shape[0]):
                    # relative: 1 − aᵀQa / b² (the ellipsoid's extent along a, as a fraction)
                    extra[f"X[{k}]"] = np.array([[1.0 - (H[k] @ Qo @ H[k]) / h[k] ** 2]])
            if U is not None:
                for k in range(Hu.shape[0]):
                    r = Hu[k:k + 1] @ Ko @ Qo
                    extra[f"U[{k}]"] = sym_block_np([[np.array([[hu[k] ** 2]])], [r.T, Qo]])
            ex = certify(extra)
            best[1].margins.update(ex.margins)
        result.update(K=Ko, gamma=best[0], P=P)
        return best[1]

    rep = solve_verified(prob, check, solvers=solvers, what=what)
    if not result["gamma"] > 0:  # γ enters the LMIs squared: its sign is ours to keep
        raise InfeasibleError(f"{what} returned a non-positive gamma {result['gamma']}",
                              status=rep.status)
    return HinfDesign(result["K"], float(result["gamma"]), result["P"], rep.certificate, rep, s)


def hinf_state_feedback(sys: PolytopicSystem, gamma: float | None = None,
                        objective: str | None = None, X=None, U=None,
                        scaling: Scaling | None = None, solvers=None) -> HinfDesign:
    """H∞ state feedback ``u = Kx`` for a discrete polytopic system (common Lyapunov matrix).

    Parameters
    ----------
    sys : PolytopicSystem
        Needs B1 (w), B2 (u) and C (z).
    gamma : float, optional
        If given, the ℓ2 gain is fixed to ``gamma`` and ``objective`` is optimized instead.
    objective : {"gamma", "logdet", "trace"}, optional
        ``"gamma"`` (default when ``gamma`` is None): minimum γ. ``"logdet"``/``"trace"``:
        largest ellipsoid ``{xᵀPx ≤ 1}`` — e.g. for a gain with a large invariant region — which
        needs X and/or U.
    X, U : Polytope, (H, h) or bounds, optional
        Require ``{xᵀPx ≤ 1} ⊂ X`` and ``K{xᵀPx ≤ 1} ⊂ U``.
    scaling : Scaling, optional
        Override the automatic signal scaling.

    Returns
    -------
    HinfDesign
        Verified design; ``gamma`` is the certified bound on the original data.

    Raises
    ------
    InfeasibleError, SolverError, DimensionError
    """
    if sys.nu == 0:
        raise DimensionError("the system has no control input u (B2 is None)")
    return _hinf_core(sys, None, gamma, objective, X, U, scaling, solvers)


def l2_gain_analysis(sys: PolytopicSystem, K=None, scaling: Scaling | None = None,
                     solvers=None) -> HinfDesign:
    """Smallest ℓ2-gain bound of the closed loop ``u = Kx`` with a common quadratic storage.

    With ``K=None`` the system is taken as autonomous (its B2, if any, is ignored), e.g. the
    extended system Σ of Remark 4.1. Returns the design record with ``P`` (storage matrix).
    """
    if K is None and sys.nu:
        sys = PolytopicSystem(A=list(sys.A), B1=list(sys.B1) if sys.B1 else None,
                              C=list(sys.C) if sys.C else None,
                              D1=list(sys.D1) if sys.D1 else None, dt=sys.dt)
    return _hinf_core(sys, K, None, None, None, None, scaling, solvers, what="l2-gain analysis")


def l2_gain(sys: PolytopicSystem, K=None) -> float:
    """ℓ2-gain bound of the closed loop ``x+ = (A+B2K)x + B1w``, ``z = (C+D2K)x + D1w``."""
    return l2_gain_analysis(sys, K).gamma
