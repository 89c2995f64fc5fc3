"""Multirate gain update with computation delay (3.17)–(3.19), smooth transition (3.20), faults.

Timing (thesis 3.3, index convention in docs/mpc.md). Updates happen at the measurement instants
``k = n·M`` (n = 0, 1, …). The gain computed from ``x_k`` becomes available ``ℓ`` samples later.
With ``t = i − k`` the position inside the period ``i = k … k+M−1``:

* ``t < ℓ``: the previous gain ``F̄ = F(k−M)`` runs (it is running while the solver works);
* without interpolation (3.17)/(3.18): ``F(k)`` runs from ``t = ℓ`` on;
* with interpolation (3.20): ``F(k−M)`` still runs at ``t = ℓ``; for ``t > ℓ`` the gain is
  ``F(k−M) + (t−ℓ)/(M−ℓ) (F(k) − F(k−M))``, reaching ``F(k)`` at the next update instant.

``M = 1, ℓ = 0`` is the original every-step policy (3.10). When ``ℓ > 0`` or ``M > 1`` the update
solves (3.19): the LMIs (3.10d), input and output constraints are imposed for the new ``Y`` *and*
for ``F̄`` (``F̄Q`` terms, see :class:`~lpvctrl.mpc.kothare.RobustMPC` with ``multirate=True``),
so ``E = {z | zᵀQ⁻¹z ≤ 1}`` is invariant, and the constraints hold on it, under ``F̄``, ``F(k)``
and every convex combination of them (Theorem 3.4). ``F̄`` is the gain actually running at the
measurement instant — after a fault, the last certified one — not ``F(k−M)`` by index.

**Start (our assumption, the thesis is silent).** Before the loop, (3.10) is solved at ``x0``;
that gain runs until the first computed gain takes over (``0 ≤ i < ℓ``) and serves as ``F̄`` of
the first update at ``k = 0``.

**Faults.** A solve that is infeasible, fails its certificate, raises, or exceeds ``deadline``
(wall seconds) leaves the running gain in place: no switch, no interpolation, the event is
recorded. This is safe: the running gain was certified on an ellipsoid that still contains the
state (Theorems 3.3/3.4).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_vector, count, flag, positive_float, real_number
from ..errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    LpvError,
    NotInitializedError,
    SolverError,
)
from ..sim import StepRecord
from . import kothare
from .kothare import MPCSolution, RobustMPC
from .problem import PROBLEM_KEYWORDS, SOLVER_KEYWORDS, KothareProblem, SolverOptions

#: The keywords MultirateMPC passes on to its problem and solver options.
_MPC_KEYWORDS = ("u_max", "y_max", "C_y", *PROBLEM_KEYWORDS, *SOLVER_KEYWORDS)


#: The faults a ``fault_injector`` may inject at an update (``None``: none).
INJECTED_FAULTS = ("infeasible", "exception", "inaccurate", "deadline")


@dataclass
class GainEvent:
    """One gain computation: accepted (``kind="update"``) or rejected (``kind="fault"``)."""

    k: int
    kind: str
    reason: str = ""
    solve_time: float = 0.0
    wall_time: float = 0.0
    gamma: float | None = None
    #: the class of the error behind a fault (``"InfeasibleError"``, …; ``"deadline"`` for a
    #: late solution), so callers never parse ``reason``
    error: str | None = None


#: Reason of the k = 0 update event, which reuses the (3.10) solution at x0.
REUSED = "initial solution reused (optimal for the update at x0)"


class FaultInjected(LpvError, RuntimeError):
    """Raised by a fault injector to simulate a crashing solver (tests, campaigns)."""


class MultirateMPC:
    """On-line controller with the gain-update policies (3.10), (3.18) and (3.20).

    Parameters
    ----------
    sys, Q1, R, **mpc_kw
        As for :class:`~lpvctrl.mpc.kothare.RobustMPC`.
    M : int
        Update period (samples between two measurement instants), ``M ≥ max(ℓ, 1)``.
    ell : int
        Computation delay ℓ in samples (``0 ≤ ℓ ≤ M``).
    interpolate : bool
        Linear gain interpolation (3.20) (needs ``M > ℓ``).
    previous_gain_lmis : bool
        Impose the LMIs also with F̄ (3.19). Default: True whenever ``M > 1`` or ``ℓ > 0``.
    deadline : float, optional
        Wall-clock budget of one gain computation, seconds; a slower solve is a fault.
    fault_injector : callable, optional
        ``fault_injector(k) -> None | "infeasible" | "exception" | "inaccurate" | "deadline"``;
        simulates a failing solve at update instant ``k`` (the solve is still run for
        "deadline" and "inaccurate", and its result discarded).

    Raises
    ------
    ArgumentError
        ``M``/``ell`` not integers (booleans and 2.5 are refused) or out of range, a
        non-boolean ``interpolate``/``previous_gain_lmis``, a deadline that is not a positive
        number, a ``fault_injector`` that is not callable (and, at the update where it
        happens, one that returns anything else than ``None`` or a fault above); a
        ``backend``, ``solvers`` or
        ``solver_opts`` of the wrong kind, ``multirate`` (set here) or an unknown keyword
        among ``mpc_kw``.
    DimensionError
        From the :class:`~lpvctrl.mpc.problem.KothareProblem` built of ``sys, Q1, R,
        **mpc_kw`` (validated once, shared by the (3.10) and (3.19) controllers).
    NotInitializedError
        :meth:`step` or :meth:`gain` before :meth:`reset`.

    Examples
    --------
    >>> import numpy as np
    >>> import lpvctrl as lc
    >>> from lpvctrl.mpc import MultirateMPC
    >>> sys = lc.PolytopicSystem(A=[np.array([[1.1, 0.3], [0.0, 0.9]])],
    ...                          B2=[np.array([[0.0], [1.0]])], dt=1.0)
    >>> ctl = MultirateMPC(sys, np.eye(2), np.array([[0.1]]), M=3, ell=1, u_max=1.0)
    >>> ctl.update_mpc.problem.equation, ctl.base.problem.equation
    ('3.19', '3.10')
    """

    def __init__(self, sys, Q1, R, *, M: int = 1, ell: int = 0, interpolate: bool = False,
                 previous_gain_lmis: bool | None = None, deadline: float | None = None,
                 fault_injector: Callable[[int], str | None] | None = None, **mpc_kw):
        M = count(M, "M", 1)
        ell = count(ell, "ell")
        if not ell <= M:
            raise ArgumentError(f"ell must satisfy 0 ≤ ell ≤ M = {M}, got {ell}")
        interpolate = flag(interpolate, "interpolate")
        if interpolate and M - ell < 1:
            raise ArgumentError("interpolation (3.20) needs M > ell")
        if deadline is not None:
            deadline = positive_float(deadline, "deadline (seconds)", allow_inf=True)
        if fault_injector is not None and not callable(fault_injector):
            raise ArgumentError(f"fault_injector must be callable, got "
                                f"{type(fault_injector).__name__}")
        if previous_gain_lmis is not None:
            previous_gain_lmis = flag(previous_gain_lmis, "previous_gain_lmis")
        if "multirate" in mpc_kw:
            raise ArgumentError("multirate is set by MultirateMPC itself (through M, ell and "
                                "previous_gain_lmis); do not pass it")
        unknown = sorted(set(mpc_kw) - set(_MPC_KEYWORDS))
        if unknown:
            raise ArgumentError(f"MultirateMPC got the unknown keyword {unknown[0]!r} (the "
                                f"RobustMPC keywords are {', '.join(_MPC_KEYWORDS)})")
        # the solver arguments are checked here, before the two RobustMPC problems are built
        options = SolverOptions(**{k: mpc_kw.pop(k) for k in SOLVER_KEYWORDS if k in mpc_kw})
        self.M, self.ell, self.interpolate = M, ell, interpolate
        self.deadline = deadline
        self.fault_injector = fault_injector
        # the problem is validated once; (3.19) is the same problem with the F̄ family added
        problem = KothareProblem(sys, Q1, R, **mpc_kw)
        self.base = RobustMPC(problem, options=options)  # (3.10): start, every-step policy
        if previous_gain_lmis is None:
            previous_gain_lmis = M > 1 or ell > 0
        self.previous_gain_lmis = bool(previous_gain_lmis)
        self.update_mpc = (RobustMPC(problem.replace(multirate=True), options=options)
                           if self.previous_gain_lmis else self.base)
        if self.update_mpc is not self.base and M >= kothare.IPM_WARM_KEEP_MIN_M:
            # an update warm-started from M samples before: the previous update's kept
            # iterate, not its solution (docs/lmi.md)
            self.update_mpc.warm_keep = kothare.IPM_WARM_KEEP_MULTIRATE
        self.nx, self.nu = self.base.nx, self.base.nu
        self._reset_state()

    def _reset_state(self):
        self.k = 0
        self.F_old = None      # F(k−M): fully in force at the current update instant
        self.F_new = None      # F(k): target of the current period
        self.k_update = None   # the current period's measurement instant
        self._pending: tuple[int, MPCSolution | None] | None = None
        self.events: list[GainEvent] = []
        self.solutions: list[tuple[int, MPCSolution]] = []  # (k available, solution)
        self.initial: MPCSolution | None = None
        self.last: StepRecord | None = None

    # ------------------------------------------------------------------------------
    def reset(self, x0) -> MPCSolution:
        """Solve (3.10) at ``x0`` (raises InfeasibleError when no safe gain exists).

        Raises
        ------
        DimensionError
            ``x0`` of the wrong length, not real or not finite.
        ArgumentError
            ``x0`` too large for (3.10) (:data:`lpvctrl.mpc.kothare.STATE_SCALE_MAX`).
        InfeasibleError, SolverError
            From (3.10) at ``x0`` (the message names ``x0``).
        """
        x0 = as_vector(x0, "x0", self.nx)
        self._reset_state()
        # a new run repeats a fresh controller's iterates: neither SDP warm-starts from the
        # previous run (before, a second run's gains differed from a fresh controller's)
        self.base._forget_warm_point()
        self.update_mpc._forget_warm_point()
        try:
            sol = self.base.solve(x0)
        except ArgumentError as exc:
            raise ArgumentError(f"reset: x0 = {x0.tolist()}: {exc}") from exc
        except InfeasibleError as exc:
            raise InfeasibleError(f"reset: no safe initial gain at x0 = {x0.tolist()}: {exc}",
                                  status=exc.status, margin=exc.margin) from exc
        except SolverError as exc:
            raise SolverError(f"reset: (3.10) at x0 = {x0.tolist()}: {exc}", status=exc.status,
                              attempts=exc.attempts) from exc
        self.initial = sol
        self.F_old = self.F_new = sol.F
        self.solutions.append((0, sol))
        if self.update_mpc is not self.base:
            # the first (3.19) update has F̄ = this gain: it starts from this point, lifted
            self.update_mpc._start_from_gain_family(self.base)
        return sol

    @property
    def running_gain(self) -> np.ndarray:
        return self.F_old

    def _compute(self, k: int, x: np.ndarray, F_bar: np.ndarray) -> MPCSolution | None:
        if (k == 0 and self.initial is not None and F_bar is self.initial.F
                and np.array_equal(x, self.initial.x)):
            # the first update sees x0 and F̄ = the (3.10) gain at x0: that solution is feasible
            # for (3.19) (its F̄ family is its own LMIs), and (3.19) only adds constraints to
            # (3.10), so it is the optimum — reused, nothing is computed
            self.events.append(GainEvent(k, "update", REUSED, 0.0, 0.0, self.initial.gamma))
            return dataclasses.replace(self.initial, F_prev=F_bar)
        t0 = time.perf_counter()
        reason = error = None
        sol = None
        injected = self.fault_injector(k) if self.fault_injector is not None else None
        if injected is not None and (not isinstance(injected, str)
                                     or injected not in INJECTED_FAULTS):
            # an unknown answer would run an ordinary update and count no fault
            raise ArgumentError(f"fault_injector({k}) returned {injected!r}: expected None or "
                                f"one of {', '.join(map(repr, INJECTED_FAULTS))}"[:300])
        try:
            if injected == "exception":
                raise FaultInjected("injected solver exception")
            if injected == "infeasible":
                raise InfeasibleError("injected infeasibility", status="infeasible")
            if self.previous_gain_lmis:
                sol = self.update_mpc.solve(x, F_prev=F_bar)
            else:
                sol = self.base.solve(x)
            if injected == "inaccurate":
                raise InfeasibleError("injected certificate failure", status="optimal_inaccurate")
        except (InfeasibleError, SolverError, FaultInjected, np.linalg.LinAlgError,
                ValueError) as exc:
            reason = f"{type(exc).__name__}: {str(exc)[:200]}"
            error = type(exc).__name__
            sol = None
        wall = time.perf_counter() - t0
        if sol is not None and (injected == "deadline"
                                or (self.deadline is not None and wall > self.deadline)):
            reason = f"deadline exceeded ({wall:.3f} s)"
            error = "deadline"
            sol = None
        st = 0.0 if sol is None else float(sol.report.solve_time)
        if sol is None:
            self.events.append(GainEvent(k, "fault", reason or "unknown", st, wall,
                                         error=error))
        else:
            self.events.append(GainEvent(k, "update", "", st, wall, sol.gamma))
        return sol

    def _adopt(self, k: int) -> None:
        if self._pending is not None and k == self._pending[0]:
            sol = self._pending[1]
            self._pending = None
            if sol is not None:
                self.F_new = sol.F
                self.solutions.append((k, sol))

    def gain(self, k: int) -> np.ndarray:
        """The gain in force at sample ``k`` (after the bookkeeping of :meth:`step`).

        ``k`` is a sample of the current period, ``k_update ≤ k < k_update + M``.
        """
        if self.k_update is None:
            raise NotInitializedError("call reset(x0) and step() before gain(k)")
        k = count(k, "k")
        if not self.k_update <= k < self.k_update + self.M:
            raise ArgumentError(f"k = {k} is not a sample of the current period "
                                f"[{self.k_update}, {self.k_update + self.M})")
        t = k - self.k_update
        if self.F_new is self.F_old or t < self.ell:
            return self.F_old
        if not self.interpolate:
            return self.F_new
        w = (t - self.ell) / (self.M - self.ell)
        return self.F_old + w * (self.F_new - self.F_old)

    def step(self, x, *, delta=None, rho=None, t=None) -> np.ndarray:
        """Control input at the current sample for the measured state ``x``; advances time.

        ``delta``, ``rho``, ``t`` are not used (the MPC is robust to δ); the step's
        :class:`lpvctrl.sim.StepRecord` is :attr:`last`.

        Raises
        ------
        NotInitializedError
            Before :meth:`reset`.
        DimensionError
            ``x`` of the wrong length, not real or not finite, or so large that ``u = F x``
            overflows (then nothing is advanced).
        """
        if self.F_old is None:
            raise NotInitializedError("call reset(x0) before step()")
        t_start = time.perf_counter()
        n_events = len(self.events)
        x = self.base.check_state(x)
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.all(np.isfinite(self.F_old @ x)) and np.all(np.isfinite(self.F_new @ x))
        if not finite:
            # checked before any bookkeeping, so a refused x leaves the controller unchanged
            raise DimensionError(f"x = {x.tolist()} is too large: u = F x overflows")
        k = self.k
        self._adopt(k)  # a result due now (with M = ℓ it is due exactly at the next update)
        if k % self.M == 0:
            # a new period: the previous target is now fully in force
            if self.F_new is not self.F_old:
                self.F_old = self.F_new
            self.k_update = k
            sol = self._compute(k, x, self.F_old)
            self._pending = (k + self.ell, sol)
            self._adopt(k)  # ℓ = 0: available at once
        F = self.gain(k)
        u = F @ x
        if not np.all(np.isfinite(u)):
            # only a gain adopted at this very sample can get here (the running and target
            # gains were checked above); the result is refused all the same
            raise DimensionError(f"x = {x.tolist()} is too large: u = F x overflows")
        ev = [e for e in self.events[n_events:] if e.k == k]
        faults = tuple(f"fault at k = {e.k}: {e.reason} (the running gain is kept)"
                       for e in ev if e.kind == "fault")
        mode = "update" if any(e.kind == "update" for e in ev) else "hold"
        in_force = self.solutions[-1][1] if self.solutions else self.initial
        self.last = StepRecord(k, u, mode, True, time.perf_counter() - t_start,
                               float(in_force.gamma), faults,
                               {"F": F, "solve_time": sum(e.solve_time for e in ev),
                                "certificate": in_force.certificate})
        self.k += 1
        return u

    @property
    def n_faults(self) -> int:
        return sum(e.kind == "fault" for e in self.events)

    def __repr__(self) -> str:
        state = "not reset" if self.F_new is None else f"k={self.k}"
        return (f"MultirateMPC(nx={self.nx}, nu={self.nu}, M={self.M}, ell={self.ell}, "
                f"interpolate={self.interpolate}, {state}, events={len(self.events)})")[:200]


@dataclass
class SimResult:
    """Closed-loop trajectory of :func:`simulate`."""

    x: np.ndarray                 # (n+1, nx)
    u: np.ndarray                 # (n, nu)
    F: np.ndarray                 # (n, nu, nx) gain in force at each sample
    events: list[GainEvent] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @property
    def computed(self) -> list[GainEvent]:
        """Update events that ran a solver (the reused k = 0 solution excluded)."""
        return [e for e in self.events if e.kind == "update" and e.reason != REUSED]

    @property
    def solve_times(self) -> np.ndarray:
        return np.array([e.solve_time for e in self.computed])

    @property
    def wall_times(self) -> np.ndarray:
        return np.array([e.wall_time for e in self.events if e.reason != REUSED])

    def __repr__(self) -> str:
        n, nx = self.u.shape[0], self.x.shape[1]
        faults = sum(e.kind == "fault" for e in self.events)
        return (f"SimResult(n={n}, nx={nx}, nu={self.u.shape[1]}, "
                f"updates={len(self.computed)}, faults={faults})")


#: Longest closed loop of :func:`simulate` (one SDP per sample at most).
MAX_SIM_STEPS = 10**6


def simulate(controller: MultirateMPC, plant_step: Callable[[np.ndarray, np.ndarray], np.ndarray],
             x0, n_steps: int, record: Callable[[np.ndarray], float] | None = None) -> SimResult:
    """Run the closed loop ``u_k = controller.step(x_k)``, ``x_{k+1} = plant_step(x_k, u_k)``.

    A view of :func:`lpvctrl.sim.simulate` (the one closed-loop driver) with the gain in force
    and the event log. The computation delay is modelled in sample time exactly as in the
    thesis: the gain computed from ``x_k`` is used only from ``k+ℓ`` (see
    :class:`MultirateMPC`). ``record(x)`` is an optional scalar signal logged at each state
    (e.g. m_PR of the NPP).

    Raises
    ------
    ArgumentError
        ``controller`` not a MultirateMPC, ``plant_step``/``record`` not callable, ``n_steps``
        not an integer in ``[0, MAX_SIM_STEPS]``.
    DimensionError
        ``x0`` (checked by ``reset``), or a ``plant_step``/``record`` value that is not a
        finite real state of the right length / a finite real number.
    """
    from ..sim import simulate as run

    if not isinstance(controller, MultirateMPC):
        raise ArgumentError(f"controller must be a MultirateMPC, got {type(controller).__name__}")
    if not callable(plant_step):
        raise ArgumentError(f"plant_step must be a callable (x, u) -> x+, got "
                            f"{type(plant_step).__name__}")
    if record is not None and not callable(record):
        raise ArgumentError(f"record must be a callable x -> float or None, got "
                            f"{type(record).__name__}")
    n_steps = count(n_steps, "n_steps", 0, MAX_SIM_STEPS)
    nx = controller.base.nx

    def plant(x, u, k):
        # the plant is the caller's code: its output is checked like any state
        return as_vector(plant_step(x, u), f"plant_step(x_{k}, u_{k})", nx)

    def recorded(x):
        r = real_number(record(x), "record(x)")
        if not np.isfinite(r):
            raise DimensionError(f"record(x) returned {r}, not a finite number")
        return r

    tr = run(controller, plant, x0, n_steps)
    F = np.array([r.info["F"] for r in tr.records]).reshape(tr.n, controller.base.nu, nx)
    extra = {"record": np.array([recorded(x) for x in tr.x])} if record is not None else {}
    return SimResult(tr.x, tr.u, F, list(controller.events), extra)
