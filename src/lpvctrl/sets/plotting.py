"""Figures of invariant sets in the style of the thesis (Figs. 4.1, 4.2, 4.7).

Every function draws onto a given matplotlib axis (Agg-safe, nothing is shown) and returns it
(:func:`plot_polytope`: the patch it added). Sets in more than two dimensions are drawn through
their exact 2-D projection (:func:`lpvctrl.sets.projection.project`), e.g. ``S = Πx Ŝ`` with
``matrix=Πx``. :meth:`Polytope.plot` is :func:`plot_polytope`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._validation import flag
from ..errors import ArgumentError, DimensionError
from .polytope import Polytope, _check_polytope, _check_tol, _mat
from .projection import project, vertices


def plot_polytope(P: Polytope, ax=None, dims=None, *, matrix=None, color="C0", alpha=0.35,
                  label=None, edgecolor=None, linewidth=1.2, fill=True, **kw):
    """Draw a polytope (or its 2-D projection) on a matplotlib axis, filled with edge.

    Parameters
    ----------
    P : Polytope
    ax : matplotlib axis, optional
        Default: the current axis.
    dims, matrix : optional
        Projection of a set that is not 2-D (as :func:`lpvctrl.sets.projection.project`;
        drawn is the inner polygon at ``tol=1e-7``).
    color, edgecolor : matplotlib colors
        Face and edge color (edge = face color by default).
    alpha : float
        Face opacity in [0, 1].
    label : str, optional
    linewidth : float
        Non-negative edge width.
    fill : bool
        ``False`` draws the outline only.
    **kw
        Passed to :class:`matplotlib.patches.Polygon`.

    Returns
    -------
    matplotlib.patches.Polygon
        The patch added to the axis.

    Raises
    ------
    ArgumentError
        ``P`` is not a :class:`Polytope`; ``alpha`` outside [0, 1]; ``linewidth`` negative.
    DimensionError, InfeasibleError
        As :func:`~lpvctrl.sets.projection.vertices` / :func:`~lpvctrl.sets.projection.project`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon

    _check_polytope(P, "P")
    if _check_tol(alpha, "alpha") > 1:
        raise ArgumentError(f"alpha must be in [0, 1], got {alpha!r}")
    _check_tol(linewidth, "linewidth")
    if ax is None:
        ax = plt.gca()
    if P.dim == 2 and dims is None and matrix is None:
        V = vertices(P)
    else:
        V = project(P, dims, matrix=matrix, tol=1e-7).inner
    edge = color if edgecolor is None else edgecolor
    patch = MplPolygon(V, closed=True, facecolor=color if fill else "none",
                       alpha=None, edgecolor=edge, linewidth=linewidth, label=label, **kw)
    if fill:
        from matplotlib.colors import to_rgba

        patch.set_facecolor(to_rgba(color, alpha))
    ax.add_patch(patch)
    ax.update_datalim(V)
    ax.autoscale_view()
    return patch


def _check_axis(ax):
    # a matplotlib Axes (duck-typed: anything drawing like one); a string or None is refused
    # here rather than with an AttributeError halfway through a figure
    for method in ("plot", "fill", "set_xlabel", "set_ylabel", "grid", "legend"):
        if not callable(getattr(ax, method, None)):
            raise ArgumentError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    return ax


def _labels(value, name: str):
    if value is not None and not isinstance(value, str):
        raise ArgumentError(f"{name} must be a string or None, got {type(value).__name__}")
    return value


def _seq(value, name: str, n: int, default) -> list:
    if value is None:
        return list(default)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ArgumentError(f"{name} must be a list with one entry per set, got "
                            f"{type(value).__name__}")
    if len(value) != n:
        raise DimensionError(f"{name} has {len(value)} entries for {n} sets")
    return list(value)


def plot_sets(ax, sets: Sequence[Polytope], labels: Sequence[str] | None = None,
              colors: Sequence[str] | None = None, bold: Sequence[bool] | None = None,
              matrix=None, alpha: float = 0.25, trajectory=None, xlabel: str = "$x_1$",
              ylabel: str = "$x_2$", title: str | None = None, legend: bool = True):
    """Draw several (nested) sets, largest first, with optional bold outlines and a trajectory.

    Parameters
    ----------
    ax : matplotlib axis
    sets : sequence of Polytope
        2-D sets, or higher-dimensional ones projected with ``matrix`` (``(2, n)``; one matrix
        for all sets of that dimension).
    labels, colors : sequences, optional
    bold : sequence of bool, optional
        Draw the outline of these sets thick and unfilled (the region of applicability S is
        "drawn by bold line" in Figs. 4.2 and 4.7).
    trajectory : (N, 2) array, optional
        State points drawn as ``*`` markers (Fig. 4.2).
    """
    _check_axis(ax)
    if isinstance(sets, Polytope) or not isinstance(sets, Sequence):
        raise ArgumentError(f"sets must be a sequence of Polytopes, got {type(sets).__name__}")
    for k, S in enumerate(sets):
        if not isinstance(S, Polytope):
            raise ArgumentError(f"sets[{k}] must be a Polytope, got {type(S).__name__}")
        if S.dim != 2 and matrix is None:
            raise DimensionError(f"sets[{k}] is {S.dim}-D: give matrix=Π (2, {S.dim}) to "
                                 "draw its projection")
    n = len(sets)
    labels = _seq(labels, "labels", n, [None] * n)
    colors = _seq(colors, "colors", n, [f"C{i}" for i in range(n)])
    bold = [flag(b, f"bold[{k}]") for k, b in enumerate(_seq(bold, "bold", n, [False] * n))]
    for k, lb in enumerate(labels):
        _labels(lb, f"labels[{k}]")
    from matplotlib.colors import is_color_like

    for k, c in enumerate(colors):
        if not is_color_like(c):
            raise ArgumentError(f"colors[{k}] = {c!r} is not a matplotlib color"[:200])
    for name, v in (("xlabel", xlabel), ("ylabel", ylabel), ("title", title)):
        _labels(v, name)
    legend = flag(legend, "legend")
    if matrix is not None:
        matrix = _mat(matrix, "matrix", (2, None))
    _check_tol(alpha, "alpha")
    if alpha > 1:
        raise ArgumentError(f"alpha must be in [0, 1], got {alpha!r}")
    if trajectory is not None:
        trajectory = _mat(trajectory, "trajectory", (None, 2))
    # draw the larger sets first so smaller ones stay visible
    areas = []
    for S in sets:
        if S.dim == 2:
            areas.append(S.area())
        else:
            areas.append(S.projection(matrix=matrix).area)
    for k in np.argsort(areas)[::-1]:
        S = sets[k]
        mat = None if S.dim == 2 else matrix
        if bold[k]:
            S.plot(ax, matrix=mat, color=colors[k], fill=False, linewidth=2.8, label=labels[k])
        else:
            S.plot(ax, matrix=mat, color=colors[k], alpha=alpha, label=labels[k])
    if trajectory is not None:
        ax.plot(trajectory[:, 0], trajectory[:, 1], "k*", markersize=4, label="trajectory")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend and any(lb is not None for lb in labels):
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_iterations(ax, result, cmap: str = "viridis", xlabel: str = "$x_1$",
                    ylabel: str = "$x_2$", title: str | None = None):
    """Fig. 4.1: the iterates ``S_0 ⊇ S_1 ⊇ … ⊇ S_t`` of Algorithm 1 (2-D state).

    ``result`` must come from ``max_d_invariant_set(..., history=True)``.
    """
    import matplotlib

    from .invariance import InvariantSetResult

    _check_axis(ax)
    if not isinstance(result, InvariantSetResult):
        raise ArgumentError(f"result must be an InvariantSetResult, got {type(result).__name__}")
    if not isinstance(cmap, str) or cmap not in matplotlib.colormaps:
        raise ArgumentError(f"cmap must be the name of a matplotlib colormap, got {cmap!r}"
                            [:200])
    for name, v in (("xlabel", xlabel), ("ylabel", ylabel), ("title", title)):
        _labels(v, name)
    hist = result.set_history
    if not hist:
        raise ArgumentError("result has no set history: call "
                            "max_d_invariant_set(..., history=True)")
    if result.set.dim != 2:
        raise DimensionError(f"plot_iterations draws 2-D iterates; this set is "
                             f"{result.set.dim}-D")
    cm = matplotlib.colormaps[cmap]
    k = len(hist)
    # label a handful of iterates only: with many passes a full legend would cover the sets
    shown = set(np.unique(np.linspace(0, k - 1, min(k, 6)).round().astype(int)).tolist())
    for t, S in enumerate(hist):
        S.plot(ax, color=cm(t / max(k - 1, 1)), alpha=0.15,
               label=f"$S_{{{t}}}$" if t in shown else None)
    result.set.plot(ax, color="k", fill=False, linewidth=2.5, label="maximal d-invariant set")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax
