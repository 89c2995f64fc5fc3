"""Case 4.7.2 (unstable LPV plant): designs, sets and claims of the thesis (quick settings)."""

import numpy as np
import pytest

from lpvctrl.cases import unstable_lpv
from lpvctrl.cases.data import THESIS, UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.cases.interpolation_study import design_study, random_check, simulate_study


@pytest.fixture(scope="module")
def study():
    st = design_study(unstable_system(), UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, unstable_lpv.X0,
                      unstable_lpv.M_CONTROLLERS, unstable_lpv.LAMBDA, maxfev=40,
                      gamma_b_max=unstable_lpv.GAMMA_B_MAX)
    d, w = unstable_lpv.signals()
    simulate_study(st, d, w)
    return st


def test_gamma_a_matches_thesis(study):
    assert study.Ka.gamma == pytest.approx(THESIS["unstable-lpv"]["gamma_a"], rel=0.005)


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
    rnd = random_check(study, n_seq=1000, horizon=60, seed=2)
    for r in rnd.values():
        assert r["failures"] == 0 and r["max_violation"] <= 1e-9
