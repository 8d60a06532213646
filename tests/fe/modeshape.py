"""Classify cylinder (axis z) mode shapes by where their kinetic energy sits."""

import numpy as np


def energy_fractions(fem, shape):
    """(axial, circumferential, radial) fractions of phi^T M phi for a cylinder along z."""
    x = fem.mesh.nodes
    theta = np.arctan2(x[:, 1], x[:, 0])
    u = shape.reshape(-1, 3)
    parts = [
        u[:, 2],
        -np.sin(theta) * u[:, 0] + np.cos(theta) * u[:, 1],
        np.cos(theta) * u[:, 0] + np.sin(theta) * u[:, 1],
    ]
    energies = np.array([p @ (fem.scalar_mass @ p) for p in parts])
    return energies / energies.sum()


def label(fem, shape):
    axial, circ, _ = energy_fractions(fem, shape)
    if circ > 0.9:
        return "torsion"
    if axial > 0.8:
        return "axial"
    if 0.25 < circ < 0.75:
        return "flexure"
    return "other"


def first(fem, modes, kind):
    for f, k in zip(modes.frequencies_hz, range(modes.shapes.shape[1])):
        if label(fem, modes.shapes[:, k]) == kind:
            return f
    raise AssertionError(f"no {kind} mode among {np.round(modes.frequencies_hz, 1)}")
