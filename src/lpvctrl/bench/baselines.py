"""Naive reference implementations: the baselines the benchmarks measure against.

Each is written for clarity, not speed, and independently of the library code it is compared
with; the tests use the same functions as oracles (one copy, here).

* :func:`naive_max_d_invariant_set` — Algorithm 1 with one ``scipy.optimize.linprog`` per LP
  and every row re-checked every pass (baseline of ``max_d_invariant_set_16d``), on the
  extended system of :func:`reference_extended_system`;
* :func:`cvxpy_qp_step` — the interpolation QP (4.21) written in cvxpy and rebuilt at every
  step (baseline of ``interpolation_steps_*``).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import block_diag
from scipy.optimize import linprog

from ..sets import Polytope
from ..sets.polytope import _dedupe, _normalize
from ..systems import PolytopicSystem


def reference_extended_system(sys: PolytopicSystem, gains, X, U, lam: float):
    """Extended autonomous system Σ and its constraint polytope X̂ (4.7), (4.17).

    State ``x̂ = [x̂_1; …; x̂_m]``, vertex matrices ``blkdiag(A_i + B2_i K_j)``, disturbance
    ``B1_i / m`` into every block, constraints ``Σ x̂_j ∈ X``, ``Σ K_j x̂_j ∈ U``,
    ``x̂_j ∈ λX``, ``K_j x̂_j ∈ λU``. Built independently of
    :mod:`lpvctrl.interpolation.extended` (the rows in this order): the invariant-set
    benchmarks and the tests of Algorithm 1 use it. Returns ``(Σ, X̂, Π_x)``.
    """
    gains = [np.atleast_2d(np.asarray(K, dtype=float)) for K in gains]
    m = len(gains)
    nx = sys.nx
    A = [block_diag(*[Ai + B2i @ K for K in gains]) for Ai, B2i in zip(sys.A, sys.B2, strict=True)]
    B1 = [np.vstack([B1i / m] * m) for B1i in sys.B1]
    ext = PolytopicSystem(A=A, B1=B1, dt=sys.dt)
    Xp = Polytope.coerce(X, nx, "X")
    Up = Polytope.coerce(U, sys.nu, "U")
    Pi_x = np.hstack([np.eye(nx)] * m)
    Pi_u = np.hstack(gains)
    rows = [Xp.A @ Pi_x, Up.A @ Pi_u]
    rhs = [Xp.b, Up.b]
    for j, K in enumerate(gains):
        E = np.zeros((nx, m * nx))
        E[:, j * nx:(j + 1) * nx] = np.eye(nx)
        rows += [Xp.A @ E, Up.A @ K @ E]
        rhs += [lam * Xp.b, lam * Up.b]
    return ext, Polytope(np.vstack(rows), np.concatenate(rhs)), Pi_x


def _lp_max(c, A, b):
    r = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * len(c), method="highs")
    if r.status != 0:
        raise RuntimeError(f"linprog: {r.message}")
    return -r.fun


def _naive_reduce(H, h):
    keep = np.ones(H.shape[0], dtype=bool)
    n = 0
    for j in range(H.shape[0]):
        others = keep.copy()
        others[j] = False
        v = _lp_max(H[j], np.vstack([H[others], H[j]]), np.append(h[others], h[j] + 1.0))
        n += 1
        if v <= h[j] + 1e-9:
            keep[j] = False
    return H[keep], h[keep], n


def naive_max_d_invariant_set(Acl, B1, w_bound, H, h, eps=1e-9, max_iter=500):
    """Naive prototype: scipy ``linprog`` per LP, every row re-checked each pass.

    Each pass checks every row of ``S_{t−1}`` at every vertex (one ``linprog`` each), appends
    the violated pre-image rows and removes redundant rows (one ``linprog`` per row).
    ``w_bound`` is the symmetric box bound of w. Returns ``(A, b, passes, n_check_lps,
    n_lps)``.
    """
    H, h = _normalize(np.asarray(H, float), np.asarray(h, float))
    H, h = _dedupe(H, h)
    H, h, n_lps = _naive_reduce(H, h)
    n_check = 0
    t = 0
    while t < max_iter:
        t += 1
        cmax = -np.inf
        newA, newb = [], []
        for j in range(H.shape[0]):
            for Ai, Bi in zip(Acl, B1, strict=True):
                g = H[j] @ Ai
                s = float(np.abs(H[j] @ Bi) @ w_bound)
                c = _lp_max(g, H, h) + s - h[j]
                n_check += 1
                cmax = max(cmax, c)
                if c > eps:
                    newA.append(g)
                    newb.append(h[j] - s)
        if cmax <= eps:
            break
        A2, b2 = _normalize(np.array(newA), np.array(newb))
        H, h = _dedupe(np.vstack([H, A2]), np.concatenate([h, b2]))
        H, h, nr = _naive_reduce(H, h)
        n_lps += nr
    return H, h, t, n_check, n_lps + n_check




def cvxpy_qp_step(level, x) -> np.ndarray:
    """Baseline: QP (4.21) built from scratch in cvxpy and solved (default QP solver).

    ``level`` is one level of an :class:`~lpvctrl.interpolation.InterpolationDesign`
    (its ``P``, ``S_hat`` and extended system ``ext``); returns the split ``x̂``.
    """
    import cvxpy as cp

    n = level.ext.Pi_x.shape[1]
    xh = cp.Variable(n)
    P = 0.5 * (level.P + level.P.T)
    prob = cp.Problem(cp.Minimize(cp.quad_form(xh, cp.psd_wrap(P))),
                      [np.asarray(level.S_hat.A) @ xh <= np.asarray(level.S_hat.b),
                       level.ext.Pi_x @ xh == x])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # the baseline's own accuracy notes
        prob.solve()
    return xh.value
