"""The robust-MPC SDP of a :class:`~lpvctrl.mpc.problem.KothareProblem`, shared by its backends.

:class:`KothareSDP` holds what both backends solve and what the certificate checks: the data in
scaled coordinates (``x = Dx x̃``, ``u = Du ũ``, ``γ = gamma_scale·γ̃``) and in the original
ones, a **typed** variable layout (one :class:`Var` per decision variable, grouped per gain
family in :class:`FamilyVars`), and the LMI builder :meth:`KothareSDP.family` that returns
typed :class:`LMI` records with their block lists. Nothing is looked up by parsing a name:
the margin of an LMI, its constraint group (for the infeasibility diagnosis) and its
variables are attributes.

* :mod:`.cvxpy` — the cvxpy problem, the state (and F̄) as ``Parameter`` s (DPP);
* :mod:`.dense` — dense LMI data for the interior-point method :func:`lpvctrl.lmi.ipm.solve_lmi`.

The margins are imposed as ``M ⪰ m·I`` with ``m = MPC_LMI_MARGIN·min(1, ‖x̃‖²)`` (the LMIs scale
with ‖x‖²); the F̄ family of (3.19) gets ``PREV_MARGIN_FACTOR·m`` on its (3.10d), input and
output LMIs, so that the previous solution stays a nearly strictly feasible point; the
multipliers Λ, T are bounded below by the fixed ``MPC_LMI_MARGIN``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...lmi.core import (
    Certificate,
    _sym_block_np_many,
    certify,
    deflated,
    deflated_build,
    diagonal_coefficient,
    exact_bound,
)
from .. import constraints as cons
from ..problem import KothareProblem
from .packed import PackedKothareCertificate, _negative_abs

#: Margin imposed inside the (scaled) SDP, relative to ``min(1, ‖x̃‖²)``.
MPC_LMI_MARGIN = 1e-4
#: Factor on the margin of the F̄ family of (3.19).
PREV_MARGIN_FACTOR = 0.1

#: Constraint groups of the infeasibility diagnosis (:attr:`LMI.group`).
GROUP_INPUT = "u_max"
GROUP_OUTPUT = "y_max"
GROUP_INITIAL = "initial"
GROUP_PREVIOUS = "previous"
#: The group of (3.10d)/(3.11d) and of the positivity of Q, Λ (never relaxed).
GROUP_DECREASE = "decrease"


@dataclass(frozen=True)
class Var:
    """One decision variable of the SDP.

    Attributes
    ----------
    role : {"Q", "Y", "gamma", "X", "Xdiag", "lam", "t", "Yp"}
        What the variable is: ``Q``, ``Y = F Q``, ``γ̃``, the X of (3.15) (symmetric, or its
        diagonal for Remark 3.1), a Λ of (3.11d), a T of (3.14), or the pseudo-variable
        ``F̄Q`` of the dense form of (3.19).
    shape : tuple
        ``(n, n)`` for symmetric, ``(m, n)``, ``(r,)`` or ``()`` (a scalar).
    symmetric : bool
        Stored as its upper triangle.
    family : str
        ``""`` (the new gain) or ``"_prev"`` (the F̄ family of (3.19)).
    index : tuple
        ``(vertex,)`` for Λ, ``(row, vertex)`` for T, ``()`` otherwise.
    """

    role: str
    shape: tuple
    symmetric: bool = False
    family: str = ""
    index: tuple = ()

    @property
    def size(self) -> int:
        """Number of scalar entries in ``z``."""
        if self.symmetric:
            return self.shape[0] * (self.shape[0] + 1) // 2
        return int(np.prod(self.shape)) if self.shape else 1

    @property
    def name(self) -> str:
        """A readable label (cvxpy variable names, error messages); never parsed back."""
        return self.role + self.family + "".join(f"_{i}" for i in self.index)


class Layout:
    """Positions of the :class:`Var` s inside the vector ``z`` of the dense form."""

    def __init__(self):
        self.vars: list[Var] = []
        self.slices: dict[Var, slice] = {}
        self.size = 0

    def add(self, var: Var) -> Var:
        """Append ``var`` after the variables already placed; returns it."""
        self.slices[var] = slice(self.size, self.size + var.size)
        self.vars.append(var)
        self.size += var.size
        return var

    def unpack(self, z: np.ndarray) -> dict[Var, Any]:
        """The value of every variable of ``z`` (symmetric matrices rebuilt, scalars float)."""
        out = {}
        for v in self.vars:
            w = z[self.slices[v]]
            if v.symmetric:
                n = v.shape[0]
                iu, il = _triangles(n)
                M = np.empty((n, n))
                M[iu] = w
                M[il] = M.T[il]
                out[v] = M
            elif v.shape:
                out[v] = w.reshape(v.shape)
            else:
                out[v] = float(w[0])
        return out


_TRIANGLES: dict[int, tuple] = {}


def _triangles(n: int) -> tuple:
    """The upper-triangle indices of an n × n matrix (the layout order of a symmetric
    variable) and the strictly lower ones, cached: :meth:`Layout.unpack` runs per solve."""
    t = _TRIANGLES.get(n)
    if t is None:
        t = _TRIANGLES[n] = (np.triu_indices(n), np.tril_indices(n, -1))
    return t


@dataclass(frozen=True)
class FamilyVars:
    """The multipliers of one gain's LMI family: X of (3.15), Λ per vertex (3.11d), T per
    output row and vertex (3.14)."""

    family: str
    X: Var | None = None
    lam: tuple[Var, ...] = ()
    t: tuple[tuple[Var, ...], ...] = ()

    def all(self) -> list[Var]:
        """Every multiplier, in layout order."""
        return ([self.X] if self.X is not None else []) + list(self.lam) + [
            v for row in self.t for v in row]

    def positive(self) -> list[Var]:
        """The multipliers bounded below by the margin (Λ, T)."""
        return list(self.lam) + [v for row in self.t for v in row]

    def values(self, get: Callable[[Var], Any], diag: Callable) -> Multipliers:
        """:class:`Multipliers` from a value lookup (numeric or cvxpy)."""
        X = None
        if self.X is not None:
            X = diag(get(self.X)) if self.X.role == "Xdiag" else get(self.X)
        return Multipliers(X, [get(v) for v in self.lam], [[get(v) for v in row]
                                                            for row in self.t])


@dataclass
class Multipliers:
    """Values (arrays or cvxpy expressions) of one family's multipliers."""

    X: Any = None
    lam: list = field(default_factory=list)
    t: list = field(default_factory=list)


@dataclass(frozen=True)
class LMI:
    """One constraint of the SDP.

    Attributes
    ----------
    name : str
        The certificate's label (``"decrease[0]"``, ``"output_prev[1,2]"``, …).
    kind : {"initial", "decrease", "input", "input_bound", "output"}
        (3.10c), (3.10d)/(3.11d), (3.12)/(3.15), ``X_jj ≤ u²_j``, (3.13)/(3.14).
    family : str
        ``""`` or ``"_prev"``.
    group : str
        The constraint group: ``GROUP_INPUT``, ``GROUP_OUTPUT``, ``GROUP_INITIAL`` or
        ``GROUP_DECREASE`` (the same in both families; the F̄ family as a whole is
        ``GROUP_PREVIOUS``, see :meth:`relaxed_by`).
    """

    name: str
    kind: str
    family: str
    group: str

    def relaxed_by(self, drop) -> bool:
        """Whether relaxing the groups ``drop`` removes this LMI (``GROUP_PREVIOUS`` removes
        the whole F̄ family of (3.19))."""
        return self.group in drop or (GROUP_PREVIOUS in drop and self.family == "_prev")


@dataclass(frozen=True)
class SDPData:
    """The model, weights and bounds in one set of coordinates."""

    A: tuple
    B: tuple
    Q1h: np.ndarray
    Rh: np.ndarray
    C_y: np.ndarray | None
    u_max: np.ndarray | None
    Bp: np.ndarray | None = None
    Cq: np.ndarray | None = None
    Dqu: np.ndarray | None = None


class KothareSDP:
    """The SDP of a :class:`KothareProblem`: data, typed variables, LMIs, certificate.

    Parameters
    ----------
    problem : KothareProblem
    initial : bool
        Include (3.10c) ``x ∈ E`` (``False``: the SDP without it, the relaxed problem of the
        infeasibility diagnosis).

    Raises
    ------
    ArgumentError
        ``problem`` not a KothareProblem.

    Examples
    --------
    >>> import numpy as np
    >>> import lpvctrl as lc
    >>> from lpvctrl.mpc import KothareProblem
    >>> from lpvctrl.mpc.backends import KothareSDP
    >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
    >>> sdp = KothareSDP(KothareProblem(sys, np.eye(2), np.eye(1), u_max=1.0))
    >>> [v.role for v in sdp.layout.vars]
    ['Q', 'Y', 'gamma', 'X']
    """

    def __init__(self, problem: KothareProblem, *, initial: bool = True):
        from ...errors import ArgumentError

        if not isinstance(problem, KothareProblem):
            raise ArgumentError(f"problem must be a KothareProblem, got "
                                f"{type(problem).__name__}")
        p = self.problem = problem
        self.initial = bool(initial)
        self.margin = MPC_LMI_MARGIN
        self.prev_margin_factor = PREV_MARGIN_FACTOR
        Dx, Du, Dxi = np.diag(p.Dx), np.diag(p.Du), np.diag(1.0 / p.Dx)
        gs = p.gs
        u_max = p.con.u_max
        self.data = SDPData(
            A=tuple(Dxi @ A @ Dx for A in p.A), B=tuple(Dxi @ B @ Du for B in p.B),
            # any factor L with LᵀL = Dx Q1 Dx / gs serves in (3.10d); γ̃ = γ / gs
            Q1h=p.Q1h @ Dx / np.sqrt(gs), Rh=p.Rh @ Du / np.sqrt(gs),
            C_y=None if p.con.C_y is None else p.con.C_y @ Dx,
            u_max=None if u_max is None else u_max / (
                p.Du[:1] if p.con.u_norm == "euclidean" else p.Du),
            **(dict(Bp=Dxi @ p.Bp, Cq=p.Cq @ Dx, Dqu=p.Dqu @ Du) if p.algorithm == "B"
               else {}))
        self.original = SDPData(A=p.A, B=p.B, Q1h=p.Q1h, Rh=p.Rh, C_y=p.con.C_y, u_max=u_max,
                                **(dict(Bp=p.Bp, Cq=p.Cq, Dqu=p.Dqu) if p.algorithm == "B"
                                   else {}))
        ab = lambda a: None if a is None else np.abs(a)  # noqa: E731
        o = self.original
        #: the original data in absolute values: the builders evaluated on them bound what
        #: the certificate computes (:meth:`numeric_abs`)
        self.original_abs = SDPData(A=tuple(np.abs(a) for a in o.A),
                                    B=tuple(np.abs(b) for b in o.B), Q1h=ab(o.Q1h),
                                    Rh=ab(o.Rh), C_y=ab(o.C_y), u_max=ab(o.u_max), Bp=ab(o.Bp),
                                    Cq=ab(o.Cq), Dqu=ab(o.Dqu))
        n_p = 0 if p.algorithm != "B" else p.Bp.shape[1]
        ny = 0 if p.con.C_y is None else p.con.C_y.shape[0]
        #: rounded operations accumulated into one entry of an LMI: the chains
        #: c (A Q + B Y), Bp Λ Bpᵀ and (c Bp) T (c Bp)ᵀ, plus the terms
        self.formation_depth = 2 * (p.nx + p.nu + n_p + ny) + 8
        self.E = None
        if p.algorithm == "B":   # Λ = diag(E λ): λ_i repeated over the block sizes
            self.E = np.zeros((p.Bp.shape[1], len(p.blocks)))
            k = 0
            for i, n in enumerate(p.blocks):
                self.E[k:k + n, i] = 1.0
                k += n
        lay = self.layout = Layout()
        nx, nu = p.nx, p.nu
        self.Q = lay.add(Var("Q", (nx, nx), symmetric=True))
        self.Y = lay.add(Var("Y", (nu, nx)))
        self.gamma = lay.add(Var("gamma", ()))
        self.families = ("",) + (("_prev",) if p.multirate else ())
        self.vars = {tag: self._family_vars(tag) for tag in self.families}
        for tag in self.families:
            for v in self.vars[tag].all():
                lay.add(v)

    def _family_vars(self, tag: str) -> FamilyVars:
        p, c = self.problem, self.problem.con
        X = None
        if c.u_max is not None and c.u_norm == "componentwise":
            X = (Var("Xdiag", (p.nu,), family=tag) if c.X_diagonal
                 else Var("X", (p.nu, p.nu), symmetric=True, family=tag))
        lam, t = (), ()
        if p.algorithm == "B":
            r, nv = len(p.blocks), len(p.A)
            lam = tuple(Var("lam", (r,), family=tag, index=(i,)) for i in range(nv))
            if c.y_max is not None:
                rows = 1 if c.y_norm == "euclidean" else c.C_y.shape[0]
                t = tuple(tuple(Var("t", (r,), family=tag, index=(l, i)) for i in range(nv))
                          for l in range(rows))
        return FamilyVars(tag, X, lam, t)

    # -- the LMIs --------------------------------------------------------------------
    def family(self, d: SDPData, Q, Y, g, mv: Multipliers, numeric: bool,
               tag: str) -> list[tuple[LMI, list]]:
        """Every LMI that must hold for one gain: (3.10d)/(3.11d), (3.12)/(3.15), (3.13)/(3.14).

        Parameters
        ----------
        d : SDPData
            :attr:`data` (scaled, the backends) or :attr:`original` (the certificate).
        Q, Y, g
            ``Q``, the gain variable (``Y``, or ``F̄Q`` for the F̄ family of (3.19)) and γ:
            arrays (``numeric=True``) or cvxpy expressions.
        mv : Multipliers
            The family's X, Λ, T.
        numeric : bool
            numpy (certificate, dense data) or cvxpy.
        tag : str
            The family, ``""`` or ``"_prev"``.

        Returns
        -------
        list of (LMI, list)
            Each LMI with its lower-triangular block list (a scalar constraint is a 1×1
            block list), in the order of the cvxpy problem.
        """
        import cvxpy as cp

        p, c = self.problem, self.problem.con
        diag = np.diag if numeric else cp.diag
        out = []
        for i, (A, B) in enumerate(zip(d.A, d.B, strict=True)):
            lmi = LMI(f"decrease{tag}[{i}]", "decrease", tag, GROUP_DECREASE)
            if p.algorithm == "A":
                out.append((lmi, cons.vertex_blocks_A(A, B, Q, Y, g, d.Q1h, d.Rh)))
            else:
                Lam = diag(self.E @ mv.lam[i])
                out.append((lmi, cons.vertex_blocks_B(A, B, d.Bp, d.Cq, d.Dqu, Q, Y, g, Lam,
                                                      d.Q1h, d.Rh)))
        if c.u_max is not None:
            grp = GROUP_INPUT
            if c.u_norm == "euclidean":
                out.append((LMI(f"input{tag}", "input", tag, grp),
                            cons.input_blocks_euclidean(Q, Y, float(d.u_max[0]))))
            else:
                out.append((LMI(f"input{tag}", "input", tag, grp),
                            cons.input_blocks_componentwise(Q, Y, mv.X)))
                for j in range(p.nu):
                    # X_jj ≤ u²j,max, written scale-free as 1 − X_jj / u²j,max ≥ 0
                    out.append((LMI(f"input_bound{tag}[{j}]", "input_bound", tag, grp),
                                [[1.0 - mv.X[j, j] / d.u_max[j] ** 2]]))
        if c.y_max is not None:
            grp = GROUP_OUTPUT
            Cy = d.C_y
            rows = ([(Cy, float(c.y_max[0]))] if c.y_norm == "euclidean"
                    else [(Cy[l:l + 1], float(c.y_max[l])) for l in range(Cy.shape[0])])
            for l, (cl, ym) in enumerate(rows):
                for i, (A, B) in enumerate(zip(d.A, d.B, strict=True)):
                    lmi = LMI(f"output{tag}[{l},{i}]", "output", tag, grp)
                    if p.algorithm == "A":
                        out.append((lmi, cons.output_blocks_A(A, B, Q, Y, cl, ym)))
                    else:
                        T = diag(self.E @ mv.t[l][i])
                        out.append((lmi, cons.output_blocks_B(A, B, d.Bp, d.Cq, d.Dqu, Q, Y,
                                                              cl, ym, T)))
        return out

    def margin_weight(self, lmi: LMI) -> float:
        """The factor on the relative margin ``m`` of an LMI.

        The F̄ family's (3.10d), input and output LMIs get :data:`PREV_MARGIN_FACTOR`; the
        scale-free bound ``1 − X_jj/u²_j`` keeps the full margin in both families (as it
        always had: changing it would move the optimum the tests and benchmarks pin).
        """
        if lmi.family and lmi.kind != "input_bound":
            return self.prev_margin_factor
        return 1.0

    # -- certificate (original coordinates) --------------------------------------------
    def to_original(self, mv: Multipliers) -> Multipliers:
        """Scaled multiplier values mapped back (X = Du X̃ Du; Λ, T are scale-free)."""
        X = None if mv.X is None else np.diag(self.problem.Du) @ mv.X @ np.diag(
            self.problem.Du)
        return Multipliers(X, list(mv.lam), [list(r) for r in mv.t])

    def to_original_QY(self, Qs: np.ndarray, Ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Q = Dx Q̃ Dx`` (symmetrized), ``Y = Du Ỹ Dx``."""
        Dx, Du = np.diag(self.problem.Dx), np.diag(self.problem.Du)
        Q = Dx @ Qs @ Dx
        return 0.5 * (Q + Q.T), Du @ Ys @ Dx

    def numeric_abs(self, x, Q, Y, mv: Multipliers, F_prev=None,
                    mv_prev: Multipliers | None = None) -> dict:
        """Entrywise bounds of what :meth:`numeric_lmis` computes (for
        :func:`lpvctrl.lmi.core.formation_deflated`).

        The builders only add, subtract and multiply, and only ``Λ``, ``T`` and ``X`` are
        subtracted (``Q − Bp Λ Bpᵀ``, ``I − cBp T cBpᵀ``, ``1 − X_jj/u²``): evaluated on the
        absolute values of the data and the point, with ``−|Λ|``, ``−|T|``, ``−|X|`` and
        ``γ = 0`` (its blocks are exact), every entry is the sum of the absolute values of its
        terms, up to sign where a multiplier is copied — hence the final ``abs``. The copies
        of ``Q``, ``x`` and the multipliers are counted too, which is conservative.
        """
        mats, _ = self.numeric_lmis(np.abs(x), np.abs(Q), np.abs(Y), 0.0, _negative_abs(mv),
                                    None if F_prev is None else np.abs(F_prev),
                                    _negative_abs(mv_prev), d=self.original_abs)
        return {k: np.abs(M) for k, M in mats.items()}

    def numeric_lmis(self, x, Q, Y, g, mv: Multipliers, F_prev=None,
                     mv_prev: Multipliers | None = None, d: SDPData | None = None):
        """Every LMI matrix at a point, in original coordinates, and the strict names.

        Returns
        -------
        mats : dict
            ``{name: matrix}`` (every copy of a duplicated LMI included).
        strict : list of str
            The names that must be among the checked matrices (Q, Λ, T).
        """
        d = self.original if d is None else d
        names, lists = [], []
        if self.initial:
            names.append("initial")
            lists.append(cons.initial_state_blocks(x.reshape(-1, 1), Q))
        fams = [(Y, mv, "")]
        if F_prev is not None:
            fams.append((F_prev @ Q, mv_prev, "_prev"))
        for Yk, m, tag in fams:
            for lmi, blocks in self.family(d, Q, Yk, g, m, True, tag):
                names.append(lmi.name)
                lists.append(blocks)
        # assembled together, family by family of one block structure (the same numbers)
        mats = dict(zip(names, _sym_block_np_many(lists), strict=True))
        mats["Q"] = Q
        strict = ["Q"]
        for m, tag in [(mv, "")] + ([(mv_prev, "_prev")] if F_prev is not None else []):
            for i, lam in enumerate(m.lam):
                mats[f"lambda{tag}[{i}]"] = np.diag(lam)
                strict.append(f"lambda{tag}[{i}]")
            for l, row in enumerate(m.t):
                for i, t in enumerate(row):
                    mats[f"t{tag}[{l},{i}]"] = np.diag(t)
                    strict.append(f"t{tag}[{l},{i}]")
        return mats, strict

    def _gamma_coefficient(self, x, Q, Y, mv: Multipliers, Fp, mvp) -> dict | None:
        """The diagonal coefficient ``e`` of γ in every LMI that depends on it (cached per
        family set).

        The LMIs of (3.10)/(3.11)/(3.19) are affine in ``Q, Y, γ`` and the multipliers jointly,
        so ``M(γ) = M(0) + γ E`` with the same ``E`` at every point: it is read once from the
        builders at the zero point of the other variables (``E = M(1) − M(0)``; the constants
        cancel exactly) and must be exactly diagonal — the ``γ I`` blocks of (3.10d)/(3.11d).
        ``None`` (the two-build path of :func:`~lpvctrl.lmi.core.exact_bound`) if it is not.
        """
        cache = self.__dict__.setdefault("_gamma_coef", {})
        key = Fp is None
        if key not in cache:
            def zero(m):
                return None if m is None else Multipliers(
                    None if m.X is None else np.zeros_like(m.X),
                    [np.zeros_like(v) for v in m.lam], [[np.zeros_like(v) for v in row]
                                                        for row in m.t])
            Qz, Yz = np.zeros_like(Q), np.zeros_like(Y)
            cache[key] = diagonal_coefficient(
                self.numeric_lmis(x, Qz, Yz, 0.0, zero(mv), Fp, zero(mvp))[0],
                self.numeric_lmis(x, Qz, Yz, 1.0, zero(mv), Fp, zero(mvp))[0])
        return cache[key]

    def _packed(self, x, Q, Y, mv, Fp, mvp, coef) -> PackedKothareCertificate:
        """The packed certificate of this family set (cached with the coefficient)."""
        cache = self.__dict__.setdefault("_packed_cert", {})
        key = Fp is None
        if key not in cache:
            cache[key] = PackedKothareCertificate(
                self, self.numeric_lmis(x, Q, Y, 0.0, mv, Fp, mvp)[0], coef, Fp is not None)
        return cache[key]

    def certify(self, x, Qs, Ys, g, mv: Multipliers, mvp: Multipliers | None,
                Fp) -> tuple[Certificate, float | None]:
        """Certificate of a scaled solution, rebuilt in the original coordinates.

        The LMIs are proven at ``(Q, F Q)`` for the gain ``F`` that is applied
        (:meth:`applied_gain`), not at the solver's ``Y``. The cost bound is exact: with
        ``Q, Y`` and the multipliers fixed every LMI of
        (3.10)/(3.11)/(3.19) is affine in γ (the ``γI`` blocks of (3.10d)/(3.11d)), so the
        certified γ is the smallest value those variables provably satisfy
        (:func:`lpvctrl.lmi.core.exact_bound`); the solver's own γ only decides which point
        is checked.

        Returns
        -------
        certificate : Certificate
        gamma : float or None
            The certified bound, ``None`` when no γ certifies the point.
        """
        Q, Y = self.to_original_QY(Qs, Ys)
        # the proof is of the gain that is applied: F = fl(Y Q⁻¹) (applied_gain), with
        # Y_F = F Q formed here and bounded by |F||Q| (as the H∞ certificate proves K)
        F = self.applied_gain(Q, Y)
        if np.all(np.isfinite(F)):
            Y, aY = F @ Q, np.abs(F) @ np.abs(Q)
        else:
            aY = np.abs(Y)
        coef = self._gamma_coefficient(x, Q, Y, mv, Fp, mvp)
        gq, depth = g * self.problem.gs, self.formation_depth
        # every matrix is deflated by the round-off of forming it (formation_deflated), with
        # weights from the LMIs at the solver's γ so that the deflation is γ-free
        try:
            if coef is not None:
                # the packed path: each constraint family evaluated once on the stacked
                # vertices into the layout of exact_bound (built once per family set), the
                # same matrices as numeric_lmis (tests/test_mpc_kothare_cert.py)
                pk = self._packed(x, Q, Y, mv, Fp, mvp, coef)
                bound = pk.bound(x, Q, Y, mv, Fp, mvp, gamma_weights=gq, depth=depth,
                                 abs_Y=aY)
            else:
                # the two builds of exact_bound (no exactly diagonal coefficient of γ)
                bound = exact_bound(deflated_build(
                    lambda t: self.numeric_lmis(x, Q, Y, t, mv, Fp, mvp)[0],
                    self.numeric_abs(x, Q, aY, mv, Fp, mvp), depth,
                    self.numeric_lmis(x, Q, Y, gq, mv, Fp, mvp)[0]), floor=0.0)
        except np.linalg.LinAlgError:
            bound = None
        if bound is not None:
            return bound.certificate, bound.value
        mats, strict = self.numeric_lmis(x, Q, Y, gq, mv, Fp, mvp)
        return certify(deflated(mats, self.numeric_abs(x, Q, aY, mv, Fp, mvp), depth),
                       strict=strict), None

    @staticmethod
    def applied_gain(Q: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """The gain ``F = Y Q⁻¹`` as the controller applies it (one ``solve``; NaN when ``Q``
        is singular): :meth:`certify` proves the LMIs at ``(Q, F Q)`` for exactly this F."""
        try:
            return np.linalg.solve(Q.T, Y.T).T
        except np.linalg.LinAlgError:
            return np.full(Y.shape, np.nan)


__all__ = ["FamilyVars", "KothareSDP", "LMI", "Layout", "Multipliers", "SDPData", "Var"]
