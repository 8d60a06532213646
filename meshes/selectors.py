"""Geometric selectors: which CAD faces, curves and volumes make up a named group.

A selector is a small TOML table, in the wheelset frame (y along the axle, r = sqrt(x^2 + z^2)):

- ``cylinder = {radius = R, y = [y0, y1], tol = 1e-4}``: a face on the cylinder r = R between y0 and y1;
- ``plane = {y = c, r = [r0, r1], tol = 1e-4}``: a face in the plane y = c (optionally within radii);
- ``region = {y = [y0, y1], r = [r0, r1]}``: a face lying wholly in that ring-shaped region;
- ``bbox = {min = [x, y, z], max = [x, y, z]}``: a face whose points all lie in the box;
- ``name = "text"``: a face whose CAD name (STEP label) contains the text;
- ``circle = {radius = R, y = c, tol = 1e-4}`` (curves only): a full circle of radius R at y = c;
- ``point = [x, y, z]`` (volumes only): the volume containing the point.

A group takes one selector, or ``any = [{...}, {...}]`` for several. A face is tested on points
spread over it (:func:`meshes.gmsh_model.entity_points`).
"""

from __future__ import annotations

import numpy as np

from wheelflex.errors import InputError

SURFACE_KINDS = ("cylinder", "plane", "region", "bbox", "name")


def _range(value, where: str, source: str) -> tuple[float, float]:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) or value[0] > value[1]):
        raise InputError("must be [low, high]", source, where)
    return float(value[0]), float(value[1])


def _number(table: dict, key: str, where: str, source: str, default=None) -> float:
    value = table.get(key, default)
    if value is None:
        raise InputError("missing", source, f"{where}.{key}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a number, got {value!r}", source, f"{where}.{key}")
    return float(value)


def surface_selectors(table: dict, where: str, source: str) -> list[tuple[str, object]]:
    """The selectors of one surface group, checked."""
    if "any" in table:
        items = table["any"]
        if not isinstance(items, list) or not items or not all(isinstance(t, dict) for t in items):
            raise InputError("must be a non-empty array of selector tables", source, f"{where}.any")
        return [s for k, t in enumerate(items) for s in surface_selectors(t, f"{where}.any[{k}]", source)]
    kinds = [k for k in table if k in SURFACE_KINDS]
    unknown = [k for k in table if k not in SURFACE_KINDS]
    if unknown:
        raise InputError(f"unknown selector {unknown[0]!r} ({', '.join(SURFACE_KINDS)}, any)", source, f"{where}.{unknown[0]}")
    if len(kinds) != 1:
        raise InputError("give exactly one selector", source, where)
    kind = kinds[0]
    value = table[kind]
    at = f"{where}.{kind}"
    if kind == "name":
        if not isinstance(value, str) or not value:
            raise InputError("must be a non-empty string", source, at)
        return [(kind, value)]
    if kind == "bbox":
        lo, hi = value.get("min"), value.get("max")
        if not (isinstance(lo, list) and isinstance(hi, list) and len(lo) == len(hi) == 3):
            raise InputError("needs min = [x, y, z] and max = [x, y, z]", source, at)
        return [(kind, (np.array(lo, dtype=float), np.array(hi, dtype=float)))]
    if not isinstance(value, dict):
        raise InputError("must be a table", source, at)
    tol = _number(value, "tol", at, source, 1e-4)
    if kind == "cylinder":
        return [(kind, (_number(value, "radius", at, source), _range(value.get("y", [-1e9, 1e9]), f"{at}.y", source), tol))]
    if kind == "plane":
        return [(kind, (_number(value, "y", at, source), _range(value.get("r", [0.0, 1e9]), f"{at}.r", source), tol))]
    return [(kind, (_range(value.get("y"), f"{at}.y", source), _range(value.get("r"), f"{at}.r", source), tol))]


def matches(kind: str, arg, points: np.ndarray, name: str = "") -> bool:
    """Whether a face with sample ``points`` (k, 3) and CAD ``name`` is selected."""
    y = points[:, 1]
    r = np.hypot(points[:, 0], points[:, 2])
    if kind == "name":
        return arg.lower() in name.lower()
    if kind == "bbox":
        lo, hi = arg
        return bool(np.all((points >= lo - 1e-9) & (points <= hi + 1e-9)))
    if kind == "cylinder":
        radius, (y0, y1), tol = arg
        return bool(np.all(np.abs(r - radius) < tol) and np.all((y >= y0 - tol) & (y <= y1 + tol)))
    if kind == "plane":
        c, (r0, r1), tol = arg
        return bool(np.all(np.abs(y - c) < tol) and np.all((r >= r0 - tol) & (r <= r1 + tol)))
    (y0, y1), (r0, r1), tol = arg
    return bool(np.all((y >= y0 - tol) & (y <= y1 + tol) & (r >= r0 - tol) & (r <= r1 + tol)))


def circle_selector(table: dict, where: str, source: str) -> tuple[float, float, float]:
    value = table.get("circle")
    if not isinstance(value, dict):
        raise InputError("needs circle = {radius = R, y = c}", source, where)
    return (_number(value, "radius", f"{where}.circle", source), _number(value, "y", f"{where}.circle", source),
            _number(value, "tol", f"{where}.circle", source, 1e-4))


def is_circle(bbox: tuple[float, ...], radius: float, y: float, tol: float) -> bool:
    """Whether a curve's bounding box is that of a full circle of ``radius`` about y at ``y``."""
    x0, y0, z0, x1, y1, z1 = bbox
    return (abs(y0 - y) < tol and abs(y1 - y) < tol and abs(x1 - radius) < tol and abs(x0 + radius) < tol
            and abs(z1 - radius) < tol and abs(z0 + radius) < tol)
