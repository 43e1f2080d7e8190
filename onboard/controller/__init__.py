"""Centralized geometric controller (see onboard/README.md)."""

from .allocation import Allocation
from .estimate import SystemEstimate, cable_states
from .geometric import CentralizedController, ControlOutput

__all__ = ["Allocation", "CentralizedController", "ControlOutput", "SystemEstimate", "cable_states"]
