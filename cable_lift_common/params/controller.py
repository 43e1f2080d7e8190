"""[controller] section: centralized geometric controller gains (tuned, docs/design.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import param, positive


@dataclass(frozen=True)
class ControllerParams:
    """Gains of the payload and cable loops (accelerations per unit error) and the onboard loop rate."""

    rate_hz: float = param(100.0, doc="centralized controller rate, Hz", check=positive, hint="e.g. 100")
    k_x: float = param(4.0, doc="payload position gain, 1/s^2 (times m0)", check=positive, hint="e.g. 4")
    k_v: float = param(4.0, doc="payload velocity gain, 1/s (times m0)", check=positive, hint="e.g. 4")
    k_r: float = param(16.0, doc="payload attitude gain, 1/s^2 (times J0)", check=positive, hint="e.g. 16")
    k_omega: float = param(7.0, doc="payload angular-velocity gain, 1/s (times J0)", check=positive,
                           hint="e.g. 7")
    k_q: float = param(100.0, doc="cable direction gain, 1/s^2", check=positive, hint="e.g. 100")
    k_w: float = param(16.0, doc="cable angular-velocity gain, 1/s", check=positive, hint="e.g. 16")
    use_planned_forces: bool = param(True, doc="take the null-space (internal) part of the allocation from the "
                                     "planned cable forces", hint="true or false")
