"""Track alignment: the centreline a wheelset runs along, straight or a circular curve with cant,
the frame of the track at any point of it, and the bogie frame that follows it.

The centreline starts at the origin heading +x and has the constant signed curvature κ = 1/R
(R > 0 curves to the left, towards +y; κ = 0 is straight). At arc length s its heading is
α = κ s, its point c(s) = (sin α, 1 − cos α, 0)/κ (or (s, 0, 0) when straight), its tangent
t = (cos α, sin α, 0) and its horizontal left normal l₀ = (−sin α, cos α, 0). The centreline lies
at the height of the undeformed wheelset's axle, so the rail tops lie one rolling radius below it.

Cant raises the outer rail: the track plane turns about t by β = −sign(κ) φ (φ ≥ 0 the cant
angle), so its lateral axis is l = cos β l₀ + sin β e_z and its normal n = t × l = cos β e_z − sin β l₀.
(t, l, n) is the track frame: along the track, to the left in the track plane, and up from it.

A point p sits at arc length s where (p − c(s)) · t(s) = 0; for a circle, p − C = (R − y)(sin α, −cos α, 0)
plus its height, with C = (0, R, 0) the curve's centre and y the point's lateral offset, so
α = atan2(sign(κ) (p − C)_x, −sign(κ) (p − C)_y) as long as |y| < |R|.

The frame turns about e_z at κ per metre: d(t, l, n, c − C)/ds = κ e_z × (t, l, n, c − C). A frame
that moves along the track at speed V (a bogie frame) so turns at the yaw rate Ψ̇ = κ V, and its
points move at ȧ = V (t + κ e_z × (a − c)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .floating_frame import State
from .model import point_jacobian

#: cant is stated as the height of the outer rail over the inner one on this base (m, EN 13803
#: for standard gauge), so the cant angle is asin(cant / base)
CANT_BASE = 1.5

E_Z = np.array([0.0, 0.0, 1.0])
#: the axes of every frame of a straight track without cant, shared (so read-only)
INERTIAL_AXES = np.eye(3)
INERTIAL_AXES.flags.writeable = False


@dataclass(frozen=True, eq=False)
class TrackFrame:
    """The track at arc length ``s`` (m): centreline point ``origin`` (3,) m and ``axes`` (3, 3),
    its columns the unit tangent, lateral (to the left, in the track plane) and normal (up from
    the plane): track → inertial."""

    s: float
    origin: np.ndarray
    axes: np.ndarray

    @property
    def tangent(self) -> np.ndarray:
        return self.axes[:, 0]

    @property
    def lateral(self) -> np.ndarray:
        return self.axes[:, 1]

    @property
    def normal(self) -> np.ndarray:
        return self.axes[:, 2]

    def local(self, p: np.ndarray) -> np.ndarray:
        """(3,) the point p's offsets (along, lateral, normal) from the origin, m."""
        return self.axes.T @ (np.asarray(p, float) - self.origin)


@dataclass(frozen=True)
class Alignment:
    """A straight track or a circular curve of signed ``radius`` (m; > 0 to the left, ``inf``
    straight) with the ``cant`` angle (rad, ≥ 0, the outer rail raised)."""

    radius: float = math.inf
    cant: float = 0.0

    def __post_init__(self) -> None:
        if self.radius == 0 or math.isnan(self.radius):
            raise ValueError(f"curve radius must be non-zero, got {self.radius!r}")
        if not 0.0 <= self.cant < 0.5 * math.pi:
            raise ValueError(f"cant angle must be in [0, pi/2), got {self.cant!r}")

    @property
    def curvature(self) -> float:
        """κ = 1/R, 1/m (0 when straight)."""
        return 0.0 if math.isinf(self.radius) else 1.0 / self.radius

    @property
    def straight(self) -> bool:
        """True for a straight track without cant: the track frame is the inertial one."""
        return self.curvature == 0.0 and self.cant == 0.0

    @property
    def centre(self) -> np.ndarray:
        """(3,) the curve's centre C = (0, R, 0), m. ValueError on a straight track."""
        if self.curvature == 0.0:
            raise ValueError("a straight track has no centre")
        return np.array([0.0, self.radius, 0.0])

    def yaw_rate(self, speed: float) -> float:
        """Ψ̇ = κ V, rad/s: how fast a frame moving along the track at ``speed`` (m/s) turns."""
        return self.curvature * speed

    def centripetal(self, s: float, speed: float) -> np.ndarray:
        """(3,) the acceleration (m/s²) of a point moving along the centreline at ``speed``, at s:
        κ V² l₀, towards the centre."""
        k = self.curvature
        a = k * s
        return k * speed ** 2 * np.array([-math.sin(a), math.cos(a), 0.0])

    def frame_at(self, s: float) -> TrackFrame:
        """The track frame at arc length s (m)."""
        k = self.curvature
        if k == 0.0:
            origin = np.array([s, 0.0, 0.0])
            if self.cant == 0.0:  # the inertial axes (a contact asks twice a call)
                return TrackFrame(float(s), origin, INERTIAL_AXES)
            tangent, horizontal = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
        else:
            a = k * s
            ca, sa = math.cos(a), math.sin(a)
            origin = np.array([sa / k, (1.0 - ca) / k, 0.0])
            tangent, horizontal = np.array([ca, sa, 0.0]), np.array([-sa, ca, 0.0])
        beta = -math.copysign(self.cant, k) if k else self.cant
        cb, sb = math.cos(beta), math.sin(beta)
        lateral = cb * horizontal + sb * E_Z
        normal = cb * E_Z - sb * horizontal
        return TrackFrame(float(s), origin, np.column_stack([tangent, lateral, normal]))

    def locate(self, p: np.ndarray) -> TrackFrame:
        """The track frame at the arc length of the point p (3,) m (its foot on the centreline)."""
        k = self.curvature
        if k == 0.0:
            return self.frame_at(float(p[0]))
        sign = math.copysign(1.0, k)
        a = math.atan2(sign * p[0], -sign * (p[1] - self.radius))
        return self.frame_at(a / k)

    def point_velocity(self, frame: TrackFrame, point: np.ndarray, speed: float) -> np.ndarray:
        """(3,) m/s: the velocity of ``point``, fixed in a frame moving along the track at
        ``speed`` and at ``frame`` now: V (t + κ e_z × (point − origin))."""
        return speed * (frame.tangent + self.curvature * np.cross(E_Z, np.asarray(point, float) - frame.origin))


def cant_angle(cant: float) -> float:
    """The cant angle (rad) of the outer rail raised by ``cant`` (m) on :data:`CANT_BASE`."""
    return math.asin(cant / CANT_BASE)


@dataclass(frozen=True, eq=False)
class BogieSpringDamper:
    """Linear spring and damper between a material point of the wheelset and a point of a bogie
    frame that runs along the track at ``speed`` (m/s), its axes the track frame's (t, l, n):
    F = T (−k ∘ Tᵀ(p − a) − c ∘ Tᵀ(ṗ − ȧ) + preload), with the diagonal stiffness k (3,) N/m and
    damping c (3,) N s/m along (t, l, n), T the frame's axes and ``preload`` (3,) N along them.

    The anchor a(t) is the frame point at ``anchor`` = (s₀, y, h): arc length s₀ + V t, lateral
    offset y and height h (m) from the centreline. On a straight track without cant this is
    :class:`~mbs.model.PointSpringDamper` with its anchor moving at (V, 0, 0)."""

    x: np.ndarray
    shape: np.ndarray
    stiffness: tuple[float, float, float]
    damping: tuple[float, float, float]
    alignment: Alignment
    speed: float
    anchor: tuple[float, float, float]
    preload: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def anchor_point(self, t: float) -> tuple[TrackFrame, np.ndarray, np.ndarray]:
        """(frame, a (3,) m, ȧ (3,) m/s) of the anchor at time t (s)."""
        s0, y, h = self.anchor
        frame = self.alignment.frame_at(s0 + self.speed * t)
        a = frame.origin + y * frame.lateral + h * frame.normal
        return frame, a, self.alignment.point_velocity(frame, a, self.speed)

    def evaluate(self, model, t: float, state: State):
        L = point_jacobian(model, state, self.x, self.shape)
        frame, a, a_dot = self.anchor_point(t)
        T = frame.axes
        p = model.frame.point_position(state, self.x, self.shape)
        k, c = np.asarray(self.stiffness, float), np.asarray(self.damping, float)
        local = -k * (T.T @ (p - a)) - c * (T.T @ (L @ state.velocity - a_dot)) + np.asarray(self.preload, float)
        B = T.T @ L  # (3, n): the point's motion along the frame's axes
        return L.T @ (T @ local), -B.T @ (c[:, None] * B), -B.T @ (k[:, None] * B)
