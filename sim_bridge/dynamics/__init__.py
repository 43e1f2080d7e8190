"""Cascaded payload-cable-quadrotor dynamics (see sim_bridge/README.md)."""

from .disturbance import Wind, Wrenches
from .layout import SystemState, state_size
from .simulator import CascadedDynamics, StepReport

__all__ = ["CascadedDynamics", "StepReport", "SystemState", "Wind", "Wrenches", "state_size"]
