"""Wheel–rail normal contact (non-linear Hertz), the conical tread and its flange, and the
co-running track.

All of it is measured in the track frame (t, l, n) of :mod:`mbs.track` at the contact: along the
track, to the left in the track plane, and up from it (on a straight track without cant, the
inertial x, y, z). The contact point of a wheel is where the track's downward normal points: in
the body it is the point of the tread ring at body angle θ_c where d = Aᵀ(−n) points,
θ_c = atan2(d_x, d_z). It moves round the tread as the wheelset turns, so its elastic shape is
interpolated along the ring at θ_c (linearly in angle between the stored ring nodes, as the body
file says a contact force is shared; the tread-harmonic attachment modes of the reduction carry
the local flexibility).

The rail lies at the lateral offset ``ring.y`` from the centreline, its top one ring radius R
below it. The wheel's lateral shift from its rail is Δ = (p − c)·l − ring.y (p the ring point,
c the centreline point), and on a conical tread (λ = tan γ, the equivalent conicity) the wheel
touches the rail on the circle of radius R + σλΔ (σ = +1 for the left wheel, −1 for the right):
the wheel that moves towards its flange (which runs inside the rail) rolls on a larger circle.
Wheel surface height at the contact: h_w = (p − c)·n − Δr(θ_c) − σλΔ, with Δr the defect's radius
deviation; rail top: h_r = −R + η(s) (+ the rail mass' displacement on a track model), η the
vertical irregularity at the arc length s (+ the rail beam's deflection w(s) on a rail beam,
:mod:`mbs.rail_beam`, taken with its slope as η is). Penetration δ = h_r − h_w, and the normal force's
component along n is N = C_H δ^{3/2} for δ > 0, else 0 (contact lost). The contact is the
potential V = (2/5) C_H δ^{5/2}, so its generalised force is −N ∂δ/∂pose, the force N (n − σλ l)
on the wheel (normal to the cone), and its Newton stiffness N' (∂δ)(∂δ)ᵀ.

Flange contact (optional): when σΔ exceeds the flangeway clearance c, the rail's gauge face
pushes the wheel back along −σ l with k (σΔ − c), k the lateral stiffness of the rail against the
flange. The flange is a lateral spring only: no flange creep forces and no load on the flange's
own contact angle (a conical tread with a deadband flange, the simplified profile of Garg and
Dukkipati's *Dynamics of railway vehicle systems*, 1984).

Tangential contact (optional, :class:`~mbs.creep.CreepLaw`): the contact plane is the cone's,
turned about t by γ: its lateral axis l_c = (l + σλ n)/√(1+λ²) and its normal
n_c = (n − σλ l)/√(1+λ²). The creepages are the velocity w of the wheel's material point at the
contact over the rolling speed V, ξx = w·t / V and ξy = w·l_c / V (the rails do not move along the
track or sideways), and the spin φ = (A ω)·n_c / V, the wheel's inertial angular velocity about
the normal (on the cone it carries the conicity spin −σλΩ/√(1+λ²)). The contact point lies
e = σλΔ below the ring point, so w = L v + (A ω) × (−e n). The forces Fx, Fy act at that material
point (generalised force Sᵀ F, so they also load the elastic coordinates, among them the axle's
torsion), the spin moment Mz on the rigid rotation; the law takes the normal load on the cone's
plane, N √(1+λ²). With ξ = S v / V, S the rows of w and of A for those three velocities, the
generalised force is Sᵀ (Fx, Fy, Mz) (its power is F · S v) and its velocity derivative
Sᵀ J S / V, J the law's derivative by the creepages; the dependence on N enters through
∂δ/∂pose, that of ξx on the rolling radius through ∂Δ/∂pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Ring
from .creep import CreepLaw
from .defects import Defect, TrackIrregularity
from .floating_frame import State
from .model import Block, BodyModel, point_jacobian
from .rail_beam import RailBeamTrack
from .rolling_kernels import ring_weights
from .rotation import skew
from .track import INERTIAL_AXES, Alignment, TrackFrame


def hertz_constant_seed004(radius: float) -> float:
    """C_H (N/m^1.5) of seed 004 for a worn tread of rolling radius R (m):
    G = 3.86 R^-0.115 × 1e-8 m/N^(2/3), C_H = G^(-3/2)."""
    G = 3.86 * radius ** -0.115 * 1e-8
    return G ** -1.5


def linearised_hertz_stiffness(c_h: float, load: float) -> float:
    """dN/dδ at the load N (N): 1.5 C_H^(2/3) N^(1/3), N/m."""
    return 1.5 * c_h ** (2.0 / 3.0) * load ** (1.0 / 3.0)


@dataclass(frozen=True, eq=False)
class ContactReading:
    """What one contact did at one instant: normal force N (N), penetration δ (m), body angle θ_c
    (rad) and position x (m, arc length along the track) of the contact point; with a creep law,
    the creepages (ξx, ξy, φ) (-, -, 1/m) and the tangential forces (Fx, Fy, Mz) (N, N, N m) on
    the wheel, in the contact plane; the wheel's lateral shift Δ (m, to the left) from its rail
    and the flange force (N, ≥ 0) pushing it back."""

    force: float
    penetration: float
    theta: float
    x: float
    creepages: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tangential: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lateral: float = 0.0
    flange: float = 0.0


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Penetration δ (m), its gradient ∂δ/∂pose (n,), the body angle θ_c (rad), the arc length x
    (m) of the contact along the track, the Jacobian L (3, n) of the wheel's material point at the
    contact, the track frame there, the wheel's lateral shift Δ (m, to the left) from its rail and
    the point's Jacobian along the track frame's axes (3, n), Tᵀ L."""

    penetration: float
    gradient: np.ndarray
    theta: float
    x: float
    jacobian: np.ndarray
    frame: TrackFrame
    lateral: float
    track_jacobian: np.ndarray


class WheelRailContact:
    """Hertz normal contact of one wheel (a tread ring) on its rail.

    Parameters
    ----------
    ring
        The wheel's tread ring from the body.
    c_h
        Hertz constant, N/m^1.5 (:func:`hertz_constant_seed004` by default).
    defect
        Radius deviation of the wheel, or None.
    irregularity
        Vertical rail irregularity η(x), or None for a smooth rail.
    rail_index
        Index among the model's other coordinates z of this rail's vertical displacement (a track
        model), or None for a rigid rail.
    creep
        Tangential contact law, or None for a frictionless contact.
    speed
        Rolling speed V (m/s) that the creepages are divided by; needed with ``creep``.
    alignment
        The track's centreline (straight by default); the rail lies at the ring's lateral
        position ``ring.y`` from it.
    conicity
        λ = tan γ of the conical tread (0: cylindrical).
    flange
        (clearance (m), stiffness (N/m)) of the flange contact, or None for none.
    rail_beam
        The rail as a beam on sleepers (:class:`~mbs.rail_beam.RailBeamTrack`) whose deflection
        under the wheel the rail top takes, or None.
    """

    def __init__(self, ring: Ring, c_h: float | None = None, defect: Defect | None = None,
                 irregularity: TrackIrregularity | None = None, rail_index: int | None = None,
                 creep: CreepLaw | None = None, speed: float = 0.0, alignment: Alignment | None = None,
                 conicity: float = 0.0, flange: tuple[float, float] | None = None,
                 rail_beam: RailBeamTrack | None = None) -> None:
        self.ring = ring
        self.alignment = Alignment() if alignment is None else alignment
        if not conicity >= 0.0:
            raise ValueError(f"conicity must be non-negative, got {conicity!r}")
        self.conicity = float(conicity)
        self.side = 1.0 if ring.y >= 0.0 else -1.0  # σ: +1 the left wheel, −1 the right one
        self.flange = None if flange is None else (float(flange[0]), float(flange[1]))
        self.c_h = hertz_constant_seed004(ring.radius) if c_h is None else float(c_h)
        self.defect = defect
        self.irregularity = irregularity
        self.rail_index = rail_index
        if rail_index is not None and rail_beam is not None:
            raise ValueError("a rail is either a co-running mass or a beam, not both")
        self.rail_beam = rail_beam
        if creep is not None and not speed > 0:
            raise ValueError(f"creep forces need a positive rolling speed, got {speed!r} m/s")
        self.creep = creep
        self.speed = float(speed)
        self.last: ContactReading | None = None
        self._active_for: tuple[tuple[int, int], np.ndarray | slice] = ((-1, -1), slice(0))
        self._rail_offset = 0.0

    def geometry(self, model: BodyModel, state: State) -> ContactGeometry:
        """The contact's geometry at the state."""
        A = state.rotation
        align = self.alignment
        # the ring point nearest the rail: where the track's downward normal points in the body
        down = -align.locate(state.r).normal
        d = A.T @ down
        theta = float(np.arctan2(d[0], d[2]))
        a, b, wa, wb = ring_weights(self.ring.theta, theta)
        shape = wa * self.ring.shapes[a] + wb * self.ring.shapes[b]  # (3, m)
        R = self.ring.radius
        x_c = np.array([R * np.sin(theta), self.ring.y, R * np.cos(theta)])
        p = state.r + A @ (x_c + shape @ state.q)
        L = point_jacobian(model, state, x_c, shape)
        frame = align.locate(p)
        if frame.axes is INERTIAL_AXES:  # straight: the track's axes are the inertial ones
            B, offset = L, p - frame.origin
        else:
            B = frame.axes.T @ L  # (3, n): the point's motion along the track's t, l, n
            offset = frame.axes.T @ (p - frame.origin)
        lateral = float(offset[1]) - self.ring.y  # the wheel's shift from its rail, m
        height = float(offset[2])
        dr, dr_dtheta = self.defect.radius_deviation(theta) if self.defect is not None else (0.0, 0.0)
        eta, deta_ds = self.irregularity.profile(frame.s) if self.irregularity is not None else (0.0, 0.0)
        z_rail = -R + eta + self._rail_offset
        nb = model.frame.n
        # on the cone the tread radius at the rail is R + σλΔ (σ = +1 left wheel, Δ the shift to
        # the left): the wheel that moves towards its flange rolls on a larger circle
        cone = self.side * self.conicity
        grad = -B[2] + cone * B[1] + deta_ds * B[0]
        if self.rail_index is not None:
            z_rail += state.z[self.rail_index]
            grad[nb + self.rail_index] += 1.0
        if self.rail_beam is not None:  # the beam's deflection under the wheel, and its slope as η's
            rows = self.rail_beam.deflection_coordinates
            weights, slope = self.rail_beam.under(frame.s)
            z = state.z[rows]
            z_rail += float(weights @ z)
            grad += float(slope @ z) * B[0]
            grad[nb + rows.start:nb + rows.stop] += weights
        penetration = z_rail - (height - dr - cone * lateral)
        # θ_c moves when the body turns: δd = d × δθ, so dθ_c = (d_z δd_x − d_x δd_z)/(d_x² + d_z²)
        dd = skew(d).T  # row i: d × e_i
        dtheta = (d[2] * dd[:, 0] - d[0] * dd[:, 2]) / max(d[0] ** 2 + d[2] ** 2, 1e-300)
        grad[3:6] += dr_dtheta * dtheta
        return ContactGeometry(penetration, grad, theta, frame.s, L, frame, lateral, B)

    def _active(self, model: BodyModel) -> np.ndarray | slice:
        """The coordinates the contact's force involves: the body's and its rail beam's deflection
        series W₁…W_K; all of them without a rail beam (the body's and a co-running rail mass are
        nearly all the model has, and whole matrices add faster than scattered blocks). Kept for
        the model's sizes, which do not change along a run."""
        if self._active_for[0] != (model.n, model.frame.n):
            index: np.ndarray | slice = slice(0, model.n)
            if self.rail_beam is not None:
                nb = model.frame.n
                rows = self.rail_beam.deflection_coordinates
                index = np.concatenate([np.arange(nb), np.arange(nb + rows.start, nb + rows.stop)])
            self._active_for = ((model.n, model.frame.n), index)
        return self._active_for[1]

    def evaluate(self, model: BodyModel, t: float, state: State, derivatives: bool = True):
        g = self.geometry(model, state)
        delta = g.penetration
        f = np.zeros(model.n)
        # the derivatives on the coordinates the contact involves (a Block), not n × n
        index = self._active(model)
        grad = g.gradient[index]
        dfdx = None
        flange = 0.0
        if self.flange is not None:
            clearance, k_flange = self.flange
            excess = self.side * g.lateral - clearance
            if excess > 0.0:  # the flange against the rail's gauge face pushes the wheel back
                flange = k_flange * excess
                B = g.track_jacobian[1]  # (n,) the point's lateral motion
                f += -self.side * flange * B
                if derivatives:
                    Bi = B[index]
                    dfdx = -k_flange * np.outer(Bi, Bi)
        if delta <= 0.0:
            self.last = ContactReading(0.0, delta, g.theta, g.x, lateral=g.lateral, flange=flange)
            return f, None, None if dfdx is None else Block(index, dfdx)
        root = np.sqrt(delta)
        N = self.c_h * delta * root
        stiffness = 1.5 * self.c_h * root
        f += -N * g.gradient
        if derivatives:
            normal_stiffness = -stiffness * np.outer(grad, grad)
            dfdx = normal_stiffness if dfdx is None else dfdx + normal_stiffness
        if self.creep is None:
            self.last = ContactReading(N, delta, g.theta, g.x, lateral=g.lateral, flange=flange)
            return f, None, None if dfdx is None else Block(index, dfdx)
        V = self.speed
        A = state.rotation
        t_, l_, n_ = g.frame.tangent, g.frame.lateral, g.frame.normal
        # the contact plane of the cone: turned about t by the cone angle, tan γ = λ
        lam = self.side * self.conicity
        B = g.track_jacobian
        S = np.zeros((3, model.n))
        S[0] = B[0]
        if lam:
            cos_g = 1.0 / np.sqrt(1.0 + lam * lam)
            l_c, n_c = cos_g * (l_ + lam * n_), cos_g * (n_ - lam * l_)
            S[1] = cos_g * (B[1] + lam * B[2])
        else:
            cos_g, l_c, n_c = 1.0, l_, n_
            S[1] = B[1]
        S[2, 3:6] = n_c @ A  # (A ω)·n_c
        # the contact on the cone lies e = σλΔ below the ring point: its velocity adds (Aω) × (−e n)
        e = lam * g.lateral
        if e:
            S[0, 3:6] += e * (np.cross(t_, n_) @ A)
            S[1, 3:6] += e * (np.cross(l_c, n_) @ A)
        creepages = S @ state.velocity / V
        load = N / cos_g  # the normal load on the cone's plane (N is its component along n)
        tangential, dF = self.creep.forces(load, creepages)
        f += S.T @ tangential  # the power F · (S v)
        self.last = ContactReading(N, delta, g.theta, g.x, tuple(creepages), tuple(tangential), g.lateral, flange)
        if not derivatives:
            return f, None, None
        Si = S[:, index]
        dfdv = Si.T @ dF @ Si / V
        # the creep forces follow N, and ξx follows the rolling radius
        dF_dN = self.creep.load_derivative(load, creepages)
        dfdx += np.outer(Si.T @ dF_dN, stiffness / cos_g * grad)
        if e or lam:
            dxi = np.zeros((3, grad.size))
            dxi[0] = lam * float(np.cross(t_, n_) @ (A @ state.omega)) / V * B[1][index]
            dfdx += Si.T @ dF @ dxi
        return f, Block(index, dfdv), Block(index, dfdx)

    def force_by_rail_height(self, model: BodyModel, t: float, state: State, step: float = 1e-9) -> np.ndarray:
        """(n,) ∂f/∂η, the generalised force's derivative by a vertical displacement η (m) of the
        rail under this wheel (central difference; normal and creep forces)."""
        last = self.last
        try:
            self._rail_offset = step
            up = self.evaluate(model, t, state)[0]
            self._rail_offset = -step
            down = self.evaluate(model, t, state)[0]
        finally:
            self._rail_offset = 0.0
            self.last = last
        return (up - down) / (2 * step)


@dataclass(frozen=True)
class TrackParameters:
    """The co-running track under one wheel: rail mass on a pad over a sleeper on ballast.

    Masses in kg, stiffnesses in N/m, damping in N s/m. The defaults are typical values chosen
    here, not taken from a paper: about 100 kg of rail taking part, a stiff pad (650 MN/m,
    75 kN s/m), 150 kg of sleeper, ballast 120 MN/m and 50 kN s/m. Seed 004 (Table 1) has a
    co-running sleeper alone on ballast of 1.5e8 N/m and 1.9e5 N s/m; give those in the scenario's
    [track] table to follow it."""

    rail_mass: float = 100.0
    pad_stiffness: float = 6.5e8
    pad_damping: float = 7.5e4
    sleeper_mass: float = 150.0
    ballast_stiffness: float = 1.2e8
    ballast_damping: float = 5.0e4


class CoRunningTrack:
    """Forces between the rail (z[rail]) and sleeper (z[sleeper]) coordinates, both vertical
    displacements (m, up) from the unloaded track, which moves with the wheel."""

    def __init__(self, parameters: TrackParameters, rail_index: int, sleeper_index: int) -> None:
        self.p = parameters
        self.rail = rail_index
        self.sleeper = sleeper_index

    def evaluate(self, model: BodyModel, t: float, state: State, derivatives: bool = True):
        nb = model.frame.n
        index = np.array([nb + self.rail, nb + self.sleeper])
        p = self.p
        Kt = np.array([[p.pad_stiffness, -p.pad_stiffness], [-p.pad_stiffness, p.pad_stiffness + p.ballast_stiffness]])
        Ct = np.array([[p.pad_damping, -p.pad_damping], [-p.pad_damping, p.pad_damping + p.ballast_damping]])
        z = state.z[[self.rail, self.sleeper]]
        zd = state.zd[[self.rail, self.sleeper]]
        f = np.zeros(model.n)
        f[index] = -(Kt @ z + Ct @ zd)
        return f, Block(index, -Ct), Block(index, -Kt)
