"""[simulation] section: physics and autopilot rates of the simulator."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import param, positive


@dataclass(frozen=True)
class SimulationParams:
    """Physics step and vehicle autopilot rate; the time flown after the reference ends."""

    physics_dt: float = param(0.001, doc="physics integration step, s", check=positive, hint="e.g. 0.001")
    attitude_rate_hz: float = param(500.0, doc="vehicle attitude-loop rate, Hz (>= 500)", check=positive,
                                    hint="e.g. 500")
    settle_time_s: float = param(3.0, doc="time flown after the reference ends, s", check=positive,
                                 hint="e.g. 3")
