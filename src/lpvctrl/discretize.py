"""Discretization of continuous-time (LPV) models.

* :func:`zoh` — exact zero-order hold via the matrix exponential of the augmented matrix
  ``[[A, B], [0, 0]]`` (the CSS step (3.24)/(3.26) at a frozen parameter).
* :func:`euler` — forward Euler ``A_d = I + Ts A``, ``B_d = Ts B``.
* :func:`discretize_polytopic` — either method at every joint vertex of a :class:`PolytopicSystem`.
* :func:`css` — complete-state-space discretization on a partition (3.24)–(3.27): an
  affine-or-nonlinear family ``ρ ↦ (Ac(ρ), Bc(ρ))`` is discretized exactly at every corner of
  every cell and returned as a :class:`PiecewisePolytopicSystem`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import expm

from ._validation import as_matrix
from .errors import DimensionError
from .systems import Partition, PiecewisePolytopicSystem, PolytopicSystem


def _check_ts(Ts: float) -> float:
    Ts = float(Ts)
    if not np.isfinite(Ts) or Ts <= 0:
        raise DimensionError(f"sampling time Ts must be positive and finite, got {Ts}")
    return Ts


def _check_abt(A, B, Ts) -> tuple[np.ndarray, np.ndarray, float]:
    A = as_matrix(A, "A")
    n = A.shape[0]
    if A.shape[1] != n:
        raise DimensionError(f"A has shape {A.shape}, expected ({n}, {n})")
    return A, as_matrix(B, "B", (n, None)), _check_ts(Ts)


def zoh(A, B, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization: ``A_d = e^{A Ts}``, ``B_d = ∫_0^Ts e^{Aτ} dτ B`` (3.24).

    Returns
    -------
    Ad, Bd : ndarray
    """
    A, B, Ts = _check_abt(A, B, Ts)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n:]


def euler(A, B, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward Euler: ``A_d = I + Ts A``, ``B_d = Ts B``."""
    A, B, Ts = _check_abt(A, B, Ts)
    return np.eye(A.shape[0]) + Ts * A, Ts * B


_METHODS = {"zoh": zoh, "euler": euler}


def discretize_polytopic(sys: PolytopicSystem, Ts: float, method: str = "zoh") -> PolytopicSystem:
    """Discretize every joint vertex of a continuous polytopic system.

    B1 and B2 are discretized together (both held constant over a sample); C, D1, D2 are kept.
    """
    if sys.is_discrete:
        raise DimensionError(f"system is already discrete (dt={sys.dt})")
    if method not in _METHODS:
        raise DimensionError(f"unknown method {method!r}; expected one of {sorted(_METHODS)}")
    f = _METHODS[method]
    A, B1, B2 = [], [], []
    for v in sys.vertices():
        Bs = [b for b in (v.B1, v.B2) if b is not None]
        Bcat = np.hstack(Bs) if Bs else np.zeros((sys.nx, 0))
        Ad, Bd = f(v.A, Bcat, Ts)
        A.append(Ad)
        B1.append(Bd[:, : sys.nw])
        B2.append(Bd[:, sys.nw:])
    return PolytopicSystem(
        A=A,
        B1=B1 if sys.nw else None,
        B2=B2 if sys.nu else None,
        C=None if sys.C is None else list(sys.C),
        D1=None if sys.D1 is None else list(sys.D1),
        D2=None if sys.D2 is None else list(sys.D2),
        dt=_check_ts(Ts),
    )


def css(family: Callable, partition: Partition, Ts: float, method: str = "zoh",
        **kwargs) -> PiecewisePolytopicSystem:
    """Complete-state-space discretization on a partition (3.24)–(3.27).

    Parameters
    ----------
    family : callable
        ``family(rho) -> (Ac, Bc)``: the continuous model frozen at ρ (any dependence on ρ).
        For a 1-D partition ρ is passed as a float.
    partition : Partition
        The cells ``P_i`` of Θ.
    Ts : float
        Sampling time.
    method : {"zoh", "euler"}
    **kwargs
        Passed to :class:`PiecewisePolytopicSystem` (``Bp, Cq, Dqu, blocks, C, transitions``).
    """
    if method not in _METHODS:
        raise DimensionError(f"unknown method {method!r}; expected one of {sorted(_METHODS)}")
    f = _METHODS[method]
    models = []
    for p in partition.points:
        rho = float(p[0]) if partition.n_rho == 1 else p.copy()
        out = family(rho)
        if not isinstance(out, tuple) or len(out) < 2:
            raise DimensionError("family(rho) must return a tuple (Ac, Bc)")
        models.append(f(out[0], out[1], Ts))
    return PiecewisePolytopicSystem(partition, models, dt=_check_ts(Ts), **kwargs)


def css_interpolation_error(family: Callable, pw: PiecewisePolytopicSystem, samples) -> float:
    """Largest ``‖[A_css(ρ) − A(ρ), B_css(ρ) − B(ρ)]‖₂`` over sample parameters.

    Compares exact ZOH at ρ with the piecewise interpolation (3.27) — the approximation error
    that the uncertainty model ``Bp, Cq, Dqu`` must cover (step 4 of the CSS method).
    """
    err = 0.0
    for r in samples:
        rv = np.atleast_1d(np.asarray(r, dtype=float))
        Ae, Be = zoh(*family(float(rv[0]) if rv.size == 1 else rv)[:2], pw.dt)
        Ai, Bi = pw.evaluate(rv)
        err = max(err, float(np.linalg.norm(np.hstack([Ae - Ai, Be - Bi]), 2)))
    return err
