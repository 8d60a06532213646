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
