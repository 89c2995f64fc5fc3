"""sets/projection.py and sets/plotting.py carry the implementations; Polytope delegates."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import lpvctrl.sets.polytope as polytope_mod
from lpvctrl.errors import ArgumentError
from lpvctrl.sets import Polytope, ProjectionResult, plot_polytope, projection


def _random_polytope(rng, n):
    """A random bounded full-dimensional polytope around the origin."""
    A = rng.normal(size=(4 * n, n))
    return Polytope(A, rng.uniform(0.5, 2.0, 4 * n))


def test_polytope_module_imports_neither_projection_nor_plotting():
    # the one-way graph (also an import-linter contract): no import statement anywhere in
    # polytope.py names projection or plotting, except annotation-only TYPE_CHECKING imports
    tree = ast.parse(Path(polytope_mod.__file__).read_text())
    guarded = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
               and getattr(node.test, "id", None) == "TYPE_CHECKING" for n in ast.walk(node)}
    names = []
    for node in ast.walk(tree):
        if id(node) in guarded:
            continue
        if isinstance(node, ast.ImportFrom):
            names += [node.module or ""] + [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            names += [a.name for a in node.names]
    assert not [m for m in names if "projection" in m or "plotting" in m], names


def test_delegates_equal_the_module_functions(rng):
    for _ in range(10):
        P2 = _random_polytope(rng, 2)
        np.testing.assert_array_equal(P2.vertices(), projection.vertices(P2))
        assert P2.area() == projection.area(P2) > 0
        assert P2.volume() == pytest.approx(P2.area(), rel=1e-12)
        A, b = rng.normal(size=(16, 4)), rng.uniform(0.5, 2.0, 16)
        # a fresh polytope for each path: a Polytope's LP is warm-started from its last
        # solve, so a second projection of the same object may pick other maximizers
        P4 = Polytope(A, b)
        r1 = P4.projection(dims=(0, 2))
        r2 = projection.project(Polytope(A, b), dims=(0, 2))
        assert isinstance(r1, ProjectionResult) and r1.converged
        np.testing.assert_array_equal(r1.inner, r2.inner)
        assert P4.project(dims=(0, 2)).equals(r2.polytope)
        y = r1.inner.mean(axis=0)
        far = 10 * r1.inner.max(axis=0) + 1.0
        for pt in (y, far):
            assert P4.projection_violation(pt, dims=(0, 2)) == \
                projection.projection_violation(P4, pt, dims=(0, 2))
        assert P4.projection_contains(y, dims=(0, 2))
        assert not projection.projection_contains(P4, far, dims=(0, 2))


def test_moved_names_still_importable_from_polytope():
    from lpvctrl.sets.polytope import ProjectionResult as PR
    from lpvctrl.sets.polytope import polygon_area

    assert PR is ProjectionResult and polygon_area is projection.polygon_area
    assert polygon_area(np.array([[0, 0], [1, 0], [1, 1], [0, 1]])) == 1.0
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        polytope_mod.nope  # noqa: B018


@pytest.mark.parametrize("fn", [projection.vertices, projection.area, projection.volume,
                                projection.project, plot_polytope])
def test_module_functions_refuse_a_non_polytope(fn):
    with pytest.raises(ArgumentError, match="P must be a Polytope, got ndarray"):
        fn(np.eye(2))


def test_projection_membership_functions_refuse_a_non_polytope():
    with pytest.raises(ArgumentError, match="P must be a Polytope, got list"):
        projection.projection_violation([[1.0, 0.0]], [0.0], dims=(0,))
    with pytest.raises(ArgumentError, match="P must be a Polytope, got str"):
        projection.projection_contains("box", [0.0], dims=(0,))


def test_plot_delegate_draws_the_same_patch():
    import matplotlib.pyplot as plt

    P = Polytope.box([-1, -2, 0], [1, 2, 3])
    fig, ax = plt.subplots()
    p1 = P.plot(ax, dims=(0, 1), color="C1", fill=False)
    p2 = plot_polytope(P, ax, dims=(0, 1), color="C1", fill=False)
    np.testing.assert_array_equal(p1.get_xy(), p2.get_xy())
    assert p1.get_xy()[:, 0].max() == pytest.approx(1.0) and p1.get_xy()[:, 1].min() == \
        pytest.approx(-2.0)
    with pytest.raises(ArgumentError, match="alpha must be in"):
        P.plot(ax, dims=(0, 1), alpha=2.0)
    plt.close(fig)
