"""Road-vehicle heading tracking by piecewise-polytopic LPV MPC (thesis 3.5.2).

Model (3.57)–(3.58): ``x = [β+ψ, β, r]``, ``y = β+ψ``, ``u = δ``, parameter ``v ∈ [4, 20]`` m/s,
coefficients (2.2) with ``cf, cr, J`` uncertain by ±10 %. The CSS discretization (3.24)–(3.27)
at ``Ts = 0.1`` s on ``v̄ = [4, 7, 10, 13, 16, 20]`` gives a piecewise-polytopic model with
``|S| = 13`` (3.60); the controller is :class:`lpvctrl.mpc.piecewise.PiecewiseMPC` with
``|δ| ≤ 0.6981``.

Our assumptions (the thesis is silent; also in ``CaseResult.assumptions`` and
docs/vehicle_yaw.md):

* **Tracking**: regulate ``e = x − [y_ref, 0, 0]ᵀ`` (an equilibrium for every constant
  ``y_ref`` because the first column of ``Ac`` is zero).
* **Weights**: ``Q1 = diag(1, 0, 0)`` (heading error only; ``Q1 ⪰ 0``), ``R = 1``.
* **∆ structure**: three scalar blocks (``ni = 1``), matching the diagonal ``Bp, Cq``.
* **Uncertainty reading** (:data:`READING` = ``"cover"``): the structure of (3.61) as printed
  (``Bp = diag(0.2, 0.2, 1)``, ``Cq = diag(0, 0.5, 0.1)``, ``Dqu = [0.3, 0, 0]ᵀ``, three scalar
  blocks, ``‖∆i‖ ≤ 1`` of (3.21a)) with ``(Cq, Dqu)`` scaled by σ = :func:`covering_scale`
  ≈ 0.754 — (3.61)'s own defining rule ("covers as precisely as possible the difference
  between the real plant and the discretized, nominal model") applied to our CSS model: the
  smallest σ whose model still bounds the true ±10 % / discretization deviation on every entry
  (3.61) makes uncertain. Read literally (σ = 1) the printed matrices over-cover our model's
  deviation (ratio ≥ 1.33) and (3.31c) is infeasible at every state: a stored Farkas
  certificate re-checked at every run proves it (bounded variables), the run bisects the
  largest feasible scale ``σ*`` of ``(Cq, Dqu)``, and the other readings tried are in
  ``metrics["printed_3_61"]`` (see :mod:`lpvctrl.cases.vehicle_readings`). The folded ±10 %
  reading (σ = 0.1) and the previous choice σ = 0.5 stay selectable (:data:`UNC_READINGS`).
  The run reports how much of the true deviation each model covers.
* **Profiles** (Fig. 3.7 is not in the text): ``v(t) = 13.75 − 5.75 cos(2πt/T)`` (8 → 19.5 →
  8 m/s, ``|∆v| ≤ 0.12`` m/s per sample, far below the 3 m/s of the adjacency argument);
  heading reference 0 → 180° (t = 1 s) → 90° (t = 11 s) → 180° (t = 21 s), ``T = 30`` s;
  deviations ``δcf = 0.1 sin(2πt/7.3)``, ``δcr = 0.1 sin(2πt/5.1 + 1)``,
  ``δJ = 0.1 cos(2πt/9.7)``. Quick mode: one 180° step, 6.5 s.
* **Plant**: the continuous model with the deviating parameters, integrated exactly (ZOH) over
  10 sub-intervals per sample with ``v`` and the deviations taken at each sub-interval midpoint;
  the controller measures ``v(kTs)``.
* **Settling time**: the time after a reference step until ``|y − y_ref|`` stays within 2 % of
  the step size up to the next step.
* **Single big polytope** (the thesis's failed attempt): the CSS model embedded in the box of
  its 9 varying ``[A B]`` entries over ``v ∈ [4, 20]`` (2⁹ = 512 joint vertices) and plain
  (3.10) with the input bound (3.12), no uncertainty; also the tightest single polytope, the
  convex hull of the 6 corner models.
"""

from __future__ import annotations

import functools
import itertools
import time
from pathlib import Path

import numpy as np

from ..discretize import css, zoh
from ..errors import ArgumentError, InfeasibleError, SolverError
from ..mpc import RobustMPC
from ..mpc.piecewise import PiecewiseMPC, count_lmis
from ..sim import Tracking
from ..sim import simulate as run_closed_loop
from ..systems import Partition, PiecewisePolytopicSystem, PolytopicSystem
from .common import CaseResult, Comparison, save_figure

NAME = "vehicle-yaw"
TITLE = "Heading tracking of a road vehicle by piecewise-polytopic LPV MPC (thesis 3.5.2)"

#: Vehicle data (3.5.2): mass, axle distances, nominal cornering stiffnesses and inertia.
MASS, LF, LR = 10344.0, 2.53, 2.07
CF0, CR0, J0 = 6.848e5, 8.373e5, 54170.0
#: Partition (3.59), sampling time, steering bound.
V_BREAKS = (4.0, 7.0, 10.0, 13.0, 16.0, 20.0)
TS = 0.1
DELTA_MAX = 0.6981
#: Uncertainty model (3.61) as printed.
BP = np.diag([0.2, 0.2, 1.0])
CQ = np.diag([0.0, 0.5, 0.1])
DQU = np.array([[0.3], [0.0], [0.0]])
BLOCKS = (1, 1, 1)
#: Range of the relative parameter deviations (text after (3.57)): |δcf|, |δcr|, |δJ| ≤ 0.1.
PARAM_RANGE = 0.1
#: The readings of (3.61) the case can run: name → (scale σ of the printed (Cq, Dqu) under
#: ‖∆i‖ ≤ 1 of (3.21a), description). ``"printed"`` is the literal reading, infeasible in
#: (3.31c) (the Farkas certificate of :mod:`lpvctrl.cases.vehicle_readings`). The scale of
#: ``"cover"`` is computed (``None`` here): :func:`covering_scale`.
UNC_READINGS = {
    "cover": (None, "(3.61)'s own rule on our CSS model: the smallest scale of the printed "
                    "(Cq, Dqu) whose Bp Delta [Cq Dqu] still covers the true +-10 % / "
                    "discretization deviation on every entry it models, ||Delta_i|| <= 1"),
    "folded-10%": (PARAM_RANGE, "(3.61) as printed per unit of the relative deviations "
                                "|delta| <= 0.1, normalised: 0.1 (Cq, Dqu), ||Delta_i|| <= 1"),
    "sigma-0.5": (0.5, "previous choice: 0.5 (Cq, Dqu), ||Delta_i|| <= 1 (an ad-hoc scale "
                       "below the feasibility boundary of the literal reading)"),
    "printed": (1.0, "literal: (Cq, Dqu) as printed with ||Delta_i|| <= 1 (infeasible)"),
}
#: The case's reading of (3.61) (module docstring, docs/vehicle_yaw.md).
READING = "cover"
X0 = np.array([0.0, 0.01, 0.1])
Q1 = np.diag([1.0, 0.0, 0.0])
R = np.array([[1.0]])
#: Thesis values, used as references only.
THESIS = {"S": 13, "K": 5, "lmis_3_31b": 28, "cuzzola_lmis": 64, "delta_max": 0.6981,
          "single_polytope": "feasible only in a small neighbourhood of the origin"}


# ---------------------------------------------------------------------------- model
def coefficients(dcf: float = 0.0, dcr: float = 0.0, dJ: float = 0.0) -> dict:
    """Coefficients (2.2) with relative deviations of ``cf, cr, J``."""
    cf, cr, J = CF0 * (1 + dcf), CR0 * (1 + dcr), J0 * (1 + dJ)
    return dict(a11=-(cf + cr) / MASS, a12=(cr * LR - cf * LF) / MASS,
                a21=(cr * LR - cf * LF) / J, a22=-(cr * LR ** 2 + cf * LF ** 2) / J,
                b1=cf / MASS, b2=cf * LF / J)


def continuous_model(v: float, dcf: float = 0.0, dcr: float = 0.0,
                     dJ: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(Ac(v), Bc(v))`` of (3.58) for ``x = [β+ψ, β, r]``, ``u = δ``."""
    c = coefficients(dcf, dcr, dJ)
    Ac = np.array([[0.0, c["a11"] / v, c["a12"] / v ** 2],
                   [0.0, c["a11"] / v, c["a12"] / v ** 2 - 1.0],
                   [0.0, c["a21"], c["a22"] / v]])
    Bc = np.array([[c["b1"] / v], [c["b1"] / v], [c["b2"]]])
    return Ac, Bc


def adjacency(n_cells: int) -> list[tuple[int, int]]:
    """(3.60): (i, i) and (i, i ± 1)."""
    return [(i, j) for i in range(n_cells) for j in range(n_cells) if abs(i - j) <= 1]


def unc_scale_of(reading: str | float) -> float:
    """The scale σ of the printed ``(Cq, Dqu)`` of a reading of (3.61).

    Parameters
    ----------
    reading : str or float
        A name of :data:`UNC_READINGS`, or σ itself (finite, ``> 0``).

    Returns
    -------
    float
        σ.

    Raises
    ------
    ArgumentError
        An unknown reading name, or σ not a finite positive real number.
    """
    if isinstance(reading, str):
        if reading not in UNC_READINGS:
            raise ArgumentError(f"reading {reading!r} is unknown; known: "
                                f"{', '.join(UNC_READINGS)}")
        sig = UNC_READINGS[reading][0]
        return covering_scale() if sig is None else sig
    if isinstance(reading, (bool, np.bool_)) or not isinstance(reading, (int, float,
                                                                          np.integer,
                                                                          np.floating)):
        raise ArgumentError(f"reading must be a name of UNC_READINGS or a scale, got "
                            f"{type(reading).__name__}")
    sig = float(reading)
    if not np.isfinite(sig) or sig <= 0.0:
        raise ArgumentError(f"reading (the scale of (Cq, Dqu)) must be finite and > 0, got "
                            f"{sig!r}")
    return sig


def css_model(reading: str | float | None = READING) -> PiecewisePolytopicSystem:
    """CSS piecewise-polytopic model on (3.59) with the uncertainty (3.61) of a reading.

    Parameters
    ----------
    reading : str, float or None
        A name of :data:`UNC_READINGS` (default :data:`READING`, the folded ±10 %), a scale σ
        of the printed ``(Cq, Dqu)``, or ``None`` for the nominal model without uncertainty.

    Returns
    -------
    PiecewisePolytopicSystem
        The model; ``Bp`` as printed, ``Cq = σ·CQ``, ``Dqu = σ·DQU``, three scalar blocks.

    Raises
    ------
    ArgumentError
        ``reading`` unknown or not a finite positive scale (:func:`unc_scale_of`).
    """
    part = Partition.grid_1d(V_BREAKS)
    kw = dict(C=np.array([[1.0, 0.0, 0.0]]), transitions=adjacency(part.n_cells))
    if reading is not None:
        sig = unc_scale_of(reading)
        kw.update(Bp=BP, Cq=sig * CQ, Dqu=sig * DQU, blocks=BLOCKS)
    return css(lambda v: continuous_model(v), part, TS, **kw)


#: Backend of the case's controller: the dense IPM (every point certified on the original
#: data, counted cvxpy/Clarabel fallback; 0 fallbacks on the case's runs) is 3–5× faster than
#: the cached Clarabel problem on this SDP (docs/benchmarks.md, ``piecewise_mpc_vehicle_step``).
BACKEND = "ipm"


#: State norms of the off-line templates the run's first solve and the solve after each
#: reference step start from (:meth:`PiecewiseMPC.prepare_cold_starts`, the default 18
#: directions, 5 cells: 270 solves, about 10 s): the errors the case meets when a solve has
#: no close previous sample — ‖X0‖ = 0.1 and heading errors of π/2 and π at the reference
#: steps. On the benchmark's 8 first steps 33–40 → 10–15 iterations; on the quick scenario
#: the step after the reference jump 35 → 14 (docs/piecewise_mpc.md).
COLD_START_SCALES = (0.5, 1.5, 3.0)


def make_controller(reading: str | float = READING, **kw) -> PiecewiseMPC:
    """The case's :class:`PiecewiseMPC` (Q1, R, |δ| ≤ 0.6981; ``backend`` defaults to
    :data:`BACKEND`) on :func:`css_model` of ``reading`` (default :data:`READING`)."""
    kw.setdefault("backend", BACKEND)
    return PiecewiseMPC(css_model(reading), Q1, R, DELTA_MAX, **kw)


def step_timing(step_times, fresh, n_fallbacks: int, n_ipm: int, ts: float = TS) -> dict:
    """Real-time summary of a closed loop: deadline misses against the sample time ``ts``
    and the median / p99 of the whole on-line step time (``StepRecord.solve_time``).

    Parameters
    ----------
    step_times : (N,) array
        On-line time of every step, s.
    fresh : (N,) bool array
        The step solved (3.31) (the others kept or skipped: no solve).
    n_fallbacks, n_ipm : int
        Solves answered by the cvxpy/Clarabel fallback after an IPM attempt, and by the IPM.
    """
    st = np.asarray(step_times, dtype=float)
    fresh = np.asarray(fresh, dtype=bool)
    solved = st[fresh]
    n_att = n_ipm + n_fallbacks
    return dict(
        n_steps=int(st.size), n_solved=int(solved.size),
        deadline_s=float(ts), deadline_misses=int(np.sum(st > ts)),
        deadline_misses_solved=int(np.sum(solved > ts)),
        step_time_median_s=float(np.median(st)) if st.size else None,
        step_time_p99_s=float(np.percentile(st, 99)) if st.size else None,
        solved_step_time_median_s=float(np.median(solved)) if solved.size else None,
        solved_step_time_p99_s=float(np.percentile(solved, 99)) if solved.size else None,
        step_time_max_s=float(st.max()) if st.size else None,
        n_ipm=int(n_ipm), n_fallbacks=int(n_fallbacks),
        fallback_rate=float(n_fallbacks / n_att) if n_att else 0.0)


# ---------------------------------------------------------------------------- scenario
def scenario(quick: bool = False) -> dict:
    """Duration, reference step times and values of the documented scenario."""
    if quick:
        return dict(T=6.5, period=30.0, steps=[(1.0, np.pi)])
    return dict(T=30.0, period=30.0, steps=[(1.0, np.pi), (11.0, np.pi / 2), (21.0, np.pi)])


def velocity(t, period: float = 30.0):
    """``v(t) = 13.75 − 5.75 cos(2πt/period)`` m/s (8 … 19.5 m/s)."""
    return 13.75 - 5.75 * np.cos(2 * np.pi * np.asarray(t) / period)


def deviations(t) -> tuple[float, float, float]:
    """Time-varying ``(δcf, δcr, δJ)``, each within ±0.1."""
    return (0.1 * np.sin(2 * np.pi * t / 7.3), 0.1 * np.sin(2 * np.pi * t / 5.1 + 1.0),
            0.1 * np.cos(2 * np.pi * t / 9.7))


def reference(t: float, steps) -> float:
    """Piecewise-constant heading reference (0 before the first step)."""
    y = 0.0
    for ts, val in steps:
        if t >= ts - 1e-12:
            y = val
    return y


def plant_step(x: np.ndarray, u: np.ndarray, t: float, period: float = 30.0,
               devs=deviations, substeps: int = 10) -> np.ndarray:
    """The real plant over one sample: ZOH on ``substeps`` sub-intervals (module docstring)."""
    h = TS / substeps
    for s in range(substeps):
        tm = t + (s + 0.5) * h
        Ad, Bd = zoh(*continuous_model(float(velocity(tm, period)), *devs(tm)), h)
        x = Ad @ x + Bd @ u
    return x


def simulate(mpc: PiecewiseMPC, quick: bool = False, x0=X0, devs=deviations) -> dict:
    """Closed loop of the documented scenario on the real plant (through :func:`lpvctrl.simulate`).

    The MPC regulates the error to the heading reference (:class:`lpvctrl.sim.Tracking`);
    ρ(k) is the measured velocity; the plant is the continuous model with the true
    parameter deviations, integrated over each sample (:func:`plant_step`).
    """
    sc = scenario(quick)
    n = int(round(sc["T"] / TS))
    law = Tracking(mpc, lambda t: np.array([reference(t, sc["steps"]), 0.0, 0.0]))
    tr = run_closed_loop(law, lambda x, u, k: plant_step(x, u, k * TS, sc["period"], devs),
                         np.array(x0, dtype=float), n, Ts=TS,
                         rho=lambda k, x: [float(velocity(k * TS, sc["period"]))])
    hist = mpc.history
    return dict(t=tr.t, x=tr.x, u=tr.u, yref=np.array([reference(k * TS, sc["steps"])
                                                       for k in range(n)]),
                v=tr.rho[:, 0], wall=tr.solve_times,
                gamma=np.array([h["gamma"] for h in hist]), Vb=np.array([h["V"] for h in hist]),
                cell=np.array([h["j"] for h in hist]), fresh=np.array([h["fresh"] for h in hist]),
                events=list(mpc.events), steps=sc["steps"],
                solve_time=np.array([h["solve_time"] for h in hist]), trajectory=tr)


def settling_times(t, y, yref, steps, band: float = 0.02) -> list[dict]:
    """Settling time of each reference step (2 % band of the step size, until the next step).

    ``t``, ``y`` are the sample times and outputs ``y(k)`` (``len(yref) + 1`` samples);
    ``None`` when the output never settles before the next step / the end.
    """
    out = []
    prev = 0.0
    n = len(yref)
    for s, (ts, val) in enumerate(steps):
        k0 = int(round(ts / TS))
        k1 = int(round(steps[s + 1][0] / TS)) if s + 1 < len(steps) else n
        tol = band * abs(val - prev)
        err = np.abs(y[k0:k1 + 1] - val)
        bad = np.nonzero(err > tol)[0]
        if len(bad) == 0:
            st = 0.0
        elif bad[-1] == len(err) - 1:
            st = None
        else:
            st = float(t[k0 + bad[-1] + 1] - t[k0])
        out.append(dict(step_time=ts, from_rad=prev, to_rad=val, settling_time_s=st,
                        band_rad=tol))
        prev = val
    return out


def simulate_model(mpc: PiecewiseMPC, x0, n: int, rng: np.random.Generator,
                   period: float = 30.0) -> dict:
    """Closed loop on the LPV model itself (3.21a): CSS model + random admissible ∆(k).

    Used for the theory check of Theorem 3.6: the optimal bound γ_k must be non-increasing.
    """
    pw = mpc.sys
    unc = pw.uncertainty

    def model(x, u, k):
        # the cell the MPC selected for ρ(k) (mpc.cell_prev after its step)
        A, B = pw.evaluate([float(velocity(k * TS, period))], mpc.cell_prev)
        x_next = A @ x + B @ u
        if unc is not None:
            D = np.diag(rng.uniform(-1.0, 1.0, unc.n_p))
            x_next = x_next + unc.Bp @ D @ (unc.Cq @ x + unc.Dqu @ u)
        return x_next

    tr = run_closed_loop(mpc, model, np.array(x0, dtype=float), n, Ts=TS,
                         rho=lambda k, x: [float(velocity(k * TS, period))])
    return dict(gamma=tr.gamma, u=tr.u, x=tr.x,
                fresh=np.array([h["fresh"] for h in mpc.history]), events=list(mpc.events))


# ---------------------------------------------------------------------------- single polytope
def single_polytope_vertices(kind: str = "box") -> list[tuple[np.ndarray, np.ndarray]]:
    """The CSS model embedded in one polytope.

    ``"box"``: the bounding box of the entries of ``[A(v) B(v)]`` that vary over
    ``v ∈ [4, 20]`` (9 for this model → 512 vertices), the thesis's construction;
    ``"hull"``: the convex hull of the corner models (the tightest single polytope containing
    the CSS model, whose cells are segments between consecutive corners).
    """
    pw = css_model(None)
    if kind == "hull":
        return list(zip(pw.A_corner, pw.B_corner, strict=True))
    if kind != "box":
        raise ValueError(f"kind must be 'box' or 'hull', got {kind!r}")
    vs = np.linspace(V_BREAKS[0], V_BREAKS[-1], 161)
    M = np.array([np.hstack(pw.evaluate([v])).ravel() for v in vs])
    lo, hi = M.min(0), M.max(0)
    var = np.nonzero(hi - lo > 1e-12)[0]
    out = []
    for c in itertools.product((0, 1), repeat=len(var)):
        e = lo.copy()
        e[var] = np.where(np.array(c) == 1, hi[var], lo[var])
        e = e.reshape(3, 4)
        out.append((e[:, :3], e[:, 3:]))
    return out


def _trail(exc: InfeasibleError | SolverError) -> str:
    """The solver attempts of a failed solve, ``"SOLVER: status; …"`` (from the error's fields)."""
    return "; ".join(f"{s}: {st}" for s, st in exc.attempts) or str(exc.status)


class SinglePolytopeMPC:
    """The thesis's failed alternative: plain Kothare (3.10) with the input bound (3.12) on one
    polytope containing every CSS model (:class:`lpvctrl.mpc.RobustMPC` on its vertices)."""

    def __init__(self, vertices, Q1, R, u_max):
        sys = PolytopicSystem(A=[a for a, _ in vertices], B2=[b for _, b in vertices], dt=TS)
        self.mpc = RobustMPC(sys, Q1, R, u_max=[u_max])

    def feasible(self, x) -> tuple[bool, str, float | None]:
        """(certified?, status trail, γ) at state ``x``."""
        try:
            sol = self.mpc.solve(np.asarray(x, dtype=float))
            return True, str(sol.status), float(sol.gamma)
        except (InfeasibleError, SolverError) as exc:
            return False, _trail(exc), None


def largest_feasible_step(ctrl: SinglePolytopeMPC, x_dir, hi: float, iters: int) -> dict:
    """Bisection on ``a ∈ (0, hi]`` for the largest certified-feasible state ``a·x_dir``."""
    x_dir = np.asarray(x_dir, dtype=float)
    ok_hi, st_hi, _ = ctrl.feasible(hi * x_dir)
    if ok_hi:
        return dict(largest=hi, upper_limit_tested=hi, status_at_limit=st_hi, bisection=[])
    lo, trail = 0.0, []
    a = hi
    for _ in range(iters):
        a_mid = 0.5 * (lo + a)
        ok, st, _ = ctrl.feasible(a_mid * x_dir)
        trail.append(dict(a=a_mid, feasible=ok, status=st))
        if ok:
            lo = a_mid
        else:
            a = a_mid
    return dict(largest=lo, smallest_infeasible_found=a, upper_limit_tested=hi,
                status_at_limit=st_hi, bisection=trail)


_ONE_ATTEMPT = {"CLARABEL": dict(tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8, max_iter=100)}


def uncertainty_scale_boundary(iters: int) -> dict:
    """Largest σ for which (3.31) with σ·(Cq, Dqu) is certified-feasible at x = [1, 0, 0].

    Bisection on σ ∈ [0.5, 1] (0.5: the ``"sigma-0.5"`` reading, feasible; kept as the lower
    end whatever the case's reading, so the bracket of σ* is comparable between runs); the
    optimal γ of every feasible σ is recorded (it grows without bound as σ approaches the
    boundary σ*, the sign of a feasible set that shrinks to nothing rather than of a
    numerical failure).
    """
    x = np.array([1.0, 0.0, 0.0])

    def feasible(sig):
        try:
            sol = make_controller(sig, solver_opts=_ONE_ATTEMPT).solve(x, 0)
            return True, sol.status, sol.gamma
        except (InfeasibleError, SolverError) as exc:
            return False, _trail(exc), None

    ok1, st1, g1 = feasible(1.0)
    lo, hi, trail = UNC_READINGS["sigma-0.5"][0], 1.0, []
    if not ok1:
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            ok, st, g = feasible(mid)
            trail.append(dict(sigma=mid, feasible=ok, gamma=g, status=st[:80]))
            lo, hi = (mid, hi) if ok else (lo, mid)
    return dict(printed_feasible=ok1, printed_status=st1, printed_gamma=g1,
                sigma_star_lower=lo, sigma_star_upper=hi if not ok1 else 1.0, bisection=trail)


def uncertainty_coverage(reading: str | float = READING) -> dict:
    """Largest true deviation of ``[A B]`` entries (±10 % parameters + CSS error) vs the model.

    The model's bound on an entry ``(r, c)`` of ``Bp ∆ [Cq Dqu]`` is ``Σ_s |Bp[r,s]|·|[Cq
    Dqu][s,c]|``. ``covered``: every entry is covered; ``modelled_ratio_min``: the smallest
    ratio bound / true deviation over the entries the model makes uncertain (bound > 0), the
    measure of (3.61)'s "covers as precisely as possible" on the channels it models.

    Parameters
    ----------
    reading : str or float
        A name of :data:`UNC_READINGS` or the scale σ of the printed ``(Cq, Dqu)``.

    Returns
    -------
    dict
        ``true_worst``, ``model_bound`` (3×4), ``covered``, ``modelled_ratio_min``, ``sigma``.

    Raises
    ------
    ArgumentError
        ``reading`` unknown or not a finite positive scale.
    """
    sig = unc_scale_of(reading)
    worst = _true_worst_deviation().copy()
    model = np.abs(BP) @ np.abs(np.hstack([sig * CQ, sig * DQU]))
    on = model > 0
    return dict(true_worst=worst, model_bound=model, sigma=sig,
                covered=bool(np.all(worst <= model + 1e-12)),
                modelled_ratio_min=float(np.min(model[on] / np.maximum(worst[on], 1e-300))))


@functools.lru_cache(maxsize=1)
def _true_worst_deviation() -> np.ndarray:
    """Entry-wise largest ``|[A B]_true − [A B]_CSS|`` over v and the ±10 % corners (cached:
    891 matrix exponentials, the same for every reading)."""
    pw = css_model(None)
    worst = np.zeros((3, 4))
    for v in np.linspace(V_BREAKS[0], V_BREAKS[-1], 33):
        An, Bn = pw.evaluate([v])
        for d in itertools.product((-PARAM_RANGE, 0.0, PARAM_RANGE), repeat=3):
            Ad, Bd = zoh(*continuous_model(v, *d), TS)
            worst = np.maximum(worst, np.abs(np.hstack([Ad - An, Bd - Bn])))
    return worst


@functools.lru_cache(maxsize=1)
def covering_scale() -> float:
    """σ of the reading ``"cover"``: the smallest scale of the printed ``(Cq, Dqu)`` whose
    uncertainty model covers the true deviation on every entry it models.

    (3.61) is "set so that the uncertainty model covers as precisely as possible the
    difference between the real plant and the discretized, nominal model". On our CSS model
    the printed matrices over-cover that difference (:func:`uncertainty_coverage`'s
    ``modelled_ratio_min`` ≈ 1.33 at σ = 1) and are infeasible in (3.31c); the bound scales
    linearly in σ, so the precise cover is ``1 / modelled_ratio_min(1)``, rounded up in the
    third significant digit so that the cover holds after rounding.

    Returns
    -------
    float
        σ (≈ 0.754 for the case's model).
    """
    ratio = uncertainty_coverage(1.0)["modelled_ratio_min"]
    sig = 1.0 / ratio
    e = np.floor(np.log10(sig)) - 2
    return float(np.ceil(sig / 10 ** e) * 10 ** e)


def printed_3_61_entry(quick: bool = False) -> dict:
    """The ``printed_3_61`` summary entry: the stored Farkas certificate that (3.31c) with
    (3.61) as printed is infeasible, re-checked on LMI data rebuilt now
    (:mod:`lpvctrl.cases.vehicle_readings`), and (full mode) the feasibility of the
    readings of (3.61) tried before accepting that."""
    from .vehicle_readings import printed_certificate, readings

    out = dict(certificate=printed_certificate())
    if not quick:
        out["readings"] = readings()
    return out


# ---------------------------------------------------------------------------- figures
def _figure(sim: dict, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = sim["t"]
    tk = t[:-1]
    fig, ax = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    ax[0].plot(t, np.degrees(sim["x"][:, 0]), label="heading y = β+ψ")
    ax[0].step(tk, np.degrees(sim["yref"]), where="post", ls="--", label="y_ref")
    ax[0].set_ylabel("deg")
    ax[0].legend(loc="best")
    ax[1].plot(tk, sim["v"])
    ax[1].set_ylabel("v [m/s]")
    ax[2].step(tk, sim["u"][:, 0], where="post")
    for s in (-1, 1):
        ax[2].axhline(s * DELTA_MAX, color="r", ls=":")
    ax[2].set_ylabel("δ [rad]")
    ax[3].step(tk, sim["cell"] + 1, where="post")
    ax[3].set_ylabel("cell P_j of v(k)\n(1-based)")
    d = np.array([deviations(tt) for tt in tk])
    for i, lab in enumerate(("δcf", "δcr", "δJ")):
        ax[4].plot(tk, d[:, i], label=lab)
    ax[4].legend(loc="best")
    ax[4].set_ylabel("deviation")
    ax[4].set_xlabel("t [s]")
    fig.suptitle("Fig. 3.7 equivalent: heading tracking by piecewise-polytopic MPC")
    n1 = save_figure(fig, out_dir, "vehicle_yaw_tracking.png")
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.semilogy(tk, np.maximum(sim["gamma"], 1e-16), label="γ_k (bound of V)")
    ax.semilogy(tk, np.maximum(sim["Vb"], 1e-16), ls="--", label="V(x_k) = x'P_ℓx")
    for ts, _ in sim["steps"]:
        ax.axvline(ts, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.legend(loc="best")
    return [n1, save_figure(fig, out_dir, "vehicle_yaw_bound.png")]


# ---------------------------------------------------------------------------- run
def gamma_increases(gamma: np.ndarray, fresh: np.ndarray, k_ranges) -> dict:
    """Relative increases ``γ_{k+1}/γ_k − 1`` over consecutive freshly solved samples.

    Only pairs inside one of ``k_ranges`` (between reference steps) and with both samples
    solved (not kept after a fault) are compared — the pairs Theorem 3.6 speaks about.
    """
    incs = []
    for a, b in k_ranges:
        for k in range(a, min(b, len(gamma)) - 1):
            if fresh[k] and fresh[k + 1]:
                incs.append((gamma[k + 1] - gamma[k]) / max(abs(gamma[k]), 1e-300))
    incs = np.array(incs)
    return dict(pairs=len(incs), max_rel_increase=float(incs.max()) if len(incs) else 0.0,
                n_increase_above_1e6_rel=int(np.sum(incs > 1e-6)))


def run(out_dir: Path, quick: bool = False, reading: str = READING) -> CaseResult:
    """Reproduce 3.5.2: tracking run, theory checks, single-polytope comparison, summary.json.

    Parameters
    ----------
    out_dir : Path
        Directory of ``summary.json`` and the figures (created).
    quick : bool
        One 180° step over 6.5 s, no σ* bisection, no readings table, no 512-vertex box.
    reading : str
        The reading of (3.61) the controller uses, a name of :data:`UNC_READINGS` other than
        ``"printed"`` (default :data:`READING`; ``"sigma-0.5"`` reproduces the previous
        results).

    Returns
    -------
    CaseResult
        Comparisons, metrics, assumptions, figures, timings (also written to ``out_dir``).

    Raises
    ------
    ArgumentError
        ``reading`` unknown, or ``"printed"`` (proved infeasible: nothing to run).
    """
    if not isinstance(reading, str) or reading not in UNC_READINGS:
        raise ArgumentError(f"reading must be one of {', '.join(UNC_READINGS)}, got "
                            f"{reading!r}")
    if reading == "printed":
        raise ArgumentError("reading 'printed' makes (3.31c) infeasible at every state (the "
                            "Farkas certificate of metrics.printed_3_61): nothing to run")
    sig_run, reading_text = unc_scale_of(reading), UNC_READINGS[reading][1]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    timings = {}
    t0 = time.perf_counter()
    mpc = make_controller(reading)
    timings["build_s"] = time.perf_counter() - t0
    if mpc.backend == "ipm":
        # quick (the tests): the middle scale only, 90 of the 270 solves
        scales = COLD_START_SCALES[1:2] if quick else COLD_START_SCALES
        timings["cold_starts_s"] = mpc.prepare_cold_starts(scales).build_time
    t0 = time.perf_counter()
    sim = simulate(mpc, quick)
    timings["simulation_s"] = time.perf_counter() - t0
    steps = sim["steps"]
    st = settling_times(sim["t"], sim["x"][:, 0], sim["yref"], steps)
    umax_seen = float(np.abs(sim["u"]).max())
    n_viol = int(np.sum(np.abs(sim["u"]) > DELTA_MAX * (1 + 1e-9)))
    # γ between reference steps on the real plant (approximate: the plant is not the model)
    ks = [int(round(s / TS)) for s, _ in steps]
    ranges = list(zip([0] + ks, ks + [len(sim["gamma"])], strict=True))
    plant_incr = gamma_increases(sim["gamma"], sim["fresh"], ranges)
    # theory check on the LPV model itself
    rng = np.random.default_rng(7)
    mod = simulate_model(mpc, [1.0, 0.0, 0.0], 10 if quick else 40, rng)
    model_incr = gamma_increases(mod["gamma"], mod["fresh"], [(0, len(mod["gamma"]))])
    counts = count_lmis(mpc.sys)
    # uncertainty model evidence
    cov = uncertainty_coverage(reading)
    cov_all = {n: {k: uncertainty_coverage(n)[k] for k in ("sigma", "covered",
                                                           "modelled_ratio_min")}
               for n in UNC_READINGS}
    t0 = time.perf_counter()
    sig = uncertainty_scale_boundary(iters=0 if quick else 5)
    timings["uncertainty_scale_s"] = time.perf_counter() - t0
    printed_3_61 = printed_3_61_entry(quick)
    # single big polytope
    t0 = time.perf_counter()
    e1 = np.array([1.0, 0.0, 0.0])
    hull = SinglePolytopeMPC(single_polytope_vertices("hull"), Q1, R, DELTA_MAX)
    hull_step = largest_feasible_step(hull, e1, np.pi, iters=4)
    single = {"hull": dict(n_vertices=6, largest_heading_error_rad=hull_step["largest"],
                           detail=hull_step)}
    if not quick:
        box_v = single_polytope_vertices("box")
        box = SinglePolytopeMPC(box_v, Q1, R, DELTA_MAX)
        first_err = np.array(X0) - np.array([steps[0][1], 0.0, 0.0])
        tests = {}
        for name, x in (("x0", X0), ("first reference step e", first_err),
                        ("0.01 rad heading error", 0.01 * e1)):
            ok, status, g = box.feasible(x)
            tests[name] = dict(state=np.asarray(x).tolist(), certified=ok, status=status,
                               gamma=g)
        single["box"] = dict(n_vertices=len(box_v), tests=tests)
    timings["single_polytope_s"] = time.perf_counter() - t0
    figs = _figure(sim, out_dir)
    solve_t = sim["solve_time"][np.isfinite(sim["solve_time"])]
    metrics = dict(
        max_abs_delta=umax_seen, delta_violations=n_viol, settling=st,
        all_steps_settled=all(s["settling_time_s"] is not None for s in st),
        final_heading_error_rad=float(abs(sim["x"][-1, 0] - sim["yref"][-1])),
        fault_events=[dict(k=e.k, kind=e.kind, message=e.message[:300]) for e in sim["events"]],
        n_fault_events=len(sim["events"]),
        gamma_rel_increase_between_steps_plant=plant_incr,
        gamma_rel_increase_model=model_incr, model_run_faults=len(mod["events"]),
        lmi_counts=counts, cells_visited=sorted({int(c) for c in sim["cell"]}),
        velocity_range=[float(sim["v"].min()), float(sim["v"].max())],
        max_dv_per_step=float(np.abs(np.diff(sim["v"])).max()),
        uncertainty_reading=reading, uncertainty_scale=sig_run,
        uncertainty_scale_search=sig, printed_3_61=printed_3_61,
        uncertainty_coverage=cov, uncertainty_coverage_by_reading=cov_all,
        single_polytope=single,
        n_solved_steps=int(sim["fresh"].sum()), n_steps=len(sim["fresh"]),
        step_wall_median_solved_s=float(np.median(sim["wall"][sim["fresh"]])),
        step_wall_max_s=float(np.max(sim["wall"])),
        solver_time_median_s=float(np.median(solve_t)) if len(solve_t) else None,
        backend=mpc.backend,
        step_timing=step_timing(sim["wall"], sim["fresh"], mpc.n_fallbacks, mpc.n_ipm),
    )
    box_note = ("box: " + "; ".join(f"{k}: {'certified' if v['certified'] else 'not certified'}"
                                    for k, v in single.get("box", {}).get("tests", {}).items())
                if "box" in single else "box not evaluated in quick mode")
    comparisons = [
        Comparison("|S| (3.60)", THESIS["S"], len(mpc.S), 0.0),
        Comparison("max |δ| [rad] (bound 0.6981)", THESIS["delta_max"], umax_seen, 0.0, "le"),
        Comparison("LMIs of (3.31b)+(3.31c)", THESIS["lmis_3_31b"], counts["3.31b+3.31c"],
                   kind="info", note="ours: 1 (3.31b) + 13 pairs x 2 vertices (3.31c); plus "
                   "13 of (3.42)"),
        Comparison("Cuzzola et al. LMIs (2^(K+1))", THESIS["cuzzola_lmis"], 2 ** (5 + 1),
                   kind="info"),
        Comparison("settling times [s] of the reference steps", "acceptable",
                   [s["settling_time_s"] for s in st], kind="info", note="2 % band"),
        Comparison("single big polytope + plain (3.10)", THESIS["single_polytope"],
                   f"hull of 6 corners: feasible up to |e1| = {hull_step['largest']:.3g} rad; "
                   + box_note, kind="info"),
    ]
    assumptions = [
        "Tracking by regulating e = x - [y_ref, 0, 0]^T (first column of Ac is zero).",
        "Q1 = diag(1, 0, 0), R = 1.",
        "Delta = three scalar blocks (n_i = 1).",
        f"Reading of (3.61): {reading!r}, {reading_text}; sigma = {sig_run:g} times the "
        f"printed (Cq, Dqu). Read literally (||Delta_i|| <= 1 on the printed matrices) (3.61) "
        f"makes (3.31c) infeasible for our CSS model (status: "
        f"{sig['printed_status'][:120]}; largest feasible sigma in "
        f"[{sig['sigma_star_lower']:.3g}, {sig['sigma_star_upper']:.3g}]).",
        "The uncertainty model does not cover the true +-10 % deviations entry-wise "
        f"(covered = {cov['covered']}; on the entries it models, at least "
        f"{cov['modelled_ratio_min']:.2f} of the true deviation); the robustness on the "
        "plant is shown by simulation.",
        "v(t) = 13.75 - 5.75 cos(2 pi t / 30) m/s; heading reference 0 -> 180 deg (1 s) -> "
        "90 deg (11 s) -> 180 deg (21 s), 30 s (quick: one 180 deg step, 6.5 s).",
        "dcf = 0.1 sin(2 pi t/7.3), dcr = 0.1 sin(2 pi t/5.1 + 1), dJ = 0.1 cos(2 pi t/9.7).",
        "Plant: exact ZOH on 10 sub-intervals per sample with v and deviations at the "
        "sub-interval midpoints; the controller measures v(k Ts).",
        "rho(-1) = rho(0); cell tie rule: keep the previous cell, else the lowest reachable.",
        "On-line solver: the dense IPM, warm-started from the previous sample's kept iterate; "
        "the first solve and the solve after each reference step start from off-line "
        f"templates at the state norms {list(COLD_START_SCALES)} (18 directions x 5 cells, "
        "prepare_cold_starts); every answer certified on the original data.",
        "SDP margin (not in the thesis: a solver detail): M >= 1e-9 I in the normalized "
        "(3.31) (1e-6 only when no point at 1e-9 certifies); the reported gamma is the exact "
        "bound of the returned point. At 1e-6 the margin cost gamma more than 10 % on 28 of "
        "200 benchmark states (docs/piecewise_mpc.md).",
        "Settling time: until |y - y_ref| stays within 2 % of the step size.",
        "Single polytope: box of the 9 varying [A B] entries (512 vertices, thesis) and the "
        "convex hull of the 6 corner models; plain (3.10) with (3.12), no uncertainty.",
    ]
    res = CaseResult(NAME, TITLE, comparisons, metrics, assumptions, figs, timings)
    res.write(out_dir)
    return res
