"""[controller] section: centralized geometric controller gains (tuned, docs/design.md)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import param, positive


@dataclass(frozen=True)
class ControllerParams:
    """Gains of the payload, cable and UAV attitude loops; rates of the onboard loop."""

    rate_hz: float = param(100.0, doc="centralized controller rate, Hz", check=positive, hint="e.g. 100")
    k_x: float = param(4.0, doc="payload position gain", check=positive, hint="e.g. 4")
    k_v: float = param(4.0, doc="payload velocity gain", check=positive, hint="e.g. 4")
    k_r: float = param(6.0, doc="payload attitude gain", check=positive, hint="e.g. 6")
    k_omega: float = param(4.0, doc="payload angular-velocity gain", check=positive, hint="e.g. 4")
    k_q: float = param(20.0, doc="cable direction gain", check=positive, hint="e.g. 20")
    k_w: float = param(8.0, doc="cable angular-velocity gain", check=positive, hint="e.g. 8")
