"""The robust-MPC SDP as dense LMI data for :func:`lpvctrl.lmi.ipm.solve_lmi`.

The LMIs of (3.10)/(3.11)/(3.19) are affine in the decision variables
``z = (Q, Y, γ, X, Λ, T)``. Their data ``F_j(z) = F_j0 + Σ_p z_p F_jp`` is obtained by evaluating
the *same* numeric block builders that the certificate uses (:mod:`lpvctrl.mpc.constraints`) at
``z = 0`` and at the unit vectors, so the fast path solves exactly the problem the cvxpy path
states and the certificate checks. Only the data that depends on the state (the (3.10c) block
and the margin) changes between solves; the previous gain F̄ of (3.19) changes the ``_prev``
family's columns, which are re-evaluated when F̄ changes.

The layout matches the cvxpy problem built by :class:`~lpvctrl.mpc.kothare.RobustMPC`: scaled
coordinates, the same margins (``M ⪰ m·I``, ``m`` relative to ``‖x̃‖²``, a tenth of it on the
F̄ family, ``λ, t ≥ MPC_LMI_MARGIN``).
"""

from __future__ import annotations

import numpy as np

from ..lmi.core import _sym_block_np
from ..lmi.ipm import LMIBlocks, pack_blocks
from . import constraints as cons

#: LMI families of (3.19) whose margin is ``prev_margin_factor`` times the margin (as in the
#: cvxpy problem of :class:`~lpvctrl.mpc.kothare.RobustMPC`).
PREV_MARGIN_PREFIXES = ("decrease_prev", "input_prev", "output_prev")


class _Layout:
    """Positions of the named variables inside ``z``."""

    def __init__(self):
        self.slots: list[tuple[str, tuple, str]] = []   # (name, shape, kind)
        self.size = 0
        self.offsets: dict[str, slice] = {}

    def add(self, name: str, shape: tuple, kind: str = "full"):
        n = shape[0] * (shape[0] + 1) // 2 if kind == "sym" else int(np.prod(shape))
        self.offsets[name] = slice(self.size, self.size + n)
        self.slots.append((name, shape, kind))
        self.size += n

    def unpack(self, z: np.ndarray) -> dict:
        out = {}
        for name, shape, kind in self.slots:
            v = z[self.offsets[name]]
            if kind == "sym":
                n = shape[0]
                M = np.zeros((n, n))
                M[np.triu_indices(n)] = v
                out[name] = M + np.triu(M, 1).T
            elif shape:
                out[name] = v.reshape(shape)
            else:
                out[name] = float(v[0])
        return out


def _twins(names, F0, Fp, w) -> dict[int, int]:
    """Blocks whose data equals an earlier block's exactly (index → index of the first copy).

    Identical LMIs arise where vertices differ only in rows an output constraint does not see
    (the NPP embedding's five vertices share the row of N, so (3.13) for |x1| ≤ 10 is one
    LMI five times). The state-dependent (3.10c) block is never merged.
    """
    out = {}
    for j in range(len(F0)):
        if names[j] == "initial":
            continue
        for k in range(j):
            if (k not in out and names[k] != "initial" and F0[k].shape == F0[j].shape
                    and w[k] == w[j] and np.array_equal(F0[k], F0[j])
                    and np.array_equal(Fp[k], Fp[j])):
                out[j] = k
                break
    return out


class DenseForm:
    """Dense LMI data of one :class:`~lpvctrl.mpc.kothare.RobustMPC` problem.

    Parameters
    ----------
    mpc : RobustMPC
    """

    def __init__(self, mpc):
        self.mpc = mpc
        nx, nu = mpc.nx, mpc.nu
        lay = _Layout()
        lay.add("Q", (nx, nx), "sym")
        lay.add("Y", (nu, nx))
        lay.add("g", ())
        self.families = [""] + (["_prev"] if mpc.multirate else [])
        for tag in self.families:
            self._add_multipliers(lay, tag)
        self.layout = lay
        self.P = lay.size
        if mpc.multirate:
            # the F̄ family sees Y = F̄Q; its columns are evaluated once with that product as a
            # pseudo-variable "Yp" after the real ones, and contracted with F̄ when F̄ changes
            lay.add("Yp", (nu, nx))
        self.c = np.zeros(self.P)
        self.c[lay.offsets["g"]] = 1.0
        self.d = mpc._scaled_data()
        names, F0, Fp_ext, w = self._evaluate(np.zeros(nx))
        twins = _twins(names, F0, Fp_ext, w)
        keep = [j for j in range(len(F0)) if j not in twins]   # an exact reduction
        #: names of the LMIs that are solved; :attr:`duplicates` maps each dropped one to its twin
        self.names = [names[j] for j in keep]
        self.duplicates = {names[j]: names[k] for j, k in twins.items()}
        self.F0_base = [F0[j] for j in keep]
        self.margin_w = w[keep]
        Fp_ext = [Fp_ext[j] for j in keep]
        self._Fp_real = [F[:self.P] for F in Fp_ext]
        self._Fp_yp = [F[self.P:] for F in Fp_ext]
        self._set_Fp(self._Fp_real)
        self._Fbar = None
        if mpc.multirate:
            self.set_previous_gain(np.zeros((nu, nx)))
        self.initial = self.names.index("initial")
        self._offsets = self._packed.offsets
        self._eye = np.concatenate([np.eye(F.shape[0]).reshape(-1) for F in self.F0_base])

    # -- layout --------------------------------------------------------------------------
    def _add_multipliers(self, lay: _Layout, tag: str):
        mpc = self.mpc
        c = mpc.con
        if c.u_max is not None and c.u_norm == "componentwise":
            if c.X_diagonal:
                lay.add(f"Xdiag{tag}", (mpc.nu,))
            else:
                lay.add(f"X{tag}", (mpc.nu, mpc.nu), "sym")
        if mpc.algorithm == "B":
            r = len(mpc.blocks)
            for i in range(len(mpc.A)):
                lay.add(f"lam{tag}_{i}", (r,))
            if c.y_max is not None:
                n_rows = 1 if c.y_norm == "euclidean" else c.C_y.shape[0]
                for l in range(n_rows):
                    for i in range(len(mpc.A)):
                        lay.add(f"t{tag}_{l}_{i}", (r,))

    def multiplier_values(self, vals: dict, tag: str) -> dict:
        """The ``mv`` dict of :meth:`RobustMPC._lmi_family` (numeric, scaled coordinates)."""
        mpc = self.mpc
        mv = {}
        if f"X{tag}" in vals:
            mv["X"] = vals[f"X{tag}"]
        elif f"Xdiag{tag}" in vals:
            mv["X"] = np.diag(vals[f"Xdiag{tag}"])
            mv["_xd"] = vals[f"Xdiag{tag}"]
        if mpc.algorithm == "B":
            nv = len(mpc.A)
            mv["lam"] = [vals[f"lam{tag}_{i}"] for i in range(nv)]
            rows = sorted({int(k.split("_")[-2]) for k in vals if k.startswith(f"t{tag}_")
                           and (tag or not k.startswith("t_prev"))})
            if rows:
                mv["t"] = [[vals[f"t{tag}_{l}_{i}"] for i in range(nv)] for l in rows]
        return mv

    # -- data ----------------------------------------------------------------------------
    def _blocks(self, z: np.ndarray, x: np.ndarray):
        """All constraint matrices at ``z`` (same order as the cvxpy problem)."""
        mpc = self.mpc
        vals = self.layout.unpack(z)
        Q, Y, g = vals["Q"], vals["Y"], vals["g"]
        mats = [("initial", _sym_block_np(cons.initial_state_blocks(x.reshape(-1, 1), Q)), 1.0)]
        fams = [("", Y)] + ([("_prev", vals["Yp"])] if "Yp" in vals else [])
        for tag, Yk in fams:
            mv = self.multiplier_values(vals, tag)
            for name, blocks in mpc._lmi_family(self.d, Q, Yk, g, mv, True, tag).items():
                w = mpc.prev_margin_factor if name.startswith(PREV_MARGIN_PREFIXES) else 1.0
                M = (np.array([[float(np.asarray(blocks[0][0]).reshape(()))]])
                     if len(blocks) == 1 and len(blocks[0]) == 1 else _sym_block_np(blocks))
                mats.append((name, M, w))
        mats.append(("Q", Q, 1.0))
        # λ, t ≥ margin (fixed): one scalar block per entry, margin weight −1 marks "fixed"
        for tag in self.families:
            for key in vals:
                if key.startswith((f"lam{tag}_", f"t{tag}_")) and (
                        tag or not key.startswith(("lam_prev", "t_prev"))):
                    for e, v in enumerate(np.atleast_1d(vals[key])):
                        mats.append((f"{key}[{e}]", np.array([[v]]), -1.0))
        return mats

    def _evaluate(self, x):
        P = self.layout.size
        base = self._blocks(np.zeros(P), x)
        names = [m[0] for m in base]
        F0 = [m[1] for m in base]
        w = np.array([m[2] for m in base])
        Fp = [np.zeros((P,) + M.shape) for M in F0]
        for p in range(P):
            e = np.zeros(P)
            e[p] = 1.0
            for j, (_, M, _) in enumerate(self._blocks(e, x)):
                Fp[j][p] = M - F0[j]
        return names, F0, Fp, w

    def set_previous_gain(self, Fbar_scaled: np.ndarray):
        """Columns of the F̄ family (3.19c–e) for a new previous gain.

        With ``Yp = F̄Q`` the column of the ``Q``-variable ``q`` (basis matrix ``E_q``) gains
        ``Σ_ab (F̄ E_q)_ab · column(Yp_ab)``.
        """
        if self._Fbar is not None and np.array_equal(Fbar_scaled, self._Fbar):
            return
        self._Fbar = np.array(Fbar_scaled, dtype=float)
        sl = self.layout.offsets["Q"]
        nq = sl.stop - sl.start
        E = np.zeros(self.layout.size)
        Mq = np.empty((nq, self._Fbar.size))
        for q in range(nq):
            E[:] = 0.0
            E[sl.start + q] = 1.0
            Mq[q] = (self._Fbar @ self.layout.unpack(E)["Q"]).reshape(-1)
        Fp = []
        for real, yp in zip(self._Fp_real, self._Fp_yp, strict=True):
            F = real.copy()
            F[sl] += np.tensordot(Mq, yp, axes=(1, 0))
            Fp.append(F)
        self._set_Fp(Fp)

    def _set_Fp(self, Fp: list):
        self.Fp = Fp
        self._packed = pack_blocks(self.F0_base, Fp)

    def blocks(self, x_scaled: np.ndarray, margin: float) -> LMIBlocks:
        """The LMI data for the state ``x̃`` and the relative margin ``m``."""
        base = self._packed
        shift = np.where(self.margin_w < 0, self.mpc.margin, self.margin_w * margin)
        F0 = base.F0 - np.repeat(shift, base.sizes ** 2) * self._eye
        o, n = int(self._offsets[self.initial]), int(base.sizes[self.initial])
        init = F0[o:o + n * n].reshape(n, n)        # a view: (3.10c) gets the state
        init[1:, 0] = x_scaled
        init[0, 1:] = x_scaled
        return LMIBlocks(base.sizes, F0, base.Fp)

    @property
    def n_variables(self) -> int:
        return self.P

    def unpack(self, z: np.ndarray) -> dict:
        """Named values of a solution ``z`` (the F̄Q pseudo-variable excluded)."""
        full = np.zeros(self.layout.size)
        full[:self.P] = z
        out = self.layout.unpack(full)
        out.pop("Yp", None)
        return out


__all__ = ["DenseForm"]
