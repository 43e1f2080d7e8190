"""Centralized geometric controller, one step: estimate + payload setpoint -> per-UAV attitude and thrust.

Structure (field notes section 5, after T. Lee, arXiv 1403.3684, rederived in ENU with
q_i from payload to UAV; docs/design.md "Dynamics and control"), computed in law.py:
1. payload PID + feed-forward: a_c = a_d - k_x e_x - k_v e_v - k_i int(e_x), F_d = m_0 (a_c + g e3) (world),
   the integral clamped per axis to integral_limit (anti-windup; it rejects steady wind), the feedback
   part's norm saturated at feedback_accel_max;
   e_R = vee(R_d^T R_0 - R_0^T R_d) / 2, dOmega_c = -k_R e_R - k_Omega e_Omega - hat(Omega_0) Omega_d
   + dOmega_d, M_d = J_0 dOmega_c + Omega_0 x J_0 Omega_0 (body);
2. allocation: P f = [R_0^T F_d; M_d], minimum norm plus the planned forces' null-space part; mu_i = R_0 f_i;
3. desired cable directions q_id = mu_i / |mu_i| (the cable pulls the payload along +q_i), with
   omega_id = q_id x dq_id and domega_id = q_id x ddq_id from dmu_i, ddmu_i = the allocation's force
   columns applied to m_0 j_ref and m_0 s_ref (reference jerk and snap: feed-forward only, the feedback
   part of mu_i is not differentiated);
4. cable S^2 loop: u_i = (q_i . mu_i - m_i l_i |omega_i|^2) q_i + m_i (g e3 + a_i) - m_i l_i q_i x alpha_i,
   a_i the commanded attach-point acceleration, alpha_i = -k_q e_q - k_w e_w - (q_i . omega_id) dq_id
   - hat(q_i)^2 domega_id with e_q = q_id x q_i, e_w = omega_i + hat(q_i)^2 omega_id (Lee's S^2 law); this
   makes T_i = q_i . mu_i (parallel part) and domega_i = alpha_i (perpendicular part) when a_i is met;
   |alpha_i| is saturated at cable_accel_max;
5. each UAV's desired attitude from its thrust vector (b3 = u_i / |u_i|, heading e1), thrust |u_i|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.params.controller import ControllerParams
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import Array
from cable_lift_common.system_model import GRAVITY, SystemParams
from cable_lift_common.thrust_attitude import HEADING

from .allocation import Allocation
from .estimate import SystemEstimate
from .law import control_kernel


@dataclass(frozen=True)
class ControlOutput:
    """Per-UAV commands (what SET_ATTITUDE_TARGET carries, in ENU/FLU) and the controller's internals."""

    rotations: Array  # (n, 3, 3) desired attitude R_id
    thrusts: Array  # (n,) collective thrust, N
    body_rates: Array  # (n, 3) body-rate feed-forward (zero: not used)
    cable_directions_desired: Array  # (n, 3) q_id
    cable_forces_desired: Array  # (n, 3) mu_i, world
    cable_directions: Array  # (n, 3) q_i as estimated
    force: Array  # (3,) F_d, world
    moment: Array  # (3,) M_d, body


def kernel_array(a: Array, dtype: type = float) -> Array:
    """`a` as the control kernel takes every array: float64, C-contiguous and writable. numba compiles one
    specialization per argument type, read-only included, so one read-only input (a constant attitude, say)
    would compile a second kernel in the middle of a flight (seconds on a cold cache: a lockstep stall)."""
    a = np.ascontiguousarray(a, dtype)
    return a if a.flags.writeable else a.copy()


class CentralizedController:
    """The onboard computer's controller for the whole system (one call per control tick)."""

    def __init__(self, system: SystemParams, params: ControllerParams, gravity: float = GRAVITY) -> None:
        self.system = system
        self.params = params
        self.gravity = float(gravity)
        self.allocation = Allocation(system.attach_points)
        self._rho = np.ascontiguousarray(system.attach_points, dtype=float)
        self._m = np.ascontiguousarray(system.uav_masses, dtype=float)
        self._l = np.ascontiguousarray(system.cable_lengths, dtype=float)
        self._j0 = np.ascontiguousarray(system.payload_inertia, dtype=float)
        self._gains = np.array([params.k_x, params.k_v, params.k_r, params.k_omega, params.k_q, params.k_w,
                                1.0 if params.cable_feedforward else 0.0, params.k_i, params.feedback_accel_max,
                                params.cable_accel_max])
        self.position_error_integral = np.zeros(3)
        # (n, 3, 3): how the payload force F_d (body) enters each cable force, for the cable feed-forward
        self._force_blocks = np.ascontiguousarray(self.allocation.p_pinv[:, :3].reshape(system.n, 3, 3))

    def step(self, est: SystemEstimate, sp: PayloadSetpoint) -> ControlOutput:
        """Desired attitude and thrust per UAV for this estimate and setpoint (advances the integral by 1 / rate)."""
        n = self.system.n
        lim = self.params.integral_limit
        e_int = np.clip(self.position_error_integral + (est.payload_position - sp.position) / self.params.rate_hz,
                        -lim, lim)
        self.position_error_integral = e_int
        rot, thrust = np.empty((n, 3, 3)), np.empty(n)
        q_d, mu, q = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        f_d, m_d = np.empty(3), np.empty(3)
        c = kernel_array
        control_kernel(c(est.payload_position, float), c(est.payload_velocity, float), c(est.payload_rotation, float),
                       c(est.payload_omega, float), c(est.uav_positions, float), c(est.uav_velocities, float), e_int,
                       c(sp.position, float), c(sp.velocity, float), c(sp.acceleration, float), c(sp.jerk, float),
                       c(sp.snap, float), c(sp.rotation, float),
                       c(sp.angular_velocity, float), c(sp.angular_acceleration, float), c(sp.cable_forces, float),
                       float(self.system.payload_mass), self._j0, self._rho, self._m, self._l, self.gravity,
                       self._gains, bool(self.params.use_planned_forces), self.allocation.p_pinv, self._force_blocks,
                       self.allocation.null_projector, HEADING, rot, thrust, q_d, mu, q, f_d, m_d)
        return ControlOutput(rot, thrust, np.zeros((n, 3)), q_d, mu, q, f_d, m_d)
