"""The rail as a Timoshenko beam on discrete supports: rail pads over sleepers on ballast (seed
002's track, with sleepers on ballast in place of its slab).

One rail of length L = J d lies along the track from arc length s₀, simply supported at its two
ends, on J − 1 sleepers at s₀ + j d (j = 1 … J − 1, d the sleeper spacing). Its vertical deflection
and the cross-section's rotation are the sine and cosine series of the simply supported beam
(seed 002 §2.3.1), with α_k = k π / L, k = 1 … K:

    w(x, t) = Σ W_k(t) sin(α_k x),      ψ(x, t) = Σ P_k(t) cos(α_k x),     x = s − s₀.

The series are orthogonal, so the kinetic energy ½∫(ρA ẇ² + ρI ψ̇²) dx and the strain energy
½∫(EI ψ'² + κGA (w' − ψ)²) dx split per k into

    M_k = (L/2) diag(ρA, ρI),    K_k = (L/2) [[κGA α², −κGA α], [−κGA α, EI α² + κGA]].

Each sleeper (the half under this rail, a mass m_s with vertical displacement y_j) hangs from the
rail by a pad (k_p, c_p) and stands on ballast (k_b, c_b): the pad's stretch is w(x_j) − y_j, so its
potential ½ k_p (b_jᵀ z)² with b_j = sin(α x_j) in the W rows and −1 in y_j's. All of it is linear
and constant: the track's K and C are constant matrices and its mass matrix is diagonal.

A wheel at arc length s meets the rail top displaced by w(s) = Σ W_k sin(α_k (s − s₀)): the contact
takes it, and its slope w'(s), the way it takes a vertical irregularity (:mod:`mbs.contact`). The
contact force N at s loads the rail as −N sin(α_k (s − s₀)) on W_k.

Choosing K: the pinned-pinned mode (every span bending between two sleepers that stand still,
wavelength 2d) is the series term k = J, since sin(J π x / L) = sin(π x / d) vanishes at every
sleeper; so K ≥ J modes are needed to hold it and the default is three per span, K = 3 J
(shortest half-wavelength d/3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .floating_frame import State
from .model import Block


@dataclass(frozen=True)
class RailBeam:
    """The rail's section and the sleepers' layout; UIC 60 (EN 13674-1) by default.

    young, shear_modulus (Pa), density (kg/m³), area (m²), second_moment (m⁴, about the
    horizontal axis), shear_factor κ (Timoshenko's, 0.4 for a rail section), sleeper_spacing d (m),
    sleeper_offset (m): the arc length of one sleeper, so they lie at sleeper_offset + j d (0: one
    under the wheelset where a run starts), modes_per_span: the series terms K per span."""

    young: float = 2.1e11
    shear_modulus: float = 8.1e10
    density: float = 7850.0
    area: float = 7.670e-3
    second_moment: float = 3.038e-5
    shear_factor: float = 0.4
    sleeper_spacing: float = 0.6
    sleeper_offset: float = 0.0
    modes_per_span: int = 3

    @property
    def mass_per_length(self) -> float:
        """ρA, kg/m."""
        return self.density * self.area


def beam_layout(beam: RailBeam, first: float, last: float) -> tuple[float, int]:
    """(start s₀ (m), spans J) of the shortest beam on the sleeper grid s = sleeper_offset + j d
    that covers the arc lengths [first, last] (m): its pinned ends lie where sleepers would, so
    that every span is alike (and the pinned-pinned mode a term of the series)."""
    d = beam.sleeper_spacing
    start = beam.sleeper_offset + d * math.floor((first - beam.sleeper_offset) / d + 1e-9)
    spans = max(2, math.ceil((last - start) / d - 1e-9))
    return start, spans


def pinned_pinned_frequency(beam: RailBeam) -> float:
    """Hz: the lowest frequency of a span d of the beam pinned at both ends (α = π/d), from
    Timoshenko's frequency equation of the simply supported beam,

        ρI ρA ω⁴ − (ρA (EI α² + κGA) + ρI κGA α²) ω² + EI κGA α⁴ = 0,

    its smaller root (the bending branch)."""
    a = math.pi / beam.sleeper_spacing
    rA, rI = beam.density * beam.area, beam.density * beam.second_moment
    EI, kGA = beam.young * beam.second_moment, beam.shear_factor * beam.shear_modulus * beam.area
    p = rA * (EI * a * a + kGA) + rI * kGA * a * a
    q = EI * kGA * a ** 4
    disc = math.sqrt(p * p - 4 * rA * rI * q)
    omega2 = 2 * q / (p + disc)  # the smaller root, written so it does not cancel
    return math.sqrt(omega2) / (2 * math.pi)


class RailBeamTrack:
    """One rail on its sleepers: a force element on the model's other coordinates z (from
    ``offset``, :attr:`size` of them: W₁…W_K, P₁…P_K, y₁…y_{J−1}; :attr:`coordinates` is their
    slice of z, :attr:`deflection_coordinates` that of W₁…W_K).

    Parameters
    ----------
    beam
        The rail's section and sleeper layout.
    pads
        Pad, sleeper and ballast values (:class:`~mbs.contact.TrackParameters`; its ``rail_mass``
        is the co-running model's and is not used: the beam has its own ρA).
    start
        Arc length s₀ (m) of the beam's first end.
    spans
        J, the number of sleeper spans (the beam is J d long, on J − 1 sleepers).
    offset
        Index among the model's z of this rail's first coordinate.
    """

    def __init__(self, beam: RailBeam, pads, start: float, spans: int, offset: int) -> None:
        if spans < 2:
            raise ValueError(f"a rail beam needs at least two spans, got {spans}")
        self.beam, self.pads = beam, pads
        self.start, self.spans, self.offset = float(start), int(spans), int(offset)
        d = beam.sleeper_spacing
        self.length = spans * d
        self.n_modes = beam.modes_per_span * spans
        K, J = self.n_modes, spans
        self.size = 2 * K + J - 1
        self.alpha = np.arange(1, K + 1) * math.pi / self.length  # (K,) 1/m
        self.sleepers = np.arange(1, J) * d  # (J−1,) m from the start
        half = 0.5 * self.length
        rA, rI = beam.density * beam.area, beam.density * beam.second_moment
        EI, kGA = beam.young * beam.second_moment, beam.shear_factor * beam.shear_modulus * beam.area
        self.masses = np.concatenate([np.full(K, half * rA), np.full(K, half * rI), np.full(J - 1, pads.sleeper_mass)])
        stiffness = np.zeros((self.size, self.size))
        damping = np.zeros((self.size, self.size))
        a = self.alpha
        w, p = np.arange(K), K + np.arange(K)
        stiffness[w, w] = half * kGA * a * a
        stiffness[w, p] = stiffness[p, w] = -half * kGA * a
        stiffness[p, p] = half * (EI * a * a + kGA)
        # the pads: the stretch w(x_j) − y_j of each, b_j = (sin(α x_j), 0, −e_j)
        b = np.zeros((J - 1, self.size))
        b[:, :K] = np.sin(np.outer(self.sleepers, a))
        b[:, 2 * K:] = -np.eye(J - 1)
        stiffness += pads.pad_stiffness * b.T @ b
        damping += pads.pad_damping * b.T @ b
        y = 2 * K + np.arange(J - 1)
        stiffness[y, y] += pads.ballast_stiffness
        damping[y, y] += pads.ballast_damping
        self.stiffness, self.damping = stiffness, damping
        self.coordinates = slice(self.offset, self.offset + self.size)
        self.deflection_coordinates = slice(self.offset, self.offset + K)

    def under(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(weights (K,), slope weights (K,) 1/m): the rail top's displacement
        w(s) = weights · z[deflection_coordinates] (m, up) and its slope w'(s) = slope weights ·
        z[deflection_coordinates] at arc length s (m). Zero off the beam."""
        x = s - self.start
        if not 0.0 < x < self.length:
            return np.zeros(self.n_modes), np.zeros(self.n_modes)
        return np.sin(self.alpha * x), self.alpha * np.cos(self.alpha * x)

    def deflection(self, loads: list[tuple[float, float]]) -> np.ndarray:
        """(size,) the static coordinates under downward loads [(s (m), F (N)), ...]."""
        rhs = np.zeros(self.size)
        for s, force in loads:
            rhs[:self.n_modes] -= force * self.under(s)[0]
        return np.linalg.solve(self.stiffness, rhs)

    def travelling_velocity(self, s: float, force: float, speed: float) -> np.ndarray:
        """(size,) ż of the static deflection under a downward load F (N) at s (m) moving along
        the track at ``speed`` (m/s): z = K⁻¹ (−F b(s)), so ż = V K⁻¹ (−F b'(s)), the velocities
        of the quasi-static bowl under a rolling wheel."""
        rhs = np.zeros(self.size)
        rhs[:self.n_modes] = -force * self.under(s)[1]
        return speed * np.linalg.solve(self.stiffness, rhs)

    def displacement(self, z: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(len(x),) m: the rail's deflection at positions x (m, from the start) for this rail's
        coordinates z (size,)."""
        return np.sin(np.outer(np.asarray(x, float), self.alpha)) @ z[:self.n_modes]

    def evaluate(self, model, t: float, state: State, derivatives: bool = True):
        nb = model.frame.n
        z, zd = state.z[self.coordinates], state.zd[self.coordinates]
        f = np.zeros(model.n)
        rows = slice(nb + self.offset, nb + self.offset + self.size)
        f[rows] = -(self.stiffness @ z + self.damping @ zd)
        if not derivatives:
            return f, None, None
        return f, Block(rows, -self.damping), Block(rows, -self.stiffness)
