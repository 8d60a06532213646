"""Exudyn export: the reduced body as ``exudyn.FEM.ObjectFFRFreducedOrderInterface.SaveToFile``
writes it (HDF5 mode), so that ``ObjectFFRFreducedOrderInterface().LoadFromFile(PATH)`` and then
``AddObjectFFRFreducedOrder(mbs, ...)`` put our body into an Exudyn model.

Exudyn computes its floating-frame terms from the full mass matrix and the mode basis at every node
(Zwölfer & Gerstmayr's nodal-based FFRF). We write the same terms from our mass invariants, which
were computed from the full consistent mass at reduction time, so nothing is lost by storing the
basis at fewer nodes. With M = M_s (x) I3, phi_j the elastic vectors, x the reference positions and
S, P, Ct, Cr as in ``reduction/invariants.py``:

==========================  ==========  =========================================================
Exudyn key                  shape       value
==========================  ==========  =========================================================
``totalMass``, ``Mtt``      (), (3, 3)  m, m I
``chiU``                    (3,)        centre of mass
``inertiaLocal``            (3, 3)      int rho x~^T x~ dV: the inertia tensor about the origin
``mPhitTPsi``               (3, m)      Ct
``mXRefTildePsi``           (3, m)      int rho x~^T phi_j = -Cr
``mPhitTPsiTilde``          (3, 3m)     block j: int rho phi~_j = skew(Ct_j)
``mXRefTildePsiTilde``      (3, 3m)     block j: int rho x~^T phi~_j = tr(S_j) I - S_j^T
``mPsiTildePsi``            (3m, m)     row 3j + k, column i: int rho (phi_i x phi_j)_k = Ge[i, j, k] / 2
``mPsiTildePsiTilde``       (3m, 3m)    block (i, j): int rho phi~_i^T phi~_j = tr(P_ij) I - P_ij^T
``massMatrixReduced``       (m, m)      the modal mass; ``stiffnessMatrixReduced`` the modal stiffness
==========================  ==========  =========================================================

The nodes Exudyn gets (``xRef``, ``modeBasis``) are every FE node when the body was reduced with
``--full-field``, otherwise the display surface nodes (rolling-circle nodes with their exact
double-precision shapes). Markers on interfaces are made on those nodes; the file's
``wheelflexNodeIds`` gives the FE id of each. Exudyn takes damping as Rayleigh factors in
``AddObjectFFRFreducedOrder``, not from the file, so the body's modal damping is not exported.
Stress modes are exported (``postProcessingModes``, Exudyn's order xx, yy, zz, yz, xz, xy, our
order too) only with ``--full-field``, where they exist at every node.

With ``--full`` (a body reduced with ``--full-field``) the whole FE model goes out too, as
``exudyn.FEM.FEMinterface.SaveToFile`` writes it (file version 4): ``nodes/Position``, the volume
elements (``Tet10`` in meshio/VTK = Abaqus C3D10 node order, or ``Tet4``), the display ``surface``,
the consistent ``massMatrix`` M_s (x) I3 and ``stiffnessMatrix`` as CSR, the ``modeBasis`` (elastic
vectors at every node, type ``NormalModes``), ``eigenValues`` (omega^2) and the stress modes as
``postProcessingModes``. ``FEMinterface().LoadFromFile(PATH)`` then gives Exudyn the model it would
have built itself, for its own reduction or ``ObjectFFRFreducedOrderInterface(fem)``.

The files are plain HDF5 with Exudyn's ``datatype`` attributes (as ``exudyn.advancedUtilities
.SaveDictToHDF5`` writes them): no pickle, and writing it does not need Exudyn installed.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from wheelflex.errors import InputError
from wheelflex.io import atomic_path

from .body_file import FlexibleBody, inertia_about_origin
from .nodes import export_nodes

#: Exudyn's rigid-body node types the export can name, with their number of rotation coordinates.
ROTATION_NODE_TYPES = {
    "euler-parameters": ("NodeType.RotationEulerParameters", 4),
    "rotation-vector": ("NodeType.RotationRotationVector", 3),
    "rxyz": ("NodeType.RotationRxyz", 3),
}


def skew_blocks(vectors: np.ndarray) -> np.ndarray:
    """(3, m) vectors -> (3, 3m): block j is the skew matrix of column j."""
    v = np.asarray(vectors, dtype=float)
    m = v.shape[1]
    out = np.zeros((3, 3, m))
    out[0, 1], out[0, 2] = -v[2], v[1]
    out[1, 0], out[1, 2] = v[2], -v[0]
    out[2, 0], out[2, 1] = -v[1], v[0]
    return out.transpose(0, 2, 1).reshape(3, 3 * m)


def exudyn_terms(body: FlexibleBody) -> dict[str, np.ndarray]:
    """Exudyn's FFRF reduced-order mass terms of the elastic vectors (module docstring)."""
    if body.invariants is None:
        raise InputError("the body has no mass invariants (reduce it again with this version)", body.path, "invariants")
    inv = body.invariants
    if "shape_shape" not in inv:
        raise InputError("the body has no second-order mass invariant (format 1.0; reduce it again)", body.path,
                         "invariants/shape_shape")
    S, P = np.asarray(inv["s"]), np.asarray(inv["shape_shape"])
    m = S.shape[0]
    c = np.asarray(body.centre_of_mass, dtype=float)
    inertia_origin = inertia_about_origin(body.mass, c, body.inertia)
    trace_s = np.einsum("jpp->j", S)
    x_psi_tilde = (trace_s[:, None, None] * np.eye(3) - np.transpose(S, (0, 2, 1)))  # (m, 3, 3) block j
    trace_p = np.einsum("ijpp->ij", P)
    psi_tilde_psi_tilde = trace_p[:, :, None, None] * np.eye(3) - np.transpose(P, (0, 1, 3, 2))  # (i, j, 3, 3)
    ge = np.asarray(inv["ge"])
    return {
        "totalMass": float(body.mass),
        "Mtt": body.mass * np.eye(3),
        "chiU": c.copy(),
        "chiUtilde": skew_blocks(c[:, None]),
        "inertiaLocal": inertia_origin,
        "mPhitTPsi": np.array(inv["ct"], dtype=float),
        "mXRefTildePsi": -np.array(inv["cr"], dtype=float),
        "mPhitTPsiTilde": skew_blocks(np.asarray(inv["ct"])),
        "mXRefTildePsiTilde": x_psi_tilde.transpose(1, 0, 2).reshape(3, 3 * m),
        "mPsiTildePsi": 0.5 * ge.transpose(1, 2, 0).reshape(3 * m, m),
        "mPsiTildePsiTilde": psi_tilde_psi_tilde.transpose(0, 2, 1, 3).reshape(3 * m, 3 * m),
    }


def _dataset(group: h5py.Group, key: str, value) -> None:
    if isinstance(value, str):
        group.create_dataset(key, data=value, dtype=h5py.string_dtype(encoding="utf-8"))
        group[key].attrs["datatype"] = "str"
    elif isinstance(value, (bool, int, float)):
        group.create_dataset(key, data=value)
        group[key].attrs["datatype"] = type(value).__name__
    else:
        group.create_dataset(key, data=np.asarray(value))
        group[key].attrs["datatype"] = "ndarray"


def export_exudyn(body: FlexibleBody, path: str | Path, rotation: str = "euler-parameters") -> dict[str, int]:
    """Write ``path`` (.hdf5) for ``ObjectFFRFreducedOrderInterface().LoadFromFile``; returns counts.

    Parameters
    ----------
    rotation : 'euler-parameters' (Exudyn's default), 'rotation-vector' or 'rxyz': the rigid-body
        node type Exudyn builds the floating frame with.
    """
    if not str(path).lower().endswith(".hdf5"):
        raise InputError("Exudyn reads HDF5 files by their .hdf5 ending", "-o", str(path))
    if rotation not in ROTATION_NODE_TYPES:
        raise InputError(f"unknown rotation parameters {rotation!r}; one of {', '.join(ROTATION_NODE_TYPES)}", "--rotation")
    node_type, n_rot = ROTATION_NODE_TYPES[rotation]
    ids, x, basis, tri, post = export_nodes(body)
    nr = body.n_rigid
    m = body.n_vectors - nr
    terms = exudyn_terms(body)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            _dataset(f, "modeBasis", basis)
            _dataset(f, "trigList", tri)
            g = f.create_group("postProcessingModes")
            g.attrs["datatype"] = "dict"
            if post is not None:
                _dataset(g, "matrix", post)
                _dataset(g, "outputVariableType", "OutputVariableType.StressLocal")
            _dataset(f, "massMatrixReduced", np.asarray(body.modal_mass, dtype=float))
            _dataset(f, "stiffnessMatrixReduced", np.asarray(body.modal_stiffness, dtype=float))
            _dataset(f, "infoList", np.array([m, ids.size, 3, n_rot, 3 + n_rot, 3 + n_rot + m], dtype=np.int64))
            _dataset(f, "rigidBodyNodeType", node_type)
            _dataset(f, "xRef", x.ravel())
            for key in ("inertiaLocal", "Mtt", "totalMass", "chiU", "chiUtilde", "mPsiTildePsi", "mPsiTildePsiTilde",
                        "mPhitTPsi", "mPhitTPsiTilde", "mXRefTildePsi", "mXRefTildePsiTilde"):
                _dataset(f, key, terms[key])
            _dataset(f, "fileVersion", 1)
            _dataset(f, "type", "ObjectFFRFreducedOrderInterface")
            _dataset(f, "wheelflexNodeIds", ids.astype(np.int64))
    return {"nodes": int(ids.size), "modes": int(m), "triangles": int(tri.shape[0])}


def _group(parent: h5py.Group, key: str, datatype: str) -> h5py.Group:
    g = parent.create_group(key, track_order=True)
    g.attrs["datatype"] = datatype
    return g


def _csr(parent: h5py.Group, key: str, A) -> None:
    g = _group(parent, key, "csr_matrix")
    A = A.tocsr()
    for name, value in (("data", A.data), ("indices", A.indices), ("indptr", A.indptr),
                        ("shape", np.asarray(A.shape, dtype=np.int64))):
        g.create_dataset(name, data=value)


def export_exudyn_fem(body: FlexibleBody, path: str | Path) -> dict[str, int]:
    """Write ``path`` (.hdf5) for ``exudyn.FEM.FEMinterface().LoadFromFile``: the whole FE model
    of a body reduced with ``--full-field`` (module docstring); returns counts."""
    import scipy.sparse as sp

    if not str(path).lower().endswith(".hdf5"):
        raise InputError("Exudyn reads HDF5 files by their .hdf5 ending", "-o", str(path))
    ff = body.full_field
    if ff is None or "stiffness" not in ff or "scalar_mass" not in ff:
        raise InputError("the whole FE model is not in this body file: reduce with --full-field", body.path, "full_field")
    ids, x, basis, tri, post = export_nodes(body)
    cells = np.asarray(ff["cells"], dtype=np.int64)
    kind = {4: "Tet4", 10: "Tet10"}[cells.shape[1]]
    nr = body.n_rigid
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            meta = _group(f, "metaData", "dict")
            _dataset(meta, "source", f"wheelflex flexible body {Path(body.path).name} ({body.source})")
            nodes = _group(f, "nodes", "dict")
            _dataset(nodes, "Position", x)
            elements = _group(f, "elements", "list")
            element = _group(elements, "item_0", "dict")
            _dataset(element, "Name", "volume")
            _dataset(element, kind, cells)
            _csr(f, "massMatrix", sp.kron(ff["scalar_mass"], sp.identity(3), format="csr"))
            _csr(f, "stiffnessMatrix", ff["stiffness"])
            surface = _group(f, "surface", "list")
            s0 = _group(surface, "item_0", "dict")
            _dataset(s0, "Name", "surface")
            _dataset(s0, "Trigs", tri)
            node_sets = _group(f, "nodeSets", "list")
            order = np.argsort(ids, kind="stable")
            for k, itf in enumerate(body.interfaces):
                local = order[np.searchsorted(ids[order], np.asarray(itf.nodes))]
                item = _group(node_sets, f"item_{k}", "dict")
                _dataset(item, "Name", itf.name)
                _dataset(item, "NodeNumbers", local.astype(np.int64))
                _dataset(item, "NodeWeights", np.asarray(itf.weights, dtype=float))
            _group(f, "elementSets", "list")
            mode_basis = _group(f, "modeBasis", "dict")
            _dataset(mode_basis, "matrix", basis)
            _dataset(mode_basis, "type", "NormalModes")
            _dataset(f, "eigenValues", np.asarray(body.eigenvalues[nr:], dtype=float))
            pp = _group(f, "postProcessingModes", "dict")
            if post is not None:
                _dataset(pp, "matrix", post)
                _dataset(pp, "outputVariableType", "OutputVariableType.StressLocal")
            _dataset(f, "fileVersion", 4)
            _dataset(f, "type", "FEMinterface")
    return {"nodes": int(ids.size), "elements": int(cells.shape[0]), "modes": int(basis.shape[1])}
