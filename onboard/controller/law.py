"""The control law of geometric.py as one compiled kernel (numba): the per-tick maths without Python overhead.

Same equations and order as documented in geometric.py; arrays in, arrays out.
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.compiled import njit
from cable_lift_common.vec_kernels import attitude_from_thrust_kernel, cross3


@njit(cache=True)
def cable_states_kernel(x0, v0, r0, w0, uav_x, uav_v, rho, q, omega):
    """q_i = (xi_i - xi_0 - R_0 rho_i) / |.|; omega_i = q_i x (tangent relative velocity / chord)."""
    for i in range(rho.shape[0]):
        rel = uav_x[i] - x0 - r0 @ rho[i]
        length = np.sqrt(rel @ rel)
        qi = rel / length
        dv = uav_v[i] - v0 - r0 @ cross3(w0, rho[i])
        dv = dv - (dv @ qi) * qi
        q[i] = qi
        omega[i] = cross3(qi, dv / length)


@njit(cache=True)
def cable_feedforward(mu, dmu, ddmu):
    """(q_d, dq_d, omega_d, domega_d) of q_d = mu / |mu| from mu and its first two time derivatives."""
    norm = np.sqrt(mu @ mu)
    qd = mu / norm
    dqd = (dmu - (qd @ dmu) * qd) / norm
    # d/dt of (I - q q^T) dmu / |mu|, with d|mu|/dt = q . dmu
    ddqd = ((ddmu - (qd @ ddmu) * qd) - (dqd @ dmu) * qd - (qd @ dmu) * dqd) / norm - (qd @ dmu) * dqd / norm
    wd = cross3(qd, dqd)
    dwd = cross3(qd, ddqd)
    return qd, dqd, wd, dwd


@njit(cache=True)
def control_kernel(x0, v0, r0, w0, uav_x, uav_v, e_int, sp_p, sp_v, sp_a, sp_j, sp_s, sp_r, sp_w, sp_dw, sp_forces,
                   m0, j0, rho, m, l, g, gains, use_planned, p_pinv, force_blocks, null_proj, heading,
                   rot_out, thrust_out, qd_out, mu_out, q_out, fd_out, md_out):
    """One controller tick: see geometric.py for the equations (steps 1 to 5)."""
    kx, kv, kr, kw0, kq, kw, ff = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], gains[6]
    n = rho.shape[0]
    omega = np.empty((n, 3))
    cable_states_kernel(x0, v0, r0, w0, uav_x, uav_v, rho, q_out, omega)
    e3 = np.array([0.0, 0.0, 1.0])
    # 1. payload loop
    fb = -kx * (x0 - sp_p) - kv * (v0 - sp_v) - gains[7] * e_int
    fb_norm = np.sqrt(fb @ fb)
    if fb_norm > gains[8]:  # saturate the feedback acceleration (large initial errors)
        fb = fb * (gains[8] / fb_norm)
    a_cmd = sp_a + fb
    f_d = m0 * (a_cmd + g * e3)
    rel = r0.T @ sp_r
    d = rel.T - rel  # R_d^T R_0 - R_0^T R_d
    e_r = 0.5 * np.array([d[2, 1], d[0, 2], d[1, 0]])
    w_d = rel @ sp_w
    dw_cmd = -kr * e_r - kw0 * (w0 - w_d) - cross3(w0, w_d) + rel @ sp_dw
    m_d = j0 @ dw_cmd + cross3(w0, j0 @ w0)
    # 2. allocation: minimum norm + null-space part of the planned forces (reference body frame)
    wrench = np.empty(6)
    wrench[:3] = r0.T @ f_d
    wrench[3:] = m_d
    fb = p_pinv @ wrench
    if use_planned:
        internal = np.empty(3 * n)
        for i in range(n):
            internal[3 * i:3 * i + 3] = sp_r.T @ sp_forces[i]
        fb = fb + null_proj @ internal
    for i in range(n):
        mu = r0 @ fb[3 * i:3 * i + 3]
        mu_out[i] = mu
        # 3. desired cable direction, with its rate and acceleration from the reference's jerk and snap
        # (feed-forward only: the force columns of the allocation applied to m_0 j_ref and m_0 s_ref)
        alloc = r0 @ force_blocks[i] @ r0.T
        qd, dqd, wd, dwd = cable_feedforward(mu, ff * m0 * (alloc @ sp_j), ff * m0 * (alloc @ sp_s))
        qd_out[i] = qd
        # 4. cable loop (Lee's S^2 tracking law: e_q = q_d x q, e_w = omega - (omega_d - (q . omega_d) q))
        qi = q_out[i]
        wi = omega[i]
        a_att = a_cmd + r0 @ (cross3(dw_cmd, rho[i]) + cross3(w0, cross3(w0, rho[i])))
        e_w = wi - (wd - (qi @ wd) * qi)
        alpha = -kq * cross3(qd, qi) - kw * e_w - (qi @ wd) * dqd + (dwd - (qi @ dwd) * qi)  # -hat(q)^2 domega_d
        alpha = alpha - (qi @ alpha) * qi  # keep it tangent at q_i
        alpha_norm = np.sqrt(alpha @ alpha)
        if alpha_norm > gains[9]:  # saturate the cable's commanded angular acceleration
            alpha = alpha * (gains[9] / alpha_norm)
        ml = m[i] * l[i]
        u = ((qi @ mu) - ml * (wi @ wi)) * qi + m[i] * (g * e3 + a_att) - ml * cross3(qi, alpha)
        # 5. desired attitude from the thrust vector
        thrust_out[i] = attitude_from_thrust_kernel(u, heading, rot_out[i])
    fd_out[:] = f_d
    md_out[:] = m_d
