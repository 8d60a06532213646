"""Mass properties of a meshed body and its rigid-body modes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import Materials, element_materials
from .geometry import element_geometry
from .mesh import Mesh


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body inertia of a body.

    Attributes
    ----------
    mass : float
        kg.
    centre_of_mass : ndarray, shape (3,)
        m, in the mesh frame.
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, kg m^2, in the mesh axes.
    volume : float
        m^3.
    """

    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray
    volume: float

    def inertia_about(self, point: np.ndarray) -> np.ndarray:
        """Inertia tensor about another point (parallel-axis theorem), kg m^2."""
        d = np.asarray(point, dtype=float) - self.centre_of_mass
        return self.inertia + self.mass * (d @ d * np.eye(3) - np.outer(d, d))


def element_moments(x: np.ndarray, dV: np.ndarray, rho: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(volume m^3, mass kg, first moments (3,) kg m, second moments (3, 3) kg m^2) of elements
    from their quadrature points x (e, q, 3), m, volume weights dV (e, q), m^3, and densities
    rho (e,), kg/m^3."""
    dm = dV * rho[:, None]
    return (float(dV.sum()), float(dm.sum()), np.einsum("eq,eqi->i", dm, x),
            np.einsum("eq,eqi,eqj->ij", dm, x, x))


def from_moments(volume: float, mass: float, first: np.ndarray, second: np.ndarray) -> MassProperties:
    """Mass properties from the summed :func:`element_moments`."""
    com = first / mass
    # second moment about the centre of mass, then I = tr(S) 1 - S
    S = second - mass * np.outer(com, com)
    return MassProperties(float(mass), com, np.trace(S) * np.eye(3) - S, float(volume))


def mass_properties(mesh: Mesh, materials: Materials, chunk: int = 65536) -> MassProperties:
    """Integrate mass, first and second moments over the mesh with the element mass rule.

    The rule integrates the isoparametric geometry of straight Tet10 elements exactly, so the
    result is the exact inertia of the meshed (not the CAD) geometry. (:func:`fe.assembly.assemble`
    integrates the same along with the mass matrix: ``FEModel.properties``.)
    """
    _, _, rho = element_materials(mesh, materials)
    rule = mesh.element.mass_rule
    N = mesh.element.shape(rule.points)  # (q, n)
    totals = [0.0, 0.0, np.zeros(3), np.zeros((3, 3))]
    for start in range(0, mesh.n_elements, chunk):
        el = np.arange(start, min(start + chunk, mesh.n_elements))
        det, _ = element_geometry(mesh, el, rule.points, gradients=False)
        x = np.einsum("qn,eni->eqi", N, mesh.nodes[mesh.cells[el]])
        for i, part in enumerate(element_moments(x, det * rule.weights, rho[el])):
            totals[i] = totals[i] + part
    return from_moments(*totals)


def rigid_body_modes(nodes: np.ndarray, origin: np.ndarray | None = None) -> np.ndarray:
    """The six rigid-body displacement fields, shape (3N, 6): translations x, y, z, then
    small rotations about x, y, z through ``origin`` (default: the node centroid). Not normalised."""
    x = nodes - (nodes.mean(axis=0) if origin is None else np.asarray(origin))
    n = len(nodes)
    R = np.zeros((n, 3, 6))
    R[:, [0, 1, 2], [0, 1, 2]] = 1.0
    # rotation theta about axis k: u = theta e_k x r
    R[:, 1, 3], R[:, 2, 3] = -x[:, 2], x[:, 1]
    R[:, 0, 4], R[:, 2, 4] = x[:, 2], -x[:, 0]
    R[:, 0, 5], R[:, 1, 5] = -x[:, 1], x[:, 0]
    return R.reshape(3 * n, 6)
