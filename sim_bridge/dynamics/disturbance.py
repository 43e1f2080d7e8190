"""Disturbances Delta of section II: forces and moments on payload and UAVs, constant or time-varying."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cable_lift_common.so3 import Array


@dataclass(frozen=True)
class Wrenches:
    """Delta_xi0 (3,) and Delta_R0 (3, payload body), Delta_xi (n, 3) world and Delta_R (n, 3) UAV bodies."""

    payload_force: Array
    payload_moment: Array
    uav_forces: Array
    uav_moments: Array

    def __post_init__(self) -> None:
        for name in ("payload_force", "payload_moment", "uav_forces", "uav_moments"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    @staticmethod
    def zero(n: int) -> "Wrenches":
        """No disturbance."""
        return Wrenches(np.zeros(3), np.zeros(3), np.zeros((n, 3)), np.zeros((n, 3)))


@dataclass(frozen=True)
class Wind:
    """A steady wind force plus a sinusoidal gust along the same model, on payload and on each UAV.

    force(t) = steady + gust * sin(2 pi t / period); the UAV share is `uav_scale` times the
    payload's (smaller frontal area). Moments are not modelled (Delta_R = 0).
    """

    steady: Array = field(default_factory=lambda: np.zeros(3))  # N, world
    gust: Array = field(default_factory=lambda: np.zeros(3))  # N, world amplitude
    period: float = 4.0  # s
    uav_scale: float = 0.2

    def __post_init__(self) -> None:
        for name in ("steady", "gust"):  # float64 arrays: what the compiled plant (sim_bridge.plant) takes
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    def at(self, t: float, n: int) -> Wrenches:
        """The wrenches at time t for n UAVs (math.sin: the C library's, as in the compiled plant)."""
        f = self.steady + self.gust * math.sin(2.0 * math.pi * t / self.period)
        return Wrenches(f, np.zeros(3), np.tile(self.uav_scale * f, (n, 1)), np.zeros((n, 3)))

    @property
    def is_calm(self) -> bool:
        """True when there is no force at all."""
        return not (np.any(self.steady) or np.any(self.gust))
