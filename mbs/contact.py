"""Wheel–rail normal contact (non-linear Hertz) and the co-running track.

The contact point of a wheel is fixed in space under the axle: in the body it is the point of the
tread ring now at the bottom, at body angle θ_c where d = Aᵀ(0, 0, −1) points, θ_c = atan2(d_x, d_z).
It moves round the tread as the wheelset turns, so its elastic shape is interpolated along the
ring at θ_c (linearly in angle between the stored ring nodes, as the body file says a contact force
is shared; the tread-harmonic attachment modes of the reduction carry the local flexibility).

Wheel surface height at the contact: z_w = [r + A (x_c + Φ_c q)]_z − Δr(θ_c), with x_c the
rolling circle's point at θ_c and Δr the defect's radius deviation. Rail top:
z_r = −R + η(x) (+ the rail mass' displacement on a track model), R the ring radius (the undeformed
wheelset centred at the origin just touches it). Penetration δ = z_r − z_w, and the normal force
N = C_H δ^{3/2} for δ > 0, else 0 (contact lost). The contact is the potential V = (2/5) C_H δ^{5/2},
so its generalised force is −N ∂δ/∂pose, and its Newton stiffness N' (∂δ)(∂δ)ᵀ.

Tangential contact (optional, :class:`~mbs.creep.CreepLaw`): the contact plane is horizontal,
its normal +z (from the rail into the wheel). The creepages are the velocity of the wheel's
material point at the contact over the rolling speed V, ξx = ṗ_x / V and ξy = ṗ_y / V (the rail
does not move along the track or sideways), and the spin φ = (A ω)_z / V, the wheel's inertial
angular velocity about the normal. The forces Fx, Fy act at that material point (generalised
force Lᵀ F, so they also load the elastic coordinates, among them the axle's torsion), the spin
moment Mz on the rigid rotation. With ξ = S v / V, S the rows of L and of A for those three
velocities, the generalised force is Sᵀ (Fx, Fy, Mz) (its power is F · S v) and its velocity
derivative Sᵀ J S / V, J the law's derivative by the creepages; the dependence on N enters through ∂δ/∂pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Ring
from .creep import CreepLaw
from .defects import Defect, TrackIrregularity
from .floating_frame import State
from .model import BodyModel, point_jacobian
from .rolling_kernels import ring_weights
from .rotation import skew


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
    (rad) and longitudinal position x (m) of the contact point; with a creep law, the creepages
    (ξx, ξy, φ) (-, -, 1/m) and the tangential forces (Fx, Fy, Mz) (N, N, N m) on the wheel."""

    force: float
    penetration: float
    theta: float
    x: float
    creepages: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tangential: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Penetration δ (m), its gradient ∂δ/∂pose (n,), the body angle θ_c (rad), the longitudinal
    position x (m) and the Jacobian L (3, n) of the wheel's material point at the contact."""

    penetration: float
    gradient: np.ndarray
    theta: float
    x: float
    jacobian: np.ndarray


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
    """

    def __init__(self, ring: Ring, c_h: float | None = None, defect: Defect | None = None,
                 irregularity: TrackIrregularity | None = None, rail_index: int | None = None,
                 creep: CreepLaw | None = None, speed: float = 0.0) -> None:
        self.ring = ring
        self.c_h = hertz_constant_seed004(ring.radius) if c_h is None else float(c_h)
        self.defect = defect
        self.irregularity = irregularity
        self.rail_index = rail_index
        if creep is not None and not speed > 0:
            raise ValueError(f"creep forces need a positive rolling speed, got {speed!r} m/s")
        self.creep = creep
        self.speed = float(speed)
        self.last: ContactReading | None = None
        self._rail_offset = 0.0

    def geometry(self, model: BodyModel, state: State) -> ContactGeometry:
        """The contact's geometry at the state."""
        A = state.rotation
        d = A.T @ np.array([0.0, 0.0, -1.0])
        theta = float(np.arctan2(d[0], d[2]))
        a, b, wa, wb = ring_weights(self.ring.theta, theta)
        shape = wa * self.ring.shapes[a] + wb * self.ring.shapes[b]  # (3, m)
        R = self.ring.radius
        x_c = np.array([R * np.sin(theta), self.ring.y, R * np.cos(theta)])
        p = state.r + A @ (x_c + shape @ state.q)
        L = point_jacobian(model, state, x_c, shape)
        dr, dr_dtheta = self.defect.radius_deviation(theta) if self.defect is not None else (0.0, 0.0)
        eta, deta_dx = self.irregularity.profile(float(p[0])) if self.irregularity is not None else (0.0, 0.0)
        z_rail = -R + eta + self._rail_offset
        nb = model.frame.n
        grad = -L[2] + deta_dx * L[0]
        if self.rail_index is not None:
            z_rail += state.z[self.rail_index]
            grad[nb + self.rail_index] += 1.0
        penetration = z_rail - (p[2] - dr)
        # θ_c moves when the body turns: δd = d × δθ, so dθ_c = (d_z δd_x − d_x δd_z)/(d_x² + d_z²)
        dd = skew(d).T  # row i: d × e_i
        dtheta = (d[2] * dd[:, 0] - d[0] * dd[:, 2]) / max(d[0] ** 2 + d[2] ** 2, 1e-300)
        grad[3:6] += dr_dtheta * dtheta
        return ContactGeometry(penetration, grad, theta, float(p[0]), L)

    def evaluate(self, model: BodyModel, t: float, state: State):
        g = self.geometry(model, state)
        delta, grad = g.penetration, g.gradient
        if delta <= 0.0:
            self.last = ContactReading(0.0, delta, g.theta, g.x)
            return np.zeros(model.n), None, None
        root = np.sqrt(delta)
        N = self.c_h * delta * root
        stiffness = 1.5 * self.c_h * root
        f = -N * grad
        dfdx = -stiffness * np.outer(grad, grad)
        if self.creep is None:
            self.last = ContactReading(N, delta, g.theta, g.x)
            return f, None, dfdx
        V = self.speed
        S = np.zeros((3, model.n))
        S[:2] = g.jacobian[:2]
        S[2, 3:6] = state.rotation[2]  # (A ω)_z
        creepages = S @ state.velocity / V
        tangential, dF = self.creep.forces(N, creepages)
        f += S.T @ tangential  # the power F · (S v)
        dfdv = S.T @ dF @ S / V
        # the creep forces follow N
        dF_dN = self.creep.load_derivative(N, creepages)
        dfdx += np.outer(S.T @ dF_dN, stiffness * grad)
        self.last = ContactReading(N, delta, g.theta, g.x, tuple(creepages), tuple(tangential))
        return f, dfdv, dfdx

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

    def evaluate(self, model: BodyModel, t: float, state: State):
        nb = model.frame.n
        r, s = nb + self.rail, nb + self.sleeper
        p = self.p
        B = np.zeros((2, model.n))
        B[0, r] = 1.0
        B[1, s] = 1.0
        Kt = np.array([[p.pad_stiffness, -p.pad_stiffness], [-p.pad_stiffness, p.pad_stiffness + p.ballast_stiffness]])
        Ct = np.array([[p.pad_damping, -p.pad_damping], [-p.pad_damping, p.pad_damping + p.ballast_damping]])
        z = state.z[[self.rail, self.sleeper]]
        zd = state.zd[[self.rail, self.sleeper]]
        f = -B.T @ (Kt @ z + Ct @ zd)
        return f, -B.T @ Ct @ B, -B.T @ Kt @ B
