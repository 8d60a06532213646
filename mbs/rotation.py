"""Rotations: skew matrices, unit quaternions (scalar first) and the exponential map of SO(3)."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """(3, 3) matrix ṽ with ṽ w = v × w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (numpy's cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def quaternion_to_matrix(p: np.ndarray) -> np.ndarray:
    """Rotation matrix (body → inertial) of the unit quaternion p = (w, x, y, z)."""
    w, x, y, z = p
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (rotation b first, then a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quaternion_exp(theta: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``theta`` (rad): angle |θ| about θ/|θ|."""
    angle = float(np.linalg.norm(theta))
    half = 0.5 * angle
    # sin(x)/x by its series near 0, so tiny increments keep full relative accuracy
    k = 0.5 * (1 - half * half / 6 + half ** 4 / 120) if half < 1e-4 else np.sin(half) / angle
    return np.array([np.cos(half), k * theta[0], k * theta[1], k * theta[2]])


def rotate_body_increment(p: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """p ⊗ exp(θ): the orientation after a rotation θ expressed in the body frame, renormalised."""
    out = quaternion_multiply(p, quaternion_exp(theta))
    return out / np.linalg.norm(out)


def quaternion_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` (rad) about ``axis``."""
    axis = np.asarray(axis, float)
    return quaternion_exp(axis / np.linalg.norm(axis) * angle)
