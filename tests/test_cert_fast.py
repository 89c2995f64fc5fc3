"""The compiled certificate (lmi/_cert_kernels.py) against its numpy reference (lmi/core.py).

The numpy functions ``proven_pd``, ``lmi_margin``, ``affine_minimum``, ``_sym_block_np`` and
the two-build ``exact_bound`` are the reference; the batched kernels must return the same
decisions block by block (the proofs), the same numbers to round-off (margins, exact minima)
and the same certified bounds, and a point that is not positive definite must be refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError, DimensionError
from lpvctrl.lmi.core import (
    BOUND_STEPS,
    SYM_TOL,
    _sym_block_np,
    _sym_block_np_many,
    affine_minimum,
    affine_minimum_batch,
    cert_margin,
    certify,
    exact_bound,
    lmi_margin,
    lmi_margin_batch,
    proven_pd,
    proven_pd_batch,
)

KINDS = ("pd", "near_singular", "indefinite", "nan", "asym_small", "asym_big", "diag_le0",
         "badly_scaled", "huge")


def _scaled(M):
    """The Jacobi-scaled symmetrized matrix exactly as proven_pd forms it (diagonal kept)."""
    d = np.diag(M)
    s = 1.0 / np.sqrt(d)
    return (0.5 * M + 0.5 * M.T) * s[:, None] * s[None, :]


def _matrix(rng, n, kind):
    V = np.linalg.qr(rng.standard_normal((n, n)))[0]
    w = rng.uniform(0.1, 10.0, n)
    if kind == "near_singular":
        w[0] = 10.0 ** rng.uniform(-14, -9) * rng.choice([-1.0, 1.0])
    elif kind == "indefinite":
        w[0] = -rng.uniform(1e-6, 1.0)
    M = (V * w) @ V.T
    M = 0.5 * (M + M.T)
    if kind == "badly_scaled":
        D = 10.0 ** rng.uniform(-6, 6, n)
        M = M * D[:, None] * D[None, :]
    elif kind == "huge":
        M = M * 1e300
    elif kind == "nan":
        M[rng.integers(n), rng.integers(n)] = rng.choice([np.nan, np.inf, -np.inf])
    elif kind == "asym_small" and n > 1:
        M[1, 0] += 1e-3 * SYM_TOL * max(1.0, np.abs(M).max())   # tolerated, symmetrized
    elif kind == "asym_big" and n > 1:
        M[1, 0] += 1e3 * SYM_TOL * max(1.0, np.abs(M).max())
    elif kind == "diag_le0":
        M[rng.integers(n), :] *= 1.0
        M[0, 0] = rng.choice([0.0, -1.0])
    return M


def _near_edge(M) -> bool:
    """λmin(H) − τ(n) within the band where the order of the Cholesky's sums can decide."""
    n = M.shape[0]
    if n == 1 or not np.all(np.isfinite(M)) or np.any(np.diag(M) <= 0):
        return False
    with np.errstate(all="ignore"):
        H = _scaled(M)
    if not np.all(np.isfinite(H)):
        return False
    lam = np.linalg.eigvalsh(H)[0]
    return abs(lam - cert_margin(n)) < 16 * n * (n + 1) * np.finfo(float).eps


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1),
       spec=st.lists(st.tuples(st.integers(1, 16), st.sampled_from(KINDS)), min_size=1,
                     max_size=12))
def test_batched_proof_and_margin_equal_reference(seed, spec):
    rng = np.random.default_rng(seed)
    mats = [_matrix(rng, n, kind) for n, kind in spec]
    assume(not any(_near_edge(M) for M in mats))
    proven = proven_pd_batch(mats)
    assert proven.tolist() == [proven_pd(M) for M in mats]
    for M, p in zip(mats, proven, strict=True):
        if p:   # a proof is a proof: the reference spectrum agrees
            assert np.linalg.eigvalsh(_scaled(M))[0] > 0
    asym = [k for k, M in enumerate(mats) if M.shape[0] > 1 and np.isfinite(M).all()
            and np.abs(M - M.T).max() > SYM_TOL * max(1.0, np.abs(M).max())]
    if asym:   # the reference's error, naming the argument, for the first asymmetric matrix
        with pytest.raises(ArgumentError, match="not symmetric"):
            lmi_margin_batch(mats)
        with pytest.raises(ArgumentError, match="not symmetric"):
            certify({f"m{k}": M for k, M in enumerate(mats)})
        return
    margins = lmi_margin_batch(mats)
    for M, m in zip(mats, margins, strict=True):
        ref = lmi_margin(M)
        if np.isinf(ref):
            assert m == ref
        else:
            assert abs(m - ref) <= 1e-12 * max(1.0, abs(ref)), (m, ref)
            assert np.sign(m) == np.sign(ref) or abs(ref) < 1e-13
    cert = certify({f"m{k}": M for k, M in enumerate(mats)})
    assert list(cert.proven.values()) == proven.tolist()
    assert np.array_equal(np.array(list(cert.margins.values())), margins)


def test_near_singular_sides_of_the_margin():
    """λmin(H) above τ(n) passes, below (0, negative) is refused — batch and reference alike,
    with Jacobi scalings of 1e±3 (the near-singular matrices of the hypothesis test too)."""
    rng = np.random.default_rng(3)
    checked = 0
    for n in (2, 3, 4, 11, 14):
        V = np.linalg.qr(rng.standard_normal((n, n)))[0]
        tau = cert_margin(n)
        for lam in (3 * tau, 0.3 * tau, 0.0, -tau, 1e-9, -1e-9, 1e-3):
            w = np.linspace(1.0, 2.0, n)
            w[0] = lam
            H = (V * w) @ V.T
            H = 0.5 * (H + H.T)
            D = 10.0 ** rng.uniform(-3, 3, n)
            M = H * D[:, None] * D[None, :]
            if _near_edge(M):
                continue
            want = np.linalg.eigvalsh(_scaled(M))[0] > tau
            assert proven_pd_batch([M])[0] == proven_pd(M) == want, (n, lam)
            checked += 1
    assert checked >= 25


def test_perturbed_point_is_refused():
    """A proven point moved just outside the cone is refused by the batch, by certify and by
    the one-build exact bound."""
    rng = np.random.default_rng(7)
    for n in (3, 4, 11):
        A = rng.standard_normal((n, n))
        M = A @ A.T + 0.5 * np.eye(n)
        assert proven_pd_batch([M])[0]
        lam = np.linalg.eigvalsh(M)[0]
        bad = M - (lam + 1e-9 * lam) * np.eye(n)   # λmin < 0 by 1e-9 relative
        assert not proven_pd_batch([M, bad])[1]
        assert not certify({"bad": bad}).ok
        e = np.zeros(n)
        e[-1] = 1.0
        # the t-free part indefinite: no t certifies the point
        bad2 = M.copy()
        bad2[0, 0] = -1.0
        assert exact_bound(lambda t, B=bad2, e=e: {"L": B + t * np.diag(e)},
                           coefficient={"L": e}) is None


def _affine_case(rng, n, m, kind):
    """An LMI M0 + t·diag(e) with e = 1 on the last m rows (the γI block)."""
    A = rng.standard_normal((n, n))
    M = A @ A.T + 0.1 * np.eye(n)
    M[n - m:, n - m:] -= rng.uniform(1.0, 50.0) * np.eye(m)
    e = np.zeros(n)
    e[n - m:] = rng.uniform(0.5, 2.0, m) if kind == "scaled" else 1.0
    if kind == "indefinite_free":
        M[0, 0] = -abs(M[0, 0])
    return M, e


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       spec=st.lists(st.tuples(st.integers(1, 14), st.integers(0, 5),
                               st.sampled_from(("unit", "scaled", "indefinite_free"))),
                     min_size=1, max_size=8))
def test_affine_minimum_batch_equals_reference(seed, spec):
    rng = np.random.default_rng(seed)
    cases = [_affine_case(rng, n, min(m, n), kind) for n, m, kind in spec]
    got = affine_minimum_batch([M for M, _ in cases], [e for _, e in cases])
    for (M0, e), t in zip(cases, got, strict=True):
        ref = affine_minimum(M0, M0 + np.diag(e))
        if ref is None:
            assert t is None
        elif ref == -np.inf:
            assert t == -np.inf
        else:
            assert t is not None and abs(t - ref) <= 1e-9 * max(1.0, abs(ref)), (t, ref)


def test_affine_minimum_batch_arguments():
    with pytest.raises(DimensionError, match=r"M0s\[0\] must be finite"):
        affine_minimum_batch([np.array([[np.nan]])], [np.ones(1)])
    with pytest.raises(ArgumentError, match=r"es\[0\] must be ≥ 0"):
        affine_minimum_batch([np.eye(2)], [np.array([1.0, -1.0])])
    with pytest.raises(DimensionError, match=r"es\[0\] must be a vector of length 2"):
        affine_minimum_batch([np.eye(2)], [np.ones(3)])
    with pytest.raises(DimensionError, match="es must hold 1 vectors"):
        affine_minimum_batch([np.eye(2)], [])
    with pytest.raises(ArgumentError, match="es must be a list of vectors"):
        affine_minimum_batch([np.eye(2)], np.ones((1, 2)))
    with pytest.raises(DimensionError, match=r"M0s\[0\] is empty"):
        affine_minimum_batch([np.zeros((0, 0))], [np.zeros(0)])
    with pytest.raises(ArgumentError, match="matrices must be a list"):
        proven_pd_batch(np.eye(2))
    with pytest.raises(DimensionError, match=r"matrices\[0\] must be a square matrix"):
        lmi_margin_batch([np.ones((2, 3))])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), floor=st.sampled_from((0.0, 1.0, 100.0)),
       spec=st.lists(st.tuples(st.integers(1, 14), st.integers(0, 4)), min_size=1,
                     max_size=8))
def test_one_build_bound_equals_two_build_bound(seed, floor, spec):
    """exact_bound with the coefficient: one build, the same t*, the same certified value
    (to one ulp of t*), every matrix proven by the numpy reference at that value."""
    rng = np.random.default_rng(seed)
    cases = {f"L{k}": _affine_case(rng, n, min(m, n), "unit") for k, (n, m) in enumerate(spec)}
    calls = []

    def build(t):
        calls.append(t)
        return {k: M0 + t * np.diag(e) for k, (M0, e) in cases.items()}

    ref = exact_bound(build, floor=floor)
    calls.clear()
    coef = {k: e for k, (_, e) in cases.items() if e.any()}
    new = exact_bound(build, floor=floor, coefficient=coef)
    assert calls == [0.0]
    if ref is None:
        # only possible when a t-free part is not proven (the ladder always passes here)
        assert new is None
        return
    assert new is not None
    assert abs(new.minimum - ref.minimum) <= 1e-10 * max(1.0, abs(ref.minimum))
    assert abs(new.value - ref.value) <= 1e-10 * max(1.0, abs(ref.value))
    assert new.certificate.ok
    for k, (M0, e) in cases.items():
        assert proven_pd(M0 + new.value * np.diag(e)), k   # the reference proof
        assert abs(new.certificate.margins[k] - ref.certificate.margins[k]) <= 1e-8
    # the certified value is the first rung above t* that passes: the rung below does not
    steps = [new.minimum + s * max(abs(new.minimum), np.finfo(float).tiny) for s in BOUND_STEPS]
    k = steps.index(new.value)
    if k:
        below = steps[k - 1]
        assert not all(proven_pd(M0 + below * np.diag(e)) for M0, e in cases.values())


def test_exact_bound_coefficient_arguments():
    M = np.eye(2)
    with pytest.raises(ArgumentError, match="unknown names"):
        exact_bound(lambda t: {"A": M}, coefficient={"B": np.ones(2)})
    with pytest.raises(ArgumentError, match="coefficient must be a dict"):
        exact_bound(lambda t: {"A": M}, coefficient=[np.ones(2)])
    with pytest.raises(ArgumentError, match=r"coefficient\[0\] must be ≥ 0"):
        exact_bound(lambda t: {"A": M}, coefficient={"A": np.array([1.0, -1.0])})
    with pytest.raises(DimensionError, match=r"coefficient\[0\] must be a vector of length 2"):
        exact_bound(lambda t: {"A": M}, coefficient={"A": np.ones(3)})
    with pytest.raises(DimensionError, match=r"build\(0\)\['A'\] must be finite"):
        exact_bound(lambda t: {"A": np.array([[np.nan, 0], [0, 1.0]])},
                    coefficient={"A": np.ones(2)})
    with pytest.raises(ArgumentError, match="build"):
        exact_bound(lambda t: {}, coefficient={})
    with pytest.raises(ArgumentError, match="strict must be a list"):
        exact_bound(lambda t: {"A": M}, strict="A", coefficient={})
    b = exact_bound(lambda t: {"A": M}, floor=2.0, coefficient={})
    assert b.minimum == 2.0 and b.certificate.ok   # nothing depends on t: t* is the floor


def test_large_blocks_use_the_reference():
    """Blocks above MAX_BLOCK are proven and measured by the numpy functions."""
    from lpvctrl.lmi import _cert_kernels as ck

    rng = np.random.default_rng(0)
    n = ck.MAX_BLOCK + 3
    A = rng.standard_normal((n, n))
    M = A @ A.T + np.eye(n)
    bad = M - 2 * np.linalg.eigvalsh(M)[0] * np.eye(n)
    assert proven_pd_batch([M, bad]).tolist() == [True, False]
    assert np.allclose(lmi_margin_batch([M]), [lmi_margin(M)], atol=1e-14)
    e = np.zeros(n)
    e[-2:] = 1.0
    M0 = M.copy()
    M0[-2:, -2:] -= 100 * np.eye(2)
    [t] = affine_minimum_batch([M0], [e])
    assert t == pytest.approx(affine_minimum(M0, M0 + np.diag(e)), rel=1e-12)
    b = exact_bound(lambda s: {"L": M0 + s * np.diag(e)}, coefficient={"L": e})
    assert b is not None and proven_pd(M0 + b.value * np.diag(e))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), nfam=st.integers(1, 4), reps=st.integers(1, 5))
def test_sym_block_many_is_bitwise_sym_block(seed, nfam, reps):
    rng = np.random.default_rng(seed)
    lists = []
    for _ in range(nfam):
        sizes = rng.integers(1, 4, size=rng.integers(1, 5))
        for _ in range(reps):
            blocks = [[rng.standard_normal((sizes[i], sizes[j])) for j in range(i + 1)]
                      for i in range(len(sizes))]
            if rng.random() < 0.2:
                blocks[0][0] = float(rng.standard_normal()) if sizes[0] == 1 else blocks[0][0]
            if rng.random() < 0.1 and isinstance(blocks[-1][-1], np.ndarray):
                blocks[-1][-1][0, 0] = np.nan
            lists.append(blocks)
    rng.shuffle(lists)
    got = _sym_block_np_many(lists)
    for blocks, M in zip(lists, got, strict=True):
        assert np.array_equal(M, _sym_block_np(blocks), equal_nan=True)
        assert np.array_equal(M, M.T, equal_nan=True)


def test_sym_block_many_shape_error():
    good = [[np.eye(2)], [np.ones((1, 2)), np.eye(1)]]
    bad = [[np.eye(2)], [np.ones((1, 3)), np.eye(1)]]
    with pytest.raises(DimensionError, match=r"blocks\[1\]\[0\] has shape \(1, 3\)"):
        _sym_block_np_many([good, bad, bad])
    with pytest.raises(DimensionError, match=r"blocks\[1\]\[0\] has shape \(1, 3\)"):
        _sym_block_np_many([bad])


# ------------------------------------------------------------------ the on-line callers
def _pw_mpc():
    from lpvctrl.mpc.piecewise import PiecewiseMPC
    from lpvctrl.systems import Partition, PiecewisePolytopicSystem

    def corner(rho):
        A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
        return A, np.array([[0.05], [0.2 + 0.05 * rho]])

    part = Partition.grid_1d([0.0, 1.0, 2.0])
    sys_ = PiecewisePolytopicSystem.from_function(
        part, corner, C=np.array([[1.0, 0.0]]), dt=1.0, Bp=np.diag([0.05, 0.05]),
        Cq=np.array([[1.0, 0.0], [0.0, 0.0]]), Dqu=np.array([[0.0], [0.5]]), blocks=(1, 1))
    return PiecewiseMPC(sys_, np.diag([1.0, 0.1]), np.array([[0.1]]), 1.0, y_max=1.5)


def test_piecewise_certificate_one_build_equals_two_builds():
    mpc = _pw_mpc()
    x = np.array([0.8, -0.3])
    sol = mpc.solve(x, 1)
    assert sol.certificate.ok
    s = float(np.linalg.norm(x))
    xh, vals = x / s, mpc._cvxpy_values()
    # the cached coefficient is the γ̂ coefficient at this point, exactly
    coef = mpc._gamma_coefficient(xh, 1, s, vals)
    at0 = mpc._numeric_lmis(xh, 1, s, g=0.0, vals=vals)
    at1 = mpc._numeric_lmis(xh, 1, s, g=1.0, vals=vals)
    for k in at0:
        E = at1[k] - at0[k]
        assert np.array_equal(E, np.diag(coef[k]) if k in coef else np.zeros_like(E)), k
    # the assembled matrices are those of the one-at-a-time assembly, bit for bit
    fam = mpc._lmi_family(xh.reshape(-1, 1), vals["Q"][1], vals["Q"], vals["G"], vals["Y"],
                          0.0, vals["lam"], vals["X"], vals["t"],
                          (np.asarray(mpc.u_max) / s) ** 2, 1.0 / s ** 2)
    for k, (kind, val) in fam.items():
        if kind == "lmi":
            assert np.array_equal(at0[k], _sym_block_np(val)), k
    ref = exact_bound(lambda t: mpc._numeric_lmis(xh, 1, s, g=t, vals=vals), floor=0.0,
                      strict=mpc._strict_names())
    cert = mpc.certify_current(xh, 1, s, vals=vals)
    assert cert.ok and set(cert.margins) == set(ref.certificate.margins)
    assert abs(mpc._cert_gamma - ref.value) <= 1e-10 * ref.value
    assert cert.proven == ref.certificate.proven
    for k, m in cert.margins.items():
        assert abs(m - ref.certificate.margins[k]) <= 1e-10, k
    # a perturbed point that is not definite is refused: no bound, a failed certificate
    bad = dict(vals, Q=[q.copy() for q in vals["Q"]])
    bad["Q"][0] = bad["Q"][0] - 2 * abs(np.linalg.eigvalsh(bad["Q"][0])[0]) * np.eye(2) - (
        1e-9 * np.eye(2))
    cert_bad = mpc.certify_current(xh, 1, s, vals=bad)
    assert not cert_bad.ok and mpc._cert_gamma is None and "Q0>0" in cert_bad.failed


def test_kothare_certificate_one_build_equals_two_builds(certify_calls):
    import lpvctrl as lc
    from lpvctrl.mpc import RobustMPC

    A = [np.array([[1.0, 0.1], [0.0, 0.99]]), np.array([[1.0, 0.12], [0.0, 1.02]])]
    B = [np.array([[0.0], [0.1]]), np.array([[0.0], [0.12]])]
    plant = lc.PolytopicSystem(A=A, B2=B, dt=1.0)
    mpc = RobustMPC(plant, np.eye(2), np.array([[0.1]]), u_max=1.0, y_max=[3.0],
                    C_y=[[1.0, 0.0]])
    x = np.array([1.0, 0.5])
    orig = mpc.sdp.certify
    captured = certify_calls(mpc.sdp)
    sol = mpc.solve(x)
    assert sol.certificate.ok
    x_, Qs, Ys, g, mv, mvp, Fp = captured[-1]
    sdp = mpc.sdp
    Q, Y = sdp.to_original_QY(Qs, Ys)
    ref = exact_bound(lambda t: sdp.numeric_lmis(x_, Q, Y, t, mv, Fp, mvp)[0], floor=0.0)
    cert, gamma = orig(x_, Qs, Ys, g, mv, mvp, Fp)
    assert cert.ok and abs(gamma - ref.value) <= 1e-10 * ref.value
    assert cert.proven == ref.certificate.proven
    for k, m in cert.margins.items():
        assert abs(m - ref.certificate.margins[k]) <= 1e-10, k
    coef = sdp._gamma_coefficient(x_, Q, Y, mv, Fp, mvp)
    at0 = sdp.numeric_lmis(x_, Q, Y, 0.0, mv, Fp, mvp)[0]
    at1 = sdp.numeric_lmis(x_, Q, Y, 1.0, mv, Fp, mvp)[0]
    for k in at0:
        E = np.asarray(at1[k], float) - np.asarray(at0[k], float)
        assert np.array_equal(E, np.diag(coef[k]) if k in coef else np.zeros_like(E)), k
    # Q moved out of the cone: refused
    cert_bad, gamma_bad = orig(x_, Qs - 2 * abs(np.linalg.eigvalsh(Qs)[-1]) * np.eye(2), Ys,
                               g, mv, mvp, Fp)
    assert not cert_bad.ok and gamma_bad is None
