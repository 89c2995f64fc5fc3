"""MPC for uncertain piecewise-polytopic LPV systems: Theorem 3.5, Proposition 3.1, policy (3.29).

The plant (3.21a) is ``x+ = A(ρ)x + B(ρ)u + Bp p``, ``q = Cq x + Dqu u``, ``p = ∆q`` with
``A(ρ), B(ρ)`` interpolating corner models inside the cells ``P_i`` of a partition of Θ and
``S`` the set of admissible cell transitions (3.30). At every sample the SDP (3.31)

* variables ``Q_i ≻ 0`` (one per cell), ``G_j`` (free, one per cell), ``Y_ij`` and
  ``Λ_ij = diag(λ_ij1 I_n1, …) ≻ 0`` (one per pair ``(i, j) ∈ S``, ``Λ_ij`` shared by the
  vertices of ``Ω_j``) and ``γ``;
* (3.31b) ``[[1, xᵀ], [x, Q_ℓ]] ⪰ 0`` with ``ℓ`` the cell of ρ(k−1);
* (3.31c) for every ``(i, j) ∈ S`` and every vertex ``[A, B]`` of ``Ω_j``::

      [[G_j + G_jᵀ − Q_i,  ·,   ·,   ·,   ·              ],
       [R^½ Y_ij,          γI,  ·,   ·,   ·              ],
       [Q1^½ G_j,          0,   γI,  ·,   ·              ],
       [Cq G_j + Dqu Y_ij, 0,   0,   Λ_ij, ·             ],
       [A G_j + B Y_ij,    0,   0,   0,   Q_j − Bp Λ_ij Bpᵀ]] ⪰ 0

  (``G_j + G_jᵀ − Q_i`` replaces ``G_jᵀ Q_i⁻¹ G_j`` by the bound (3.41));
* input constraint (3.42) ``[[G_j + G_jᵀ − Q_i, Y_ijᵀ], [Y_ij, u²max I]] ⪰ 0`` for every pair
  (Euclidean bound; a vector ``u_max`` gives the componentwise form with a symmetric ``X_ij``,
  ``X_ij,hh ≤ u²max,h``, as in (3.15));
* output constraint by the **corrected** (3.43) (docs/piecewise_mpc.md; the printed form uses
  ``Q_i`` and ``A Q_i + B Y_ij``, inconsistent with ``F = Y_ij G_j⁻¹``)::

      [[y²max (G_j + G_jᵀ − Q_i), ·,   ·                    ],
       [Cq G_j + Dqu Y_ij,        T̃_ij, ·                    ],
       [C (A G_j + B Y_ij),       0,   I − C Bp T̃_ij Bpᵀ Cᵀ]] ⪰ 0

  with ``T̃_ij = diag(t̃_1 I_n1, …) ≻ 0`` a decision variable, one per pair and shared by the
  vertices of ``Ω_j`` (one output row per LMI when ``y_max`` is a vector).

is minimized in γ; the policy (3.29) applies ``u = F_ij x``, ``F_ij = Y_ij G_j⁻¹``, when
ρ(k−1) ∈ P_i and ρ(k) ∈ P_j; ``P_i = γ Q_i⁻¹`` (3.32) and the upper bound of the cost is
``V(x_k) = x_kᵀ P_ℓ x_k ≤ γ``.

Decisions where the thesis is silent (also in docs/piecewise_mpc.md)
------------------------------------------------------------------
* **Time k = 0**: ρ(−1) = ρ(0), so ``ℓ`` is the cell of ρ(0).
* **Tie rule on cell boundaries**: the cell ``ℓ`` of ρ(k−1) is the cell that was *used* as
  ``j`` at the previous sample (so the Lyapunov chain ``V_ℓ(x_k) ≤ V_i(x_{k−1})`` of the proof
  of Theorem 3.6 is the one the controller actually certified). The cell ``j`` of ρ(k) is chosen
  among the cells containing ρ(k) (tolerance :data:`lpvctrl.systems.CELL_TOL`): ``ℓ`` itself if
  it contains ρ(k) (no needless switch, as :meth:`Partition.locate` with ``previous=``), else
  the lowest index ``j`` with ``(ℓ, j) ∈ S``. A ρ(k) with no such cell is a transition outside
  ``S``: :class:`~lpvctrl.errors.NotInSetError` (the guarantees of Theorem 3.6 do not cover it).
* **Build once**: one cvxpy problem; ``x``, the one-hot selector of ``Q_ℓ`` in (3.31b) and the
  normalized bounds are Parameters (DPP), so a new sample re-solves without
  re-canonicalization.
* **Normalization**: the SDP is solved at ``x̂ = x/s``, ``s = ‖x‖₂``.
  With ``(Q, G, Y, Λ, T̃, γ) = s²·(Q̂, Ĝ, Ŷ, Λ̂, T̂, γ̂)`` every LMI is congruent to the original
  one up to a positive factor, the bounds become ``u_max/s`` and ``y_max/s``, and the gains
  ``F = Y G⁻¹`` are unchanged; the Jacobi-scaled certificate margins are identical. Without it
  the problem is badly scaled both at tiny and at large states. For small states the bounds
  are evaluated at ``s_b = max(s, BOUND_SCALE_FLOOR·min(u_max))`` instead of ``s``: the bounds
  ``u_max/s_b ≤ u_max/s`` (and ``y_max/s_b``) are *tighter*, and they enter the LMIs only as
  ``+(u_max/s)²·I``, ``+(1/s²)·I`` on diagonal blocks, so a point that is certified with them
  satisfies the true LMIs too; it is optimal whenever they are inactive, which is what makes
  a state small (measured on the vehicle case: within 4e-5 of Clarabel's optimum of the same
  problem, where Clarabel on the true bounds ``(u_max/s)² ≥ 10⁴`` returned γ up to 135× too
  large). A state with ``‖x‖ ≤ x_tol`` keeps the last certified solution (``u = F x ≈ 0``).
* **Backends**: ``backend="ipm"`` solves with the dense IPM on the LMI data of the same
  family (evaluated at unit vectors once) and falls back to the cvxpy path below whenever its
  point is not certified (counted in ``n_fallbacks``).
  ``backend="cvxpy"`` (default) runs the cvxpy path only.
* **Solver ladder**: Clarabel at 1e-8, then without chordal decomposition, then with a looser
  gap and more regularization (each attempt certified); all failing = a fault.
* **Certificate**: every LMI ((3.31b), each (3.31c) vertex LMI, (3.42), (3.43)) is re-evaluated
  in numpy at the returned numbers by :func:`lpvctrl.lmi.core.certify`, with ``Q_i``, ``Λ_ij``
  and ``T̃_ij`` strictly positive definite. A solution failing it is never used. The cvxpy
  problem and the certificate get their blocks from the same builders of
  :mod:`lpvctrl.mpc.constraints` (through :meth:`PiecewiseMPC._lmi_family`). On-line the
  certificate evaluates them with their batched twins (``constraints.piecewise_*_lmis``: one
  stacked evaluation per family, the same entries as ``sym_block_np`` of the builders) into
  the packed data of the exact bound (:meth:`PiecewiseMPC._packed_lmis`, layout and γ̂
  coefficient cached): an evaluation from the model matrices (the corner models stacked
  once) and the point, never from the IPM's ``F0``/``F_p``.
* **Faults**: when a solve is infeasible, fails its certificate, raises, or exceeds
  ``deadline`` seconds, :meth:`PiecewiseMPC.step` keeps the last certified solution (its gains
  stay feasible by Theorem 3.6), records a :class:`FaultEvent` and continues. With no certified
  solution yet, the error propagates (an infeasible initial state is an
  :class:`~lpvctrl.errors.InfeasibleError` carrying the solver status); a late first solution
  is used (there is nothing to fall back on) and its lateness recorded.
* **Fault outside the kept ellipsoid**: the kept gains certify the input bound only for
  ``xᵀQ_ℓ⁻¹x ≤ 1``. If the state lies outside (e.g. a solve fails right after a reference
  step), the kept gain is applied to the radial projection ``x/√(xᵀQ_ℓ⁻¹x)`` so the bound
  still holds; this is recorded as a fault of kind ``"outside"``.
* **Weights**: ``Q1 ⪰ 0`` (semidefinite allowed; only its range enters (3.31c)), ``R ≻ 0``.
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .._validation import (
    MAX_SQUARABLE,
    as_matrix,
    as_vector,
    positive_float,
    real_number,
    solver_list,
    solver_options,
)
from ..errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    LpvError,
    NotInSetError,
    SolverError,
)
from ..lmi.core import (
    Certificate,
    PackedLayout,
    _sym_block_np_many,
    certify,
    deflate_packed,
    deflated,
    deflated_build,
    diagonal_coefficient,
    exact_bound,
    solve_verified,
    sym_block,
    warm_up_certificate,
)
from ..lmi.ipm import USABLE as IPM_USABLE
from ..lmi.ipm import solve_lmi
from ..lmi.ipm import warm_up as warm_up_ipm
from ..sim import StepRecord
from ..systems import CELL_TOL, PiecewisePolytopicSystem
from . import constraints as cons
from .cold_starts import COLD_START_JUMP, ColdStartTable, start_distance, template_states
from .piecewise_dense import PiecewiseDense

#: Margin imposed inside the normalized SDP (``M ⪰ margin·I``, ``≥ margin`` on the diagonal
#: bound); it keeps the solver's point strictly inside the cone, so that its residuals do not
#: fail the certificate. It is absolute, and what it costs γ̂ is ``margin·Σ_j tr Z_j`` (the
#: dual's sensitivity): on the vehicle case's 200 benchmark states ``Σ tr Z`` reached 5e5
#: (a near-singular (3.31c) of another transition), so 1e-6 cost γ̂ a median 0.9 % and up to
#: all of it (the certified γ 2.5× the margin-free minimum), 1e-9 at most 5e-4
#: (docs/piecewise_mpc.md).
PW_MARGIN = 1e-9
#: The margin of the last attempts, when no point solved at ``margin`` passes the
#: certificate (both backends; the former default).
PW_MARGIN_ROBUST = 1e-6
#: The normalized bounds are evaluated at ``s_b = max(‖x‖, BOUND_SCALE_FLOOR·min(u_max))``:
#: ``(u_max/s_b)² ≤ 1e4`` keeps the (3.42)/(3.43) data O(1) for every state (module docstring).
BOUND_SCALE_FLOOR = 1e-2
#: Smallest state scale ``s`` (:data:`lpvctrl.mpc.constraints.STATE_SCALE_MIN`).
STATE_SCALE_MIN = cons.STATE_SCALE_MIN
_U = np.finfo(float).eps / 2
#: First-attempt solver options (moderate accuracy; the certificate decides).
_FAST_OPTS = {"CLARABEL": dict(tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8, max_iter=200)}
#: Retry ladder after a failed/uncertified first attempt (measured on the vehicle case: a
#: solve that ends "optimal_inaccurate" with chordal decomposition usually certifies without).
_RETRY_OPTS = (
    {"CLARABEL": dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, max_iter=300,
                      chordal_decomposition_enable=False)},
    {"CLARABEL": dict(tol_gap_abs=1e-7, tol_gap_rel=1e-7, tol_feas=1e-9, max_iter=300,
                      static_regularization_constant=1e-7)},
)

#: Tolerances of the dense IPM fast path (equilibrated problem; the certificate decides
#: feasibility, these how close γ is to its minimum): relative gap 1e-4, primal residual
#: 1e-10 — below the margin :data:`PW_MARGIN` = 1e-9, which a residual of 1e-8 consumed
#: (on a 2-state test system 20 of 160 warm solves ended `optimal` 2e-9 … 1.5e-8 outside
#: the certificate's cone, none at 1e-10; on the vehicle 12.05 instead of 11.86 iterations)
#: — dual residual 1e-6, ``optimal_inaccurate`` within 10× (the rule of
#: :data:`lpvctrl.mpc.kothare.IPM_OPTS`, docs/lmi.md).
IPM_OPTS = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-4, tol_feas=1e-10, tol_dres=1e-6, loose=10.0,
                exact_updates=True,
                max_iter=60)
#: ``warm_start=True``: start from the previous IPM point's z and (``IPM_WARM_DUAL``) its dual
#: Z, shifted into the interior by ``IPM_WARM_SHIFT`` = (slack, dual) in equilibrated units.
#: The 200 states of ``piecewise_mpc_vehicle_step``, replayed in order (docs/lmi.md): cold
#: 42.5 iterations (median, p99 55); z and Z with shifts 1e-2 and the former gap 1e-6 30
#: (p99 41); z alone 35; shifts 1e-3 with the gap 1e-4 21 (p99 38). The shifts are balanced
#: block by block (``solve_lmi``'s default ``shift_rule="balanced"``): from the kept iterate
#: below 11.86 iterations (mean) instead of 12.62 with one shift for every block.
IPM_WARM_DUAL = True
IPM_WARM_SHIFT = (1e-3, 1e-3)
#: Centering rule of a warm-started solve: Mehrotra's exponent (the vehicle loops: 21 → 18
#: iterations, p99 38 → 33; docs/lmi.md), SDPT3's from the cold start.
IPM_WARM_CENTERING = "mehrotra"
#: The warm start of the next sample is the last iterate of this solve whose gap is still
#: ``≥ IPM_WARM_KEEP·max(1, |cᵀz|)`` (:func:`lpvctrl.lmi.ipm.solve_lmi`'s ``keep_rel_gap``),
#: not the solution: None keeps the solution.
IPM_WARM_KEEP = 0.3

__all__ = [
    "FaultEvent",
    "PiecewiseMPC",
    "PiecewiseSolution",
    "count_lmis",
    "psd_factor",
]


class _CertLayout:
    """The packed layout of a :class:`PiecewiseMPC` certificate, built once per problem.

    The matrices are grouped by constraint family, each family one contiguous run of blocks
    of one size in the flat vector (row-major, :func:`lpvctrl.lmi.core._pack`): (3.31b),
    ``Q_i ≻ 0``, ``Λ_ij ≻ 0``, (3.31c), (3.42), its diagonal bound, ``T̃_ij ≻ 0``, (3.43). It
    holds the index arrays that gather the per-pair / per-vertex data of each family, the
    stacked corner models, and the coefficient of γ̂ in this layout.

    Parameters
    ----------
    mpc : PiecewiseMPC
        The problem.
    ref : dict
        Its :meth:`PiecewiseMPC._numeric_lmis` at some point (names, order and sizes).
    coef : dict
        The coefficient of γ̂ (:meth:`PiecewiseMPC._gamma_coefficient`).
    """

    def __init__(self, mpc: PiecewiseMPC, ref: dict, coef: dict):
        part, sys_ = mpc.sys.partition, mpc.sys
        S = mpc.S
        self.pair_i = np.array([i for i, _ in S], dtype=np.int64)
        self.pair_j = np.array([j for _, j in S], dtype=np.int64)
        groups: dict[str, list[str]] = {"3.31b": ["3.31b"],
                                        "Q": [f"Q{i}>0" for i in range(sys_.n_cells)]}
        if mpc._has_unc:
            groups["Lam"] = [f"Lam{i}{j}>0" for (i, j) in S]
        v_pair, v_corner, vnames = [], [], []
        for p, (i, j) in enumerate(S):
            for v, c in enumerate(part.cells[j].corner_ids):
                v_pair.append(p)
                v_corner.append(c)
                vnames.append(f"3.31c[{i},{j}]v{v}")
        groups["3.31c"] = vnames
        self.v_pair = np.array(v_pair, dtype=np.int64)
        self.v_i, self.v_j = self.pair_i[self.v_pair], self.pair_j[self.v_pair]
        self.A_v = np.array([sys_.A_corner[c] for c in v_corner], dtype=float)
        self.B_v = np.array([sys_.B_corner[c] for c in v_corner], dtype=float)
        groups["3.42"] = [f"3.42[{i},{j}]" for (i, j) in S]
        if np.ndim(mpc.u_max):
            groups["3.42diag"] = [f"3.42diag[{i},{j}]" for (i, j) in S]
        if mpc.y_max is not None:
            rows = mpc._output_rows()
            self.t_keys = [(i, j, r) for (i, j) in S for r in range(len(rows))]
            if mpc._has_unc:
                groups["T"] = [f"T{i}{j}_{r}>0" for (i, j, r) in self.t_keys]
            o_pair, o_t, o_corner, c_o, y2_o, onames = [], [], [], [], [], []
            for p, (i, j) in enumerate(S):
                for r, (Cr, yb) in enumerate(rows):
                    for v, c in enumerate(part.cells[j].corner_ids):
                        o_pair.append(p)
                        o_t.append(p * len(rows) + r)
                        o_corner.append(c)
                        c_o.append(Cr)
                        y2_o.append(yb ** 2)   # the builder's y_max ** 2
                        onames.append(f"3.43[{i},{j}]r{r}v{v}")
            groups["3.43"] = onames
            self.o_pair = np.array(o_pair, dtype=np.int64)
            self.o_t = np.array(o_t, dtype=np.int64)
            self.A_o = np.array([sys_.A_corner[c] for c in o_corner], dtype=float)
            self.B_o = np.array([sys_.B_corner[c] for c in o_corner], dtype=float)
            self.c_o = np.array(c_o, dtype=float)
            self.y2_o = np.array(y2_o, dtype=float)
        names = [n for g in groups.values() for n in g]
        if sorted(names) != sorted(ref):   # pragma: no cover - a family added without its twin
            raise RuntimeError("the packed certificate layout does not match _lmi_family")
        # the packed layout and the coefficient of γ̂ in it (lpvctrl.lmi.core.PackedLayout)
        self.packed = PackedLayout({n: ref[n] for n in names}, coef, mpc._strict_names())
        self.names, self.sizes, self.offs = names, self.packed.sizes, self.packed.offs
        self.total = self.packed.total
        self._slices = {}
        k = 0
        for g, members in groups.items():
            n = int(self.sizes[k])
            o = int(self.offs[k])
            self._slices[g] = (o, len(members), n)
            k += len(members)
        self._order = list(ref)   # the family order of _numeric_lmis

    def view(self, data: np.ndarray, group: str) -> np.ndarray:
        """The (count, n, n) view of one family's blocks in the packed vector ``data``."""
        o, cnt, n = self._slices[group]
        return data[o:o + cnt * n * n].reshape(cnt, n, n)

    def family_order(self, cert: Certificate) -> Certificate:
        """``cert`` with its matrices in the order of :meth:`PiecewiseMPC._lmi_family`."""
        m, p = cert.margins, cert.proven
        return Certificate({n: m[n] for n in self._order}, {n: p[n] for n in self._order},
                           cert.strict)


def _absolute_values(vals: dict, abs_Y: dict | None = None) -> dict:
    """The point of :meth:`PiecewiseMPC._numeric_abs`: ``−|Q|``, ``|G|``, ``|Y|`` (or
    ``abs_Y``, the bound of a computed ``Y = F G``), ``|λ|``, ``−|X|``, ``−|t|`` and ``γ̂ = 0``
    (the signs that make every computed entry ± a sum of absolute values)."""
    return dict(Q=[-np.abs(q) for q in vals["Q"]], G=[np.abs(gv) for gv in vals["G"]],
                Y=(abs_Y if abs_Y is not None
                   else {p: np.abs(y) for p, y in vals["Y"].items()}),
                lam={p: np.abs(v) for p, v in vals["lam"].items()},
                X={p: -np.abs(v) for p, v in vals["X"].items()},
                t={k: -np.abs(v) for k, v in vals["t"].items()}, g=0.0)


def psd_factor(M: np.ndarray, name: str, strict: bool) -> np.ndarray:
    """A factor ``L`` with ``LᵀL = M`` (rows only for the non-zero eigenvalues).

    The same as :func:`lpvctrl.mpc.constraints.psd_sqrt` with ``factor=True`` (one validation
    rule for every MPC weight).

    Parameters
    ----------
    M : (n, n) array
        Symmetric weight.
    name : str
        Used in error messages.
    strict : bool
        Require ``M ≻ 0`` (``R``) instead of ``M ⪰ 0`` (``Q1``).

    Raises
    ------
    ArgumentError
        If ``M`` is not symmetric or not (semi)definite.
    """
    return cons.psd_sqrt(M, name, definite=strict, factor=True)


@dataclass(frozen=True)
class PiecewiseSolution:
    """A certified solution of (3.31) at one state.

    Attributes
    ----------
    F : dict
        ``F[(i, j)] = Y_ij G_j⁻¹`` for every ``(i, j) ∈ S`` (3.32).
    Q, G : tuple of arrays
        ``Q_i`` and ``G_j`` per cell.
    gamma : float
        The certified γ — the exact smallest value the returned ``Q, G, Y, Λ`` provably
        satisfy; ``V(x) = xᵀ P_ℓ x ≤ γ`` with ``P_i = γ Q_i⁻¹``.
    gamma_solver : float
        The solver's γ.
    ell : int
        The cell of ρ(k−1) used in (3.31b).
    x : array
        The state the problem was solved at.
    status, solver : str
        ``solver`` is ``"IPM"`` (dense fast path) or the cvxpy solver's name.
    solve_time, wall_time : float
        The solver's own time and the wall time of the verified solve, s.
    certificate : Certificate
    margin : float
        The margin ``M ⪰ margin·I`` of the SDP this point solved (:attr:`PiecewiseMPC.margins`).
    """

    F: dict
    Q: tuple
    G: tuple
    gamma: float
    ell: int
    x: np.ndarray
    status: str
    solver: str
    solve_time: float
    wall_time: float
    certificate: Certificate
    gamma_solver: float = np.nan
    margin: float = np.nan

    @property
    def P(self) -> tuple:
        """``P_i = γ Q_i⁻¹`` (3.32)."""
        return tuple(self.gamma * np.linalg.inv(q) for q in self.Q)

    def V(self, x, cell: int) -> float:
        """Upper bound ``xᵀ P_cell x`` of the cost-to-go (3.28)."""
        x = np.asarray(x, dtype=float)
        return float(self.gamma * x @ np.linalg.solve(self.Q[cell], x))

    def __repr__(self) -> str:
        return (f"PiecewiseSolution(cells={len(self.Q)}, pairs={len(self.F)}, ell={self.ell}, "
                f"gamma={self.gamma:.6g}, status={self.status}, solver={self.solver}, "
                f"certificate {'ok' if self.certificate.ok else 'FAILED'}, "
                f"wall_time={self.wall_time:.3g} s)")


@dataclass(frozen=True)
class FaultEvent:
    """A sample at which the last certified solution was kept."""

    k: int
    kind: str  # "infeasible", "solver", "deadline", "error", "outside"
    message: str


def count_lmis(pw_sys: PiecewisePolytopicSystem) -> dict:
    """Number of matrix inequalities of (3.31b)/(3.31c), (3.42) for a system.

    (3.31b) is one LMI (on ``Q_ℓ``); (3.31c) is one LMI per pair of ``S`` and vertex of
    ``Ω_j``; (3.42) is one per pair.
    """
    cells = pw_sys.partition.cells
    n31c = sum(len(cells[j].corner_ids) for (_, j) in pw_sys.transitions)
    return {"3.31b": 1, "3.31c": n31c, "3.42": len(pw_sys.transitions),
            "3.31b+3.31c": 1 + n31c, "pairs": len(pw_sys.transitions)}


class PiecewiseMPC:
    """Robust MPC for uncertain piecewise-polytopic LPV systems, Theorem 3.5 / Prop. 3.1.

    Parameters
    ----------
    pw_sys : PiecewisePolytopicSystem
        The model (3.21a) with its partition, corner models, uncertainty (``Bp, Cq, Dqu,
        blocks``; optional) and transition set ``S``.
    Q1 : (nx, nx) array
        State weight, ``Q1 ⪰ 0``.
    R : (nu, nu) array
        Input weight, ``R ≻ 0``.
    u_max : float or (nu,) array
        Scalar: Euclidean bound ``‖u‖₂ ≤ u_max`` (3.42). Vector: componentwise ``|u_h| ≤
        u_max[h]``. Must be positive.
    y_max : float or (ny,) array, optional
        Output bound by the corrected (3.43) on the predicted outputs ``y(k+l|k)``, ``l ≥ 1``
        (as in the proof (3.47)): scalar = Euclidean ``‖y‖₂ ≤ y_max``; vector = one bound per
        row of ``C``.
    C_y : (ny, nx) array, optional
        Constrained output matrix (default ``pw_sys.C``); required with ``y_max``.
    solvers : list of str, optional
        Solver path (default ``["CLARABEL"]``: an SCS fallback with tight tolerances takes
        seconds per sample).
    x_tol : float
        In :meth:`step`, a state with ``‖x‖₂ ≤ x_tol`` keeps the last certified solution
        (``u = F x ≈ 0``; ``x ≈ 0`` lies in every certified ellipsoid) instead of solving a
        degenerate problem.
    deadline : float, optional
        Wall-time budget of one solve in :meth:`step`; a slower solve counts as a fault.
    solver_opts : dict, optional
        Per-solver option overrides, ``{"CLARABEL": {...}}`` (see
        :func:`lpvctrl.lmi.core.solve_verified`).
    backend : {"cvxpy", "ipm"}
        ``"ipm"``: every solve first runs the dense IPM of :mod:`lpvctrl.lmi.ipm` on LMI data
        cached at construction (:class:`~lpvctrl.mpc.piecewise_dense.PiecewiseDense`, from
        :meth:`_lmi_family`); its point goes through the same certificate, and a point that
        fails it (or an IPM that does not converge) falls back to the cvxpy/Clarabel path
        (counted in :attr:`n_fallbacks`, reasons in :attr:`ipm_log`). ``"cvxpy"``: the
        cvxpy/Clarabel path only.
    warm_start : bool
        With ``backend="ipm"``, start the IPM from the previous IPM solution, primal and dual
        (:data:`IPM_WARM_DUAL`; on the vehicle loops 18 instead of 28 iterations, median;
        the primal alone did not help, docs/lmi.md).
    margin : float
        Margin ``M ⪰ margin·I`` imposed inside the normalized SDP, ``> 0`` (default
        :data:`PW_MARGIN` = 1e-9; it keeps the solver's point strictly feasible for the
        certificate and costs γ̂ ``margin·Σ tr Z``). When no point solved with it passes the
        certificate, both backends try again with :data:`PW_MARGIN_ROBUST` = 1e-6 if that is
        larger (:attr:`margins`).

    Raises
    ------
    DimensionError
        Wrong-size weights or bounds, an empty transition set.
    ArgumentError
        ``pw_sys`` not a PiecewisePolytopicSystem; indefinite weights, non-positive bounds (or
        bounds whose square overflows), ``y_max`` without an output matrix or ``C_y`` without
        ``y_max``, a ``deadline`` or ``x_tol`` that is not positive, an unknown ``backend``;
        non-numbers where numbers are expected (``u_max="1"``, ``deadline=True``,
        ``x_tol=None``), ``margin`` not positive, ``solvers`` not a list of installed solver
        names, ``solver_opts`` not a dict of option dicts.

    Examples
    --------
    A scalar plant whose pole moves from 1.1 to 1.3 across Θ = [0, 1] (two cells):

    >>> part = Partition.grid_1d([0.0, 0.5, 1.0])
    >>> pw = PiecewisePolytopicSystem(part, [([[1.1]], [[1.0]]), ([[1.2]], [[1.0]]),
    ...                                      ([[1.3]], [[1.0]])], dt=0.1)
    >>> mpc = PiecewiseMPC(pw, Q1=[[1.0]], R=[[1.0]], u_max=2.0)
    >>> mpc.reset([1.0])
    >>> u = mpc.step([1.0], rho=0.2)
    >>> mpc.last.mode, mpc.last.certified, bool(abs(u[0]) <= 2.0)
    ('fresh', True, True)
    >>> bool(abs(1.1 + u[0]) < 1)               # the input contracts the state
    True
    """

    def __init__(self, pw_sys: PiecewisePolytopicSystem, Q1, R, u_max, y_max=None, C_y=None,
                 solvers=None, deadline: float | None = None, solver_opts: dict | None = None,
                 x_tol: float = 1e-9, margin: float = PW_MARGIN, backend: str = "cvxpy",
                 warm_start: bool = True):
        if not isinstance(pw_sys, PiecewisePolytopicSystem):
            raise ArgumentError("pw_sys must be a PiecewisePolytopicSystem")
        # the options of the wrong kind first, before any matrix work
        solvers = solver_list(solvers, "solvers")
        solver_opts = solver_options(solver_opts, "solver_opts")
        if deadline is not None:
            deadline = real_number(deadline, "deadline")
        x_tol = real_number(x_tol, "x_tol")
        margin = positive_float(margin, "margin")
        self.sys = pw_sys
        nx, nu = pw_sys.nx, pw_sys.nu
        self.nx, self.nu = nx, nu
        self.Q1 = as_matrix(Q1, "Q1", (nx, nx))
        self.R = as_matrix(R, "R", (nu, nu))
        self._L1 = psd_factor(self.Q1, "Q1", strict=False)
        self._Rh = psd_factor(self.R, "R", strict=True)
        self.u_max = self._bound(u_max, "u_max", nu)
        if y_max is not None:
            C = C_y if C_y is not None else pw_sys.C
            if C is None:
                raise ArgumentError("y_max given but no output matrix: pass C_y or build "
                                    "the system with C")
            self.C_y = as_matrix(C, "C_y", (None, nx))
            self.y_max = self._bound(y_max, "y_max", self.C_y.shape[0])
        else:
            if C_y is not None:
                raise ArgumentError("C_y given without y_max")
            self.C_y, self.y_max = None, None
        if deadline is not None and not (np.isfinite(deadline) and deadline > 0):
            raise ArgumentError(f"deadline must be a positive number of seconds, got {deadline}")
        self.deadline = deadline
        self.solvers = solvers if solvers is not None else ["CLARABEL"]
        # first a moderately accurate solve (fast); on failure the retry ladder
        self._attempt_opts = ([solver_opts] if solver_opts is not None
                              else [_FAST_OPTS, *_RETRY_OPTS])
        if x_tol <= 0 or not np.isfinite(x_tol):
            raise ArgumentError(f"x_tol must be positive, got {x_tol}")
        self.x_tol = float(x_tol)
        self.margin = float(margin)
        #: The margins tried in turn: ``margin``, then the robust one if larger.
        self.margins = ((self.margin, PW_MARGIN_ROBUST) if PW_MARGIN_ROBUST > self.margin
                        else (self.margin,))
        #: The margin of the last solution returned by :meth:`solve`.
        self.margin_used = self.margin
        self.S = tuple(pw_sys.transitions)
        if not self.S:
            raise DimensionError("the transition set S is empty")
        self._vertices = [self._cell_vertices(j) for j in range(pw_sys.n_cells)]
        if backend not in ("ipm", "cvxpy"):
            raise ArgumentError(f"backend must be 'ipm' or 'cvxpy', got {backend!r}")
        self.backend = backend
        self.warm_start = bool(warm_start)
        self._build()
        self._dense = None
        if backend == "ipm":
            self._dense = PiecewiseDense(self)
            # compile (or load) the IPM kernels now, not inside the first timed solve
            warm_up_ipm()
        # the certificate runs after every solve, on either backend
        warm_up_certificate()
        self._ipm_time = 0.0
        self._last_z = None
        self._last_Z = None
        self._last_s = 1.0
        self._last_xhat = None
        #: The off-line solves a run's first IPM solve starts from
        #: (:meth:`prepare_cold_starts`; ``None``: the IPM's cold start).
        self.cold_starts: ColdStartTable | None = None
        #: Solves answered by the dense IPM / by the cvxpy fallback after an IPM attempt
        #: (since construction), and why each fallback happened.
        self.n_ipm = 0
        self.n_fallbacks = 0
        self.ipm_log: list[str] = []
        self.reset()

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _bound(v, name, size):
        # a scalar (Python, NumPy or 0-d array) is the Euclidean bound; anything else must be
        # a vector of per-row bounds. Either way the LMIs hold the square: it must be finite.
        if isinstance(v, (numbers.Number, np.generic, str, bytes)) or v is None or (
                isinstance(v, np.ndarray) and v.ndim == 0):
            val = real_number(v, name)
            if not (np.isfinite(val) and 0 < val <= MAX_SQUARABLE):
                raise ArgumentError(f"{name} must be positive and finite (at most "
                                    f"{MAX_SQUARABLE:.3g}: the LMIs hold its square), got {val}")
            return val
        arr = as_vector(v, name, size)
        if np.any(arr <= 0) or np.any(arr > MAX_SQUARABLE):
            raise ArgumentError(f"{name} must be positive and finite (at most "
                                f"{MAX_SQUARABLE:.3g}: the LMIs hold its square), got "
                                f"{arr.tolist()}"[:300])
        return arr

    def _cell_vertices(self, j):
        ids = self.sys.partition.cells[j].corner_ids
        return [(self.sys.A_corner[c], self.sys.B_corner[c]) for c in ids]

    def _output_rows(self) -> list[tuple[np.ndarray, float]]:
        """Rows of the output constraint (3.43): one Euclidean bound on ``C_y`` (scalar
        ``y_max``) or one bound per row (vector ``y_max``)."""
        Cy = self.C_y
        if np.ndim(self.y_max) == 0:
            return [(Cy, self.y_max)]
        return [(Cy[[r]], yb) for r, yb in enumerate(self.y_max)]

    def _build(self) -> None:
        s = self.sys
        nx, nu, K = self.nx, self.nu, s.n_cells
        unc = s.uncertainty
        self._has_unc = unc is not None
        self._blocks = tuple(unc.blocks) if unc is not None else ()
        n_p = 0 if unc is None else unc.Bp.shape[1]
        ny = 0 if self.y_max is None else self.C_y.shape[0]
        #: rounded operations accumulated into one entry of an LMI (the chains
        #: c (A G + B Y), Bp Λ Bpᵀ, c Bp T̃ Bpᵀ cᵀ, plus the terms): formation_deflated
        self.formation_depth = 2 * (nx + nu + n_p + ny) + 8
        # the margin is a parameter: the ladder raises it without a new canonicalization
        self.m_par = cp.Parameter(nonneg=True, name="margin", value=self.margin)
        m = self.m_par

        self.Qv = [cp.Variable((nx, nx), symmetric=True, name=f"Q{i}") for i in range(K)]
        self.Gv = [cp.Variable((nx, nx), name=f"G{j}") for j in range(K)]
        self.Yv = {p: cp.Variable((nu, nx), name=f"Y{p[0]}{p[1]}") for p in self.S}
        self.gv = cp.Variable(name="gamma")
        self.lv = {p: cp.Variable(len(self._blocks), name=f"lam{p[0]}{p[1]}") for p in self.S} \
            if self._has_unc else {}
        self._Xv = {p: cp.Variable((nu, nu), symmetric=True, name=f"X{p[0]}{p[1]}")
                    for p in self.S} if np.ndim(self.u_max) else {}
        n_rows = len(self._output_rows()) if self.y_max is not None else 0
        self._Tv = {(i, j, r): cp.Variable(len(self._blocks), name=f"t{i}{j}_{r}")
                    for (i, j) in self.S for r in range(n_rows)} if self._has_unc else {}
        self.x_par = cp.Parameter(nx, name="x")
        self.sel_par = cp.Parameter(K, nonneg=True, name="ell_selector")
        # normalization x = s·x̂ (see solve): the bounds enter as (u_max/s)² and 1/s²
        self.u2_par = cp.Parameter(nu if np.ndim(self.u_max) else (), nonneg=True, name="u2")
        self.is2_par = cp.Parameter(nonneg=True, name="inv_s2")

        cons_list = []
        self._lmi_expr: dict[str, cp.Expression] = {}
        self._slack_expr: dict[str, cp.Expression] = {}
        Qsel = sum(self.sel_par[i] * self.Qv[i] for i in range(K))
        family = self._lmi_family(
            cp.reshape(self.x_par, (nx, 1), order="F"), Qsel, self.Qv, self.Gv, self.Yv,
            self.gv, self.lv, self._Xv, self._Tv, self.u2_par, self.is2_par)
        for name, (kind, val) in family.items():
            if kind == "nonneg":
                self._slack_expr[name] = val
                # the same margin as the LMIs: with ≥ 0 an active bound X_hh = u²max,h came
                # back from Clarabel a rounding below 0 and the certificate (strict) refused
                # the point — an InfeasibleError for a feasible state
                cons_list.append(val >= m)
                continue
            M = sym_block(val) if kind == "lmi" else val
            self._lmi_expr[name] = M
            cons_list.append(M >> m * np.eye(M.shape[0]))
        self.problem = cp.Problem(cp.Minimize(self.gv), cons_list)
        # compile once (the first solve canonicalizes; later ones reuse the cached data)
        if not self.problem.is_dcp(dpp=True):  # pragma: no cover - construction guarantees DPP
            raise RuntimeError("the piecewise MPC problem is not DPP")
        self.lmi_names = tuple(self._lmi_expr)

    def _lmi_family(self, x_col, Q_ell, Q, G, Y, g, lam, X, t, u2, inv_s2,
                    absolute: bool = False) -> dict:
        """Every constraint of (3.31) with (3.42)/(3.43), from the builders of
        :mod:`lpvctrl.mpc.constraints`; the same code for the cvxpy problem (variables and
        parameters) and for the numeric certificate (their values).

        Parameters
        ----------
        x_col, Q_ell
            The state as an (nx, 1) column and ``Q_ℓ`` of (3.31b).
        Q, G : sequences
            ``Q_i`` and ``G_j`` per cell.
        Y, lam, X : dicts
            Per pair of ``S``: ``Y_ij``, the ∆-block entries of ``Λ_ij`` (with uncertainty) and
            ``X_ij`` (componentwise ``u_max`` only).
        t : dict
            Per ``(i, j, output row)``: the ∆-block entries of ``T̃_ij`` (with ``y_max`` and
            uncertainty).
        g, u2, inv_s2
            γ, ``(u_max/s)²`` and ``1/s²``.

        Returns
        -------
        dict
            name → ``("lmi", lower-triangular block list)``, ``("pd", matrix)`` (strictly
            positive definite: ``Q_i``, ``Λ_ij``, ``T̃_ij``) or ``("nonneg", vector)`` (the
            diagonal bound ``X_hh ≤ u²max,h``), in the order of the constraints of the problem.

        ``absolute``: the model data (corner models, ``Bp, Cq, Dqu``, the weight factors, the
        output rows) in absolute values, for :meth:`_numeric_abs`.
        """
        unc = self.sys.uncertainty
        Bp, Cq, Dqu = (unc.Bp, unc.Cq, unc.Dqu) if self._has_unc else (None, None, None)
        ab = np.abs if absolute else (lambda a: a)
        L1, Rh = ab(self._L1), ab(self._Rh)
        if self._has_unc:
            Bp, Cq, Dqu = ab(Bp), ab(Cq), ab(Dqu)
        verts = [[(ab(A), ab(B)) for A, B in vs] for vs in self._vertices]
        out = {"3.31b": ("lmi", cons.initial_state_blocks(x_col, Q_ell))}
        for i in range(self.sys.n_cells):
            out[f"Q{i}>0"] = ("pd", Q[i])
        for (i, j) in self.S:
            Yij = Y[(i, j)]
            Lam = None
            if self._has_unc:
                Lam = cons.multiplier_blocks(lam[(i, j)], self._blocks)
                out[f"Lam{i}{j}>0"] = ("pd", Lam)
            for v, (A, B) in enumerate(verts[j]):
                out[f"3.31c[{i},{j}]v{v}"] = ("lmi", cons.piecewise_vertex_blocks(
                    A, B, G[j], Q[i], Q[j], Yij, g, L1, Rh, Bp, Cq, Dqu, Lam))
            if np.ndim(self.u_max) == 0:
                out[f"3.42[{i},{j}]"] = ("lmi", cons.piecewise_input_blocks_euclidean(
                    G[j], Q[i], Yij, u2))
            else:
                out[f"3.42[{i},{j}]"] = ("lmi", cons.piecewise_input_blocks_componentwise(
                    G[j], Q[i], Yij, X[(i, j)]))
                out[f"3.42diag[{i},{j}]"] = ("nonneg", cons.input_diagonal_slack(X[(i, j)], u2))
            if self.y_max is None:
                continue
            for r, (Cr, yb) in enumerate(self._output_rows()):
                T = None
                if self._has_unc:
                    T = cons.multiplier_blocks(t[(i, j, r)], self._blocks)
                    out[f"T{i}{j}_{r}>0"] = ("pd", T)
                for v, (A, B) in enumerate(verts[j]):
                    out[f"3.43[{i},{j}]r{r}v{v}"] = ("lmi", cons.piecewise_output_blocks(
                        A, B, G[j], Q[i], Yij, ab(Cr), yb, inv_s2, Bp, Cq, Dqu, T))
        return out

    # ------------------------------------------------------------------ numerics
    def _cvxpy_values(self) -> dict:
        """The cvxpy variables' current values, in the argument form of :meth:`_lmi_family`."""
        return dict(Q=[np.asarray(q.value) for q in self.Qv],
                    G=[np.asarray(gv.value) for gv in self.Gv],
                    Y={p: np.asarray(y.value) for p, y in self.Yv.items()},
                    lam={p: np.asarray(v.value) for p, v in self.lv.items()},
                    X={p: np.asarray(v.value) for p, v in self._Xv.items()},
                    t={k: np.asarray(v.value) for k, v in self._Tv.items()},
                    g=float(self.gv.value))

    def _numeric_lmis(self, x: np.ndarray, ell: int, s: float = 1.0,
                      g: float | None = None, vals: dict | None = None,
                      sb: float | None = None, absolute: bool = False,
                      abs_Y: dict | None = None) -> dict[str, np.ndarray]:
        """Every LMI of the problem rebuilt in numpy from the variable values.

        ``x`` is the normalized state x̂ and ``s`` the scale of :meth:`solve` (``x = s·x̂``);
        the matrices are those of the normalized problem, congruent to the original ones up to
        a positive factor, so their Jacobi-scaled margins are the same. ``g`` replaces the
        solver's γ̂ (the LMIs are affine in it: the ``γ I`` blocks of (3.31c)). The blocks come
        from :meth:`_lmi_family`, the code that built the cvxpy problem. ``vals`` (the form
        of :meth:`_cvxpy_values`) replaces the cvxpy variables' values (the dense IPM's point).
        ``sb`` is the scale the bounds are evaluated at (default ``s``; :meth:`solve` passes
        ``max(s, BOUND_SCALE_FLOOR·min(u_max))``: tighter bounds, see the module docstring).
        ``absolute``: the entrywise bounds of what is computed (:meth:`_numeric_abs`).
        """
        if vals is None:
            vals = self._cvxpy_values()
        if absolute:
            vals, x, g = (_absolute_values(vals, abs_Y), np.abs(np.asarray(x, dtype=float)),
                          0.0)
        Q, G, Y, lam, X, t = (vals[k] for k in ("Q", "G", "Y", "lam", "X", "t"))
        g = float(vals["g"]) if g is None else float(g)
        sb = s if sb is None else sb
        # exactly the parameter values solve() sets for this scale
        u2 = (np.asarray(self.u_max) / sb) ** 2
        family = self._lmi_family(np.asarray(x, dtype=float).reshape(-1, 1), Q[ell], Q, G, Y,
                                  g, lam, X, t, u2, 1.0 / sb ** 2, absolute=absolute)
        out = {}
        lmis = [name for name, (kind, _) in family.items() if kind == "lmi"]
        # the block lists assembled together, family by family of one block structure
        assembled = dict(zip(lmis, _sym_block_np_many([family[n][1] for n in lmis]),
                             strict=True))
        for name, (kind, val) in family.items():
            if kind == "lmi":
                out[name] = assembled[name]
            elif kind == "pd":
                out[name] = np.asarray(val, dtype=float)
            else:
                out[name] = np.diag(val)
        if absolute:
            out = {k: np.abs(M) for k, M in out.items()}
        return out

    def _numeric_abs(self, x_hat, ell: int, s: float, vals: dict, sb: float | None,
                     abs_Y: dict | None = None) -> dict[str, np.ndarray]:
        """Entrywise bounds of what :meth:`_numeric_lmis` computes (for
        :func:`lpvctrl.lmi.core.formation_deflated`).

        The builders only add, subtract and multiply. Evaluated on the absolute values of the
        data and the point with ``Q → −|Q|``, ``X → −|X|``, ``T̃ → −|T̃|`` and ``γ̂ = 0`` (its
        entries are exact), every entry is ± the sum of the absolute values of its terms:
        ``G + Gᵀ − Q_i`` → ``|G| + |G|ᵀ + |Q_i|``, ``Q_j − Bp Λ Bpᵀ`` → ``−(|Q_j| + |Bp||Λ||Bp|ᵀ)``,
        ``σI − c Bp T̃ Bpᵀ cᵀ`` and ``u² − X_hh`` likewise — hence the final ``abs``. Copies of
        ``Q``, ``x̂`` and the multipliers are counted too (conservative). ``abs_Y`` bounds a
        computed ``Y`` (``|F||G|`` for ``Y = F G``; default ``|Y|``).
        """
        return self._numeric_lmis(x_hat, ell, s, vals=vals, sb=sb, absolute=True,
                                  abs_Y=abs_Y)

    def _gamma_coefficient(self, x_hat, ell: int, s: float, vals: dict) -> dict | None:
        """The diagonal coefficient ``e`` of γ̂ in every LMI that depends on it (cached).

        Every LMI of (3.31) is affine in the decision variables jointly, so
        ``M(γ̂) = M(0) + γ̂ E`` with the same ``E`` at every point: it is read once from the
        builders at the zero point of ``Q, G, Y, Λ, X, T̃`` (``E = M(1) − M(0)`` there; the
        constant terms, x̂ and the bounds cancel exactly) and must be exactly diagonal — the
        ``γ I`` blocks of (3.31c). ``None`` (the two-build path of
        :func:`~lpvctrl.lmi.core.exact_bound`) if it is not.
        """
        cache = self.__dict__.setdefault("_gamma_coef", {})
        key = self.lmi_names   # the structure of the LMIs (rebuilt with the problem)
        if key not in cache:
            zero = dict(Q=[np.zeros_like(q) for q in vals["Q"]],
                        G=[np.zeros_like(gv) for gv in vals["G"]],
                        Y={p: np.zeros_like(y) for p, y in vals["Y"].items()},
                        lam={p: np.zeros_like(v) for p, v in vals["lam"].items()},
                        X={p: np.zeros_like(v) for p, v in vals["X"].items()},
                        t={k: np.zeros_like(v) for k, v in vals["t"].items()}, g=0.0)
            cache[key] = diagonal_coefficient(
                self._numeric_lmis(x_hat, ell, 1.0, g=0.0, vals=zero),
                self._numeric_lmis(x_hat, ell, 1.0, g=1.0, vals=zero))
        return cache[key]

    def _cert_layout(self, x_hat, ell: int, vals: dict, coef: dict) -> _CertLayout:
        """The packed layout of the on-line certificate (cached with the γ̂ coefficient)."""
        cache = self.__dict__.setdefault("_cert_layouts", {})
        key = self.lmi_names
        if key not in cache:
            cache[key] = _CertLayout(self, self._numeric_lmis(x_hat, ell, 1.0, vals=vals),
                                     coef)
        return cache[key]

    def _packed_lmis(self, lay: _CertLayout, x_hat, ell: int, vals: dict, g: float,
                     sb: float, absolute: bool = False, abs_Y: dict | None = None
                     ) -> np.ndarray:
        """Every matrix of :meth:`_numeric_lmis` at γ̂ = ``g``, packed in the layout ``lay``.

        The same LMIs from the same model data (the corner models, ``Bp, Cq, Dqu``, the weight
        factors and the bounds) and the same variable values, evaluated by the batched twins
        of the builders (:func:`lpvctrl.mpc.constraints.piecewise_vertex_lmis` and its
        siblings): one stacked evaluation per constraint family instead of one small numpy
        call per block. Each family is written straight into its slice of the packed vector
        of :func:`lpvctrl.lmi.core._exact_bound_packed`.

        ``absolute``: the packed :meth:`_numeric_abs` (the same substitutions, model data in
        absolute values).
        """
        unc = self.sys.uncertainty
        ab = np.abs if absolute else (lambda a: a)
        L1, Rh = ab(self._L1), ab(self._Rh)
        A_v, B_v = ab(lay.A_v), ab(lay.B_v)
        unc_d = (ab(unc.Bp), ab(unc.Cq), ab(unc.Dqu)) if self._has_unc else ()
        if absolute:
            vals, x_hat, g = (_absolute_values(vals, abs_Y),
                              np.abs(np.asarray(x_hat, dtype=float)), 0.0)
        data = np.empty(lay.total)
        Qs = np.array(vals["Q"], dtype=float)
        Gs = np.array(vals["G"], dtype=float)
        Ys = np.array([vals["Y"][p] for p in self.S], dtype=float)
        pi, pj = lay.pair_i, lay.pair_j
        Gp, Qip = Gs[pj], Qs[pi]
        sb2 = sb ** 2
        u2 = (np.asarray(self.u_max) / sb) ** 2   # the parameter values solve() sets
        # (3.31b) [[1, x̂ᵀ], [x̂, Q_ℓ]] with the entries of sym_block_np: the diagonal blocks
        # 0.5 b + 0.5 bᵀ, the off-diagonal ones as given
        M = lay.view(data, "3.31b")[0]
        x_hat = np.asarray(x_hat, dtype=float)
        M[0, 0] = 1.0
        M[0, 1:] = x_hat
        M[1:, 0] = x_hat
        M[1:, 1:] = 0.5 * Qs[ell] + 0.5 * Qs[ell].T
        lay.view(data, "Q")[...] = Qs
        lam = None
        if self._has_unc:
            lam = np.repeat(np.array([vals["lam"][p] for p in self.S], dtype=float),
                            self._blocks, axis=1)
            cons.diag_stack(lam, lay.view(data, "Lam"))
        vp = lay.v_pair
        cons.piecewise_vertex_lmis(
            A_v, B_v, Gs[lay.v_j], Qs[lay.v_i], Qs[lay.v_j], Ys[vp], g, L1, Rh,
            *((*unc_d, lam[vp]) if lam is not None else ()), out=lay.view(data, "3.31c"))
        if np.ndim(self.u_max) == 0:
            cons.piecewise_input_lmis_euclidean(Gp, Qip, Ys, u2, out=lay.view(data, "3.42"))
        else:
            Xs = np.array([vals["X"][p] for p in self.S], dtype=float)
            cons.piecewise_input_lmis_componentwise(Gp, Qip, Ys, Xs,
                                                    out=lay.view(data, "3.42"))
            idx = np.arange(self.nu)
            cons.diag_stack(u2[None, :] - Xs[:, idx, idx], lay.view(data, "3.42diag"))
        if self.y_max is not None:
            op = lay.o_pair
            t = None
            if self._has_unc:
                tv = np.repeat(np.array([vals["t"][k] for k in lay.t_keys], dtype=float),
                               self._blocks, axis=1)
                cons.diag_stack(tv, lay.view(data, "T"))
                t = tv[lay.o_t]
            cons.piecewise_output_lmis(
                ab(lay.A_o), ab(lay.B_o), Gp[op], Qip[op], Ys[op], ab(lay.c_o), lay.y2_o,
                1.0 / sb2, *((*unc_d, t) if t is not None else ()),
                out=lay.view(data, "3.43"))
        return np.abs(data) if absolute else data

    def _strict_names(self) -> tuple[str, ...]:
        return tuple(n for n in self.lmi_names if n.endswith(">0"))

    def certify_current(self, x_hat, ell: int, s: float = 1.0,
                        vals: dict | None = None, sb: float | None = None) -> Certificate:
        """Certificate of the variables' current values at x̂, cell ``ell`` and scale ``s``.

        The cost bound is exact: with ``Q, G, Y, Λ, X, T̃`` fixed every LMI is affine in γ̂, so
        the certified γ̂ is the smallest value those variables provably satisfy
        (:func:`lpvctrl.lmi.core.exact_bound`), stored in ``self._cert_gamma``. ``vals``
        certifies another point than the cvxpy variables' (the dense IPM's), by the same code.

        Parameters
        ----------
        x_hat : (nx,) array_like
            The normalized state ``x / s``.
        ell : int
            The cell of ρ(k−1).
        s : float
            The scale ``s = ‖x‖₂`` of the normalization.
        vals : dict, optional
            Variable values to certify (default: the cvxpy variables').
        sb : float, optional
            The scale the bounds are evaluated at, ``≥ s`` (default ``s``). A larger ``sb``
            certifies tighter bounds ``u_max/sb``, ``y_max/sb``; they enter the LMIs as
            ``+(u_max/sb)²·I`` and ``+(1/sb²)·I`` only, so the proof holds for ``s`` too.

        Returns
        -------
        Certificate
            Margins of every LMI at that point.
        """
        x_hat = np.asarray(x_hat, dtype=float)
        if vals is None:
            vals = self._cvxpy_values()
        self._cert_gamma = None
        depth, g_solver = self.formation_depth, float(vals["g"])
        # the proof is of the gains that are applied: F_ij = fl(Ŷ_ij Ĝ_j⁻¹) (_gains, the
        # same numbers as the solution's), with Y_ij = F_ij Ĝ_j formed here and bounded by
        # |F_ij||Ĝ_j| (as the H∞ certificate proves K)
        abs_Y = None
        try:
            F = self._gains(vals)
        except np.linalg.LinAlgError:
            F = None
        if F is not None and all(np.all(np.isfinite(f)) for f in F.values()):
            Gv = vals["G"]
            vals = dict(vals, Y={(i, j): F[(i, j)] @ np.asarray(Gv[j], dtype=float)
                                 for (i, j) in self.S})
            abs_Y = {(i, j): np.abs(F[(i, j)]) @ np.abs(np.asarray(Gv[j], dtype=float))
                     for (i, j) in self.S}
        # every matrix deflated by the round-off of forming it (formation_deflated), with
        # weights from the LMIs at the solver's γ̂ so that the deflation is γ̂-free
        coef = self._gamma_coefficient(x_hat, ell, s, vals)
        if coef is not None:
            # the packed path: one batched build at γ̂ = 0, the layout and the coefficient of
            # γ̂ cached (the steps and proofs of exact_bound with the coefficient given)
            lay = self._cert_layout(x_hat, ell, vals, coef)
            sbv = s if sb is None else sb
            data = self._packed_lmis(lay, x_hat, ell, vals, 0.0, sbv)
            absdata = self._packed_lmis(lay, x_hat, ell, vals, 0.0, sbv, absolute=True,
                                        abs_Y=abs_Y)
            data = deflate_packed(lay.packed, data, absdata, data + g_solver * lay.packed.E,
                                  depth)
            try:
                bound = lay.packed.bound(data)
            except np.linalg.LinAlgError:
                bound = None
            if bound is not None:
                self._cert_gamma = bound.value
                return lay.family_order(bound.certificate)
            return self._certify_deflated(x_hat, ell, s, vals, sb, abs_Y)
        build = deflated_build(
            lambda t: self._numeric_lmis(x_hat, ell, s, g=t, vals=vals, sb=sb),
            self._numeric_abs(x_hat, ell, s, vals, sb, abs_Y), depth,
            self._numeric_lmis(x_hat, ell, s, vals=vals, sb=sb))
        try:
            bound = exact_bound(build, floor=0.0, strict=self._strict_names())
        except np.linalg.LinAlgError:
            bound = None
        if bound is not None:
            self._cert_gamma = bound.value
            return bound.certificate
        return self._certify_deflated(x_hat, ell, s, vals, sb, abs_Y)

    def _certify_deflated(self, x_hat, ell: int, s: float, vals: dict, sb,
                          abs_Y: dict | None = None) -> Certificate:
        """:func:`~lpvctrl.lmi.core.certify` of the LMIs at the solver's γ̂, each deflated by
        its formation bound (the margins of a point no γ̂ certifies)."""
        return certify(deflated(self._numeric_lmis(x_hat, ell, s, vals=vals, sb=sb),
                                self._numeric_abs(x_hat, ell, s, vals, sb, abs_Y),
                                self.formation_depth), strict=self._strict_names())

    def solve(self, x, ell: int) -> PiecewiseSolution:
        """Solve (3.31) with (3.42)/(3.43) at state ``x`` with ρ(k−1) in cell ``ell``.

        The SDP is solved in normalized variables: with ``s = ‖x‖₂`` and ``x = s·x̂``,
        ``(Q, G, Y, Λ, T̃, γ) = s²·(Q̂, Ĝ, Ŷ, Λ̂, T̂, γ̂)`` maps (3.31b), (3.31c) onto themselves
        (at x̂) and turns the bounds into ``u_max/s`` and ``y_max/s``. The gains
        ``F = Ŷ Ĝ⁻¹`` are unchanged; the problem stays well scaled for tiny and for large
        states. Below ``BOUND_SCALE_FLOOR·min(u_max)`` the bounds are those of that scale
        (tighter, inactive there; certified on the true problem by monotonicity, module
        docstring). At ``x = 0`` the problem is solved at ``x̂ = e₁`` (any such solution is
        feasible at 0).

        Parameters
        ----------
        x : (nx,) array_like
            The state.
        ell : int
            The cell of ρ(k−1).

        Returns
        -------
        PiecewiseSolution
            The gains ``F[(i, j)]`` of every transition in ``S`` (3.32), ``Q``, ``G``, the
            certified bound γ, the cell ``ell``, the state and the certificate.

        Raises
        ------
        DimensionError
            ``x`` of the wrong size or containing NaN/inf.
        ArgumentError
            ``ell`` not a cell index.
        InfeasibleError
            No certified solution (status and worst margin attached).
        SolverError
            Every solver failed.
        """
        x = self._check_x(x)
        ell = self._check_ell(ell)
        # the normalization of RobustMPC (x = 0: s = 1 certified the bound of a unit state,
        # 120.19 on the vehicle, 1.0e-16 at ‖x‖ = 1e-9)
        s, x_hat = cons.state_scale(x)
        # small states: the bounds of the scale sb (tighter, inactive there). At the true
        # (u_max/s)² (up to 1e300) the equilibrated (3.42) blocks lose the digits of
        # G + Gᵀ − Q: the IPM's certified γ was 1e-4…8e-2 above the optimum and Clarabel's up
        # to 135× (vehicle case, ‖x‖ ≤ 1e-4·u_max)
        sb = max(s, BOUND_SCALE_FLOOR * float(np.min(self.u_max)))
        try:
            return self._solve_scaled(x, x_hat, ell, s, sb)
        except InfeasibleError:
            if sb <= s:
                raise
        # the tighter bounds of sb were active after all (a plant scaled so that the state's
        # size is not small against u_max): the true bounds
        return self._solve_scaled(x, x_hat, ell, s, s)

    def _solve_scaled(self, x, x_hat, ell: int, s: float, sb: float) -> PiecewiseSolution:
        """:meth:`solve` at the normalized state ``x̂ = x/s`` with the bounds of the scale
        ``sb ≥ s``: the dense IPM (if any), then the cvxpy ladder."""
        K = self.sys.n_cells
        u2 = (np.asarray(self.u_max) / sb) ** 2
        if self._dense is not None:
            self._ipm_time = 0.0
            sol = self._solve_ipm(x, x_hat, ell, s, u2, sb)
            if sol is not None:
                return sol
            self.n_fallbacks += 1
        self.x_par.value = x_hat
        sel = np.zeros(K)
        sel[int(ell)] = 1.0
        self.sel_par.value = sel
        self.u2_par.value = u2
        self.is2_par.value = 1.0 / sb ** 2
        rep = None
        ladder = [(m, opts) for m in self.margins for opts in self._attempt_opts]
        for k, (m, opts) in enumerate(ladder):
            self.m_par.value = m
            try:
                rep = solve_verified(self.problem,
                                     lambda: self.certify_current(x_hat, int(ell), s, sb=sb),
                                     solvers=self.solvers, what="piecewise MPC (3.31)",
                                     solver_opts=opts)
                self.margin_used = m
                break
            except (InfeasibleError, SolverError):
                if k == len(ladder) - 1:
                    raise
        return self._solution(self._cvxpy_values(), x, ell, s, rep.status, rep.solver,
                              rep.solve_time + self._ipm_time,
                              rep.wall_time + self._ipm_time, rep.certificate)

    def _solution(self, vals, x, ell, s, status, solver, solve_time, wall_time,
                  certificate) -> PiecewiseSolution:
        """The certified point ``vals`` (normalized variables) in original coordinates."""
        s2 = s ** 2
        G = tuple(s2 * np.array(gv) for gv in vals["G"])
        # What is proven is the normalized point at x̂ = fl(x/s) (its rounding is inside the
        # formation bound, which counts x̂ itself); the original problem at x holds for the
        # exact s²·(Q̂, Ĝ, Ŷ, γ̂), which Q, G here round. γ = s²γ̂ is rounded up (s·s and the
        # product: 4u), so the reported bound is never below the proven one.
        gamma = float(np.nextafter(s2 * float(self._cert_gamma) * (1.0 + 4.0 * _U), np.inf))
        return PiecewiseSolution(
            F=self._gains(vals), Q=tuple(s2 * np.array(q) for q in vals["Q"]), G=G,
            gamma=gamma, ell=int(ell), x=x.copy(), status=status,
            solver=solver, solve_time=solve_time, wall_time=wall_time,
            certificate=certificate, gamma_solver=s2 * float(vals["g"]),
            margin=self.margin_used)

    def _gains(self, vals: dict) -> dict:
        """``F_ij = Ŷ_ij Ĝ_j⁻¹`` of every transition (3.32), in one batched solve of
        ``Ĝᵀ Fᵀ = Ŷᵀ``: the gains the controller applies and the certificate proves."""
        pairs = list(self.S)
        Ft = np.linalg.solve(np.stack([np.asarray(vals["G"][j], dtype=float).T
                                       for _, j in pairs]),
                             np.stack([np.asarray(vals["Y"][p], dtype=float).T for p in pairs]))
        return {p: np.ascontiguousarray(Ft[i].T) for i, p in enumerate(pairs)}

    @staticmethod
    def _ipm_solve(c, blocks, z0, Z0=None):
        """One dense IPM solve (a seam: the tests replace it to exercise the fallback)."""
        if z0 is None:
            return solve_lmi(c, blocks, keep_rel_gap=IPM_WARM_KEEP, **IPM_OPTS)
        kw = dict(z0=z0, shift=IPM_WARM_SHIFT[0], centering=IPM_WARM_CENTERING,
                  keep_rel_gap=IPM_WARM_KEEP)
        if Z0 is not None:
            kw.update(Z0=Z0, dual_shift=IPM_WARM_SHIFT[1])
        return solve_lmi(c, blocks, **kw, **IPM_OPTS)

    def _warm_start(self, x_hat, ell: int, s: float):
        """The ``(z0, Z0)`` a solve at ``x = s·x̂`` in cell ``ell`` starts from, or ``None``
        (the IPM's cold start), in this sample's normalization (``z = s_t²·ẑ_t = s²·ẑ``).

        The previous solve's kept iterate (:data:`IPM_WARM_KEEP`; 17 instead of 18 iterations,
        median, on the benchmark's 200 states with the solution, 12 with the kept iterate),
        unless there is none (the first solve of a run, every solve with ``warm_start=False``)
        or the state's norm changed more than
        :data:`COLD_START_JUMP` times since it (a reference step) and a template of
        :attr:`cold_starts` is nearer by
        :func:`~lpvctrl.mpc.cold_starts.start_distance`: then that template.
        """
        prev = self.warm_start and self._last_z is not None
        jump = prev and abs(np.log(s / self._last_s)) > np.log(COLD_START_JUMP)
        # the table is looked up only where it can be used (no previous point, or a jump)
        near = (self.cold_starts.nearest(ell, x_hat, s)
                if self.cold_starts is not None and (jump or not prev) else None)
        if jump and near is not None:
            prev = (start_distance(x_hat, s, self._last_xhat, self._last_s)
                    <= start_distance(x_hat, s, near[3], near[2]))
        if prev:
            return ((self._last_s / s) ** 2 * self._last_z,
                    self._last_Z if IPM_WARM_DUAL else None)
        if near is not None:
            z_t, Z_t, s_t, _ = near
            return (s_t / s) ** 2 * z_t, Z_t if IPM_WARM_DUAL else None
        return None

    def _solve_ipm(self, x, x_hat, ell, s, u2, sb) -> PiecewiseSolution | None:
        """The fast path: the dense IPM on the cached data, then the same certificate.

        Returns ``None`` (and records why in :attr:`ipm_log`) when the IPM did not reach a
        finite point or its point failed the certificate; :meth:`solve` then runs the cvxpy
        path. ``self._ipm_time`` holds the time spent here (it counts as solver time of a
        fallback too).
        """
        t0 = time.perf_counter()
        self._ipm_time = 0.0
        dense = self._dense
        # a warm start that yields no certified point is repeated from the cold start (a
        # previous point far from the new optimum, e.g. after a jump of the state, can stall
        # the IPM); then both with the robust margin (self.margins)
        starts = [None]
        warm = self._warm_start(x_hat, ell, s)
        if warm is not None:
            starts.insert(0, warm)
        solve_time = 0.0
        for m, start in ((m, st) for m in self.margins for st in starts):
            blocks = dense.blocks(x_hat, ell, u2, 1.0 / sb ** 2, m)
            res = (self._ipm_solve(dense.c, blocks, None) if start is None
                   else self._ipm_solve(dense.c, blocks, *start))
            solve_time += res.solve_time
            why = None
            if not np.all(np.isfinite(res.z)) or res.status not in IPM_USABLE:
                why = f"{res.status} after {res.iterations} iterations"
            else:
                vals = dense.values(res.z)
                try:
                    cert = self.certify_current(x_hat, ell, s, vals=vals, sb=sb)
                except (ValueError, np.linalg.LinAlgError) as exc:
                    cert, why = None, f"{res.status}, certificate failed to evaluate: {exc}"
                if cert is not None and not cert.ok:
                    why = (f"{res.status} in {res.iterations} iterations, worst margin "
                           f"{cert.worst:.3e}")
                elif cert is not None and self._cert_gamma is None:  # pragma: no cover
                    why = "no exact bound"
            if why is None:
                break
            why = why if m == self.margin else f"margin {m:g}, {why}"
            self.ipm_log.append(why if start is None else f"warm start, {why}")
        self._ipm_time = time.perf_counter() - t0
        if why is not None:
            return None
        self.margin_used = m
        self._last_z = np.array(res.z_warm)
        self._last_Z = None if res.Z_warm is None else np.array(res.Z_warm)
        self._last_s = s
        self._last_xhat = np.array(x_hat, dtype=float)
        self.n_ipm += 1
        return self._solution(vals, x, ell, s, res.status, "IPM", solve_time,
                              self._ipm_time, cert)

    def prepare_cold_starts(self, scales=(1.0,), directions=None) -> ColdStartTable:
        """Solve (3.31) off-line at template states; a run's first solve starts from them.

        For every cell ``ℓ``, direction ``d`` and scale ``s`` the dense IPM solves (3.31) at
        ``x = s·d`` from its cold start; each certified solve's kept iterate
        (:data:`IPM_WARM_KEEP`) is stored in :attr:`cold_starts`. A solve with no previous
        sample (the first of a run, after :meth:`reset`) then starts from the template of its
        cell nearest in direction, then in scale (:mod:`lpvctrl.mpc.cold_starts`), and so
        does a solve whose state norm jumped (:data:`COLD_START_JUMP`) and, with
        ``warm_start=False``, every solve. The table survives :meth:`reset` (it belongs to
        the design, not to the run). Only the start changes: the point goes through the same
        certificate, and a start that yields no certified point is repeated from the cold
        start.

        Parameters
        ----------
        scales : sequence of float
            State norms of the templates, ``> 0`` (e.g. the sizes of the initial states
            expected on-line).
        directions : (k, nx) array_like, optional
            Template directions (normalized here; default
            :func:`~lpvctrl.mpc.cold_starts.template_directions`: ``±e_i`` and
            ``(±e_i ± e_j)/√2``).

        Returns
        -------
        ColdStartTable
            :attr:`cold_starts`: ``len`` templates, the ``skipped`` states (no certified
            point) and the ``build_time``.

        Raises
        ------
        ArgumentError
            The controller has no dense IPM (``backend="cvxpy"``), or a scale outside
            ``[STATE_SCALE_MIN, 1/STATE_SCALE_MIN]``.
        DimensionError
            ``directions`` not a finite ``(k, nx)`` array, a zero direction, ``scales`` not a
            non-empty vector of real numbers.
        """
        if self._dense is None:
            raise ArgumentError("prepare_cold_starts needs the dense IPM: build the "
                                "controller with backend='ipm'")
        sc, d = template_states(scales, directions, self.nx, STATE_SCALE_MIN)
        t0 = time.perf_counter()
        table = ColdStartTable(self.nx)
        dense = self._dense
        umin = float(np.min(self.u_max))
        for ell in range(self.sys.n_cells):
            for x_hat in d:
                for s in sc.tolist():
                    sb = max(s, BOUND_SCALE_FLOOR * umin)
                    blocks = dense.blocks(x_hat, ell, (np.asarray(self.u_max) / sb) ** 2,
                                          1.0 / sb ** 2)
                    res = self._ipm_solve(dense.c, blocks, None)
                    ok = np.all(np.isfinite(res.z)) and res.status in IPM_USABLE
                    if ok:
                        try:
                            ok = self.certify_current(x_hat, ell, s, vals=dense.values(res.z),
                                                      sb=sb).ok
                        except (ValueError, np.linalg.LinAlgError):
                            ok = False
                    if ok:
                        table.add(ell, x_hat, s, res.z_warm, res.Z_warm)
                    else:
                        table.skipped.append((ell, s * x_hat))
        table.build_time = time.perf_counter() - t0
        self.cold_starts = table
        return table

    # ------------------------------------------------------------------ argument checks
    def _check_x(self, x) -> np.ndarray:
        """A real finite state of length nx with a representable ``‖x‖²`` (the SDP is solved at
        ``x/‖x‖`` and its solution scaled back by ``‖x‖²``)."""
        x = as_vector(x, "x", self.nx)
        with np.errstate(over="ignore"):
            sq = float(x @ x)
        if not np.isfinite(sq):
            raise DimensionError(f"x is too large: ‖x‖² overflows (max |x_i| = "
                                 f"{float(np.max(np.abs(x))):.3g})")
        return x

    def _check_ell(self, ell) -> int:
        K = self.sys.n_cells
        if isinstance(ell, (bool, np.bool_)) or not isinstance(ell, (int, np.integer)) \
                or not 0 <= ell < K:
            raise ArgumentError(f"ell must be a cell index in 0..{K - 1}, got {ell!r}")
        return int(ell)

    def __repr__(self) -> str:
        unc = "" if self.sys.uncertainty is None else f", blocks={self.sys.uncertainty.blocks}"
        y = "" if self.y_max is None else f", ny={self.C_y.shape[0]}"
        return (f"PiecewiseMPC(nx={self.nx}, nu={self.nu}, cells={self.sys.n_cells}, "
                f"pairs={len(self.S)}{unc}{y}, backend={self.backend!r}, "
                f"ipm solves={self.n_ipm}, fallbacks={self.n_fallbacks})")

    # ------------------------------------------------------------------ on-line policy
    def reset(self, x0=None) -> None:
        """Forget the previous cell, the last certified solution and the fault log.

        ``x0`` (the :class:`lpvctrl.sim.Controller` contract) is validated only: the first
        :meth:`step` solves (3.31) at the state it is given.

        Parameters
        ----------
        x0 : (nx,) array_like, optional
            The initial state (validated only).
        """
        if x0 is not None:
            self._check_x(x0)
        self.k = 0
        self.cell_prev: int | None = None
        self.kept: PiecewiseSolution | None = None   # the last certified solution
        self.last: StepRecord | None = None           # the record of the latest step
        self.events: list[FaultEvent] = []
        self.history: list[dict] = []
        # a new run starts cold: a reset controller repeats a fresh one's iterates
        self._last_z = self._last_Z = None

    def select_cell(self, rho, ell: int | None) -> int:
        """Cell ``j`` of ρ(k) given the cell ``ell`` of ρ(k−1) (tie rule in the module doc).

        Parameters
        ----------
        rho : float or (n_rho,) array_like
            The scheduling parameter ρ(k).
        ell : int or None
            The cell of ρ(k−1); ``None`` at the first sample.

        Returns
        -------
        int
            The cell ``j``.

        Raises
        ------
        NotInSetError
            ρ outside Θ, or no cell containing ρ is reachable from ``ell`` in ``S``.
        """
        part = self.sys.partition
        rho = as_vector(rho, "rho", part.n_rho)
        if ell is not None:
            ell = self._check_ell(ell)
        found = part.cells_containing(rho, tol=CELL_TOL)
        if not found:
            part.locate(rho)  # raises NotInSetError with the distance
        if ell is None:
            return found[0]
        if ell in found:
            return ell
        ok = [j for j in found if (ell, j) in self.S]
        if not ok:
            raise NotInSetError(
                f"rho = {np.atleast_1d(rho).tolist()} lies in cell(s) {found}, none reachable "
                f"from cell {ell} in the transition set S; Theorem 3.6 does not cover this "
                "transition")
        return ok[0]

    def step(self, x, rho=None, *, delta=None, t=None) -> np.ndarray:
        """One sample of policy (3.29): solve at ``x_k`` and return ``u_k = F_ℓj x_k``.

        The step's :class:`lpvctrl.sim.StepRecord` is :attr:`last` (mode ``"fresh"``: solved
        and certified at ``x_k``; ``"kept"``: the last certified solution, with the reason in
        ``fallbacks``; ``"skipped"``: ``|x_k| ≤ x_tol``). ``delta`` and ``t`` are not used.
        Its ``solve_time`` is the whole on-line time of the step (argument checks, cell
        selection, the solve with its certificate and any cvxpy fallback, the kept-gain logic,
        ``u``); :attr:`history` holds it as ``step_time`` beside ``wall`` (the solve alone),
        ``solve_time`` (the solver's own time) and ``solver`` (``"IPM"``, the cvxpy solver's
        name, or None when no solve was used).

        Parameters
        ----------
        x : (nx,) array
            Measured state x_k.
        rho : float or (n_rho,) array
            Measured scheduling parameter ρ(k) (ρ(−1) = ρ(0) at the first call).
        delta, t : optional
            Accepted for the :class:`lpvctrl.sim.Controller` contract; not used.

        Returns
        -------
        (nu,) ndarray
            The input ``u_k``.

        Raises
        ------
        NotInSetError
            ρ(k) outside Θ or the transition is not in ``S``.
        DimensionError
            ``x``/``rho`` of the wrong size, not real (complex, boolean, string) or not finite;
            ``x`` whose 2-norm overflows.
        InfeasibleError
            Only when no certified solution exists yet (first sample).
        SolverError
            Likewise: every solver failed at the first sample.
        """
        # the step's on-line time starts here: validation, cell selection, the solve (IPM,
        # certificate, any fallback), the kept-gain logic and the record all count
        t_step = time.perf_counter()
        x = self._check_x(x)
        rho_v = as_vector(rho, "rho", self.sys.partition.n_rho)
        n_events = len(self.events)
        if self.cell_prev is None:
            ell = self.select_cell(rho_v, None)  # ρ(−1) = ρ(0)
        else:
            ell = self.cell_prev
        j = self.select_cell(rho_v, ell)
        t0 = time.perf_counter()
        sol, event = None, None
        skip = self.kept is not None and float(np.linalg.norm(x)) <= self.x_tol
        try:
            if not skip:
                sol = self.solve(x, ell)
            if self.deadline is not None and time.perf_counter() - t0 > self.deadline:
                late = FaultEvent(self.k, "deadline",
                                  f"solve took {time.perf_counter() - t0:.3g} s > deadline "
                                  f"{self.deadline:.3g} s")
                if self.kept is None:  # nothing to fall back on: use the late solution
                    self.events.append(late)
                else:
                    event, sol = late, None
        except InfeasibleError as exc:
            event = FaultEvent(self.k, "infeasible", str(exc))
        except LpvError as exc:
            event = FaultEvent(self.k, "solver", str(exc))
        except (ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
            event = FaultEvent(self.k, "error", f"{type(exc).__name__}: {exc}")
        wall = time.perf_counter() - t0
        if sol is not None:
            self.kept = sol
        elif skip:
            pass
        else:
            if self.kept is None:
                if event.kind == "infeasible":
                    raise InfeasibleError(
                        f"no certified solution of (3.31) at the initial state x = "
                        f"{x.tolist()}: {event.message}", status=event.message)
                raise InfeasibleError(f"no certified solution yet at x = {x.tolist()}: "
                                      f"{event.message}")
            self.events.append(event)
        used = self.kept
        x_apply = x
        if sol is None and not skip:
            # the kept solution certifies |u| only inside its ellipsoid x'Q_ell^-1 x <= 1
            r = float(x @ np.linalg.solve(used.Q[ell], x))
            if r > 1.0:
                x_apply = x / np.sqrt(r)
                self.events.append(FaultEvent(
                    self.k, "outside", f"x outside the kept solution's ellipsoid (x'Q^-1x = "
                    f"{r:.4g}); the kept gain is applied to x/{np.sqrt(r):.4g}"))
        u = used.F[(ell, j)] @ x_apply
        V = used.V(x, ell)
        step_time = time.perf_counter() - t_step
        self.history.append(dict(k=self.k, ell=ell, j=j, gamma=used.gamma,
                                 V=V, fresh=sol is not None, skipped=skip,
                                 wall=wall, step_time=step_time,
                                 solver=sol.solver if sol is not None else None,
                                 solve_time=sol.solve_time if sol is not None else np.nan))
        mode = "fresh" if sol is not None else ("skipped" if skip else "kept")
        self.last = StepRecord(self.k, u, mode, True, step_time, float(used.gamma),
                               tuple(f"{e.kind}: {e.message}" for e in self.events[n_events:]),
                               {"ell": ell, "j": j, "F": used.F[(ell, j)], "Q": used.Q[ell],
                                "certificate": used.certificate})
        self.cell_prev = j
        self.k += 1
        return u

