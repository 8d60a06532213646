"""Tangential wheel–rail contact: the Hertz ellipse, Kalker's linear creep theory and the
Shen–Hedrick–Elkins saturation.

Hertz ellipse (Johnson, *Contact Mechanics*, 1985, §4.2). With the relative curvatures
A' ≤ B' (1/m; A' = ½(1/R₁ + 1/R₁'), the half-sums of the principal curvatures along one axis), the
semi-axes a ≥ b (a along the axis of A') and the eccentricity e² = 1 − (b/a)²:

    B'/A' = [(a/b)² E(e) − K(e)] / [K(e) − E(e)]
    a³    = 3 P [K(e) − E(e)] / (2π E* e² A')
    δ     = p₀ b K(e) / E*,   p₀ = 3P / (2π a b)

with K, E the complete elliptic integrals and 1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂. Both semi-axes
grow as P^(1/3) at a fixed shape, δ as P^(2/3), so the Hertz constant P/δ^(3/2) follows from the
radii alone.

Kalker's linear theory (no slip anywhere in the patch), with the creepages ξx, ξy (slip velocity
over rolling speed) and the spin φ (1/m, angular velocity about the normal over rolling speed):

    Fx = −f₁₁ ξx,   Fy = −f₂₂ ξy − f₂₃ φ,   Mz = f₂₃ ξy − f₃₃ φ
    f₁₁ = G a b C₁₁,  f₂₂ = G a b C₂₂,  f₂₃ = G (ab)^(3/2) C₂₃,  f₃₃ = G (ab)² C₃₃

(the coupling is antisymmetric, so the creep power V (Fx ξx + Fy ξy + Mz φ) ≤ 0 always). C_ij
depend on the patch shape and Poisson's ratio: Kalker's table (J. J. Kalker, *Three-dimensional
elastic bodies in rolling contact*, Kluwer 1990, Table E3; first in his 1967 thesis), interpolated
linearly in the axis ratio and in ν.

Saturation (Shen, Hedrick & Elkins, *Vehicle System Dynamics* 12, 1983): the linear force
resultant F = |(Fx, Fy)| becomes μN (u − u²/3 + u³/27), u = F/(μN), for u < 3 and μN above; Fx,
Fy and Mz are scaled by the same factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

# Kalker (1990), Table E3. Rows: shape g from slender-across (a/b = 0.1, a along the rolling
# direction) through the circle to slender-along (b/a = 0.1); columns ν = 0, 0.25, 0.5.
_RATIO_A_OVER_B = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0,
                            1 / 0.9, 1 / 0.8, 1 / 0.7, 1 / 0.6, 1 / 0.5, 1 / 0.4, 1 / 0.3, 1 / 0.2, 1 / 0.1])
_POISSON = np.array([0.0, 0.25, 0.5])
_C11 = np.array([
    [2.51, 3.31, 4.85], [2.59, 3.37, 4.81], [2.68, 3.44, 4.80], [2.78, 3.53, 4.82], [2.88, 3.62, 4.83],
    [2.98, 3.72, 4.91], [3.09, 3.81, 4.97], [3.19, 3.91, 5.05], [3.29, 4.01, 5.12], [3.40, 4.12, 5.20],
    [3.51, 4.22, 5.30], [3.65, 4.36, 5.42], [3.82, 4.54, 5.58], [4.06, 4.78, 5.80], [4.37, 5.10, 6.11],
    [4.84, 5.57, 6.57], [5.57, 6.34, 7.34], [6.96, 7.78, 8.82], [10.7, 11.7, 12.9]])
_C22 = np.array([
    [2.51, 2.52, 2.53], [2.59, 2.63, 2.66], [2.68, 2.75, 2.81], [2.78, 2.88, 2.98], [2.88, 3.01, 3.14],
    [2.98, 3.14, 3.31], [3.09, 3.28, 3.48], [3.19, 3.41, 3.65], [3.29, 3.54, 3.82], [3.40, 3.67, 3.98],
    [3.51, 3.81, 4.16], [3.65, 3.99, 4.39], [3.82, 4.21, 4.67], [4.06, 4.50, 5.04], [4.37, 4.90, 5.56],
    [4.84, 5.48, 6.31], [5.57, 6.40, 7.51], [6.96, 8.14, 9.79], [10.7, 12.8, 16.0]])
_C23 = np.array([
    [0.334, 0.473, 0.731], [0.483, 0.603, 0.809], [0.607, 0.715, 0.889], [0.720, 0.823, 0.977],
    [0.827, 0.929, 1.07], [0.930, 1.03, 1.18], [1.03, 1.14, 1.29], [1.13, 1.25, 1.40], [1.23, 1.36, 1.51],
    [1.33, 1.47, 1.63], [1.44, 1.59, 1.77], [1.58, 1.75, 1.94], [1.76, 1.95, 2.18], [2.01, 2.23, 2.50],
    [2.35, 2.62, 2.96], [2.88, 3.24, 3.70], [3.79, 4.32, 5.01], [5.72, 6.63, 7.89], [12.2, 14.6, 18.0]])
_C33 = np.array([
    [6.42, 8.28, 11.7], [3.46, 4.27, 5.66], [2.49, 2.96, 3.72], [2.02, 2.32, 2.77], [1.74, 1.93, 2.22],
    [1.56, 1.68, 1.86], [1.43, 1.50, 1.60], [1.34, 1.37, 1.42], [1.27, 1.27, 1.27], [1.21, 1.19, 1.16],
    [1.16, 1.11, 1.06], [1.10, 1.04, 0.954], [1.05, 0.965, 0.852], [1.01, 0.892, 0.751], [0.958, 0.819, 0.650],
    [0.912, 0.747, 0.549], [0.868, 0.674, 0.446], [0.828, 0.601, 0.341], [0.795, 0.526, 0.228]])


def kalker_coefficients(a_over_b: float, poisson: float) -> np.ndarray:
    """(C₁₁, C₂₂, C₂₃, C₃₃) of Kalker's table for the semi-axis ratio a/b (a along the rolling
    direction) and Poisson's ratio ν, interpolated linearly in log(a/b) and in ν.

    Raises ValueError outside the table (0.1 ≤ a/b ≤ 10, 0 ≤ ν ≤ 0.5)."""
    if not (0.1 - 1e-12 <= a_over_b <= 10.0 + 1e-9) or not (0.0 <= poisson <= 0.5):
        raise ValueError(f"Kalker's table covers 0.1 <= a/b <= 10 and 0 <= nu <= 0.5, got a/b = {a_over_b:g}, "
                         f"nu = {poisson:g}")
    # log spacing makes a/b and b/a symmetric about the circle
    x = np.log(_RATIO_A_OVER_B)
    g = np.log(a_over_b)
    out = np.empty(4)
    for k, table in enumerate((_C11, _C22, _C23, _C33)):
        by_poisson = np.array([np.interp(g, x, table[:, j]) for j in range(3)])
        out[k] = np.interp(poisson, _POISSON, by_poisson)
    return out


@dataclass(frozen=True)
class HertzEllipse:
    """The Hertz contact of two elastic bodies at one normal load.

    a, b : semi-axes (m), a along the first (rolling, x) direction; depth δ (m) = the approach of
    the two bodies; p0 (Pa) the peak pressure; load P (N)."""

    a: float
    b: float
    penetration: float
    p0: float
    load: float

    @property
    def hertz_constant(self) -> float:
        """C_H = P / δ^(3/2), N/m^1.5 (independent of P)."""
        return self.load / self.penetration ** 1.5


def contact_modulus(young: float, poisson: float) -> float:
    """E* (Pa) of two bodies of the same material: E / (2(1 − ν²))."""
    return young / (2.0 * (1.0 - poisson ** 2))


def hertz_ellipse(curvature_x: float, curvature_y: float, load: float, young: float = 2.1e11,
                  poisson: float = 0.28) -> HertzEllipse:
    """Hertz contact for the relative curvatures A' along x and B' along y (1/m; each is half the
    sum of both bodies' curvatures in that plane) under the load P (N), both bodies of Young's
    modulus E (Pa) and Poisson's ratio ν.

    Examples: a wheel of rolling radius R on a rail of head radius R_r: A' = 1/(2R),
    B' = 1/(2R_r) (a straight tread and a straight rail contribute nothing)."""
    if not (curvature_x > 0 and curvature_y > 0 and load > 0):
        raise ValueError(f"curvatures and load must be positive, got {curvature_x:g}, {curvature_y:g}, {load:g}")
    e_star = contact_modulus(young, poisson)
    small, large = min(curvature_x, curvature_y), max(curvature_x, curvature_y)
    ratio = large / small
    if ratio - 1.0 < 1e-9:  # a circle: a = (3PR/4E*)^(1/3), R = 1/(2A')
        radius = 1.0 / (2.0 * small)
        a = (3.0 * load * radius / (4.0 * e_star)) ** (1.0 / 3.0)
        p0 = 3.0 * load / (2.0 * np.pi * a * a)
        return HertzEllipse(a, a, a * a / radius, p0, load)

    def mismatch(m: float) -> float:  # m = e²; ratio of (4.39) minus the target
        K, E = ellipk(m), ellipe(m)
        return (E / (1.0 - m) - K) / (K - E) - ratio

    m = brentq(mismatch, 1e-12, 1.0 - 1e-15, xtol=1e-15, rtol=1e-14, maxiter=500)
    K, E = ellipk(m), ellipe(m)
    major = (3.0 * load * (K - E) / (2.0 * np.pi * e_star * m * small)) ** (1.0 / 3.0)
    minor = major * np.sqrt(1.0 - m)
    p0 = 3.0 * load / (2.0 * np.pi * major * minor)
    penetration = p0 * minor * K / e_star
    # the major axis lies along the smaller curvature
    a, b = (major, minor) if curvature_x <= curvature_y else (minor, major)
    return HertzEllipse(a, b, penetration, p0, load)


@dataclass(frozen=True)
class CreepLaw:
    """Kalker's linear creep forces on a Hertz ellipse, saturated after Shen, Hedrick and Elkins.

    Parameters
    ----------
    curvature_x, curvature_y
        Relative curvatures A' (rolling direction) and B' (lateral), 1/m.
    friction
        Coefficient of friction μ.
    young, poisson
        Elastic constants of wheel and rail (the same steel), Pa and -.
    """

    curvature_x: float
    curvature_y: float
    friction: float = 0.3
    young: float = 2.1e11
    poisson: float = 0.28

    def __post_init__(self) -> None:
        unit = hertz_ellipse(self.curvature_x, self.curvature_y, 1.0, self.young, self.poisson)
        object.__setattr__(self, "_unit", unit)
        coefficients = kalker_coefficients(unit.a / unit.b, self.poisson)
        object.__setattr__(self, "_coefficients", coefficients)

    @property
    def coefficients(self) -> np.ndarray:
        """(C₁₁, C₂₂, C₂₃, C₃₃) for this patch shape."""
        return self._coefficients.copy()

    def ellipse(self, load: float) -> HertzEllipse:
        """The Hertz ellipse at the normal load N (N)."""
        return hertz_ellipse(self.curvature_x, self.curvature_y, load, self.young, self.poisson)

    def kalker_matrix(self, load: float) -> np.ndarray:
        """(3, 3) K with (Fx, Fy, Mz) = −K (ξx, ξy, φ), linear theory at the load N (N)."""
        shear = self.young / (2.0 * (1.0 + self.poisson))
        scale = max(load, 0.0) ** (1.0 / 3.0)
        ab = self._unit.a * self._unit.b * scale * scale
        c11, c22, c23, c33 = self._coefficients
        f11, f22 = shear * ab * c11, shear * ab * c22
        f23, f33 = shear * ab ** 1.5 * c23, shear * ab ** 2 * c33
        return np.array([[f11, 0.0, 0.0], [0.0, f22, f23], [0.0, -f23, f33]])

    def forces(self, load: float, creepages: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((Fx, Fy, Mz) in N, N, N m; their (3, 3) derivative by (ξx, ξy, φ)) at the normal load
        N (N) and the creepages (ξx, ξy, φ) (-, -, 1/m). Zero without load."""
        if load <= 0.0:
            return np.zeros(3), np.zeros((3, 3))
        K = self.kalker_matrix(load)
        linear = -K @ creepages
        resultant = float(np.hypot(linear[0], linear[1]))
        limit = self.friction * load
        u = resultant / limit
        if u < 1e-12:
            return linear, -K
        if u < 3.0:
            g = limit * (u - u * u / 3.0 + u ** 3 / 27.0)
            dg = 1.0 - 2.0 * u / 3.0 + u * u / 9.0  # dg/dF
        else:
            g, dg = limit, 0.0
        eps = g / resultant
        deps = (dg - eps) / resultant  # dε/dF
        dresultant = (linear[0] * -K[0] + linear[1] * -K[1]) / resultant  # dF/dξ (3,)
        return eps * linear, eps * -K + np.outer(linear, deps * dresultant)

    def load_derivative(self, load: float, creepages: np.ndarray) -> np.ndarray:
        """(3,) d(Fx, Fy, Mz)/dN at the normal load N (N) and fixed creepages: f₁₁, f₂₂ grow as
        N^(2/3), f₂₃ as N and f₃₃ as N^(4/3) (the patch area a b as N^(2/3)), and the saturation
        reads u = F/(μN), so dT/dN = ε dℓ/dN + ℓ (dε/du) du/dN with ℓ the linear forces,
        ε = s(u)/u. Zero without load."""
        if load <= 0.0:
            return np.zeros(3)
        K = self.kalker_matrix(load)
        xi = np.asarray(creepages, float)
        linear = -K @ xi
        growth = np.array([[2.0 / 3.0, 0.0, 0.0], [0.0, 2.0 / 3.0, 1.0], [0.0, 1.0, 4.0 / 3.0]])
        dlinear = -(growth * K) @ xi / load
        resultant = float(np.hypot(linear[0], linear[1]))
        limit = self.friction * load
        u = resultant / limit
        if u < 1e-12:
            return dlinear
        if u < 3.0:
            sat, slope = u - u * u / 3.0 + u ** 3 / 27.0, 1.0 - 2.0 * u / 3.0 + u * u / 9.0
        else:
            sat, slope = 1.0, 0.0
        du_dN = (linear[0] * dlinear[0] + linear[1] * dlinear[1]) / resultant / limit - u / load
        return sat / u * dlinear + linear * (slope * u - sat) / (u * u) * du_dN
