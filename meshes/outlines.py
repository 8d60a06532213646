"""The (y, r) outlines of a parametric wheelset's parts, each a closed profile with labelled edges.

Pure geometry, no gmsh: :func:`part_outlines` turns a :class:`~meshes.spec.WheelsetSpec` into
one filleted outline per part (axle, wheel_left, wheel_right, disc_k, gear), placed in the
wheelset frame (y along the axle, to the left; r the distance from it). Edge labels say what
each face of the swept solid is for (``journal``, ``tread_band``, ``flange``, ``ring_face``,
``ring_top``, ...) and become the mesh's surface groups.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from wheelflex.errors import InputError

from .profile import ProfileError, Segment, fillet
from .spec import Axle, HubWebRing, Wheel, WheelsetSpec

#: flange edges are those on the flange side of the last edge steeper than this (|dr/dt|)
FLANGE_SLOPE = 0.1


@dataclass(frozen=True)
class Outline:
    """One part's closed outline: segments in (y, r), m, with the part's material name."""

    name: str
    material: str
    segments: tuple[Segment, ...]
    field: str  # the spec field the part comes from, for error messages


# ----------------------------------------------------------------------------------------- axle
def axle_length(axle: Axle) -> float:
    """Overall axle length, m."""
    lengths = [s.length for s in axle.sections]
    return 2 * sum(lengths[:-1]) + lengths[-1] if axle.symmetric else sum(lengths)


def axle_layout(axle: Axle) -> list[tuple[float, float, object]]:
    """(y_left, y_right, section) from the left end (y = +L/2) to the right end."""
    sections = list(axle.sections)
    if axle.symmetric:
        sections = sections + sections[-2::-1]
    y = axle_length(axle) / 2
    layout = []
    for s in sections:
        layout.append((y, y - s.length, s))
        y -= s.length
    return layout


def axle_radius_under(axle: Axle, y0: float, y1: float) -> float:
    """Radius of the axle over y0 <= y <= y1, which must be one cylindrical stretch (not a taper)."""
    radii = set()
    for left, right, s in axle_layout(axle):
        lo, hi = right, left
        if hi <= y0 + 1e-9 or lo >= y1 - 1e-9:
            continue
        # the taper of a smaller section lies inside it, next to its larger neighbours
        radii.add(round(s.diameter / 2, 9))
        if s.transition > 0 and (y0 < lo + s.transition or y1 > hi - s.transition):
            radii.add(-1.0)
    if len(radii) != 1 or -1.0 in radii:
        raise ValueError(f"its bore ({y0:.3f} .. {y1:.3f} m) does not sit on one cylindrical axle section")
    return radii.pop()


def axle_outline(axle: Axle) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Corners, fillet radii and edge labels of the axle outline in (y, r)."""
    layout = axle_layout(axle)
    half = axle_length(axle) / 2
    rb = axle.bore_diameter / 2
    V, R, L = [(half, rb), (half, layout[0][2].diameter / 2)], [0.0, 0.0], ["end_left"]
    for k, (left, right, s) in enumerate(layout):
        r = s.diameter / 2
        L.append(s.name)  # the edge that starts here runs along this section
        if k + 1 == len(layout):
            break
        nxt = layout[k + 1][2]
        rn = nxt.diameter / 2
        if abs(rn - r) < 1e-12:
            L.pop()
            continue
        if r < rn:  # this section is the smaller one: its taper and fillet are on this side
            V += [(right + s.transition, r), (right, rn)]
            R += [s.fillet, 0.0]
            L += ["shoulder"]
        else:
            V += [(right, r), (right - nxt.transition, rn)]
            R += [0.0, nxt.fillet]
            L += ["shoulder"]
    V += [(-half, layout[-1][2].diameter / 2), (-half, rb)]
    R += [0.0, 0.0]
    L += ["end_right", "bore"]
    return np.array(V), np.array(R), L


# ---------------------------------------------------------------------------------------- wheel
def tread_profile(wheel: Wheel, band: float, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Tread and flange from the flange back (t = 0) to the outer face (t = rim width).

    Returns points (t, r) and a fillet radius per point. Either the built-in coned profile (a 1:cone
    tread, a flange of the given height and thickness, thickness measured 10 mm above the rolling
    circle, a 70 degree flank), or a tabulated profile read from ``wheel.profile``.
    """
    r0, tc, w = wheel.diameter / 2, wheel.rolling_circle, wheel.rim_width
    if wheel.profile is not None:
        t, dz = _read_profile_csv(wheel, source)
        pts = np.column_stack([t, r0 + dz])
        radii = np.zeros(len(pts))
    else:
        hf, ft, cone = wheel.flange_height, wheel.flange_thickness, wheel.cone
        tan_flank = np.tan(np.radians(70.0))

        def tread_r(t: float) -> float:
            return r0 - (t - tc) / cone

        t_tip = ft - (hf - 0.010) / tan_flank  # flank meets the flange top
        # throat: the flank t = ft + (0.010 - dz) / tan_flank meets the tread dz = -(t - tc) / cone
        t_throat = (ft + (0.010 - tc / cone) / tan_flank) / (1 - 1 / (cone * tan_flank))
        chamfer = 0.005
        if not 0 < t_tip < t_throat < tc - band / 2 or w - chamfer <= tc + band / 2:
            raise InputError("flange and tread do not fit on the rim with these dimensions", source, "wheel.flange_thickness")
        pts = np.array([
            (0.0, r0 + hf), (t_tip, r0 + hf), (t_throat, tread_r(t_throat)), (w - chamfer, tread_r(w - chamfer)),
            (w, tread_r(w - chamfer) - chamfer),
        ])
        radii = np.array([min(0.012, 0.4 * t_tip), 0.008, 0.015, 0.0, 0.0])
    # the tread band (and the rolling circle, where the node ring goes) are edges of their own
    for t_new in (tc - band / 2, tc, tc + band / 2):
        if np.any(np.abs(pts[:, 0] - t_new) < 1e-6):
            continue
        i = int(np.searchsorted(pts[:, 0], t_new))
        a, b = pts[i - 1], pts[i]
        r_new = a[1] + (b[1] - a[1]) * (t_new - a[0]) / (b[0] - a[0])
        pts = np.insert(pts, i, (t_new, r_new), axis=0)
        radii = np.insert(radii, i, 0.0)  # a band reaching into the flange fillet fails in fillet()
    return pts, radii


def _read_profile_csv(wheel: Wheel, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Columns y (from the rolling circle, positive towards the flange, m) and z (radius above the
    rolling circle, m); rows from the flange back to the outer face. A header row is allowed."""
    name = str(wheel.profile)
    rows = []
    with open(wheel.profile, newline="") as f:
        for k, row in enumerate(csv.reader(f)):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                rows.append((float(row[0]), float(row[1])))
            except (ValueError, IndexError):
                if rows or k > 0:
                    raise InputError(f"row {k + 1} is not two numbers y, z", name, f"row {k + 1}") from None
    if len(rows) < 4:
        raise InputError("a profile needs at least 4 points", name, "rows")
    y, z = np.array(rows).T
    t = wheel.rolling_circle - y
    if np.any(np.diff(t) <= 0):
        raise InputError("y must decrease strictly from the flange back to the outer face", name, "y")
    if abs(t[0]) > 1e-4 or abs(t[-1] - wheel.rim_width) > 1e-4:
        raise InputError(
            f"the profile must run from the flange back (y = {wheel.rolling_circle:g}) to the outer face "
            f"(y = {wheel.rolling_circle - wheel.rim_width:g}); it runs from {y[0]:g} to {y[-1]:g}",
            name, "y",
        )
    if np.any(z <= -wheel.rim_thickness):
        raise InputError("the profile dips below the rim", name, "z")
    t[0], t[-1] = 0.0, wheel.rim_width
    return t, z


def _side_at(points: np.ndarray, r: float) -> float:
    """t where a polyline monotone in r crosses radius r."""
    return float(np.interp(r, points[:, 1], points[:, 0]))


def wheel_outline(wheel: Wheel, band: float, source: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Corners (t, r), fillet radii and edge labels of a wheel: hub, web (mid-surface points and
    thickness), rim with tread and flange; t from the flange back outwards."""
    r_hub, r_rim = wheel.hub_diameter / 2, wheel.diameter / 2 - wheel.rim_thickness
    h0, h1 = wheel.hub_start, wheel.hub_start + wheel.hub_length
    mid = np.array(wheel.web_points, dtype=float)
    if np.any(np.diff(mid[:, 1]) <= 0):
        raise InputError("web points must rise strictly in r", source, "wheel.web.points")
    # offset the mid-surface by +- half the thickness (miter at inner points)
    d = np.diff(mid, axis=0)
    n_seg = np.column_stack([d[:, 1], -d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]  # points to +t
    normals = np.vstack([n_seg[:1], n_seg[:-1] + n_seg[1:], n_seg[-1:]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    cos = np.einsum("ij,ij->i", normals, np.vstack([n_seg[:1], n_seg[:-1], n_seg[-1:]]))
    outer = mid + normals * (wheel.web_thickness / 2 / cos)[:, None]
    inner = mid - normals * (wheel.web_thickness / 2 / cos)[:, None]
    for side in (outer, inner):
        if side[0, 1] > r_hub or side[-1, 1] < r_rim or np.any(np.diff(side[:, 1]) <= 0):
            raise InputError("the web must start inside the hub (r below hub_diameter / 2) and end inside the rim",
                             source, "wheel.web.points")
    to, ti = (lambda r: _side_at(outer, r)), (lambda r: _side_at(inner, r))
    if not (h0 < ti(r_hub) and to(r_hub) < h1):
        raise InputError("the web meets the hub outside its length", source, "wheel.hub_start")
    if not (0 < ti(r_rim) and to(r_rim) < wheel.rim_width):
        raise InputError("the web meets the rim outside its width", source, "wheel.web.points")
    tread, tread_radii = tread_profile(wheel, band, source)
    fh, fr = wheel.web_hub_fillet, wheel.web_rim_fillet
    up_outer = [(t, r) for t, r in outer if r_hub < r < r_rim]
    down_inner = [(t, r) for t, r in inner[::-1] if r_hub < r < r_rim]
    V, R, L = [], [], []

    def add(point, radius, label):
        V.append(tuple(point))
        R.append(radius)
        L.append(label)

    add((h0, 0.0), 0.0, "hub_bore")  # the bore radius (the axle's) is set by the caller
    add((h1, 0.0), 0.0, "hub_face_outer")
    add((h1, r_hub), 0.0, "hub_top")
    add((to(r_hub), r_hub), fh, "web")
    for p in up_outer:
        add(p, 0.0, "web")
    add((to(r_rim), r_rim), fr, "rim_bottom")
    add((wheel.rim_width, r_rim), 0.0, "rim_face")
    for k in range(len(tread) - 1, -1, -1):
        add(tread[k], tread_radii[k], "profile")
    L[-1] = "back_face"
    add((0.0, r_rim), 0.0, "rim_bottom")
    add((ti(r_rim), r_rim), fr, "web")
    for p in down_inner:
        add(p, 0.0, "web")
    add((ti(r_hub), r_hub), fh, "hub_top")
    add((h0, r_hub), 0.0, "hub_face_inner")
    return np.array(V), np.array(R), L


def classify_tread(segments: list[Segment], rolling_circle: float, band: float) -> list[Segment]:
    """Split the wheel's ``profile`` edges into ``tread_band``, ``flange`` and ``tread`` (in t, r)."""
    def mid_t(s: Segment) -> float:
        return float(s.points(8).mean(axis=0)[0]) if s.centre is not None else 0.5 * (s.start[0] + s.end[0])

    steep = [max(s.start[0], s.end[0]) for s in segments if s.label == "profile"
             and mid_t(s) < rolling_circle - band / 2
             and abs(s.end[1] - s.start[1]) > FLANGE_SLOPE * abs(s.end[0] - s.start[0])]
    flange_end = max(steep) if steep else 0.0
    out = []
    lo, hi = rolling_circle - band / 2 - 1e-9, rolling_circle + band / 2 + 1e-9
    for s in segments:
        if s.label == "profile":
            if lo <= min(s.start[0], s.end[0]) and max(s.start[0], s.end[0]) <= hi:
                label = "tread_band"
            elif mid_t(s) <= flange_end + 1e-9:
                label = "flange"
            else:
                label = "tread"
            s = Segment(s.start, s.end, s.centre, label)
        out.append(s)
    return out


# ------------------------------------------------------------------------------- discs and gear
def hub_web_ring_outline(part: HubWebRing, r_axle: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Corners (y, r), fillet radii and labels of a disc or gear: hub, central web, ring."""
    p, f = part.position, part.fillet
    hl, wt, rw = part.hub_length / 2, part.web_thickness / 2, part.ring_width / 2
    rh, ri, ro = part.hub_diameter / 2, part.ring_inner_diameter / 2, part.ring_outer_diameter / 2
    raw = [
        ((p - hl, r_axle), 0.0, "hub_bore"), ((p + hl, r_axle), 0.0, "hub_face"), ((p + hl, rh), 0.0, "hub_top"),
        ((p + wt, rh), f, "web"), ((p + wt, ri), f, "ring_bottom"), ((p + rw, ri), 0.0, "ring_face"),
        ((p + rw, ro), 0.0, "ring_top"), ((p - rw, ro), 0.0, "ring_face"), ((p - rw, ri), 0.0, "ring_bottom"),
        ((p - wt, ri), f, "web"), ((p - wt, rh), f, "hub_top"), ((p - hl, rh), 0.0, "hub_face"),
    ]
    V, R, L = [], [], []
    for point, radius, label in raw:  # a web as wide as the hub or ring leaves coincident corners
        if V and np.allclose(V[-1], point):
            L[-1] = label
            R[-1] = 0.0
            continue
        V.append(point)
        R.append(radius)
        L.append(label)
    return np.array(V), np.array(R), L


# ------------------------------------------------------------------------------------ all parts
def part_extents(spec: WheelsetSpec) -> dict[str, tuple[str, float, float]]:
    """Axial extent (spec field, y_min, y_max) of each part mounted on the axle, m."""
    w, yb = spec.wheel, spec.flange_back_y
    t0, t1 = min(w.hub_start, 0.0), max(w.hub_start + w.hub_length, w.rim_width)
    ext = {"wheel_left": ("wheel", yb + t0, yb + t1), "wheel_right": ("wheel", -yb - t1, -yb - t0)}
    for k, d in enumerate(spec.discs, start=1):
        half = max(d.hub_length, d.ring_width) / 2
        ext[f"disc_{k}"] = (f"discs[{k - 1}]", d.position - half, d.position + half)
    if spec.gear is not None:
        half = max(spec.gear.hub_length, spec.gear.ring_width) / 2
        ext["gear"] = ("gear", spec.gear.position - half, spec.gear.position + half)
    return ext


def hub_extent(spec: WheelsetSpec, name: str) -> tuple[float, float]:
    """y range of a part's bore on the axle."""
    w, yb = spec.wheel, spec.flange_back_y
    if name == "wheel_left":
        return yb + w.hub_start, yb + w.hub_start + w.hub_length
    if name == "wheel_right":
        return -yb - w.hub_start - w.hub_length, -yb - w.hub_start
    part = spec.gear if name == "gear" else spec.discs[int(name.split("_")[1]) - 1]
    return part.position - part.hub_length / 2, part.position + part.hub_length / 2


def part_outlines(spec: WheelsetSpec) -> list[Outline]:
    """Filleted, labelled outlines of every part, in the wheelset frame (y, r)."""
    source = spec.source
    outlines = []
    try:
        V, R, L = axle_outline(spec.axle)
        outlines.append(Outline("axle", spec.axle.material, tuple(fillet(V, R, L)), "axle.sections"))
    except ProfileError as exc:
        raise InputError(f"axle profile: {exc}", source, "axle.sections") from None
    band = spec.mesh.tread_band
    for side, sign in (("left", 1.0), ("right", -1.0)):
        name = f"wheel_{side}"
        y0, y1 = hub_extent(spec, name)
        r_bore = axle_radius_under(spec.axle, y0, y1)
        V, R, L = wheel_outline(spec.wheel, band, source)
        V[:2, 1] = r_bore
        try:
            segs = classify_tread(fillet(V, R, L), spec.wheel.rolling_circle, band)
        except ProfileError as exc:
            raise InputError(f"wheel profile: {exc}", source, "wheel") from None
        yb = spec.flange_back_y
        placed = [_place(s, lambda t: sign * (yb + t)) for s in segs]
        outlines.append(Outline(name, spec.wheel.material, tuple(placed), "wheel"))
    parts = [(f"disc_{k}", d, f"discs[{k - 1}]") for k, d in enumerate(spec.discs, start=1)]
    if spec.gear is not None:
        parts.append(("gear", spec.gear, "gear"))
    for name, part, field_name in parts:
        y0, y1 = hub_extent(spec, name)
        V, R, L = hub_web_ring_outline(part, axle_radius_under(spec.axle, y0, y1))
        if part.hub_diameter / 2 <= V[0, 1]:
            raise InputError("hub_diameter must be larger than the axle under it", source, f"{field_name}.hub_diameter")
        try:
            outlines.append(Outline(name, part.material, tuple(fillet(V, R, L)), field_name))
        except ProfileError as exc:
            raise InputError(f"{part.kind} profile: {exc}", source, field_name) from None
    return outlines


def _place(s: Segment, y_of_t) -> Segment:
    def p(q):
        return (float(y_of_t(q[0])), float(q[1]))

    return Segment(p(s.start), p(s.end), None if s.centre is None else p(s.centre), s.label)
