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

**Built once, re-solved.** The SDP is a cvxpy problem with the state as a ``Parameter`` (DPP), so
a new state only changes parameter values; cvxpy reuses the canonicalization. The multirate
variant (3.19) adds the previous gain ``F̄`` as a second parameter (see
:mod:`lpvctrl.mpc.multirate`).

**Verified.** Every solution is checked with :func:`lpvctrl.lmi.core.certify`: each LMI is
rebuilt numerically *in the original coordinates* from the returned ``Q, Y, X, Λ, T`` and its
every matrix must be proven positive definite (:func:`lpvctrl.lmi.core.proven_pd`, a Cholesky
test with a strictly positive margin; ``Q``, ``Λ`` included), and the reported γ is the exact
smallest bound that the returned ``Q, Y`` provably satisfy. A
solution that fails is never returned (:class:`~lpvctrl.errors.InfeasibleError` or
:class:`~lpvctrl.errors.SolverError` with the solver statuses instead).

**Scaling.** Optional diagonal signal scaling ``x = Dx x̃``, ``u = Du ũ`` (``x_scale``,
``u_scale``; ``u_scale="auto"`` uses the componentwise input bounds, or balances the columns
of B). The SDP in scaled coordinates is a diagonal congruence of the original one; results are
mapped back exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._validation import as_matrix, as_vector, flag
from ..errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    NotInitializedError,
    SolverError,
)
from ..lmi.core import (
    Certificate,
    SolveReport,
    _sym_block_np,
    certify,
    exact_bound,
    solve_verified,
    solver_path,
    sym_block,
)
from ..lmi.ipm import solve_lmi
from ..lmi.ipm import warm_up as warm_up_ipm
from ..sim import StepRecord
from ..systems import PolytopicSystem, UncertainSystem
from . import constraints as cons
from .dense_form import PREV_MARGIN_PREFIXES, DenseForm

#: Default solver options of the on-line SDP (tighter than cvxpy's defaults, looser than the
#: off-line synthesis: the certificate decides).
#: Margin imposed inside the (scaled) SDP, ``M ⪰ m·I`` with ``m = MPC_LMI_MARGIN·min(1, ‖x̃‖²)``:
#: interior slack so that the returned point passes the certificate (tolerance CERT_TOL) despite
#: solver round-off, relative to the size of the state (the LMIs scale with ‖x‖²).
MPC_LMI_MARGIN = 1e-4
#: The small margin of the first IPM attempt. The reported γ is the exact bound of the
#: returned ``Q, Y`` (not the solver's γ), so the margin costs optimality only through the
#: slack it forces on ``Q``: with 1e-4 that was up to 1.7 % on ill-conditioned plants, with
#: 1e-8 it is ≤ 2e-5 (relative) on the reference family of the tests. The robust margin is the
#: second IPM attempt and the conic fallback's.
MPC_LMI_MARGIN_FAST = 1e-8
#: Factor on the margin of the F̄ family of (3.19).
PREV_MARGIN_FACTOR = 0.1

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
#: feasibility, these decide how close γ is to its minimum).
IPM_OPTS = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-8, tol_feas=1e-8, max_iter=50)

MPC_SOLVER_OPTS = {
    "CLARABEL": dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, max_iter=300),
    "SCS": dict(eps_abs=1e-8, eps_rel=1e-8, max_iters=100_000),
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
    #: :meth:`RobustMPC._certify`).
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


def _auto_u_scale(B_list) -> np.ndarray:
    col = np.max([np.linalg.norm(B, axis=0) for B in B_list], axis=0)
    col[col <= 0] = 1.0
    return 1.0 / col


class RobustMPC:
    """Kothare LMI robust MPC, Algorithm A (3.10) or B (3.11), with constraints (3.12)–(3.15).

    Parameters
    ----------
    sys : PolytopicSystem or UncertainSystem
        Discrete-time model; a PolytopicSystem selects Algorithm A, an UncertainSystem
        Algorithm B. Only ``A`` and ``B2`` (resp. ``A, B, Bp, Cq, Dqu``) are used.
    Q1 : (nx, nx) array
        State weight, symmetric positive semidefinite.
    R : (nu, nu) array
        Input weight, symmetric positive definite.
    u_max : float or array, optional
        Input bounds: per input (componentwise, (3.15)) or one Euclidean bound (3.12).
    y_max : float or array, optional
        Output bounds on ``C_y x`` of the successor states (3.13)/(3.14).
    C_y : (ny, nx) array, optional
        Constrained outputs; defaults to the system's ``C`` (first vertex for a polytopic
        system, which must then be vertex-independent).
    u_norm, y_norm : {"componentwise", "euclidean"}
    X_diagonal : bool
        Diagonal X in (3.15) (Remark 3.1) instead of the symmetric default.
    multirate : bool
        Also impose (3.10d), the input and the output LMIs with the previous gain F̄ given to
        :meth:`solve` (3.19c–e). See :class:`lpvctrl.mpc.multirate.MultirateMPC`.
    x_scale, u_scale : array or "auto", optional
        Diagonal scaling of the SDP (see module docstring).
    gamma_scale : float
        The SDP works with ``γ̃ = γ / gamma_scale`` (``Q1``, ``R`` divided by it); set it near
        the expected γ when that is far from 1.
    solvers : list of str, optional
        Solver path (default: Clarabel alone — an on-line solve must be fast; SCS is a
        fallback only when named here). Each solver is tried with its options and then with
        the variants in :data:`MPC_SOLVER_VARIANTS`.
    solver_opts : dict, optional
        Per-solver options overriding :data:`MPC_SOLVER_OPTS`.
    backend : {"ipm", "cvxpy"}
        ``"ipm"`` (default): first try the dense interior-point method
        :func:`lpvctrl.lmi.ipm.solve_lmi` on the cached LMI data (:mod:`.dense_form`); its
        point is certified like any other and, when it is not usable or fails the
        certificate, the cvxpy problem is solved along ``solvers``. ``"cvxpy"``: the cvxpy
        problem only.

    Raises
    ------
    DimensionError
        Wrong sizes, Q1 not PSD, R not PD, non-positive bounds (or bounds whose square
        overflows), unknown norm kinds.
    ArgumentError
        ``backend`` not ``"ipm"``/``"cvxpy"``, ``solvers`` not a list of installed solver
        names, ``solver_opts`` not a dict of option dicts, ``multirate``/``X_diagonal`` not
        booleans.
    """

    def __init__(self, sys, Q1, R, u_max=None, y_max=None, C_y=None, *,
                 u_norm: str = "componentwise", y_norm: str = "componentwise",
                 X_diagonal: bool = False, multirate: bool = False,
                 x_scale=None, u_scale=None, gamma_scale: float = 1.0, solvers=None,
                 solver_opts=None, backend: str = "ipm"):
        # the options of the wrong kind first, before anything is stored or built
        cons.check_solver_settings(backend, solvers, solver_opts)
        multirate = flag(multirate, "multirate")
        # the settings as given: what a saved design stores (the SDP is rebuilt on load)
        self.settings = dict(Q1=Q1, R=R, u_max=u_max, y_max=y_max, C_y=C_y, u_norm=u_norm,
                             y_norm=y_norm, X_diagonal=X_diagonal, multirate=multirate,
                             x_scale=x_scale, u_scale=u_scale, gamma_scale=gamma_scale,
                             solvers=None if solvers is None else list(solvers),
                             backend=backend)
        self.backend = backend
        if isinstance(sys, UncertainSystem):
            self.algorithm = "B"
            nominal = sys.nominal
            self.Bp, self.Cq, self.Dqu = sys.Bp, sys.Cq, sys.Dqu
            self.blocks = sys.blocks
            default_C = sys.C
        elif isinstance(sys, PolytopicSystem):
            self.algorithm = "A"
            nominal = sys
            if sys.nu == 0:
                raise DimensionError("sys has no control input (B2 is None)")
            default_C = None
            if sys.C is not None:
                if any(not np.allclose(c, sys.C[0]) for c in sys.C):
                    default_C = None
                else:
                    default_C = sys.C[0]
        else:
            raise DimensionError(
                f"sys must be a PolytopicSystem or UncertainSystem, got {type(sys).__name__}")
        if nominal.dt is None:
            raise DimensionError("sys: RobustMPC needs a discrete-time model (dt is None)")
        self.sys = sys
        self.A = tuple(nominal.A)
        self.B = tuple(nominal.B2)
        self.nx, self.nu = nominal.nx, nominal.nu
        nx, nu = self.nx, self.nu
        self.Q1 = as_matrix(Q1, "Q1", (nx, nx))
        self.R = as_matrix(R, "R", (nu, nu))
        self.Q1h = cons.psd_sqrt(self.Q1, "Q1", definite=False)
        self.Rh = cons.psd_sqrt(self.R, "R", definite=True)
        self.con = cons.make_constraints(nx, nu, u_max, y_max, C_y, u_norm, y_norm, X_diagonal,
                                         default_C)
        if self.con.y_max is not None and default_C is None and C_y is None:
            raise DimensionError("y_max needs C_y (the system C varies between vertices)")
        self.multirate = multirate
        # scaling
        if u_scale is None:
            du = np.ones(nu)
        elif isinstance(u_scale, str):
            if u_scale != "auto":
                raise DimensionError(f"u_scale must be an array or 'auto', got {u_scale!r}")
            du = (self.con.u_max.copy() if self.con.u_max is not None
                  and self.con.u_norm == "componentwise" else _auto_u_scale(self.B))
        else:
            du = cons.positive_bounds(u_scale, "u_scale", nu)
        if self.con.u_norm == "euclidean" and self.con.u_max is not None:
            du = np.full(nu, float(np.exp(np.mean(np.log(du)))))  # a common scale keeps ‖u‖
        dx = np.ones(nx) if x_scale is None else cons.positive_bounds(x_scale, "x_scale", nx)
        if self.con.y_max is not None and self.con.y_norm == "euclidean":
            pass  # outputs are not scaled; C_y absorbs Dx
        self.Dx, self.Du = dx, du
        self.margin = MPC_LMI_MARGIN
        self.margin_fast = MPC_LMI_MARGIN_FAST
        self._cert_gamma = None
        self.prev_margin_factor = PREV_MARGIN_FACTOR
        self.gs = float(cons.positive_bounds(gamma_scale, "gamma_scale", 1)[0])
        if solvers is None:
            solvers = ["CLARABEL"] if "CLARABEL" in cp.installed_solvers() else solver_path()
        self.solvers = list(solvers)
        first = MPC_SOLVER_OPTS_MULTIRATE if self.multirate else MPC_SOLVER_OPTS
        opts = {k: dict(v) for k, v in {**MPC_SOLVER_OPTS, **first}.items()}
        for k, v in (solver_opts or {}).items():
            opts.setdefault(k, {}).update(v)
        self.solver_opts = opts
        self._build()
        self._dense = DenseForm(self) if backend == "ipm" else None
        if backend == "ipm":
            # compile (or load) the IPM kernels now, not inside the first timed solve
            warm_up_ipm()
        self._last_gamma = None

    # -- problem construction ----------------------------------------------------------
    def _scaled_data(self):
        Dx, Du = np.diag(self.Dx), np.diag(self.Du)
        Dxi = np.diag(1.0 / self.Dx)
        d = dict(
            A=[Dxi @ A @ Dx for A in self.A],
            B=[Dxi @ B @ Du for B in self.B],
            # any factor L with LᵀL = Dx Q1 Dx / gs serves in (3.10d); γ̃ = γ / gs
            Q1h=self.Q1h @ Dx / np.sqrt(self.gs),
            Rh=self.Rh @ Du / np.sqrt(self.gs),
            C_y=None if self.con.C_y is None else self.con.C_y @ Dx,
            u_max=None if self.con.u_max is None else self.con.u_max / (
                self.Du[:1] if self.con.u_norm == "euclidean" else self.Du),
        )
        if self.algorithm == "B":
            d.update(Bp=Dxi @ self.Bp, Cq=self.Cq @ Dx, Dqu=self.Dqu @ Du)
        return d

    def _original_data(self):
        d = dict(A=list(self.A), B=list(self.B), Q1h=self.Q1h, Rh=self.Rh, C_y=self.con.C_y,
                 u_max=self.con.u_max)
        if self.algorithm == "B":
            d.update(Bp=self.Bp, Cq=self.Cq, Dqu=self.Dqu)
        return d

    def _new_multipliers(self, tag):
        """Variables of one gain's LMI family: X (3.15), Λ per vertex (3.11d), T per output."""
        v = {}
        nu = self.nu
        if self.con.u_max is not None and self.con.u_norm == "componentwise":
            if self.con.X_diagonal:
                xd = cp.Variable(nu, name=f"Xdiag{tag}")
                v["X"] = cp.diag(xd)
                v["_xd"] = xd
            else:
                v["X"] = cp.Variable((nu, nu), symmetric=True, name=f"X{tag}")
        if self.algorithm == "B":
            r = len(self.blocks)
            E = np.zeros((self.Bp.shape[1], r))
            k = 0
            for i, n in enumerate(self.blocks):
                E[k:k + n, i] = 1.0
                k += n
            self._E = E
            v["lam"] = [cp.Variable(r, name=f"lam{tag}_{i}") for i in range(len(self.A))]
            if self.con.y_max is not None:
                n_rows = 1 if self.con.y_norm == "euclidean" else self.con.C_y.shape[0]
                v["t"] = [[cp.Variable(r, name=f"t{tag}_{i}_{j}") for j in range(len(self.A))]
                          for i in range(n_rows)]
        return v

    def _lmi_family(self, d, Q, Y, g, mv, numeric: bool, tag: str):
        """All LMIs that must hold for one gain (Y): (3.10d)/(3.11d), (3.12)/(3.15), (3.13)/(3.14).

        Returns a dict name → block list, plus scalar constraints as 1×1 blocks.
        """
        out = {}
        diag = (lambda v: np.diag(v)) if numeric else (lambda v: cp.diag(v))
        for i, (A, B) in enumerate(zip(d["A"], d["B"], strict=True)):
            if self.algorithm == "A":
                out[f"decrease{tag}[{i}]"] = cons.vertex_blocks_A(A, B, Q, Y, g, d["Q1h"], d["Rh"])
            else:
                Lam = diag(self._E @ mv["lam"][i])
                out[f"decrease{tag}[{i}]"] = cons.vertex_blocks_B(
                    A, B, d["Bp"], d["Cq"], d["Dqu"], Q, Y, g, Lam, d["Q1h"], d["Rh"])
        c = self.con
        if c.u_max is not None:
            if c.u_norm == "euclidean":
                out[f"input{tag}"] = cons.input_blocks_euclidean(Q, Y, float(d["u_max"][0]))
            else:
                out[f"input{tag}"] = cons.input_blocks_componentwise(Q, Y, mv["X"])
                for j in range(self.nu):
                    # X_jj ≤ u²j,max, written scale-free as 1 − X_jj / u²j,max ≥ 0
                    out[f"input_bound{tag}[{j}]"] = [[1.0 - mv["X"][j, j] / d["u_max"][j] ** 2]]
        if c.y_max is not None:
            Cy = d["C_y"]
            rows = ([(Cy, float(c.y_max[0]))] if c.y_norm == "euclidean"
                    else [(Cy[l:l + 1], float(c.y_max[l])) for l in range(Cy.shape[0])])
            for l, (cl, ym) in enumerate(rows):
                for i, (A, B) in enumerate(zip(d["A"], d["B"], strict=True)):
                    if self.algorithm == "A":
                        out[f"output{tag}[{l},{i}]"] = cons.output_blocks_A(A, B, Q, Y, cl, ym)
                    else:
                        T = diag(self._E @ mv["t"][l][i])
                        out[f"output{tag}[{l},{i}]"] = cons.output_blocks_B(
                            A, B, d["Bp"], d["Cq"], d["Dqu"], Q, Y, cl, ym, T)
        return out

    def _build(self):
        nx, nu = self.nx, self.nu
        d = self._scaled_data()
        self._x = cp.Parameter(nx, name="x")
        Q = cp.Variable((nx, nx), symmetric=True, name="Q")
        Y = cp.Variable((nu, nx), name="Y")
        g = cp.Variable(name="gamma")
        self._vars = dict(Q=Q, Y=Y, g=g)
        self._mv = self._new_multipliers("")
        lmis = {"initial": cons.initial_state_blocks(cp.reshape(self._x, (nx, 1), order="F"), Q)}
        lmis.update(self._lmi_family(d, Q, Y, g, self._mv, False, ""))
        self._Fbar = None
        if self.multirate:
            self._Fbar = cp.Parameter((nu, nx), name="F_prev")
            self._mvb = self._new_multipliers("_prev")
            lmis.update(self._lmi_family(d, Q, self._Fbar @ Q, g, self._mvb, False, "_prev"))
        constraints = []
        # the margin is a Parameter, relative to ‖x̃‖² (the LMIs scale with it when the
        # constraints are inactive); the F̄ family gets a tenth of it, so that the previous
        # solution stays a (nearly) strictly feasible point of (3.19)
        self._m = cp.Parameter(nonneg=True, name="margin")
        for name, blocks in lmis.items():
            m = (self.prev_margin_factor * self._m if name.startswith(PREV_MARGIN_PREFIXES)
                 else self._m)
            if len(blocks) == 1 and len(blocks[0]) == 1:
                constraints.append(blocks[0][0] >= m)
            else:
                M = sym_block(blocks)
                constraints.append(M >> m * np.eye(M.shape[0]))
        constraints.append(Q >> self._m * np.eye(nx))
        for mv in [self._mv] + ([self._mvb] if self.multirate else []):
            for lam in mv.get("lam", []):
                constraints.append(lam >= self.margin)
            for row in mv.get("t", []):
                for t in row:
                    constraints.append(t >= self.margin)
        self.problem = cp.Problem(cp.Minimize(g), constraints)
        self.n_lmis = len(lmis)
        if not self.problem.is_dpp():  # pragma: no cover - structural guarantee
            raise RuntimeError("the MPC problem is not DPP; re-solves would re-canonicalize")

    # -- solution ----------------------------------------------------------------------
    @staticmethod
    def _numeric(mv) -> dict:
        """Values of a cvxpy multiplier family, as the numeric ``mv`` dict."""
        out = {}
        if "X" in mv:
            out["X"] = np.diag(mv["_xd"].value) if "_xd" in mv else mv["X"].value
        if "lam" in mv:
            out["lam"] = [lam.value for lam in mv["lam"]]
        if "t" in mv:
            out["t"] = [[t.value for t in row] for row in mv["t"]]
        return out

    def _values_original(self, mv):
        """Map the scaled values of a multiplier family back to original coordinates."""
        Du = np.diag(self.Du)
        out = {}
        if "X" in mv:
            if mv["X"] is None:
                raise ValueError("solver returned no values")
            out["X"] = Du @ mv["X"] @ Du
        if "lam" in mv:
            out["lam"] = list(mv["lam"])
        if "t" in mv:
            out["t"] = [list(row) for row in mv["t"]]
        return out

    def _numeric_lmis(self, x, Q, Y, g, mvals, F_prev=None, mvals_prev=None):
        d = self._original_data()
        mats = {"initial": _sym_block_np(cons.initial_state_blocks(x.reshape(-1, 1), Q))}
        fams = [(Y, mvals, "")]
        if F_prev is not None:
            fams.append((F_prev @ Q, mvals_prev, "_prev"))
        for Yk, mv, tag in fams:
            for name, blocks in self._lmi_family(d, Q, Yk, g, mv, True, tag).items():
                mats[name] = _sym_block_np(blocks)
        mats["Q"] = Q
        strict = ["Q"]
        for mv, tag in [(mvals, "")] + ([(mvals_prev, "_prev")] if F_prev is not None else []):
            for i, lam in enumerate(mv.get("lam", [])):
                mats[f"lambda{tag}[{i}]"] = np.diag(lam)
                strict.append(f"lambda{tag}[{i}]")
            for l, row in enumerate(mv.get("t", [])):
                for i, t in enumerate(row):
                    mats[f"t{tag}[{l},{i}]"] = np.diag(t)
                    strict.append(f"t{tag}[{l},{i}]")
        return mats, strict

    def check_state(self, x) -> np.ndarray:
        """Validate a state vector (finite, length nx)."""
        return as_vector(x, "x", self.nx)

    def check_gain(self, F, name: str = "F_prev") -> np.ndarray:
        return as_matrix(F, name, (self.nu, self.nx))

    # ------------------------------------------------------------ on-line contract (sim.py)
    @property
    def last(self):
        """:class:`lpvctrl.sim.StepRecord` of the latest :meth:`step` (None before)."""
        return self.__dict__.get("_last_record")

    def reset(self, x0) -> MPCSolution:
        """Start a receding-horizon run: solve at ``x0`` (raises when no certified solution).

        Raises
        ------
        DimensionError
            ``x0`` of the wrong length, not real or not finite.
        InfeasibleError, SolverError
            No certified solution at ``x0`` (the message names ``x0``).
        """
        x0 = self.check_state(x0)
        self._k = 0
        self._last_record = None
        try:
            self._kept = self.solve(x0)
        except (InfeasibleError, SolverError) as exc:
            raise type(exc)(f"reset: no certified solution at x0 = {x0.tolist()}: {exc}",
                            status=exc.status) from exc
        self._kept_fresh_at = x0
        return self._kept

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """One sample of the receding-horizon policy: solve at ``x_k``, return ``u_k = F x_k``.

        A solve that fails (infeasible, solver fault) keeps the last certified solution when
        ``x_k`` lies in its invariant ellipsoid ``x_kᵀQ⁻¹x_k ≤ 1``: (3.10) holds for every
        vertex there, so the kept gain still satisfies the constraints and decreases ``V``
        (the fallback is recorded in :attr:`last`). ``delta``, ``rho``, ``t`` are not used
        (the MPC is robust to δ).

        Raises
        ------
        NotInitializedError
            Before :meth:`reset`.
        DimensionError
            ``x`` of the wrong length, not real or not finite.
        InfeasibleError, SolverError
            The solve failed and ``x_k`` is outside the kept solution's ellipsoid.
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
                    raise type(exc)(f"step {self._k}: no certified solution at x = "
                                    f"{x.tolist()} and x is outside the kept solution's "
                                    f"invariant ellipsoid: {exc}", status=exc.status) from exc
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
        """System and settings, for :func:`lpvctrl.io.save_design` (solver options excluded)."""
        rec = {k: (np.asarray(v, dtype=float) if isinstance(v, (list, tuple, np.ndarray))
                   and k != "solvers" else v) for k, v in self.settings.items()}
        return dict(sys=self.sys, **rec)

    @classmethod
    def from_record(cls, d: dict) -> RobustMPC:
        return cls(**d)

    def solve(self, x, F_prev=None) -> MPCSolution:
        """Solve (3.10)/(3.11) — or (3.19) when ``multirate`` — at state ``x``.

        Parameters
        ----------
        x : (nx,) array
            Measured state.
        F_prev : (nu, nx) array, optional
            The previous gain F̄ (required when ``multirate=True``, ignored otherwise).

        Raises
        ------
        DimensionError
            ``x`` has the wrong size or contains NaN/inf; ``F_prev`` missing or wrong size.
        InfeasibleError
            No certified solution: the problem is infeasible at ``x`` (e.g. ``x`` outside every
            admissible invariant ellipsoid). ``.status`` holds the last solver status.
        SolverError
            Every solver failed otherwise.
        """
        t0 = time.perf_counter()
        x = self.check_state(x)
        self._x.value = x / self.Dx
        self._m.value = self.margin * float(np.clip(np.dot(x / self.Dx, x / self.Dx), 1e-6, 1.0))
        Fp = None
        if self.multirate:
            if F_prev is None:
                raise DimensionError("multirate=True: solve(x, F_prev) needs the previous gain")
            Fp = self.check_gain(F_prev)
            self._Fbar.value = (Fp * (1.0 / self.Du)[:, None]) * self.Dx[None, :]
        V = self._vars

        def check() -> Certificate:
            Qs, Ys, g = V["Q"].value, V["Y"].value, V["g"].value
            if Qs is None or Ys is None or g is None:
                raise ValueError("solver returned no values")
            mv = self._values_original(self._numeric(self._mv))
            mvp = self._values_original(self._numeric(self._mvb)) if self.multirate else None
            return self._certify(x, Qs, Ys, float(g), mv, mvp, Fp)

        rep, values = None, None
        fast_attempts, fast_time = [], 0.0
        if self._dense is not None:
            rep, values, fast_time = self._solve_dense(x, Fp, fast_attempts)
        if rep is None:
            # the conic path with the small margin first (the same optimum as the IPM's), then
            # with the robust one
            robust = float(self._m.value)
            # the small margin only when the IPM reached a point at all (an IPM that diverged
            # on both margins signals infeasibility: one conic attempt, with the robust margin)
            reached = self._dense is None or any("worst margin" in m for _, m in fast_attempts)
            rep = None
            if reached:
                self._m.value = robust * self.margin_fast / self.margin
                try:
                    rep = self._solve_path(check)
                except (InfeasibleError, SolverError) as exc:
                    fast_attempts.append(("conic, small margin", str(exc.status)))
            if rep is None:
                self._m.value = robust
                rep = self._solve_path(check)
            rep.attempts = fast_attempts + rep.attempts
            rep.solve_time += fast_time   # the IPM's time counts as solver time too
            values = (V["Q"].value, V["Y"].value, float(V["g"].value))
        gamma_cert = self._cert_gamma   # set by the certificate of the accepted point
        Dx, Du = np.diag(self.Dx), np.diag(self.Du)
        Qs, Ys, g = values
        self._last_gamma = g
        Q = Dx @ Qs @ Dx
        Q = 0.5 * (Q + Q.T)
        Y = Du @ Ys @ Dx
        F = np.linalg.solve(Q.T, Y.T).T
        rep.wall_time = time.perf_counter() - t0
        return MPCSolution(F=F, gamma=float(gamma_cert), Q=Q,
                           status=str(rep.status), x=x, Y=Y, solver=rep.solver,
                           certificate=rep.certificate, report=rep, F_prev=Fp,
                           gamma_solver=g * self.gs)

    def _certify(self, x, Qs, Ys, g, mv, mvp, Fp) -> Certificate:
        """Certificate of a scaled solution, rebuilt in the original coordinates.

        The cost bound is exact: with ``Q, Y`` and the multipliers fixed every LMI of
        (3.10)/(3.11)/(3.19) is affine in γ (the ``γI`` blocks of (3.10d)/(3.11d)), so the
        certified γ is the smallest value those variables provably satisfy
        (:func:`lpvctrl.lmi.core.exact_bound`), stored in ``self._cert_gamma``; the solver's
        own γ only decides which point is checked.
        """
        Dx, Du = np.diag(self.Dx), np.diag(self.Du)
        Q = Dx @ Qs @ Dx
        Q = 0.5 * (Q + Q.T)
        Y = Du @ Ys @ Dx
        self._cert_gamma = None
        try:
            bound = exact_bound(lambda t: self._numeric_lmis(x, Q, Y, t, mv, Fp, mvp)[0],
                                floor=0.0)
        except np.linalg.LinAlgError:
            bound = None
        if bound is not None:
            self._cert_gamma = bound.value
            return bound.certificate
        mats, strict = self._numeric_lmis(x, Q, Y, g * self.gs, mv, Fp, mvp)
        return certify(mats, strict=strict)

    def _solve_dense(self, x, Fp, attempts):
        """The fast path: the dense IPM with the small margin, then with the robust one.

        Returns ``(report, (Qs, Ys, γ̃), ipm_time)``, with ``None, None`` in place of the first
        two when no point passed the certificate (every attempt is recorded in ``attempts``).
        """
        scale = float(self._m.value) / self.margin
        total = 0.0
        for m in (self.margin_fast, self.margin):
            rep, values, t = self._solve_dense_once(x, Fp, attempts, m * scale)
            total += t
            if rep is not None:
                rep.solve_time = total
                return rep, values, total
        return None, None, total

    def _solve_dense_once(self, x, Fp, attempts, margin):
        """One IPM solve on the cached LMI data with margin ``margin``, then the certificate."""
        dense = self._dense
        if Fp is not None:
            dense.set_previous_gain(self._Fbar.value)
        z0 = None
        if self._last_gamma is not None:   # warm start on γ̃ only (it changes slowly)
            z0 = np.zeros(dense.n_variables)
            z0[dense.layout.offsets["g"]] = self._last_gamma
        res = solve_lmi(dense.c, dense.blocks(self._x.value, margin), z0=z0, **IPM_OPTS)
        rep = SolveReport(solve_time=res.solve_time)
        # any finite iterate is worth certifying: an IPM that stopped on a numerical
        # difficulty near the optimum still holds an interior point (the certificate decides)
        if not np.all(np.isfinite(res.z)) or res.status == "diverged":
            attempts.append(("IPM", f"{res.status} after {res.iterations} iterations"))
            return None, None, res.solve_time
        vals = dense.unpack(res.z)
        try:
            mv = self._values_original(dense.multiplier_values(vals, ""))
            mvp = (self._values_original(dense.multiplier_values(vals, "_prev"))
                   if self.multirate else None)
            cert = self._certify(x, vals["Q"], vals["Y"], vals["g"], mv, mvp, Fp)
        except (ValueError, np.linalg.LinAlgError) as exc:
            attempts.append(("IPM", f"{res.status}, check failed to evaluate: {exc}"))
            return None, None, res.solve_time
        attempts.append(("IPM", f"{res.status} in {res.iterations} iterations, "
                                f"worst margin {cert.worst:.3e}"))
        if not cert.ok:
            return None, None, res.solve_time
        rep.solver, rep.status, rep.certificate = "IPM", res.status, cert
        rep.attempts = list(attempts)
        rep.iterations = res.iterations
        return rep, (vals["Q"], vals["Y"], vals["g"]), res.solve_time

    def _solve_path(self, check) -> SolveReport:
        """The cvxpy attempts: every solver of the path with its options, then its variants.

        One call of :func:`lpvctrl.lmi.core.solve_verified` (the package's one ladder):
        InfeasibleError when some attempt reported infeasibility or failed its certificate,
        SolverError when every attempt failed otherwise.
        """
        ladder = []
        for name in self.solvers:
            variants = [self.solver_opts.get(name, {})] + MPC_SOLVER_VARIANTS.get(name, [])
            if self.multirate and name in MPC_SOLVER_OPTS:
                variants.insert(1, MPC_SOLVER_OPTS[name])
            ladder += [(name, opts) for opts in variants]
        return solve_verified(self.problem, check, what=f"robust MPC (Algorithm "
                              f"{self.algorithm}) at x", ladder=ladder)

    def __repr__(self) -> str:
        return (f"RobustMPC(algorithm={self.algorithm!r}, nx={self.nx}, nu={self.nu}, "
                f"vertices={len(self.A)}, lmis={self.n_lmis}, multirate={self.multirate})")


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
        raise DimensionError("sys must be a discrete-time model (dt is None)")
    if sys.nu == 0:
        raise DimensionError("sys has no control input (B2 is None): no input rate to bound")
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
                raise DimensionError("y_max given but no output matrix: pass C_y")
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
