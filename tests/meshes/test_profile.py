"""Profiles: fillet geometry and the exact properties of solids of revolution."""

import numpy as np
import pytest

from meshes.profile import ProfileError, combine, fillet, polygon, revolution_properties


def rectangle(y0, y1, r0, r1):
    return np.array([(y0, r0), (y1, r0), (y1, r1), (y0, r1)])


def test_hollow_cylinder_properties_are_exact():
    # tube along y: inner radius a, outer b, length L, centred at y = 0.3
    a, b, L, rho = 0.05, 0.12, 0.8, 7850.0
    p = revolution_properties(rectangle(0.3 - L / 2, 0.3 + L / 2, a, b), rho)
    m = rho * np.pi * (b**2 - a**2) * L
    assert p.volume == pytest.approx(np.pi * (b**2 - a**2) * L, rel=1e-13)
    assert p.mass == pytest.approx(m, rel=1e-13)
    assert p.centre_of_mass == pytest.approx([0.0, 0.3, 0.0], abs=1e-14)
    assert p.inertia[1, 1] == pytest.approx(m * (a**2 + b**2) / 2, rel=1e-12)
    assert p.inertia[0, 0] == pytest.approx(m * (3 * (a**2 + b**2) + L**2) / 12, rel=1e-12)
    assert p.inertia[2, 2] == p.inertia[0, 0]


def test_orientation_does_not_matter_and_parts_combine():
    r = rectangle(-0.5, 0.5, 0.0, 0.1)
    assert revolution_properties(r[::-1], 1.0).volume == pytest.approx(revolution_properties(r, 1.0).volume)
    left = revolution_properties(rectangle(0.0, 0.5, 0.0, 0.1), 1.0)
    right = revolution_properties(rectangle(-0.5, 0.0, 0.0, 0.1), 1.0)
    whole = revolution_properties(r, 1.0)
    both = combine([left, right])
    assert both.mass == pytest.approx(whole.mass)
    assert np.allclose(both.inertia, whole.inertia, rtol=1e-12)


def test_fillet_is_tangent_and_removes_the_corner_area():
    R = 0.02
    segs = fillet(rectangle(0, 0.1, 0, 0.1), np.array([0.0, R, 0.0, 0.0]))
    arc = next(s for s in segs if s.centre is not None)
    assert arc.start == pytest.approx((0.1 - R, 0.0))
    assert arc.end == pytest.approx((0.1, R))
    assert arc.centre == pytest.approx((0.1 - R, R))
    # the corner square minus the quarter disc is cut off (a convex fillet)
    p, q = polygon(segs), np.roll(polygon(segs), -1, axis=0)
    area = 0.5 * abs(np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]))
    assert area == pytest.approx(0.01 - (1 - np.pi / 4) * R**2, rel=1e-6)


def test_fillet_that_does_not_fit_is_an_error():
    with pytest.raises(ProfileError, match="do not fit"):
        fillet(rectangle(0, 0.1, 0, 0.01), np.array([0.0, 0.008, 0.008, 0.0]))
