"""Interfaces: where the multibody model connects to the body, and the coupled model they make.

Three kinds, all eliminated by one transformation u = T q of the full node-interleaved DOFs u:

- **RBE2 (rigid)**: a master node with six DOFs (u_x, u_y, u_z, theta_x, theta_y, theta_z) at a
  reference point carries its slave nodes rigidly, u_s = u_m + theta_m x (x_s - x_m). The slave
  DOFs leave q; the six master DOFs are appended. It stiffens the surface it holds.
- **RBE3 (distributing)**: the master moves with the weighted average motion of its slaves. A
  master force F and moment M are spread over the slaves as statically equivalent nodal forces
  f_i = w_i (F / sum w + b x rho_i), b = J^-1 (M - rbar x F), with rho_i = x_i - x_c about the
  weighted centroid x_c, rbar = x_c - x_m and J = sum w_i (|rho_i|^2 I - rho_i rho_i^T); by virtual
  work the master motion is u_m = D^T u_s with D that distribution. It adds no stiffness. The
  constraint u_m = D^T u_s is eliminated by expressing six slave DOFs (the best conditioned ones,
  by pivoted QR) through the master and the other slaves.
- **Node set (raw)**: every DOF of the listed nodes is an interface DOF (as with the 261 master
  nodes of seed 001, or a tread ring that a moving contact force is interpolated on).

The interface DOFs of each interface, in q, are what Craig-Bampton holds and what the
inertia-relief attachment modes load.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from fe.mass_properties import rigid_body_modes
from fe.mesh import Mesh
from fe.rotating import skew
from fe.solvers.ordering import locality_order, permute_symmetric
from fe.solvers.products import CoupledMatrix, block_product
from wheelflex.errors import InputError

KINDS = ("rbe2", "rbe3", "nodes")
#: eliminated DOFs up to which their block A_dd of the coupled parts is held dense (an RBE3 has
#: six; an RBE2 on a journal thousands, which couple only their neighbours)
DENSE_DEPENDENT_LIMIT = 600


@dataclass(frozen=True, eq=False)
class Interface:
    """A named interface.

    Attributes
    ----------
    name : str
        Its name in the flexible-body file.
    kind : str
        'rbe2', 'rbe3' or 'nodes'.
    nodes : ndarray of int, shape (s,)
        The slave nodes (for 'nodes': the interface nodes themselves), sorted.
    point : ndarray, shape (3,)
        Master point, m (for 'nodes': the centroid of the nodes, for reference only).
    weights : ndarray, shape (s,)
        RBE3 weights (tributary area, m^2, or any positive numbers); ones for the other kinds.
    group : str
        The mesh group it was made from ('' if given as nodes).
    """

    name: str
    kind: str
    nodes: np.ndarray
    point: np.ndarray
    weights: np.ndarray
    group: str = ""

    @property
    def n_dofs(self) -> int:
        """Interface DOFs it contributes: six for a master node, three per node for a node set."""
        return 3 * self.nodes.size if self.kind == "nodes" else 6


def _make(name: str, kind: str, nodes: np.ndarray, coordinates: np.ndarray, point, weights, group: str) -> Interface:
    if kind not in KINDS:
        raise InputError(f"unknown kind {kind!r} (one of {', '.join(KINDS)})", "interface", name)
    nodes = np.asarray(nodes, dtype=np.int64)
    order = np.argsort(nodes)
    nodes = nodes[order]
    if nodes.size == 0:
        raise InputError("the interface has no nodes", "interface", name)
    if np.any(np.diff(nodes) == 0):
        raise InputError("a node is listed twice", "interface", name)
    w = np.ones(nodes.size) if weights is None else np.asarray(weights, dtype=float)[order]
    if w.shape != nodes.shape or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError("weights must be positive, one per node", "interface", name)
    x = np.asarray(coordinates, dtype=float)[nodes]
    centroid = (w @ x) / w.sum()
    master = centroid if point is None else np.asarray(point, dtype=float).reshape(3)
    return Interface(name, kind, nodes, master, w, group)


def rigid_interface(name: str, nodes: np.ndarray, coordinates: np.ndarray, point: np.ndarray | None = None) -> Interface:
    """An RBE2 interface on ``nodes``; the master sits at ``point`` or, by default, their centroid."""
    return _make(name, "rbe2", nodes, coordinates, point, None, "")


def distributing_interface(
    name: str,
    nodes: np.ndarray,
    coordinates: np.ndarray,
    weights: np.ndarray | None = None,
    point: np.ndarray | None = None,
) -> Interface:
    """An RBE3 interface on ``nodes`` with ``weights`` (default equal); master at ``point`` or the
    weighted centroid."""
    return _make(name, "rbe3", nodes, coordinates, point, weights, "")


def node_set_interface(name: str, nodes: np.ndarray, coordinates: np.ndarray) -> Interface:
    """A raw node-set interface: all three DOFs of every node are interface DOFs."""
    return _make(name, "nodes", nodes, coordinates, None, None, "")


def surface_weights(mesh: Mesh, group: str) -> tuple[np.ndarray, np.ndarray]:
    """Tributary areas of the nodes of a surface group, m^2.

    A six-node triangle is split into its four corner/mid-edge sub-triangles and each sub-triangle's
    area is shared equally by its three nodes (corners get A/12, mid-edge nodes A/4), so every node
    of the surface carries weight and the weights sum to the (piecewise flat) area.

    Returns
    -------
    nodes : ndarray of int, shape (s,)
    weights : ndarray, shape (s,)
    """
    mesh.group_nodes(group)  # an unknown or empty group is named as such
    if group not in mesh.facet_groups or len(mesh.facet_groups[group]) == 0:
        raise InputError("not a surface group with faces (an RBE3 needs a surface)", mesh.source, group)
    tri = np.asarray(mesh.facet_groups[group])
    if tri.shape[1] == 6:
        a, b, c, ab, bc, ca = tri.T
        tri = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    x = mesh.nodes
    area = 0.5 * np.linalg.norm(np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]]), axis=1)
    weights = np.bincount(tri.ravel(), np.repeat(area / 3.0, 3), minlength=mesh.n_nodes)
    nodes = np.unique(tri)
    return nodes, weights[nodes]


def mesh_interface(mesh: Mesh, name: str, group: str, kind: str, point: np.ndarray | None = None) -> Interface:
    """An interface on a mesh group: RBE3 with tributary-area weights, RBE2 or a node set."""
    if kind == "rbe3":
        nodes, weights = surface_weights(mesh, group)
    else:
        nodes, weights = mesh.group_nodes(group), None
    return _make(name, kind, nodes, mesh.nodes, point, weights, group)


def parse_interface(text: str, mesh: Mesh) -> Interface:
    """``NAME:GROUP:KIND`` (KIND rbe2, rbe3 or nodes; ``NAME:GROUP`` means rbe3) as on the command line."""
    parts = text.split(":")
    if len(parts) == 2:
        parts.append("rbe3")
    if len(parts) != 3 or not all(parts):
        raise InputError(f"expected NAME:GROUP:rbe2|rbe3|nodes, got {text!r}", "--interface", text)
    name, group, kind = parts
    if kind not in KINDS:
        raise InputError(f"unknown kind {kind!r} (one of {', '.join(KINDS)})", "--interface", text)
    return mesh_interface(mesh, name, group, kind)


def distribution(itf: Interface, coordinates: np.ndarray) -> np.ndarray:
    """Nodal forces of unit master loads, shape (3s, 6): column k is the slave load of master load k.

    For RBE2 this is the rigid transformation's transpose (the slaves see the master load's rigid
    equivalent); for RBE3 the weighted statically equivalent distribution of the module docstring.
    Its transpose maps slave displacements to the master's for RBE3.
    """
    r = np.asarray(coordinates, dtype=float)[itf.nodes] - itf.point
    s = itf.nodes.size
    if itf.kind == "rbe2":
        D = np.zeros((3 * s, 6))
        for i in range(s):
            D[3 * i:3 * i + 3] = np.hstack([np.eye(3), -skew(r[i])])
        return D
    if itf.kind != "rbe3":
        raise ValueError("a node set has no master")
    w = itf.weights
    wsum = w.sum()
    rbar = (w @ r) / wsum
    rho = r - rbar
    J = np.sum(w[:, None, None] * ((rho * rho).sum(axis=1)[:, None, None] * np.eye(3) - rho[:, :, None] * rho[:, None, :]),
               axis=0)
    eig = np.linalg.eigvalsh(J)
    if eig[0] <= 1e-10 * max(eig[-1], 1e-300):
        raise InputError("the nodes are collinear or coincident, so they cannot carry a moment", "interface", itf.name)
    Jinv = np.linalg.inv(J)
    D = np.zeros((3 * s, 6))
    for i in range(s):
        rt = skew(rho[i])
        D[3 * i:3 * i + 3, :3] = w[i] * (np.eye(3) / wsum + rt @ Jinv @ skew(rbar))
        D[3 * i:3 * i + 3, 3:] = -w[i] * rt @ Jinv
    return D


@dataclass(frozen=True, eq=False)
class CoupledModel:
    """The full model with its interfaces eliminated: u = T q.

    Attributes
    ----------
    T : sparse (3N, nq)
        Full DOFs from the coupled ones.
    stiffness, mass : CoupledMatrix (nq, nq)
        T^T K T and T^T M T as their parts (products, diagonal); ``K`` and ``M`` are their sums
        as CSR matrices, formed at the first use and kept (1.3 and 0.65 GB at 1.1 M DOF with two
        RBE3 journals): for what needs a matrix (a factor, Craig-Bampton's submatrices).
    interface_dofs : dict str -> ndarray of int
        Each interface's DOFs in q, in its order (six master DOFs, or x, y, z of each node).
    interfaces : tuple of Interface
    T_inverse : sparse (nq, 3N) or None
        q from the full DOFs, where T is invertible: without RBE2 interfaces (an RBE3 and a node
        set only renumber the full DOFs, the master's six standing for six of the slaves'), q is
        u off the eliminated DOFs and each master's u_m = D^T u_s. Then K = T^T K_full T is a
        change of variables of the full stiffness, and a solve with K one with K_full
        (:class:`reduction.inertia_relief.InertiaRelief` factors K_full, which lacks the dense
        slave-to-slave blocks an RBE3 puts into K). None with an RBE2 interface.
    """

    T: sp.csr_matrix
    stiffness: CoupledMatrix
    mass: CoupledMatrix
    interface_dofs: dict[str, np.ndarray]
    interfaces: tuple[Interface, ...]
    free_dofs: np.ndarray  # full DOF of each of the first len(free_dofs) entries of q
    T_inverse: sp.csr_matrix | None = None

    @functools.cached_property
    def K(self) -> sp.csr_matrix:
        """T^T K T as a CSR matrix (its products are ``stiffness``'s)."""
        return self.stiffness.tocsr()

    @functools.cached_property
    def M(self) -> sp.csr_matrix:
        """T^T M T as a CSR matrix (its products are ``mass``'s)."""
        return self.mass.tocsr()

    @property
    def n_dofs(self) -> int:
        """nq, the coupled DOFs."""
        return int(self.T.shape[1])

    def rigid_modes(self, coordinates: np.ndarray, origin: np.ndarray = np.zeros(3)) -> np.ndarray:
        """The six rigid-body motions about ``origin`` in q, shape (nq, 6): translations x, y, z,
        then rotations about x, y, z (unit, m and rad)."""
        R = np.zeros((self.T.shape[1], 6))
        R[:self.free_dofs.size] = rigid_body_modes(np.asarray(coordinates, dtype=float), origin)[self.free_dofs]
        for itf in self.interfaces:
            if itf.kind == "nodes":
                continue
            m = self.interface_dofs[itf.name]
            R[m[:3]] = rigid_body_modes(itf.point[None, :], origin)  # the master point's translation
            R[m[3:], 3:] = np.eye(3)  # and its rotation
        return R

    def support(self, coordinates: np.ndarray) -> np.ndarray:
        """A statically determinate (3-2-1) support in q, on nodes that kept all three DOFs."""
        from .inertia_relief import statically_determinate_support

        n_free = self.free_dofs.size
        node = self.free_dofs // 3
        whole = np.flatnonzero(np.bincount(node, minlength=coordinates.shape[0]) == 3)
        local = statically_determinate_support(np.asarray(coordinates)[whole])
        full = 3 * whole[local // 3] + local % 3
        q_of = np.full(3 * coordinates.shape[0], -1)
        q_of[self.free_dofs] = np.arange(n_free)
        return q_of[full]

    def node_order(self, n_nodes: int) -> np.ndarray:
        """The mesh's nodes in the order q meets them (its first DOF of each), then the nodes q
        holds no DOF of (RBE2 slaves): a permutation of the nodes that keeps q's locality (a
        banded order where the mesh's is scattered), for products over node-interleaved blocks."""
        node = self.free_dofs // 3
        seen = np.zeros(n_nodes, dtype=bool)
        # the first DOF of each node in q's order (np.unique's first occurrences, kept in order)
        _, where = np.unique(node, return_index=True)
        first_in_q = node[np.sort(where)]
        seen[first_in_q] = True
        return np.concatenate([first_in_q, np.flatnonzero(~seen)])

    @property
    def all_interface_dofs(self) -> np.ndarray:
        """Every interface DOF in q, interface by interface."""
        if not self.interface_dofs:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate(list(self.interface_dofs.values()))


def couple(K: sp.spmatrix, M: sp.spmatrix, coordinates: np.ndarray, interfaces: list[Interface]) -> CoupledModel:
    """Eliminate the interfaces' dependent DOFs; master DOFs are appended after the node DOFs.

    Parameters
    ----------
    K, M : sparse (3N, 3N)
        Full stiffness and mass, node-interleaved DOFs.
    coordinates : ndarray (N, 3)
        Node coordinates, m.
    interfaces
        Interfaces that share no node.
    """
    n_nodes = coordinates.shape[0]
    names = [itf.name for itf in interfaces]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError("two interfaces have this name", "interface", dup)
    owner = np.full(n_nodes, -1)
    for k, itf in enumerate(interfaces):
        if itf.nodes[-1] >= n_nodes:
            raise InputError(f"node {itf.nodes[-1]} is not in the mesh ({n_nodes} nodes)", "interface", itf.name)
        taken = owner[itf.nodes] >= 0
        if np.any(taken):
            other = interfaces[int(owner[itf.nodes][taken][0])]
            raise InputError(f"shares {int(taken.sum())} nodes with interface {other.name!r} (groups {other.group or 'nodes'} "
                             f"and {itf.group or 'nodes'}); interfaces may not overlap", "--interface", itf.name)
        owner[itf.nodes] = k
    # which full DOFs stay independent: all but RBE2 slaves and the six dependent DOFs of each RBE3
    independent = np.ones(3 * n_nodes, dtype=bool)
    dependent: dict[int, np.ndarray] = {}
    distributions: dict[int, np.ndarray] = {}
    for k, itf in enumerate(interfaces):
        slave_dofs = (3 * itf.nodes[:, None] + np.arange(3)).ravel()
        if itf.kind == "rbe2":
            independent[slave_dofs] = False
        elif itf.kind == "rbe3":
            D = distribution(itf, coordinates)
            _, R, piv = sla.qr(D.T, mode="economic", pivoting=True)
            if abs(R[5, 5]) < 1e-8 * abs(R[0, 0]):
                raise InputError("the nodes cannot define a master motion (degenerate set)", "interface", itf.name)
            dependent[k] = piv[:6]
            distributions[k] = D
            independent[slave_dofs[piv[:6]]] = False
    # q numbers first the DOFs of the nodes that keep all three, node by node, then those left of
    # the nodes that lost some to an RBE3 (six per interface), then the masters: K and M in q stay
    # made of whole 3 x 3 node blocks, the form PARDISO factors fastest (fe.solvers.linear), where
    # numbering the DOFs in their full order shifted every node after an RBE3's first dependent
    # DOF off the blocks (a 958 k-DOF wheelset's coupled K then filled its blocks to 1.4x). The
    # whole nodes come in a banded order where the mesh's is scattered (fe.solvers.ordering): every
    # product with K and M in q, and the reduction is full of them, then reads nearby rows
    whole_node = independent.reshape(-1, 3).all(axis=1)
    order = locality_order(K) if K.shape[0] == 3 * n_nodes else None
    nodes = np.flatnonzero(whole_node) if order is None else order[0::3] // 3
    nodes = nodes[whole_node[nodes]]
    whole = np.repeat(whole_node, 3)
    free = np.concatenate([(3 * nodes[:, None] + np.arange(3)).ravel(), np.flatnonzero(independent & ~whole)])
    n_q = free.size
    q_of = np.full(3 * n_nodes, -1)
    q_of[free] = np.arange(n_q)
    rows, cols, vals = [free], [np.arange(n_q)], [np.ones(n_q)]
    # T's inverse where it has one (no RBE2): q_f = u_f, and each RBE3 master's q_m = D^T u_s over
    # all its slave DOFs, the eliminated ones included (T_inverse T = I as W_d u_d = q_m - W_o u_o)
    invertible = all(itf.kind != "rbe2" for itf in interfaces)
    inv_rows, inv_cols, inv_vals = [np.arange(n_q)], [free], [np.ones(n_q)]
    interface_dofs: dict[str, np.ndarray] = {}
    next_master = n_q
    for k, itf in enumerate(interfaces):
        slave_dofs = (3 * itf.nodes[:, None] + np.arange(3)).ravel()
        if itf.kind == "nodes":
            interface_dofs[itf.name] = q_of[slave_dofs]
            continue
        master = np.arange(next_master, next_master + 6)
        next_master += 6
        interface_dofs[itf.name] = master
        if itf.kind == "rbe2":
            for i, s in enumerate(itf.nodes):
                block = np.hstack([np.eye(3), -skew(coordinates[s] - itf.point)])  # u_s = [I, -r~] q_m
                r_idx, c_idx = np.nonzero(block)
                rows.append(3 * s + r_idx)
                cols.append(master[c_idx])
                vals.append(block[r_idx, c_idx])
        else:
            # u_m = W u_s with W = D^T; W_d u_d + W_o u_o = u_m  ->  u_d = W_d^-1 (u_m - W_o u_o)
            W = distributions[k].T
            d = dependent[k]
            o = np.setdiff1d(np.arange(W.shape[1]), d)
            Wd_inv = np.linalg.inv(W[:, d])
            to_master = Wd_inv
            to_others = -Wd_inv @ W[:, o]
            for j, dof in enumerate(slave_dofs[d]):
                rows += [np.full(6, dof), np.full(o.size, dof)]
                cols += [master, q_of[slave_dofs[o]]]
                vals += [to_master[j], to_others[j]]
            inv_rows.append(np.repeat(master, W.shape[1]))
            inv_cols.append(np.tile(slave_dofs, 6))
            inv_vals.append(W.ravel())
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * n_nodes, next_master))
    T_inverse = None
    if invertible:
        T_inverse = sp.csr_matrix((np.concatenate(inv_vals), (np.concatenate(inv_rows), np.concatenate(inv_cols))),
                                  shape=(next_master, 3 * n_nodes))
    # (each product, the stiffness's in block form, is made at its first use and kept: the
    # reduction multiplies the coupled K by tall blocks in several steps, after the free-free
    # search, which multiplies by M only)
    return CoupledModel(T, _congruent(K, T, free, node_blocks=True), _congruent(M, T, free),
                        interface_dofs, tuple(interfaces), free, T_inverse)


def _congruent(A: sp.spmatrix, T: sp.csr_matrix, free: np.ndarray, node_blocks: bool = False) -> CoupledMatrix:
    """T^T A T for a symmetric A and a T whose rows at the DOFs ``free`` are unit vectors onto the
    first len(free) coupled DOFs, in order, and whose other rows E, those of the eliminated DOFs
    (d), hold the interface couplings: A_ff, widened, plus E^T A_df, its transpose A_fd E, and
    E^T A_dd E, which involve only the few eliminated DOFs; kept as those parts
    (:class:`fe.solvers.products.CoupledMatrix`, whose ``tocsr`` sums them). A_ff is taken in q's
    order by one compiled selection (:func:`fe.solvers.ordering.permute_symmetric`, about 0.7 s
    for the K of a 958 k-DOF wheelset, where scipy's row and then column selections made a copy of
    nearly all of A between them).

    The parts' product (A_ff, and the couplings' low-rank terms) is also the faster: a 32-column
    product of a wheelset's M took 0.22-0.30 s against 0.48-0.65 s as one CSR matrix (958 k DOF,
    alternated in one process). ``node_blocks``: A is made of node blocks (a stiffness)."""
    A = sp.csr_matrix(A)
    n = T.shape[1]
    is_eliminated = np.ones(A.shape[0], dtype=bool)
    is_eliminated[free] = False
    eliminated = np.flatnonzero(is_eliminated)

    def widened(B: sp.csr_matrix, rows: int) -> sp.csr_matrix:
        # the same entries in a (rows, n) matrix: rows and columns beyond B's are empty
        B = sp.csr_matrix(B)
        indptr = np.concatenate([B.indptr, np.full(rows - B.shape[0], B.indptr[-1], dtype=B.indptr.dtype)])
        return sp.csr_matrix((B.data, B.indices, indptr), shape=(rows, n))

    square = widened(permute_symmetric(A, free), n)
    rows_eliminated = A[eliminated]
    coupling = widened(rows_eliminated[:, free], eliminated.size)  # A_df
    dependent = rows_eliminated[:, eliminated]  # A_dd
    # (dense where small, an RBE3's 6 x 6 per interface; an RBE2's, thousands of DOFs, stays sparse)
    D = dependent.toarray() if eliminated.size <= DENSE_DEPENDENT_LIMIT else dependent
    return CoupledMatrix(square, T[eliminated], coupling, D, node_blocks=node_blocks)
