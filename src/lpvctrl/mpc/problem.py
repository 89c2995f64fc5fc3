"""The robust-MPC problem (3.10)/(3.11)/(3.19) as data, apart from the solver that solves it.

:class:`KothareProblem` says *what* is solved at every state — the model, the weights of the
cost bound (3.10a), the input (3.12)/(3.15) and output (3.13)/(3.14) constraints, whether the
previous-gain LMIs (3.19c–e) are imposed, and the diagonal scaling of the SDP. It is validated
once, in its constructor, and frozen. :class:`SolverOptions` says *how*: the backend (dense IPM
first, or cvxpy alone), the conic solver path and its options, and whether an infeasible solve
is diagnosed. :class:`~lpvctrl.mpc.kothare.RobustMPC` takes both and only solves, certifies and
maps back (the pattern of acados' ``AcadosOcp`` and ``AcadosOcpSolver``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_matrix, flag
from ..errors import ArgumentError
from ..lmi.hinf import balancing, check_system
from ..systems import PolytopicSystem, UncertainSystem
from . import constraints as cons


def _frozen(a):
    """A read-only copy of an array (``None`` and strings pass through)."""
    if isinstance(a, np.ndarray):
        a = np.array(a, dtype=float)
        a.setflags(write=False)
    return a


#: Spread ``max(Dx)/min(Dx)`` of the balancing from which ``x_scale=None`` applies it.
AUTO_X_SCALE_SPREAD = 2.0 ** 10


def _auto_u_scale(B_list) -> np.ndarray:
    """Input scaling that balances the columns of B over the vertices (``u_scale="auto"``
    without componentwise bounds)."""
    col = np.max([np.linalg.norm(B, axis=0) for B in B_list], axis=0)
    col[col <= 0] = 1.0
    return 1.0 / col


@dataclass(frozen=True, eq=False)
class KothareProblem:
    """Kothare's robust MPC problem, Algorithm A (3.10) or B (3.11), or the multirate (3.19).

    The fields below are the description as validated (arrays read-only); the derived fields
    (``algorithm``, ``nx``, ``nu``, ``A``, ``B``, ``Bp``, ``Cq``, ``Dqu``, ``blocks``, ``Q1h``,
    ``Rh``, ``con``, ``Dx``, ``Du``, ``gs``) are computed from them once.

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
        Kind of the input and output bounds.
    X_diagonal : bool
        Diagonal X in (3.15) (Remark 3.1) instead of Kothare's symmetric X.
    multirate : bool
        Also impose (3.10d), the input and the output LMIs with a previous gain F̄ (3.19c–e).
    x_scale, u_scale : array or "auto", optional
        Diagonal scaling ``x = Dx x̃``, ``u = Du ũ`` of the SDP (``u_scale="auto"``: the
        componentwise input bounds, or balanced columns of B; ``x_scale="auto"``: the
        balancing similarity of ``Σ|A_i|`` in powers of 2, which ``None`` also applies when it
        spreads the states by :data:`AUTO_X_SCALE_SPREAD` or more — a plant written in units
        of 1e-3 and 1e3 was declared infeasible, blaming u_max).
    gamma_scale : float
        The SDP works with ``γ̃ = γ / gamma_scale``.

    Raises
    ------
    ArgumentError
        ``sys`` neither a PolytopicSystem nor an UncertainSystem, ``multirate`` or
        ``X_diagonal`` not booleans, ``u_scale`` or ``x_scale`` a string other than
        ``"auto"``.
    DimensionError
        Wrong sizes, a continuous-time model or one without input, Q1 not PSD, R not PD,
        non-positive bounds or scales (or bounds whose square overflows), unknown norm kinds,
        ``y_max`` without an output matrix.

    Examples
    --------
    >>> import numpy as np
    >>> import lpvctrl as lc
    >>> from lpvctrl.mpc import KothareProblem, RobustMPC
    >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
    ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
    >>> prob = KothareProblem(sys, np.eye(2), np.array([[0.1]]), u_max=1.0)
    >>> prob.algorithm, prob.nx, prob.nu
    ('A', 2, 1)
    >>> RobustMPC(prob).solve([0.5, -0.2]).certificate.ok
    True
    """

    sys: PolytopicSystem | UncertainSystem
    Q1: np.ndarray
    R: np.ndarray
    u_max: np.ndarray | None = None
    y_max: np.ndarray | None = None
    C_y: np.ndarray | None = None
    u_norm: str = "componentwise"
    y_norm: str = "componentwise"
    X_diagonal: bool = False
    multirate: bool = False
    x_scale: np.ndarray | str | None = None
    u_scale: np.ndarray | str | None = None
    gamma_scale: float = 1.0
    # -- derived (validated once, below) --
    algorithm: str = field(init=False)
    nx: int = field(init=False)
    nu: int = field(init=False)
    A: tuple = field(init=False, repr=False)
    B: tuple = field(init=False, repr=False)
    Bp: np.ndarray | None = field(init=False, repr=False)
    Cq: np.ndarray | None = field(init=False, repr=False)
    Dqu: np.ndarray | None = field(init=False, repr=False)
    blocks: tuple = field(init=False, repr=False)
    Q1h: np.ndarray = field(init=False, repr=False)
    Rh: np.ndarray = field(init=False, repr=False)
    con: cons.Constraints = field(init=False, repr=False)
    Dx: np.ndarray = field(init=False, repr=False)
    Du: np.ndarray = field(init=False, repr=False)
    gs: float = field(init=False, repr=False)

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, _frozen(v))  # noqa: E731 - frozen
        sys = self.sys
        if isinstance(sys, UncertainSystem):
            put("algorithm", "B")
            nominal = sys.nominal
            put("Bp", sys.Bp)
            put("Cq", sys.Cq)
            put("Dqu", sys.Dqu)
            put("blocks", tuple(sys.blocks))
            default_C = sys.C
        else:
            # the returned system is the one used (it may be a conversion of what was given)
            try:
                sys = check_system(sys, "sys")
            except ArgumentError as exc:
                raise ArgumentError(f"sys must be a PolytopicSystem or UncertainSystem ({exc})"
                                    ) from None
            put("sys", sys)
            put("algorithm", "A")
            nominal = sys
            put("Bp", None)
            put("Cq", None)
            put("Dqu", None)
            put("blocks", ())
            if sys.nu == 0:
                raise ArgumentError("sys has no control input (B2 is None)")
            default_C = None
            if sys.C is not None and all(np.allclose(c, sys.C[0]) for c in sys.C):
                default_C = sys.C[0]
        if nominal.dt is None:
            raise ArgumentError("sys: RobustMPC needs a discrete-time model (dt is None): "
                                "discretize first (lpvctrl.discretize_polytopic)")
        nx, nu = nominal.nx, nominal.nu
        put("nx", nx)
        put("nu", nu)
        put("A", tuple(_frozen(np.asarray(A, dtype=float)) for A in nominal.A))
        put("B", tuple(_frozen(np.asarray(B, dtype=float)) for B in nominal.B2))
        put("Q1", as_matrix(self.Q1, "Q1", (nx, nx)))
        put("R", as_matrix(self.R, "R", (nu, nu)))
        put("Q1h", cons.psd_sqrt(self.Q1, "Q1", definite=False))
        put("Rh", cons.psd_sqrt(self.R, "R", definite=True))
        con = cons.make_constraints(nx, nu, self.u_max, self.y_max, self.C_y, self.u_norm,
                                    self.y_norm, self.X_diagonal, default_C)
        if con.y_max is not None and default_C is None and self.C_y is None:
            raise ArgumentError("y_max needs C_y (the system C varies between vertices)")
        put("con", con)
        put("u_max", con.u_max)
        put("y_max", con.y_max)
        put("C_y", None if self.C_y is None else as_matrix(self.C_y, "C_y", (None, nx)))
        put("X_diagonal", con.X_diagonal)
        put("multirate", flag(self.multirate, "multirate"))
        if self.u_scale is None:
            du = np.ones(nu)
        elif isinstance(self.u_scale, str):
            if self.u_scale != "auto":
                raise ArgumentError(f"u_scale must be an array or 'auto', got {self.u_scale!r}")
            du = (con.u_max.copy() if con.u_max is not None and con.u_norm == "componentwise"
                  else _auto_u_scale(self.B))
        else:
            du = cons.positive_bounds(self.u_scale, "u_scale", nu)
            put("u_scale", du)
        if con.u_norm == "euclidean" and con.u_max is not None:
            du = np.full(nu, float(np.exp(np.mean(np.log(du)))))  # a common scale keeps ‖u‖
        if self.x_scale is None or isinstance(self.x_scale, str):
            if self.x_scale is not None and self.x_scale != "auto":
                raise ArgumentError(f"x_scale must be an array or 'auto', got {self.x_scale!r}")
            # balanced coordinates (powers of 2, as the H∞ synthesis): by default only when
            # the balancing spreads the states by AUTO_X_SCALE_SPREAD or more, so well-scaled
            # plants keep Dx = 1
            dx = balancing(self.A)
            if self.x_scale is None and dx.max() / dx.min() < AUTO_X_SCALE_SPREAD:
                dx = np.ones(nx)
        else:
            dx = cons.positive_bounds(self.x_scale, "x_scale", nx)
            put("x_scale", dx)
        put("Dx", dx)
        put("Du", du)
        gs = float(cons.positive_bounds(self.gamma_scale, "gamma_scale", 1)[0])
        put("gamma_scale", gs)
        put("gs", gs)

    @property
    def equation(self) -> str:
        """The thesis equation of the problem: ``"3.10"``, ``"3.11"`` or ``"3.19"``."""
        if self.multirate:
            return "3.19"
        return "3.10" if self.algorithm == "A" else "3.11"

    def replace(self, **changes) -> KothareProblem:
        """A new, re-validated problem with some fields changed.

        Parameters
        ----------
        **changes
            Fields of the constructor (``u_max=None`` drops the input constraints,
            ``multirate=True`` adds the previous-gain LMIs (3.19c–e), …).

        Returns
        -------
        KothareProblem

        Raises
        ------
        ArgumentError
            A name that is not a constructor field.
        DimensionError
            As the constructor.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> from lpvctrl.mpc import KothareProblem
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> KothareProblem(sys, np.eye(2), np.eye(1), u_max=1.0).replace(u_max=None).u_max
        """
        names = {f.name for f in dataclasses.fields(self) if f.init}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ArgumentError(f"KothareProblem has no field {unknown[0]!r} (fields: "
                                f"{', '.join(sorted(names))})")
        kept = {n: getattr(self, n) for n in names}
        kept.update(changes)
        return KothareProblem(**kept)

    def settings(self) -> dict:
        """The constructor fields except ``sys`` (what a saved design stores).

        Returns
        -------
        dict
            ``Q1, R, u_max, y_max, C_y, u_norm, y_norm, X_diagonal, multirate, x_scale,
            u_scale, gamma_scale``.

        Examples
        --------
        >>> import numpy as np
        >>> import lpvctrl as lc
        >>> from lpvctrl.mpc import KothareProblem
        >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
        >>> sorted(KothareProblem(sys, np.eye(2), np.eye(1)).settings())[:3]
        ['C_y', 'Q1', 'R']
        """
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.init and f.name != "sys"}


#: The keywords of :class:`KothareProblem` that :class:`~lpvctrl.mpc.kothare.RobustMPC`
#: also accepts directly (the legacy signature).
PROBLEM_KEYWORDS = ("u_norm", "y_norm", "X_diagonal", "multirate", "x_scale", "u_scale",
                    "gamma_scale")
#: The keywords of :class:`SolverOptions`.
SOLVER_KEYWORDS = ("backend", "solvers", "solver_opts", "diagnose")


@dataclass(frozen=True)
class SolverOptions:
    """How a :class:`KothareProblem` is solved on line.

    Parameters
    ----------
    backend : {"ipm", "cvxpy"}
        ``"ipm"`` (default): the dense interior-point method on the cached LMI data first,
        the cvxpy problem along ``solvers`` when its point fails the certificate.
        ``"cvxpy"``: the cvxpy problem only.
    solvers : list of str, optional
        Conic solver path (default: Clarabel alone when installed).
    solver_opts : dict, optional
        Per-solver options overriding the defaults of :mod:`lpvctrl.mpc.kothare`.
    diagnose : bool
        On an infeasible solve, re-solve with each constraint group relaxed in turn (dense
        IPM) and name the groups whose removal restores feasibility (default True).

    Raises
    ------
    ArgumentError
        ``backend`` not ``"ipm"``/``"cvxpy"``, ``solvers`` not a list of installed solver
        names, ``solver_opts`` not a dict of option dicts, ``diagnose`` not a boolean.

    Examples
    --------
    >>> from lpvctrl.mpc import SolverOptions
    >>> SolverOptions(backend="cvxpy").backend
    'cvxpy'
    """

    backend: str = "ipm"
    solvers: tuple | None = None
    solver_opts: dict | None = None
    diagnose: bool = True

    def __post_init__(self):
        cons.check_solver_settings(self.backend, self.solvers, self.solver_opts)
        if self.solvers is not None:
            object.__setattr__(self, "solvers", tuple(self.solvers))
        if self.solver_opts is not None:
            object.__setattr__(self, "solver_opts",
                               {k: dict(v) for k, v in self.solver_opts.items()})
        object.__setattr__(self, "diagnose", flag(self.diagnose, "diagnose"))


__all__ = ["KothareProblem", "SolverOptions"]
