"""Dynamic inverse of the path-frame vehicle (2.11–2.19) and the low-level controller (2.20).

With ``z1 = x1``, ``z2 = ẋ1 = h(x1, x2, t)``, ``z3 = x3`` (2.11) the output dynamics is (2.12c)::

    ż2 = Jx1 z2 + Jx2 A2 z3 + Jx2 f(t) + Jt + Jx2 B2 u

Derived here from (2.8) (the extracted text gives only (2.13)); ``s`` is the frame origin's arc
length, ``c = c(s)``, ``c' = dc/ds``::

    h   = [v cos θ − ṡ (1 − c y1),  v sin θ − c ṡ s1]
    Jx1 = ∂h/∂x1 = [[0, c ṡ], [−c ṡ, 0]]
    Jx2 = ∂h/∂x2 = [[−v sin θ, cos θ], [v cos θ, sin θ]]                          (2.13)
    Jt  = ∂h/∂t  = [−s̈ (1 − c y1) + c' ṡ² y1,  −(c' ṡ² + c s̈) s1]
    f   = [−c ṡ, 0]

``det Jx2 = −v``, ``det B2 = b1/v``: the inverse exists for every ``v > 0``.

Low-level controller (2.20) with the estimator state ``z3c = [βc, rc]`` and the inputs ``v``
(high level, called ``vc`` in code) and ``w`` (external feedback)::

    uc   = B2⁻¹ Jx2⁻¹ (−Jx1 z2 − Jx2 A2 z3c − Jx2 f − Jt + vc)
    ż3c  = A3 z3c + B3 uc − w

which gives the closed loop (2.21): ``ż1 = z2``, ``ż2 = vc + Jx2 A2 e3``, ``ė3 = A3 e3 + w``,
``e3 = z3 − z3c``. The internal dynamics (2.15) ``ż3 = (A3 − B3 B2⁻¹ A2) z3`` has the matrix
(2.16) ``[[0, −1], [A, B/v]]``.

Assumption 2.1: ``ė3 = Ā3 e3``, ``Ā3 = A3`` or ``A3 + K`` with ``K = [[0, k1], [0, k2]]``, is
quadratically stable with a constant ``W``; it is certified over ``v ∈ [v_min, v_max]`` by
:func:`error_certificate`. ``ρ = [1/v, 1/v²]`` lies on a parabola; we embed it in its bounding
**box** (default) or in a tighter **polytope** (the chord and tangent lines of the parabola) —
``A3`` is affine in ρ, so the vertex LMIs are sufficient on the whole embedding.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_matrix, as_real_array, count, real_number
from ..errors import ArgumentError, DimensionError, InfeasibleError
from ..lmi import quadratic_stability
from ..lmi.stability import affine_vertices
from .vehicle import VehicleParameters, check_points, check_scalar, check_speed, finite_result


# --- output map and Jacobians (2.12–2.13) ----------------------------------------------------
def output_map(x1: np.ndarray, x2: np.ndarray, s_dot: float, c: float) -> np.ndarray:
    """``z2 = h(x1, x2, t)`` of (2.8a–b), for (..., 2) arrays ``x1 = [s1, y1]``, ``x2 = [θ, v]``.

    Raises
    ------
    DimensionError
        ``x1``/``x2`` not finite real (..., 2) arrays of broadcasting shapes, ``s_dot``/``c``
        not finite reals, an overflowing result.
    """
    x1, x2 = check_points(x1, "x1", 2), check_points(x2, "x2", 2)
    _broadcast(("x1", x1.shape[:-1]), ("x2", x2.shape[:-1]))
    s_dot, c = check_scalar(s_dot, "s_dot"), check_scalar(c, "c")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _output_map(x1, x2, s_dot, c)
    return finite_result(out, "z2", "x1, x2, s_dot or c")


def _broadcast(*named) -> None:
    try:
        np.broadcast_shapes(*(shape for _, shape in named))
    except ValueError:
        raise DimensionError(" and ".join(f"{n} {s}" for n, s in named)
                             + " do not have matching leading dimensions") from None


def _output_map(x1, x2, s_dot, c) -> np.ndarray:
    # the unchecked kernel of output_map (the inverse and the simulation call it)
    s1, y1 = x1[..., 0], x1[..., 1]
    th, v = x2[..., 0], x2[..., 1]
    return np.stack([v * np.cos(th) - s_dot * (1.0 - c * y1), v * np.sin(th) - c * s_dot * s1],
                    -1)


def jacobian_x1(s_dot: float, c: float) -> np.ndarray:
    """``Jx1 = ∂h/∂x1`` (2.12c)."""
    s_dot, c = check_scalar(s_dot, "s_dot"), check_scalar(c, "c")
    with np.errstate(over="ignore"):
        out = np.array([[0.0, c * s_dot], [-c * s_dot, 0.0]])
    return finite_result(out, "Jx1", "s_dot or c")


def jacobian_x2(x2: np.ndarray) -> np.ndarray:
    """``Jx2 = ∂h/∂x2`` (2.13), shape (..., 2, 2)."""
    x2 = check_points(x2, "x2", 2)
    th, v = x2[..., 0], x2[..., 1]
    s, c = np.sin(th), np.cos(th)
    return np.stack([np.stack([-v * s, c], -1), np.stack([v * c, s], -1)], -2)


def jacobian_x2_inv(x2: np.ndarray) -> np.ndarray:
    """``Jx2⁻¹ = [[−sin θ / v, cos θ / v], [cos θ, sin θ]]`` (closed form, ``det Jx2 = −v``)."""
    th, v = x2[..., 0], x2[..., 1]
    s, c = np.sin(th), np.cos(th)
    return np.stack([np.stack([-s / v, c / v], -1), np.stack([c, s], -1)], -2)


def jacobian_t(x1: np.ndarray, s_dot: float, s_ddot: float, c: float, dc: float) -> np.ndarray:
    """``Jt = ∂h/∂t`` through ``s(t)`` (2.12c), shape (..., 2)."""
    x1 = check_points(x1, "x1", 2)
    s_dot, s_ddot = check_scalar(s_dot, "s_dot"), check_scalar(s_ddot, "s_ddot")
    c, dc = check_scalar(c, "c"), check_scalar(dc, "dc")
    with np.errstate(over="ignore", invalid="ignore"):
        out = _jacobian_t(x1, s_dot, s_ddot, c, dc)
    return finite_result(out, "Jt", "x1, s_dot, s_ddot, c or dc")


def _jacobian_t(x1, s_dot, s_ddot, c, dc) -> np.ndarray:
    s1, y1 = x1[..., 0], x1[..., 1]
    return np.stack([-s_ddot * (1.0 - c * y1) + dc * s_dot**2 * y1,
                     -(dc * s_dot**2 + c * s_ddot) * s1], -1)


def drift_f(s_dot: float, c: float) -> np.ndarray:
    """``f(t) = [−c(s) ṡ, 0]`` of (2.10)."""
    return np.array([-c * s_dot, 0.0])


# --- internal dynamics (2.15–2.19) -----------------------------------------------------------
def internal_dynamics_matrix(params: VehicleParameters, v) -> np.ndarray:
    """``A3 − B3 B2⁻¹ A2 = [[0, −1], [A, B/v]]`` (2.16), shape (..., 2, 2)."""
    _check_params(params)
    v = check_speed(v)
    z = np.zeros_like(v)
    return np.stack([np.stack([z, z - 1.0], -1), np.stack([z + params.A, params.B / v], -1)], -2)


def internal_lyapunov(params: VehicleParameters, z3) -> np.ndarray:
    """``Vzd(β, r) = ½ (A β² + r²)`` (2.18)."""
    _check_params(params)
    z3 = check_points(z3, "z3", 2)
    with np.errstate(over="ignore", invalid="ignore"):
        out = 0.5 * (params.A * z3[..., 0] ** 2 + z3[..., 1] ** 2)
    return finite_result(out, "Vzd", "z3")


def internal_lyapunov_rate(params: VehicleParameters, z3, v) -> np.ndarray:
    """``V̇zd = (B/v) r²`` along (2.15) (2.19)."""
    z3 = np.asarray(z3, dtype=float)
    return params.B / check_speed(v) * z3[..., 1] ** 2


# --- low-level controller (2.20) -------------------------------------------------------------
@dataclass(frozen=True)
class FrameState:
    """Frame quantities at time t: ``ṡ``, ``s̈``, ``c(s)``, ``dc/ds``."""

    s_dot: float
    s_ddot: float
    c: float
    dc: float


def check_frame(fr, name: str = "fr") -> FrameState:
    """A :class:`FrameState` with finite real entries."""
    if not isinstance(fr, FrameState):
        raise ArgumentError(f"{name} must be a FrameState, got {type(fr).__name__}")
    for k in ("s_dot", "s_ddot", "c", "dc"):
        v = getattr(fr, k)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                 np.floating)) \
                or not np.isfinite(v):
            raise DimensionError(f"{name}.{k} must be a finite real number, got {v!r}")
    return fr


def check_rows(value, name: str, ncols: int, n: int | None = None) -> np.ndarray:
    """``value`` as a finite real (N, ncols) array (one row per vehicle; a 1-D array is one
    vehicle)."""
    return as_matrix(value, name, (n, ncols))


def inverse_control(params: VehicleParameters, x: np.ndarray, z3c: np.ndarray, vc: np.ndarray,
                    fr: FrameState) -> np.ndarray:
    """Dynamic-inversion control ``uc = [δ, α]`` of (2.20), vectorized over vehicles.

    Parameters
    ----------
    x : (N, 6) plant states ``[s1, y1, θ, v, β, r]`` (only x1, x2 are used: z1, z2 measured)
    z3c : (N, 2) estimator states; vc : (N, 2) high-level input ``v`` of (2.20).

    Raises
    ------
    DimensionError
        Wrong shapes, non-real or non-finite data, a speed ``v ≤ 0`` (the inverse needs
        ``v > 0``), or data so large that ``uc`` overflows.
    ArgumentError
        ``params`` or ``fr`` of the wrong type.
    """
    if not isinstance(params, VehicleParameters):
        raise ArgumentError(f"params must be VehicleParameters, got {type(params).__name__}")
    x = check_rows(x, "x", 6)
    N = x.shape[0]
    z3c = check_rows(z3c, "z3c", 2, N)
    vc = check_rows(vc, "vc", 2, N)
    fr = check_frame(fr)
    check_speed(x[:, 3], "x[:, 3] (speed v)")
    with np.errstate(over="ignore", invalid="ignore"):
        uc = _inverse_control(params, x, z3c, vc, fr)
    if not np.all(np.isfinite(uc)):
        raise DimensionError("uc is not finite: x, z3c, vc or fr are too large for double "
                             "precision (overflow)")
    return uc


def _inverse_control(params, x, z3c, vc, fr) -> np.ndarray:
    x1, x2 = x[:, 0:2], x[:, 2:4]
    v = x2[:, 1]
    z2 = _output_map(x1, x2, fr.s_dot, fr.c)
    Jx1z2 = np.stack([fr.c * fr.s_dot * z2[:, 1], -fr.c * fr.s_dot * z2[:, 0]], -1)
    Jt = _jacobian_t(x1, fr.s_dot, fr.s_ddot, fr.c, fr.dc)
    rhs = vc - Jx1z2 - Jt
    Ji = jacobian_x2_inv(x2)
    q = np.einsum("nij,nj->ni", Ji, rhs)
    # subtract A2 z3c + f, then B2⁻¹ = diag(v / b1, 1)
    q0 = q[:, 0] - (params.a11 / v * z3c[:, 0] + params.a12 / v**2 * z3c[:, 1]) + fr.c * fr.s_dot
    return np.stack([q0 * v / params.b1, q[:, 1]], -1)


def coupling_matrix(params: VehicleParameters, x2: np.ndarray) -> np.ndarray:
    """``Jx2 A2(ρ)`` (the block of 𝒜2 in (2.26)), shape (N, 2, 2), closed form."""
    th, v = x2[..., 0], x2[..., 1]
    s, c = np.sin(th), np.cos(th)
    a, b = params.a11, params.a12 / v
    return np.stack([np.stack([-s * a, -s * b], -1), np.stack([c * a, c * b], -1)], -2)


# --- Assumption 2.1: common Lyapunov matrix W of the estimation error ------------------------
def rho_embedding(v_min: float, v_max: float, embedding: str = "box",
                  n_tangents: int = 6) -> np.ndarray:
    """Vertices (n, 2) of a polytope containing ``{[1/v, 1/v²] : v_min ≤ v ≤ v_max}``.

    ``"box"``: ``[1/v_max, 1/v_min] × [1/v_max², 1/v_min²]``. ``"polytope"``: the convex hull
    of the arc of the parabola ``ρ2 = ρ1²`` is bounded above by its chord and below by the
    parabola; ``n_tangents`` tangent lines at equally spaced ρ1 replace the parabola.

    Raises
    ------
    ArgumentError
        ``v_min``, ``v_max`` not with ``0 < v_min < v_max`` finite, ``1/v_min²`` beyond the
        float range, an unknown ``embedding``, ``n_tangents`` not an integer in ``[2, 10000]``.
    """
    v_min, v_max = real_number(v_min, "v_min"), real_number(v_max, "v_max")
    if not (np.isfinite(v_min) and np.isfinite(v_max) and 0 < v_min < v_max):
        raise ArgumentError(f"need 0 < v_min < v_max, got v_min={v_min}, v_max={v_max}")
    if not isinstance(embedding, str):
        raise ArgumentError(f"unknown embedding {embedding!r}; expected 'box' or 'polytope'"
                            [:200])
    a, b = 1.0 / v_max, 1.0 / v_min
    if not np.isfinite(b * b):
        # ρ2 = 1/v_min² beyond the float range: a vertex at inf is no polytope
        raise ArgumentError(f"v_min = {v_min:g} is too small: 1/v_min² = ρ2 overflows the "
                            "float range")
    if embedding == "box":
        return np.array([[a, a * a], [a, b * b], [b, a * a], [b, b * b]])
    if embedding == "polytope":
        n_tangents = count(n_tangents, "n_tangents", 0, 10_000)
        if n_tangents < 2:
            raise ArgumentError("n_tangents must be ≥ 2")
        t = np.linspace(a, b, n_tangents)
        inner = np.stack([0.5 * (t[:-1] + t[1:]), t[:-1] * t[1:]], -1)
        return np.vstack([[a, a * a], inner, [b, b * b]])
    raise ArgumentError(f"unknown embedding {embedding!r}; expected 'box' or 'polytope'")


def error_matrix(params: VehicleParameters, v, K=None) -> np.ndarray:
    """``Ā3(ρ) = A3(ρ) (+ K)`` of Assumption 2.1, shape (..., 2, 2)."""
    _check_params(params)
    v = check_speed(v)
    A0, A1, A2_ = params.affine("A3")
    Kmat = np.zeros((2, 2)) if K is None else _yaw_gain(K)
    with np.errstate(over="ignore"):  # v² = inf for v > 1.3e154: ρ2 = 1/v² = 0, correctly
        r1, r2 = (1.0 / v)[..., None, None], (1.0 / v**2)[..., None, None]
    return A0 + Kmat + r1 * A1 + r2 * A2_


def _yaw_gain(K) -> np.ndarray:
    Km = as_real_array(K, "K", "yaw-rate gain")
    if not np.all(np.isfinite(Km)):
        raise DimensionError("K contains NaN or inf")
    if Km.shape == (2,):
        Km = np.array([[0.0, Km[0]], [0.0, Km[1]]])
    if Km.shape != (2, 2) or Km[0, 0] != 0 or Km[1, 0] != 0:
        raise DimensionError("K must be (k1, k2) or a 2×2 matrix [[0, k1], [0, k2]] "
                             "(only the measured yaw-rate error is fed back, Assumption 2.1)")
    return Km


def lambda_star(W: np.ndarray, params: VehicleParameters, v_min: float = 1.0, v_max: float = 25.0,
                K=None, n: int = 2001, vertices: np.ndarray | None = None) -> float:
    """``λ* = ½ min_ρ λmin(−W Ā3(ρ) − Ā3(ρ)ᵀ W)`` (2.28).

    On the parameter curve (``n`` speeds, log-spaced in ``[v_min, v_max]``) or, when
    ``vertices`` of a ρ-embedding are given, exactly over that polytope (the function is concave
    in ρ, so its minimum is at a vertex).

    Raises
    ------
    DimensionError
        ``W`` not a finite 2×2 matrix, ``vertices`` not a finite (k ≥ 1, 2) array.
    ArgumentError
        ``n`` not an integer in ``[1, 10⁶]``, ``v_min``, ``v_max`` not ``0 < v_min ≤ v_max``.
    """
    W = as_matrix(W, "W", (2, 2))
    _check_params(params)
    n = count(n, "n", 1, 10**6)  # also when unused (vertices given): never silently ignored
    if vertices is None:
        v_min, v_max = real_number(v_min, "v_min"), real_number(v_max, "v_max")
        if not (np.isfinite(v_min) and np.isfinite(v_max) and 0 < v_min <= v_max):
            raise ArgumentError(f"need 0 < v_min <= v_max, got v_min={v_min}, v_max={v_max}")
        Ab = error_matrix(params, np.geomspace(v_min, v_max, n), K)
    else:
        vertices = as_matrix(vertices, "vertices", (None, 2))
        if vertices.shape[0] == 0:
            # the minimum over no vertex is no bound (the matrix product below raised a raw
            # numpy ValueError)
            raise DimensionError("vertices must hold at least one vertex of the ρ-embedding, "
                                 "got none")
        A0, A1, A2_ = params.affine("A3")
        Kmat = np.zeros((2, 2)) if K is None else _yaw_gain(K)
        Ab = np.array([A0 + Kmat + r[0] * A1 + r[1] * A2_ for r in vertices])
    with np.errstate(over="ignore", invalid="ignore"):
        M = -(W @ Ab + np.swapaxes(Ab, -1, -2) @ W)
    if not np.all(np.isfinite(M)):
        raise DimensionError("W is too large: W Ā3 + Ā3ᵀ W overflows the float range")
    return 0.5 * float(np.min(np.linalg.eigvalsh(M)[..., 0]))


def _check_params(params) -> VehicleParameters:
    if not isinstance(params, VehicleParameters):
        raise ArgumentError(f"params must be VehicleParameters, got {type(params).__name__}")
    return params


@dataclass
class ErrorCertificate:
    """Verified common Lyapunov matrix ``W`` of ``ė3 = Ā3(ρ) e3`` (Assumption 2.1, (2.45)).

    Attributes
    ----------
    W : (2, 2) array; lambda_max, lambda_min : its extreme eigenvalues
    lambda_star : (2.28) on the speed range (curve); lambda_star_embedding : over the whole
        ρ-embedding (a certified lower bound of ``lambda_star``)
    v_min, v_max, embedding, vertices : the range and its ρ-embedding
    """

    W: np.ndarray
    lambda_max: float
    lambda_min: float
    lambda_star: float
    lambda_star_embedding: float
    v_min: float
    v_max: float
    embedding: str
    vertices: np.ndarray
    K: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    solver: str = ""

    def as_dict(self) -> dict:
        return dict(W=self.W.tolist(), lambda_max=self.lambda_max, lambda_min=self.lambda_min,
                    lambda_star=self.lambda_star, lambda_star_embedding=self.lambda_star_embedding,
                    v_range=[self.v_min, self.v_max], embedding=self.embedding,
                    n_vertices=len(self.vertices), K=self.K.tolist(), solver=self.solver)

    def __repr__(self) -> str:
        return (f"ErrorCertificate(n={np.shape(self.W)[0]}, lambda_max(W)={self.lambda_max:.6g}, "
                f"lambda*={self.lambda_star:.6g}, v=[{self.v_min:g}, {self.v_max:g}], "
                f"embedding={self.embedding!r})")[:200]


def error_certificate(params: VehicleParameters, v_min: float = 1.0, v_max: float = 25.0,
                      embedding: str = "box", K=None, n_tangents: int = 6,
                      normalize: str = "min_cond", scale: float = 1.0) -> ErrorCertificate:
    """Common ``W ≻ 0`` with ``Ā3(ρ)ᵀW + WĀ3(ρ) ≺ 0`` on the ρ-embedding of ``[v_min, v_max]``.

    Solved with :func:`lpvctrl.lmi.quadratic_stability` (``W0 ⪰ I``, minimal ``λmax(W0)``) and
    re-verified: ``λ*`` over the embedding's vertices must be positive. The LMI is homogeneous
    in W, so ``W = scale · W0`` is an equally valid certificate; ``scale`` only changes the
    storage weight of the estimation error (and with it (2.29), λ* and γ of (2.36)).

    Raises
    ------
    InfeasibleError
        No common quadratic Lyapunov function on the embedding.
    """
    _check_params(params)
    scale = real_number(scale, "scale")
    verts = rho_embedding(v_min, v_max, embedding, n_tangents)
    A0, A1, A2_ = params.affine("A3")
    Kmat = np.zeros((2, 2)) if K is None else _yaw_gain(K)
    mats = affine_vertices(A0 + Kmat, [A1, A2_], points=verts)
    if not (np.isfinite(scale) and scale > 0):
        raise ArgumentError(f"scale must be > 0, got {scale}")
    qs = quadratic_stability(mats, continuous=True, normalize=normalize)
    with np.errstate(over="ignore"):
        W = scale * qs.W
    try:
        if not np.all(np.isfinite(W)):
            raise DimensionError("W overflows")
        ls_emb = lambda_star(W, params, vertices=verts, K=Kmat)
        ls_curve = lambda_star(W, params, v_min, v_max, K=Kmat)
    except DimensionError:  # W = scale·W0 or W Ā3 beyond the float range: name the argument
        raise DimensionError(f"scale = {scale:g} is too large: W = scale·W0 (or W Ā3) "
                             "overflows the float range") from None
    if not (ls_emb > 0 and ls_curve > 0):
        raise InfeasibleError(f"W failed its re-check: λ* = {min(ls_emb, ls_curve):.3g} ≤ 0",
                              margin=min(ls_emb, ls_curve))
    ev = np.linalg.eigvalsh(W)
    return ErrorCertificate(W=W, lambda_max=float(ev[-1]), lambda_min=float(ev[0]),
                            lambda_star=ls_curve, lambda_star_embedding=ls_emb, v_min=v_min,
                            v_max=v_max, embedding=embedding, vertices=verts, K=Kmat,
                            solver=qs.report.solver)
