"""The flexible-body file: one HDF5 file per reduced body, the contract between reduction and mbs.

Layout, units and frames are specified in ``docs/flexible-body-format.md`` (keep the two in step:
``tests/formats/test_body_file.py`` checks that every dataset written here is documented there).
:func:`write_body` takes a :class:`reduction.pipeline.ReducedBody`; :func:`read_body` returns a
:class:`FlexibleBody`, an immutable record of plain arrays, after validating every dataset, and
never imports the reduction (the multibody solver reads bodies through this module only).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import h5py
import numpy as np

from wheelflex import __version__
from wheelflex.errors import FormatError
from wheelflex.io import atomic_path

FORMAT = "wheelflex-flexible-body"
VERSION = "1.1.0"  # 1.1: /invariants/shape_shape, /full_field
STRESS_COMPONENTS = ("xx", "yy", "zz", "yz", "xz", "xy")
_STR = h5py.string_dtype()


@dataclass(frozen=True, eq=False)
class InterfaceRecord:
    """An interface: ``shapes`` (interface DOFs, m) are the basis at its DOFs (master: ux, uy, uz,
    rx, ry, rz; node set: x, y, z of each node in order); ``nodes`` are FE node ids."""

    name: str
    kind: str
    group: str
    point: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    shapes: np.ndarray


@dataclass(frozen=True, eq=False)
class RingRecord:
    """A rolling-circle ring: nodes (FE ids) by angle theta (rad, about y from +z towards +x),
    radius and y (m), arc (m) each node stands for, shapes (3 r, m)."""

    name: str
    nodes: np.ndarray
    theta: np.ndarray
    radius: float
    y: float
    arc: np.ndarray
    shapes: np.ndarray


@dataclass(frozen=True, eq=False)
class FlexibleBody:
    """A flexible body as read from its file (every array read-only). See the format document."""

    path: str
    version: str
    source: str
    method: str
    n_dofs: int
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray
    eigenvalues: np.ndarray
    n_rigid: int
    labels: tuple[str, ...]
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    modal_damping: np.ndarray
    interfaces: tuple[InterfaceRecord, ...]
    rings: tuple[RingRecord, ...]
    stress_nodes: np.ndarray
    stress_coordinates: np.ndarray
    stress_modes: np.ndarray
    centrifugal_stress: np.ndarray | None
    rotating: Mapping[str, np.ndarray] | None
    check: Mapping[str, Any] | None
    static: tuple[tuple[str, float, float], ...]
    flexibility: Mapping[str, Any] | None
    surface_nodes: np.ndarray
    surface_coordinates: np.ndarray
    surface_triangles: np.ndarray
    surface_shapes: np.ndarray
    load_labels: tuple[str, ...] = ()
    provenance: Mapping[str, Any] = field(default_factory=dict)
    invariants: Mapping[str, np.ndarray] | None = None
    full_field: Mapping[str, np.ndarray] | None = None

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies of the elastic vectors, Hz."""
        return np.sqrt(np.abs(self.eigenvalues[self.n_rigid:])) / (2 * np.pi)

    @property
    def n_vectors(self) -> int:
        return int(self.eigenvalues.size)


def inertia_about_origin(mass: float, centre_of_mass: np.ndarray, inertia_cm: np.ndarray) -> np.ndarray:
    """Inertia tensor (3, 3) about the body frame's origin from the one about the centre of mass
    (parallel axes), kg m^2, symmetrised."""
    c = np.asarray(centre_of_mass, dtype=float)
    J = np.asarray(inertia_cm, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return 0.5 * (J + J.T)


# --- writing ---------------------------------------------------------------------------------------


def _put(group: h5py.Group, name: str, data, compress: bool = False) -> None:
    data = np.asarray(data)
    if data.dtype.kind == "U":
        group.create_dataset(name, data=data.astype(object), dtype=_STR)
    elif compress and data.size > 4096:
        # shuffle + gzip, chunked by rows; no timestamps, so two writes give identical datasets
        group.create_dataset(name, data=data, compression="gzip", compression_opts=4, shuffle=True)
    else:
        group.create_dataset(name, data=data)


def write_body(body, path: str | Path, mesh_nodes: np.ndarray, compress: bool = True,
               input_files: Mapping[str, str] | None = None) -> None:
    """Write a :class:`reduction.pipeline.ReducedBody` as a flexible-body file, atomically.

    Parameters
    ----------
    mesh_nodes : ndarray (N, 3)
        Reference positions of the FE nodes (m), for the stored nodes' coordinates.
    input_files
        Name -> SHA-256 of the files the body came from (provenance).
    """
    ids = np.asarray(body.node_ids)
    nr = body.n_rigid
    omega = np.sqrt(np.abs(body.eigenvalues[nr:]))
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = VERSION
            f.attrs["tool"] = f"wheelflex {__version__}"
            f.attrs["source"] = body.source
            f.attrs["method"] = body.method
            f.attrs["n_dofs_full"] = body.n_dofs
            g = f.create_group("inertia")
            _put(g, "mass", body.mass)
            _put(g, "centre_of_mass", body.centre_of_mass)
            _put(g, "first_moment", body.mass * np.asarray(body.centre_of_mass))
            _put(g, "inertia_cm", body.inertia)
            g = f.create_group("modes")
            g.attrs["n_rigid"] = nr
            _put(g, "eigenvalues", body.eigenvalues)
            _put(g, "frequencies_hz", omega / (2 * np.pi))
            _put(g, "labels", np.array(body.labels, dtype=str))
            _put(g, "modal_mass", np.eye(omega.size))
            _put(g, "modal_stiffness", np.diag(body.eigenvalues[nr:]))
            _put(g, "modal_damping", np.diag(2.0 * np.asarray(body.damping_ratios) * omega))
            _put(g, "damping_ratios", body.damping_ratios)
            g = f.create_group("interfaces", track_order=True)
            for itf in body.interfaces:
                h = g.create_group(itf.name)
                h.attrs["kind"] = itf.kind
                h.attrs["group"] = itf.group
                _put(h, "point", itf.point)
                _put(h, "nodes", ids[itf.nodes])
                _put(h, "weights", itf.weights)
                _put(h, "shapes", body.interface_shapes[itf.name], compress)
            g = f.create_group("rings", track_order=True)
            for r in body.rings:
                h = g.create_group(r.name)
                h.attrs["radius"] = r.radius
                h.attrs["y"] = r.y
                _put(h, "nodes", ids[r.nodes])
                _put(h, "coordinates", mesh_nodes[r.nodes])
                _put(h, "theta", r.theta)
                _put(h, "arc", r.arc)
                _put(h, "shapes", body.ring_shapes[r.name], compress)
            if body.load_labels:
                _put(f, "tread_load_patterns", np.array(body.load_labels, dtype=str))
            g = f.create_group("stress")
            g.attrs["components"] = " ".join(STRESS_COMPONENTS)
            _put(g, "nodes", ids[body.stress_nodes])
            _put(g, "coordinates", body.stress_coordinates)
            _put(g, "modes", body.stress_modes, compress)
            if body.centrifugal_stress is not None:
                _put(g, "centrifugal_per_omega2", body.centrifugal_stress)
            if body.rotating is not None:
                g = f.create_group("rotating")
                g.attrs["axis"] = "y"
                rt = body.rotating
                for name in ("gyroscopic", "softening", "centrifugal_load", "euler_load", "geometric_stiffness"):
                    _put(g, name, getattr(rt, name))
            if body.check is not None:
                g = f.create_group("check")
                c = body.check.to_json()
                g.attrs["threshold_pct"] = body.check.threshold_pct
                g.attrs["max_error_pct"] = c["max_error_pct"]
                g.attrs["pass"] = bool(c["pass"])
                for key in ("fe_hz", "reduced_hz", "error_pct", "mac"):
                    _put(g, key, np.array([m[key] for m in c["modes"]], dtype=float))
                _put(g, "label", np.array([m["label"] or "" for m in c["modes"]], dtype=str))
            g = f.create_group("static")
            _put(g, "name", np.array([s.name for s in body.static], dtype=str))
            _put(g, "full", np.array([s.full for s in body.static], dtype=float))
            _put(g, "reduced", np.array([s.reduced for s in body.static], dtype=float))
            if body.flexibility is not None:
                g = f.create_group("three_body")
                for key, value in body.flexibility.to_json().items():
                    _put(g, key, np.asarray(value, dtype=float))
            if body.invariants is not None:
                g = f.create_group("invariants")
                g.attrs["oe_order"] = "wx^2 wy^2 wz^2 wx*wy wy*wz wx*wz"
                inv = body.invariants
                for name in ("ct", "cr", "s", "inertia_first_order", "gr", "ge", "oe", "shape_shape"):
                    _put(g, name, getattr(inv, name), compress)
            full = body.full_field
            if full is not None:
                g = f.create_group("full_field")
                _put(g, "nodes", ids)
                _put(g, "coordinates", mesh_nodes, compress)
                _put(g, "cells", full.cells, compress)
                _put(g, "shapes", full.shapes, True)
                _put(g, "stress_modes", full.stress_modes, True)
                for name, A in (("scalar_mass", full.scalar_mass), ("stiffness", full.stiffness)):
                    if A is not None:
                        h = g.create_group(name)
                        h.attrs["shape"] = np.asarray(A.shape, dtype=np.int64)
                        A = A.tocsr()
                        A.sort_indices()
                        _put(h, "data", A.data, True)
                        _put(h, "indices", A.indices.astype(np.int64), True)
                        _put(h, "indptr", A.indptr.astype(np.int64), True)
            g = f.create_group("surface")
            _put(g, "nodes", ids[body.surface_nodes])
            _put(g, "coordinates", mesh_nodes[body.surface_nodes])
            _put(g, "triangles", body.surface_triangles)
            _put(g, "shapes", body.surface_shapes, compress)
            g = f.create_group("provenance")
            g.attrs["parameters"] = json.dumps(body.parameters, sort_keys=True, default=str)
            g.attrs["input_files"] = json.dumps(dict(input_files or {}), sort_keys=True)
            g.attrs["dropped_dependent_vectors"] = body.dropped
            g.attrs["dependence_tolerance"] = body.dependence_tolerance


# --- reading ---------------------------------------------------------------------------------------


class _Reader:
    """Dataset access that turns every problem into one FormatError naming the dataset."""

    def __init__(self, f: h5py.File, path: str) -> None:
        self.f, self.path = f, path

    def fail(self, name: str, problem: str) -> FormatError:
        return FormatError(problem, self.path, name)

    def get(self, name: str, shape: tuple | None = None, kind: str = "f", finite: bool = True) -> np.ndarray:
        if name not in self.f:
            raise self.fail(name, "missing")
        obj = self.f[name]
        if not isinstance(obj, h5py.Dataset):
            raise self.fail(name, "is a group, not a dataset")
        try:
            data = obj.asstr()[()] if kind == "U" else obj[()]
        except (OSError, ValueError, TypeError) as err:
            raise self.fail(name, f"unreadable ({err.__class__.__name__}: {err})") from None
        data = np.asarray(data)
        if kind == "U":
            if data.dtype.kind not in "OU":
                raise self.fail(name, f"expected text, found {data.dtype}")
            data = data.astype(str)
        elif kind == "i":
            if data.dtype.kind not in "iu":
                raise self.fail(name, f"expected integers, found {data.dtype}")
        elif data.dtype.kind not in "fiu":
            raise self.fail(name, f"expected numbers, found {data.dtype}")
        if shape is not None:
            if data.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, data.shape)):
                want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
                raise self.fail(name, f"shape {data.shape}, expected {want}")
        if finite and kind == "f" and not np.all(np.isfinite(data)):
            raise self.fail(name, "contains NaN or infinite values")
        data.setflags(write=False)
        return data

    def attr(self, obj: str, key: str):
        node = self.f[obj] if obj != "/" else self.f
        if key not in node.attrs:
            raise self.fail(f"{obj}@{key}" if obj != "/" else f"@{key}", "missing attribute")
        value = node.attrs[key]
        return value.decode() if isinstance(value, bytes) else value


def _major(version: str) -> int:
    return int(str(version).split(".")[0])


def read_body(path: str | Path) -> FlexibleBody:
    """Read and validate a flexible-body file; any fault raises one :class:`FormatError`."""
    path = str(path)
    if not Path(path).exists():
        raise FormatError("no such file", path)
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise FormatError(f"not a readable HDF5 file ({err.__class__.__name__})", path) from None
    with f:
        r = _Reader(f, path)
        if f.attrs.get("format") != FORMAT:
            raise FormatError(f"not a wheelflex flexible-body file (format is {f.attrs.get('format')!r})", path, "@format")
        version = str(r.attr("/", "version"))
        try:
            major = _major(version)
        except ValueError:
            raise FormatError(f"unreadable version {version!r}", path, "@version") from None
        if major > _major(VERSION):
            raise FormatError(f"version {version} is newer than this reader ({VERSION}); update wheelflex",
                              path, "@version")
        if major < _major(VERSION):
            raise FormatError(f"version {version} is older than this reader supports ({VERSION})", path, "@version")
        try:
            return _read(r, f, path, version)
        except FormatError:
            raise
        except (KeyError, ValueError, TypeError, OSError) as err:
            raise FormatError(f"inconsistent file ({err.__class__.__name__}: {err})", path) from None


def _read_csr(r: _Reader, name: str, n: int):
    """A stored CSR matrix (n, n), checked: row pointers, column indices in range, finite values."""
    import scipy.sparse as sp

    indptr = r.get(name + "/indptr", (n + 1,), "i")
    if indptr[0] != 0 or np.any(np.diff(indptr) < 0):
        raise r.fail(name + "/indptr", "not non-decreasing from 0")
    indices = r.get(name + "/indices", (int(indptr[-1]),), "i")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise r.fail(name + "/indices", f"column indices outside 0..{n - 1}")
    data = r.get(name + "/data", (int(indptr[-1]),))
    A = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    return A


def _minor(version: str) -> int:
    parts = str(version).split(".")
    return int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else 0


def _read(r: _Reader, f: h5py.File, path: str, version: str) -> FlexibleBody:
    eig = r.get("modes/eigenvalues", (None,))
    m = eig.size
    n_rigid = int(r.attr("modes", "n_rigid"))
    if not 0 <= n_rigid <= m:
        raise r.fail("modes@n_rigid", f"{n_rigid} rigid vectors of {m}")
    me = m - n_rigid
    Mm = r.get("modes/modal_mass", (me, me))
    Km = r.get("modes/modal_stiffness", (me, me))
    Dm = r.get("modes/modal_damping", (me, me))
    for name, A in (("modes/modal_mass", Mm), ("modes/modal_stiffness", Km), ("modes/modal_damping", Dm)):
        if not np.allclose(A, A.T, rtol=1e-12, atol=1e-12 * max(np.abs(A).max(), 1e-300)):
            raise r.fail(name, "not symmetric")
    try:
        np.linalg.cholesky(Mm)
    except np.linalg.LinAlgError:
        raise r.fail("modes/modal_mass", "not positive definite") from None
    if np.any(np.linalg.eigvalsh(Km) < -1e-9 * max(np.abs(Km).max(), 1.0)):
        raise r.fail("modes/modal_stiffness", "has negative eigenvalues")
    labels = tuple(r.get("modes/labels", (m,), "U").tolist())
    mass = float(r.get("inertia/mass", ()))
    if not mass > 0:
        raise r.fail("inertia/mass", f"must be positive, got {mass}")
    inertia = r.get("inertia/inertia_cm", (3, 3))
    if not np.allclose(inertia, inertia.T) or np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise r.fail("inertia/inertia_cm", "not a symmetric positive definite tensor")
    interfaces = []
    for name in f["interfaces"]:
        p = f"interfaces/{name}"
        kind = str(r.attr(p, "kind"))
        nodes = r.get(p + "/nodes", (None,), "i")
        n_dofs = 3 * nodes.size if kind == "nodes" else 6
        interfaces.append(InterfaceRecord(name, kind, str(r.attr(p, "group")), r.get(p + "/point", (3,)), nodes,
                                          r.get(p + "/weights", (nodes.size,)), r.get(p + "/shapes", (n_dofs, m))))
    rings = []
    for name in f["rings"]:
        p = f"rings/{name}"
        nodes = r.get(p + "/nodes", (None,), "i")
        k = nodes.size
        rings.append(RingRecord(name, nodes, r.get(p + "/theta", (k,)), float(r.attr(p, "radius")),
                                float(r.attr(p, "y")), r.get(p + "/arc", (k,)), r.get(p + "/shapes", (3 * k, m))))
    s_nodes = r.get("stress/nodes", (None,), "i")
    ks = s_nodes.size
    rotating = None
    if "rotating" in f:
        rotating = MappingProxyType({
            "gyroscopic": r.get("rotating/gyroscopic", (me, me)), "softening": r.get("rotating/softening", (me, me)),
            "centrifugal_load": r.get("rotating/centrifugal_load", (me,)),
            "euler_load": r.get("rotating/euler_load", (me,)),
            "geometric_stiffness": r.get("rotating/geometric_stiffness", (me, me)),
        })
        G = rotating["gyroscopic"]
        if not np.allclose(G, -G.T, atol=1e-12 * max(np.abs(G).max(), 1e-300)):
            raise r.fail("rotating/gyroscopic", "not skew-symmetric")
    check = None
    if "check" in f:
        n = f["check/fe_hz"].shape[0] if "fe_hz" in f["check"] else 0
        check = MappingProxyType({key: r.get(f"check/{key}", (n,)) for key in ("fe_hz", "reduced_hz", "error_pct", "mac")}
                                 | {"label": tuple(r.get("check/label", (n,), "U").tolist()),
                                    "threshold_pct": float(r.attr("check", "threshold_pct")),
                                    "max_error_pct": float(r.attr("check", "max_error_pct")),
                                    "pass": bool(r.attr("check", "pass"))})
    names = r.get("static/name", (None,), "U")
    static = tuple(zip(names.tolist(), r.get("static/full", (names.size,)).tolist(),
                       r.get("static/reduced", (names.size,)).tolist()))
    flexibility = None
    if "three_body" in f:
        flexibility = MappingProxyType({k: r.get(f"three_body/{k}") for k in f["three_body"]})
    sn = r.get("surface/nodes", (None,), "i")
    tri = r.get("surface/triangles", (None, 3), "i")
    if tri.size and (tri.min() < 0 or tri.max() >= sn.size):
        raise r.fail("surface/triangles", f"indices outside 0..{sn.size - 1}")
    invariants = None
    if "invariants" in f:
        shapes = {"ct": (3, me), "cr": (3, me), "s": (me, 3, 3), "inertia_first_order": (me, 3, 3),
                  "gr": (me, 3, 3), "ge": (me, me, 3), "oe": (me, 6), "shape_shape": (me, me, 3, 3)}
        if _minor(version) < 1:  # 1.0 files have no second-order term
            del shapes["shape_shape"]
        invariants = MappingProxyType({k: r.get(f"invariants/{k}", shape) for k, shape in shapes.items()})
    full_field = None
    if "full_field" in f:
        nf = r.get("full_field/nodes", (None,), "i")
        cells = r.get("full_field/cells", (None, None), "i")
        if cells.shape[1] not in (4, 10):
            raise r.fail("full_field/cells", f"{cells.shape[1]} nodes per element, expected 4 or 10")
        if cells.size and (cells.min() < 0 or cells.max() >= nf.size):
            raise r.fail("full_field/cells", f"indices outside 0..{nf.size - 1}")
        full_field = {
            "nodes": nf, "coordinates": r.get("full_field/coordinates", (nf.size, 3)), "cells": cells,
            "shapes": r.get("full_field/shapes", (3 * nf.size, m)),
            "stress_modes": r.get("full_field/stress_modes", (nf.size, 6, m)),
        }
        for name, n in (("scalar_mass", nf.size), ("stiffness", 3 * nf.size)):
            if f"full_field/{name}" in f:
                full_field[name] = _read_csr(r, f"full_field/{name}", n)
        full_field = MappingProxyType(full_field)
    loads = tuple(r.get("tread_load_patterns", (None,), "U").tolist()) if "tread_load_patterns" in f else ()
    prov = f["provenance"].attrs
    provenance = MappingProxyType({
        "tool": str(f.attrs.get("tool", "")), "parameters": json.loads(prov.get("parameters", "{}")),
        "input_files": json.loads(prov.get("input_files", "{}")),
        "dropped_dependent_vectors": int(prov.get("dropped_dependent_vectors", 0)),
        "dependence_tolerance": float(prov.get("dependence_tolerance", 0.0)),
    })
    return FlexibleBody(
        path=path, version=version, source=str(r.attr("/", "source")), method=str(r.attr("/", "method")),
        n_dofs=int(r.attr("/", "n_dofs_full")), mass=mass, centre_of_mass=r.get("inertia/centre_of_mass", (3,)),
        inertia=inertia, eigenvalues=eig, n_rigid=n_rigid, labels=labels, modal_mass=Mm, modal_stiffness=Km,
        modal_damping=Dm, interfaces=tuple(interfaces), rings=tuple(rings), stress_nodes=s_nodes,
        stress_coordinates=r.get("stress/coordinates", (ks, 3)), stress_modes=r.get("stress/modes", (ks, 6, m)),
        centrifugal_stress=r.get("stress/centrifugal_per_omega2", (ks, 6)) if "stress/centrifugal_per_omega2" in f else None,
        rotating=rotating, check=check, static=static, flexibility=flexibility, surface_nodes=sn,
        surface_coordinates=r.get("surface/coordinates", (sn.size, 3)), surface_triangles=tri,
        surface_shapes=r.get("surface/shapes", (3 * sn.size, m)), load_labels=loads, provenance=provenance,
        invariants=invariants, full_field=full_field,
    )
