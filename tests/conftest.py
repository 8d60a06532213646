"""Shared fixtures: meshes are built once per test session (gmsh meshing is the slow part)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from fe.assembly import assemble
from fe.materials import STEEL
from meshes.primitives import cylinder


@functools.cache
def reference_cylinder(size: float, order: int = 2):
    """The cylinder of ``shared/reference`` section 1 (L = 2 m, D = 0.2 m), meshed once per size."""
    return cylinder(length=2.0, diameter=0.2, size=size, order=order)


@functools.cache
def reference_cylinder_model(size: float, order: int = 2):
    return assemble(reference_cylinder(size, order), STEEL)


@pytest.fixture(scope="session")
def cylinder_model():
    """Tet10 model of the reference cylinder at h = 0.04 m (26 k DOF)."""
    return reference_cylinder_model(0.04)


def relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
