"""One source for the solved and the checked piecewise LMIs (3.31b), (3.31c), (3.42), (3.43).

Each block builder of :mod:`lpvctrl.mpc.constraints` is evaluated once on numpy arrays and once
on cvxpy variables/parameters holding the same values; both must give the same matrix. The same
is checked for the whole :class:`PiecewiseMPC`: the cvxpy constraints of its problem and its
numeric certificate ``_numeric_lmis`` at the same point — so the two can never drift apart.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpvctrl.errors import ArgumentError
from lpvctrl.lmi.core import sym_block, sym_block_np
from lpvctrl.mpc import constraints as cons
from lpvctrl.mpc.piecewise import PiecewiseMPC, psd_factor
from lpvctrl.systems import Partition, PiecewisePolytopicSystem

N_STATES = 25
TOL = 1e-12


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.max(np.abs(a - b), initial=0.0)) <= TOL * max(
        1.0, float(np.max(np.abs(a), initial=0.0)))


def _spd(rng, n):
    M = rng.normal(size=(n, n))
    return M @ M.T + 0.1 * np.eye(n)


class _Pair:
    """The same random value as a numpy array (``.np``) and as a cvxpy leaf (``.cp``)."""

    def __init__(self, value, kind="var"):
        self.np = np.asarray(value, dtype=float)
        sym = self.np.ndim == 2 and self.np.shape[0] == self.np.shape[1] and np.array_equal(
            self.np, self.np.T)
        shape = self.np.shape
        if kind == "par":
            self.cp = cp.Parameter(shape, nonneg=bool(np.all(self.np >= 0)))
        else:
            self.cp = cp.Variable(shape, symmetric=sym) if sym else cp.Variable(shape)
        self.cp.value = self.np


def _state(rng):
    """A random point of every argument of the builders: nx = 3, nu = 2, ∆ blocks (1, 2),
    a rank-2 ``Q1`` factor, two output rows."""
    nx, nu, blocks, ny = 3, 2, (1, 2), 2
    n_p = sum(blocks)
    Xv = _spd(rng, nu)
    return dict(
        A=rng.normal(size=(nx, nx)), B=rng.normal(size=(nx, nu)), Bp=rng.normal(size=(nx, n_p)),
        Cq=rng.normal(size=(n_p, nx)), Dqu=rng.normal(size=(n_p, nu)),
        L1=rng.normal(size=(2, nx)), Rh=rng.normal(size=(nu, nu)), c=rng.normal(size=(ny, nx)),
        y_max=float(rng.uniform(0.5, 2.0)), blocks=blocks,
        x=_Pair(rng.normal(size=(nx, 1)), "par"),
        Qi=_Pair(_spd(rng, nx)), Qj=_Pair(_spd(rng, nx)), G=_Pair(rng.normal(size=(nx, nx))),
        Y=_Pair(rng.normal(size=(nu, nx))), g=_Pair(rng.uniform(0.1, 5.0)),
        lam=_Pair(rng.uniform(0.1, 2.0, len(blocks))), t=_Pair(rng.uniform(0.1, 2.0, len(blocks))),
        X=_Pair(Xv), u2=_Pair(rng.uniform(0.1, 4.0), "par"),
        u2v=_Pair(rng.uniform(0.1, 4.0, nu), "par"), inv_s2=_Pair(rng.uniform(0.1, 10.0), "par"))


def _builds(d, k):
    """Every builder at the point ``d``, with the leaves of kind ``k`` ("np" or "cp")."""
    v = {n: getattr(a, k) for n, a in d.items() if isinstance(a, _Pair)}
    Lam = cons.multiplier_blocks(v["lam"], d["blocks"])
    T = cons.multiplier_blocks(v["t"], d["blocks"])
    A, B, Bp, Cq, Dqu = d["A"], d["B"], d["Bp"], d["Cq"], d["Dqu"]
    lmis = {
        "3.31b": cons.initial_state_blocks(v["x"], v["Qi"]),
        "3.31c": cons.piecewise_vertex_blocks(A, B, v["G"], v["Qi"], v["Qj"], v["Y"], v["g"],
                                              d["L1"], d["Rh"], Bp, Cq, Dqu, Lam),
        "3.31c no L1": cons.piecewise_vertex_blocks(A, B, v["G"], v["Qi"], v["Qj"], v["Y"],
                                                    v["g"], np.zeros((0, 3)), d["Rh"], Bp, Cq,
                                                    Dqu, Lam),
        "3.31c no unc": cons.piecewise_vertex_blocks(A, B, v["G"], v["Qi"], v["Qj"], v["Y"],
                                                     v["g"], d["L1"], d["Rh"]),
        "3.42": cons.piecewise_input_blocks_euclidean(v["G"], v["Qi"], v["Y"], v["u2"]),
        "3.42 comp": cons.piecewise_input_blocks_componentwise(v["G"], v["Qi"], v["Y"], v["X"]),
        "3.43": cons.piecewise_output_blocks(A, B, v["G"], v["Qi"], v["Y"], d["c"], d["y_max"],
                                             v["inv_s2"], Bp, Cq, Dqu, T),
        "3.43 no unc": cons.piecewise_output_blocks(A, B, v["G"], v["Qi"], v["Y"], d["c"],
                                                    d["y_max"], v["inv_s2"]),
    }
    plain = {"Lam": Lam, "T": T, "3.42 diag": cons.input_diagonal_slack(v["X"], v["u2v"]),
             "3.41": cons.relaxed_inverse_block(v["G"], v["Qi"])}
    return lmis, plain


def test_builders_agree_on_numpy_and_cvxpy():
    rng = np.random.default_rng(2024)
    for trial in range(N_STATES):
        d = _state(rng)
        lmi_np, plain_np = _builds(d, "np")
        lmi_cp, plain_cp = _builds(d, "cp")
        for name, blocks in lmi_np.items():
            M = sym_block_np(blocks)
            assert _close(M, sym_block(lmi_cp[name]).value), (trial, name)
        for name, val in plain_np.items():
            assert _close(val, plain_cp[name].value), (trial, name)
        # the builders are not vacuous: (3.41) is the (1,1) block, Λ has the block structure
        np.testing.assert_allclose(plain_np["3.41"], d["G"].np + d["G"].np.T - d["Qi"].np)
        lam = d["lam"].np
        np.testing.assert_array_equal(np.diag(plain_np["Lam"]), [lam[0], lam[1], lam[1]])
        assert sym_block_np(lmi_np["3.31c"]).shape == (3 + 2 + 2 + 3 + 3,) * 2
        assert sym_block_np(lmi_np["3.31c no L1"]).shape == (3 + 2 + 3 + 3,) * 2


# ---------------------------------------------------------------- the whole problem
def corner(rho):
    """The 2-state, 1-input model of tests/test_mpc_piecewise.py."""
    A = np.array([[1.0 + 0.02 * rho, 0.1], [0.0, 0.9 - 0.1 * rho]])
    B = np.array([[0.05], [0.2 + 0.05 * rho]])
    return A, B


def make_sys(unc=True):
    part = Partition.grid_1d([0.0, 1.0, 2.0])
    kw = dict(C=np.array([[1.0, 0.0], [0.3, 1.0]]), dt=1.0)
    if unc:
        kw.update(Bp=np.array([[0.05, 0.0], [0.0, 0.05]]), Cq=np.array([[1.0, 0.0], [0.0, 0.0]]),
                  Dqu=np.array([[0.0], [0.5]]), blocks=(1, 1))
    return PiecewisePolytopicSystem.from_function(part, corner, **kw)


def _randomize(mpc, rng):
    """Random values for every variable of the problem (symmetric where declared)."""
    for var in mpc.problem.variables():
        val = rng.normal(size=var.shape)
        if var.attributes["symmetric"]:
            val = val + val.T
        var.value = val


VARIANTS = {
    "uncertain, Euclidean u, Euclidean y": dict(unc=True, u_max=1.0, y_max=1.2),
    "uncertain, componentwise u and y": dict(unc=True, u_max=[0.7], y_max=[1.0, 2.0]),
    "no uncertainty, semidefinite Q1": dict(unc=False, u_max=2.0, y_max=[3.0, 1.5],
                                            Q1=np.diag([1.0, 0.0])),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_solved_and_certified_lmis_are_the_same(variant):
    kw = dict(VARIANTS[variant])
    unc = kw.pop("unc")
    Q1 = kw.pop("Q1", np.diag([1.0, 0.1]))
    mpc = PiecewiseMPC(make_sys(unc), Q1, np.array([[0.1]]), **kw)
    rng = np.random.default_rng(7)
    K = mpc.sys.n_cells
    for trial in range(N_STATES):
        _randomize(mpc, rng)
        x_hat = rng.normal(size=mpc.nx)
        ell = int(rng.integers(K))
        s = float(rng.uniform(0.05, 20.0))
        # the parameter values solve() sets at scale s
        mpc.x_par.value = x_hat
        mpc.sel_par.value = np.eye(K)[ell]
        mpc.u2_par.value = (np.asarray(mpc.u_max) / s) ** 2
        mpc.is2_par.value = 1.0 / s ** 2
        num = mpc._numeric_lmis(x_hat, ell, s)
        assert set(num) == set(mpc.lmi_names) | set(mpc._slack_expr)
        for name in mpc.lmi_names:
            assert _close(num[name], mpc._lmi_expr[name].value), (variant, trial, name)
        for name, v in mpc._slack_expr.items():
            assert _close(num[name], np.diag(v.value)), (variant, trial, name)
        # γ enters affinely through the γI blocks only: a different g changes (3.31c) alone
        other = mpc._numeric_lmis(x_hat, ell, s, g=float(mpc.gv.value) + 1.0)
        changed = {n for n in num if not np.array_equal(num[n], other[n])}
        assert changed and all(n.startswith("3.31c") for n in changed)
    names = mpc.lmi_names
    assert any(n.startswith("3.43") for n in names)
    assert any(n.startswith("Lam") for n in names) == unc
    if np.ndim(kw["u_max"]):
        assert mpc._slack_expr


def test_psd_factor_is_psd_sqrt_factor():
    rng = np.random.default_rng(3)
    for _ in range(N_STATES):
        V = rng.normal(size=(4, 2))
        M = V @ V.T  # rank 2
        L = psd_factor(M, "Q1", strict=False)
        assert L.shape == (2, 4)
        np.testing.assert_allclose(L.T @ L, M, atol=1e-12 * np.abs(M).max())
        np.testing.assert_array_equal(L, cons.psd_sqrt(M, "Q1", definite=False, factor=True))
        S = cons.psd_sqrt(M, "Q1", definite=False)
        np.testing.assert_allclose(S @ S, M, atol=1e-10 * np.abs(M).max())
    with pytest.raises(ArgumentError, match="R must be positive definite"):
        psd_factor(np.diag([1.0, 0.0]), "R", strict=True)
    with pytest.raises(ArgumentError, match="Q1 must be positive semidefinite"):
        psd_factor(np.diag([1.0, -1.0]), "Q1", strict=False)
    with pytest.raises(ArgumentError, match="Q1 must be symmetric"):
        psd_factor(np.array([[1.0, 1.0], [0.0, 1.0]]), "Q1", strict=False)


@settings(max_examples=40, deadline=None)
@given(slots=st.lists(st.tuples(st.sampled_from(["sym", "full", "scalar"]),
                                st.integers(1, 5), st.integers(1, 4)), min_size=1, max_size=8),
       seed=st.integers(0, 2**32 - 1))
def test_layout_unpack_is_the_slotwise_definition(slots, seed):
    """The piecewise dense layout's one-gather ``unpack`` equals the slot-by-slot reading of
    ``z``: a symmetric value from its upper triangle by rows, a full one row-major, a scalar
    as a float (and a second call, from the cached gather, the same)."""
    from lpvctrl.mpc.dense_form import _Layout

    lay = _Layout()
    for i, (kind, n, m) in enumerate(slots):
        if kind == "sym":
            lay.add(f"v{i}", (n, n), "sym")
        elif kind == "full":
            lay.add(f"v{i}", (n, m))
        else:
            lay.add(f"v{i}", ())
    z = np.random.default_rng(seed).normal(size=lay.size)
    for _ in range(2):
        got = lay.unpack(z)
        at = 0
        for i, (kind, n, m) in enumerate(slots):
            if kind == "sym":
                k = n * (n + 1) // 2
                M = np.zeros((n, n))
                M[np.triu_indices(n)] = z[at:at + k]
                want = M + np.triu(M, 1).T
            elif kind == "full":
                k = n * m
                want = z[at:at + k].reshape(n, m)
            else:
                k = 1
                want = float(z[at])
            at += k
            np.testing.assert_array_equal(got[f"v{i}"], want)
            assert isinstance(got[f"v{i}"], float) == (kind == "scalar")
        assert at == lay.size
