"""[simulation] section: physics and autopilot rates, autopilot gains, initial errors and wind."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import in_range, non_negative, param, positive

Vec3 = tuple[float, float, float]

# Ceilings, checked when the mission loads. The physics step must divide the attitude period and that the
# controller period (cable_lift_common/mission.py checks the nesting); 1e5 Hz is the 1e-5 s physics step.
MAX_ATTITUDE_RATE_HZ = 100_000.0
MAX_SETTLE_TIME_S = 600.0  # simulated after the reference: 6e5 physics steps at 1 ms, minutes of wall time


@dataclass(frozen=True)
class SimulationParams:
    """Physics step, vehicle attitude loop, the time flown after the reference ends, test conditions."""

    physics_dt: float = param(0.001, doc="physics integration step, s (chosen by measurement, docs/design.md)",
                              check=in_range(1e-5, 0.01), hint="e.g. 0.001")
    attitude_rate_hz: float = param(500.0, doc="vehicle attitude-loop rate, Hz (>= 500)",
                                    check=in_range(500.0, MAX_ATTITUDE_RATE_HZ),
                                    hint="e.g. 500; its period must be a whole number of physics steps")
    attitude_k_r: float = param(900.0, doc="attitude gain k_R of every UAV autopilot, 1/s^2 (scaled by J_i)",
                                check=positive, hint="e.g. 900")
    attitude_k_omega: float = param(54.0, doc="body-rate gain k_Omega of every UAV autopilot, 1/s (scaled by J_i)",
                                    check=positive, hint="e.g. 54")
    settle_time_s: float = param(3.0, doc="time flown after the reference ends, s",
                                 check=in_range(0.0, MAX_SETTLE_TIME_S), hint="e.g. 3")
    initial_position_error: Vec3 = param((0.0, 0.0, 0.0), doc="payload position offset from the reference "
                                         "at t = 0, m", hint="e.g. [0.5, 0, 0]")
    initial_cable_error_deg: float = param(0.0, doc="each cable starts tilted by this angle from its planned "
                                           "direction (azimuths spread evenly), deg",
                                           check=in_range(0.0, 60.0), hint="e.g. 15")
    wind_force: Vec3 = param((0.0, 0.0, 0.0), doc="steady wind force on the payload (Delta_xi0), N, ENU",
                             hint="e.g. [2, 0, 0]")
    wind_gust: Vec3 = param((0.0, 0.0, 0.0), doc="amplitude of a sinusoidal gust on the payload, N, ENU",
                            hint="e.g. [1, 1, 0]")
    wind_gust_period_s: float = param(4.0, doc="period of the gust, s", check=positive, hint="e.g. 4")
    wind_uav_scale: float = param(0.2, doc="wind force on each UAV as a fraction of the payload's",
                                  check=non_negative, hint="e.g. 0.2")
