"""The packed certificate of the robust MPC against the one-LMI-at-a-time reference.

``KothareSDP.certify`` evaluates every LMI of (3.10)/(3.11)/(3.19) per constraint family on
the stacked vertex data (``lpvctrl.mpc.backends.packed``) straight into the packed layout of
``exact_bound``. These tests hold it to the reference — ``KothareSDP.numeric_lmis`` (each
builder once per LMI, assembled by ``sym_block_np``) and ``exact_bound`` on that dict — on
random points of every family set (1e-13 relative), and check that it stays sound: the
certified γ is proven on the reference matrices, 0.999·γ is not, an indefinite Q is refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lpvctrl as lc
from lpvctrl.lmi.core import certify, deflated_build, exact_bound
from lpvctrl.mpc import KothareProblem, RobustMPC
from lpvctrl.mpc import constraints as cons
from lpvctrl.mpc.backends import KothareSDP, Multipliers
from lpvctrl.mpc.backends.packed import PackedKothareCertificate

REL = 1e-13
SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

A_V = [np.array([[1.0, 0.1], [0.0, 0.99]]), np.array([[1.0, 0.12], [0.0, 1.02]]),
       np.array([[0.98, 0.1], [0.05, 1.0]])]
B_V = [np.array([[0.0, 0.02], [0.1, 0.0]]), np.array([[0.0, 0.03], [0.12, 0.0]]),
       np.array([[0.01, 0.02], [0.09, 0.01]])]
C_Y = np.array([[1.0, 0.0], [0.3, 1.0]])


def _polytopic():
    return lc.PolytopicSystem(A=A_V, B2=B_V, dt=1.0)


def _uncertain():
    return lc.UncertainSystem(A_V[0], B_V[0], np.array([[0.0, 0.02, 0.0], [0.1, 0.0, 0.05]]),
                              np.array([[0.0, 0.5], [0.2, 0.0], [0.1, 0.1]]),
                              Dqu=np.array([[0.2, 0.0], [0.0, 0.1], [0.0, 0.0]]),
                              blocks=[1, 2], C=C_Y, dt=1.0)


#: Every family set: Algorithm A and B, componentwise (symmetric / diagonal X) and Euclidean
#: input bounds, no / componentwise / Euclidean output bounds, the F̄ family of (3.19), and the
#: SDP without (3.10c) (the relaxed problem of the infeasibility diagnosis).
VARIANTS = {
    "A, componentwise u and y": (_polytopic, dict(u_max=[1.0, 2.0], y_max=[3.0, 2.0],
                                                  C_y=C_Y), True),
    "A, Euclidean u and y": (_polytopic, dict(u_max=1.5, u_norm="euclidean", y_max=2.0,
                                              y_norm="euclidean", C_y=C_Y), True),
    "A, diagonal X, no y": (_polytopic, dict(u_max=[1.0, 0.5], X_diagonal=True), True),
    "A, no bounds": (_polytopic, dict(), True),
    "A, multirate (3.19)": (_polytopic, dict(u_max=[1.0, 2.0], y_max=[3.0], C_y=C_Y[:1],
                                             multirate=True), True),
    "A, without (3.10c)": (_polytopic, dict(u_max=[1.0, 2.0], y_max=[3.0, 2.0], C_y=C_Y),
                           False),
    "B, componentwise u and y": (_uncertain, dict(u_max=[1.0, 2.0], y_max=[3.0, 2.0]), True),
    "B, Euclidean, multirate": (_uncertain, dict(u_max=1.5, u_norm="euclidean", y_max=2.0,
                                                 y_norm="euclidean", multirate=True), True),
}


@pytest.fixture(scope="module")
def sdps():
    out = {}
    for name, (system, kw, initial) in VARIANTS.items():
        out[name] = KothareSDP(KothareProblem(system(), np.diag([1.0, 0.5]),
                                              np.diag([0.1, 0.2]), **kw), initial=initial)
    return out


def _random_mult(sdp, rng, scale):
    p, c = sdp.problem, sdp.problem.con
    nv = len(sdp.original.A)
    X = None
    if c.u_max is not None and c.u_norm == "componentwise":
        M = rng.normal(size=(p.nu, p.nu))
        X = np.diag(np.diag(M)) if c.X_diagonal else M + M.T
        X = scale * X
    lam, t = [], []
    if p.algorithm == "B":
        r = len(p.blocks)
        lam = [scale * rng.normal(size=r) for _ in range(nv)]
        rows = 0 if c.y_max is None else (1 if c.y_norm == "euclidean" else c.C_y.shape[0])
        t = [[scale * rng.normal(size=r) for _ in range(nv)] for _ in range(rows)]
    return Multipliers(X, lam, t)


def _random_point(sdp, rng, scale):
    p = sdp.problem
    M = rng.normal(size=(p.nx, p.nx))
    Q = scale * (M + M.T)
    Y = scale * rng.normal(size=(p.nu, p.nx))
    mv = _random_mult(sdp, rng, scale)
    Fp = mvp = None
    if p.multirate:
        Fp = rng.normal(size=(p.nu, p.nx))
        mvp = _random_mult(sdp, rng, scale)
    return rng.normal(size=p.nx), Q, Y, mv, Fp, mvp


def _packed_as_dict(packed, data):
    lay = packed.layout
    return {n: lay.view(data, n)[0] for n in lay.names}


def _rel_err(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b), initial=0.0)) / max(
        1.0, float(np.max(np.abs(b), initial=0.0)))


@SETTINGS
@given(variant=st.sampled_from(list(VARIANTS)), seed=st.integers(0, 2**32 - 1),
       log_scale=st.floats(-4.0, 4.0), g=st.floats(-1e3, 1e3))
def test_packed_lmis_equal_numeric_lmis(sdps, variant, seed, log_scale, g):
    """At a random point (every variable, the state, F̄, γ) every packed matrix is that of the
    reference ``numeric_lmis`` (1e-13 relative), under the same name and in the same order."""
    sdp = sdps[variant]
    rng = np.random.default_rng(seed)
    x, Q, Y, mv, Fp, mvp = _random_point(sdp, rng, 10.0 ** log_scale)
    ref = sdp.numeric_lmis(x, Q, Y, g, mv, Fp, mvp)[0]
    coef = sdp._gamma_coefficient(x, Q, Y, mv, Fp, mvp)
    packed = PackedKothareCertificate(sdp, ref, coef, Fp is not None)
    got = _packed_as_dict(packed, packed.data(x, Q, Y, g, mv, Fp, mvp))
    assert list(got) == list(ref)
    for name, M in ref.items():
        assert _rel_err(got[name], M) <= REL, (variant, name)


def test_stacked_builders_equal_one_vertex_at_a_time():
    """The builders on stacked vertices, assembled by ``stack_blocks``, give each vertex's
    ``sym_block_np`` matrix (the arithmetic of the reference)."""
    from lpvctrl.lmi.core import sym_block_np

    rng = np.random.default_rng(3)
    A, B = np.array(A_V), np.array(B_V)
    M = rng.normal(size=(2, 2))
    Q, Y = M + M.T, rng.normal(size=(2, 2))
    Q1h, Rh = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    got = cons.stack_blocks(cons.vertex_blocks_A(A, B, Q, Y, 2.5, Q1h, Rh), 3)
    out = cons.stack_blocks(cons.output_blocks_A(A, B, Q, Y, C_Y[:1], 3.0), 3)
    for k in range(3):
        assert _rel_err(got[k], sym_block_np(cons.vertex_blocks_A(A[k], B[k], Q, Y, 2.5, Q1h,
                                                                  Rh))) <= REL
        assert _rel_err(out[k], sym_block_np(cons.output_blocks_A(A[k], B[k], Q, Y, C_Y[:1],
                                                                  3.0))) <= REL


def _deflated_reference(sdp, x, Q, Y, g, mv, Fp, mvp):
    """``t -> numeric_lmis`` at t, each matrix deflated by its formation bound
    (``numeric_abs``) with the weights of the LMIs at the solver's γ: the reference of the
    packed certificate's deflation (``deflate_packed``)."""
    F = sdp.applied_gain(Q, Y)          # certify proves (Q, F Q) for the applied F
    Y, aY = F @ Q, np.abs(F) @ np.abs(Q)
    return deflated_build(lambda t: sdp.numeric_lmis(x, Q, Y, t, mv, Fp, mvp)[0],
                          sdp.numeric_abs(x, Q, aY, mv, Fp, mvp), sdp.formation_depth,
                          sdp.numeric_lmis(x, Q, Y, g * sdp.problem.gs, mv, Fp, mvp)[0])


def _captured(mpc, x, certify_calls):
    """The arguments of the certificate of ``mpc.solve(x)`` (the IPM's certified point)."""
    cap = certify_calls(mpc.sdp)
    sol = mpc.solve(x)
    assert sol.certificate.ok
    return cap[-1]


def _mpcs():
    """Solved controllers of the family sets a receding-horizon step certifies."""
    poly, unc = _polytopic(), _uncertain()
    W = dict(Q1=np.diag([1.0, 0.5]), R=np.diag([0.1, 0.2]))
    return {
        "A, componentwise u and y": RobustMPC(poly, **W, u_max=[1.0, 2.0], y_max=[3.0, 2.0],
                                              C_y=C_Y, backend="ipm"),
        "A, Euclidean u and y": RobustMPC(poly, **W, u_max=1.5, u_norm="euclidean",
                                          y_max=2.0, y_norm="euclidean", C_y=C_Y,
                                          backend="ipm"),
        "B, componentwise u and y": RobustMPC(unc, **W, u_max=[1.0, 2.0], y_max=[3.0, 2.0],
                                              backend="ipm"),
    }


@pytest.mark.parametrize("variant", list(_mpcs()))
def test_certificate_equals_reference_exact_bound(variant, certify_calls):
    """On the IPM's certified points: the packed certificate is the reference ``exact_bound``
    on the dict of ``numeric_lmis`` — the same proofs, margins (names, order) and γ — the
    certified γ is proven on the reference matrices, 0.999·γ is not, and the point with Q
    moved out of the cone is refused."""
    mpc = _mpcs()[variant]
    sdp = mpc.sdp
    for x in (np.array([1.0, 0.5]), np.array([-0.4, 0.8])):
        x_, Qs, Ys, g, mv, mvp, Fp = _captured(mpc, x, certify_calls)
        cert, gamma = sdp.certify(x_, Qs, Ys, g, mv, mvp, Fp)
        Q, Y = sdp.to_original_QY(Qs, Ys)

        build = _deflated_reference(sdp, x_, Q, Y, g, mv, Fp, mvp)
        ref = exact_bound(build, floor=0.0)
        assert cert.ok and gamma is not None
        assert list(cert.margins) == list(build(0.0))
        assert cert.proven == ref.certificate.proven
        assert abs(gamma - ref.value) <= 1e-12 * ref.value
        for k, m in cert.margins.items():
            assert abs(m - ref.certificate.margins[k]) <= 1e-12, k
        assert certify(build(gamma)).ok
        assert not certify(build(0.999 * gamma)).ok
        bad = Qs - 2 * abs(np.linalg.eigvalsh(Qs)[-1]) * np.eye(Qs.shape[0])
        cert_bad, gamma_bad = sdp.certify(x_, bad, Ys, g, mv, mvp, Fp)
        assert not cert_bad.ok and gamma_bad is None


def test_multirate_update_certificate_equals_reference(certify_calls):
    """The (3.19) family set of a MultirateMPC update (F̄ given): the packed certificate is
    the reference's, on the update's certified point."""
    from lpvctrl.mpc.multirate import MultirateMPC

    ctl = MultirateMPC(_polytopic(), np.diag([1.0, 0.5]), np.diag([0.1, 0.2]), M=2, ell=1,
                       u_max=[1.0, 2.0], y_max=[3.0], C_y=C_Y[:1])
    sdp = ctl.update_mpc.sdp
    orig = sdp.certify
    cap = certify_calls(sdp)
    x = np.array([1.0, 0.5])
    ctl.reset(x)
    for _ in range(6):
        x = A_V[0] @ x + B_V[0] @ ctl.step(x)
    with_prev = [a for a in cap if a[-1] is not None]
    assert with_prev
    x_, Qs, Ys, g, mv, mvp, Fp = with_prev[-1]
    cert, gamma = orig(x_, Qs, Ys, g, mv, mvp, Fp)
    Q, Y = sdp.to_original_QY(Qs, Ys)
    ref = exact_bound(_deflated_reference(sdp, x_, Q, Y, g, mv, Fp, mvp), floor=0.0)
    assert cert.ok and any(k.endswith("_prev[0]") for k in cert.margins)
    assert cert.proven == ref.certificate.proven
    assert abs(gamma - ref.value) <= 1e-12 * ref.value


def test_stack_blocks_into_contiguous_and_strided_outputs():
    """stack_blocks writes the same matrices into a fresh stack, a contiguous view and a
    strided (non-contiguous) view, with shared blocks broadcast over the stack exactly as
    each vertex's own assembly (sym_block_np) has them."""
    from lpvctrl.lmi.core import sym_block_np

    rng = np.random.default_rng(7)
    A, B = rng.normal(size=(4, 3, 3)), rng.normal(size=(4, 3, 2))
    M = rng.normal(size=(3, 3))
    Q, Y = M + M.T, rng.normal(size=(2, 3))
    Q1h, Rh = rng.normal(size=(3, 3)), rng.normal(size=(2, 2))
    rows = cons.vertex_blocks_A(A, B, Q, Y, 1.5, Q1h, Rh)
    fresh = cons.stack_blocks(rows, 4)
    flat = np.full(4 * 11 * 11, np.nan)
    view = cons.stack_blocks(rows, 4, out=flat.reshape(4, 11, 11))
    wide = np.full((4, 11, 22), np.nan)
    strided = cons.stack_blocks(rows, 4, out=wide[:, :, ::2])
    assert not wide[:, :, ::2].flags.c_contiguous
    np.testing.assert_array_equal(view, fresh)
    np.testing.assert_array_equal(strided, fresh)
    np.testing.assert_array_equal(flat.reshape(4, 11, 11), fresh)
    assert np.isnan(wide[:, :, 1::2]).all()                 # nothing written outside the view
    for k in range(4):
        ref = sym_block_np(cons.vertex_blocks_A(A[k], B[k], Q, Y, 1.5, Q1h, Rh))
        assert _rel_err(fresh[k], ref) <= REL


def _exact_pd(M) -> bool:
    """Positive definiteness of a float matrix in rational arithmetic (all LDLᵀ pivots > 0)."""
    from fractions import Fraction

    a = [[Fraction(float(v)) for v in row] for row in M]
    n = len(a)
    for k in range(n):
        if a[k][k] <= 0:
            return False
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            for j in range(k + 1, n):
                a[i][j] -= f * a[k][j]
    return True


def _exact_decrease_310d(A, B, Q, F, g, Q1h, Rh) -> bool:
    """(3.10d) at ``(Q, F Q, γ)`` for the applied gain ``F``, in rational arithmetic (every
    product exact, ``Y = F Q`` included)."""
    from fractions import Fraction

    def fr(M):
        return [[Fraction(float(v)) for v in row] for row in np.atleast_2d(M)]

    def mul(P, R):
        return [[sum(P[i][k] * R[k][j] for k in range(len(R))) for j in range(len(R[0]))]
                for i in range(len(P))]

    Qe = fr(Q)
    Ye = mul(fr(F), Qe)
    AQ = [[a + b for a, b in zip(r, s, strict=True)]
          for r, s in zip(mul(fr(A), Qe), mul(fr(B), Ye), strict=True)]
    blocks = [[Qe], [AQ, Qe], [mul(fr(Q1h), Qe), None, None], [mul(fr(Rh), Ye), None, None, None]]
    nx, nu = Q.shape[0], F.shape[0]
    sizes = [nx, nx, nx, nu]
    n = sum(sizes)
    M = [[Fraction(0)] * n for _ in range(n)]
    offs = np.concatenate([[0], np.cumsum(sizes)])
    for i, row in enumerate(blocks):
        for j, b in enumerate(row):
            if b is None:
                continue
            for r in range(sizes[i]):
                for c in range(sizes[j]):
                    M[offs[i] + r][offs[j] + c] = b[r][c]
                    M[offs[j] + c][offs[i] + r] = b[r][c]
    for k in range(2 * nx, n):
        M[k][k] = Fraction(float(g))
    return _exact_pd(np.array(M, dtype=object))


@pytest.mark.parametrize("backend", ["ipm", "cvxpy"])
def test_cancelling_plant_certificate_holds_in_exact_arithmetic(backend):
    """A of size 1e12 with B = I: forming A Q + B Y rounds by ~u·1e12·|Q|, beyond the proof's
    margin τ(n). The certified (Q, F Q, γ) of the returned gain F satisfy (3.10d) and x ∈ E in
    rational arithmetic —
    before the formation bound was part of the proof, the exact (3.10d) at γ = 248.64 and the
    decrease of the returned F were indefinite (det −6.3e-6) — or nothing is returned."""
    A = np.array([[3e12, -1e12], [2e12, 5e12]]) + np.array([[-0.5, 0.25], [0.125, 0.375]])
    sys = lc.PolytopicSystem(A=A, B2=np.eye(2), dt=1.0)
    mpc = RobustMPC(sys, np.eye(2), 1e-24 * np.eye(2), backend=backend)
    x0 = np.array([0.5, -0.75])
    try:
        sol = mpc.solve(x0)
    except lc.LpvError:
        return
    Q1h, Rh = mpc.problem.Q1h, mpc.problem.Rh
    assert _exact_decrease_310d(A, np.eye(2), sol.Q, sol.F, sol.gamma, Q1h, Rh)
    assert _exact_pd(np.block([[np.ones((1, 1)), x0[None, :]], [x0[:, None], sol.Q]]))
