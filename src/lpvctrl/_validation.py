"""The one matrix normalizer of lpvctrl: every public entry point converts through here."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import DimensionError


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, checking its shape.

    Parameters
    ----------
    value : array_like
        Scalar, 1-D (interpreted as a column when ``shape[1] == 1`` is expected, else a row) or
        2-D data.
    name : str
        Name used in error messages (e.g. ``"B2[1]"``).
    shape : tuple, optional
        Expected ``(rows, cols)``; ``None`` in a position accepts any size.

    Raises
    ------
    DimensionError
        If the array is not 2-D after conversion, has the wrong shape, or is not finite.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric matrix ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape is not None and shape[1] == 1 and shape[0] != 1:
            arr = arr.reshape(-1, 1)
        else:
            arr = arr.reshape(1, -1)
    if arr.ndim != 2:
        raise DimensionError(f"{name} must be 2-D, got an array with {arr.ndim} dimensions")
    if shape is not None:
        exp_r, exp_c = shape
        if (exp_r is not None and arr.shape[0] != exp_r) or (
            exp_c is not None and arr.shape[1] != exp_c
        ):
            want = f"({'any' if exp_r is None else exp_r}, {'any' if exp_c is None else exp_c})"
            raise DimensionError(f"{name} has shape {arr.shape}, expected {want}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} contains NaN or inf")
    return arr


def as_vector(value, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array of length ``size`` (if given)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a real numeric vector ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be a vector, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise DimensionError(f"{name} has length {arr.shape[0]}, expected {size}")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} contains NaN or inf")
    return arr


def as_vertex_list(value, name: str) -> list | None:
    """Split a matrix-or-list-of-matrices argument into a list of vertex values.

    A single 2-D array (or nested list that converts to 2-D) means "the same at every vertex"
    and is returned as a one-element list; a 3-D array or a sequence of 2-D arrays is a list
    of vertices.
    """
    if value is None:
        return None
    if isinstance(value, np.ndarray):
        if value.ndim == 3:
            return [value[i] for i in range(value.shape[0])]
        return [value]
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) == 0:
            raise DimensionError(f"{name} is an empty list of vertices")
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            # ragged: must be a list of matrices of (possibly) different shapes -> let the
            # shape check name the offending vertex
            return list(value)
        if arr.ndim == 3:
            return [arr[i] for i in range(arr.shape[0])]
        return [value]
    return [value]


def check_simplex(delta, n: int, name: str = "delta", tol: float = 1e-9) -> np.ndarray:
    """Validate a point of the unit simplex of dimension ``n`` (δ ≥ 0, Σδ = 1)."""
    d = as_vector(delta, name, n)
    if np.any(d < -tol) or abs(d.sum() - 1.0) > tol * max(1, n):
        raise DimensionError(
            f"{name} = {d.tolist()} is not in the unit simplex (entries >= 0 summing to 1)"
        )
    return d


def as_hrep(obj, n: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Convert a constraint set to an H-representation ``(H, h)`` of ``{x | H x ≤ h}``.

    Accepts an object with ``.A`` and ``.b`` (e.g. :class:`lpvctrl.Polytope`), a tuple
    ``(H, h)``, or a vector/scalar of symmetric bounds ``|x_i| ≤ b_i`` (a box).
    """
    if hasattr(obj, "A") and hasattr(obj, "b"):
        H, h = np.asarray(obj.A, dtype=float), np.asarray(obj.b, dtype=float)
    elif isinstance(obj, tuple) and len(obj) == 2:
        H = as_matrix(obj[0], f"{name}.A", (None, n))
        h = as_vector(obj[1], f"{name}.b", H.shape[0])
    else:
        bnd = as_vector(obj, name)
        if bnd.size == 1:
            bnd = np.repeat(bnd, n)
        if bnd.size != n:
            raise DimensionError(f"{name} has {bnd.size} bounds, expected {n}")
        if np.any(bnd <= 0):
            raise DimensionError(f"{name} bounds must be positive, got {bnd.tolist()}")
        H = np.vstack([np.eye(n), -np.eye(n)])
        h = np.concatenate([bnd, bnd])
    if H.ndim != 2 or H.shape[1] != n:
        raise DimensionError(f"{name} lives in R^{H.shape[-1]}, expected R^{n}")
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(h))):
        raise DimensionError(f"{name} contains NaN or inf")
    return H, h
