"""Spin about y, projected on a reduced basis (``../shared/design/theory-notes.md`` section 1).

With the elastic basis Phi (mass-normalised, full DOFs u = Phi q) and X the reference positions:

- G = Phi^T (M_s (x) e~) Phi, skew: 2 Omega G q' is the Coriolis term;
- C = Phi^T (M_s (x) (I - e e^T)) Phi, symmetric: -Omega^2 C q is spin softening;
- L = Phi^T (M_s (x) (I - e e^T)) X: Omega^2 L is the centrifugal load on the undeformed body;
- H = Phi^T (M_s (x) e~) X: -Omega' H is the Euler (spin acceleration) load;
- K_sigma = Phi^T K_geo(sigma_0) Phi with sigma_0 the quasi-static centrifugal stress at unit
  Omega^2 (a free-body static solve with inertia relief): +Omega^2 K_sigma q is stress stiffening;
- the centrifugal stress itself at the stress nodes, per unit Omega^2.

Everything is computed on the coupled DOFs (u = T q of :mod:`reduction.interfaces`) a block of
vectors at a time, so the full-DOF mode shapes are never formed. G and C are sums over the
shape-shape integrals P of the mass invariants (:func:`spin_matrices`): the same numbers without
two more products over the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fe.assembly import Materials, NodePattern
from fe.mesh import Mesh
from fe.rotating import NodeScalarProduct, centrifugal_load, geometric_stiffness_scalar, skew
from fe.solvers.ordering import permute_symmetric
from fe.solvers.products import block_product
from fe.stress import gauss_point_stresses

from .basis import projected
from .inertia_relief import InertiaRelief
from .invariants import mass_invariants

SPIN_AXIS = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, eq=False)
class RotatingTerms:
    """Spin terms of the elastic coordinates (m elastic vectors).

    Attributes
    ----------
    gyroscopic : ndarray (m, m)
        G, kg (per unit modal mass: dimensionless for mass-normalised modes).
    softening : ndarray (m, m)
        C.
    centrifugal_load : ndarray (m,)
        L, per unit Omega^2 (N s^2 per modal unit).
    euler_load : ndarray (m,)
        H, per unit Omega'.
    geometric_stiffness : ndarray (m, m)
        K_sigma per unit Omega^2.
    centrifugal_displacement : ndarray (nq,)
        The quasi-static elastic displacement per unit Omega^2 in the coupled DOFs, m s^2.
    """

    gyroscopic: np.ndarray
    softening: np.ndarray
    centrifugal_load: np.ndarray
    euler_load: np.ndarray
    geometric_stiffness: np.ndarray
    centrifugal_displacement: np.ndarray


def centrifugal_load_q(mesh: Mesh, scalar_mass: sp.spmatrix, T: sp.spmatrix) -> np.ndarray:
    """The centrifugal load of a rigid spin about y at unit Omega^2 in the coupled DOFs, (nq,), N s^2."""
    return sp.csr_matrix(T).T @ centrifugal_load(scalar_mass, mesh.nodes, 1.0, SPIN_AXIS)


def centrifugal_displacement(mesh: Mesh, scalar_mass: sp.spmatrix, T: sp.spmatrix, relief: InertiaRelief) -> np.ndarray:
    """The quasi-static elastic displacement per unit Omega^2, (nq,) coupled DOFs, m s^2: the
    centrifugal load of a rigid spin about y, balanced by inertia relief."""
    return relief.solve(centrifugal_load_q(mesh, scalar_mass, T))


def spin_matrices(shape_shape: np.ndarray, axis: np.ndarray = SPIN_AXIS) -> tuple[np.ndarray, np.ndarray]:
    """(G, C), each (m, m), of elastic vectors from their shape-shape integrals.

    ``shape_shape`` (m, m, 3, 3) is P[i, j, p, r] = int rho phi_i,p phi_j,r dV
    (:attr:`reduction.invariants.MassInvariants.shape_shape`). Since M_s (x) A gives
    phi_i^T (M_s (x) A) phi_j = sum_pr A_pr P[i, j, p, r] for any 3 x 3 A, G takes A = e~ and C
    takes A = I - e e^T. Returned exactly skew-symmetric and symmetric."""
    e = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    G = np.einsum("ijpr,pr->ij", shape_shape, skew(e))
    C = np.einsum("ijpr,pr->ij", shape_shape, np.eye(3) - np.outer(e, e))
    return 0.5 * (G - G.T), 0.5 * (C + C.T)


def rotating_terms(
    mesh: Mesh,
    materials: Materials,
    scalar_mass: sp.spmatrix,
    T: sp.spmatrix,
    elastic: np.ndarray,
    relief: InertiaRelief | None,
    progress: bool = False,
    displacement: np.ndarray | None = None,
    shape_shape: np.ndarray | None = None,
    pattern: NodePattern | None = None,
    node_shapes: np.ndarray | None = None,
    node_order: np.ndarray | None = None,
) -> RotatingTerms:
    """Project the spin terms on the elastic vectors ``elastic`` (nq, m) of the coupled DOFs.

    ``displacement``: :func:`centrifugal_displacement`, if already solved (then ``relief`` is not
    needed, and its factor can be freed before K_sigma is assembled and projected).
    ``shape_shape``: the mass invariants' P of the same vectors, if already formed (else formed
    here). G and C are sums over it (:func:`spin_matrices`), not two more projections over the
    mesh (6.8 of 13.1 s at 196 k DOF, 380 vectors). ``pattern``: the mesh's node-pair pattern
    (:attr:`fe.assembly.FEModel.pattern`), if at hand, for K_sigma. ``node_shapes``: T elastic
    (3N, m), if at hand (the mass invariants' vectors): K_sigma is then projected on them, without
    the products with T and T^T of every block; ``node_order`` (N,): the mesh node of each of their
    node blocks, where they are not in the mesh's order."""
    T = sp.csr_matrix(T)
    if node_shapes is not None and node_shapes.shape != (T.shape[0], elastic.shape[1]):
        raise ValueError(f"node_shapes {node_shapes.shape} are not T elastic, ({T.shape[0]}, {elastic.shape[1]})")
    if shape_shape is None:
        shape_shape = mass_invariants(scalar_mass, mesh.nodes, T, elastic, node_shapes=node_shapes).shape_shape
    if shape_shape.shape != (elastic.shape[1], elastic.shape[1], 3, 3):
        raise ValueError(f"shape_shape {shape_shape.shape} is not that of {elastic.shape[1]} vectors")
    G, C = spin_matrices(shape_shape)
    # L is the centrifugal load of a unit spin; H = (M_s (x) e~) X is (M_s X) e~^T by nodes, no (3N, 3N) operator
    L = elastic.T @ (T.T @ centrifugal_load(scalar_mass, mesh.nodes, 1.0, SPIN_AXIS))
    H = elastic.T @ (T.T @ (np.asarray(sp.csr_matrix(scalar_mass) @ mesh.nodes) @ skew(SPIN_AXIS).T).ravel())
    u0_q = centrifugal_displacement(mesh, scalar_mass, T, relief) if displacement is None else displacement
    sigma0, _ = gauss_point_stresses(mesh, T @ u0_q, materials)
    # K_sigma = S (x) I3: products with its node-pair matrix S, never the expanded (3N, 3N) one
    scalar_geo = geometric_stiffness_scalar(mesh, sigma0, pattern, progress)
    if node_shapes is not None and node_order is not None:
        scalar_geo = permute_symmetric(scalar_geo, node_order)  # in the node order of node_shapes
    K_geo = NodeScalarProduct(scalar_geo)
    del scalar_geo
    if node_shapes is None:
        Ks = _project(block_product(T), block_product(T.T.tocsr()), K_geo, elastic)  # (MKL's products)
    else:
        Ks = projected(K_geo, node_shapes, chunk=128)  # (T V)^T K_geo (T V) = V^T (T^T K_geo T) V
    return RotatingTerms(G, C, L, H, Ks, u0_q)  # projected() returns them exactly (skew-)symmetric


class _Congruent:
    """X -> T^T A T X for tall blocks X of coupled-DOF vectors (every product MKL's where it loads)."""

    def __init__(self, T, Tt, A: sp.spmatrix) -> None:
        self.T, self.Tt, self.A = block_product(T), block_product(Tt), block_product(A)

    def __matmul__(self, X: np.ndarray) -> np.ndarray:
        return self.Tt @ (self.A @ (self.T @ X))


def _project(T, Tt, A: sp.spmatrix, V: np.ndarray, skew: bool = False) -> np.ndarray:
    """V^T T^T A T V for a symmetric (or skew) A, a column block at a time (no full-DOF copy of the basis)."""
    return projected(_Congruent(T, Tt, A), V, chunk=128, skew=skew)
