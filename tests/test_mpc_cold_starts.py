"""PiecewiseMPC.prepare_cold_starts: a run's first IPM solve starts from an off-line template.

The table holds, per cell, the kept iterates of certified off-line solves at template states;
a solve without a previous sample (or after a jump of the state's norm) starts from the
nearest one. Only the start changes: every answer is still certified and equal to
Clarabel's at the same state, a reset controller repeats a fresh one's iterates, and a bad
argument is an error naming it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError, DimensionError, LpvError
from lpvctrl.mpc import piecewise as pwm
from lpvctrl.mpc.cold_starts import ColdStartTable, start_distance, template_directions
from test_mpc_piecewise_ipm import GAMMA_RTOL, _pair

#: States of the first solves (inside the feasible region of both cells, three sizes).
FIRST = ([0.8, -0.3], [-0.05, 0.4], [0.3, 0.35], [-0.6, -0.1], [0.02, -0.01])


def _record_starts(ctl, monkeypatch) -> list:
    """The ``z0`` of every dense IPM solve of ``ctl`` from then on (``None``: cold)."""
    starts = []
    orig = ctl._ipm_solve

    def spy(c, blocks, z0, Z0=None):
        starts.append(z0)
        return orig(c, blocks, z0, Z0)

    monkeypatch.setattr(ctl, "_ipm_solve", spy)
    return starts


@pytest.fixture(scope="module")
def prepared():
    ipm, ref = _pair()
    table = ipm.prepare_cold_starts(scales=(0.05, 0.3, 1.0))
    return ipm, ref, table


def test_template_directions_are_unit_and_cover_the_axes():
    for nx in (1, 2, 3, 5):
        d = template_directions(nx)
        assert d.shape == (max(2, 2 * nx * nx), nx)
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-15)
        for i in range(nx):   # ±e_i among them
            assert np.any(np.all(d == np.eye(nx)[i], axis=1))
            assert np.any(np.all(d == -np.eye(nx)[i], axis=1))
        assert len({tuple(r) for r in d.round(12)}) == d.shape[0]


def test_nearest_is_the_direction_first_then_the_scale():
    t = ColdStartTable(2)
    e1, e2 = np.eye(2)
    for s, tag in ((0.1, 1.0), (1.0, 2.0), (10.0, 3.0)):
        t.add(0, e1, s, np.full(3, tag), None)
    t.add(0, e2, 1.0, np.full(3, 9.0), np.ones(4))
    assert len(t) == 4 and t.nearest(1, e1, 1.0) is None
    z, Z, s_t, d = t.nearest(0, np.array([0.9, 0.1]) / np.hypot(0.9, 0.1), 0.2)
    assert (z[0], Z, s_t) == (1.0, None, 0.1) and np.array_equal(d, e1)
    assert t.nearest(0, e1, 4.0)[2] == 10.0      # |log(4/10)| < |log(4/1)|
    assert t.nearest(0, np.array([0.1, 0.9]) / np.hypot(0.1, 0.9), 100.0)[0][0] == 9.0
    assert start_distance(e1, 2.0, e1, 2.0) == 0.0
    assert start_distance(e1, 2.0, e2, 2.0) == pytest.approx(1.0)
    assert start_distance(e1, 2.0, e1, 2.0 * np.e) == pytest.approx(1.0)


def test_prepare_fills_every_cell_with_certified_solves(prepared):
    ipm, _, table = prepared
    n_dir = template_directions(2).shape[0]
    assert len(table) + len(table.skipped) == ipm.sys.n_cells * n_dir * 3
    assert len(table) >= 0.9 * ipm.sys.n_cells * n_dir * 3 and table.build_time > 0
    for ell in range(ipm.sys.n_cells):
        assert table.nearest(ell, np.array([1.0, 0.0]), 1.0) is not None
    # the off-line solves leave the run alone: nothing to warm-start from, nothing counted
    fresh, _ = _pair()
    fresh.prepare_cold_starts(scales=(0.3,))
    assert fresh._last_z is None and fresh.n_ipm == 0 and fresh.kept is None
    assert len(fresh.cold_starts) == fresh.sys.n_cells * n_dir


def test_first_solve_starts_from_the_nearest_template(prepared, ipm_results, monkeypatch):
    """After reset every first solve starts from the nearest template (rescaled), is certified
    with Clarabel's γ, and the first solves take fewer iterations than from the cold start."""
    ipm, ref, table = prepared
    cold, _ = _pair()
    seen, seen_cold = ipm_results(ipm), ipm_results(cold)
    starts = _record_starts(ipm, monkeypatch)
    for x in FIRST:
        x = np.array(x)
        for ell in range(ipm.sys.n_cells):
            ipm.reset()
            cold.reset()
            a, b = ipm.solve(x, ell), ref.solve(x, ell)
            cold.solve(x, ell)
            assert a.certificate.ok and abs(a.gamma - b.gamma) <= GAMMA_RTOL * b.gamma
            s = float(np.linalg.norm(x))
            z_t, _, s_t, _ = table.nearest(ell, x / s, s)
            np.testing.assert_allclose(starts[-1], (s_t / s) ** 2 * z_t, rtol=1e-12)
    its = sum(r.iterations for r in seen[-len(FIRST) * 2:])
    its_cold = sum(r.iterations for r in seen_cold[-len(FIRST) * 2:])
    assert its < its_cold


def test_reset_keeps_the_table_and_repeats_a_fresh_run(prepared):
    """The table belongs to the design: a reset prepared controller repeats the iterates of a
    fresh one prepared the same way, sample by sample."""
    ipm, _, table = prepared
    fresh, _ = _pair()
    fresh.prepare_cold_starts(scales=(0.05, 0.3, 1.0))

    def run(ctl):
        ctl.reset()
        x, out = np.array([0.7, -0.2]), []
        for k in range(4):
            u = ctl.step(x, rho=0.5 + 0.3 * k)
            out.append((ctl.last.u.copy(), ctl.kept.gamma))
            A, B = ctl.sys.evaluate([0.5 + 0.3 * k], ctl.cell_prev)
            x = A @ x + B @ u
        return out

    assert ipm.cold_starts is table
    for (ua, ga), (ub, gb) in zip(run(ipm), run(fresh), strict=True):
        np.testing.assert_array_equal(ua, ub)
        assert ga == gb
    assert ipm.cold_starts is table


def test_a_jump_of_the_state_norm_starts_from_the_template(prepared, monkeypatch):
    """After a solve near the origin, a state COLD_START_JUMP times larger starts from its
    template; a state of about the same size from the previous iterate."""
    ipm, ref, table = prepared
    starts = _record_starts(ipm, monkeypatch)
    ipm.reset()
    small = np.array([0.01, -0.005])
    ipm.solve(small, 0)
    last_z, last_s = ipm._last_z.copy(), ipm._last_s
    near = 1.3 * small
    ipm.solve(near, 0)
    s = float(np.linalg.norm(near))
    np.testing.assert_allclose(starts[-1], (last_s / s) ** 2 * last_z, rtol=1e-12)
    big = np.array([0.8, -0.3])
    assert np.linalg.norm(big) / s > pwm.COLD_START_JUMP
    sol = ipm.solve(big, 0)
    s = float(np.linalg.norm(big))
    z_t, _, s_t, _ = table.nearest(0, big / s, s)
    np.testing.assert_allclose(starts[-1], (s_t / s) ** 2 * z_t, rtol=1e-12)
    want = ref.solve(big, 0)
    assert sol.certificate.ok and abs(sol.gamma - want.gamma) <= GAMMA_RTOL * want.gamma


def test_prepare_needs_the_ipm():
    _, ref = _pair()
    with pytest.raises(ArgumentError, match="backend='ipm'"):
        ref.prepare_cold_starts()


BAD_SCALES = [0.0, -1.0, [1.0, 0.0], np.nan, np.inf, [], "1", True, [1.0, 2j], None,
              1e-300, 1e300, [[1.0, 2.0], [3.0, 4.0]]]


@pytest.mark.parametrize("scales", BAD_SCALES, ids=repr)
def test_bad_scales_are_named(scales):
    ipm, _ = _pair()
    with pytest.raises(LpvError, match="scales"):
        ipm.prepare_cold_starts(scales=scales)
    assert ipm.cold_starts is None


@pytest.mark.parametrize("directions", [np.zeros((1, 2)), np.ones((2, 3)), [[1.0, np.nan]],
                                        np.zeros((0, 2)), "x", [[1.0, 0.0], [0.0, 0.0]]],
                         ids=repr)
def test_bad_directions_are_named(directions):
    ipm, _ = _pair()
    with pytest.raises(DimensionError, match="directions"):
        ipm.prepare_cold_starts(directions=directions)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.text(),
                 st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
                 st.complex_numbers()))
def test_hostile_scales(scales):
    """A scale list is accepted only as finite reals in [STATE_SCALE_MIN, 1/STATE_SCALE_MIN]
    (the piecewise MPC's and the robust MPC's bounds are the same); everything else is an
    LpvError naming ``scales`` — checked before any solve, the table left as it was."""
    sc = np.atleast_1d(np.asarray(scales, dtype=object)) if not isinstance(scales, str) else None
    ok = (sc is not None and sc.size > 0 and not isinstance(scales, bool)
          and all(isinstance(v, float) and np.isfinite(v)
                  and pwm.STATE_SCALE_MIN <= v <= 1.0 / pwm.STATE_SCALE_MIN for v in sc))
    if ok:
        return   # valid: a real solve per template, exercised by the tests above
    for ctl in _hostile_ctls():
        with pytest.raises(LpvError, match="scales"):
            ctl.prepare_cold_starts(scales=scales, directions=[[1.0, 0.0]])
        assert ctl.cold_starts is None


_HOSTILE: list = []


def _hostile_ctls():
    if not _HOSTILE:
        _HOSTILE.extend([_pair()[0], _robust()])
    return _HOSTILE


# ---------------------------------------------------------------- RobustMPC (3.10)
def _robust(**kw):
    import lpvctrl as lc
    from lpvctrl.mpc import RobustMPC

    A = [np.array([[1.0, 0.1], [0.0, 0.99]]), np.array([[1.0, 0.12], [0.0, 1.02]])]
    B = [np.array([[0.0], [0.1]]), np.array([[0.0], [0.12]])]
    plant = lc.PolytopicSystem(A=A, B2=B, dt=1.0)
    return RobustMPC(plant, np.eye(2), np.array([[0.1]]), u_max=1.0, y_max=[3.0],
                     C_y=[[1.0, 0.0]], x_scale=[2.0, 1.0], **kw)


def _spy_solve_lmi(monkeypatch):
    from lpvctrl.mpc import kothare as km

    calls = []
    orig = km.solve_lmi

    def spy(c, blocks, **kw):
        res = orig(c, blocks, **kw)
        calls.append((kw.get("z0"), res))
        return res

    monkeypatch.setattr(km, "solve_lmi", spy)
    return calls


def test_robust_reset_starts_from_the_nearest_template(monkeypatch):
    """RobustMPC.prepare_cold_starts: reset's solve starts from the template nearest in
    direction then scale of the scaled state x̃ = x/Dx (rescaled), is certified with the
    cvxpy backend's γ, and a reset controller repeats a fresh prepared one."""
    mpc, ref = _robust(), _robust(backend="cvxpy")
    table = mpc.prepare_cold_starts(scales=(0.3, 1.0))
    assert len(table) + len(table.skipped) == template_directions(2).shape[0] * 2
    assert len(table) >= 10 and mpc._last_ipm is None
    calls = _spy_solve_lmi(monkeypatch)
    for x in ([1.2, 0.3], [-0.5, 0.6], [0.1, -0.05]):
        x = np.array(x)
        sol = mpc.reset(x)
        want = ref.solve(x)
        assert sol.certificate.ok and sol.solver == "IPM"
        assert sol.gamma == pytest.approx(want.gamma, rel=1e-5)
        xs = x / mpc.problem.Dx
        s = float(np.linalg.norm(xs))
        z_t, _, s_t, _ = table.nearest(0, xs / s, s)
        np.testing.assert_allclose(calls[0][0], (s_t / s) ** 2 * z_t, rtol=1e-12)
        calls.clear()
    # reset does not warm-start from the previous run: the same iterates as a fresh one
    fresh = _robust()
    fresh.prepare_cold_starts(scales=(0.3, 1.0))
    x = np.array([0.8, -0.2])
    a, b = mpc.reset(x), fresh.reset(x)
    np.testing.assert_array_equal(a.F, b.F)
    assert a.gamma == b.gamma


def test_robust_reset_is_cold_without_templates(monkeypatch):
    mpc = _robust()
    mpc.reset(np.array([1.0, 0.2]))
    calls = _spy_solve_lmi(monkeypatch)
    mpc.step(np.array([0.9, 0.1]))        # a warm step
    assert calls[0][0] is not None
    calls.clear()
    mpc.reset(np.array([-0.7, 0.4]))      # a new run: cold
    assert calls[0][0] is None


def test_robust_jump_takes_the_template(monkeypatch):
    """A state whose scaled norm is COLD_START_JUMP times the previous one starts from its
    template; a nearby state from the previous point; prepare leaves the run's point alone."""
    mpc = _robust()
    small = np.array([0.02, -0.01])
    mpc.reset(small)
    last = mpc._last_ipm
    table = mpc.prepare_cold_starts(scales=(1.0,))
    assert mpc._last_ipm is last
    calls = _spy_solve_lmi(monkeypatch)
    near = 1.2 * small
    mpc.solve(near)
    s = float(np.linalg.norm(near / mpc.problem.Dx))
    np.testing.assert_allclose(calls[0][0], (last[2] / s) ** 2 * last[0], rtol=1e-12)
    calls.clear()
    big = np.array([1.2, 0.3])
    xs = big / mpc.problem.Dx
    s = float(np.linalg.norm(xs))
    assert s / mpc._last_ipm[2] > pwm.COLD_START_JUMP
    sol = mpc.solve(big)
    z_t, _, s_t, _ = table.nearest(0, xs / s, s)
    np.testing.assert_allclose(calls[0][0], (s_t / s) ** 2 * z_t, rtol=1e-12)
    assert sol.certificate.ok


def test_robust_prepare_arguments():
    from lpvctrl.mpc.multirate import MultirateMPC

    with pytest.raises(ArgumentError, match="backend='ipm'"):
        _robust(backend="cvxpy").prepare_cold_starts()
    ctl = MultirateMPC(_robust().sys, np.eye(2), np.array([[0.1]]), M=2, ell=1, u_max=1.0)
    with pytest.raises(ArgumentError, match="3.19"):
        ctl.update_mpc.prepare_cold_starts()
    mpc = _robust()
    for bad in (0.0, [np.nan], "1", [], True, 1e-200):
        with pytest.raises(LpvError, match="scales"):
            mpc.prepare_cold_starts(scales=bad)
    with pytest.raises(DimensionError, match="directions"):
        mpc.prepare_cold_starts(directions=[[0.0, 0.0]])
    assert mpc.cold_starts is None


def test_infeasible_templates_are_skipped_and_the_solve_starts_cold(monkeypatch):
    """Template states outside the region where (3.31) is feasible are recorded as skipped,
    not kept; with no template in its cell a first solve starts cold and is certified."""
    ipm, _ = _pair()
    table = ipm.prepare_cold_starts(scales=(1e3,))
    n_dir = template_directions(2).shape[0]
    assert len(table) == 0 and len(table.skipped) == ipm.sys.n_cells * n_dir
    assert all(np.linalg.norm(x) == pytest.approx(1e3) for _, x in table.skipped)
    starts = _record_starts(ipm, monkeypatch)
    sol = ipm.solve(np.array([0.3, -0.2]), 0)
    assert sol.certificate.ok and starts[0] is None
