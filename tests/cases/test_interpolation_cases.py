"""Cases 4.7.1 (pressurizer) and 4.7.2 (unstable LPV plant): designs, sets and claims of the
thesis (quick settings), one parametrized module for both examples."""

import numpy as np
import pytest

from lpvctrl.cases import pressurizer, unstable_lpv
from lpvctrl.cases.data import (
    PRESSURIZER_U,
    PRESSURIZER_W,
    PRESSURIZER_X,
    THESIS,
    UNSTABLE_U,
    UNSTABLE_W,
    UNSTABLE_X,
    pressurizer_system,
    unstable_system,
)
from lpvctrl.cases.interpolation_study import design_study, random_check, simulate_study

CASES = {
    "pressurizer": (pressurizer, pressurizer_system, PRESSURIZER_X, PRESSURIZER_U, PRESSURIZER_W),
    "unstable-lpv": (unstable_lpv, unstable_system, UNSTABLE_X, UNSTABLE_U, UNSTABLE_W),
}


@pytest.fixture(scope="module", params=list(CASES))
def study(request):
    mod, make, X, U, W = CASES[request.param]
    st = design_study(make(), X, U, W, mod.X0, mod.M_CONTROLLERS, mod.LAMBDA,
                      gamma_b_max=mod.GAMMA_B_MAX, maxfev=40)
    d, w = mod.signals()
    simulate_study(st, d, w)
    st.case = request.param
    return st


def test_gamma_a_matches_thesis(study):
    assert study.Ka.gamma == pytest.approx(THESIS[study.case]["gamma_a"], rel=0.005)


def test_gamma_hat_below_one_and_lemma44(study):
    assert study.gamma_hat < 1.0
    assert study.Kb.gamma > 1.0                    # Kb alone is "unacceptable"
    assert np.isfinite(study.design.lemma44) and study.design.lemma44 >= study.gamma_hat


def test_regions(study):
    from lpvctrl.interpolation import InterpolatingController

    ic = InterpolatingController(design=study.design, mode="type2")
    assert ic.contains(study.x0)
    assert not study.sets["Sa"].contains(study.x0)
    assert study.areas["S"] >= 2 * study.areas["Sc"]
    assert study.areas["Sb"] > study.areas["Sa"]


def test_documented_run(study):
    for mode in ("type1", "type2", "type3"):
        r = study.sims[mode]
        assert r.max_violation <= 1e-9
        assert r.dissipation.max() <= 1e-7 * max(1.0, r.V[0])
    assert study.sims["type3"].drops
    # Ka alone violates the input constraint from x0 (x0 is outside Sa)
    assert study.sims["Ka"].u_violation > 0


def test_random_sequences(study):
    rnd = random_check(study, n_seq=20, horizon=20, seed=1)
    for r in rnd.values():
        assert r["failures"] == 0 and r["max_violation"] <= 1e-9


@pytest.mark.slow
def test_random_sequences_full(study):
    # the 1000 × 60 campaign of the reproduction runs in `make run` (its summary counts
    # failures); the suite keeps a 200-sequence sample of it
    rnd = random_check(study, n_seq=200, horizon=60, seed=2)
    for r in rnd.values():
        assert r["failures"] == 0 and r["max_violation"] <= 1e-9


def test_ka_alone_needs_large_input(study):
    """Thesis (pressurizer): Ka alone needs u0 = 90.4 at x0 = [−1, −1] (|u| ≤ 1.7)."""
    if "u0_Ka" not in THESIS[study.case]:
        pytest.skip("the thesis gives u0 of Ka alone for the pressurizer only")
    u0 = float((study.Ka.K @ study.x0)[0])
    assert u0 == pytest.approx(THESIS[study.case]["u0_Ka"], rel=0.01)
