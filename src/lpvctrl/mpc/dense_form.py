"""The named-variable layout of the dense LMI data of :mod:`lpvctrl.mpc.piecewise_dense`.

The Kothare MPC's dense form moved to :mod:`lpvctrl.mpc.backends.dense` (typed variables,
:class:`~lpvctrl.mpc.backends.Var`); this string-keyed layout remains for the piecewise
MPC's dense data only.
"""

from __future__ import annotations

import numpy as np


class _Layout:
    """Positions of the named variables inside ``z``."""

    def __init__(self):
        self.slots: list[tuple[str, tuple, str]] = []   # (name, shape, kind)
        self.size = 0
        self.offsets: dict[str, slice] = {}
        self._gather: tuple | None = None

    def add(self, name: str, shape: tuple, kind: str = "full"):
        n = shape[0] * (shape[0] + 1) // 2 if kind == "sym" else int(np.prod(shape))
        self.offsets[name] = slice(self.size, self.size + n)
        self.slots.append((name, shape, kind))
        self.size += n
        self._gather = None

    def _plan(self) -> tuple:
        """One index into ``z`` for every entry of every value (a symmetric matrix reads its
        upper triangle twice), and each value's range in the gathered vector."""
        idx, spans = [], []
        at = 0
        for name, shape, kind in self.slots:
            sl = self.offsets[name]
            if kind == "sym":
                n = shape[0]
                pos = np.empty((n, n), dtype=np.int64)
                iu = np.triu_indices(n)
                pos[iu] = np.arange(sl.start, sl.stop)
                pos[(iu[1], iu[0])] = pos[iu]
                ix = pos.reshape(-1)
            else:
                ix = np.arange(sl.start, sl.stop)
            idx.append(ix)
            spans.append((name, shape, at, at + ix.size))
            at += ix.size
        return np.concatenate(idx) if idx else np.zeros(0, np.int64), spans

    def unpack(self, z: np.ndarray) -> dict:
        """The named values of ``z``: one gather (the former loop of a ``triu`` per symmetric
        matrix cost ~1 ms per solve on the vehicle's 154 variables), then views."""
        if self._gather is None:
            self._gather = self._plan()
        idx, spans = self._gather
        w = np.asarray(z, dtype=float)[idx]
        out = {}
        for name, shape, a, b in spans:
            out[name] = w[a:b].reshape(shape) if shape else float(w[a])
        return out


__all__: list[str] = []
