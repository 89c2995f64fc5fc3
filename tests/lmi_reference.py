"""Independent references for the LMI core (numpy/scipy/cvxpy only, no lpvctrl solver code).

* :func:`hinf_norm` — the H∞ norm of a stable discrete LTI system by a frequency sweep with
  local refinement (a lower bound of the true norm, accurate to ~1e-9 relative).
* :func:`riccati_gamma` — the optimal static state-feedback H∞ level γ* of a discrete LTI plant,
  by bisection on the game Riccati equation (DARE with indefinite weight).
* :func:`lifted_gain` — the exact ℓ2 gain over a finite horizon of a given vertex sequence of a
  polytopic closed loop (a lower bound of the worst-case ℓ2 gain over all parameter sequences).
* :func:`cvxpy_brl_gamma` — an own bounded-real-lemma formulation in the P variable
  (``[[AᵀPA − P + CᵀC, …]]`` form, γ² linear), solved with Clarabel.
* the random instance generators of the reference suite.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar


def hinf_norm(A, B, C, D, n: int = 2000) -> float:
    """max over the unit circle of σmax(C (zI − A)⁻¹ B + D); inf for an unstable A."""
    if max(abs(np.linalg.eigvals(A))) >= 1:
        return np.inf
    eye = np.eye(A.shape[0])

    def sig(th):
        G = C @ np.linalg.solve(np.exp(1j * th) * eye - A, B) + D
        return np.linalg.svd(G, compute_uv=False)[0]

    th = np.linspace(0, np.pi, n)
    v = np.array([sig(t) for t in th])
    best = float(v.max())
    for k in np.argsort(v)[-6:]:
        r = minimize_scalar(lambda t: -sig(t), bounds=(th[max(k - 1, 0)], th[min(k + 1, n - 1)]),
                            method="bounded", options=dict(xatol=1e-12))
        best = max(best, -float(r.fun))
    return best


def _game_ok(A, B1, B2, C, D1, D2, gamma: float):
    """Is ``gamma`` achievable by static state feedback? Returns the gain K or None.

    The game Riccati equation with ``B = [B1 B2]``, ``R = [D1 D2]ᵀ[D1 D2] − diag(γ²I, 0)`` and
    ``S = Cᵀ[D1 D2]``; the level is achievable by ``u = Kx`` (the minimizer commits first) iff the
    stabilizing solution X ⪰ 0 exists with ``γ²I − D1ᵀD1 − B1ᵀXB1 ≻ 0`` and the Schur complement
    of that block in ``R + BᵀXB`` positive definite on the u-part.
    """
    nw, nu = B1.shape[1], B2.shape[1]
    B = np.hstack([B1, B2])
    Dm = np.hstack([D1, D2])
    J = np.zeros((nw + nu, nw + nu))
    J[:nw, :nw] = gamma**2 * np.eye(nw)
    R = Dm.T @ Dm - J
    S = C.T @ Dm
    try:
        X = sla.solve_discrete_are(A, B, C.T @ C, R, s=S)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(X)) or np.linalg.eigvalsh(0.5 * (X + X.T))[0] < -1e-9:
        return None
    Phi = R + B.T @ X @ B
    L = B.T @ X @ A + S.T          # Φ_·x
    # near γ* the Hamiltonian pencil has eigenvalues close to the unit circle and the solver
    # may return a matrix that does not solve the equation: check the residual
    res = A.T @ X @ A - X + C.T @ C - L.T @ np.linalg.solve(Phi, L)
    if np.abs(res).max() > 1e-9 * max(1.0, float(np.abs(X).max())):
        return None
    Pww, Pwu, Puu = Phi[:nw, :nw], Phi[:nw, nw:], Phi[nw:, nw:]
    if np.linalg.eigvalsh(-Pww)[0] <= 0:
        return None
    Su = Puu - Pwu.T @ np.linalg.solve(Pww, Pwu)
    if np.linalg.eigvalsh(Su)[0] <= 0:
        return None
    Lw, Lu = L[:nw], L[nw:]
    K = -np.linalg.solve(Su, Lu - Pwu.T @ np.linalg.solve(Pww, Lw))
    if max(abs(np.linalg.eigvals(A + B2 @ K))) >= 1:
        return None
    return K


def riccati_gamma(A, B1, B2, C, D1, D2, rel: float = 1e-9) -> tuple[float, np.ndarray]:
    """Optimal static state-feedback H∞ level γ* and a gain achieving (just above) it."""
    lo, hi = 0.0, 1.0
    while _game_ok(A, B1, B2, C, D1, D2, hi) is None:
        lo, hi = hi, 2 * hi
        if hi > 1e12:
            raise RuntimeError("no achievable level found")
    # the level of the direct feedthrough is a hard lower limit
    while hi - lo > rel * hi:
        mid = 0.5 * (lo + hi)
        if _game_ok(A, B1, B2, C, D1, D2, mid) is None:
            lo = mid
        else:
            hi = mid
    return hi, _game_ok(A, B1, B2, C, D1, D2, hi)


def lifted_gain(Acl, B1, Ccl, D1, seq) -> float:
    """Exact ℓ2 gain from w to z over a finite horizon for the vertex sequence ``seq``.

    ``Acl[i], B1[i], Ccl[i], D1[i]`` are the closed-loop vertex matrices; the lifted operator
    (zero initial state) is block lower triangular and its largest singular value is a lower
    bound of every ℓ2-gain bound that holds for all parameter sequences.
    """
    N = len(seq)
    nz, nw = D1[0].shape
    nx = Acl[0].shape[0]
    T = np.zeros((N * nz, N * nw))
    for j in range(N):                      # response to an impulse of w at time j
        x = np.zeros((nx, nw))
        for k in range(j, N):
            i = seq[k]
            if k == j:
                T[k * nz:(k + 1) * nz, j * nw:(j + 1) * nw] = D1[i]
                x = B1[i].copy()
            else:
                T[k * nz:(k + 1) * nz, j * nw:(j + 1) * nw] = Ccl[i] @ x
                x = Acl[i] @ x
    return float(np.linalg.svd(T, compute_uv=False)[0])


def cvxpy_brl_gamma(As, B1s, Cs, D1s) -> float:
    """Minimum γ of an own P-form BRL for given closed-loop vertices (Clarabel)."""
    import cvxpy as cp

    nx, nw = B1s[0].shape
    P = cp.Variable((nx, nx), symmetric=True)
    g = cp.Variable()
    cons = [P >> 1e-9 * np.eye(nx)]
    for A, B1, C, D1 in zip(As, B1s, Cs, D1s, strict=True):
        nz = C.shape[0]
        # [[P, 0, AᵀP, Cᵀ], [0, g I, B1ᵀP, D1ᵀ], [PA, PB1, P, 0], [C, D1, 0, I]] ⪰ 0
        M = cp.bmat([
            [P, np.zeros((nx, nw)), A.T @ P, C.T],
            [np.zeros((nw, nx)), g * np.eye(nw), B1.T @ P, D1.T],
            [P @ A, P @ B1, P, np.zeros((nx, nz))],
            [C, D1, np.zeros((nz, nx)), np.eye(nz)],
        ])
        cons.append(0.5 * (M + M.T) >> 0)
    prob = cp.Problem(cp.Minimize(g), cons)
    prob.solve(solver="CLARABEL")
    return float(np.sqrt(max(g.value, 0.0)))


# -- random instance families (the same as the defect reports') ------------------------------
def lti_instance(seed: int):
    rng = np.random.default_rng(1000 + seed)
    nx, nu, nw, nz1 = (int(rng.integers(2, 5)), int(rng.integers(1, 3)),
                       int(rng.integers(1, 3)), int(rng.integers(1, 3)))
    A = rng.standard_normal((nx, nx))
    A = A / max(abs(np.linalg.eigvals(A))) * (
        rng.uniform(1.05, 1.5) if seed % 2 else rng.uniform(0.3, 0.95))
    B2, B1 = rng.standard_normal((nx, nu)), rng.standard_normal((nx, nw))
    C = np.vstack([rng.standard_normal((nz1, nx)), np.zeros((nu, nx))])
    D2 = np.vstack([rng.standard_normal((nz1, nu)) * 0.3, np.eye(nu) * rng.uniform(0.3, 2)])
    D1 = np.vstack([rng.standard_normal((nz1, nw)) * (0.3 if seed % 3 else 0.0),
                    np.zeros((nu, nw))])
    return A, B1, B2, C, D1, D2


def polytopic_instance(seed: int) -> dict:
    rng = np.random.default_rng(2000 + seed)
    nv, nx, nu, nw, nz = (int(rng.integers(2, 5)), int(rng.integers(2, 4)),
                          int(rng.integers(1, 3)), int(rng.integers(1, 3)),
                          int(rng.integers(1, 3)))
    A0 = rng.standard_normal((nx, nx))
    A0 /= max(abs(np.linalg.eigvals(A0))) / rng.uniform(0.8, 1.3)
    As = [A0 + 0.25 * rng.standard_normal((nx, nx)) for _ in range(nv)]
    B20 = rng.standard_normal((nx, nu))
    B2s = [B20 + 0.2 * rng.standard_normal((nx, nu)) for _ in range(nv)]
    B1s = [rng.standard_normal((nx, nw)) for _ in range(nv)]
    C1 = rng.standard_normal((nz, nx))
    Cs = [np.vstack([C1 + 0.2 * rng.standard_normal((nz, nx)), np.zeros((nu, nx))])
          for _ in range(nv)]
    D2s = [np.vstack([0.3 * rng.standard_normal((nz, nu)), np.eye(nu)]) for _ in range(nv)]
    D1s = [np.vstack([0.2 * rng.standard_normal((nz, nw)), np.zeros((nu, nw))])
           for _ in range(nv)]
    return dict(A=As, B2=B2s, B1=B1s, C=Cs, D1=D1s, D2=D2s)


def kothare_instance(seed: int):
    rng = np.random.default_rng(3000 + seed)
    nx, nu = int(rng.integers(2, 6)), int(rng.integers(1, 3))
    A = rng.standard_normal((nx, nx))
    A /= max(abs(np.linalg.eigvals(A))) / rng.uniform(0.5, 1.4)
    B = rng.standard_normal((nx, nu))
    L = rng.standard_normal((nx, nx))
    Q1 = L @ L.T / nx + 0.1 * np.eye(nx)
    Lr = rng.standard_normal((nu, nu))
    R = Lr @ Lr.T / nu + 0.2 * np.eye(nu)
    x = rng.standard_normal(nx)
    return A, B, Q1, R, x
