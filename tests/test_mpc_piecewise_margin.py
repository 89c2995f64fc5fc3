"""The margin ``M ⪰ margin·I`` of the piecewise MPC's SDP (3.31): what it costs γ, and its ladder.

The margin keeps the solver's point strictly inside the cone for the certificate; it is
absolute, and it costs γ̂ ``margin·Σ_j tr Z_j`` (the dual's sensitivity to it). On a state of
the vehicle case's benchmark loops one (3.31c) of another transition is nearly singular
(``Σ tr Z ≈ 1.6e5``): the former margin 1e-6 made γ 2.5× the margin-free minimum there.
"""

from __future__ import annotations

import numpy as np
import pytest

from lpvctrl.errors import InfeasibleError
from lpvctrl.lmi.ipm import IPMResult
from lpvctrl.mpc import piecewise as pwm
from lpvctrl.mpc.piecewise import PW_MARGIN, PW_MARGIN_ROBUST

#: A solved state of the benchmark's closed loops (ρ(k−1) in cell 3).
X_THIN = np.array([-0.06156403, -0.0092913, 0.70214647])
ELL_THIN = 3


def _margin_cost(res: IPMResult, blocks, margin: float) -> float:
    """``margin·Σ_j tr Z_j / γ̂``: the first-order cost of the margin on the objective."""
    tr = sum(np.trace(res.Z[blocks.offsets[j]:blocks.offsets[j + 1]].reshape(n, n))
             for j, n in enumerate(blocks.sizes))
    return margin * tr / abs(res.pobj)


@pytest.fixture(scope="module")
def vehicle_reference():
    """Clarabel at a margin of 1e-10: the margin-free minimum to ~1e-6 (1e-11 moves it
    2e-6)."""
    from lpvctrl.cases import vehicle_yaw as vy

    return vy.make_controller(backend="cvxpy", margin=1e-10).solve(X_THIN, ELL_THIN).gamma


def test_default_margin_is_within_1e3_of_the_margin_free_minimum(vehicle_reference,
                                                                 monkeypatch):
    from lpvctrl.cases import vehicle_yaw as vy

    ref = vehicle_reference
    for backend in ("ipm", "cvxpy"):
        sol = vy.make_controller(backend=backend).solve(X_THIN, ELL_THIN)
        assert sol.certificate.ok and sol.margin == PW_MARGIN
        assert ref * (1 - 1e-5) <= sol.gamma <= ref * (1 + 1e-3), (backend, sol.gamma, ref)
    # the dual says the same, independently: the margin's cost on γ̂ (before: all of it)
    seen = {}
    orig = pwm.PiecewiseMPC._ipm_solve

    def spy(c, blocks, z0, Z0=None):
        res = orig(c, blocks, z0, Z0)
        seen["cost"] = _margin_cost(res, blocks, seen["m"])
        return res

    monkeypatch.setattr(pwm.PiecewiseMPC, "_ipm_solve", staticmethod(spy))
    for m, lo, hi in ((PW_MARGIN, 0.0, 1e-3), (PW_MARGIN_ROBUST, 0.5, 1.0 + 1e-6)):
        seen["m"] = m
        sol = vy.make_controller(backend="ipm", margin=m).solve(X_THIN, ELL_THIN)
        assert lo <= seen["cost"] <= hi, (m, seen["cost"])
        if m == PW_MARGIN_ROBUST:   # the former default: γ 2.5× the minimum
            assert sol.certificate.ok and sol.gamma >= 2.0 * ref


def test_ipm_goes_on_to_the_robust_margin(monkeypatch):
    """No point solved at ``margin`` certifies (simulated): the IPM tries the robust margin,
    warm and cold, before the cvxpy fallback; the answer says which margin it solved."""
    from test_mpc_piecewise_ipm import _pair

    ipm, ref = _pair()
    margins = []
    orig_blocks = ipm._dense.blocks

    def blocks(*a):
        margins.append(a[-1])
        return orig_blocks(*a)

    orig = ipm._ipm_solve

    def failing(c, blk, z0, Z0=None):
        if margins[-1] == PW_MARGIN:
            return IPMResult(np.full(c.size, np.nan), "numerical", 3)
        return orig(c, blk, z0, Z0)

    monkeypatch.setattr(ipm._dense, "blocks", blocks)
    monkeypatch.setattr(ipm, "_ipm_solve", failing)
    x = np.array([0.4, -0.2])
    ipm.solve(np.array([0.5, -0.25]), 0)          # a previous point: a warm start exists
    margins.clear()
    ipm.ipm_log.clear()
    sol = ipm.solve(x, 0)
    assert margins[:3] == [PW_MARGIN, PW_MARGIN, PW_MARGIN_ROBUST]
    assert sol.solver == "IPM" and sol.margin == PW_MARGIN_ROBUST and ipm.margin_used == sol.margin
    assert sol.certificate.ok and ipm.n_fallbacks == 0
    assert len(ipm.ipm_log) == 2 and all("numerical" in m for m in ipm.ipm_log)
    # robust but not tight: above the default margin's γ at the same state
    assert sol.gamma >= ref.solve(x, 0).gamma * (1 - 1e-4)


def test_cvxpy_ladder_goes_on_to_the_robust_margin(monkeypatch):
    from test_mpc_piecewise_ipm import _pair

    _, ref = _pair()
    tried = []
    orig = pwm.solve_verified

    def refuse_small(problem, check, **kw):
        tried.append(float(ref.m_par.value))
        if ref.m_par.value < PW_MARGIN_ROBUST:
            raise InfeasibleError("refused (test)", status="optimal")
        return orig(problem, check, **kw)

    monkeypatch.setattr(pwm, "solve_verified", refuse_small)
    sol = ref.solve(np.array([0.4, -0.2]), 1)
    n = len(ref._attempt_opts)
    assert tried == [PW_MARGIN] * n + [PW_MARGIN_ROBUST]
    assert sol.margin == PW_MARGIN_ROBUST and sol.certificate.ok
    # every attempt refused: the error of the last one, nothing returned
    def refuse(problem, check, **kw):
        raise InfeasibleError("refused (test)", status="optimal")

    monkeypatch.setattr(pwm, "solve_verified", refuse)
    with pytest.raises(InfeasibleError, match="refused"):
        ref.solve(np.array([0.4, -0.2]), 1)


def test_a_margin_at_or_above_the_robust_one_has_no_ladder():
    from test_mpc_piecewise_ipm import make_sys

    mpc = pwm.PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), 1.0, margin=1e-5)
    assert mpc.margins == (1e-5,)
    mpc = pwm.PiecewiseMPC(make_sys(), np.eye(2), np.array([[0.1]]), 1.0)
    assert mpc.margins == (PW_MARGIN, PW_MARGIN_ROBUST)
