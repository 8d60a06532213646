"""A parametric wheelset meshed with gmsh: one command from a spec file to named quadratic tets.

Each part's (y, r) outline (:mod:`meshes.outlines`) becomes a plane surface in the x-y plane
(x = r) and is revolved a full turn about the y axis with the OCC kernel; the solids are then
fragmented together, so that a wheel's bore and the axle's wheel seat become one shared face and
the mesh is conforming across the pressed (here: bonded) fits. Faces are named from the outline
edge they lie on, which is how ``journal_left``, ``tread_right`` and the rest are found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fe.materials import Material
from fe.mesh import Mesh
from fe.progress import step
from wheelflex.errors import InputError

from .gmsh_model import QualityReport, bounding_volumes, entity_points, mesh_volumes, quiet_stdout, read_back
from .outlines import Outline, hub_extent, part_outlines
from .primitives import gmsh_session
from .profile import RevolutionProperties, Segment, combine, polygon, revolution_properties
from .selectors import is_circle
from .spec import WheelsetSpec

#: distance (m) within which a face point counts as lying on an outline edge
ON_EDGE = 1e-6


@dataclass(frozen=True)
class MeshedWheelset:
    """A meshed wheelset: the mesh, each volume block's material, the quality report and the
    exact properties of the solids of revolution it was meshed from."""

    mesh: Mesh
    materials: dict[str, Material]
    quality: QualityReport
    exact: RevolutionProperties
    exact_by_part: dict[str, RevolutionProperties]
    spec: WheelsetSpec


def exact_properties(spec: WheelsetSpec, outlines: list[Outline] | None = None) -> dict[str, RevolutionProperties]:
    """Volume, mass, centre of mass and inertia of each part from its outline (no mesh)."""
    return {
        o.name: revolution_properties(polygon(list(o.segments)), spec.materials[o.material].rho)
        for o in (outlines if outlines is not None else part_outlines(spec))
    }


def build_wheelset(
    spec: WheelsetSpec, progress: bool = False, step_file: str | None = None, msh_file: str | None = None
) -> MeshedWheelset:
    """Build, mesh and check the wheelset of ``spec``.

    Parameters
    ----------
    spec
        The wheelset (see :func:`meshes.spec.load_spec`).
    progress
        Show the steps and gmsh's meshing progress on stderr.
    step_file
        Also write the joined geometry (before meshing) as STEP to this path.
    msh_file
        Also write the mesh as gmsh .msh 4.1 with its physical groups to this path (only once
        every check has passed).
    """
    outlines = part_outlines(spec)
    exact_by_part = exact_properties(spec, outlines)
    with gmsh_session(f"wheelset_{spec.name}", verbose=progress) as gmsh:
        with step("building the parts (OCC)", progress):
            volume_of = _build_solids(gmsh, outlines)
        names = {tag: name for name, tag in volume_of.items()}
        if step_file is not None:
            with quiet_stdout():  # OCC's STEP writer prints its statistics straight to stdout
                gmsh.write(step_file)
        ring_curves = _rolling_circles(gmsh, spec)
        for name, tag in ring_curves.items():
            gmsh.model.mesh.setTransfiniteCurve(tag, spec.mesh.ring_nodes + 1)
            gmsh.model.addPhysicalGroup(1, [tag], name=name)
        for name, tag in volume_of.items():
            gmsh.model.addPhysicalGroup(3, [tag], name=name)

        def name_faces() -> None:  # once the curves carry nodes that say where each face lies
            for name, tags in _name_faces(gmsh, spec, outlines, volume_of).items():
                gmsh.model.addPhysicalGroup(2, sorted(tags), name=name)

        quality = mesh_volumes(
            gmsh, spec.mesh.size, spec.mesh.order, names, spec.mesh.min_quality, spec.source,
            "mesh.min_quality", size_at=_local_sizes(spec, outlines), progress=progress,
            after_curves=name_faces,
        )
        mesh = read_back(gmsh, f"{spec.source} (mesh h={spec.mesh.size:g} m)")
        if msh_file is not None:
            gmsh.write(msh_file)
    materials = {o.name: spec.materials[o.material] for o in outlines}
    return MeshedWheelset(mesh, materials, quality, combine(list(exact_by_part.values())), exact_by_part, spec)


def _build_solids(gmsh, outlines: list[Outline]) -> dict[str, int]:
    occ = gmsh.model.occ
    dimtags = []
    for o in outlines:
        point = {}

        def p(q: tuple[float, float]) -> int:
            key = (round(q[0], 12), round(q[1], 12))
            if key not in point:
                point[key] = occ.addPoint(q[1], q[0], 0.0)  # (y, r) -> x = r, y = y, z = 0
            return point[key]

        curves = []
        for s in o.segments:
            if s.centre is None:
                curves.append(occ.addLine(p(s.start), p(s.end)))
            else:
                curves.append(occ.addCircleArc(p(s.start), p(s.centre), p(s.end)))
        surface = occ.addPlaneSurface([occ.addCurveLoop(curves)])
        out = occ.revolve([(2, surface)], 0, 0, 0, 0, 1, 0, 2 * math.pi)
        dimtags.append(next(dt for dt in out if dt[0] == 3))
    _, children = occ.fragment(dimtags[:1], dimtags[1:])
    occ.synchronize()
    volume_of = {}
    for o, kids in zip(outlines, children):
        vols = [t for d, t in kids if d == 3]
        if len(vols) != 1:
            raise InputError(f"{o.name} does not come out as one solid after joining the parts ({len(vols)} pieces)",
                             None, o.field)
        volume_of[o.name] = vols[0]
    return volume_of


def _distance_to_segment(points: np.ndarray, s: Segment) -> np.ndarray:
    """Distance (m) of (y, r) points to a line or arc segment."""
    a, b = np.asarray(s.start), np.asarray(s.end)
    if s.centre is None:
        ab = b - a
        t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
    c = np.asarray(s.centre)
    radius = np.linalg.norm(a - c)

    def angle(q: np.ndarray) -> np.ndarray:
        return np.arctan2(q[..., 1] - c[1], q[..., 0] - c[0])

    def wrap(x: np.ndarray) -> np.ndarray:
        return (x + np.pi) % (2 * np.pi) - np.pi

    sweep = wrap(angle(b) - angle(a))  # fillets turn by less than pi
    rel = wrap(angle(points) - angle(a)) * np.sign(sweep)
    within = (rel >= -1e-12) & (rel <= abs(sweep) + 1e-12)
    radial = np.abs(np.linalg.norm(points - c, axis=1) - radius)
    ends = np.minimum(np.linalg.norm(points - a, axis=1), np.linalg.norm(points - b, axis=1))
    return np.where(within, radial, ends)


def _face_label(gmsh, outline: Outline, surface: int) -> str | None:
    xyz = entity_points(gmsh, 2, surface)
    yr = np.column_stack([xyz[:, 1], np.hypot(xyz[:, 0], xyz[:, 2])])
    for s in outline.segments:
        if np.all(_distance_to_segment(yr, s) < ON_EDGE):
            return s.label
    return None


def _name_faces(gmsh, spec: WheelsetSpec, outlines: list[Outline], volume_of: dict[str, int]) -> dict[str, set[int]]:
    """Surface groups from outline labels, on the outer faces of each part."""
    by_name = {o.name: o for o in outlines}
    groups: dict[str, set[int]] = {}
    wanted = {"journal": "journal", "tread_band": "tread", "flange": "flange"}
    for name, vol in volume_of.items():
        o = by_name[name]
        for _, surf in gmsh.model.getBoundary([(3, vol)], oriented=False, combined=False):
            if len(bounding_volumes(gmsh, surf)) != 1:
                continue  # an interface between parts, not something the multibody model touches
            label = _face_label(gmsh, o, surf)
            if label is None:
                continue
            y = gmsh.model.occ.getCenterOfMass(2, surf)[1]
            side = "left" if y > 0 else "right"
            if name == "axle" and label == "journal":
                groups.setdefault(f"journal_{side}", set()).add(surf)
            elif name.startswith("wheel_") and label in wanted:
                groups.setdefault(f"{wanted[label]}_{name.split('_')[1]}", set()).add(surf)
            elif name.startswith("disc_") and label == "ring_face":
                groups.setdefault(f"{name}_faces", set()).add(surf)
            elif name == "gear" and label == "ring_top":
                groups.setdefault("gear_ring", set()).add(surf)
    expected = ["journal_left", "journal_right", "tread_left", "tread_right", "flange_left", "flange_right"]
    expected += [f"disc_{k}_faces" for k in range(1, len(spec.discs) + 1)]
    expected += ["gear_ring"] if spec.gear is not None else []
    missing = [g for g in expected if not groups.get(g)]
    if missing:
        raise InputError(f"no faces found for {', '.join(missing)} (a geometry the builder did not foresee)",
                         spec.source, "axle.sections" if "journal" in missing[0] else "wheel")
    return groups


def _rolling_circles(gmsh, spec: WheelsetSpec) -> dict[str, int]:
    """The circle edge at each rolling circle (the tread profile has a corner there)."""
    r0, yc = spec.wheel.diameter / 2, spec.rolling_circle_y
    found = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        hits = [c for _, c in gmsh.model.getEntities(1) if is_circle(gmsh.model.getBoundingBox(1, c), r0, sign * yc, 1e-5)]
        if len(hits) != 1:
            raise InputError(f"no rolling-circle edge found on the {side} wheel", spec.source, "wheel.rolling_circle")
        found[f"tread_ring_{side}"] = hits[0]
    return found


def _local_sizes(spec: WheelsetSpec, outlines: list[Outline]):
    """Local element size (m) at a point: finer at fillets, wheel seats and treads."""
    h = spec.mesh.size
    fine = h * spec.mesh.local_factor
    discs = []  # (y, r, radius, size)
    for o in outlines:
        for s in o.segments:
            if s.centre is not None and s.label == "fillet" and o.name in ("axle", "wheel_left", "wheel_right"):
                # the stress-bearing fillets (axle shoulders, web to hub and rim) are resolved;
                # a fillet also needs elements smaller than itself once the faces are curved
                radius = float(np.linalg.norm(np.subtract(s.start, s.centre)))
                discs.append((s.centre[0], s.centre[1], radius + fine / 2, float(np.clip(0.7 * radius, fine / 3, fine))))
    boxes = []  # (y0, y1, r0, r1, size)
    w, r_tread = spec.wheel, spec.wheel.diameter / 2
    for name in ("wheel_left", "wheel_right"):
        y0, y1 = hub_extent(spec, name)
        r_seat = next(s.start[1] for o in outlines if o.name == name for s in o.segments if s.label == "hub_bore")
        boxes.append((y0 - fine, y1 + fine, r_seat - 2 * fine, r_seat + 2 * fine, fine))  # wheel seat
        yb = spec.flange_back_y
        ya, yz = sorted((math.copysign(yb, y0) , math.copysign(yb + w.rim_width, y0)))
        boxes.append((ya - fine, yz + fine, r_tread - fine, r_tread + w.flange_height + fine, fine))  # tread, flange
    rb = spec.axle.bore_diameter / 2
    if rb > 0:  # a coarse mesh on the concave bore inverts once its faces are curved
        boxes.append((-1e3, 1e3, 0.0, 1.5 * rb, max(min(fine, 0.5 * rb), fine / 3)))
    discs_arr = np.array(discs) if discs else np.zeros((0, 4))
    boxes_arr = np.array(boxes)

    def size_at(x: float, y: float, z: float) -> float:
        r = math.hypot(x, z)
        size = h
        if len(discs_arr):
            near = np.hypot(discs_arr[:, 0] - y, discs_arr[:, 1] - r) < discs_arr[:, 2]
            if near.any():
                size = min(size, discs_arr[near, 3].min())
        inside = ((boxes_arr[:, 0] <= y) & (y <= boxes_arr[:, 1]) & (boxes_arr[:, 2] <= r) & (r <= boxes_arr[:, 3]))
        if inside.any():
            size = min(size, boxes_arr[inside, 4].min())
        return size

    return size_at


def _inside_point(outline: Outline) -> tuple[float, float]:
    """A point (y, r) inside a part's outline: 1 mm inwards from the middle of its longest edge."""
    poly = polygon(list(outline.segments), n_arc=16)
    lines = [s for s in outline.segments if s.centre is None]
    s = max(lines, key=lambda s: np.linalg.norm(np.subtract(s.end, s.start)))
    a, b = np.asarray(s.start), np.asarray(s.end)
    mid, d = 0.5 * (a + b), (b - a) / np.linalg.norm(b - a)
    for normal in (np.array([-d[1], d[0]]), np.array([d[1], -d[0]])):
        q = mid + 1e-3 * normal
        # ray casting along +y
        y, r = poly[:, 0], poly[:, 1]
        y1, r1 = np.roll(y, -1), np.roll(r, -1)
        cross = (r > q[1]) != (r1 > q[1])
        y_at = y + (q[1] - r) * (y1 - y) / np.where(r1 != r, r1 - r, 1.0)
        if np.count_nonzero(cross & (y_at > q[0])) % 2 == 1:
            return float(q[0]), float(q[1])
    raise AssertionError(f"no inside point found for {outline.name}")


def _num(x: float) -> str:
    return repr(float(x))


def selector_map(spec: WheelsetSpec) -> str:
    """The CAD selector map (TOML) that names this wheelset's parts, faces and rolling circles when
    its geometry comes back as STEP: what ``wheelflex mesh --step`` writes beside the STEP file."""
    outlines = part_outlines(spec)
    tol = 1e-4
    lines = ["# selector map written by wheelflex for the STEP export of " + spec.name, "", "[materials]"]
    for name, m in spec.materials.items():
        lines.append(f"{name} = {{ E = {_num(m.E)}, nu = {_num(m.nu)}, rho = {_num(m.rho)} }}")
    for o in outlines:
        y, r = _inside_point(o)
        lines += ["", f"[volumes.{o.name}]", f"point = [0.0, {_num(y)}, {_num(r)}]", f'material = "{o.material}"']

    def extent(segs: list[Segment]) -> tuple[float, float, float, float]:
        pts = np.vstack([np.vstack([s.points(16), [s.end]]) for s in segs])
        return pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max()

    def region(segs: list[Segment]) -> str:
        y0, y1, r0, r1 = extent(segs)
        return f"region = {{ y = [{_num(y0)}, {_num(y1)}], r = [{_num(r0)}, {_num(r1)}], tol = {tol} }}"

    by = {o.name: o for o in outlines}
    entries = []
    for side, sign in (("left", 1), ("right", -1)):
        journal = [s for s in by["axle"].segments if s.label == "journal" and sign * s.start[0] > 0]
        y0, y1, r0, _ = extent(journal)
        entries.append((f"journal_{side}", f"cylinder = {{ radius = {_num(r0)}, y = [{_num(y0)}, {_num(y1)}], tol = {tol} }}"))
        wheel = by[f"wheel_{side}"].segments
        entries.append((f"tread_{side}", region([s for s in wheel if s.label == "tread_band"])))
        entries.append((f"flange_{side}", region([s for s in wheel if s.label == "flange"])))
    for o in outlines:
        if o.name.startswith("disc_"):
            faces = [s for s in o.segments if s.label == "ring_face"]
            sel = ", ".join(f"{{ plane = {{ y = {_num(s.start[0])}, r = [{_num(min(s.start[1], s.end[1]))}, "
                            f"{_num(max(s.start[1], s.end[1]))}], tol = {tol} }} }}" for s in faces)
            entries.append((f"{o.name}_faces", f"any = [{sel}]"))
        if o.name == "gear":
            top = [s for s in o.segments if s.label == "ring_top"]
            y0, y1, _, r1 = extent(top)
            entries.append(("gear_ring", f"cylinder = {{ radius = {_num(r1)}, y = [{_num(y0)}, {_num(y1)}], tol = {tol} }}"))
    for name, selector in entries:
        lines += ["", f"[surfaces.{name}]", selector]
    for side, sign in (("left", 1), ("right", -1)):
        lines += ["", f"[curves.tread_ring_{side}]",
                  f"circle = {{ radius = {_num(spec.wheel.diameter / 2)}, y = {_num(sign * spec.rolling_circle_y)}, tol = {tol} }}",
                  f"nodes = {spec.mesh.ring_nodes}"]
    lines += ["", "[mesh]", f"size = {_num(spec.mesh.size)}", f"order = {spec.mesh.order}",
              f"min_quality = {_num(spec.mesh.min_quality)}", ""]
    return "\n".join(lines)
