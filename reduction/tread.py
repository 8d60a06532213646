"""Loads that move around the tread: harmonic load patterns on a tread ring.

A wheel-rail contact force circulates around the wheel in the body frame. Rather than one
attachment mode per ring node, a force at any angle theta_c can be written as a Fourier series
around the ring; the static responses to the patterns

    f_i = w_i cos(n theta_i) e_c(theta_i),  f_i = w_i sin(n theta_i) e_c(theta_i),  n = 0..N,

for each direction e_c in (radial, lateral, circumferential) span its low-order content with
3 (2N + 1) vectors per ring. w_i is the arc length a ring node stands for, so each pattern is a
line load of unit peak amplitude (N/m). Angles are measured about the spin axis y from +z towards
+x, so that e_r = (sin theta, 0, cos theta) and e_theta = y x e_r = (cos theta, 0, -sin theta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fe.mesh import Mesh
from wheelflex.errors import InputError

DIRECTIONS = ("radial", "lateral", "circumferential")


@dataclass(frozen=True, eq=False)
class TreadRing:
    """The nodes of a rolling circle, ordered by angle.

    Attributes
    ----------
    name : str
    nodes : ndarray of int, shape (r,)
    theta : ndarray, shape (r,)
        Angle of each node about y, rad, increasing in [-pi, pi).
    radius : float
        Mean distance of the nodes from the axis, m.
    y : float
        Mean lateral position, m.
    arc : ndarray, shape (r,)
        Arc length each node stands for (half the gaps to its neighbours), m.
    """

    name: str
    nodes: np.ndarray
    theta: np.ndarray
    radius: float
    y: float
    arc: np.ndarray

    def directions(self) -> np.ndarray:
        """Unit radial, lateral and circumferential vectors at each node, shape (r, 3, 3)."""
        s, c = np.sin(self.theta), np.cos(self.theta)
        zero, one = np.zeros_like(s), np.ones_like(s)
        e_r = np.stack([s, zero, c], axis=1)
        e_y = np.stack([zero, one, zero], axis=1)
        e_t = np.stack([c, zero, -s], axis=1)
        return np.stack([e_r, e_y, e_t], axis=1)


def tread_ring(mesh: Mesh, group: str) -> TreadRing:
    """The rolling-circle ring of a mesh group, checked to be a circle about the y axis."""
    nodes = mesh.group_nodes(group)
    x = mesh.nodes[nodes]
    r = np.hypot(x[:, 0], x[:, 2])
    if nodes.size < 8:
        raise InputError(f"a tread ring needs at least 8 nodes, this group has {nodes.size}", mesh.source, group)
    if r.std() > 1e-3 * r.mean() or x[:, 1].std() > 1e-3 * r.mean():
        raise InputError("the group is not a circle about the y axis (a rolling circle)", mesh.source, group)
    theta = np.arctan2(x[:, 0], x[:, 2])
    order = np.argsort(theta)
    theta = theta[order]
    gaps = np.diff(np.r_[theta, theta[0] + 2 * np.pi])  # gap after each node
    arc = 0.5 * (gaps + np.roll(gaps, 1)) * r.mean()
    return TreadRing(group, nodes[order], theta, float(r.mean()), float(x[:, 1].mean()), arc)


def harmonic_loads(ring: TreadRing, n_nodes: int, n_max: int) -> tuple[sp.csc_matrix, list[str]]:
    """Harmonic line-load patterns on a tread ring, shape (3 n_nodes, 3 (2 n_max + 1)).

    Returns the load matrix (N per unit amplitude) and a label per column, such as
    ``'tread_ring_left radial cos 2'``.
    """
    if n_max < 0:
        raise InputError(f"must be 0 or more, got {n_max}", "--tread-harmonics")
    if 2 * n_max + 1 > ring.nodes.size // 2:
        raise InputError(f"order {n_max} needs more than the ring's {ring.nodes.size} nodes", "--tread-harmonics", ring.name)
    e = ring.directions()
    cols, labels = [], []
    for n in range(n_max + 1):
        for kind, f in (("cos", np.cos), ("sin", np.sin)):
            if n == 0 and kind == "sin":
                continue
            amp = ring.arc * f(n * ring.theta)
            for d, direction in enumerate(DIRECTIONS):
                cols.append((amp[:, None] * e[:, d, :]).ravel())
                labels.append(f"{ring.name} {direction} {kind} {n}")
    rows = (3 * ring.nodes[:, None] + np.arange(3)).ravel()
    data = np.column_stack(cols)
    F = sp.csc_matrix((data.ravel(), (np.repeat(rows, data.shape[1]), np.tile(np.arange(data.shape[1]), rows.size))),
                      shape=(3 * n_nodes, data.shape[1]))
    return F, labels


def point_load(ring: TreadRing, n_nodes: int, theta: float, direction: str = "radial") -> np.ndarray:
    """A unit force at angle ``theta`` on the ring, shared linearly by the two nearest ring nodes,
    shape (3 n_nodes,), N; the direction is that of the contact point."""
    if direction not in DIRECTIONS:
        raise InputError(f"one of {', '.join(DIRECTIONS)}", "direction", direction)
    t = (theta + np.pi) % (2 * np.pi) - np.pi
    j = int(np.searchsorted(ring.theta, t, side="right") - 1)  # node before t (wraps to -1)
    k = (j + 1) % ring.nodes.size
    gap = (ring.theta[k] - ring.theta[j]) % (2 * np.pi)
    a = ((t - ring.theta[j]) % (2 * np.pi)) / gap
    s, c = np.sin(t), np.cos(t)
    e = {"radial": [s, 0.0, c], "lateral": [0.0, 1.0, 0.0], "circumferential": [c, 0.0, -s]}[direction]
    f = np.zeros(3 * n_nodes)
    f[3 * ring.nodes[j]:3 * ring.nodes[j] + 3] += (1 - a) * np.asarray(e)
    f[3 * ring.nodes[k]:3 * ring.nodes[k] + 3] += a * np.asarray(e)
    return f
