"""The simulated plant over one controller period: the vehicles' attitude loops plus the cascaded physics.

One call of `advance()` is what happens between two controller ticks: `n_ap` autopilot ticks,
each holding f_i and M_i for `n_phys` physics steps (rates must nest as integers). The in-process
loop (closed_loop) and the sim bridge process both step this class, so their flights agree
number for number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.so3 import Array

from .autopilot import AttitudeAutopilot
from .dynamics import CascadedDynamics, SystemState, Wind


def nested_ratio(a: float, b: float, what: str) -> int:
    """a / b as a positive integer, or ValueError when the periods do not nest."""
    k = int(round(a / b))
    if k < 1 or abs(k * b - a) > 1e-9 * a:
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
        """One controller period: n_ap autopilot ticks of n_phys physics steps each."""
        n = self.dynamics.system.n
        t_min, t_max = np.full(n, np.inf), np.full(n, -np.inf)
        slack, saturated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        ticks = 0
        s = self.dynamics.state
        for _ in range(self.n_ap):
            f, m = self.autopilot.update(s.uav_rotations, s.uav_omegas)
            rep = self.dynamics.step(f, m, self.n_phys)
            np.minimum(t_min, rep.min_tensions, out=t_min)
            np.maximum(t_max, rep.max_tensions, out=t_max)
            slack |= rep.slack
            saturated |= rep.saturated
            ticks += bool(rep.saturated.any())
        self.saturated_ticks += ticks
        return PeriodReport(t_min, t_max, slack, saturated, ticks)

    def load_kernels(self) -> None:
        """Call every compiled kernel once on a throwaway copy, so numba's one-off loading is not timed."""
        sysp = self.dynamics.system
        spare = CascadedDynamics(sysp, self.dynamics.state.copy(), self.dynamics.dt)
        spare.step(np.zeros(sysp.n), np.zeros((sysp.n, 3)), 1)
        spare.tensions(np.zeros(sysp.n), np.zeros((sysp.n, 3)))
        s = self.dynamics.state
        AttitudeAutopilot(self.autopilot.inertias, 1.0, 1.0, 1.0).update(s.uav_rotations, s.uav_omegas)
