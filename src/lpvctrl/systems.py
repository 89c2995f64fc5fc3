"""Model classes: polytopic LPV, structured-uncertainty and piecewise-polytopic LPV systems.

* :class:`PolytopicSystem` — (4.1)–(4.2): ``x+ = A(δ)x + B1(δ)w + B2(δ)u``,
  ``z = C(δ)x + D1(δ)w + D2(δ)u`` with δ in the unit simplex and **joint** vertices
  (the same δ weights every matrix).
* :class:`UncertainSystem` — (3.3)–(3.5): ``x+ = A x + B u + Bp p``, ``q = Cq x + Dqu u``,
  ``p = ∆ q`` with ∆ block diagonal, ``‖∆i‖ ≤ 1``; A, B may themselves be polytopic.
* :class:`PiecewisePolytopicSystem` — (3.21)–(3.23): the parameter set Θ is partitioned into
  convex polytopes ``P_i``; inside ``P_i`` the matrices interpolate the corner models; ``S`` is
  the set of admissible cell transitions (3.30).

Conventions (docs/conventions.md): gains act as ``u = +K x``; every model states its time
domain, ``dt = Ts`` (seconds) or ``dt = None`` / ``0`` for continuous time (python-control's
convention) — there is no default; :func:`as_polytopic` is the one coercion of a "system"
argument (a :class:`PolytopicSystem`, python-control / scipy.signal state-space models or a list
of them as joint vertices) and the one place that refuses a continuous-time model where a
discrete one is needed; :func:`as_gain` is the one coercion of a "gain" argument (an array or
anything with a ``.K`` array, e.g. an ``HinfDesign``).
"""

from __future__ import annotations

import itertools
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import nnls

from ._validation import (
    as_matrix,
    as_real_array,
    as_vector,
    as_vertex_list,
    check_simplex,
    count,
    flag,
)
from .errors import (
    ArgumentError,
    DimensionError,
    NotInSetError,
    OptionalDependencyError,
    UnstableLoopError,
)

#: Tolerance for "ρ lies in a cell" and for simplex-weight checks.
CELL_TOL = 1e-9

_SIGNALS = ("A", "B1", "B2", "C", "D1", "D2")


class _Required:
    """Default of a ``dt`` argument that must be given (its absence is an ArgumentError)."""

    def __repr__(self) -> str:
        return "<required>"


#: Sentinel default of every ``dt`` argument: a model states its time domain explicitly.
DT_REQUIRED: Any = _Required()

#: The message of a missing ``dt`` (models that may be continuous).
DT_MISSING = ("dt is required: the sampling time in seconds, or None / 0 for a continuous-time "
              "model")

#: The hint of every entry point that needs a discrete model and got a continuous one.
CONTINUOUS_HINT = "discretize first (lpvctrl.discretize_polytopic)"


def check_dt(dt, name: str = "dt", allow_none: bool = True) -> float | None:
    """A sampling time: a finite number ``> 0``, or ``None`` / ``0`` = continuous time.

    ``0`` (and ``0.0``) is python-control's spelling of continuous time and is returned as
    ``None`` when ``allow_none``. Booleans are refused (``dt=True`` is python-control's
    "discrete, unspecified sampling time", not 1 s), as are strings, NaN/inf and negative
    numbers.

    Parameters
    ----------
    dt : float or None
        The value given.
    name : str
        The argument's name in the messages.
    allow_none : bool
        Whether continuous time (``None`` / ``0``) is accepted.

    Returns
    -------
    float or None
        The sampling time in seconds, or ``None`` for continuous time.

    Raises
    ------
    ArgumentError
        Naming ``name`` and the value given; for a missing ``dt`` (:data:`DT_REQUIRED`) the
        message says that ``dt`` is required.

    Examples
    --------
    >>> check_dt(0.1), check_dt(None), check_dt(0)
    (0.1, None, None)
    """
    allow_none = flag(allow_none, "allow_none")
    if isinstance(dt, _Required):
        raise ArgumentError(DT_MISSING.replace("dt", name, 1) if allow_none else
                            f"{name} is required: the sampling time in seconds (a discrete-time "
                            "model)")
    what = "a positive sampling time" + (" or None / 0 (continuous time)" if allow_none else "")
    if isinstance(dt, (bool, np.bool_)):
        raise ArgumentError(f"{name} must be {what}, got the boolean "
                            f"{dt!r} (give the sampling time in seconds)")
    if dt is not None and not isinstance(dt, numbers.Real):  # also refuses strings like "1"
        raise ArgumentError(f"{name} must be {what}, got {dt!r}"[:300])
    if dt is None or dt == 0:
        if allow_none:
            return None
        raise ArgumentError(f"{name} must be a positive sampling time, got {dt!r} (continuous "
                            f"time): this is a discrete-time model; {CONTINUOUS_HINT}")
    try:
        val = float(dt)
    except OverflowError:  # an int beyond the float range
        val = float("inf")
    if not np.isfinite(val) or val <= 0:
        raise ArgumentError(f"{name} must be {what}, got {val}")
    return val


@dataclass(frozen=True)
class VertexModel:
    """Matrices of a polytopic system at one point δ (``None`` where a signal is absent)."""

    A: np.ndarray
    B1: np.ndarray | None
    B2: np.ndarray | None
    C: np.ndarray | None
    D1: np.ndarray | None
    D2: np.ndarray | None

    def __repr__(self) -> str:
        def size(M):
            return "—" if M is None else "×".join(map(str, np.shape(M)))

        return ("VertexModel(" + ", ".join(f"{n}: {size(getattr(self, n))}" for n in
                                          ("A", "B1", "B2", "C", "D1", "D2")) + ")")


class PolytopicSystem:
    """Discrete- or continuous-time polytopic LPV system with joint vertices, (4.1)–(4.2).

    Parameters
    ----------
    A : array or list of arrays
        State matrix; a list gives one matrix per vertex.
    B1, B2, C, D1, D2 : array or list of arrays, optional
        Disturbance input, control input, performance output and feedthrough matrices. A single
        array means "the same at every vertex"; ``None`` means the signal is absent
        (no ``w``, no ``u`` or no ``z``). ``D1``/``D2`` may be omitted when ``C`` is given: they
        default to zero matrices of the right size.
    dt : float or None
        **Required.** Sampling time in seconds; ``None`` or ``0`` for a continuous-time system
        (python-control's convention). There is no default: a forgotten ``dt`` used to make a
        continuous model silently discrete with ``Ts = 1 s``.

    Raises
    ------
    DimensionError
        If vertex counts disagree, a matrix has the wrong shape (also an empty state, nx = 0),
        or is not real and finite. The message names the matrix, the vertex and the expected
        shape.
    ArgumentError
        If ``dt`` is missing, or not a positive finite number, ``None`` or ``0`` (booleans are
        refused).

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[[1.0, 0.1], [0.0, 1.0]], [[1.0, 0.2], [0.0, 1.0]]],
    ...                       B2=[[0.0], [0.1]], dt=0.1)
    >>> sys
    PolytopicSystem(n_vertices=2, nx=2, nu=1, nw=0, nz=0, dt=0.1)
    >>> sys.evaluate([0.5, 0.5]).A
    array([[1.  , 0.15],
           [0.  , 1.  ]])
    >>> sys.closed_loop([[-1.0, -2.0]]).n_vertices
    2
    """

    def __init__(self, A, B2=None, B1=None, C=None, D1=None, D2=None,
                 dt: float | None = DT_REQUIRED):
        dt = check_dt(dt)  # first: a forgotten dt is named before any shape problem
        lists = {
            "A": as_vertex_list(A, "A"),
            "B1": as_vertex_list(B1, "B1"),
            "B2": as_vertex_list(B2, "B2"),
            "C": as_vertex_list(C, "C"),
            "D1": as_vertex_list(D1, "D1"),
            "D2": as_vertex_list(D2, "D2"),
        }
        if lists["A"] is None:
            raise ArgumentError("A is required")
        counts = {k: len(v) for k, v in lists.items() if v is not None and len(v) > 1}
        # A sets the vertex count when it is a list; otherwise the first list given does
        ref = "A" if "A" in counts else next(iter(counts), None)
        n_vert = counts.get(ref, 1)
        for k, c in counts.items():
            if c != n_vert:
                raise DimensionError(
                    f"{k} has {c} vertices but {ref} has {n_vert}; vertices are joint, "
                    "so every matrix given as a list needs the same number of vertices"
                )
        A0 = as_matrix(lists["A"][0], "A[0]")
        nx = A0.shape[0]
        if A0.shape[1] != nx:
            raise DimensionError(f"A[0] has shape {A0.shape}, expected ({nx}, {nx})")
        if nx == 0:
            raise DimensionError("A has shape (0, 0): the state dimension nx is 0 (a model "
                                 "needs nx >= 1)")

        def norm(key, shape):
            vals = lists[key]
            if vals is None:
                return None
            if len(vals) == 1:
                vals = vals * n_vert
            label = (lambda i: f"{key}[{i}]") if n_vert > 1 else (lambda i: key)
            return tuple(as_matrix(v, label(i), shape) for i, v in enumerate(vals))

        self._A = norm("A", (nx, nx))
        self._B1 = norm("B1", (nx, None))
        self._B2 = norm("B2", (nx, None))
        nw = self._B1[0].shape[1] if self._B1 is not None else 0
        nu = self._B2[0].shape[1] if self._B2 is not None else 0
        for key, mats, ncol in (("B1", self._B1, nw), ("B2", self._B2, nu)):
            if mats is not None:
                for i, m in enumerate(mats):
                    if m.shape[1] != ncol:
                        raise DimensionError(
                            f"{key}[{i}] has shape {m.shape}, expected ({nx}, {ncol})"
                        )
        self._C = norm("C", (None, nx))
        nz = self._C[0].shape[0] if self._C is not None else 0
        if self._C is not None:
            for i, m in enumerate(self._C):
                if m.shape[0] != nz:
                    raise DimensionError(f"C[{i}] has shape {m.shape}, expected ({nz}, {nx})")
        if self._C is None and (lists["D1"] is not None or lists["D2"] is not None):
            raise DimensionError("D1/D2 given without C: the performance output z needs C")
        if self._C is not None:
            if lists["D1"] is None and nw:
                lists["D1"] = [np.zeros((nz, nw))]
            if lists["D2"] is None and nu:
                lists["D2"] = [np.zeros((nz, nu))]
        if lists["D1"] is not None and not nw:
            raise DimensionError("D1 given without B1: the disturbance w needs B1")
        if lists["D2"] is not None and not nu:
            raise DimensionError("D2 given without B2: the input u needs B2")
        self._D1 = norm("D1", (nz, nw)) if nw and self._C is not None else None
        self._D2 = norm("D2", (nz, nu)) if nu and self._C is not None else None
        self.dt = dt

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_statespace(cls, systems, nw: int = 0, with_output: bool = True) -> PolytopicSystem:
        """Build from python-control / scipy.signal state-space vertex models.

        Input split (the convention of lpvctrl, docs/conventions.md): the **first** ``nw``
        inputs of every vertex model are the disturbances ``w`` (→ B1, D1), the remaining ones
        the control inputs ``u`` (→ B2, D2); the outputs become the performance output ``z``
        (→ C). The default ``nw = 0`` makes every input a control input. The vertices are
        joint, in the order given.

        Parameters
        ----------
        systems : StateSpace or list of StateSpace
            One model per joint vertex (a single model = one vertex), all with the same
            dimensions and ``dt``: python-control ``StateSpace`` (``dt = 0`` or ``None``:
            continuous time), scipy.signal ``StateSpace``/``lti``/``dlti`` (transfer functions
            and zero-pole-gain models are converted by their ``to_ss()``), or anything with
            ``A, B, C, D`` and ``dt`` attributes.
        nw : int
            Number of leading disturbance inputs.
        with_output : bool
            If False the output equation is dropped (no ``z``).

        Returns
        -------
        PolytopicSystem

        Raises
        ------
        ArgumentError
            ``systems`` not a state-space model or a list of them; an unspecified sampling
            time (``dt=True``, python-control's and scipy's "discrete, unknown Ts"); vertices
            with different ``dt``; ``nw``/``with_output`` of the wrong type.
        DimensionError
            An empty list, ``nw`` larger than the number of inputs, vertex models of different
            sizes, non-real or non-finite matrices.

        Examples
        --------
        >>> import control
        >>> s = [control.ss([[a]], [[0.1, 1.0]], [[1.0]], [[0.0, 0.0]], 0.5) for a in (0.9, 1.1)]
        >>> sys = PolytopicSystem.from_statespace(s, nw=1)
        >>> sys.n_vertices, sys.nw, sys.nu, sys.dt
        (2, 1, 1, 0.5)
        """
        return _from_statespace(cls, systems, nw, with_output, "systems")

    def to_statespace(self) -> list:
        """The vertex models as python-control ``StateSpace`` objects (one per joint vertex).

        Inputs ``[w; u]`` (B1 columns first, then B2 — the split of :meth:`from_statespace`,
        so ``from_statespace(sys.to_statespace(), nw=sys.nw)`` rebuilds ``sys``), outputs
        ``z`` (no outputs when C is absent), the system's ``dt`` (``0`` for continuous time).
        Signals are labelled ``w[i]``, ``u[i]``, ``z[i]``, ``x[i]``. For the closed loop under
        ``u = K x`` use ``sys.closed_loop(K).to_statespace()`` (inputs ``w``).

        Returns
        -------
        list of control.StateSpace

        Raises
        ------
        OptionalDependencyError
            python-control is not installed (``pip install lpvctrl[control]``).
        ArgumentError
            A model without inputs that has one state or one output: python-control (0.10)
            reads its (1, 0) matrices as empty and cannot build it.

        Examples
        --------
        >>> sys = PolytopicSystem(A=[[[0.9]], [[1.1]]], B2=[[1.0]], C=[[1.0]], dt=0.5)
        >>> [s.dt for s in sys.to_statespace()]
        [0.5, 0.5]
        """
        control = _import_control("PolytopicSystem.to_statespace")
        nx, nw, nu, nz = self.nx, self.nw, self.nu, self.nz
        if nw + nu == 0 and (nx == 1 or nz == 1):
            raise ArgumentError(
                f"to_statespace: this model has no inputs and nx = {nx}, nz = {nz}; "
                "python-control reads a (1, 0) matrix as empty and cannot represent it (use "
                "the matrices sys.A, sys.C directly)")
        labels = dict(inputs=[f"w[{i}]" for i in range(nw)] + [f"u[{i}]" for i in range(nu)],
                      outputs=[f"z[{i}]" for i in range(nz)],
                      states=[f"x[{i}]" for i in range(nx)])
        out = []
        for v in self.vertices():
            B = np.hstack([b for b in (v.B1, v.B2) if b is not None] or [np.zeros((nx, 0))])
            C = v.C if v.C is not None else np.zeros((0, nx))
            D = np.zeros((nz, nw + nu))
            if v.D1 is not None:
                D[:, :nw] = v.D1
            if v.D2 is not None:
                D[:, nw:] = v.D2
            try:
                out.append(control.ss(v.A, B, C, D, 0 if self.dt is None else self.dt,
                                      **labels))
            except Exception as exc:  # noqa: BLE001 - no raw python-control error escapes
                raise ArgumentError(f"to_statespace: python-control refused vertex "
                                    f"{len(out)}: {exc}"[:300]) from None
        return out

    # -- properties ---------------------------------------------------------------------
    A = property(lambda self: self._A, doc="Tuple of vertex state matrices.")
    B1 = property(lambda self: self._B1, doc="Tuple of vertex disturbance matrices or None.")
    B2 = property(lambda self: self._B2, doc="Tuple of vertex input matrices or None.")
    C = property(lambda self: self._C, doc="Tuple of vertex output matrices or None.")
    D1 = property(lambda self: self._D1, doc="Tuple of vertex w→z feedthroughs or None.")
    D2 = property(lambda self: self._D2, doc="Tuple of vertex u→z feedthroughs or None.")

    @property
    def n_vertices(self) -> int:
        """Number of joint vertices ``L``."""
        return len(self._A)

    @property
    def nx(self) -> int:
        """State dimension."""
        return self._A[0].shape[0]

    @property
    def nu(self) -> int:
        """Control-input dimension (0 without ``B2``)."""
        return 0 if self._B2 is None else self._B2[0].shape[1]

    @property
    def nw(self) -> int:
        """Disturbance dimension (0 without ``B1``)."""
        return 0 if self._B1 is None else self._B1[0].shape[1]

    @property
    def nz(self) -> int:
        """Performance-output dimension (0 without ``C``)."""
        return 0 if self._C is None else self._C[0].shape[0]

    @property
    def is_discrete(self) -> bool:
        """True for a discrete-time model (``dt`` is not ``None``)."""
        return self.dt is not None

    def vertex(self, i: int) -> VertexModel:
        """Matrices of vertex ``i``.

        Parameters
        ----------
        i : int
            Vertex index, ``0 <= i < n_vertices``.

        Returns
        -------
        VertexModel
            ``A, B1, B2, C, D1, D2`` of that vertex (``None`` where a signal is absent).

        Raises
        ------
        ArgumentError
            ``i`` is not an integer in range (booleans refused).
        """
        i = count(i, "i")
        if not i < self.n_vertices:
            raise ArgumentError(f"vertex index i = {i} out of range 0..{self.n_vertices - 1}")
        get = lambda t: None if t is None else t[i]  # noqa: E731
        return VertexModel(*(get(getattr(self, "_" + s)) for s in _SIGNALS))

    def vertices(self):
        """Iterate over :class:`VertexModel` of every vertex.

        Returns
        -------
        iterator of VertexModel
            One per vertex, in order.
        """
        return (self.vertex(i) for i in range(self.n_vertices))

    def evaluate(self, delta) -> VertexModel:
        """Matrices at δ in the unit simplex (convex combination of the joint vertices).

        Parameters
        ----------
        delta : (n_vertices,) array_like
            Vertex weights: non-negative, summing to 1.

        Returns
        -------
        VertexModel
            ``Σ δ_i M_i`` for every matrix ``M`` of the model.

        Raises
        ------
        DimensionError
            ``delta`` has the wrong length, is not finite, or is not in the unit simplex.
        """
        d = check_simplex(delta, self.n_vertices)
        stacks = self.__dict__.get("_vertex_stacks")
        if stacks is None:
            # one (L, rows·cols) matrix per signal: δ-combination is then a single GEMV (the
            # per-call tensordot dominated closed-loop simulation)
            stacks = self.__dict__["_vertex_stacks"] = tuple(
                None if t is None else (np.stack(t).reshape(len(t), -1), t[0].shape)
                for t in (getattr(self, "_" + s) for s in _SIGNALS))
        return VertexModel(*(None if st is None else (d @ st[0]).reshape(st[1])
                             for st in stacks))

    def check_gain(self, K, name: str = "K") -> np.ndarray:
        """Validate a state-feedback gain ``u = K x`` of shape (nu, nx) (see :func:`as_gain`).

        Parameters
        ----------
        K : (nu, nx) array or HinfDesign
            An array, or a design record with a ``.K`` array (``HinfDesign``, ``GainDesign``).
        name : str
            The argument's name in the messages.

        Returns
        -------
        (nu, nx) ndarray
            The gain as a float array.

        Raises
        ------
        DimensionError
            No control input (B2 is None), wrong shape, non-real or non-finite entries.
        ArgumentError
            A design record without a gain.

        Examples
        --------
        >>> PolytopicSystem(A=[[1.1]], B2=[[1.0]], dt=1.0).check_gain([[-0.6]])
        array([[-0.6]])
        """
        if self.nu == 0:
            raise DimensionError(f"{name} given but the system has no control input (B2 is None)")
        return as_gain(K, name, self.nu, self.nx)

    def closed_loop(self, K) -> PolytopicSystem:
        """The closed loop under ``u = K x``: vertices ``A_i + B2_i K``, ``C_i + D2_i K``.

        Parameters
        ----------
        K : (nu, nx) array or HinfDesign
            The gain (lpvctrl's sign convention ``u = +K x``), or a design record with ``.K``.

        Returns
        -------
        PolytopicSystem
            Inputs ``w`` only (B1, D1 kept), same ``dt``; ``.to_statespace()`` gives the
            python-control closed-loop vertex models.

        Raises
        ------
        DimensionError
            ``K`` of the wrong shape, non-finite, or so large that the closed loop overflows.

        Examples
        --------
        >>> sys = PolytopicSystem(A=[[1.1]], B2=[[1.0]], dt=1.0)
        >>> round(float(sys.closed_loop([[-0.6]]).A[0][0, 0]), 12)
        0.5
        """
        K = self.check_gain(K)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
            A = [a + b @ K for a, b in zip(self._A, self._B2, strict=True)]
            C = None
            if self._C is not None:
                C = [c + d @ K for c, d in zip(self._C, self._D2, strict=True)]
        # finite data can still overflow: name the gain, not the (internal) closed-loop matrix
        if not all(np.all(np.isfinite(m)) for m in A + (C or [])):
            raise DimensionError("K is too large: the closed loop A + B2 K (or C + D2 K) "
                                 "overflows the float range")
        return PolytopicSystem(A=A, B1=self._B1, C=C, D1=self._D1, dt=self.dt)

    def with_dt(self, dt: float | None) -> PolytopicSystem:
        """Same matrices, different sampling-time tag (used by discretization).

        Parameters
        ----------
        dt : float or None
            The new sampling time (``None`` = continuous time).

        Returns
        -------
        PolytopicSystem
            A copy with ``dt`` replaced; the matrices are not changed.

        Raises
        ------
        ArgumentError
            ``dt`` is not a positive finite number or ``None``.
        """
        return PolytopicSystem(
            A=list(self._A), B1=_l(self._B1), B2=_l(self._B2), C=_l(self._C),
            D1=_l(self._D1), D2=_l(self._D2), dt=dt,
        )

    def __repr__(self) -> str:
        kind = f"dt={self.dt}" if self.dt is not None else "continuous"
        return (
            f"PolytopicSystem(n_vertices={self.n_vertices}, nx={self.nx}, nu={self.nu}, "
            f"nw={self.nw}, nz={self.nz}, {kind})"
        )


def _l(t):
    return None if t is None else list(t)


# ---------------------------------------------------------------------------------------
# Interoperability: the one coercion of a "system" and of a "gain" argument
def _import_control(what: str):
    """python-control, or an :class:`OptionalDependencyError` naming ``what`` and the extra."""
    try:
        import control
    except ImportError:
        raise OptionalDependencyError(
            f"{what} needs python-control, which is not installed: "
            "pip install 'lpvctrl[control]'") from None
    return control


def _scipy_lti(obj) -> bool:
    """Whether ``obj`` is a scipy.signal ``lti``/``dlti`` (without importing scipy.signal)."""
    return type(obj).__module__.startswith("scipy.signal") and hasattr(obj, "to_ss")


def _statespace_like(obj) -> bool:
    """A state-space model by duck typing: ``A, B, C, D`` attributes, or a scipy LTI model."""
    return _scipy_lti(obj) or all(hasattr(obj, a) for a in ("A", "B", "C", "D"))


def _vertex_dt(s, label: str) -> float | None:
    """The sampling time of one vertex model (python-control / scipy conventions)."""
    dt = getattr(s, "dt", None)
    if dt is True or (isinstance(dt, np.bool_) and bool(dt)):
        raise ArgumentError(
            f"{label} is discrete with an unspecified sampling time (dt=True); give it an "
            "explicit dt in seconds")
    if isinstance(dt, (bool, np.bool_)):  # python-control: dt=False is continuous time
        return None
    return check_dt(dt, f"{label}.dt")


def _from_statespace(cls, systems, nw, with_output, name: str) -> PolytopicSystem:
    """:meth:`PolytopicSystem.from_statespace` with the argument called ``name`` in messages."""
    single = not isinstance(systems, (str, bytes)) and _statespace_like(systems)
    if single:
        systems, labels = [systems], [name]
    else:
        if isinstance(systems, (str, bytes)) or not isinstance(systems, Sequence):
            raise ArgumentError(f"{name} must be a StateSpace model or a list of them (one per "
                                f"vertex), got {type(systems).__name__}")
        if len(systems) == 0:
            raise DimensionError(f"{name} is empty: at least one StateSpace vertex model is "
                                 "needed")
        labels = [f"{name}[{i}]" for i in range(len(systems))]
    nw = count(nw, "nw")
    with_output = flag(with_output, "with_output")
    A, B1, B2, C, D1, D2 = [], [], [], [], [], []
    dts = set()
    for s, lab in zip(systems, labels, strict=True):
        if _scipy_lti(s) and not hasattr(s, "A"):  # transfer function / zeros-poles-gain
            s = s.to_ss()
        for attr in ("A", "B", "C", "D"):
            if not hasattr(s, attr):
                raise ArgumentError(f"{lab} is not a StateSpace model (no attribute {attr}); "
                                    "convert transfer functions with control.ss(...)")
        # the shapes of a StateSpace (A square, B/C/D conforming) are checked below by the
        # constructor; here only that each is a real finite matrix
        Am = as_matrix(s.A, f"{lab}.A")
        Bm = as_matrix(s.B, f"{lab}.B", (Am.shape[0], None))
        Cm = as_matrix(s.C, f"{lab}.C", (None, Am.shape[0]))
        Dm = as_matrix(s.D, f"{lab}.D", (Cm.shape[0], Bm.shape[1]))
        if not nw <= Bm.shape[1]:
            raise DimensionError(f"nw={nw} but {lab} has {Bm.shape[1]} inputs")
        A.append(Am)
        B1.append(Bm[:, :nw])
        B2.append(Bm[:, nw:])
        C.append(Cm)
        D1.append(Dm[:, :nw])
        D2.append(Dm[:, nw:])
        dts.add(_vertex_dt(s, lab))
    if len(dts) != 1:
        raise ArgumentError(
            f"the StateSpace vertices of {name} have different dt: {sorted(map(str, dts))}")
    dt = dts.pop()
    has_w = nw > 0
    has_u = B2[0].shape[1] > 0
    out = with_output and C[0].shape[0] > 0
    return cls(
        A=A,
        B1=B1 if has_w else None,
        B2=B2 if has_u else None,
        C=C if out else None,
        D1=D1 if (out and has_w) else None,
        D2=D2 if (out and has_u) else None,
        dt=dt,
    )


def as_polytopic(obj, name: str = "sys", *, discrete: bool = True) -> PolytopicSystem:
    """The one coercion of a "system" argument to a :class:`PolytopicSystem`.

    Every entry point that takes a polytopic system calls this (through
    :func:`lpvctrl.lmi.hinf.check_system` in the LMI and MPC layers): a python-control or
    scipy.signal model can be passed wherever a :class:`PolytopicSystem` is expected, and a
    continuous-time model where a discrete one is needed fails here, at once, with the same
    message everywhere.

    Accepted:

    * a :class:`PolytopicSystem` (returned as it is);
    * one state-space model — python-control ``StateSpace``, scipy.signal ``StateSpace``,
      ``lti`` or ``dlti`` (transfer functions via ``to_ss()``) — as a single vertex;
    * a list of such models as joint vertices, in order.

    Input split: **every input of a state-space model is a control input** (→ B2, D2) and every
    output is the performance output ``z`` (→ C); there is no disturbance ``w``. To declare the
    first ``nw`` inputs disturbances, convert explicitly with
    ``PolytopicSystem.from_statespace(models, nw=...)`` and pass the result.

    Parameters
    ----------
    obj : PolytopicSystem, StateSpace, lti, dlti or list of them
        The system.
    name : str
        The argument's name in the messages.
    discrete : bool
        Require a discrete-time model (the default: synthesis, analysis, MPC and invariant
        sets work in discrete time).

    Returns
    -------
    PolytopicSystem

    Raises
    ------
    ArgumentError
        ``obj`` of another type (an :class:`UncertainSystem` or
        :class:`PiecewisePolytopicSystem` is refused: the entry point needs joint vertices); a
        continuous-time model when ``discrete`` (the message: ``"sys is continuous-time
        (dt=None): discretize first (lpvctrl.discretize_polytopic)"``); the errors of
        :meth:`PolytopicSystem.from_statespace` (``dt=True``, mixed ``dt``).
    DimensionError
        State-space matrices of inconsistent shapes, non-real or non-finite entries.

    Examples
    --------
    >>> import control
    >>> sys = as_polytopic(control.ss([[1.1]], [[1.0]], [[1.0]], [[0.0]], 0.1))
    >>> (sys.n_vertices, sys.nu, sys.nw, sys.dt)
    (1, 1, 0, 0.1)
    """
    discrete = flag(discrete, "discrete")
    if isinstance(obj, PolytopicSystem):
        sys = obj
    elif isinstance(obj, (UncertainSystem, PiecewisePolytopicSystem)):
        raise ArgumentError(
            f"{name} must be a PolytopicSystem (joint vertices), got {type(obj).__name__}"
            + ("; its polytopic nominal model is .nominal" if isinstance(obj, UncertainSystem)
               else "; the polytopic model of cell i is .cell_system(i)"))
    elif not isinstance(obj, (str, bytes)) and (
            _statespace_like(obj) or (isinstance(obj, Sequence) and len(obj) > 0
                                      and all(_statespace_like(o) for o in obj))):
        sys = _from_statespace(PolytopicSystem, obj if _statespace_like(obj) else list(obj), 0,
                               True, name)
    else:
        raise ArgumentError(
            f"{name} must be a PolytopicSystem, a python-control StateSpace, a scipy.signal "
            f"lti/dlti, or a list of them (the vertices), got {type(obj).__name__}")
    if discrete and sys.dt is None:
        raise ArgumentError(f"{name} is continuous-time (dt=None): {CONTINUOUS_HINT}")
    return sys


def as_gain(K, name: str, nu: int, nx: int) -> np.ndarray:
    """The one coercion of a state-feedback gain ``u = K x``: an (nu, nx) finite real array.

    ``K`` may be an array (nested lists, a scalar for nu = nx = 1) or a design record with a
    ``.K`` array attribute — an ``HinfDesign`` from :func:`lpvctrl.hinf_state_feedback`, a
    ``GainDesign`` — so a design can be passed wherever a gain is expected.

    Parameters
    ----------
    K : array_like or object with ``.K``
        The gain, with lpvctrl's sign convention ``u = +K x`` (python-control's ``lqr``/``dlqr``
        return the K of ``u = −K x``: negate it).
    name : str
        The argument's name in the messages.
    nu, nx : int
        Expected shape.

    Returns
    -------
    (nu, nx) ndarray
        A fresh array.

    Raises
    ------
    DimensionError
        Wrong shape, non-real or non-finite entries (naming ``name`` or ``name.K``).
    ArgumentError
        A design record without a gain (``.K is None``: an ℓ2 analysis of an autonomous system).

    Examples
    --------
    >>> as_gain([[-0.5, -1.0]], "K", 1, 2)
    array([[-0.5, -1. ]])
    """
    if not isinstance(K, (np.ndarray, list, tuple, numbers.Number)) and hasattr(K, "K"):
        if K.K is None:
            raise ArgumentError(f"{name} is a {type(K).__name__} without a gain (K is None: an "
                                "analysis of an autonomous system); pass a synthesis result")
        return as_matrix(K.K, f"{name}.K", (nu, nx))
    return as_matrix(K, name, (nu, nx))


def closed_loop(sys, K) -> PolytopicSystem:
    """The closed loop of ``sys`` under ``u = K x``: :meth:`PolytopicSystem.closed_loop`.

    ``sys`` may be anything :func:`as_polytopic` accepts (continuous time too); ``K`` an array
    or an ``HinfDesign``. ``closed_loop(sys, K).to_statespace()`` gives the python-control
    closed-loop vertex models (inputs ``w``, outputs ``z``).

    Parameters
    ----------
    sys : PolytopicSystem, StateSpace or list of them
        The plant.
    K : (nu, nx) array or HinfDesign
        The gain, ``u = +K x``.

    Returns
    -------
    PolytopicSystem
        Vertices ``A_i + B2_i K`` (B1, ``C_i + D2_i K``, D1 kept), same ``dt``.

    Raises
    ------
    ArgumentError
        ``sys`` not a system (see :func:`as_polytopic`).
    DimensionError
        ``K`` of the wrong shape or non-finite, a plant without B2.

    Examples
    --------
    >>> cl = closed_loop(PolytopicSystem(A=[[1.1]], B2=[[1.0]], dt=1.0), [[-0.6]])
    >>> round(float(cl.A[0][0, 0]), 12)
    0.5
    """
    return as_polytopic(sys, "sys", discrete=False).closed_loop(K)


# ---------------------------------------------------------------------------------------
class UncertainSystem:
    """Structured feedback uncertainty (3.3)–(3.5), optionally on a polytopic nominal model.

    ``x+ = A x + B u + Bp p``, ``y = C x``, ``q = Cq x + Dqu u``, ``p = ∆ q`` with
    ``∆ = diag(∆1, …, ∆r)``, ``‖∆i‖₂ ≤ 1``, ``∆i`` of size ``blocks[i] × blocks[i]``.

    Parameters
    ----------
    A, B : array or list of arrays
        Nominal (possibly polytopic, joint vertices) state and input matrices.
    Bp : (nx, np) array
    Cq : (nq, nx) array
    Dqu : (nq, nu) array, optional (zero by default)
    blocks : sequence of int, optional
        Block sizes ``n1..nr`` with ``Σ ni = np = nq``; default: one full block.
    C : (ny, nx) array, optional
        Constrained / measured output.
    dt : float
        **Required.** Sampling time in seconds (the model (3.3) is discrete-time: ``None`` and
        ``0`` are refused).

    Raises
    ------
    DimensionError
        A matrix of the wrong shape or not real and finite, no ``B``, block sizes that do not
        sum to the size of ``p``, or data so large that ``A + Bp ∆ Cq`` overflows.
    ArgumentError
        ``dt`` is not a positive finite number.

    Examples
    --------
    >>> us = UncertainSystem(A=[[1.0, 0.1], [0.0, 1.0]], B=[[0.0], [0.1]],
    ...                      Bp=[[0.0], [0.05]], Cq=[[1.0, 0.0]], dt=0.1)
    >>> us.nx, us.nu, us.n_p, us.blocks
    (2, 1, 1, (1,))
    >>> A, B = us.perturbed([[1.0]])
    >>> A
    array([[1.  , 0.1 ],
           [0.05, 1.  ]])
    """

    def __init__(self, A, B, Bp, Cq, Dqu=None, blocks: Sequence[int] | None = None, C=None,
                 dt: float = DT_REQUIRED):
        # (3.3) is a discrete-time model: dt=None (continuous time) is refused
        self.nominal = PolytopicSystem(A=A, B2=B, dt=check_dt(dt, allow_none=False))
        nx, nu = self.nominal.nx, self.nominal.nu
        if nu == 0:
            raise DimensionError("B is required for an UncertainSystem")
        self.Bp = as_matrix(Bp, "Bp", (nx, None))
        n_p = self.Bp.shape[1]
        self.Cq = as_matrix(Cq, "Cq", (n_p, nx))
        self.Dqu = (np.zeros((n_p, nu)) if Dqu is None else as_matrix(Dqu, "Dqu", (n_p, nu)))
        if blocks is None:
            blocks = [n_p]
        if isinstance(blocks, (str, bytes)) or not isinstance(blocks, Sequence):
            raise ArgumentError(f"blocks must be a sequence of block sizes, got {blocks!r}")
        blocks = [count(b, f"blocks[{i}]", 1) for i, b in enumerate(blocks)]
        # count(..., 1) refused sizes < 1: what is left is a size mismatch
        if sum(blocks) != n_p:
            raise DimensionError(
                f"blocks={blocks} sum to {sum(blocks)}, but p (the columns of Bp) has size {n_p}"
            )
        self.blocks = tuple(blocks)
        self.C = None if C is None else as_matrix(C, "C", (None, nx))
        self.dt = self.nominal.dt
        # ‖∆‖ ≤ 1 bounds A + Bp ∆ Cq entrywise by |A| + |Bp||Cq|: that must stay finite
        with np.errstate(over="ignore", invalid="ignore"):
            worst = [np.abs(a) + np.abs(self.Bp) @ np.abs(self.Cq) for a in self.nominal.A]
            worst += [np.abs(b) + np.abs(self.Bp) @ np.abs(self.Dqu) for b in self.nominal.B2]
        if not all(np.all(np.isfinite(w)) for w in worst):
            raise DimensionError("Bp, Cq, Dqu are too large: A + Bp ∆ Cq (or B + Bp ∆ Dqu) "
                                 "overflows the float range for some ‖∆‖ ≤ 1")

    A = property(lambda self: self.nominal.A, doc="Tuple of nominal vertex state matrices.")
    B = property(lambda self: self.nominal.B2, doc="Tuple of nominal vertex input matrices.")
    nx = property(lambda self: self.nominal.nx, doc="State dimension.")
    nu = property(lambda self: self.nominal.nu, doc="Input dimension.")
    n_p = property(lambda self: self.Bp.shape[1], doc="Size of the uncertainty channel p.")
    n_vertices = property(lambda self: self.nominal.n_vertices,
                          doc="Number of vertices of the nominal model.")

    def block_diag_delta(self, deltas: Sequence[np.ndarray]) -> np.ndarray:
        """Assemble ``∆ = diag(∆1..∆r)`` from blocks, checking sizes and ``‖∆i‖ ≤ 1``.

        Parameters
        ----------
        deltas : sequence of arrays
            One square block per entry of ``blocks``, each of spectral norm ``≤ 1``.

        Returns
        -------
        (n_p, n_p) ndarray
            The block-diagonal ∆.

        Raises
        ------
        DimensionError
            Wrong block count or size, or non-finite data.
        ArgumentError
            ``deltas`` not a sequence, or a block of norm ``> 1``.
        """
        if isinstance(deltas, (str, bytes)) or not isinstance(deltas, Sequence):
            raise ArgumentError("deltas must be a sequence of uncertainty blocks")
        if len(deltas) != len(self.blocks):
            raise DimensionError(
                f"expected {len(self.blocks)} uncertainty blocks, got {len(deltas)}")
        out = np.zeros((self.n_p, self.n_p))
        k = 0
        for i, (d, n) in enumerate(zip(deltas, self.blocks, strict=True)):
            d = as_matrix(d, f"Delta[{i}]", (n, n))
            if np.linalg.norm(d, 2) > 1 + 1e-12:
                raise ArgumentError(f"Delta[{i}] has norm {np.linalg.norm(d, 2):.4g} > 1")
            out[k:k + n, k:k + n] = d
            k += n
        return out

    def perturbed(self, Delta, delta=None) -> tuple[np.ndarray, np.ndarray]:
        """``(A + Bp ∆ Cq, B + Bp ∆ Dqu)`` at the nominal point δ (3.5).

        Parameters
        ----------
        Delta : (n_p, n_p) array_like
            The uncertainty ∆ (e.g. from :meth:`block_diag_delta`).
        delta : (n_vertices,) array_like, optional
            Vertex weights of the nominal model; required when it is polytopic.

        Returns
        -------
        A : (nx, nx) ndarray
            The perturbed state matrix.
        B : (nx, nu) ndarray
            The perturbed input matrix.

        Raises
        ------
        DimensionError
            ``Delta`` of the wrong shape, or ``delta`` of the wrong size.
        ArgumentError
            ``delta`` missing (polytopic nominal model) or off the simplex.
        """
        Delta = as_matrix(Delta, "Delta", (self.n_p, self.n_p))
        if delta is None:
            if self.n_vertices != 1:
                raise ArgumentError("delta is required for a polytopic nominal model")
            delta = [1.0]
        m = self.nominal.evaluate(delta)
        return m.A + self.Bp @ Delta @ self.Cq, m.B2 + self.Bp @ Delta @ self.Dqu

    def __repr__(self) -> str:
        return (f"UncertainSystem(n_vertices={self.n_vertices}, nx={self.nx}, nu={self.nu}, "
                f"n_p={self.n_p}, blocks={self.blocks}, "
                f"ny={0 if self.C is None else self.C.shape[0]}, dt={self.dt})")


# ---------------------------------------------------------------------------------------
@dataclass
class Cell:
    """One convex polytopic cell ``P_i`` of a partition, given by its corner points."""

    corners: np.ndarray  # (k_i, n_rho)
    corner_ids: tuple[int, ...]
    A_ineq: np.ndarray = field(repr=False, default=None)  # H-representation for membership
    b_ineq: np.ndarray = field(repr=False, default=None)
    is_box: bool = False

    def __repr__(self) -> str:
        return (f"Cell(corners={len(self.corner_ids)}, corner_ids={self.corner_ids}, "
                f"n_rho={np.shape(self.corners)[1]}, is_box={self.is_box})")[:200]


class Partition:
    """A partition of the parameter set Θ into convex polytopes with shared corner points.

    Parameters
    ----------
    points : (n_points, n_rho) array
        All corner points.
    cells : list of sequences of int
        For each cell, the indices of its corner points (its vertices).

    Raises
    ------
    DimensionError
        Points not real and finite or spanning more than the float range, no cell, a cell
        with a repeated, out-of-range or too few corners, or a degenerate cell.

    Examples
    --------
    >>> part = Partition.grid_1d([0.0, 1.0, 2.0])
    >>> part.n_cells, part.n_rho
    (2, 1)
    >>> part.locate([1.5])
    1
    >>> part.weights([1.5], 1)
    array([0.5, 0.5])
    >>> part.adjacency()
    [(0, 0), (0, 1), (1, 0), (1, 1)]
    """

    def __init__(self, points, cells: Sequence[Sequence[int]]):
        pts = as_real_array(points, "points", "matrix")
        if pts.ndim == 1:
            pts = pts.reshape(-1, 1)
        pts = as_matrix(pts, "points")
        with np.errstate(over="ignore", invalid="ignore"):
            span = pts.max(axis=0) - pts.min(axis=0) if len(pts) else np.zeros(0)
        if not np.all(np.isfinite(span)):  # cell widths and weights would be inf/NaN
            raise DimensionError("points span more than the float range (a cell width "
                                 "overflows)")
        self.points = pts
        self.n_rho = self.points.shape[1]
        if self.n_rho == 0 or len(pts) == 0:
            raise DimensionError(f"points has shape {pts.shape}: a partition needs corner "
                                 "points in R^n_rho, n_rho >= 1")
        if isinstance(cells, (str, bytes)) or not isinstance(cells, Sequence):
            raise ArgumentError("cells must be a list of corner-index sequences")
        if len(cells) == 0:
            raise DimensionError("a partition needs at least one cell")
        self.cells: list[Cell] = []
        for i, ids in enumerate(cells):
            if isinstance(ids, (str, bytes)) or not isinstance(ids, (Sequence, np.ndarray)):
                raise ArgumentError(f"cell {i} must be a sequence of corner indices")
            ids = tuple(count(j, f"cell {i} corner index") for j in ids)
            if len(set(ids)) != len(ids):
                raise ArgumentError(f"cell {i} lists a corner twice: {list(ids)}")
            if any(j < 0 or j >= len(self.points) for j in ids):
                raise ArgumentError(f"cell {i} refers to a corner index outside 0..{len(pts) - 1}")
            if len(ids) < self.n_rho + 1:
                raise DimensionError(
                    f"cell {i} has {len(ids)} corners; a full-dimensional cell in R^{self.n_rho} "
                    f"needs at least {self.n_rho + 1}"
                )
            corners = self.points[list(ids)]
            A_in, b_in = _hrep_of_points(corners, f"cell {i}")
            lo, hi = corners.min(0), corners.max(0)
            tol = 1e-9 * (hi - lo)  # relative to the cell's own width

            def at(v, ref, tol=tol):
                return np.abs(v - ref) <= tol

            is_box = len(ids) == 2 ** self.n_rho and all(
                np.all(at(c, lo) | at(c, hi)) for c in corners
            ) and len({tuple(at(c, hi)) for c in corners}) == 2 ** self.n_rho
            self.cells.append(Cell(corners, ids, A_in, b_in, is_box))

    @classmethod
    def grid_1d(cls, breakpoints) -> Partition:
        """1-D partition ``[p0,p1], [p1,p2], …`` as in (3.59).

        Parameters
        ----------
        breakpoints : (n,) array_like
            Strictly increasing, ``n >= 2``.

        Returns
        -------
        Partition
            ``n - 1`` interval cells.

        Raises
        ------
        DimensionError
            Breakpoints not finite, or spanning more than the float range.
        ArgumentError
            Fewer than 2 breakpoints, or not strictly increasing.
        """
        bp = as_vector(breakpoints, "breakpoints")
        with np.errstate(over="ignore", invalid="ignore"):
            widths = np.diff(bp)
        if len(bp) < 2 or np.any(widths <= 0):
            raise ArgumentError("breakpoints must be strictly increasing with at least 2 entries")
        if not np.all(np.isfinite(widths)):
            raise DimensionError("breakpoints span more than the float range (a cell width "
                                 "overflows)")
        return cls(bp.reshape(-1, 1), [(i, i + 1) for i in range(len(bp) - 1)])

    @classmethod
    def grid(cls, *axes) -> Partition:
        """Box partition of a rectangle: the product of 1-D breakpoint vectors.

        Parameters
        ----------
        *axes : array_like
            One strictly increasing breakpoint vector per parameter dimension.

        Returns
        -------
        Partition
            The grid of boxes, ``Π (len(axis) - 1)`` cells.

        Raises
        ------
        DimensionError
            An axis that is not finite.
        ArgumentError
            An axis with fewer than 2 entries, or not strictly increasing.
        """
        axes = [as_vector(a, f"axis {i}") for i, a in enumerate(axes)]
        for i, a in enumerate(axes):
            with np.errstate(over="ignore", invalid="ignore"):
                widths = np.diff(a)
            if len(a) < 2 or np.any(widths <= 0) or not np.all(np.isfinite(widths)):
                raise ArgumentError(f"axis {i} must be strictly increasing with >= 2 entries "
                                     "(and span less than the float range)")
        shape = [len(a) for a in axes]
        pts = np.array(list(itertools.product(*axes)))
        idx = np.arange(len(pts)).reshape(shape)
        cells = []
        for lower in itertools.product(*(range(n - 1) for n in shape)):
            ids = [idx[tuple(lo + o for lo, o in zip(lower, off, strict=True))]
                   for off in itertools.product((0, 1), repeat=len(axes))]
            cells.append(ids)
        return cls(pts, cells)

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return len(self.cells)

    def check_cell(self, cell, name: str = "cell") -> int:
        """Validate a cell index ``0 <= cell < n_cells`` (booleans refused).

        Parameters
        ----------
        cell : int
            The index to check.
        name : str
            The argument's name in error messages.

        Returns
        -------
        int
            The index.

        Raises
        ------
        ArgumentError
            Not an integer (booleans refused), negative, or ``>= n_cells``.
        """
        c = count(cell, name)
        if c >= self.n_cells:
            raise ArgumentError(f"{name} = {c} is not a cell index in 0..{self.n_cells - 1}")
        return c

    def cells_containing(self, rho, tol: float = CELL_TOL) -> list[int]:
        """Indices of every cell that contains ρ (several on a shared boundary).

        Parameters
        ----------
        rho : (n_rho,) array_like
            The scheduling parameter.
        tol : float
            Slack on each facet inequality.

        Returns
        -------
        list of int
            Ascending cell indices; empty outside Θ.

        Raises
        ------
        DimensionError
            ``rho`` of the wrong length or not finite.
        """
        r = as_vector(rho, "rho", self.n_rho)
        return [i for i, c in enumerate(self.cells) if np.all(c.A_ineq @ r <= c.b_ineq + tol)]

    def locate(self, rho, previous: int | None = None) -> int:
        """Index of the cell containing ρ.

        Tie rule on a shared boundary: keep ``previous`` if it contains ρ (no needless switch),
        otherwise the lowest index.

        Parameters
        ----------
        rho : (n_rho,) array_like
            The scheduling parameter.
        previous : int, optional
            The cell of the previous sample.

        Returns
        -------
        int
            The cell index.

        Raises
        ------
        NotInSetError
            If ρ lies in no cell (outside Θ).
        ArgumentError
            ``previous`` is not a cell index.
        """
        found = self.cells_containing(rho)
        if not found:
            r = as_vector(rho, "rho", self.n_rho)
            dist = min(float(np.max(c.A_ineq @ r - c.b_ineq)) for c in self.cells)
            raise NotInSetError(f"rho = {r.tolist()} lies outside the partition Θ", dist)
        if previous is not None:
            previous = self.check_cell(previous, "previous")
        if previous is not None and previous in found:
            return previous
        return found[0]

    def weights(self, rho, cell: int) -> np.ndarray:
        """Convex weights λ of ρ w.r.t. the corners of ``cell`` (3.21b).

        Simplices: barycentric coordinates; boxes: multilinear weights; other polytopes:
        the non-negative least-squares solution of ``Σ λ_j p_j = ρ, Σ λ_j = 1``.

        Parameters
        ----------
        rho : (n_rho,) array_like
            The scheduling parameter, inside ``cell``.
        cell : int
            The cell index.

        Returns
        -------
        ndarray
            One non-negative weight per corner of the cell, summing to 1.

        Raises
        ------
        NotInSetError
            ρ is not in ``cell``.
        ArgumentError
            ``cell`` is not a cell index.
        """
        c = self.cells[self.check_cell(cell)]
        r = as_vector(rho, "rho", self.n_rho)
        if np.any(c.A_ineq @ r > c.b_ineq + 1e-7):
            raise NotInSetError(f"rho = {r.tolist()} is not in cell {cell}")
        k = len(c.corners)
        if c.is_box:
            lo, hi = c.corners.min(0), c.corners.max(0)
            t = np.clip((r - lo) / (hi - lo), 0.0, 1.0)
            upper = np.abs(c.corners - hi) <= 1e-9 * (hi - lo)
            lam = np.array([np.prod(np.where(up, t, 1.0 - t)) for up in upper])
        elif k == self.n_rho + 1:
            M = np.vstack([c.corners.T, np.ones(k)])
            lam = np.linalg.solve(M, np.append(r, 1.0))
            lam = np.maximum(lam, 0.0)
        else:
            M = np.vstack([c.corners.T, 1e3 * np.ones(k)])
            lam, _ = nnls(M, np.append(r, 1e3))
        return lam / lam.sum()

    def adjacency(self) -> list[tuple[int, int]]:
        """Default transition set S (3.30): (i, i) and every pair of cells sharing a corner.

        Returns
        -------
        list of tuple of int
            The pairs ``(i, j)``, in lexicographic order.
        """
        S = []
        for i, ci in enumerate(self.cells):
            for j, cj in enumerate(self.cells):
                if i == j or set(ci.corner_ids) & set(cj.corner_ids):
                    S.append((i, j))
        return S

    def __repr__(self) -> str:
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        box = " × ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi, strict=True))
        return (f"Partition(n_cells={self.n_cells}, n_points={len(self.points)}, "
                f"n_rho={self.n_rho}, hull in {box})")[:200]


def _hrep_of_points(points: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """H-representation {ρ | Aρ ≤ b} of the convex hull of corner points (1-D or via qhull)."""
    n = points.shape[1]
    if n == 1:
        lo, hi = points.min(), points.max()
        if hi - lo <= 0:
            raise DimensionError(f"{name} is degenerate (zero length)")
        return np.array([[1.0], [-1.0]]), np.array([hi, -lo])
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError as exc:
        raise DimensionError(f"{name} is not full-dimensional: {exc}") from None
    eq = hull.equations  # a·x + c ≤ 0
    nrm = np.linalg.norm(eq[:, :-1], axis=1, keepdims=True)
    return eq[:, :-1] / nrm, -eq[:, -1] / nrm[:, 0]


class PiecewisePolytopicSystem:
    """Piecewise-polytopic LPV system with structured uncertainty (3.21)–(3.23).

    Parameters
    ----------
    partition : Partition
        Cells ``P_i`` of Θ.
    corner_models : sequence of (A, B) or (A, B, C)
        One discrete-time model per corner point of the partition (``partition.points``).
    Bp, Cq, Dqu, blocks : optional
        Structured uncertainty shared by all cells (3.21a); absent means no uncertainty.
    C : array, optional
        Output matrix ``y = C x`` (constant, as in (3.21a)).
    transitions : list of (i, j), optional
        The admissible transition set S (3.30); default :meth:`Partition.adjacency`.
    dt : float
        **Required.** Sampling time in seconds of the corner models (discrete time: ``None``
        and ``0`` are refused).

    Raises
    ------
    DimensionError
        ``partition`` is not a :class:`Partition`, a corner model is missing or of the wrong
        shape, ``Cq``/``Dqu`` without ``Bp``, or a transition outside the cells.
    ArgumentError
        ``dt`` is not a positive finite number.

    Examples
    --------
    >>> part = Partition.grid_1d([0.0, 1.0])
    >>> pw = PiecewisePolytopicSystem(part, [([[0.9]], [[0.1]]), ([[0.7]], [[0.1]])], dt=0.1)
    >>> pw.n_cells, pw.nx, pw.nu, pw.transitions
    (1, 1, 1, ((0, 0),))
    >>> A, B = pw.evaluate([0.5])
    >>> A
    array([[0.8]])
    """

    def __init__(self, partition: Partition, corner_models: Sequence, Bp=None, Cq=None, Dqu=None,
                 blocks=None, C=None, transitions=None, dt: float = DT_REQUIRED):
        # first: a forgotten dt is named before any model is checked
        self.dt = check_dt(dt, allow_none=False)
        if not isinstance(partition, Partition):
            raise ArgumentError(f"partition must be a Partition, got {type(partition).__name__}")
        self.partition = partition
        if isinstance(corner_models, (str, bytes)) or not isinstance(corner_models, Sequence):
            raise ArgumentError("corner_models must be a list of (A, B) pairs")
        for i, m in enumerate(corner_models):
            if isinstance(m, (str, bytes)) or not isinstance(m, Sequence) or len(m) < 2:
                raise ArgumentError(f"corner_models[{i}] must be a pair (A, B)")
        if len(corner_models) != len(partition.points):
            raise DimensionError(
                f"corner_models has {len(corner_models)} models for the "
                f"{len(partition.points)} corner points of the partition"
            )
        A0 = as_matrix(corner_models[0][0], "corner_models[0].A")
        nx = A0.shape[0]
        if nx == 0:
            raise DimensionError("corner_models[0].A is empty: the state dimension is 0 "
                                 "(nx >= 1 needed)")
        B0 = as_matrix(corner_models[0][1], "corner_models[0].B", (nx, None))
        nu = B0.shape[1]
        self.A_corner = tuple(as_matrix(m[0], f"corner_models[{i}].A", (nx, nx))
                              for i, m in enumerate(corner_models))
        self.B_corner = tuple(as_matrix(m[1], f"corner_models[{i}].B", (nx, nu))
                              for i, m in enumerate(corner_models))
        self.C = None if C is None else as_matrix(C, "C", (None, nx))
        if Bp is not None:
            self.uncertainty = UncertainSystem(A0, B0, Bp, Cq, Dqu, blocks, dt=self.dt)
        else:
            if Cq is not None or Dqu is not None:
                raise DimensionError("Cq/Dqu given without Bp")
            self.uncertainty = None
        if transitions is None:
            S = partition.adjacency()
        else:
            if isinstance(transitions, (str, bytes)) or not isinstance(
                    transitions, (Sequence, np.ndarray, set, frozenset)) or (
                    isinstance(transitions, np.ndarray) and transitions.ndim == 0):
                raise ArgumentError(f"transitions must be a list of cell-index pairs (i, j), "
                                     f"got {type(transitions).__name__}")
            if len(transitions) == 0:
                raise DimensionError("transitions is empty: the transition set S (3.30) needs "
                                     "at least the pairs (i, i)")
            S = []
            for t in transitions:
                if isinstance(t, (str, bytes)) or not isinstance(t, (Sequence, np.ndarray)) \
                        or np.ndim(t) == 0 or len(t) != 2:
                    raise ArgumentError(f"transition {t!r} must be a pair of cell indices (i, j)")
                S.append((count(t[0], "transition cell index"),
                          count(t[1], "transition cell index")))
        for (i, j) in S:
            if not (0 <= i < partition.n_cells and 0 <= j < partition.n_cells):
                raise ArgumentError(
                    f"transition {(i, j)} refers to a cell outside 0..{partition.n_cells - 1}")
        self.transitions = tuple(sorted(set(S)))

    nx = property(lambda self: self.A_corner[0].shape[0], doc="State dimension.")
    nu = property(lambda self: self.B_corner[0].shape[1], doc="Input dimension.")
    n_cells = property(lambda self: self.partition.n_cells, doc="Number of cells of Θ.")

    def cell_system(self, i: int) -> PolytopicSystem:
        """The polytopic model Ω_i of cell ``i`` (3.22): vertices at the cell's corners.

        Parameters
        ----------
        i : int
            Cell index.

        Returns
        -------
        PolytopicSystem
            One vertex per corner of the cell, with ``C`` and ``dt`` of this system.

        Raises
        ------
        ArgumentError
            ``i`` is not a cell index.
        """
        ids = self.partition.cells[self.partition.check_cell(i, "i")].corner_ids
        return PolytopicSystem(A=[self.A_corner[j] for j in ids],
                               B2=[self.B_corner[j] for j in ids], C=self.C, dt=self.dt)

    def evaluate(self, rho, cell: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(A(ρ), B(ρ))`` by (3.21b), in ``cell`` (located if not given).

        Parameters
        ----------
        rho : (n_rho,) array_like
            The scheduling parameter.
        cell : int, optional
            The cell of ρ; :meth:`Partition.locate` finds it when omitted.

        Returns
        -------
        A : (nx, nx) ndarray
            The interpolated state matrix.
        B : (nx, nu) ndarray
            The interpolated input matrix.

        Raises
        ------
        NotInSetError
            ρ is outside Θ or outside ``cell``.
        ArgumentError
            ``cell`` is not a cell index.
        """
        if cell is None:
            cell = self.partition.locate(rho)
        cell = self.partition.check_cell(cell)
        lam = self.partition.weights(rho, cell)
        ids = self.partition.cells[cell].corner_ids
        A = sum(l * self.A_corner[j] for l, j in zip(lam, ids, strict=True))
        B = sum(l * self.B_corner[j] for l, j in zip(lam, ids, strict=True))
        return A, B

    @classmethod
    def from_function(cls, partition: Partition, model: Callable, **kw) -> PiecewisePolytopicSystem:
        """Evaluate ``model(rho) -> (A, B)`` at every corner point.

        Parameters
        ----------
        partition : Partition
            The cells of Θ.
        model : callable
            ``model(rho) -> (A, B)`` (discrete time); ρ is a float for a 1-D partition.
        **kw
            Passed to the constructor (``Bp, Cq, Dqu, blocks, C, transitions, dt``).

        Returns
        -------
        PiecewisePolytopicSystem
            The model with ``model`` evaluated at ``partition.points``.

        Raises
        ------
        DimensionError
            ``partition`` is not a :class:`Partition`, or a value of ``model`` is invalid.
        ArgumentError
            ``model`` is not callable.
        """
        if not isinstance(partition, Partition):
            raise ArgumentError(f"partition must be a Partition, got {type(partition).__name__}")
        if not callable(model):
            raise ArgumentError(f"model must be a callable rho -> (A, B), got "
                                f"{type(model).__name__}")
        pts = partition.points
        return cls(partition, [model(p if partition.n_rho > 1 else p[0]) for p in pts], **kw)

    def __repr__(self) -> str:
        unc = "none" if self.uncertainty is None else f"blocks={self.uncertainty.blocks}"
        return (f"PiecewisePolytopicSystem(n_cells={self.n_cells}, nx={self.nx}, nu={self.nu}, "
                f"transitions={len(self.transitions)}, uncertainty {unc}, dt={self.dt})")


def check_loop_stable(sys: PolytopicSystem, K, name: str = "K", what: str = "") -> np.ndarray:
    """Refuse a gain that does not stabilize every vertex of ``A_i + B2_i K`` (fast, exact).

    A vertex with spectral radius ``> 1`` (discrete time; a real part ``> 0`` in continuous
    time) is unstable for the constant parameter at that vertex, so no common quadratic
    storage (4.3) and no invariant set of Algorithm 1 exists: the methods that need a stable
    loop fail here in milliseconds instead of after an SDP. Marginal loops (radius within
    1e-9 of the boundary) are left to the LMI, which decides them strictly.

    Parameters
    ----------
    sys : PolytopicSystem
    K : (nu, nx) array
    name : str
        The argument's name in the message.
    what : str
        The method, for the message.

    Returns
    -------
    (nu, nx) array
        The validated gain.

    Raises
    ------
    UnstableLoopError
        With the vertex, its radius, and a hint on the sign convention (``u = K x``) —
        naming ``−K`` when ``−K`` stabilizes every vertex.
    """
    Kc = sys.check_gain(K, name)
    discrete = sys.is_discrete

    def radius(F):
        ev = np.linalg.eigvals(F)
        return float(np.max(np.abs(ev))) if discrete else float(np.max(ev.real))

    limit = 1.0 + 1e-9 if discrete else 1e-9
    for i, (A, B) in enumerate(zip(sys.A, sys.B2, strict=True)):
        r = radius(A + B @ Kc)
        if r > limit:
            flip = all(radius(a - b @ Kc) < (1.0 if discrete else 0.0)
                       for a, b in zip(sys.A, sys.B2, strict=True))
            kind = "spectral radius" if discrete else "largest real part of the eigenvalues"
            hint = (f" −{name} stabilizes every vertex: lpvctrl uses u = K x — did you pass a "
                    "u = −K x gain (python-control's lqr/dlqr)?" if flip else
                    " lpvctrl uses u = K x — is the sign right?")
            raise UnstableLoopError(
                f"{what + ': ' if what else ''}closed loop unstable at vertex {i} ({kind} of "
                f"A + B2·{name} = {r:.6g});{hint}", vertex=i, radius=r)
    return Kc
