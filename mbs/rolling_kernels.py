r"""Compiled time stepping of the wheelset linearised about steady rolling (:mod:`mbs.linear_rolling`).

The coordinates x = (r (3), φ (3), q (m), z (n_z)) obey the constant-coefficient equations
M ẍ + C ẋ + K x = f₀ + f_u(ψ) + Σₖ lₖ(ψ) gₖ, with block-diagonal M, C, K (rigid, elastic and
track blocks are coupled only through the point forces), f_u the rotating force of the mass
unbalance, and k point forces gₖ acting along rows lₖ (n,) that turn with the spin angle ψ: the
normal, longitudinal, lateral and spin rows of each wheel's contact, the spin-angle row of the
defects' radius slope, and the three directions of each journal's spring. Each law reads its
row's position uₖ = lₖ·x and velocity wₖ = lₖ·ẋ + l̃ₖ·x + w₀ₖ (l̃ the convective velocity of an
elastic displacement carried round by the spin).

A generalized-α step (the same scheme and coefficients as :mod:`mbs.integrator`) makes the step's
acceleration A = S⁻¹ (f − C V₀ − K X₀) + Σₖ S⁻¹lₖ gₖ with the constant S = M + hγ C + h²β' K,
so the unknowns reduce to the k point forces, u = u₀ + h²β' Z g and w = w₀ + (hγ Z + h²β' Z̃) g
with Z = L S⁻¹ Lᵀ, Z̃ = L̃ S⁻¹ Lᵀ; Newton solves g = Φ(u(g), w(g)) for those k unknowns only.
Nothing is left out of that solve: the step is the exact generalized-α step of the linear model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: rows per wheel (normal, longitudinal, lateral, spin) and per journal (x, y, z)
ROWS_PER_CONTACT = 4
ROWS_PER_JOURNAL = 3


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
    with G the shear modulus and a₁b₁ the semi-axes' product at 1 N (a b grows as N^(2/3)). dT/dN
    by a central difference (the law is a few flops)."""
    T = np.zeros(3)
    dT = np.zeros((3, 3))
    dN = np.zeros(3)
    if load <= 0.0:
        return T, dT, dN
    for sign in (1.0, -1.0, 0.0):
        N = load * (1.0 + 1e-6 * sign)
        shear_ab = creep[0] * N ** (2.0 / 3.0)  # G a b
        area = shear_ab / creep[6]  # a b
        f11 = shear_ab * creep[1]
        f22 = shear_ab * creep[2]
        f23 = shear_ab * np.sqrt(area) * creep[3]
        f33 = shear_ab * area * creep[4]
        lin0 = -f11 * xi[0]
        lin1 = -f22 * xi[1] - f23 * xi[2]
        lin2 = f23 * xi[1] - f33 * xi[2]
        resultant = np.hypot(lin0, lin1)
        limit = creep[5] * N
        u = resultant / limit
        if u < 1e-12:
            eps, deps = 1.0, 0.0
        else:
            if u < 3.0:
                g = limit * (u - u * u / 3.0 + u ** 3 / 27.0)
                dg = 1.0 - 2.0 * u / 3.0 + u * u / 9.0
            else:
                g, dg = limit, 0.0
            eps = g / resultant
            deps = (dg - eps) / resultant
        if sign != 0.0:
            dN[0] += sign * eps * lin0
            dN[1] += sign * eps * lin1
            dN[2] += sign * eps * lin2
            continue
        T[0], T[1], T[2] = eps * lin0, eps * lin1, eps * lin2
        Kd = np.array([[-f11, 0.0, 0.0], [0.0, -f22, -f23], [0.0, f23, -f33]])  # d(linear)/dξ
        if u >= 1e-12:
            dres = (lin0 * Kd[0] + lin1 * Kd[1]) / resultant
        else:
            dres = np.zeros(3)
        lin = np.array([lin0, lin1, lin2])
        for a in range(3):
            for b in range(3):
                dT[a, b] = eps * Kd[a, b] + lin[a] * deps * dres[b]
    for a in range(3):
        dN[a] /= 2e-6 * load
    return T, dT, dN


@njit(cache=True)
def _ring_weights(theta_nodes, theta):
    """(a, b, w_a, w_b): the two ring nodes around θ, linear in angle, periodic (as in
    :func:`mbs.contact._ring_interpolation`)."""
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
def build_rows(psi, omega, m, n, e0, ring_theta, ring_shapes, ring_solved, ring_geometry, rail_index,
               journal_shapes, journal_solved, journal_points, rigid_solved):
    """The rows at spin angle ψ: L (k, n), L̃ (k, n), Y = (S⁻¹ Lᵀ)ᵀ (k, n), w₀ (k,), the contact
    angles θ_c (wheels,) and the journals' inertial lever X (journals, 3).

    ``e0`` is the first elastic coordinate (6); ``ring_solved`` (wheels, r, 3, n) and
    ``journal_solved`` (journals, 3, n) hold S⁻¹ of the elastic parts of the body-frame component
    rows, ``rigid_solved`` (n, n) is S⁻ᵀ: its row i is S⁻¹ eᵢ (rows of r, φ and the track give the
    rigid parts);
    ``ring_geometry`` (wheels, 2) the ring's (y, R)."""
    nc = ring_theta.shape[0]
    nj = journal_shapes.shape[0]
    k = ROWS_PER_CONTACT * nc + 1 + ROWS_PER_JOURNAL * nj
    L = np.zeros((k, n))
    Lt = np.zeros((k, n))
    Y = np.zeros((k, n))
    w0 = np.zeros(k)
    c, s = np.cos(psi), np.sin(psi)
    thetas = np.zeros(nc)
    for ci in range(nc):
        theta = _wrap(np.pi - psi)
        thetas[ci] = theta
        a, b, wa, wb = _ring_weights(ring_theta[ci], theta)
        y, R = ring_geometry[ci, 0], ring_geometry[ci, 1]
        base = ROWS_PER_CONTACT * ci
        rn, rx, ry, rs = base, base + 1, base + 2, base + 3
        # elastic parts: (A Φ_c)_x = c Φx + s Φz, (A Φ_c)_y = Φy, (A Φ_c)_z = −s Φx + c Φz
        for j in range(m):
            px = wa * ring_shapes[ci, a, 0, j] + wb * ring_shapes[ci, b, 0, j]
            py = wa * ring_shapes[ci, a, 1, j] + wb * ring_shapes[ci, b, 1, j]
            pz = wa * ring_shapes[ci, a, 2, j] + wb * ring_shapes[ci, b, 2, j]
            L[rx, e0 + j] = c * px + s * pz
            L[ry, e0 + j] = py
            L[rn, e0 + j] = -s * px + c * pz
            # convective velocity Ω e_y × (A Φ q): x gets Ω (AΦq)_z
            Lt[rx, e0 + j] = omega * L[rn, e0 + j]
        for j in range(n):
            sx = wa * ring_solved[ci, a, 0, j] + wb * ring_solved[ci, b, 0, j]
            sy = wa * ring_solved[ci, a, 1, j] + wb * ring_solved[ci, b, 1, j]
            sz = wa * ring_solved[ci, a, 2, j] + wb * ring_solved[ci, b, 2, j]
            Y[rx, j] = c * sx + s * sz
            Y[ry, j] = sy
            Y[rn, j] = -s * sx + c * sz
        # rigid parts, lever X = (0, y, −R): δp = δr + φ × X
        L[rn, 2] = 1.0
        L[rn, 3] = y
        L[rx, 0] = 1.0
        L[rx, 4] = -R
        L[rx, 5] = -y
        L[ry, 1] = 1.0
        L[ry, 3] = R
        L[rs, 5] = 1.0  # the spin creepage reads the yaw rate ...
        Lt[rs, 3] = omega  # ... and the spin axis tilted by the roll
        w0[rx] = -omega * R  # Ω e_y × X
        if rail_index[ci] >= 0:
            L[rn, rail_index[ci]] = -1.0
        for row in (rn, rx, ry, rs):
            for col in range(6):
                if L[row, col] != 0.0:
                    for j in range(n):
                        Y[row, j] += L[row, col] * rigid_solved[col, j]
        if rail_index[ci] >= 0:
            for j in range(n):
                Y[rn, j] -= rigid_solved[rail_index[ci], j]
    # the defects' row: the spin-angle perturbation φ_y
    rp = ROWS_PER_CONTACT * nc
    L[rp, 4] = 1.0
    for j in range(n):
        Y[rp, j] = rigid_solved[4, j]
    levers = np.zeros((nj, 3))
    for ji in range(nj):
        X = np.array([c * journal_points[ji, 0] + s * journal_points[ji, 2], journal_points[ji, 1],
                      -s * journal_points[ji, 0] + c * journal_points[ji, 2]])
        levers[ji] = X
        # −X̃ rows: (φ × X)_x = X_z φ_y − X_y φ_z, (φ × X)_y = −X_z φ_x + X_x φ_z, (φ × X)_z = X_y φ_x − X_x φ_y
        rot = np.array([[0.0, X[2], -X[1]], [-X[2], 0.0, X[0]], [X[1], -X[0], 0.0]])
        base = rp + 1 + ROWS_PER_JOURNAL * ji
        for comp in range(3):
            row = base + comp
            L[row, comp] = 1.0
            for a in range(3):
                L[row, 3 + a] = rot[comp, a]
        for j in range(m):
            px, py, pz = journal_shapes[ji, 0, j], journal_shapes[ji, 1, j], journal_shapes[ji, 2, j]
            ax = c * px + s * pz
            az = -s * px + c * pz
            L[base, e0 + j] = ax
            L[base + 1, e0 + j] = py
            L[base + 2, e0 + j] = az
            Lt[base, e0 + j] = omega * az
            Lt[base + 2, e0 + j] = -omega * ax
        for j in range(n):
            sx, sy, sz = journal_solved[ji, 0, j], journal_solved[ji, 1, j], journal_solved[ji, 2, j]
            Y[base, j] = c * sx + s * sz
            Y[base + 1, j] = sy
            Y[base + 2, j] = -s * sx + c * sz
        for comp in range(3):
            row = base + comp
            for col in range(6):
                if L[row, col] != 0.0:
                    for j in range(n):
                        Y[row, j] += L[row, col] * rigid_solved[col, j]
        # Ω e_y × X
        w0[base] = omega * X[2]
        w0[base + 2] = -omega * X[0]
    return L, Lt, Y, w0, thetas, levers


@njit(cache=True)
def point_laws(u, w, t, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
               speed, journal, journal_levers, anchor_velocity):
    """The point forces g (k,) of the rows' positions u and velocities w, their derivatives
    Φ_u, Φ_w (k, k), and the readings: per wheel (N, δ, θ_c, x, ξx, ξy, φ, Fx, Fy, Mz).

    contact (wheels, 3): C_H, has-defect flag, has-irregularity flag; irr_grid (wheels, 2): start,
    spacing; creep (wheels, 7) see :func:`creep_forces`; journal (journals, 4, 3): stiffness,
    damping, anchor at t = 0, preload."""
    nc = contact.shape[0]
    nj = journal.shape[0]
    k = u.size
    g = np.zeros(k)
    Gu = np.zeros((k, k))
    Gw = np.zeros((k, k))
    readings = np.zeros((nc, 10))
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
        # dN/du over the rows it reads: the normal row, the longitudinal (irregularity) and φ_y (defect)
        dN = np.zeros(k)
        dN[rn] = -stiff
        dN[rx] = stiff * deta
        dN[rp] = -stiff * dr_dtheta
        g[rn] = N
        g[rx] = -N * deta
        g[rp] += N * dr_dtheta
        for col in range(k):
            Gu[rn, col] = dN[col]
            Gu[rx, col] = -deta * dN[col]
            Gu[rp, col] += dr_dtheta * dN[col]
        xi = np.array([w[rx], w[ry], w[rs]]) / speed if creep_on else np.zeros(3)
        T = np.zeros(3)
        if creep_on and N > 0.0:
            T, dT, dTdN = creep_forces(N, xi, creep[ci])
            rows = (rx, ry, rs)
            for a in range(3):
                g[rows[a]] += T[a]
                for col in range(k):
                    Gu[rows[a], col] += dTdN[a] * dN[col]
                for b in range(3):
                    Gw[rows[a], rows[b]] += dT[a, b] / speed
        readings[ci, 0] = N
        readings[ci, 1] = delta
        readings[ci, 2] = theta
        readings[ci, 3] = u[rx]
        if N > 0.0:  # as the full model: no creepages where the wheel is off the rail
            readings[ci, 4:7] = xi
            readings[ci, 7:10] = T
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
    return g, Gu, Gw, readings


@njit(cache=True, fastmath=True)
def _dot_rows(A, B):
    """A Bᵀ for row-major A (k, n), B (k', n); rows of A that are zero are skipped."""
    out = np.zeros((A.shape[0], B.shape[0]))
    for i in range(A.shape[0]):
        empty = True
        for p in range(A.shape[1]):
            if A[i, p] != 0.0:
                empty = False
                break
        if empty:
            continue
        for j in range(B.shape[0]):
            acc = 0.0
            for p in range(A.shape[1]):
                acc += A[i, p] * B[j, p]
            out[i, j] = acc
    return out


@njit(cache=True, fastmath=True)
def _matvec(A, x, out, accumulate):
    """out (+)= A x with loops: the BLAS call costs more than the product at these sizes."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = out[i] + acc if accumulate else acc


@njit(cache=True)
def _solve_small(J, b):
    """x with J x = b, Gaussian elimination with partial pivoting, J and b overwritten."""
    k = b.size
    for col in range(k):
        pivot = col
        for row in range(col + 1, k):
            if abs(J[row, col]) > abs(J[pivot, col]):
                pivot = row
        if J[pivot, col] == 0.0:
            return b, False
        if pivot != col:
            for j in range(k):
                J[col, j], J[pivot, j] = J[pivot, j], J[col, j]
            b[col], b[pivot] = b[pivot], b[col]
        for row in range(col + 1, k):
            f = J[row, col] / J[col, col]
            if f != 0.0:
                for j in range(col, k):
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
            solved_force, solved_damping, solved_stiffness, unbalance_solved,
            ring_theta, ring_shapes, ring_solved, ring_geometry, rail_index, journal_shapes, journal_solved,
            journal_points, rigid_solved, contact, defect_v, defect_d, irr_v, irr_d, irr_grid, creep, creep_on,
            speed, journal, anchor_velocity, rtol, max_iter,
            out_t, out_x, out_v, out_contact, out_journal, peak):
    """Advance ``n_steps`` steps of h (s) from t = first_step h, in place on x, v, v̇, a and g; record every
    ``record_every``-th step into the out arrays (from row 0). Returns (records, Newton
    iterations, status): status 0, or the step (1-based) whose Newton iteration failed."""
    am, af, beta, gamma = coefficients[0], coefficients[1], coefficients[2], coefficients[3]
    n = x.size
    ratio = (1 - af) / (1 - am)
    cx = h * h * beta * ratio
    cv = h * gamma
    e0 = 6
    records = 0
    iterations = 0
    nc = ring_theta.shape[0]
    nj = journal_shapes.shape[0]
    for step in range(1, n_steps + 1):
        t = (first_step + step) * h  # as the full model's t: a count of steps times h
        base_a = (af * vdot - am * accel) / (1 - am)
        X0 = x + h * v + h * h * (0.5 - beta) * accel + h * h * beta * base_a
        V0 = v + h * (1 - gamma) * accel
        # A0 = S⁻¹ (f₀ + f_u − C V₀ − K X₀)
        psi_nominal = psi0 + omega * t
        psi = psi_nominal + X0[4]
        A0 = np.empty(n)
        _matvec(solved_damping, V0, A0, False)
        tmp = np.empty(n)
        _matvec(solved_stiffness, X0, tmp, False)
        for j in range(n):
            A0[j] = solved_force[j] - A0[j] - tmp[j]
        cu, su = np.cos(psi), np.sin(psi)
        # the unbalance m e Ω² turning with the body: Ω² A c_radial
        for j in range(n):
            A0[j] += cu * unbalance_solved[0, j] + su * unbalance_solved[1, j]
        L, Lt, Y, w_const, thetas, levers = build_rows(psi, omega, m, n, e0, ring_theta, ring_shapes, ring_solved,
                                                       ring_geometry, rail_index, journal_shapes, journal_solved,
                                                       journal_points, rigid_solved)
        k = L.shape[0]
        Z = _dot_rows(L, Y)
        Zt = _dot_rows(Lt, Y)
        LX0, LA0, LV0, LtX0, LtA0 = np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k)
        _matvec(L, X0, LX0, False)
        _matvec(L, A0, LA0, False)
        _matvec(L, V0, LV0, False)
        _matvec(Lt, X0, LtX0, False)
        _matvec(Lt, A0, LtA0, False)
        u0 = LX0 + cx * LA0
        wv0 = LV0 + LtX0 + w_const + cv * LA0 + cx * LtA0
        Zu = cx * Z
        Zw = cv * Z + cx * Zt
        converged = False
        u, w = np.empty(k), np.empty(k)
        for it in range(max_iter):
            iterations += 1
            u[:] = u0
            w[:] = wv0
            _matvec(Zu, g, u, True)
            _matvec(Zw, g, w, True)
            law, Gu, Gw, readings = point_laws(u, w, t, psi_nominal, contact, defect_v, defect_d, irr_v, irr_d,
                                               irr_grid, creep, creep_on, speed, journal, levers, anchor_velocity)
            # J = I − Φ_u Zu − Φ_w Zw, over the few non-zero law derivatives
            J = np.zeros((k, k))
            for i in range(k):
                J[i, i] = 1.0
                for p in range(k):
                    a, b = Gu[i, p], Gw[i, p]
                    if a != 0.0:
                        for j in range(k):
                            J[i, j] -= a * Zu[p, j]
                    if b != 0.0:
                        for j in range(k):
                            J[i, j] -= b * Zw[p, j]
            dg, ok_solve = _solve_small(J, law - g)
            if not ok_solve:
                return records, iterations, step
            g += dg
            scale = 0.0
            for i in range(k):
                scale = max(scale, abs(g[i]))
            ok = True
            for i in range(k):
                if abs(dg[i]) > rtol * (abs(g[i]) + 1e-3 * scale) + 1e-9:
                    ok = False
            if ok:
                converged = True
                break
        if not converged:
            return records, iterations, step
        A = A0.copy()
        for i in range(k):
            if g[i] != 0.0:
                for j in range(n):
                    A[j] += g[i] * Y[i, j]
        a_new = base_a + ratio * A
        x[:] = X0 + cx * A
        v[:] = V0 + cv * A
        vdot[:] = A
        accel[:] = a_new
        # the readings of the last iteration stand for the converged step (within the Newton tolerance)
        for ci in range(nc):
            peak[ci] = max(peak[ci], readings[ci, 0])
        if step % record_every == 0:
            out_t[records] = t
            out_x[records] = x
            out_v[records] = v
            out_contact[records] = readings
            rp = ROWS_PER_CONTACT * nc
            for ji in range(nj):
                for comp in range(3):
                    out_journal[records, ji, comp] = law[rp + 1 + 3 * ji + comp]
            records += 1
    return records, iterations, 0
