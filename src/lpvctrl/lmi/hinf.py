"""H∞ state-feedback synthesis and ℓ2-gain analysis of polytopic systems.

Discrete bounded-real lemma (thesis Section 1.4 and (4.3)) imposed at every joint vertex
with a common ``Q = P⁻¹`` and ``Y = K Q``::

    [[Q,        0,    (A Q + B2 Y)ᵀ, (C Q + D2 Y)ᵀ],
     [0,        γ² I,  B1ᵀ,           D1ᵀ          ],
     [A Q+B2 Y, B1,    Q,             0            ],
     [C Q+D2 Y, D1,    0,             I            ]]  ⪰ 0

which certifies ``V(x+) − V(x) ≤ γ² wᵀw − zᵀz`` with ``V = xᵀPx`` for every δ in the simplex.

Conditioning: the data are scaled before the SDP (``w = s_w w̃``, ``u = s_u ũ``, ``z̃ = s_z z``);
the solution maps back exactly by the congruence ``Q = s_z² Q̃``, ``K = s_u K̃``,
``γ = γ̃ / (s_w s_z)``, and the certificate is evaluated on the *original* data.

Exact bound: the reported γ is not the solver's. With ``K`` and ``P`` fixed the BRL is affine in
``γ²`` (the ``γ² I`` block), so :func:`brl_bound` computes the smallest ``γ`` that the returned
``(K, P)`` provably satisfies (:func:`lpvctrl.lmi.core.exact_bound`). ``HinfDesign.gamma`` is
that value, ``gamma_solver`` the solver's, and the certified γ is an upper bound of the true
ℓ2 gain: never below ``‖T_zw‖∞`` of an LTI closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._progress import Steps
from .._validation import (
    MAX_SQUARABLE,
    as_hrep,
    as_matrix,
    option,
    real_number,
    solver_list,
)
from ..errors import ArgumentError, DimensionError, InfeasibleError, SolverError
from ..systems import PolytopicSystem, as_polytopic, check_loop_stable
from .core import (
    LMI_MARGIN,
    Bound,
    Certificate,
    SolveReport,
    _sym_block_np,
    certify,
    exact_bound,
    formation_deflated,
    solve_verified,
    solver_path,
    sym_block,
)

#: Relative margin of the ellipsoid constraints ``aᵀQa ≤ b²(1 − m)`` inside the SDP, so that
#: the returned ellipsoid lies strictly inside X (the certificate is strict).
ELLIPSOID_MARGIN = 1e-9


@dataclass
class Scaling:
    """Signal scalings of the SDP: ``w = sw·w̃``, ``u = su·ũ``, ``z̃ = sz·z``."""

    sw: float = 1.0
    su: float = 1.0
    sz: float = 1.0

    def __post_init__(self):
        # the SDP divides by and squares these: real, positive and finite only
        for name in ("sw", "su", "sz"):
            val = real_number(getattr(self, name), f"scaling.{name}")
            if not (np.isfinite(val) and 0 < val <= MAX_SQUARABLE
                    and 1 / val <= MAX_SQUARABLE):
                raise ArgumentError(f"scaling.{name} must be positive and finite (and its "
                                    f"square and inverse square too), got {val}")
            setattr(self, name, val)


def check_system(sys, name: str = "sys") -> PolytopicSystem:
    """The discrete polytopic system of an LMI / MPC entry point (use the return value).

    :func:`lpvctrl.systems.as_polytopic` with ``discrete=True``: a :class:`PolytopicSystem` is
    returned as it is, python-control / scipy.signal state-space models (or a list of them,
    the vertices; every input a control input) are converted, and a continuous-time model is
    refused at once ("sys is continuous-time (dt=None): discretize first").

    Parameters
    ----------
    sys : PolytopicSystem, StateSpace, lti, dlti or list of them
        The system.
    name : str
        The argument's name in the messages.

    Returns
    -------
    PolytopicSystem

    Raises
    ------
    ArgumentError
        Not a system, or continuous-time (see :func:`~lpvctrl.systems.as_polytopic`).
    DimensionError
        Inconsistent or non-finite state-space matrices.

    Examples
    --------
    >>> import control
    >>> check_system(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1.0)).n_vertices
    1
    """
    return as_polytopic(sys, name)


@dataclass
class HinfDesign:
    """A verified H∞ state-feedback design (or ℓ2 analysis when ``K`` is given as data).

    Attributes
    ----------
    K : (nu, nx) array or None
        Gain, ``u = K x`` (None for an autonomous system).
    gamma : float
        Certified ℓ2-gain bound from w to z.
    P : (nx, nx) array
        Lyapunov/storage matrix, ``V(x) = xᵀPx``.
    certificate : Certificate
        Margins of every vertex LMI and of ``P ≻ 0`` in the original coordinates.
    report : SolveReport
        Solver, status and timings of the solve that produced the design.
    scaling : Scaling
        The signal scaling the SDP was solved in.
    gamma_solver : float
        The γ the SDP solver returned (mapped back to the original data); ``gamma`` is the
        exact certified value for ``(K, P)`` and may lie above or below it.

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[[1.1]], [[1.3]]], B1=[[1.0]], B2=[[1.0]],
    ...                       C=[[1.0], [0.0]], D2=[[0.0], [1.0]], dt=1.0)
    >>> d = hinf_state_feedback(sys)
    >>> d.certificate.ok, d.K.shape, d.P.shape
    (True, (1, 1), (1, 1))
    >>> bool(np.allclose(d.Q @ d.P, np.eye(1)))
    True
    """

    K: np.ndarray | None
    gamma: float
    P: np.ndarray
    certificate: Certificate
    report: SolveReport = field(repr=False)
    scaling: Scaling = field(repr=False)
    gamma_solver: float = field(default=np.nan, repr=False)

    @property
    def gamma_gap(self) -> float:
        """``gamma − gamma_solver``: what the exact a-posteriori bound changed."""
        return self.gamma - self.gamma_solver

    @property
    def Q(self) -> np.ndarray:
        """``Q = P⁻¹``, the matrix of the invariant ellipsoid ``{xᵀ Q⁻¹ x ≤ 1}`` of (4.3): the
        symmetrized floating-point inverse, the very ``Q`` whose inverse the certificates prove
        (the BRL in ``Q`` form and the ellipsoid constraints)."""
        Q = np.linalg.inv(self.P)
        return 0.5 * (Q + Q.T)

    def __repr__(self) -> str:
        # one line: sizes, the certified γ, the certificate and the solver that produced it
        # (a design loaded from a file has no solve report)
        gain = "analysis" if self.K is None else f"nu={np.shape(self.K)[0]}"
        cert = self.certificate
        cert = ("no certificate" if cert is None else
                f"certificate {'ok' if cert.ok else 'FAILED'} (worst {cert.worst:.2e})")
        rep = self.report
        how = ("" if rep is None else f", solver={rep.solver}, status={rep.status}")
        return (f"HinfDesign(nx={np.shape(self.P)[0]}, {gain}, gamma={self.gamma:.6g}, "
                f"{cert}{how})")


def _norm_max(mats) -> float:
    if mats is None:
        return 0.0
    return max(float(np.linalg.norm(m, 2)) for m in mats)


def auto_scaling(sys: PolytopicSystem) -> Scaling:
    """Scalars that bring ``B1, B2, [C, D1, D2]`` to the size of ``A`` (powers of 2)."""
    sys = check_system(sys)
    na = max(_norm_max(sys.A), 1e-12)

    def p2(x):
        # clipped to 2^±500: a scale whose square over- or underflows helps no solver
        return (float(2.0 ** np.clip(np.round(np.log2(x)), -500, 500))
                if x > 0 and np.isfinite(x) else 1.0)

    nb1, nb2 = _norm_max(sys.B1), _norm_max(sys.B2)
    sw = p2(na / nb1) if nb1 > 0 else 1.0
    su = p2(na / nb2) if nb2 > 0 else 1.0
    nz = 0.0
    if sys.C is not None:
        for i in range(sys.n_vertices):
            parts = [sys.C[i]]
            if sys.D1 is not None:
                parts.append(sys.D1[i] * sw)
            if sys.D2 is not None:
                parts.append(sys.D2[i] * su)
            nz = max(nz, float(np.linalg.norm(np.hstack(parts), 2)))
    sz = p2(na / nz) if nz > 0 else 1.0
    return Scaling(sw, su, sz)


def _brl_blocks(A, B1, B2, C, D1, D2, Q, Y, g, nw, nz, lib, gz=None):
    """Lower-triangular blocks of the BRL at one vertex (works for cvxpy and numpy).

    ``gz`` (optional) replaces the identity of the z block: ``gz = γ`` with ``g = γ`` gives the
    γ-linear form ``[[Q, 0, ·, ·], [0, γI, ·, ·], [·, B1, Q, 0], [·, D1, 0, γI]]`` with
    ``Q = γ P⁻¹``, a congruence of the γ² form.
    """
    nx = A.shape[0]
    AQ = A @ Q + (B2 @ Y if B2 is not None else 0)
    blocks = [[Q]]
    if nw:
        blocks.append([np.zeros((nw, nx)), g * np.eye(nw)])
    row3 = [AQ] + ([B1] if nw else []) + [Q]
    blocks.append(row3)
    if nz:
        CQ = C @ Q + (D2 @ Y if D2 is not None else 0)
        row4 = [CQ] + ([D1] if nw else []) + [np.zeros((nz, nx)),
                                              np.eye(nz) if gz is None else gz * np.eye(nz)]
        blocks.append(row4)
    return blocks


def _scaled(sys: PolytopicSystem, s: Scaling):
    """Vertex data of the scaled system as lists."""
    n = sys.n_vertices
    get = lambda t, i, f: None if t is None else t[i] * f  # noqa: E731
    return [
        (sys.A[i], get(sys.B1, i, s.sw), get(sys.B2, i, s.su), get(sys.C, i, s.sz),
         get(sys.D1, i, s.sz * s.sw), get(sys.D2, i, s.sz * s.su))
        for i in range(n)
    ]


def _brl_matrices(sys: PolytopicSystem, K, P, g: float) -> dict[str, np.ndarray]:
    """The BRL of every joint vertex at ``γ² = g`` for given ``K, P`` (original data).

    Each BRL is deflated by the round-off of forming it (:func:`~lpvctrl.lmi.core.
    formation_deflated`). Only the blocks ``A Q + B2 Y`` and ``C Q + D2 Y`` are computed (the
    others are copies of ``Q``, the data and ``γ²``), bounded by ``|A||Q| + |B2||K||Q|`` and
    ``|C||Q| + |D2||K||Q|``: ``Y = K Q`` is itself rounded, and the gain certified must be
    ``K``, not ``fl(K Q) Q⁻¹``. Their rows and columns are those of ``Q`` and ``z``, so the
    deflation does not depend on ``γ²`` and the BRL stays affine in it. The storage matrix is
    ``Q⁻¹`` for the ``Q`` computed here, so the inversion's own error is harmless: the BRL
    (4.3) in ``Q`` is a congruence of the one in ``P = Q⁻¹``.
    """
    Q = np.linalg.inv(P)
    Q = 0.5 * (Q + Q.T)
    Y = None if K is None else K @ Q
    aQ = np.abs(Q)
    aY = None if K is None else np.abs(K) @ aQ
    nx, nw, nz = sys.nx, sys.nw, sys.nz
    # accumulated operations per entry: C Q + D2 (K Q) is the longest, plus the terms
    depth = 2 * (nx + sys.nu) + 4
    mats = {"P>0": P}
    for i, v in enumerate(sys.vertices()):
        B2, D2 = (v.B2, v.D2) if K is not None else (None, None)
        blocks = _brl_blocks(v.A, v.B1, B2, v.C, v.D1, D2, Q, Y, g, nw, nz, np)
        aAQ = np.abs(v.A) @ aQ + (np.abs(B2) @ aY if B2 is not None else 0.0)
        zero = lambda r, c: np.zeros((r, c))  # noqa: E731
        formed = [[zero(nx, nx)]] + ([[zero(nw, nx), zero(nw, nw)]] if nw else [])
        formed.append([aAQ] + ([zero(nx, nw)] if nw else []) + [zero(nx, nx)])
        if nz:
            aCQ = np.abs(v.C) @ aQ + (np.abs(D2) @ aY if D2 is not None else 0.0)
            formed.append([aCQ] + ([zero(nz, nw)] if nw else [])
                          + [zero(nz, nx), zero(nz, nz)])
        mats[f"BRL[{i}]"] = formation_deflated(_sym_block_np(blocks), _sym_block_np(formed),
                                               depth)
    return mats


def ellipsoid_certificate(Q, K, X=None, U=None) -> Certificate:
    """``E = {xᵀQ⁻¹x ≤ 1} ⊂ X`` and ``K E ⊂ U``, proven on the original data.

    ``X``, ``U`` are ``(H, h)`` pairs. Per row of X the 1×1 matrix ``1 − aᵀQa / b²`` (the
    ellipsoid's extent along ``a`` as a fraction); per row of U the LMI
    ``[[b², a K Q], [·, Q]] ⪰ 0``. Both must be proven positive definite, each deflated by the
    round-off of forming it (:func:`~lpvctrl.lmi.core.formation_deflated`: ``aᵀQa / b²`` and
    ``a K Q`` bounded on absolute values, ``b²`` rounded once).
    """
    mats = {}
    nx = Q.shape[0]
    depth = 2 * (nx + (0 if K is None else np.shape(K)[0])) + 6
    aQ = np.abs(Q)
    if X is not None:
        H, h = X
        for k in range(H.shape[0]):
            r = (H[k] @ Q @ H[k]) / h[k] ** 2
            ra = (np.abs(H[k]) @ aQ @ np.abs(H[k])) / h[k] ** 2
            mats[f"X[{k}]"] = formation_deflated(np.array([[1.0 - r]]), np.array([[1.0 + ra]]),
                                                 depth)
    if U is not None:
        Hu, hu = U
        aK = np.abs(K)
        for k in range(Hu.shape[0]):
            r = Hu[k:k + 1] @ K @ Q
            ra = np.abs(Hu[k:k + 1]) @ aK @ aQ
            M = _sym_block_np([[np.array([[hu[k] ** 2]])], [r.T, Q]])
            absM = _sym_block_np([[np.array([[hu[k] ** 2]])], [ra.T, np.zeros_like(Q)]])
            mats[f"U[{k}]"] = formation_deflated(M, absM, depth)
    return certify(mats)


def original_certificate(sys: PolytopicSystem, K, P, gamma: float) -> Certificate:
    """Check the BRL at every joint vertex for given ``K, P, γ`` on the original data.

    Every matrix must be *proven* positive definite (:func:`lpvctrl.lmi.core.proven_pd`).

    Raises
    ------
    ArgumentError
        ``sys`` not a PolytopicSystem; ``gamma`` not a positive number whose square is finite.
    DimensionError
        ``K`` or ``P`` of the wrong shape, non-real or non-finite.
    ArgumentError
        A plant without B1 or C; ``P`` not symmetric, or singular.
    """
    sys = check_system(sys)
    if sys.nw == 0 or sys.nz == 0:
        raise ArgumentError("sys needs B1 (w) and C (z) for the bounded-real lemma")
    K = None if K is None else sys.check_gain(K)
    P = as_matrix(P, "P", (sys.nx, sys.nx))
    if not np.allclose(P, P.T, rtol=1e-12, atol=0.0):
        raise ArgumentError("P must be symmetric")
    gamma = _check_gamma(gamma)
    try:
        return _original_certificate(sys, K, P, gamma)
    except np.linalg.LinAlgError:  # P singular: nothing is certified
        raise ArgumentError("P is singular (no storage matrix)") from None


def _certified_gamma(sys: PolytopicSystem, K, P, bound) -> tuple[Certificate, float]:
    """The reported γ of a proven bound on γ² and its certificate, re-proven *at that γ*.

    ``sqrt(bound.value)`` can square to one ulp below the proven γ²; the smallest float γ with
    γ² ≥ value is taken (the BRL only gets easier as γ grows), and the certificate is the one
    at γ itself — what :func:`original_certificate` (and a reload of a saved design) computes.
    """
    gam = float(np.sqrt(bound.value))
    while gam * gam < bound.value:
        gam = float(np.nextafter(gam, np.inf))
    cert = _original_certificate(sys, K, P, gam)
    if not cert.ok:   # cannot happen for a proven bound (γ² ≥ value); never report it
        return bound.certificate, float(np.nextafter(np.sqrt(bound.value) * (1 + 1e-12),
                                                     np.inf))
    return cert, gam


def _original_certificate(sys: PolytopicSystem, K, P, gamma: float) -> Certificate:
    # the unchecked form, for the points of the solver ladder (their failures are margins)
    return certify(_brl_matrices(sys, K, P, float(gamma) ** 2), strict=("P>0",))


def _check_gamma(gamma) -> float:
    gamma = real_number(gamma, "gamma")
    # γ² enters the LMI (and γ·s_w·s_z of the scaled SDP): its square must be a float
    if not (np.isfinite(gamma) and 0 < gamma <= MAX_SQUARABLE):
        raise ArgumentError(f"gamma must be positive and finite (at most {MAX_SQUARABLE:.3g}),"
                            f" got {gamma}")
    return gamma


def _check_bounds_squarable(H: np.ndarray, h: np.ndarray, name: str) -> None:
    # the SDP holds b² of every row (ellipsoid inside X, K·E inside U): it must be finite
    scale = np.max(np.abs(H), axis=1)
    if np.any(np.abs(h) > MAX_SQUARABLE) or np.any(scale > MAX_SQUARABLE):
        raise ArgumentError(f"{name} is too large: the LMIs hold the squares of its bounds, "
                            f"which overflow above {MAX_SQUARABLE:.3g}")


def brl_bound(sys: PolytopicSystem, K, P) -> Bound | None:
    """Smallest γ² that ``(K, P)`` provably satisfies in the BRL at every vertex.

    Returns the :class:`~lpvctrl.lmi.core.Bound` on ``γ²`` (``sqrt(bound.value)`` is the
    certified γ), or None when ``P`` certifies no γ (e.g. the closed loop is not stable with
    this storage matrix).
    """
    P = np.asarray(P, dtype=float)
    if not np.all(np.isfinite(P)):
        return None
    try:
        return exact_bound(lambda g: _brl_matrices(sys, K, P, g), floor=0.0, strict=("P>0",))
    except np.linalg.LinAlgError:
        return None


def _constraint_blocks(cl, s: Scaling, synth: bool, Q, Y, g, Xh, Uh, lib,
                       linear: bool = False):
    """Every LMI of the (scaled) synthesis/analysis SDP as lower-triangular block lists.

    One source for the cvxpy problem and the dense IPM data: ``Q``, ``Y``, ``g`` are cvxpy
    expressions or arrays. The ellipsoid ``{xᵀQ⁻¹x ≤ 1}`` (original ``Q = s_z² Q̃``) inside
    ``X`` reads ``s_z² aᵀQ̃a ≤ b²(1 − m)`` per row; ``K E ⊂ U`` is the LMI
    ``[[b²/(s_z s_u)², a Ỹ], [·, Q̃]] ⪰ 0`` per row of U. With ``linear=True`` the variables
    are those of the γ-linear form (``g = γ̃``, ``Q̃ = γ̃ Q̃'``, ``Ỹ = γ̃ Ỹ'``): the same
    constraints multiplied by ``γ̃``.
    """
    f = g if linear else 1.0
    out = {"Q": [[Q]]}
    for i, (A, B1, B2, C, D1, D2) in enumerate(_scaled(cl, s)):
        out[f"BRL[{i}]"] = _brl_blocks(A, B1, B2 if synth else None, C, D1,
                                       D2 if synth else None, Q, Y, g, cl.nw, cl.nz, lib,
                                       gz=g if linear else None)
    if Xh is not None:
        H, h = Xh
        for k in range(H.shape[0]):
            aQa = H[k] @ Q @ H[k]
            aQa = cp.reshape(aQa, (1, 1), order="C") if lib is cp else np.reshape(aQa, (1, 1))
            out[f"X[{k}]"] = [[f * h[k] ** 2 * (1 - ELLIPSOID_MARGIN) - s.sz ** 2 * aQa]]
    if Uh is not None:
        Hu, hu = Uh
        for k in range(Hu.shape[0]):
            out[f"U[{k}]"] = [[f * np.array([[hu[k] ** 2 / (s.sz * s.su) ** 2]])],
                              [(Hu[k:k + 1] @ Y).T, Q]]
    return out


#: Largest cost of the margin ``LMI_MARGIN·I`` on the IPM's objective, relative to it, for
#: which its ``optimal`` stands and no second solve on the scaled data is run (measured on the
#: thesis cases: 5e-9 … 2e-8; the pressurizer's ℓ2 analysis on the data as given: 6e-3, i.e.
#: γ 2e-3 above the minimum).
IPM_MARGIN_COST = 1e-6


def _ipm_point(cl, s, synth, Xh, Uh, g_fixed, objective, linear=False):
    """The dense IPM (:mod:`lpvctrl.lmi.ipm`) on the same LMIs; ``(Q̃, Ỹ, g̃, result, cost)``.

    ``cost`` is what the margin ``F ⪰ LMI_MARGIN·I`` costs the objective, relative to it: the
    dual objective of the problem without the margin is ``dobj − LMI_MARGIN·Σ_j tr Z_j`` (the
    margin enters ``F_j0`` only). Above :data:`IPM_MARGIN_COST` an ``optimal`` result is
    reported ``optimal_inaccurate`` — optimal for the margined problem, not for the LMIs — and
    the ladder solves again on the scaled data, then goes on to the conic solver.
    """
    from .ipm import pack_blocks, solve_lmi, warm_up

    nx, nu = cl.nx, cl.nu
    iu = np.triu_indices(nx)
    nq, ny = len(iu[0]), (nu * nx if synth else 0)
    n = nq + ny + (1 if g_fixed is None else 0)

    def unpack(z):
        Qv = np.zeros((nx, nx))
        Qv[iu] = z[:nq]
        Qv = Qv + Qv.T - np.diag(np.diag(Qv))
        Yv = z[nq:nq + ny].reshape(nu, nx) if synth else None
        return Qv, Yv, (z[-1] if g_fixed is None else g_fixed)

    def mats(z):
        return [_sym_block_np(b) for b in
                _constraint_blocks(cl, s, synth, *unpack(z), Xh, Uh, np, linear).values()]

    base = mats(np.zeros(n))
    Fp = [np.empty((n,) + F.shape) for F in base]
    for p in range(n):
        e = np.zeros(n)
        e[p] = 1.0
        for j, F in enumerate(mats(e)):
            Fp[j][p] = F - base[j]
    F0 = [F - LMI_MARGIN * np.eye(F.shape[0]) for F in base]
    c = np.zeros(n)
    if objective == "trace":
        c[np.flatnonzero(iu[0] == iu[1])] = -1.0
    else:
        c[-1] = 1.0
    warm_up()
    blocks = pack_blocks(F0, Fp)
    res = solve_lmi(c, blocks, max_iter=100, tol_gap_abs=1e-12, tol_gap_rel=1e-11,
                    tol_feas=1e-11)
    cost = np.inf
    if res.Z is not None and np.isfinite(res.pobj):
        offs = blocks.offsets
        trace = sum(float(np.trace(res.Z[offs[j]:offs[j + 1]].reshape(m, m)))
                    for j, m in enumerate(blocks.sizes))
        # relative to |objective|; a zero objective (γ = 0) counts every cost as too large
        cost = LMI_MARGIN * abs(trace) / max(abs(res.pobj), np.finfo(float).tiny)
    if res.status == "optimal" and not cost <= IPM_MARGIN_COST:
        res.status = "optimal_inaccurate"
    return (*unpack(res.z), res, cost)


#: Largest number of decision variables for which the dense IPM is tried at all.
IPM_MAX_VARIABLES = 400
#: Largest number of decision variables for which the dense IPM is tried before the conic
#: solver (measured: 10 ms for a 4-state synthesis, 2.6 s for the 16-state extended system).
IPM_FIRST_VARIABLES = 60


def balancing(A_list) -> np.ndarray:
    """Diagonal similarity ``x = T x̃`` (powers of 2, so exact) balancing the vertices of A:
    the scaling of :func:`scipy.linalg.matrix_balance` of ``Σ_i |A_i|`` (also the automatic
    state scaling of :class:`lpvctrl.mpc.KothareProblem`)."""
    from scipy.linalg import matrix_balance

    M = sum(np.abs(A) for A in A_list)
    _, (sc, _perm) = matrix_balance(M, permute=False, separate=True)
    return np.asarray(sc, dtype=float)


def _similar(sys: PolytopicSystem, t: np.ndarray) -> PolytopicSystem:
    """The system in the coordinates ``x = diag(t) x̃`` (exact for powers of 2)."""
    ti = 1.0 / t
    f = lambda mats, L, R: None if mats is None else [L * M * R for M in mats]  # noqa: E731
    col = t[None, :]
    return PolytopicSystem(A=f(sys.A, ti[:, None], col), B1=f(sys.B1, ti[:, None], 1.0),
                           B2=f(sys.B2, ti[:, None], 1.0), C=f(sys.C, 1.0, col),
                           D1=None if sys.D1 is None else list(sys.D1),
                           D2=None if sys.D2 is None else list(sys.D2), dt=sys.dt)


def _hinf_core(sys: PolytopicSystem, K_fixed=None, gamma=None, objective=None, X=None, U=None,
               scaling: Scaling | None = None, solvers=None, what="H-infinity synthesis",
               progress=None):
    """The solver ladder of H∞ synthesis and ℓ2 analysis (see :func:`hinf_state_feedback`).

    Rungs: the dense IPM on the LMIs (small problems with a linear objective), the cvxpy
    problem along the solver path, and both again in balanced state coordinates. Every point
    is certified on the original data with the exact γ of :func:`brl_bound`; the best
    certified point is returned. If none is, the error lists every attempt and the data's
    conditioning. ``progress`` (see :mod:`lpvctrl._progress`) prints a line per rung.
    """
    sys = check_system(sys)
    steps = Steps(progress, what)
    if not sys.is_discrete:
        raise ArgumentError("sys: H∞ synthesis here is for discrete-time systems (dt is None)")
    if sys.nw == 0:
        raise ArgumentError("sys has no disturbance input w (B1 is None)")
    if sys.nz == 0:
        raise ArgumentError("sys has no performance output z (C is None)")
    if K_fixed is not None:
        K_fixed = sys.check_gain(K_fixed)
    if gamma is not None:
        gamma = _check_gamma(gamma)
    if objective is not None:
        option(objective, "objective", ("gamma", "logdet", "trace"))
    if scaling is not None and not isinstance(scaling, Scaling):
        raise ArgumentError(f"scaling must be a Scaling or None, got {type(scaling).__name__}")
    solvers = solver_list(solvers, "solvers", allow_empty=True)  # (): the dense IPM alone
    if objective is None and gamma is not None:
        raise ArgumentError("with gamma fixed an objective is needed ('logdet' or 'trace')")
    if objective in ("logdet", "trace") and X is None and U is None:
        # the largest ellipsoid {xᵀPx ≤ 1} is bounded by X and K·E ⊂ U only: without them the
        # "largest" one is whatever the solver stops at (γ fixed) or unbounded (γ free)
        raise ArgumentError(f"objective {objective!r} maximizes the ellipsoid {{xᵀPx ≤ 1}} "
                            "and needs X and/or U to bound it")
    Xh = Uh = None
    if X is not None:
        Xh = as_hrep(X, sys.nx, "X")
        if np.any(Xh[1] <= 0):
            raise ArgumentError("X must contain the origin in its interior (some b <= 0)")
        _check_bounds_squarable(*Xh, "X")
    if U is not None:
        if K_fixed is not None or sys.nu == 0:
            raise ArgumentError("U constrains u = Kx and needs a synthesis problem")
        Uh = as_hrep(U, sys.nu, "U")
        if np.any(Uh[1] <= 0):
            raise ArgumentError("U must contain the origin in its interior (some b <= 0)")
        _check_bounds_squarable(*Uh, "U")
    # balanced coordinates first when the balancing is not trivial (a diagonal similarity by
    # powers of 2: exact), then the data as given
    rungs = [(None, scaling, False), (None, scaling, True)]
    t_bal = balancing(sys.A)
    if np.any(t_bal != 1.0):
        rungs = [(t_bal, None, False), (t_bal, None, True)] + rungs
    attempts: list[tuple[str, str]] = []
    best = None
    solve_time = 0.0
    # phase 1: the dense IPM on every rung (milliseconds each), until one converges; phase 2:
    # the conic solvers, the whole path until a rung is certified — or, when the IPM already
    # gave a certified (inaccurate) point, the first solver on the first rung, to improve it
    full_path = list(solvers) if solvers is not None else solver_path()
    n_vars = sys.nx * (sys.nx + 1) // 2 + (sys.nu * sys.nx if K_fixed is None else 0) + 1
    # small problems: the dense IPM first (milliseconds); large ones (e.g. the extended systems
    # of Chapter 4, 137 variables): the conic solver first, the IPM only when it fails
    phases = (("ipm", "cvxpy", "rest") if n_vars <= IPM_FIRST_VARIABLES
              else ("cvxpy", "ipm", "rest"))
    for n_phase, phase in enumerate(phases):
        if n_phase and best is not None and (phase == "ipm" or phases[0] == "cvxpy"):
            break   # the conic solver (first) certified a point: no IPM needed
        if phase == "rest":
            # the rest of the solver path (SCS: minutes on a hard problem) only when no conic
            # solver proved infeasibility and nothing is certified yet
            said_infeasible = any("infeasible (" in m or m.endswith(": infeasible")
                                  or "CLARABEL: infeasible" in m for _, m in attempts)
            if best is not None or said_infeasible or len(full_path) < 2:
                break
        for rung, (t, sc, linear) in enumerate(rungs):
            if phase == "rest" and rung > 0:
                break
            sys_r = sys if t is None else _similar(sys, t)
            K_r = None if K_fixed is None or t is None else K_fixed * t[None, :]
            X_r = None if Xh is None or t is None else (Xh[0] * t[None, :], Xh[1])
            label = (("" if t is None else "balanced ") + ("γ-linear" if linear else "γ²")
                     + " form, ")
            path = full_path[:1] if phase == "cvxpy" else full_path[1:]
            found, tried, st = _hinf_attempts(
                sys, sys_r, t, K_fixed if t is None else K_r, gamma, objective,
                Xh if t is None else X_r, Uh, sc, path, what, linear,
                "ipm" if phase == "ipm" else "cvxpy")
            solve_time += st
            attempts += [(f"{label}{n}", m) for n, m in tried]
            if steps:
                best_rung = min((c["gamma"] for c in found if c["cert"].ok), default=None)
                steps(f"{phase} rung {rung + 1}/{len(rungs)} ({label.rstrip(', ')}): "
                      + ("; ".join(m for _, m in tried) or "skipped")[:160]
                      + ("" if best_rung is None else f" -> certified γ = {best_rung:.6g}"))
            for cand in found:
                if best is None or _better(cand, best, objective):
                    best = cand
            if phase != "ipm" and (found or best is not None):
                break
            if phase == "ipm" and best is not None:
                from .ipm import USABLE  # loaded by the IPM rung already

                # a converged (USABLE) certified point stops the IPM phase, the conic solver
                # may still improve it; after numerical / diverged / stalled / max_iter the
                # other rungs are tried even when the point is certified (at the edge of a
                # common storage the first rung's γ was 2.6× the others'; docs/lmi.md), and
                # so they are when the margin cost the point's objective more than
                # IPM_MARGIN_COST (w·1e-4, z·82: 2.8e-2, γ 5.7e-3 above the γ-linear rung's)
                if (best["report"].status in USABLE
                        and best.get("margin_cost", 0.0) <= IPM_MARGIN_COST):
                    break
        if best is not None and best["report"].status == "optimal":
            break
    if best is None:
        trail = "; ".join(f"{n}: {m}" for n, m in attempts)
        cond = max(float(np.linalg.cond(A)) for A in sys.A)
        size = max(float(np.abs(A).max()) for A in sys.A)
        hint = (f"; data: cond(A) = {cond:.3g}, max|A| = {size:.3g}"
                f"{' (badly scaled)' if cond > 1e8 or size > 1e8 else ''}")
        exc = InfeasibleError(f"{what} is infeasible or no solution passed its certificate "
                              f"({trail}){hint}", status=attempts[-1][1] if attempts else None,
                              attempts=attempts, solve_time=solve_time)
        raise exc
    rep = best["report"]
    rep.attempts = attempts
    rep.solve_time = solve_time
    steps(f"certified γ = {best['gamma']:.6g} ({rep.solver}, {rep.status}), "
          f"{len(attempts)} attempts, solver time {solve_time:.3g} s")
    return HinfDesign(best["K"], best["gamma"], best["P"], best["cert"], rep, best["scaling"],
                      best["gamma_solver"])


def _better(a: dict, b: dict, objective) -> bool:
    if objective in ("logdet", "trace"):
        Qa, Qb = np.linalg.inv(a["P"]), np.linalg.inv(b["P"])
        if objective == "logdet":
            return np.linalg.slogdet(Qa)[1] > np.linalg.slogdet(Qb)[1]
        return np.trace(Qa) > np.trace(Qb)
    return a["gamma"] < b["gamma"]


def _hinf_attempts(sys, sys_r, t, K_r, gamma, objective, Xh, Uh, scaling, solvers, what,
                   linear=False, phase="ipm"):
    """One rung of the ladder: IPM, then cvxpy, on ``sys_r`` (``x = diag(t) x̃``), in the γ²
    or the γ-linear form (``linear``; not with the log-det objective).

    Returns ``(candidates, attempts, solver_time)``; each candidate is certified on ``sys``.
    """
    cl = sys_r if K_r is None else sys_r.closed_loop(K_r)
    synth = K_r is None and sys_r.nu > 0
    s = scaling or auto_scaling(cl)
    for name in ("sw", "su", "sz"):
        val = getattr(s, name)
        if not (np.isfinite(val) and val > 0):
            raise ArgumentError(f"scaling.{name} must be positive and finite, got {val}")
    if not synth:
        s = Scaling(s.sw, 1.0, s.sz)
    if linear and objective == "logdet":
        return [], [], 0.0   # log det(γ̃ Q̃') is not the objective: no γ-linear rung
    g_fixed = None
    if gamma is not None:
        with np.errstate(over="ignore"):  # reported as a failed rung below, not raised
            g_fixed = float(np.float64(gamma * s.sw * s.sz) ** (1 if linear else 2))
        if not np.isfinite(g_fixed):
            return [], [(f"{phase}", "the scaled γ overflows the float range")], 0.0
    K_orig = None if K_r is None else (K_r if t is None else K_r / t[None, :])
    found, attempts = [], []
    solve_time = 0.0

    def evaluate(Qs, Ys, gs, report, s=s):
        """Map a scaled point back to the original data and certify it (exact γ)."""
        if linear:   # γ-linear variables: Q̃ = γ̃ Q̃', Ỹ = γ̃ Ỹ' (see _constraint_blocks)
            if not gs > 0:
                raise ValueError(f"γ-linear form returned γ = {gs}")
            Qs = Qs / gs
            Ys = None if Ys is None else Ys / gs
            gs = gs ** 2
        Qs = 0.5 * (Qs + Qs.T)
        Qo = s.sz ** 2 * Qs
        Ko = K_orig if not synth else s.su * (Ys @ np.linalg.inv(Qs))
        if t is not None:   # undo x = diag(t) x̃: Q = T Q̃ T, K = K̃ T⁻¹
            Qo = t[:, None] * Qo * t[None, :]
            if synth:
                Ko = Ko / t[None, :]
        gam_solver = float(np.sqrt(max(gs, 0.0)) / (s.sw * s.sz))
        P = np.linalg.inv(Qo)
        P = 0.5 * (P + P.T)
        bound = brl_bound(sys, Ko, P)
        if bound is None:   # no γ is provable at this point: report the failing matrices
            cert, gam = _original_certificate(sys, Ko, P, gam_solver), gam_solver
        else:
            cert, gam = _certified_gamma(sys, Ko, P, bound)
        if gamma is not None:   # the point must meet the γ that was asked for
            r = (gam / gamma) ** 2
            cert.update(certify({"gamma<=requested": formation_deflated(
                np.array([[1.0 - r]]), np.array([[1.0 + r]]), 4)}))
        # on the original X: the rows of X in x̃ are H T, so undo T
        X0 = None if Xh is None else (Xh[0] if t is None else Xh[0] / t[None, :], Xh[1])
        if X0 is not None or Uh is not None:
            # the Q of the BRL's proof (_brl_matrices: the storage is exactly its inverse) and
            # of the design (HinfDesign.Q) and of a reload (io), not the solver's Qo
            Qh = np.linalg.inv(P)
            cert.update(ellipsoid_certificate(0.5 * (Qh + Qh.T), Ko, X0, Uh))
        report.certificate = cert
        return dict(K=Ko, gamma=gam, P=P, cert=cert, report=report, scaling=s,
                    gamma_solver=gam_solver)

    n_vars = cl.nx * (cl.nx + 1) // 2 + (cl.nu * cl.nx if synth else 0) + 1
    if phase == "ipm":
        if objective == "logdet" or n_vars > IPM_MAX_VARIABLES:
            return found, attempts, solve_time
        # the data as given first, then the signal-scaled data of the conic rung when the
        # margin costs the objective more than IPM_MARGIN_COST: LMI_MARGIN·I is absolute and
        # the IPM's equilibration (one factor per block) cannot make it commensurate with the
        # spread inside a block (as given, the pressurizer's ℓ2 analysis came out `optimal`
        # 2e-3 above its minimum; docs/lmi.md)
        for s_ipm in [Scaling()] + ([s] if s != Scaling() else []):
            name = "IPM" if s_ipm == Scaling() else "IPM, scaled data"
            g_ipm = None
            if gamma is not None:
                g_ipm = float(np.float64(gamma * s_ipm.sw * s_ipm.sz) ** (1 if linear else 2))
            try:
                Qs, Ys, gs, res, cost = _ipm_point(cl, s_ipm, synth, Xh, Uh, g_ipm, objective,
                                                   linear)
                solve_time += res.solve_time
                if not np.all(np.isfinite(res.z)):
                    raise np.linalg.LinAlgError("non-finite iterate")
                cand = evaluate(Qs, Ys, float(gs), SolveReport(
                    solver="IPM", status=res.status, solve_time=res.solve_time,
                    iterations=res.iterations), s_ipm)
                attempts.append((name, f"{res.status} in {res.iterations} iterations, "
                                       f"worst margin {cand['cert'].worst:.3e}, "
                                       f"margin cost {cost:.1e} of the objective"))
                cand["margin_cost"] = cost
                if cand["cert"].ok:
                    found.append(cand)
            except (np.linalg.LinAlgError, ValueError) as exc:
                attempts.append((name, f"failed: {exc}"))
                continue
            if cost <= IPM_MARGIN_COST:
                break
        return found, attempts, solve_time
    nx = cl.nx
    Q = cp.Variable((nx, nx), symmetric=True)
    Y = cp.Variable((cl.nu, nx)) if synth else None
    g = cp.Variable(nonneg=True) if gamma is None else None
    blocks = _constraint_blocks(cl, s, synth, Q, Y, g if g is not None else g_fixed, Xh, Uh, cp,
                                linear)
    cons = []
    for name, b in blocks.items():
        if name.startswith("X["):
            cons.append(b[0][0] >= 0)
        else:
            M = sym_block(b)
            cons.append(M >> LMI_MARGIN * np.eye(M.shape[0]))
    if objective == "logdet":
        obj = cp.Maximize(cp.log_det(Q))
    elif objective == "trace":
        obj = cp.Maximize(cp.trace(Q))
    else:
        obj = cp.Minimize(g)
    prob = cp.Problem(obj, cons)
    result = {}

    def check() -> Certificate:
        gs = float(g.value) if g is not None else g_fixed
        result.update(evaluate(Q.value, None if Y is None else Y.value, gs, SolveReport()))
        return result["cert"]

    try:
        rep = solve_verified(prob, check, solvers=solvers, what=what)
    except (InfeasibleError, SolverError) as exc:
        attempts.append(("cvxpy", str(exc)))
        solve_time += exc.solve_time
        return found, attempts, solve_time
    solve_time += rep.solve_time
    attempts += rep.attempts
    result["report"] = rep
    found.append(result)
    return found, attempts, solve_time


def hinf_state_feedback(sys: PolytopicSystem, gamma: float | None = None,
                        objective: str | None = None, X=None, U=None,
                        scaling: Scaling | None = None, solvers=None,
                        progress=False) -> HinfDesign:
    """H∞ state feedback ``u = Kx`` for a discrete polytopic system (common Lyapunov matrix).

    Parameters
    ----------
    sys : PolytopicSystem
        Needs B1 (w), B2 (u) and C (z).
    gamma : float, optional
        If given, the ℓ2 gain is fixed to ``gamma`` and ``objective`` is optimized instead.
    objective : {"gamma", "logdet", "trace"}, optional
        ``"gamma"`` (default when ``gamma`` is None): minimum γ. ``"logdet"``/``"trace"``:
        largest ellipsoid ``{xᵀPx ≤ 1}`` — e.g. for a gain with a large invariant region — which
        needs X and/or U.
    X, U : Polytope, (H, h) or bounds, optional
        Require ``{xᵀPx ≤ 1} ⊂ X`` and ``K{xᵀPx ≤ 1} ⊂ U``.
    scaling : Scaling, optional
        Override the automatic signal scaling.
    solvers : list of str, optional
        Conic solver path (default :func:`~lpvctrl.lmi.core.solver_path`); ``[]`` runs the
        dense IPM alone.
    progress : bool, rich Console or callable, optional
        ``True`` prints one line per rung of the solver ladder (rich, stderr); a rich
        ``Console`` prints there, a callable receives each line. Default off; it never
        changes the result.

    Returns
    -------
    HinfDesign
        Verified design; ``gamma`` is the certified bound on the original data.

    Raises
    ------
    InfeasibleError
        No certified design (the LMIs are infeasible or the solution failed its check). With
        ``X`` or ``U`` given, the message says which of them to loosen: the problem is
        re-solved (dense IPM only) without each in turn and the message names those whose
        removal restores feasibility (:func:`_constraint_diagnosis`); ``.attempts``,
        ``.solve_time`` stay the failed solve's.
    SolverError
        Every solver failed.
    DimensionError
        Bad shapes or NaN/inf in ``X``, ``U``.
    ArgumentError
        Missing B1/B2/C, a continuous-time system, ``X``/``U`` not containing the origin in
        their interior; ``sys`` not a PolytopicSystem; ``gamma`` not a positive finite number
        (booleans and strings refused); an unknown ``objective``; ``"logdet"``/``"trace"``
        without ``X`` and ``U``; ``progress`` not a bool, rich Console or callable; ``scaling``
        not a :class:`Scaling`; ``solvers`` not a list of installed solver names; bounds of
        ``X``/``U`` whose square overflows.

    Examples
    --------
    An unstable plant (vertex poles 1.1 and 1.3), z = [x, u]:

    >>> sys = PolytopicSystem(A=[[[1.1]], [[1.3]]], B1=[[1.0]], B2=[[1.0]],
    ...                       C=[[1.0], [0.0]], D2=[[0.0], [1.0]], dt=1.0)
    >>> d = hinf_state_feedback(sys)
    >>> d.certificate.ok
    True
    >>> float(np.max(np.abs(1.3 + d.K))) < 1   # u = K x stabilizes both vertices
    True
    >>> d.gamma >= d.gamma_solver - 1e-6       # certified on the original data
    True
    """
    sys = check_system(sys)
    if sys.nu == 0:
        raise ArgumentError("sys has no control input u (B2 is None)")
    try:
        return _hinf_core(sys, None, gamma, objective, X, U, scaling, solvers,
                          progress=progress)
    except InfeasibleError as exc:
        if X is None and U is None:
            raise
        raise _diagnosed(exc, _constraint_diagnosis(sys, gamma, X, U, scaling)) from exc


def l2_gain_analysis(sys: PolytopicSystem, K=None, scaling: Scaling | None = None,
                     solvers=None, hint: HinfDesign | None = None,
                     progress=False) -> HinfDesign:
    """Smallest ℓ2-gain bound of the closed loop ``u = Kx`` with a common quadratic storage.

    With ``K=None`` the system is taken as autonomous (its B2, if any, is ignored), e.g. the
    extended system Σ of Remark 4.1. Returns the design record with ``P`` (storage matrix).

    Parameters
    ----------
    sys : PolytopicSystem
        Discrete-time, with B1 (w) and C (z).
    K : (nu, nx) array_like, optional
        The state-feedback gain ``u = K x``; ``None`` analyses the autonomous system.
    scaling : Scaling, optional
        Override the automatic signal scaling.
    solvers : list of str, optional
        Conic solver path, as for :func:`hinf_state_feedback`.
    hint : HinfDesign, optional
        A design whose storage matrix is tried first: when its ``P`` certifies the closed loop
        of ``K`` (the exact bound of :func:`brl_bound`), that record is returned without an
        SDP — so a certified design's own closed loop never fails the analysis.
    progress : bool, rich Console or callable, optional
        One line per rung of the solver ladder (as :func:`hinf_state_feedback`).

    Returns
    -------
    HinfDesign
        The record with ``K`` as given, the certified ``gamma`` and the storage ``P``.

    Raises
    ------
    UnstableLoopError
        ``K`` does not stabilize a vertex of ``A_i + B2_i K`` (raised before any SDP).
    InfeasibleError
        No common quadratic storage certifies a finite gain.
    SolverError
        Every solver failed.
    ArgumentError
        ``sys`` is not a :class:`PolytopicSystem` or ``hint`` is not an :class:`HinfDesign`.
    DimensionError
        ``K`` of the wrong shape or not finite.

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[[1.1]], [[1.3]]], B1=[[1.0]], B2=[[1.0]],
    ...                       C=[[1.0], [0.0]], D2=[[0.0], [1.0]], dt=1.0)
    >>> a = l2_gain_analysis(sys, [[-1.2]])
    >>> round(a.gamma, 3), a.certificate.ok
    (1.736, True)
    """
    sys = check_system(sys)
    steps = Steps(progress, "l2-gain analysis")
    if K is not None and sys.nu:
        check_loop_stable(sys, K, "K", "l2-gain analysis")  # K: an array or a design
    if K is None and sys.nu:
        sys = PolytopicSystem(A=list(sys.A), B1=list(sys.B1) if sys.B1 else None,
                              C=list(sys.C) if sys.C else None,
                              D1=list(sys.D1) if sys.D1 else None, dt=sys.dt)
    if hint is not None:
        if not isinstance(hint, HinfDesign):
            raise ArgumentError(f"hint must be an HinfDesign, got {type(hint).__name__}")
        Kc = None if K is None else sys.check_gain(K)
        P = as_matrix(hint.P, "hint.P")
        if P.shape == (sys.nx, sys.nx) and sys.nw and sys.nz:
            bound = brl_bound(sys, Kc, 0.5 * (P + P.T))
            if bound is not None:
                # the smallest float γ with γ² ≥ the proven value, re-proven at γ itself
                cert, gam = _certified_gamma(sys, Kc, 0.5 * (P + P.T), bound)
                rep = SolveReport(solver="hint", status="optimal", certificate=cert)
                steps(f"the hint's storage matrix certifies γ = {gam:.6g}")
                return HinfDesign(Kc, gam, P, cert, rep, Scaling(), float(hint.gamma))
    return _hinf_core(sys, K, None, None, None, None, scaling, solvers, what="l2-gain analysis",
                      progress=progress)


def l2_gain(sys: PolytopicSystem, K=None, hint: HinfDesign | None = None,
            progress=False) -> float:
    """ℓ2-gain bound of the closed loop ``x+ = (A+B2K)x + B1w``, ``z = (C+D2K)x + D1w``.

    The bound is certified: the exact smallest γ that a common quadratic storage function
    provably satisfies at every vertex (bounded-real lemma, (4.3)).

    Parameters
    ----------
    sys : PolytopicSystem
        Discrete-time, with B1 (w) and C (z).
    K : (nu, nx) array_like, optional
        The gain ``u = K x``; ``None`` analyses the autonomous system.
    hint : HinfDesign, optional
        A design whose storage matrix is tried first (see :func:`l2_gain_analysis`).
    progress : bool, rich Console or callable, optional
        One line per rung of the solver ladder (as :func:`hinf_state_feedback`).

    Returns
    -------
    float
        The certified ℓ2-gain bound γ.

    Raises
    ------
    UnstableLoopError
        ``K`` does not stabilize every vertex.
    InfeasibleError
        No certified bound.
    SolverError
        Every solver failed.
    ArgumentError
        ``sys`` is not a :class:`PolytopicSystem`.

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[[1.1]], [[1.3]]], B1=[[1.0]], B2=[[1.0]],
    ...                       C=[[1.0], [0.0]], D2=[[0.0], [1.0]], dt=1.0)
    >>> round(l2_gain(sys, [[-1.2]]), 3)
    1.736
    """
    sys = check_system(sys)
    return l2_gain_analysis(sys, K, hint=hint, progress=progress).gamma


# -- infeasibility diagnosis of hinf_state_feedback with X/U constraints ---------------------
#: What each constraint of the synthesis is and what to change when its removal restores
#: feasibility.
_HINF_GROUPS = {
    "X": "X (state constraint: the ellipsoid {xᵀPx ≤ 1} inside X)",
    "U": "U (input constraint: K{xᵀPx ≤ 1} inside U)",
}


def _constraint_diagnosis(sys: PolytopicSystem, gamma, X, U, scaling) -> str:
    """Which of ``X``, ``U`` to loosen when :func:`hinf_state_feedback` is infeasible.

    Each given constraint is dropped in turn (then both) and the minimum-γ synthesis re-run
    on the dense IPM alone (``solvers=[]``: milliseconds, no conic solver) under what is left;
    the relaxed problem is feasible when a design is certified (with ``gamma`` fixed: one
    whose certified γ is at most ``gamma``). Feasibility does not depend on the objective, so
    the minimum-γ form serves every objective (the trace or log-det ones may be unbounded
    without constraints). Returns the sentence for the error message.
    """
    given = [(n, v) for n, v in (("X", X), ("U", U)) if v is not None]

    def feasible(drop: set) -> bool:
        kw = {n: (None if n in drop else v) for n, v in (("X", X), ("U", U))}
        try:
            des = _hinf_core(sys, None, None, None, kw["X"], kw["U"], scaling, [])
        except (InfeasibleError, SolverError, ArgumentError, DimensionError, np.linalg.LinAlgError):
            return False
        return gamma is None or des.gamma <= gamma

    single = [n for n, _ in given if feasible({n})]
    if single:
        return "; ".join(f"feasible without {_HINF_GROUPS[n]}: loosen {n}" for n in single)
    if len(given) == 2 and feasible({"X", "U"}):
        return (f"feasible only without both {_HINF_GROUPS['X']} and {_HINF_GROUPS['U']}: "
                "loosen both")
    what = "γ" if gamma is None else f"γ = {gamma:g}"
    return (f"infeasible even without {' and '.join(n for n, _ in given)}: the bounded-real "
            f"LMIs (4.3) with {what} have no certified solution by themselves")


def _diagnosed(exc: InfeasibleError, diagnosis: str) -> InfeasibleError:
    """``exc`` with the diagnosis leading its message, every field kept."""
    return InfeasibleError(f"H-infinity synthesis is infeasible; {diagnosis} ({exc})",
                           status=exc.status, margin=exc.margin, attempts=exc.attempts,
                           solve_time=exc.solve_time)
