"""The IPM's per-block stages on ranges of blocks in parallel (lmi/_kernels.py ``_par_*``,
lmi/ipm.py ``block_chunks``): the same arithmetic on one thread or two, the same optimum as
the one-range solve and Clarabel, a partition that balances the work, and a forked process
that still solves."""

import json
import os

import cvxpy as cp
import numba
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError
from lpvctrl.lmi import _kernels as kern
from lpvctrl.lmi import ipm


@pytest.fixture
def threads():
    """``threads(n)`` sets numba's thread count for the test (restored after it)."""
    before = numba.get_num_threads()
    yield lambda n: numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(before)


@pytest.fixture
def serial():
    """``serial(flag)``: the IPM's parallel path off (True) or on (False), restored after."""
    before = ipm.set_parallel(False)
    yield lambda flag: ipm.set_parallel(not flag)
    ipm.set_parallel(before)


def _sparse_sym(rng, n):
    """``sym(u vᵀ)`` with two-entry ``u``, ``v`` (the low-rank F_p of the MPC) or a dense
    symmetric matrix, at random."""
    if rng.random() < 0.7:
        u, v = np.zeros(n), np.zeros(n)
        u[rng.choice(n, 2, replace=False)] = rng.normal(size=2)
        v[rng.choice(n, 2, replace=False)] = rng.normal(size=2)
        return np.outer(u, v) + np.outer(v, u)
    M = rng.normal(size=(n, n))
    return 0.5 * (M + M.T)


def _add_box(F0, Fp, P, bound=3.0):
    """Append ``|z_p| ≤ bound`` as 1×1 blocks (the SDPs bounded)."""
    for p in range(P):
        for sign in (1.0, -1.0):
            F0.append(np.array([[bound]]))
            e = np.zeros((P, 1, 1))
            e[p] = sign
            Fp.append(e)


def _many_blocks(seed, J=40, P=50, per_block=24):
    """min cᵀz s.t. I + Σ z_p F_jp ⪰ 0 on ``J`` blocks of sizes 6–11, each touched by
    ``per_block`` of the ``P`` variables, and |z_p| ≤ 3: an SDP above the parallel threshold."""
    rng = np.random.default_rng(seed)
    sizes = rng.integers(6, 12, size=J)
    F0 = [np.eye(n) for n in sizes]
    Fp = []
    for n in sizes:
        A = np.zeros((P, n, n))
        for p in rng.choice(P, per_block, replace=False):
            A[p] = _sparse_sym(rng, n)
        Fp.append(A)
    _add_box(F0, Fp, P)
    return rng.normal(size=P), F0, Fp


def _solve(c, F0, Fp, **kw):
    return ipm.solve_lmi(c, ipm.pack_blocks(F0, Fp), **kw)


def _same(a, b):
    """Bit for bit the same solve."""
    return (a.status == b.status and a.iterations == b.iterations
            and np.array_equal(a.z, b.z) and np.array_equal(a.Z, b.Z)
            and a.history == b.history)


@pytest.mark.parametrize("seed", range(3))
def test_two_ranges_give_the_same_solve_on_one_thread_or_two(seed, threads, serial):
    c, F0, Fp = _many_blocks(seed)
    blocks = ipm.pack_blocks(F0, Fp)
    assert ipm._cached(blocks)[2].size == ipm.PARALLEL_CHUNKS + 1    # above the threshold
    serial(False)
    threads(1)
    one = _solve(c, F0, Fp)
    threads(2)
    two = _solve(c, F0, Fp)
    assert one.status == "optimal"
    assert _same(one, two)
    # the one-range solve is the same method with another rounding: the same optimum
    serial(True)
    ref = _solve(c, F0, Fp)
    assert ref.status == "optimal"
    assert abs(ref.iterations - one.iterations) <= 1
    assert c @ one.z == pytest.approx(c @ ref.z, rel=1e-7, abs=1e-9)


def test_two_ranges_match_clarabel(threads, serial):
    c, F0, Fp = _many_blocks(8)
    serial(False)
    threads(2)
    res = _solve(c, F0, Fp)
    z = cp.Variable(c.size)
    cons = [A0 + sum(z[p] * A[p] for p in range(c.size) if np.any(A[p])) >> 0
            if A0.shape[0] > 1 else A0 + sum(z[p] * A[p] for p in range(c.size)) >= 0
            for A0, A in zip(F0, Fp, strict=True)]
    prob = cp.Problem(cp.Minimize(c @ z), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal" and res.status == "optimal"
    assert c @ res.z == pytest.approx(prob.value, rel=1e-6)
    for A0, A in zip(F0, Fp, strict=True):    # feasible in the original blocks
        assert np.linalg.eigvalsh(A0 + np.tensordot(res.z, A, axes=1))[0] >= -1e-8


def test_parallel_stages_equal_their_ranges(threads):
    """``_par_nt`` (NT scaling) and the step lengths of ``_steps_of`` on two ranges, on two
    threads, equal :func:`_nt_range` and :func:`_steps` over all blocks bit for bit."""
    threads(2)
    rng = np.random.default_rng(3)
    sizes = rng.integers(1, 12, size=20).astype(np.int64)
    offs = np.r_[0, np.cumsum(sizes ** 2)].astype(np.int64)
    loff = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    N, nl = int(offs[-1]), int(loff[-1])

    def spd(n):
        M = rng.normal(size=(n, n))
        return (M @ M.T + n * np.eye(n)).ravel()

    S = np.concatenate([spd(n) for n in sizes])
    Z = np.concatenate([spd(n) for n in sizes])
    cb = np.array([0, 9, 20], dtype=np.int64)
    nmax = int(sizes.max())
    out = []
    for par in (False, True):
        R, Ri, RiT, lam = np.empty(N), np.empty(N), np.empty(N), np.empty(nl)
        W = np.empty((2, kern._padded(5 * nmax * nmax)))
        V = np.empty((2, kern._padded(4 * nmax)))
        if par:
            ok = np.empty(2, dtype=np.bool_)
            kern._par_nt(cb, S, Z, R, Ri, RiT, lam, offs, sizes, loff, W, V, ok, True)
            ok = bool(ok.all())
        else:
            ok = kern._nt_range(0, 20, S, Z, R, Ri, RiT, lam, offs, sizes, loff, W[0], V[0],
                                True)
        assert ok
        out.append((R, Ri, RiT, lam))
    for a, b in zip(*out, strict=True):
        assert np.array_equal(a, b)
    # without R (the exact updates never read it): the same R⁻¹, R⁻ᵀ and λ, R left alone
    R2, Ri2, RiT2, lam2 = np.full(N, 7.0), np.empty(N), np.empty(N), np.empty(nl)
    assert kern._nt_range(0, 20, S, Z, R2, Ri2, RiT2, lam2, offs, sizes, loff, W[0], V[0],
                          False)
    for a, b in zip((Ri2, RiT2, lam2), out[0][1:], strict=True):
        assert np.array_equal(a, b)
    assert np.all(R2 == 7.0)
    R, Ri, RiT, lam = out[0]
    for k in range(20):       # against the NT definition in numpy, block by block
        n = sizes[k]
        Sk, Zk = (X[offs[k]:offs[k + 1]].reshape(n, n) for X in (S, Z))
        Rk = R[offs[k]:offs[k + 1]].reshape(n, n)
        L = np.linalg.cholesky(Sk)
        lk = lam[loff[k]:loff[k + 1]]
        assert np.allclose(lk, np.sqrt(np.linalg.eigvalsh(L.T @ Zk @ L)), rtol=1e-10)
        assert np.allclose(Rk.T @ Zk @ Rk, np.diag(lk), atol=1e-9 * lk.max())
    isq = 1.0 / np.sqrt(lam)

    def direction():
        return np.concatenate([(30.0 * (M + M.T)).ravel()
                               for M in (rng.normal(size=(n, n)) for n in sizes)])

    D, E = direction(), direction()
    W = np.empty((2, kern._padded(5 * nmax * nmax)))
    V = np.empty((2, kern._padded(4 * nmax)))
    sw = tuple(np.empty(nmax * nmax) for _ in range(3)) + tuple(np.empty(nmax) for _ in range(4))
    ref = kern._steps_range(0, sizes.size, isq, loff, D, E, offs, sizes, 1.0, sw)
    got = kern._steps_of(cb, isq, loff, D, E, offs, sizes, 1.0, W, V, np.empty(2), np.empty(2))
    assert got == pytest.approx(ref, rel=1e-12)
    assert got[0] < 1.0 and got[1] < 1.0     # both bounded by some block


@settings(max_examples=60, deadline=None)
@given(sizes=st.lists(st.integers(1, 14), min_size=1, max_size=60),
       p=st.lists(st.integers(0, 40), min_size=60, max_size=60),
       min_work=st.sampled_from([0.0, 1e3, 2e5, 1e9]))
def test_block_chunks_balance_the_work(sizes, p, min_work):
    J = len(sizes)
    voff = np.r_[0, np.cumsum(p[:J])]
    cb = ipm.block_chunks(np.array(sizes), voff, min_work=min_work)
    w = ipm.block_work(sizes, voff)
    assert cb[0] == 0 and cb[-1] == J and np.all(np.diff(cb) > 0)
    if J < ipm.PARALLEL_CHUNKS or w.sum() < min_work:
        assert cb.tolist() == [0, J]
        return
    assert cb.size <= ipm.PARALLEL_CHUNKS + 1
    if cb.size == ipm.PARALLEL_CHUNKS + 1:
        # no range exceeds an equal share by more than one block
        share = w.sum() / ipm.PARALLEL_CHUNKS
        for a, b in zip(cb[:-1], cb[1:], strict=True):
            assert w[a:b].sum() <= share + w.max() * (1 + 1e-12)


def test_vehicle_mpc_sdp_is_split_and_small_ones_are_not():
    """The piecewise MPC's SDP (58 blocks) runs on two ranges of about equal work; a 2×2
    LMI on one (below the threshold the parallel regions would cost more than they save)."""
    from lpvctrl.cases.vehicle_yaw import make_controller

    mpc = make_controller(backend="ipm")
    seen = []
    solve = mpc._ipm_solve

    def record(c, blocks, z0, Z0=None):
        seen.append(blocks)
        return solve(c, blocks, z0, Z0)

    mpc._ipm_solve = record
    mpc.step(np.array([0.5, 0.01, 0.1]), 10.0)
    blocks = seen[0]
    cb = ipm._cached(blocks)[2]
    assert cb.size == 3
    w = ipm.block_work(blocks.sizes, ipm._cached(blocks)[0][1])
    assert abs(w[:cb[1]].sum() - w[cb[1]:].sum()) <= w.max()
    small = ipm.pack_blocks([np.eye(2)], [np.eye(2)[None]])
    assert ipm._cached(small)[2].tolist() == [0, 1]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_a_forked_child_solves_on_one_range(threads, serial):
    """GNU OpenMP's threads do not survive a fork (numba aborts the child at a parallel
    region): after the parent used them, a child solves on one range — the parent's
    one-range solve, bit for bit — and exits cleanly."""
    c, F0, Fp = _many_blocks(11)
    serial(False)
    threads(2)
    _solve(c, F0, Fp)                        # the parent's parallel path (threads started)
    layer = ipm.parallel_layer()
    serial(True)
    ref = _solve(c, F0, Fp)
    serial(False)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                             # the child: solve, send, exit without cleanup
        try:
            os.close(r)
            res = _solve(c, F0, Fp)
            head = json.dumps([res.iterations, ipm.parallel_layer()]).encode()
            os.write(w, head + b"\n" + res.z.tobytes())
        finally:
            os._exit(0)
    os.close(w)
    data = b""
    while chunk := os.read(r, 1 << 16):
        data += chunk
    os.close(r)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    head, _, zb = data.partition(b"\n")
    iterations, child_layer = json.loads(head)
    z = np.frombuffer(zb, dtype=float)
    if layer == "omp":
        assert child_layer is None
        assert np.array_equal(z, ref.z) and iterations == ref.iterations
    else:                                    # a fork-safe layer keeps the parallel path
        assert child_layer == layer


@settings(max_examples=40, deadline=None)
@given(value=st.one_of(st.none(), st.integers(), st.floats(), st.text(max_size=3),
                       st.lists(st.booleans(), max_size=2)))
def test_set_parallel_takes_a_boolean_only(value):
    with pytest.raises(ArgumentError, match="enabled"):
        ipm.set_parallel(value)


def test_set_parallel_switches_the_path(serial):
    serial(True)
    assert ipm.parallel_layer() is None
    serial(False)
    assert ipm.parallel_layer() in (None,) + ipm.SAFE_LAYERS


def test_parallel_path_is_off_by_default_and_set_parallel_returns_the_previous_setting():
    """A fresh process solves every SDP on one range (opt-in: the threads' barriers wait for
    the slowest core, docs/lmi.md); ``set_parallel`` returns the setting it replaced."""
    import subprocess
    import sys

    code = ("import numpy as np; from lpvctrl.lmi import ipm; "
            "b = ipm.pack_blocks([np.eye(9)] * 30, [np.ones((40, 9, 9))] * 30); "
            "print(ipm.parallel_layer(), ipm._cached(b)[2].size, ipm._chunks(b).tolist(), "
            "ipm.set_parallel(True), ipm.set_parallel(False))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300).stdout.split()
    assert out == ["None", "3", "[0,", "30]", "False", "True"]


_HOSTILE = st.one_of(st.none(), st.booleans(), st.text(max_size=3), st.complex_numbers(),
                     st.floats(allow_nan=True, allow_infinity=True),
                     st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
                     st.lists(st.integers(-3, 3), max_size=4))


@settings(max_examples=80, deadline=None)
@given(sizes=_HOSTILE, voff=_HOSTILE, n_chunks=st.one_of(st.none(), _HOSTILE),
       min_work=st.one_of(st.none(), _HOSTILE))
# no block at all: it returned the "partition" [0, 0] (found by hypothesis); size-0 blocks too
@example(sizes=[], voff=0.0, n_chunks=None, min_work=None)
@example(sizes=[0, 3], voff=[0, 0, 2], n_chunks=2, min_work=0.0)
def test_block_chunks_refuses_bad_arguments_by_name(sizes, voff, n_chunks, min_work):
    """Whatever it is given, ``block_chunks`` returns a partition of the blocks or raises an
    LpvError naming the argument."""
    from lpvctrl.errors import LpvError

    try:
        cb = ipm.block_chunks(sizes, voff, n_chunks=n_chunks, min_work=min_work)
    except LpvError as exc:
        assert any(name in str(exc) for name in ("sizes", "voff", "n_chunks", "min_work"))
        return
    J = len(np.atleast_1d(sizes))
    assert cb[0] == 0 and cb[-1] == J and np.all(np.diff(cb) > 0)


def test_block_work_names_the_mismatch():
    from lpvctrl.errors import DimensionError

    with pytest.raises(DimensionError, match="voff"):
        ipm.block_work([3, 4], [0, 2])
    with pytest.raises(ArgumentError, match="non-decreasing"):
        ipm.block_work([3, 4], [0, 2, 1])
    with pytest.raises(ArgumentError, match="sizes"):
        ipm.block_work([3.5, 4], [0, 2, 3])
    assert ipm.block_work([3], [0, 2]).tolist() == [6 * 27 + 2 * 9 + 0.25 * 4 * 9]


def _random_sdp(rng, J):
    """min cᵀz s.t. I + Σ z_p F_jp ⪰ 0 on ``J`` blocks of sizes 1–14 (some touched by no
    variable, some F_jp dense) and |z_p| ≤ 3."""
    P = int(rng.integers(1, 12))
    sizes = rng.integers(1, 15, J)
    F0, Fp = [np.eye(n) for n in sizes], []
    for n in sizes:
        A = np.zeros((P, n, n))
        for p in rng.choice(P, int(rng.integers(0, P + 1)), replace=False):
            A[p] = _sparse_sym(rng, n) if n > 1 else rng.normal(size=(1, 1))
        Fp.append(A)
    _add_box(F0, Fp, P)
    return rng.normal(size=P), F0, Fp


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), J=st.integers(1, 12))
def test_any_structure_solves_alike_on_ranges(seed, J):
    """Every SDP split into two ranges (forced: no work threshold) solves as on one range —
    same status, objective to 1e-6, iterations ±2 — and bit for bit alike on one thread or
    two: blocks no variable touches, 1×1 blocks, dense and low-rank F_p, ranges of one block."""
    rng = np.random.default_rng(seed)
    c, F0, Fp = _random_sdp(rng, J)
    threads_before = numba.get_num_threads()
    saved = ipm.PARALLEL_MIN_WORK
    before = ipm.set_parallel(False)
    try:
        ipm.PARALLEL_MIN_WORK = 0.0
        assert ipm._cached(ipm.pack_blocks(F0, Fp))[2].size == 3   # the blocks are split
        one = _solve(c, F0, Fp)
        ipm.set_parallel(True)
        numba.set_num_threads(1)
        split1 = _solve(c, F0, Fp)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        split2 = _solve(c, F0, Fp)
    finally:
        ipm.PARALLEL_MIN_WORK = saved
        ipm.set_parallel(before)
        numba.set_num_threads(threads_before)
    assert _same(split1, split2)
    assert split1.status == one.status
    if one.status == "optimal":
        assert abs(split1.iterations - one.iterations) <= 2
        assert c @ split1.z == pytest.approx(c @ one.z, rel=1e-6, abs=1e-7)


def test_workqueue_layer_keeps_one_range():
    """numba's ``workqueue`` layer is not thread-safe (and its launches cost ~64 µs): with it
    the parallel path stays off even when asked for, and a large SDP still solves."""
    import os
    import subprocess
    import sys

    tests = os.path.dirname(os.path.abspath(__file__))
    code = (f"import sys; sys.path.insert(0, {tests!r}); import numpy as np; "
            "from lpvctrl.lmi import ipm; from test_ipm_parallel import _many_blocks; "
            "ipm.set_parallel(True); c, F0, Fp = _many_blocks(8); b = ipm.pack_blocks(F0, Fp); "
            "r = ipm.solve_lmi(c, b); "
            "print(ipm.parallel_layer(), ipm._cached(b)[2].size, ipm._chunks(b).size, r.status)")
    env = dict(os.environ, NUMBA_THREADING_LAYER="workqueue")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300, env=env).stdout.split()
    assert out == ["None", "3", "2", "optimal"]      # split by the data, solved as one range


def test_turning_the_parallel_path_on_starts_it_outside_the_solves(serial, monkeypatch):
    """``set_parallel(True)`` starts the layer (compile or cache load, the threads) itself: the
    first solve after it runs no warm-up of its own."""
    serial(True)
    ipm._PARALLEL["layer"] = None             # as in a process that never used the path
    ipm.set_parallel(True)
    assert ipm._PARALLEL["layer"] is not None
    calls = []
    monkeypatch.setattr(kern, "warm_up", lambda *a, **k: calls.append(a))
    c, F0, Fp = _many_blocks(2)
    assert _solve(c, F0, Fp).status == "optimal"
    assert calls == []
