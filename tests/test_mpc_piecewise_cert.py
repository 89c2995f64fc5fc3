"""The batched (packed) certificate of PiecewiseMPC against the one-block-at-a-time reference.

The on-line certificate evaluates every LMI of (3.31b), (3.31c), (3.42) and (3.43) with the
stacked twins of the builders of :mod:`lpvctrl.mpc.constraints` (one numpy evaluation per
constraint family) straight into the packed data of ``lpvctrl.lmi.core._exact_bound_packed``.
These tests hold it to the reference — the one-at-a-time builders assembled by
``sym_block_np`` (``PiecewiseMPC._numeric_lmis``) and ``exact_bound`` on them — on random
points (1e-13 relative), and check that it stays sound: the certified γ is proven on the
reference matrices, a smaller γ is not, and perturbed infeasible points are refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpvctrl.errors import DimensionError, InfeasibleError
from lpvctrl.lmi.core import certify, deflated_build, exact_bound, sym_block_np
from lpvctrl.mpc import constraints as cons
from lpvctrl.mpc.piecewise import BOUND_SCALE_FLOOR, PiecewiseMPC
from lpvctrl.systems import Partition, PiecewisePolytopicSystem

#: Agreement of the batched evaluation with the reference builders (relative to max |M|).
REL = 1e-13
SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


def _rel_err(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b), initial=0.0)) / max(
        1.0, float(np.max(np.abs(b), initial=0.0)))


def _corner(rho):
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


def _system(unc: bool, cells: int = 3) -> PiecewisePolytopicSystem:
    part = Partition.grid_1d(np.linspace(0.0, 2.0, cells + 1))
    kw = dict(C=np.array([[1.0, 0.0], [0.3, 1.0]]), dt=1.0)
    if unc:
        kw.update(Bp=np.array([[0.05, 0.0, 0.01], [0.0, 0.05, 0.02]]),
                  Cq=np.array([[1.0, 0.0], [0.0, 0.0], [0.2, 0.1]]),
                  Dqu=np.array([[0.0], [0.5], [0.1]]), blocks=(1, 2))
    return PiecewisePolytopicSystem.from_function(part, _corner, **kw)


#: Every family of the certificate: Euclidean / componentwise (3.42), with and without
#: (3.43) (scalar and per-row), with and without ∆, a semidefinite Q1 (one factor row).
VARIANTS = {
    "unc, Euclidean u, Euclidean y": dict(unc=True, u_max=1.0, y_max=1.2),
    "unc, componentwise u and y": dict(unc=True, u_max=[0.7], y_max=[1.0, 2.0]),
    "unc, no y": dict(unc=True, u_max=1.5),
    "no unc, semidefinite Q1, per-row y": dict(unc=False, u_max=2.0, y_max=[3.0, 1.5],
                                               Q1=np.diag([1.0, 0.0])),
    "no unc, componentwise u, no y": dict(unc=False, u_max=[0.9]),
}


@pytest.fixture(scope="module")
def mpcs():
    out = {}
    for name, kw in VARIANTS.items():
        kw = dict(kw)
        unc = kw.pop("unc")
        Q1 = kw.pop("Q1", np.diag([1.0, 0.1]))
        out[name] = PiecewiseMPC(_system(unc), Q1, np.array([[0.1]]), **kw)
    return out


def _random_vals(mpc, rng, scale):
    """A random point of every variable in the argument form of ``_lmi_family``."""
    nx, nu, K = mpc.nx, mpc.nu, mpc.sys.n_cells
    r = len(mpc._blocks)

    def sym(n):
        M = rng.normal(size=(n, n)) * scale
        return M + M.T

    return dict(Q=[sym(nx) for _ in range(K)],
                G=[rng.normal(size=(nx, nx)) * scale for _ in range(K)],
                Y={p: rng.normal(size=(nu, nx)) * scale for p in mpc.S},
                lam={p: rng.uniform(0.1, 2.0, r) * scale for p in mpc.S} if mpc._has_unc
                else {},
                X={p: sym(nu) for p in mpc.S} if np.ndim(mpc.u_max) else {},
                t={k: rng.uniform(0.1, 2.0, r) * scale for k in mpc._Tv},
                g=float(rng.uniform(0.0, 3.0) * scale))


def _packed_as_dict(mpc, x_hat, ell, vals, g, sb, absolute=False):
    coef = mpc._gamma_coefficient(x_hat, ell, 1.0, vals)
    lay = mpc._cert_layout(x_hat, ell, vals, coef)
    data = mpc._packed_lmis(lay, x_hat, ell, vals, g, sb, absolute=absolute)
    return {n: data[o:o + k * k].reshape(k, k)
            for n, o, k in zip(lay.names, lay.offs.tolist(), lay.sizes.tolist(), strict=True)}


def _deflated_reference(mpc, x_hat, ell, s, vals, sb):
    """``t -> _numeric_lmis`` at t, each matrix deflated by its formation bound
    (``_numeric_abs``) with the weights of the LMIs at the solver's γ̂: the reference of the
    packed certificate's deflation (``deflate_packed``)."""
    F = mpc._gains(vals)        # certify_current proves Y = F G for the applied gains F
    G = vals["G"]
    abs_Y = {(i, j): np.abs(F[(i, j)]) @ np.abs(G[j]) for (i, j) in mpc.S}
    vals = dict(vals, Y={(i, j): F[(i, j)] @ np.asarray(G[j]) for (i, j) in mpc.S})
    return deflated_build(lambda t: mpc._numeric_lmis(x_hat, ell, s, g=t, vals=vals, sb=sb),
                          mpc._numeric_abs(x_hat, ell, s, vals, sb, abs_Y),
                          mpc.formation_depth, mpc._numeric_lmis(x_hat, ell, s, vals=vals,
                                                                 sb=sb))


# ---------------------------------------------------------------- the batched builders
@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), N=st.integers(1, 6), nL1=st.integers(0, 3),
       unc=st.booleans(), log_scale=st.floats(-3.0, 3.0))
def test_batched_builders_equal_the_builders(seed, N, nL1, unc, log_scale):
    """Each stacked builder gives, entry by entry, ``sym_block_np`` of the builder."""
    rng = np.random.default_rng(seed)
    nx, nu, blocks, ny = 3, 2, (1, 2), 2
    n_p = sum(blocks)
    sc = 10.0 ** log_scale
    A, B = rng.normal(size=(N, nx, nx)), rng.normal(size=(N, nx, nu))
    G, Y = rng.normal(size=(N, nx, nx)) * sc, rng.normal(size=(N, nu, nx)) * sc
    Qi, Qj = rng.normal(size=(N, nx, nx)) * sc, rng.normal(size=(N, nx, nx)) * sc
    X = rng.normal(size=(N, nu, nu)) * sc
    lam, t = rng.uniform(0.1, 2.0, (N, 2)) * sc, rng.uniform(0.1, 2.0, (N, 2)) * sc
    lam_d, t_d = np.repeat(lam, blocks, axis=1), np.repeat(t, blocks, axis=1)
    L1, Rh = rng.normal(size=(nL1, nx)), rng.normal(size=(nu, nu))
    Bp, Cq, Dqu = rng.normal(size=(nx, n_p)), rng.normal(size=(n_p, nx)), rng.normal(
        size=(n_p, nu))
    c = rng.normal(size=(N, ny, nx))
    yb = rng.uniform(0.5, 2.0, N)
    g, u2, is2 = float(rng.uniform(0.1, 5.0) * sc), float(rng.uniform(0.1, 4.0)), float(
        rng.uniform(0.1, 10.0))
    extra = (Bp, Cq, Dqu) if unc else ()
    V = cons.piecewise_vertex_lmis(A, B, G, Qi, Qj, Y, g, L1, Rh, *extra,
                                   *((lam_d,) if unc else ()))
    E = cons.piecewise_input_lmis_euclidean(G, Qi, Y, u2)
    Cw = cons.piecewise_input_lmis_componentwise(G, Qi, Y, X)
    O = cons.piecewise_output_lmis(A, B, G, Qi, Y, c, yb ** 2, is2, *extra,
                                   *((t_d,) if unc else ()))
    for k in range(N):
        Lam = cons.multiplier_blocks(lam[k], blocks) if unc else None
        T = cons.multiplier_blocks(t[k], blocks) if unc else None
        refs = [
            (V, cons.piecewise_vertex_blocks(A[k], B[k], G[k], Qi[k], Qj[k], Y[k], g, L1, Rh,
                                             *extra, *((Lam,) if unc else ()))),
            (E, cons.piecewise_input_blocks_euclidean(G[k], Qi[k], Y[k], u2)),
            (Cw, cons.piecewise_input_blocks_componentwise(G[k], Qi[k], Y[k], X[k])),
            (O, cons.piecewise_output_blocks(A[k], B[k], G[k], Qi[k], Y[k], c[k], yb[k], is2,
                                             *extra, *((T,) if unc else ()))),
        ]
        for stack, blocks_k in refs:
            ref = sym_block_np(blocks_k)
            assert stack.shape[1:] == ref.shape
            assert _rel_err(stack[k], ref) <= REL
            assert np.array_equal(stack[k], stack[k].T)   # symmetric by construction


def test_assemble_stack_writes_into_out_and_keeps_zero_blocks():
    rng = np.random.default_rng(0)
    b10 = rng.normal(size=(2, 3, 2))
    out = np.full((2, 5, 5), np.nan)      # stale contents must not survive
    M = cons._assemble_stack([[np.array([1.0, 2.0])], [b10, None]], [2, 3], 2, out=out)
    assert M is out
    np.testing.assert_array_equal(M[1, :2, :2], 2.0 * np.eye(2))
    np.testing.assert_array_equal(M[0, 2:, 2:], np.zeros((3, 3)))
    np.testing.assert_array_equal(M[0, 2:, :2], b10[0])
    np.testing.assert_array_equal(M[0, :2, 2:], b10[0].T)


# ---------------------------------------------------------------- the whole certificate
@SETTINGS
@given(variant=st.sampled_from(list(VARIANTS)), seed=st.integers(0, 2**32 - 1),
       log_scale=st.floats(-4.0, 4.0), log_sb=st.floats(-2.0, 2.0))
def test_packed_lmis_equal_numeric_lmis(mpcs, variant, seed, log_scale, log_sb):
    """At random z (every variable), state, cell ℓ, γ and bound scale, every packed matrix is
    that of the reference ``_numeric_lmis`` (1e-13 relative), under the same name."""
    mpc = mpcs[variant]
    rng = np.random.default_rng(seed)
    vals = _random_vals(mpc, rng, 10.0 ** log_scale)
    x_hat = rng.normal(size=mpc.nx)
    ell = int(rng.integers(mpc.sys.n_cells))
    sb = 10.0 ** log_sb
    got = _packed_as_dict(mpc, x_hat, ell, vals, vals["g"], sb)
    ref = mpc._numeric_lmis(x_hat, ell, 1.0, vals=vals, sb=sb)
    assert set(got) == set(ref)
    for name, M in ref.items():
        assert _rel_err(got[name], M) <= REL, (variant, name)
    # the formation bounds too: packed and reference, non-negative, ≥ |M| entry by entry
    # (every computed entry is bounded by the sum of the absolute values of its terms)
    got = _packed_as_dict(mpc, x_hat, ell, vals, vals["g"], sb, absolute=True)
    ref = mpc._numeric_abs(x_hat, ell, 1.0, vals, sb)
    at0 = mpc._numeric_lmis(x_hat, ell, 1.0, g=0.0, vals=vals, sb=sb)
    for name, M in ref.items():
        assert _rel_err(got[name], M) <= REL, (variant, name)
        assert np.all(M >= 0) and np.all(M >= np.abs(at0[name]) * (1 - 1e-12)), name


#: States and cells ℓ of the certified points (a few are infeasible for some variants).
STATES = (([0.8, -0.3], 1), ([-0.05, 0.02], 0), ([0.3, 0.4], 2), ([0.2, -0.1], 1))


def _solved(mpc):
    """The certified points of the cvxpy path at :data:`STATES` (at least two)."""
    out = []
    for x, ell in STATES:
        x = np.array(x)
        try:
            sol = mpc.solve(x, ell)
        except InfeasibleError:   # a state outside the variant's feasible set
            continue
        s = float(np.linalg.norm(x))
        sb = max(s, BOUND_SCALE_FLOOR * float(np.min(mpc.u_max)))
        out.append((sol, x / s, ell, s, sb, mpc._cvxpy_values()))
    assert len(out) >= 2
    return out


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_certificate_equals_reference_exact_bound(mpcs, variant):
    """The packed certificate is the reference ``exact_bound`` on the dict of matrices: the same
    proofs, margins (same names, same order) and the same certified γ̂."""
    mpc = mpcs[variant]
    for sol, x_hat, ell, s, sb, vals in _solved(mpc):
        assert sol.certificate.ok
        build = _deflated_reference(mpc, x_hat, ell, s, vals, sb)
        ref = exact_bound(build, floor=0.0, strict=mpc._strict_names())
        cert = mpc.certify_current(x_hat, ell, s, vals=vals, sb=sb)
        assert cert.ok and mpc._cert_gamma is not None
        assert list(cert.margins) == list(mpc._numeric_lmis(x_hat, ell, s, vals=vals, sb=sb))
        assert cert.proven == ref.certificate.proven
        assert abs(mpc._cert_gamma - ref.value) <= 1e-12 * ref.value
        for k, m in cert.margins.items():
            assert abs(m - ref.certificate.margins[k]) <= 1e-12, k
        # sound: the certified γ̂ is proven on the reference matrices, 0.999·γ̂ is not
        g_hat = mpc._cert_gamma
        assert certify(mpc._numeric_lmis(x_hat, ell, s, g=g_hat, vals=vals, sb=sb),
                       strict=mpc._strict_names()).ok
        assert not certify(mpc._numeric_lmis(x_hat, ell, s, g=0.999 * g_hat, vals=vals,
                                             sb=sb)).ok


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_perturbed_infeasible_points_are_refused(mpcs, variant):
    """A certified point made infeasible in a way no γ can repair is refused: no exact bound,
    a failed certificate naming the broken LMI."""
    mpc = mpcs[variant]
    sol, x_hat, ell, s, sb, vals = _solved(mpc)[0]
    assert mpc.certify_current(x_hat, ell, s, vals=vals, sb=sb).ok
    (i, j) = mpc.S[0]
    # a huge Y_ij: A G + B Y (γ-free rows of (3.31c)) and (3.42) break
    bad = dict(vals, Y=dict(vals["Y"]))
    bad["Y"][(i, j)] = vals["Y"][(i, j)] * 1e4 + 10.0
    cert = mpc.certify_current(x_hat, ell, s, vals=bad, sb=sb)
    assert not cert.ok and mpc._cert_gamma is None
    assert any(n.startswith((f"3.31c[{i},{j}]", f"3.42[{i},{j}]")) for n in cert.failed)
    # G_j + G_jᵀ − Q_i indefinite: every LMI of the pairs into cell j fails
    bad = dict(vals, G=list(vals["G"]))
    bad["G"][j] = vals["G"][j] - 10.0 * np.eye(mpc.nx) * float(np.abs(vals["Q"][i]).max())
    cert = mpc.certify_current(x_hat, ell, s, vals=bad, sb=sb)
    assert not cert.ok and mpc._cert_gamma is None
    assert f"3.42[{i},{j}]" in cert.failed
    # the state outside E(Q_ℓ): (3.31b) fails
    cert = mpc.certify_current(x_hat * 1e3, ell, s, vals=vals, sb=sb)
    assert not cert.ok and "3.31b" in cert.failed
    # a non-finite value is an error naming the matrix, not a certificate
    bad = dict(vals, Q=list(vals["Q"]))
    bad["Q"][0] = np.full((mpc.nx, mpc.nx), np.nan)
    with pytest.raises(DimensionError, match="must be finite"):
        mpc.certify_current(x_hat, ell, s, vals=bad, sb=sb)


def test_vehicle_packed_certificate_agrees(ipm_results):
    """The vehicle case (26 vertex blocks, ∆ of three 1 × 1 blocks, Euclidean δ bound): the
    IPM's point at a closed-loop state, packed vs the reference."""
    from lpvctrl.cases import vehicle_yaw as vy

    mpc = vy.make_controller(backend="ipm")
    seen = ipm_results(mpc)     # the IPM's solutions (the controller keeps a warm iterate)
    x = np.array([0.3, 0.01, 0.1])
    sol = mpc.solve(x, 2)
    assert sol.certificate.ok and sol.solver == "IPM"
    s = float(np.linalg.norm(x))
    sb = max(s, BOUND_SCALE_FLOOR * float(np.min(mpc.u_max)))
    vals = mpc._dense.values(seen[-1].z)
    rng = np.random.default_rng(5)
    for _ in range(5):   # the solved point and random ones, every cell
        ell = int(rng.integers(mpc.sys.n_cells))
        got = _packed_as_dict(mpc, x / s, ell, vals, vals["g"], sb)
        ref = mpc._numeric_lmis(x / s, ell, s, vals=vals, sb=sb)
        assert set(got) == set(ref) and len(got) == 58
        for name, M in ref.items():
            assert _rel_err(got[name], M) <= REL, name
        vals = _random_vals(mpc, rng, 1.0)
    vals = mpc._dense.values(seen[-1].z)
    ref = exact_bound(_deflated_reference(mpc, x / s, 2, s, vals, sb), floor=0.0,
                      strict=mpc._strict_names())
    cert = mpc.certify_current(x / s, 2, s, vals=vals, sb=sb)
    assert cert.ok and cert.proven == ref.certificate.proven
    assert abs(mpc._cert_gamma - ref.value) <= 1e-12 * ref.value


# ---------------------------------------------------------------- the margin kernel
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 14),
       kind=st.sampled_from(["spread", "equal", "cluster at min", "near singular", "indefinite"]))
def test_margin_kernel_equals_eigvalsh(seed, n, kind):
    """The certificate's margins (λmin of the Jacobi-scaled matrix by Laguerre-shrunk Sturm
    brackets) equal ``lmi_margin`` (LAPACK ``eigvalsh``) to round-off, on spectra where
    Laguerre's points are fast (spread), slow (equal, clustered) or cross zero."""
    from lpvctrl.lmi.core import lmi_margin, lmi_margin_batch

    rng = np.random.default_rng(seed)
    V = np.linalg.qr(rng.standard_normal((n, n)))[0]
    w = {"spread": np.sort(10.0 ** rng.uniform(-12, 1, n)),
         "equal": np.full(n, 0.7),
         "cluster at min": np.r_[np.full(n - 1, 1e-3), 2.0],
         "near singular": np.r_[1e-15, np.linspace(0.5, 2.0, n - 1)],
         "indefinite": np.linspace(-1.0, 2.0, n)}[kind]
    H = (V * w) @ V.T
    D = 10.0 ** rng.uniform(-3, 3, n)
    M = 0.5 * (H + H.T) * D[:, None] * D[None, :]
    ref = lmi_margin(M)
    got = float(lmi_margin_batch([M])[0])
    assert abs(got - ref) <= 1e-12 * max(1.0, abs(ref)), (got, ref)


@pytest.mark.parametrize("unc, kw", [(True, dict(u_max=[0.7], y_max=[1.0, 2.0])),
                                     (False, dict(u_max=[0.9]))])
def test_active_componentwise_bound_is_solved_with_a_margin(unc, kw):
    """The diagonal bound X_hh ≤ u²max,h of the componentwise (3.42) was solved as ``≥ 0``:
    active, Clarabel returned it a rounding below 0 and the strict certificate refused a
    feasible state (x = (0.8, −0.3), ℓ = 1 and 5 of 40 random states: InfeasibleError on the
    cvxpy path where the IPM certified a point). With the LMIs' margin both backends answer
    the same states, with the same γ."""
    rng = np.random.default_rng(1)
    states = [(np.array([0.8, -0.3]), 1)] + [
        (rng.uniform(-1, 1, 2) * 10 ** rng.uniform(-1, 0.3), int(rng.integers(3)))
        for _ in range(12)]
    out = {}
    for backend in ("cvxpy", "ipm"):
        mpc = PiecewiseMPC(_system(unc), np.diag([1.0, 0.1]), np.array([[0.1]]),
                           backend=backend, **kw)
        got = []
        for x, ell in states:
            try:
                sol = mpc.solve(x, ell)
                assert sol.certificate.ok
                got.append(sol.gamma)
            except InfeasibleError:
                got.append(None)
        out[backend] = got
    assert out["cvxpy"][0] is not None
    for a, b in zip(out["cvxpy"], out["ipm"], strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert a == pytest.approx(b, rel=1e-3)
