"""Centralized geometric controller (see onboard/README.md)."""

from .allocation import Allocation
from .estimate import SystemEstimate, cable_states
from .geometric import CentralizedController, ControlOutput, attitude_from_thrust

__all__ = ["Allocation", "CentralizedController", "ControlOutput", "SystemEstimate", "attitude_from_thrust",
           "cable_states"]
