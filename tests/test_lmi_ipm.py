"""Dense primal–dual IPM for small LMI problems (lmi/ipm.py), against independent references."""

import cvxpy as cp
import numpy as np
import pytest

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


def test_packing_preserves_the_blocks(rng):
    """Each packed block's spectrum is the union of its members' spectra plus ones (padding)."""
    c, F0, Fp = _random_problem(rng)
    g = ipm.pack_blocks(F0, Fp)
    assert g.F0.shape[1] == max(F.shape[0] for F in F0)
    z = rng.normal(size=c.size) * 0.1
    packed = np.sort(np.concatenate(
        [np.linalg.eigvalsh(g.F0[k] + np.tensordot(z, g.Fp[k], axes=1)) for k in range(len(g.F0))]))
    members = [np.linalg.eigvalsh(A0 + np.tensordot(z, A, axes=1)) for A0, A in zip(F0, Fp,
                                                                                    strict=True)]
    n_pad = g.F0.shape[0] * g.F0.shape[1] - sum(m.size for m in members)
    expect = np.sort(np.concatenate(members + [np.ones(n_pad)]))
    np.testing.assert_allclose(packed, expect, atol=1e-12)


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
