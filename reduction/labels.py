"""Mode labels from the kinematics of a wheelset-like body spinning about y.

Each mode's kinetic energy (lumped nodal masses times |u|^2) is split by volume block, by
cylindrical component (radial, circumferential, axial) and by circumferential harmonic n of the
angle about y. The harmonics are fitted slice by slice along y (and per block), so that the left
and right wheels turning against each other still count as n = 0 rather than cancelling. Then

- n = 0, circumferential: torsion (gear / disc torsion when a gear or disc carries it);  axial: umbrella if the wheels carry it with their rims moving
  axially against their hubs, else axial;
  radial: radial (breathing);
- n = 1 with the axle carrying a real share, or the wheels rocking rigidly on it: bending, numbered by frequency (a degenerate pair
  shares its number), with the plane it bends in (yz = vertical, xy = horizontal) when clear;
  n = 1 with a disc or gear carrying it: disc swing / gear swing; on a wheel: wheel nodal diameter 1;
- n >= 2: nodal diameter n of the part that carries it (wheel, disc, gear).
"""

from __future__ import annotations

import numpy as np

from fe.mass_properties import rigid_body_modes
from fe.mesh import Mesh

#: highest harmonic fitted
N_HARMONICS = 8
#: share of a mode's energy the axle must carry for an n = 1 mode to be called bending
AXLE_SHARE_FOR_BENDING = 0.2
#: energy share of a rigid fit above which the wheels count as moving rigidly (axle modes)
WHEELS_RIGID = 0.6
#: frequencies within this relative distance with different planes are one bending pair
PAIR_TOLERANCE = 0.03


def _kind(block: str) -> str:
    b = block.lower()
    for kind in ("axle", "wheel", "disc", "gear"):
        if b.startswith(kind):
            return kind
    return b


def node_blocks(mesh: Mesh) -> np.ndarray:
    """One block per node (the first element that uses it decides)."""
    block = np.full(mesh.n_nodes, -1)
    flat_nodes = mesh.cells.ravel()[::-1]
    flat_blocks = np.repeat(mesh.cell_blocks, mesh.cells.shape[1])[::-1]
    block[flat_nodes] = flat_blocks
    return block


def harmonic_energy(
    coordinates: np.ndarray, blocks: np.ndarray, block_names: tuple[str, ...], shapes: np.ndarray,
    nodal_mass: np.ndarray, n_slices: int = 60,
) -> tuple[np.ndarray, list[str]]:
    """Energy of each mode by block, component and harmonic.

    Parameters
    ----------
    coordinates : ndarray (P, 3)
        The points the shapes are given at (all nodes, or a subset such as the corner nodes), m.
    blocks : ndarray (P,)
        Volume block of each point (:func:`node_blocks`).
    shapes : ndarray (3P, m)
        Mode shapes at those points.
    nodal_mass : ndarray (P,)
        Lumped masses of the points, kg.

    Returns
    -------
    energy : ndarray (m, blocks, 3, N_HARMONICS + 1)
        Components in order radial, circumferential, axial; normalised so each mode sums to 1.
    kinds : list of str
        The kind ('axle', 'wheel', 'disc', 'gear' or the block name) of each block.
    """
    x = np.asarray(coordinates, dtype=float)
    theta = np.arctan2(x[:, 0], x[:, 2])
    s, c = np.sin(theta), np.cos(theta)
    U = shapes.reshape(x.shape[0], 3, -1)
    # cylindrical components: e_r = (s, 0, c), e_t = (c, 0, -s), e_y
    comps = np.stack([s[:, None] * U[:, 0] + c[:, None] * U[:, 2],
                      c[:, None] * U[:, 0] - s[:, None] * U[:, 2],
                      U[:, 1]], axis=1)  # (N, 3, m)
    edges = np.linspace(x[:, 1].min(), x[:, 1].max() + 1e-12, n_slices + 1)
    slices = np.clip(np.searchsorted(edges, x[:, 1], side="right") - 1, 0, n_slices - 1)
    m = shapes.shape[1]
    energy = np.zeros((m, len(block_names), 3, N_HARMONICS + 1))
    groups = blocks * n_slices + slices
    order = np.argsort(groups, kind="stable")
    bounds = np.flatnonzero(np.diff(groups[order])) + 1
    for idx in np.split(order, bounds):
        if idx.size < 3 or blocks[idx[0]] < 0:
            continue
        w = nodal_mass[idx]
        W = w.sum()
        for n in range(N_HARMONICS + 1):
            if n == 0:
                a = np.einsum("i,icm->cm", w, comps[idx])
                e = a**2 / W
            else:
                cn, sn = np.cos(n * theta[idx]), np.sin(n * theta[idx])
                a = np.einsum("i,icm->cm", w * cn, comps[idx])
                b = np.einsum("i,icm->cm", w * sn, comps[idx])
                e = 2 * (a**2 + b**2) / W
            energy[:, blocks[idx[0]], :, n] += e.T
    total = energy.sum(axis=(1, 2, 3), keepdims=True)
    return energy / np.where(total > 0, total, 1.0), [_kind(b) for b in block_names]


def rigid_share(
    coordinates: np.ndarray, blocks: np.ndarray, n_blocks: int, shapes: np.ndarray, nodal_mass: np.ndarray
) -> np.ndarray:
    """Share of each block's kinetic energy that a rigid motion of the block explains, (m, blocks).

    A wheel that rocks as a whole on a bending axle scores near 1; a wheel whose web flexes
    (a nodal-diameter or umbrella mode) scores low."""
    x = np.asarray(coordinates, dtype=float)
    U = shapes.reshape(x.shape[0], 3, -1)
    out = np.zeros((shapes.shape[1], n_blocks))
    for b in range(n_blocks):
        idx = np.flatnonzero(blocks == b)
        if idx.size < 4:
            continue
        w = nodal_mass[idx]
        A = rigid_body_modes(x[idx], (w @ x[idx]) / w.sum())
        W = np.repeat(w, 3)
        u = U[idx].reshape(-1, U.shape[2])
        G = A.T @ (W[:, None] * A)
        c = np.linalg.solve(G, A.T @ (W[:, None] * u))
        total = np.einsum("i,im,im->m", W, u, u)
        out[:, b] = np.einsum("km,kl,lm->m", c, G, c) / np.where(total > 0, total, 1.0)
    return out


def web_flexing(
    coordinates: np.ndarray, blocks: np.ndarray, wheel_blocks: list[int], shape: np.ndarray, nodal_mass: np.ndarray
) -> bool:
    """Do the wheel rims move axially against their hubs (an umbrella mode), rather than with them?

    Compares the mass-weighted mean axial displacement of the rim (outer 15 % of the radial span)
    and of the hub at the bore (inner 15 %) of each wheel; the heaviest-moving wheel decides."""
    x = np.asarray(coordinates, dtype=float)
    uy = shape.reshape(-1, 3)[:, 1]
    best, flexing = 0.0, False
    for b in wheel_blocks:
        idx = np.flatnonzero(blocks == b)
        r = np.hypot(x[idx, 0], x[idx, 2])
        w = nodal_mass[idx]
        span = r.max() - r.min()
        outer = r >= r.max() - 0.15 * span  # the rim
        inner = r <= r.min() + 0.15 * span  # the hub at the bore
        rim = float(w[outer] @ uy[idx][outer] / w[outer].sum())
        hub = float(w[inner] @ uy[idx][inner] / w[inner].sum())
        size = max(abs(rim), abs(hub))
        if size > best:
            best, flexing = size, abs(rim - hub) > 0.5 * size
    return flexing


def _plane(shape: np.ndarray, nodal_mass: np.ndarray) -> str:
    """'yz' (vertical) or 'xy' (horizontal) for a bending shape that clearly bends in one plane."""
    U = shape.reshape(-1, 3)
    ex, ez = float(nodal_mass @ U[:, 0] ** 2), float(nodal_mass @ U[:, 2] ** 2)
    if ez > 4 * ex:
        return "yz"
    if ex > 4 * ez:
        return "xy"
    return ""


def mode_labels(
    coordinates: np.ndarray, blocks: np.ndarray, block_names: tuple[str, ...], shapes: np.ndarray,
    frequencies_hz: np.ndarray, nodal_mass: np.ndarray, n_rigid: int = 0,
) -> list[str]:
    """A label for every column of ``shapes`` (rigid ones first, labelled 'rigid').

    Parameters
    ----------
    coordinates, blocks, block_names, nodal_mass
        The points the shapes are given at, as for :func:`harmonic_energy`.
    shapes : ndarray (3P, m)
        Shapes at those points, the first ``n_rigid`` rigid.
    frequencies_hz : ndarray (m - n_rigid,)
        Frequencies of the elastic ones.
    """
    labels = ["rigid"] * n_rigid
    elastic = shapes[:, n_rigid:]
    if elastic.shape[1] == 0:
        return labels
    energy, kinds = harmonic_energy(coordinates, blocks, block_names, elastic, nodal_mass)
    kind_names = sorted(set(kinds))
    by_kind = np.stack([energy[:, [b for b, k in enumerate(kinds) if k == name]].sum(axis=1) for name in kind_names],
                       axis=1)  # (m, kinds, 3, n)
    rigid = rigid_share(coordinates, blocks, len(block_names), elastic, nodal_mass)
    block_energy = energy.sum(axis=(2, 3))  # (m, blocks)
    wheel_blocks = [b for b, k in enumerate(kinds) if k == "wheel"]
    bending_count, last_bending = 0, None
    for j in range(elastic.shape[1]):
        # how rigidly the wheels move, weighted by the energy they carry
        we = block_energy[j, wheel_blocks]
        wheels_rigid = float(we @ rigid[j, wheel_blocks] / we.sum()) if wheel_blocks and we.sum() > 0 else 1.0
        per_n = by_kind[j].sum(axis=(0, 1))
        n = int(np.argmax(per_n))
        share = by_kind[j][:, :, n].sum(axis=1)  # per kind
        carrier = kind_names[int(np.argmax(share))]
        axle_share = share[kind_names.index("axle")] / share.sum() if "axle" in kind_names else 0.0
        comp = int(np.argmax(by_kind[j][:, :, n].sum(axis=0)))
        f = float(frequencies_hz[j])
        if n == 0:
            if comp == 1:
                label = f"{carrier} torsion" if carrier in ("disc", "gear") else "torsion"
            elif comp == 2:
                umbrella = carrier == "wheel" and web_flexing(coordinates, blocks, wheel_blocks, elastic[:, j], nodal_mass)
                label = "umbrella" if umbrella else "axial"
            else:
                label = "radial"
        elif n == 1 and (axle_share >= AXLE_SHARE_FOR_BENDING or carrier == "axle"
                         or (carrier == "wheel" and wheels_rigid >= WHEELS_RIGID)):
            plane = _plane(elastic[:, j], nodal_mass)
            pair = (last_bending is not None and abs(f - last_bending[0]) <= PAIR_TOLERANCE * last_bending[0]
                    and (plane != last_bending[1] or not plane) and not last_bending[2])
            if not pair:
                bending_count += 1
            last_bending = (f, plane, pair)
            label = f"bending {bending_count}" + (f" ({plane})" if plane else "")
        elif n == 1 and carrier in ("disc", "gear"):
            label = f"{carrier} swing"
        else:
            label = f"{carrier} nodal diameter {n}"
        labels.append(label)
    return labels
