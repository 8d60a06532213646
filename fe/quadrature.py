"""Quadrature rules on the reference tetrahedron.

The reference tetrahedron has vertices (0,0,0), (1,0,0), (0,1,0), (0,0,1) and volume 1/6; a rule
is a set of points ``xi`` (Q, 3) in reference coordinates and weights (Q,) summing to 1/6. All
rules here have positive weights, so a lumped or consistent mass can never pick up a negative
contribution from the rule itself. ``tests/fe/test_quadrature.py`` checks each rule against the
exact integrals of monomials in barycentric coordinates up to its stated degree.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations

import numpy as np


@dataclass(frozen=True)
class QuadratureRule:
    """Points and weights of a rule on the reference tetrahedron.

    Attributes
    ----------
    points : ndarray, shape (Q, 3)
        Reference coordinates (xi, eta, zeta).
    weights : ndarray, shape (Q,)
        Weights; they sum to the reference volume 1/6.
    degree : int
        Highest total polynomial degree integrated exactly.
    """

    points: np.ndarray
    weights: np.ndarray
    degree: int


def _orbit(barycentric: tuple[float, float, float, float]) -> np.ndarray:
    """All distinct permutations of a barycentric point, as reference coordinates (k, 3)."""
    unique = sorted(set(permutations(barycentric)))
    # barycentric (L0, L1, L2, L3) -> reference coordinates (L1, L2, L3)
    return np.array([p[1:] for p in unique], dtype=float)


def _rule(orbits: list[tuple[float, float, float, float, float]], degree: int) -> QuadratureRule:
    points, weights = [], []
    for *bary, weight in orbits:
        pts = _orbit(tuple(bary))
        points.append(pts)
        weights.append(np.full(len(pts), weight))
    return QuadratureRule(np.vstack(points), np.concatenate(weights), degree)


def tet_rule(degree: int) -> QuadratureRule:
    """The smallest positive-weight rule here that is exact to ``degree``.

    Parameters
    ----------
    degree
        Required polynomial degree, 1 to 5.

    Returns
    -------
    QuadratureRule
        1 point (degree 1), 4 points (degree 2), or the 14-point Walkington/Keast rule (degree 5,
        also used for degree 3 and 4, which is what the Tet10 consistent mass needs).
    """
    if degree <= 1:
        c = 0.25
        return _rule([(c, c, c, c, 1.0 / 6.0)], 1)
    if degree == 2:
        a = (5.0 - np.sqrt(5.0)) / 20.0
        return _rule([(a, a, a, 1.0 - 3.0 * a, 1.0 / 24.0)], 2)
    if degree <= 5:
        a1, w1 = 0.0927352503108912264, 0.0122488405193936582
        a2, w2 = 0.3108859192633006097, 0.0187813209530026417
        a3, w3 = 0.0455037041256496494, 0.0070910034628469110
        return _rule(
            [
                (a1, a1, a1, 1.0 - 3.0 * a1, w1),
                (a2, a2, a2, 1.0 - 3.0 * a2, w2),
                (a3, a3, 0.5 - a3, 0.5 - a3, w3),
            ],
            5,
        )
    raise ValueError(f"no tetrahedron rule of degree {degree} (1 to 5 available)")
