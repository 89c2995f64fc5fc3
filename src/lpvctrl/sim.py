"""One on-line contract: the :class:`Controller` protocol, plants, :func:`simulate`.

Every on-line law of the toolbox — the Kothare MPC (3.10)/(3.11), the multirate MPC (3.20), the
piecewise-polytopic MPC (3.29)/(3.31), the interpolating controllers Type1/2/3 (Algorithm 2)
and a fixed state feedback ``u = K x`` — has the same shape:

``reset(x0)``
    Start a run at ``x0`` (solve the first problem, split ``x0``, forget logs).
``step(x, *, delta=None, rho=None, t=None) -> u``
    The input for the measured state ``x_k``. ``delta`` is the measured vertex weight δ(k)
    of the current sample (laws that need δ(k−1), as Type1's update (4.20), keep it from the
    previous call), ``rho`` the measured scheduling parameter ρ(k) (piecewise MPC), ``t`` the
    time. Laws ignore what they do not use, but a given value is still validated.
``last``
    The :class:`StepRecord` of the latest step: its input, mode, certified flag, bound and
    on-line time, and every fallback taken.

:func:`simulate` closes the loop with a plant — a :class:`~lpvctrl.systems.PolytopicSystem`
(δ-weighted vertices), a :class:`~lpvctrl.systems.PiecewisePolytopicSystem` (ρ-scheduled
cells), a :class:`SampledPlant` (a continuous nonlinear right-hand side under a zero-order
hold) or any callable ``plant(x, u, k) -> x⁺`` — and returns a :class:`Trajectory` of NumPy
arrays.

A continuous-time law with an internal state (a :class:`ContinuousController`, e.g. the
formation controller of Chapter 2 with its estimator (2.20)) runs with
``simulate(..., continuous=True)``: between two samples the plant's right-hand side and the
law's ``flow`` are integrated jointly (no hold), and ``step`` is the sample of the law that
records its per-step check.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._validation import as_matrix, as_vector, check_simplex, count, positive_float
from .errors import ArgumentError, DimensionError
from .systems import PiecewisePolytopicSystem, PolytopicSystem

__all__ = ["StepRecord", "Controller", "ContinuousController", "StateFeedback", "Tracking",
           "SampledPlant", "Trajectory", "simulate"]


@dataclass(frozen=True)
class StepRecord:
    """What one controller step did.

    Attributes
    ----------
    k : int
        Sample index since :meth:`Controller.reset`.
    u : (nu,) array
        The input returned.
    mode : str
        The law's mode at this step (e.g. ``"type1"``, ``"kothare"``, ``"update"``/``"hold"``
        for the multirate MPC, ``"fresh"``/``"kept"`` for the piecewise MPC).
    certified : bool
        The input comes from a solution whose certificate was proven (at this step, or kept
        from an earlier step where the theory allows it, see ``fallbacks``).
    solve_time : float
        Wall time of the on-line computation of this step, s.
    gamma : float
        The certified bound in force (cost bound of the MPC, ℓ2 gain γ̂ of the active
        interpolating level); NaN when the law has none.
    fallbacks : tuple of str
        One text per fallback taken at this step (kept gain, Type1 → Type2, deadline…).
    info : mapping
        Law-specific data (the active level and x̂, the cell pair (ℓ, j), the gain F…).

    Examples
    --------
    >>> ctrl = StateFeedback(np.array([[-0.5, -1.0]]), gamma=2.0)
    >>> ctrl.reset([1.0, 0.0])
    >>> u = ctrl.step([1.0, 0.0])
    >>> rec = ctrl.last
    >>> rec.k, rec.mode, rec.certified, rec.gamma, rec.u
    (0, 'feedback', True, 2.0, array([-0.5]))
    """

    k: int
    u: np.ndarray
    mode: str
    certified: bool
    solve_time: float
    gamma: float = math.nan
    fallbacks: tuple[str, ...] = ()
    info: Mapping[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        fb = f", fallbacks={len(self.fallbacks)}" if self.fallbacks else ""
        return (f"StepRecord(k={self.k}, mode={self.mode!r}, certified={self.certified}, "
                f"gamma={self.gamma:.6g}, solve_time={self.solve_time * 1e3:.3g} ms{fb})")


@runtime_checkable
class Controller(Protocol):
    """The on-line contract every law of the toolbox satisfies (see the module docstring).

    A structural protocol: any object with ``reset``, ``step`` and ``last`` is a controller
    for :func:`simulate` (``isinstance`` checks the names only, not the signatures).

    Examples
    --------
    >>> isinstance(StateFeedback([[-0.5]]), Controller)
    True
    >>> isinstance(object(), Controller)
    False
    """

    def reset(self, x0) -> Any:
        """Start a run at ``x0``.

        Parameters
        ----------
        x0 : (nx,) array_like
            The initial state.

        Returns
        -------
        Any
            Law-specific (``None`` for most; what the first solve found for some).
        """

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """The input ``u_k`` for the measured state ``x_k``.

        Parameters
        ----------
        x : (nx,) array_like
            The measured state ``x_k``.
        delta : (L,) array_like, optional
            The measured vertex weights δ(k).
        rho : (n_rho,) array_like, optional
            The measured scheduling parameter ρ(k).
        t : float, optional
            The time of the sample.

        Returns
        -------
        (nu,) ndarray
            The input ``u_k``.
        """

    @property
    def last(self) -> StepRecord | None:
        """The record of the latest step (``None`` before the first)."""


@runtime_checkable
class ContinuousController(Controller, Protocol):
    """A continuous-time law ``u = κ(t, x, xc)``, ``ẋc = φ(t, x, xc)`` behind the contract.

    ``simulate(..., continuous=True)`` integrates the plant and ``flow`` jointly over every
    sample interval and hands the law its internal state back with ``advance``; ``step`` is
    then the sample of the law at ``t_k`` (its record holds the law's per-step check).
    """

    @property
    def internal(self) -> np.ndarray:
        """The internal state ``xc`` at the current sample."""

    def flow(self, t, x, xc) -> tuple[np.ndarray, np.ndarray]:
        """``(u, ẋc)`` at time ``t`` for the plant state ``x`` and the internal state ``xc``."""

    def advance(self, t, xc) -> None:
        """Take the internal state ``xc`` reached at time ``t`` (the next sample)."""


class StateFeedback:
    """A fixed gain ``u = K x`` behind the :class:`Controller` contract (the thesis's ``Ka``).

    Parameters
    ----------
    K : (nu, nx) array or design with a ``.K`` (e.g. :class:`lpvctrl.lmi.HinfDesign`)
        The gain, lpvctrl's sign convention ``u = K x``.
    gamma : float, optional
        A certified bound to report with every step (e.g. the design's ℓ2 gain).

    Examples
    --------
    >>> import numpy as np
    >>> ctrl = StateFeedback(np.array([[-0.5, -1.0]]))
    >>> ctrl.reset([1.0, 0.0]); ctrl.step([1.0, 0.0])
    array([-0.5])
    """

    def __init__(self, K, gamma: float | None = None):
        K = getattr(K, "K", K)
        self.K = as_matrix(K, "K")
        self.nu, self.nx = self.K.shape
        self.gamma = math.nan if gamma is None else positive_float(gamma, "gamma",
                                                                   allow_zero=True)
        self.k = 0
        self._last: StepRecord | None = None

    @property
    def last(self) -> StepRecord | None:
        """The record of the latest step (``None`` before the first)."""
        return self._last

    def reset(self, x0) -> None:
        """Check ``x0`` and restart the sample counter.

        Parameters
        ----------
        x0 : (nx,) array_like
            The initial state.
        """
        as_vector(x0, "x0", self.nx)
        self.k = 0
        self._last = None

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """``u = K x``; ``delta``/``rho``/``t`` are not used.

        Parameters
        ----------
        x : (nx,) array_like
            The measured state.
        delta, rho, t : optional
            Accepted for the :class:`Controller` contract; not used.

        Returns
        -------
        (nu,) ndarray
            ``K x``.

        Raises
        ------
        DimensionError
            ``x`` of the wrong length or not finite, or ``K x`` overflows.
        """
        t0 = time.perf_counter()
        x = as_vector(x, "x", self.nx)
        with np.errstate(over="ignore", invalid="ignore"):
            u = self.K @ x
        if not np.all(np.isfinite(u)):
            raise DimensionError(f"x = {x.tolist()} is too large: u = K x overflows")
        self._last = StepRecord(self.k, u, "feedback", True, time.perf_counter() - t0,
                                self.gamma)
        self.k += 1
        return u

    def __repr__(self) -> str:
        return f"StateFeedback(nu={self.nu}, nx={self.nx}, gamma={self.gamma:.6g})"


class Tracking:
    """A regulator run on the tracking error: ``u_k = law.step(x_k − x_ref(t_k), …)``.

    The laws of the toolbox regulate to the origin; a reference is tracked by feeding them the
    error to the reference state (as the vehicle case does with the heading reference).

    Parameters
    ----------
    law : Controller
        The regulator.
    reference : callable
        ``reference(t) -> x_ref`` (an ``(nx,)`` array).

    Raises
    ------
    ArgumentError
        ``reference`` is not callable.

    Examples
    --------
    >>> tr = Tracking(StateFeedback([[-0.5]]), lambda t: np.array([1.0]))
    >>> tr.reset([0.0])
    >>> tr.step([0.0], t=0.0)        # -0.5 · (0 - 1)
    array([0.5])
    """

    def __init__(self, law: Controller, reference: Callable[[float], np.ndarray]):
        if not callable(reference):
            raise ArgumentError(f"reference must be callable, got {type(reference).__name__}")
        self.law = law
        self.reference = reference

    @property
    def last(self) -> StepRecord | None:
        """The record of the wrapped law's latest step."""
        return self.law.last

    def reset(self, x0) -> Any:
        """Reset the law at the error of ``x0`` to the reference at ``t = 0``.

        Parameters
        ----------
        x0 : (nx,) array_like
            The initial state.

        Returns
        -------
        Any
            What ``law.reset`` returns.
        """
        x0 = as_vector(x0, "x0")
        return self.law.reset(x0 - as_vector(self.reference(0.0), "reference(0)", len(x0)))

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """``law.step(x − reference(t), …)``; ``t`` is required.

        Parameters
        ----------
        x : (nx,) array_like
            The measured state.
        delta, rho : array_like, optional
            Passed to the law.
        t : float
            The time of the sample (required).

        Returns
        -------
        (nu,) ndarray
            The law's input for the tracking error.

        Raises
        ------
        ArgumentError
            ``t`` not given.
        """
        if t is None:
            raise ArgumentError("Tracking.step needs the time t of the sample")
        x = as_vector(x, "x")
        ref = as_vector(self.reference(t), f"reference({t:g})", len(x))
        return self.law.step(x - ref, delta=delta, rho=rho, t=t)

    def __repr__(self) -> str:
        return f"Tracking({self.law!r})"


class SampledPlant:
    """A continuous plant ``ẋ = f(t, x, u, w)`` under a zero-order hold of period ``Ts``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, u, w) -> ẋ`` (``w`` is ``None`` when no disturbance is simulated).
    Ts : float
        Sample time, > 0.
    nx : int
        State dimension.
    method, rtol, atol
        Passed to :func:`scipy.integrate.solve_ivp`.
    max_step : float, optional
        Largest integrator step (default: no limit).
    events : mapping of str to callable, optional
        ``name -> g(t, x)``: the run stops (``Trajectory.status = name``) at the first sample
        interval in which ``g`` crosses zero downwards (e.g. a speed leaving the range in
        which the model holds); the partial interval is dropped, the trajectory ends at the
        last full sample. Used by :func:`simulate` only.

    Raises
    ------
    ArgumentError
        ``rhs`` or an event not callable, ``Ts``/``max_step`` not positive, an unknown
        ``method``, ``rtol``/``atol`` not positive.

    Examples
    --------
    >>> import numpy as np
    >>> plant = SampledPlant(lambda t, x, u, w: -x + u, 0.1, 1)
    >>> x1 = plant(np.array([1.0]), np.array([0.0]), 0)
    >>> bool(abs(x1[0] - np.exp(-0.1)) < 1e-7)
    True
    """

    METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

    def __init__(self, rhs: Callable, Ts: float, nx: int, method: str = "RK45",
                 rtol: float = 1e-8, atol: float = 1e-10, max_step: float = math.inf,
                 events: Mapping[str, Callable] | None = None):
        from ._validation import option

        if not callable(rhs):
            raise ArgumentError(f"rhs must be callable, got {type(rhs).__name__}")
        self.rhs = rhs
        self.Ts = positive_float(Ts, "Ts")
        self.nx = count(nx, "nx", 1)
        self.method = option(method, "method", self.METHODS)
        self.rtol, self.atol = positive_float(rtol, "rtol"), positive_float(atol, "atol")
        self.max_step = positive_float(max_step, "max_step", allow_inf=True)
        events = {} if events is None else events
        if not isinstance(events, Mapping):
            raise ArgumentError(f"events must be a mapping name -> g(t, x), got "
                                f"{type(events).__name__}")
        for name, g in events.items():
            if not (isinstance(name, str) and callable(g)):
                raise ArgumentError(f"events[{name!r}] must be a callable g(t, x) named by a "
                                    "string")
        self.events = dict(events)

    def derivative(self, t: float, x, u, w=None) -> np.ndarray:
        """``rhs(t, x, u, w)`` checked: a finite real vector of length ``nx``.

        A NaN derivative would make the integrator shrink its step forever (``solve_ivp``
        never returns), and a wrong length fails deep inside it; both are refused here.

        Parameters
        ----------
        t : float
            Time.
        x : (nx,) array
            State.
        u : array
            The held input.
        w : array, optional
            The disturbance (``None`` when none is simulated).

        Returns
        -------
        (nx,) ndarray
            ``ẋ``.

        Raises
        ------
        DimensionError
            ``rhs`` returned something that is not a real vector of length ``nx``, or a
            non-finite one.
        """
        out = self.rhs(t, x, u, w)
        try:
            dx = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise DimensionError(f"rhs(t, x, u, w) must return a real vector of length "
                                 f"{self.nx}, got {out!r}"[:200]) from None
        if dx.size != self.nx:
            raise DimensionError(f"rhs(t, x, u, w) returned {dx.size} values at t = {t:g}, "
                                 f"expected nx = {self.nx}")
        dx = dx.reshape(self.nx)
        if not np.all(np.isfinite(dx)):
            raise DimensionError(f"rhs(t, x, u, w) returned a non-finite derivative at "
                                 f"t = {t:g} (x = {np.asarray(x).tolist()})"[:300])
        return dx

    def __call__(self, x, u, k: int, w=None) -> np.ndarray:
        from scipy.integrate import solve_ivp

        t0 = k * self.Ts
        sol = solve_ivp(lambda t, y: self.derivative(t, y, u, w), (t0, t0 + self.Ts), x,
                        method=self.method, rtol=self.rtol, atol=self.atol,
                        max_step=self.max_step)
        if not sol.success:
            raise ArgumentError(f"the plant's rhs could not be integrated over sample {k}: "
                                f"{sol.message}")
        return sol.y[:, -1]

    def _interval(self, f, t0: float, t1: float, y0: np.ndarray, nx: int, h: float | None):
        """Integrate ``ẏ = f(t, y)`` over ``[t0, t1]`` with the plant's events on ``y[:nx]``.

        Returns ``(y1, status, h_last)``: ``status`` is ``"ok"``, an event name or
        ``"failed"`` (the integrator gave up); ``h_last`` the last step (the next interval
        starts with it instead of a fresh step-size selection).
        """
        from scipy.integrate import solve_ivp

        names = list(self.events)
        evs = []
        for name in names:
            g = self.events[name]

            def ev(t, y, g=g):
                return float(g(t, y[:nx]))

            ev.terminal, ev.direction = True, -1
            evs.append(ev)
        first = None if h is None else min(h, t1 - t0)
        sol = solve_ivp(f, (t0, t1), y0, method=self.method, rtol=self.rtol, atol=self.atol,
                        max_step=self.max_step, events=evs or None, first_step=first)
        if sol.status == 1:
            hit = [i for i, te in enumerate(sol.t_events) if len(te)]
            return sol.y[:, -1], names[hit[0]], None
        if sol.status != 0:
            return sol.y[:, -1], "failed", None
        h_last = float(sol.t[-1] - sol.t[-2]) if len(sol.t) > 1 else None
        return sol.y[:, -1], "ok", h_last

    def __repr__(self) -> str:
        return f"SampledPlant(nx={self.nx}, Ts={self.Ts:g}, method={self.method!r})"


@dataclass
class Trajectory:
    """A closed-loop run of :func:`simulate` (rows are samples).

    Attributes
    ----------
    x : (n+1, nx) array
        States ``x_0 … x_n``.
    u : (n, nu) array
        Inputs.
    z : (n, nz) array or None
        Performance output of a polytopic plant with ``C`` (``z = C x + D1 w + D2 u``).
    w : (n, nw) array or None
    delta : (n, L) array or None
        The vertex weights applied to the plant (and given to the controller).
    rho : (n, n_rho) array or None
        The scheduling parameter applied.
    t : (n+1,) array
        Sample times (``k·Ts``; ``Ts = 1`` for a plant without a sample time; the given
        ``times`` of :func:`simulate`).
    records : list of StepRecord
        The controller's record of every step.
    xc : (n+1, nxc) array or None
        The internal state of a :class:`ContinuousController` at the samples
        (``continuous=True`` only).
    status : str
        ``"ok"``, or why the run ended early: the name of a :class:`SampledPlant` event, or
        (``continuous=True``) ``"failed"`` when the integrator gave up; then ``n`` is the
        number of full samples.

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[0.5]], B2=[[1.0]], dt=0.1)
    >>> tr = simulate(StateFeedback([[-0.25]]), sys, [1.0], 3)
    >>> tr.x[:, 0]
    array([1.    , 0.25  , 0.0625, 0.0156])
    >>> tr.n, bool(tr.certified.all()), tr.max_violation(X=[1.0])
    (3, True, 0.0)
    """

    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    records: list[StepRecord]
    z: np.ndarray | None = None
    w: np.ndarray | None = None
    delta: np.ndarray | None = None
    rho: np.ndarray | None = None
    xc: np.ndarray | None = None
    status: str = "ok"

    @property
    def n(self) -> int:
        """Number of steps."""
        return len(self.u)

    @property
    def solve_times(self) -> np.ndarray:
        """On-line time of every step, s."""
        return np.array([r.solve_time for r in self.records])

    @property
    def certified(self) -> np.ndarray:
        """Per step: the input came from a proven certificate."""
        return np.array([r.certified for r in self.records], dtype=bool)

    @property
    def gamma(self) -> np.ndarray:
        """Per step: the certified bound in force (NaN where the law has none)."""
        return np.array([r.gamma for r in self.records], dtype=float)

    @property
    def n_fallbacks(self) -> int:
        """Number of fallbacks taken over the run."""
        return sum(len(r.fallbacks) for r in self.records)

    def max_violation(self, X=None, U=None) -> float:
        """Largest violation of ``x ∈ X`` (all samples) and ``u ∈ U`` (0 or less: none).

        Parameters
        ----------
        X : Polytope, (H, h) or bounds, optional
            State constraints.
        U : Polytope, (H, h) or bounds, optional
            Input constraints.

        Returns
        -------
        float
            The largest ``h_jᵀx − h_j0`` over the samples (``-inf`` with neither set).
        """
        from ._validation import as_hrep

        v = -np.inf
        if X is not None:
            H, h = as_hrep(X, self.x.shape[1], "X")
            v = max(v, float(np.max(self.x @ H.T - h)))
        if U is not None and self.n:
            H, h = as_hrep(U, self.u.shape[1], "U")
            v = max(v, float(np.max(self.u @ H.T - h)))
        return v

    def to_frame(self):
        """A pandas DataFrame, one row per step (``x_i``, ``u_i``, mode, certified, time).

        Returns
        -------
        pandas.DataFrame
            Columns ``t, x0…, u0…, mode, certified, gamma, solve_time`` (needs pandas).
        """
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t[:-1]}
        for i in range(self.x.shape[1]):
            cols[f"x{i}"] = self.x[:-1, i]
        for i in range(self.u.shape[1]):
            cols[f"u{i}"] = self.u[:, i]
        cols["mode"] = [r.mode for r in self.records]
        cols["certified"] = self.certified
        cols["gamma"] = self.gamma
        cols["solve_time"] = self.solve_times
        return pd.DataFrame(cols)

    def plot(self, ax=None, states: Sequence[int] | None = None):
        """States and inputs against time (two axes).

        Parameters
        ----------
        ax : array of two matplotlib Axes, optional
            Where to draw (a new figure when omitted).
        states : sequence of int, optional
            The state indices drawn (all by default).

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn on.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
        else:
            fig = np.atleast_1d(ax)[0].figure
        ax = np.atleast_1d(ax)
        idx = range(self.x.shape[1]) if states is None else states
        for i in idx:
            ax[0].plot(self.t, self.x[:, i], label=f"x{i + 1}")
        ax[0].set_ylabel("x")
        ax[0].legend(loc="best")
        if len(ax) > 1:
            for i in range(self.u.shape[1]):
                ax[1].step(self.t[:-1], self.u[:, i], where="post", label=f"u{i + 1}")
            ax[1].set_ylabel("u")
            ax[1].set_xlabel("t")
        return fig

    def __repr__(self) -> str:
        st = self.solve_times
        med = f"{np.median(st) * 1e3:.3g} ms" if len(st) else "—"
        return (f"Trajectory(n={self.n}, nx={self.x.shape[1]}, nu={self.u.shape[1]}, "
                f"certified={int(self.certified.sum())}/{self.n}, "
                f"fallbacks={self.n_fallbacks}, median step={med})")


# ------------------------------------------------------------------------------- signals
def _signal(spec, name: str, n: int, dim: int, rng: np.random.Generator, kind: str):
    """Resolve a signal specification into a per-sample function ``k, x -> value``."""
    if spec is None:
        return None
    if callable(spec) and not isinstance(spec, np.ndarray):
        return lambda k, x: spec(k, x)
    if isinstance(spec, str):
        if kind != "delta" or spec not in ("random-vertex", "random"):
            raise ArgumentError(f"{name} = {spec!r}: the only named signals are "
                                "'random-vertex' and 'random' (for delta)")
        if spec == "random-vertex":
            seq = np.eye(dim)[rng.integers(0, dim, n)]
        else:
            seq = rng.dirichlet(np.ones(dim), size=n)
        return lambda k, x: seq[k]
    arr = np.asarray(spec) if not isinstance(spec, np.ndarray) else spec
    if kind == "w" and arr.ndim <= 1 and arr.size in (1, dim):
        # symmetric bounds |w_i| ≤ b_i: a uniform random disturbance in that box
        b = as_vector(np.broadcast_to(np.asarray(spec, dtype=float), (dim,)), name, dim)
        if np.any(b < 0):
            raise ArgumentError(f"{name} bounds must be >= 0, got {b.tolist()}")
        seq = rng.uniform(-1.0, 1.0, (n, dim)) * b
        return lambda k, x: seq[k]
    seq = as_matrix(np.reshape(arr, (len(arr), -1)) if np.ndim(arr) >= 1 else arr, name,
                    (None, dim))
    if len(seq) < n:
        raise DimensionError(f"{name} has {len(seq)} rows, the run needs n = {n}")
    return lambda k, x: seq[k]


def _sample_value(value, name: str, vector: bool = True) -> np.ndarray:
    """A signal's value at one sample as a finite real array — a vector unless ``vector`` is
    false (ρ keeps its shape) — or ``DimensionError`` naming it: a callable ``w`` returning a
    string or NaN must not reach the plant."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DimensionError(f"{name} must be a real vector, got {value!r}"[:200]) from None
    if vector:
        a = np.atleast_1d(a)
    if (vector and a.ndim != 1) or not np.all(np.isfinite(a)):
        raise DimensionError(f"{name} must be a finite real vector, got {a.tolist()}"[:200])
    return a


def _plant_dims(plant):
    if isinstance(plant, PiecewisePolytopicSystem):
        return plant.nx, plant.partition.n_rho
    if isinstance(plant, PolytopicSystem):
        return plant.nx, None
    if isinstance(plant, SampledPlant):
        return plant.nx, None
    if callable(plant):
        return None, None
    raise ArgumentError(f"plant must be a PolytopicSystem, PiecewisePolytopicSystem, "
                        f"SampledPlant or a callable plant(x, u, k), got {type(plant).__name__}")


def simulate(controller: Controller, plant, x0, n: int | None = None, *, delta=None, rho=None,
             w=None, rng: np.random.Generator | int | None = None, Ts: float | None = None,
             t0: float = 0.0, continuous: bool = False, times=None) -> Trajectory:
    """Close the loop ``u_k = controller.step(x_k, …)``, ``x_{k+1} = plant(x_k, u_k, …)``.

    Parameters
    ----------
    controller : Controller
        Any on-line law of the toolbox (:class:`StateFeedback` wraps a fixed gain).
    plant : PolytopicSystem, PiecewisePolytopicSystem, SampledPlant or callable
        A polytopic plant steps ``x⁺ = A(δ)x + B1(δ)w + B2(δ)u`` with ``z`` recorded when it
        has ``C``; a piecewise plant steps the model of the cell of ρ(k) (its corner
        interpolation (3.22)); a :class:`SampledPlant` integrates its right-hand side over one
        sample; a callable is ``plant(x, u, k) -> x⁺`` (or ``plant(x, u, k, w)`` when ``w``
        is given).
    x0 : (nx,) array
    n : int
        Number of steps (may be omitted when ``times`` is given: ``len(times) − 1``).
    delta : None, "random-vertex", "random", (n, L) array or callable ``(k, x) -> δ``
        Vertex weights δ(k) (polytopic plants need one; default "random-vertex" there).
    rho : None, (n, n_rho) array or callable ``(k, x) -> ρ``
        Scheduling parameter ρ(k) (required by a piecewise plant).
    w : None, bounds, (n, nw) array or callable ``(k, x) -> w``
        Disturbance; symmetric bounds (a scalar or an (nw,) vector) draw a uniform random
        ``w`` in that box. With ``continuous=True`` a callable is ``w(t, x, xc)``, evaluated
        along the integration (a feedback uncertainty ∆ from the plant state and the law's
        internal state, Figure 2.4); arrays and bounds are held over each sample.
    rng : Generator or int, optional
        Randomness of the named/box signals (default: seed 0, so runs repeat).
    Ts : float, optional
        Sample time for ``t`` (default: the plant's ``dt``/``Ts``, else 1); a plant with its
        own sample time refuses another one.
    t0 : float
        Time of the first sample.
    continuous : bool, optional
        Run a :class:`ContinuousController` on a :class:`SampledPlant` without hold: over
        every sample interval ``[t_k, t_k+1]`` the plant's ``rhs(t, x, κ(t, x, xc), w)`` and
        the law's ``ẋc`` are integrated jointly; ``step`` samples the law at ``t_k`` and
        records its check; the trajectory carries ``xc``.
    times : (n+1,) array, optional
        Increasing sample instants ``t_0 < … < t_n`` (a :class:`SampledPlant` only); they
        replace ``k·Ts`` (non-uniform output grids of a continuous run).

    Returns
    -------
    Trajectory
        States, inputs, signals and the controller's records.

    Raises
    ------
    ArgumentError
        A plant or signal of the wrong kind; ``n`` negative; ``continuous``/``times`` with a
        plant that is not a :class:`SampledPlant` or (``continuous``) a controller without
        ``flow``/``internal``/``advance``; ``times`` not increasing or not of length
        ``n + 1``; ``Ts`` other than the plant's own sample time.
    DimensionError
        Signals of the wrong shape; δ outside the simplex.
    LpvError
        Whatever the controller raises (e.g. :class:`NotInSetError` when x leaves its
        region of applicability); nothing is returned for a failed run.

    Examples
    --------
    >>> import numpy as np, lpvctrl as lc
    >>> sys = lc.PolytopicSystem(A=[np.array([[1.0, 0.1], [0.0, 1.0]])],
    ...                          B2=[np.array([[0.0], [0.1]])], dt=0.1)
    >>> tr = lc.simulate(lc.StateFeedback(np.array([[-5.0, -6.0]])), sys, [1.0, 0.0], 50)
    >>> bool(np.linalg.norm(tr.x[-1]) < 0.1)
    True
    """
    from ._validation import flag

    continuous = flag(continuous, "continuous")
    if (continuous or times is not None) and not isinstance(plant, SampledPlant):
        raise ArgumentError("continuous=True and times need a SampledPlant (a right-hand side "
                            f"to integrate), got {type(plant).__name__}")
    if continuous:
        missing = [a for a in ("flow", "internal", "advance") if not hasattr(controller, a)]
        if missing:
            raise ArgumentError(f"continuous=True needs a ContinuousController; "
                                f"{type(controller).__name__} has no {', '.join(missing)}")
    if times is not None:
        times = as_vector(times, "times")
        if n is None:
            n = len(times) - 1
        if len(times) != count(n, "n") + 1:
            raise DimensionError(f"times has {len(times)} entries, the run needs n + 1 = "
                                 f"{count(n, 'n') + 1}")
        if len(times) > 1 and not np.all(np.diff(times) > 0):
            raise DimensionError("times must be strictly increasing")
    elif n is None:
        raise ArgumentError("n (the number of steps) is required without times")
    n = count(n, "n")
    nx, n_rho = _plant_dims(plant)
    x = as_vector(x0, "x0", nx)
    nx = len(x)
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(0 if rng is None else count(rng, "rng"))
    L = plant.n_vertices if isinstance(plant, PolytopicSystem) else None
    if L is not None and delta is None:
        delta = "random-vertex" if L > 1 else np.ones((n, 1))
    d_of = _signal(delta, "delta", n, L or 1, rng, "delta") if L is not None or \
        delta is not None else None
    if isinstance(plant, PiecewisePolytopicSystem) and rho is None:
        raise ArgumentError("a piecewise-polytopic plant needs rho (array or callable)")
    r_of = _signal(rho, "rho", n, n_rho or 1, rng, "rho")
    nw = plant.nw if isinstance(plant, PolytopicSystem) else None
    if w is not None and nw == 0:
        raise ArgumentError("w given but the plant has no disturbance input (B1 is None)")
    w_flow = None
    if continuous and callable(w) and not isinstance(w, np.ndarray):
        w_flow, w = w, None  # evaluated along the integration as w(t, x, xc)
    w_of = _signal(w, "w", n, nw or (np.size(w) if np.ndim(w) <= 1 and not callable(w)
                                      else np.shape(w)[-1] if not callable(w) else 1),
                   rng, "w") if w is not None else None
    own = getattr(plant, "dt", None) or getattr(plant, "Ts", None)
    if Ts is None:
        Ts = own or 1.0
    Ts = positive_float(Ts, "Ts")
    if own is not None and not np.isclose(Ts, float(own), rtol=1e-12, atol=0.0):
        # the plant steps by its own sample time: another Ts would only mislabel t
        raise ArgumentError(f"Ts = {Ts:g} contradicts the plant's sample time {float(own):g}:"
                            " leave Ts out (it is taken from the plant)")
    t0 = float(as_vector([t0], "t0", 1)[0])
    tk = t0 + Ts * np.arange(n + 1) if times is None else times
    controller.reset(x)
    xcs = [as_vector(controller.internal, "the controller's internal state")] if continuous \
        else None
    status, h_prev = "ok", None
    xs, us, zs, ws, ds, rs, recs = [x], [], [], [], [], [], []
    for k in range(n):
        d_k = None if d_of is None else np.asarray(d_of(k, x), dtype=float)
        if d_k is not None and L is not None:
            d_k = check_simplex(d_k, L, f"delta[{k}]")
        r_k = None if r_of is None else _sample_value(r_of(k, x), f"rho at sample {k}",
                                                      vector=False)
        w_k = None if w_of is None else _sample_value(w_of(k, x), f"w at sample {k}")
        u = np.atleast_1d(controller.step(x, delta=d_k, rho=r_k, t=float(tk[k])))
        rec = controller.last
        if isinstance(plant, PolytopicSystem):
            v = plant.evaluate(d_k)
            x_next = v.A @ x + v.B2 @ u
            if w_k is not None:
                x_next = x_next + v.B1 @ w_k
            if v.C is not None:
                z = v.C @ x
                if v.D2 is not None:
                    z = z + v.D2 @ u
                if v.D1 is not None and w_k is not None:
                    z = z + v.D1 @ w_k
                zs.append(z)
        elif isinstance(plant, PiecewisePolytopicSystem):
            A, B = plant.evaluate(r_k)
            x_next = A @ x + B @ u
        elif isinstance(plant, SampledPlant) and not continuous and times is None \
                and not plant.events:
            x_next = plant(x, u, k, w_k)  # the plain zero-order hold of sample k
        elif isinstance(plant, SampledPlant):
            x_next, st, h_prev, xc_next = _sampled_interval(
                plant, controller, continuous, float(tk[k]), float(tk[k + 1]), x, u, w_k,
                w_flow, xcs[-1] if continuous else None, h_prev)
            if st != "ok":  # an event or a failed integration: the run ends at sample k
                status = st
                break
            if continuous:
                controller.advance(float(tk[k + 1]), xc_next)
                xcs.append(xc_next)
        else:
            x_next = plant(x, u, k) if w_k is None else plant(x, u, k, w_k)
        x = as_vector(x_next, f"the plant's state at sample {k + 1}", nx)
        recs.append(rec)
        xs.append(x)
        us.append(u)
        ws.append(w_k)
        ds.append(d_k)
        rs.append(r_k)
    stack = lambda seq: None if not seq or seq[0] is None else np.array(seq)  # noqa: E731
    n_done = len(us)
    nu = us[0].shape[0] if us else 0
    zs = zs[:n_done]  # z of an interrupted last step is dropped with it
    return Trajectory(np.array(xs), np.array(us).reshape(n_done, nu),
                      np.asarray(tk[:n_done + 1], dtype=float), recs, z=stack(zs),
                      w=stack(ws), delta=stack(ds), rho=stack(rs),
                      xc=None if xcs is None else np.array(xcs), status=status)


def _sampled_interval(plant: SampledPlant, controller, continuous: bool, ta: float, tb: float,
                      x: np.ndarray, u: np.ndarray, w_k, w_flow, xc, h_prev):
    """One sample interval of a :class:`SampledPlant`: ZOH of ``u``, or (``continuous``) the
    plant and the law's ``flow`` integrated jointly. Returns ``(x, status, h, xc)``."""
    nx = len(x)
    if not continuous:
        def f(t, y):
            return plant.derivative(t, y, u, w_k)

        y1, st, h = plant._interval(f, ta, tb, x, nx, h_prev)
        if st == "failed":  # as the plain hold: a sampled run does not end silently
            raise ArgumentError(f"the plant's rhs could not be integrated over [{ta:g}, "
                                f"{tb:g}]")
        return y1, st, h, None

    def f(t, y):
        xs, xcs = y[:nx], y[nx:]
        uu, dxc = controller.flow(t, xs, xcs)
        ww = w_k if w_flow is None else w_flow(t, xs, xcs)
        return np.concatenate([plant.derivative(t, xs, uu, ww),
                               np.asarray(dxc, dtype=float).ravel()])

    y1, st, h = plant._interval(f, ta, tb, np.concatenate([x, xc]), nx, h_prev)
    return y1[:nx], st, h, as_vector(y1[nx:], f"the controller's internal state at t = {tb:g}")
