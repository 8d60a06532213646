"""Wheel defects as a radius deviation Δr(θ) (m) over the body angle θ of a tread ring (about y,
from +z towards +x, the ring convention of the body file), and track irregularities η(x) (m) over
the distance along the track.

- Haversine flat of length L_f (seed 002 eqs. 16-17): depth D_f = L_f²/(16R); over the arc
  s ∈ [−L_f/2, L_f/2] about its centre θ₀ the radius drops by (D_f/2)(1 + cos(2πs/L_f)).
- Polygon of order N and amplitude A (seed 002 eq. 18): Δr = A sin(N(θ − θ₀)).
- A measured roughness table: Δr at given angles, periodic linear interpolation.
- Vertical track irregularity from a one-sided PSD, as a sum of cosines with random phases drawn
  from a seeded generator (reproducible), short waves from seed 001's S(f) = 0.036 f^-3.15
  mm²/(1/m) and long waves from the German low-disturbance spectrum.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class Defect(Protocol):
    def radius_deviation(self, theta: float) -> tuple[float, float]:
        """(Δr (m), dΔr/dθ (m/rad)) at body angle θ (rad)."""
        ...


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class HaversineFlat:
    """length (m) L_f, wheel radius (m) R, centre angle (rad) θ₀."""

    length: float
    radius: float
    centre: float = np.pi

    def __post_init__(self) -> None:
        if not 0 < self.length < self.radius:
            raise ValueError(f"flat length must be in (0, R = {self.radius:g} m), got {self.length}")

    @property
    def depth(self) -> float:
        """D_f = L_f²/(16 R), m."""
        return self.length ** 2 / (16 * self.radius)

    def radius_deviation(self, theta: float) -> tuple[float, float]:
        s = self.radius * _wrap(theta - self.centre)
        half = 0.5 * self.length
        if abs(s) >= half:
            return 0.0, 0.0
        k = 2 * np.pi / self.length
        return -0.5 * self.depth * (1 + np.cos(k * s)), 0.5 * self.depth * k * np.sin(k * s) * self.radius


@dataclass(frozen=True)
class Polygon:
    """Order N, amplitude A (m), phase angle θ₀ (rad)."""

    order: int
    amplitude: float
    phase: float = 0.0

    def radius_deviation(self, theta: float) -> tuple[float, float]:
        a = self.order * (theta - self.phase)
        return self.amplitude * np.sin(a), self.amplitude * self.order * np.cos(a)


@dataclass(frozen=True)
class RoughnessTable:
    """Measured Δr (m) at angles θ (rad, any order within one revolution), interpolated linearly
    and periodically."""

    theta: np.ndarray
    deviation: np.ndarray

    def __post_init__(self) -> None:
        t = np.mod(np.asarray(self.theta, float), 2 * np.pi)
        order = np.argsort(t)
        t, d = t[order], np.asarray(self.deviation, float)[order]
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("a roughness table needs at least two distinct angles")
        object.__setattr__(self, "theta", np.concatenate([t, [t[0] + 2 * np.pi]]))
        object.__setattr__(self, "deviation", np.concatenate([d, [d[0]]]))

    def radius_deviation(self, theta: float) -> tuple[float, float]:
        t = float(np.mod(theta - self.theta[0], 2 * np.pi) + self.theta[0])
        k = min(int(np.searchsorted(self.theta, t, side="right")) - 1, self.theta.size - 2)
        dt = self.theta[k + 1] - self.theta[k]
        slope = (self.deviation[k + 1] - self.deviation[k]) / dt
        return float(self.deviation[k] + slope * (t - self.theta[k])), float(slope)


@dataclass(frozen=True)
class Combined:
    """The sum of several defects on one wheel."""

    parts: tuple[Defect, ...]

    def radius_deviation(self, theta: float) -> tuple[float, float]:
        r = dr = 0.0
        for part in self.parts:
            a, b = part.radius_deviation(theta)
            r += a
            dr += b
        return r, dr


def short_wave_psd(f: np.ndarray) -> np.ndarray:
    """Seed 001's short-wave rail roughness, m²/(1/m), at spatial frequencies f (1/m):
    S(f) = 0.036 f^-3.15 mm²/(1/m)."""
    return 0.036e-6 * f ** -3.15


def long_wave_psd(f: np.ndarray, A_v: float = 4.032e-7, omega_c: float = 0.8246, omega_r: float = 0.0206) -> np.ndarray:
    """German low-disturbance vertical profile spectrum S(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²))
    in m²/(rad/m), Ω = 2πf, returned per (1/m): multiplied by 2π."""
    w = 2 * np.pi * f
    return 2 * np.pi * A_v * omega_c ** 2 / ((w ** 2 + omega_r ** 2) * (w ** 2 + omega_c ** 2))


@dataclass(frozen=True)
class TrackIrregularity:
    """η(x) = Σ a_k cos(2π f_k x + φ_k), a_k = sqrt(2 S(f_k) Δf_k), between the wavelengths
    ``shortest`` and ``longest`` (m), with ``n`` frequencies spaced logarithmically; S is the long-wave
    spectrum above ``split`` m of wavelength and the short-wave one below it. ``scale`` multiplies
    the amplitudes (0 for a smooth track), ``seed`` fixes the phases."""

    seed: int = 1
    shortest: float = 0.01
    longest: float = 50.0
    split: float = 1.0
    n: int = 800
    scale: float = 1.0
    frequencies: np.ndarray = field(init=False, repr=False)
    amplitudes: np.ndarray = field(init=False, repr=False)
    phases: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not 0 < self.shortest < self.longest:
            raise ValueError("need 0 < shortest < longest wavelength")
        edges = np.geomspace(1 / self.longest, 1 / self.shortest, self.n + 1)
        f = np.sqrt(edges[1:] * edges[:-1])
        df = np.diff(edges)
        S = np.where(f < 1 / self.split, long_wave_psd(f), short_wave_psd(f))
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "frequencies", f)
        object.__setattr__(self, "amplitudes", self.scale * np.sqrt(2 * S * df))
        object.__setattr__(self, "phases", rng.uniform(0, 2 * np.pi, f.size))

    def profile(self, x: float) -> tuple[float, float]:
        """(η (m), dη/dx (-)) at distance x (m)."""
        arg = 2 * np.pi * self.frequencies * x + self.phases
        return float(self.amplitudes @ np.cos(arg)), float(-(self.amplitudes * 2 * np.pi * self.frequencies) @ np.sin(arg))
