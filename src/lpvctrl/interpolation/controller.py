"""Interpolation-based constrained H∞ controller, Algorithm 2 and the update of 4.6.

Off-line (:func:`interpolation_design`): the extended system Σ of the gains, its storage
``V̂ = x̂ᵀP̂x̂`` (Remark 4.1 by default, or Lemma 4.4's ``P̂ = m·blkdiag(Pi)``), the maximal
d-invariant set Ŝ of Σ under the constraints (4.17) (Algorithm 1, :func:`max_d_invariant_set`)
and the region of applicability ``S = Πx Ŝ``. For Type3 the nested systems Σ1..Σm (first n
gains) each get their own Ŝn, P̂n, γ̂n — all with the same λ (our assumption, docs/interpolation.md).

On-line (:class:`InterpolatingController`):

* step 1, QP (4.19): ``x̂0 = argmin x̂ᵀP̂x̂`` s.t. ``A_Ŝ x̂ ≤ b_Ŝ``, ``Πx x̂ = x0``; infeasible
  means ``x0 ∉ S`` → :class:`NotInSetError` carrying the distance (smallest uniform relaxation
  of the rows of Ŝ that makes the QP feasible, one LP).
* Type1, step 3a (4.20): ``v = (x_k − A(δ_{k−1})x_{k−1} − B2(δ_{k−1})u_{k−1})/m`` and
  ``x̂ⁱ_k = (A(δ_{k−1}) + B2(δ_{k−1})Ki) x̂ⁱ_{k−1} + v``; needs the measured ``δ(k−1)``.
  The update is trusted only while its premises hold (δ, w admissible, x_k measured from the
  plant): the new ``x̂_k`` is checked against the rows of Ŝ (one matrix–vector product,
  ``A_Ŝ x̂_k ≤ b_Ŝ + tol`` with ``tol = max(TYPE1_SET_TOL, ε)``). A violation means x_k ∉ S or
  a non-admissible δ/w; Type1 then raises :class:`NotInSetError` (``outside="raise"``, the
  default) or falls back to the Type2 QP (4.21) at x_k (``outside="type2"``). Inside Ŝ the
  rows (4.17a) give ``u_k ∈ U``, so no input violating U is ever returned.
* Type2, step 3b (4.21): the QP again at every ``x_k`` (no δ needed).
* Type3: 3b with the active level r, then while ``r > 1``: first the direct drop to Σ1 (Ka
  alone: ``x ∈ S1`` and ``V̂1 ≤ V̂r``; our extension — the proof of Lemma 4.6 only uses
  ``γ̂n ≤ γ̂r`` and ``V̂n ≤ V̂r``, so it holds for any n < r), else (4.26) for level ``r−1``; drop
  the r-th controller when it is feasible and (4.22) ``V̂_{r−1} ≤ V̂_r`` holds (a drop may cascade
  in one step; every link of the chain satisfies (4.22), so Lemma 4.6 applies). Drops are
  recorded in :attr:`InterpolatingController.drops` as ``(step, r_from, r_to)``. (4.22) is
  tested with the relative tolerance :data:`DROP_RTOL`.

The QP is solved by DAQP on the reduced problem: with ``x̂ = E x + N ξ`` (``E = Πx⁺``, ``N`` an
orthonormal basis of ker Πx) the equality disappears off-line and the QP in ξ has Hessian
``2NᵀP̂N`` and data that are affine in x; a :class:`daqp.Model` workspace is set up once and
only ``f`` and the upper bounds change per step (warm start from the previous active set).
If the state lies outside S by no more than :data:`RELAX_TOL` (the ε of Algorithm 1: Ŝ is
ε-invariant), the QP is solved with the rows relaxed by that amount; the event is counted in
``relaxed_steps``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import daqp
import numpy as np
import scipy.linalg as sla

from .._progress import Steps
from .._validation import as_vector, check_simplex, flag, option, positive_float
from ..errors import (
    ArgumentError,
    InfeasibleError,
    NotConvergedError,
    NotInitializedError,
    NotInSetError,
    SolverError,
)
from ..sets import Polytope, max_d_invariant_set, verify_d_invariant
from ..sim import StepRecord
from ..systems import PolytopicSystem, as_polytopic
from .extended import (
    ExtendedSystem,
    extended_constraints,
    extended_system,
    gain_gammas,
    lemma44_bound,
    lemma44_storage,
    remark41_gain,
)

MODES = ("type1", "type2", "type3")
#: What Type1 does when its update (4.20) leaves Ŝ: raise NotInSetError, or solve QP (4.21).
OUTSIDE = ("raise", "type2")
#: Type1 accepts the updated x̂_k when no (unit-norm) row of Ŝ is violated by more than
#: max(TYPE1_SET_TOL, ε of Algorithm 1): Ŝ is ε-invariant, and the propagation adds rounding
#: of order 1e-15·|x̂| (measured worst 2e-15 over 2000 admissible steps of the unstable example).
TYPE1_SET_TOL = 1e-8
#: A state further than this (relative to the size of S's bounding box) outside that box is
#: not handed to the LP/QP solvers (HiGHS treats |values| ≥ 1e20 as infinite): its distance to
#: S is reported as inf.
FAR_OUTSIDE = 1e12
#: Relative margin of :meth:`Level.outside_box` (the box's supports are LP optima, accurate to
#: ~1e-9 of the set's size; a state in the margin is decided by the QP).
BOX_MARGIN = 1e-6
#: Relaxation of the rows of Ŝ accepted when a state is outside S by round-off / ε.
RELAX_TOL = 1e-8
#: DAQP primal feasibility tolerance (the solution is exact on its active set).
QP_PRIMAL_TOL = 1e-12
#: Relative tolerance of (4.22): levels built from identical gains have storages that agree
#: only up to the SDP accuracy (~1e-9 relative, measured); each of the ≤ m−1 drops may raise
#: V̂ by at most this fraction, so (4.25) holds up to a factor (1 + DROP_RTOL)^(m−1) on V̂m(x̂0).
DROP_RTOL = 1e-6
#: A QP solution is accepted only if it violates no row of Ŝ by more than this.
CHECK_TOL = 1e-11
#: A cached active-set law is the optimum only where its multipliers are ≥ −DUAL_TOL (λ of
#: the QP scaled to max |H_ij| = 1; DAQP's own dual tolerance is 1e-12 on the same data).
DUAL_TOL = 1e-9
#: Active sets whose KKT matrix ``G_A H⁻¹ G_Aᵀ`` has a larger condition number get no law.
LAW_COND_MAX = 1e10
#: The active rows of a law must hold with equality to this (relative to max b_Ŝ) for all x.
LAW_EQ_TOL = 1e-10
#: Laws kept per level (cleared when full; a closed loop visits a handful of active sets).
MAX_LAWS = 256
#: Simplex tolerance of δ (that of lpvctrl._validation.check_simplex).
SIMPLEX_TOL = 1e-9
_NO_DELTA = np.zeros(0)
_F64 = np.dtype(np.float64)


_KERNELS = None


def _kernels():
    """The compiled steps (:mod:`._kernels`), imported on first use (numba loads then)."""
    global _KERNELS
    if _KERNELS is None:
        from . import _kernels as k

        _KERNELS = k
    return _KERNELS


@dataclass
class Level:
    """One extended system Σn with its storage, gain and invariant set (off-line data)."""

    ext: ExtendedSystem
    gamma: float
    P: np.ndarray
    S_hat: Polytope
    set_result: object = field(repr=False)
    qp: _ReducedQP | None = field(default=None, repr=False)
    _box: tuple | None = field(default=None, repr=False)
    _far: tuple | None = field(default=None, repr=False)
    _outer: tuple | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return self.ext.m

    @property
    def eps(self) -> float:
        """ε of Algorithm 1 for this set (Ŝ is ε-invariant)."""
        e = getattr(self.set_result, "eps", None)
        return float(e) if e is not None and np.isfinite(e) else 0.0

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box ``(lo, hi)`` of ``S = Πx Ŝ`` (2·nx LPs, computed once)."""
        if self._box is None:
            Pi = self.ext.Pi_x
            sup = self.S_hat.supports(np.vstack([Pi, -Pi]))
            nx = Pi.shape[0]
            self._box = (-sup[nx:], sup[:nx])
        return self._box

    def is_far(self, x: np.ndarray) -> bool:
        """Whether ``x`` lies more than :data:`FAR_OUTSIDE` × (size of S) outside S's box."""
        if self._far is None:
            lo, hi = self.box()
            size = max(1.0, float(np.max(hi - lo)))
            self._far = list(zip((lo - FAR_OUTSIDE * size).tolist(),
                                 (hi + FAR_OUTSIDE * size).tolist(), strict=True))
        # plain Python on the nx entries (cheaper than numpy here); NaN-safe (NaN is far)
        return not all(lo <= v <= hi for v, (lo, hi) in zip(x.tolist(), self._far, strict=True))

    def outside_box(self, x: np.ndarray) -> bool:
        """Whether ``x`` is certainly not in ``S = Πx Ŝ``: outside its bounding box by more
        than :data:`BOX_MARGIN` × (size of S) (the margin covers the LP accuracy of the box).

        A cheap certificate of infeasibility of the QP (4.19)/(4.26) at ``x``; False decides
        nothing (the QP does). NaN is never certified outside.
        """
        if self._outer is None:
            lo, hi = self.box()
            pad = BOX_MARGIN * max(1.0, float(np.max(hi - lo)))
            self._outer = list(zip((lo - pad).tolist(), (hi + pad).tolist(), strict=True))
        return any(v < lo or v > hi for v, (lo, hi) in zip(x.tolist(), self._outer, strict=True))

    def region(self, tol: float = 1e-9):
        """``S = Πx Ŝ`` as the projection result (polygons, area) for nx = 2."""
        return self.S_hat.projection(matrix=self.ext.Pi_x, tol=tol)

    def __repr__(self) -> str:
        return (f"Level(n={self.n}, states={self.S_hat.dim}, gamma={self.gamma:.6g}, "
                f"facets={self.S_hat.n_constraints}, eps={self.eps:g})")


class _ReducedQP:
    """(4.19)/(4.21) with the equality eliminated: a cached active-set law, else warm DAQP.

    Fast path (compiled, :func:`._kernels.qp_law_step`): the QP is strictly convex and its
    data are affine in x, so on a fixed active set A its KKT solution is affine in x,
    ``ξ = Ξ_A x + ξ0_A``, ``λ = Λ_A x + λ0_A`` (explicit-MPC style). The law of the active set of
    the last DAQP solve is kept; it is the optimum at the next state iff the split it gives
    satisfies every row of Ŝ (``CHECK_TOL``, the acceptance test of DAQP's solutions too) and
    ``λ ≥ −DUAL_TOL`` — the KKT conditions, so a returned fast solution is checked at least as
    hard as a DAQP one. Otherwise DAQP decides, and its active set becomes the law.
    """

    def __init__(self, ext: ExtendedSystem, P: np.ndarray, S_hat: Polytope):
        nx, m = ext.nx, ext.m
        self.E = np.vstack([np.eye(nx)] * m) / m
        self.N = sla.null_space(ext.Pi_x) if m > 1 else np.zeros((nx, 0))
        A, b = np.asarray(S_hat.A), np.asarray(S_hat.b)
        self.Ab, self.bb = A, b
        self.P = P
        self.nxi = self.N.shape[1]
        H = 2 * self.N.T @ P @ self.N
        self.scale = 1.0 / max(float(np.max(np.abs(H))), 1e-300) if self.nxi else 1.0
        self.H = 0.5 * (H + H.T) * self.scale
        self.F = 2 * self.N.T @ P @ self.E * self.scale
        self.G = A @ self.N
        self.R = A @ self.E
        self.KE = ext.Pi_u_Khat @ self.E
        self.KN = ext.Pi_u_Khat @ self.N
        # the cached laws of the compiled fast path
        self.Ku = np.asarray(ext.Pi_u_Khat, dtype=float)
        self.nu = self.Ku.shape[0]
        self.nh = self.E.shape[0]
        self.laws: dict[bytes, tuple | None] = {}
        #: The law tried first: ``(law, nA)`` of the last active set DAQP returned.
        self.law: tuple | None = None
        #: V̂ of the split last returned by :meth:`solve` (the fast path computes it anyway).
        self.v = math.nan
        self.fast_solves = 0
        #: False: every solve by DAQP (the reference the tests compare the laws with).
        self.use_laws = True
        #: Acceptance tolerance of a split on the rows of Ŝ (Σ1: that of the membership test).
        self.tol = CHECK_TOL if self.nxi else QP_PRIMAL_TOL
        self.model = None
        if self.nxi:
            self._Hinv = sla.cho_solve(sla.cho_factor(self.H), np.eye(self.nxi))
            self.model = daqp.Model()
            self.blow = np.full(len(b), -1e30)
            self.sense = np.zeros(len(b), dtype=np.int32)
            self.model.setup(self.H, np.zeros(self.nxi), self.G, b.copy(), self.blow,
                             self.sense)
            self.model.settings = dict(self.model.settings, primal_tol=QP_PRIMAL_TOL)
            self._learn(np.zeros(0, dtype=np.int64))    # the unconstrained optimum, near 0
        else:
            # Σ1: x̂ = x, the "QP" is the membership test A_Ŝ x ≤ b_Ŝ (law Q = E, no λ)
            self.law = self._pack(self.E, np.zeros(nx), np.zeros((0, nx)), np.zeros(0))

    def _learn(self, active: np.ndarray) -> None:
        """Make the KKT law of ``active`` (rows of Ŝ) the one tried first (if well posed)."""
        key = active.tobytes()
        if key not in self.laws:
            if len(self.laws) >= MAX_LAWS:     # bounded memory on long, wandering runs
                self.laws.clear()
            self.laws[key] = self._law_of(active)
        if self.laws[key] is not None:
            self.law = self.laws[key]

    def _law_of(self, active: np.ndarray):
        """``[[Q, q], [Λ, λ0]]`` with ``x̂ = Q x + q``, ``λ = Λ x + λ0`` on ``active``."""
        nA, Hi = len(active), self._Hinv
        HiF = Hi @ self.F
        if nA:
            GA = self.G[active]
            HiGA = Hi @ GA.T
            MA = GA @ HiGA
            # a degenerate active set (dependent rows) has no unique λ: leave it to DAQP
            if nA > self.nxi or not np.linalg.cond(MA) <= LAW_COND_MAX:
                return None
            # G_A ξ = b_A − R_A x with ξ = −H⁻¹(F x + G_Aᵀ λ)
            Lam = -np.linalg.solve(MA, GA @ HiF - self.R[active])
            lam0 = -np.linalg.solve(MA, self.bb[active])
            Xi, xi0 = -(HiF + HiGA @ Lam), -HiGA @ lam0
        else:
            Lam, lam0 = np.zeros((0, self.E.shape[1])), np.zeros(0)
            Xi, xi0 = -HiF, np.zeros(self.nxi)
        Q, q = self.E + self.N @ Xi, self.N @ xi0
        if nA:
            # complementarity for every x: the active rows must hold with equality as affine
            # maps of x (stationarity holds by construction, feasibility and λ ≥ 0 are tested
            # at each state) — a law solved inaccurately is refused here
            res = np.hstack([self.Ab[active] @ Q, (self.Ab[active] @ q - self.bb[active])[:, None]])
            if not float(np.max(np.abs(res))) <= LAW_EQ_TOL * max(1.0, float(np.max(self.bb))):
                return None
        return self._pack(Q, q, Lam, lam0)

    def _pack(self, Q, q, Lam, lam0):
        """The law's rows for :func:`._kernels.qp_law_step`: every output affine in [x; 1].

        ``A_Ŝ x̂ − b_Ŝ = (A_Ŝ Q) x + (A_Ŝ q − b_Ŝ)`` is the residual of the returned split
        itself (the same affine map, one product with [x; 1] per facet instead of one with x̂).
        """
        Qq = np.hstack([Q, q[:, None]])
        W = Qq.T @ self.P @ Qq
        law = np.vstack([Qq, self.Ku @ Qq, np.hstack([Lam, lam0[:, None]]),
                         self.Ab @ Qq - np.hstack([np.zeros_like(self.Ab[:, :Q.shape[1]]),
                                                   self.bb[:, None]]),
                         0.5 * (W + W.T)])
        if not np.all(np.isfinite(law)):
            return None
        return np.ascontiguousarray(law.T), len(lam0)    # the kernel runs down the columns

    def fast(self, x: np.ndarray, d: np.ndarray):
        """The compiled step on the current law: ``(status, x̂, u, V̂)`` (see ``_kernels``)."""
        law, nA = self.law
        xh, u = np.empty(self.nh), np.empty(self.nu)
        st, _, _, v = _kernels().qp_law_step(law, self.nh, self.nu, nA, x, d, SIMPLEX_TOL,
                                             self.tol, DUAL_TOL, xh, u)
        return st, xh, u, v

    def solve(self, x: np.ndarray, relax: float = 0.0):
        """Return ``(x̂, ok)``; ``ok`` is False when the QP is infeasible. Sets :attr:`v`."""
        if not relax and self.use_laws:
            st, xh, _, v = self.fast(x, _NO_DELTA)
            if st == 0:
                self.fast_solves += 1
                self.v = v
                return xh, True
            if not self.nxi and st == 3 and np.isfinite(v):
                return None, False            # Σ1: the membership test is the whole QP
        self.v = math.nan
        bu = self.bb - self.R @ x
        if relax:
            bu = bu + relax
        # callers never pass a state far outside S (Level.is_far): bu is finite here; the DAQP
        # workspace must never see non-finite data (it is left unusable: "not set up")
        if not self.nxi:
            xh = self.E @ x
            return xh, bool(np.all(bu >= -QP_PRIMAL_TOL))
        f = self.F @ x
        self.model.update(f=f, bupper=bu)
        xi, _, flag, info = self.model.solve()
        # NaN-safe acceptance test: a NaN residual must not pass
        if flag < 0 or not float(np.max(self.G @ xi - bu)) <= CHECK_TOL:
            # the workspace does not always detect infeasibility after an update of the
            # bounds: decide with a fresh solve (and keep only verified solutions)
            xi, _, flag, info = daqp.solve(self.H, f, self.G, bu, self.blow, self.sense,
                                           primal_tol=QP_PRIMAL_TOL)
            if flag < 0 or not float(np.max(self.G @ xi - bu)) <= CHECK_TOL:
                return None, False
            self.model.setup(self.H, f, self.G, bu, self.blow, self.sense)
            self.model.settings = dict(self.model.settings, primal_tol=QP_PRIMAL_TOL)
        if not relax:
            self._learn(np.flatnonzero(np.asarray(info["lam"]) > 0.0))
        return self.E @ x + self.N @ xi, True


@dataclass
class InterpolationDesign:
    """Off-line data of Algorithm 2: levels Σ1..Σm (only Σm unless nested), λ, W.

    ``levels[-1]`` is the full extended system Σm; ``levels[n-1]`` is Σn when nested.
    """

    plant: PolytopicSystem
    gains: tuple
    gammas: list
    lam: float
    W: Polytope
    levels: list
    storage: str
    lemma44: float
    X: Polytope | None = None  # the plant's constraint sets, kept so a saved design can be
    U: Polytope | None = None  # re-verified against (4.17) on load

    @property
    def top(self) -> Level:
        return self.levels[-1]

    @property
    def gamma_hat(self) -> float:
        return self.top.gamma

    @property
    def nested(self) -> bool:
        return len(self.levels) == len(self.gains) and len(self.gains) > 1

    def __repr__(self) -> str:
        g = [float(x) for x in self.gammas]
        gam = f"{min(g):.4g}..{max(g):.4g}" if len(set(g)) > 1 else f"{g[0]:.4g}"
        return (f"InterpolationDesign(m={len(self.gains)}, nx={self.plant.nx}, "
                f"levels={len(self.levels)}{' nested' if self.nested else ''}, "
                f"gamma_hat={self.gamma_hat:.6g}, gammas {gam}, lam={self.lam:g}, "
                f"storage={self.storage}, facets={self.top.S_hat.n_constraints})")

    def to_record(self) -> dict:
        """Plain data for saving (the extended systems and QP workspaces are rebuilt on load)."""
        return dict(plant=self.plant, gains=[np.asarray(K) for K in self.gains],
                    gammas=[float(g) for g in self.gammas], lam=self.lam, W=self.W,
                    storage=self.storage, lemma44=self.lemma44, X=self.X, U=self.U,
                    levels=[dict(n=lv.n, gamma=lv.gamma, P=lv.P, S_hat=lv.S_hat,
                                 set_result=lv.set_result) for lv in self.levels])

    @classmethod
    def from_record(cls, d: dict) -> InterpolationDesign:
        """Rebuild a saved design; every Ŝn is re-verified d-invariant and inside the
        constraints (4.17) (LPs) before use."""
        plant, gains = d["plant"], tuple(d["gains"])
        X, U = d.get("X"), d.get("U")
        levels = []
        for rec in d["levels"]:
            ext = extended_system(plant, gains[:int(rec["n"])])
            S = rec["S_hat"]
            eps = float(getattr(rec["set_result"], "eps", 1e-9))
            Xhat = None
            if X is not None and U is not None:
                Xhat = extended_constraints(ext, X, U, float(d["lam"]))
            viol = verify_d_invariant(S, ext.sigma, K=None, W=d["W"], X=Xhat)
            if not viol <= max(eps, 1e-9):
                raise InfeasibleError(
                    f"saved set of Σ{ext.m} is not d-invariant in the constraints (4.17) "
                    f"(violation {viol:.3g} > {eps:g})",
                    margin=-viol)
            lev = Level(ext, float(rec["gamma"]), np.asarray(rec["P"]), S, rec["set_result"])
            lev.qp = _ReducedQP(ext, lev.P, S)
            levels.append(lev)
        return cls(plant, gains, list(d["gammas"]), float(d["lam"]), d["W"], levels,
                   d["storage"], float(d["lemma44"]), X, U)


#: Relative tolerance of the gain order γ1 ≤ … ≤ γm: equal gains (or gains whose certified
#: bounds agree to the SDP accuracy, ~1e-9 relative) are in order.
GAIN_ORDER_RTOL = 1e-6


def check_gain_order(gammas) -> None:
    """Refuse gains that are not ordered by non-decreasing ℓ2 gain (4.7).

    Parameters
    ----------
    gammas : sequence of float
        The certified ℓ2 gains ``γ1..γm`` of ``K1..Km``.

    Raises
    ------
    ArgumentError
        Naming ``gains``, the first pair out of order, every γi, and the order to pass.

    Examples
    --------
    >>> check_gain_order([1.2, 1.2, 3.0])
    >>> try:
    ...     check_gain_order([3.0, 1.2])
    ... except ArgumentError as e:
    ...     print(str(e)[:38])
    gains are not ordered by their l2 gain
    """
    g = [float(x) for x in gammas]
    for i in range(1, len(g)):
        if g[i] < g[i - 1] * (1.0 - GAIN_ORDER_RTOL):
            order = sorted(range(len(g)), key=lambda j: g[j])
            raise ArgumentError(
                f"gains are not ordered by their l2 gain: γ(gains[{i}]) = {g[i]:.6g} < "
                f"γ(gains[{i - 1}]) = {g[i - 1]:.6g} (all γ: {[round(x, 6) for x in g]}). The "
                "thesis orders K1..Km by decreasing performance, γ1 ≤ … ≤ γm (4.7): K1 is the "
                f"controller Type3 falls back to. Pass them as gains[{order}] (not sorted "
                "silently: the order defines the nested levels and the split of x0)")


def _check_lam(lam) -> float:
    lam = positive_float(lam, "lam")
    if lam < 1.0:
        raise ArgumentError(f"lam must be ≥ 1 (Lemma 4.5), got {lam}")
    return lam


def _level(sys, gains, X, U, W, lam, storage, gammas, eps, steps: Steps | None = None) -> Level:
    ext = extended_system(sys, gains)
    steps = steps or Steps(None, "")
    label = f"Σ{ext.m} ({ext.m * ext.nx} states)"
    if storage == "remark41":
        g = remark41_gain(ext, X, U, lam)
        gamma, P = g.gamma, g.P
    else:
        from .extended import certified_l2_gain
        Ps = [certified_l2_gain(sys, K, X).P for K in ext.gains]
        gamma, P = lemma44_bound(gammas[:ext.m]), lemma44_storage(Ps)
    steps(f"{label}: storage P̂ ({storage}), γ̂ = {float(gamma):.6g}")
    H, h = extended_constraints(ext, X, U, lam)
    res = max_d_invariant_set(ext.sigma, K=None, X=(H, h), W=W, eps=eps,
                              progress=steps.algorithm1(label))
    steps(f"{label}: Ŝ has {res.set.n_constraints} facets after {res.iterations} passes "
          f"(converged={res.converged})")
    lev = Level(ext, float(gamma), P, res.set, res)
    lev.qp = _ReducedQP(ext, P, res.set)
    return lev


def interpolation_design(sys: PolytopicSystem, gains: Sequence, X, U, W, lam: float,
                         nested: bool = False, storage: str = "remark41",
                         eps: float = 1e-10, progress=False) -> InterpolationDesign:
    """Off-line part of Algorithm 2 (and of 4.6 when ``nested``).

    Parameters
    ----------
    sys : PolytopicSystem
        The discrete plant (4.1), or python-control / scipy.signal state-space models (see
        :func:`lpvctrl.systems.as_polytopic`; a plant for this design needs B1 and C, so
        convert with ``PolytopicSystem.from_statespace(models, nw=...)``).
    gains : sequence of (nu, nx) arrays or HinfDesign
        ``K1..Km`` (repeats allowed) in the order of the thesis (4.7): by non-decreasing
        certified ℓ2 gain, ``γ1 ≤ … ≤ γm`` — K1 the best performance, the controller Type3
        falls back to. Each must stabilize the plant (Lemma 4.3). Gains out of that order are
        **refused** (:class:`ArgumentError` listing the γi and the sorted order), not sorted:
        the order decides the nested levels Σ1..Σm of Type3 and the split of x0, so a silent
        reorder would change the controller (relative tolerance :data:`GAIN_ORDER_RTOL`).
    X, U, W : Polytope, (H, h) or symmetric bounds
    lam : float
        λ ≥ 1 of (4.17b).
    nested : bool
        Also build Σ1..Σ_{m−1} (needed by Type3).
    storage : {"remark41", "lemma44"}
        ``P̂`` from the LMI on Σ (Remark 4.1) or ``m·blkdiag(Pi)`` (Lemma 4.4).
    eps : float
        ε of Algorithm 1.
    progress : bool, rich Console or callable, optional
        ``True`` prints a line per step (rich, stderr): the ℓ2 gains of the gains, then per
        level Σn its storage, every pass of Algorithm 1 and the facets of Ŝn. A rich
        ``Console`` prints there, a callable receives each line. Default off; it never
        changes the design.

    Returns
    -------
    InterpolationDesign
    """
    steps = Steps(progress, "interpolation design")
    option(storage, "storage", ("remark41", "lemma44"))
    lam = _check_lam(lam)
    nested = flag(nested, "nested")
    eps = positive_float(eps, "eps")
    sys = as_polytopic(sys, "sys")
    ext = extended_system(sys, gains)  # validates shapes and stability
    # the sets before the (seconds-long) ℓ2 analyses of the gains
    Xp, Up = Polytope.coerce(X, sys.nx, "X"), Polytope.coerce(U, sys.nu, "U")
    Wp = Polytope.coerce(W, sys.nw, "W")
    steps(f"{ext.m} gains, nx = {sys.nx}: certified ℓ2 gains of the single loops …")
    gammas = gain_gammas(sys, ext.gains, X)
    check_gain_order(gammas)
    steps("γi = " + ", ".join(f"{g:.4g}" for g in gammas))
    ns = range(1, ext.m + 1) if nested else [ext.m]
    levels = [_level(sys, ext.gains[:n], X, U, Wp, lam, storage, gammas, eps, steps)
              for n in ns]
    return InterpolationDesign(sys, ext.gains, gammas, lam, Wp, levels, storage,
                               lemma44_bound(gammas), Xp, Up)


class InterpolatingController:
    """Interpolation-based constrained H∞ controller (Algorithm 2; Type1/Type2/Type3).

    Parameters
    ----------
    sys : PolytopicSystem
        The discrete plant (or python-control / scipy.signal models, see
        :func:`interpolation_design`).
    gains : sequence of (nu, nx) arrays or HinfDesign
        ``K1..Km`` (repeats allowed), ordered by non-decreasing ℓ2 gain (4.7); out of order
        is refused (see :func:`interpolation_design`).
    X, U, W : Polytope, (H, h) or symmetric bounds
        State, input and disturbance sets.
    lam : float
        λ ≥ 1 of (4.17b).
    mode : {"type1", "type2", "type3"}
        The on-line law of Algorithm 2 (step 3a, 3b, or 3b with the level drops of 4.6).
    design : InterpolationDesign, optional
        Reuse precomputed off-line data (must be nested for Type3).
    outside : {"raise", "type2"}
        Type1 only: when the update (4.20) leaves Ŝ (x_k ∉ S, or δ(k−1)/w(k−1) were not
        admissible), raise :class:`NotInSetError` (default) or fall back to the Type2 QP (4.21)
        at x_k (which raises :class:`NotInSetError` itself if x_k ∉ S). Fallbacks are counted
        in :attr:`type1_fallbacks`.
    storage : {"remark41", "lemma44"}
        ``P̂`` from the LMI on Σ (Remark 4.1) or ``m·blkdiag(Pi)`` (Lemma 4.4); checked but
        unused when ``design`` is given.
    progress : bool, rich Console or callable, optional
        Progress lines of the off-line design (see :func:`interpolation_design`); unused
        (but checked) when ``design`` is given. Default off.

    Raises
    ------
    ArgumentError
        Unknown ``mode``/``outside``/``storage``, ``lam < 1``, a ``design`` of the wrong type.
    DimensionError
        Wrong shapes or non-real/non-finite data (every on-line argument is validated; a
        failed call leaves the controller's state unchanged).
    NotInitializedError
        :meth:`step` or :meth:`storage` before :meth:`reset`.

    Examples
    --------
    An unstable scalar plant, a fast gain ``Ka`` and a slow one ``Kb``, ``|x| ≤ 5``,
    ``|u| ≤ 1``, ``|w| ≤ 0.1``:

    >>> sys = PolytopicSystem(A=[[[1.1]], [[1.2]]], B1=[[1.0]], B2=[[1.0]],
    ...                       C=[[1.0], [0.0]], D2=[[0.0], [1.0]], dt=1.0)
    >>> ic = InterpolatingController(sys, [[[-1.15]], [[-0.5]]], X=5, U=1, W=0.1, lam=2)
    >>> ic.contains([1.0]), ic.contains([4.0])
    (True, False)
    >>> xh = ic.reset([1.0])                 # split of x0 over the two gains, QP (4.19)
    >>> bool(abs(xh.sum() - 1.0) < 1e-9)     # Πx x̂0 = x0
    True
    >>> u = ic.step([1.0])
    >>> ic.last.mode, ic.last.certified, bool(abs(u[0]) <= 1.0)
    ('type2', True, True)
    """

    def __init__(self, sys: PolytopicSystem | None = None, gains: Sequence | None = None,
                 X=None, U=None, W=None, lam: float = 1.0, mode: str = "type2",
                 design: InterpolationDesign | None = None, storage: str = "remark41",
                 outside: str = "raise", progress=False):
        option(mode, "mode", MODES)
        Steps(progress, "interpolating controller")  # checked also when a design is given
        self.outside = option(outside, "outside", OUTSIDE)
        # checked also when a design is given (then it is unused): a bad value is never ignored
        option(storage, "storage", ("remark41", "lemma44"))
        if design is None:
            given = dict(sys=sys, gains=gains, X=X, U=U, W=W)
            missing = [k for k, v in given.items() if v is None]
            if missing:
                raise ArgumentError(f"{', '.join(missing)} missing: give sys, gains, X, U, W, "
                                    "lam (or a design)")
            design = interpolation_design(sys, gains, X, U, W, lam, nested=mode == "type3",
                                          storage=storage, progress=progress)
        elif not isinstance(design, InterpolationDesign):
            raise ArgumentError(f"design must be an InterpolationDesign, got "
                                f"{type(design).__name__}")
        if mode == "type3" and not design.nested and len(design.gains) > 1:
            raise ArgumentError("type3 needs a nested design (interpolation_design(nested=True))")
        self.design = design
        self.mode = mode
        self.plant = design.plant
        top = design.top.ext
        nx = self.plant.nx
        m = top.m
        # Type1 propagation (4.20) as one matrix product, x̂_k = Σ_j δ_j M_j x̂_{k−1} + T x_k with
        # M_j = (I − T Πx) Â_j and T = [I; …; I]/m. The estimated disturbance is taken as
        # v = (x_k − Πx Â(δ) x̂_{k−1})/m, which equals the printed (x_k − A x_{k−1} − B2 u_{k−1})/m
        # whenever Πx x̂_{k−1} = x_{k−1} and u_{k−1} = Σ K_i x̂ⁱ_{k−1}; but it keeps Πx x̂_k = x_k
        # to rounding at every step. The printed form propagates the rounding residual
        # Πx x̂ − x through the open-loop A(δ): on the unstable example |x| reached 5e14 after
        # 500 steps (tests/test_interpolation_controller.py::test_type1_long_run_no_drift).
        T = np.vstack([np.eye(nx)] * m) / m
        self._T = T
        self._L = self.plant.n_vertices
        self._Nhat = m * nx
        proj = np.eye(m * nx) - T @ np.hstack([np.eye(nx)] * m)
        self._M = np.vstack([proj @ Ah for Ah in top.sigma.A])
        self._Ku = [lv.ext.Pi_u_Khat for lv in design.levels]
        # Type1 membership test of the updated x̂ (no LP): A_Ŝ x̂ ≤ b_Ŝ + tol
        S = design.top.S_hat
        self._SA = np.asarray(S.A, dtype=float)
        self.set_tol = max(TYPE1_SET_TOL, design.top.eps)
        self._Sb_tol = np.asarray(S.b, dtype=float) + self.set_tol
        # the same data for the compiled step, transposed (its loops run down the columns):
        # [M_1; …; M_L]ᵀ, [A_Ŝ | −(b_Ŝ + tol)]ᵀ, (Πu K̂)ᵀ
        self._MT = np.ascontiguousarray(self._M.T, dtype=float)
        self._SAbT_tol = np.ascontiguousarray(np.hstack([self._SA, -self._Sb_tol[:, None]]).T)
        self._KuT_top = np.ascontiguousarray(np.asarray(top.Pi_u_Khat, dtype=float).T)
        self._m = float(m)
        self._xshape = (nx,)
        self._level_data = [(lv.n, float(lv.gamma)) for lv in design.levels]
        self._nu = self._KuT_top.shape[1]
        self._k = _kernels()
        self._k.warm_up()       # compiled (or loaded from numba's cache) now, not at a step
        #: The compiled step after the first (False: the interpreted step, same checks).
        self.compiled = True
        # the bounding boxes of the sets used on-line (2·nx LPs each), now rather than at the
        # first steps: the far-state test of every level, the Type3 pre-test of (4.26)
        for lev in design.levels if mode == "type3" else [design.top]:
            lev.box()
        self._S = None
        self.reset_state()

    @property
    def S(self) -> Polytope:
        """The region of applicability ``S = Πx Ŝ`` (4.18) as a :class:`Polytope` (cached).

        Computed once, on first use, by the 2-D sandwich projection of Ŝ (LPs; the outer
        polygon of a converged projection, within 1e-9 of the exact set). Shorthand for
        ``design.top.S_hat.projection(matrix=design.top.ext.Pi_x).polytope``; membership of
        one state is cheaper with :meth:`contains` (one LP, any nx).

        Returns
        -------
        Polytope
            In the plant's state space R^nx.

        Raises
        ------
        ArgumentError
            For a plant with ``nx != 2`` (the projection is implemented in 2-D only; use
            :meth:`contains` / :meth:`distance_to_S`).
        NotConvergedError
            If the projection did not converge (never returned unchecked).

        Examples
        --------
        >>> ic.S.contains(x0)                                   # doctest: +SKIP
        True
        """
        if self._S is None:
            if self.plant.nx != 2:
                raise ArgumentError(f"ic.S is available for nx = 2 (the projection of Ŝ is "
                                    f"2-D), this plant has nx = {self.plant.nx}: use "
                                    "ic.contains(x) or ic.distance_to_S(x)")
            res = self.design.top.region()
            if not res.converged:
                raise NotConvergedError(f"the projection of Ŝ onto S did not converge (gap "
                                        f"{res.gap:.3g})", result=res)
            self._S = res.polytope
        return self._S

    # ------------------------------------------------------------------ state
    def reset_state(self) -> None:
        """Forget the split, the level, the step counter and the event logs."""
        self.k = 0
        self.xhat = None
        self.level = len(self.design.levels) - 1
        self.drops: list[tuple[int, int, int]] = []
        self.relaxed_steps = 0
        self.type1_fallbacks = 0
        self._x_prev = None
        self._u_prev = None
        self._started = False
        self._delta_kept = None
        self._v, self._v_of = math.nan, None      # V̂ of the split _v_of, when already known
        self._last: StepRecord | tuple | None = None

    @property
    def last(self) -> StepRecord | None:
        """The :class:`lpvctrl.sim.StepRecord` of the last successful step (None before).

        Built when read: the step keeps its fields, so a loop that never reads the record
        does not pay for the (frozen dataclass) construction on the hot path.
        """
        r = self._last
        if type(r) is tuple:
            r = self._last = StepRecord(*r)
        return r

    @property
    def active(self) -> Level:
        """The active extended system (Σm, or Σr after Type3 drops)."""
        return self.design.levels[self.level]

    @property
    def n_active(self) -> int:
        """Number of gains of the active level (``m``, or ``r`` after Type3 drops)."""
        return self.active.n

    def __repr__(self) -> str:
        d = self.design
        state = "not reset" if self.xhat is None else f"k={self.k}, active Σ{self.n_active}"
        return (f"InterpolatingController(mode={self.mode!r}, m={len(d.gains)}, "
                f"nx={self.plant.nx}, gamma_hat={d.gamma_hat:.6g}, "
                f"facets={d.top.S_hat.n_constraints}, {state}, drops={len(self.drops)}, "
                f"relaxed={self.relaxed_steps})")

    def storage(self) -> float:
        """``V̂_r(x̂_k)`` of the active level at the current partition.

        Returns
        -------
        float
            ``x̂_kᵀ P̂_r x̂_k``.

        Raises
        ------
        NotInitializedError
            Before :meth:`reset`.
        """
        if self.xhat is None:
            raise NotInitializedError("call reset(x0) before storage()")
        return float(self.xhat @ self.active.P @ self.xhat)

    # ------------------------------------------------------------------ validation
    def _check_x(self, x, name: str) -> np.ndarray:
        """A finite real state of length nx (fast path for float64 vectors)."""
        nx = self.plant.nx
        # plain-Python tests on the few entries are ~10x cheaper than numpy reductions here
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (nx,) \
                and all(map(math.isfinite, x.tolist())):
            return x
        return as_vector(x, name, nx)

    def _simplex_ok(self, d) -> bool:
        """Whether ``d`` is a float64 array in the unit simplex (no error: the interpreted
        path decides about anything else, in its order of checks)."""
        if type(d) is np.ndarray and d.dtype == _F64 and d.shape == (self._L,):
            lst = d.tolist()
            return min(lst) >= -SIMPLEX_TOL and max(lst) <= 1.0 + SIMPLEX_TOL \
                and abs(sum(lst) - 1.0) <= SIMPLEX_TOL * max(1, self._L)
        return False

    def _check_delta(self, d) -> np.ndarray:
        """δ(k−1) in the unit simplex of R^L (fast path; NaN/inf fail the comparisons)."""
        if type(d) is np.ndarray and d.dtype == np.float64 and d.shape == (self._L,):
            lst = d.tolist()
            if min(lst) >= -1e-9 and abs(sum(lst) - 1.0) <= 1e-9 * max(1, self._L):
                return d
        return check_simplex(d, self._L, "delta_prev")

    def distance_to_S(self, x, level: Level | None = None) -> float:
        """Smallest uniform relaxation ``s`` of Ŝ's rows with ``x ∈ Πx Ŝ(s)`` (≤ 0 inside).

        One LP; ``inf`` for a state beyond :data:`FAR_OUTSIDE` times the size of S outside
        the bounding box of S (the LP would be ill-posed there).

        Parameters
        ----------
        x : (nx,) array_like
            The state.
        level : Level, optional
            The extended system whose Ŝ is used (default: the active one).

        Returns
        -------
        float
            The relaxation ``s`` (``<= 0`` inside S).
        """
        lev = level or self.active
        x = self._check_x(x, "x")
        if lev.is_far(x):
            return float("inf")
        return float(lev.S_hat.projection_violation(x, matrix=lev.ext.Pi_x))

    def contains(self, x) -> bool:
        """Whether ``x ∈ S`` (the region of applicability).

        Parameters
        ----------
        x : (nx,) array_like
            The state.

        Returns
        -------
        bool
            ``distance_to_S(x) <= 1e-9``.
        """
        return self.distance_to_S(x) <= 1e-9

    def _qp(self, lev: Level, x):
        if lev.is_far(x):
            return None, False
        xh, ok = lev.qp.solve(x)
        if not ok:
            xh, ok = lev.qp.solve(x, RELAX_TOL)
            if ok:
                self.relaxed_steps += 1
        return xh, ok

    def reset(self, x0) -> np.ndarray:
        """Step 1, QP (4.19). Returns ``x̂0``; raises :class:`NotInSetError` if ``x0 ∉ S``.

        Parameters
        ----------
        x0 : (nx,) array_like
            The initial state.

        Returns
        -------
        (m·nx,) ndarray
            The split ``x̂0`` with ``Πx x̂0 = x0``.

        Raises
        ------
        DimensionError
            ``x0`` of the wrong length, not real, or not finite.
        NotInSetError
            ``x0 ∉ S`` (``.distance`` as in :meth:`distance_to_S`).
        SolverError
            The QP failed although ``x0`` is in S up to the tolerance.
        """
        x0 = self._check_x(x0, "x0")
        self.reset_state()
        top = self.design.top
        xh, ok = (None, False) if top.is_far(x0) else top.qp.solve(x0)
        if not ok:
            d = self.distance_to_S(x0, top)
            if not d <= RELAX_TOL:
                raise NotInSetError(f"x0 = {x0.tolist()} is not in the region of applicability S "
                                    f"(distance {d:.3g}: rows of Ŝ violated by at least that)",
                                    distance=d)
            xh, ok = top.qp.solve(x0, RELAX_TOL)
            if not ok:
                raise SolverError("QP (4.19) failed although x0 is in S up to the tolerance")
        self.xhat = xh
        self._v, self._v_of = top.qp.v, xh
        self._x_prev = x0
        return xh

    # ------------------------------------------------------------------ on-line step
    def step(self, x, delta_prev=None, *, delta=None, rho=None, t=None) -> np.ndarray:
        """Control input ``u_k = Σ Ki x̂ⁱ_k`` (step 4) for the measured state ``x_k``.

        Two ways to give δ: ``delta_prev = δ(k−1)`` (the thesis's form), or, under the
        :class:`lpvctrl.sim.Controller` contract, ``delta = δ(k)`` at every step (the
        controller keeps it and uses it as δ(k−1) at the next step). ``rho``/``t`` are not
        used. The step's :class:`lpvctrl.sim.StepRecord` is :attr:`last`.

        Parameters
        ----------
        x : (nx,) array
            Measured state ``x_k``. At the first step after :meth:`reset` it should be ``x0``;
            another state gets its own split by QP (4.19) (u is never computed from the split
            of a different state).
        delta_prev : (L,) array or None
            ``δ(k−1)`` (Type1 needs it for k ≥ 1; Type2/3 do not use it, but a given value is
            still validated).
        delta : (L,) array, optional
            ``δ(k)``, the :class:`lpvctrl.sim.Controller` form (kept for the next step);
            not together with ``delta_prev``.
        rho, t : optional
            Accepted for the contract; not used.

        Returns
        -------
        (nu,) ndarray
            The input ``u_k``.

        Raises
        ------
        NotInitializedError
            Before :meth:`reset`.
        DimensionError
            ``x`` or ``delta_prev`` of the wrong length, not real or not finite.
        ArgumentError
            ``delta_prev`` outside the unit simplex; Type1 without ``delta_prev``.
        NotInSetError
            ``x_k ∉ S`` (Type2/3), or the Type1 update left Ŝ (``outside="raise"``). The
            controller's state is unchanged by a failed step.
        ArgumentError
            Both ``delta_prev`` and ``delta`` given.
        """
        if self.xhat is None:
            raise NotInitializedError("call reset(x0) before step()")
        t_start = time.perf_counter()
        # the compiled step takes contiguous float64 arrays (anything else: interpreted path)
        if self.compiled and self._started and type(x) is np.ndarray \
                and x.dtype == _F64 and x.shape == self._xshape and x.flags.c_contiguous:
            if delta is None:
                u = self._fast_step(x, delta_prev)
            elif delta_prev is None and self._simplex_ok(delta):
                # the Controller form: δ(k) is kept, the δ(k) of the last step is δ(k−1)
                u = self._fast_step(x, self._delta_kept)
                if u is not None:
                    self._delta_kept = delta
            else:
                u = None
            if u is not None:
                self._x_prev, self._u_prev = x, u
                n, gamma = self._level_data[self.level]
                self._last = (self.k, u, self.mode, True, time.perf_counter() - t_start,
                              gamma, (), {"level": n, "xhat": self.xhat})
                self.k += 1
                return u
        x = self._check_x(x, "x")
        if delta is not None:
            if delta_prev is not None:
                raise ArgumentError("give delta_prev = δ(k−1) or delta = δ(k), not both")
            delta_now = self._check_delta(delta)
            delta_prev = self._delta_kept
        fallbacks_before = self.type1_fallbacks
        if delta_prev is not None or (self.mode == "type1" and self._started):
            if delta_prev is None:
                raise ArgumentError("type1 needs the measured delta_prev = δ(k−1) at every "
                                    "step k ≥ 1")
            delta_prev = self._check_delta(delta_prev)
        if self._started:
            if self.mode == "type1":
                self._propagate(x, delta_prev)
            else:
                self.xhat = self._qp_or_raise(self.active, x)
        elif not np.array_equal(x, self._x_prev):
            # the first step at a state other than reset's x0: split x itself (4.19)
            self.xhat = self._qp_or_raise(self.design.top, x)
        if self.mode == "type3":
            self._performance_update(x)
        u = self._Ku[self.level] @ self.xhat
        self._x_prev, self._u_prev = x, u
        self._started = True
        if delta is not None:
            self._delta_kept = delta_now
        fb = (("the Type1 update left Ŝ: QP (4.21) at x_k instead",)
              if self.type1_fallbacks > fallbacks_before else ())
        lev = self.active
        self._last = StepRecord(self.k, u, self.mode, True, time.perf_counter() - t_start,
                                float(lev.gamma), fb, {"level": lev.n, "xhat": self.xhat})
        self.k += 1
        return u

    def _fast_step(self, x: np.ndarray, d) -> np.ndarray | None:
        """The compiled step (after the first): ``u``, or None to take the interpreted path.

        Does what the interpreted step does, with the same checks (x finite, δ in the simplex,
        the Type1 split in Ŝ, the QP's split in Ŝ and optimal); any failed check returns None
        before the controller's state is changed, and the interpreted path then decides —
        falls back, or raises the named error.
        """
        if d is None:
            if self.mode == "type1":
                return None
            d = _NO_DELTA
        elif not (type(d) is np.ndarray and d.dtype == _F64 and d.shape == (self._L,)
                  and d.flags.c_contiguous):
            return None
        if self.mode == "type1":
            xh, u = np.empty(self._Nhat), np.empty(self._nu)
            st, _ = self._k.type1_step(self._MT, self._SAbT_tol, self._KuT_top, self.xhat, x,
                                       d, self._m, SIMPLEX_TOL, xh, u)
            if st:
                return None
            self.xhat = xh
            return u
        level = self.level
        qp = self.design.levels[level].qp
        if not qp.use_laws:
            return None
        law, nA = qp.law
        xh, u = np.empty(qp.nh), np.empty(qp.nu)
        st, _, _, v = self._k.qp_law_step(law, qp.nh, qp.nu, nA, x, d, SIMPLEX_TOL, qp.tol,
                                          DUAL_TOL, xh, u)
        if st:
            return None
        qp.fast_solves += 1
        self.xhat = xh
        self._v, self._v_of = v, xh
        if self.mode == "type3" and level > 0:
            self._performance_update(x)
            if self.level != level:
                u = self._Ku[self.level] @ self.xhat
        return u

    def _storage_now(self, lev: Level) -> float:
        """``V̂(x̂_k)`` of the current split at ``lev`` (known from its QP, else computed)."""
        if self._v_of is self.xhat and self._v == self._v:
            return self._v
        return float(self.xhat @ lev.P @ self.xhat)

    @staticmethod
    def _storage_of(lev: Level, xh: np.ndarray) -> float:
        """``V̂(x̂)`` of a split just returned by ``lev.qp.solve`` (the fast path has it)."""
        v = lev.qp.v
        return v if v == v else float(xh @ lev.P @ xh)

    def _qp_or_raise(self, lev: Level, x: np.ndarray) -> np.ndarray:
        xh, ok = self._qp(lev, x)
        if ok:
            self._v, self._v_of = lev.qp.v, xh
        if not ok:
            d = self.distance_to_S(x, lev)
            raise NotInSetError(f"x_k = {x.tolist()} left S at step {self.k} (distance "
                                f"{d:.3g}); was the disturbance outside W?", distance=d)
        return xh

    def _propagate(self, x, d):
        # (4.20) with the estimated disturbance folded into M and T (see __init__)
        xh = d @ (self._M @ self.xhat).reshape(self._L, self._Nhat) + self._T @ x
        # Lemma 4.5 holds only while x̂ ∈ Ŝ: check the rows (NaN-safe form: max is NaN then)
        if (self._SA @ xh - self._Sb_tol).max() <= 0.0:
            self.xhat = xh
            return
        viol = float(np.max(self._SA @ xh - self._Sb_tol + self.set_tol))
        if self.outside == "type2":
            self.xhat = self._qp_or_raise(self.design.top, x)
            self.type1_fallbacks += 1
            return
        raise NotInSetError(
            f"x_k = {x.tolist()}: the Type1 update (4.20) left Ŝ at step {self.k} (largest row "
            f"violation {viol:.3g} > {self.set_tol:g}); x_k is outside S or delta_prev/w(k−1) "
            "were not admissible. No input is returned (outside='type2' falls back to QP "
            "(4.21))", distance=viol if np.isfinite(viol) else float("inf"))

    def _performance_update(self, x):
        """Lemma 4.6: drop controllers while (4.26) is feasible and (4.22) holds."""
        while self.level > 0:
            cur = self.active
            if self.level > 1:
                # direct drop to Σ1 (the best controller): Lemma 4.6's proof holds verbatim for
                # any n < r with γ̂n ≤ γ̂r and V̂n ≤ V̂r; for Σ1 the "QP" is a membership test
                best = self.design.levels[0]
                xh1, ok1 = (None, False) if best.outside_box(x) else best.qp.solve(x)
                if ok1:
                    v1, v_cur = self._storage_of(best, xh1), self._storage_now(cur)
                    if v1 <= v_cur * (1.0 + DROP_RTOL):
                        self.drops.append((self.k, cur.n, best.n))
                        self.level = 0
                        self.xhat = xh1
                        self._v, self._v_of = v1, xh1
                        return
            lower = self.design.levels[self.level - 1]
            if lower.outside_box(x):
                return                        # x ∉ S_{r−1}: (4.26) infeasible, no LP/QP needed
            xh, ok = lower.qp.solve(x)
            if not ok:
                return
            v_low, v_cur = self._storage_of(lower, xh), self._storage_now(cur)
            if v_low <= v_cur * (1.0 + DROP_RTOL):
                self.drops.append((self.k, cur.n, lower.n))
                self.level -= 1
                self.xhat = xh
                self._v, self._v_of = v_low, xh
            else:
                return
