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
VERSION = "1.2.2"  # 1.1: /invariants/shape_shape, /full_field; 1.2: fixed-length text; 1.2.1: support_dofs in the provenance; 1.2.2: support_dofs_in
STRESS_COMPONENTS = ("xx", "yy", "zz", "yz", "xz", "xy")


def _text_type(encoded: np.ndarray) -> np.dtype:
    """Fixed-length UTF-8 text: variable-length strings live in HDF5's global heap, where a
    damaged file can send the HDF5 library into a loop that never returns (found by the fuzz
    test); fixed-length text is read as plain bytes."""
    return h5py.string_dtype("utf-8", max(1, int(encoded.dtype.itemsize)))


def _set_text(obj, key: str, text: str) -> None:
    """A text attribute, as fixed-length UTF-8 (see _text_type)."""
    encoded = np.array(text.encode("utf-8"))
    obj.attrs.create(key, data=encoded, dtype=_text_type(encoded))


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
        encoded = np.char.encode(data, "utf-8")
        text = _text_type(encoded)
        group.create_dataset(name, data=encoded.astype(text), dtype=text)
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
            _set_text(f, "format", FORMAT)
            _set_text(f, "version", VERSION)
            _set_text(f, "tool", f"wheelflex {__version__}")
            _set_text(f, "source", str(body.source))
            _set_text(f, "method", body.method)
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
                _set_text(h, "kind", itf.kind)
                _set_text(h, "group", itf.group or "")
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
            _set_text(g, "components", " ".join(STRESS_COMPONENTS))
            _put(g, "nodes", ids[body.stress_nodes])
            _put(g, "coordinates", body.stress_coordinates)
            _put(g, "modes", body.stress_modes, compress)
            if body.centrifugal_stress is not None:
                _put(g, "centrifugal_per_omega2", body.centrifugal_stress)
            if body.rotating is not None:
                g = f.create_group("rotating")
                _set_text(g, "axis", "y")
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
                _set_text(g, "oe_order", "wx^2 wy^2 wz^2 wx*wy wy*wz wx*wz")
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
            _set_text(g, "parameters", json.dumps(body.parameters, sort_keys=True, default=str))
            _set_text(g, "input_files", json.dumps(dict(input_files or {}), sort_keys=True))
            g.attrs["dropped_dependent_vectors"] = body.dropped
            g.attrs["dependence_tolerance"] = body.dependence_tolerance


# --- reading ---------------------------------------------------------------------------------------


class _Reader:
    """Dataset access that turns every problem into one FormatError naming the dataset.

    Nothing is read before its metadata is checked: only hard links inside the file are followed
    (no soft or external links, no external or virtual storage), the type and shape must be the
    expected ones, and no dataset may claim more memory than its stored bytes can hold
    (``MAX_EXPANSION`` times, gzip's bound, plus 1 MiB), so a damaged file cannot make the reader
    allocate without bound."""

    def __init__(self, f: h5py.File, path: str) -> None:
        self.f, self.path = f, path
        self.current = "/"

    def fail(self, name: str, problem: str) -> FormatError:
        return FormatError(problem, self.path, name)

    def check_links(self, limit: int = 20000) -> None:
        """Walk the whole tree once, through links only (nothing is read): every link must be a
        hard link inside the file, each object met once (no cycles), at most ``limit`` of them.

        HDF5's own visits (H5Lvisit over the links, H5Ovisit over the objects) settle a sound
        file in about a tenth of the time of the walk through h5py's objects (1.6 against 18.7 ms
        for the 55 objects of a small body); anything they do not settle as sound (another link
        type, fewer objects than links, too many, an error) goes through that walk, which names
        the offending link."""
        if self._links_are_sound(limit):
            return
        self._walk_links(limit)

    def _links_are_sound(self, limit: int) -> bool:
        hard, other = 0, 0

        def count_link(name, info):
            nonlocal hard, other
            if info.type == h5py.h5l.TYPE_HARD:
                hard += 1
            else:
                other += 1
            return None if hard + other <= limit else 1  # a non-None return stops the visit

        objects = 0

        def count_object(name, info):
            nonlocal objects
            objects += 1
            return None if objects <= limit else 1

        try:
            self.f.id.links.visit(count_link, info=True)
            if other or hard + other > limit:
                return False
            h5py.h5o.visit(self.f.id, count_object, info=True)
        except Exception:  # damaged: the walk below says where, or fails the way it always did
            return False
        return objects == hard  # one object per hard link (the root is not visited): a tree

    def _walk_links(self, limit: int) -> None:
        seen: set = set()
        stack: list[tuple[str, h5py.Group]] = [("", self.f)]
        while stack:
            prefix, group = stack.pop()
            for name in group:
                where = f"{prefix}{name}"
                self.current = where
                link = group.get(name, getlink=True)
                if not isinstance(link, h5py.HardLink):
                    kind = "an external link" if isinstance(link, h5py.ExternalLink) else "a soft link"
                    raise self.fail(where, f"is {kind}; links are not followed")
                if len(seen) >= limit:
                    raise self.fail(where, f"more than {limit} objects; damaged")
                obj = group[name]
                info = h5py.h5o.get_info(obj.id)
                token = getattr(info, "token", None) or info.addr  # HDF5 1.12+ names objects by token
                if token in seen:
                    raise self.fail(where, "links back to an object met before; damaged")
                seen.add(token)
                if isinstance(obj, h5py.Group):
                    stack.append((where + "/", obj))

    def node(self, name: str):
        """The object at ``name`` (a group or dataset); :meth:`check_links` has vetted every link."""
        self.current = name
        try:
            return self.f[name]
        except KeyError:
            raise self.fail(name, "missing") from None

    def has(self, name: str) -> bool:
        return name in self.f

    def group(self, name: str) -> h5py.Group:
        obj = self.node(name)
        if not isinstance(obj, h5py.Group):
            raise self.fail(name, "is a dataset, not a group")
        return obj

    def members(self, name: str) -> list[str]:
        """Member names of a group, in creation order."""
        return list(self.group(name).keys())

    def get(self, name: str, shape: tuple | None = None, kind: str = "f", finite: bool = True) -> np.ndarray:
        obj = self.node(name)
        if not isinstance(obj, h5py.Dataset):
            raise self.fail(name, "is a group, not a dataset")
        plist = obj.id.get_create_plist()
        if obj.is_virtual or plist.get_external_count() > 0:
            raise self.fail(name, "keeps its data outside the file; external storage is not followed")
        dtype = obj.dtype
        if kind == "U":
            if h5py.check_string_dtype(dtype) is None:
                raise self.fail(name, f"expected text, found {dtype}")
        elif dtype.kind not in ("iu" if kind == "i" else "fiu") or dtype.fields is not None:
            raise self.fail(name, f"expected {'integers' if kind == 'i' else 'numbers'}, found {dtype}")
        if obj.shape is None:
            raise self.fail(name, "has no data (null dataspace)")
        if shape is not None:
            if len(obj.shape) != len(shape) or any(s is not None and s != d for s, d in zip(shape, obj.shape)):
                want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
                raise self.fail(name, f"shape {obj.shape}, expected {want}")
        claimed = int(np.prod(obj.shape, dtype=np.float64)) * max(dtype.itemsize, 1)
        stored = obj.id.get_storage_size()
        if claimed > MAX_EXPANSION * stored + 2**20:
            raise self.fail(name, f"claims {claimed} bytes from {stored} stored; damaged")
        try:
            data = obj.asstr()[()] if kind == "U" else obj[()]
        except (OSError, ValueError, TypeError, UnicodeDecodeError) as err:
            raise self.fail(name, f"unreadable ({err.__class__.__name__}: {err})") from None
        data = np.asarray(data)
        if kind == "U":
            data = data.astype(str)
        if finite and kind == "f" and not np.all(np.isfinite(data)):
            raise self.fail(name, "contains NaN or infinite values")
        data.setflags(write=False)
        return data

    def attr_or(self, obj: str, key: str, kind: type, default):
        """An optional attribute: ``default`` when it is absent."""
        node = self.node(obj) if obj != "/" else self.f
        return self.attr(obj, key, kind) if key in node.attrs else default

    def attr(self, obj: str, key: str, kind: type = str):
        """An attribute as a scalar of ``kind`` (str, int, float or bool)."""
        node = self.node(obj) if obj != "/" else self.f
        where = f"{obj}@{key}" if obj != "/" else f"@{key}"
        self.current = where
        if key not in node.attrs:
            raise self.fail(where, "missing attribute")
        try:
            value = node.attrs[key]
        except (OSError, TypeError, ValueError) as err:
            raise self.fail(where, f"unreadable ({err.__class__.__name__})") from None
        if isinstance(value, np.ndarray):
            if value.size != 1:
                raise self.fail(where, f"expected one value, found an array of shape {value.shape}")
            value = value.reshape(()).item()
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, bytes):
            try:
                value = value.decode()
            except UnicodeDecodeError:
                raise self.fail(where, "not UTF-8 text") from None
        try:
            if kind is str:
                if not isinstance(value, str):
                    raise TypeError
                return value
            if kind is bool:
                if not isinstance(value, (bool, int)):
                    raise TypeError
                return bool(value)
            if isinstance(value, (str, bool)) or not isinstance(value, (int, float)):
                raise TypeError
            out = kind(value)
            if kind is float and not np.isfinite(out):
                raise TypeError
            return out
        except (TypeError, ValueError, OverflowError):
            raise self.fail(where, f"expected {kind.__name__}, found {value!r:.60}") from None


#: how many times its stored bytes a dataset may expand to when read (gzip cannot exceed ~1032)
MAX_EXPANSION = 1100

#: what damaged HDF5 content raises inside h5py and numpy; read_body turns each into FormatError
_FILE_FAULTS = (KeyError, ValueError, TypeError, OSError, IndexError, RuntimeError, OverflowError,
                AttributeError, RecursionError, np.linalg.LinAlgError)


def _major(version: str) -> int:
    return int(str(version).split(".")[0])


def read_body(path: str | Path) -> FlexibleBody:
    """Read and validate a flexible-body file; any fault raises one :class:`FormatError`."""
    path = str(path)
    if not Path(path).is_file():
        raise FormatError("no such file", path)
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as err:
        # h5py: "Unable to synchronously open file (truncated file: eof = ..., ...)"; keep the reason
        reason = str(err).partition("(")[2].rstrip(")") or err.__class__.__name__
        raise FormatError(f"not a readable HDF5 file ({reason[:160]})", path) from None
    with f:
        r = _Reader(f, path)
        try:
            fmt = r.attr("/", "format") if "format" in f.attrs else None
            if fmt != FORMAT:
                found = "no format attribute" if fmt is None else f"format is {fmt!r:.60}"
                raise FormatError(f"not a wheelflex flexible-body file ({found})", path, "@format")
            version = r.attr("/", "version")
            r.check_links()
            try:
                major = _major(version)
            except ValueError:
                raise FormatError(f"unreadable version {version!r}", path, "@version") from None
            if major > _major(VERSION):
                raise FormatError(f"version {version} is newer than this reader ({VERSION}); update wheelflex",
                                  path, "@version")
            if major < _major(VERSION):
                raise FormatError(f"version {version} is older than this reader supports ({VERSION})", path,
                                  "@version")
            return _read(r, f, path, version)
        except FormatError:
            raise
        except _FILE_FAULTS as err:
            raise FormatError(f"inconsistent file ({err.__class__.__name__}: {str(err)[:200]})", path,
                              r.current) from None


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
    n_rigid = r.attr("modes", "n_rigid", int)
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
    for name in r.members("interfaces"):
        p = f"interfaces/{name}"
        kind = r.attr(p, "kind")
        nodes = r.get(p + "/nodes", (None,), "i")
        n_dofs = 3 * nodes.size if kind == "nodes" else 6
        interfaces.append(InterfaceRecord(name, kind, r.attr(p, "group"), r.get(p + "/point", (3,)), nodes,
                                          r.get(p + "/weights", (nodes.size,)), r.get(p + "/shapes", (n_dofs, m))))
    rings = []
    for name in r.members("rings"):
        p = f"rings/{name}"
        nodes = r.get(p + "/nodes", (None,), "i")
        k = nodes.size
        rings.append(RingRecord(name, nodes, r.get(p + "/theta", (k,)), r.attr(p, "radius", float),
                                r.attr(p, "y", float), r.get(p + "/arc", (k,)), r.get(p + "/shapes", (3 * k, m))))
    s_nodes = r.get("stress/nodes", (None,), "i")
    ks = s_nodes.size
    rotating = None
    if r.has("rotating"):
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
    if r.has("check"):
        n = r.get("check/fe_hz", (None,)).size
        check = MappingProxyType({key: r.get(f"check/{key}", (n,)) for key in ("fe_hz", "reduced_hz", "error_pct", "mac")}
                                 | {"label": tuple(r.get("check/label", (n,), "U").tolist()),
                                    "threshold_pct": r.attr("check", "threshold_pct", float),
                                    "max_error_pct": r.attr("check", "max_error_pct", float),
                                    "pass": r.attr("check", "pass", bool)})
    names = r.get("static/name", (None,), "U")
    static = tuple(zip(names.tolist(), r.get("static/full", (names.size,)).tolist(),
                       r.get("static/reduced", (names.size,)).tolist()))
    flexibility = None
    if r.has("three_body"):
        flexibility = MappingProxyType({k: r.get(f"three_body/{k}") for k in r.members("three_body")})
    sn = r.get("surface/nodes", (None,), "i")
    tri = r.get("surface/triangles", (None, 3), "i")
    if tri.size and (tri.min() < 0 or tri.max() >= sn.size):
        raise r.fail("surface/triangles", f"indices outside 0..{sn.size - 1}")
    invariants = None
    if r.has("invariants"):
        shapes = {"ct": (3, me), "cr": (3, me), "s": (me, 3, 3), "inertia_first_order": (me, 3, 3),
                  "gr": (me, 3, 3), "ge": (me, me, 3), "oe": (me, 6), "shape_shape": (me, me, 3, 3)}
        if _minor(version) < 1:  # 1.0 files have no second-order term
            del shapes["shape_shape"]
        invariants = MappingProxyType({k: r.get(f"invariants/{k}", shape) for k, shape in shapes.items()})
    full_field = None
    if r.has("full_field"):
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
            if r.has(f"full_field/{name}"):
                full_field[name] = _read_csr(r, f"full_field/{name}", n)
        full_field = MappingProxyType(full_field)
    loads = tuple(r.get("tread_load_patterns", (None,), "U").tolist()) if r.has("tread_load_patterns") else ()
    provenance = MappingProxyType({
        "tool": r.attr_or("/", "tool", str, ""),
        "parameters": json.loads(r.attr_or("provenance", "parameters", str, "{}")),
        "input_files": json.loads(r.attr_or("provenance", "input_files", str, "{}")),
        "dropped_dependent_vectors": r.attr_or("provenance", "dropped_dependent_vectors", int, 0),
        "dependence_tolerance": r.attr_or("provenance", "dependence_tolerance", float, 0.0),
    })
    return FlexibleBody(
        path=path, version=version, source=r.attr("/", "source"), method=r.attr("/", "method"),
        n_dofs=r.attr("/", "n_dofs_full", int), mass=mass, centre_of_mass=r.get("inertia/centre_of_mass", (3,)),
        inertia=inertia, eigenvalues=eig, n_rigid=n_rigid, labels=labels, modal_mass=Mm, modal_stiffness=Km,
        modal_damping=Dm, interfaces=tuple(interfaces), rings=tuple(rings), stress_nodes=s_nodes,
        stress_coordinates=r.get("stress/coordinates", (ks, 3)), stress_modes=r.get("stress/modes", (ks, 6, m)),
        centrifugal_stress=r.get("stress/centrifugal_per_omega2", (ks, 6)) if r.has("stress/centrifugal_per_omega2") else None,
        rotating=rotating, check=check, static=static, flexibility=flexibility, surface_nodes=sn,
        surface_coordinates=r.get("surface/coordinates", (sn.size, 3)), surface_triangles=tri,
        surface_shapes=r.get("surface/shapes", (3 * sn.size, m)), load_labels=loads, provenance=provenance,
        invariants=invariants, full_field=full_field,
    )
