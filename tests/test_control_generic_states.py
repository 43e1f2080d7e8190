"""Control laws at generic states: tilted, yawed and spinning payload, rotating reference, off-axis UAV rates.

Every expected value is computed here in plain numpy from the equations the code cites (docs/design.md,
"Dynamics and control": **Controller** steps 1 to 5 and **Autopilot**; Lee, Leok, McClamroch 2010 for the
SO(3) law; T. Lee, arXiv 1403.3684, for the S^2 cable law), never with the helpers of the code under test, so
a force handed to the allocation in the world frame, a dropped feed-forward or gyroscopic term, or a sign flip
in a rotation error changes a result. The closed-loop case yaws the payload by 120 deg while it moves.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from cable_lift_common.analytic_reference import AnalyticReference, straight_toward
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.system_model import GRAVITY
from closed_loop.runner import run_closed_loop
from onboard.controller import CentralizedController, SystemEstimate
from sim_bridge.autopilot import AttitudeAutopilot

E1, E3 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------------------------------------------
# independent maths (plain numpy, written from the formulas)


def _skew(v: np.ndarray) -> np.ndarray:
    """The matrix of v x . (written out, not so3.hat)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _vee_antisym(m: np.ndarray) -> np.ndarray:
    """The vector of an antisymmetric matrix (its lower-triangle entries)."""
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def _rot(axis_angle: list[float]) -> np.ndarray:
    """exp(hat(v)) by its power series (not so3.exp_so3): the rotation by |v| about v."""
    k = _skew(np.asarray(axis_angle, float))
    out, term = np.eye(3), np.eye(3)
    for n in range(1, 40):
        term = term @ k / n
        out = out + term
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Geodesic angle of R_a^T R_b, rad."""
    return float(np.arccos(np.clip((np.trace(r_a.T @ r_b) - 1.0) / 2.0, -1.0, 1.0)))


def _yaw(r: np.ndarray) -> float:
    """Heading of body x projected on the horizontal plane, rad."""
    return float(np.arctan2(r[1, 0], r[0, 0]))


# ----------------------------------------------------------------------------------------------------------------
# a generic state of the whole system and a rotating reference


@dataclass(frozen=True)
class PayloadCase:
    """The payload's pose and twist and the setpoint: all that steps 1 and 2 of the controller read."""

    x0: np.ndarray
    v0: np.ndarray
    r0: np.ndarray
    w0: np.ndarray
    sp: PayloadSetpoint


@dataclass(frozen=True)
class Case(PayloadCase):
    """A whole state (plus cable directions and rates) and its estimate as the controller receives it."""

    q: np.ndarray  # (n, 3) cable directions, payload -> UAV
    w: np.ndarray  # (n, 3) cable angular velocities, perpendicular to q
    est: SystemEstimate


def _generic_case(mission: Mission, feedforward: bool = True, cable_off_deg: tuple[float, float] = (4.0, 7.0),
                  jerk_scale: float = 1.0) -> Case:
    """Payload tilted 25 deg and yawed 65 deg, spinning off-axis; reference rotating about another axis with
    nonzero Omega_ref and dOmega_ref; cables 4 to 7 deg (`cable_off_deg`) off their desired directions and
    swinging. With `feedforward` the reference also has jerk and snap (times `jerk_scale`), the cable feed-forward
    of step 3."""
    sysp = mission.system
    n = sysp.n
    rng = np.random.default_rng(20240611)
    r0 = _rot([0.0, 0.0, np.deg2rad(65.0)]) @ _rot(np.deg2rad(25.0) * _unit(np.array([0.6, -0.8, 0.0])))
    assert _angle(np.eye(3), r0) > 1.0  # far from identity
    assert np.arccos(r0[2, 2]) > np.deg2rad(20.0)  # and tilted
    r_ref = r0 @ _rot([0.08, -0.12, 0.15])  # a generic attitude error (about 12 deg)
    w0 = np.array([0.35, -0.25, 0.6])
    w_ref = np.array([-0.2, 0.3, 0.45])
    dw_ref = np.array([0.4, -0.7, 0.9])
    x0 = np.array([4.0, 5.0, 6.0])
    p_ref = x0 + np.array([0.08, -0.05, 0.04])
    v0, v_ref = np.array([0.3, -0.2, 0.1]), np.array([0.4, -0.1, 0.05])
    a_ref = np.array([0.3, 0.5, -0.2])
    jerk = jerk_scale * np.array([0.8, -0.6, 0.5]) if feedforward else np.zeros(3)
    snap = jerk_scale * np.array([-1.5, 1.0, 2.0]) if feedforward else np.zeros(3)
    # planned forces: a generic squeeze around the weight share, expressed in the reference body frame
    body_planned = np.array([[0.0, 0.0, 1.0]] * n) * (sysp.payload_mass * GRAVITY / n) + rng.normal(size=(n, 3))
    planned_world = body_planned @ r_ref.T
    sp = PayloadSetpoint(0.0, p_ref, v_ref, a_ref, jerk, snap, r_ref, w_ref, dw_ref, planned_world)
    # cables: each 4 to 7 deg off its desired direction (mu_i / |mu_i|, which depends only on the payload state and
    # the setpoint) about a generic axis, each swinging
    payload = PayloadCase(x0, v0, r0, w0, sp)
    mu = _cable_forces(mission, payload, *_payload_wrench(mission, payload)[:2])
    q = np.empty((n, 3))
    w = np.empty((n, 3))
    for i in range(n):
        qd = _unit(mu[i])
        axis = _unit(np.cross(qd, rng.normal(size=3)))
        qi = _rot(np.deg2rad(rng.uniform(*cable_off_deg)) * axis) @ qd
        wi = 0.4 * rng.normal(size=3)
        q[i], w[i] = qi, wi - (wi @ qi) * qi
    rho, lengths = sysp.attach_points, sysp.cable_lengths
    # cable kinematics: xi_i = x0 + R0 rho_i + l_i q_i, and its time derivative with dq_i = omega_i x q_i
    uav_x = np.array([x0 + r0 @ rho[i] + lengths[i] * q[i] for i in range(n)])
    uav_v = np.array([v0 + r0 @ np.cross(w0, rho[i]) + lengths[i] * np.cross(w[i], q[i]) for i in range(n)])
    est = SystemEstimate(x0, v0, r0, w0, uav_x, uav_v, np.array([np.eye(3)] * n), np.zeros((n, 3)))
    return Case(x0, v0, r0, w0, sp, q, w, est)


def _payload_wrench(mission: Mission, c: PayloadCase) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F_d world, M_d body, a_c, dOmega_c) of docs/design.md "Controller" step 1, after one controller tick."""
    k = mission.spec.controller
    sysp = mission.system
    sp = c.sp
    e_int = np.clip((c.x0 - sp.position) / k.rate_hz, -k.integral_limit, k.integral_limit)
    fb = -k.k_x * (c.x0 - sp.position) - k.k_v * (c.v0 - sp.velocity) - k.k_i * e_int
    assert np.linalg.norm(fb) < k.feedback_accel_max  # below the saturation: the plain PID applies
    a_c = sp.acceleration + fb
    f_d = sysp.payload_mass * (a_c + GRAVITY * E3)
    e_r = 0.5 * _vee_antisym(sp.rotation.T @ c.r0 - c.r0.T @ sp.rotation)
    w_d = c.r0.T @ sp.rotation @ sp.angular_velocity
    dw_c = (-k.k_r * e_r - k.k_omega * (c.w0 - w_d) - np.cross(c.w0, w_d)
            + c.r0.T @ sp.rotation @ sp.angular_acceleration)
    j0 = sysp.payload_inertia
    m_d = j0 @ dw_c + np.cross(c.w0, j0 @ c.w0)
    return f_d, m_d, a_c, dw_c


def _p_matrix(rho: np.ndarray) -> np.ndarray:
    """P = [I I I; hat(rho_1) hat(rho_2) hat(rho_3)] (6 x 3n), built from cross products of the basis."""
    n = len(rho)
    p = np.zeros((6, 3 * n))
    for i, r in enumerate(rho):
        p[:3, 3 * i:3 * i + 3] = np.eye(3)
        p[3:, 3 * i:3 * i + 3] = np.column_stack([np.cross(r, e) for e in np.eye(3)])
    return p


def _cable_forces(mission: Mission, c: PayloadCase, f_d: np.ndarray, m_d: np.ndarray) -> np.ndarray:
    """mu_i (world) of step 2: f = P^+ [R0^T F_d; M_d] + (I - P^+ P) R_ref^T F_plan, mu_i = R0 f_i."""
    rho = mission.system.attach_points
    n = len(rho)
    p = _p_matrix(rho)
    p_pinv = np.linalg.pinv(p)  # SVD: independent of the code's P^T (P P^T)^-1
    internal = (c.sp.cable_forces @ c.sp.rotation).reshape(-1)  # rows R_ref^T F_i
    f = p_pinv @ np.concatenate([c.r0.T @ f_d, m_d]) + (np.eye(3 * n) - p_pinv @ p) @ internal
    return f.reshape(n, 3) @ c.r0.T


def _desired_direction_derivatives(mission: Mission, c: Case, mu: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q_d, dq_d, omega_d, domega_d) per cable of step 3, by finite differences of q_d(t) = mu(t) / |mu(t)| with
    mu(t) = mu + t dmu + t^2 / 2 ddmu, dmu_i = R0 [P^+]_(i, force) R0^T m0 j_ref (and snap for ddmu)."""
    sysp = mission.system
    n = sysp.n
    p_pinv = np.linalg.pinv(_p_matrix(sysp.attach_points))
    h = 1e-2
    out = []
    for i in range(n):
        block = c.r0 @ p_pinv[3 * i:3 * i + 3, :3] @ c.r0.T
        dmu, ddmu = sysp.payload_mass * block @ c.sp.jerk, sysp.payload_mass * block @ c.sp.snap

        qs = [_unit(mu[i] + t * dmu + 0.5 * t * t * ddmu) for t in h * np.arange(-2.0, 3.0)]
        dq = (qs[0] - 8 * qs[1] + 8 * qs[3] - qs[4]) / (12 * h)  # fourth-order central differences
        ddq = (-qs[0] + 16 * qs[1] - 30 * qs[2] + 16 * qs[3] - qs[4]) / (12 * h * h)
        out.append((qs[2], dq, np.cross(qs[2], dq), np.cross(qs[2], ddq)))
    return tuple(np.array(x) for x in zip(*out))


def _thrust_vectors(mission: Mission, c: Case) -> tuple[np.ndarray, np.ndarray]:
    """(u_i, alpha_i) of step 4 (Lee's S^2 law, docs/design.md): alpha_i = -k_q e_q - k_w e_w
    - (q_i . omega_id) dq_id - hat(q_i)^2 domega_id, made tangent at q_i (alpha_i as returned), then scaled down to
    cable_accel_max if longer; u_i = (q_i . mu_i - m_i l_i |omega_i|^2) q_i + m_i (g e3 + a_att,i)
    - m_i l_i q_i x alpha_i."""
    k = mission.spec.controller
    sysp = mission.system
    f_d, m_d, a_c, dw_c = _payload_wrench(mission, c)
    mu = _cable_forces(mission, c, f_d, m_d)
    qd, dqd, wd, dwd = _desired_direction_derivatives(mission, c, mu)
    u, alphas = np.empty((sysp.n, 3)), np.empty((sysp.n, 3))
    for i in range(sysp.n):
        qi, wi, m, length, rho = c.q[i], c.w[i], sysp.uav_masses[i], sysp.cable_lengths[i], sysp.attach_points[i]
        hq2 = _skew(qi) @ _skew(qi)
        e_q = np.cross(qd[i], qi)
        e_w = wi + hq2 @ wd[i]
        alpha = -k.k_q * e_q - k.k_w * e_w - (qi @ wd[i]) * dqd[i] - hq2 @ dwd[i]
        alpha = alpha - (qi @ alpha) * qi
        alphas[i] = alpha
        alpha = alpha * min(1.0, k.cable_accel_max / np.linalg.norm(alpha))
        a_att = a_c + c.r0 @ (np.cross(dw_c, rho) + np.cross(c.w0, np.cross(c.w0, rho)))
        u[i] = ((qi @ mu[i] - m * length * (wi @ wi)) * qi + m * (GRAVITY * E3 + a_att)
                - m * length * np.cross(qi, alpha))
    return u, alphas


def _attitude_of_thrust(u: np.ndarray) -> np.ndarray:
    """Step 5: b3 = u / |u|, b1 = e1 projected on the plane normal to b3, b2 = b3 x b1."""
    b3 = _unit(u)
    b1 = _unit(E1 - (E1 @ b3) * b3)
    return np.column_stack([b1, np.cross(b3, b1), b3])


# ----------------------------------------------------------------------------------------------------------------
# the centralized controller


def test_payload_wrench_at_a_tilted_yawed_spinning_state(quick_mission):
    """F_d and M_d equal step 1's PID + feed-forward and Lee's SO(3) law (e_R, Omega_d, dOmega_d, gyroscopic)."""
    c = _generic_case(quick_mission)
    out = CentralizedController(quick_mission.system, quick_mission.spec.controller).step(c.est, c.sp)
    f_d, m_d, _, _ = _payload_wrench(quick_mission, c)
    np.testing.assert_allclose(out.force, f_d, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.moment, m_d, rtol=0, atol=1e-10)
    # every term of the attitude law is large at this state, so dropping or flipping one shows
    j0, sp = quick_mission.system.payload_inertia, c.sp
    rel = c.r0.T @ sp.rotation
    terms = {"gyroscopic": np.cross(c.w0, j0 @ c.w0), "feed-forward": j0 @ rel @ sp.angular_acceleration,
             "transport": j0 @ np.cross(c.w0, rel @ sp.angular_velocity),
             "e_R": quick_mission.spec.controller.k_r * j0 @ _vee_antisym(rel.T - rel)}
    for name, term in terms.items():
        assert np.linalg.norm(term) > 0.02, name


def test_the_position_integral_accumulates_tick_by_tick_and_saturates(quick_mission):
    """Each tick adds (x - x_ref) / rate to the integral, clamped per axis at integral_limit, and F_d carries
    -m0 k_i times it: the force moves by m0 k_i e / rate per tick until the clamp holds it."""
    c = _generic_case(quick_mission)
    k, m0 = quick_mission.spec.controller, quick_mission.system.payload_mass
    ctrl = CentralizedController(quick_mission.system, k)
    e = c.x0 - c.sp.position
    forces = [ctrl.step(c.est, c.sp).force for _ in range(4)]
    np.testing.assert_allclose(ctrl.position_error_integral, 4 * e / k.rate_hz, rtol=1e-12)
    for a, b in zip(forces[:-1], forces[1:]):
        np.testing.assert_allclose(b - a, -m0 * k.k_i * e / k.rate_hz, rtol=1e-9, atol=1e-12)
    ctrl.position_error_integral = np.full(3, 10.0 * k.integral_limit)
    ctrl.step(c.est, c.sp)
    np.testing.assert_allclose(ctrl.position_error_integral, np.full(3, k.integral_limit))


def test_allocation_gets_the_force_in_the_payload_body_frame(quick_mission):
    """mu_i realize F_d (world) and M_d (body) at a tilted, yawed payload, and carry the planned internal part."""
    c = _generic_case(quick_mission)
    out = CentralizedController(quick_mission.system, quick_mission.spec.controller).step(c.est, c.sp)
    f_d, m_d, _, _ = _payload_wrench(quick_mission, c)
    rho = quick_mission.system.attach_points
    mu = out.cable_forces_desired
    # Newton-Euler of the payload under the desired cable forces (design.md, "Model"): sum mu_i = F_d in the world,
    # sum rho_i x (R0^T mu_i) = M_d in the body
    np.testing.assert_allclose(mu.sum(axis=0), f_d, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sum(np.cross(r, c.r0.T @ m) for r, m in zip(rho, mu)), m_d, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mu, _cable_forces(quick_mission, c, f_d, m_d), rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.cable_directions_desired, mu / np.linalg.norm(mu, axis=1)[:, None], atol=1e-12)
    # the world-frame mistake (P f = [F_d; M_d]) would be far off here: the payload is tilted 25 deg
    assert np.linalg.norm(c.r0.T @ f_d - f_d) > 10.0


def test_uav_commands_follow_the_cable_law_at_a_generic_state(quick_mission):
    """R_id and f_i equal steps 4 and 5 (no cable feed-forward: zero jerk and snap) with swinging, tilted cables."""
    c = _generic_case(quick_mission, feedforward=False)
    out = CentralizedController(quick_mission.system, quick_mission.spec.controller).step(c.est, c.sp)
    np.testing.assert_allclose(out.cable_directions, c.q, atol=1e-12)
    assert out.body_rates.shape == (quick_mission.system.n, 3) and not out.body_rates.any()  # no rate feed-forward
    u, alphas = _thrust_vectors(quick_mission, c)
    assert np.linalg.norm(alphas, axis=1).max() < quick_mission.spec.controller.cable_accel_max  # the linear law
    np.testing.assert_allclose(out.thrusts, np.linalg.norm(u, axis=1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.rotations, np.array([_attitude_of_thrust(ui) for ui in u]), rtol=0, atol=1e-10)


def test_cable_feedforward_of_a_rotating_reference_with_jerk_and_snap(quick_mission):
    """With jerk and snap, u_i carries omega_id = q_d x dq_d and domega_id = q_d x ddq_d of q_d(t) = mu(t)/|mu(t)|
    with the law's sign, -hat(q_i)^2 domega_id (the code had +hat(q_i)^2 domega_id until this test found it)."""
    c = _generic_case(quick_mission, feedforward=True)
    out = CentralizedController(quick_mission.system, quick_mission.spec.controller).step(c.est, c.sp)
    u, alphas = _thrust_vectors(quick_mission, c)
    assert np.linalg.norm(alphas, axis=1).max() < quick_mission.spec.controller.cable_accel_max  # the linear law
    off = _thrust_vectors(quick_mission, _generic_case(quick_mission, feedforward=False))[0]
    assert np.min(np.linalg.norm(u - off, axis=1)) > 0.05  # the feed-forward matters at this state
    np.testing.assert_allclose(np.array([r[:, 2] * f for r, f in zip(out.rotations, out.thrusts)]), u,
                               rtol=0, atol=1e-6)  # finite differences of q_d: about 1e-8 here


def test_a_saturated_cable_acceleration_is_scaled_after_it_is_made_tangent(quick_mission):
    """With cable_accel_max at half the smallest |alpha_i|, each alpha_i is first made tangent at q_i, then scaled
    to the limit. Its part along q_i, -(q_i . omega_id)(q_i . dq_id), needs cables far off q_id and a fast
    feed-forward to matter: 60 to 80 deg and 3 times the jerk and snap, where skipping the projection moves u_i by
    1.7e-5 N, 17 times the tolerance."""
    c = _generic_case(quick_mission, feedforward=True, cable_off_deg=(60.0, 80.0), jerk_scale=3.0)
    _, alphas = _thrust_vectors(quick_mission, c)
    k = dataclasses.replace(quick_mission.spec.controller, cable_accel_max=0.5 * np.linalg.norm(alphas, axis=1).min())
    mission = dataclasses.replace(quick_mission, spec=dataclasses.replace(quick_mission.spec, controller=k))
    out = CentralizedController(mission.system, k).step(c.est, c.sp)
    u, _ = _thrust_vectors(mission, c)
    np.testing.assert_allclose(np.array([r[:, 2] * f for r, f in zip(out.rotations, out.thrusts)]), u,
                               rtol=0, atol=1e-6)


def test_cable_feedforward_off_leaves_out_the_jerk_and_snap_terms(quick_mission):
    """controller.cable_feedforward = false: with the same jerk and snap in the setpoint the commands are those of a
    reference without them (steps 4 and 5 with omega_id = domega_id = 0)."""
    params = dataclasses.replace(quick_mission.spec.controller, cable_feedforward=False)
    c = _generic_case(quick_mission, feedforward=True)
    out = CentralizedController(quick_mission.system, params).step(c.est, c.sp)
    off, _ = _thrust_vectors(quick_mission, _generic_case(quick_mission, feedforward=False))
    np.testing.assert_allclose(np.array([r[:, 2] * f for r, f in zip(out.rotations, out.thrusts)]), off,
                               rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------------------------
# the per-vehicle attitude autopilot


def _autopilot_case() -> tuple[np.ndarray, ...]:
    """Three airframes with unequal inertia (one with products of inertia), generic attitudes, targets, off-axis
    rates and commanded body rates."""
    q_rot = _rot([0.3, -0.5, 0.7])
    inertias = np.array([np.diag([0.065, 0.03, 0.1]), np.diag([0.052, 0.035, 0.095]),
                         q_rot @ np.diag([0.045, 0.048, 0.075]) @ q_rot.T])
    r = np.array([_rot([0.4, -0.3, 1.2]), _rot([-0.9, 0.2, -0.4]), _rot([0.1, 1.1, 0.3])])
    r_d = np.array([r[0] @ _rot([0.2, 0.1, -0.3]), _rot([0.5, 0.5, 0.5]), r[2] @ _rot([-0.6, 0.4, 0.2])])
    omega = np.array([[1.5, -2.0, 0.8], [-0.7, 1.1, 2.4], [2.2, 0.9, -1.3]])
    omega_d = np.array([[0.3, 0.6, -0.9], [1.0, -0.4, 0.2], [-0.5, 0.0, 0.7]])
    return inertias, r, r_d, omega, omega_d


def _lee_moments(j: np.ndarray, r: np.ndarray, r_d: np.ndarray, omega: np.ndarray, omega_d: np.ndarray, k_r: float,
                 k_w: float) -> np.ndarray:
    """docs/design.md "Autopilot" (Lee et al. 2010 with dOmega_d = 0): M = J(-k_R e_R - k_Omega e_Omega)
    + Omega x J Omega - J (Omega x R^T R_d Omega_d), e_R = vee(R_d^T R - R^T R_d) / 2."""
    e_r = 0.5 * _vee_antisym(r_d.T @ r - r.T @ r_d)
    w_d = r.T @ r_d @ omega_d
    return j @ (-k_r * e_r - k_w * (omega - w_d)) + np.cross(omega, j @ omega) - j @ np.cross(omega, w_d)


def test_autopilot_moment_with_off_axis_rates_and_unequal_inertia(quick_mission):
    """M_i equals Lee's law, whose gyroscopic and rate feed-forward terms are large at off-axis rates."""
    sim = quick_mission.spec.simulation
    inertias, r, r_d, omega, omega_d = _autopilot_case()
    for k in (3, 1, 2):  # a per-vehicle process holds one vehicle's loop (k = 1); the in-process loop all of them
        ap = AttitudeAutopilot(inertias[:k], sim.attitude_k_r, sim.attitude_k_omega, sim.attitude_rate_hz)
        ap.set_target(r_d[:k], np.array([10.0, 12.0, 14.0])[:k], omega_d[:k])
        thrust, m = ap.update(r[:k], omega[:k])
        np.testing.assert_array_equal(thrust, [10.0, 12.0, 14.0][:k])
        assert m.shape == (k, 3)
        for i in range(k):
            expected = _lee_moments(inertias[i], r[i], r_d[i], omega[i], omega_d[i], sim.attitude_k_r,
                                    sim.attitude_k_omega)
            np.testing.assert_allclose(m[i], expected, rtol=0, atol=1e-12)
            assert np.linalg.norm(np.cross(omega[i], inertias[i] @ omega[i])) > 0.01  # the gyroscopic term is not 0


def test_autopilot_holds_an_off_axis_spin_with_the_gyroscopic_moment(quick_mission):
    """On target (R = R_d, Omega = Omega_d) it commands exactly Omega x J Omega, so J dOmega = 0: the spin is held."""
    sim = quick_mission.spec.simulation
    inertias, r, _, omega, _ = _autopilot_case()
    ap = AttitudeAutopilot(inertias, sim.attitude_k_r, sim.attitude_k_omega, sim.attitude_rate_hz)
    ap.set_target(r, np.zeros(3), omega)
    _, m = ap.update(r, omega)
    gyro = np.cross(omega, np.einsum("kij,kj->ki", inertias, omega))
    assert np.min(np.linalg.norm(gyro, axis=1)) > 0.01
    np.testing.assert_allclose(m, gyro, rtol=0, atol=1e-12)
    # a small attitude error eps a about a generic axis (R = R_d exp(eps hat(a))) gives J^-1 M = -k_R eps a: restoring
    eps, axis = 1e-3, _unit(np.array([0.3, -0.8, 0.5]))
    ap.set_target(r, np.zeros(3))
    _, m = ap.update(np.array([ri @ _rot(eps * axis) for ri in r]), np.zeros((3, 3)))
    for i in range(3):
        np.testing.assert_allclose(np.linalg.solve(inertias[i], m[i]), -sim.attitude_k_r * eps * axis, rtol=1e-5)


# ----------------------------------------------------------------------------------------------------------------
# closed loop: a reference that yaws the payload while it moves


class _YawingLine:
    """A rest-to-rest straight leg (AnalyticReference) with the payload yawing by `yaw_total` rad meanwhile,
    on the same degree-9 smoothstep, so Omega_ref = (0, 0, dpsi) and dOmega_ref = (0, 0, ddpsi) in the body frame;
    the planned forces are the static allocation of m_0 (a + g e3), expressed in the reference body frame."""

    def __init__(self, mission: Mission, length: float, yaw_total: float) -> None:
        m = mission
        leg = straight_toward(m.tracking_start, m.goal, m.world, m.r_min, length)
        assert leg.length > 0.9 * length
        self.line = AnalyticReference([leg], m.system, m.limits.v_max, m.limits.a_max)
        self.duration = self.line.duration
        self.yaw_total = yaw_total
        self.mass = m.system.payload_mass
        self.force_cols = np.linalg.pinv(_p_matrix(m.system.attach_points))[:, :3]
        self.n = m.system.n

    def yaw(self, t: float) -> tuple[float, float, float]:
        """psi, dpsi, ddpsi at t (clamped to the reference)."""
        tau = min(max(t / self.duration, 0.0), 1.0)
        s = 126 * tau**5 - 420 * tau**6 + 540 * tau**7 - 315 * tau**8 + 70 * tau**9
        ds = 630 * tau**4 - 2520 * tau**5 + 3780 * tau**6 - 2520 * tau**7 + 630 * tau**8
        dds = 2520 * tau**3 - 12600 * tau**4 + 22680 * tau**5 - 17640 * tau**6 + 5040 * tau**7
        return self.yaw_total * s, self.yaw_total * ds / self.duration, self.yaw_total * dds / self.duration**2

    def sample(self, t: float) -> PayloadSetpoint:
        base = self.line.sample(t)
        psi, dpsi, ddpsi = self.yaw(t)
        r_ref = _rot([0.0, 0.0, psi])
        body = (self.force_cols @ (r_ref.T @ (self.mass * (base.acceleration + GRAVITY * E3)))).reshape(self.n, 3)
        return PayloadSetpoint(base.t, base.position, base.velocity, base.acceleration, base.jerk, base.snap, r_ref,
                               np.array([0.0, 0.0, dpsi]), np.array([0.0, 0.0, ddpsi]), body @ r_ref.T)


@pytest.fixture(scope="module")
def yawing_flight(quick_mission):
    """The quick mission's payload moving 3 m while yawing 120 deg, flown in the closed loop (plus 1 s held)."""
    ref = _YawingLine(quick_mission, 3.0, np.deg2rad(120.0))
    return ref, run_closed_loop(quick_mission, ref, duration=ref.duration + 1.0)


def test_closed_loop_tracks_a_yawing_reference(quick_mission, yawing_flight):
    """Yawing 120 deg while moving 3 m: attitude error < 1 deg, position error < 3 cm, no slack, yaw really turned."""
    ref, log = yawing_flight
    profile = np.array([ref.yaw(t) for t in log.t])
    # the rotating path is exercised: Omega_ref up to about 1 rad/s, dOmega_ref up to about 0.7 rad/s^2
    assert np.abs(profile[:, 1]).max() > 0.5 and np.abs(profile[:, 2]).max() > 0.3
    att = np.array([_angle(a, b) for a, b in zip(log.ref_rotation, log.rotation)])
    pos = np.linalg.norm(log.position - log.ref_position, axis=1)
    turned = np.unwrap([_yaw(r) for r in log.rotation])
    # the payload itself turned by the reference's 120 deg (not only the reference)
    assert turned[-1] - turned[0] == pytest.approx(np.deg2rad(120.0), abs=np.deg2rad(1.0))
    # Bounds. Attitude: without the dOmega_ref feed-forward the payload loop (k_R = 16 s^-2) would lag by about
    # ddpsi / k_R = 0.7 / 16 rad = 2.5 deg (measured 2.5 deg); with it only the cable loop's lag remains (measured
    # 0.65 deg), so 1 deg separates the two. Position: measured 0.9 cm, against metres when the allocation gets the
    # force in the world frame (the horizontal command turns with the yaw); 3 cm is 3x the measured value and
    # inside the level arc test's bounds (5 cm RMS, 15 cm max). Tensions stay inside the mission's [T_l, T_u].
    assert np.rad2deg(att.max()) < 1.0
    assert pos.max() < 0.03
    assert log.slack_events == 0
    assert log.min_tensions.min() > quick_mission.limits.tension_min
    assert log.max_tensions.max() < quick_mission.limits.tension_max
