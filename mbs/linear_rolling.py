r"""The wheelset linearised about steady rolling: a run in microseconds per step (``[run] model = "linear"``).

The full model (:mod:`mbs.floating_frame`) keeps every term of the floating frame, quadratic in
q included, and costs a Newton solve over all coordinates per iteration. Railway impact and
roughness studies run far from its large-motion reach: the wheelset spins at a constant Ω to
within parts per thousand, rolls and yaws by microradians, and deforms by tenths of a millimetre.
Linearised about that steady rolling (seed 002 eq. 3 for the elastic part), the equations have
constant coefficients and the only non-linear, turning terms are the point forces, which
:mod:`mbs.rolling_kernels` solves for alone.

Coordinates x = (r, φ, q, z): the position r (3, m, inertial) of the reference point on the axle
level with the centre of mass (so that neither the mass nor gravity couple r and the rotation),
small rotations φ (3, rad) of the turning frame, the spin angle ψ = ψ₀ + Ω t + φ_y about y, the
elastic coordinates q (body frame) and the track coordinates z. Roll and yaw are taken in the
turning frame, as q is (the inertial small rotation is A(ψ) φ): the Coriolis couplings of the
elastic velocities with the body's angular velocity are then constant, and only the point forces
turn. Terms kept, all taken from the same body file and kernel as the full model:

- elastic: Me q̈ + (D + 2Ω Gy) q̇ + (K + Ω²(Kσ − softening)) q = Ω² L + Σ Φᵀ Aᵀ f, the matrices of
  :func:`mbs.kernels.floating_frame_terms` at q = 0, ω = Ω e_y, with its Coriolis couplings of
  the elastic velocities and the body's angular velocity ω_b = (φ̇x + Ω φz, Ω + φ̇y, φ̇z − Ω φx);
- rigid translation: m r̈ = forces + the unbalance force Ω² A c_radial of a centre of mass off
  the axle (turning with ψ);
- rigid rotation: the inertial J φ̈ + Ip Ω (φ̇ × e_y) = moments in the turning frame,
  J = diag(Id, Ip, Id) about the reference point with Id the mean of the two transverse inertias
  (an axisymmetric wheelset; refused when they differ by over 1 %): with η = φx + i φz,
  Id η̈ + i Ω (Ip − 2 Id) η̇ + Ω² (Ip − Id) η = the body-frame moment;
- track masses, pads and ballast as in the full model; contacts (Hertz, defects, irregularity,
  creep with the convective velocity Ω e_y × A Φ q of the turning deformation) and the journal
  springs' longitudinal and vertical directions through their rows; the springs' axial direction,
  which does not turn, in K, C and f.

Dropped: terms of second order in (q, φ, φ̇) (the q-dependence of the inertia and of the
couplings), the products of inertia, and the curvatures of the irregularity and the defects in
the Newton matrix (not in the residual). Not modelled: curves and conical treads (refused; the
full model runs them) and the flange contact (the wheels of a straight, cylindrical run stay
micrometres from their rails' centre, far inside the flangeway clearance). ``tests/mbs/test_wheelset_run.py`` compares the two
models on the same flat impact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from wheelflex.errors import InputError, SolverError

from .contact import CoRunningTrack, WheelRailContact
from .floating_frame import State
from .integrator import GeneralizedAlpha
from .model import BodyTorque, Gravity, PointSpringDamper
from .rolling_kernels import ROWS_PER_CONTACT, ROWS_PER_JOURNAL, _wrap, advance, piece_rows, point_laws, ring_weights
from .scenario import Scenario

#: samples of a wheel's radius deviation over one revolution (cubic Hermite in between)
DEFECT_SAMPLES = 2 ** 15
#: irregularity table spacing, as a fraction of its shortest wavelength
IRREGULARITY_SPACING = 1.0 / 16
#: largest relative difference of the two transverse inertias for the axisymmetric rigid rotation
AXISYMMETRY_TOLERANCE = 0.01


@dataclass(frozen=True, eq=False)
class LinearRolling:
    """The linear model's matrices (n = 6 + m + n_z): mass, damping, stiffness (n, n) and the
    constant force (n,) N; the spin Ω (rad/s) and start angle ψ₀ (rad); and the kernel's data."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    force: np.ndarray
    omega: float
    psi0: float
    m: int
    data: dict


def _spin_angle(state: State) -> float:
    w, x, y, z = state.p
    if abs(x) > 1e-9 or abs(z) > 1e-9:
        raise SolverError("the linear model starts from an orientation turned about the axle only")
    return 2.0 * math.atan2(y, w)


def linearise(wm, state: State, scenario: Scenario) -> LinearRolling:
    """The model of ``wm`` (a :class:`mbs.simulate.WheelsetModel`) linearised about the steady
    rolling ``state`` (from :func:`mbs.simulate.steady_rolling`)."""
    if not wm.alignment.straight:
        raise InputError("the linear model rolls on straight track only; curving runs with model = \"full\"",
                         scenario.source, "curve")
    if any(c.conicity for c in wm.contacts):
        raise InputError("the linear model has cylindrical treads only; a conical tread runs with model = \"full\"",
                         scenario.source, "contact.conicity")
    frame = wm.model.frame
    body = frame.body
    m = frame.m
    nz = wm.model.other_masses.size
    n = 6 + m + nz
    omega = float(state.omega[1])
    psi0 = _spin_angle(state)
    J0 = body.inertia_origin
    transverse = 0.5 * (J0[0, 0] + J0[2, 2])
    if abs(J0[0, 0] - J0[2, 2]) > AXISYMMETRY_TOLERANCE * transverse:
        raise InputError(f"the linear model needs an axisymmetric wheelset: its transverse inertias are "
                         f"{J0[0, 0]:.4g} and {J0[2, 2]:.4g} kg m²", body.path, "inertia")
    scale = body.mass * max(r.radius for r in body.rings)
    if m and max(np.abs(body.ct).max(), np.abs(body.cr).max()) > 1e-6 * scale:
        raise InputError("the linear model needs elastic vectors mass-orthogonal to the rigid-body modes "
                         "(Ct, Cr = 0)", body.path, "invariants")
    spin = State(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(m), np.zeros(3),
                 np.array([0.0, omega, 0.0]), np.zeros(m))
    terms = frame.terms(spin)
    e = slice(6, 6 + m)
    M = np.zeros((n, n))
    C = np.zeros((n, n))
    K = np.zeros((n, n))
    f = np.zeros(n)
    c_axial = np.array([0.0, body.first_moment[1], 0.0])
    c_radial = body.first_moment - c_axial
    # r is the position of the reference point on the axle level with the centre of mass, so that
    # neither the mass nor gravity couple r and φ
    reference = c_axial / body.mass
    M[:3, :3] = body.mass * np.eye(3)
    Ip = J0[1, 1]
    Id = transverse - body.mass * reference[1] ** 2
    M[3:6, 3:6] = np.diag([Id, Ip, Id])
    # the rigid rotation in the turning frame, η = φx + i φz: Id η̈ + i Ω (Ip − 2 Id) η̇ + Ω² (Ip − Id) η
    # = the body-frame moment (the inertial Id ξ̈ + i Ip Ω ξ̇ with ξ = e^{-iΩt} η)
    C[3, 5], C[5, 3] = -(Ip - 2.0 * Id) * omega, (Ip - 2.0 * Id) * omega
    K[3, 3] = K[5, 5] = (Ip - Id) * omega ** 2
    M[e, e] = body.modal_mass
    C[e, e] = terms.d_velocity[6:, 6:]
    # the Coriolis couplings of the elastic velocities with the body's angular velocity ω_b, which
    # in the turning frame is constant: (φ̇x + Ω φz, Ω + φ̇y, φ̇z − Ω φx)
    C[e, 3:6] = terms.d_velocity[6:, 3:6]
    C[3:6, e] = terms.d_velocity[3:6, 6:]
    K[e, 3] = -omega * terms.d_velocity[6:, 5]
    K[e, 5] = omega * terms.d_velocity[6:, 3]
    K[e, e] = terms.d_elastic[6:]
    f[e] = -terms.forces[6:]  # the centrifugal load Ω² L
    M[6 + m:, 6 + m:] = np.diag(wm.model.other_masses)
    springs: list[PointSpringDamper] = []
    contacts: list[WheelRailContact] = []
    for element in wm.model.elements:
        if isinstance(element, Gravity):
            f[:3] += body.mass * np.asarray(element.g, float)  # no moment about the reference point
        elif isinstance(element, BodyTorque):  # body-fixed: constant in the body frame of q
            moment = float(element.torque(0.0)) * np.asarray(element.axis, float)
            f[3:6] += moment
            if element.rotation is not None:
                f[e] += element.rotation.T @ moment
        elif isinstance(element, CoRunningTrack):
            p = element.p
            idx = [6 + m + element.rail, 6 + m + element.sleeper]
            K[np.ix_(idx, idx)] += [[p.pad_stiffness, -p.pad_stiffness], [-p.pad_stiffness, p.pad_stiffness + p.ballast_stiffness]]
            C[np.ix_(idx, idx)] += [[p.pad_damping, -p.pad_damping], [-p.pad_damping, p.pad_damping + p.ballast_damping]]
        elif isinstance(element, PointSpringDamper):
            springs.append(element)
        elif isinstance(element, WheelRailContact):
            contacts.append(element)
        else:
            raise InputError(f"the linear model has no {type(element).__name__}", scenario.source, "run.model")
    if len({s.anchor_velocity for s in springs}) > 1:
        raise InputError("the linear model needs one bogie frame speed for every journal", scenario.source, "suspension")
    if springs and springs[0].anchor_velocity[1] != 0.0:
        raise InputError("the linear model's bogie frame moves along the track (x) only", scenario.source, "suspension")
    # each journal spring's axial (y) direction does not turn with ψ: it reads r_y + (φ × x̂)_y + Φ_y q
    # (x̂ the journal point from the reference point), so its stiffness and damping go into K and C
    # and its constant force into f; the x and z directions are rows of the point-force solve
    axial_rows = np.zeros((len(springs), n))
    axial = np.zeros((len(springs), 3))  # k_y, c_y and the constant force b_y: g_y = b_y − k_y u_y − c_y w_y
    for i, spring in enumerate(springs):
        point = np.asarray(spring.x, float) - reference
        row = axial_rows[i]
        row[1], row[3], row[5] = 1.0, -point[2], point[0]
        row[e] = np.asarray(spring.shape, float)[1]
        stiffness, damping = spring.stiffness[1], spring.damping[1]
        anchor = np.asarray(spring.x if spring.anchor is None else spring.anchor, float)
        constant = -stiffness * (point[1] - anchor[1]) + spring.preload[1]
        axial[i] = stiffness, damping, constant
        K += stiffness * np.outer(row, row)
        C += damping * np.outer(row, row)
        f += constant * row
    am, af, beta, gamma = GeneralizedAlpha(rho_inf=scenario.rho_inf).coefficients
    h = scenario.step
    S = M + h * gamma * C + h * h * beta * (1 - af) / (1 - am) * K
    S_inv = np.linalg.inv(S)
    unbalance = np.zeros((2, n))
    unbalance[0, :3] = omega ** 2 * np.array([c_radial[0], 0.0, c_radial[2]])  # × cos ψ
    unbalance[1, :3] = omega ** 2 * np.array([c_radial[2], 0.0, -c_radial[0]])  # × sin ψ
    # rings padded to the largest node count (a CAD wheelset's two treads rarely mesh alike)
    ring_nodes = max(len(c.ring.theta) for c in contacts)
    ring_shapes = np.zeros((len(contacts), ring_nodes, 3, m))  # (w, r, 3, m)
    ring_theta = np.zeros((len(contacts), ring_nodes))
    for i, c in enumerate(contacts):
        count = len(c.ring.theta)
        ring_shapes[i, :count] = c.ring.shapes
        ring_theta[i, :count] = c.ring.theta
        ring_theta[i, count:] = c.ring.theta[-1]
    # the journal pieces: the body components x and z of each journal's shape
    journal_shapes = (np.ascontiguousarray(np.stack([np.asarray(s.shape, float)[[0, 2]] for s in springs]))
                      if springs else np.zeros((0, 2, m)))
    defect_v = np.zeros((len(contacts), DEFECT_SAMPLES))
    defect_d = np.zeros_like(defect_v)
    angles = -np.pi + 2 * np.pi * np.arange(DEFECT_SAMPLES) / DEFECT_SAMPLES
    irr_tables = []
    for i, c in enumerate(contacts):
        if c.defect is not None:
            values = np.array([c.defect.radius_deviation(float(a)) for a in angles])
            defect_v[i], defect_d[i] = values[:, 0], values[:, 1]
        irr_tables.append(_irregularity_table(c, state, scenario))
    n_irr = max(t[0].size for t in irr_tables)
    irr_v = np.zeros((len(contacts), n_irr))
    irr_d = np.zeros_like(irr_v)
    irr_grid = np.zeros((len(contacts), 2))
    for i, (values, slopes, start, spacing) in enumerate(irr_tables):
        irr_v[i, :values.size], irr_d[i, :values.size] = values, slopes
        irr_grid[i] = start, spacing
    creep_on = any(c.creep is not None for c in contacts)
    creep = np.zeros((len(contacts), 7))
    for i, c in enumerate(contacts):
        if c.creep is not None:
            law = c.creep
            shear = law.young / (2.0 * (1.0 + law.poisson))
            unit = law.ellipse(1.0)
            creep[i] = (shear * unit.a * unit.b, *law.coefficients, law.friction, shear)
    # the pieces the rows are made of: unit vectors of r, φ and the track, then the body-frame
    # components of every ring node and journal shape (see rolling_kernels.piece_rows)
    elastic_pieces = np.concatenate([ring_shapes.reshape(-1, m), journal_shapes.reshape(-1, m)])
    rigid = 6 + nz
    vectors = np.zeros((n, rigid + elastic_pieces.shape[0]))
    vectors[np.arange(6), np.arange(6)] = 1.0
    vectors[6 + m + np.arange(nz), 6 + np.arange(nz)] = 1.0
    vectors[e, rigid:] = elastic_pieces.T
    transform, solved_damping, solved_stiffness = _step_coordinates(S_inv, C, K, e)
    inverse = np.linalg.inv(transform)

    def to_step(vectors_):  # vectors (n, …) of the model's coordinates into the step's
        out = np.array(vectors_, dtype=float, copy=True)
        out[e] = inverse @ out[e]
        return out

    solved_pieces = S_inv @ vectors
    data = dict(
        m=m,
        transform=transform, transform_inverse=inverse,
        solved_force=to_step(S_inv @ f),
        # T⁻¹S⁻¹C T (the gyroscopic and damping part of the free response) in single precision,
        # stored and summed (V₀ rounded to it): the step's one dense product reads half the bytes
        # and runs eight-wide. Storing it so is a fixed relative change of about 6e-8 in the
        # model's damping, four orders below generalized-α's own period error at the highest modes,
        # (ωh)²/12 ≈ 3e-3 at 3 kHz and h = 10 µs (the flat impact's peak force moved by 1.6e-7);
        # summing in single adds a rounding of about 1e-7 of that part, itself a fraction Ω/ω of
        # the elastic accelerations, in each step (the peak moved by 8e-10 more, bench_mbs.py's
        # scenario, 10.6-11.2 against 11.2-11.6 µs a step alternated in one process)
        solved_damping=np.ascontiguousarray(solved_damping, dtype=np.float32),
        solved_stiffness=_stiffness_parts(solved_stiffness),
        unbalance=unbalance, unbalance_solved=np.ascontiguousarray(to_step(S_inv @ unbalance.T).T),
        piece_vectors=vectors, piece_shapes=np.ascontiguousarray(elastic_pieces @ transform),
        piece_solved=np.ascontiguousarray(to_step(solved_pieces).T),
        ring_theta=ring_theta,
        ring_geometry=np.array([[c.ring.y - reference[1], c.ring.radius, len(c.ring.theta)] for c in contacts], float),
        rail_index=np.array([-1 if c.rail_index is None else c.rail_index for c in contacts], dtype=np.int64),
        journal_points=np.array([np.asarray(s.x, float) - reference for s in springs]).reshape(-1, 3),
        reference=reference,
        contact=np.array([[c.c_h, float(c.defect is not None), float(c.irregularity is not None), np.cbrt(c.c_h)]
                          for c in contacts]),
        defect_v=defect_v, defect_d=defect_d, irr_v=irr_v, irr_d=irr_d, irr_grid=irr_grid,
        creep=creep, creep_on=creep_on, speed=max(scenario.speed, 1e-300),
        journal=np.array([[s.stiffness, s.damping, s.x if s.anchor is None else s.anchor, s.preload] for s in springs],
                         float).reshape(-1, 4, 3),
        journal_axial_rows=axial_rows, journal_axial=axial,
        anchor_velocity=np.asarray(springs[0].anchor_velocity if springs else (0.0, 0.0, 0.0), float),
    )
    data.update(_segment_tables(vectors, solved_pieces, omega, nz, data))
    return LinearRolling(M, C, K, f, omega, psi0, m, data)


def _step_coordinates(S_inv: np.ndarray, C: np.ndarray, K: np.ndarray, e: slice):
    """(T (m, m), T⁻¹S⁻¹C T (n, n), T⁻¹S⁻¹K T (n, n)): the elastic coordinates q = T p in which the
    step's stiffness part S⁻¹K is block diagonal on the elastic block (real blocks of one or two,
    from its eigenvectors), so the free response's stiffness product costs O(n) instead of n².

    Generalized-α commutes with a constant change of coordinates (its updates are the same scalar
    combinations in any), so the steps in p are the steps in q, turned; the damping part S⁻¹C
    stays dense (a second matrix cannot be made block diagonal by the same T). Where the
    eigenvectors are ill-conditioned (cond > 1e6: a near-defective S⁻¹K), T = I and the
    stiffness part is stored as it is."""
    W = S_inv @ K
    elastic = W[e, e]
    transform = np.eye(elastic.shape[0])
    blocks = elastic
    if elastic.size:
        values, vectors = np.linalg.eig(elastic)
        real_values, real_vectors = scipy.linalg.cdf2rdf(values, vectors)
        if np.linalg.cond(real_vectors) <= 1e6:
            transform, blocks = real_vectors, real_values
    inverse = np.linalg.inv(transform)

    def similar(A):
        out = A.copy()
        out[:, e] = out[:, e] @ transform
        out[e, :] = inverse @ out[e, :]
        return out

    stiffness = similar(W)
    # the elastic block's computed similarity differs from the blocks by the eigen solve's
    # rounding (about 1e-15 of its largest entry here); the blocks are what the step uses
    stiffness[e, e] = blocks
    return transform, similar(S_inv @ C), stiffness


#: a row or column of the step's stiffness part with more non-zeros than this is stored dense
DENSE_LINE = 16


def _stiffness_parts(W: np.ndarray) -> tuple:
    """T⁻¹S⁻¹K T (n, n) as :func:`mbs.rolling_kernels._free_response` takes it: (band (3, n) of its
    sub-, main and super-diagonal, the dense rows' indices and values (r, n), the dense columns'
    indices and values (c, n), and the rest as CSR). The elastic blocks of one or two lie in the
    band; the rigid rotation's and the axial journal springs' couplings with the elastic
    coordinates make a few dense rows (r_y, φ) and columns, 129 entries each here: as CSR, 1080
    entries, they took 1.3 µs of the free response's 2.3 timed alone (the dense part 0.9)."""
    W = np.array(W, dtype=float, copy=True)
    n = W.shape[0]
    dense_rows = np.flatnonzero(np.count_nonzero(W, axis=1) > DENSE_LINE)
    row_values = W[dense_rows].copy()
    W[dense_rows] = 0.0
    dense_columns = np.flatnonzero(np.count_nonzero(W, axis=0) > DENSE_LINE)
    column_values = np.ascontiguousarray(W[:, dense_columns].T)
    W[:, dense_columns] = 0.0
    band = np.zeros((3, n))
    band[0, 1:], band[1], band[2, :-1] = np.diag(W, -1), np.diag(W), np.diag(W, 1)
    rows = np.arange(n)
    W[rows, rows] = 0.0
    W[rows[1:], rows[:-1]] = 0.0
    W[rows[:-1], rows[1:]] = 0.0
    rest = scipy.sparse.csr_matrix(W)
    return (band, dense_rows.astype(np.int64), row_values, dense_columns.astype(np.int64), column_values,
            rest.indptr.astype(np.int64), rest.indices.astype(np.int64), rest.data.astype(float))


def _segment_tables(vectors: np.ndarray, solved_pieces: np.ndarray, omega: float, nz: int,
                    d: dict) -> dict[str, np.ndarray]:
    """The active pieces and the parts of H = G_a Cᵀ in every stretch of contact angle where no
    contact passes a ring node, in ascending angle: ``segment_ids`` (s, a), ``segment_rows``
    (s, 6, a k), ``segment_start`` and ``segment_width`` (s,) rad.

    The contacts sit at one angle θ (under the axle), so the union of the rings' node angles cuts
    the turn into s ≤ Σ ring nodes stretches, each with its own active pieces and Gram block
    G_a = E_aᵀ S⁻¹ E_a. Within a stretch the rows C are linear in cos ψ, sin ψ and the ring
    weights, which are linear in the position τ = (θ − start)/width: C = Σ_f m_f C_f with
    m = (1, c, s, τ, c τ, s τ), so H = Σ_f m_f (G_a C_fᵀ), a contiguous sum over the stretch's
    table each step. That replaced gathering a² entries of G_a scattered through the Gram
    table of every piece (1 454² entries, 17 MB here; nearly every entry a cache miss) and the
    sums over the rows of G_a that each row of C picks. The parts come from the rows at
    ψ = 0, π/2, π with the ring weights pinned at both ends of the stretch."""
    ring_theta, ring_geometry = d["ring_theta"], d["ring_geometry"]
    counts = ring_geometry[:, 2].astype(int)
    nodes = np.unique(np.concatenate([ring_theta[i, :counts[i]] for i in range(ring_theta.shape[0])]))
    ends = np.append(nodes[1:], nodes[0] + 2 * np.pi)
    widths = ends - nodes

    def rows_at(psi: float, pinned: np.ndarray | None = None) -> tuple:
        return piece_rows(psi, omega, nz, ring_theta, ring_geometry, d["rail_index"], d["journal_points"], pinned)

    all_ids, tables = [], []
    for start, width in zip(nodes, widths):
        middle = start + 0.5 * width
        ids = rows_at(np.pi - middle)[0]
        # each wheel's two ring nodes in this stretch and its weight of the second as a line in τ
        pinned_ends = np.zeros((2, ring_theta.shape[0], 4))
        for ci in range(ring_theta.shape[0]):
            a, b, _, wb = ring_weights(ring_theta[ci, :counts[ci]], _wrap(middle))
            span = (ring_theta[ci, b] - ring_theta[ci, a]) % (2 * np.pi)
            for end, tau in enumerate((0.0, 1.0)):
                weight = wb + (tau - 0.5) * width / span
                pinned_ends[end, ci] = a, b, 1.0 - weight, weight
        parts = []
        for pinned in pinned_ends:
            at = {psi: rows_at(psi, pinned)[1] for psi in (0.0, 0.5 * np.pi, np.pi)}
            constant = 0.5 * (at[0.0] + at[np.pi])
            parts.append((constant, 0.5 * (at[0.0] - at[np.pi]), at[0.5 * np.pi] - constant))
        (c0, c1, c2), (e0, e1, e2) = parts
        C_parts = np.stack([c0, c1, c2, e0 - c0, e1 - c1, e2 - c2])  # (6, k, a) for m above
        E = vectors[:, ids]
        gram = E.T @ solved_pieces[:, ids]  # G_a (a, a)
        tables.append(np.einsum("pq,fkq->fpk", gram, C_parts).reshape(6, -1))
        all_ids.append(ids)
    return dict(segment_ids=np.stack(all_ids), segment_rows=np.ascontiguousarray(np.stack(tables)),
                segment_start=nodes, segment_width=widths)


def _padded_rows(A: np.ndarray, line: int = 64) -> np.ndarray:
    """A (n, c) copied into zero-padded rows of whole ``line``-byte cache lines, starting on one:
    the free response's rows then load without splitting a line (0.94 against 1.14 µs for the
    (136, 136) single-precision product). Made where the kernel runs, as a copy or a pickle of
    the model keeps neither."""
    per_line = line // A.itemsize
    cols = -(-A.shape[1] // per_line) * per_line
    buffer = np.zeros(A.shape[0] * cols * A.itemsize + line, np.uint8)
    start = -buffer.ctypes.data % line
    out = buffer[start:start + A.shape[0] * cols * A.itemsize].view(A.dtype).reshape(A.shape[0], cols)
    out[:, :A.shape[1]] = A
    return out


def _irregularity_table(contact: WheelRailContact, state: State, scenario: Scenario):
    """(values, slopes, start, spacing) of the contact's rail irregularity over the run's reach."""
    irr = contact.irregularity
    if irr is None:
        return np.zeros(2), np.zeros(2), 0.0, 1.0
    spacing = irr.shortest * IRREGULARITY_SPACING
    start = float(state.r[0]) - 2.0
    end = float(state.r[0]) + scenario.speed * scenario.duration + 2.0
    x = start + spacing * np.arange(int(math.ceil((end - start) / spacing)) + 1)
    values = np.empty_like(x)
    slopes = np.empty_like(x)
    k = 2 * np.pi * irr.frequencies
    for lo in range(0, x.size, 4096):
        arg = np.outer(x[lo:lo + 4096], k) + irr.phases
        values[lo:lo + 4096] = np.cos(arg) @ irr.amplitudes
        slopes[lo:lo + 4096] = -np.sin(arg) @ (irr.amplitudes * k)
    return values, slopes, start, spacing


def coordinates(lin: LinearRolling, state: State) -> tuple[np.ndarray, np.ndarray]:
    """(x, ẋ) of the linear model for a full-model state turned about the axle only: the
    reference point's position and velocity, the turning frame's φ = 0 and φ̇ = ω_b − Ω e_y."""
    omega = np.array([0.0, lin.omega, 0.0])
    reference = lin.data["reference"]
    turn = _turn(lin.psi0)
    return (np.concatenate([state.r + reference, np.zeros(3), state.q, state.z]),
            np.concatenate([state.v + turn @ np.cross(state.omega, reference), state.omega - omega, state.qd, state.zd]))


def _turn(psi):
    """A (3, 3), or (k, 3, 3) for k angles: the turn by ψ (rad) about y, body to inertial."""
    c, s = np.cos(psi), np.sin(psi)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.moveaxis(np.array([[c, zero, s], [zero, one, zero], [-s, zero, c]]), (0, 1), (-2, -1))


def inertial(lin: LinearRolling, t: np.ndarray, x: np.ndarray, v: np.ndarray):
    """(r (k, 3), v (k, 3), φ (k, 3), φ̇ (k, 3)): the frame origin's position and velocity and the
    inertial small rotation and its rate of samples (t (k,), x, ẋ (k, n))."""
    reference = lin.data["reference"]
    psi = lin.psi0 + lin.omega * t + x[:, 4]
    turn = _turn(psi)
    phi = np.einsum("kij,kj->ki", turn, x[:, 3:6])
    # d/dt A = Ω A e_y× (the turn's rate, to first order)
    phi_dot = np.einsum("kij,kj->ki", turn, v[:, 3:6] + lin.omega * np.cross([0.0, 1.0, 0.0], x[:, 3:6]))
    return (x[:, :3] - reference - np.cross(phi, reference), v[:, :3] - np.cross(phi_dot, reference), phi, phi_dot)


def rows(lin: LinearRolling, psi: float):
    """(L (k, n), L̃ (k, n), w₀ (k,), levers (journals, 3)): the rows at spin angle ψ, dense: what
    the laws read (and the directions the forces act along) and the convective part."""
    d = lin.data
    nz = lin.mass.shape[0] - 6 - lin.m
    ids, C, Ct, w0, _, levers = piece_rows(psi, lin.omega, nz, d["ring_theta"], d["ring_geometry"], d["rail_index"],
                                           d["journal_points"])
    E = d["piece_vectors"][:, ids]
    return C @ E.T, Ct @ E.T, w0, levers


def point_forces(lin: LinearRolling, t: float, x: np.ndarray, v: np.ndarray):
    """(L (k, n), g (k,), readings (wheels, 10)): the directions and values of the point forces at
    (t, x, ẋ), their generalised force Σ lₖ gₖ = Lᵀ g."""
    d = lin.data
    psi_nominal = lin.psi0 + lin.omega * t
    L, Lt, w0, levers = rows(lin, psi_nominal + x[4])
    k = L.shape[0]
    g, readings = np.zeros(k), np.zeros((d["ring_theta"].shape[0], 10))
    point_laws(L @ x, L @ v + Lt @ x + w0, t, psi_nominal, d["contact"], d["defect_v"], d["defect_d"], d["irr_v"],
               d["irr_d"], d["irr_grid"], d["creep"], d["creep_on"], d["speed"], d["journal"], levers,
               d["anchor_velocity"], g, np.zeros((k, k)), np.zeros((k, k)), readings)
    return L, g, readings


def journal_forces(lin: LinearRolling, g: np.ndarray, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(journals, 3) N: the suspension forces on the wheelset, x and z among the point forces
    g (k,), the axial y from the coordinates (x, ẋ)."""
    start = ROWS_PER_CONTACT * lin.data["ring_theta"].shape[0] + 1
    journals = lin.data["journal_points"].shape[0]
    out = np.zeros((journals, 3))
    out[:, [0, 2]] = g[start:start + ROWS_PER_JOURNAL * journals].reshape(journals, ROWS_PER_JOURNAL)
    out[:, 1] = _axial_forces(lin, x[None], v[None])[0]
    return out


def _axial_forces(lin: LinearRolling, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(k, journals) N: the journal springs' axial forces at samples x, ẋ (k, n)."""
    rows, (stiffness, damping, constant) = lin.data["journal_axial_rows"], lin.data["journal_axial"].T
    return constant - stiffness * (x @ rows.T) - damping * (v @ rows.T)


def first_sample(lin: LinearRolling, x: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """The results-file datasets of the start (t = 0, x, ẋ), one row each."""
    _, g, readings = point_forces(lin, 0.0, x, v)
    return samples(lin, np.zeros(1), x[None], v[None], readings[None], journal_forces(lin, g, x, v)[None])


def acceleration(lin: LinearRolling, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """ẍ from the equations of motion at (t, x, ẋ)."""
    L, g, _ = point_forces(lin, t, x, v)
    psi = lin.psi0 + lin.omega * t + x[4]
    d = lin.data
    unbalance = math.cos(psi) * d["unbalance"][0] + math.sin(psi) * d["unbalance"][1]
    rhs = lin.force + unbalance - lin.damping @ v - lin.stiffness @ x + L.T @ g
    return np.linalg.solve(lin.mass, rhs)


def orientation(lin: LinearRolling, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(k, 4) unit quaternions: the small rotation φ (k, 3) after the spin ψ₀ + Ω t + φ_y about y."""
    psi = lin.psi0 + lin.omega * t + phi[:, 1]
    spin = np.stack([np.cos(psi / 2), np.zeros_like(psi), np.sin(psi / 2), np.zeros_like(psi)], axis=1)
    tilt = np.stack([np.ones_like(psi), 0.5 * phi[:, 0], np.zeros_like(psi), 0.5 * phi[:, 2]], axis=1)
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    w1, x1, y1, z1 = tilt.T
    w2, x2, y2, z2 = spin.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)


def run(lin: LinearRolling, x: np.ndarray, v: np.ndarray, scenario: Scenario, chunk_records: int = 2048,
        on_chunk=None) -> dict:
    """Integrate the scenario's duration from (x, ẋ) at t = 0 with generalized-α at its step.

    ``on_chunk(samples, steps_done)`` receives each block of samples (a dict of arrays named as
    in the results file) as it is computed. Returns the peak normal forces and Newton iterations."""
    d = lin.data
    h = scenario.step
    n_steps = scenario.n_steps
    every = scenario.output_every
    coefficients = np.array(GeneralizedAlpha(rho_inf=scenario.rho_inf).coefficients)
    x, v = x.astype(float).copy(), v.astype(float).copy()
    vdot = acceleration(lin, 0.0, x, v)
    accel = vdot.copy()
    g = point_forces(lin, 0.0, x, v)[1].copy()
    # the kernel steps the coordinates p of _step_coordinates (q = T p); the samples are turned back
    e = slice(6, 6 + lin.m)
    for vector in (x, v, vdot, accel):
        vector[e] = d["transform_inverse"] @ vector[e]
    nc = d["ring_theta"].shape[0]
    nj = d["journal_points"].shape[0]
    damping = _padded_rows(d["solved_damping"])
    peak = np.zeros(nc)
    done = 0
    iterations = 0
    m = lin.m
    while done < n_steps:
        steps = min(chunk_records * every, n_steps - done)
        size = steps // every + 1
        out_t, out_x, out_v = np.zeros(size), np.zeros((size, x.size)), np.zeros((size, x.size))
        out_c, out_j = np.zeros((size, nc, 10)), np.zeros((size, nj, 3))
        records, its, status = advance(
            steps, every, done, h, coefficients, x, v, vdot, accel, g, lin.omega,
            lin.psi0, m, d["solved_force"], damping, d["solved_stiffness"], d["unbalance_solved"],
            d["piece_shapes"], d["piece_solved"], d["segment_ids"], d["segment_rows"], d["segment_start"], d["segment_width"],
            d["ring_theta"], d["ring_geometry"], d["rail_index"],
            d["journal_points"], d["contact"], d["defect_v"], d["defect_d"],
            d["irr_v"], d["irr_d"], d["irr_grid"], d["creep"], d["creep_on"], d["speed"], d["journal"],
            d["anchor_velocity"], 1e-8, 25, out_t, out_x, out_v, out_c, out_j, peak)
        iterations += its
        if status < 0:
            raise SolverError(f"t = {(done - status) * h:.6g} s: the contacts' ring nodes are in no stretch of the "
                              "linear model's tables (linear model)")
        if status:
            raise SolverError(f"t = {(done + status) * h:.6g} s: Newton did not converge in 25 iterations at step {h:.3g} s "
                              "(linear model)")
        done += steps
        for out in (out_x, out_v):
            out[:records, e] = out[:records, e] @ d["transform"].T
        out_j[:records, :, 1] = _axial_forces(lin, out_x[:records], out_v[:records])
        if on_chunk is not None and records:
            on_chunk(samples(lin, out_t[:records], out_x[:records], out_v[:records], out_c[:records], out_j[:records]), done)
        elif on_chunk is not None:
            on_chunk(None, done)
    return {"peak_force_n": peak.tolist(), "newton_iterations": iterations, "steps": n_steps}


def samples(lin: LinearRolling, t, x, v, contact, journal) -> dict[str, np.ndarray]:
    """The results-file datasets of recorded (t, x, ẋ) and readings."""
    m = lin.m
    r, velocity, phi, _ = inertial(lin, t, x, v)
    # ω_b in the turning frame: (φ̇x + Ω φz, Ω + φ̇y, φ̇z − Ω φx)
    omega_body = v[:, 3:6] + lin.omega * np.cross([0.0, 1.0, 0.0], x[:, 3:6]) + [0.0, lin.omega, 0.0]
    out = {"time": t, "r": r, "orientation": orientation(lin, t, phi), "q": x[:, 6:6 + m],
           "v": velocity, "omega": omega_body, "qd": v[:, 6:6 + m], "z": x[:, 6 + m:], "zd": v[:, 6 + m:],
           "contact/normal_force": contact[:, :, 0], "contact/penetration": contact[:, :, 1],
           "contact/theta": contact[:, :, 2], "contact/x": contact[:, :, 3],
           "contact/creepage": contact[:, :, 4:7], "contact/tangential_force": contact[:, :, 7:10],
           "journal_force": journal}
    return out
