"""The dense backend: the SDP of a :class:`~lpvctrl.mpc.backends.KothareSDP` as LMI data for
:func:`lpvctrl.lmi.ipm.solve_lmi`.

The LMIs of (3.10)/(3.11)/(3.19) are affine in the decision variables
``z = (Q, Y, γ, X, Λ, T)`` (the layout of the SDP). Their data ``F_j(z) = F_j0 + Σ_p z_p F_jp`` is
obtained by evaluating the *same* numeric block builders that the certificate uses
(:meth:`KothareSDP.family`) at ``z = 0`` and at the unit vectors, so the fast path solves
exactly the problem the cvxpy backend states and the certificate checks. Only the data that
depends on the state (the (3.10c) block and the margin) changes between solves; the previous
gain F̄ of (3.19) changes the F̄ family's columns, which are re-evaluated when F̄ changes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...lmi.core import _sym_block_np, proven_pd
from ...lmi.ipm import LMIBlocks, pack_blocks
from .. import constraints as cons
from . import (
    GROUP_DECREASE,
    GROUP_INITIAL,
    GROUP_OUTPUT,
    LMI,
    KothareSDP,
    Layout,
    Multipliers,
    Var,
)

#: The (3.10c) block and the positivity of Q.
_INITIAL = LMI("initial", "initial", "", GROUP_INITIAL)
_Q_POS = LMI("Q", "positive", "", GROUP_DECREASE)


def _twins(lmis, F0, Fp, w) -> dict[int, int]:
    """Blocks whose data equals an earlier block's exactly (index → index of the first copy).

    Identical LMIs arise where vertices differ only in rows an output constraint does not see
    (the NPP embedding's five vertices share the row of N, so (3.13) for |x1| ≤ 10 is one
    LMI five times). The state-dependent (3.10c) block is never merged.
    """
    out = {}
    for j in range(len(F0)):
        if lmis[j].kind == "initial":
            continue
        for k in range(j):
            if (k not in out and lmis[k].kind != "initial" and F0[k].shape == F0[j].shape
                    and w[k] == w[j] and np.array_equal(F0[k], F0[j])
                    and np.array_equal(Fp[k], Fp[j])):
                out[j] = k
                break
    return out


class DenseBackend:
    """Dense LMI data of one :class:`KothareSDP`.

    Parameters
    ----------
    sdp : KothareSDP

    Attributes
    ----------
    c : (P,) array
        Objective (``γ̃``).
    names : list of str
        The LMIs that are solved; :attr:`duplicates` maps each dropped exact copy to its twin.

    Raises
    ------
    ArgumentError
        ``sdp`` not a KothareSDP.

    Examples
    --------
    >>> import numpy as np
    >>> import lpvctrl as lc
    >>> from lpvctrl.mpc import KothareProblem
    >>> from lpvctrl.mpc.backends import KothareSDP
    >>> from lpvctrl.mpc.backends.dense import DenseBackend
    >>> sys = lc.PolytopicSystem(A=[np.eye(2)], B2=[np.array([[0.0], [1.0]])], dt=1.0)
    >>> DenseBackend(KothareSDP(KothareProblem(sys, np.eye(2), np.eye(1)))).names
    ['initial', 'decrease[0]', 'Q']
    """

    def __init__(self, sdp: KothareSDP):
        from ...errors import ArgumentError

        if not isinstance(sdp, KothareSDP):
            raise ArgumentError(f"sdp must be a KothareSDP, got {type(sdp).__name__}")
        self.sdp = sdp
        p = sdp.problem
        nx, nu = p.nx, p.nu
        # the SDP's variables, then (3.19)'s pseudo-variable Yp = F̄Q: the F̄ family's columns
        # are evaluated once with that product as a variable after the real ones, and
        # contracted with F̄ when F̄ changes
        lay = self.layout = Layout()
        for v in sdp.layout.vars:
            lay.add(v)
        self.P = lay.size
        self.Yp = lay.add(Var("Yp", (nu, nx), family="_prev")) if p.multirate else None
        self.c = np.zeros(self.P)
        self.c[lay.slices[sdp.gamma]] = 1.0
        self.gamma_index = lay.slices[sdp.gamma].start
        lmis, F0, Fp_ext, w = self._evaluate(np.zeros(nx))
        twins = _twins(lmis, F0, Fp_ext, w)
        keep = [j for j in range(len(F0)) if j not in twins]   # an exact reduction
        self.lmis = [lmis[j] for j in keep]
        self.names = [lmi.name for lmi in self.lmis]
        self.duplicates = {lmis[j].name: lmis[k].name for j, k in twins.items()}
        self.F0_base = [F0[j] for j in keep]
        self.margin_w = w[keep]
        Fp_ext = [Fp_ext[j] for j in keep]
        self._packed = pack_blocks(self.F0_base, [F[:self.P] for F in Fp_ext])
        self._Fbar = None
        if p.multirate:
            # the F̄ family's Yp columns packed like the blocks (nYp, N), and the basis
            # matrices E_q of Q's entries: F̄ changes only the Q rows, by (F̄ E_q) · Yp
            self._packed_real = self._packed
            self._yp_packed = np.concatenate(
                [F[self.P:].reshape(F.shape[0] - self.P, -1) for F in Fp_ext], axis=1)
            sl = self.layout.slices[sdp.Q]
            basis = np.zeros((sl.stop - sl.start, self.layout.size))
            basis[:, sl] = np.eye(sl.stop - sl.start)
            self._Q_basis = np.stack([self.layout.unpack(e)[sdp.Q] for e in basis])
            self.set_previous_gain(np.zeros((nu, nx)))
        self.initial = self.names.index("initial") if sdp.initial else None
        self._offsets = self._packed.offsets
        self._eye = np.concatenate([np.eye(F.shape[0]).reshape(-1) for F in self.F0_base])
        # the normalized data (normalized_blocks): every LMI but (3.10c) is a constant (the
        # bounds u²max, y²max, 1) plus a term linear in z, so F(s²ẑ) = s²·(C/s² + L(ẑ)); the
        # (3.10c) block [[1, xᵀ], [x, Q]] is normalized by the congruence diag(1, 1/s) instead
        self._F0_bounds = self._packed.F0.copy()
        self._F0_unit = np.zeros_like(self._F0_bounds)
        if self.initial is not None:
            o, n = self._block_span(self.initial)
            self._F0_bounds[o:o + n * n] = 0.0
            self._F0_unit[o] = 1.0
        sizes = self._packed.sizes
        consts = np.concatenate([np.diag(self._F0_bounds[int(self._offsets[j]):
                                                         int(self._offsets[j + 1])]
                                         .reshape(int(n), int(n)))
                                 for j, n in enumerate(sizes)])
        consts = consts[consts > 0.0]
        #: The smallest bound constant of the data (``min u²max, y²max, 1``, scaled): the
        #: normalized bounds are evaluated at no scale below ``1e-2·√bound_min`` (the caller's
        #: choice, :meth:`normalized_blocks`).
        self.bound_min = float(consts.min()) if consts.size else 1.0

    # -- data ----------------------------------------------------------------------------
    def _multipliers(self, vals: dict, tag: str) -> Multipliers:
        return self.sdp.vars[tag].values(vals.__getitem__, np.diag)

    def _blocks(self, z: np.ndarray, x: np.ndarray):
        """All constraint matrices at ``z`` (the order of the cvxpy problem)."""
        sdp = self.sdp
        vals = self.layout.unpack(z)
        Q, Y, g = vals[sdp.Q], vals[sdp.Y], vals[sdp.gamma]
        mats = []
        if sdp.initial:
            mats.append((_INITIAL, _sym_block_np(cons.initial_state_blocks(x.reshape(-1, 1),
                                                                            Q)), 1.0))
        fams = [("", Y)] + ([("_prev", vals[self.Yp])] if self.Yp is not None else [])
        for tag, Yk in fams:
            for lmi, blocks in sdp.family(sdp.data, Q, Yk, g, self._multipliers(vals, tag),
                                          True, tag):
                M = (np.array([[float(np.asarray(blocks[0][0]).reshape(()))]])
                     if len(blocks) == 1 and len(blocks[0]) == 1 else _sym_block_np(blocks))
                mats.append((lmi, M, sdp.margin_weight(lmi)))
        mats.append((_Q_POS, Q, 1.0))
        # λ, t ≥ margin (fixed): one scalar block per entry, margin weight −1 marks "fixed"
        for tag in sdp.families:
            for v in sdp.vars[tag].positive():
                # T exists for the outputs only: its positivity goes with them
                grp = GROUP_OUTPUT if v.role == "t" else GROUP_DECREASE
                for e, val in enumerate(np.atleast_1d(vals[v])):
                    mats.append((LMI(f"{v.name}[{e}]", "positive", tag, grp),
                                 np.array([[val]]), -1.0))
        return mats

    def _evaluate(self, x):
        P = self.layout.size
        base = self._blocks(np.zeros(P), x)
        lmis = [m[0] for m in base]
        F0 = [m[1] for m in base]
        w = np.array([m[2] for m in base])
        Fp = [np.zeros((P,) + M.shape) for M in F0]
        for p in range(P):
            e = np.zeros(P)
            e[p] = 1.0
            for j, (_, M, _) in enumerate(self._blocks(e, x)):
                Fp[j][p] = M - F0[j]
        return lmis, F0, Fp, w

    def set_previous_gain(self, Fbar_scaled: np.ndarray) -> None:
        """Columns of the F̄ family (3.19c–e) for a new (scaled) previous gain.

        With ``Yp = F̄Q`` the column of the ``Q``-variable ``q`` (basis matrix ``E_q``) gains
        ``Σ_ab (F̄ E_q)_ab · column(Yp_ab)``.
        """
        if self._Fbar is not None and np.array_equal(Fbar_scaled, self._Fbar):
            return
        self._Fbar = np.array(Fbar_scaled, dtype=float)
        sl = self.layout.slices[self.sdp.Q]
        Mq = (self._Fbar @ self._Q_basis).reshape(self._Q_basis.shape[0], -1)
        base = self._packed_real
        Fp = base.Fp.copy()
        Fp[sl] += Mq @ self._yp_packed
        self._packed = LMIBlocks(base.sizes, base.F0, Fp)

    def _block_span(self, j: int) -> tuple[int, int]:
        """Offset and size of the packed block ``j``."""
        return int(self._offsets[j]), int(self._packed.sizes[j])

    def lifted_point(self, gain: DenseBackend, z: np.ndarray, Z: np.ndarray) -> tuple:
        """A point ``(z, Z)`` of ``gain`` — the dense form of (3.10) of the same problem — as
        a point of this (3.19) data, in the same normalization.

        Every variable and dual block of ``gain`` goes where this layout has it; the F̄
        family's multipliers and dual blocks (3.19c–e) are copies of the gain family's, and
        anything without a counterpart is zero (the IPM's shift makes it interior). At
        ``F̄ = Y Q⁻¹`` of ``z`` — the first update of a multirate loop, whose F̄ is the gain
        of the initial (3.10) solution — the two families are then the same LMIs at the same
        point, so the lifted primal is feasible wherever ``z`` was.

        Parameters
        ----------
        gain : DenseBackend
            The dense form of (3.10)/(3.11) of the same problem (no F̄ family).
        z : (gain.n_variables,) array
            Its primal point.
        Z : array
            Its dual, packed as ``gain``'s blocks.

        Returns
        -------
        z, Z : arrays
            The point in this layout (``n_variables``) and packing.
        """
        zl = np.zeros(self.P)
        for v in self.layout.vars:
            sl = self.layout.slices[v]
            if sl.stop > self.P:           # the pseudo-variable F̄Q: not a variable of the SDP
                continue
            src = dataclasses.replace(v, family="") if v.family == "_prev" else v
            if src in gain.layout.slices:
                zl[sl] = z[gain.layout.slices[src]]
        where = {name: j for j, name in enumerate(gain.names)}
        Zl = np.zeros(int(self._offsets[-1]))
        for j, lmi in enumerate(self.lmis):
            name = lmi.name.replace("_prev", "", 1) if lmi.family == "_prev" else lmi.name
            k = where.get(name)
            o, n = self._block_span(j)
            if k is not None and int(gain._packed.sizes[k]) == n:
                ok = int(gain._offsets[k])
                Zl[o:o + n * n] = Z[ok:ok + n * n]
        return zl, Zl

    def normalized_blocks(self, x_hat: np.ndarray, margin: float, inv_sb2: float,
                          fixed: float) -> LMIBlocks:
        """The LMI data of the SDP normalized by the state's scale ``s = ‖x̃‖``.

        With ``x̃ = s·x̂`` and every variable ``z = s²·ẑ`` (``Q, Y, γ, X, Λ, T`` alike), each
        LMI of (3.10)/(3.11)/(3.19) is ``s²`` times the same LMI at ``ẑ`` with its constant
        terms (the bounds ``u²max``, ``y²max``, ``1``) divided by ``s²``, and (3.10c) is
        congruent to ``[[1, x̂ᵀ], [x̂, Q̂]] ⪰ 0``: the feasible sets correspond exactly and
        γ = s²·γ̂. The normalized problem is O(1) whatever ``‖x̃‖`` is, so the IPM's stopping
        rule is relative at every state (on the unnormalized data γ ∝ ‖x̃‖² → 0 made it
        absolute near the origin).

        Parameters
        ----------
        x_hat : (nx,) array
            The normalized scaled state ``x̃/s``.
        margin : float
            Relative margin of the normalized LMIs (times :attr:`margin_w`).
        inv_sb2 : float
            ``1/s_b²``: the factor on the bound constants. ``s_b = s`` gives the exact
            normalization; ``s_b > s`` gives tighter bounds (the constants enter only as
            ``+c·I``-type terms on diagonal entries, so a point feasible with them is feasible
            with the true ones).
        fixed : float
            The margin of the blocks of weight −1 (Λ, T ≥ fixed).
        """
        shift = np.where(self.margin_w < 0, fixed, self.margin_w * margin)
        F0 = (inv_sb2 * self._F0_bounds + self._F0_unit
              - np.repeat(shift, self._packed.sizes ** 2) * self._eye)
        if self.initial is not None:
            o, n = self._block_span(self.initial)
            init = F0[o:o + n * n].reshape(n, n)        # a view: (3.10c) gets the state
            init[1:, 0] = x_hat
            init[0, 1:] = x_hat
        return LMIBlocks(self._packed.sizes, F0, self._packed.Fp)

    def blocks(self, x_scaled: np.ndarray, margin: float) -> LMIBlocks:
        """The LMI data for the state ``x̃`` and the relative margin ``m``."""
        return self._data(x_scaled, margin, self.sdp.margin)

    @property
    def n_variables(self) -> int:
        return self.P

    def unpack(self, z: np.ndarray):
        """``(Q̃, Ỹ, γ̃, multipliers, F̄-family multipliers)`` of a solution ``z`` (scaled)."""
        full = np.zeros(self.layout.size)
        full[:self.P] = z
        vals = self.layout.unpack(full)
        sdp = self.sdp
        mvp = self._multipliers(vals, "_prev") if "_prev" in sdp.families else None
        return vals[sdp.Q], vals[sdp.Y], vals[sdp.gamma], self._multipliers(vals, ""), mvp

    def _data(self, x_scaled: np.ndarray, margin: float, fixed: float) -> LMIBlocks:
        """The LMI data at ``x̃`` with relative margin ``margin`` and the margin ``fixed`` on
        the blocks of weight −1 (Λ, T)."""
        base = self._packed
        shift = np.where(self.margin_w < 0, fixed, self.margin_w * margin)
        F0 = base.F0 - np.repeat(shift, base.sizes ** 2) * self._eye
        if self.initial is not None:
            o, n = int(self._offsets[self.initial]), int(base.sizes[self.initial])
            init = F0[o:o + n * n].reshape(n, n)        # a view: (3.10c) gets the state
            init[1:, 0] = x_scaled
            init[0, 1:] = x_scaled
        return LMIBlocks(base.sizes, F0, base.Fp)

    def relaxed(self, x_scaled: np.ndarray, margin: float, drop) -> tuple:
        """The SDP without the constraint groups ``drop`` (see :meth:`LMI.relaxed_by`).

        The blocks of the dropped groups are removed, and with them the variables that only
        they contain (X with the inputs, T with the outputs, the F̄ family's multipliers):
        an exact restriction of the data, no re-evaluation.

        Returns
        -------
        c : array
            The objective on the kept variables.
        shifted, plain : LMIBlocks
            The kept blocks with the margins (to solve) and without (to check a point).
        """
        keep = [j for j, lmi in enumerate(self.lmis) if not lmi.relaxed_by(drop)]
        offs = self._offsets
        cols = np.concatenate([np.arange(offs[j], offs[j + 1]) for j in keep])
        sizes = self._packed.sizes[keep]
        Fp = self._packed.Fp[:, cols]
        used = np.flatnonzero(np.any(Fp != 0.0, axis=1))
        Fp = Fp[used]
        return (self.c[used], LMIBlocks(sizes, self._data(x_scaled, margin, self.sdp.margin)
                                        .F0[cols], Fp),
                LMIBlocks(sizes, self._data(x_scaled, 0.0, 0.0).F0[cols], Fp))

    def holds_at(self, x_scaled: np.ndarray, z: np.ndarray) -> bool:
        """Every LMI proven positive definite at ``z`` for the state ``x̃``, without margins.

        The IPM's iterates satisfy the margin-shifted LMIs only up to its residuals (an
        active LMI is singular at the optimum), so the point is checked against the LMIs
        themselves (the margins are the slack that makes this hold), as the certificate
        checks them in original coordinates.
        """
        return blocks_hold(self._data(x_scaled, 0.0, 0.0), z)


def blocks_hold(data: LMIBlocks, z: np.ndarray) -> bool:
    """Every block of ``data`` proven positive definite at ``z``."""
    if not np.all(np.isfinite(z)):
        return False
    return all(proven_pd(data.block(j, z)) for j in range(len(data.sizes)))


__all__ = ["DenseBackend", "blocks_hold"]
