"""Cold starts of the on-line dense IPM from a table of off-line solves.

:class:`~lpvctrl.mpc.piecewise.PiecewiseMPC` and :class:`~lpvctrl.mpc.kothare.RobustMPC` with
the dense IPM warm-start every solve from the previous sample's point. What follows is the
piecewise MPC's case; the robust MPC's (3.10) is the same with one cell and the scaled state
``x̃ = x/Dx`` (:meth:`RobustMPC.prepare_cold_starts <lpvctrl.mpc.RobustMPC.prepare_cold_starts>`).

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

from .._validation import as_matrix, as_vector
from ..errors import ArgumentError, DimensionError

__all__ = ["COLD_START_JUMP", "ColdStartTable", "start_distance", "template_directions",
           "template_states"]

#: A solve whose state norm changed more than this factor since the previous solve (a
#: reference step) starts from the nearest template instead of the previous iterate when
#: that is nearer (:func:`start_distance`): on the vehicle case the step after each reference
#: jump 35 → 14 iterations; at 2× the piecewise benchmark's loops (no jumps, the norm near
#: the origin moving fast) took templates where the previous iterate was better (largest
#: counts 20 → 25), at 8× none.
COLD_START_JUMP = 8.0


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


def template_states(scales, directions, nx: int, s_min: float) -> tuple[np.ndarray, np.ndarray]:
    """The validated ``(scales, unit directions)`` of a template table.

    Raises
    ------
    ArgumentError
        A scale outside ``[s_min, 1/s_min]`` (or none).
    DimensionError
        ``scales`` not a vector of real numbers; ``directions`` not a finite ``(k, nx)``
        array, empty, or with a zero row.
    """
    sc = as_vector(scales, "scales")
    if sc.size == 0 or not np.all((sc >= s_min) & (sc <= 1.0 / s_min)):
        raise ArgumentError(f"scales must be numbers in [{s_min:g}, {1.0 / s_min:g}], got "
                            f"{sc.tolist()}"[:200])
    d = template_directions(nx) if directions is None else as_matrix(
        directions, "directions", (None, nx))
    nrm = np.linalg.norm(d, axis=1)
    if d.shape[0] == 0 or not np.all(nrm > 0):
        raise DimensionError("directions must be non-empty rows with a non-zero norm")
    return sc, d / nrm[:, None]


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
