"""Isotropic linear-elastic materials."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wheelflex.errors import InputError


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material.

    Attributes
    ----------
    E : float
        Young's modulus, Pa (> 0).
    nu : float
        Poisson's ratio, in (-1, 0.5).
    rho : float
        Density, kg/m^3 (> 0).
    """

    E: float
    nu: float
    rho: float

    def __post_init__(self) -> None:
        check_material(self)

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé constants (lambda, mu), Pa."""
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return lam, self.E / (2.0 * (1.0 + self.nu))

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)), Pa."""
        return self.lame[1]

    def elasticity_matrix(self) -> np.ndarray:
        """The 6x6 matrix D with sigma = D eps, Voigt order (xx, yy, zz, yz, xz, xy), engineering shear."""
        lam, mu = self.lame
        D = np.zeros((6, 6))
        D[:3, :3] = lam
        D[np.arange(3), np.arange(3)] += 2.0 * mu
        D[np.arange(3, 6), np.arange(3, 6)] = mu
        return D


def check_material(m: Material, source: str = "material") -> None:
    """Raise :class:`InputError` for a non-physical material."""
    for name in ("E", "nu", "rho"):
        value = getattr(m, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"must be a finite number, got {value!r}", source, name)
    if m.E <= 0:
        raise InputError(f"Young's modulus must be positive, got {m.E:g} Pa", source, "E")
    if not -1.0 < m.nu < 0.5:
        raise InputError(f"Poisson's ratio must lie in (-1, 0.5), got {m.nu:g}", source, "nu")
    if m.rho <= 0:
        raise InputError(f"density must be positive, got {m.rho:g} kg/m^3", source, "rho")
    # Values a factor 1e3-1e12 off are the usual sign of another unit system (N-mm-t: E in MPa,
    # rho in t/mm^3); the bounds span everything from elastomer layers to tungsten.
    if not PLAUSIBLE_MODULUS[0] <= m.E <= PLAUSIBLE_MODULUS[1]:
        raise InputError(f"Young's modulus {m.E:g} Pa is outside {PLAUSIBLE_MODULUS[0]:g}..{PLAUSIBLE_MODULUS[1]:g} Pa; "
                         "wheelflex works in SI units (steel: 210e9)", source, "E")
    if not PLAUSIBLE_DENSITY[0] <= m.rho <= PLAUSIBLE_DENSITY[1]:
        raise InputError(f"density {m.rho:g} kg/m^3 is outside {PLAUSIBLE_DENSITY[0]:g}..{PLAUSIBLE_DENSITY[1]:g} kg/m^3; "
                         "wheelflex works in SI units (steel: 7850)", source, "rho")


#: Young's modulus (Pa) and density (kg/m^3) a wheelset material can have
PLAUSIBLE_MODULUS = (1e6, 1e12)
PLAUSIBLE_DENSITY = (100.0, 25000.0)


#: the steel of ``../shared/reference``: E = 210 GPa, nu = 0.3, rho = 7850 kg/m^3
STEEL = Material(E=210e9, nu=0.3, rho=7850.0)


def parse_material(text: str, source: str = "--material") -> Material:
    """Parse ``"E,NU,RHO"`` (SI units) into a :class:`Material`."""
    parts = text.split(",")
    if len(parts) != 3:
        raise InputError(f"expected E,NU,RHO (three numbers), got {text!r}", source)
    try:
        E, nu, rho = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"expected E,NU,RHO (three numbers), got {text!r}", source) from None
    try:
        return Material(E, nu, rho)
    except InputError as err:  # name the option the value came from
        raise InputError(err.problem, source, err.field) from None
