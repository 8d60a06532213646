"""MBDyn modal ``.fem`` export (the file MBDyn's ``joint: ..., modal, ...`` element reads), and a
reader that checks it against the format's rules.

Record groups written (``** RECORD GROUP n, ...`` lines, each group closed by ``**``):

1. header ``REV0 NNODES NNORMAL NATTACHED NCONSTRAINT NREJECTED`` (all vectors are written as
   "normal" modes: NATTACHED = NCONSTRAINT = NREJECTED = 0; MBDyn does not distinguish them);
2. the node labels; 3-4. initial modal displacements and velocities (zero);
5-7. the X, Y and Z reference coordinates, one node per line, in the order of group 2;
8. the mode shapes: for each mode a ``**    NORMAL MODE SHAPE # j`` line, then one line per node
   with ux uy uz rx ry rz (rotations are zero at solid nodes, which have none);
9-10. modal mass and stiffness, one row per line; 13. modal damping, likewise;
11. the diagonal of the lumped mass matrix, six values per node (mx my mz Jx Jy Jz);
12. the rigid-body inertia: mass, centre of mass (3), inertia tensor about the centre of mass (3 x 3).

The nodes are the interface master points (labels after the largest FE id, in interface order),
then the display surface nodes (FE ids; rolling-circle nodes with their double-precision shapes).

Lumped masses: group 12 gives MBDyn the exact rigid-body inertia; without MBDyn's extended record
groups it builds the modal coupling terms from group 11's point masses. Those are the non-negative
masses nearest to equal masses whose sum is the body's mass and whose centre is its centre of mass
(both exact), and whose inertia tensor is the body's too when the nodes allow it: with
``--full-field`` (every node) it does; surface nodes alone cannot carry a solid's inertia, and the
relative inertia error of the point masses is returned and printed. The rotary entries are zero.
The exact coupling terms are in the flexible-body file (``/invariants``) and in the SID and Exudyn
exports.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

from wheelflex.errors import FormatError, InputError
from wheelflex.io import atomic_path

from .body_file import FlexibleBody, inertia_about_origin
from .nodes import export_nodes

LUMPED_MASS_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class MbdynFem:
    """The content of a modal .fem file: labels (n,), coordinates (n, 3), shapes (n, 6, m),
    modal mass, stiffness, damping (m, m), lumped (n, 6), mass, centre_of_mass (3,), inertia (3, 3)."""

    labels: np.ndarray
    coordinates: np.ndarray
    shapes: np.ndarray
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    modal_damping: np.ndarray
    lumped: np.ndarray
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray
    counts: tuple[int, ...]
    lumped_inertia_error: float = float("nan")  # of the lumped masses' inertia against group 12, relative


def _nearest_to_equal(A: np.ndarray, b: np.ndarray, n: int, total: float, max_rounds: int = 50) -> np.ndarray:
    """The non-negative w nearest to equal masses with A w = b: the minimum-norm correction of the
    equal distribution, with nodes that would go negative held at zero (an active set)."""
    free = np.ones(n, dtype=bool)
    w = np.full(n, total / n)
    for _ in range(max_rounds):
        Af = A[:, free]
        correction = np.linalg.lstsq(Af @ Af.T, b - Af @ w[free], rcond=None)[0]
        w[free] += Af.T @ correction
        negative = free & (w < 0)
        if not negative.any():
            break
        w[negative] = 0.0
        free &= ~negative
    return np.maximum(w, 0.0)


def lumped_point_masses(x: np.ndarray, mass: float, centre: np.ndarray,
                        inertia_cm: np.ndarray) -> tuple[np.ndarray, float]:
    """Non-negative masses w (n,) at points x (n, 3): sum w = mass and sum w x = mass centre
    exactly, and sum w x x^T = the body's second moment when the points allow it; returns w and the
    relative error of the inertia tensor the point masses have about the centre of mass.

    Of all such w, the one nearest to equal masses, so the mass is spread over the nodes rather than
    piled on the ten a vertex solution would pick. Surface points alone cannot carry a solid's
    inertia (a solid cylinder's end faces already hold more axial second moment than the volume),
    and then only mass and centre are matched.
    """
    c = np.asarray(centre, dtype=float)
    J0 = inertia_about_origin(mass, c, inertia_cm)
    E = 0.5 * np.trace(J0) * np.eye(3) - J0  # int rho x x^T
    upper = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)]
    length = max(np.sqrt(np.abs(np.trace(E)) / mass), 1e-12)  # scale each row to order one
    y = np.asarray(x, dtype=float) / length
    A = np.array([np.ones(len(y))] + [y[:, p] for p in range(3)] + [y[:, p] * y[:, r] for p, r in upper])
    b = np.array([mass] + [mass * c[p] / length for p in range(3)] + [E[p, r] / length**2 for p, r in upper])
    w = _nearest_to_equal(A, b, len(y), mass)
    if np.linalg.norm(A @ w - b) > LUMPED_MASS_TOLERANCE * np.linalg.norm(b):
        w = _nearest_to_equal(A[:4], b[:4], len(y), mass)
    if np.linalg.norm(A[:4] @ w - b[:4]) > LUMPED_MASS_TOLERANCE * np.linalg.norm(b[:4]):
        raise ValueError("the centre of mass lies outside the nodes' hull")
    r = np.asarray(x, dtype=float) - c
    J = np.einsum("a,ab,ab->", w, r, r) * np.eye(3) - np.einsum("a,ap,ar->pr", w, r, r)
    return w, float(np.abs(J - inertia_cm).max() / np.abs(inertia_cm).max())


def mbdyn_content(body: FlexibleBody) -> MbdynFem:
    nr = body.n_rigid
    m = body.n_vectors - nr
    ids, x, basis, _, _ = export_nodes(body)
    masters = [itf for itf in body.interfaces if itf.kind != "nodes"]
    first_label = int(np.max(ids, initial=0)) + 1
    labels = np.concatenate([np.arange(first_label, first_label + len(masters)), ids]).astype(np.int64)
    coordinates = np.vstack([np.asarray([itf.point for itf in masters], dtype=float).reshape(-1, 3), x])
    shapes = np.zeros((labels.size, 6, m))
    for k, itf in enumerate(masters):
        shapes[k] = np.asarray(itf.shapes)[:6, nr:]
    shapes[len(masters):, :3] = basis.reshape(-1, 3, m)
    try:
        w, inertia_error = lumped_point_masses(x, body.mass, body.centre_of_mass, body.inertia)
    except ValueError as err:
        raise InputError(str(err), body.path, "surface") from None
    lumped = np.zeros((labels.size, 6))
    lumped[len(masters):, :3] = w[:, None]
    return MbdynFem(labels, coordinates, shapes, np.asarray(body.modal_mass, dtype=float),
                    np.asarray(body.modal_stiffness, dtype=float), np.asarray(body.modal_damping, dtype=float),
                    lumped, float(body.mass), np.asarray(body.centre_of_mass, dtype=float),
                    0.5 * (np.asarray(body.inertia) + np.asarray(body.inertia).T), (labels.size, m, 0, 0, 0),
                    inertia_error)


def _row(values) -> str:
    return " ".join(f"{v:.16e}" for v in np.ravel(values))


def fem_text(fem: MbdynFem) -> str:
    n, m = fem.labels.size, fem.modal_mass.shape[0]
    out = ["** MBDyn MODAL DATA FILE", "** written by wheelflex", "",
           "** RECORD GROUP 1, HEADER", "**   REVISION, NODES, NORMAL, ATTACHMENT, CONSTRAINT, REJECTED MODES",
           f"REV0 {n} {m} 0 0 0", "**", "",
           "** RECORD GROUP 2, FINITE ELEMENT NODE LIST", " ".join(str(int(v)) for v in fem.labels), "**", "",
           "** RECORD GROUP 3, INITIAL MODAL DISPLACEMENTS", _row(np.zeros(m)), "**", "",
           "** RECORD GROUP 4, INITIAL MODAL VELOCITIES", _row(np.zeros(m)), "**"]
    for g, axis in enumerate("XYZ"):
        out += ["", f"** RECORD GROUP {5 + g}, NODAL {axis} COORDINATES"] + [f"{v:.16e}" for v in fem.coordinates[:, g]] + ["**"]
    out += ["", "** RECORD GROUP 8, MODE SHAPES"]
    for j in range(m):
        out.append(f"**    NORMAL MODE SHAPE #  {j + 1}")
        out += [_row(fem.shapes[a, :, j]) for a in range(n)]
    out += ["**", "", "** RECORD GROUP 9, MODAL MASS MATRIX"] + [_row(r) for r in fem.modal_mass] + ["**"]
    out += ["", "** RECORD GROUP 10, MODAL STIFFNESS MATRIX"] + [_row(r) for r in fem.modal_stiffness] + ["**"]
    out += ["", "** RECORD GROUP 11, DIAGONAL OF LUMPED MASS MATRIX"] + [_row(r) for r in fem.lumped] + ["**"]
    out += ["", "** RECORD GROUP 12, RIGID BODY INERTIA MATRIX", f"{fem.mass:.16e}", _row(fem.centre_of_mass)]
    out += [_row(r) for r in fem.inertia] + ["**"]
    out += ["", "** RECORD GROUP 13, MODAL DAMPING MATRIX"] + [_row(r) for r in fem.modal_damping] + ["**", ""]
    return "\n".join(out)


def export_mbdyn(body: FlexibleBody, path: str | Path) -> dict[str, float]:
    """Write ``path`` (.fem) atomically; returns node and mode counts and the lumped-mass residual."""
    fem = mbdyn_content(body)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(fem_text(fem))
    return {"nodes": int(fem.labels.size), "modes": int(fem.modal_mass.shape[0]),
            "lumped_inertia_error": fem.lumped_inertia_error}


_GROUP = re.compile(r"^\*\*\s*RECORD GROUP\s+(\d+)")


def read_mbdyn_fem(path: str | Path) -> MbdynFem:
    """Parse a modal .fem file and check it against the format's rules: the header's counts match
    the records, groups 5-7 hold one coordinate per node, group 8 one 6-value line per node per mode,
    the modal matrices are square and symmetric. Any breach is one FormatError naming the group."""
    path = str(path)
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(f"unreadable ({err.__class__.__name__})", path) from None
    groups: dict[int, list[list[str]]] = {}
    current = None
    for line in lines:
        s = line.strip()
        match = _GROUP.match(s)
        if match:
            current = int(match.group(1))
            if current in groups:
                raise FormatError("appears twice", path, f"record group {current}")
            groups[current] = []
        elif s.startswith("**") and current == 8 and "MODE SHAPE" in s.upper():
            groups[8].append(["#"])
        elif s and not s.startswith("**") and current is not None:
            groups[current].append(s.split())

    def need(g: int) -> list[list[str]]:
        if g not in groups:
            raise FormatError("missing", path, f"record group {g}")
        return groups[g]

    def numbers(g: int, rows: list[list[str]]) -> np.ndarray:
        try:
            return np.array([[float(v.replace("D", "E")) for v in r] for r in rows], dtype=float)
        except ValueError:
            raise FormatError("not a number", path, f"record group {g}") from None

    header = need(1)
    if len(header) != 1 or len(header[0]) != 6:
        raise FormatError("expected 'REV NNODES NNORMAL NATTACHED NCONSTRAINT NREJECTED'", path, "record group 1")
    try:
        counts = tuple(int(v) for v in header[0][1:])
    except ValueError:
        raise FormatError("counts are not integers", path, "record group 1") from None
    n, m = counts[0], counts[1] + counts[2] + counts[3]
    labels = np.array([int(v) for r in need(2) for v in r], dtype=np.int64)
    if labels.size != n:
        raise FormatError(f"{labels.size} node labels, header says {n}", path, "record group 2")
    if np.unique(labels).size != n:
        raise FormatError("node labels repeat", path, "record group 2")
    coordinates = np.empty((n, 3))
    for g in (5, 6, 7):
        col = numbers(g, need(g)).ravel()
        if col.size != n:
            raise FormatError(f"{col.size} coordinates for {n} nodes", path, f"record group {g}")
        coordinates[:, g - 5] = col
    rows = need(8)
    shapes = np.empty((n, 6, m))
    starts = [k for k, r in enumerate(rows) if r == ["#"]]
    if len(starts) != m:
        raise FormatError(f"{len(starts)} mode shapes, header says {m}", path, "record group 8")
    for j, k in enumerate(starts):
        block = rows[k + 1:k + 1 + n]
        if len(block) != n or any(len(r) != 6 for r in block) or (k + 1 + n < len(rows) and rows[k + 1 + n] != ["#"]):
            raise FormatError(f"mode {j + 1}: expected {n} lines of 6 values", path, "record group 8")
        shapes[:, :, j] = numbers(8, block)

    def square(g: int) -> np.ndarray:
        A = numbers(g, need(g))
        if A.shape != (m, m):
            raise FormatError(f"shape {A.shape}, expected ({m}, {m})", path, f"record group {g}")
        if not np.allclose(A, A.T, rtol=1e-12, atol=1e-12 * max(np.abs(A).max(), 1e-300)):
            raise FormatError("not symmetric", path, f"record group {g}")
        return A

    Mm, Km = square(9), square(10)
    Dm = square(13) if 13 in groups else np.zeros((m, m))
    lumped = numbers(11, need(11))
    if lumped.shape != (n, 6):
        raise FormatError(f"shape {lumped.shape}, expected ({n}, 6)", path, "record group 11")
    inertia_rows = need(12)
    if [len(r) for r in inertia_rows] != [1, 3, 3, 3, 3]:
        raise FormatError("expected mass, centre of mass (3) and a 3 x 3 inertia tensor", path, "record group 12")
    mass = float(numbers(12, inertia_rows[:1])[0, 0])
    centre = numbers(12, inertia_rows[1:2])[0]
    inertia = numbers(12, inertia_rows[2:])
    return MbdynFem(labels, coordinates, shapes, Mm, Km, Dm, lumped, mass, centre, inertia, counts)
