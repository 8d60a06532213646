"""Vectorised, chunked assembly of stiffness and mass into scipy CSR.

DOFs are node-interleaved: DOF 3*a + i is displacement component i (x, y, z) of node a.
The node-pair sparsity pattern is built once; elements are then processed in chunks, each chunk's
element matrices computed with array operations, summed per node pair and added into the block
data, so memory stays bounded by the chunk size and the result arrays. The consistent mass is
isotropic, M = M_s (x) I3, so only the scalar node-pair mass M_s is integrated.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np
import scipy.sparse as sp

from wheelflex.errors import InputError

from .geometry import element_geometry
from .kernels import scatter_isotropic_stiffness, scatter_scalar
from .materials import Material
from .mesh import Mesh
from .progress import progress_bar

if TYPE_CHECKING:
    from .mass_properties import MassProperties

Materials = Material | Mapping[str, Material]

#: elements per chunk: about 30 kB of work arrays per Tet10, so a chunk stays near 250 MB
CHUNK = 8192


@dataclass(frozen=True, eq=False)
class NodePattern:
    """Sparsity of node pairs (a, b) that share an element, CSR with sorted columns.

    Attributes
    ----------
    indptr : ndarray, shape (N + 1,)
    indices : ndarray, shape (nnz,)
    """

    n_nodes: int
    indptr: np.ndarray
    indices: np.ndarray

    @property
    def nnz(self) -> int:
        return int(self.indices.size)


def _sorted_unique(keys: np.ndarray) -> np.ndarray:
    # sort-based: numpy 2's hash-based np.unique is ten times slower on these int64 keys
    keys = np.sort(keys)
    return keys[np.r_[True, keys[1:] != keys[:-1]]] if keys.size else keys


def node_pattern(mesh: Mesh) -> NodePattern:
    """The node-pair pattern of ``mesh`` (every pair of nodes of one element)."""
    n = mesh.n_nodes
    unique_parts = []
    for start in range(0, mesh.n_elements, 4 * CHUNK):
        c = mesh.cells[start : start + 4 * CHUNK]
        unique_parts.append(_sorted_unique((c[:, :, None] * n + c[:, None, :]).ravel()))
    keys = _sorted_unique(np.concatenate(unique_parts))
    rows = keys // n
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    index_dtype = np.int32 if 9 * keys.size < np.iinfo(np.int32).max else np.int64
    return NodePattern(n, indptr, (keys % n).astype(index_dtype))


def element_materials(mesh: Mesh, materials: Materials) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-element (E, nu, rho) arrays from one material or a mapping block name -> material."""
    if isinstance(materials, Material):
        table = [materials] * len(mesh.block_names)
    else:
        missing = [b for b in mesh.block_names if b not in materials]
        if missing:
            raise InputError("no material given for this volume block", mesh.source, missing[0])
        table = [materials[b] for b in mesh.block_names]
    props = np.array([(m.E, m.nu, m.rho) for m in table])[mesh.cell_blocks]
    return props[:, 0], props[:, 1], props[:, 2]


def element_chunks(mesh: Mesh, desc: str, progress: bool):
    starts = range(0, mesh.n_elements, CHUNK)
    for start in progress_bar(starts, desc=desc, unit="chunk", enabled=progress):
        yield np.arange(start, min(start + CHUNK, mesh.n_elements))


def element_stiffness(mesh: Mesh, elements: np.ndarray, lam: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Element stiffness blocks Ke[e, a, b, i, j] (N/m) of isotropic elasticity, in numpy.

    Assembly uses the compiled :func:`fe.kernels.scatter_isotropic_stiffness`; this vectorised
    form of the same integral is kept for single elements and as its independent check.

    K_ab,ij = int( lam dNa/dx_i dNb/dx_j + mu dNa/dx_j dNb/dx_i + mu delta_ij grad Na . grad Nb ) dV
    """
    rule = mesh.element.stiffness_rule
    det, grad = element_geometry(mesh, elements, rule.points)
    w = det * rule.weights  # (e, q)
    # each term straight into the (e, a, b, i, j) layout the scatter wants: no transposed copies
    Ke = np.einsum("eqai,eqbj->eabij", grad * (w * lam[:, None])[:, :, None, None], grad)
    grad_mu = grad * (w * mu[:, None])[:, :, None, None]
    Ke += np.einsum("eqaj,eqbi->eabij", grad_mu, grad)
    dot = np.einsum("eqak,eqbk->eab", grad_mu, grad)
    for i in range(3):
        Ke[..., i, i] += dot
    return Ke


def element_scalar_mass(mesh: Mesh, elements: np.ndarray, rho: np.ndarray, det: np.ndarray | None = None) -> np.ndarray:
    """Scalar consistent element mass M_s[e, a, b] = int rho Na Nb dV, kg (``det``: the Jacobian
    determinants at the mass rule's points, (e, q), if the caller has them)."""
    rule = mesh.element.mass_rule
    if det is None:
        det, _ = element_geometry(mesh, elements, rule.points, gradients=False)
    N = mesh.element.shape(rule.points)  # (q, n)
    n = N.shape[1]
    w = det * rule.weights * rho[:, None]  # (e, q)
    # einsum, not a BLAS product: BLAS kernels change their summation with the thread count
    return np.einsum("eq,qk->ek", w, (N[:, :, None] * N[:, None, :]).reshape(len(N), n * n)).reshape(-1, n, n)


def _hrz_diagonal(Me: np.ndarray) -> np.ndarray:
    """Each element's consistent diagonal scaled to the element's mass (e, n), kg."""
    diag = np.einsum("eaa->ea", Me).copy()
    diag *= (Me.sum(axis=(1, 2)) / diag.sum(axis=1))[:, None]
    return diag


def assemble_stiffness(
    mesh: Mesh, materials: Materials, pattern: NodePattern | None = None, progress: bool = False
) -> sp.csr_matrix:
    """Global stiffness matrix K, shape (3N, 3N), N/m, CSR with sorted indices."""
    pattern = pattern or node_pattern(mesh)
    E, nu, _ = element_materials(mesh, materials)
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    blocks = np.zeros((pattern.nnz, 9))
    rule = mesh.element.stiffness_rule
    for el in element_chunks(mesh, "stiffness", progress):
        det, grad = element_geometry(mesh, el, rule.points)
        scatter_isotropic_stiffness(mesh.cells[el], grad, det * rule.weights, lam[el], mu[el],
                                    pattern.indptr, pattern.indices, blocks)
    bsr = sp.bsr_matrix(
        (blocks.reshape(-1, 3, 3), pattern.indices, pattern.indptr), shape=(mesh.n_dofs,) * 2
    )
    del blocks
    K = bsr.tocsr()
    K.has_sorted_indices = True
    return K


def assemble_scalar_mass(
    mesh: Mesh, materials: Materials, pattern: NodePattern | None = None, progress: bool = False
) -> sp.csr_matrix:
    """Scalar consistent mass M_s, shape (N, N), kg, with M = M_s (x) I3."""
    return _assemble_mass(mesh, materials, pattern, progress)[0]


def _assemble_mass(mesh: Mesh, materials: Materials, pattern: NodePattern | None, progress: bool):
    """(M_s, mass properties, HRZ lumped mass per node (N,)) in one pass over the elements: the
    properties and the lumped masses come from the same Jacobians and element masses (at
    958 k DOF they took 5.3 and 4-7 s as passes of their own)."""
    from .mass_properties import element_moments, from_moments  # (that module uses this one)

    pattern = pattern or node_pattern(mesh)
    _, _, rho = element_materials(mesh, materials)
    rule = mesh.element.mass_rule
    N = mesh.element.shape(rule.points)  # (q, n)
    data = np.zeros(pattern.nnz)
    nodal = np.zeros(mesh.n_nodes)
    totals = [0.0, 0.0, np.zeros(3), np.zeros((3, 3))]
    for el in element_chunks(mesh, "mass", progress):
        det, _ = element_geometry(mesh, el, rule.points, gradients=False)
        cells = mesh.cells[el]
        Me = element_scalar_mass(mesh, el, rho[el], det)
        scatter_scalar(cells, Me, pattern.indptr, pattern.indices, data)
        nodal += np.bincount(cells.ravel(), weights=_hrz_diagonal(Me).ravel(), minlength=mesh.n_nodes)
        x = np.einsum("qn,eni->eqi", N, mesh.nodes[cells])
        for i, part in enumerate(element_moments(x, det * rule.weights, rho[el])):
            totals[i] = totals[i] + part
    Ms = sp.csr_matrix((data, pattern.indices, pattern.indptr), shape=(mesh.n_nodes,) * 2)
    return Ms, from_moments(*totals), nodal


def expand_to_dofs(scalar: sp.csr_matrix) -> sp.csr_matrix:
    """A scalar node-pair matrix S (N, N) as S (x) I3 (3N, 3N), node-interleaved, CSR."""
    S = scalar.tocsr()
    n = S.shape[0]
    per_row = np.diff(S.indptr)
    dof_row_len = np.repeat(per_row, 3)
    indptr = np.zeros(3 * n + 1, dtype=np.int64)
    np.cumsum(dof_row_len, out=indptr[1:])
    dof_row = np.repeat(np.arange(3 * n), dof_row_len)
    entry = S.indptr[dof_row // 3] + (np.arange(indptr[-1]) - indptr[dof_row])
    indices = (3 * S.indices[entry] + dof_row % 3).astype(S.indices.dtype)
    out = sp.csr_matrix((S.data[entry], indices, indptr), shape=(3 * n, 3 * n))
    out.has_sorted_indices = True
    return out


def lumped_mass(mesh: Mesh, materials: Materials) -> np.ndarray:
    """HRZ lumped mass per DOF, shape (3N,), kg.

    Each element's consistent diagonal is scaled to the element mass (Hinton, Rock and Zienkiewicz),
    which keeps every nodal mass positive for Tet10, unlike row summing. (:func:`assemble` makes
    the same along with the mass matrix: ``FEModel.lumped_nodal_mass``.)
    """
    _, _, rho = element_materials(mesh, materials)
    nodal = np.zeros(mesh.n_nodes)
    for el in element_chunks(mesh, "lumped mass", False):
        diag = _hrz_diagonal(element_scalar_mass(mesh, el, rho[el]))
        nodal += np.bincount(mesh.cells[el].ravel(), weights=diag.ravel(), minlength=mesh.n_nodes)
    return np.repeat(nodal, 3)


@dataclass(frozen=True, eq=False)
class FEModel:
    """Assembled matrices of a mesh.

    Attributes
    ----------
    mesh : Mesh
    K : csr_matrix, shape (3N, 3N)
        Stiffness, N/m.
    M : csr_matrix, shape (3N, 3N)
        Consistent mass, kg (M = scalar_mass (x) I3), expanded from ``scalar_mass`` at first use
        and kept from then on. A step that needs it only once (the reduction's coupling) takes
        :meth:`expanded_mass` instead, so that it is not held for the rest of a run (0.9 GB at
        1 M DOF).
    scalar_mass : csr_matrix, shape (N, N)
        M_s, kg; the rotating-body operators are built from it.
    properties : MassProperties or None
        Mass, centre of mass and inertia integrated with M_s (:func:`assemble` sets it).
    lumped_nodal_mass : ndarray, shape (N,), or None
        HRZ lumped mass per node, kg (:func:`lumped_mass` per node; :func:`assemble` sets it).
    pattern : NodePattern or None
        The node-pair pattern K and M_s were assembled on (:func:`assemble` sets it; it shares
        M_s's index arrays), for further node-pair matrices of the same mesh (a geometric
        stiffness) without a second pass over the elements (1.0 s at 1.1 M DOF).
    """

    mesh: Mesh
    K: sp.csr_matrix
    scalar_mass: sp.csr_matrix
    properties: "MassProperties | None" = None
    lumped_nodal_mass: np.ndarray | None = None
    pattern: NodePattern | None = None

    @functools.cached_property
    def M(self) -> sp.csr_matrix:
        return expand_to_dofs(self.scalar_mass)

    def expanded_mass(self) -> sp.csr_matrix:
        """M: the kept one if it has been made, else a new one that this object does not keep."""
        kept = self.__dict__.get("M")
        return kept if kept is not None else expand_to_dofs(self.scalar_mass)


def assemble(mesh: Mesh, materials: Materials, progress: bool = False) -> FEModel:
    """Stiffness and consistent mass of ``mesh`` (one verb for the common case)."""
    pattern = node_pattern(mesh)
    K = assemble_stiffness(mesh, materials, pattern, progress)
    Ms, properties, lumped = _assemble_mass(mesh, materials, pattern, progress)
    return FEModel(mesh, K, Ms, properties, lumped, pattern)
