"""Quadrature rules integrate barycentric monomials exactly up to their degree, and not beyond."""

from itertools import product
from math import factorial

import numpy as np
import pytest

from fe.quadrature import tet_rule


def exact_monomial(exponents):
    # int over the reference tet of L0^a L1^b L2^c L3^d = a! b! c! d! 3! / (a+b+c+d+3)! * V, V = 1/6
    return np.prod([factorial(k) for k in exponents]) * 6 / factorial(sum(exponents) + 3) / 6


def rule_error(rule, max_degree):
    L = np.column_stack([1 - rule.points.sum(axis=1), rule.points])
    worst = 0.0
    for e in product(range(max_degree + 1), repeat=4):
        if sum(e) > max_degree:
            continue
        value = (rule.weights * np.prod(L ** np.array(e), axis=1)).sum()
        worst = max(worst, abs(value - exact_monomial(e)) / exact_monomial(e))
    return worst


@pytest.mark.parametrize("degree, n_points", [(1, 1), (2, 4), (4, 14), (5, 14)])
def test_rule_is_exact_to_its_degree(degree, n_points):
    rule = tet_rule(degree)
    assert len(rule.weights) == n_points
    assert (rule.weights > 0).all()
    assert rule_error(rule, rule.degree) < 1e-14


@pytest.mark.parametrize("degree", [1, 2, 5])
def test_rule_is_not_exact_one_degree_higher(degree):
    # shows the check above can fail: one degree more is no longer integrated exactly
    assert rule_error(tet_rule(degree), tet_rule(degree).degree + 1) > 1e-6
