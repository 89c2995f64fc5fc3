"""Case ``npp``: multirate robust MPC of the Paks primary circuit (thesis 3.5.1, Appendix C).

The plant is the **documented surrogate** of :mod:`lpvctrl.cases.npp_model` (published
parameter set of Fazekas et al. 2007, losses and neutron kinetics calibrated to the thesis's
operating point; docs/npp.md). It is simulated as the continuous hybrid model (C.1), (C.2); the
controller uses the centered 5-vertex polytopic embedding (C.10) at Ts = 1 s.

Simulations (Figs. 3.3–3.6): I — (3.10) every step; II — (3.18) with ℓ = 2 (gain computed by
(3.19)); III/IV — (3.20) with M = 20, ℓ = 2 without / with interpolation; the M sweep.

Decisions where the thesis is silent (also in the summary's ``assumptions`` and docs/npp.md):

* insurge enthalpy in (C.1d): the "mixing" form ``c_pPR m_PR (T_HL − T_PR)`` (the literal form
  with the published specific heats makes the control problem infeasible at x(0); the summary
  records that infeasibility as evidence);
* scheduling box ρ1 = x2 ∈ [−6, 1] K, ρ2 = x4 ∈ [−1, 1] K;
* settling time of N: the first time after which |N − N̄| ≤ 2 % of the initial deviation
  (0.3 %) for the rest of the run;
* the output constraints (3.13) act on the successor states (Kothare's formulation), so
  |x1| ≤ 10 is required for k ≥ 1 (x1(0) = −15 violates it by the problem's own data);
* the SDP is scaled (x by [15, 4.8, 1, 1], u by its bounds, γ by 1000) for conditioning.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, InfeasibleError, SolverError
from ..mpc import MultirateMPC, RobustMPC, simulate
from . import npp_model as nm
from .common import CaseResult, Comparison, save_figure

NAME = "npp"
TITLE = "Nuclear power plant primary circuit: multirate robust MPC (3.5.1, Appendix C)"

#: Thesis values (3.5.1), used only as references.
THESIS = {
    "eigenvalues": [0.0, -0.001, -0.05, 0.4096],
    "settling_limit_s": 2500.0,
    "M_crossing": 30,
    "time_310_mean_s": 0.8,
    "time_319_mean_s": 1.2,
    "time_310_range_s": [0.7, 1.02],
    "time_319_range_s": [1.1, 1.4],
}

X0 = np.array([-15.0, -4.8, -1.0, -0.08])     # (3.53)
Q1 = np.diag([0.1, 0.1, 0.1, 0.01])
R = np.diag([0.01, 0.01])
U_MAX = np.array([10.0, 1.6823])              # (3.56)
Y_MAX = np.array([10.0, 1.0])                 # (3.55)
C_Y = np.array([[1.0, 0, 0, 0], [0, 0, 0, 1.0]])  # (3.54)
MPC_KW = dict(u_max=U_MAX, y_max=Y_MAX, C_y=C_Y, x_scale=[15.0, 4.8, 1.0, 1.0],
              u_scale="auto", gamma_scale=1000.0)
SETTLING_FRACTION = 0.02
#: M values whose N trajectories are drawn in Fig. 3.6 (all M are in the settling plot).
FIG36_SHOWN = (10, 20, 40, 120, 400, 1000)

#: Scaled state norms ‖x̃‖ (x̃ = x/x_scale) of the off-line templates of
#: :meth:`RobustMPC.prepare_cold_starts` for a run's first (3.10) solve: ‖x̃(0)‖ = 1.73 and
#: the benchmark's runs start at 0.52 … 1.73. The default 32 directions at 1.0 (30 certified,
#: 2 s): a run's first solve 23–25 → 17–18 iterations on the benchmark; 0.5, 1, 2 was worse
#: at X0 (29: a scale-2 template nearer in scale, farther in the solution). The case's own
#: runs (3000 samples from X0, one first solve each) do not use them.
COLD_START_SCALES = (1.0,)


def settling_time(t: np.ndarray, x1: np.ndarray, band: float) -> float:
    """First time after which ``|x1| ≤ band`` for the rest of the record (inf if never)."""
    outside = np.nonzero(np.abs(x1) > band)[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(x1) - 1:
        return float("inf")
    return float(t[outside[-1] + 1])


def total_variation(v: np.ndarray) -> float:
    return float(np.abs(np.diff(v)).sum())


def _run_policy(sys, n_steps, params: nm.NppParameters = nm.PARAMS, **policy):
    """One closed loop of ``policy`` on the hybrid plant with surrogate ``params``."""
    ctl = MultirateMPC(sys, Q1, R, **policy, **MPC_KW)

    def plant_step(x, u):
        return nm.simulate_plant(x, u, 1.0, params)

    def surge(x):
        return nm.surge_flow(params.x_bar + x, params)

    t0 = time.perf_counter()
    res = simulate(ctl, plant_step, X0, n_steps, record=surge)
    res.extra["wall_s"] = time.perf_counter() - t0
    res.extra["controller"] = ctl
    return res


def _metrics(res, band):
    t = np.arange(res.x.shape[0], dtype=float)
    st = res.solve_times
    walls = np.array([e.wall_time for e in res.computed])
    return dict(
        settling_time_s=settling_time(t, res.x[:, 0], band),
        settling_time_5pct_s=settling_time(t, res.x[:, 0], 2.5 * band),
        max_abs_x1_k_ge_1=float(np.abs(res.x[1:, 0]).max()),
        max_abs_x4=float(np.abs(res.x[:, 3]).max()),
        max_abs_u1=float(np.abs(res.u[:, 0]).max()),
        max_abs_u2=float(np.abs(res.u[:, 1]).max()),
        constraints_met=bool(np.abs(res.x[1:, 0]).max() <= Y_MAX[0] + 1e-6
                             and np.abs(res.x[:, 3]).max() <= Y_MAX[1] + 1e-6
                             and np.abs(res.u[:, 0]).max() <= U_MAX[0] + 1e-6
                             and np.abs(res.u[:, 1]).max() <= U_MAX[1] + 1e-6),
        m_PR_total_variation=total_variation(res.extra["record"]),
        gain_updates=int(sum(e.kind == "update" for e in res.events)),
        faults=int(sum(e.kind == "fault" for e in res.events)),
        fault_reasons=sorted({e.error or "unknown" for e in res.events if e.kind == "fault"}),
        solve_time_mean_s=float(st.mean()) if st.size else None,
        solve_time_min_s=float(st.min()) if st.size else None,
        solve_time_max_s=float(st.max()) if st.size else None,
        gain_wall_mean_s=float(walls.mean()) if walls.size else None,
        x_final=res.x[-1].tolist(),
        simulation_wall_s=res.extra["wall_s"],
    )


@functools.lru_cache(maxsize=1)
def _polytope():
    return nm.npp_polytope()


def M_sweep_spec(n_runs: int, seed: int = 0, out_dir=None, steps: int | None = None):
    """Settling time of N vs the update period M of (3.20) (Fig. 3.6): ``lpvctrl campaign npp-M``.

    Run ``i`` uses ``M = 5(i + 1)``, ``ℓ = 2``, with interpolation, on the hybrid plant from
    the thesis's x0 for ``steps`` seconds (default 3000). The runs are deterministic (no
    random signal enters the NPP scenario); each still carries its own seed.
    """
    from ..campaign_spec import CampaignSpec, sweep

    Ms = [5 * (i + 1) for i in range(int(n_runs))]
    base = {"ell": 2, "interpolate": True, "steps": int(steps or 3000)}
    return CampaignSpec("npp-M", M_sweep_task, sweep(Ms, "M", base, seed))


def M_sweep_task(params: dict) -> dict:
    """One closed loop of the M sweep; the scalar metrics of :func:`_metrics`."""
    r = _run_policy(_polytope(), params["steps"], M=int(params["M"]), ell=int(params["ell"]),
                    interpolate=bool(params["interpolate"]))
    m = _metrics(r, SETTLING_FRACTION * abs(X0[0]))
    out = {k: v for k, v in m.items() if isinstance(v, (int, float, bool)) or v is None}
    out["violations"] = int(not m["constraints_met"])
    return {k: (float("nan") if v is None else v) for k, v in out.items()}


def _lyapunov_on_plant(res):
    """Fraction of steps where the bound V of the latest solution did not increase (report)."""
    ctl = res.extra["controller"]
    sols = ctl.solutions
    ok = total = 0
    for j, (k_av, sol) in enumerate(sols):
        k_end = sols[j + 1][0] if j + 1 < len(sols) else len(res.u)
        V = np.array([sol.V(res.x[k]) for k in range(k_av, k_end + 1)])
        d = np.diff(V)
        ok += int(np.sum(d <= 1e-9 * (1 + V[:-1])))
        total += d.size
    return ok / total if total else None


def _literal_feasibility() -> dict:
    """Evidence for the enthalpy decision: (3.10) with constraints at x(0), literal (C.1d)."""
    p = nm.NppParameters(enthalpy="literal")
    sys = nm.npp_polytope(p=p)
    try:
        sol = RobustMPC(sys, Q1, R, **MPC_KW).solve(X0)
        return dict(feasible=True, gamma=sol.gamma)
    except (InfeasibleError, SolverError) as exc:
        return dict(feasible=False, status=exc.status, message=str(exc)[:300])


def _plot(out_dir: Path, runs: dict, sweep: dict, settle: dict, figures: list[str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["N − N̄ (%)", "T_PC − T̄_PC (K)", "T_SG − T̄_SG (K)", "T_PR − T̄_PR (K)"]

    def states(keys, fname, title):
        fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        ax = ax.ravel()
        for key in keys:
            r = runs[key]
            t = np.arange(r.x.shape[0])
            for i in range(4):
                ax[i].plot(t, r.x[:, i], label=key)
                ax[i].set_ylabel(names[i])
            tu = np.arange(r.u.shape[0])
            ax[4].plot(tu, r.u[:, 0], label=key)
            ax[5].plot(tu, r.u[:, 1], label=key)
        ax[4].set_ylabel("u1 = ν − ν̄")
        ax[5].set_ylabel("u2 = W_heat − W̄ (1e5 W)")
        ax[3].axhline(-1, color="k", ls=":")
        ax[5].axhline(U_MAX[1], color="k", ls=":")
        ax[5].axhline(-U_MAX[1], color="k", ls=":")
        for a in ax[4:]:
            a.set_xlabel("t (s)")
        ax[0].legend(fontsize=8)
        fig.suptitle(title)
        figures.append(save_figure(fig, out_dir, fname))

    states(["I: (3.10) every step", "II: (3.18) l=2"], "fig3_3_policies_I_II.png",
           "Fig. 3.3 — (3.10) every step vs (3.18) with ℓ = 2 (surrogate plant)")
    states(["III: (3.20) M=20 abrupt", "IV: (3.20) M=20 interpolated"],
           "fig3_4_policies_III_IV.png", "Fig. 3.4 — (3.20), M = 20, ℓ = 2")
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for key in ["III: (3.20) M=20 abrupt", "IV: (3.20) M=20 interpolated"]:
        r = runs[key]
        n = min(400, r.u.shape[0])
        ax[0].plot(np.arange(n), r.u[:n, 0], label=key)
        ax[1].plot(np.arange(n), r.u[:n, 1], label=key)
        ax[2].plot(np.arange(n), r.extra["record"][:n], label=key)
    ax[0].set_ylabel("u1")
    ax[1].set_ylabel("u2")
    ax[2].set_ylabel("m_PR (kg/s)")
    ax[2].set_xlabel("t (s)")
    ax[0].legend(fontsize=8)
    fig.suptitle("Fig. 3.5 — inputs and surge flow m_PR, first 400 s")
    figures.append(save_figure(fig, out_dir, "fig3_5_inputs_mPR.png"))
    if sweep:
        fig, ax = plt.subplots(figsize=(9, 5))
        shown = [M for M in sweep if M in FIG36_SHOWN] or list(sweep)
        for M in shown:
            r = sweep[M]
            ax.plot(np.arange(r.x.shape[0]), r.x[:, 0], label=f"M = {M}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("N − N̄ (%)")
        ax.set_ylim(-2, 1)
        ax.legend()
        ax.set_title("Fig. 3.6 — neutron flux for different update periods M (ℓ = 2)")
        figures.append(save_figure(fig, out_dir, "fig3_6_M_sweep.png"))
    if settle:
        _plot_settling(out_dir, settle, figures)


def _plot_settling(out_dir: Path, settle: dict[str, dict[int, float]], figures: list[str]):
    """Settling time vs M, one line per band (``{band: {M: seconds}}``), log M axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    cap = 3000.0   # "never settles within the run" drawn at the horizon
    for band, vals in settle.items():
        Ms = sorted(vals)
        ax.plot(Ms, [min(vals[M], cap) for M in Ms], "o-", label=f"{band} band")
    ax.axhline(THESIS["settling_limit_s"], color="k", ls="--", lw=1,
               label="2500 s (thesis limit)")
    ax.axvline(THESIS["M_crossing"], color="grey", ls=":", lw=1,
               label="thesis crossing (M = 30)")
    ax.set_xscale("log")
    ax.set_xlabel("update period M (samples)")
    ax.set_ylabel("settling time of N (s)")
    ax.set_title("Settling time vs M ((3.20), ℓ = 2, interpolation)")
    ax.legend(fontsize=8)
    figures.append(save_figure(fig, out_dir, "fig3_6b_settling_vs_M.png"))


def run(out_dir: Path, quick: bool = False, params: nm.NppParameters | None = None) -> CaseResult:
    """Reproduce 3.5.1 on the surrogate plant; writes summary.json and the figures.

    ``params``: the surrogate (default :data:`npp_model.PARAMS`, calibrated to the thesis's
    eigenvalues; :data:`npp_model.PUBLISHED` keeps the published masses and inflow).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    p = nm.PARAMS if params is None else params
    if not isinstance(p, nm.NppParameters):
        raise ArgumentError(f"params must be an NppParameters, got {type(p).__name__}")
    sys = nm.npp_polytope(p=p)
    eig = np.sort(np.linalg.eigvals(nm.linearization(p)).real)
    eq_res = float(np.abs(nm.plant_rhs(p.x_bar, p.u_bar, p)).max())
    n_steps = 24 if quick else 3000
    band = SETTLING_FRACTION * abs(X0[0])

    policies = {
        "I: (3.10) every step": dict(M=1, ell=0),
        "II: (3.18) l=2": dict(M=2, ell=2),
        "III: (3.20) M=20 abrupt": dict(M=20, ell=2, interpolate=False),
        "IV: (3.20) M=20 interpolated": dict(M=20, ell=2, interpolate=True),
    }
    runs, metrics = {}, {}
    for key, pol in policies.items():
        r = _run_policy(sys, n_steps, p, **pol)
        runs[key] = r
        metrics[key] = _metrics(r, band)
        metrics[key]["V_non_increasing_fraction_on_plant"] = _lyapunov_on_plant(r)

    # up to the crossing of 2500 s on this surrogate (each large-M run costs ~2 s)
    sweep_Ms = [] if quick else [10, 20, 30, 40, 60, 80, 100, 120, 200, 400, 600, 800, 1000,
                                 1200]
    sweep, sweep_settle, sweep_settle5 = {}, {}, {}
    for M in sweep_Ms:
        r = (runs["IV: (3.20) M=20 interpolated"] if M == 20
             else _run_policy(sys, n_steps, p, M=M, ell=2, interpolate=True))
        sweep[M] = r
        mm = _metrics(r, band)
        sweep_settle[M] = mm["settling_time_s"]
        sweep_settle5[M] = mm["settling_time_5pct_s"]
    crossing = next((M for M in sweep_Ms if sweep_settle[M] > THESIS["settling_limit_s"]), None)

    literal = _literal_feasibility()
    figures: list[str] = []
    _plot(out_dir, runs, sweep,
          {"2 %": sweep_settle, "5 %": sweep_settle5} if sweep_settle else {}, figures)

    t310 = metrics["I: (3.10) every step"]["solve_time_mean_s"]
    t319 = metrics["II: (3.18) l=2"]["solve_time_mean_s"]
    tv_abrupt = metrics["III: (3.20) M=20 abrupt"]["m_PR_total_variation"]
    tv_interp = metrics["IV: (3.20) M=20 interpolated"]["m_PR_total_variation"]
    comps = [
        Comparison("linearized eigenvalues", THESIS["eigenvalues"], eig.tolist(), kind="info",
                   note="surrogate: the N mode by the neutron-kinetics calibration, the thermal "
                        "modes by the M_PC, M_SG, m_in calibration (docs/npp.md)"),
        Comparison("N-mode eigenvalue", 0.4096, float(eig.max()), rel_tol=1e-3),
        Comparison("slow thermal mode", -0.001, float(eig[1]), rel_tol=1e-3),
        Comparison("fast thermal mode", -0.05, float(eig[0]), rel_tol=1e-3),
        Comparison("(3.19)/(3.10) gain-computation time ratio",
                   THESIS["time_319_mean_s"] / THESIS["time_310_mean_s"],
                   (t319 / t310) if (t310 and t319) else None, kind="info",
                   note="thesis: 1.2 s vs 0.8 s mean (P4 2.4 GHz, LMI Control Toolbox); ours: "
                        "solver-reported times of the accepted solves (dense IPM; Clarabel "
                        "when it falls back); (3.19) has twice the LMIs of (3.10)"),
        Comparison("m_PR total variation, interpolated / abrupt (M=20)", 1.0,
                   tv_interp / tv_abrupt if tv_abrupt else None, rel_tol=0.0, kind="le",
                   note="thesis: interpolation visibly reduces the m_PR oscillation; "
                        "ours must be < 1"),
    ]
    for key in policies:
        comps.append(Comparison(f"settling time of N [{key}] (s)", THESIS["settling_limit_s"],
                                metrics[key]["settling_time_s"], rel_tol=0.0,
                                kind="info" if quick else "le",
                                note="first time after which |N − N̄| ≤ 0.3 % (2 % of the "
                                     "initial 15 % deviation) for the rest of the run"))
    comps.append(Comparison("M where settling exceeds 2500 s", THESIS["M_crossing"],
                            crossing if crossing is not None else f"> {max(sweep_Ms, default=0)}",
                            kind="info", note="thesis: beyond M = 30 (Fig. 3.6); ours: the "
                                              "first M of the sweep whose 2 % settling time "
                                              "exceeds 2500 s (fig3_6b)"))
    result = CaseResult(
        name=NAME, title=TITLE, comparisons=comps,
        metrics=dict(
            policies=metrics,
            m_PR_total_variation=dict(abrupt=tv_abrupt, interpolated=tv_interp),
            M_sweep_settling_time_s={str(k): v for k, v in sweep_settle.items()},
            M_sweep_settling_time_5pct_s={str(k): v for k, v in sweep_settle5.items()},
            M_crossing_2500s=crossing,
            equilibrium_residual=eq_res,
            surrogate_calibration=dict(
                W_loss_PC=p.W_loss_PC, W_loss_SG=p.W_loss_SG, nu_bar=p.nu_bar, u2_bar=p.u2_bar,
                **{f: getattr(p, f) for f in nm.CALIBRATED_FIELDS},
                published={f: getattr(nm.PUBLISHED, f) for f in nm.CALIBRATED_FIELDS},
                eigenvalues=eig.tolist(),
                published_eigenvalues=np.sort(
                    np.linalg.eigvals(nm.linearization(nm.PUBLISHED)).real).tolist()),
            literal_enthalpy_problem_at_x0=literal,
            n_steps=n_steps, quick=quick,
            all_constraints_met=all(m["constraints_met"] for m in metrics.values()),
        ),
        assumptions=[
            "Plant: documented surrogate (Fazekas et al. 2007 parameters, Paks Unit 3), losses "
            "and neutron kinetics calibrated to the thesis operating point, M_PC, M_SG and m_in "
            "to the thesis's thermal modes -0.001 and -0.05 (docs/npp.md).",
            "Insurge enthalpy of (C.1d) in the mixing form c_pPR m_PR (T_HL − T_PR); the literal "
            "form makes (3.10) with the constraints infeasible at x(0) (see "
            "literal_enthalpy_problem_at_x0).",
            "Scheduling box rho1 = x2 in [-6, 1] K, rho2 = x4 in [-1, 1] K; fifth vertex = the "
            "m_PR <= 0 mode (C.10).",
            "Settling time: first time after which |N - N_bar| <= 0.3 % (2 % of the initial "
            "deviation) for the rest of the run; the 5 % band (0.75 %) is reported too.",
            "Output constraints act on successor states (Kothare): |x1| <= 10 checked for k >= 1.",
            "Before the first update, (3.10) is solved at x0; updates at k = nM, n >= 0; the "
            "previous gain of (3.19) is the gain running during the computation window. The "
            "k = 0 update (x0, F_bar = that gain) reuses the (3.10) solution: it is the "
            "optimum of (3.19) there (exact; docs/mpc.md).",
            "A failed, uncertified or late solve keeps the running gain (recorded as a fault).",
            "SDP scaling: x by [15, 4.8, 1, 1], u by its bounds, gamma by 1000; solved by the "
            "dense IPM on cached LMI data (warm start on gamma), every solution certified, "
            "Clarabel as fallback.",
        ],
        figures=figures,
        timings=dict(total_s=time.perf_counter() - t_start),
    )
    result.write(out_dir)
    return result
