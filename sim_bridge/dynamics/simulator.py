"""The physics a process steps once per tick: state, thrust saturation, disturbances, tensions, slack."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.system_model import GRAVITY, SystemParams

from .disturbance import Wind, Wrenches
from .integrator import advance
from .layout import SystemState
from .model import derivative


@dataclass(frozen=True)
class StepReport:
    """What one tick did: tensions at its end, per-cable extremes over it, slack and saturation flags."""

    tensions: Array  # (n,) N at the end of the tick
    min_tensions: Array  # (n,) smallest tension at any physics step of the tick
    max_tensions: Array  # (n,)
    slack: Array  # (n,) bool: tension <= slack_threshold somewhere in the tick (taut model invalid)
    new_slack_events: int  # cables that went slack in this tick and were taut before
    saturated: Array  # (n,) bool: commanded thrust clipped to [0, max_thrust]


class CascadedDynamics:
    """Payload + cables + quadrotors integrated with RK4 and exact re-projection (see integrator.py)."""

    def __init__(self, system: SystemParams, state: SystemState, dt: float, gravity: float = GRAVITY,
                 wind: Wind | None = None, slack_threshold: float = 0.0) -> None:
        self.system = system
        self.state = state
        self.dt = float(dt)
        self.gravity = float(gravity)
        self.wind = wind or Wind()
        self.slack_threshold = float(slack_threshold)
        self.t = 0.0
        self.slack_events = 0
        n = system.n
        self.was_slack = np.zeros(n, dtype=bool)  # per cable, at the end of the last step (new-event test)
        self._m0 = float(system.payload_mass)
        self._j0 = np.ascontiguousarray(system.payload_inertia, dtype=float)
        self._rho = np.ascontiguousarray(system.attach_points, dtype=float)
        self._m = np.ascontiguousarray(system.uav_masses, dtype=float)
        self._l = np.ascontiguousarray(system.cable_lengths, dtype=float)
        self._j = np.ascontiguousarray([u.inertia for u in system.uavs], dtype=float)
        self._jinv = np.linalg.inv(self._j)
        self.max_thrust = np.array([u.max_thrust for u in system.uavs])
        self._calm = Wrenches.zero(n)
        self._is_calm = self.wind.is_calm

    def model_constants(self) -> tuple:
        """(m0, J0, rho, m, l, J, J^-1, g): the model's arguments of the compiled kernels, in their order."""
        return self._m0, self._j0, self._rho, self._m, self._l, self._j, self._jinv, self.gravity

    def wrenches(self, t: float) -> Wrenches:
        """Disturbance wrenches at time t (zero when calm)."""
        return self._calm if self._is_calm else self.wind.at(t, self.system.n)

    def tensions(self, thrusts: Array, moments: Array) -> Array:
        """(n,) cable tensions T_i at the current state under these inputs (saturated thrust), N."""
        clipped = np.minimum(np.maximum(np.asarray(thrusts, dtype=float), 0.0), self.max_thrust)
        w = self.wrenches(self.t)
        out, dy = np.empty(self.system.n), np.empty_like(self.state.y)
        derivative(self.state.y, dy, out, self._m0, self._j0, self._rho, self._m, self._l, self._j, self._jinv,
                   self.gravity, clipped, np.ascontiguousarray(moments, dtype=float), w.payload_force,
                   w.payload_moment, w.uav_forces, w.uav_moments)
        return out

    def step(self, thrusts: Array, moments: Array, steps: int = 1, wrenches: Wrenches | None = None) -> StepReport:
        """Advance `steps` physics steps holding thrust f_i (saturated) and moments M_i (n, 3) constant."""
        w = wrenches if wrenches is not None else self.wrenches(self.t)
        n = self.system.n
        t_min, t_max, t_last = np.empty(n), np.empty(n), np.empty(n)
        saturated, slack = np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_)
        new = advance(self.state.y, self.dt, int(steps), self._m0, self._j0, self._rho, self._m, self._l, self._j,
                      self._jinv, self.gravity, np.asarray(thrusts, dtype=float), self.max_thrust,
                      np.ascontiguousarray(moments, dtype=float), w.payload_force, w.payload_moment, w.uav_forces,
                      w.uav_moments, self.slack_threshold, self.was_slack, t_min, t_max, t_last, saturated, slack)
        self.t += steps * self.dt
        self.slack_events += new
        return StepReport(t_last, t_min, t_max, slack, new, saturated)
