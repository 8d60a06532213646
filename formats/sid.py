"""SID_FEM export and reader: the Standard Input Data of a flexible body (Wallrapp 1994), the text
format SIMPACK and other multibody codes read.

Layout (``part / new modal / refmod / new frame / new node ... / end frame / mdCM J Ct Cr Me Gr Ge
Oe ksigma Ke De / end modal / end part``). Every matrix is a Taylor block::

    Ge
        order        = 0
        nrow         = 12
        ncol         = 36
        nq           = 0
        nqn          = 0
        structure    = 3
        m0( 1, 5) = -2.000000000000000D+00
    end Ge

with ``m0(i, j)`` the constant part and ``m1(i, j, k)`` the part linear in q_k (middle index the
column, last the mode, as in the DLR reader); structure 0 zero, 1 diagonal, 2 symmetric (lower
triangle written), 3 full, 4 identity; zero entries are not written. Numbers use Fortran ``D``
exponents with 17 significant digits, so a write/read round trip is exact to the last bit.

Index conventions (public readers disagree on Gr, Ge and Oe; these are ours, tested on a two-mass
body with closed-form invariants in ``tests/formats/test_sid.py``). With phi_j the elastic vectors,
x the reference position, S, Ge, Oe, J1 as in ``reduction/invariants.py``, m = nelastq:

=========  ===========  ========================================================================
block      nrow x ncol  entries
=========  ===========  ========================================================================
mdCM       3 x 1        m0 = m c (first moment about the frame origin); m1(p, 1, j) = Ct[p, j]
J          3 x 3        m0 = inertia tensor about the frame origin (structure 2);
                        m1(p, r, j) = J1_j[p, r], so J(q) = J0 + sum_j J1_j q_j
Ct         m x 3        m0(j, p) = int rho phi_j,p dV
Cr         m x 3        m0(j, p) = int rho (x x phi_j)_p dV
Me         m x m        modal mass (structure 2)
Gr         3 x 3m       m0(p, 3(j-1) + r) = Gr_j[p, r] = -2 int rho (x~ phi~_j)[p, r] dV: three
                        columns per mode, mode-major
Ge         m x 3m       m0(i, 3(j-1) + k) = Ge[i, j, k] = 2 int rho e_k . (phi_i x phi_j) dV: three
                        columns per mode, mode-major, k the component of omega; the Coriolis force
                        on q_i is sum_jk Ge[i, j, k] omega_k dq_j/dt (skew in i, j)
Oe         m x 6        m0(j, c) with omega products w = (wx^2, wy^2, wz^2, wx wy, wy wz, wx wz);
                        the centrifugal force on q_j is -sum_c Oe(j, c) w_c
ksigma     m x 1        zero (no prestress in the reference state)
Ke, De     m x m        modal stiffness and damping
=========  ===========  ========================================================================

Frames (``new node``): every interface master point (phi and psi from its six DOFs), every
node-set interface node and every rolling-circle node (phi; psi zero, a solid node has no
rotation DOFs). ``origin`` is order 1 (m1(p, 1, j) = phi_j,p), ``AP`` order 1 with m0 = I and
m1 = psi~_j (small rotation of the node frame), ``rframe = body ref``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wheelflex.errors import FormatError, InputError
from wheelflex.io import atomic_path

from .body_file import FlexibleBody, inertia_about_origin

OMEGA_PRODUCTS = ("wx^2", "wy^2", "wz^2", "wx*wy", "wy*wz", "wx*wz")


@dataclass(frozen=True, eq=False)
class SidNode:
    """A frame of the SID: name, position (3,) m, translations phi (3, m) and rotations psi (3, m)."""

    name: str
    origin: np.ndarray
    phi: np.ndarray
    psi: np.ndarray


@dataclass(frozen=True, eq=False)
class SidBody:
    """A SID body as plain arrays (shapes in the module docstring's table; m elastic coordinates)."""

    mass: float
    mode_names: tuple[str, ...]
    nodes: tuple[SidNode, ...]
    first_moment: np.ndarray  # (3,)
    ct: np.ndarray  # (3, m)
    inertia: np.ndarray  # (3, 3) about the frame origin
    inertia_first_order: np.ndarray  # (m, 3, 3)
    cr: np.ndarray  # (3, m)
    me: np.ndarray  # (m, m)
    gr: np.ndarray  # (m, 3, 3)
    ge: np.ndarray  # (m, m, 3)
    oe: np.ndarray  # (m, 6)
    ke: np.ndarray  # (m, m)
    de: np.ndarray  # (m, m)

    @property
    def n_modes(self) -> int:
        return len(self.mode_names)


def sid_body(mass: float, centre_of_mass: np.ndarray, inertia_cm: np.ndarray, invariants, modal_mass: np.ndarray,
             modal_stiffness: np.ndarray, modal_damping: np.ndarray, nodes: tuple[SidNode, ...] = (),
             mode_names: tuple[str, ...] | None = None) -> SidBody:
    """A SID body from rigid inertia (inertia tensor about the centre of mass), the mass invariants
    (a mapping with the ``reduction/invariants.py`` names) and the modal matrices."""
    c = np.asarray(centre_of_mass, dtype=float)
    inertia_origin = inertia_about_origin(mass, c, inertia_cm)  # symmetric: written as a symmetric block
    m = np.asarray(modal_mass).shape[0]
    names = tuple(mode_names) if mode_names is not None else tuple(f"Eigen Mode {j + 1}" for j in range(m))
    return SidBody(
        mass=float(mass), mode_names=names, nodes=tuple(nodes), first_moment=mass * c,
        ct=np.asarray(invariants["ct"], dtype=float), inertia=inertia_origin,
        inertia_first_order=np.asarray(invariants["inertia_first_order"], dtype=float),
        cr=np.asarray(invariants["cr"], dtype=float), me=np.asarray(modal_mass, dtype=float),
        gr=np.asarray(invariants["gr"], dtype=float), ge=np.asarray(invariants["ge"], dtype=float),
        oe=np.asarray(invariants["oe"], dtype=float), ke=np.asarray(modal_stiffness, dtype=float),
        de=np.asarray(modal_damping, dtype=float),
    )


def sid_from_body(body: FlexibleBody) -> SidBody:
    """The SID content of a flexible-body file (its stored invariants and interface, ring shapes)."""
    if body.invariants is None:
        raise InputError("the body has no mass invariants (reduce it again with this version)", body.path, "invariants")
    nr = body.n_rigid
    m = body.n_vectors - nr
    # node-set interface nodes: their positions are in the surface record when they lie on it
    surface_index = {int(n): k for k, n in enumerate(body.surface_nodes)}
    nodes: list[SidNode] = []
    for itf in body.interfaces:
        shapes = np.asarray(itf.shapes)[:, nr:]
        if itf.kind == "nodes":
            for a, node in enumerate(itf.nodes):
                if int(node) not in surface_index:
                    raise InputError(f"node-set interface node {int(node)} is not on the stored surface", body.path,
                                     "interfaces")
                x = np.asarray(body.surface_coordinates[surface_index[int(node)]], dtype=float)
                nodes.append(SidNode(f"{itf.name}.{int(node)}", x, shapes[3 * a:3 * a + 3], np.zeros((3, m))))
        else:
            nodes.append(SidNode(itf.name, np.asarray(itf.point, dtype=float), shapes[:3], shapes[3:6]))
    for ring in body.rings:
        shapes = np.asarray(ring.shapes)[:, nr:]
        theta = np.asarray(ring.theta)
        # theta about y from +z towards +x (the format document's ring convention)
        xyz = np.column_stack([ring.radius * np.sin(theta), np.full(theta.size, ring.y), ring.radius * np.cos(theta)])
        for a, node in enumerate(ring.nodes):
            nodes.append(SidNode(f"{ring.name}.{int(node)}", xyz[a], shapes[3 * a:3 * a + 3], np.zeros((3, m))))
    freqs = body.frequencies_hz
    names = tuple(f"Eigen Mode {j + 1} : {freqs[j]:.6f} Hz" + (f" {body.labels[nr + j]}" if body.labels[nr + j] else "")
                  for j in range(m))
    return sid_body(body.mass, body.centre_of_mass, body.inertia, body.invariants, body.modal_mass,
                    body.modal_stiffness, body.modal_damping, tuple(nodes), names)


# --- writing ---------------------------------------------------------------------------------------


def _number(x: float) -> str:
    return f"{x:.16E}".replace("E", "D")  # 17 significant digits: exact round trip


def _taylor(name: str, m0: np.ndarray, m1: np.ndarray | None = None, structure: int = 3, indent: str = "") -> list[str]:
    """A Taylor block: m0 (nrow, ncol), m1 (nrow, ncol, nq) or None for order 0."""
    m0 = np.atleast_2d(np.asarray(m0, dtype=float))
    nrow, ncol = m0.shape
    nq = 0 if m1 is None else m1.shape[2]
    if structure == 3 and not np.any(m0) and (m1 is None or not np.any(m1)):
        structure = 0
    lines = [f"{indent}{name}", f"{indent}    order        = {0 if m1 is None else 1}",
             f"{indent}    nrow         = {nrow}", f"{indent}    ncol         = {ncol}",
             f"{indent}    nq           = {nq}", f"{indent}    nqn          = 0",
             f"{indent}    structure    = {structure}"]
    if structure != 0:
        rows, cols = np.nonzero(np.tril(m0) if structure == 2 else m0)
        lines += [f"{indent}    m0( {i + 1}, {j + 1}) = {_number(m0[i, j])}" for i, j in zip(rows, cols)]
    if m1 is not None:
        rows, cols, ks = np.nonzero(m1)
        lines += [f"{indent}    m1( {i + 1}, {j + 1}, {k + 1}) = {_number(m1[i, j, k])}" for i, j, k in zip(rows, cols, ks)]
    lines.append(f"{indent}end {name}")
    return lines


def sid_text(sid: SidBody) -> str:
    """The SID_FEM text of ``sid``."""
    m = sid.n_modes
    out = ["part", "new modal", "refmod", f"    mass           = {_number(sid.mass)}", f"    nelastq        = {m}"]
    out += [f"    ielastq({j + 1}) = {name}" for j, name in enumerate(sid.mode_names)]
    out += ["end refmod", "new frame"]
    for node in sid.nodes:
        out += [f"new node = {node.name}", "rframe = body ref"]
        out += _taylor("origin", node.origin[:, None], node.phi[:, None, :], indent="    ")
        out += _taylor("phi", node.phi, indent="    ")
        out += _taylor("psi", node.psi, indent="    ")
        skew = np.zeros((3, 3, m))
        p = node.psi
        skew[0, 1], skew[0, 2], skew[1, 0], skew[1, 2], skew[2, 0], skew[2, 1] = -p[2], p[1], p[2], -p[0], -p[1], p[0]
        out += _taylor("AP", np.eye(3), skew, indent="    ")
        out.append("end node")
    out.append("end frame")
    out += _taylor("mdCM", sid.first_moment[:, None], sid.ct[:, None, :])
    out += _taylor("J", sid.inertia, np.transpose(sid.inertia_first_order, (1, 2, 0)), structure=2)
    out += _taylor("Ct", sid.ct.T)
    out += _taylor("Cr", sid.cr.T)
    out += _taylor("Me", sid.me, structure=2)
    out += _taylor("Gr", np.transpose(sid.gr, (1, 0, 2)).reshape(3, 3 * m))
    out += _taylor("Ge", sid.ge.reshape(m, 3 * m))
    out += _taylor("Oe", sid.oe)
    out += _taylor("ksigma", np.zeros((m, 1)))
    out += _taylor("Ke", sid.ke, structure=2)
    out += _taylor("De", sid.de, structure=2)
    out += ["end modal", "end part", ""]
    return "\n".join(out)


def export_sid(body: FlexibleBody, path: str | Path) -> SidBody:
    """Write ``path`` (SID_FEM text) atomically; returns what was written."""
    sid = sid_from_body(body)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(sid_text(sid))
    return sid


# --- reading ---------------------------------------------------------------------------------------

_ENTRY = re.compile(r"^m([01])\(\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*(\d+)\s*)?\)\s*=\s*(\S+)$")
_BLOCKS = ("mdCM", "J", "Ct", "Cr", "Me", "Gr", "Ge", "Oe", "ksigma", "Ke", "De")


class _Lines:
    def __init__(self, text: str, path: str) -> None:
        self.lines = [(n + 1, s.strip()) for n, s in enumerate(text.splitlines()) if s.strip()]
        self.i, self.path = 0, path

    def fail(self, problem: str) -> FormatError:
        line = self.lines[min(self.i, len(self.lines) - 1)][0] if self.lines else 0
        return FormatError(problem, self.path, f"line {line}")

    def peek(self) -> str:
        if self.i >= len(self.lines):
            raise self.fail("unexpected end of file")
        return self.lines[self.i][1]

    def take(self, expected: str | None = None) -> str:
        s = self.peek()
        if expected is not None and s.lower() != expected.lower():
            raise self.fail(f"expected {expected!r}, found {s!r}")
        self.i += 1
        return s

    def value(self, key: str) -> str:
        s = self.take()
        name, _, value = s.partition("=")
        if name.strip().lower() != key.lower() or not _:
            raise self.fail(f"expected '{key} = ...', found {s!r}")
        return value.strip()


def _float(text: str, lines: _Lines) -> float:
    try:
        return float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise lines.fail(f"not a number: {text!r}") from None


def _int(text: str, lines: _Lines) -> int:
    try:
        return int(text)
    except ValueError:
        raise lines.fail(f"not an integer: {text!r}") from None


def _read_taylor(lines: _Lines, name: str) -> tuple[np.ndarray, np.ndarray | None]:
    lines.take(name)
    order = _int(lines.value("order"), lines)
    nrow, ncol = _int(lines.value("nrow"), lines), _int(lines.value("ncol"), lines)
    nq, _ = _int(lines.value("nq"), lines), lines.value("nqn")
    structure = _int(lines.value("structure"), lines)
    if order not in (0, 1) or structure not in (0, 1, 2, 3, 4):
        raise lines.fail(f"{name}: order {order}, structure {structure} not supported")
    m0 = np.eye(nrow, ncol) if structure == 4 else np.zeros((nrow, ncol))
    m1 = np.zeros((nrow, ncol, nq)) if order == 1 else None
    while not lines.peek().lower().startswith("end "):
        match = _ENTRY.match(lines.peek())
        if match is None:
            raise lines.fail(f"{name}: not an entry: {lines.peek()!r}")
        lines.take()
        which, i, j, k, number = match.groups()
        i, j = int(i) - 1, int(j) - 1
        if which == "0":
            if k is not None or not (0 <= i < nrow and 0 <= j < ncol):
                raise lines.fail(f"{name}: m0 index out of range")
            m0[i, j] = _float(number, lines)
            if structure == 2:
                m0[j, i] = m0[i, j]
        else:
            if m1 is None or k is None or not (0 <= i < nrow and 0 <= j < ncol and 0 <= int(k) - 1 < nq):
                raise lines.fail(f"{name}: m1 index out of range or order 0")
            m1[i, j, int(k) - 1] = _float(number, lines)
    lines.take(f"end {name}")
    return m0, m1


def read_sid(path: str | Path) -> SidBody:
    """Parse a SID_FEM file written by :func:`export_sid` (or any with the same blocks)."""
    path = str(path)
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(f"unreadable ({err.__class__.__name__})", path) from None
    lines = _Lines(text, path)
    lines.take("part")
    lines.take("new modal")
    lines.take("refmod")
    mass = _float(lines.value("mass"), lines)
    m = _int(lines.value("nelastq"), lines)
    names = []
    for j in range(m):
        key = f"ielastq({j + 1})"
        s = lines.take()
        left, _, right = s.partition("=")
        if left.replace(" ", "").lower() != key.lower():
            raise lines.fail(f"expected {key}")
        names.append(right.strip())
    lines.take("end refmod")
    lines.take("new frame")
    nodes = []
    while lines.peek().lower().startswith("new node"):
        name = lines.take().partition("=")[2].strip()
        lines.value("rframe")
        origin, _ = _read_taylor(lines, "origin")
        phi, _ = _read_taylor(lines, "phi")
        psi, _ = _read_taylor(lines, "psi")
        _read_taylor(lines, "AP")
        lines.take("end node")
        nodes.append(SidNode(name, origin[:, 0], phi, psi))
    lines.take("end frame")
    blocks = {name: _read_taylor(lines, name) for name in _BLOCKS}
    lines.take("end modal")
    lines.take("end part")

    def shape(name: str, want: tuple[int, int]) -> np.ndarray:
        m0 = blocks[name][0]
        if m0.shape != want:
            raise FormatError(f"{name} is {m0.shape[0]} x {m0.shape[1]}, expected {want[0]} x {want[1]}", path, name)
        return m0

    md0, md1 = blocks["mdCM"]
    J0, J1 = blocks["J"]
    return SidBody(
        mass=mass, mode_names=tuple(names), nodes=tuple(nodes), first_moment=shape("mdCM", (3, 1))[:, 0],
        ct=shape("Ct", (m, 3)).T, inertia=shape("J", (3, 3)),
        inertia_first_order=np.zeros((m, 3, 3)) if J1 is None else np.transpose(J1, (2, 0, 1)),
        cr=shape("Cr", (m, 3)).T, me=shape("Me", (m, m)),
        gr=shape("Gr", (3, 3 * m)).reshape(3, m, 3).transpose(1, 0, 2),
        ge=shape("Ge", (m, 3 * m)).reshape(m, m, 3), oe=shape("Oe", (m, 6)),
        ke=shape("Ke", (m, m)), de=shape("De", (m, m)),
    )
