"""Dense primal–dual IPM for small LMI problems (lmi/ipm.py), against independent references."""

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError
from lpvctrl.lmi import _kernels as kern
from lpvctrl.lmi import ipm


def _sym(rng, n):
    M = rng.normal(size=(n, n))
    return 0.5 * (M + M.T)


def _random_problem(rng, P=5, sizes=(4, 3, 6, 1, 2)):
    """min cᵀz s.t. I + Σ z_p F_jp ⪰ 0 (z = 0 strictly feasible) and |z_p| ≤ 3 (bounded)."""
    F0 = [np.eye(n) for n in sizes]
    Fp = [np.stack([_sym(rng, n) for _ in range(P)]) for n in sizes]
    for p in range(P):
        for s in (1.0, -1.0):
            F0.append(np.array([[3.0]]))
            e = np.zeros((P, 1, 1))
            e[p] = s
            Fp.append(e)
    return rng.normal(size=P), F0, Fp


def _cvxpy_reference(c, F0, Fp):
    z = cp.Variable(c.size)
    cons = []
    for A0, A in zip(F0, Fp, strict=True):
        M = A0 + sum(z[p] * A[p] for p in range(c.size))
        cons.append(0.5 * (M + M.T) >> 0 if A0.shape[0] > 1 else M >= 0)
    prob = cp.Problem(cp.Minimize(c @ z), cons)
    prob.solve(solver="CLARABEL")
    return prob.value, z.value


def test_largest_eigenvalue_closed_form(rng):
    """min t s.t. tI − A ⪰ 0 gives λmax(A) (numpy eigvalsh as the reference)."""
    A = _sym(rng, 7)
    res = ipm.solve_lmi(np.array([1.0]), ipm.pack_blocks([-A], [np.eye(7)[None]]))
    assert res.status == "optimal"
    assert res.z[0] == pytest.approx(np.linalg.eigvalsh(A)[-1], abs=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_random_sdp_matches_clarabel(seed):
    rng = np.random.default_rng(seed)
    c, F0, Fp = _random_problem(rng)
    res = ipm.solve_lmi(c, ipm.pack_blocks(F0, Fp))
    assert res.status in ipm.USABLE
    ref, _ = _cvxpy_reference(c, F0, Fp)
    assert c @ res.z == pytest.approx(ref, abs=1e-6 * (1 + abs(ref)))
    for A0, A in zip(F0, Fp, strict=True):   # feasible in the original (unpacked) blocks
        M = A0 + np.tensordot(res.z, A, axes=1)
        assert np.linalg.eigvalsh(M)[0] >= -1e-8


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("theta", [1.0, 0.3, 1e-3])
def test_keep_rel_gap_is_the_last_iterate_that_far_from_optimal(seed, theta):
    """``z_warm``, ``Z_warm`` are the iterate after ``m`` iterations, ``m`` the last history
    row with gap ≥ θ·max(1, |pobj|): the same solve stopped after ``m`` iterations ends there
    (bit for bit); with no such row (or without ``keep_rel_gap``) they are the solution."""
    rng = np.random.default_rng(seed)
    c, F0, Fp = _random_problem(rng)
    b = ipm.pack_blocks(F0, Fp)
    res = ipm.solve_lmi(c, b, keep_rel_gap=theta)
    assert res.status in ipm.USABLE
    far = [j for j, h in enumerate(res.history) if h[2] >= theta * max(1.0, abs(h[0]))]
    if not far:
        assert res.z_warm is res.z and res.Z_warm is res.Z
        return
    m = far[-1]
    assert m < res.iterations - 1          # the optimum itself is never that far
    if m == 0:                             # the start point
        ref_z = np.zeros(c.size)
    else:
        ref = ipm.solve_lmi(c, b, max_iter=m)
        assert ref.status == "max_iter"
        ref_z, ref_Z = ref.z, ref.Z
        np.testing.assert_array_equal(res.Z_warm, ref_Z)
    np.testing.assert_array_equal(res.z_warm, ref_z)
    plain = ipm.solve_lmi(c, b)
    assert plain.z_warm is plain.z and plain.Z_warm is plain.Z
    np.testing.assert_array_equal(plain.z, res.z)      # keeping a copy changes nothing


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), eps=st.sampled_from([1e-3, 1e-2, 0.1, 0.5]),
       dual_scale=st.sampled_from([1.0, 1e-3, 1e4]))
def test_warm_start_shift_rules_reach_the_same_optimum(seed, eps, dual_scale):
    """A warm start from the solution of a perturbed problem (c moved by eps; its dual scaled
    by ``dual_scale``, a badly scaled warm dual): the balanced and the uniform shift rules
    reach the optimum of the new problem (Clarabel's objective to 1e-6), feasible in every
    original block."""
    rng = np.random.default_rng(seed)
    c, F0, Fp = _random_problem(rng)
    b = ipm.pack_blocks(F0, Fp)
    prev = ipm.solve_lmi(c, b)
    assume(prev.status in ipm.USABLE)
    c2 = c + eps * rng.normal(size=c.size)
    ref, _ = _cvxpy_reference(c2, F0, Fp)
    for rule in ipm.SHIFT_RULES:
        res = ipm.solve_lmi(c2, b, z0=prev.z, Z0=dual_scale * prev.Z, shift=1e-3,
                            dual_shift=1e-3, shift_rule=rule)
        assert res.status in ipm.USABLE, rule
        assert c2 @ res.z == pytest.approx(ref, abs=1e-6 * (1 + abs(ref))), rule
        for A0, A in zip(F0, Fp, strict=True):
            M = A0 + np.tensordot(res.z, A, axes=1)
            assert np.linalg.eigvalsh(M)[0] >= -1e-8, rule


@pytest.mark.parametrize("rule", [None, "", "Balanced", 1, True, ["balanced"]])
def test_shift_rule_is_validated(rule):
    b = ipm.pack_blocks([np.eye(2)], [np.eye(2)[None]])
    with pytest.raises(ArgumentError, match="shift_rule"):
        ipm.solve_lmi(np.ones(1), b, shift_rule=rule)


@settings(max_examples=80, deadline=None)
@given(value=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-3, 3), st.booleans(), st.complex_numbers(),
                       st.text(max_size=3), st.just(np.float64(0.3)), st.just([0.3])))
def test_keep_rel_gap_is_validated(value):
    """Any ``keep_rel_gap``: a finite positive real number (or None) solves and returns a
    finite warm start; anything else is an ArgumentError naming ``keep_rel_gap``."""
    b = ipm.pack_blocks([np.eye(2)], [np.eye(2)[None]])     # min z s.t. (1 + z)I ⪰ 0
    try:
        res = ipm.solve_lmi(np.ones(1), b, keep_rel_gap=value)
    except ArgumentError as exc:
        assert "keep_rel_gap" in str(exc)
        assert not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and np.isfinite(value) and value > 0)
        return
    assert value is None or (not isinstance(value, bool) and 0 < float(value) < np.inf)
    assert res.status in ipm.USABLE and res.z[0] == pytest.approx(-1.0, abs=1e-6)
    assert np.all(np.isfinite(res.z_warm)) and np.all(np.isfinite(res.Z_warm))


def test_flat_storage_preserves_the_blocks(rng):
    """Every block read back from the flat storage is its own F_j(z)."""
    c, F0, Fp = _random_problem(rng)
    b = ipm.pack_blocks(F0, Fp)
    z = rng.normal(size=c.size)
    for j, (A0, A) in enumerate(zip(F0, Fp, strict=True)):
        np.testing.assert_array_equal(b.block(j), A0)
        np.testing.assert_allclose(b.block(j, z), A0 + np.tensordot(z, A, axes=1), atol=1e-12)


def test_pack_blocks_rejects_mismatched_data():
    with pytest.raises(ValueError, match="do not match"):
        ipm.pack_blocks([np.eye(2)], [np.zeros((1, 3, 3))])
    with pytest.raises(ValueError, match="same number of variables"):
        ipm.pack_blocks([np.eye(2), np.eye(1)], [np.zeros((1, 2, 2)), np.zeros((2, 1, 1))])
    with pytest.raises(ValueError, match="variables"):
        ipm.solve_lmi(np.ones(2), ipm.pack_blocks([np.eye(2)], [np.zeros((1, 2, 2))]))


# -- compiled kernels against their numpy definitions ------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 7, 14])
def test_lambda_min_matches_eigvalsh(n):
    rng = np.random.default_rng(n)
    for trial in range(200):
        M = _sym(rng, n) * 10.0 ** rng.uniform(-4, 4)
        if trial % 4 == 0:    # repeated and clustered eigenvalues, diagonal and rank-one cases
            M = np.diag(np.repeat(rng.normal(size=1), n)) + (trial % 8 == 0) * np.outer(
                *(2 * [rng.normal(size=n)]))
        ref = np.linalg.eigvalsh(M)[0]
        got = kern.lambda_min(M)
        scale = max(np.abs(M).max(), 1e-300)
        assert got <= ref + 1e-11 * scale     # a lower bound, to rounding
        assert got == pytest.approx(ref, abs=1e-10 * scale)


def test_block_max_step_is_the_boundary_of_the_cone(rng):
    """α from the kernel: Λ + αD on the boundary (λmin = 0) or the cap, never outside."""
    for _ in range(300):
        n = int(rng.integers(1, 15))
        lam = rng.uniform(0.01, 3.0, n)
        D = _sym(rng, n) * rng.uniform(0.01, 5.0)
        unit = 1.0 / 0.99
        a = kern.block_max_step(lam, D, unit)
        lmin = np.linalg.eigvalsh(np.diag(lam) + min(a, unit) * D)[0]
        assert lmin >= -1e-9 * lam.max()
        exact = np.linalg.eigvalsh(D / np.sqrt(np.outer(lam, lam)))[0]
        expect = unit if exact >= 0 else min(unit, -1.0 / exact)
        assert a == pytest.approx(expect, rel=1e-9)


def test_nt_block_scaling_identities(rng):
    """RᵀZR = R⁻¹SR⁻ᵀ = diag(λ) and R R⁻¹ = I; a non-definite S is refused."""
    for n in (1, 3, 8, 14):
        A, B = rng.normal(size=(2, n, n))
        S, Z = A @ A.T + 0.1 * np.eye(n), B @ B.T + 0.1 * np.eye(n)
        R, Ri, lam, ok = kern.nt_block(S, Z)
        assert ok
        scale = max(np.abs(S).max(), np.abs(Z).max())
        np.testing.assert_allclose(R.T @ Z @ R, np.diag(lam), atol=1e-9 * scale)
        np.testing.assert_allclose(Ri @ S @ Ri.T, np.diag(lam), atol=1e-9 * scale)
        np.testing.assert_allclose(R @ Ri, np.eye(n), atol=1e-9)
        # λ² are the eigenvalues of SZ
        np.testing.assert_allclose(np.sort(lam ** 2), np.sort(np.linalg.eigvals(S @ Z).real),
                                   rtol=1e-8)
        assert not kern.nt_block(-S, Z)[3]


def test_cholesky_solve_matches_numpy(rng):
    A = rng.normal(size=(9, 9))
    H = A @ A.T + np.eye(9)
    b = rng.normal(size=9)
    np.testing.assert_allclose(kern.cholesky_solve(np.linalg.cholesky(H), b),
                               np.linalg.solve(H, b), rtol=1e-10)


def test_infeasible_problem_is_not_usable():
    """z ≥ 1 and z ≤ −1: no point, and the IPM must not call anything optimal."""
    F0 = [np.array([[-1.0]]), np.array([[-1.0]])]
    Fp = [np.array([[[1.0]]]), np.array([[[-1.0]]])]
    res = ipm.solve_lmi(np.array([1.0]), ipm.pack_blocks(F0, Fp), max_iter=40)
    assert res.status not in ipm.USABLE


def test_unbounded_problem_is_not_usable():
    """min z s.t. z ≥ 0 is fine; min −z s.t. z ≥ 0 is unbounded and must not be 'optimal'."""
    F0 = [np.array([[0.0]]), np.array([[1.0]])]
    Fp = [np.array([[[1.0]]]), np.array([[[0.0]]])]
    ok = ipm.solve_lmi(np.array([1.0]), ipm.pack_blocks(F0, Fp))
    assert ok.status == "optimal" and abs(ok.z[0]) < 1e-7
    bad = ipm.solve_lmi(np.array([-1.0]), ipm.pack_blocks(F0, Fp), max_iter=40)
    assert bad.status not in ipm.USABLE


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 11, 154])
def test_cholesky_into_matches_numpy(n):
    """The single-threaded factor (also the Schur complement's, P = 154 for the vehicle case)
    is numpy's; a non-definite or NaN matrix is refused, not factored."""
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    H = A @ A.T + 1e-3 * np.eye(n)
    L = np.empty((n, n))
    assert kern._cholesky_into(H, L)
    np.testing.assert_allclose(L, np.linalg.cholesky(H), rtol=1e-9, atol=1e-12 * np.abs(H).max())
    assert np.all(np.triu(L, 1) == 0.0)
    if n > 1:
        bad = H.copy()
        bad[-1, -1] = -1.0
        assert not kern._cholesky_into(bad, np.empty((n, n)))
    nan = H.copy()
    nan[n // 2, n // 2] = np.nan
    assert not kern._cholesky_into(nan, np.empty((n, n)))


def test_plan_is_shared_by_blocks_around_one_fp_array(rng):
    """A new LMIBlocks around the same Fp (the Kothare backend's per-solve data) reuses the
    plan; another Fp array — even equal-shaped with another pattern — gets its own."""
    c, F0, Fp = _random_problem(rng)
    a = ipm.pack_blocks(F0, Fp)
    b = ipm.LMIBlocks(a.sizes, a.F0 * 2.0, a.Fp)
    assert ipm._plan(b) is ipm._plan(a)
    other = a.Fp.copy()
    other[:, :16] = 0.0                 # the first (4×4) block sees no variable
    d = ipm.LMIBlocks(a.sizes, a.F0, other)
    assert ipm._plan(d) is not ipm._plan(a)
    assert ipm._plan(d)[1][1] == 0      # no slot in block 0
    res = ipm.solve_lmi(c, d)
    assert res.status in ipm.USABLE


@pytest.mark.parametrize("F0, Fp, match", [
    ([], [], "non-empty lists of one length"),
    ([np.eye(2)], [], "non-empty lists of one length"),
    ([np.eye(2)], [np.zeros((1, 3, 3))], r"F0_list\[0\] of shape \(2, 2\) and Fp_list\[0\]"),
    ([np.eye(2), np.eye(1)], [np.zeros((1, 2, 2)), np.zeros((2, 1, 1))], r"block 1"),
    ([np.ones((2, 3))], [np.zeros((1, 2, 3))], r"F0_list\[0\] of shape \(2, 3\)"),
    ([np.full((1, 1), np.nan)], [np.zeros((1, 1, 1))], "contains NaN or inf"),
])
def test_pack_blocks_refuses_mismatched_data(F0, Fp, match):
    from lpvctrl.errors import DimensionError
    from lpvctrl.lmi.ipm import pack_blocks

    with pytest.raises(DimensionError, match=match):
        pack_blocks(F0, Fp)
