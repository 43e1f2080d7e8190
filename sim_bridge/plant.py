"""The simulated plant over one controller period: the vehicles' attitude loops plus the cascaded physics.

One call of `advance()` is what happens between two controller ticks: `n_ap` autopilot ticks,
each holding f_i and M_i for `n_phys` physics steps (rates must nest as integers). The in-process
loop (closed_loop) and the sim bridge process both step this class, so their flights agree
number for number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.compiled import njit
from cable_lift_common.mission import Mission, whole_ratio
from cable_lift_common.so3 import Array

from .autopilot import AttitudeAutopilot, attitude_moments
from .dynamics import CascadedDynamics, SystemState, Wind
from .dynamics.integrator import advance as integrate
from .dynamics.layout import CABLE_SIZE, OM, PAYLOAD_SIZE, R


def nested_ratio(a: float, b: float, what: str) -> int:
    """a / b as a positive integer (the mission loader's `whole_ratio`), or ValueError when the periods do not
    nest."""
    k = whole_ratio(a, b)
    if k is None:
        raise ValueError(f"{what}: {a} is not an integer multiple of {b}")
    return k


@dataclass(frozen=True)
class PeriodReport:
    """What one controller period did: tension extremes over its physics steps, slack and saturation."""

    min_tensions: Array  # (n,)
    max_tensions: Array  # (n,)
    slack: Array  # (n,) bool, slack somewhere in the period
    saturated: Array  # (n,) bool, thrust clipped in some autopilot tick
    saturated_ticks: int  # autopilot ticks with some thrust clipped


@njit(cache=True)
def advance_period(y, dt, n_phys, n_ap, t, m0, j0, rho, m, l, j, jinv, g, thrust, max_thrust, r_d, omega_d,
                   ap_inertia, k_r, k_w, steady, gust, gust_period, uav_scale, slack_threshold, was_slack, t_min,
                   t_max, slack, saturated):
    """`n_ap` autopilot ticks (attitude_moments with the autopilot's inertia estimate) of `n_phys` physics steps each
    (integrator.advance), with the wind of Wind.at at each autopilot tick's start: what Plant.advance did step
    by step from Python, in one call. Fills the period's extremes and flags; returns (new slack events,
    autopilot ticks with a clipped thrust, time at the end)."""
    n = m.shape[0]
    rot, rates, moments = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    d0, dr0 = np.empty(3), np.zeros(3)
    dxi, dri = np.empty((n, 3)), np.zeros((n, 3))
    tick_min, tick_max, tick_last = np.empty(n), np.empty(n), np.empty(n)
    tick_sat, tick_slack = np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_)
    for i in range(n):
        t_min[i], t_max[i] = np.inf, -np.inf
        slack[i] = saturated[i] = False
    events = clipped_ticks = 0
    for _ in range(n_ap):
        for i in range(n):
            o = PAYLOAD_SIZE + CABLE_SIZE * i
            for a in range(3):
                rates[i, a] = y[o + OM + a]
                for b in range(3):
                    rot[i, a, b] = y[o + R + 3 * a + b]
        attitude_moments(rot, rates, r_d, omega_d, ap_inertia, k_r, k_w, moments)
        phase = np.sin(2.0 * np.pi * t / gust_period)
        for a in range(3):
            d0[a] = steady[a] + gust[a] * phase
            for i in range(n):
                dxi[i, a] = uav_scale * d0[a]
        events += integrate(y, dt, n_phys, m0, j0, rho, m, l, j, jinv, g, thrust, max_thrust, moments, d0, dr0,
                            dxi, dri, slack_threshold, was_slack, tick_min, tick_max, tick_last, tick_sat,
                            tick_slack)
        t += n_phys * dt
        any_clipped = False
        for i in range(n):
            t_min[i] = min(t_min[i], tick_min[i])
            t_max[i] = max(t_max[i], tick_max[i])
            slack[i] |= tick_slack[i]
            saturated[i] |= tick_sat[i]
            any_clipped |= tick_sat[i]
        clipped_ticks += any_clipped
    return events, clipped_ticks, t


class Plant:
    """Dynamics + autopilots of one mission, advanced one controller period at a time."""

    def __init__(self, mission: Mission, state: SystemState) -> None:
        sysp, sim, ctl = mission.system, mission.spec.simulation, mission.spec.controller
        dt = sim.physics_dt
        self.n_phys = nested_ratio(1.0 / sim.attitude_rate_hz, dt, "autopilot period / physics step")
        self.n_ap = nested_ratio(1.0 / ctl.rate_hz, self.n_phys * dt, "controller period / autopilot period")
        wind = Wind(np.array(sim.wind_force), np.array(sim.wind_gust), sim.wind_gust_period_s, sim.wind_uav_scale)
        self.dynamics = CascadedDynamics(sysp, state, dt, wind=wind)
        self.autopilot = AttitudeAutopilot(np.array([u.inertia for u in sysp.uavs]), sim.attitude_k_r,
                                           sim.attitude_k_omega, sim.attitude_rate_hz)
        self.saturated_ticks = 0

    @property
    def state(self) -> SystemState:
        """The current state (live views)."""
        return self.dynamics.state

    def set_targets(self, rotations: Array, thrusts: Array, body_rates: Array | None = None) -> None:
        """Latch each vehicle's attitude target and collective thrust (what SET_ATTITUDE_TARGET carries)."""
        self.autopilot.set_target(rotations, thrusts, body_rates)

    def tensions(self) -> Array:
        """(n,) cable tensions now, under the latched thrusts (moments zero), N."""
        return self.dynamics.tensions(self.autopilot.thrust, np.zeros((len(self.autopilot.thrust), 3)))

    def advance(self) -> PeriodReport:
        """One controller period: n_ap autopilot ticks of n_phys physics steps each (one compiled call)."""
        d, ap, wind = self.dynamics, self.autopilot, self.dynamics.wind
        n = d.system.n
        t_min, t_max = np.empty(n), np.empty(n)
        slack, saturated = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        events, ticks, d.t = advance_period(
            d.state.y, d.dt, self.n_phys, self.n_ap, d.t, *d.model_constants(), ap.thrust, d.max_thrust,
            ap.target_rotation, ap.target_rates, ap.inertias, ap.k_r, ap.k_omega, wind.steady, wind.gust,
            wind.period, wind.uav_scale, d.slack_threshold, d.was_slack, t_min, t_max, slack, saturated)
        d.slack_events += events
        self.saturated_ticks += ticks
        return PeriodReport(t_min, t_max, slack, saturated, ticks)

    def load_kernels(self) -> None:
        """Call every compiled kernel once on a throwaway copy, so numba's one-off loading is not timed."""
        spare = Plant.__new__(Plant)
        spare.n_phys, spare.n_ap, spare.saturated_ticks = self.n_phys, self.n_ap, 0
        d = self.dynamics
        spare.dynamics = CascadedDynamics(d.system, d.state.copy(), d.dt, wind=d.wind)
        spare.autopilot = AttitudeAutopilot(self.autopilot.inertias, 1.0, 1.0, 1.0)
        spare.advance()
        spare.tensions()
