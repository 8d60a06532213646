"""Linearisation about a steady spin, and Campbell diagrams.

With the spin Ω about the body axis e prescribed and the reference motion held (a wheelset kept
on its rails at constant speed), the elastic coordinates obey (see ``mbs.floating_frame``)

    Me q̈ + (D + 2Ω G_e) q̇ + (K − Ω² C_e + Ω² Kσ) q = Ω² L_e

with G_e = Σ_k e_k X[:, :, k]ᵀ, C_e[j, i] = tr Pⱼᵢ − eᵀ Pⱼᵢ e and L_e[j] = tr Sⱼ − eᵀ Sⱼ e from the
mass invariants, and Kσ the file's geometric stiffness (spin about y only). Its eigenvalues at
each speed give the body-frame frequencies; modes are followed from speed to speed by MAC
(assignment that maximises the summed MAC).

For an axisymmetric body a mode is a wave with n nodal diameters travelling forward (with the
spin) or backward in the body; in the fixed (inertial) frame it is seen at f + nΩ/2π (forward) or
|f − nΩ/2π| (backward). n comes from the mode's label in the body file (the reduction fits the
circumferential harmonics on the full mesh), the direction from the sense in which the mode's
material orbits turn about the axis (:func:`orbit_sense`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .body import SPIN_AXIS, Body
from .floating_frame import FloatingFrame


@dataclass(frozen=True, eq=False)
class SpinMatrices:
    """Me, damping D + 2ΩG, stiffness K − Ω²C + Ω²Kσ (m, m) and load Ω²L (m,) at spin Ω."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    load: np.ndarray


def spin_terms(body: Body, axis: np.ndarray = SPIN_AXIS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(G (m, m) skew, C (m, m) symmetric, L (m,)) for unit spin about ``axis`` (body frame), from
    the invariants: the elastic row's Coriolis term is 2ΩG q̇, its centrifugal terms −Ω²C q − Ω²L."""
    e = np.asarray(axis, float) / np.linalg.norm(axis)
    frame = FloatingFrame(body)
    G = (frame.cross @ e).T
    P = body.shape_shape
    C = frame.trace_P - np.einsum("p,jipr,r->ji", e, P, e)
    L = np.trace(body.s, axis1=1, axis2=2) - np.einsum("p,jpr,r->j", e, body.s, e)
    return 0.5 * (G - G.T), 0.5 * (C + C.T), L


def spin_matrices(body: Body, omega: float, axis: np.ndarray = SPIN_AXIS, stiffening: bool = True,
                  terms: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> SpinMatrices:
    """The linear elastic equations at constant spin ``omega`` (rad/s) about ``axis``.

    ``stiffening`` adds Ω² Kσ when the file has it and the axis is y (it was computed for that);
    ``terms`` are :func:`spin_terms` of the axis when already at hand (they do not depend on Ω)."""
    G, C, L = spin_terms(body, axis) if terms is None else terms
    K = body.stiffness - omega ** 2 * C
    e = np.asarray(axis, float) / np.linalg.norm(axis)
    if stiffening and body.geometric_stiffness is not None and np.allclose(e, SPIN_AXIS):
        K = K + omega ** 2 * body.geometric_stiffness
    return SpinMatrices(body.modal_mass, body.damping + 2 * omega * G, K, omega ** 2 * L)


def eigenmodes(matrices: SpinMatrices) -> tuple[np.ndarray, np.ndarray]:
    """(λ (m,), x (m, m)): the m eigenvalues with the largest imaginary parts of
    λ² M x + λ D x + K x = 0, ascending in Im λ, and their displacement vectors (columns, unit norm)."""
    M, D, K = matrices.mass, matrices.damping, matrices.stiffness
    m = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-Minv @ K, -Minv @ D]])
    lam, vec = np.linalg.eig(A)
    keep = np.argsort(lam.imag)[m:]
    keep = keep[np.argsort(lam[keep].imag)]
    x = vec[:m, keep]
    x = x / np.linalg.norm(x, axis=0)
    return lam[keep], x


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, l) modal assurance criterion |aᵢᴴ bⱼ|² / (|aᵢ|² |bⱼ|²) of complex column vectors."""
    num = np.abs(a.conj().T @ b) ** 2
    return num / np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))


def nodal_diameter(label: str) -> int | None:
    """n of a mode from its label in the body file (see ``docs/flexible-body-format.md``):
    torsion, axial, umbrella and radial modes are n = 0, bending and swing modes n = 1, and
    ``... nodal diameter n`` gives n; None for a label that does not say."""
    words = label.split()
    if "diameter" in words:
        try:
            return int(words[words.index("diameter") + 1])
        except (IndexError, ValueError):
            return None
    if any(w in ("torsion", "axial", "umbrella", "radial") for w in words):
        return 0
    if any(w in ("bending", "swing") for w in words):
        return 1
    return None


def orbit_sense(body: Body, x: np.ndarray, axis: np.ndarray = SPIN_AXIS) -> np.ndarray:
    """(k,) the mean angular momentum about ``axis`` of each mode's vibration per unit ω,
    ½ Im(xᵀ X_e x̄) (X_e = ∫ρ e·(φᵢ × φⱼ)): positive when the material orbits turn with the spin.

    A wave with n nodal diameters travelling with the spin moves every particle on an orbit in
    the same sense, so this sign tells forward from backward waves without sampling the field."""
    e = np.asarray(axis, float) / np.linalg.norm(axis)
    Xe = FloatingFrame(body).cross @ e
    return 0.5 * np.einsum("ik,ij,jk->k", x, Xe, x.conj()).imag

@dataclass(frozen=True, eq=False)
class CampbellDiagram:
    """Frequencies of the tracked modes over the spin speeds.

    speeds : (s,) rad/s.  body_hz, inertial_hz : (s, k) Hz in the co-rotating and the fixed frame.
    damping_ratios : (s, k).  labels : (k,) the body's label of the mode each curve starts from.
    nodal_diameters : (k,) n (−1 when the label does not say).  whirl : (k,) 'forward' or
    'backward' (the wave's direction in the body frame, at the highest speed), 'none' for n = 0,
    'standing' at zero speed, 'unknown' without n; the inertial frame then shows the body frequency.  mac_min : (k,) the lowest MAC between neighbouring speeds.
    """

    speeds: np.ndarray
    body_hz: np.ndarray
    inertial_hz: np.ndarray
    damping_ratios: np.ndarray
    labels: tuple[str, ...]
    nodal_diameters: np.ndarray
    whirl: tuple[str, ...]
    mac_min: np.ndarray

    def frequencies(self, frame: str = "inertial") -> np.ndarray:
        if frame not in ("body", "inertial"):
            raise ValueError(f"frame must be 'body' or 'inertial', got {frame!r}")
        return self.body_hz if frame == "body" else self.inertial_hz

    def whirl_in(self, frame: str, k: int, s: int) -> str:
        """Whirl of curve k at speed s in ``frame``: a backward body wave slower than nΩ is seen
        travelling forward in the fixed frame."""
        w = self.whirl[k]
        if frame == "inertial" and w == "backward" and self.body_hz[s, k] < self.nodal_diameters[k] * self.speeds[s] / (2 * np.pi):
            return "forward"
        return w

    def to_json(self, frame: str = "inertial") -> dict:
        f = self.frequencies(frame)
        return {
            "frame": frame,
            "speeds_rad_s": self.speeds.tolist(),
            "modes": [{"label": self.labels[k], "whirl": self.whirl_in(frame, k, -1),
                       "nodal_diameter": int(self.nodal_diameters[k]), "frequencies_hz": f[:, k].tolist(),
                       "damping_ratios": self.damping_ratios[:, k].tolist(), "mac_min": float(self.mac_min[k])}
                      for k in range(f.shape[1])],
        }


def campbell(body: Body, speeds: np.ndarray, axis: np.ndarray = SPIN_AXIS, stiffening: bool = True,
             ) -> CampbellDiagram:
    """Campbell diagram of the elastic modes over ``speeds`` (rad/s, ascending) about ``axis``."""
    speeds = np.asarray(speeds, float)
    if speeds.ndim != 1 or speeds.size == 0 or np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds must be a non-empty ascending sequence")
    m = body.n_modes
    lam = np.empty((speeds.size, m), complex)
    vecs = np.empty((speeds.size, m, m), complex)
    mac_min = np.ones(m)
    terms = spin_terms(body, axis)
    for s, omega in enumerate(speeds):
        l, x = eigenmodes(spin_matrices(body, omega, axis, stiffening, terms))
        if s:
            # curve k continues with the speed-s mode that the assignment pairs with it
            score = mac(vecs[s - 1], x)
            rows, cols = linear_sum_assignment(-score)
            perm = cols[np.argsort(rows)]
            mac_min = np.minimum(mac_min, score[np.arange(m), perm])
            l, x = l[perm], x[:, perm]
        lam[s], vecs[s] = l, x
    body_hz = np.abs(lam.imag) / (2 * np.pi)
    zeta = -lam.real / np.maximum(np.abs(lam), 1e-300)
    # label each curve by the body's label of the non-rotating mode it starts from
    first = np.argmax(np.abs(vecs[0]) ** 2, axis=0)
    labels = tuple(body.labels[i] for i in first)
    n_d = [nodal_diameter(label) for label in labels]
    sense = orbit_sense(body, vecs[-1], axis)
    scale = np.abs(sense).max(initial=0.0)
    whirl = tuple("unknown" if n is None else "none" if n == 0 else
                  "forward" if o > 1e-9 * scale else "backward" if o < -1e-9 * scale else "standing"
                  for n, o in zip(n_d, sense))
    sign = np.array([{"forward": 1.0, "backward": -1.0}.get(w, 0.0) for w in whirl])
    n_known = np.array([n or 0 for n in n_d])
    inertial = np.abs(body_hz + np.outer(speeds / (2 * np.pi), n_known) * sign)
    return CampbellDiagram(speeds, body_hz, inertial, zeta, labels, np.array([-1 if n is None else n for n in n_d]),
                           whirl, mac_min)


def plot_campbell(diagram: CampbellDiagram, path: str, frame: str = "inertial", orders: tuple[int, ...] = (1, 2, 3),
                  fmax_hz: float | None = None) -> None:
    """Campbell diagram as a PNG: one line per tracked mode (solid forward, dashed backward,
    dotted n = 0) and the excitation orders k·Ω/2π (once per revolution, twice, ...)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = diagram.frequencies(frame)
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=120)
    style = {"forward": "-", "backward": "--", "none": ":"}
    for k in range(f.shape[1]):
        ax.plot(diagram.speeds, f[:, k], style[diagram.whirl[k]], lw=1.3,
                label=f"{diagram.labels[k]} ({diagram.whirl[k]})" if k < 20 else None)
    top = fmax_hz or float(f.max()) * 1.05
    for k in orders:
        ax.plot(diagram.speeds, k * diagram.speeds / (2 * np.pi), color="0.6", lw=0.8)
        x = diagram.speeds[-1]
        y = k * x / (2 * np.pi)
        if y < top:
            ax.annotate(f"{k}×", (x, y), fontsize=8, color="0.4")
    ax.set_ylim(0, top)
    ax.set_xlabel("spin speed Ω (rad/s)")
    ax.set_ylabel(f"frequency in the {frame} frame (Hz)")
    ax.set_title("Campbell diagram (solid: forward, dashed: backward, dotted: n = 0)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)
