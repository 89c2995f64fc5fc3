"""LMI-based robust MPC of Kothare et al., thesis Section 3.2: Algorithms A and B.

At each state ``x`` the controller solves

* **Algorithm A** (3.10), for a :class:`~lpvctrl.systems.PolytopicSystem`: min γ subject to
  (3.10c) ``[[1, xᵀ], [x, Q]] ⪰ 0`` and (3.10d) at every joint vertex;
* **Algorithm B** (3.11), for an :class:`~lpvctrl.systems.UncertainSystem` (structured feedback
  uncertainty, Λ = diag(λ1 I_{n1}, …, λr I_{nr}) ≻ 0): min γ subject to (3.11c), (3.11d) — imposed
  at every vertex of the (possibly polytopic) nominal model, with one Λ per vertex (the LMI is
  jointly affine in the vertex data and Λ, so convex combinations stay feasible);

with the gain ``F = Y Q⁻¹`` and the upper bound ``V(x) = xᵀPx``, ``P = γQ⁻¹`` (3.10a). Constraints:

* inputs, Euclidean (3.12) or componentwise (3.15). Componentwise uses Kothare's **symmetric**
  ``X`` with ``X_jj ≤ u²j,max`` by default (less conservative); ``X_diagonal=True`` gives the
  diagonal ``X`` of Remark 3.1;
* outputs ``y = C_y x`` of the successor states, (3.13) for Algorithm A and (3.14) for B, per
  output row (componentwise, Remark 3.1) or for all rows at once (Euclidean);
* input rates through the augmentation of Remark 3.2, see :func:`input_rate_augmentation`.

Weights: ``Q1 ⪰ 0`` (semidefinite allowed), ``R ≻ 0``.

**Problem apart from solver.** The problem is a :class:`~lpvctrl.mpc.problem.KothareProblem`
(validated once, frozen); its SDP (:class:`~lpvctrl.mpc.backends.KothareSDP`: scaled data, typed
variables, the LMI builder) is consumed by two backends, the dense IPM data
(:mod:`lpvctrl.mpc.backends.dense`) and the cvxpy problem (:mod:`lpvctrl.mpc.backends.cvxpy`).
:class:`RobustMPC` only solves, certifies and maps back.

**Built once, re-solved.** The cvxpy problem has the state as a ``Parameter`` (DPP), so a new
state only changes parameter values; the dense data changes only in the (3.10c) block. The
multirate variant (3.19) adds the previous gain ``F̄`` as a second parameter (see
:mod:`lpvctrl.mpc.multirate`).

**Normalized.** The dense IPM solves the SDP normalized by the state's scale
``s = ‖x̃‖``: every variable ``= s²·ẑ``, the bounds ``/s²``, (3.10c) as
``[[1, x̂ᵀ], [x̂, Q̂]] ⪰ 0`` (:meth:`DenseBackend.normalized_blocks`, an exact correspondence of
the feasible sets), so its stopping rule is relative at every state and its warm start (the
previous primal–dual point) is close to the next one; near the origin the bounds are
evaluated at ``s_b = max(s, BOUND_SCALE_FLOOR·√c_min)`` (tighter, hence still safe).

**Verified.** Every solution is checked with :func:`lpvctrl.lmi.core.certify`: each LMI is
rebuilt numerically *in the original coordinates* from the returned ``Q, Y, X, Λ, T`` and its
every matrix must be proven positive definite (:func:`lpvctrl.lmi.core.proven_pd`, a Cholesky
test with a strictly positive margin; ``Q``, ``Λ`` included), and the reported γ is the exact
smallest bound that the returned ``Q, Y`` provably satisfy. A
solution that fails is never returned (:class:`~lpvctrl.errors.InfeasibleError` or
:class:`~lpvctrl.errors.SolverError` with the solver statuses instead).

**Infeasibility that says what to change.** When no attempt is certified and some says
infeasible, the problem is re-solved (dense IPM, milliseconds) with each constraint group
relaxed in turn — the inputs ``u_max``, the outputs ``y_max``, the invariant-ellipsoid
condition (3.10c) ``x ∈ E`` and, for (3.19), the previous-gain LMIs — and the
:class:`~lpvctrl.errors.InfeasibleError` names the groups whose removal restores feasibility.

**Scaling.** Optional diagonal signal scaling ``x = Dx x̃``, ``u = Du ũ`` (``x_scale``,
``u_scale``; ``u_scale="auto"`` uses the componentwise input bounds, or balances the columns
of B). The SDP in scaled coordinates is a diagonal congruence of the original one; results are
mapped back exactly.
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._validation import as_matrix, as_vector
from ..errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    NotInitializedError,
    SolverError,
)
from ..lmi.core import Certificate, SolveReport, solve_verified, solver_path, warm_up_certificate
from ..lmi.ipm import solve_lmi
from ..lmi.ipm import warm_up as warm_up_ipm
from ..sim import StepRecord
from ..systems import PolytopicSystem
from . import constraints as cons
from .backends import (
    GROUP_INITIAL,
    GROUP_INPUT,
    GROUP_OUTPUT,
    GROUP_PREVIOUS,
    MPC_LMI_MARGIN,
    PREV_MARGIN_FACTOR,  # noqa: F401 - re-exported: kothare.PREV_MARGIN_FACTOR
    KothareSDP,
    Multipliers,
)
from .backends.cvxpy import CvxpyBackend
from .backends.dense import DenseBackend, blocks_hold
from .cold_starts import COLD_START_JUMP, ColdStartTable, start_distance, template_states
from .problem import PROBLEM_KEYWORDS, KothareProblem, SolverOptions

#: The small margin of the first IPM attempt. The reported γ is the exact bound of the
#: returned ``Q, Y`` (not the solver's γ), so the margin costs optimality only through the
#: slack it forces on ``Q``: with 1e-4 that was up to 1.7 % on ill-conditioned plants, with
#: 1e-8 it is ≤ 2e-5 (relative) on the reference family of the tests. The robust margin
#: :data:`~lpvctrl.mpc.backends.MPC_LMI_MARGIN` is the second IPM attempt and the conic
#: fallback's.
MPC_LMI_MARGIN_FAST = 1e-8

#: Largest relative excess of a conic point's certified γ over the solver's own γ for which
#: the conic ladder stops there (:meth:`RobustMPC._solve_path`); beyond it the point sits at
#: the boundary of a γ-free LMI and the exact bound pays for it (34 % on a (3.19) update).
LADDER_GAMMA_GAP = 1e-3

#: Further option sets tried, in order, when a solver fails numerically on the first one
#: (the NPP problem needs Clarabel's stronger static regularization now and then).
MPC_SOLVER_VARIANTS = {
    "CLARABEL": [dict(static_regularization_constant=1e-6, tol_gap_abs=1e-8, tol_gap_rel=1e-8,
                      tol_feas=1e-8, max_iter=300),
                 dict(equilibrate_enable=False, tol_gap_abs=1e-8, tol_gap_rel=1e-8,
                      tol_feas=1e-8, max_iter=300)],
}

#: First options of the multirate problem (3.19): its F̄ family makes the NPP SDP harder to
#: equilibrate; Clarabel without equilibration converges there where the default fails.
MPC_SOLVER_OPTS_MULTIRATE = {
    "CLARABEL": dict(equilibrate_enable=False, tol_gap_abs=1e-7, tol_gap_rel=1e-7,
                     tol_feas=1e-8, max_iter=300),
}

#: Tolerances of the dense IPM fast path (equilibrated problem; the certificate decides
#: feasibility, these decide how close γ is to its minimum): stop at a relative gap of 1e-6
#: (the certified γ is then within 1e-5 of Clarabel's, on the NPP loops and on random
#: problems, docs/lmi.md; 1e-4 saved one iteration with the warm start below and left γ up
#: to 3e-4 above Clarabel's), a primal residual ≤ 1e-10 — well below the SDP's margin
#: ``MPC_LMI_MARGIN_FAST`` = 1e-8, which a residual of 1e-8 can consume: with the balanced
#: warm-start shifts the warm solves end in 6–8 iterations, before the residual has decayed
#: to rounding level, and at 1e-8 12 of the 200 ``kothare_step_npp`` states ended `optimal`
#: 1e-9 … 6e-8 outside the certificate's cone and were repeated from the cold start — and a
#: dual residual ≤ 1e-6; ``optimal_inaccurate`` within 10× these.
IPM_OPTS = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-6, tol_feas=1e-10, tol_dres=1e-6, loose=10.0,
                exact_updates=True,
                max_iter=50)

#: The dense IPM solves the SDP normalized by ``s = ‖x̃‖`` (every variable ``= s²·ẑ``, the
#: bounds ``/s²``, :meth:`DenseBackend.normalized_blocks`); the bounds are evaluated at
#: ``s_b = max(s, BOUND_SCALE_FLOOR·√c_min)`` with ``c_min`` the smallest bound constant
#: (``min u²max, y²max``, scaled): ``c/s_b² ≤ 10⁴·c/c_min`` keeps the data O(1) near the
#: origin, where those bounds are inactive; tighter bounds keep every point feasible for the
#: true ones, and a solve that finds no certified point with them is repeated with ``s_b = s``.
BOUND_SCALE_FLOOR = 1e-2
#: Smallest state scale of the normalization (:data:`lpvctrl.mpc.constraints.STATE_SCALE_MIN`).
STATE_SCALE_MIN = cons.STATE_SCALE_MIN
#: Largest scaled state norm :meth:`RobustMPC.solve` accepts (``s² ≤ 1e300``: γ, Q ∝ ‖x‖²).
STATE_SCALE_MAX = 1e150

#: Warm start of the IPM from the previous certified IPM point in the receding-horizon loop:
#: ``"gamma"`` (its γ̂ only), ``"primal"`` (its whole ẑ), ``"primal-dual"`` (ẑ and the dual Z)
#: or None (the cold start); ``IPM_WARM_SHIFT`` = (slack, dual) shifts into the interior.
#: Measured on the 200 states of ``kothare_step_npp`` (docs/lmi.md) on the normalized SDP:
#: "primal-dual" with shifts 1e-3 10 iterations (median; p99 21, the cold-ish first steps of
#: the loops) with the previous point rescaled (:meth:`RobustMPC._warm_kw`), 11 without;
#: "primal" with 0.03 20 (p99 24); shifts 1e-4 14, 3e-3 12, 1e-2 11 (p99 25) — all with one
#: shift for every block; the shifts balanced block by block (``solve_lmi``'s default
#: ``shift_rule="balanced"``) take 8 (mean 8.3, p99 12; the every-sample loop of the
#: multirate benchmark 8.8 instead of 19.4). Before the
#: normalization the primal–dual start stopped near the origin with gap > objective (γ ∝ ‖x‖²
#: made the gap test absolute): the tutorial's loop saw γ rise by 60 % at γ ≈ 1e-7; now its
#: γ decreases monotonically down to 1e-46.
IPM_WARM_START = "primal-dual"
IPM_WARM_SHIFT = (1e-3, 1e-3)
#: Centering rule of a warm-started solve (:func:`lpvctrl.lmi.ipm.solve_lmi`): Mehrotra's
#: exponent; the cold start keeps SDPT3's (docs/lmi.md).
IPM_WARM_CENTERING = "mehrotra"
#: The warm start of the next solve is the last iterate of this one whose gap is still
#: ``≥ keep·max(1, |cᵀz|)`` (:func:`lpvctrl.lmi.ipm.solve_lmi`'s ``keep_rel_gap``) instead
#: of the solution (None: the solution). A solve every sample keeps the solution
#: (``IPM_WARM_KEEP``: with the balanced shifts 8.3 iterations, mean, on the 200 states of
#: ``kothare_step_npp``; 8.9 / 9.7 with keep 0.03 / 0.3); the (3.19) updates of a
#: :class:`~lpvctrl.mpc.multirate.MultirateMPC` with ``M ≥ IPM_WARM_KEEP_MIN_M`` (warm-started
#: from M samples before) keep the iterate of relative gap 0.3 (``IPM_WARM_KEEP_MULTIRATE``:
#: mean iterations of the warm updates from the solution / the kept iterate on the NPP's LPV
#: model, M = 2: 11.8 / 10.5, M = 4: 11.8 / 10.5, M = 8: 11.9 / 10.5, M = 20: 11.9 / 11.1;
#: docs/lmi.md — under the former uniform shifts the solution was the better start below
#: M = 8).
IPM_WARM_KEEP = None
IPM_WARM_KEEP_MULTIRATE = 0.3
IPM_WARM_KEEP_MIN_M = 2

#: Default solver options of the on-line SDP (tighter than cvxpy's defaults, looser than the
#: off-line synthesis: the certificate decides).
MPC_SOLVER_OPTS = {
    "CLARABEL": dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, max_iter=300),
    "SCS": dict(eps_abs=1e-8, eps_rel=1e-8, max_iters=100_000),
}

#: What each constraint group of the diagnosis is, and what to change when its removal
#: restores feasibility.
DIAGNOSIS = {
    GROUP_INPUT: ("u_max (input constraint |u| ≤ u_max, (3.12)/(3.15))",
                  "loosen u_max or start closer to the origin"),
    GROUP_OUTPUT: ("y_max (output constraint |y| ≤ y_max, (3.13)/(3.14))",
                   "loosen y_max or start closer to the origin"),
    GROUP_INITIAL: ("the invariant-ellipsoid condition x ∈ E (3.10c)",
                    "x lies outside every invariant ellipsoid the constraints admit: start "
                    "closer to the origin or loosen the bounds"),
    GROUP_PREVIOUS: ("the previous-gain LMIs (3.19c–e) for F̄",
                     "the running gain F̄ cannot be kept safe from x: update the gain more "
                     "often (smaller M or ℓ)"),
}


@dataclass
class MPCSolution:
    """One verified solution of (3.10)/(3.11)/(3.19).

    Attributes
    ----------
    F : (nu, nx) array
        State-feedback gain, ``u = F x``.
    gamma : float
        Upper bound ``V(x) = xᵀPx ≤ γ`` on the worst-case infinite-horizon cost.
    Q : (nx, nx) array
        ``Q = γ P⁻¹``; ``E = {z | zᵀQ⁻¹z ≤ 1}`` is the invariant ellipsoid.
    status : str
        Solver status of the accepted solve.
    x : (nx,) array
        The state the problem was solved for.
    Y : (nu, nx) array
        ``Y = F Q`` as the certificate formed it (the LMIs are proven at ``(Q, F Q)`` for the
        returned ``F``, not at the solver's ``Y``).
    """

    F: np.ndarray
    gamma: float
    Q: np.ndarray
    status: str
    x: np.ndarray
    Y: np.ndarray = field(repr=False, default=None)
    solver: str | None = None
    certificate: Certificate | None = field(repr=False, default=None)
    report: SolveReport | None = field(repr=False, default=None)
    F_prev: np.ndarray | None = field(repr=False, default=None)
    #: The solver's γ; ``gamma`` is the exact certified bound for ``(Q, Y)`` (see
    #: :meth:`lpvctrl.mpc.backends.KothareSDP.certify`).
    gamma_solver: float = field(repr=False, default=np.nan)

    @property
    def P(self) -> np.ndarray:
        """``P = γ Q⁻¹`` (3.10a); ``V(x) = xᵀPx``."""
        return self.gamma * np.linalg.inv(self.Q)

    @property
    def u(self) -> np.ndarray:
        """The input ``u = F x`` at the state the problem was solved for."""
        return self.F @ self.x

    def V(self, x) -> float:
        """The upper bound ``xᵀPx`` at a state."""
        x = np.asarray(x, dtype=float)
        return float(x @ self.P @ x)

    def in_ellipsoid(self, x, tol: float = 1e-9) -> bool:
        """``xᵀQ⁻¹x ≤ 1`` (the invariant set of this solution)."""
        x = np.asarray(x, dtype=float)
        return float(x @ np.linalg.solve(self.Q, x)) <= 1 + tol

    def __repr__(self) -> str:
        # one line: no arrays (F, Q, x are in the attributes)
        nu, nx = np.shape(self.F)
        cert = "uncertified" if self.certificate is None else (
            "certified" if self.certificate.ok else "certificate FAILED")
        return (f"MPCSolution(nu={nu}, nx={nx}, gamma={self.gamma:.6g}, status={self.status!r}, "
                f"solver={self.solver!r}, {cert})")[:200]


_DEFAULTS = dict(u_norm="componentwise", y_norm="componentwise", X_diagonal=False,
                 multirate=False, x_scale=None, u_scale=None, gamma_scale=1.0)


class RobustMPC:
    """Kothare LMI robust MPC, Algorithm A (3.10) or B (3.11), with constraints (3.12)–(3.15).

    Two equivalent signatures: ``RobustMPC(problem, options=SolverOptions(...))`` with a
    :class:`~lpvctrl.mpc.problem.KothareProblem`, or the problem's fields directly,
    ``RobustMPC(sys, Q1, R, u_max=None, y_max=None, C_y=None, **keywords)`` (the problem is
    then built here). Either way the problem is validated once, in the KothareProblem.

    Parameters
    ----------
    sys : KothareProblem, PolytopicSystem or UncertainSystem
        The problem, or its model (a PolytopicSystem selects Algorithm A, an UncertainSystem
        Algorithm B).
    Q1 : (nx, nx) array
        State weight, symmetric positive semidefinite (with a model only).
    R : (nu, nu) array
        Input weight, symmetric positive definite (with a model only).
    u_max, y_max, C_y, u_norm, y_norm, X_diagonal, multirate, x_scale, u_scale, gamma_scale
        The fields of :class:`~lpvctrl.mpc.problem.KothareProblem` (with a model only).
    options : SolverOptions, optional
        How the problem is solved; or give its fields ``backend``, ``solvers``,
        ``solver_opts`` directly.
    solvers : list of str, optional
        Solver path (default: Clarabel alone — an on-line solve must be fast; SCS is a
        fallback only when named here). Each solver is tried with its options and then with
        the variants in :data:`MPC_SOLVER_VARIANTS`.
    solver_opts : dict, optional
        Per-solver options overriding :data:`MPC_SOLVER_OPTS`.
    backend : {"ipm", "cvxpy"}
        ``"ipm"`` (default): first the dense interior-point method
        :func:`lpvctrl.lmi.ipm.solve_lmi` on the cached LMI data
        (:mod:`lpvctrl.mpc.backends.dense`); its point is certified like any other and, when
        it is not usable or fails the certificate, the cvxpy problem is solved along
        ``solvers``. ``"cvxpy"``: the cvxpy problem only.
    diagnose : bool
        Name the constraint groups to relax when a solve is infeasible (:meth:`diagnose`).

    Attributes
    ----------
    problem : KothareProblem
        What is solved.
    options : SolverOptions
        How it is solved.
    sdp : KothareSDP
        Its SDP (scaled data and typed variables), shared by both backends.

    Raises
    ------
    DimensionError
        Wrong sizes, Q1 not PSD, R not PD, non-positive bounds (or bounds whose square
        overflows), unknown norm kinds (from :class:`~lpvctrl.mpc.problem.KothareProblem`).
    ArgumentError
        ``backend`` not ``"ipm"``/``"cvxpy"``, ``solvers`` not a list of installed solver
        names, ``solver_opts`` not a dict of option dicts, ``multirate``/``X_diagonal`` not
        booleans; a KothareProblem together with problem fields, or ``options`` together
        with solver fields; ``options`` not a SolverOptions.

    Examples
    --------
    >>> import numpy as np
    >>> import lpvctrl as lc
    >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
    ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
    >>> mpc = lc.RobustMPC(sys, np.eye(2), np.array([[0.1]]), u_max=1.0)
    >>> sol = mpc.solve([0.5, -0.2])
    >>> sol.certificate.ok, sol.solver, abs(float(sol.u[0])) <= 1.0
    (True, 'IPM', True)
    """

    def __init__(self, sys, Q1=None, R=None, u_max=None, y_max=None, C_y=None, *,
                 options: SolverOptions | None = None, u_norm: str = "componentwise",
                 y_norm: str = "componentwise", X_diagonal: bool = False,
                 multirate: bool = False, x_scale=None, u_scale=None,
                 gamma_scale: float = 1.0, solvers=None, solver_opts=None,
                 backend: str = "ipm", diagnose: bool = True):
        # the options first, before anything is stored or built
        if options is None:
            options = SolverOptions(backend, solvers, solver_opts, diagnose)
        elif not isinstance(options, SolverOptions):
            raise ArgumentError(f"options must be a SolverOptions, got "
                                f"{type(options).__name__}")
        elif (solvers is not None or solver_opts is not None or not _same(backend, "ipm")
              or not _same(diagnose, True)):
            raise ArgumentError("give either options=SolverOptions(...) or backend/solvers/"
                                "solver_opts/diagnose, not both")
        given = dict(u_norm=u_norm, y_norm=y_norm, X_diagonal=X_diagonal,
                     multirate=multirate, x_scale=x_scale, u_scale=u_scale,
                     gamma_scale=gamma_scale)
        if isinstance(sys, KothareProblem):
            extra = [n for n, v in dict(Q1=Q1, R=R, u_max=u_max, y_max=y_max, C_y=C_y).items()
                     if v is not None]
            extra += [n for n in PROBLEM_KEYWORDS if not _same(given[n], _DEFAULTS[n])]
            if extra:
                raise ArgumentError(f"RobustMPC(problem) takes the problem as it is: "
                                    f"{extra[0]} belongs in the KothareProblem")
            problem = sys
        else:
            problem = KothareProblem(sys, Q1, R, u_max, y_max, C_y, **given)
        self.problem = problem
        self.options = options
        self.sdp = KothareSDP(problem)
        solvers = options.solvers
        if solvers is None:
            solvers = ["CLARABEL"] if "CLARABEL" in cp.installed_solvers() else solver_path()
        #: The conic solver path, resolved.
        self.solvers = list(solvers)
        first = MPC_SOLVER_OPTS_MULTIRATE if problem.multirate else MPC_SOLVER_OPTS
        opts = {k: dict(v) for k, v in {**MPC_SOLVER_OPTS, **first}.items()}
        for k, v in (options.solver_opts or {}).items():
            opts.setdefault(k, {}).update(v)
        #: Per-solver options, resolved.
        self.solver_opts = opts
        self.margin = MPC_LMI_MARGIN
        self.margin_fast = MPC_LMI_MARGIN_FAST
        self._cvx = CvxpyBackend(self.sdp)
        self._dense = DenseBackend(self.sdp) if options.backend == "ipm" else None
        if self._dense is not None:
            # compile (or load) the IPM kernels now, not inside the first timed solve
            warm_up_ipm()
        # the certificate runs after every solve, on either backend
        warm_up_certificate()
        self._last_gamma = None
        self._last_ipm = None     # (ẑ, Z, s) of the last certified IPM point
        self._last_xhat = None    # and its normalized state x̂
        self._solving_xhat = None  # x̂ of the solve under way (kept with its point)
        #: The off-line solves a solve without a close previous point starts from
        #: (:meth:`prepare_cold_starts`; ``None``: the IPM's cold start).
        self.cold_starts: ColdStartTable | None = None
        #: The ``keep_rel_gap`` of the warm start (:data:`IPM_WARM_KEEP`; a
        #: :class:`~lpvctrl.mpc.multirate.MultirateMPC` sets its (3.19) updates' own).
        self.warm_keep = IPM_WARM_KEEP

    # -- the problem's description ------------------------------------------------------
    @property
    def sys(self):
        """The model of the problem."""
        return self.problem.sys

    @property
    def algorithm(self) -> str:
        """``"A"`` (3.10) or ``"B"`` (3.11)."""
        return self.problem.algorithm

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.problem.nx

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self.problem.nu

    @property
    def multirate(self) -> bool:
        """Whether the previous-gain LMIs (3.19c–e) are imposed."""
        return self.problem.multirate

    @property
    def con(self) -> cons.Constraints:
        """The validated constraints of the problem."""
        return self.problem.con

    @property
    def Q1(self) -> np.ndarray:
        """The state weight (validated, read-only)."""
        return self.problem.Q1

    @property
    def R(self) -> np.ndarray:
        """The input weight (validated, read-only)."""
        return self.problem.R

    @property
    def Dx(self) -> np.ndarray:
        """The state scaling ``x = Dx x̃`` (diagonal)."""
        return self.problem.Dx

    @property
    def Du(self) -> np.ndarray:
        """The input scaling ``u = Du ũ`` (diagonal)."""
        return self.problem.Du

    @property
    def backend(self) -> str:
        """``"ipm"`` or ``"cvxpy"``."""
        return self.options.backend

    @property
    def n_lmis(self) -> int:
        """Number of LMIs of the SDP (positivity of Q, Λ, T excluded)."""
        return self._cvx.n_lmis

    @property
    def cvxpy_problem(self) -> cp.Problem:
        """The cvxpy problem of the SDP (DPP: built once, re-solved with new parameters)."""
        return self._cvx.problem

    @property
    def settings(self) -> dict:
        """The problem's fields and the backend/solvers as given (what a saved design
        stores; the SDP is rebuilt on load)."""
        s = self.problem.settings()
        s.update(solvers=None if self.options.solvers is None else list(self.options.solvers),
                 backend=self.options.backend)
        return s

    def _numeric_lmis(self, x, Q, Y, g, mvals, F_prev=None, mvals_prev=None):
        """Every LMI at a point in original coordinates (``mvals`` a :class:`Multipliers`
        or a dict of its fields); see :meth:`KothareSDP.numeric_lmis`."""
        def mult(m):
            return m if m is None or isinstance(m, Multipliers) else Multipliers(**m)
        return self.sdp.numeric_lmis(np.asarray(x, dtype=float), Q, Y, g, mult(mvals), F_prev,
                                     mult(mvals_prev))

    def check_state(self, x) -> np.ndarray:
        """Validate a state vector.

        Parameters
        ----------
        x : (nx,) array_like

        Returns
        -------
        ndarray
            ``x`` as a float vector.

        Raises
        ------
        DimensionError
            ``x`` of the wrong length, not real or not finite.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> lc.RobustMPC(sys, np.eye(2), np.eye(1), backend="cvxpy").check_state([1, 2])
        array([1., 2.])
        """
        return as_vector(x, "x", self.nx)

    def check_gain(self, F, name: str = "F_prev") -> np.ndarray:
        """Validate a gain ``(nu, nx)``.

        Parameters
        ----------
        F : (nu, nx) array_like
        name : str
            Used in error messages.

        Returns
        -------
        ndarray

        Raises
        ------
        DimensionError
            Wrong shape, not real or not finite.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> lc.RobustMPC(sys, np.eye(2), np.eye(1), backend="cvxpy").check_gain([[0, 1]])
        array([[0., 1.]])
        """
        return as_matrix(F, name, (self.nu, self.nx))

    # ------------------------------------------------------------ on-line contract (sim.py)
    @property
    def last(self):
        """:class:`lpvctrl.sim.StepRecord` of the latest :meth:`step` (None before)."""
        return self.__dict__.get("_last_record")

    def reset(self, x0) -> MPCSolution:
        """Start a receding-horizon run: solve at ``x0`` (raises when no certified solution).

        The solve does not warm-start from the previous run: it starts from the nearest
        template of :attr:`cold_starts` (:meth:`prepare_cold_starts`), else cold, so a reset
        controller repeats a fresh one's iterates.

        Parameters
        ----------
        x0 : (nx,) array
            The initial state.

        Returns
        -------
        MPCSolution
            The certified solution at ``x0``, kept for :meth:`step`.

        Raises
        ------
        DimensionError
            ``x0`` of the wrong length, not real or not finite.
        InfeasibleError, SolverError
            No certified solution at ``x0`` (the message names ``x0`` and keeps the
            diagnosis; ``.attempts``, ``.solve_time`` are the failed solve's).

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
        ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> mpc = lc.RobustMPC(sys, np.eye(2), np.array([[0.1]]), u_max=1.0)
        >>> mpc.reset([0.5, -0.2]).certificate.ok
        True
        """
        x0 = self.check_state(x0)
        self._k = 0
        self._last_record = None
        # a new run does not start from the previous run's last point: from the templates of
        # prepare_cold_starts, or cold (a reset controller repeats a fresh one's iterates)
        self._forget_warm_point()
        try:
            self._kept = self.solve(x0)
        except (InfeasibleError, SolverError) as exc:
            raise _again(exc, f"reset: no certified solution at x0 = {x0.tolist()}: "
                                  f"{exc}") from exc
        self._kept_fresh_at = x0
        return self._kept

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """One sample of the receding-horizon policy: solve at ``x_k``, return ``u_k = F x_k``.

        A solve that fails (infeasible, solver fault) keeps the last certified solution when
        ``x_k`` lies in its invariant ellipsoid ``x_kᵀQ⁻¹x_k ≤ 1``: (3.10) holds for every
        vertex there, so the kept gain still satisfies the constraints and decreases ``V``
        (the fallback is recorded in :attr:`last`). ``delta``, ``rho``, ``t`` are not used
        (the MPC is robust to δ).

        Parameters
        ----------
        x : (nx,) array
            The measured state ``x_k``.
        delta, rho, t : optional
            Ignored (the on-line contract of :func:`lpvctrl.sim.simulate`).

        Returns
        -------
        ndarray
            ``u_k = F x_k``.

        Raises
        ------
        NotInitializedError
            Before :meth:`reset`.
        DimensionError
            ``x`` of the wrong length, not real or not finite.
        InfeasibleError, SolverError
            The solve failed and ``x_k`` is outside the kept solution's ellipsoid.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
        ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> mpc = lc.RobustMPC(sys, np.eye(2), np.array([[0.1]]), u_max=1.0)
        >>> _ = mpc.reset([0.5, -0.2])
        >>> u = mpc.step([0.5, -0.2])
        >>> mpc.last.mode, bool(abs(u[0]) <= 1.0)
        ('kothare', True)
        """
        kept = self.__dict__.get("_kept")
        if kept is None:
            raise NotInitializedError("call reset(x0) before step()")
        x = self.check_state(x)
        t0 = time.perf_counter()
        fallbacks: tuple[str, ...] = ()
        if self._k == 0 and np.array_equal(x, self._kept_fresh_at):
            sol, mode = kept, "kothare"  # reset solved at this very state
        else:
            try:
                sol, mode = self.solve(x), "kothare"
            except (InfeasibleError, SolverError) as exc:
                if not kept.in_ellipsoid(x):
                    raise _again(exc, f"step {self._k}: no certified solution at x = "
                                      f"{x.tolist()} and x is outside the kept solution's "
                                      f"invariant ellipsoid: {exc}") from exc
                sol, mode = kept, "kept"
                fallbacks = (f"{type(exc).__name__}: kept the solution of x = "
                             f"{kept.x.tolist()} (x inside its invariant ellipsoid)",)
        with np.errstate(over="ignore", invalid="ignore"):
            u = sol.F @ x
        if not np.all(np.isfinite(u)):
            raise DimensionError(f"x = {x.tolist()} is too large: u = F x overflows")
        self._kept = sol
        self._last_record = StepRecord(self._k, u, mode, bool(sol.certificate is None
                                                              or sol.certificate.ok),
                                       time.perf_counter() - t0, float(sol.gamma), fallbacks,
                                       {"F": sol.F, "Q": sol.Q, "solver": sol.solver,
                                        "certificate": sol.certificate})
        self._k += 1
        return u

    def to_record(self) -> dict:
        """System and settings, for :func:`lpvctrl.io.save_design` (solver options excluded).

        Returns
        -------
        dict
            ``sys`` and the keywords of the legacy signature (``Q1, R, u_max, …, solvers,
            backend``): :meth:`from_record` rebuilds and re-validates the problem.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> rec = lc.RobustMPC(sys, np.eye(2), np.eye(1), u_max=1.0).to_record()
        >>> rec["u_max"], rec["backend"]
        (array([1.]), 'ipm')
        """
        rec = {k: (np.asarray(v, dtype=float) if isinstance(v, (list, tuple, np.ndarray))
                   and k != "solvers" else v) for k, v in self.settings.items()}
        return dict(sys=self.sys, **rec)

    @classmethod
    def from_record(cls, d: dict) -> RobustMPC:
        """Rebuild a controller from :meth:`to_record`'s dict (every setting re-validated).

        Parameters
        ----------
        d : dict
            ``sys`` and the keywords of the legacy signature.

        Returns
        -------
        RobustMPC

        Raises
        ------
        ArgumentError
            ``d`` not a dict, or an unknown key.
        DimensionError
            As the constructor.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> mpc = lc.RobustMPC(sys, np.eye(2), np.eye(1), u_max=1.0)
        >>> lc.RobustMPC.from_record(mpc.to_record()).problem.u_max
        array([1.])
        """
        if not isinstance(d, dict):
            raise ArgumentError(f"d must be a dict of settings, got {type(d).__name__}")
        known = {"sys", "Q1", "R", "u_max", "y_max", "C_y", "solvers", "solver_opts",
                 "backend", *PROBLEM_KEYWORDS}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ArgumentError(f"d has the unknown setting {unknown[0]!r}")
        return cls(**d)

    def solve(self, x, F_prev=None) -> MPCSolution:
        """Solve (3.10)/(3.11) — or (3.19) when ``multirate`` — at state ``x``.

        Parameters
        ----------
        x : (nx,) array
            Measured state.
        F_prev : (nu, nx) array, optional
            The previous gain F̄ (required when ``multirate=True``, ignored otherwise).

        Returns
        -------
        MPCSolution
            Certified: ``.F``, ``.gamma`` (the exact certified bound), ``.Q``, ``.status``,
            ``.certificate``, ``.report`` (every attempt, solver time).

        Raises
        ------
        DimensionError
            ``x`` has the wrong size or contains NaN/inf; ``F_prev`` of the wrong size.
        ArgumentError
            ``F_prev`` missing with ``multirate=True`` (3.19); ``x`` so large (scaled norm
            above :data:`STATE_SCALE_MAX`) that γ ∝ ‖x‖² leaves the float range.
        InfeasibleError
            No certified solution and some attempt said infeasible (e.g. ``x`` outside every
            admissible invariant ellipsoid). The message names ``x`` and, when the diagnosis
            is on (:class:`SolverOptions` ``diagnose``), the constraint groups whose removal
            restores feasibility; ``.status``, ``.attempts``, ``.solve_time`` are those of the
            failed solve.
        SolverError
            Every solver failed otherwise.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
        ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> mpc = lc.RobustMPC(sys, np.eye(2), np.array([[0.1]]), u_max=1.0)
        >>> sol = mpc.solve([0.5, -0.2])
        >>> bool(sol.in_ellipsoid([0.5, -0.2])), sol.status
        (True, 'optimal')
        """
        t0 = time.perf_counter()
        x = self.check_state(x)
        p = self.problem
        xs = x / p.Dx
        scale, x_hat = cons.state_scale(xs)
        if scale > STATE_SCALE_MAX:
            # γ, Q ∝ ‖x̃‖² would leave the float range: no solver can return them (the
            # former result was a SolverError after overflow warnings, or a false
            # "infeasible")
            raise ArgumentError(f"x is too large for (3.10): its scaled norm {scale:.3e} "
                                f"exceeds {STATE_SCALE_MAX:.0e}, where the bound γ ∝ ‖x‖² "
                                "leaves the floating-point range")
        with np.errstate(over="ignore"):   # ‖x̃‖² = inf: the clip gives the full margin
            robust = self.margin * float(np.clip(np.dot(xs, xs), 1e-6, 1.0))
        Fp, Fps = None, None
        if p.multirate:
            if F_prev is None:
                raise ArgumentError("multirate=True: solve(x, F_prev) needs the previous gain")
            Fp = self.check_gain(F_prev)
            Fps = (Fp * (1.0 / p.Du)[:, None]) * p.Dx[None, :]
        cvx = self._cvx
        accepted = {}

        def check() -> Certificate:
            Qs, Ys, g, mv, mvp = cvx.values()
            cert, gamma = self._certify(x, Qs, Ys, g, mv, mvp, Fp)
            accepted.update(values=(Qs, Ys, g), gamma=gamma)
            return cert

        rep, values, gamma_cert = None, None, None
        fast_attempts, fast_time = [], 0.0
        if self._dense is not None:
            rep, found, fast_time = self._solve_dense(x, scale, x_hat, Fp, Fps, fast_attempts)
            if found is not None:
                values, gamma_cert = found
        if rep is None:
            # the cvxpy parameters only now: setting them costs ~1 ms, which the IPM path
            # (it never reads them) does not pay
            cvx.set(xs, robust, Fps)
            # the conic path with the small margin first (the same optimum as the IPM's), then
            # with the robust one; the small margin only when the IPM reached a point at all
            # (an IPM that diverged on both margins signals infeasibility: one conic attempt,
            # with the robust margin)
            reached = self._dense is None or any("worst margin" in m for _, m in fast_attempts)
            tight = False
            if reached:
                cvx.set(xs, robust * self.margin_fast / self.margin)
                try:
                    rep, tight = self._solve_path(check, accepted)
                except (InfeasibleError, SolverError) as exc:
                    fast_attempts.append(("conic, small margin", str(exc.status)))
            if rep is None:
                cvx.set(xs, robust)
                try:
                    rep, _ = self._solve_path(check, accepted)
                except InfeasibleError as exc:
                    raise self._infeasible(x, Fp, exc, fast_attempts, fast_time) from exc
            elif not tight:
                # no tight point at the small margin: the robust margin's point, if tighter
                # (it keeps the point off the boundary the exact bound pays for)
                kept = dict(accepted)
                cvx.set(xs, robust)
                try:
                    rob, _ = self._solve_path(check, accepted)
                except (InfeasibleError, SolverError) as exc:
                    rep.attempts += [("conic, robust margin", str(exc.status))]
                    rob = None
                if rob is not None and accepted["gamma"] < kept["gamma"]:
                    rob.attempts = rep.attempts + rob.attempts
                    rob.solve_time += rep.solve_time
                    rep = rob
                else:
                    if rob is not None:
                        rep.attempts += rob.attempts
                        rep.solve_time += rob.solve_time
                    accepted.clear()
                    accepted.update(kept)
            rep.attempts = fast_attempts + rep.attempts
            rep.solve_time += fast_time   # the IPM's time counts as solver time too
            values, gamma_cert = accepted["values"], accepted["gamma"]
        Qs, Ys, g = values
        self._last_gamma = g
        Q, Y = self.sdp.to_original_QY(Qs, Ys)
        # the gain of the certificate (KothareSDP.certify proves (Q, F Q) for this F)
        F = self.sdp.applied_gain(Q, Y)
        Y = F @ Q
        rep.wall_time = time.perf_counter() - t0
        return MPCSolution(F=F, gamma=float(gamma_cert), Q=Q,
                           status=str(rep.status), x=x, Y=Y, solver=rep.solver,
                           certificate=rep.certificate, report=rep, F_prev=Fp,
                           gamma_solver=g * p.gs)

    def _certify(self, x, Qs, Ys, g, mv, mvp, Fp):
        """:meth:`KothareSDP.certify` of a scaled point (multipliers mapped back first);
        ``(certificate, γ)`` with the solver's γ when no exact bound exists."""
        sdp = self.sdp
        mv = sdp.to_original(mv)
        mvp = sdp.to_original(mvp) if mvp is not None else None
        cert, gamma = sdp.certify(x, Qs, Ys, g, mv, mvp, Fp)
        return cert, (g * self.problem.gs if gamma is None else gamma)

    def _solve_dense(self, x, s, x_hat, Fp, Fps, attempts):
        """The fast path: the dense IPM on the normalized SDP with the small margin, then with
        the robust one; with the floored bounds first (:data:`BOUND_SCALE_FLOOR`), then, if
        they gave no certified point, with the true ones.

        Returns ``(report, ((Q̃, Ỹ, γ̃), γ), ipm_time)``, with ``None, None`` in place of the
        first two when no point passed the certificate (every attempt is recorded in
        ``attempts``). ``s, x_hat``: the normalization of
        :func:`~lpvctrl.mpc.constraints.state_scale`.
        """
        # the margins of the scaled problem, M ⪰ m·min(1, ‖x̃‖²)·I (MPC_LMI_MARGIN), in
        # normalized units
        rel = min(1.0, 1.0 / (s * s))
        sb = max(s, BOUND_SCALE_FLOOR * float(np.sqrt(self._dense.bound_min)))
        total = 0.0
        for b in ((sb, s) if sb > s else (s,)):
            for m in (self.margin_fast, self.margin):
                rep, found, t = self._solve_dense_once(x, s, x_hat, 1.0 / (b * b), Fp, Fps,
                                                       attempts, m * rel,
                                                       self.sdp.margin * rel)
                total += t
                if rep is not None:
                    rep.solve_time = total
                    return rep, found, total
        return None, None, total

    def _solve_dense_once(self, x, s, x_hat, inv_sb2, Fp, Fps, attempts, margin, fixed):
        """One IPM solve on the cached, normalized LMI data with margin ``margin``, then the
        certificate; a warm-started solve that yields no certified point, or a certified one
        that is not ``optimal``, is repeated from the cold start (a warm point far from the
        new optimum can stall the IPM), and the smaller certified γ is kept.

        A certified but stalled warm start used to end the solve: after a solve at x = (1, 0)
        the warm start at x = 0 stopped ``numerical`` in one iteration at the previous point,
        certified γ = 18.38 — a valid bound, 10¹⁸ times the optimum, kept for every state up
        to ‖x‖ ≈ 1e-9 (a fresh controller: 1.8e-299).
        """
        dense = self._dense
        if Fps is not None:
            dense.set_previous_gain(Fps)
        blocks = dense.normalized_blocks(x_hat, margin, inv_sb2, fixed)
        self._solving_xhat = np.array(x_hat, dtype=float)
        warm = self._warm_kw(dense, s, x_hat, Fp is None)
        total, best = 0.0, None
        for kw in ([warm, {}] if warm else [{}]):
            rep, found, t = self._dense_attempt(x, s, Fp, blocks, attempts, kw)
            total += t
            if rep is None:
                continue
            if best is None or found[1] < best[1][1]:
                # the warm point of the next sample is the kept point's
                best = (rep, found, self._last_ipm, self._last_xhat)
            if rep.status == "optimal":
                break
        if best is None:
            return None, None, total
        rep, found, self._last_ipm, self._last_xhat = best
        rep.solve_time = total
        rep.attempts = list(attempts)
        return rep, found, total

    def _dense_attempt(self, x, s, Fp, blocks, attempts, kw):
        """:func:`solve_lmi` from the start ``kw`` on the data normalized by ``s`` and the
        certificate of its point (mapped back, ``z = s²·ẑ``)."""
        dense = self._dense
        res = solve_lmi(dense.c, blocks, **kw, keep_rel_gap=self.warm_keep, **IPM_OPTS)
        tag = "warm start, " if kw else ""
        rep = SolveReport(solve_time=res.solve_time)
        # any finite iterate is worth certifying: an IPM that stopped on a numerical
        # difficulty near the optimum still holds an interior point (the certificate decides)
        if not np.all(np.isfinite(res.z)) or res.status == "diverged":
            attempts.append(("IPM", f"{tag}{res.status} after {res.iterations} iterations"))
            return None, None, res.solve_time
        Qs, Ys, g, mv, mvp = dense.unpack((s * s) * res.z)
        try:
            cert, gamma = self._certify(x, Qs, Ys, g, mv, mvp, Fp)
        except (ValueError, np.linalg.LinAlgError) as exc:
            attempts.append(("IPM", f"{tag}{res.status}, check failed to evaluate: {exc}"))
            return None, None, res.solve_time
        attempts.append(("IPM", f"{tag}{res.status} in {res.iterations} iterations, "
                                f"worst margin {cert.worst:.3e}"))
        if not cert.ok:
            return None, None, res.solve_time
        rep.solver, rep.status, rep.certificate = "IPM", res.status, cert
        self._last_ipm = (np.array(res.z_warm),
                          None if res.Z_warm is None else np.array(res.Z_warm), s)
        self._last_xhat = self._solving_xhat
        rep.attempts = list(attempts)
        rep.iterations = res.iterations
        return rep, ((Qs, Ys, g), gamma), res.solve_time

    def _forget_warm_point(self) -> None:
        """Drop the last IPM point: the next dense solve starts from the templates or cold."""
        self._last_ipm = self._last_xhat = self._last_gamma = None

    def _start_from_gain_family(self, base: RobustMPC) -> None:
        """Take the last IPM point of ``base`` — the (3.10) controller of the same problem —
        as this (3.19) controller's warm start, lifted by
        :meth:`~lpvctrl.mpc.backends.dense.DenseBackend.lifted_point` (the F̄ family's
        multipliers and duals copied from the gain family's).

        The first update of a multirate loop solves (3.19) with F̄ the gain of the initial
        (3.10) solution; from that solution lifted it took 19 IPM iterations instead of 30 from
        the cold start on the NPP's M = 20 loop (docs/lmi.md). Nothing happens without a dense
        path on both or without a point of ``base``; the certificate judges the result as
        always, and a warm solve without a certified point is repeated from the cold start.
        """
        last = base._last_ipm
        if self._dense is None or base._dense is None or last is None or last[1] is None:
            return
        z, Z = self._dense.lifted_point(base._dense, last[0], last[1])
        self._last_ipm = (z, Z, last[2])
        self._last_xhat = base._last_xhat
        self._last_gamma = base._last_gamma

    def _warm_kw(self, dense, s: float, x_hat=None, templates: bool = False) -> dict:
        """The start-point keywords of :func:`solve_lmi` under :data:`IPM_WARM_START` for the
        SDP normalized by ``s``: the last IPM point (normalized by its own ``s_prev``) mapped to
        this normalization, the dual as it is. With :attr:`cold_starts` (``templates``: the
        (3.10)/(3.11) family set the table was solved for) the nearest template takes its
        place when there is no last point, or when the state's norm changed more than
        :data:`~lpvctrl.mpc.cold_starts.COLD_START_JUMP` times since it and the template is
        nearer (:func:`~lpvctrl.mpc.cold_starts.start_distance`)."""
        mode, (s_shift, z_shift) = IPM_WARM_START, IPM_WARM_SHIFT
        last = self._last_ipm
        jump = last is not None and abs(np.log(s / last[2])) > np.log(COLD_START_JUMP)
        # the table is looked up only where it can be used (no previous point, or a jump)
        near = (self.cold_starts.nearest(0, x_hat, s)
                if templates and self.cold_starts is not None and x_hat is not None
                and (last is None or jump) else None)
        if near is not None and mode in ("primal", "primal-dual") and (
                last is None or start_distance(x_hat, s, near[3], near[2])
                < start_distance(x_hat, s, self._last_xhat, last[2])):
            last = (near[0], near[1], near[2])
        if mode in ("primal", "primal-dual") and last is not None:
            # the previous point in the new normalization, z = s_prev²·ẑ_prev = s²·ẑ: Kothare's
            # argument makes the previous (Q, Y, γ) feasible at the next state (x₊ ∈ E(Q)),
            # which ẑ_prev alone is not (measured: 10 instead of 11 iterations on the (3.10)
            # loops, 18–21 instead of 21–27 on the (3.19) updates of the M = 20 policy)
            kw = dict(z0=(last[2] / s) ** 2 * last[0], shift=s_shift,
                      centering=IPM_WARM_CENTERING)
            if mode == "primal-dual" and last[1] is not None:
                kw.update(Z0=last[1], dual_shift=z_shift)
            return kw
        if mode is not None and self._last_gamma is not None:
            # γ̃ only (it changes slowly; the rest of z starts at 0)
            z0 = np.zeros(dense.n_variables)
            z0[dense.gamma_index] = self._last_gamma / (s * s)
            return dict(z0=z0, shift=s_shift)
        return {}

    def prepare_cold_starts(self, scales=(1.0,), directions=None) -> ColdStartTable:
        """Solve (3.10)/(3.11) off-line at template states; a solve without a close previous
        point starts from them.

        The dense IPM solves the SDP from its cold start at ``x = Dx·(s·d)`` for every
        direction ``d`` and scale ``s`` of the *scaled* state ``x̃ = x/Dx`` (the SDP's own
        normalization, ``x_scale``); each certified IPM solve's kept iterate is stored in
        :attr:`cold_starts`. A later solve with no previous IPM point, or whose state norm
        changed more than :data:`~lpvctrl.mpc.cold_starts.COLD_START_JUMP` times since it (a
        reference step, a new run), starts from the nearest template instead
        (:mod:`lpvctrl.mpc.cold_starts`). Only the start changes: the point goes through the
        same certificate, and a start that yields no certified point is repeated from the
        cold start. The controller's own last point is left as it was. The table is not part
        of :meth:`to_record` (a loaded design prepares its own).

        Parameters
        ----------
        scales : sequence of float
            Norms ``‖x̃‖`` of the templates, ``> 0``.
        directions : (k, nx) array_like, optional
            Directions of ``x̃`` (normalized here; default
            :func:`~lpvctrl.mpc.cold_starts.template_directions`).

        Returns
        -------
        ColdStartTable
            :attr:`cold_starts` (one cell, ``0``), with the ``skipped`` template states (no
            certified IPM point) and the ``build_time``.

        Raises
        ------
        ArgumentError
            No dense IPM (``backend="cvxpy"``), a multirate (3.19) controller (its SDP depends
            on the previous gain F̄), or a scale outside
            ``[STATE_SCALE_MIN, STATE_SCALE_MAX]``.
        DimensionError
            ``directions`` not a finite ``(k, nx)`` array or with a zero row, ``scales`` not a
            vector of real numbers.
        """
        if self._dense is None:
            raise ArgumentError("prepare_cold_starts needs the dense IPM: build the "
                                "controller with backend='ipm'")
        if self.problem.multirate:
            raise ArgumentError("prepare_cold_starts: the (3.19) SDP depends on the previous "
                                "gain F̄; templates are for (3.10)/(3.11) only")
        sc, d = template_states(scales, directions, self.nx,
                                max(STATE_SCALE_MIN, 1.0 / STATE_SCALE_MAX))
        t0 = time.perf_counter()
        table = ColdStartTable(self.nx)
        saved = (self._last_ipm, self._last_xhat, self._last_gamma, self.cold_starts)
        self.cold_starts = None
        try:
            for x_hat in d:
                for s in sc.tolist():
                    self._forget_warm_point()
                    x = self.problem.Dx * (s * x_hat)
                    try:
                        sol = self.solve(x)
                    except (InfeasibleError, SolverError):
                        sol = None
                    if sol is None or sol.solver != "IPM" or self._last_ipm is None:
                        table.skipped.append((0, x))
                        continue
                    z, Z, s_t = self._last_ipm
                    table.add(0, self._last_xhat, s_t, z, Z)
        finally:
            # the run's own point (and the previous table, should a solve raise) come back
            self._last_ipm, self._last_xhat, self._last_gamma, self.cold_starts = saved
        table.build_time = time.perf_counter() - t0
        self.cold_starts = table
        return table

    def _solve_path(self, check, accepted: dict) -> tuple[SolveReport, bool]:
        """The cvxpy attempts: every solver of the path with its options, then its variants;
        ``(report, tight)``, ``tight`` when the kept point is ``optimal`` and within
        :data:`LADDER_GAMMA_GAP` of the solver's γ.

        :func:`lpvctrl.lmi.core.solve_verified` (the package's one ladder): InfeasibleError
        when some attempt reported infeasibility or failed its certificate, SolverError when
        every attempt failed otherwise. A certified point that is not ``optimal``, or whose
        certified γ (the exact bound) exceeds the solver's own γ by more than
        :data:`LADDER_GAMMA_GAP`, does not end the ladder: the rest of it runs until a point
        is both, and the smallest certified γ is kept (``accepted`` — what ``check`` stored —
        is restored to it). At the NPP's x(0), Clarabel with static regularization ended
        ``optimal_inaccurate`` at a point certified 18.7 % above the IPM's γ (its exact bound
        21 % above its own γ); without equilibration, the next variant, within 1.5e-4. On a
        (3.19) update of the NPP loop Clarabel's first answer was ``optimal`` with its exact
        bound 34 % above its own γ (a point at the boundary of a γ-free LMI); the variants
        gave 14 %, 4.3 % and 6e-4.
        """
        ladder = []
        for name in self.solvers:
            variants = [self.solver_opts.get(name, {})] + MPC_SOLVER_VARIANTS.get(name, [])
            if self.multirate and name in MPC_SOLVER_OPTS:
                variants.insert(1, MPC_SOLVER_OPTS[name])
            ladder += [(name, opts) for opts in variants]
        what = f"robust MPC (Algorithm {self.algorithm}) at x"
        gs = self.problem.gs

        def tight(rep, acc) -> bool:
            # optimal, and its exact bound within LADDER_GAMMA_GAP of the solver's own γ
            return (rep.status == "optimal"
                    and acc["gamma"] <= (1.0 + LADDER_GAMMA_GAP) * acc["values"][2] * gs)

        best = solve_verified(self._cvx.problem, check, what=what, ladder=ladder)
        kept = dict(accepted)
        tried, spent, wall = list(best.attempts), best.solve_time, best.wall_time
        # one attempt is recorded per rung, so the rungs not run yet follow them
        rest = ladder[len(best.attempts):]
        while not tight(best, kept) and rest:
            try:
                rep = solve_verified(self._cvx.problem, check, what=what, ladder=rest)
            except (InfeasibleError, SolverError) as exc:
                tried += exc.attempts
                spent += exc.solve_time
                break
            tried += rep.attempts
            spent += rep.solve_time
            wall += rep.wall_time
            rest = rest[len(rep.attempts):]
            if accepted["gamma"] < kept["gamma"]:
                best, kept = rep, dict(accepted)
        accepted.clear()
        accepted.update(kept)
        best.attempts, best.solve_time, best.wall_time = tried, spent, wall
        return best, tight(best, kept)

    # -- infeasibility diagnosis ---------------------------------------------------------
    def diagnose(self, x, F_prev=None) -> list[str]:
        """The constraint groups whose removal alone makes the problem feasible at ``x``.

        Each group — ``"u_max"`` (3.12)/(3.15), ``"y_max"`` (3.13)/(3.14), ``"initial"``
        (3.10c) ``x ∈ E``, and for (3.19) ``"previous"`` (3.19c–e) — is dropped in turn and
        the relaxed SDP — the problem's own dense data with that group's blocks (and the
        variables only they contain) removed — solved by the dense IPM; a group is listed
        when the IPM's point
        satisfies every remaining LMI (proven positive definite; the solve imposes the
        margins, which are the slack for that proof). When no
        single group restores feasibility and both bounds are present, ``"u_max+y_max"`` is
        listed if dropping both does. Cheap (a few small dense solves), and evidence, not a
        certified design.

        Parameters
        ----------
        x : (nx,) array
            The state.
        F_prev : (nu, nx) array, optional
            The previous gain F̄ (required when ``multirate``).

        Returns
        -------
        list of str
            The groups, in the order above (empty when none restores feasibility).

        Raises
        ------
        DimensionError
            ``x`` or ``F_prev`` of the wrong size or not finite.
        ArgumentError
            ``F_prev`` missing with ``multirate=True`` (3.19).

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
        ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> mpc = lc.RobustMPC(sys, np.eye(2), np.array([[0.1]]), u_max=0.05)
        >>> mpc.diagnose([40.0, -30.0])
        ['u_max', 'initial']
        """
        x = self.check_state(x)
        p = self.problem
        Fp = None
        if p.multirate:
            if F_prev is None:
                raise ArgumentError("multirate=True: diagnose(x, F_prev) needs the previous "
                                    "gain")
            Fp = self.check_gain(F_prev)
        return self._relaxations(x, Fp)

    def _relaxations(self, x, Fp) -> list[str]:
        p = self.problem
        # the dense data of the problem itself, restricted per group (no rebuild); the cvxpy
        # backend builds it on the first diagnosis
        dense = self._dense
        if dense is None:
            dense = self.__dict__.get("_diag_dense")
            if dense is None:
                dense = self._diag_dense = DenseBackend(self.sdp)
        xs = x / p.Dx
        if Fp is not None:
            dense.set_previous_gain((Fp * (1.0 / p.Du)[:, None]) * p.Dx[None, :])
        with np.errstate(over="ignore"):   # ‖x̃‖² = inf: the clip gives the full margin
            margin = self.margin * float(np.clip(np.dot(xs, xs), 1e-6, 1.0))
        groups = []
        if p.con.u_max is not None:
            groups.append(GROUP_INPUT)
        if p.con.y_max is not None:
            groups.append(GROUP_OUTPUT)
        groups.append(GROUP_INITIAL)
        if p.multirate:
            groups.append(GROUP_PREVIOUS)
        found = [g for g in groups if _relaxed_feasible(dense, xs, margin, {g})]
        if not found and p.con.u_max is not None and p.con.y_max is not None and \
                _relaxed_feasible(dense, xs, margin, {GROUP_INPUT, GROUP_OUTPUT}):
            found.append(f"{GROUP_INPUT}+{GROUP_OUTPUT}")
        return found

    def _infeasible(self, x, Fp, exc, fast_attempts, fast_time) -> InfeasibleError:
        """The InfeasibleError of a failed solve, with the diagnosis when it is on."""
        what = f"robust MPC ({self.problem.equation}) at x = {x.tolist()} is infeasible"
        if self.options.diagnose:
            groups = self._relaxations(x, Fp)
            if groups:
                parts = []
                for g in groups:
                    if "+" in g:
                        parts.append(f"feasible only without both {DIAGNOSIS[GROUP_INPUT][0]} "
                                     f"and {DIAGNOSIS[GROUP_OUTPUT][0]}: loosen both bounds or "
                                     "start closer to the origin")
                    else:
                        parts.append(f"feasible without {DIAGNOSIS[g][0]}: {DIAGNOSIS[g][1]}")
                what += "; " + "; ".join(parts)
            else:
                what += ("; no constraint group's removal restores feasibility (the decrease "
                         "LMIs (3.10d)/(3.11d) have no solution: the model is not robustly "
                         "stabilizable by one quadratic function)")
        return InfeasibleError(f"{what} ({exc})", status=exc.status, margin=exc.margin,
                               attempts=fast_attempts + exc.attempts,
                               solve_time=exc.solve_time + fast_time)

    def __repr__(self) -> str:
        return (f"RobustMPC(algorithm={self.algorithm!r}, nx={self.nx}, nu={self.nu}, "
                f"vertices={len(self.problem.A)}, lmis={self.n_lmis}, "
                f"multirate={self.multirate})")



def _same(a, b) -> bool:
    """A keyword equal to its default (``None``, a flag, a string or a number)."""
    if a is None or b is None:
        return a is b
    if isinstance(a, (bool, np.bool_)) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    if isinstance(a, numbers.Real) and isinstance(b, numbers.Real):
        return float(a) == float(b)
    return False


def _relaxed_feasible(dense: DenseBackend, xs: np.ndarray, margin: float, drop: set) -> bool:
    """Whether the dense IPM, solving the SDP without the groups ``drop`` at ``x̃`` with the
    robust margin, finds a point that satisfies every remaining LMI (proven positive
    definite, without the margins)."""
    c, shifted, plain = dense.relaxed(xs, margin, drop)
    res = solve_lmi(c, shifted, **IPM_OPTS)
    return blocks_hold(plain, res.z)


def _again(exc, message: str):
    """The same kind of error with a new message and the failed solve's fields kept."""
    if isinstance(exc, InfeasibleError):
        return InfeasibleError(message, status=exc.status, margin=exc.margin,
                               attempts=exc.attempts, solve_time=exc.solve_time)
    return SolverError(message, status=exc.status, attempts=exc.attempts,
                       solve_time=exc.solve_time)


# ---------------------------------------------------------------------------------------
def input_rate_augmentation(sys: PolytopicSystem, Q1, R, u_max=None, du_max=None, y_max=None,
                            C_y=None, u_prev_weight=None):
    """Remark 3.2 / (3.16): rate constraints by augmenting the state with ``u(k−1)``.

    The augmented model is ``[x+; u] = [[A, B], [0, I]] [x; u(k−1)] + [B; I] Δu`` with the
    input ``Δu = u(k) − u(k−1)``. The bounds on ``u`` become per-row output constraints on the
    successor (its ``u(k−1)``-part is ``u(k)``), the bounds on ``y = C_y x`` stay output rows,
    and ``du_max`` becomes the input bound of the augmented problem.

    The thesis gives no augmented cost. The augmented A has unit eigenvalues (the ``u(k−1)``
    integrators), so ``u(k−1)`` must be weighted: the augmented ``Q1`` is
    ``blkdiag(Q1, W)`` with ``W = u_prev_weight`` (default ``R``: the stage cost then weighs
    ``u(k)`` like the original problem, one step later), and the augmented ``R`` weighs Δu.

    Returns
    -------
    aug : PolytopicSystem
        Augmented model (state ``[x; u(k−1)]``, input Δu).
    kwargs : dict
        ``Q1, R, u_max, y_max, C_y`` for :class:`RobustMPC` on ``aug``.
    """
    if not isinstance(sys, PolytopicSystem):
        raise ArgumentError(f"sys must be a PolytopicSystem (input_rate_augmentation), got "
                            f"{type(sys).__name__}")
    if sys.dt is None:
        raise ArgumentError("sys must be a discrete-time model (dt is None)")
    if sys.nu == 0:
        raise ArgumentError("sys has no control input (B2 is None): no input rate to bound")
    nx, nu = sys.nx, sys.nu
    Q1 = as_matrix(Q1, "Q1", (nx, nx))
    R = as_matrix(R, "R", (nu, nu))
    W = R if u_prev_weight is None else as_matrix(u_prev_weight, "u_prev_weight", (nu, nu))
    A_aug, B_aug = [], []
    for A, B in zip(sys.A, sys.B2, strict=True):
        A_aug.append(np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]]))
        B_aug.append(np.vstack([B, np.eye(nu)]))
    aug = PolytopicSystem(A=A_aug, B2=B_aug, dt=sys.dt)
    rows, bounds = [], []
    if y_max is not None:
        if C_y is None:
            if sys.C is None:
                raise ArgumentError("y_max given but no output matrix: pass C_y")
            C_y = sys.C[0]
        Cy = as_matrix(C_y, "C_y", (None, nx))
        yb = cons.positive_bounds(y_max, "y_max", Cy.shape[0])
        rows.append(np.hstack([Cy, np.zeros((Cy.shape[0], nu))]))
        bounds.append(yb)
    if u_max is not None:
        ub = cons.positive_bounds(u_max, "u_max", nu)
        rows.append(np.hstack([np.zeros((nu, nx)), np.eye(nu)]))
        bounds.append(ub)
    kw = dict(Q1=np.block([[Q1, np.zeros((nx, nu))], [np.zeros((nu, nx)), W]]), R=R,
              u_max=None if du_max is None else cons.positive_bounds(du_max, "du_max", nu),
              y_max=np.concatenate(bounds) if bounds else None,
              C_y=np.vstack(rows) if rows else None)
    return aug, kw


__all__ = ["MPCSolution", "RobustMPC", "input_rate_augmentation", "InfeasibleError",
           "SolverError"]
