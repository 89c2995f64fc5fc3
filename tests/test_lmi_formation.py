"""The round-off of forming an LMI from its data is part of the proof
(:func:`lpvctrl.lmi.core.formation_deflated`): a certified γ is a bound of the exact LMI, also
when the data cancel (|A + B2 K| ≪ |A| + |B2||K|)."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lpvctrl as lc
from lpvctrl.errors import ArgumentError, DimensionError, LpvError
from lpvctrl.lmi import formation_deflated, proven_pd
from lpvctrl.lmi.core import _UNIT_ROUNDOFF

B1 = np.array([[-0.375], [2.0]])
C = np.array([[0.625, 0.625]])
A0 = np.array([[-0.875, -0.625], [-0.0625, -0.125]])   # the closed loop, poles −0.924, −0.076


def _hinf_lower(Acl, B1, C, n=4001) -> float:
    """max |T(e^{jω})| over a grid (a lower bound of the H∞ norm of a stable LTI loop)."""
    nx = Acl.shape[0]
    return max(float(np.linalg.norm(C @ np.linalg.solve(np.exp(1j * w) * np.eye(nx) - Acl, B1),
                                    2))
               for w in np.linspace(0.0, np.pi, n))


def _cancelling(A):
    """The plant x+ = A x + u + B1 w whose gain K = A0 − A cancels A."""
    return lc.PolytopicSystem(A=A, B2=np.eye(2), B1=B1, C=C, D1=np.zeros((1, 1)),
                              D2=np.zeros((1, 2)), dt=1.0)


def test_cancelling_gain_is_never_certified_below_the_hinf_norm():
    # A + K is exactly A0 in floats; forming A Q + (K Q) rounds by ~u·1e12·|Q|, which the
    # proof of the rounded matrix used to ignore: γ = 7.0006 was certified for ‖T‖∞ = 10.2083
    A = np.array([[2e11, 2e11], [2e12, -1e12]])
    K = A0 - A
    assert np.array_equal(A + K, A0)
    true = 245.0 / 24.0                      # |T(−1)|, the maximum over the circle
    assert _hinf_lower(A0, B1, C) == pytest.approx(true, rel=1e-12)
    try:
        gamma = lc.l2_gain_analysis(_cancelling(A), K).gamma
    except LpvError:
        return                               # nothing claimed: the round-off is too large
    assert gamma >= true


@pytest.mark.parametrize("big", [1e8, 1e10, 1e12])
def test_cancelling_random_plants_certify_only_true_bounds(big):
    rng = np.random.default_rng(int(np.log10(big)))
    for _ in range(4):
        A = big * rng.normal(size=(2, 2))
        K = A0 - A
        # the exact closed loop of the floats A, K (their sum rounded once: |error| ≤ u|A0|)
        Acl = np.array([[float(Fraction(a) + Fraction(k)) for a, k in zip(ra, rk, strict=True)]
                        for ra, rk in zip(A, K, strict=True)])
        lower = _hinf_lower(Acl, B1, C, n=801) * (1 - 1e-9)
        try:
            gamma = lc.l2_gain(_cancelling(A), K)
        except LpvError:
            continue
        assert gamma >= lower, (big, gamma, lower)


def test_well_scaled_deflation_is_below_the_proof_margin():
    # for data without cancellation the deflation is ~n·depth·u of the diagonal: the proof's
    # floor τ(n) ≥ 1e-12 dominates it, so tight γ are not moved
    rng = np.random.default_rng(0)
    G = rng.normal(size=(8, 8))
    M = G @ G.T + 8 * np.eye(8)
    out = formation_deflated(M, np.abs(M), 20)
    rel = (np.diag(M) - np.diag(out)) / np.diag(M)
    assert np.all(rel > 0) and rel.max() < 1e-13
    assert np.array_equal(out - np.diag(np.diag(out)), M - np.diag(np.diag(M)))


def test_untouched_rows_are_exact_copies():
    # the rows absM does not touch (γ, data) keep their diagonal: an LMI affine in γ there
    # stays affine after the deflation
    M = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 3.0]])
    absM = np.zeros((3, 3))
    absM[0, 1] = absM[1, 0] = 1.0
    out = formation_deflated(M, absM, 4)
    assert out[2, 2] == 3.0 and out[0, 0] < 2.0 and out[1, 1] < 2.0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6), log_scale=st.integers(-6, 6),
       log_err=st.integers(-16, -2))
def test_a_proof_of_the_deflated_matrix_covers_every_admissible_rounding(seed, n, log_scale,
                                                                         log_err):
    # M nearly singular in badly scaled coordinates, absM a bound of its size; whenever the
    # deflated matrix is proven, M + Δ is positive definite for every symmetric Δ with
    # |Δ| ≤ γ_depth·absM — sampled at random sign patterns and at the extreme −γ·absM
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n))
    D = np.diag(10.0 ** (log_scale * rng.uniform(-1, 1, n)))
    M = D @ (G @ G.T + 10.0 ** log_err * np.eye(n)) @ D
    M = 0.5 * (M + M.T)
    absM = D @ (np.abs(G) @ np.abs(G).T) @ D
    depth = int(rng.integers(1, 40))
    out = formation_deflated(M, absM, depth)
    if not proven_pd(out):
        return
    k = depth * _UNIT_ROUNDOFF
    bound = k / (1 - k) * absM
    for _ in range(20):
        S = np.sign(rng.normal(size=(n, n)))
        S = np.triu(S) + np.triu(S, 1).T
        for Delta in (S * bound, -bound):
            H = M + Delta
            d = np.sqrt(np.diag(H))
            assert np.linalg.eigvalsh(H / d[:, None] / d[None, :])[0] > 0


def test_non_finite_bound_or_non_positive_touched_diagonal_proves_nothing():
    M = np.eye(2)
    assert not proven_pd(formation_deflated(M, np.full((2, 2), np.inf), 3))
    assert not proven_pd(formation_deflated(np.diag([1.0, 0.0]), np.ones((2, 2)), 3))
    assert not proven_pd(formation_deflated(M, np.full((2, 2), 1e308), 3))


@settings(max_examples=80, deadline=None)
@given(M=st.one_of(st.none(), st.text(max_size=3), st.just([[1.0, 2.0]]),
                   st.just(np.ones((2, 3))), st.just(np.ones((3, 3))), st.just(np.eye(2)),
                   st.just(np.full((2, 2), np.nan)), st.just(np.eye(2) * (1 + 1j)),
                   st.just(np.eye(2, dtype=bool)), st.just(np.array([[object()] * 2] * 2))),
       absM=st.one_of(st.just(np.ones((2, 2))), st.just(-np.ones((2, 2))),
                      st.just(np.full((2, 2), np.nan)), st.just([["a"]]),
                      st.just(np.full((2, 2), np.inf)), st.just(np.eye(2) * 1j)),
       depth=st.one_of(st.integers(-3, 3), st.floats(allow_nan=True), st.none(),
                       st.just(True)))
def test_hostile_arguments_are_refused_naming_them(M, absM, depth):
    real = lambda a: (isinstance(a, np.ndarray) and a.shape == (2, 2)  # noqa: E731
                      and a.dtype.kind in "fi")
    valid = (real(M) and real(absM) and bool(np.all(absM >= 0)) and type(depth) is int
             and depth >= 1)
    try:
        out = formation_deflated(M, absM, depth)
    except (ArgumentError, DimensionError) as exc:
        assert not valid
        assert any(name in str(exc) for name in ("M", "absM", "depth"))
        return
    assert valid and out.shape == (2, 2)
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(absM))):
        assert not proven_pd(out)       # nothing non-finite is ever proven


def test_refusals_are_specific():
    with pytest.raises(DimensionError, match="absM"):
        formation_deflated(np.eye(2), np.ones((3, 3)), 2)
    with pytest.raises(ArgumentError, match="absM"):
        formation_deflated(np.eye(2), -np.ones((2, 2)), 2)
    with pytest.raises(ArgumentError, match="depth"):
        formation_deflated(np.eye(2), np.ones((2, 2)), 0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), sizes=st.lists(st.integers(1, 7), min_size=1,
                                                        max_size=6))
def test_packed_deflation_is_the_per_block_deflation(seed, sizes):
    # deflate_packed (one bincount pass over the packed vector) against _formation_deflated
    # block by block with the same weights; a zero bound leaves a block untouched
    from lpvctrl.lmi.core import PackedLayout, _formation_deflated, _pack, deflate_packed

    rng = np.random.default_rng(seed)
    mats, absm, wts = [], [], []
    for k, n in enumerate(sizes):
        G = rng.normal(size=(n, n))
        mats.append(G @ G.T + np.eye(n))
        a = np.abs(rng.normal(size=(n, n))) * (k % 3 != 2)
        absm.append(a + a.T)
        wts.append(mats[-1] + rng.uniform(0, 2) * np.eye(n))
    layout = PackedLayout({f"m{k}": M for k, M in enumerate(mats)}, {})
    data, absdata, wdata = (_pack(x)[0] for x in (mats, absm, wts))
    got = deflate_packed(layout, data, absdata, wdata, 12)
    nmax = max(sizes)
    for k, (n, o) in enumerate(zip(layout.sizes.tolist(), layout.offs.tolist(), strict=True)):
        ref = _formation_deflated(mats[k], absm[k], 12, np.sqrt(np.diag(wts[k])))
        blk = got[o:o + n * n].reshape(n, n)
        s_ref, s_got = np.diag(mats[k] - ref), np.diag(mats[k] - blk)
        # the packed pass rounds with the largest block's n (more conservative)
        assert np.all(s_got >= s_ref * (1 - 1e-12))
        assert np.all(s_got <= s_ref * (1 + 4 * (nmax + 4) * 1.2e-16) + 1e-300)
        assert np.array_equal(blk - np.diag(np.diag(blk)), mats[k] - np.diag(np.diag(mats[k])))
        if not absm[k].any():
            assert np.array_equal(blk, mats[k])


def test_packed_deflation_of_a_non_finite_bound_proves_nothing():
    from lpvctrl.lmi.core import PackedLayout, _pack, deflate_packed, proven_pd

    mats = [np.eye(2), 2 * np.eye(3)]
    absm = [np.full((2, 2), np.inf), np.zeros((3, 3))]
    layout = PackedLayout({"a": mats[0], "b": mats[1]}, {})
    data = _pack(mats)[0]
    got = deflate_packed(layout, data, _pack(absm)[0], data, 5)
    assert not proven_pd(got[:4].reshape(2, 2))
    assert np.array_equal(got[4:].reshape(3, 3), mats[1])
