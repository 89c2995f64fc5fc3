"""Case vehicle-yaw (thesis 3.5.2): model, scenario, quick reproduction."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.signal import cont2discrete

from lpvctrl.cases import vehicle_yaw as vy
from lpvctrl.errors import ArgumentError, NotInSetError, SolverError


def test_coefficients_match_thesis_244():
    # (2.44) prints the nominal coefficients of the same vehicle
    c = vy.coefficients()
    ref = dict(a11=-147.1481, a12=0.0645, a21=0.0123, a22=-147.1494, b1=66.2026, b2=31.9835)
    for k, v in ref.items():
        assert c[k] == pytest.approx(v, abs=1e-4), k


def test_css_model_corners_and_adjacency():
    pw = vy.css_model()
    assert pw.n_cells == 5
    assert len(pw.transitions) == 13
    assert (0, 2) not in pw.transitions and (2, 1) in pw.transitions
    for p, A, B in zip(pw.partition.points[:, 0], pw.A_corner, pw.B_corner, strict=True):
        Ac, Bc = vy.continuous_model(p)
        Ad, Bd, *_ = cont2discrete((Ac, Bc, np.eye(3), np.zeros((3, 1))), vy.TS, method="zoh")
        np.testing.assert_allclose(A, Ad, atol=1e-12)
        np.testing.assert_allclose(B, Bd, atol=1e-12)
    # first column of Ac is zero: e = x − [y_ref, 0, 0] has the same dynamics
    np.testing.assert_allclose(pw.A_corner[0][:, 0], [1.0, 0.0, 0.0], atol=1e-14)
    unc = pw.uncertainty
    assert unc.blocks == (1, 1, 1)
    np.testing.assert_allclose(unc.Cq, vy.unc_scale_of(vy.READING) * vy.CQ)


def test_default_model_is_the_covering_reading():
    # (3.61)'s rule on our CSS model: Bp as printed, σ·(Cq, Dqu) with the smallest σ whose
    # model bounds the true ±10 %/CSS deviation on every entry it models
    assert vy.READING == "cover"
    sig = vy.unc_scale_of("cover")
    assert sig == vy.covering_scale()
    assert 0.5 < sig < 0.797         # above the old ad-hoc 0.5, below σ* of the literal data
    cov = vy.uncertainty_coverage("cover")
    assert 1.0 <= cov["modelled_ratio_min"] <= 1.0 + 2e-3     # covers, and only just
    below = vy.uncertainty_coverage(sig * (1 - 2e-3))
    assert below["modelled_ratio_min"] < 1.0                 # a smaller σ no longer covers
    unc = vy.css_model().uncertainty
    np.testing.assert_array_equal(unc.Bp, vy.BP)
    np.testing.assert_allclose(unc.Cq, sig * np.diag([0.0, 0.5, 0.1]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(unc.Dqu, sig * np.array([[0.3], [0.0], [0.0]]), rtol=0,
                               atol=1e-15)
    assert unc.blocks == (1, 1, 1)
    assert vy.make_controller().sys.uncertainty.Cq[1, 1] == pytest.approx(0.5 * sig)


def test_folded_reading_is_the_readings_table_row():
    from lpvctrl.cases.vehicle_readings import reading_model

    assert vy.unc_scale_of("folded-10%") == vy.PARAM_RANGE == 0.1
    unc = vy.css_model("folded-10%").uncertainty
    ref = reading_model("folded-10%").uncertainty      # the readings table's row (a)
    for a in ("Bp", "Cq", "Dqu"):
        np.testing.assert_array_equal(getattr(unc, a), getattr(ref, a))
    assert unc.blocks == ref.blocks == (1, 1, 1)


def test_previous_and_literal_readings_are_selectable():
    np.testing.assert_allclose(vy.css_model("sigma-0.5").uncertainty.Cq, 0.5 * vy.CQ)
    np.testing.assert_allclose(vy.css_model("printed").uncertainty.Dqu, vy.DQU)
    np.testing.assert_allclose(vy.css_model(0.25).uncertainty.Cq, 0.25 * vy.CQ)
    assert vy.css_model(None).uncertainty is None


@pytest.mark.parametrize("bad, msg", [("nope", "reading 'nope' is unknown"),
                                      (float("nan"), "must be finite and > 0"),
                                      (-0.1, "must be finite and > 0"),
                                      (0.0, "must be finite and > 0"),
                                      (True, "reading must be a name"),
                                      ([0.1], "reading must be a name")])
def test_bad_reading_is_rejected(bad, msg):
    with pytest.raises(ArgumentError, match=msg):
        vy.css_model(bad)


def test_run_rejects_the_literal_and_unknown_readings(tmp_path):
    with pytest.raises(ArgumentError, match="'printed' makes \\(3.31c\\) infeasible"):
        vy.run(tmp_path, quick=True, reading="printed")
    with pytest.raises(ArgumentError, match="reading must be one of"):
        vy.run(tmp_path, quick=True, reading=0.1)
    assert not (tmp_path / "summary.json").exists()


def test_default_reading_is_certified_feasible_at_x0_and_the_first_step():
    # (3.31) with (3.42), |δ| ≤ 0.6981, on the default model: a certified solve at the
    # thesis's x0 and at the error right after the 180° step, in the cell of v(0) = 8 m/s
    mpc = vy.make_controller()
    ell = int(mpc.sys.partition.locate([float(vy.velocity(0.0))]))
    for x in (vy.X0, vy.X0 - np.array([np.pi, 0.0, 0.0])):
        sol = mpc.solve(np.array(x, dtype=float), ell)
        assert sol.certificate.ok
        assert np.isfinite(sol.gamma) and sol.gamma > 0
        # the input (3.29) of every gain of the cell ℓ honours the bound (3.42)
        us = [F @ np.asarray(x) for (i, _), F in sol.F.items() if i == ell]
        assert us and max(float(np.abs(u).max()) for u in us) <= vy.DELTA_MAX * (1 + 1e-9)


def test_coverage_of_the_readings():
    # the finding documented in docs/vehicle_yaw.md: on the three entries (3.61) makes
    # uncertain, the literal matrices cover the true ±10 %/CSS deviation, the folded ones
    # cover about a tenth of it; no reading covers the r row's ∂r⁺/∂β, ∂r⁺/∂δ entries
    lit, fold = vy.uncertainty_coverage("printed"), vy.uncertainty_coverage("folded-10%")
    assert lit["modelled_ratio_min"] >= 1.0 > 0.5 > fold["modelled_ratio_min"] > 0.05
    assert not lit["covered"] and not fold["covered"]
    np.testing.assert_allclose(fold["model_bound"], 0.1 * lit["model_bound"], atol=1e-15)
    with pytest.raises(ArgumentError, match="reading 'x' is unknown"):
        vy.uncertainty_coverage("x")


def test_profiles_respect_the_adjacency_argument():
    t = np.arange(0, 30.0, vy.TS)
    v = vy.velocity(t)
    assert v.min() >= 8.0 - 1e-12 and v.max() <= 19.5 + 1e-12
    assert np.abs(np.diff(v)).max() < 3.0
    d = np.array([vy.deviations(tt) for tt in t])
    assert np.abs(d).max() <= 0.1 + 1e-12
    steps = vy.scenario()["steps"]
    jumps = np.degrees(np.abs(np.diff([0.0] + [s[1] for s in steps])))
    np.testing.assert_allclose(jumps, [180.0, 90.0, 90.0])


def test_settling_time_definition():
    t = np.arange(11) * vy.TS
    y = np.array([0, 0, 0.5, 0.9, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    st = vy.settling_times(t, y, np.ones(10), [(0.1, 1.0)])
    assert st[0]["settling_time_s"] == pytest.approx(0.3)
    st = vy.settling_times(t, np.zeros(11), np.ones(10), [(0.1, 1.0)])
    assert st[0]["settling_time_s"] is None


def test_single_polytope_box_has_512_vertices():
    box = vy.single_polytope_vertices("box")
    assert len(box) == 512
    pw = vy.css_model(None)
    # every sampled CSS model lies inside the box
    M = np.array([np.hstack([A, B]).ravel() for A, B in box])
    lo, hi = M.min(0), M.max(0)
    for v in np.linspace(4, 20, 23):
        e = np.hstack(pw.evaluate([v])).ravel()
        assert np.all(e >= lo - 1e-12) and np.all(e <= hi + 1e-12)


def test_rho_outside_theta_is_rejected():
    mpc = vy.make_controller()
    with pytest.raises(NotInSetError, match="outside the partition"):
        mpc.step(vy.X0, 25.0)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("vehicle")
    res = vy.run(out, quick=True)
    return out, res


def test_quick_reproduction(quick_run):
    out, res = quick_run
    summary = json.loads((out / "summary.json").read_text())
    m = summary["metrics"]
    # |δ| ≤ 0.6981 never violated, under the ±10 % parameter deviations
    assert m["delta_violations"] == 0
    # the off-line templates of the first solve were built (and timed) before the run
    assert summary["timings"]["cold_starts_s"] > 0
    assert m["max_abs_delta"] <= vy.DELTA_MAX
    assert m["max_abs_delta"] > 0.9 * vy.DELTA_MAX  # the bound is actually reached
    # every reference step settles, with a reported time
    assert m["all_steps_settled"]
    for s in m["settling"]:
        assert s["settling_time_s"] is not None and 0 < s["settling_time_s"] < 5.0
    assert m["final_heading_error_rad"] < 0.02 * np.pi
    # Theorem 3.6 on the LPV model: the bound γ_k never increases
    assert m["gamma_rel_increase_model"]["pairs"] >= 5
    assert m["gamma_rel_increase_model"]["n_increase_above_1e6_rel"] == 0
    assert m["lmi_counts"]["3.31b+3.31c"] == 27
    assert m["uncertainty_scale_search"]["printed_feasible"] is False
    assert m["uncertainty_reading"] == "cover" and m["uncertainty_scale"] == vy.covering_scale()
    assert set(m["uncertainty_coverage_by_reading"]) == set(vy.UNC_READINGS)
    assert any("'cover'" in a for a in summary["assumptions"])
    # (3.61) as printed: the stored Farkas certificate re-checked on today's LMI data
    cert = m["printed_3_61"]["certificate"]["check"]
    assert cert["proof"] is True and cert["B_proof"] >= 1e5
    assert m["single_polytope"]["hull"]["n_vertices"] == 6
    for f in summary["figures"]:
        assert (out / f).stat().st_size > 1000
    assert any("Q1 = diag(1, 0, 0)" in a for a in summary["assumptions"])
    assert summary["all_within_tolerance"]


def test_single_box_polytope_not_certified_near_origin():
    # the thesis's one "large" polytope: plain (3.10)/(3.12) fails even at a 0.01 rad error.
    # Every eighth of its 512 vertices already fails: the box's LMIs include those 64, so
    # it fails too (the whole box is solved by the reproduction, `make run`).
    box = vy.SinglePolytopeMPC(vy.single_polytope_vertices("box")[::8], vy.Q1, vy.R,
                               vy.DELTA_MAX)
    ok, status, gamma = box.feasible([0.01, 0.0, 0.0])
    assert not ok and gamma is None and status
    # while the piecewise design is certified far from the origin
    sol = vy.make_controller().solve([-np.pi, 0.01, 0.1], 1)
    assert sol.certificate.ok


def test_fault_injection_on_vehicle_keeps_input_bound(monkeypatch):
    mpc = vy.make_controller()
    real = mpc.solve
    frng = np.random.default_rng(11)

    def flaky(x, ell):
        # the sample of the 180° reference step always fails (state far outside the kept
        # ellipsoid), and 40 % of the others
        if mpc.kept is not None and (mpc.k == 10 or frng.random() < 0.4):
            raise SolverError("injected fault", status="injected")
        return real(x, ell)

    monkeypatch.setattr(mpc, "solve", flaky)
    sim = vy.simulate(mpc, quick=True)
    kinds = [e.kind for e in sim["events"]]
    assert kinds.count("solver") >= 5 and "outside" in kinds
    assert np.abs(sim["u"]).max() <= vy.DELTA_MAX * (1 + 1e-9)
    st = vy.settling_times(sim["t"], sim["x"][:, 0], sim["yref"], sim["steps"])
    assert all(s["settling_time_s"] is not None for s in st)
