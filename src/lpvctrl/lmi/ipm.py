"""A dense primal–dual interior-point method for small block-diagonal LMI problems.

The on-line SDPs of Chapter 3 — (3.10), (3.11), (3.19) — have few decision variables (22 for
the NPP embedding: ``Q``, ``Y``, ``γ``, ``X``) and a handful of small LMI blocks. A general
conic solver spends most of its time there on sparse-KKT machinery; with few variables the
**Schur-complement** (normal-equation) form of the Newton system is a dense ``P × P``
positive definite matrix, and each iteration is a handful of small dense operations per block.

Problem (primal) and its dual::

    min  cᵀz   s.t.  F_j(z) = F_j0 + Σ_p z_p F_jp ⪰ 0,   j = 1, …, J
    max −Σ_j ⟨F_j0, Z_j⟩   s.t.  Σ_j ⟨F_jp, Z_j⟩ = c_p,   Z_j ⪰ 0

with slack ``S_j`` (``S_j = F_j(z)`` at a primal-feasible point) and gap ``Σ_j ⟨S_j, Z_j⟩``.

Method: infeasible-start path following with the Nesterov–Todd scaling ``W = RRᵀ``,
``Rᵀ Z R = R⁻¹ S R⁻ᵀ = Λ`` diagonal, Mehrotra's predictor–corrector, separate primal and dual
step lengths; the Newton system reduces to ``H Δz = r`` with ``H_pq = Σ_j ⟨G_jp, G_jq⟩``,
``G_jp = R_j⁻¹ F_jp R_j⁻ᵀ``. Blocks are equilibrated (each scaled to unit size) and variables
scaled to unit column norm. Step-length fraction and centering exponent follow SDPT3's rules
(Toh, Todd, Tütüncü). The iterations run compiled (:mod:`lpvctrl.lmi._kernels`, numba), block
by block over blocks of their own sizes: at these sizes a numpy implementation pays a fixed
cost per call and per matrix that exceeds the arithmetic.

This is a fast first attempt, not an arbiter: it reports ``optimal`` only when residuals and
gap meet the tolerances, ``optimal_inaccurate`` (cvxpy's word) when they meet 1000× looser
ones, and has no infeasibility certificate (a problem without a solution ends as
``max_iter``, ``stalled``, ``numerical`` or ``diverged``). Its callers certify every solution
on the original data and fall back to a general conic solver otherwise.
"""

from __future__ import annotations

import os
import time
import weakref
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_vector, count, flag, positive_float
from ..errors import ArgumentError, DimensionError
from . import _kernels as kern

#: Statuses whose point is worth certifying.
USABLE = ("optimal", "optimal_inaccurate")
#: |objective| or gap beyond this (equilibrated scale): the iterates diverge.
DIVERGED = kern.DIVERGED


@dataclass
class LMIBlocks:
    """LMI data ``F_j(z) = F_j0 + Σ_p z_p F_jp`` of blocks of any sizes, stored flat.

    Block ``j`` (size ``n_j``) occupies the ``n_j²`` entries ``offsets[j]:offsets[j+1]`` of
    ``F0`` (N,) and of every row of ``Fp`` (P, N), row-major.
    """

    sizes: np.ndarray
    F0: np.ndarray
    Fp: np.ndarray
    #: The structure of the kernels (:func:`lpvctrl.lmi._kernels.plan`: nonzero lists of the
    #: ``F_jp``, Schur-complement modes, the factor order of ``H``, the low-rank factors of
    #: the ``F_jp``), computed on first use (``Fp``'s pattern fixed).
    _plan: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.sizes ** 2)]).astype(np.int64)

    @property
    def n_variables(self) -> int:
        return self.Fp.shape[0]

    def block(self, j: int, z=None) -> np.ndarray:
        """``F_j(z)`` (``F_j0`` when ``z`` is None)."""
        o, n = self.offsets[j], int(self.sizes[j])
        v = self.F0[o:o + n * n]
        if z is not None:
            v = v + z @ self.Fp[:, o:o + n * n]
        return v.reshape(n, n)


@dataclass
class IPMResult:
    """Outcome of :func:`solve_lmi`.

    Attributes
    ----------
    z : (P,) array
        Last primal iterate (the solution when ``status`` is in :data:`USABLE`).
    status : {"optimal", "optimal_inaccurate", "max_iter", "stalled", "numerical", "diverged"}
    iterations : int
    pobj, dobj, gap : float
        Primal and dual objectives and duality gap (original objective scale).
    pres, dres : float
        Relative primal and dual residuals (equilibrated problem).
    solve_time : float
        Wall time, seconds.
    Z : (N,) array or None
        Last dual iterate in the flat storage of :class:`LMIBlocks` (original data scale:
        ``⟨F_jp, Z_j⟩ ≈ c_p``); None when not finite.
    z_warm, Z_warm : (P,) and (N,) arrays, or None
        The ``z0``, ``Z0`` of a warm start of the next solve: with ``keep_rel_gap`` the last
        iterate whose gap was ``≥ keep_rel_gap·max(1, |cᵀz|)`` (equilibrated scale), else
        (or when no iterate was that far from optimal) the last iterate, ``z`` and ``Z``;
        ``Z_warm`` None when not finite.
    history : list of tuples
        Per iteration ``(pobj, dobj, gap, pres, dres, α_p, α_d, σ)`` (equilibrated scale; the
        step lengths and σ are missing on the last row): the diagnostics of a slow solve.
    """

    z: np.ndarray
    status: str
    iterations: int
    pobj: float = np.nan
    dobj: float = np.nan
    gap: float = np.nan
    pres: float = np.nan
    dres: float = np.nan
    solve_time: float = 0.0
    history: list = field(default_factory=list, repr=False)
    Z: np.ndarray | None = field(default=None, repr=False)
    z_warm: np.ndarray | None = field(default=None, repr=False)
    Z_warm: np.ndarray | None = field(default=None, repr=False)


def pack_blocks(F0_list, Fp_list) -> LMIBlocks:
    """LMI blocks of any sizes in the flat storage of :class:`LMIBlocks`.

    Parameters
    ----------
    F0_list : list of (n_j, n_j) arrays
    Fp_list : list of (P, n_j, n_j) arrays
        Symmetric in their last two axes.

    Returns
    -------
    LMIBlocks
        The blocks in flat storage.

    Raises
    ------
    DimensionError
        The lists empty or of different lengths, a block whose ``F0`` and ``Fp`` shapes do
        not match or whose ``Fp`` has another number of variables, or non-finite entries.
    """
    if len(F0_list) == 0 or len(F0_list) != len(Fp_list):
        raise DimensionError(f"F0_list and Fp_list must be non-empty lists of one length, got "
                             f"{len(F0_list)} and {len(Fp_list)}")
    F0_list = [np.asarray(F, dtype=float) for F in F0_list]
    Fp_list = [np.asarray(A, dtype=float) for A in Fp_list]
    P = Fp_list[0].shape[0] if Fp_list[0].ndim == 3 else -1
    for j, (F, A) in enumerate(zip(F0_list, Fp_list, strict=True)):
        n = F.shape[0] if F.ndim == 2 else -1
        if F.shape != (n, n) or A.ndim != 3 or A.shape[1:] != (n, n) or n < 1:
            raise DimensionError(f"block {j}: F0_list[{j}] of shape {F.shape} and "
                                 f"Fp_list[{j}] of shape {A.shape} do not match (an (n, n) "
                                 f"F0 and a (P, n, n) Fp for every block)")
        if A.shape[0] != P:
            raise DimensionError(f"block {j}: Fp_list[{j}] has {A.shape[0]} variables, "
                                 f"Fp_list[0] has {P}: every block needs an Fp with the same "
                                 "number of variables")
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(A))):
            raise DimensionError(f"block {j}: F0_list[{j}] or Fp_list[{j}] contains NaN or inf")
    sizes = np.array([F.shape[0] for F in F0_list], dtype=np.int64)
    F0 = np.concatenate([F.reshape(-1) for F in F0_list])
    Fp = np.concatenate([A.reshape(P, -1) for A in Fp_list], axis=1)
    return LMIBlocks(sizes, F0, np.ascontiguousarray(Fp))


def _fp_stats(Fp, sizes, offsets) -> tuple:
    """What equilibration needs of ``Fp``: per block ``max_p |F_jp|`` (J,) and the squared
    norms ``‖F_jp‖²`` (P, J), the flat identity of the blocks and the nonzeros of ``Fp``
    (rows, columns, values) (:func:`lpvctrl.lmi._kernels.fp_stats`); fixed with ``Fp``
    (cached beside the plan)."""
    amax, sq, rows, cols, vals = kern.fp_stats(Fp, np.asarray(sizes, dtype=np.int64),
                                               np.asarray(offsets, dtype=np.int64))
    key = tuple(int(n) for n in sizes)
    eye = _EYES.get(key)
    if eye is None:
        if len(_EYES) >= _PLANS_MAX:
            _EYES.pop(next(iter(_EYES)))
        eye = _EYES[key] = np.concatenate([np.eye(n).reshape(-1) for n in key])
        eye.flags.writeable = False      # shared by every Fp of these block sizes
    return amax, sq, eye, (rows, cols, vals)


#: The flat identity of the blocks by block sizes (:func:`_fp_stats`).
_EYES: dict = {}


def _affine(blocks: LMIBlocks, z: np.ndarray) -> np.ndarray:
    """``F0 + Σ_p z_p F_p`` from the nonzeros of ``Fp`` (cached): the dense ``z @ Fp`` is a
    BLAS product over P·N entries, 8 ms of CPU on the piecewise MPC's (154, 3532) ``Fp`` with
    its 3889 nonzeros (OpenBLAS's threads spinning on a shared machine)."""
    rows, cols, vals = _stats(blocks)[3]
    return blocks.F0 + np.bincount(cols, weights=vals * z[rows], minlength=blocks.F0.size)


def _equilibrate(c, blocks: LMIBlocks):
    """Unit-size blocks (positive factors) and unit-norm variable columns.

    Returns ``(c̃, F̃0, fscale, dz, cs)``: the equilibrated ``F̃_p = fscale ⊙ F_p · dz_p`` is
    never formed (the kernel scales the nonzeros it reads); ``fscale`` holds the block factor
    of every entry, ``dz`` the column scales, ``cs`` the objective's scale.
    """
    amax, sq = _stats(blocks)[:2]
    offs = blocks.offsets[:-1]
    sb = np.maximum(np.maximum.reduceat(np.abs(blocks.F0), offs), amax)
    sb = 1.0 / np.where(sb > 0, sb, 1.0)
    fscale = np.repeat(sb, blocks.sizes ** 2)
    F0 = blocks.F0 * fscale
    col = np.sqrt(sq @ (sb * sb))
    dz = 1.0 / np.where(col > 0, col, 1.0)
    c = c * dz
    cs = 1.0 / max(float(np.abs(c).max()), 1e-300)
    return c * cs, F0, fscale, dz, cs


#: Plans and equilibration statistics by ``Fp`` array (a weak reference guards against a
#: reused ``id``): the Kothare backend builds a new :class:`LMIBlocks` per solve around the
#: same ``Fp`` (only ``F0`` carries the state); the plan costs ~0.7 ms there (~2 % of a solve)
#: and the statistics of the piecewise MPC's (154, 3532) ``Fp`` ~20 ms (more than a tenth).
_PLANS: dict = {}
_PLANS_MAX = 64
#: Plans by nonzero pattern (block sizes and nonzero count → the nonzeros' rows and columns
#: with their plan): a new ``Fp`` with the pattern of an earlier one — (3.19) at every update,
#: whose ``F̄`` changes the values of the F̄ family's ``Q`` columns, not which are zero —
#: reuses that plan, which depends on the pattern only (:func:`lpvctrl.lmi._kernels.plan`).
_PATTERNS: dict = {}
_PATTERNS_MAX = 16


def _pattern_plan(Fpc, sizes: tuple, sizes_i, offsets, stats) -> tuple:
    """``(structure, chunks)`` of ``Fpc`` — reused from a cached plan of the same nonzero
    pattern, else computed and cached."""
    rows, cols = stats[3][0], stats[3][1]
    # the chunks also depend on the module's split settings
    key = (sizes, rows.size, PARALLEL_CHUNKS, PARALLEL_MIN_WORK)
    for r, c, plan in _PATTERNS.get(key, ()):
        if np.array_equal(r, rows) and np.array_equal(c, cols):
            return plan
    structure = kern.plan(Fpc, sizes_i, offsets)
    plan = (structure, block_chunks(sizes_i, structure[1]))
    if len(_PATTERNS) >= _PATTERNS_MAX and key not in _PATTERNS:
        _PATTERNS.pop(next(iter(_PATTERNS)))
    entries = _PATTERNS.setdefault(key, [])
    entries.insert(0, (rows, cols, plan))
    del entries[4:]
    return plan


def _cached(blocks: LMIBlocks) -> tuple:
    """``(plan, stats, chunks)`` of ``blocks``: :func:`lpvctrl.lmi._kernels.plan`,
    :func:`_fp_stats` and :func:`block_chunks`, computed once per ``Fp`` array (the plan once
    per nonzero pattern).

    The statistics depend on ``Fp``'s values, the plan and the chunks on its pattern only
    (the values are read per solve, after equilibration, which scales but never zeroes an
    entry); ``Fp`` is fixed (see :class:`LMIBlocks`).
    """
    if blocks._plan is not None:
        return blocks._plan
    Fp = blocks.Fp
    sizes = tuple(int(n) for n in blocks.sizes)
    hit = _PLANS.get(id(Fp))
    if hit is not None and hit[0]() is Fp and hit[1] == sizes:
        blocks._plan = hit[2]
        return blocks._plan
    Fpc = np.ascontiguousarray(Fp, dtype=float)
    offsets = blocks.offsets
    sizes_i = np.asarray(blocks.sizes, dtype=np.int64)
    stats = _fp_stats(Fpc, blocks.sizes, offsets)
    structure, chunks = _pattern_plan(Fpc, sizes, sizes_i, offsets, stats)
    blocks._plan = (structure, stats, chunks)
    try:
        ref = weakref.ref(Fp)
    except TypeError:          # not weak-referenceable (not an ndarray): no shared cache
        return blocks._plan
    if len(_PLANS) >= _PLANS_MAX:
        _PLANS.pop(next(iter(_PLANS)))
    _PLANS[id(Fp)] = (ref, sizes, blocks._plan)
    return blocks._plan


def _plan(blocks: LMIBlocks) -> tuple:
    """The kernels' structure of ``blocks`` (:func:`lpvctrl.lmi._kernels.plan`), cached."""
    return _cached(blocks)[0]


def _stats(blocks: LMIBlocks) -> tuple:
    """The equilibration statistics of ``blocks`` (:func:`_fp_stats`), cached."""
    return _cached(blocks)[1]


#: With :func:`set_parallel` on, the per-block stages of an iteration (NT scaling, Schur
#: complement, the directions' operators, step lengths, the corrector's right-hand side, the
#: updates) run on this many ranges of blocks in parallel (:mod:`lpvctrl.lmi._kernels`, one
#: numba ``prange`` iteration per range) ...
PARALLEL_CHUNKS = 2
#: ... when the SDP's estimated work per iteration (:func:`block_work`, summed) is at least
#: this: the vehicle's piecewise SDP (8.45e5) gains 1.4× on two threads; the NPP's (3.10)
#: (2.16e5, 16 blocks of size ≤ 14) lost (4.15 → 4.89 ms per step, the ~13 barriers per
#: iteration cost more than half its per-block work), and its (3.19) (3.51e5) stays one
#: range with it.
PARALLEL_MIN_WORK = 5.0e5


def block_work(sizes, voff) -> np.ndarray:
    """Estimated work per iteration of each block, in multiply–adds.

    ``6n³`` for the NT scaling (Cholesky, tridiagonalization, QL, ``R`` and ``R⁻ᵀ``),
    ``p n²`` for forming its ``p`` packed ``G_kp`` and ``p² n²/4`` for their Gram sums.

    Parameters
    ----------
    sizes : (J,) array of int
        Block sizes.
    voff : (J + 1,) array of int
        Slot offsets of :func:`lpvctrl.lmi._kernels.plan`: block ``k`` has
        ``voff[k+1] − voff[k]`` variables.

    Returns
    -------
    (J,) array

    Raises
    ------
    ArgumentError
        ``sizes`` or ``voff`` not a vector of non-negative integers, a size below 1, ``voff``
        decreasing.
    DimensionError
        No block, or ``voff`` not of length ``len(sizes) + 1``.
    """
    n, p = _work_arguments(sizes, voff)
    return 6.0 * n ** 3 + p * n ** 2 + 0.25 * p ** 2 * n ** 2


def _work_arguments(sizes, voff) -> tuple[np.ndarray, np.ndarray]:
    """``(n, p)`` as floats from validated ``sizes`` and ``voff`` (:func:`block_work`)."""
    n = as_vector(sizes, "sizes")
    v = as_vector(voff, "voff")
    for name, a in (("sizes", n), ("voff", v)):
        if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a != np.round(a)):
            raise ArgumentError(f"{name} must hold non-negative integers, got "
                                f"{a.tolist()}"[:200])
    if n.size == 0:
        raise DimensionError("sizes must hold at least one block, got none")
    if np.any(n < 1):
        raise ArgumentError(f"sizes must be block sizes ≥ 1, got {n.tolist()}"[:200])
    if v.size != n.size + 1:
        raise DimensionError(f"voff must have len(sizes) + 1 = {n.size + 1} entries, got "
                             f"{v.size}")
    p = np.diff(v)
    if np.any(p < 0):
        raise ArgumentError("voff must be non-decreasing (slot offsets of the blocks)")
    return n, p


def block_chunks(sizes, voff, n_chunks: int | None = None,
                 min_work: float | None = None) -> np.ndarray:
    """The partition of the blocks into contiguous ranges of about equal :func:`block_work`.

    The IPM runs the per-block stages of the ranges in parallel (:func:`set_parallel`). It
    depends on the data only, so the arithmetic of a solve is the same for any number of
    threads (the ranges' Schur sums are added in range order).

    Parameters
    ----------
    sizes, voff : arrays of int
        As in :func:`block_work`.
    n_chunks : int, optional
        Number of ranges (default :data:`PARALLEL_CHUNKS`).
    min_work : float, optional
        Smallest total work that is split (default :data:`PARALLEL_MIN_WORK`).

    Returns
    -------
    cb : array of int
        Range ``c`` is ``cb[c]:cb[c+1]``; ``[0, J]`` (one range) below ``min_work`` or with
        fewer blocks than ranges.

    Raises
    ------
    ArgumentError
        ``n_chunks`` not an integer ≥ 1, ``min_work`` not a real ≥ 0; ``sizes``/``voff`` as
        in :func:`block_work`.
    DimensionError
        As in :func:`block_work`.
    """
    n_chunks = PARALLEL_CHUNKS if n_chunks is None else count(n_chunks, "n_chunks", 1, 1024)
    min_work = (PARALLEL_MIN_WORK if min_work is None
                else positive_float(min_work, "min_work", allow_zero=True, allow_inf=True))
    w = block_work(sizes, voff)
    J = w.size
    if n_chunks < 2 or J < n_chunks or not w.sum() >= min_work:
        return np.array([0, J], dtype=np.int64)
    cum = np.cumsum(w)
    cuts = np.searchsorted(cum, cum[-1] * np.arange(1, n_chunks) / n_chunks)
    cb = np.unique(np.clip(np.r_[0, cuts + 1, J], 0, J))
    return cb.astype(np.int64)


def set_parallel(enabled: bool) -> bool:
    """Let the IPM run the per-block stages of large SDPs in parallel, or not (the default).

    The ranges (:func:`block_chunks`) run on numba's threads (``numba.set_num_threads`` /
    ``NUMBA_NUM_THREADS`` choose how many; one thread runs them in turn, and off they are one
    range) with the same arithmetic on any number of threads. Off by default: an iteration
    synchronizes its threads ~13 times, so the solve waits for the slowest core — on cores
    shared with other threads (OpenBLAS's spinning workers after a BLAS call, other
    processes) a solve took 10× its time (docs/lmi.md). Turn it on for a controller that has
    two cores to itself, with BLAS on one thread (``OPENBLAS_NUM_THREADS=1``). The parallel
    path is used only with a thread-safe threading layer (OpenMP or TBB; numba's
    ``workqueue`` layer is neither thread-safe nor fast enough here), and not in a process
    forked after GNU OpenMP started its threads (which that runtime does not survive).
    Turning it on compiles (or loads) the kernels and starts the layer's threads here, so no
    solve carries them.

    Parameters
    ----------
    enabled : bool
        True: the parallel path for the SDPs :func:`block_chunks` splits.

    Returns
    -------
    bool
        The previous setting (to restore it).

    Raises
    ------
    ArgumentError
        ``enabled`` not a boolean.
    """
    enabled = flag(enabled, "enabled")
    before = _PARALLEL["enabled"]
    _PARALLEL["enabled"] = enabled
    if enabled:
        parallel_layer()      # the threads start now, not inside the first timed solve
    return before


def parallel_layer() -> str | None:
    """numba's threading layer if the IPM's parallel path is in use in this process.

    Returns
    -------
    str or None
        ``"omp"`` or ``"tbb"``; None when it is off (:func:`set_parallel`), the layer is not
        thread-safe, or the process was forked after GNU OpenMP started its threads.
    """
    if not _PARALLEL["enabled"] or _PARALLEL["forked"]:
        return None
    if _PARALLEL["layer"] is None:
        warm_up()
        kern.warm_up(parallel=True)        # runs a parallel region: the layer is chosen
        import numba

        _PARALLEL["layer"] = numba.threading_layer()
    return _PARALLEL["layer"] if _PARALLEL["layer"] in SAFE_LAYERS else None


#: numba threading layers the parallel path runs on (thread-safe, fast launches).
SAFE_LAYERS = ("omp", "tbb")
_PARALLEL = {"enabled": False, "layer": None, "forked": False}


def _after_fork_in_child() -> None:
    # GNU OpenMP's thread pool does not survive a fork (numba aborts the child at its next
    # parallel region): the child solves with one range, in its own thread
    if _PARALLEL["layer"] == "omp":
        _PARALLEL["forked"] = True


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _chunks(blocks: LMIBlocks) -> np.ndarray:
    """The ranges of blocks of this solve: :func:`block_chunks` of ``blocks`` when the
    parallel path is usable, else one range."""
    cb = _cached(blocks)[2]
    if cb.size > 2 and parallel_layer() is None:
        return np.array([0, len(blocks.sizes)], dtype=np.int64)
    return cb


def warm_up() -> None:
    """Compile the IPM's kernels (or load them from numba's on-disk cache) once per process.

    Their first call otherwise carries the compilation (seconds) into a timed solve; an
    on-line controller calls this at construction.
    """
    global _WARM
    if not _WARM:
        kern.warm_up()
        _WARM = True


_WARM = False

_STATUS = {kern.OPTIMAL: "optimal", kern.MAX_ITER: "max_iter", kern.STALLED: "stalled",
           kern.NUMERICAL: "numerical", kern.DIVERGED_CODE: "diverged"}


def _scaled_start(c, F0, blocks: LMIBlocks, fscale, dz):
    """SDPT3's data-scaled start per block: ``Z_j = ξ_j I``, ``S_j = η_j I`` with
    ``ξ_j = max(10, √n_j, max_p n_j(1+|c_p|)/(1+‖F_jp‖))`` and
    ``η_j = max(10, √n_j, ‖F_j0‖, max_p ‖F_jp‖)`` (Frobenius norms, equilibrated data
    ``c``, ``F0`` and the factors of :func:`_equilibrate`)."""
    sq = _stats(blocks)[1]
    offs = blocks.offsets
    sb = fscale[offs[:-1]]
    nf = np.sqrt(sq) * sb[None, :] * dz[:, None]                        # (P, J)
    n0 = np.sqrt(np.add.reduceat(F0 * F0, offs[:-1]))                  # (J,)
    n = blocks.sizes.astype(float)
    xi = np.maximum(np.maximum(10.0, np.sqrt(n)),
                    n * ((1.0 + np.abs(c))[:, None] / (1.0 + nf)).max(axis=0))
    eta = np.maximum(np.maximum(10.0, np.sqrt(n)), np.maximum(n0, nf.max(axis=0)))
    return xi, eta


#: Start points of :func:`solve_lmi`.
STARTS = ("unit", "scaled")
#: Centering rules of :func:`solve_lmi`: the exponent floor of ``σ = (gap_aff/gap)^e``.
CENTERINGS = {"sdpt3": 1.0, "mehrotra": 3.0}
#: Warm-start shift rules of :func:`solve_lmi` (``shift_rule``).
SHIFT_RULES = ("balanced", "uniform")


def solve_lmi(c, blocks: LMIBlocks, *, tol_gap_abs: float = 1e-9,
              tol_gap_rel: float = 1e-8, tol_feas: float = 1e-9,
              max_iter: int = 60, z0=None, shift: float = 0.03, Z0=None,
              dual_shift: float = 0.03, tol_dres: float | None = None,
              loose: float = 1e3, start: str = "unit",
              exact_updates: bool = True, centering: str = "sdpt3",
              keep_rel_gap: float | None = None, shift_rule: str = "balanced") -> IPMResult:
    """Minimize ``cᵀz`` subject to ``F_j(z) ⪰ 0`` for every block ``j``.

    Parameters
    ----------
    c : (P,) array
    blocks : LMIBlocks
        From :func:`pack_blocks`.
    tol_gap_abs, tol_gap_rel, tol_feas : float
        ``optimal`` when the relative primal residual is ≤ ``tol_feas``, the relative dual
        residual ≤ ``tol_dres`` and the gap ``Σ⟨S_j, Z_j⟩`` is ≤ ``tol_gap_abs`` or
        ≤ ``tol_gap_rel · max(1, |cᵀz|)`` (equilibrated scale).
    max_iter : int
    z0 : (P,) array, optional
        Initial primal point (default 0): in a receding-horizon loop the previous solution.
        The slack starts at ``F(z0)`` shifted to ``λmin ≥ shift`` (equilibrated units).
    shift : float
    Z0 : (N,) array, optional
        Initial dual (the previous :attr:`IPMResult.Z`), shifted to ``λmin ≥ dual_shift``
        block by block (equilibrated units); default the start point of ``start``.
    dual_shift : float
    tol_dres : float, optional
        Dual-residual tolerance (default ``tol_feas``).
    loose : float
        ``optimal_inaccurate``: the last iterate within ``loose``× every tolerance.
    start : {"unit", "scaled"}
        ``S = Z = ξI`` with ``ξ = max(10, √n_max)`` (``"unit"``), or SDPT3's data-scaled
        ``ξ_j``, ``η_j`` per block (``"scaled"``); the part not given by ``z0``/``Z0``.
    exact_updates : bool
        Regularize the Schur complement only when its Cholesky factorization fails (a
        standing ``1e-14·tr(H)/P`` grows the dual residual once cond(H) > 1e14) and update the
        slack by the unscaled primal step ``Σ Δz_p F_p − rp``: residuals stay at rounding
        level to the end (docs/lmi.md). On by default, for every caller; ``False`` keeps the
        former rules (a standing regularization, the slack updated through the scaling).
    centering : {"sdpt3", "mehrotra"}
        The centering parameter ``σ = (gap_aff/gap)^e`` of the corrector, with
        ``e = max(1, 3·min(α_p, α_d)²)`` of the affine steps (SDPT3's rule: more centering
        after a short affine step) or ``e = 3`` (Mehrotra's). Measured on the MPC loops
        (docs/lmi.md): from a warm start ``"mehrotra"`` takes 12–15 % fewer iterations;
        from the cold start it was no better and on the NPP worse (24 → 29).
    keep_rel_gap : float, optional
        Keep the last iterate whose gap is still ``≥ keep_rel_gap·max(1, |cᵀz|)`` as
        :attr:`IPMResult.z_warm`, ``Z_warm``: a point of the central path's neighbourhood
        before the end, a better warm start of a perturbed problem than the solution, whose
        small eigenvalues of ``S`` and ``Z`` (the active constraints) make the first steps
        of the next solve short (Gondzio and Grothey's and Yildirim and Wright's
        observation for LPs; measured on the MPC loops, docs/lmi.md).
    shift_rule : {"balanced", "uniform"}
        With both ``z0`` and ``Z0``: shift block ``k`` of the slack by
        ``shift·min(1, m_Z/t_Z,k)`` and of the dual by ``dual_shift·min(1, m_S/t_S,k)``
        (``t_k`` the block's mean eigenvalue, ``m`` their median over the blocks:
        :func:`lpvctrl.lmi._kernels.shift_pair_to_interior`), so that no block's share of the
        start's gap ``⟨S, Z⟩`` is inflated by a large partner (``"balanced"``); or by
        ``shift`` and ``dual_shift`` in every block (``"uniform"``, the former rule). From the
        previous solution of the Kothare loops: 7–9 iterations instead of 11–19 (mean;
        docs/lmi.md). With only one of ``z0``, ``Z0`` the other factor is ``ξI`` and the
        rules coincide.

    Returns
    -------
    IPMResult

    Raises
    ------
    DimensionError
        ``c``, ``z0`` or ``Z0`` of the wrong length or not finite.
    ArgumentError
        A tolerance, shift or ``loose`` that is not a positive number, ``max_iter < 1``, an
        unknown ``start`` or ``centering``, a non-boolean ``exact_updates``, a
        ``keep_rel_gap`` that is not a positive number, an unknown ``shift_rule``.
    """
    t0 = time.perf_counter()
    P, N = blocks.n_variables, blocks.F0.size
    try:
        c = as_vector(c, "c", P)
    except DimensionError as exc:
        raise DimensionError(f"{exc} (the blocks have {P} variables)") from None
    tol_gap_abs = positive_float(tol_gap_abs, "tol_gap_abs")
    tol_gap_rel = positive_float(tol_gap_rel, "tol_gap_rel")
    tol_feas = positive_float(tol_feas, "tol_feas")
    tol_dres = tol_feas if tol_dres is None else positive_float(tol_dres, "tol_dres")
    loose = positive_float(loose, "loose")
    shift = positive_float(shift, "shift")
    dual_shift = positive_float(dual_shift, "dual_shift")
    max_iter = count(max_iter, "max_iter", 1)
    if not isinstance(exact_updates, (bool, np.bool_)):
        raise ArgumentError(f"exact_updates must be a boolean, got {exact_updates!r}")
    if start not in STARTS:
        raise ArgumentError(f"start must be one of {STARTS}, got {start!r}")
    if not isinstance(centering, str) or centering not in CENTERINGS:
        raise ArgumentError(f"centering must be one of {tuple(CENTERINGS)}, got {centering!r}")
    if not isinstance(shift_rule, str) or shift_rule not in SHIFT_RULES:
        raise ArgumentError(f"shift_rule must be one of {SHIFT_RULES}, got {shift_rule!r}")
    keep = -1.0 if keep_rel_gap is None else positive_float(keep_rel_gap, "keep_rel_gap")
    z0 = None if z0 is None else as_vector(z0, "z0", P)
    Z0 = None if Z0 is None else as_vector(Z0, "Z0", N)
    c, F0, fscale, dz_scale, c_scale = _equilibrate(c, blocks)
    sizes = blocks.sizes
    offs = blocks.offsets
    eye = _stats(blocks)[2]
    if start == "scaled":
        xi, eta = _scaled_start(c, F0, blocks, fscale, dz_scale)
        S = np.repeat(eta, sizes ** 2) * eye
        Z = np.repeat(xi, sizes ** 2) * eye
    else:
        # SDPT3-style start: z = 0, S = Z = ξI
        xi = max(10.0, float(np.sqrt(sizes.max())))
        S = xi * eye
        Z = xi * eye
    z = np.zeros(c.size)
    if z0 is not None:
        z = z0 / dz_scale
        # F̃(z̃) = fscale ⊙ F(z0): the equilibrated slack of the same point
        S = _affine(blocks, z0) * fscale
    if Z0 is not None:
        Z = Z0 * (c_scale / fscale)      # the equilibrated dual of the same point
    if z0 is not None and Z0 is not None and shift_rule == "balanced":
        kern.shift_pair_to_interior(S, Z, sizes, offs, shift, dual_shift)
    else:
        if z0 is not None:
            kern.shift_to_interior(S, sizes, offs, shift)
        if Z0 is not None:
            kern.shift_to_interior(Z, sizes, offs, dual_shift)
    hist = np.full((max_iter, 8), np.nan)
    z_keep, Z_keep = np.empty(P), np.empty(N)
    code, n_iter, best_z, best_res, has_best, has_keep = kern.ipm_iterate(
        c, F0, np.ascontiguousarray(blocks.Fp, dtype=float), sizes, offs, z, S, Z, tol_gap_abs,
        tol_gap_rel, tol_feas, max_iter,
        hist, *_plan(blocks), float(tol_dres), float(loose), bool(exact_updates), fscale,
        dz_scale, CENTERINGS[centering], keep, z_keep, Z_keep, _chunks(blocks))
    status = _STATUS[code]
    # an iteration whose scaling failed wrote no row
    h = hist[:n_iter]
    wrote = ~np.isnan(h[:, :5]).all(axis=1)
    full = ~np.isnan(h[:, 5])
    history = [tuple(r) if f else tuple(r[:5])
               for r, f in zip(h[wrote].tolist(), full[wrote].tolist(), strict=True)]
    res = np.array(history[-1][:5]) if history else None
    if status != "optimal" and has_best:
        z, res, status = best_z, best_res, "optimal_inaccurate"
    out = IPMResult(z * dz_scale, status, n_iter, solve_time=time.perf_counter() - t0,
                    history=history)
    if np.all(np.isfinite(Z)):
        out.Z = Z * (fscale / c_scale)
    if has_keep and np.all(np.isfinite(z_keep)) and np.all(np.isfinite(Z_keep)):
        out.z_warm, out.Z_warm = z_keep * dz_scale, Z_keep * (fscale / c_scale)
    else:
        out.z_warm, out.Z_warm = out.z, out.Z
    if res is not None and np.all(np.isfinite(res[:3])):
        out.pobj, out.dobj, out.gap, out.pres, out.dres = (float(v) for v in res)
        out.pobj, out.dobj, out.gap = (v / c_scale for v in (out.pobj, out.dobj, out.gap))
    return out


__all__ = ["USABLE", "IPMResult", "LMIBlocks", "block_chunks", "block_work", "pack_blocks",
           "parallel_layer", "set_parallel", "solve_lmi", "warm_up"]
