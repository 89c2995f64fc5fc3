"""The piecewise MPC SDP (3.31), (3.42)/(3.43) as dense LMI data for :mod:`lpvctrl.lmi.ipm`.

Every constraint of :meth:`lpvctrl.mpc.piecewise.PiecewiseMPC._lmi_family` is affine in the
decision vector ``z = (Q_i, G_j, Y_ij, λ_ij, X_ij, t̃_ijr, γ̂)``. Its data
``F(z) = F0 + Σ_p z_p F_p`` is obtained by evaluating that *same* family (the numpy builders of
:mod:`lpvctrl.mpc.constraints`) at ``z = 0`` and at the unit vectors, once, at construction, so
the dense path solves exactly the problem the cvxpy path states and the certificate checks.

What changes between solves, and how:

* the state ``x̂`` enters only the first column of (3.31b) (``F0``, patched in place);
* the cell ``ℓ`` of ρ(k−1) decides which ``Q_ℓ`` (3.31b) constrains: the columns of that one
  block are precomputed per cell;
* the normalized bounds ``(u_max/s)²`` and ``1/s²`` enter only constant terms (the ``u²max I``
  block of (3.42), the diagonal bound of the componentwise (3.42), the ``σ I`` block of
  (3.43)); ``F0`` is affine in them and its derivative blocks are evaluated once too.

The margins are those of the cvxpy problem: ``M ⪰ margin·I`` on every matrix constraint (LMIs
and ``Q_i, Λ_ij, T̃_ij ≻ 0``) and ``≥ margin`` on the diagonal bound ``X_hh ≤ u²max,h``
(1 × 1 blocks; without it an active bound failed the strict certificate), the margin chosen
per solve (the controller's ``margins`` ladder).
"""

from __future__ import annotations

import numpy as np

from ..lmi.core import sym_block_np
from ..lmi.ipm import LMIBlocks, pack_blocks
from .dense_form import _Layout

__all__ = ["PiecewiseDense"]


class PiecewiseDense:
    """Dense LMI data of one :class:`~lpvctrl.mpc.piecewise.PiecewiseMPC` problem.

    Parameters
    ----------
    mpc : PiecewiseMPC
        Its ``_lmi_family`` is the single source of the constraints.
    """

    def __init__(self, mpc):
        self.mpc = mpc
        nx, nu, K = mpc.nx, mpc.nu, mpc.sys.n_cells
        self.K = K
        lay = _Layout()
        for i in range(K):
            lay.add(f"Q{i}", (nx, nx), "sym")
        for j in range(K):
            lay.add(f"G{j}", (nx, nx))
        for (i, j) in mpc.S:
            lay.add(f"Y{i},{j}", (nu, nx))
        r = len(mpc._blocks)
        if mpc._has_unc:
            for (i, j) in mpc.S:
                lay.add(f"lam{i},{j}", (r,))
        self.componentwise = bool(np.ndim(mpc.u_max))
        if self.componentwise:
            for (i, j) in mpc.S:
                lay.add(f"X{i},{j}", (nu, nu), "sym")
        for key in mpc._Tv:
            lay.add("t{},{},{}".format(*key), (r,))
        lay.add("g", ())
        self.layout = lay
        self.P = P = lay.size
        self.c = np.zeros(P)
        self.c[lay.offsets["g"]] = 1.0
        n_u2 = nu if self.componentwise else 0
        u2_zero = np.zeros(nu) if self.componentwise else 0.0

        # the constant part at u2 = 0, 1/s² = 0 and the unit-vector columns (x̂ = 0, ℓ = 0:
        # the (3.31b) block is rebuilt per cell below)
        z = np.zeros(P)
        names, F0 = self._evaluate(z, u2_zero, 0.0)
        self.names = names
        Fp = [np.zeros((P,) + M.shape) for M in F0]
        for p in range(P):
            z[:] = 0.0
            z[p] = 1.0
            for k, M in enumerate(self._evaluate(z, u2_zero, 0.0)[1]):
                Fp[k][p] = M - F0[k]
        # derivatives of F0 in the bounds: (u2)_h and 1/s²
        z[:] = 0.0
        self._dF0_u2 = []
        for h in range(n_u2):
            e = np.zeros(nu)
            e[h] = 1.0
            self._dF0_u2.append(self._flat([M - B for M, B in
                                            zip(self._evaluate(z, e, 0.0)[1], F0, strict=True)]))
        if not self.componentwise:
            self._dF0_u2.append(self._flat([M - B for M, B in
                                            zip(self._evaluate(z, 1.0, 0.0)[1], F0,
                                                strict=True)]))
        self._dF0_is2 = self._flat([M - B for M, B in
                                    zip(self._evaluate(z, u2_zero, 1.0)[1], F0, strict=True)])
        # margins: M ⪰ margin·I on matrix constraints, ≥ margin on the diagonal bound (the
        # 1 × 1 blocks): F0 − margin·I of every block, per solve (the margin ladder)
        self._kinds = self._kinds_list
        self.initial = names.index("3.31b")
        self._packed = pack_blocks(F0, Fp)
        sizes = self._packed.sizes
        self._eye = np.concatenate([np.eye(int(n)).reshape(-1) for n in sizes])
        self._F0_base = self._packed.F0
        o = int(self._packed.offsets[self.initial])
        n0 = int(sizes[self.initial])
        self._init_slice = slice(o, o + n0 * n0)
        self._n0 = n0
        # (3.31b) columns per cell ℓ: only the entries of Q_ℓ appear, in the trailing block
        self._init_cols = []
        for ell in range(K):
            cols = np.zeros((P, n0, n0))
            sl = lay.offsets[f"Q{ell}"]
            for p in range(sl.start, sl.stop):
                e = np.zeros(P)
                e[p] = 1.0
                cols[p, 1:, 1:] = lay.unpack(e)[f"Q{ell}"]
            self._init_cols.append(cols.reshape(P, -1))
        self._by_cell: dict[int, LMIBlocks] = {}

    # -- evaluation of the one source --------------------------------------------------
    def values(self, z: np.ndarray) -> dict:
        """The named variable values of ``z`` in the argument form of ``_lmi_family``."""
        mpc = self.mpc
        v = self.layout.unpack(np.asarray(z, dtype=float))
        K = self.K
        return dict(
            Q=[v[f"Q{i}"] for i in range(K)], G=[v[f"G{j}"] for j in range(K)],
            Y={p: v["Y{},{}".format(*p)] for p in mpc.S},
            lam={p: v["lam{},{}".format(*p)] for p in mpc.S} if mpc._has_unc else {},
            X={p: v["X{},{}".format(*p)] for p in mpc.S} if self.componentwise else {},
            t={key: v["t{},{},{}".format(*key)] for key in mpc._Tv}, g=float(v["g"]))

    def _evaluate(self, z, u2, inv_s2):
        """Every constraint matrix at ``z`` (x̂ = 0, ℓ = 0), in the order of ``_lmi_family``;
        a ``nonneg`` vector becomes one 1 × 1 block per entry."""
        vals = self.values(z)
        fam = self.mpc._lmi_family(np.zeros((self.mpc.nx, 1)), vals["Q"][0], vals["Q"],
                                   vals["G"], vals["Y"], vals["g"], vals["lam"], vals["X"],
                                   vals["t"], u2, inv_s2)
        names, mats, kinds = [], [], []
        for name, (kind, val) in fam.items():
            if kind == "lmi":
                mats.append(sym_block_np(val))
            elif kind == "pd":
                mats.append(np.asarray(val, dtype=float))
            else:
                for h, e in enumerate(np.atleast_1d(np.asarray(val, dtype=float))):
                    names.append(f"{name}[{h}]")
                    mats.append(np.array([[e]]))
                    kinds.append(kind)
                continue
            names.append(name)
            kinds.append(kind)
        self._kinds_list = kinds
        return names, mats

    @staticmethod
    def _flat(mats) -> np.ndarray:
        return np.concatenate([np.asarray(M, dtype=float).reshape(-1) for M in mats])

    # -- per solve -----------------------------------------------------------------------
    def blocks(self, x_hat: np.ndarray, ell: int, u2, inv_s2: float,
               margin: float | None = None) -> LMIBlocks:
        """The LMI data at the normalized state ``x̂``, cell ``ℓ`` and bounds ``u2``, ``1/s²``,
        every block shifted by ``margin`` (default the controller's)."""
        m = self.mpc.margin if margin is None else margin
        F0 = self._F0_base - m * self._eye + inv_s2 * self._dF0_is2
        for h, d in enumerate(self._dF0_u2):
            F0 = F0 + float(np.atleast_1d(u2)[h]) * d
        init = F0[self._init_slice].reshape(self._n0, self._n0)   # a view
        init[1:, 0] = x_hat
        init[0, 1:] = x_hat
        blk = self._by_cell.get(ell)
        if blk is None:
            Fp = self._packed.Fp.copy()
            Fp[:, self._init_slice] = self._init_cols[ell]
            # one object per cell: its sparsity pattern (lmi.ipm) is computed once
            blk = LMIBlocks(self._packed.sizes, F0, np.ascontiguousarray(Fp))
            self._by_cell[ell] = blk
        blk.F0 = F0
        return blk
