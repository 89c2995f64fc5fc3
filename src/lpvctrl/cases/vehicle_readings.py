"""Readings of the vehicle uncertainty model (3.61) and a Farkas certificate of infeasibility.

(3.61) prints ``Bp = diag(0.2, 0.2, 1)``, ``Cq = diag(0, 0.5, 0.1)``, ``Dqu = [0.3, 0, 0]ᵀ``
with ``q = Cq x + Dqu u``, ``p = ∆ q`` and ``‖∆i‖ ≤ 1`` (3.21a). :func:`readings` tries the
plausible readings and models (corner models, normalisation, placement of ``Dqu``, structure of
∆, velocity range) on the piecewise MPC of the case; :func:`farkas_certificate` proves, for a
reading that stays infeasible, that (3.31b) + (3.31c) have no solution at a given state: a
block-diagonal ``Z ⪰ 0`` with ``⟨F_0, Z⟩ < 0`` and ``⟨F_k, Z⟩ = 0`` for the affine LMI data
``F(θ) = F_0 + Σ θ_k F_k`` (if ``F(θ) ⪰ 0`` then ``0 ≤ ⟨F(θ), Z⟩ = ⟨F_0, Z⟩ < 0``).

The LMI data come from the block builders of :mod:`lpvctrl.mpc.constraints` — the code that
builds the on-line problem of :class:`lpvctrl.mpc.piecewise.PiecewiseMPC` — evaluated on unit
vectors of the decision variables, so the certificate speaks about the problem that is solved.

:func:`check_farkas` re-checks a certificate in numpy with explicit tolerances. Floating
residuals ``r_k = ⟨F_k, Z⟩ ≠ 0`` are handled by a margin argument: the exact correction
``ΔZ ∈ span{F_k}`` with ``⟨F_k, Z − ΔZ⟩ = 0`` has ``‖ΔZ‖_F ≤ ‖r‖₂ / √λmin(Gram)``
(``Gram_kl = ⟨F_k, F_l⟩``); if that is below the smallest eigenvalue of ``Z`` (Weyl) and
``⟨F_0, Z⟩ + ‖F_0‖_F ‖ΔZ‖_F < 0``, the exact ``Z − ΔZ`` is a certificate — a proof, up to the
rounding of the residuals themselves, which is bounded and added to ``‖r‖``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ArgumentError, DimensionError, InfeasibleError, SolverError
from ..lmi.core import sym_block_np
from ..mpc import constraints as cons
from ..systems import PiecewisePolytopicSystem

#: :func:`check_farkas` calls a certificate a proof when it excludes every solution whose
#: variables are at most this in magnitude, for the margin-1 form ``F(θ) ⪰ I`` of the
#: homogeneous LMIs (by homogeneity: at most ``PROOF_BOUND·m`` for ``F(θ) ⪰ m·I``).
PROOF_BOUND = 1e5


@dataclass
class LmiData:
    """Affine data ``F_b(θ) = F0[b] + Σ_k θ_k Fk[b][k]`` of the LMIs ``F_b(θ) ⪰ 0``."""

    names: list
    F0: list            # per block: (n_b, n_b)
    Fk: list            # per block: (n_vars, n_b, n_b)
    variables: list     # name of each θ_k


def _variables(pw: PiecewisePolytopicSystem, S) -> list[tuple[str, tuple, tuple]]:
    """(name, kind, index) of every scalar decision variable of (3.31b)–(3.31c)."""
    nx, nu, K = pw.nx, pw.nu, pw.n_cells
    nb = len(pw.uncertainty.blocks) if pw.uncertainty is not None else 0
    out = []
    for i in range(K):
        out += [(f"Q{i}[{r},{c}]", ("Q", i), (r, c)) for r in range(nx) for c in range(r, nx)]
    for j in range(K):
        out += [(f"G{j}[{r},{c}]", ("G", j), (r, c)) for r in range(nx) for c in range(nx)]
    for p in S:
        out += [(f"Y{p}[{r},{c}]", ("Y", p), (r, c)) for r in range(nu) for c in range(nx)]
        out += [(f"lam{p}[{b}]", ("lam", p), (b,)) for b in range(nb)]
    out.append(("gamma", ("g",), ()))
    return out


def _unpack(pw, S, theta, vars_):
    nx, nu, K = pw.nx, pw.nu, pw.n_cells
    nb = len(pw.uncertainty.blocks) if pw.uncertainty is not None else 0
    Q = [np.zeros((nx, nx)) for _ in range(K)]
    G = [np.zeros((nx, nx)) for _ in range(K)]
    Y = {p: np.zeros((nu, nx)) for p in S}
    lam = {p: np.zeros(nb) for p in S}
    g = 0.0
    for t, (_, kind, idx) in zip(theta, vars_, strict=True):
        if t == 0.0:
            continue
        if kind[0] == "Q":
            Q[kind[1]][idx] += t
            if idx[0] != idx[1]:
                Q[kind[1]][idx[::-1]] += t
        elif kind[0] == "G":
            G[kind[1]][idx] += t
        elif kind[0] == "Y":
            Y[kind[1]][idx] += t
        elif kind[0] == "lam":
            lam[kind[1]][idx] += t
        else:
            g += t
    return Q, G, Y, lam, g


def lmi_data(pw: PiecewisePolytopicSystem, x, ell: int, Q1, R) -> LmiData:
    """The affine data of (3.31b) at ``x`` with ``Q_ℓ``, every (3.31c) of the pairs of
    ``pw.transitions`` at the vertices of ``Ω_j``, ``Q_i ⪰ 0`` and ``Λ_ij ⪰ 0`` — a
    relaxation of the on-line problem (no input bound (3.42), non-strict inequalities), so a
    certificate for it proves the problem itself infeasible.

    Raises
    ------
    DimensionError
        ``x`` not a finite ``nx``-vector, bad weights.
    ArgumentError
        ``pw`` not a PiecewisePolytopicSystem, ``ell`` not a cell.
    """
    if not isinstance(pw, PiecewisePolytopicSystem):
        raise ArgumentError(f"pw must be a PiecewisePolytopicSystem, got {type(pw).__name__}")
    x = np.asarray(x, dtype=float)
    if x.shape != (pw.nx,) or not np.all(np.isfinite(x)):
        raise DimensionError(f"x must be a finite vector of length {pw.nx}, got {x!r}"[:200])
    ell = pw.partition.check_cell(ell, "ell")
    L1 = cons.psd_sqrt(Q1, "Q1", definite=False, factor=True)
    Rh = cons.psd_sqrt(R, "R", definite=True)
    S = list(pw.transitions)
    unc = pw.uncertainty
    vars_ = _variables(pw, S)

    def blocks(theta):
        Q, G, Y, lam, g = _unpack(pw, S, theta, vars_)
        out = [("3.31b", sym_block_np(cons.initial_state_blocks(x.reshape(-1, 1), Q[ell])))]
        out += [(f"Q{i}>=0", Q[i]) for i in range(pw.n_cells)]
        for (i, j) in S:
            Lam = None
            if unc is not None:
                Lam = cons.multiplier_blocks(lam[(i, j)], unc.blocks)
                out.append((f"Lam{i}{j}>=0", np.asarray(Lam, dtype=float)))
            ids = pw.partition.cells[j].corner_ids
            for v, c in enumerate(ids):
                A, B = pw.A_corner[c], pw.B_corner[c]
                rows = cons.piecewise_vertex_blocks(
                    A, B, G[j], Q[i], Q[j], Y[(i, j)], g, L1, Rh,
                    *((unc.Bp, unc.Cq, unc.Dqu) if unc is not None else (None, None, None)),
                    Lam)
                out.append((f"3.31c[{i},{j}]v{v}", sym_block_np(rows)))
        return out

    base = blocks(np.zeros(len(vars_)))
    names = [n for n, _ in base]
    F0 = [np.asarray(M, dtype=float) for _, M in base]
    Fk = [np.zeros((len(vars_),) + M.shape) for M in F0]
    for k in range(len(vars_)):
        e = np.zeros(len(vars_))
        e[k] = 1.0
        for b, (_, M) in enumerate(blocks(e)):
            Fk[b][k] = M - F0[b]
    return LmiData(names, F0, Fk, [n for n, _, _ in vars_])


def farkas_certificate(data: LmiData, solver: str = "CLARABEL",
                       rounds: int = 50) -> list[np.ndarray]:
    """Factors ``L_b`` of a certificate ``Z_b = L_b L_bᵀ`` (PSD by construction) that the
    homogeneous LMIs of ``data`` — those with ``F0_b = 0``: every (3.31c), ``Q_i ⪰ 0``,
    ``Λ_ij ⪰ 0`` — have no strictly feasible point, ``F(θ) ⪰ I`` (equivalently ``≻ 0``: they
    are homogeneous in θ). Independent of the state: (3.31b) gets ``L_b`` with no columns.

    The dual ``Z ⪰ 0``, ``tr Z = 1``, ``⟨F_k, Z⟩ = 0`` (minimum Frobenius norm, the most
    spread-out certificate) is solved; ``rounds`` alternating projections onto the equalities
    and onto ``Z ⪰ 0`` remove the solver's residuals; the PSD point is factored. Check it
    with :func:`check_farkas` (``margin=1``).

    Raises
    ------
    SolverError
        The solver failed or returned no point (e.g. the LMIs are strictly feasible: then no
        certificate exists).
    """
    import cvxpy as cp

    hom = [not np.any(F) for F in data.F0]
    Z = [cp.Variable(M.shape, symmetric=True) for M, h in zip(data.F0, hom, strict=True) if h]
    A = np.hstack([Fk.reshape(Fk.shape[0], -1) for Fk, h in zip(data.Fk, hom, strict=True) if h])
    eye = np.concatenate([np.eye(M.shape[0]).ravel() for M, h in zip(data.F0, hom, strict=True)
                          if h])
    # F_k and Z_b are symmetric, so cvxpy's column-major vec equals numpy's row-major ravel
    z = cp.hstack([cp.vec(Zb, order="F") for Zb in Z])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(z)),
                      [Zb >> 0 for Zb in Z] + [A @ z == 0, eye @ z == 1])
    try:
        prob.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise SolverError(f"Farkas dual SDP: {solver} failed ({exc}); the LMIs may be "
                          "strictly feasible") from None
    if prob.status not in ("optimal", "optimal_inaccurate") or Z[0].value is None:
        raise SolverError(f"Farkas dual SDP: status {prob.status} (no certificate)")
    # alternating projections (numpy): onto ⟨F_k, Z⟩ = 0, then onto Z ⪰ 0 per block; the
    # solver's residuals shrink each round, the last point is PSD exactly (factored)
    shapes = [Zb.shape for Zb in Z]
    zv = np.concatenate([np.asarray(Zb.value).ravel() for Zb in Z])
    gram = A @ A.T
    for _ in range(rounds):
        zv = zv - A.T @ np.linalg.solve(gram, A @ zv)
        parts, k = [], 0
        for sh in shapes:
            n = sh[0] * sh[1]
            parts.append(_psd_part(zv[k:k + n].reshape(sh)).ravel())
            k += n
        zv = np.concatenate(parts)
    Ls, k = [], 0
    for F, h in zip(data.F0, hom, strict=True):
        if not h:
            Ls.append(np.zeros((F.shape[0], 0)))
            continue
        n = F.size
        Zb = zv[k:k + n].reshape(F.shape)
        k += n
        w, V = np.linalg.eigh(0.5 * (Zb + Zb.T))
        keep = w > 0
        Ls.append(V[:, keep] * np.sqrt(w[keep]))
    tr = sum(float(np.sum(L * L)) for L in Ls)
    return [L / np.sqrt(tr) for L in Ls]


def _psd_part(Z: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (Z + Z.T))
    M = (V * np.maximum(w, 0.0)) @ V.T
    return 0.5 * (M + M.T)


def _flat(data: LmiData):
    A = np.hstack([Fk.reshape(Fk.shape[0], -1) for Fk in data.Fk])   # (n_vars, Σ n_b²)
    f0 = np.concatenate([F.ravel() for F in data.F0])
    return A, f0


def check_farkas(data: LmiData, L: list[np.ndarray], margin: float = 1.0,
                 bound: float = PROOF_BOUND) -> dict:
    """Re-check, in numpy, a certificate ``Z_b = L_b L_bᵀ`` of the infeasibility of
    ``F(θ) ⪰ margin·I``.

    ``Z ⪰ 0`` holds by construction (a Gram matrix; its eigenvalues are reported). For any θ
    with ``F(θ) ⪰ margin·I`` and ``|θ_k| ≤ B``: ``0 ≤ ⟨F(θ) − mI, Z⟩ = c + Σ_k θ_k r_k ≤
    c + B‖r‖₁`` with ``c = ⟨F_0 − mI, Z⟩`` and ``r_k = ⟨F_k, Z⟩``, both taken at their
    worst over the rounding of their computation (``(n + 2)·eps`` times the sum of absolute
    products). So no such θ exists for ``B < B_proof = −c/‖r‖₁``; ``proof`` is
    ``B_proof ≥ bound`` (default :data:`PROOF_BOUND`). A bad certificate gives
    ``proof = False`` (never an exception).

    Raises
    ------
    DimensionError
        ``L`` not one finite matrix per block of ``data`` with the block's number of rows.
    """
    if len(L) != len(data.F0):
        raise DimensionError(f"L must have {len(data.F0)} blocks, got {len(L)}")
    L = [np.asarray(Lb, dtype=float) for Lb in L]
    for b, (Lb, F) in enumerate(zip(L, data.F0, strict=True)):
        if Lb.ndim != 2 or Lb.shape[0] != F.shape[0] or not np.all(np.isfinite(Lb)):
            raise DimensionError(f"L[{b}] ({data.names[b]}) must be a finite matrix with "
                                 f"{F.shape[0]} rows, got shape {Lb.shape}")
    eps = np.finfo(float).eps
    Z = [Lb @ Lb.T for Lb in L]
    Zabs = [np.abs(Lb) @ np.abs(Lb).T for Lb in L]      # bounds |Z| and its rounding
    kmax = max([Lb.shape[1] for Lb in L] + [1])
    A, f0 = _flat(data)
    z = np.concatenate([Zb.ravel() for Zb in Z])
    za = np.concatenate([Zb.ravel() for Zb in Zabs])
    eye = np.concatenate([np.eye(M.shape[0]).ravel() for M in data.F0])
    rnd = (kmax + z.size + 2) * eps
    r = A @ z
    r_abs = np.abs(r) + rnd * (np.abs(A) @ za)
    c_vec = f0 - margin * eye
    c = float(c_vec @ z) + rnd * float(np.abs(c_vec) @ za)
    l1 = float(r_abs.sum())
    B_proof = (np.inf if l1 == 0 else -c / l1) if c < 0 else 0.0
    eigs = {n: np.linalg.eigvalsh(Zb) for n, Zb in zip(data.names, Z, strict=True)}
    used = {n: int(Lb.shape[1]) for n, Lb in zip(data.names, L, strict=True) if Lb.shape[1]}
    pos = [float(e[-k:].min()) for e, k in ((eigs[n], used[n]) for n in used)]
    return dict(proof=bool(c < 0 and B_proof >= bound), B_proof=float(B_proof),
                bound_required=float(bound), inner_F0_minus_margin_Z_worst=c,
                margin=float(margin), trace_Z=float(eye @ z),
                min_eig_Z=float(min(e.min() for e in eigs.values())),
                smallest_used_eig_Z=min(pos) if pos else 0.0, rank_per_block=used,
                max_abs_residual=float(np.abs(r).max()), residual_l1_worst=l1,
                n_variables=len(data.variables), n_blocks=len(L))


# ---------------------------------------------------------------------------- (3.61) as printed
#: The stored certificate of :func:`printed_certificate` (JSON, regenerated by
#: :func:`write_printed_certificate`).
CERT_FILE = "vehicle_3_61_farkas.json"


def _printed_data() -> LmiData:
    from . import vehicle_yaw as vy

    x_hat = vy.X0 / np.linalg.norm(vy.X0)   # any state: the certificate uses (3.31c) only
    return lmi_data(vy.css_model("printed"), x_hat, 0, vy.Q1, vy.R)


def write_printed_certificate(path=None) -> dict:
    """Solve for the certificate of (3.61) as printed and store it (a maintenance step)."""
    import json
    from pathlib import Path

    data = _printed_data()
    L = farkas_certificate(data)
    chk = check_farkas(data, L)
    path = Path(path) if path is not None else Path(__file__).with_name(CERT_FILE)
    path.write_text(json.dumps(dict(names=data.names, L=[Lb.tolist() for Lb in L],
                                    check=_plain(chk))))
    return chk


def _plain(d: dict) -> dict:
    return {k: (_plain(v) if isinstance(v, dict) else
                (float(v) if isinstance(v, (float, np.floating)) else v)) for k, v in d.items()}


def printed_certificate(path=None) -> dict:
    """Re-check the stored certificate against LMI data rebuilt now from
    :mod:`lpvctrl.mpc.constraints` and the case's model (the ``printed_3_61`` summary entry).

    Raises
    ------
    DimensionError
        The stored file does not match the current LMI data (block names or sizes).
    """
    import json
    from pathlib import Path

    path = Path(path) if path is not None else Path(__file__).with_name(CERT_FILE)
    try:
        stored = json.loads(path.read_text())
        names, L = stored["names"], [np.array(Lb, dtype=float) for Lb in stored["L"]]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DimensionError(f"certificate file {str(path)!r} is unreadable ({exc})") from None
    data = _printed_data()
    if names != data.names:
        raise DimensionError(f"certificate file {str(path)!r}: its blocks are not the LMIs of "
                             "the current model")
    L = [Lb.reshape(F.shape[0], -1) if Lb.size == 0 else Lb for Lb, F in zip(L, data.F0,
                                                                           strict=True)]
    chk = check_farkas(data, L)
    return dict(statement="(3.31c) for all 13 pairs of (3.60) and both vertices of each cell, "
                          "with Q_i >= 0 and Lambda_ij >= 0, for the CSS model with (3.61) as "
                          "printed, has no point with F(theta) >= I (strict feasibility, "
                          "homogeneous) whose variables are all <= B_proof in magnitude; so "
                          "(3.31) is infeasible at every state and in every cell",
                check=chk, file=path.name)


# ---------------------------------------------------------------------------- readings
#: The readings of (3.61) tried by :func:`readings`: name → (description, model overrides).
#: ``diagnostic`` readings are not readings of the text; they locate the infeasibility.
READINGS = {
    "printed/CSS": ("as printed, |Delta_i| <= 1, CSS (ZOH corner models, (3.24)-(3.27))", {}),
    "printed/Euler": ("as printed, Euler corner models", {"method": "euler"}),
    "folded-10%": ("the +-10 % ranges folded in: Delta_i = delta_i/0.1 read as delta_i, i.e. "
                   "0.1 (Cq, Dqu) with |Delta_i| <= 1 (selectable in the case: "
                   "vehicle_yaw.UNC_READINGS)", {"scale": 0.1}),
    "Dqu-negative": ("Dqu = -[0.3, 0, 0]' (sign)", {"Dqu": -np.array([[0.3], [0.0], [0.0]])}),
    "Dqu-on-beta": ("Dqu = [0, 0.3, 0]' (placement)", {"Dqu": np.array([[0.0], [0.3], [0.0]])}),
    "Dqu-on-r": ("Dqu = [0, 0, 0.3]' (placement)", {"Dqu": np.array([[0.0], [0.0], [0.3]])}),
    "full-block": ("Delta one full 3x3 block (||Delta|| <= 1)", {"blocks": (3,)}),
    "v-8-19.5": ("partition of the simulated range v in [8, 19.5] (5 equal cells)",
                 {"breaks": tuple(np.linspace(8.0, 19.5, 6))}),
    "diagnostic:Dqu=0": ("diagnostic: no input channel (Dqu = 0)",
                         {"Dqu": np.zeros((3, 1))}),
    "diagnostic:Cq_beta=0": ("diagnostic: Cq = diag(0, 0, 0.1)",
                             {"Cq": np.diag([0.0, 0.0, 0.1])}),
}


def reading_model(name: str) -> PiecewisePolytopicSystem:
    """The piecewise model of one of :data:`READINGS`.

    Raises
    ------
    ArgumentError
        An unknown reading name.
    """
    from ..discretize import css
    from ..systems import Partition
    from . import vehicle_yaw as vy

    if name not in READINGS:
        raise ArgumentError(f"reading {name!r} is unknown; known: {', '.join(READINGS)}")
    o = READINGS[name][1]
    part = Partition.grid_1d(o.get("breaks", vy.V_BREAKS))
    sc = o.get("scale", 1.0)
    return css(lambda v: vy.continuous_model(v), part, vy.TS, method=o.get("method", "zoh"),
               C=np.array([[1.0, 0.0, 0.0]]), transitions=vy.adjacency(part.n_cells),
               Bp=vy.BP, Cq=sc * o.get("Cq", vy.CQ), Dqu=sc * o.get("Dqu", vy.DQU),
               blocks=o.get("blocks", vy.BLOCKS))


def strict_3_31c(pw: PiecewisePolytopicSystem, Q1, R) -> dict:
    """Is (3.31c) strictly feasible — every pair of ``pw.transitions`` at both vertices, with
    ``Q_i ≻ 0``, ``Λ_ij ≻ 0``? By homogeneity ``F(θ) ⪰ I``; the smallest ``max|θ_k|`` is
    sought (cvxpy on the builders of :mod:`lpvctrl.mpc.constraints`). State independent: if
    infeasible, (3.31) is infeasible at every state."""
    import cvxpy as cp

    from ..lmi.core import sym_block

    nx, nu, K = pw.nx, pw.nu, pw.n_cells
    unc = pw.uncertainty
    L1 = cons.psd_sqrt(Q1, "Q1", definite=False, factor=True)
    Rh = cons.psd_sqrt(R, "R", definite=True)
    Q = [cp.Variable((nx, nx), symmetric=True) for _ in range(K)]
    G = [cp.Variable((nx, nx)) for _ in range(K)]
    S = list(pw.transitions)
    Y = {p: cp.Variable((nu, nx)) for p in S}
    lam = {p: cp.Variable(len(unc.blocks)) for p in S}
    g = cp.Variable()
    mats = [Qi for Qi in Q]
    for (i, j) in S:
        Lam = cons.multiplier_blocks(lam[(i, j)], unc.blocks)
        mats.append(Lam)
        for c in pw.partition.cells[j].corner_ids:
            mats.append(sym_block(cons.piecewise_vertex_blocks(
                pw.A_corner[c], pw.B_corner[c], G[j], Q[i], Q[j], Y[(i, j)], g, L1, Rh,
                unc.Bp, unc.Cq, unc.Dqu, Lam)))
    allv = [cp.vec(v, order="F") for v in Q + G + list(Y.values())] + list(lam.values()) + [
        cp.reshape(g, (1,), order="F")]
    size = cp.norm(cp.hstack(allv), "inf")
    prob = cp.Problem(cp.Minimize(size), [0.5 * (M + M.T) >> np.eye(M.shape[0]) for M in mats])
    try:
        prob.solve(solver="CLARABEL")
        status = prob.status
    except cp.error.SolverError as exc:
        status = f"solver error ({str(exc)[:80]})"
    feas = status in ("optimal", "optimal_inaccurate")
    return dict(strictly_feasible=feas, status=status,
                max_abs_variable=float(prob.value) if feas else None)


def readings(names=None, track: bool = True) -> dict:
    """For each reading: strict feasibility of (3.31c) (:func:`strict_3_31c`, state
    independent); where feasible, the case's on-line problem (3.31) with (3.42),
    ``|δ| ≤ 0.6981``, at ``x0`` and at the error after the first 180° step (cell of ``v(0)``),
    and (``track``) the quick tracking scenario on the plant.
    """
    from ..mpc.piecewise import PiecewiseMPC
    from . import vehicle_yaw as vy

    names = list(READINGS) if names is None else list(names)
    e1 = np.array(vy.X0) - np.array([np.pi, 0.0, 0.0])
    out = {}
    for n in names:
        pw = reading_model(n)
        row = dict(description=READINGS[n][0], strict_3_31c=strict_3_31c(pw, vy.Q1, vy.R))
        if row["strict_3_31c"]["strictly_feasible"]:
            mpc = PiecewiseMPC(pw, vy.Q1, vy.R, vy.DELTA_MAX)
            ell = int(pw.partition.locate([float(vy.velocity(0.0))]))
            for label, x in (("x0", np.array(vy.X0)), ("first step error", e1)):
                try:
                    sol = mpc.solve(x, ell)
                    row[label] = dict(feasible=True, gamma=float(sol.gamma))
                except (InfeasibleError, SolverError) as exc:
                    row[label] = dict(feasible=False, status=vy._trail(exc)[:160])
            if track and row["x0"]["feasible"] and row["first step error"]["feasible"]:
                sim = vy.simulate(PiecewiseMPC(pw, vy.Q1, vy.R, vy.DELTA_MAX), quick=True)
                st = vy.settling_times(sim["t"], sim["x"][:, 0], sim["yref"], sim["steps"])
                row["tracking_quick"] = dict(
                    settled=all(s["settling_time_s"] is not None for s in st),
                    settling_s=[s["settling_time_s"] for s in st],
                    max_abs_delta=float(np.abs(sim["u"]).max()), faults=len(sim["events"]))
        out[n] = row
    return out
