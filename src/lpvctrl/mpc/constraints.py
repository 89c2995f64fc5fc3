"""Shared pieces of the LMI-based MPC problems of Chapter 3: weights, bounds and LMI blocks.

Every builder returns the **lower-triangular block list** of one LMI; the same function serves
the cvxpy problem (blocks are cvxpy expressions, assembled by
:func:`lpvctrl.lmi.core.sym_block`) and the numeric certificate (blocks are arrays, assembled by
:func:`lpvctrl.lmi.core.sym_block_np`), so what is solved and what is checked cannot drift apart.
``Y`` is the gain variable ``Y = F Q``; the multirate LMIs (3.19c–e) call the same builders with
``Y = F̄ Q`` (F̄ data). The piecewise LMIs of Theorem 3.5 / Proposition 3.1 ((3.31b), (3.31c),
(3.42), corrected (3.43)) are built here too, for :class:`lpvctrl.mpc.piecewise.PiecewiseMPC`.
The builders use only ``@``, ``+``, ``−``, ``.T``, scalar products and indexing, so the same code
runs on cvxpy expressions and on numpy arrays. The piecewise builders have batched numpy twins
(``piecewise_vertex_lmis``, ``piecewise_input_lmis_*``, ``piecewise_output_lmis``) that
evaluate a whole stack of LMIs at once for the on-line certificate, held to the builders by
the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import (
    MAX_SQUARABLE,
    as_matrix,
    as_vector,
    flag,
    option,
    solver_list,
    solver_options,
)
from ..errors import ArgumentError, DimensionError

#: Smallest state scale of the normalization ``x = s·x̂`` of the MPCs' SDPs (``s² ≥ 1e-300``
#: stays a normal float).
STATE_SCALE_MIN = 1e-150


def state_scale(x: np.ndarray) -> tuple[float, np.ndarray]:
    """The normalization ``x = s·x̂`` of the MPCs' SDPs: ``s = ‖x‖₂`` (computed without
    overflow) and ``x̂``; at ``x = 0``, ``s =`` :data:`STATE_SCALE_MIN` and ``x̂ = e₁`` (a point
    feasible at some ``x̂`` satisfies (3.10c)/(3.31b) at 0 too, and the bound γ = s²·γ̂ is then
    as small as at the tiniest states, not that of a unit state)."""
    big = float(np.max(np.abs(x))) if x.size else 0.0
    if big == 0.0:
        return STATE_SCALE_MIN, np.eye(x.size)[0]
    s = max(big * float(np.linalg.norm(x / big)), STATE_SCALE_MIN)
    return s, x / s


#: Relative tolerance for "symmetric" and "positive semidefinite" weight checks.
WEIGHT_TOL = 1e-10
#: Largest bound (u_max, y_max, scales) whose square is a finite float.
MAX_BOUND = MAX_SQUARABLE


def psd_sqrt(M: np.ndarray, name: str, definite: bool, factor: bool = False) -> np.ndarray:
    """Square root of a weight; validates symmetry and (semi)definiteness.

    Parameters
    ----------
    M : (n, n) array
        Symmetric weight.
    name : str
        Used in error messages.
    definite : bool
        Require ``M ≻ 0`` (``R``) instead of ``M ⪰ 0`` (``Q1``).
    factor : bool
        ``False``: the symmetric root ``M^½`` (n × n). ``True``: a factor ``L`` with
        ``LᵀL = M`` and one row per eigenvalue above ``WEIGHT_TOL·λmax`` (the rank of ``M``),
        so a semidefinite ``Q1`` adds only its range to an LMI ((3.31c) of the piecewise MPC).

    Raises
    ------
    ArgumentError
        If ``M`` is not symmetric, not positive semidefinite (``definite=False``) or not
        positive definite (``definite=True``).
    """
    M = np.asarray(M, dtype=float)
    scale = max(1.0, float(np.abs(M).max()))
    with np.errstate(over="ignore"):  # M − Mᵀ of entries near the float max: inf, refused
        asym = float(np.abs(M - M.T).max())
    if not asym <= WEIGHT_TOL * scale:
        raise ArgumentError(f"{name} must be symmetric")
    w, V = np.linalg.eigh(0.5 * M + 0.5 * M.T)  # (M + Mᵀ)/2 overflows near the float max
    if not np.all(np.isfinite(w)):
        raise DimensionError(f"{name} is too large: its eigenvalues overflow the float range")
    scale = max(float(np.abs(w).max()), np.finfo(float).tiny)
    if definite and w.min() <= WEIGHT_TOL * scale:
        raise ArgumentError(
            f"{name} must be positive definite (smallest eigenvalue {w.min():.3g})")
    if not definite and w.min() < -WEIGHT_TOL * scale:
        raise ArgumentError(
            f"{name} must be positive semidefinite (smallest eigenvalue {w.min():.3g})")
    if factor:
        keep = w > WEIGHT_TOL * scale
        return np.sqrt(w[keep])[:, None] * V[:, keep].T
    w = np.clip(w, 0.0, None)
    return (V * np.sqrt(w)) @ V.T


def positive_bounds(value, name: str, size: int) -> np.ndarray:
    """A vector of ``size`` positive finite bounds (a scalar is broadcast)."""
    b = as_vector(value, name)
    if b.size == 1 and size > 1:
        b = np.repeat(b, size)
    if b.size != size:
        raise DimensionError(f"{name} has {b.size} entries, expected {size}")
    if np.any(b <= 0):
        raise ArgumentError(f"{name} must be positive, got {b.tolist()}")
    if np.any(b > MAX_BOUND):  # the LMIs hold squared bounds: b² must stay finite
        raise ArgumentError(f"{name} = {b.tolist()} is too large: the LMIs use its square, "
                            f"which overflows above {MAX_BOUND:.3g}")
    return b


def check_solver_settings(backend="ipm", solvers=None, solver_opts=None) -> None:
    """Validate the solver arguments of the MPC classes (before anything is built).

    ``backend`` is ``"ipm"`` or ``"cvxpy"``; ``solvers`` a non-empty list of installed solver
    names (a bare string would be read letter by letter); ``solver_opts`` a dict of
    per-solver option dicts.

    Raises
    ------
    ArgumentError
        Naming the argument.
    """
    option(backend, "backend", ("ipm", "cvxpy"))
    solver_list(solvers, "solvers")
    solver_options(solver_opts, "solver_opts")


@dataclass(frozen=True)
class Constraints:
    """Input/output constraints of (3.12)–(3.15).

    Attributes
    ----------
    u_max : array or None
        Componentwise ``|u_j| ≤ u_max[j]`` (``u_norm="componentwise"``) or the Euclidean
        ``‖u‖ ≤ u_max[0]`` (``u_norm="euclidean"``).
    y_max : array or None
        Bounds on ``y = C_y x`` of the successor states, per row or Euclidean.
    C_y : (ny, nx) array or None
    X_diagonal : bool
        Remark 3.1's diagonal ``X`` in (3.15) instead of Kothare's symmetric ``X``.
    """

    u_max: np.ndarray | None
    u_norm: str
    y_max: np.ndarray | None
    y_norm: str
    C_y: np.ndarray | None
    X_diagonal: bool = False

    def __repr__(self) -> str:
        def bound(v, norm):
            if v is None:
                return "none"
            vals = ", ".join(f"{b:.4g}" for b in np.ravel(v)[:4]) + (", …" if np.size(v) > 4
                                                                     else "")
            return f"[{vals}] {norm}"

        return (f"Constraints(u_max {bound(self.u_max, self.u_norm)}, "
                f"y_max {bound(self.y_max, self.y_norm)}"
                f"{'' if self.C_y is None else f', ny={self.C_y.shape[0]}'}, "
                f"X_diagonal={self.X_diagonal})")


def make_constraints(nx: int, nu: int, u_max=None, y_max=None, C_y=None,
                     u_norm: str = "componentwise", y_norm: str = "componentwise",
                     X_diagonal: bool = False, default_C=None) -> Constraints:
    """Validate constraint data (sizes, positivity, norm kinds)."""
    for nm, v in (("u_norm", u_norm), ("y_norm", y_norm)):
        if not isinstance(v, str) or v not in ("componentwise", "euclidean"):
            raise ArgumentError(f"{nm} must be 'componentwise' or 'euclidean', got {v!r}")
    X_diagonal = flag(X_diagonal, "X_diagonal")
    ub = None
    if u_max is not None:
        ub = positive_bounds(u_max, "u_max", 1 if u_norm == "euclidean" else nu)
    yb = None
    Cy = None
    if y_max is not None:
        if C_y is None:
            C_y = default_C
        if C_y is None:
            raise ArgumentError("y_max given but no output matrix: pass C_y (or a system C)")
        Cy = as_matrix(C_y, "C_y", (None, nx))
        yb = positive_bounds(y_max, "y_max", 1 if y_norm == "euclidean" else Cy.shape[0])
    elif C_y is not None:
        Cy = as_matrix(C_y, "C_y", (None, nx))
    return Constraints(ub, u_norm, yb, y_norm, Cy, X_diagonal)


# ---------------------------------------------------------------------------------------
# LMI blocks (lower triangles). ``eye(k)`` is numpy; ``g`` may be a cvxpy scalar or a float.

def initial_state_blocks(x, Q):
    """(3.10c)/(3.11c): ``[[1, xᵀ], [x, Q]] ⪰ 0`` (x as an (nx, 1) column)."""
    return [[np.ones((1, 1))], [x, Q]]


def vertex_blocks_A(A, B, Q, Y, g, Q1h, Rh):
    """(3.10d) at one vertex: decrease of ``V = xᵀγQ⁻¹x`` by the stage cost.

    ``A``, ``B`` may be stacks ``(N, nx, nx)``, ``(N, nx, nu)`` of vertices: the blocks that
    hold them are then stacks too (:func:`stack_blocks` assembles the N matrices).
    """
    nx, nu = B.shape[-2:]
    return [
        [Q],
        [A @ Q + B @ Y, Q],
        [Q1h @ Q, np.zeros((nx, nx)), g * np.eye(nx)],
        [Rh @ Y, np.zeros((nu, nx)), np.zeros((nu, nx)), g * np.eye(nu)],
    ]


def vertex_blocks_B(A, B, Bp, Cq, Dqu, Q, Y, g, Lam, Q1h, Rh):
    """(3.11d) at one vertex of the nominal model, with ``Λ = diag(λ_i I)`` (``A``, ``B``,
    ``Lam`` may be stacks of N vertices, as in :func:`vertex_blocks_A`)."""
    nx, nu = B.shape[-2:]
    n_p = Bp.shape[1]
    return [
        [Q],
        [Rh @ Y, g * np.eye(nu)],
        [Q1h @ Q, np.zeros((nx, nu)), g * np.eye(nx)],
        [Cq @ Q + Dqu @ Y, np.zeros((n_p, nu)), np.zeros((n_p, nx)), Lam],
        [A @ Q + B @ Y, np.zeros((nx, nu)), np.zeros((nx, nx)), np.zeros((nx, n_p)),
         Q - Bp @ Lam @ Bp.T],
    ]


def input_blocks_euclidean(Q, Y, u_max: float):
    """(3.12): ``[[u²max I, Y], [Yᵀ, Q]] ⪰ 0`` ⇒ ``‖u‖₂ ≤ u_max`` on the invariant ellipsoid."""
    nu = Y.shape[0]
    return [[u_max ** 2 * np.eye(nu)], [Y.T, Q]]


def input_blocks_componentwise(Q, Y, X):
    """(3.15): ``[[X, Y], [Yᵀ, Q]] ⪰ 0`` with ``X_jj ≤ u²j,max``."""
    return [[X], [Y.T, Q]]


def output_blocks_A(A, B, Q, Y, c, y_max: float):
    """(3.13) for the output rows ``c`` (one row: componentwise; all rows: Euclidean).
    ``A``, ``B`` may be stacks of N vertices (:func:`vertex_blocks_A`)."""
    ny = c.shape[0]
    return [[Q], [c @ (A @ Q + B @ Y), y_max ** 2 * np.eye(ny)]]


def output_blocks_B(A, B, Bp, Cq, Dqu, Q, Y, c, y_max: float, T):
    """(3.14) with ``T = T⁻¹`` of the thesis as the decision variable (diag(t_i I) ≻ 0).
    ``A``, ``B``, ``T`` may be stacks of N vertices (:func:`vertex_blocks_A`)."""
    ny = c.shape[0]
    n_p = Bp.shape[1]
    cBp = c @ Bp
    return [
        [y_max ** 2 * Q],
        [Cq @ Q + Dqu @ Y, T],
        [c @ (A @ Q + B @ Y), np.zeros((ny, n_p)), np.eye(ny) - cBp @ T @ cBp.T],
    ]


# ---------------------------------------------------------------------------------------
# Piecewise-polytopic LMIs (Theorem 3.5, Proposition 3.1). (3.31b) is
# :func:`initial_state_blocks` at ``Q_ℓ``. ``G`` is the slack ``G_j`` of the cell ``j`` of ρ(k),
# ``Qi``/``Qj`` the matrices of the cells of ρ(k−1)/ρ(k), ``Y = Y_ij``; ``g``, ``u2`` and
# ``inv_s2`` may be cvxpy scalars (variables/parameters) or floats.

def relaxed_inverse_block(G, Qi):
    """``G + Gᵀ − Q_i``, a lower bound of ``Gᵀ Q_i⁻¹ G`` (3.41): the (1,1) block of (3.31c),
    (3.42) and (3.43)."""
    return G + G.T - Qi


def multiplier_blocks(vec, blocks):
    """``diag(v_1 I_n1, v_2 I_n2, …)`` for the ∆ block sizes ``blocks`` (``Λ_ij``, ``T̃_ij``).

    Written as ``Σ_b v_b E_b`` with constant 0/1 diagonal matrices ``E_b``, so that it is the
    same expression for a cvxpy vector and for a numpy one.
    """
    n = int(sum(blocks))
    out, k = 0, 0
    for b, nb in enumerate(blocks):
        E = np.zeros((n, n))
        E[range(k, k + nb), range(k, k + nb)] = 1.0
        out = out + vec[b] * E
        k += nb
    return out


def piecewise_vertex_blocks(A, B, G, Qi, Qj, Y, g, L1, Rh, Bp=None, Cq=None, Dqu=None,
                            Lam=None):
    """(3.31c) at one vertex ``[A, B]`` of ``Ω_j`` for the pair ``(i, j) ∈ S``::

        [[G + Gᵀ − Q_i,     ·,   ·,   ·,   ·            ],
         [R^½ Y,            γI,  ·,   ·,   ·            ],
         [L1 G,             0,   γI,  ·,   ·            ],
         [Cq G + Dqu Y,     0,   0,   Λ,   ·            ],
         [A G + B Y,        0,   0,   0,   Q_j − Bp Λ Bpᵀ]] ⪰ 0

    ``L1`` is a factor of ``Q1`` (``L1ᵀL1 = Q1``; its row is omitted when ``L1`` has no rows);
    the ``Λ`` row and the ``Bp Λ Bpᵀ`` term only with uncertainty (``Lam`` given).
    """
    nx, nu = B.shape
    nL1 = L1.shape[0]
    rows = [[relaxed_inverse_block(G, Qi)], [Rh @ Y, g * np.eye(nu)]]
    widths = [nu]
    if nL1:
        rows.append([L1 @ G, np.zeros((nL1, nu)), g * np.eye(nL1)])
        widths.append(nL1)
    last = Qj
    if Lam is not None:
        n_p = Bp.shape[1]
        rows.append([Cq @ G + Dqu @ Y] + [np.zeros((n_p, w)) for w in widths] + [Lam])
        widths.append(n_p)
        last = Qj - Bp @ Lam @ Bp.T
    rows.append([A @ G + B @ Y] + [np.zeros((nx, w)) for w in widths] + [last])
    return rows


def piecewise_input_blocks_euclidean(G, Qi, Y, u2):
    """(3.42): ``[[G + Gᵀ − Q_i, Yᵀ], [Y, u²max I]] ⪰ 0`` ⇒ ``‖F_ij x‖₂ ≤ u_max`` on
    ``E(Q_i)`` (``u2 = u²max``)."""
    nu = Y.shape[0]
    return [[relaxed_inverse_block(G, Qi)], [Y, u2 * np.eye(nu)]]


def piecewise_input_blocks_componentwise(G, Qi, Y, X):
    """(3.42) componentwise, as (3.15): ``[[X, Y], [Yᵀ, G + Gᵀ − Q_i]] ⪰ 0`` with
    ``X_hh ≤ u²max,h`` (:func:`input_diagonal_slack`)."""
    return [[X], [Y.T, relaxed_inverse_block(G, Qi)]]


def input_diagonal_slack(X, u2):
    """``u²max,h − X_hh`` (must be ≥ 0): the diagonal bound of the componentwise (3.42)."""
    idx = np.arange(X.shape[0])
    return u2 - X[idx, idx]


def piecewise_output_blocks(A, B, G, Qi, Y, c, y_max: float, inv_s2, Bp=None, Cq=None,
                            Dqu=None, T=None):
    """Corrected (3.43) at one vertex ``[A, B]`` of ``Ω_j`` for the output rows ``c``::

        [[y²max (G + Gᵀ − Q_i), ·,  ·                   ],
         [Cq G + Dqu Y,         T̃,  ·                   ],
         [c (A G + B Y),        0,  σ I − c Bp T̃ Bpᵀ cᵀ]] ⪰ 0

    with ``σ = inv_s2`` (1 in original coordinates, ``1/s²`` in the normalized problem of
    :meth:`lpvctrl.mpc.piecewise.PiecewiseMPC.solve`); without uncertainty (``T`` not given)
    ``[[y²max (G + Gᵀ − Q_i), ·], [c (A G + B Y), σ I]] ⪰ 0``.
    """
    ny = c.shape[0]
    first = y_max ** 2 * relaxed_inverse_block(G, Qi)
    succ = c @ (A @ G + B @ Y)
    if T is None:
        return [[first], [succ, inv_s2 * np.eye(ny)]]
    n_p = Bp.shape[1]
    return [[first], [Cq @ G + Dqu @ Y, T],
            [succ, np.zeros((ny, n_p)), inv_s2 * np.eye(ny) - c @ Bp @ T @ Bp.T @ c.T]]


# ---------------------------------------------------------------------------------------
# Batched numeric twins of the piecewise builders, for the on-line certificate.
#
# The certificate of :class:`lpvctrl.mpc.piecewise.PiecewiseMPC` evaluates one (3.31c) LMI per
# pair of S and vertex of Ω_j (26 on the vehicle case) and one (3.42) per pair; one numpy call
# per block of each costs more than the arithmetic. These functions take *stacks*: every
# argument carries a leading axis of length N (one entry per LMI; shared data such as ``L1``,
# ``Rh``, ``Bp``, ``Cq``, ``Dqu`` is 2-D and broadcast), and return the N assembled symmetric
# matrices at once, with the entries of ``sym_block_np`` of the one-at-a-time builders above:
# a diagonal-block entry is ``0.5 b_ij + 0.5 b_ji``, an off-diagonal one ``b_ij``, a zero block
# exact zeros. The only difference is the order of the additions inside the small matrix
# products (numpy's stacked ``matmul``), a few units of round-off (the tests hold them to
# 1e-13 relative). Diagonal multipliers (``Λ_ij``, ``T̃_ij``) are passed as the (N, n_p) stack
# of their diagonals (``multiplier_blocks`` expanded), so ``Bp Λ`` is the column scaling
# ``Bp·λ`` (the same numbers: the other terms of each sum are exact zeros).

def _bt(M: np.ndarray) -> np.ndarray:
    """The transpose of every matrix of a stack ``(…, r, c)``."""
    return np.swapaxes(M, -1, -2)


def _assemble_stack(rows: list[list], sizes: list[int], N: int,
                    out: np.ndarray | None = None) -> np.ndarray:
    """The (N, n, n) symmetric matrices whose lower block triangle is ``rows``.

    ``rows[i][j]`` (``j ≤ i``) is an (N, r_i, c_j) stack, or ``None`` (a zero block); on a
    diagonal block also a scalar stack ``(N,)`` standing for ``s·I`` or a stack ``(N, r_i)``
    of diagonals standing for ``diag(d)``. ``out`` (an (N, n, n) array, e.g. a
    view into the packed certificate data) receives the result. The arithmetic is that of
    :func:`lpvctrl.lmi.core._sym_block_np`: the diagonal blocks are written as ``0.5 b`` and the
    whole matrix added to its transpose once.
    """
    offs = [0]
    for r in sizes:
        offs.append(offs[-1] + int(r))
    n = offs[-1]
    if out is None:
        out = np.zeros((N, n, n))
    else:
        out[...] = 0.0
    # the diagonal of the whole stack as an (N, n) view: s·I and diag(d) blocks go there
    # (a strided slice of the contiguous stack; einsum's view costs more than the assembly of
    # a small family)
    diag = (out.reshape(N, n * n)[:, ::n + 1] if out.flags.c_contiguous
            else np.einsum("kii->ki", out))
    for i, row in enumerate(rows):
        oi, ri = offs[i], sizes[i]
        for j in range(i + 1):
            b = row[j]
            if b is None:
                continue
            oj, cj = offs[j], sizes[j]
            if i == j:
                if b.ndim == 1:     # s·I: only the diagonal (0.5 s + 0.5 s = s exactly)
                    diag[:, oi:oi + ri] = 0.5 * b[:, None]
                elif b.ndim == 2:   # diag(d)
                    diag[:, oi:oi + ri] = 0.5 * b
                else:
                    out[:, oi:oi + ri, oi:oi + ri] = 0.5 * b
            else:
                out[:, oi:oi + ri, oj:oj + cj] = b
    np.add(out, _bt(out), out=out)   # numpy buffers the overlapping operands
    return out


def stack_blocks(rows: list[list], N: int, out: np.ndarray | None = None) -> np.ndarray:
    """The (N, n, n) symmetric matrices of a builder's lower block triangle evaluated on
    stacks: each block is a matrix shared by the N LMIs (a weight, ``γI``, a zero block) or an
    ``(N, r, c)`` stack (what holds a vertex).

    The shared matrices are broadcast to ``(N, r, c)`` and the whole assembled by
    :func:`_assemble_stack` (the arithmetic of :func:`lpvctrl.lmi.core._sym_block_np`). ``out``
    (an ``(N, n, n)`` array, e.g. a view into the packed certificate data) receives the
    result.
    """
    # a shared matrix as a (1, r, c) stack: the assignments of _assemble_stack broadcast it
    # over the N LMIs (the same numbers as an explicit broadcast_to, without its cost)
    stacks = [[None if b is None else (
        np.asarray(b, dtype=float)[None] if np.ndim(b) == 2 else np.asarray(b, dtype=float))
        for b in row] for row in rows]
    return _assemble_stack(stacks, [stacks[i][i].shape[1] for i in range(len(stacks))], N, out)


def diag_stack(d: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``diag(d_k)`` for every row ``d_k`` of an ``(N, n)`` array: an ``(N, n, n)`` stack, zeros
    off the diagonal (written into ``out`` when given, e.g. a view into packed data)."""
    N, n = d.shape
    if out is None:
        out = np.zeros((N, n, n))
    else:
        out[...] = 0.0
    idx = np.arange(n)
    out[:, idx, idx] = d
    return out


def relaxed_inverse_stack(G: np.ndarray, Qi: np.ndarray) -> np.ndarray:
    """:func:`relaxed_inverse_block` of stacks: ``G + Gᵀ − Q_i`` (3.41) per entry."""
    return G + _bt(G) - Qi


def piecewise_vertex_lmis(A, B, G, Qi, Qj, Y, g, L1, Rh, Bp=None, Cq=None, Dqu=None,
                          lam=None, out=None) -> np.ndarray:
    """(3.31c) for N vertex LMIs at once: the matrices of :func:`piecewise_vertex_blocks`.

    Parameters
    ----------
    A, B : (N, nx, nx), (N, nx, nu) arrays
        The vertex ``[A, B]`` of ``Ω_j`` of each LMI.
    G, Qi, Qj, Y : (N, ·, ·) arrays
        ``G_j``, ``Q_i``, ``Q_j`` and ``Y_ij`` of the pair of each LMI.
    g : float
        γ (the ``γI`` blocks).
    L1, Rh : 2-D arrays
        The factors of ``Q1`` (possibly without rows) and ``R``.
    Bp, Cq, Dqu : 2-D arrays, optional
        The uncertainty channels (with ``lam``).
    lam : (N, n_p) array, optional
        The diagonal of ``Λ_ij`` of each LMI.
    out : (N, n, n) array, optional
        Receives the result.

    Returns
    -------
    (N, n, n) ndarray
        ``sym_block_np(piecewise_vertex_blocks(A[k], …))`` for every ``k``.
    """
    N, nx, nu = B.shape
    nL1 = L1.shape[0]
    gs = np.full(N, float(g))
    rows = [[relaxed_inverse_stack(G, Qi)], [Rh @ Y, gs]]
    sizes = [nx, nu]
    if nL1:
        rows.append([L1 @ G, None, gs])
        sizes.append(nL1)
    last = Qj
    if lam is not None:
        n_p = Bp.shape[1]
        rows.append([Cq @ G + Dqu @ Y] + [None] * (len(sizes) - 1) + [lam])
        sizes.append(n_p)
        # Bp Λ Bpᵀ with Λ diagonal: (Bp·λ) Bpᵀ, the operation order of Bp @ Lam @ Bp.T
        last = Qj - (Bp * lam[:, None, :]) @ Bp.T
    rows.append([A @ G + B @ Y] + [None] * (len(sizes) - 1) + [last])
    sizes.append(nx)
    return _assemble_stack(rows, sizes, N, out)


def piecewise_input_lmis_euclidean(G, Qi, Y, u2, out=None) -> np.ndarray:
    """(3.42) for N pairs at once: the matrices of :func:`piecewise_input_blocks_euclidean`
    (stacks ``G``, ``Qi``, ``Y`` of the pairs, the scalar ``u2 = u²max``)."""
    N, nu, nx = Y.shape
    return _assemble_stack([[relaxed_inverse_stack(G, Qi)], [Y, np.full(N, float(u2))]],
                           [nx, nu], N, out)


def piecewise_input_lmis_componentwise(G, Qi, Y, X, out=None) -> np.ndarray:
    """(3.42) componentwise for N pairs at once: the matrices of
    :func:`piecewise_input_blocks_componentwise` (stacks ``G``, ``Qi``, ``Y``, ``X``)."""
    N, nu, nx = Y.shape
    return _assemble_stack([[X], [_bt(Y), relaxed_inverse_stack(G, Qi)]], [nu, nx], N, out)


def piecewise_output_lmis(A, B, G, Qi, Y, c, y2, inv_s2, Bp=None, Cq=None, Dqu=None,
                          t=None, out=None) -> np.ndarray:
    """Corrected (3.43) for N LMIs at once: the matrices of :func:`piecewise_output_blocks`.

    ``A, B, G, Qi, Y`` are stacks as in :func:`piecewise_vertex_lmis`, ``c`` the (N, ny, nx)
    stack of output rows, ``y2`` the (N,) stack of ``y²max`` (the square of the bound, as the
    builder forms it), ``inv_s2`` the scalar σ and ``t`` the (N, n_p) diagonals of ``T̃_ij``
    (with uncertainty).
    """
    N, nx, nu = B.shape
    ny = c.shape[1]
    first = y2[:, None, None] * relaxed_inverse_stack(G, Qi)
    succ = c @ (A @ G + B @ Y)
    sig = np.full(N, float(inv_s2))
    if t is None:
        return _assemble_stack([[first], [succ, sig]], [nx, ny], N, out)
    n_p = Bp.shape[1]
    cBp = c @ Bp
    # σI − c Bp T̃ Bpᵀ cᵀ in the operation order of the builder: (((c Bp) T̃) Bpᵀ) cᵀ
    tail = -(((cBp * t[:, None, :]) @ Bp.T) @ _bt(c))
    idx = np.arange(ny)
    tail[:, idx, idx] += sig[:, None]
    return _assemble_stack([[first], [Cq @ G + Dqu @ Y, t], [succ, None, tail]],
                           [nx, n_p, ny], N, out)
