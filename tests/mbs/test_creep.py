"""The Hertz ellipse against Boussinesq's half-space solution, Kalker's table and the
Shen–Hedrick–Elkins saturation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from mbs.creep import CreepLaw, contact_modulus, hertz_ellipse, kalker_coefficients

E, NU = 2.1e11, 0.28


def test_circle_is_hertz_closed_form():
    """Two equal curvatures: a = (3PR/4E*)^(1/3), δ = a²/R, R = 1/(2A')."""
    R, P = 0.2, 5e4
    h = hertz_ellipse(0.5 / R, 0.5 / R, P, E, NU)
    a = (3 * P * R / (4 * contact_modulus(E, NU))) ** (1 / 3)
    assert h.a == pytest.approx(a, rel=1e-12) and h.b == pytest.approx(a, rel=1e-12)
    assert h.penetration == pytest.approx(a * a / R, rel=1e-12)
    # a nearly circular ellipse joins the closed form continuously
    near = hertz_ellipse(0.5 / R, 0.5 / R * (1 + 1e-6), P, E, NU)
    assert near.penetration == pytest.approx(h.penetration, rel=1e-5)


def _half_space_displacement(p0: float, a: float, b: float, x0: float, y0: float, e_star: float) -> float:
    """Normal surface displacement at (x0, y0) of both bodies together under the ellipsoidal pressure
    p0 √(1 − x²/a² − y²/b²): Boussinesq, u = (1/(π E*)) ∫∫ p / distance dA, in polar coordinates
    about the point (the 1/distance cancels the area element's distance)."""
    def ray(phi: float) -> float:
        c, s = np.cos(phi), np.sin(phi)
        gamma = c * c / a ** 2 + s * s / b ** 2
        beta = -2 * (x0 * c / a ** 2 + y0 * s / b ** 2)
        alpha = 1 - x0 ** 2 / a ** 2 - y0 ** 2 / b ** 2
        end = (beta + np.sqrt(beta * beta + 4 * alpha * gamma)) / (2 * gamma)
        value, _ = quad(lambda r: np.sqrt(max(alpha + beta * r - gamma * r * r, 0.0)), 0.0, end, epsabs=0, epsrel=1e-11,
                        limit=200)
        return value

    total, _ = quad(ray, 0.0, 2 * np.pi, epsabs=0, epsrel=1e-10, limit=400)
    return p0 * total / (np.pi * e_star)


@pytest.mark.parametrize("curvature_y", [1.0 / 0.6, 0.5, 20.0])
def test_ellipse_satisfies_the_half_space_contact_conditions(curvature_y):
    """Inside the patch the bodies' displacements must close the gap exactly: u(x, y) = δ − A'x² − B'y²
    (Boussinesq integral of the Hertz pressure, computed here by quadrature), and the pressure must
    carry the load. Wheel R = 0.46 m on a 0.3 m rail head, on a flatter and on a sharper one."""
    A = 0.5 / 0.46
    P = 7e4
    h = hertz_ellipse(A, curvature_y, P, E, NU)
    e_star = contact_modulus(E, NU)
    assert 2 * np.pi / 3 * h.p0 * h.a * h.b == pytest.approx(P, rel=1e-12)
    for x0, y0 in [(0.0, 0.0), (0.5 * h.a, 0.0), (0.0, 0.6 * h.b), (0.3 * h.a, -0.4 * h.b)]:
        u = _half_space_displacement(h.p0, h.a, h.b, x0, y0, e_star)
        assert u == pytest.approx(h.penetration - A * x0 ** 2 - curvature_y * y0 ** 2, rel=1e-7)
    assert (h.a > h.b) == (A < curvature_y)


def test_kalker_table_nodes_and_range():
    # the circle at ν = 0.25 and a slender patch at ν = 0.5, straight from the table
    assert kalker_coefficients(1.0, 0.25) == pytest.approx([4.12, 3.67, 1.47, 1.19])
    assert kalker_coefficients(1 / 0.2, 0.5) == pytest.approx([8.82, 9.79, 7.89, 0.341])
    # halfway in ν is halfway between the columns
    assert kalker_coefficients(0.5, 0.375) == pytest.approx(0.5 * (np.array([3.62, 3.01, 0.929, 1.93])
                                                                + np.array([4.83, 3.14, 1.07, 2.22])))
    # ν = 0: C11 = C22 (the longitudinal and lateral problems coincide without Poisson coupling)
    for g in (0.1, 0.37, 1.0, 2.6, 10.0):
        c = kalker_coefficients(g, 0.0)
        assert c[0] == pytest.approx(c[1])
    with pytest.raises(ValueError, match="Kalker's table"):
        kalker_coefficients(12.0, 0.3)


LAW = CreepLaw(0.5 / 0.46, 0.5 / 0.3, friction=0.3)


def test_small_creepages_follow_kalker_linear_theory():
    N = 7e4
    h = LAW.ellipse(N)
    G = E / (2 * (1 + NU))
    c11, c22, c23, c33 = kalker_coefficients(h.a / h.b, NU)
    xi = np.array([1e-10, -2e-10, 3e-9])  # u = F/(μN) ~ 1e-7: saturation is below 1e-7
    F, J = LAW.forces(N, xi)
    ab = h.a * h.b
    expected = np.array([-G * ab * c11 * xi[0], -G * ab * c22 * xi[1] - G * ab ** 1.5 * c23 * xi[2],
                         G * ab ** 1.5 * c23 * xi[1] - G * ab ** 2 * c33 * xi[2]])
    assert F == pytest.approx(expected, rel=1e-5)
    # the coupling does no work: the creep power is −(f11 ξx² + f22 ξy² + f33 φ²)
    assert xi @ F == pytest.approx(-G * (ab * c11 * xi[0] ** 2 + ab * c22 * xi[1] ** 2 + ab ** 2 * c33 * xi[2] ** 2),
                                   rel=1e-4)
    # the stiffness grows as N^(2/3) (ab does)
    assert LAW.kalker_matrix(8 * N)[0, 0] == pytest.approx(4 * LAW.kalker_matrix(N)[0, 0], rel=1e-12)


@pytest.mark.parametrize("xi", [[-2e-4, 0.0, 0.0], [1e-3, 5e-4, 0.0], [-1e-2, 3e-3, 0.1], [0.0, -0.2, 0.0]])
def test_saturation_and_its_derivative(xi):
    N = 7e4
    xi = np.asarray(xi)
    F, J = LAW.forces(N, xi)
    linear = -LAW.kalker_matrix(N) @ xi
    u = np.hypot(*linear[:2]) / (0.3 * N)
    resultant = np.hypot(F[0], F[1])
    assert resultant <= 0.3 * N * (1 + 1e-12)
    assert resultant == pytest.approx(0.3 * N * min(u - u * u / 3 + u ** 3 / 27, 1.0) if u < 3 else 0.3 * N, rel=1e-12)
    # same direction as the linear force, opposing the slip
    assert F[:2] @ linear[:2] > 0 and F[:2] @ xi[:2] < 0
    step = 1e-7 * max(np.abs(xi).max(), 1e-6)
    numeric = np.column_stack([(LAW.forces(N, xi + step * e)[0] - LAW.forces(N, xi - step * e)[0]) / (2 * step)
                               for e in np.eye(3)])
    assert J == pytest.approx(numeric, rel=1e-5, abs=1e-6 * np.abs(numeric).max())


def test_saturated_curve_is_continuous_at_three_times_the_linear_limit():
    N = 7e4
    f11 = LAW.kalker_matrix(N)[0, 0]
    at = 3 * 0.3 * N / f11
    below, above = LAW.forces(N, np.array([-at * (1 - 1e-9), 0, 0])), LAW.forces(N, np.array([-at * (1 + 1e-9), 0, 0]))
    assert below[0][0] == pytest.approx(above[0][0], rel=1e-8)
    assert below[1][0, 0] == pytest.approx(0.0, abs=1e-6 * f11)
    assert LAW.forces(0.0, np.array([1e-3, 0, 0]))[0] == pytest.approx(np.zeros(3))


@pytest.mark.parametrize("xi", [(1e-5, -2e-5, 0.01), (2e-3, 1e-3, 0.05), (0.02, -0.01, 0.2), (-3e-4, 0.0, 0.0)])
def test_load_derivative_is_the_central_difference(xi):
    """d(Fx, Fy, Mz)/dN, analytic, against a central difference of the law (linear, saturating and
    saturated); zero without load."""
    xi = np.array(xi)
    N = 7.0e4
    numeric = (LAW.forces(N + 1.0, xi)[0] - LAW.forces(N - 1.0, xi)[0]) / 2.0
    analytic = LAW.load_derivative(N, xi)
    assert np.abs(analytic - numeric).max() <= 1e-6 * max(np.abs(numeric).max(), 1e-12)
    assert not LAW.load_derivative(0.0, xi).any()

