"""The first-hour traps of the sign convention: a u = −Kx gain fails fast and says so."""

from __future__ import annotations

import time

import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system


@pytest.fixture(scope="module")
def plant():
    return unstable_system()


@pytest.fixture(scope="module")
def ka(plant):
    return lc.hinf_state_feedback(plant)


def _fails_fast(call):
    t0 = time.perf_counter()
    with pytest.raises(lc.UnstableLoopError, match=r"unstable at vertex \d .*u = −K x") as ei:
        call()
    # one eigenvalue computation per vertex, no SDP or LP (generous bound for a loaded machine)
    assert time.perf_counter() - t0 < 1.0
    return ei.value


def test_wrong_sign_gain_fails_fast_everywhere(plant, ka):
    wrong = -ka.K  # what a python-control user passes after lqr/dlqr
    e = _fails_fast(lambda: lc.l2_gain(plant, wrong))
    assert isinstance(e, lc.InfeasibleError) and isinstance(e, lc.ArgumentError)
    assert e.radius > 1.0 and 0 <= e.vertex < plant.n_vertices
    # the reported radius is the one numpy finds
    v = plant.vertex(e.vertex)
    assert e.radius == pytest.approx(max(abs(np.linalg.eigvals(v.A + v.B2 @ wrong))))
    _fails_fast(lambda: lc.max_d_invariant_set(plant, wrong, X=UNSTABLE_X, U=UNSTABLE_U,
                                               W=UNSTABLE_W))
    _fails_fast(lambda: lc.InterpolatingController(plant, [ka.K, wrong], X=UNSTABLE_X,
                                                   U=UNSTABLE_U, W=UNSTABLE_W, lam=5.0))


def test_the_right_gain_is_not_refused(plant, ka):
    assert lc.l2_gain(plant, ka.K) == pytest.approx(ka.gamma, rel=1e-4)
    lc.systems.check_loop_stable(plant, ka.K)


def test_an_unstable_gain_without_a_stable_flip_gets_the_plain_hint(plant):
    K = np.zeros((1, 2))  # the open loop of the unstable example: neither 0 nor −0 helps
    with pytest.raises(lc.UnstableLoopError, match="is the sign right") as ei:
        lc.l2_gain(plant, K)
    assert "did you pass" not in str(ei.value)


def test_continuous_time_uses_the_real_parts():
    A = np.array([[0.0, 1.0], [-1.0, -0.2]])
    sys = lc.PolytopicSystem(A=[A], B2=[np.array([[0.0], [1.0]])], dt=None)
    with pytest.raises(lc.UnstableLoopError, match="largest real part"):
        lc.systems.check_loop_stable(sys, np.array([[0.0, 2.0]]))
    lc.systems.check_loop_stable(sys, np.array([[-1.0, -1.0]]))
