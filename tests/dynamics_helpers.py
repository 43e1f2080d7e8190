"""Shared builders for the dynamics, autopilot, controller and closed-loop tests."""

from __future__ import annotations

import numpy as np

from cable_lift_common.system_model import SystemParams
from sim_bridge.dynamics import CascadedDynamics, SystemState
from sim_bridge.dynamics.model import derivative


def tumbling_state(n: int, seed: int, speed: float = 1.0) -> SystemState:
    """A seeded state with tilted cables and every body moving and spinning."""
    rng = np.random.default_rng(seed)
    s = SystemState.zeros(n)
    s.payload_velocity[:] = speed * rng.normal(size=3)
    s.payload_omega[:] = 0.5 * speed * rng.normal(size=3)
    for i in range(n):
        q = np.array([0.3, 0.0, 1.0]) + 0.2 * rng.normal(size=3)
        q /= np.linalg.norm(q)
        w = speed * rng.normal(size=3)
        s.cable_directions[i] = q
        s.cable_omegas[i] = w - (w @ q) * q
        s.uav_omegas[i] = speed * rng.normal(size=3)
    return s


def rhs(dyn: CascadedDynamics, thrusts: np.ndarray, moments: np.ndarray):
    """dy/dt(t, y) of `dyn`'s model with inputs held, for scipy's solve_ivp (no projection)."""
    z3, zn = np.zeros(3), np.zeros((dyn.system.n, 3))
    ten = np.empty(dyn.system.n)

    def fun(_t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        derivative(y, out, ten, dyn._m0, dyn._j0, dyn._rho, dyn._m, dyn._l, dyn._j, dyn._jinv, dyn.gravity,
                   np.asarray(thrusts, float), np.ascontiguousarray(moments, float), z3, z3, zn, zn)
        return out
    return fun


def hover_state(system: SystemParams, position: np.ndarray) -> SystemState:
    """Level payload at `position`, vertical cables, level UAVs, everything at rest."""
    s = SystemState.zeros(system.n)
    s.payload_position[:] = position
    return s
