r"""Compiled time stepping of the wheelset linearised about steady rolling (:mod:`mbs.linear_rolling`).

The coordinates x = (r (3), φ (3), q (m), z (n_z)) obey the constant-coefficient equations
M ẍ + C ẋ + K x = f₀ + f_u(ψ) + Σₖ lₖ(ψ) gₖ, with constant M, C, K (the rigid and elastic
blocks coupled by the Coriolis terms of the spin, roll and yaw, in the turning frame, and by the
journal springs' axial direction; everything that turns goes through the point forces), f_u the rotating force of
the mass unbalance, and k point forces gₖ along rows that turn with the spin angle ψ: the
normal, longitudinal, lateral and spin rows of each wheel's contact, the spin-angle row of the
defects' radius slope, and the longitudinal and vertical directions of each journal's spring
(its axial direction does not turn: the constant matrices hold it). Each law reads its
row's position uₖ = lₖ·x and velocity wₖ = lₖ·ẋ + l̃ₖ·x + w₀ₖ (l̃ the convective velocity of a
displacement of the turning frame carried round by the spin) and acts along lₖ.

A generalized-α step (the same scheme and coefficients as :mod:`mbs.integrator`) makes the step's
acceleration A = S⁻¹ (f − C V₀ − K X₀) + Σₖ S⁻¹lₖ gₖ with the constant S = M + hγ C + h²β' K,
so the unknowns reduce to the k point forces, u = u₀ + h²β' Z g and w = w₀ + (hγ Z + h²β' Z̃) g
with Z = L S⁻¹ Lᵀ, Z̃ = L̃ S⁻¹ Lᵀ (L, L̃ the rows lₖ, l̃ₖ). The journal springs have linear
laws, so each step eliminates them exactly (their forces are an affine function of the
contacts'), and Newton solves g = Φ(u(g), w(g)) for the 4·wheels + 1
contact rows alone. Nothing is left out of that solve: the step is the exact generalized-α step
of the linear model (``tests/mbs/test_wheelset_run.py`` checks it against a dense solve over
every coordinate).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: rows per wheel (normal, longitudinal, lateral, spin) and per journal: the inertial x and z
#: of its spring, which turn with ψ (the axial y row does not: the linear model's constant
#: matrices hold it)
ROWS_PER_CONTACT = 4
ROWS_PER_JOURNAL = 2
JOURNAL_COMPONENTS = (0, 2)


@njit(cache=True)
def hermite(values, slopes, start, spacing, x, periodic):
    """(value, slope) of the cubic Hermite interpolant of a uniform table at x; periodic tables
    wrap, others are clamped to their ends."""
    size = values.size
    s = (x - start) / spacing
    if periodic:
        s = s % size
    else:
        if s < 0.0:
            s = 0.0
        elif s > size - 1:
            s = size - 1.0
    i = int(s)
    if not periodic and i >= size - 1:
        i = size - 2
    j = (i + 1) % size
    t = s - i
    t2 = t * t
    t3 = t2 * t
    h00 = 2 * t3 - 3 * t2 + 1
    h10 = t3 - 2 * t2 + t
    h01 = -2 * t3 + 3 * t2
    h11 = t3 - t2
    value = h00 * values[i] + h10 * spacing * slopes[i] + h01 * values[j] + h11 * spacing * slopes[j]
    slope = ((6 * t2 - 6 * t) * values[i] + (-6 * t2 + 6 * t) * values[j]) / spacing \
        + (3 * t2 - 4 * t + 1) * slopes[i] + (3 * t2 - 2 * t) * slopes[j]
    return value, slope


@njit(cache=True)
def creep_forces(load, xi, creep):
    """(T (3,), dT/dξ (3, 3), dT/dN (3,)) of Kalker's linear theory saturated after Shen, Hedrick
    and Elkins, as :meth:`mbs.creep.CreepLaw.forces`: see :func:`creep_forces_into`."""
    T = np.zeros(3)
    dT = np.zeros((3, 3))
    dN = np.zeros(3)
    creep_forces_into(load, xi[0], xi[1], xi[2], creep, T, dT, dN)
    return T, dT, dN


@njit(cache=True)
def creep_forces_into(load, xi0, xi1, xi2, creep, T, dT, dN, derivatives=True, cube_root=0.0):
    """Kalker's linear theory saturated after Shen, Hedrick and Elkins at the load N and the
    creepages ξ, written into T (3,), dT/dξ (3, 3) and dT/dN (3,); creep = (G a₁b₁, C₁₁, C₂₂, C₂₃,
    C₃₃, μ, G) with G the shear modulus and a₁b₁ the semi-axes' product at 1 N (a b grows as N^(2/3)).

    With the linear forces ℓ = −K(N) ξ, their resultant F = |(ℓx, ℓy)|, u = F/(μN) and the
    saturation s(u) = u − u²/3 + u³/27 (1 from u = 3), T = ε ℓ with ε = s/u; f₁₁, f₂₂ grow as
    N^(2/3), f₂₃ as N and f₃₃ as N^(4/3), so dT/dN = ε dℓ/dN + ℓ (s′u − s)/u² du/dN. Without
    ``derivatives`` (a chord iteration) dT and dN are left as they are."""
    if load <= 0.0:
        T[:] = 0.0
        dT[:] = 0.0
        dN[:] = 0.0
        return
    # N^(2/3) as a cube root squared rather than a general power; the contact laws pass the cube
    # root they have (C_H^(1/3) δ^(1/2) of the Hertz law: cbrt took a fifth of the laws' time)
    root = cube_root if cube_root > 0.0 else np.cbrt(load)
    per_load = 1.0 / load  # (the reciprocals once: the law runs twice a step per wheel)
    shear_ab = creep[0] * root * root  # G a b
    area = shear_ab / creep[6]  # a b
    f11 = shear_ab * creep[1]
    f22 = shear_ab * creep[2]
    f23 = shear_ab * np.sqrt(area) * creep[3]
    f33 = shear_ab * area * creep[4]
    l0 = -f11 * xi0
    l1 = -f22 * xi1 - f23 * xi2
    l2 = f23 * xi1 - f33 * xi2
    # dℓ/dN
    d0 = (2.0 / 3.0) * l0 * per_load
    d1 = (-(2.0 / 3.0) * f22 * xi1 - f23 * xi2) * per_load
    d2 = (f23 * xi1 - (4.0 / 3.0) * f33 * xi2) * per_load
    resultant = np.sqrt(l0 * l0 + l1 * l1)  # (forces of kN: no overflow for hypot to guard)
    per_limit = 1.0 / (creep[5] * load)
    u = resultant * per_limit
    # dℓ/dξ = K = ((−f₁₁, 0, 0), (0, −f₂₂, −f₂₃), (0, f₂₃, −f₃₃)), written out below with the
    # saturation's part: the loops over nested tuples cost a third of the law
    if u < 1e-12:
        eps, deps_du, per_resultant = 1.0, 0.0, 0.0
    else:
        if u < 3.0:
            sat = u - u * u / 3.0 + u * u * u / 27.0
            slope = 1.0 - 2.0 * u / 3.0 + u * u / 9.0
        else:
            sat, slope = 1.0, 0.0
        per_u = 1.0 / u
        eps = sat * per_u
        deps_du = (slope * u - sat) * per_u * per_u
        per_resultant = 1.0 / resultant
    if not derivatives:
        T[0], T[1], T[2] = eps * l0, eps * l1, eps * l2
        return
    # ε by ξ: dε/dξ = dε/du du/dF dF/dξ, du/dF = 1/(μN), dF/dξ = (ℓx K₀ + ℓy K₁)/F
    scale = deps_du * per_resultant * per_limit
    dF0, dF1, dF2 = -l0 * f11 * scale, -l1 * f22 * scale, -l1 * f23 * scale
    dT[0, 0] = -eps * f11 + l0 * dF0
    dT[0, 1] = l0 * dF1
    dT[0, 2] = l0 * dF2
    dT[1, 0] = l1 * dF0
    dT[1, 1] = -eps * f22 + l1 * dF1
    dT[1, 2] = -eps * f23 + l1 * dF2
    dT[2, 0] = l2 * dF0
    dT[2, 1] = eps * f23 + l2 * dF1
    dT[2, 2] = -eps * f33 + l2 * dF2
    du_dN = (l0 * d0 + l1 * d1) * per_resultant * per_limit - u * per_load
    along = deps_du * du_dN
    T[0], T[1], T[2] = eps * l0, eps * l1, eps * l2
    dN[0], dN[1], dN[2] = eps * d0 + l0 * along, eps * d1 + l1 * along, eps * d2 + l2 * along


@njit(cache=True)
def ring_weights(theta_nodes, theta):
    """(a, b, w_a, w_b): the two ring nodes around the body angle θ (rad) and their weights,
    linear in angle and periodic, nodes ordered by angle from −π: how a contact point between
    two stored ring nodes shares their shapes (both models use it)."""
    last = theta_nodes.size - 1
    k = np.searchsorted(theta_nodes, theta, side="right") - 1
    if k < 0:
        lo, hi, a, b = theta_nodes[last] - 2 * np.pi, theta_nodes[0], last, 0
    elif k == last:
        lo, hi, a, b = theta_nodes[last], theta_nodes[0] + 2 * np.pi, last, 0
    else:
        lo, hi, a, b = theta_nodes[k], theta_nodes[k + 1], k, k + 1
    s = (theta - lo) / (hi - lo)
    return a, b, 1.0 - s, s


@njit(cache=True)
def _wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


@njit(cache=True)
def piece_counts(nc, nj):
    """(k rows, a active pieces) for nc wheels and nj journals."""
    return ROWS_PER_CONTACT * nc + 1 + ROWS_PER_JOURNAL * nj, 6 + nc + 6 * nc + ROWS_PER_JOURNAL * nj


@njit(cache=True)
def piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index, journal_points, pinned=None):
    """(ids (a,), C (k, a), C̃ (k, a), w₀ (k,), θ_c (wheels,), levers (journals, 3)):
    :func:`fill_piece_rows` into new arrays, with the ring nodes and weights ``pinned`` (wheels,
    4) where given."""
    if pinned is None:
        pinned = np.full((ring_theta.shape[0], 4), -1.0)
    nc = ring_theta.shape[0]
    nj = journal_points.shape[0]
    k, a = piece_counts(nc, nj)
    ids = np.zeros(a, dtype=np.int64)
    C, Ct = np.zeros((k, a)), np.zeros((k, a))
    w0, thetas, levers = np.zeros(k), np.zeros(nc), np.zeros((nj, 3))
    fill_piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index, journal_points, ids, C, Ct, w0, thetas, levers,
                    pinned)
    return ids, C, Ct, w0, thetas, levers


@njit(cache=True)
def fill_piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index, journal_points, ids, C, Ct, w0, thetas,
                    levers, pinned):
    """The rows at spin angle ψ as combinations of pieces, written into ids (a,), C (k, a),
    C̃ (k, a), w₀ (k,), the contact angles θ_c (wheels,) and the journals' inertial levers X
    (journals, 3): L = C Eᵀ (what the laws read, and the directions the forces act along) and
    L̃ = C̃ Eᵀ, over the active pieces' vectors E (n, a). ring_theta (wheels, r) holds
    each ring's node angles, padded to the largest count r; ring_geometry (wheels, 3) its lateral
    position y, radius R and node count.

    Slots: 0-5 the unit vectors of r and φ, then one per wheel for its rail coordinate, then per
    wheel the body components x, y, z of the two ring nodes around θ_c, then per journal the body
    components x and z of its shape. The levers (ring_geometry's y, journal_points) are from the reference point
    of r, and φ's roll and yaw are of the turning frame (see the end). A wheel whose row of ``pinned``
    (wheels, 4) starts at 0 or above takes its two ring nodes and their weights from it (node a,
    node b, w_a, w_b) instead of from θ_c: the rows are linear in cos ψ, sin ψ and the weights,
    which :func:`mbs.linear_rolling._segment_tables` takes apart."""
    nc = ring_theta.shape[0]
    r = ring_theta.shape[1]
    nj = journal_points.shape[0]
    k, a = piece_counts(nc, nj)
    rigid = 6 + nz
    ids[:] = 0
    C[:] = 0.0
    Ct[:] = 0.0
    w0[:] = 0.0
    c, s = np.cos(psi), np.sin(psi)
    for i in range(6):
        ids[i] = i
    for ci in range(nc):
        theta = _wrap(np.pi - psi)
        thetas[ci] = theta
        # rings may differ in node count: ring_theta is padded, ring_geometry's third column says how many
        if pinned[ci, 0] >= 0:
            na, nb, wa, wb = int(pinned[ci, 0]), int(pinned[ci, 1]), pinned[ci, 2], pinned[ci, 3]
        else:
            na, nb, wa, wb = ring_weights(ring_theta[ci, :int(ring_geometry[ci, 2])], theta)
        y, R = ring_geometry[ci, 0], ring_geometry[ci, 1]
        rn, rx, ry, rs = 4 * ci, 4 * ci + 1, 4 * ci + 2, 4 * ci + 3
        rail_slot = 6 + ci
        if rail_index[ci] >= 0:
            ids[rail_slot] = 6 + rail_index[ci]  # rigid pieces: r, φ, then the track coordinates
            C[rn, rail_slot] = -1.0
        base = 6 + nc + 6 * ci
        for node, weight, offset in ((na, wa, 0), (nb, wb, 3)):
            for comp in range(3):
                ids[base + offset + comp] = rigid + (ci * r + node) * 3 + comp
            # (A Φ)_x = c Φx + s Φz, (A Φ)_y = Φy, (A Φ)_z = −s Φx + c Φz
            C[rx, base + offset] = c * weight
            C[rx, base + offset + 2] = s * weight
            C[ry, base + offset + 1] = weight
            C[rn, base + offset] = -s * weight
            C[rn, base + offset + 2] = c * weight
            # convective velocity Ω e_y × (A Φ q): the longitudinal row gets Ω (A Φ q)_z
            Ct[rx, base + offset] = -omega * s * weight
            Ct[rx, base + offset + 2] = omega * c * weight
        # rigid parts, lever X = (0, y, −R): δp = δr + φ × X
        C[rn, 2] = 1.0
        C[rn, 3] = y
        C[rx, 0] = 1.0
        C[rx, 4] = -R
        C[rx, 5] = -y
        C[ry, 1] = 1.0
        C[ry, 3] = R
        C[rs, 5] = 1.0  # the spin creepage reads the yaw rate ...
        Ct[rs, 3] = omega  # ... and the spin axis tilted by the roll
        w0[rx] = -omega * R  # Ω e_y × X
    rp = ROWS_PER_CONTACT * nc
    C[rp, 4] = 1.0  # the defects' row: the spin-angle perturbation φ_y
    for ji in range(nj):
        X0 = c * journal_points[ji, 0] + s * journal_points[ji, 2]
        X1 = journal_points[ji, 1]
        X2 = -s * journal_points[ji, 0] + c * journal_points[ji, 2]
        levers[ji, 0], levers[ji, 1], levers[ji, 2] = X0, X1, X2
        # rows x and z; pieces: the journal shape's body components x and z
        row = rp + 1 + ROWS_PER_JOURNAL * ji
        slot = 6 + 7 * nc + ROWS_PER_JOURNAL * ji
        for i in range(ROWS_PER_JOURNAL):
            ids[slot + i] = rigid + nc * r * 3 + ROWS_PER_JOURNAL * ji + i
        C[row, 0] = 1.0
        C[row + 1, 2] = 1.0
        # φ × X: (φ × X)_x = X_z φ_y − X_y φ_z, (φ × X)_z = X_y φ_x − X_x φ_y
        C[row, 4], C[row, 5] = X2, -X1
        C[row + 1, 3], C[row + 1, 4] = X1, -X0
        C[row, slot] = c
        C[row, slot + 1] = s
        C[row + 1, slot] = -s
        C[row + 1, slot + 1] = c
        Ct[row, slot] = -omega * s
        Ct[row, slot + 1] = omega * c
        Ct[row + 1, slot] = -omega * c
        Ct[row + 1, slot + 1] = -omega * s
        w0[row] = omega * X2  # Ω e_y × X
        w0[row + 1] = -omega * X0
    # roll and yaw are coordinates of the turning frame, φ = A φ_b (A the turn by ψ about y): the
    # inertial rows above read α·φ, and β·φ in the velocity, so they read (α A) φ_b and, in the
    # velocity, (Ω α A' + β A) φ_b (A' = dA/dψ); the forces act along what they read
    for row in range(k):
        ax, az, bx, bz = C[row, 3], C[row, 5], Ct[row, 3], Ct[row, 5]
        C[row, 3] = ax * c - az * s
        C[row, 5] = ax * s + az * c
        Ct[row, 3] = -omega * (ax * s + az * c) + bx * c - bz * s
        Ct[row, 5] = omega * (ax * c - az * s) + bx * s + bz * c


@njit(cache=True, fastmath=True)
def _rows_gram(table, m, H):
    """H = G_a Cᵀ (a, k) of the step's rows, from its stretch's table (6, a k) of G_a C_fᵀ over
    the six parts C_f of the rows (C = Σ_f m_f C_f, m = (1, c, s, τ, c τ, s τ): cos ψ, sin ψ and
    the position τ in the stretch, on which the ring weights depend linearly): one contiguous pass
    over 15 kB instead of summing the rows of G_a that each row of C picks (about 1 000 cycles
    less in the step)."""
    size = H.size
    out = H.reshape(size)
    t0, t1, t2, t3, t4, t5 = table[0], table[1], table[2], table[3], table[4], table[5]
    m0, m1, m2, m3, m4, m5 = m[0], m[1], m[2], m[3], m[4], m[5]
    for e in range(size):
        out[e] = m0 * t0[e] + m1 * t1[e] + m2 * t2[e] + m3 * t3[e] + m4 * t4[e] + m5 * t5[e]


@njit(cache=True, fastmath=True)
def _rows_times(C, Ct, H, eX, eV, w_const, cx, cv, Zu, Zw, u0, wv0):
    """Zu = h²β' C H, Zw = hγ C H + h²β' C̃ H (k, k) and the rows' free positions u₀ and
    velocities w₀ (k,) from the pieces' products eX, eV (a,) with the free step's coordinates and
    velocities: C and C̃ (k, a) have a few non-zeros a row, H = G_a Cᵀ (a, k). Compiled apart
    from the step, with fastmath, as the condensation and Newton's matrix below: the three
    together took 6.5 % off the step."""
    k, a = C.shape
    Zu[:] = 0.0
    Zw[:] = 0.0
    for row in range(k):
        acc_x = acc_v = acc_tx = 0.0
        for p in range(a):
            cp, ctp = C[row, p], Ct[row, p]
            if cp != 0.0:
                acc_x += cp * eX[p]
                acc_v += cp * eV[p]
                for col in range(k):
                    Zu[row, col] += cp * H[p, col]
            if ctp != 0.0:
                acc_tx += ctp * eX[p]
                for col in range(k):
                    Zw[row, col] += ctp * H[p, col]
        u0[row] = acc_x
        wv0[row] = acc_v + acc_tx + w_const[row]
    for row in range(k):
        for col in range(k):
            Zw[row, col] = cv * Zu[row, col] + cx * Zw[row, col]
            Zu[row, col] *= cx


@njit(cache=True, fastmath=True)
def _linear_rows_system(kn, b, bu, bw, u0, wv0, Zu, Zw, P, condensed):
    """The linear rows' (after the first kn) forces g_L = b + β_u u_L + β_w w_L with u = u₀ + Zu g,
    w = w₀ + Zw g as the system P g_L = condensed [1, g_N]: P = I − β_u Zu_LL − β_w Zw_LL
    (kl, kl), condensed = [b + β_u u₀_L + β_w w₀_L, β_u Zu_LN + β_w Zw_LN] (kl, 1 + kn)."""
    kl = P.shape[0]
    k = kn + kl
    for i in range(kl):
        r = kn + i
        condensed[i, 0] = b[i] + bu[i] * u0[r] + bw[i] * wv0[r]
        for col in range(kn):
            condensed[i, 1 + col] = bu[i] * Zu[r, col] + bw[i] * Zw[r, col]
        for col in range(kn, k):
            P[i, col - kn] = -(bu[i] * Zu[r, col] + bw[i] * Zw[r, col])
        P[i, i] += 1.0


@njit(cache=True, fastmath=True)
def _condense_linear_rows(kn, u0, wv0, Zu, Zw, condensed, un0, wn0, Zun, Zwn):
    """The contacts' rows with the linear rows' forces g_L = e + F g_N (condensed = [e, F] (kl,
    1 + kn)) put in: u_N = un₀ + Zun g_N, w_N = wn₀ + Zwn g_N (kn,), (kn, kn)."""
    kl = condensed.shape[0]
    if kl == 4:  # two journals: each entry summed in registers over the four (370 against 1 050 cycles)
        c0, c1, c2, c3 = condensed[0], condensed[1], condensed[2], condensed[3]
        for i in range(kn):
            a0, a1, a2, a3 = Zu[i, kn], Zu[i, kn + 1], Zu[i, kn + 2], Zu[i, kn + 3]
            b0, b1, b2, b3 = Zw[i, kn], Zw[i, kn + 1], Zw[i, kn + 2], Zw[i, kn + 3]
            un0[i] = u0[i] + a0 * c0[0] + a1 * c1[0] + a2 * c2[0] + a3 * c3[0]
            wn0[i] = wv0[i] + b0 * c0[0] + b1 * c1[0] + b2 * c2[0] + b3 * c3[0]
            for col in range(kn):
                f0, f1, f2, f3 = c0[1 + col], c1[1 + col], c2[1 + col], c3[1 + col]
                Zun[i, col] = Zu[i, col] + a0 * f0 + a1 * f1 + a2 * f2 + a3 * f3
                Zwn[i, col] = Zw[i, col] + b0 * f0 + b1 * f1 + b2 * f2 + b3 * f3
        return
    for i in range(kn):
        un0[i], wn0[i] = u0[i], wv0[i]
        for col in range(kn):
            Zun[i, col], Zwn[i, col] = Zu[i, col], Zw[i, col]
        for j in range(kl):
            zu, zw = Zu[i, kn + j], Zw[i, kn + j]
            un0[i] += zu * condensed[j, 0]
            wn0[i] += zw * condensed[j, 0]
            for col in range(kn):
                Zun[i, col] += zu * condensed[j, 1 + col]
                Zwn[i, col] += zw * condensed[j, 1 + col]


@njit(cache=True, fastmath=True)
def _newton_system(law, g, Gu, Gw, Zun, Zwn, J, dg):
    """Newton's matrix J = I − Φ_u Zun − Φ_w Zwn and residual Φ − g of the contacts' rows, over
    the law derivatives Φ_u = Gu, Φ_w = Gw (kn, kn) where :func:`contact_laws` makes them: a
    wheel's rows read u at its normal and longitudinal rows and the defects' row, and w at its
    longitudinal, lateral and spin rows; the defects' row reads u alone
    (``tests/mbs/test_rolling_kernels.py`` holds the laws to that pattern). Each entry is summed
    in registers over those six columns (500 against 830 cycles for testing all kn² entries)."""
    kn = J.shape[0]
    rp = kn - 1
    for i in range(kn):
        dg[i] = law[i] - g[i]
    for ci in range(rp // ROWS_PER_CONTACT):
        rn, rx, ry, rs = 4 * ci, 4 * ci + 1, 4 * ci + 2, 4 * ci + 3
        for i in range(rn, rn + ROWS_PER_CONTACT):
            un, ux, up = Gu[i, rn], Gu[i, rx], Gu[i, rp]
            wx, wy, ws = Gw[i, rx], Gw[i, ry], Gw[i, rs]
            for j in range(kn):
                J[i, j] = -(un * Zun[rn, j] + ux * Zun[rx, j] + up * Zun[rp, j]
                            + wx * Zwn[rx, j] + wy * Zwn[ry, j] + ws * Zwn[rs, j])
            J[i, i] += 1.0
    for j in range(kn):
        J[rp, j] = -Gu[rp, rp] * Zun[rp, j]
    for ci in range(rp // ROWS_PER_CONTACT):
        un, ux = Gu[rp, 4 * ci], Gu[rp, 4 * ci + 1]
        for j in range(kn):
            J[rp, j] -= un * Zun[4 * ci, j] + ux * Zun[4 * ci + 1, j]
    J[rp, rp] += 1.0


@njit(cache=True, fastmath=True)
def piece_dots(ids, X, V, m, nz, piece_shapes, eX, eV):
    """Eᵀ X, Eᵀ V (a,) over the active pieces, in one pass over each piece: rigid pieces read
    their coordinate, elastic ones dot their shape (piece_shapes (pieces − 6 − n_z, m)) with the
    elastic coordinates."""
    rigid = 6 + nz
    for i in range(ids.size):
        p = ids[i]
        if p < rigid:
            j = p if p < 6 else 6 + m + p - 6
            eX[i], eV[i] = X[j], V[j]
        else:
            sx = sv = 0.0
            for j in range(m):
                shape = piece_shapes[p - rigid, j]
                sx += shape * X[6 + j]
                sv += shape * V[6 + j]
            eX[i], eV[i] = sx, sv


@njit(cache=True)
def contact_laws(u, w, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on, speed,
                 g, Gu, Gw, readings, T, dT, dTdN, derivatives=True):
    """The contacts' point forces g (rows 0 … 4·wheels, the last the defects' spin-angle row) of
    the rows' positions u and velocities w, their derivatives Φ_u, Φ_w over those rows, and the
    readings per wheel (N, δ, θ_c, x, ξx, ξy, φ, Fx, Fy, Mz), written into the given arrays
    (T, dT, dTdN: the creep law's scratch). These are the only non-linear laws.

    contact (wheels, 4): C_H, has-defect flag, has-irregularity flag, C_H^(1/3); irr_grid (wheels, 2): start,
    spacing; creep (wheels, 7) see :func:`creep_forces_into`. Without ``derivatives`` (a chord
    iteration, which keeps its matrix) Φ_u and Φ_w are left as they are."""
    nc = contact.shape[0]
    rp = ROWS_PER_CONTACT * nc
    for i in range(rp + 1):
        g[i] = 0.0
        if derivatives:
            for j in range(rp + 1):
                Gu[i, j] = 0.0
                Gw[i, j] = 0.0
    readings[:] = 0.0
    per_speed = 1.0 / speed
    theta = _wrap(np.pi - psi_nominal - u[rp])  # the contacts sit under the axle: one angle for all
    for ci in range(nc):
        rn, rx, ry, rs = 4 * ci, 4 * ci + 1, 4 * ci + 2, 4 * ci + 3
        dr, dr_dtheta = 0.0, 0.0
        if contact[ci, 1] > 0:
            dr, dr_dtheta = hermite(defect_v[ci], defect_d[ci], -np.pi, 2 * np.pi / defect_v.shape[1], theta, True)
        eta, deta = 0.0, 0.0
        if contact[ci, 2] > 0:
            eta, deta = hermite(irr_v[ci], irr_d[ci], irr_grid[ci, 0], irr_grid[ci, 1], u[rx], False)
        delta = eta + dr - u[rn]
        N, stiff, third = 0.0, 0.0, 0.0
        if delta > 0.0:
            root = np.sqrt(delta)
            N = contact[ci, 0] * delta * root
            stiff = 1.5 * contact[ci, 0] * root
            third = contact[ci, 3] * root  # N^(1/3)
        # dN/du over the three rows it reads: the normal row (n), the longitudinal (x,
        # irregularity) and φ_y (p, defect); written out, as the loops over tuples of rows cost
        # 20 ns a wheel in dynamic tuple and index arithmetic
        dn_n, dn_x, dn_p = -stiff, stiff * deta, -stiff * dr_dtheta
        g[rn] = N
        g[rx] = -N * deta
        g[rp] += N * dr_dtheta
        readings[ci, 0] = N
        readings[ci, 1] = delta
        readings[ci, 2] = theta
        readings[ci, 3] = u[rx]
        if creep_on and N > 0.0:  # as the full model: no creepages where the wheel is off the rail
            xi0, xi1, xi2 = w[rx] * per_speed, w[ry] * per_speed, w[rs] * per_speed
            creep_forces_into(N, xi0, xi1, xi2, creep[ci], T, dT, dTdN, derivatives, third)
            for a in range(3):
                g[rx + a] += T[a]  # the longitudinal, lateral and spin rows follow each other
                readings[ci, 7 + a] = T[a]
            readings[ci, 4], readings[ci, 5], readings[ci, 6] = xi0, xi1, xi2
        if not derivatives:
            continue
        Gu[rn, rn] += dn_n
        Gu[rn, rx] += dn_x
        Gu[rn, rp] += dn_p
        Gu[rx, rn] -= deta * dn_n
        Gu[rx, rx] -= deta * dn_x
        Gu[rx, rp] -= deta * dn_p
        Gu[rp, rn] += dr_dtheta * dn_n
        Gu[rp, rx] += dr_dtheta * dn_x
        Gu[rp, rp] += dr_dtheta * dn_p
        if creep_on and N > 0.0:
            for a in range(3):
                row = rx + a
                Gu[row, rn] += dTdN[a] * dn_n
                Gu[row, rx] += dTdN[a] * dn_x
                Gu[row, rp] += dTdN[a] * dn_p
                Gw[row, rx] += dT[a, 0] * per_speed
                Gw[row, ry] += dT[a, 1] * per_speed
                Gw[row, rs] += dT[a, 2] * per_speed


@njit(cache=True)
def linear_laws(t, journal, journal_levers, anchor_velocity, constant, on_u, on_w):
    """The linear laws g = b + β_u u + β_w w of the rows after the contacts' (the journal springs'
    x and z), written into b, β_u and β_w (rows). journal (journals, 4, 3): stiffness, damping, anchor at t = 0, preload."""
    nj = journal.shape[0]
    for ji in range(nj):
        for offset in range(ROWS_PER_JOURNAL):
            i = ROWS_PER_JOURNAL * ji + offset
            comp = JOURNAL_COMPONENTS[offset]
            stiffness, damping = journal[ji, 0, comp], journal[ji, 1, comp]
            anchor = journal[ji, 2, comp] + anchor_velocity[comp] * t
            constant[i] = (-stiffness * (journal_levers[ji, comp] - anchor) + damping * anchor_velocity[comp]
                           + journal[ji, 3, comp])
            on_u[i] = -stiffness
            on_w[i] = -damping


@njit(cache=True)
def point_laws(u, w, t, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
               speed, journal, journal_levers, anchor_velocity, g, Gu, Gw, readings):
    """All k point forces g (k,) of the rows' positions u and velocities w, their derivatives
    Φ_u, Φ_w (k, k) and the readings (:func:`contact_laws` then :func:`linear_laws`)."""
    k = u.size
    kn = ROWS_PER_CONTACT * contact.shape[0] + 1
    Gu[:] = 0.0
    Gw[:] = 0.0
    contact_laws(u, w, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on, speed,
                 g, Gu, Gw, readings, np.zeros(3), np.zeros((3, 3)), np.zeros(3))
    b, bu, bw = np.zeros(k - kn), np.zeros(k - kn), np.zeros(k - kn)
    linear_laws(t, journal, journal_levers, anchor_velocity, b, bu, bw)
    for i in range(k - kn):
        g[kn + i] = b[i] + bu[i] * u[kn + i] + bw[i] * w[kn + i]
        Gu[kn + i, kn + i] = bu[i]
        Gw[kn + i, kn + i] = bw[i]
    return g, Gu, Gw, readings


@njit(cache=True, fastmath=True)
def _rows_at(Zun, Zwn, un0, wn0, g, u, w):
    """The contacts' rows at their forces g: u = un₀ + Zun g, w = wn₀ + Zwn g (kn,), both in one
    pass (100 against 240 cycles for two loops of BLAS-free products)."""
    kn = u.size
    for i in range(kn):
        au = un0[i]
        aw = wn0[i]
        for j in range(kn):
            au += Zun[i, j] * g[j]
            aw += Zwn[i, j] * g[j]
        u[i] = au
        w[i] = aw


@njit(cache=True, fastmath=True)
def _free_response(damping, stiffness, predicted, velocities, out):
    """out = S⁻¹C V₀ + S⁻¹K X₀ for ``predicted`` = [V₀, X₀] (2n,).

    The damping part is a dense (n, c) product in the precision of ``damping`` (V₀ rounded into
    ``velocities`` (c,) of that dtype; the c − n columns past n are zero padding, which keeps each
    row on whole cache lines), four rows at a time, so that each pass over V₀ serves four rows.
    The stiffness part, in float64, is as the step's coordinates make it
    (:func:`mbs.linear_rolling.linearise`): ``stiffness`` = (band (3, n): the sub-, main and
    super-diagonal of its blocks of one or two on the elastic coordinates; the few dense rows'
    indices and values (r, n); the few dense columns' indices and values (c, n); and the rest as
    CSR row pointers, columns and values)."""
    band, dense_rows, row_values, dense_columns, column_values, rest_rows, rest_columns, rest_values = stiffness
    n, cols = damping.shape
    for j in range(n):
        velocities[j] = predicted[j]
    zero = velocities[0] - velocities[0]
    i = 0
    while i + 4 <= n:
        a0 = a1 = a2 = a3 = zero
        for j in range(cols):
            p = velocities[j]
            a0 += damping[i, j] * p
            a1 += damping[i + 1, j] * p
            a2 += damping[i + 2, j] * p
            a3 += damping[i + 3, j] * p
        out[i], out[i + 1], out[i + 2], out[i + 3] = a0, a1, a2, a3
        i += 4
    for row in range(i, n):
        acc = zero
        for j in range(cols):
            acc += damping[row, j] * velocities[j]
        out[row] = acc
    out[0] += band[1, 0] * predicted[n] + band[2, 0] * predicted[n + 1]
    for row in range(1, n - 1):
        out[row] += band[0, row] * predicted[n + row - 1] + band[1, row] * predicted[n + row] \
            + band[2, row] * predicted[n + row + 1]
    out[n - 1] += band[0, n - 1] * predicted[2 * n - 2] + band[1, n - 1] * predicted[2 * n - 1]
    for c in range(dense_columns.size):
        value = predicted[n + dense_columns[c]]
        for row in range(n):
            out[row] += column_values[c, row] * value
    for r in range(dense_rows.size):
        acc64 = 0.0
        for j in range(n):
            acc64 += row_values[r, j] * predicted[n + j]
        out[dense_rows[r]] += acc64
    for row in range(n):
        acc64 = 0.0
        for k in range(rest_rows[row], rest_rows[row + 1]):
            acc64 += rest_values[k] * predicted[n + rest_columns[k]]
        out[row] += acc64


@njit(cache=True)
def _factor(J):
    """J = L U in place (L unit lower triangular, its multipliers stored below the diagonal),
    without pivoting; False where a pivot is below 1e-3 of the largest entry left in its row
    (refused rather than trusted)."""
    k = J.shape[0]
    for col in range(k):
        largest = 0.0
        for j in range(col, k):
            largest = max(largest, abs(J[col, j]))
        pivot = J[col, col]
        if not abs(pivot) > 1e-3 * largest:
            return False
        inverse = 1.0 / pivot
        for row in range(col + 1, k):
            f = J[row, col] * inverse
            J[row, col] = f
            if f != 0.0:
                for j in range(col + 1, k):
                    J[row, j] -= f * J[col, j]
    return True


@njit(cache=True)
def _solve_columns(J, B):
    """X with J X = B (B (k, r)) by Gaussian elimination, J and B overwritten; (X, False) for a
    singular J.

    The matrices here are the identity plus terms of order h γ (creep and journal damping) and
    h² β' (contact and journal stiffness) over the wheelset's masses, far below one, so no
    pivoting is needed; a pivot below 1e-3 of its row's largest entry is refused rather than trusted.
    Compiled without fastmath: on these short rows its vectorised loops made it twice as slow."""
    k = J.shape[0]
    r = B.shape[1]
    if not _factor(J):
        return B, False
    for row in range(k):  # by rows of B, which are contiguous
        for j in range(row):
            f = J[row, j]
            if f != 0.0:
                for c in range(r):
                    B[row, c] -= f * B[j, c]
    for row in range(k - 1, -1, -1):
        for j in range(row + 1, k):
            f = J[row, j]
            for c in range(r):
                B[row, c] -= f * B[j, c]
        inverse = 1.0 / J[row, row]
        for c in range(r):
            B[row, c] *= inverse
    return B, True


@njit(cache=True)
def _solve_small(J, b):
    """x with J x = b (b (k,)) as :func:`_solve_columns` (the same guard, no pivoting), J and b
    overwritten (J by its L U, for :func:`_solve_factored`); (x, False) for a singular J. Written
    for one right-hand side: Newton's solve took 1100 cycles through the general one and its loop
    over the columns of B."""
    if not _factor(J):
        return b, False
    return _solve_factored(J, b), True


@njit(cache=True)
def _solve_factored(LU, b):
    """x with L U x = b, b overwritten: LU from :func:`_factor`."""
    k = LU.shape[0]
    for row in range(k):
        acc = b[row]
        for j in range(row):
            acc -= LU[row, j] * b[j]
        b[row] = acc
    for row in range(k - 1, -1, -1):
        acc = b[row]
        for j in range(row + 1, k):
            acc -= LU[row, j] * b[j]
        b[row] = acc / LU[row, row]
    return b


@njit(cache=True, fastmath=True)
def _add_point_forces(A, C, g, ids, piece_solved, weights):
    """A += S⁻¹ (Σₖ lₖ gₖ) = Σ_p (Cᵀ g)_p S⁻¹ E_p over the active pieces (``weights`` (a,) scratch),
    four pieces a pass over A (one pass a piece read and wrote A 24 times: 0.8 µs)."""
    k, a = C.shape
    for p in range(a):
        weights[p] = 0.0
    for row in range(k):
        gr = g[row]
        for p in range(a):
            weights[p] += C[row, p] * gr
    n = A.size
    p = 0
    while p + 4 <= a:
        w0, w1, w2, w3 = weights[p], weights[p + 1], weights[p + 2], weights[p + 3]
        s0, s1, s2, s3 = piece_solved[ids[p]], piece_solved[ids[p + 1]], piece_solved[ids[p + 2]], piece_solved[ids[p + 3]]
        for j in range(n):
            A[j] += w0 * s0[j] + w1 * s1[j] + w2 * s2[j] + w3 * s3[j]
        p += 4
    while p < a:
        w0, s0 = weights[p], piece_solved[ids[p]]
        for j in range(n):
            A[j] += w0 * s0[j]
        p += 1


@njit(cache=True)
def _same_ids(ids, other):
    """True where two lists of piece ids (a,) agree."""
    for p in range(ids.size):
        if ids[p] != other[p]:
            return False
    return True


@njit(cache=True)
def advance(n_steps, record_every, first_step, h, coefficients, x, v, vdot, accel, g, omega, psi0, m,
            solved_force, solved_damping, solved_stiffness, unbalance_solved, piece_shapes, piece_solved, segment_ids,
            segment_rows, segment_start, segment_width, ring_theta, ring_geometry, rail_index, journal_points, contact, defect_v, defect_d, irr_v, irr_d,
            irr_grid, creep, creep_on, speed, journal, anchor_velocity, rtol, max_iter,
            out_t, out_x, out_v, out_contact, out_journal, peak):
    """Advance ``n_steps`` steps of h (s) from t = first_step h, in place on x, v, v̇, a and g; record
    every ``record_every``-th step into the out arrays (from row 0). ``solved_damping`` (n, c) and
    ``solved_stiffness`` are S⁻¹C and S⁻¹K as :func:`_free_response` takes them, ``piece_solved``
    (pieces, n) holds S⁻¹ E_p; ``segment_ids`` (s, a), ``segment_rows`` (s, 6, a k),
    ``segment_start`` and ``segment_width`` (s,) the active pieces, the tables of G_a C_fᵀ (G_a =
    E_aᵀ S⁻¹ E_a) and the angles of each stretch of contact angle between ring nodes, ascending
    (:func:`mbs.linear_rolling._segment_tables`), so a step takes H = G_a Cᵀ from its stretch's
    table instead of forming S⁻¹ Lᵀ. Returns (records, Newton iterations, status): status 0,
    the step (1-based) whose Newton iteration failed, or minus the step whose active pieces are in
    no stretch of ``segment_ids`` (tables made for other rings).

    Per step: the free response A₀, the rows and Z, then the linear rows (the journals')
    condensed onto the contacts' (their forces g_L = e + F g_N are exact for any contact forces
    g_N), then Newton over the 4·wheels + 1 contact rows alone, then the correction of A."""
    am, af, beta, gamma = coefficients[0], coefficients[1], coefficients[2], coefficients[3]
    n = x.size
    nz = n - 6 - m
    ratio = (1 - af) / (1 - am)
    cx = h * h * beta * ratio
    cv = h * gamma
    records = 0
    iterations = 0
    nc = ring_theta.shape[0]
    nj = journal_points.shape[0]
    k, a = piece_counts(nc, nj)
    kn = ROWS_PER_CONTACT * nc + 1  # the contacts' rows; the k − kn after them have linear laws
    kl = k - kn
    # every array a step needs, once
    base_a, predicted, A0 = np.empty(n), np.empty(2 * n), np.empty(n)
    velocities = np.zeros(solved_damping.shape[1], dtype=solved_damping.dtype)
    ids = np.zeros(a, dtype=np.int64)
    C, Ct = np.zeros((k, a)), np.zeros((k, a))
    w_const, thetas, levers = np.zeros(k), np.zeros(nc), np.zeros((nj, 3))
    eX, eV, weights = np.zeros(a), np.zeros(a), np.zeros(a)
    free_x, free_v = np.empty(n), np.empty(n)
    H, Zu, Zw, parts = np.zeros((a, k)), np.zeros((k, k)), np.zeros((k, k)), np.zeros(6)
    unpinned = np.full((nc, 4), -1.0)
    segment = -1  # the stretch of contact angle the step is in (none yet)
    n_segments = segment_ids.shape[0]
    g_back, history = np.zeros((2, kn)), 0  # the contacts' forces of the last two steps
    u0, wv0 = np.zeros(k), np.zeros(k)
    b_l, bu_l, bw_l = np.zeros(kl), np.zeros(kl), np.zeros(kl)
    P, condensed = np.zeros((kl, kl)), np.zeros((kl, 1 + kn))
    Zun, Zwn, un0, wn0 = np.zeros((kn, kn)), np.zeros((kn, kn)), np.zeros(kn), np.zeros(kn)
    u, w = np.zeros(kn), np.zeros(kn)
    law, Gu, Gw, J, dg = np.zeros(kn), np.zeros((kn, kn)), np.zeros((kn, kn)), np.zeros((kn, kn)), np.zeros(kn)
    dgl = np.zeros(kl)
    T, dT, dTdN = np.zeros(3), np.zeros((3, 3)), np.zeros(3)
    readings = np.zeros((nc, 10))
    for step in range(1, n_steps + 1):
        t = (first_step + step) * h  # as the full model's t: a count of steps times h
        # predictors V₀ (first half of ``predicted``) and X₀ (second half)
        for j in range(n):
            base_a[j] = (af * vdot[j] - am * accel[j]) / (1 - am)
            predicted[j] = v[j] + h * (1 - gamma) * accel[j]
            predicted[n + j] = x[j] + h * v[j] + h * h * (0.5 - beta) * accel[j] + h * h * beta * base_a[j]
        psi_nominal = psi0 + omega * t
        psi = psi_nominal + predicted[n + 4]
        # A0 = S⁻¹ (f₀ + f_u − C V₀ − K X₀), f_u the unbalance Ω² A c_radial turning with the body
        _free_response(solved_damping, solved_stiffness, predicted, velocities, A0)
        cu, su = np.cos(psi), np.sin(psi)
        # the free step, x and ẋ if the point forces were nil: the rows read it
        for j in range(n):
            A0[j] = solved_force[j] - A0[j] + cu * unbalance_solved[0, j] + su * unbalance_solved[1, j]
            free_x[j] = predicted[n + j] + cx * A0[j]
            free_v[j] = predicted[j] + cv * A0[j]
        fill_piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index, journal_points, ids, C, Ct, w_const,
                        thetas, levers, unpinned)
        piece_dots(ids, free_x, free_v, m, nz, piece_shapes, eX, eV)
        # the step's stretch of contact angle (its active pieces): it moves to a neighbouring
        # stretch when a contact passes a ring node (every few steps), and searches them all on
        # its first step or after a jump
        if segment < 0 or not _same_ids(ids, segment_ids[segment]):
            found = -1
            for offset in (1, n_segments - 1):
                if segment >= 0 and _same_ids(ids, segment_ids[(segment + offset) % n_segments]):
                    found = (segment + offset) % n_segments
                    break
            if found < 0:
                for candidate in range(n_segments):
                    if _same_ids(ids, segment_ids[candidate]):
                        found = candidate
                        break
            if found < 0:
                return records, iterations, -step  # pieces of no stretch: a table that does not match the rows
            segment = found
        # H = G_a Cᵀ from the stretch's parts, at the step's cos ψ, sin ψ (those fill_piece_rows took)
        # and its position τ in the stretch (the last stretch wraps past π)
        offset_angle = thetas[0] - segment_start[segment]
        if offset_angle < 0.0:
            offset_angle += 2 * np.pi
        tau = offset_angle / segment_width[segment]
        parts[0], parts[1], parts[2], parts[3], parts[4], parts[5] = 1.0, cu, su, tau, cu * tau, su * tau
        _rows_gram(segment_rows[segment], parts, H)
        _rows_times(C, Ct, H, eX, eV, w_const, cx, cv, Zu, Zw, u0, wv0)
        # u = u₀ + Zu g, w = w₀ + Zw g. The linear rows' forces g_L = b + β_u u_L + β_w w_L solve
        # (I − P_LL) g_L = c + P_LN g_N with P = β_u Zu_L + β_w Zw_L: g_L = e + F g_N, and the
        # contacts' rows see u_N = u₀_N + Zu_NL e + (Zu_NN + Zu_NL F) g_N (w alike)
        linear_laws(t, journal, levers, anchor_velocity, b_l, bu_l, bw_l)
        _linear_rows_system(kn, b_l, bu_l, bw_l, u0, wv0, Zu, Zw, P, condensed)
        condensed, ok_solve = _solve_columns(P, condensed)
        if not ok_solve:
            return records, iterations, step
        _condense_linear_rows(kn, u0, wv0, Zu, Zw, condensed, un0, wn0, Zun, Zwn)
        # the contacts' forces start from their quadratic extrapolation over the last three steps:
        # in smooth rolling it is within the Newton tolerance, and one iteration does
        for i in range(kn):
            now = g[i]
            if history >= 2:
                g[i] = 3.0 * now - 3.0 * g_back[0, i] + g_back[1, i]
            elif history == 1:
                g[i] = 2.0 * now - g_back[0, i]
            g_back[1, i] = g_back[0, i]
            g_back[0, i] = now
        history = min(history + 1, 2)
        converged = False
        previous_size = 1.0
        for it in range(max_iter):
            iterations += 1
            _rows_at(Zun, Zwn, un0, wn0, g, u, w)
            contact_laws(u, w, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
                         speed, law, Gu, Gw, readings, T, dT, dTdN, it != 1)
            if it == 1:
                # the second iteration with the first's factor of J (a chord step): the first
                # correction barely moves the law derivatives, so the second converges as Newton's
                # would (2.0018 iterations a step either way in bench_mbs.py's scenario, the peak
                # force moved by 1.7e-13); the test below judges it as any iteration, and a third
                # one forms Newton's own matrix again
                for i in range(kn):
                    dg[i] = law[i] - g[i]
                _solve_factored(J, dg)
            else:
                # J = I − Φ_u Zu − Φ_w Zw, over the few non-zero law derivatives
                _newton_system(law, g, Gu, Gw, Zun, Zwn, J, dg)
                dg, ok_solve = _solve_small(J, dg)
                if not ok_solve:
                    return records, iterations, step
            for i in range(kn):
                g[i] += dg[i]
            for i in range(kl):
                acc = condensed[i, 0]
                acc_d = 0.0
                for col in range(kn):
                    acc += condensed[i, 1 + col] * g[col]
                    acc_d += condensed[i, 1 + col] * dg[col]
                g[kn + i] = acc
                dgl[i] = acc_d
            scale = 0.0
            for i in range(k):
                scale = max(scale, abs(g[i]))
            # the error left after this correction: the correction itself on the first iteration;
            # then, from the observed contraction rate ρ = |δ_i| / |δ_(i-1)| (scaled maxima), the
            # estimate ρ/(1 − ρ) |δ_i| of the corrections still to come (as DASSL's Newton test)
            size = 0.0
            for i in range(k):
                correction = dg[i] if i < kn else dgl[i - kn]
                size = max(size, abs(correction) / (rtol * (abs(g[i]) + 1e-3 * scale) + 1e-9))
            factor = 1.0
            if it > 0:
                rate = size / max(previous_size, 1e-300)
                factor = rate / (1.0 - rate) if rate < 0.9 else 1e300
            previous_size = size
            if (it == 0 and size <= 1.0) or (it > 0 and size * factor <= 1.0):
                converged = True
                break
        if not converged:
            return records, iterations, step
        _add_point_forces(A0, C, g, ids, piece_solved, weights)
        for j in range(n):
            x[j] = predicted[n + j] + cx * A0[j]
            v[j] = predicted[j] + cv * A0[j]
            vdot[j] = A0[j]
            accel[j] = base_a[j] + ratio * A0[j]
        # the readings of the last iteration stand for the converged step (within the Newton tolerance)
        for ci in range(nc):
            peak[ci] = max(peak[ci], readings[ci, 0])
        if step % record_every == 0:
            out_t[records] = t
            out_x[records] = x
            out_v[records] = v
            out_contact[records] = readings
            for ji in range(nj):  # x and z; the caller adds the axial y (a linear function of x and v)
                for offset in range(ROWS_PER_JOURNAL):
                    out_journal[records, ji, JOURNAL_COMPONENTS[offset]] = g[kn + ROWS_PER_JOURNAL * ji + offset]
            records += 1
    return records, iterations, 0
