"""Equations of motion of the payload-cable-quadrotor system (section II of the paper, in ENU).

Rederived in the project's convention (docs/design.md, "Dynamics and control"):
q_i points from attach point i to UAV i, xi_i = xi_0 + R_0 rho_i + l_i q_i,
thrust u_i = f_i R_i e3 (up), gravity -g e3, tension T_i >= 0 pulls the payload
along +q_i and the UAV along -q_i. With z = [a_0; dOmega_0] (world linear,
body angular acceleration of the payload) and k_i = [q_i; rho_i x R_0^T q_i],

    T_i = b_i - m_i k_i^T z,
    b_i = q_i^T (u_i + Delta_i - m_i g e3) + m_i l_i |omega_i|^2 - m_i q_i^T R_0 hat(Omega_0)^2 rho_i,

and the payload's translation and rotation form one symmetric positive
definite 6 x 6 system

    (diag(m_0 I, J_0) + sum_i m_i k_i k_i^T) z
        = [-m_0 g e3 + Delta_0; -Omega_0 x J_0 Omega_0 + Delta_R0] + sum_i b_i k_i.

Each cable: l_i domega_i = q_i x (u_i / m_i + Delta_i / m_i - g e3 - a_i), a_i the
attach point's acceleration; dq_i = omega_i x q_i. Each UAV: dR_i = R_i hat(Omega_i),
J_i dOmega_i = M_i + Delta_Ri - Omega_i x J_i Omega_i. These are the paper's
equations of motion of section II (unlabelled there) with our signs.
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.compiled import njit

from .layout import CABLE_SIZE, PAYLOAD_SIZE


@njit(cache=True, fastmath=False)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _solve_spd6(a, b, out):
    """Solve a z = b for a 6x6 symmetric positive definite a (Cholesky, in place on a copy)."""
    n = 6
    lo = np.zeros((6, 6))
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= lo[j, k] * lo[j, k]
        d = np.sqrt(s)
        lo[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= lo[i, k] * lo[j, k]
            lo[i, j] = s / d
    y = np.zeros(6)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lo[i, k] * y[k]
        y[i] = s / lo[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= lo[k, i] * out[k]
        out[i] = s / lo[i, i]


@njit(cache=True)
def derivative(y, dy, tensions, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri):
    """Write dy/dt into dy and the cable tensions T_i into tensions (section II, ENU form)."""
    n = m.shape[0]
    r0 = y[6:15]
    w0x, w0y, w0z = y[15], y[16], y[17]
    a6 = np.zeros((6, 6))
    rhs = np.zeros(6)
    for r in range(3):
        a6[r, r] = m0
        for c in range(3):
            a6[3 + r, 3 + c] = j0[r, c]
    jw0 = j0[:, 0] * w0x + j0[:, 1] * w0y + j0[:, 2] * w0z
    gx, gy, gz = _cross(w0x, w0y, w0z, jw0[0], jw0[1], jw0[2])
    rhs[0] = d0[0]
    rhs[1] = d0[1]
    rhs[2] = -m0 * g + d0[2]
    rhs[3] = -gx + dr0[0]
    rhs[4] = -gy + dr0[1]
    rhs[5] = -gz + dr0[2]
    ks = np.zeros((n, 6))
    bs = np.zeros(n)
    forces = np.zeros((n, 3))  # u_i + Delta_i, world
    cen = np.zeros((n, 3))  # R_0 hat(Omega_0)^2 rho_i, world
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        qx, qy, qz = y[o], y[o + 1], y[o + 2]
        wx, wy, wz = y[o + 3], y[o + 4], y[o + 5]
        # thrust along the UAV's body z axis (third column of R_i), plus disturbance
        ux = f[i] * y[o + 6 + 2] + dxi[i, 0]
        uy = f[i] * y[o + 6 + 5] + dxi[i, 1]
        uz = f[i] * y[o + 6 + 8] + dxi[i, 2]
        forces[i, 0], forces[i, 1], forces[i, 2] = ux, uy, uz
        # centripetal acceleration of the attach point: R_0 (Omega_0 x (Omega_0 x rho_i))
        c1 = _cross(w0x, w0y, w0z, rho[i, 0], rho[i, 1], rho[i, 2])
        c2 = _cross(w0x, w0y, w0z, c1[0], c1[1], c1[2])
        for r in range(3):
            cen[i, r] = r0[3 * r] * c2[0] + r0[3 * r + 1] * c2[1] + r0[3 * r + 2] * c2[2]
        # s = R_0^T q (body), arm = rho x s
        sx = r0[0] * qx + r0[3] * qy + r0[6] * qz
        sy = r0[1] * qx + r0[4] * qy + r0[7] * qz
        sz = r0[2] * qx + r0[5] * qy + r0[8] * qz
        kx, ky, kz = _cross(rho[i, 0], rho[i, 1], rho[i, 2], sx, sy, sz)
        ks[i, 0], ks[i, 1], ks[i, 2], ks[i, 3], ks[i, 4], ks[i, 5] = qx, qy, qz, kx, ky, kz
        bs[i] = (qx * ux + qy * uy + qz * (uz - m[i] * g) + m[i] * l[i] * (wx * wx + wy * wy + wz * wz)
                 - m[i] * (qx * cen[i, 0] + qy * cen[i, 1] + qz * cen[i, 2]))
        for r in range(6):
            rhs[r] += bs[i] * ks[i, r]
            for c in range(6):
                a6[r, c] += m[i] * ks[i, r] * ks[i, c]
    z = np.zeros(6)
    _solve_spd6(a6, rhs, z)
    # payload
    dy[0], dy[1], dy[2] = y[3], y[4], y[5]
    dy[3], dy[4], dy[5] = z[0], z[1], z[2]
    _rot_rate(y, 6, w0x, w0y, w0z, dy)
    dy[15], dy[16], dy[17] = z[3], z[4], z[5]
    # R_0 (dOmega_0 x rho_i) needs dOmega_0 (body)
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        tensions[i] = bs[i] - m[i] * (ks[i, 0] * z[0] + ks[i, 1] * z[1] + ks[i, 2] * z[2]
                                      + ks[i, 3] * z[3] + ks[i, 4] * z[4] + ks[i, 5] * z[5])
        qx, qy, qz = y[o], y[o + 1], y[o + 2]
        wx, wy, wz = y[o + 3], y[o + 4], y[o + 5]
        e = _cross(z[3], z[4], z[5], rho[i, 0], rho[i, 1], rho[i, 2])
        # specific force on the UAV minus the attach point's acceleration, world
        hx = forces[i, 0] / m[i] - z[0] - (r0[0] * e[0] + r0[1] * e[1] + r0[2] * e[2]) - cen[i, 0]
        hy = forces[i, 1] / m[i] - z[1] - (r0[3] * e[0] + r0[4] * e[1] + r0[5] * e[2]) - cen[i, 1]
        hz = forces[i, 2] / m[i] - g - z[2] - (r0[6] * e[0] + r0[7] * e[1] + r0[8] * e[2]) - cen[i, 2]
        dqx, dqy, dqz = _cross(wx, wy, wz, qx, qy, qz)
        dy[o], dy[o + 1], dy[o + 2] = dqx, dqy, dqz
        c = _cross(qx, qy, qz, hx, hy, hz)
        dy[o + 3], dy[o + 4], dy[o + 5] = c[0] / l[i], c[1] / l[i], c[2] / l[i]
        # UAV attitude
        ox, oy, oz = y[o + 15], y[o + 16], y[o + 17]
        _rot_rate(y, o + 6, ox, oy, oz, dy)
        jo0 = j[i, 0, 0] * ox + j[i, 0, 1] * oy + j[i, 0, 2] * oz
        jo1 = j[i, 1, 0] * ox + j[i, 1, 1] * oy + j[i, 1, 2] * oz
        jo2 = j[i, 2, 0] * ox + j[i, 2, 1] * oy + j[i, 2, 2] * oz
        gyr = _cross(ox, oy, oz, jo0, jo1, jo2)
        t0 = moments[i, 0] + dri[i, 0] - gyr[0]
        t1 = moments[i, 1] + dri[i, 1] - gyr[1]
        t2 = moments[i, 2] + dri[i, 2] - gyr[2]
        for r in range(3):
            dy[o + 15 + r] = jinv[i, r, 0] * t0 + jinv[i, r, 1] * t1 + jinv[i, r, 2] * t2


@njit(cache=True)
def _rot_rate(y, o, wx, wy, wz, dy):
    """dR = R hat(w) for the row-major 3x3 block of y starting at o."""
    for r in range(3):
        a, b, c = y[o + 3 * r], y[o + 3 * r + 1], y[o + 3 * r + 2]
        # row of R times hat(w): [b wz - c wy, c wx - a wz, a wy - b wx]
        dy[o + 3 * r] = b * wz - c * wy
        dy[o + 3 * r + 1] = c * wx - a * wz
        dy[o + 3 * r + 2] = a * wy - b * wx
