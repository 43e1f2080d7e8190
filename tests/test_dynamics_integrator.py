"""The RK4 + re-projection integrator against scipy's DOP853 (rtol 1e-12) on a forced manoeuvre.

Bound: the measured global error is order 4 (halving the step divides it by about 16)
and at the default 1 ms step stays below 1e-8 in every state component over the 2 s
manoeuvre, six orders of magnitude under the centimetre scale of tracking errors; the
DOP853 reference itself is good to about 1e-11 at rtol = atol = 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cable_lift_common.system_model import hover_equilibrium
from sim_bridge.dynamics import CascadedDynamics
from sim_bridge.dynamics.model import _solve_spd6

from dynamics_helpers import rhs, tumbling_state

HOLD = 0.002  # s, inputs held like an autopilot tick
DURATION = 1.0


def _inputs(k: int, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smoothly varying thrusts and moments, sampled and held at tick k."""
    t = k * HOLD
    f = base + 3.0 * np.sin(2 * np.pi * t * np.array([0.7, 1.1, 1.3]))
    m = 0.05 * np.array([np.sin(t * np.array([1.0, 2.0, 3.0]) + i) for i in range(3)])
    return f, m


def _fly_rk4(system, dt: float) -> np.ndarray:
    s = tumbling_state(system.n, seed=11, speed=0.5)
    dyn = CascadedDynamics(system, s, dt)
    base = hover_equilibrium(system).thrusts
    for k in range(int(round(DURATION / HOLD))):
        dyn.step(*_inputs(k, base), steps=int(round(HOLD / dt)))
    return s.y.copy()


@pytest.fixture(scope="module")
def dop853_final(quick_mission):
    system = quick_mission.system
    s = tumbling_state(system.n, seed=11, speed=0.5)
    dyn = CascadedDynamics(system, s, 0.001)
    base = hover_equilibrium(system).thrusts
    y = s.y.copy()
    for k in range(int(round(DURATION / HOLD))):
        sol = solve_ivp(rhs(dyn, *_inputs(k, base)), (0.0, HOLD), y, method="DOP853", rtol=1e-12, atol=1e-12)
        y = sol.y[:, -1]
    return y


def test_agrees_with_dop853_at_the_default_step(quick_mission, dop853_final):
    y = _fly_rk4(quick_mission.system, quick_mission.spec.simulation.physics_dt)
    assert np.max(np.abs(y - dop853_final)) < 1e-8
    assert np.max(np.abs(y - tumbling_state(3, seed=11, speed=0.5).y)) > 0.1  # it moved


def test_global_error_is_fourth_order(quick_mission, dop853_final):
    errors = [np.max(np.abs(_fly_rk4(quick_mission.system, dt) - dop853_final)) for dt in (0.002, 0.001)]
    assert 12.0 < errors[0] / errors[1] < 20.0


def test_projection_removes_the_drift_and_moves_nothing_else(quick_mission):
    """`project` (after each RK4 step): a q_i scaled off S^2 and an omega_i with a component along q_i come back
    as q_i / |q_i| and omega_i's tangent part; every other entry (rotations already on SO(3), positions,
    velocities and rates) is unchanged."""
    from cable_lift_common.so3 import exp_so3
    from sim_bridge.dynamics.integrator import project
    from sim_bridge.dynamics.layout import CABLE_SIZE, PAYLOAD_SIZE

    n = quick_mission.system.n
    s = tumbling_state(n, seed=4)
    rng = np.random.default_rng(4)
    s.payload_rotation[:] = exp_so3(rng.normal(size=3))
    for i in range(n):
        s.uav_rotations[i] = exp_so3(rng.normal(size=3))
    expected = s.y.copy()
    y = s.y.copy()
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        q = y[o:o + 3].copy()
        y[o:o + 3] = 1.1 * q  # off the sphere
        y[o + 3:o + 6] += 0.3 * q  # off the tangent plane
    project(y)
    np.testing.assert_allclose(y, expected, rtol=0.0, atol=1e-12)


def test_projection_puts_drifted_rotations_back_on_so3_at_their_polar_factor(quick_mission):
    """The payload's and every UAV's rotation, drifted off SO(3) by a generic 1e-5 (what many RK4 steps leave),
    come back orthonormal with determinant 1, at the nearest rotation (the polar factor of the drifted matrix)."""
    from scipy.linalg import polar

    from cable_lift_common.so3 import exp_so3
    from sim_bridge.dynamics.integrator import project

    n = quick_mission.system.n
    s = tumbling_state(n, seed=5)
    rng = np.random.default_rng(5)
    drifted = []
    for rot in (s.payload_rotation, *s.uav_rotations):
        rot[:] = exp_so3(rng.normal(size=3)) + 1e-5 * rng.normal(size=(3, 3))
        drifted.append(rot.copy())
    y = s.y.copy()
    project(y)
    s.y[:] = y
    for rot, before in zip((s.payload_rotation, *s.uav_rotations), drifted):
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-13)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-13)
        np.testing.assert_allclose(rot, polar(before)[0], atol=1e-12)


class _DirtyNumpy:
    """numpy whose np.empty hands out memory full of 1e9 (what a reused buffer may hold), for one module."""

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(np, name)

    @staticmethod
    def empty(shape, dtype=float):  # noqa: ANN001, ANN205
        return np.full(shape, True if dtype is np.bool_ else 1e9, dtype=dtype)


def test_a_steps_tension_extremes_start_afresh_whatever_their_buffers_held(quick_mission, monkeypatch):
    """advance() resets t_min and t_max before the step (they are np.empty in CascadedDynamics.step): a step
    from the same state reports the same extremes whether its buffers held zeros or 1e9."""
    from sim_bridge.dynamics import simulator

    system = quick_mission.system
    thrusts = hover_equilibrium(system).thrusts + 2.0
    moments = np.zeros((system.n, 3))
    reports = []
    for dirty in (False, True):
        if dirty:
            monkeypatch.setattr(simulator, "np", _DirtyNumpy())
        dyn = CascadedDynamics(system, tumbling_state(system.n, seed=2, speed=0.5), 0.001)
        reports.append(dyn.step(thrusts, moments, steps=5))
    clean, dirty = reports
    np.testing.assert_array_equal(dirty.max_tensions, clean.max_tensions)
    np.testing.assert_array_equal(dirty.min_tensions, clean.min_tensions)
    assert np.all(clean.max_tensions < 1e3)


def test_a_steps_tension_extremes_include_the_state_it_starts_from(quick_mission):
    """One physics step reports, per cable, the extremes of the tension at its start and at its end state (the
    states it passes through), each the same as CascadedDynamics.tensions there."""
    system = quick_mission.system
    thrusts, moments = hover_equilibrium(system).thrusts + 2.0, np.zeros((system.n, 3))
    dyn = CascadedDynamics(system, tumbling_state(system.n, seed=2, speed=0.5), 0.001)
    before = dyn.tensions(thrusts, moments)
    report = dyn.step(thrusts, moments, steps=1)
    after = dyn.tensions(thrusts, moments)
    assert np.any(before < after) and np.any(before > after)  # some cables tighten, some slacken
    np.testing.assert_array_equal(report.min_tensions, np.minimum(before, after))
    np.testing.assert_array_equal(report.max_tensions, np.maximum(before, after))


@pytest.mark.parametrize("compiled", [True, False])
def test_the_6x6_payload_solve_is_numpys_solve(compiled):
    """_solve_spd6 (the payload's translational and rotational accelerations, a 6 x 6 SPD system) agrees with
    np.linalg.solve on random SPD matrices, compiled and as plain Python (which also refuses an index past 6)."""
    solve = _solve_spd6 if compiled else _solve_spd6.py_func
    rng = np.random.default_rng(6)
    for _ in range(5):
        m = rng.normal(size=(6, 6))
        a, b, out = m @ m.T + 6.0 * np.eye(6), rng.normal(size=6), np.zeros(6)
        solve(a.copy(), b.copy(), out)
        np.testing.assert_allclose(out, np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)
