"""Maximal disturbance-invariant (d-invariant) set of a polytopic closed loop, Algorithm 1 (4.3).

Closed loop (4.1) under ``u = K x``: ``x+ = (A(δ) + B2(δ) K) x + B1(δ) w`` with δ in the unit
simplex and ``w ∈ W``; constraints ``x ∈ X`` and ``K x ∈ U``, stacked as ``A_S x ≤ b_S``.
``S_0 = {A_S x ≤ b_S}``, ``S_t = {x ∈ S_{t−1} | (A(δ)+B2(δ)K)x + B1(δ)w ∈ S_{t−1} ∀ w, δ}``
(Lemma 4.1: ``S_t → S``, the maximal d-invariant set).

Algorithm 1, for every row ``aᵀx ≤ b`` of ``S_{t−1}`` and every joint vertex ``i`` (4.4)::

    c_i = max_{x ∈ S_{t−1}} aᵀ(A_i + B2_i K) x  +  max_{w ∈ W} aᵀ B1_i w  −  b

and the row ``aᵀ(A_i + B2_i K) x ≤ b − max_{w∈W} aᵀB1_i w`` is added when ``c_i > ε``; stop when
``c_max ≤ ε``. Each vertex has its own disturbance tightening ``σ_W(B1_iᵀ a)``; for a box
``W`` it is the closed form ``Σ_k max(d_k ub_k, d_k lb_k)``, otherwise one LP over W.

Implementation decisions (the printed algorithm leaves them open or is wrong):

- ``c_max`` is reset at the start of every pass (step 2); otherwise the loop never ends.
- Only rows added in the previous pass are re-checked: a row checked against ``S_{t−1}`` either
  had ``c ≤ ε`` (still true on every smaller set) or its pre-image rows were added, which make
  ``c ≤ 0`` on every later set. The result is the same set as the naive algorithm's.
- The rows added in a pass are de-duplicated and checked for redundancy against the set
  (one LP each); a full :meth:`Polytope.reduce` runs every ``reduce_every`` passes and at the end.
- LPs whose outcome is already proven are skipped (``certify``): by a known point of the
  set (violation) or by weak duality through a known optimal vertex (satisfaction).
- Rows with ``0 < c ≤ ε`` are not added: the result is **ε-invariant**, an outer approximation
  of the maximal d-invariant set. :func:`verify_d_invariant` is run on the result before it is
  returned; its value (``≤ ε``) is stored in ``.violation``.
- ``W = None`` (or a system without ``B1``) means ``w = 0``: the maximal invariant set.
- The rows of ``S_0`` and every added pre-image row are normalized by their own norm (scale
  invariant; see :mod:`lpvctrl.sets.polytope`). A pre-image row that is a zero row
  (``g ≈ 0`` relative to its offset) is only added when its offset is negative (S_0 is
  bounded), and then empties the set: :class:`~lpvctrl.errors.InfeasibleError`.
- An iteration whose set loses its interior (Chebyshev radius below ``shrink_tol`` times the
  radius of ``S_0``) or empties stops with :class:`~lpvctrl.errors.InfeasibleError`: the closed
  loop is then not contractive enough for the constraints and disturbance (e.g. unstable).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._progress import reporter
from ..errors import (
    ArgumentError,
    DimensionError,
    InfeasibleError,
    NotConvergedError,
    NotInSetError,
    SolverError,
)
from ..systems import PolytopicSystem, as_polytopic, check_loop_stable
from .lp import LinearProgram
from .polytope import (
    REDUNDANCY_TOL,
    Polytope,
    _check_int,
    _check_tol,
    _dedupe,
    _normalize,
    _real_scalar,
    reduce_rows,
)

#: Default termination tolerance ε of Algorithm 1.
EPS = 1e-9
#: Known points are pulled this fraction towards the Chebyshev center (strictly inside).
CERT_SHRINK = 1e-7
#: Relative Chebyshev radius below which the set is declared to have shrunk to a point.
SHRINK_TOL = 1e-8


@dataclass
class InvariantSetResult:
    """Outcome of :func:`max_d_invariant_set`.

    Attributes
    ----------
    set : Polytope
        The (ε-)invariant set, minimal representation.
    iterations : int
        Index ``t`` of the final set ``S_t``: the number of passes that changed the set (the
        thesis's "terminates after t steps"). ``passes`` counts the final check as well.
    converged : bool
        ``c_max ≤ ε`` was reached.
    eps : float
        The tolerance ε; the set is ε-invariant.
    violation : float
        Largest violation reported by :func:`verify_d_invariant` (≤ ε).
    facet_counts : list of int
        Number of (non-redundant) rows of ``S_t`` after every pass (index 0 = ``S_0``).
    cmax_history : list of float
        ``c_max`` of every pass (exact with ``certify=False``; otherwise a bound, see
        ``certify``).
    n_lps : int
        LPs solved by the algorithm (checks + redundancy removal; verification excluded).
    n_verify_lps : int
        LPs of the final verification.
    wall_time : float
        Seconds for the algorithm (excluding verification).
    verify_time : float
        Seconds of the final verification.
    set_history : list of Polytope
        ``S_0, S_1, …`` (only with ``history=True``; thesis Fig. 4.1).
    """

    set: Polytope
    iterations: int
    converged: bool
    eps: float
    passes: int = 0
    violation: float = np.nan
    facet_counts: list[int] = field(default_factory=list)
    cmax_history: list[float] = field(default_factory=list)
    n_lps: int = 0
    n_verify_lps: int = 0
    wall_time: float = 0.0
    verify_time: float = 0.0
    set_history: list[Polytope] = field(default_factory=list)

    def __repr__(self) -> str:
        return (f"InvariantSetResult(dim={self.set.dim}, facets={self.set.n_constraints}, "
                f"converged={self.converged}, iterations={self.iterations}, "
                f"violation={self.violation:.3g}, eps={self.eps:g}, LPs={self.n_lps}, "
                f"wall_time={self.wall_time:.3g} s)")


class _Disturbance:
    """``σ_W(d) = max_{w ∈ W} dᵀw`` for the rows of ``D`` (closed form for boxes)."""

    def __init__(self, W: Polytope | None):
        self.W = W
        self.lb = self.ub = None
        self.n_lps = 0
        if W is None:
            return
        A = W.A
        n = W.dim
        box = A.shape[0] == 2 * n and np.all(np.sum(np.abs(A) > 1e-15, axis=1) == 1)
        if box:
            lb = np.full(n, -np.inf)
            ub = np.full(n, np.inf)
            for a, bj in zip(A, W.b, strict=True):
                # the entry that makes the row axis-aligned (others are below 1e-15)
                k = int(np.argmax(np.abs(a)))
                if a[k] > 0:
                    ub[k] = min(ub[k], bj / a[k])
                else:
                    lb[k] = max(lb[k], bj / a[k])
            if np.all(np.isfinite(lb)) and np.all(np.isfinite(ub)):
                self.lb, self.ub = lb, ub
        if self.lb is None:
            self._lp = LinearProgram(W.A, W.b)

    def __call__(self, D: np.ndarray) -> np.ndarray:
        if self.W is None or D.shape[0] == 0:
            return np.zeros(D.shape[0])
        if self.lb is not None:
            return np.sum(np.maximum(D * self.ub, D * self.lb), axis=1)
        out = np.empty(D.shape[0])
        for k, d in enumerate(D):
            out[k] = self._lp.value(d)
            self.n_lps += 1
        return out


class _VertexBases:
    """Optimal vertices met so far, as weak-duality certificates for later costs.

    A vertex ``v`` with exactly ``n`` active rows ``H_J v = h_J`` (rows that stay valid
    inequalities of every later set) gives, for any cost ``g = H_Jᵀ y`` with ``y ≥ 0``,
    ``max_{x∈S} gᵀx ≤ yᵀh_J`` — exact when ``v`` is still in ``S``. Used by ``certify`` to skip
    the LP of a row that is certainly satisfied.
    """

    def __init__(self, n: int, capacity: int = 4000):
        self.n = n
        self.capacity = capacity
        self.size = 0
        self._Minv = np.empty((64, n, n))
        self._hJ = np.empty((64, n))

    def add(self, x: np.ndarray, H: np.ndarray, h: np.ndarray) -> None:
        if self.size >= self.capacity:
            return
        slack = h - H @ x
        J = np.flatnonzero(slack <= 1e-9 * (1.0 + np.abs(h)))
        if len(J) != self.n:
            return  # degenerate (or not a vertex): skip
        M = H[J].T
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            return
        # condition estimate in the 1-norm: skip ill-conditioned bases
        if np.abs(M).sum(axis=0).max() * np.abs(Minv).sum(axis=0).max() > 1e8:
            return
        if self.size == self._Minv.shape[0]:
            self._Minv = np.concatenate([self._Minv, np.empty_like(self._Minv)])
            self._hJ = np.concatenate([self._hJ, np.empty_like(self._hJ)])
        self._Minv[self.size] = Minv
        self._hJ[self.size] = h[J]
        self.size += 1

    def upper(self, g: np.ndarray) -> float:
        """Smallest weak-duality bound on ``max gᵀx`` (``inf`` if no known basis applies)."""
        if self.size == 0:
            return np.inf
        Y = self._Minv[:self.size] @ g
        ok = np.all(Y >= 0.0, axis=1)
        if not ok.any():
            return np.inf
        return float(np.min(np.einsum("vi,vi->v", Y[ok], self._hJ[:self.size][ok])))


def _closed_loop(sys: PolytopicSystem, K) -> tuple[list, list, np.ndarray | None]:
    # sys is the result of as_polytopic (discrete, joint vertices); K an array or a design
    if K is None:
        Acl = [np.asarray(a, dtype=float) for a in sys.A]
        Kc = None
    else:
        Kc = sys.check_gain(K)
        with np.errstate(over="ignore", invalid="ignore"):  # reported below, naming K
            Acl = [a + b2 @ Kc for a, b2 in zip(sys.A, sys.B2, strict=True)]
        if not all(np.all(np.isfinite(a)) for a in Acl):
            raise DimensionError("K is too large: the closed loop A + B2 K overflows the "
                                 "float range")
    B1 = [None] * sys.n_vertices if sys.B1 is None else [np.asarray(b) for b in sys.B1]
    return Acl, B1, Kc


def _prepare_sets(sys, K, X, U, W):
    nx = sys.nx
    if X is None:
        raise ArgumentError("X (state constraint set) is required: Algorithm 1 needs a bounded S0")
    Xp = Polytope.coerce(X, nx, "X")
    if Xp.is_empty():
        raise InfeasibleError("the state constraint set X is empty", status="infeasible")
    if not Xp.is_bounded():
        raise ArgumentError("X is unbounded: Algorithm 1 needs a bounded state constraint set")
    if not Xp.contains(np.zeros(nx)):
        d = Xp.violation(np.zeros(nx))
        raise NotInSetError(f"X does not contain the origin (largest violation {d:.3g})",
                            distance=d)
    Up = None
    if U is not None:
        if K is None:
            raise ArgumentError("U given but K is None: input constraints need a gain u = K x")
        Up = Polytope.coerce(U, sys.nu, "U")
        if not Up.contains(np.zeros(sys.nu)):
            d = Up.violation(np.zeros(sys.nu))
            raise NotInSetError(f"U does not contain the origin (largest violation {d:.3g})",
                                distance=d)
    Wp = None
    if W is not None and sys.nw > 0:
        Wp = Polytope.coerce(W, sys.nw, "W")
        if Wp.is_empty():
            raise InfeasibleError("the disturbance set W is empty", status="infeasible")
        if not Wp.contains(np.zeros(sys.nw)):
            d = Wp.violation(np.zeros(sys.nw))
            raise NotInSetError(f"W does not contain the origin (largest violation {d:.3g})",
                                distance=d)
        if not Wp.is_bounded():
            raise ArgumentError("W is unbounded: the disturbance set must be a polytope")
    elif W is not None and sys.nw == 0:
        raise ArgumentError("W given but the system has no disturbance input (B1 is None)")
    return Xp, Up, Wp


def _check_options(eps, max_iter, reduce_every, shrink_tol, progress, **flags):
    """Validate the options of :func:`max_d_invariant_set` (before any LP is solved)."""
    eps = _check_tol(eps, "eps", positive=True)
    max_iter = _check_int(max_iter, "max_iter", 1)
    reduce_every = _check_int(reduce_every, "reduce_every", 1)
    shrink_tol = _real_scalar(shrink_tol, "shrink_tol")
    if not 0 <= shrink_tol < 1:
        raise ArgumentError(f"shrink_tol must be in [0, 1) (a fraction of the Chebyshev radius "
                            f"of S0), got {shrink_tol!r}")
    if not (progress is None or isinstance(progress, bool) or callable(progress)
            or hasattr(progress, "print")):   # a rich Console (lpvctrl._progress)
        raise ArgumentError(f"progress must be None, a bool or a callable (or a rich "
                            f"Console), got {type(progress).__name__}")
    for name, value in flags.items():
        if not isinstance(value, bool | np.bool_):
            raise ArgumentError(f"{name} must be a bool, got {value!r}")
    return eps, max_iter, reduce_every, shrink_tol


def max_d_invariant_set(sys: PolytopicSystem, K=None, X=None, U=None, W=None, eps: float = EPS,
                        max_iter: int = 500, progress: Callable | bool | None = None,
                        reduce_every: int = 10, shrink_tol: float = SHRINK_TOL,
                        certify: bool = True, verify: bool = True,
                        history: bool = False) -> InvariantSetResult:
    """Maximal d-invariant set of ``x+ = (A(δ)+B2(δ)K)x + B1(δ)w`` in X ∩ {Kx ∈ U}, Algorithm 1.

    Parameters
    ----------
    sys : PolytopicSystem
        Discrete-time polytopic system (joint vertices), or python-control / scipy.signal
        state-space models (see :func:`lpvctrl.systems.as_polytopic`).
    K : (nu, nx) array or HinfDesign, optional
        State feedback ``u = K x``; ``None`` for the autonomous case ``x+ = A(δ)x + B1(δ)w``.
    X : Polytope, (H, h) or bounds
        State constraints (must be bounded and contain the origin).
    U : Polytope, (H, h) or bounds, optional
        Input constraints on ``K x`` (must contain the origin).
    W : Polytope, (H, h) or bounds, optional
        Disturbance set (bounded, contains the origin); ``None`` means ``w = 0``.
    eps : float
        Termination tolerance ε (the result is ε-invariant).
    max_iter : int
        Maximum number of passes.
    progress : callable, bool or rich Console, optional
        ``progress(t, n_rows, cmax)`` after every pass; ``True`` prints a line per pass (rich,
        stderr), a rich ``Console`` prints it there.
    reduce_every : int
        Full redundancy removal every this many passes (rows added in a pass are always
        checked for redundancy).
    shrink_tol : float
        Relative Chebyshev radius under which the set counts as shrunk to a point.
    certify : bool
        Skip LPs whose outcome is already proven: a row shown violated by a known point of
        ``S_{t−1}`` (an earlier LP maximizer, pulled strictly inside), or shown satisfied by
        weak duality through a known optimal vertex (``g = H_Jᵀy``, ``y ≥ 0`` ⇒
        ``max gᵀx ≤ yᵀh_J``). Every add/keep decision is the one the LP would make; only
        ``c_max`` becomes a bound (a lower bound > ε in passes that add rows, an upper bound
        ≤ ε in the final pass). ``certify=False`` solves every LP.
    verify : bool
        Run :func:`verify_d_invariant` before returning (default; disable only for timing).
    history : bool
        Keep every iterate ``S_t`` in ``result.set_history`` (for plots like Fig. 4.1).

    Returns
    -------
    InvariantSetResult
        The set ``S`` (``result.set``), the passes, the final ``c_max`` and the verified
        violation (at most ε).

    Raises
    ------
    ArgumentError
        ``eps`` not finite and positive, ``max_iter``/``reduce_every`` not a positive int
        (bool refused), ``shrink_tol`` outside ``[0, 1)``, ``progress``/flags of the wrong
        type, ``sys`` not a :class:`PolytopicSystem`; a continuous-time system; X missing or
        unbounded, W unbounded or given for a system without B1, U given without K.
    DimensionError
        Bad shapes or non-finite data; a K so large that the closed loop overflows.
    NotInSetError
        X, U or W does not contain the origin (a ValueError; ``.distance`` = violation).
    InfeasibleError
        Empty X or W, empty X ∩ {Kx ∈ U}, or the iteration shrinks the set to ``{0}`` / the
        empty set.
    NotConvergedError
        ``max_iter`` passes without ``c_max ≤ ε``; ``.result`` carries the last set and the
        ``c_max`` history.
    SolverError
        The computed set fails its own d-invariance verification (``verify``): the LPs lost
        accuracy, typically on badly scaled state coordinates (the message says so when X's
        extents span more than 1e6); nothing is returned.

    Examples
    --------
    A stable autonomous loop in the box ``|x_i| ≤ 1`` with ``|w| ≤ 1``:

    >>> sys = PolytopicSystem(A=[[[0.9, 0.2], [0.0, 0.8]], [[0.9, 0.3], [0.0, 0.7]]],
    ...                       B1=[[0.01], [0.01]], dt=1.0)
    >>> r = max_d_invariant_set(sys, X=[1.0, 1.0], W=[1.0])
    >>> r.converged, r.set.dim, r.violation <= r.eps
    (True, 2, True)
    >>> r.set.contains([0.0, 0.0]), r.set.issubset(Polytope.from_bounds([1.0, 1.0]))
    (True, True)
    """
    t_start = time.perf_counter()
    lps_start = LinearProgram.total_solves
    eps, max_iter, reduce_every, shrink_tol = _check_options(
        eps, max_iter, reduce_every, shrink_tol, progress,
        certify=certify, verify=verify, history=history)
    sys = as_polytopic(sys, "sys")
    Acl, B1, Kc = _closed_loop(sys, K)
    if Kc is not None:
        check_loop_stable(sys, Kc, "K", "max_d_invariant_set")
    Xp, Up, Wp = _prepare_sets(sys, Kc, X, U, W)
    nx = sys.nx
    rows_A = [Xp.A]
    rows_b = [Xp.b]
    if Up is not None:
        rows_A.append(Up.A @ Kc)
        rows_b.append(Up.b)
    A0, b0 = _normalize(np.vstack(rows_A), np.concatenate(rows_b))
    A0, b0 = _dedupe(A0, b0)
    S0 = Polytope(A0, b0, _normalized=True)
    if S0.is_empty():
        raise InfeasibleError("X ∩ {x | Kx ∈ U} is empty", status="infeasible")
    center, r0 = S0.chebyshev_ball()
    S0 = S0.reduce()
    H, h = S0.A.copy(), S0.b.copy()
    sigma = _Disturbance(Wp)
    L = len(Acl)
    lp = LinearProgram(H, h)
    active = np.ones(H.shape[0], dtype=bool)  # rows still in the model (False = removed)
    new = np.arange(H.shape[0])               # rows to check in the next pass
    facet_counts = [H.shape[0]]
    set_history = [S0] if history else []
    cmax_history: list[float] = []
    pool = np.empty((0, nx))  # points known to lie in the current set (for ``certify``)
    bases = _VertexBases(nx)
    converged = False
    t = 0
    printer = None
    if callable(progress) and not hasattr(progress, "print"):
        printer = progress   # progress(t, n_rows, cmax)
    elif progress is True or hasattr(progress, "print"):
        # True (rich on stderr) or a rich Console: the shared line printer of lpvctrl._progress
        say = reporter(progress)
        printer = lambda t, m, c: say(  # noqa: E731
            f"Algorithm 1: pass {t}, {m} rows, cmax = {c:.3e}")
    while t < max_iter:
        t += 1
        cmax = -np.inf                      # reset every pass (step 2)
        cand_A, cand_b = [], []
        Hn = H[new]
        hn = h[new]
        G = np.stack([Hn @ Acl[i] for i in range(L)], axis=1)   # rows aᵀ(A_i + B2_i K)
        s = np.stack([sigma(Hn @ B1[i]) if B1[i] is not None else np.zeros(len(new))
                      for i in range(L)], axis=1)                # σ_W(B1_iᵀ a)
        thr = hn[:, None] - s + eps       # row violated  <=>  max_S gᵀx > thr
        # known points of S_{t−1}: LP maximizers of earlier passes that are still inside
        # (pulled towards the Chebyshev center by CERT_SHRINK so that they are strictly inside)
        if pool.shape[0]:
            pool = pool[np.all(pool @ H[active].T <= h[active], axis=1)]
        for k in range(len(new)):
            for i in range(L):
                g = G[k, i]
                if certify and pool.shape[0]:
                    lower = float(np.max(pool @ g))
                    if lower > thr[k, i]:
                        # violated, certified by a point of S_{t−1}: no LP needed
                        cmax = max(cmax, lower - thr[k, i] + eps)
                        cand_A.append(g)
                        cand_b.append(hn[k] - s[k, i])
                        continue
                if certify:
                    ub = bases.upper(g)
                    if ub + 1e-12 * (1.0 + abs(ub)) <= thr[k, i]:
                        # satisfied, certified by a known optimal vertex (weak duality)
                        cmax = max(cmax, ub - thr[k, i] + eps)
                        continue
                r = lp.maximize(g)
                if r.status == "infeasible":
                    raise InfeasibleError("the d-invariant set iteration produced an empty set",
                                          status="infeasible")
                if r.status != "optimal":
                    raise InfeasibleError(f"LP of Algorithm 1 is {r.status}", status=r.status)
                c = r.value - thr[k, i] + eps
                cmax = max(cmax, c)
                if c > eps:
                    cand_A.append(g)
                    cand_b.append(hn[k] - s[k, i])
                if certify:
                    bases.add(r.x, H, h)
                    p = r.x + CERT_SHRINK * (center - r.x)
                    if np.all(H[active] @ p <= h[active]):
                        pool = np.vstack([pool, p])
        cmax_history.append(float(cmax))
        if not cand_A:
            converged = True
            facet_counts.append(int(active.sum()))
            if printer:
                printer(t, int(active.sum()), float(cmax))
            break
        CA, Cb = _normalize(np.array(cand_A), np.array(cand_b))
        CA, Cb = _dedupe(CA, Cb)
        m_old = H.shape[0]
        H = np.vstack([H, CA])
        h = np.concatenate([h, Cb])
        lp.add_rows(CA, Cb)
        active = np.concatenate([active, np.ones(CA.shape[0], dtype=bool)])
        # emptiness / shrinkage test on the new set (one LP)
        Sa = Polytope(H[active], h[active], _normalized=True)
        center, rt = Sa.chebyshev_ball()
        if not np.isfinite(rt) or rt < 0:
            raise InfeasibleError(
                f"the maximal d-invariant set is empty (pass {t}): the disturbance is too large "
                "for the constraints under this closed loop", status="empty")
        if rt <= shrink_tol * r0:
            raise InfeasibleError(
                f"the d-invariant set iteration shrinks to {{0}} (Chebyshev radius {rt:.3g} "
                f"after {t} passes): the closed loop is not contractive enough (unstable?) "
                "for these constraints", status="shrinks")
        # redundancy: new rows every pass, all rows every `reduce_every` passes
        cand = np.arange(m_old, H.shape[0]) if t % reduce_every else np.flatnonzero(active)
        cand = [j for j in cand if active[j]]
        # rows already inactive are relaxed (INF) in the LP; reduce_rows relaxes the redundant
        # candidates the same way
        active &= reduce_rows(H, h, tol=REDUNDANCY_TOL, candidates=cand, lp=lp)
        new = np.array([j for j in range(m_old, H.shape[0]) if active[j]], dtype=int)
        facet_counts.append(int(active.sum()))
        if history:
            set_history.append(Polytope(H[active], h[active], _normalized=True))
        if printer:
            printer(t, int(active.sum()), float(cmax))
        if len(new) == 0:
            # every added row was redundant: the set did not change, so the next pass adds nothing
            converged = True
            break
    keep = reduce_rows(H[active], h[active])
    S = Polytope(H[active][keep], h[active][keep], minimal=True, _normalized=True)
    facet_counts[-1] = S.n_constraints
    wall = time.perf_counter() - t_start
    res = InvariantSetResult(set=S, iterations=t - 1 if converged else t, passes=t,
                             converged=converged, eps=eps,
                             facet_counts=facet_counts, cmax_history=cmax_history,
                             n_lps=LinearProgram.total_solves - lps_start, wall_time=wall,
                             set_history=set_history)
    if not converged:
        raise NotConvergedError(
            f"Algorithm 1 did not converge in {max_iter} passes (last cmax = "
            f"{cmax_history[-1]:.3e} > eps = {eps:g})", result=res)
    if verify:
        t1 = time.perf_counter()
        viol, nv = _verify(S, Acl, B1, Wp, Xp, Up, Kc)
        res.violation = viol
        res.n_verify_lps = nv
        res.verify_time = time.perf_counter() - t1
        if viol > eps:
            # a numerical failure of the LPs, not an empty set: say where it usually comes from
            ext = Xp.b / np.maximum(np.abs(Xp.A).max(axis=1), np.finfo(float).tiny)
            spread = float(ext.max() / ext.min()) if np.all(ext > 0) else np.inf
            hint = (f"; X's extents span {ext.min():.1e} … {ext.max():.1e}: the state "
                    "coordinates are badly scaled, rescale them (e.g. to bounds of 1)"
                    if spread > 1e6 else "")
            raise SolverError(
                f"computed set fails its d-invariance check: violation {viol:.3e} > eps "
                f"{eps:g} (the LPs of Algorithm 1 lost accuracy){hint}", status="verify",
                attempts=[("Algorithm 1", f"verify: violation {viol:.3e}")])
    return res


def _verify(S: Polytope, Acl, B1, Wp, Xp, Up, Kc) -> tuple[float, int]:
    """Exact largest violation; LPs skipped only where weak duality proves ``≤`` the maximum.

    Every check value is either computed by an LP or bounded above, through an optimal vertex
    of an earlier LP of this verification (:class:`_VertexBases`), by a number not above the
    running maximum of the computed values. The returned maximum is therefore exact.
    """
    lp = LinearProgram(S.A, S.b)
    sigma = _Disturbance(Wp)
    bases = _VertexBases(S.dim)
    worst = -np.inf
    n = 0

    def check(c, offset):
        nonlocal n, worst
        if np.isfinite(worst) and bases.upper(c) - offset <= worst:
            return
        r = lp.maximize(c)
        n += 1
        if r.status == "infeasible":
            raise InfeasibleError("verify_d_invariant: the set S is empty", status="infeasible")
        if r.status == "unbounded":
            worst = np.inf
            return
        if not np.isfinite(r.value - offset):  # finite data, an overflowing support value
            raise DimensionError("K or the system data are too large: a support value of the "
                                 "closed-loop image of S overflows the float range")
        bases.add(r.x, S.A, S.b)
        worst = max(worst, r.value - offset)

    for i in range(len(Acl)):
        with np.errstate(over="ignore", invalid="ignore"):  # reported below, naming K
            G = S.A @ Acl[i]
        if not np.all(np.isfinite(G)):
            raise DimensionError("K or the system data are too large: the rows of S times "
                                 "A + B2 K overflow the float range")
        s = sigma(S.A @ B1[i]) if B1[i] is not None and Wp is not None else np.zeros(len(S.b))
        for k in range(S.n_constraints):
            check(G[k], S.b[k] - s[k])
    if Xp is not None:
        for a, bj in zip(Xp.A, Xp.b, strict=True):
            check(a, bj)
    if Up is not None:
        for a, bj in zip(Up.A @ Kc, Up.b, strict=True):
            check(a, bj)
    return float(worst), n + sigma.n_lps


def verify_d_invariant(S: Polytope, sys: PolytopicSystem, K=None, W=None, X=None,
                       U=None) -> float:
    """Largest violation of d-invariance of ``S`` (exact: one LP per row and vertex).

    Returns ``max`` over the rows ``aᵀx ≤ b`` of S and the joint vertices i of
    ``max_{x∈S} aᵀ(A_i + B2_i K)x + max_{w∈W} aᵀB1_i w − b``, and, when given, of
    ``max_{x∈S} hᵀx − h₀`` over the rows of X and of ``max_{x∈S} gᵀKx − g₀`` over the rows of U.
    A value ≤ 0 means ``(A_i + B2_i K) S ⊕ B1_i W ⊆ S`` for every vertex (hence for every δ, by
    convexity) and ``S ⊆ X``, ``K S ⊆ U``; a result of Algorithm 1 gives at most its ε.

    Parameters
    ----------
    S : Polytope or InvariantSetResult
        The candidate set.
    sys : PolytopicSystem
        Discrete-time polytopic system.
    K : (nu, nx) array_like, optional
        State feedback ``u = K x``; ``None`` for the autonomous loop.
    W : Polytope, (H, h) or bounds, optional
        Disturbance set; ``None`` means ``w = 0``.
    X : Polytope, (H, h) or bounds, optional
        State constraints to check ``S ⊆ X`` against.
    U : Polytope, (H, h) or bounds, optional
        Input constraints to check ``K S ⊆ U`` against (needs ``K``).

    Returns
    -------
    float
        The largest violation; ``<= 0`` (or ``<= ε``) means d-invariant.

    Raises
    ------
    ArgumentError
        ``S`` not a Polytope (or result), ``sys`` not a PolytopicSystem; W given for a system
        without B1, U given without K.
    InfeasibleError
        If S or W is empty.
    DimensionError
        Shape mismatches, non-finite data.

    Examples
    --------
    >>> sys = PolytopicSystem(A=[[[0.9, 0.2], [0.0, 0.8]], [[0.9, 0.3], [0.0, 0.7]]],
    ...                       B1=[[0.01], [0.01]], dt=1.0)
    >>> box = Polytope.from_bounds([1.0, 1.0])
    >>> verify_d_invariant(box, sys, W=[1.0]) > 0      # the box itself is not invariant
    True
    >>> S = max_d_invariant_set(sys, X=box, W=[1.0]).set
    >>> verify_d_invariant(S, sys, W=[1.0], X=box) <= 1e-9
    True
    """
    if isinstance(S, InvariantSetResult):
        S = S.set
    if not isinstance(S, Polytope):
        raise ArgumentError(f"S must be a Polytope (or an InvariantSetResult), got "
                            f"{type(S).__name__}")
    sys = as_polytopic(sys, "sys")
    Acl, B1, Kc = _closed_loop(sys, K)
    if S.dim != sys.nx:
        raise DimensionError(f"S lives in R^{S.dim}, the system state in R^{sys.nx}")
    Xp = None if X is None else Polytope.coerce(X, sys.nx, "X")
    Up = None
    if U is not None:
        if Kc is None:
            raise ArgumentError("U given but K is None")
        Up = Polytope.coerce(U, sys.nu, "U")
    Wp = None
    if W is not None:
        if sys.nw == 0:
            raise ArgumentError("W given but the system has no disturbance input (B1 is None)")
        Wp = Polytope.coerce(W, sys.nw, "W")
        if Wp.is_empty():
            raise InfeasibleError("the disturbance set W is empty", status="infeasible")
    return _verify(S, Acl, B1, Wp, Xp, Up, Kc)[0]
