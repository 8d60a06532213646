r"""Compiled time stepping of the wheelset linearised about steady rolling (:mod:`mbs.linear_rolling`).

The coordinates x = (r (3), φ (3), q (m), z (n_z)) obey the constant-coefficient equations
M ẍ + C ẋ + K x = f₀ + f_u(ψ) + Σₖ aₖ(ψ) gₖ, with constant M, C, K (the rigid, elastic and track
blocks coupled only by the spin-rate Coriolis terms; everything that turns goes through the
point forces), f_u the rotating force of the mass unbalance, and k point forces gₖ along rows
that turn with the spin angle ψ: the
normal, longitudinal, lateral and spin rows of each wheel's contact, the spin-angle row of the
defects' radius slope, the three directions of each journal's spring, and four rows of the
Coriolis couplings of the elastic velocities with the roll and yaw rates (which turn with ψ
between the body frame of q and the inertial frame of φ). Each law reads its row's position
uₖ = lₖ·x and velocity wₖ = lₖ·ẋ + l̃ₖ·x + w₀ₖ (l̃ the convective velocity of an elastic
displacement carried round by the spin) and acts along lₖ, except the coupling rows, which read
along one vector and act along another (the force along aₖ: Σₖ aₖ gₖ).

A generalized-α step (the same scheme and coefficients as :mod:`mbs.integrator`) makes the step's
acceleration A = S⁻¹ (f − C V₀ − K X₀) + Σₖ S⁻¹aₖ gₖ with the constant S = M + hγ C + h²β' K,
so the unknowns reduce to the k point forces, u = u₀ + h²β' Z g and w = w₀ + (hγ Z + h²β' Z̃) g
with Z = L S⁻¹ Aᵀ, Z̃ = L̃ S⁻¹ Aᵀ (L, L̃, A the rows lₖ, l̃ₖ, aₖ); Newton solves
g = Φ(u(g), w(g)) for those k unknowns only.
Nothing is left out of that solve: the step is the exact generalized-α step of the linear model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: rows per wheel (normal, longitudinal, lateral, spin) and per journal (x, y, z)
ROWS_PER_CONTACT = 4
ROWS_PER_JOURNAL = 3
#: the Coriolis coupling rows: elastic velocities on the roll and yaw moments, and the roll and
#: yaw rates on the elastic coordinates
COUPLING_ROWS = 4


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
    and Elkins, as :meth:`mbs.creep.CreepLaw.forces`; creep = (G a₁b₁, C₁₁, C₂₂, C₂₃, C₃₃, μ, G)
    with G the shear modulus and a₁b₁ the semi-axes' product at 1 N (a b grows as N^(2/3)).

    With the linear forces ℓ = −K(N) ξ, their resultant F = |(ℓx, ℓy)|, u = F/(μN) and the
    saturation s(u) = u − u²/3 + u³/27 (1 from u = 3), T = ε ℓ with ε = s/u; f₁₁, f₂₂ grow as
    N^(2/3), f₂₃ as N and f₃₃ as N^(4/3), so dT/dN = ε dℓ/dN + ℓ (s′u − s)/u² du/dN."""
    T = np.zeros(3)
    dT = np.zeros((3, 3))
    dN = np.zeros(3)
    if load <= 0.0:
        return T, dT, dN
    shear_ab = creep[0] * load ** (2.0 / 3.0)  # G a b
    area = shear_ab / creep[6]  # a b
    f11 = shear_ab * creep[1]
    f22 = shear_ab * creep[2]
    f23 = shear_ab * np.sqrt(area) * creep[3]
    f33 = shear_ab * area * creep[4]
    l0 = -f11 * xi[0]
    l1 = -f22 * xi[1] - f23 * xi[2]
    l2 = f23 * xi[1] - f33 * xi[2]
    # dℓ/dN
    d0 = (2.0 / 3.0) * l0 / load
    d1 = (-(2.0 / 3.0) * f22 * xi[1] - f23 * xi[2]) / load
    d2 = (f23 * xi[1] - (4.0 / 3.0) * f33 * xi[2]) / load
    resultant = np.hypot(l0, l1)
    limit = creep[5] * load
    u = resultant / limit
    K = ((-f11, 0.0, 0.0), (0.0, -f22, -f23), (0.0, f23, -f33))  # dℓ/dξ
    if u < 1e-12:
        T[0], T[1], T[2] = l0, l1, l2
        for i in range(3):
            for j in range(3):
                dT[i, j] = K[i][j]
        dN[0], dN[1], dN[2] = d0, d1, d2
        return T, dT, dN
    if u < 3.0:
        sat = u - u * u / 3.0 + u ** 3 / 27.0
        slope = 1.0 - 2.0 * u / 3.0 + u * u / 9.0
    else:
        sat, slope = 1.0, 0.0
    eps = sat / u
    deps_du = (slope * u - sat) / (u * u)
    # ε by ξ: dε/dξ = dε/du du/dF dF/dξ, du/dF = 1/(μN)
    dF = np.array([(l0 * K[0][j] + l1 * K[1][j]) / resultant for j in range(3)])
    lin = (l0, l1, l2)
    for i in range(3):
        for j in range(3):
            dT[i, j] = eps * K[i][j] + lin[i] * deps_du * dF[j] / limit
    du_dN = ((l0 * d0 + l1 * d1) / resultant) / limit - u / load
    deriv = (d0, d1, d2)
    for i in range(3):
        T[i] = eps * lin[i]
        dN[i] = eps * deriv[i] + lin[i] * deps_du * du_dN
    return T, dT, dN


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
def piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index, journal_points):
    """The rows at spin angle ψ as combinations of pieces: (ids (a,), C (k, a), C̃ (k, a),
    C_apply (k, a), w₀ (k,), contact angles θ_c (wheels,), journals' inertial levers X (journals, 3)),
    with L = C Eᵀ (what the laws read), L̃ = C̃ Eᵀ and the directions the forces act along
    C_apply Eᵀ, over the active pieces' vectors E (n, a).

    Slots: 0-5 the unit vectors of r and φ, then one per wheel for its rail coordinate, then per
    wheel the body components x, y, z of the two ring nodes around θ_c, then per journal its
    three components, then the four coupling vectors (the roll and yaw rows of the elastic
    velocities' moment, and the elastic forces of a roll and a yaw rate, all in the body frame)."""
    nc = ring_theta.shape[0]
    r = ring_theta.shape[1]
    nj = journal_points.shape[0]
    k = ROWS_PER_CONTACT * nc + 1 + ROWS_PER_JOURNAL * nj + COUPLING_ROWS
    a = 6 + nc + 6 * nc + 3 * nj + COUPLING_ROWS
    rigid = 6 + nz
    ids = np.zeros(a, dtype=np.int64)
    C = np.zeros((k, a))
    Ct = np.zeros((k, a))
    w0 = np.zeros(k)
    c, s = np.cos(psi), np.sin(psi)
    for i in range(6):
        ids[i] = i
    thetas = np.zeros(nc)
    for ci in range(nc):
        theta = _wrap(np.pi - psi)
        thetas[ci] = theta
        na, nb, wa, wb = ring_weights(ring_theta[ci], theta)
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
    levers = np.zeros((nj, 3))
    for ji in range(nj):
        X = np.array([c * journal_points[ji, 0] + s * journal_points[ji, 2], journal_points[ji, 1],
                      -s * journal_points[ji, 0] + c * journal_points[ji, 2]])
        levers[ji] = X
        # (φ × X)_x = X_z φ_y − X_y φ_z, (φ × X)_y = −X_z φ_x + X_x φ_z, (φ × X)_z = X_y φ_x − X_x φ_y
        rot = np.array([[0.0, X[2], -X[1]], [-X[2], 0.0, X[0]], [X[1], -X[0], 0.0]])
        row = rp + 1 + 3 * ji
        slot = 6 + 7 * nc + 3 * ji
        for comp in range(3):
            ids[slot + comp] = rigid + nc * r * 3 + 3 * ji + comp
            C[row + comp, comp] = 1.0
            for b in range(3):
                C[row + comp, 3 + b] = rot[comp, b]
        C[row, slot] = c
        C[row, slot + 2] = s
        C[row + 1, slot + 1] = 1.0
        C[row + 2, slot] = -s
        C[row + 2, slot + 2] = c
        Ct[row, slot] = -omega * s
        Ct[row, slot + 2] = omega * c
        Ct[row + 2, slot] = -omega * c
        Ct[row + 2, slot + 2] = -omega * s
        w0[row] = omega * X[2]  # Ω e_y × X
        w0[row + 2] = -omega * X[0]
    Ca = C.copy()
    # the couplings: body-frame moments B q̇ (rows Bx, Bz) turn into inertial ones A B q̇, and the
    # elastic rows feel D ω_b with ω_b = Aᵀ φ̇; each as a force −(read) along its apply vector
    row = rp + 1 + 3 * nj
    slot = 6 + 7 * nc + 3 * nj
    for i in range(COUPLING_ROWS):
        ids[slot + i] = rigid + nc * r * 3 + 3 * nj + i
    for i in range(k - COUPLING_ROWS, k):
        for j in range(a):
            Ca[i, j] = 0.0
    C[row, slot], C[row, slot + 1] = c, s  # (A B q̇)_x = c Bx q̇ + s Bz q̇
    Ca[row, 3] = 1.0
    C[row + 1, slot], C[row + 1, slot + 1] = -s, c  # (A B q̇)_z
    Ca[row + 1, 5] = 1.0
    C[row + 2, 3], C[row + 2, 5] = c, -s  # ω_b,x = c φ̇x − s φ̇z
    Ca[row + 2, slot + 2] = 1.0
    C[row + 3, 3], C[row + 3, 5] = s, c  # ω_b,z = s φ̇x + c φ̇z
    Ca[row + 3, slot + 3] = 1.0
    return ids, C, Ct, Ca, w0, thetas, levers


@njit(cache=True, fastmath=True)
def piece_dots(ids, vector, m, nz, piece_shapes):
    """(a,) Eᵀ vector over the active pieces: rigid pieces read their coordinate, elastic ones
    dot their shape (piece_shapes (pieces − 6 − n_z, m)) with the elastic coordinates."""
    out = np.zeros(ids.size)
    rigid = 6 + nz
    for i in range(ids.size):
        p = ids[i]
        if p < 6:
            out[i] = vector[p]
        elif p < rigid:
            out[i] = vector[6 + m + p - 6]
        else:
            acc = 0.0
            for j in range(m):
                acc += piece_shapes[p - rigid, j] * vector[6 + j]
            out[i] = acc
    return out


@njit(cache=True)
def point_laws(u, w, t, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
               speed, journal, journal_levers, anchor_velocity, g, Gu, Gw, readings):
    """The point forces g (k,) of the rows' positions u and velocities w, their derivatives
    Φ_u, Φ_w (k, k), and the readings: per wheel (N, δ, θ_c, x, ξx, ξy, φ, Fx, Fy, Mz), written
    into the given arrays (a step calls this a few times: no allocation here).

    contact (wheels, 3): C_H, has-defect flag, has-irregularity flag; irr_grid (wheels, 2): start,
    spacing; creep (wheels, 7) see :func:`creep_forces`; journal (journals, 4, 3): stiffness,
    damping, anchor at t = 0, preload."""
    nc = contact.shape[0]
    nj = journal.shape[0]
    k = u.size
    g[:] = 0.0
    Gu[:] = 0.0
    Gw[:] = 0.0
    readings[:] = 0.0
    rp = ROWS_PER_CONTACT * nc
    for ci in range(nc):
        rn, rx, ry, rs = 4 * ci, 4 * ci + 1, 4 * ci + 2, 4 * ci + 3
        theta = _wrap(np.pi - psi_nominal - u[rp])
        dr, dr_dtheta = 0.0, 0.0
        if contact[ci, 1] > 0:
            dr, dr_dtheta = hermite(defect_v[ci], defect_d[ci], -np.pi, 2 * np.pi / defect_v.shape[1], theta, True)
        eta, deta = 0.0, 0.0
        if contact[ci, 2] > 0:
            eta, deta = hermite(irr_v[ci], irr_d[ci], irr_grid[ci, 0], irr_grid[ci, 1], u[rx], False)
        delta = eta + dr - u[rn]
        N, stiff = 0.0, 0.0
        if delta > 0.0:
            root = np.sqrt(delta)
            N = contact[ci, 0] * delta * root
            stiff = 1.5 * contact[ci, 0] * root
        # dN/du over the three rows it reads: the normal row, the longitudinal (irregularity)
        # and φ_y (defect)
        reads = (rn, rx, rp)
        dN = (-stiff, stiff * deta, -stiff * dr_dtheta)
        g[rn] = N
        g[rx] = -N * deta
        g[rp] += N * dr_dtheta
        for a in range(3):
            Gu[rn, reads[a]] += dN[a]
            Gu[rx, reads[a]] += -deta * dN[a]
            Gu[rp, reads[a]] += dr_dtheta * dN[a]
        readings[ci, 0] = N
        readings[ci, 1] = delta
        readings[ci, 2] = theta
        readings[ci, 3] = u[rx]
        if creep_on and N > 0.0:  # as the full model: no creepages where the wheel is off the rail
            xi = np.array([w[rx] / speed, w[ry] / speed, w[rs] / speed])
            T, dT, dTdN = creep_forces(N, xi, creep[ci])
            rows = (rx, ry, rs)
            for a in range(3):
                g[rows[a]] += T[a]
                for b in range(3):
                    Gu[rows[a], reads[b]] += dTdN[a] * dN[b]
                    Gw[rows[a], rows[b]] += dT[a, b] / speed
                readings[ci, 4 + a] = xi[a]
                readings[ci, 7 + a] = T[a]
    for ji in range(nj):
        base = rp + 1 + 3 * ji
        for comp in range(3):
            row = base + comp
            stiffness, damping = journal[ji, 0, comp], journal[ji, 1, comp]
            anchor = journal[ji, 2, comp] + anchor_velocity[comp] * t
            position = journal_levers[ji, comp] + u[row]
            g[row] = -stiffness * (position - anchor) - damping * (w[row] - anchor_velocity[comp]) + journal[ji, 3, comp]
            Gu[row, row] = -stiffness
            Gw[row, row] = -damping
    for row in range(rp + 1 + 3 * nj, k):  # the Coriolis couplings: a force −(what the row reads)
        g[row] = -w[row]
        Gw[row, row] = -1.0
    return g, Gu, Gw, readings


@njit(cache=True, fastmath=True)
def _matvec(A, x, out, accumulate):
    """out (+)= A x with loops: the BLAS call costs more than the product at these sizes."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = out[i] + acc if accumulate else acc


@njit(cache=True, fastmath=True)
def _solve_small(J, b):
    """x with J x = b by Gaussian elimination, J and b overwritten; (x, False) for a singular J.

    The Newton matrices here are the identity plus terms of order h γ (creep damping) and h² β'
    (contact stiffness) over the wheelset's masses, far below one, so no pivoting is needed;
    a pivot below 1e-3 of its row's largest entry is refused rather than trusted."""
    k = b.size
    for col in range(k):
        pivot = J[col, col]
        largest = 0.0
        for j in range(col, k):
            largest = max(largest, abs(J[col, j]))
        if not abs(pivot) > 1e-3 * largest:
            return b, False
        inverse = 1.0 / pivot
        for row in range(col + 1, k):
            f = J[row, col] * inverse
            if f != 0.0:
                for j in range(col + 1, k):
                    J[row, j] -= f * J[col, j]
                b[row] -= f * b[col]
    for row in range(k - 1, -1, -1):
        acc = b[row]
        for j in range(row + 1, k):
            acc -= J[row, j] * b[j]
        b[row] = acc / J[row, row]
    return b, True


@njit(cache=True)
def advance(n_steps, record_every, first_step, h, coefficients, x, v, vdot, accel, g, omega, psi0, m,
            solved_force, solved_damping, solved_stiffness, unbalance_solved, piece_shapes, piece_solved, piece_gram,
            ring_theta, ring_geometry, rail_index, journal_points, contact, defect_v, defect_d, irr_v, irr_d,
            irr_grid, creep, creep_on, speed, journal, anchor_velocity, rtol, max_iter,
            out_t, out_x, out_v, out_contact, out_journal, peak):
    """Advance ``n_steps`` steps of h (s) from t = first_step h, in place on x, v, v̇, a and g; record
    every ``record_every``-th step into the out arrays (from row 0). ``piece_solved`` (pieces, n)
    holds S⁻¹ E_p and ``piece_gram`` (pieces, pieces) E_pᵀ S⁻¹ E_q for every piece, so a step
    gathers what its active pieces need instead of forming S⁻¹ Lᵀ. Returns (records, Newton
    iterations, status): status 0, or the step (1-based) whose Newton iteration failed."""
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
    rp = ROWS_PER_CONTACT * nc
    k = rp + 1 + ROWS_PER_JOURNAL * nj + COUPLING_ROWS
    A0 = np.empty(n)
    tmp = np.empty(n)
    law, Gu, Gw = np.zeros(k), np.zeros((k, k)), np.zeros((k, k))
    readings = np.zeros((nc, 10))
    J = np.zeros((k, k))
    for step in range(1, n_steps + 1):
        t = (first_step + step) * h  # as the full model's t: a count of steps times h
        base_a = (af * vdot - am * accel) / (1 - am)
        X0 = x + h * v + h * h * (0.5 - beta) * accel + h * h * beta * base_a
        V0 = v + h * (1 - gamma) * accel
        psi_nominal = psi0 + omega * t
        psi = psi_nominal + X0[4]
        # A0 = S⁻¹ (f₀ + f_u − C V₀ − K X₀), f_u the unbalance Ω² A c_radial turning with the body
        _matvec(solved_damping, V0, A0, False)
        _matvec(solved_stiffness, X0, tmp, False)
        cu, su = np.cos(psi), np.sin(psi)
        for j in range(n):
            A0[j] = solved_force[j] - A0[j] - tmp[j] + cu * unbalance_solved[0, j] + su * unbalance_solved[1, j]
        ids, C, Ct, Ca, w_const, thetas, levers = piece_rows(psi, omega, nz, ring_theta, ring_geometry, rail_index,
                                                             journal_points)
        a = ids.size
        eX = piece_dots(ids, X0, m, nz, piece_shapes)
        eA = piece_dots(ids, A0, m, nz, piece_shapes)
        eV = piece_dots(ids, V0, m, nz, piece_shapes)
        # H = G_a C_applyᵀ over the active pieces, then Z = C H and Z̃ = C̃ H
        H = np.zeros((a, k))
        for col in range(k):
            for q in range(a):
                cq = Ca[col, q]
                if cq != 0.0:
                    for p in range(a):
                        H[p, col] += piece_gram[ids[p], ids[q]] * cq
        Zu = np.zeros((k, k))
        Zw = np.zeros((k, k))
        u0 = np.zeros(k)
        wv0 = np.zeros(k)
        for row in range(k):
            acc_x = acc_a = acc_v = acc_tx = acc_ta = 0.0
            for p in range(a):
                cp, ctp = C[row, p], Ct[row, p]
                if cp != 0.0:
                    acc_x += cp * eX[p]
                    acc_a += cp * eA[p]
                    acc_v += cp * eV[p]
                    for col in range(k):
                        Zu[row, col] += cp * H[p, col]
                if ctp != 0.0:
                    acc_tx += ctp * eX[p]
                    acc_ta += ctp * eA[p]
                    for col in range(k):
                        Zw[row, col] += ctp * H[p, col]
            u0[row] = acc_x + cx * acc_a
            wv0[row] = acc_v + acc_tx + w_const[row] + cv * acc_a + cx * acc_ta
        for row in range(k):
            for col in range(k):
                Zw[row, col] = cv * Zu[row, col] + cx * Zw[row, col]
                Zu[row, col] *= cx
        converged = False
        u, w = np.empty(k), np.empty(k)
        previous_size = 1.0
        for it in range(max_iter):
            iterations += 1
            u[:] = u0
            w[:] = wv0
            _matvec(Zu, g, u, True)
            _matvec(Zw, g, w, True)
            point_laws(u, w, t, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
                       speed, journal, levers, anchor_velocity, law, Gu, Gw, readings)
            # J = I − Φ_u Zu − Φ_w Zw, over the few non-zero law derivatives
            J[:] = 0.0
            for i in range(k):
                J[i, i] = 1.0
                for p in range(k):
                    du, dw = Gu[i, p], Gw[i, p]
                    if du != 0.0:
                        for j in range(k):
                            J[i, j] -= du * Zu[p, j]
                    if dw != 0.0:
                        for j in range(k):
                            J[i, j] -= dw * Zw[p, j]
            dg, ok_solve = _solve_small(J, law - g)
            if not ok_solve:
                return records, iterations, step
            g += dg
            scale = 0.0
            for i in range(k):
                scale = max(scale, abs(g[i]))
            # the error left after this correction: the correction itself on the first iteration;
            # then, from the observed contraction rate ρ = |δ_i| / |δ_(i-1)| (scaled maxima), the
            # estimate ρ/(1 − ρ) |δ_i| of the corrections still to come (as DASSL's Newton test)
            size = 0.0
            for i in range(k):
                size = max(size, abs(dg[i]) / (rtol * (abs(g[i]) + 1e-3 * scale) + 1e-9))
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
        # A = A0 + S⁻¹ (Σ aₖ gₖ) = A0 + Σ_p (C_applyᵀ g)_p S⁻¹ E_p
        for p in range(a):
            weight = 0.0
            for row in range(k):
                weight += Ca[row, p] * g[row]
            if weight != 0.0:
                for j in range(n):
                    A0[j] += weight * piece_solved[ids[p], j]
        for j in range(n):
            x[j] = X0[j] + cx * A0[j]
            v[j] = V0[j] + cv * A0[j]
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
            for ji in range(nj):
                for comp in range(3):
                    out_journal[records, ji, comp] = law[rp + 1 + 3 * ji + comp]
            records += 1
    return records, iterations, 0
