"""The wheelset spec file (TOML): what a parametric wheelset is made of, read and checked.

Every dimension is in metres. The format, field by field, is in ``meshes/specs/README.md``; the
presets next to it are complete examples. Reading a spec checks every field and raises
:class:`~wheelflex.errors.InputError` naming the file and the field path
(``axle.sections[2].diameter``) at the first problem, before anything is built.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fe.materials import Material, check_material
from wheelflex.errors import InputError

SPEC_DIR = Path(__file__).with_name("specs")
AXLE_SECTION_NAMES = ("journal", "dust_guard", "wheel_seat", "body", "disc_seat", "gear_seat", "collar")


#: gauge (m): 600 mm narrow gauge to 1676 mm Indian broad gauge, with room either side; a spec
#: written in millimetres fails these by a factor 1000
PLAUSIBLE_GAUGE = (0.5, 1.8)
#: wheel diameter (m): tram and low-floor wheels to 1250 mm locomotive wheels, with room either side
PLAUSIBLE_WHEEL_DIAMETER = (0.25, 1.6)


@dataclass(frozen=True)
class AxleSection:
    """A cylindrical length of the axle; ``transition`` (m) tapers into it from the previous one."""

    name: str
    diameter: float
    length: float
    fillet: float = 0.0
    transition: float = 0.0


@dataclass(frozen=True)
class Axle:
    """Stepped axle. With ``symmetric`` the sections run from the left end to the middle and the last
    one is the full central length; otherwise they run from the left end (y > 0) to the right end."""

    material: str
    sections: tuple[AxleSection, ...]
    symmetric: bool = True
    bore_diameter: float = 0.0


@dataclass(frozen=True)
class Wheel:
    """Monobloc wheel; ``t`` is measured from the flange-back (inner) face outwards, ``r`` radially."""

    material: str
    diameter: float
    rolling_circle: float
    rim_width: float
    rim_thickness: float
    flange_height: float
    flange_thickness: float
    cone: float
    hub_start: float
    hub_length: float
    hub_diameter: float
    web_points: tuple[tuple[float, float], ...]
    web_thickness: float
    web_hub_fillet: float
    web_rim_fillet: float
    profile: Path | None = None


@dataclass(frozen=True)
class HubWebRing:
    """A brake disc or a gear: hub on the axle, a web, and a ring (friction ring, or the gear's
    pitch-circle ring); ``position`` is the y of the web's mid-plane, m."""

    kind: str
    material: str
    position: float
    hub_length: float
    hub_diameter: float
    web_thickness: float
    ring_inner_diameter: float
    ring_outer_diameter: float
    ring_width: float
    fillet: float = 0.0


@dataclass(frozen=True)
class MeshOptions:
    """Element size (m), order, local refinement factor, tread band width (m), nodes on each rolling
    circle, and the smallest scaled Jacobian (gmsh SICN) accepted."""

    size: float = 0.04
    order: int = 2
    local_factor: float = 0.5
    tread_band: float = 0.02
    ring_nodes: int = 120
    min_quality: float = 0.01


@dataclass(frozen=True)
class WheelsetSpec:
    """A complete parametric wheelset: track, axle, wheels, discs, gear, materials, mesh options."""

    name: str
    source: str
    gauge: float
    contact_offset: float
    axle: Axle
    wheel: Wheel
    discs: tuple[HubWebRing, ...]
    gear: HubWebRing | None
    materials: dict[str, Material]
    mesh: MeshOptions = field(default_factory=MeshOptions)
    description: str = ""

    @property
    def rolling_circle_y(self) -> float:
        """|y| of each rolling circle: half the gauge plus the gauge-face-to-rolling-circle offset."""
        return self.gauge / 2 + self.contact_offset

    @property
    def flange_back_y(self) -> float:
        """|y| of each wheel's flange-back face (half the back-to-back distance)."""
        return self.rolling_circle_y - self.wheel.rolling_circle


class TableReader:
    """Typed access to a TOML table, with errors that name the file and the field path."""

    def __init__(self, table: dict, source: str, path: str = "") -> None:
        self.table, self.source, self.path = table, source, path
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, problem: str) -> InputError:
        return InputError(problem, self.source, self.where(key))

    def get(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                import difflib

                close = difflib.get_close_matches(key, [k for k in self.table if k not in self.used], n=1)
                raise self.fail(key, f"missing (the table has {close[0]!r}: a misspelling?)" if close else "missing")
            return default
        return self.table[key]

    def number(self, key: str, default: Any = ..., minimum: float | None = 0.0, positive: bool = True) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(key, f"must be a number, got {value!r}")
        if positive and value <= 0 and minimum == 0.0:
            raise self.fail(key, f"must be positive, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be at least {minimum:g}, got {value!r}")
        return float(value)

    def text(self, key: str, default: Any = ...) -> str:
        value = self.get(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {value!r}")
        return value

    def sub(self, key: str, default: Any = ...) -> "TableReader":
        value = self.get(key, default)
        if not isinstance(value, dict):
            raise self.fail(key, "must be a table")
        return TableReader(value, self.source, self.where(key))

    def items(self, key: str, default: Any = ...) -> list["TableReader"]:
        value = self.get(key, default)
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, "must be an array of tables")
        return [TableReader(v, self.source, f"{self.where(key)}[{i}]") for i, v in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.fail(unknown[0], "unknown field (a misspelling?)")


def read_toml(path: str | os.PathLike[str]) -> dict:
    """A TOML file's contents, or an :class:`InputError` naming the file (missing, unreadable, bad TOML)."""
    source = str(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", source) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", source) from None


def read_materials(mats: "TableReader") -> dict[str, Material]:
    """The ``[materials]`` table: NAME = {E, nu, rho}, each checked (errors name materials.NAME.FIELD)."""
    materials = {}
    for name in mats.table:
        m = mats.sub(name)
        values = {k: m.number(k, positive=(k != "nu"), minimum=(0.0 if k != "nu" else None)) for k in ("E", "nu", "rho")}
        m.done()
        try:
            check_material(Material(**values), source=f"{mats.source}: materials.{name}")
        except InputError as exc:
            raise InputError(exc.problem, mats.source, f"{m.path}.{exc.field}") from None
        materials[name] = Material(**values)
    return materials


def load_spec(path: str | os.PathLike[str]) -> WheelsetSpec:
    """Read and check a wheelset spec file."""
    return parse_spec(read_toml(path), str(path), base=Path(path).parent)


def preset_path(name: str) -> Path:
    """The spec file of a shipped preset (``standard``, ``locomotive``, ``freight``)."""
    path = SPEC_DIR / f"{name}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in SPEC_DIR.glob("*.toml")))
        raise InputError(f"no preset {name!r} (presets: {known})", "--preset", name)
    return path


def load_preset(name: str) -> WheelsetSpec:
    return load_spec(preset_path(name))


def parse_spec(data: dict, source: str, base: Path | None = None) -> WheelsetSpec:
    """Build and check a :class:`WheelsetSpec` from the parsed TOML ``data``."""
    top = TableReader(data, source)
    materials = read_materials(top.sub("materials"))

    def material(reader: TableReader) -> str:
        name = reader.text("material")
        if name not in materials:
            raise reader.fail("material", f"no material {name!r} in [materials] ({', '.join(materials)})")
        return name

    track = top.sub("track")
    gauge = track.number("gauge")
    if not PLAUSIBLE_GAUGE[0] <= gauge <= PLAUSIBLE_GAUGE[1]:
        raise track.fail("gauge", f"{gauge:g} m is not a railway gauge ({PLAUSIBLE_GAUGE[0]:g}..{PLAUSIBLE_GAUGE[1]:g} m); "
                                  "spec lengths are in metres")
    contact_offset = track.number("contact_offset", 0.0325)
    track.done()

    ax = top.sub("axle")
    sections = []
    for s in ax.items("sections"):
        name = s.text("name")
        if name not in AXLE_SECTION_NAMES:
            raise s.fail("name", f"unknown section {name!r} ({', '.join(AXLE_SECTION_NAMES)})")
        sections.append(AxleSection(
            name, s.number("diameter"), s.number("length"), s.number("fillet", 0.0, positive=False),
            s.number("transition", 0.0, positive=False),
        ))
        s.done()
    if not sections:
        raise ax.fail("sections", "no sections")
    symmetric = ax.get("symmetric", True)
    if not isinstance(symmetric, bool):
        raise ax.fail("symmetric", "must be true or false")
    axle = Axle(material(ax), tuple(sections), symmetric, ax.number("bore_diameter", 0.0, positive=False))
    ax.done()
    smallest = min(s.diameter for s in sections)
    if axle.bore_diameter >= smallest:
        raise InputError(
            f"bore {axle.bore_diameter:g} m is not smaller than the smallest section ({smallest:g} m)",
            source, "axle.bore_diameter",
        )

    wh = top.sub("wheel")
    web = wh.sub("web")
    points = web.get("points")
    if (not isinstance(points, list) or len(points) < 2
            or not all(isinstance(p, list) and len(p) == 2 and all(isinstance(c, (int, float)) for c in p) for p in points)):
        raise web.fail("points", "must be a list of at least two [t, r] pairs")
    profile = wh.get("profile", None)
    if profile is not None:
        if not isinstance(profile, str):
            raise wh.fail("profile", "must be a file name")
        profile = (base or Path(".")) / profile
        if not profile.is_file():
            raise wh.fail("profile", f"no such profile file {str(profile)!r}")
    wheel = Wheel(
        material=material(wh), diameter=wh.number("diameter"), rolling_circle=wh.number("rolling_circle"),
        rim_width=wh.number("rim_width"), rim_thickness=wh.number("rim_thickness"),
        flange_height=wh.number("flange_height"), flange_thickness=wh.number("flange_thickness"),
        cone=wh.number("cone", 40.0), hub_start=wh.number("hub_start", minimum=None, positive=False),
        hub_length=wh.number("hub_length"), hub_diameter=wh.number("hub_diameter"),
        web_points=tuple((float(t), float(r)) for t, r in points), web_thickness=web.number("thickness"),
        web_hub_fillet=web.number("hub_fillet", 0.0, positive=False),
        web_rim_fillet=web.number("rim_fillet", 0.0, positive=False), profile=profile,
    )
    web.done()
    wh.done()
    if not PLAUSIBLE_WHEEL_DIAMETER[0] <= wheel.diameter <= PLAUSIBLE_WHEEL_DIAMETER[1]:
        raise wh.fail("diameter", f"{wheel.diameter:g} m is not a railway wheel ({PLAUSIBLE_WHEEL_DIAMETER[0]:g}.."
                                  f"{PLAUSIBLE_WHEEL_DIAMETER[1]:g} m); spec lengths are in metres")
    if wheel.rolling_circle >= wheel.rim_width:
        raise InputError("the rolling circle must lie on the rim (< rim_width)", source, "wheel.rolling_circle")
    if wheel.rim_thickness >= wheel.diameter / 2 - wheel.hub_diameter / 2:
        raise InputError("rim reaches below the hub", source, "wheel.rim_thickness")

    def hub_web_ring(r: TableReader, kind: str) -> HubWebRing:
        part = HubWebRing(
            kind=kind, material=material(r), position=r.number("position", minimum=None, positive=False),
            hub_length=r.number("hub_length"), hub_diameter=r.number("hub_diameter"),
            web_thickness=r.number("web_thickness"), ring_inner_diameter=r.number("ring_inner_diameter"),
            ring_outer_diameter=r.number("ring_outer_diameter"), ring_width=r.number("ring_width"),
            fillet=r.number("fillet", 0.0, positive=False),
        )
        r.done()
        if not part.ring_inner_diameter > part.hub_diameter:
            raise r.fail("ring_inner_diameter", "must be larger than hub_diameter")
        if not part.ring_outer_diameter > part.ring_inner_diameter:
            raise r.fail("ring_outer_diameter", "must be larger than ring_inner_diameter")
        if part.web_thickness > min(part.hub_length, part.ring_width):
            raise r.fail("web_thickness", "is wider than the hub or the ring")
        return part

    discs = tuple(hub_web_ring(r, "disc") for r in top.items("discs", []))
    gear = hub_web_ring(top.sub("gear"), "gear") if "gear" in data else None
    top.used.add("gear")

    mo = top.sub("mesh", {})
    order = mo.get("order", 2)
    if order not in (1, 2):
        raise mo.fail("order", f"must be 1 or 2, got {order!r}")
    ring_nodes = mo.get("ring_nodes", 120)
    if not isinstance(ring_nodes, int) or isinstance(ring_nodes, bool) or ring_nodes < 8:
        raise mo.fail("ring_nodes", f"must be an integer >= 8, got {ring_nodes!r}")
    mesh = MeshOptions(
        size=mo.number("size", 0.04), order=order, local_factor=mo.number("local_factor", 0.5),
        tread_band=mo.number("tread_band", 0.02), ring_nodes=ring_nodes,
        min_quality=mo.number("min_quality", 0.01, positive=False),
    )
    mo.done()
    if mesh.local_factor > 1:
        raise InputError("must be in (0, 1]", source, "mesh.local_factor")

    name = top.text("name", Path(source).stem)
    description = top.text("description", "")
    top.done()
    spec = WheelsetSpec(name, source, gauge, contact_offset, axle, wheel, discs, gear, materials, mesh, description)
    check_layout(spec)
    from .outlines import part_outlines

    part_outlines(spec)  # every profile (fillets, web, tread, a tabulated profile) is checked now
    return spec


def with_mesh(spec: WheelsetSpec, **changes: Any) -> WheelsetSpec:
    """The same wheelset with some mesh options changed (``size``, ``order``, ...)."""
    from dataclasses import replace

    return replace(spec, mesh=replace(spec.mesh, **{k: v for k, v in changes.items() if v is not None}))


def check_layout(spec: WheelsetSpec) -> None:
    """Parts must sit on the axle, inside its length, and not overlap each other."""
    from .outlines import axle_length, axle_radius_under, hub_extent, part_extents

    half = axle_length(spec.axle) / 2
    extents = part_extents(spec)
    names = list(extents)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            _, a0, a1 = extents[a]
            fb, b0, b1 = extents[b]
            if a0 < b1 - 1e-9 and b0 < a1 - 1e-9:
                raise InputError(f"{b} overlaps {a} along the axle ({b0:.3f} .. {b1:.3f} m against {a0:.3f} .. {a1:.3f} m)",
                                 spec.source, fb)
    for name, (field_name, y0, y1) in extents.items():
        if y0 < -half or y1 > half:
            raise InputError(f"{name} ({y0:.3f} .. {y1:.3f} m) is off the axle (+-{half:.3f} m)", spec.source, field_name)
        try:
            axle_radius_under(spec.axle, *hub_extent(spec, name))
        except ValueError as exc:
            raise InputError(f"{name}: {exc}", spec.source, field_name) from None
