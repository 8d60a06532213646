"""A flexible body with force elements: what the integrator advances.

Every force element gives its generalised force on the body's velocity coordinates (ṙ, ω, q̇)
and, for Newton, its derivatives by the velocities and by the pose increments (δr, δθ in the
body frame, δq). A material point's motion is linear in those through its Jacobian
L = [I, −A ũ, A Φ] (3, n): ṗ = L v and δp = L δ, so a point force F contributes Lᵀ F.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import numpy as np

from .floating_frame import FloatingFrame, State
from .rotation import skew


def point_jacobian(frame: FloatingFrame, state: State, x: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """(3, n) L with ṗ = L v for the material point at reference x (3,) with elastic shape (3, m)."""
    A = state.rotation
    u = x + shape @ state.q
    return np.hstack([np.eye(3), -A @ skew(u), A @ shape])


class ForceElement(Protocol):
    def evaluate(self, frame: FloatingFrame, t: float, state: State) -> tuple[np.ndarray, np.ndarray | None,
                                                                                np.ndarray | None]:
        """(f (n,), ∂f/∂v (n, n) or None, ∂f/∂pose (n, n) or None): the generalised applied force."""
        ...


@dataclass(frozen=True)
class Gravity:
    """Weight of the whole body, exact for the deformed body: [m g; c(q) × Aᵀ g; Ctᵀ Aᵀ g].

    g : (3,) m/s² inertial, default (0, 0, −9.81)."""

    g: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def evaluate(self, frame: FloatingFrame, t: float, state: State):
        b = frame.body
        g = np.asarray(self.g)
        gb = state.rotation.T @ g
        # the rotation row is ∫ρ u × Aᵀg = c × Aᵀg (c = ∫ρ u already carries the mass)
        f = np.concatenate([b.mass * g, np.cross(frame.first_moment(state.q), gb), b.ct.T @ gb])
        return f, None, None


@dataclass(frozen=True)
class PointSpringDamper:
    """Linear spring and damper between a material point and a point of a frame moving at constant
    velocity (ground when ``anchor_velocity`` is zero): F = −k (p − a(t)) − c (ṗ − ȧ), diagonal k
    (3,) N/m and c (3,) N s/m along the inertial axes, a(t) = anchor + anchor_velocity t. Its
    force is ``preload`` (3,) N when p = a."""

    x: np.ndarray
    shape: np.ndarray
    stiffness: tuple[float, float, float]
    damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    anchor: tuple[float, float, float] | None = None
    anchor_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    preload: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def evaluate(self, frame: FloatingFrame, t: float, state: State):
        L = point_jacobian(frame, state, self.x, self.shape)
        anchor = np.asarray(self.x if self.anchor is None else self.anchor, float) + np.asarray(self.anchor_velocity) * t
        p = frame.point_position(state, self.x, self.shape)
        pd = L @ state.velocity
        k, c = np.asarray(self.stiffness, float), np.asarray(self.damping, float)
        force = -k * (p - anchor) - c * (pd - np.asarray(self.anchor_velocity)) + np.asarray(self.preload)
        return L.T @ force, -L.T @ (c[:, None] * L), -L.T @ (k[:, None] * L)


@dataclass(frozen=True)
class PointLoad:
    """A prescribed inertial force F(t) (3,) N at a material point."""

    x: np.ndarray
    shape: np.ndarray
    force: Callable[[float], np.ndarray]

    def evaluate(self, frame: FloatingFrame, t: float, state: State):
        return frame.point_force(state, self.x, self.shape, np.asarray(self.force(t), float)), None, None


@dataclass(frozen=True)
class BodyTorque:
    """A prescribed torque T(t) N m about a body-fixed axis (unit, body frame; the axle y by
    default), such as a traction or braking torque, acting on the rigid rotation only."""

    torque: Callable[[float], float]
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def evaluate(self, frame: FloatingFrame, t: float, state: State):
        f = np.zeros(frame.n)
        f[3:6] = float(self.torque(t)) * np.asarray(self.axis, float)
        return f, None, None


class BodyModel:
    """One floating-frame body and its force elements."""

    def __init__(self, frame: FloatingFrame, elements: Sequence[ForceElement] = ()) -> None:
        self.frame = frame
        self.elements = tuple(elements)
        self.n = frame.n

    def evaluate(self, t: float, state: State):
        terms = self.frame.terms(state)
        F = terms.forces.copy()
        C = terms.d_velocity.copy()
        K = np.zeros((self.n, self.n))
        K[:, 6:] = terms.d_elastic
        for element in self.elements:
            f, dfdv, dfdx = element.evaluate(self.frame, t, state)
            F -= f
            if dfdv is not None:
                C -= dfdv
            if dfdx is not None:
                K -= dfdx
        return terms.mass, F, C, K

    def energy(self, state: State) -> float:
        """Kinetic + strain energy, J (force elements' potentials not included)."""
        return self.frame.kinetic_energy(state) + self.frame.strain_energy(state)
