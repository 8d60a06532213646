"""A reduced body as a plain NumPy .npz archive (no pickles), until the HDF5 flexible-body file of
the formats issue replaces it. Keys are flat; per-interface and per-ring arrays are prefixed with
``interface/NAME/`` and ``ring/NAME/``; text (labels, JSON records) is stored as unicode arrays.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from wheelflex.errors import InputError
from wheelflex.io import atomic_path

from .check import FrequencyCheck
from .interfaces import Interface
from .pipeline import ReducedBody
from .rotating import RotatingTerms
from .static_checks import StaticPair, WheelsetFlexibility
from .tread import TreadRing

FORMAT = "wheelflex-reduced-body-npz"
VERSION = 1


def save_body(body: ReducedBody, path: str | Path) -> None:
    """Write ``body`` to ``path`` (.npz) atomically."""
    a: dict[str, np.ndarray] = {
        "format": np.array(FORMAT), "version": np.array(VERSION), "source": np.array(body.source),
        "method": np.array(body.method), "n_dofs": np.array(body.n_dofs), "mass": np.array(body.mass),
        "centre_of_mass": body.centre_of_mass, "inertia": body.inertia, "eigenvalues": body.eigenvalues,
        "n_rigid": np.array(body.n_rigid), "labels": np.array(body.labels, dtype=str),
        "damping_ratios": body.damping_ratios, "dropped": np.array(body.dropped),
        "dependence_tolerance": np.array(body.dependence_tolerance),
        "interface_names": np.array([i.name for i in body.interfaces], dtype=str),
        "ring_names": np.array([r.name for r in body.rings], dtype=str),
        "stress_nodes": body.stress_nodes, "stress_coordinates": body.stress_coordinates,
        "stress_modes": body.stress_modes, "load_labels": np.array(body.load_labels, dtype=str),
        "static": np.array(json.dumps([[s.name, s.full, s.reduced] for s in body.static])),
        "check": np.array(json.dumps(None if body.check is None else
                                     {**body.check.to_json(), "threshold_pct": body.check.threshold_pct})),
        "flexibility": np.array(json.dumps(None if body.flexibility is None else body.flexibility.to_json())),
    }
    for itf in body.interfaces:
        p = f"interface/{itf.name}/"
        a.update({p + "kind": np.array(itf.kind), p + "group": np.array(itf.group), p + "nodes": itf.nodes,
                  p + "point": itf.point, p + "weights": itf.weights, p + "shapes": body.interface_shapes[itf.name]})
    for r in body.rings:
        p = f"ring/{r.name}/"
        a.update({p + "nodes": r.nodes, p + "theta": r.theta, p + "radius": np.array(r.radius), p + "y": np.array(r.y),
                  p + "arc": r.arc, p + "shapes": body.ring_shapes[r.name]})
    if body.centrifugal_stress is not None:
        a["centrifugal_stress"] = body.centrifugal_stress
    if body.rotating is not None:
        rt = body.rotating
        a.update({"rotating/gyroscopic": rt.gyroscopic, "rotating/softening": rt.softening,
                  "rotating/centrifugal_load": rt.centrifugal_load, "rotating/euler_load": rt.euler_load,
                  "rotating/geometric_stiffness": rt.geometric_stiffness})
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **a)


def load_body(path: str | Path) -> ReducedBody:
    """Read a body written by :func:`save_body`; a broken or foreign file is an :class:`InputError`."""
    path = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            a = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise InputError(f"not a readable .npz archive ({err.__class__.__name__})", path) from None
    if str(a.get("format", "")) != FORMAT:
        raise InputError(f"not a wheelflex reduced body (format field is {str(a.get('format', 'missing'))!r})", path, "format")
    if int(a["version"]) != VERSION:
        raise InputError(f"version {int(a['version'])} is not {VERSION}", path, "version")
    try:
        interfaces, shapes = [], {}
        for name in a["interface_names"].tolist():
            p = f"interface/{name}/"
            interfaces.append(Interface(name, str(a[p + "kind"]), a[p + "nodes"], a[p + "point"], a[p + "weights"],
                                        str(a[p + "group"])))
            shapes[name] = a[p + "shapes"]
        rings, ring_shapes = [], {}
        for name in a["ring_names"].tolist():
            p = f"ring/{name}/"
            rings.append(TreadRing(name, a[p + "nodes"], a[p + "theta"], float(a[p + "radius"]), float(a[p + "y"]),
                                   a[p + "arc"]))
            ring_shapes[name] = a[p + "shapes"]
        check = json.loads(str(a["check"]))
        flex = json.loads(str(a["flexibility"]))
        rotating = None
        if "rotating/gyroscopic" in a:
            rotating = RotatingTerms(a["rotating/gyroscopic"], a["rotating/softening"], a["rotating/centrifugal_load"],
                                     a["rotating/euler_load"], a["rotating/geometric_stiffness"], np.zeros(0))
        return ReducedBody(
            source=str(a["source"]), method=str(a["method"]), n_dofs=int(a["n_dofs"]), mass=float(a["mass"]),
            centre_of_mass=a["centre_of_mass"], inertia=a["inertia"], eigenvalues=a["eigenvalues"],
            n_rigid=int(a["n_rigid"]), labels=tuple(a["labels"].tolist()), damping_ratios=a["damping_ratios"],
            dropped=int(a["dropped"]), dependence_tolerance=float(a["dependence_tolerance"]),
            interfaces=tuple(interfaces), interface_shapes=shapes, rings=tuple(rings), ring_shapes=ring_shapes,
            stress_nodes=a["stress_nodes"], stress_coordinates=a["stress_coordinates"], stress_modes=a["stress_modes"],
            centrifugal_stress=a.get("centrifugal_stress"), rotating=rotating,
            check=None if check is None else FrequencyCheck.from_json(check, check["threshold_pct"]),
            static=tuple(StaticPair(n, f, r) for n, f, r in json.loads(str(a["static"]))),
            flexibility=None if flex is None else WheelsetFlexibility(**{
                k: (v if not isinstance(v, list) else tuple(tuple(row) for row in v)) for k, v in flex.items()}),
            load_labels=tuple(a["load_labels"].tolist()),
        )
    except (KeyError, ValueError, TypeError) as err:
        raise InputError(f"incomplete or inconsistent body file ({err})", path) from None
