import os

import matplotlib
import numba
import numpy as np
import pytest
from hypothesis import settings

matplotlib.use("Agg")
# CI runs the same generated cases every time (a failure found while developing is kept as a
# regression case with its reproduction blob); local runs keep exploring new ones
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
os.environ.setdefault("MPLBACKEND", "Agg")
# one numba thread per test process: `make test` runs two xdist workers on two cores, and the
# IPM's parallel ranges (lpvctrl.lmi.ipm.block_chunks) have the same arithmetic on one thread;
# tests/test_ipm_parallel.py sets two threads where it checks that
numba.set_num_threads(1)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def plant():
    """The unstable example (4.7.2) as a control-only polytopic model, dt = 1 (MPC tests)."""
    import lpvctrl as lc
    from lpvctrl.cases.data import unstable_system

    s = unstable_system()
    return lc.PolytopicSystem(A=list(s.A), B2=list(s.B2), dt=1.0)


@pytest.fixture
def ipm_results():
    """``attach(mpc)`` → the list that receives every :class:`lpvctrl.lmi.ipm.IPMResult` of a
    :class:`lpvctrl.mpc.PiecewiseMPC`'s dense solves from then on (the solutions; the
    controller itself keeps a warm-start iterate)."""
    def attach(mpc):
        seen = []
        spy = mpc._ipm_solve

        def record(c, blocks, z0, Z0=None):
            seen.append(spy(c, blocks, z0, Z0))
            return seen[-1]

        mpc._ipm_solve = record
        return seen
    return attach


@pytest.fixture
def certify_calls(monkeypatch):
    """``attach(sdp)`` → the list that receives the arguments ``(x, Q̃, Ỹ, γ̃, mv, mvp, F̄)`` of
    every ``sdp.certify`` of a :class:`lpvctrl.mpc.backends.KothareSDP` from then on (the
    original method still answers; restored after the test)."""
    def attach(sdp):
        seen = []
        orig = sdp.certify

        def record(*a):
            seen.append(a)
            return orig(*a)

        monkeypatch.setattr(sdp, "certify", record)
        return seen
    return attach
