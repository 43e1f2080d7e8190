"""Each UAV's attitude loop: tracks a commanded attitude and collective thrust (SET_ATTITUDE_TARGET).

The geometric SO(3) controller of Lee, Leok and McClamroch (2010), with gains
scaled by the vehicle inertia so that one pair (k_R, k_Omega) suits every airframe:

    e_R = vee(R_d^T R - R^T R_d) / 2,  e_Omega = Omega - R^T R_d Omega_d,
    M = J (-k_R e_R - k_Omega e_Omega) + Omega x J Omega - J (hat(Omega) R^T R_d Omega_d).

The commanded body rate Omega_d is optional feed-forward (zero when SET_ATTITUDE_TARGET
ignores rates). The collective thrust is passed through; the dynamics saturate it.
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.compiled import njit
from cable_lift_common.so3 import Array
from cable_lift_common.vec_kernels import cross3, mat_vec3


@njit(cache=True)
def attitude_moments(r, omega, r_d, omega_d, j, k_r, k_w, out):
    """Write M_i (n, 3) for attitudes r (n, 3, 3), rates omega (n, 3), targets r_d and omega_d."""
    e = np.empty((3, 3))
    for i in range(r.shape[0]):
        ri, rdi = r[i], r_d[i]
        for a in range(3):
            for b in range(3):
                e[a, b] = rdi[0, a] * ri[0, b] + rdi[1, a] * ri[1, b] + rdi[2, a] * ri[2, b]  # R_d^T R
        er = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
        wd_world = mat_vec3(rdi, omega_d[i])
        wd = np.array([ri[0, 0] * wd_world[0] + ri[1, 0] * wd_world[1] + ri[2, 0] * wd_world[2],
                       ri[0, 1] * wd_world[0] + ri[1, 1] * wd_world[1] + ri[2, 1] * wd_world[2],
                       ri[0, 2] * wd_world[0] + ri[1, 2] * wd_world[1] + ri[2, 2] * wd_world[2]])  # R^T R_d Omega_d
        w = omega[i]
        acc = -k_r * er - k_w * (w - wd) - cross3(w, wd)
        out[i] = mat_vec3(j[i], acc) + cross3(w, mat_vec3(j[i], w))


class AttitudeAutopilot:
    """Attitude loops of k vehicles (k = 1 in a per-vehicle process), holding the latest target."""

    def __init__(self, inertias: Array, k_r: float, k_omega: float, rate_hz: float) -> None:
        self.inertias = np.ascontiguousarray(inertias, dtype=float).reshape(-1, 3, 3)
        k = self.inertias.shape[0]
        self.k_r = float(k_r)
        self.k_omega = float(k_omega)
        self.rate_hz = float(rate_hz)
        self.target_rotation = np.tile(np.eye(3), (k, 1, 1))
        self.target_rates = np.zeros((k, 3))
        self.thrust = np.zeros(k)
        self._moments = np.zeros((k, 3))

    def set_target(self, rotations: Array, thrusts: Array, body_rates: Array | None = None) -> None:
        """Latch a new SET_ATTITUDE_TARGET per vehicle: R_d (k, 3, 3) FLU->ENU, thrust (k,) N, rates (k, 3)."""
        self.target_rotation = np.ascontiguousarray(rotations, dtype=float).reshape(-1, 3, 3)
        self.thrust = np.asarray(thrusts, dtype=float).reshape(-1)
        rates = np.zeros_like(self.target_rates) if body_rates is None else body_rates
        self.target_rates = np.ascontiguousarray(rates, dtype=float).reshape(-1, 3)

    def update(self, rotations: Array, body_rates: Array) -> tuple[Array, Array]:
        """One loop tick: (thrust (k,), moments M (k, 3)) from measured attitude and body rates."""
        attitude_moments(np.ascontiguousarray(rotations, dtype=float), np.ascontiguousarray(body_rates, dtype=float),
                         self.target_rotation, self.target_rates, self.inertias, self.k_r, self.k_omega,
                         self._moments)
        return self.thrust, self._moments
