"""Rigid (RBE2) interfaces: a master node with six DOFs that carries a surface group rigidly.

Each slave node s of an RBE2 interface with master point x_m moves as
u_s = u_m + theta_m x (x_s - x_m), so the full displacement is u = T q with q the DOFs of every
node that is not a slave, followed by the six master DOFs (u_x, u_y, u_z, theta_x, theta_y,
theta_z) of each interface. K and M of the coupled model are T^T K T and T^T M T, and the master
DOFs are what Craig-Bampton keeps as interface DOFs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fe.rotating import skew
from wheelflex.errors import InputError


@dataclass(frozen=True, eq=False)
class RigidInterface:
    """A named RBE2 coupling: ``nodes`` (slave node indices) carried by a master at ``point`` (m)."""

    name: str
    nodes: np.ndarray
    point: np.ndarray


def rigid_interface(name: str, nodes: np.ndarray, coordinates: np.ndarray, point: np.ndarray | None = None) -> RigidInterface:
    """An RBE2 interface on ``nodes``; the master sits at ``point`` or, by default, their centroid."""
    nodes = np.unique(np.asarray(nodes, dtype=np.int64))
    if nodes.size == 0:
        raise InputError("the interface has no nodes", "interface", name)
    master = np.mean(coordinates[nodes], axis=0) if point is None else np.asarray(point, dtype=float)
    return RigidInterface(name, nodes, master)


@dataclass(frozen=True, eq=False)
class CoupledModel:
    """The full model with its RBE2 interfaces eliminated: u = T q."""

    T: sp.csr_matrix
    K: sp.csr_matrix
    M: sp.csr_matrix
    master_dofs: dict[str, np.ndarray]  # interface name -> its six DOFs in q


def couple(K: sp.spmatrix, M: sp.spmatrix, coordinates: np.ndarray, interfaces: list[RigidInterface]) -> CoupledModel:
    """Eliminate the slave DOFs of rigid interfaces; the master DOFs are appended to the free ones.

    Parameters
    ----------
    K, M : sparse (3N, 3N)
        Full stiffness and mass, node-interleaved DOFs.
    coordinates : ndarray (N, 3)
        Node coordinates, m.
    interfaces
        Non-overlapping RBE2 interfaces.
    """
    n_nodes = coordinates.shape[0]
    owner = np.full(n_nodes, -1)
    for k, itf in enumerate(interfaces):
        if np.any(owner[itf.nodes] >= 0):
            other = interfaces[int(owner[itf.nodes][owner[itf.nodes] >= 0][0])].name
            raise InputError(f"shares nodes with interface {other}", "interface", itf.name)
        owner[itf.nodes] = k
    free_nodes = np.flatnonzero(owner < 0)
    n_free = 3 * free_nodes.size
    rows, cols, vals = [], [], []
    free_dofs = (3 * free_nodes[:, None] + np.arange(3)).ravel()
    rows.append(free_dofs)
    cols.append(np.arange(n_free))
    vals.append(np.ones(n_free))
    master_dofs = {}
    for k, itf in enumerate(interfaces):
        m0 = n_free + 6 * k
        master_dofs[itf.name] = np.arange(m0, m0 + 6)
        for s in itf.nodes:
            block = np.hstack([np.eye(3), -skew(coordinates[s] - itf.point)])  # u_s = [I, -r~] q_m
            r_idx, c_idx = np.nonzero(block)
            rows.append(3 * s + r_idx)
            cols.append(m0 + c_idx)
            vals.append(block[r_idx, c_idx])
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * n_nodes, n_free + 6 * len(interfaces)))
    Kc = (T.T @ sp.csr_matrix(K) @ T).tocsr()
    Mc = (T.T @ sp.csr_matrix(M) @ T).tocsr()
    return CoupledModel(T, Kc, Mc, master_dofs)
