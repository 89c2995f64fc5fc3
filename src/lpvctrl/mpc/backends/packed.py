"""The on-line certificate of the robust MPC in packed form: every LMI of one sample, stacked.

:meth:`KothareSDP.certify <lpvctrl.mpc.backends.KothareSDP.certify>` runs after every solve
of (3.10)/(3.11)/(3.19). Its reference is :meth:`~lpvctrl.mpc.backends.KothareSDP.numeric_lmis`:
the builders of :mod:`lpvctrl.mpc.constraints` called once per LMI, assembled by
``_sym_block_np``, then packed by :func:`lpvctrl.lmi.core.exact_bound`. Here the same builders
are called once per *constraint family* on the stacked vertex data — (3.10d)/(3.11d) for all
vertices at once, (3.13)/(3.14) for all vertices of an output row — and each family is
assembled (:func:`lpvctrl.mpc.constraints.stack_blocks`, the arithmetic of
``_sym_block_np``) straight into its slice of the packed vector of
:class:`lpvctrl.lmi.core.PackedLayout`, whose layout and coefficient of γ are built once.
The matrices are those of the model data and the point (in original coordinates), never the
IPM's ``F0``/``F_p``; the names, order and sizes are those of ``numeric_lmis``, checked when
the layout is built.
"""

from __future__ import annotations

import numpy as np

from ...lmi.core import Bound, PackedLayout, deflate_packed
from .. import constraints as cons


def _negative_abs(m):
    """Multipliers ``−|X|``, ``−|λ|``, ``−|t|`` (the subtracted terms of the builders)."""
    if m is None:
        return None
    return type(m)(None if m.X is None else -np.abs(m.X), [-np.abs(v) for v in m.lam],
                   [[-np.abs(v) for v in row] for row in m.t])


class PackedKothareCertificate:
    """The packed certificate of one :class:`~lpvctrl.mpc.backends.KothareSDP` and family set.

    Parameters
    ----------
    sdp : KothareSDP
        The SDP (its original data, constraints and algorithm).
    ref : dict
        Its :meth:`~lpvctrl.mpc.backends.KothareSDP.numeric_lmis` at some point (names,
        order and sizes).
    coefficient : dict
        The coefficient of γ (``KothareSDP._gamma_coefficient``).
    previous : bool
        The F̄ family of (3.19) is present.

    Raises
    ------
    RuntimeError
        The names of the stacked families are not those of ``ref`` (a family added to
        ``KothareSDP.family`` without its stacked evaluation here).
    """

    def __init__(self, sdp, ref: dict, coefficient: dict, previous: bool):
        p, c = sdp.problem, sdp.problem.con
        self.sdp = sdp
        d = sdp.original
        self.A = np.array(d.A, dtype=float)
        self.B = np.array(d.B, dtype=float)
        self.nv = len(d.A)
        self.tags = ("", "_prev") if previous else ("",)
        if c.y_max is not None:
            Cy = d.C_y
            self.rows = ([(Cy, float(c.y_max[0]))] if c.y_norm == "euclidean"
                         else [(Cy[l:l + 1], float(c.y_max[l])) for l in range(Cy.shape[0])])
        else:
            self.rows = []
        names = ["initial"] if sdp.initial else []
        for tag in self.tags:
            names += [f"decrease{tag}[{i}]" for i in range(self.nv)]
            if c.u_max is not None:
                names.append(f"input{tag}")
                if c.u_norm != "euclidean":
                    names += [f"input_bound{tag}[{j}]" for j in range(p.nu)]
            names += [f"output{tag}[{l},{i}]" for l in range(len(self.rows))
                      for i in range(self.nv)]
        names.append("Q")
        if p.algorithm == "B":
            for tag in self.tags:
                names += [f"lambda{tag}[{i}]" for i in range(self.nv)]
                names += [f"t{tag}[{l},{i}]" for l in range(len(self.rows))
                          for i in range(self.nv)]
        if names != list(ref):   # pragma: no cover - a family added without its twin
            raise RuntimeError("the packed Kothare certificate does not match numeric_lmis")
        self.layout = PackedLayout(ref, coefficient)

    def data(self, x, Q, Y, g: float, mv, F_prev=None, mv_prev=None,
             absolute: bool = False) -> np.ndarray:
        """Every matrix of ``numeric_lmis(x, Q, Y, g, mv, F_prev, mv_prev)``, packed.

        ``absolute``: the same builders on the absolute values of the data and the point,
        with ``−|Λ|``, ``−|T|``, ``−|X|`` and ``γ = 0`` — up to the sign of copied
        multipliers, the packed :meth:`KothareSDP.numeric_abs
        <lpvctrl.mpc.backends.KothareSDP.numeric_abs>` (take ``abs`` of it).

        Parameters
        ----------
        x : (nx,) array
        Q, Y : arrays
            ``Q`` (symmetric) and ``Y`` in original coordinates.
        g : float
            γ (the ``γI`` blocks).
        mv, mv_prev : Multipliers
            The multipliers of the two families (original coordinates).
        F_prev : array, optional
            F̄ of (3.19) (with ``mv_prev``).
        """
        sdp, lay = self.sdp, self.layout
        p, c, d = sdp.problem, sdp.problem.con, sdp.original
        A, B, rows_y = self.A, self.B, self.rows
        if absolute:
            d, A, B = sdp.original_abs, np.abs(A), np.abs(B)
            rows_y = [(np.abs(cl), ym) for cl, ym in rows_y]
            x, Q, Y, g = np.abs(x), np.abs(Q), np.abs(Y), 0.0
            F_prev = None if F_prev is None else np.abs(F_prev)
            mv, mv_prev = _negative_abs(mv), _negative_abs(mv_prev)
        data = np.empty(lay.total)
        if sdp.initial:
            cons.stack_blocks(cons.initial_state_blocks(np.reshape(x, (-1, 1)), Q), 1,
                              out=lay.view(data, "initial"))
        fams = [(Y, mv, "")]
        if F_prev is not None:
            fams.append((F_prev @ Q, mv_prev, "_prev"))
        nv = self.nv
        for Yk, m, tag in fams:
            lam = None
            if p.algorithm == "A":
                rows = cons.vertex_blocks_A(A, B, Q, Yk, g, d.Q1h, d.Rh)
            else:
                lam = cons.diag_stack(np.array(m.lam, dtype=float) @ sdp.E.T)
                rows = cons.vertex_blocks_B(A, B, d.Bp, d.Cq, d.Dqu, Q, Yk, g, lam, d.Q1h,
                                            d.Rh)
            cons.stack_blocks(rows, nv, out=lay.view(data, f"decrease{tag}[0]", nv))
            if c.u_max is not None:
                if c.u_norm == "euclidean":
                    blocks = cons.input_blocks_euclidean(Q, Yk, float(d.u_max[0]))
                else:
                    blocks = cons.input_blocks_componentwise(Q, Yk, m.X)
                    for j in range(p.nu):
                        # the builder's scale-free 1 − X_jj / u²j,max of KothareSDP.family
                        lay.view(data, f"input_bound{tag}[{j}]")[0, 0, 0] = (
                            1.0 - m.X[j, j] / d.u_max[j] ** 2)
                cons.stack_blocks(blocks, 1, out=lay.view(data, f"input{tag}"))
            for l, (cl, ym) in enumerate(rows_y):
                out = lay.view(data, f"output{tag}[{l},0]", nv)
                if p.algorithm == "A":
                    rows = cons.output_blocks_A(A, B, Q, Yk, cl, ym)
                else:
                    T = cons.diag_stack(np.array(m.t[l], dtype=float) @ sdp.E.T)
                    rows = cons.output_blocks_B(A, B, d.Bp, d.Cq, d.Dqu, Q, Yk, cl, ym, T)
                cons.stack_blocks(rows, nv, out=out)
        lay.view(data, "Q")[0] = Q
        if p.algorithm == "B":
            for m, tag in [(mv, "")] + ([(mv_prev, "_prev")] if F_prev is not None else []):
                cons.diag_stack(np.array(m.lam, dtype=float),
                                lay.view(data, f"lambda{tag}[0]", nv))
                for l in range(len(self.rows)):
                    cons.diag_stack(np.array(m.t[l], dtype=float),
                                    lay.view(data, f"t{tag}[{l},0]", nv))
        return data

    def bound(self, x, Q, Y, mv, F_prev=None, mv_prev=None, gamma_weights: float = 1.0,
              depth: int | None = None, abs_Y: np.ndarray | None = None) -> Bound | None:
        """The exact certified γ of the point (:meth:`PackedLayout.bound` of :meth:`data` at
        γ = 0), ``None`` when no γ certifies it.

        Every block is first deflated by the round-off of forming it
        (:func:`lpvctrl.lmi.core.deflate_packed`: the bounds of :meth:`KothareSDP.numeric_abs
        <lpvctrl.mpc.backends.KothareSDP.numeric_abs>`, packed here by :meth:`data` on the
        absolute data, weights from the LMIs at γ = ``gamma_weights``); ``depth`` defaults to
        the SDP's ``formation_depth``; ``abs_Y`` bounds ``Y`` when it was itself computed
        (``|F||Q|`` for ``Y = F Q``; default ``|Y|``).
        """
        sdp, lay = self.sdp, self.layout
        data = self.data(x, Q, Y, 0.0, mv, F_prev, mv_prev)
        absdata = np.abs(self.data(x, Q, Y if abs_Y is None else abs_Y, 0.0, mv, F_prev,
                                   mv_prev, absolute=True))
        depth = sdp.formation_depth if depth is None else depth
        data = deflate_packed(lay, data, absdata, data + gamma_weights * lay.E, depth)
        return lay.bound(data)
