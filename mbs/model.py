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
from .rotation import cross, skew


@dataclass(frozen=True, eq=False)
class Block:
    """A derivative matrix that is zero outside the rows and columns ``index`` of the model's
    coordinates (k indices, or a slice of k), ``matrix`` (k, k) there. Force elements return one
    where their force involves a few coordinates of many (a spring on the body alone, a rail
    beam's own coordinates), so the model does not build and add an n × n matrix of zeros for
    each; a slice adds as fast as a whole matrix, scattered indices more slowly."""

    index: np.ndarray | slice
    matrix: np.ndarray


def point_jacobian(model: "BodyModel", state: State, x: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """(3, n) L with ṗ = L v for the material point at reference x (3,) with elastic shape (3, m)
    (zero in the columns of the other coordinates z)."""
    A = state.rotation
    u = x + shape @ state.q
    L = np.zeros((3, model.n))
    L[:, :3] = np.eye(3)
    L[:, 3:6] = -A @ skew(u)
    L[:, 6:model.frame.n] = A @ shape
    return L


class ForceElement(Protocol):
    def evaluate(self, model: "BodyModel", t: float, state: State, derivatives: bool = True
                 ) -> tuple[np.ndarray, np.ndarray | Block | None, np.ndarray | Block | None]:
        """(f (n,), ∂f/∂v (n, n) or a Block or None, ∂f/∂pose likewise): the generalised applied
        force; without ``derivatives`` (a chord iteration, a reading) the two may be None."""
        ...


@dataclass(frozen=True)
class Gravity:
    """Weight of the whole body, exact for the deformed body: [m g; c(q) × Aᵀ g; Ctᵀ Aᵀ g].

    g : (3,) m/s² inertial, default (0, 0, −9.81)."""

    g: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def evaluate(self, model: "BodyModel", t: float, state: State, derivatives: bool = True):
        frame = model.frame
        b = frame.body
        g = np.asarray(self.g)
        gb = state.rotation.T @ g
        f = np.zeros(model.n)
        # the rotation row is ∫ρ u × Aᵀg = c × Aᵀg (c = ∫ρ u already carries the mass)
        f[:frame.n] = np.concatenate([b.mass * g, cross(frame.first_moment(state.q), gb), b.ct.T @ gb])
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

    def evaluate(self, model: "BodyModel", t: float, state: State, derivatives: bool = True):
        L = point_jacobian(model, state, self.x, self.shape)
        anchor = np.asarray(self.x if self.anchor is None else self.anchor, float) + np.asarray(self.anchor_velocity) * t
        p = model.frame.point_position(state, self.x, self.shape)
        pd = L @ state.velocity
        k, c = np.asarray(self.stiffness, float), np.asarray(self.damping, float)
        force = -k * (p - anchor) - c * (pd - np.asarray(self.anchor_velocity)) + np.asarray(self.preload)
        if not derivatives:
            return L.T @ force, None, None
        body = model.frame.n  # a material point moves with the body's coordinates alone
        Lb = L[:, :body]
        index = slice(0, body)
        return L.T @ force, Block(index, -Lb.T @ (c[:, None] * Lb)), Block(index, -Lb.T @ (k[:, None] * Lb))


@dataclass(frozen=True)
class PointLoad:
    """A prescribed inertial force F(t) (3,) N at a material point."""

    x: np.ndarray
    shape: np.ndarray
    force: Callable[[float], np.ndarray]

    def evaluate(self, model: "BodyModel", t: float, state: State, derivatives: bool = True):
        L = point_jacobian(model, state, self.x, self.shape)
        return L.T @ np.asarray(self.force(t), float), None, None


@dataclass(frozen=True, eq=False)
class BodyTorque:
    """A prescribed torque T(t) N m about a body-fixed axis (unit, body frame; the axle y by
    default), such as a traction or braking torque.

    Without ``rotation`` it acts on the rigid rotation only. With the rotation shapes (3, m) rad
    of an interface master node (a gear's or a brake disc's), it acts at that node: its power is
    T a·(ω + Ψ q̇), so the generalised force is T a on the rotation and T Ψᵀ a on q, and the
    axle twists between that node and the wheels that react it."""

    torque: Callable[[float], float]
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    rotation: np.ndarray | None = None

    def evaluate(self, model: "BodyModel", t: float, state: State, derivatives: bool = True):
        f = np.zeros(model.n)
        moment = float(self.torque(t)) * np.asarray(self.axis, float)
        f[3:6] = moment
        if self.rotation is not None:
            f[6:model.frame.n] = self.rotation.T @ moment
        return f, None, None


class BodyModel:
    """One floating-frame body, point masses moving along fixed directions (coordinates z, such
    as the rail and sleeper masses of a track), and the force elements between them.

    Parameters
    ----------
    frame
        The body's floating-frame equations.
    elements
        Force elements.
    other_masses
        (n_z,) kg, the masses of the z coordinates (their forces come from the elements).
    """

    def __init__(self, frame: FloatingFrame, elements: Sequence[ForceElement] = (),
                 other_masses: Sequence[float] = ()) -> None:
        self.frame = frame
        self.elements = tuple(elements)
        self.other_masses = np.asarray(other_masses, float)
        self.n = frame.n + self.other_masses.size

    def evaluate(self, t: float, state: State, derivatives: bool = True):
        """(M, F, C, K): the mass matrix, the left-hand forces and their derivatives by the
        velocities and the pose increments (n, n); C and K are None without ``derivatives`` (a
        chord iteration reuses its matrix: on the rail beam's 416 coordinates their dense sums
        are most of this method's own time), and the frame and the elements skip theirs."""
        nb = self.frame.n
        terms = self.frame.terms(state, derivatives)
        M = np.zeros((self.n, self.n))
        M[:nb, :nb] = terms.mass
        M[nb:, nb:] = np.diag(self.other_masses)
        F = np.zeros(self.n)
        F[:nb] = terms.forces
        C = K = None
        if derivatives:
            C = np.zeros((self.n, self.n))
            C[:nb, :nb] = terms.d_velocity
            K = np.zeros((self.n, self.n))
            K[:nb, 6:nb] = terms.d_elastic
        for element in self.elements:
            f, dfdv, dfdx = element.evaluate(self, t, state, derivatives)
            F -= f
            if not derivatives:
                continue
            for derivative, target in ((dfdv, C), (dfdx, K)):
                if isinstance(derivative, Block):
                    i = derivative.index
                    target[(i, i) if isinstance(i, slice) else np.ix_(i, i)] -= derivative.matrix
                elif derivative is not None:
                    target -= derivative
        return M, F, C, K

    def energy(self, state: State) -> float:
        """Kinetic + strain energy of the body and kinetic energy of the other masses, J (force
        elements' potentials not included)."""
        return (self.frame.kinetic_energy(state) + self.frame.strain_energy(state)
                + 0.5 * float(self.other_masses @ state.zd ** 2))
