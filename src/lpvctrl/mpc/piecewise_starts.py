"""Cold starts of the piecewise MPC's dense IPM from a table of off-line solves.

A :class:`~lpvctrl.mpc.piecewise.PiecewiseMPC` with ``backend="ipm"`` warm-starts every solve
from the previous sample's kept iterate. The first solve of a run has no previous sample, and
from the IPM's cold start the SDP (3.31) takes 33–40 iterations on the vehicle case (Clarabel
34–41): the iterates spend some 20 iterations with short steps reaching feasibility before the
gap moves. :meth:`PiecewiseMPC.prepare_cold_starts` solves (3.31) off-line at template states
``x = s·d`` (directions ``d``, scales ``s``) for every cell ``ℓ`` and keeps each solve's kept
iterate (the last iterate of relative gap ≥ ``IPM_WARM_KEEP``, what a warm start uses); a
solve without a previous sample then starts from the template of its cell with the nearest
direction (largest ``d·x̂``) and, among those, the nearest scale (``|log(s/s_t)|``), rescaled
to its normalization as a warm start is. Measured on 30 random states of the vehicle case
(direction uniform, ``‖x‖ ∈ [0.3, 3.5]``, random cell): 35 iterations (median, cold) →
12 with the 26 directions of ``{−1, 0, 1}³`` at the scales 0.5, 1.5, 3 (max 30), 15 at the
scale 1.5 alone. Only the start changes: the point is the IPM's solution through the same
certificate, and a start that yields no certified point is repeated from the cold start.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ColdStartTable", "start_distance", "template_directions"]


def template_directions(nx: int) -> np.ndarray:
    """The default template directions: ``±e_i`` and ``(±e_i ± e_j)/√2`` (``2·nx²`` unit
    rows; ``±e_1`` alone for ``nx = 1``)."""
    eye = np.eye(nx)
    rows = [eye[i] * sg for i in range(nx) for sg in (1.0, -1.0)]
    for i in range(nx):
        for j in range(i + 1, nx):
            for si in (1.0, -1.0):
                for sj in (1.0, -1.0):
                    rows.append((si * eye[i] + sj * eye[j]) / np.sqrt(2.0))
    return np.array(rows)


class ColdStartTable:
    """Kept iterates of off-line solves of (3.31), per cell ``ℓ``, with their states.

    Attributes
    ----------
    skipped : list of tuple
        ``(ℓ, x)`` of the template states that gave no certified point (outside the region
        where (3.31) is feasible for that cell, e.g.).
    build_time : float
        Wall time of :meth:`PiecewiseMPC.prepare_cold_starts`, s.
    """

    def __init__(self, nx: int):
        self.nx = int(nx)
        self._dirs: dict[int, list[np.ndarray]] = {}
        self._entries: dict[int, list[tuple[float, np.ndarray, np.ndarray | None]]] = {}
        self.skipped: list[tuple[int, np.ndarray]] = []
        self.build_time = 0.0

    def __len__(self) -> int:
        return sum(len(v) for v in self._entries.values())

    def add(self, ell: int, x_hat: np.ndarray, s: float, z: np.ndarray,
            Z: np.ndarray | None) -> None:
        """Keep the iterate ``(z, Z)`` of the solve at ``x = s·x̂`` in cell ``ell``."""
        self._dirs.setdefault(int(ell), []).append(np.array(x_hat, dtype=float))
        self._entries.setdefault(int(ell), []).append(
            (float(s), np.array(z, dtype=float), None if Z is None else np.array(Z)))

    def nearest(self, ell: int, x_hat: np.ndarray, s: float):
        """The start for a solve at ``x = s·x̂`` in cell ``ell``: ``(z, Z, s_t, d)`` of the
        template with the largest ``d·x̂`` and, among the directions within 1e-9 of it, the
        smallest ``|log(s/s_t)|``; ``None`` when the cell has no template."""
        dirs = self._dirs.get(int(ell))
        if not dirs:
            return None
        cos = np.array(dirs) @ np.asarray(x_hat, dtype=float)
        near = np.flatnonzero(cos >= cos.max() - 1e-9)
        entries = self._entries[int(ell)]
        k = min(near.tolist(), key=lambda i: abs(np.log(s / entries[i][0])))
        s_t, z, Z = entries[k]
        return z, Z, s_t, dirs[k]


def start_distance(x_hat: np.ndarray, s: float, d: np.ndarray, s_t: float) -> float:
    """How far a start solved at ``s_t·d`` is from the state ``s·x̂``: ``(1 − d·x̂) +
    |log(s/s_t)|`` (0 for the same state; the rule that picks a template over the previous
    sample's iterate after a jump of the state)."""
    return float(1.0 - np.dot(d, x_hat)) + abs(float(np.log(s / s_t)))
