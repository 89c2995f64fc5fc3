"""Small polytope helpers used by the interpolation package.

A compact implementation of what the interpolation controller needs from polytopes: Algorithm 1
(thesis 4.3) on an autonomous polytopic system with per-vertex disturbance tightening, its
a-posteriori LP check, and the exact 2-D projection ``S = Πx Ŝ`` (support-function refinement
until every edge of the inner polygon is a facet of the projection). The general polytope
toolbox is :mod:`lpvctrl.sets`; :func:`invariant_set` uses it when it is available and falls
back to the local Algorithm 1 otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from ..errors import InfeasibleError, NotConvergedError

#: Tolerance of "row redundant" and of the projection refinement.
GEOM_TOL = 1e-9


def _normalize(H, h):
    n = np.linalg.norm(H, axis=1)
    keep = n > 1e-14
    return H[keep] / n[keep, None], h[keep] / n[keep]


def lp_max(c, H, h):
    """``max cᵀx s.t. Hx ≤ h`` → (value, argmax); raises InfeasibleError/unbounded as error."""
    r = linprog(-np.asarray(c, float), A_ub=H, b_ub=h, bounds=(None, None), method="highs")
    if r.status == 2:
        raise InfeasibleError("LP infeasible: empty polytope", status="infeasible")
    if r.status == 3:
        raise InfeasibleError("LP unbounded: the set is unbounded", status="unbounded")
    if r.status != 0:
        raise InfeasibleError(f"LP failed: {r.message}", status=str(r.status))
    return -float(r.fun), r.x


def box_support(Hw, hw, d):
    """``max_{w ∈ W} dᵀw`` for ``W = {Hw w ≤ hw}``."""
    return lp_max(d, Hw, hw)[0]


def reduce_rows(H, h, tol: float = GEOM_TOL):
    """Remove redundant rows (one LP per row, "reduce()" of Algorithm 1 step 5)."""
    H, h = _normalize(np.asarray(H, float), np.asarray(h, float))
    # drop exact duplicates first (keep the tightest)
    keep = np.ones(len(h), bool)
    order = np.argsort(h)
    seen: list[np.ndarray] = []
    for k in order:
        if any(np.allclose(H[k], s, atol=1e-12) for s in seen):
            keep[k] = False
        else:
            seen.append(H[k])
    H, h = H[keep], h[keep]
    k = 0
    while k < len(h):
        others = np.delete(np.arange(len(h)), k)
        r = linprog(-H[k], A_ub=np.vstack([H[others], H[k]]),
                    b_ub=np.concatenate([h[others], [h[k] + 1.0]]), bounds=(None, None),
                    method="highs")
        if r.status == 0 and -r.fun <= h[k] + tol:
            H, h = H[others], h[others]
        else:
            k += 1
    return H, h


@dataclass
class InvariantSetResult:
    """Algorithm 1 result: ``set_A x ≤ set_b``, iterations, convergence and ε."""

    A: np.ndarray
    b: np.ndarray
    iterations: int
    converged: bool
    eps: float
    cmax_history: list = field(default_factory=list)
    verified_violation: float = float("nan")


def algorithm1(Acl, B1, H0, h0, Hw, hw, eps: float = 1e-9, max_iter: int = 500,
               reduce_every: int = 1) -> InvariantSetResult:
    """Algorithm 1 for ``x+ = Acl_i x + B1_i w`` (joint vertices), ``w ∈ W``, from ``S0``.

    Only rows added in the previous pass are re-checked (their predecessors' pre-image rows
    are already in the set, so they hold in every smaller set).
    """
    H, h = _normalize(np.asarray(H0, float), np.asarray(h0, float))
    wstar = []
    new = np.arange(len(h))
    hist = []
    for t in range(1, max_iter + 1):
        cmax = 0.0
        M, mm = [], []
        for j in new:
            a, b = H[j], h[j]
            for Ai, Bi in zip(Acl, B1, strict=True):
                g = a @ Ai
                ws = box_support(Hw, hw, Bi.T @ a) if Bi is not None else 0.0
                c = lp_max(g, H, h)[0] + ws - b
                cmax = max(cmax, c)
                if c > eps:
                    M.append(g)
                    mm.append(b - ws)
        hist.append(cmax)
        if cmax < eps or not M:
            res = InvariantSetResult(H, h, t, True, eps, hist)
            res.verified_violation = verify(H, h, Acl, B1, Hw, hw)
            return res
        Mn, mn = _normalize(np.array(M), np.array(mm))
        n_old = len(h)
        H, h = np.vstack([H, Mn]), np.concatenate([h, mn])
        if t % reduce_every == 0:
            Hr, hr = reduce_rows(H, h)
            # rows that survived and were new in this pass are re-checked next pass
            is_new = np.array([not np.any(np.all(np.isclose(H[:n_old], r, atol=1e-12), axis=1)
                                          & np.isclose(h[:n_old], hr[k], atol=1e-12))
                               for k, r in enumerate(Hr)], dtype=bool)
            H, h = Hr, hr
            new = np.flatnonzero(is_new)
        else:
            new = np.arange(n_old, len(h))
        wstar.append(len(h))
        if len(h) == 0:
            raise InfeasibleError("Algorithm 1: the set became empty", status="empty")
    raise NotConvergedError(f"Algorithm 1 did not converge in {max_iter} passes",
                            result=InvariantSetResult(H, h, max_iter, False, eps, hist))


def verify(H, h, Acl, B1, Hw, hw) -> float:
    """Largest violation of ``Acl_i S ⊕ B1_i W ⊆ S`` over rows and vertices (one LP each)."""
    worst = -np.inf
    for a, b in zip(H, h, strict=True):
        for Ai, Bi in zip(Acl, B1, strict=True):
            ws = box_support(Hw, hw, Bi.T @ a) if Bi is not None else 0.0
            worst = max(worst, lp_max(a @ Ai, H, h)[0] + ws - b)
    return float(worst)


def project_2d(H, h, P, tol: float = 1e-9, max_points: int = 2000) -> np.ndarray:
    """Vertices (counter-clockwise) of the 2-D projection ``{P x | Hx ≤ h}``, ``P`` is 2×n.

    Exact refinement: start with 8 directions; for every edge of the current inner polygon
    the support in its outer normal is computed; the edge is final when the support equals the
    edge's offset (within ``tol``), else the new support point is inserted.
    """
    P = np.asarray(P, float)
    pts = []
    for th in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        d = np.array([np.cos(th), np.sin(th)])
        pts.append(P @ lp_max(P.T @ d, H, h)[1])
    pts = _hull(np.array(pts))
    done: set = set()
    while len(pts) < max_points:
        added = False
        new = [pts[0]]
        n = len(pts)
        for k in range(n):
            p, q = pts[k], pts[(k + 1) % n]
            key = (tuple(np.round(p, 12)), tuple(np.round(q, 12)))
            e = q - p
            if key not in done and np.linalg.norm(e) > 1e-12:
                nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)
                val, arg = lp_max(P.T @ nrm, H, h)
                r = P @ arg
                if val > nrm @ p + tol * max(1.0, abs(val)):
                    new.append(r)
                    added = True
                else:
                    done.add(key)
            if k + 1 < n:
                new.append(q)
        pts = _hull(np.array(new))
        if not added:
            break
    return pts


def _hull(pts):
    """Convex hull (monotone chain), counter-clockwise, collinear points dropped."""
    pts = np.unique(np.round(pts, 13), axis=0)
    if len(pts) <= 2:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-14:
            lower.pop()
        lower.append(p)
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-14:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_area(V) -> float:
    """Shoelace area of a polygon given by its vertices in order."""
    V = np.asarray(V, float)
    if len(V) < 3:
        return 0.0
    x, y = V[:, 0], V[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))
