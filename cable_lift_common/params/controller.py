"""[controller] section: centralized geometric controller gains (tuned, docs/design.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import in_range, non_negative, param, positive

# The controller period must be a whole number of attitude periods (checked when the mission loads); above
# 1 kHz the centralized loop cannot keep up with its allocation and setpoint traffic, below 1 Hz it cannot fly.
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 1000.0


@dataclass(frozen=True)
class ControllerParams:
    """Gains of the payload and cable loops (accelerations per unit error) and the onboard loop rate."""

    rate_hz: float = param(100.0, doc="centralized controller rate, Hz", check=in_range(MIN_RATE_HZ, MAX_RATE_HZ),
                         hint="e.g. 100; its period must be a whole number of attitude periods")
    k_x: float = param(4.0, doc="payload position gain, 1/s^2 (times m0)", check=positive, hint="e.g. 4")
    k_v: float = param(4.0, doc="payload velocity gain, 1/s (times m0)", check=positive, hint="e.g. 4")
    k_i: float = param(1.0, doc="payload position integral gain, 1/s^3 (times m0); 0 turns it off",
                       check=non_negative, hint="e.g. 1 (keep k_i < k_x k_v)")
    integral_limit: float = param(2.0, doc="clamp of each axis of the position-error integral, m s",
                                  check=non_negative, hint="e.g. 2")
    k_r: float = param(16.0, doc="payload attitude gain, 1/s^2 (times J0)", check=positive, hint="e.g. 16")
    k_omega: float = param(7.0, doc="payload angular-velocity gain, 1/s (times J0)", check=positive,
                           hint="e.g. 7")
    k_q: float = param(100.0, doc="cable direction gain, 1/s^2", check=positive, hint="e.g. 100")
    k_w: float = param(16.0, doc="cable angular-velocity gain, 1/s", check=positive, hint="e.g. 16")
    feedback_accel_max: float = param(2.0, doc="saturation of the payload's feedback acceleration |PID part|, m/s^2",
                                      check=positive, hint="e.g. 2")
    cable_accel_max: float = param(30.0, doc="saturation of each cable's commanded angular acceleration, rad/s^2",
                                   check=positive, hint="e.g. 30")
    cable_feedforward: bool = param(True, doc="feed the desired cable rate and acceleration forward from the "
                                    "reference's jerk and snap", hint="true or false")
    use_planned_forces: bool = param(True, doc="take the null-space (internal) part of the allocation from the "
                                     "planned cable forces", hint="true or false")
