"""Closed 2-D profiles in the (y, r) half-plane, with filleted corners, and their solids of revolution.

A part of the wheelset is the solid swept by a profile turning about the axle axis y. The profile
is a closed polygon whose corners may carry fillet radii; :func:`fillet` turns it into line and
circular-arc segments (what gmsh builds), and :func:`revolution_properties` integrates the exact
volume, centre of mass and inertia tensor of the swept solid from those segments (arcs are
integrated on 512 chords each, a relative error below 1e-6), the reference against which the
meshed body is checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segment:
    """A line (``centre is None``) or a circular arc from ``start`` to ``end``; points are (y, r), m."""

    start: tuple[float, float]
    end: tuple[float, float]
    centre: tuple[float, float] | None = None
    label: str = ""

    def points(self, n_arc: int = 512) -> np.ndarray:
        """Points along the segment, start included, end excluded, shape (k, 2)."""
        if self.centre is None:
            return np.array([self.start])
        c = np.asarray(self.centre)
        a0 = np.arctan2(*(np.asarray(self.start) - c)[::-1])
        a1 = np.arctan2(*(np.asarray(self.end) - c)[::-1])
        sweep = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi  # fillets turn by less than pi
        radius = np.linalg.norm(np.asarray(self.start) - c)
        angles = a0 + sweep * np.arange(n_arc) / n_arc
        return c + radius * np.column_stack([np.cos(angles), np.sin(angles)])


class ProfileError(ValueError):
    """A profile that cannot be built (a fillet that does not fit, a self-touching outline)."""


def fillet(vertices: np.ndarray, radii: np.ndarray, labels: list[str] | None = None) -> list[Segment]:
    """Segments of a closed polygon with circular fillets at its corners.

    Parameters
    ----------
    vertices : ndarray, shape (n, 2)
        Corners (y, r) in order, m; the polygon closes from the last back to the first.
    radii : ndarray, shape (n,)
        Fillet radius at each corner, m (0: a sharp corner; ignored where the corner is straight).
    labels : list of str, optional
        Name of each edge (edge i runs from corner i to corner i + 1); a fillet between two edges
        of the same name takes that name, other fillets are called ``"fillet"``.

    Raises
    ------
    ProfileError
        When a fillet's tangent points do not fit on its two edges (named by corner index).
    """
    P = np.asarray(vertices, dtype=float)
    R = np.asarray(radii, dtype=float)
    n = len(P)
    cut_in = np.zeros(n)  # distance of the tangent points from each corner
    geometry = []
    for i in range(n):
        a, b, c = P[i - 1], P[i], P[(i + 1) % n]
        u, v = a - b, c - b
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        if lu == 0 or lv == 0:
            raise ProfileError(f"corner {i} repeats a point")
        u, v = u / lu, v / lv
        angle = np.arccos(np.clip(u @ v, -1.0, 1.0))  # interior angle between the edges
        if angle < 1e-9:
            raise ProfileError(f"the outline folds back on itself at corner {i}")
        straight = np.pi - angle < 1e-9
        cut_in[i] = R[i] / np.tan(angle / 2) if R[i] > 0 and not straight else 0.0
        geometry.append((u, v, angle))
    for i in range(n):
        edge = np.linalg.norm(P[(i + 1) % n] - P[i])
        if cut_in[i] + cut_in[(i + 1) % n] > edge * (1 + 1e-12):
            raise ProfileError(f"fillets at corners {i} and {(i + 1) % n} do not fit on their edge")
    segments: list[Segment] = []
    entry = []  # per corner: (point where the corner starts, point where it ends, arc centre)
    for i in range(n):
        u, v, angle = geometry[i]
        b = P[i]
        if cut_in[i] == 0:
            entry.append((tuple(b), tuple(b), None))
            continue
        t_in, t_out = b + u * cut_in[i], b + v * cut_in[i]
        bisector = (u + v) / np.linalg.norm(u + v)
        centre = b + bisector * R[i] / np.sin(angle / 2)
        entry.append((tuple(t_in), tuple(t_out), tuple(centre)))
    labels = list(labels) if labels is not None else [""] * n
    for i in range(n):
        t_in, t_out, centre = entry[i]
        if centre is not None:
            same = labels[i - 1] == labels[i]
            segments.append(Segment(t_in, t_out, centre, labels[i] if same else "fillet"))
        nxt = entry[(i + 1) % n][0]
        if np.linalg.norm(np.subtract(nxt, t_out)) > 1e-12:
            segments.append(Segment(t_out, nxt, None, labels[i]))
    return segments


def polygon(segments: list[Segment], n_arc: int = 512) -> np.ndarray:
    """The closed outline as a dense polygon (arcs on ``n_arc`` chords), shape (k, 2)."""
    return np.vstack([s.points(n_arc) for s in segments])


@dataclass(frozen=True)
class RevolutionProperties:
    """Volume (m^3), mass (kg), centre of mass (m) and inertia about it (kg m^2) of a swept solid."""

    volume: float
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray


def revolution_properties(outline: np.ndarray, density: float) -> RevolutionProperties:
    """Exact properties of the solid swept by a closed (y, r) polygon turning about the y axis.

    With dA the profile area element: V = 2 pi int r dA, y_c = 2 pi int r y dA / V,
    I_yy = 2 pi rho int r^3 dA, I_xx = I_zz = 2 pi rho int (r^3 / 2 + r y^2) dA (about the origin),
    each area integral evaluated exactly on the polygon by Green's theorem.
    """
    y, r = outline[:, 0], outline[:, 1]
    y1, r1 = np.roll(y, -1), np.roll(r, -1)
    # int f dA = closed integral of F dy with dF/dr = f ... use the r-antiderivative along each
    # edge, parametrised linearly: r(t) = r + t dr, y(t) = y + t dy, dA integrals by Gauss-Legendre
    # of degree high enough to be exact for the polynomial integrands (degree <= 5 in t).
    t, w = np.polynomial.legendre.leggauss(4)
    t, w = 0.5 * (t + 1), 0.5 * w
    rt = r[:, None] + t[None, :] * (r1 - r)[:, None]
    yt = y[:, None] + t[None, :] * (y1 - y)[:, None]
    dy = (y1 - y)[:, None]

    def area_integral(primitive_in_r: np.ndarray) -> float:
        # Green: int_A f dA = -closed int G dy with G = int_0^r f dr' (orientation fixed below)
        return float(-np.sum(w * primitive_in_r * dy))

    sign = np.sign(area_integral(rt))  # int 1 dA must come out positive
    i_r = sign * area_integral(rt**2 / 2)  # int r dA
    i_ry = sign * area_integral(rt**2 / 2 * yt)
    i_ry2 = sign * area_integral(rt**2 / 2 * yt**2)
    i_r3 = sign * area_integral(rt**4 / 4)
    volume = 2 * np.pi * i_r
    mass = density * volume
    yc = 2 * np.pi * i_ry / volume
    i_yy = 2 * np.pi * density * i_r3
    i_xx_origin = 2 * np.pi * density * (i_r3 / 2 + i_ry2)
    i_xx = i_xx_origin - mass * yc**2
    return RevolutionProperties(volume, mass, np.array([0.0, yc, 0.0]), np.diag([i_xx, i_yy, i_xx]))


def combine(parts: list[RevolutionProperties]) -> RevolutionProperties:
    """Properties of several coaxial solids taken together (parallel-axis theorem along y)."""
    mass = sum(p.mass for p in parts)
    yc = sum(p.mass * p.centre_of_mass[1] for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.centre_of_mass[1] - yc
        inertia += p.inertia + p.mass * d**2 * np.diag([1.0, 0.0, 1.0])
    return RevolutionProperties(sum(p.volume for p in parts), mass, np.array([0.0, yc, 0.0]), inertia)
