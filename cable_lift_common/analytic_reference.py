"""Analytic payload references (lines and arcs) until Stage II's trajectory files exist.

Each leg is rest-to-rest: the path parameter s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7
- 315 tau^8 + 70 tau^9 (tau = t / T) has zero velocity, acceleration, jerk and snap at
both ends, so position, velocity, acceleration, jerk and snap are continuous across
legs (derivatives by Faa di Bruno, exact). The payload stays level (R_ref = I, Omega_ref
= dOmega_ref = 0) and the planned cable forces are the static allocation of
m_0 (a + g e3) (minimum norm over P, the same force balance as Stage II's eq:F_ki).
Leg durations are the shortest for which |v| <= v_max and |a| <= a_max (checked on
200 samples per leg, then stretched by max(v ratio, sqrt(a ratio)) as in field notes
section 4).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from .allocation import allocation_pinv
from .reference import PayloadSetpoint
from .so3 import Array
from .system_model import E3, GRAVITY, SystemParams
from .world import World

_LEVEL = np.eye(3)
_LEVEL.flags.writeable = False
_S = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
#: coefficients (highest power first) of s and its first four derivatives, for Horner's rule
_S_COEFFS = [[float(c) for c in _S.deriv(k).coef[::-1]] for k in range(5)]


def _horner(coeffs: list[float], x: float) -> float:
    """Polynomial value by Horner's rule (plain floats: this runs every control tick)."""
    acc = 0.0
    for c in coeffs:
        acc = acc * x + c
    return acc


@dataclass(frozen=True)
class Line:
    """Straight path start -> end; gamma(s) = start + s (end - start)."""

    start: Array
    end: Array

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float))
        object.__setattr__(self, "end", np.asarray(self.end, dtype=float))

    def derivs(self, s: float) -> list[Array]:
        """gamma and its first four derivatives in s."""
        d = self.end - self.start
        z = np.zeros(3)
        return [self.start + s * d, d, z, z, z]

    @property
    def length(self) -> float:
        """Path length, m."""
        return float(np.linalg.norm(np.asarray(self.end, float) - np.asarray(self.start, float)))


@dataclass(frozen=True)
class Arc:
    """Horizontal circular arc about `center` (radius r at the centre's height) from angle a0 by sweep."""

    center: Array
    radius: float
    angle0: float
    sweep: float

    def derivs(self, s: float) -> list[Array]:
        """gamma and its first four derivatives in s."""
        th = self.angle0 + self.sweep * s
        out = []
        for k in range(5):
            c = self.radius * self.sweep**k
            # d^k/dth^k (cos, sin) = (cos(th + k pi/2), sin(th + k pi/2))
            v = np.array([c * np.cos(th + k * np.pi / 2), c * np.sin(th + k * np.pi / 2), 0.0])
            out.append(v + (np.asarray(self.center, float) if k == 0 else 0.0))
        return out

    @property
    def length(self) -> float:
        """Path length, m."""
        return abs(self.radius * self.sweep)


def _compose(g: list[Array], s: list[float]) -> list[Array]:
    """Derivatives of gamma(s(t)) up to the fourth (Faa di Bruno)."""
    s1, s2, s3, s4 = s[1], s[2], s[3], s[4]
    return [g[0], g[1] * s1, g[2] * s1**2 + g[1] * s2,
            g[3] * s1**3 + 3 * g[2] * s1 * s2 + g[1] * s3,
            g[4] * s1**4 + 6 * g[3] * s1**2 * s2 + g[2] * (3 * s2**2 + 4 * s1 * s3) + g[1] * s4]


class AnalyticReference:
    """A sequence of rest-to-rest legs implementing `PayloadReference`, with static planned forces."""

    def __init__(self, legs: list[Line | Arc], system: SystemParams, v_max: float, a_max: float,
                 gravity: float = GRAVITY) -> None:
        self.legs = list(legs)
        self.system = system
        self.gravity = float(gravity)
        self.durations = np.array([self._duration(leg, v_max, a_max) for leg in self.legs])
        self.starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        self._starts = [float(x) for x in self.starts]
        self._p_pinv_force = allocation_pinv(system.attach_points)[:, :3]  # zero moment: only the force columns

    @property
    def duration(self) -> float:
        """Total time, s."""
        return float(self.starts[-1])

    @staticmethod
    def _kinematics(leg: Line | Arc, tau: float, period: float) -> list[Array]:
        s = [_horner(_S_COEFFS[k], tau) / period**k for k in range(5)]
        return _compose(leg.derivs(s[0]), s)

    def _duration(self, leg: Line | Arc, v_max: float, a_max: float) -> float:
        period = max(leg.length * 2.4609375 / v_max, np.sqrt(leg.length * 9.372 / a_max), 1e-3)
        for _ in range(20):
            taus = np.linspace(0.0, 1.0, 201)
            kin = [self._kinematics(leg, t, period) for t in taus]
            v = max(np.linalg.norm(k[1]) for k in kin)
            a = max(np.linalg.norm(k[2]) for k in kin)
            ratio = max(v / v_max, np.sqrt(a / a_max))
            if ratio <= 1.0 + 1e-9:
                return period
            period *= ratio * (1.0 + 1e-6)
        return period

    def sample(self, t: float) -> PayloadSetpoint:
        """The setpoint at time t, clamped to [0, duration]."""
        t = min(max(float(t), 0.0), self.duration)
        i = min(max(bisect.bisect_right(self._starts, t) - 1, 0), len(self.legs) - 1)
        tau = (t - self.starts[i]) / self.durations[i]
        p, v, a, j, s = self._kinematics(self.legs[i], tau, self.durations[i])
        z = np.zeros(3)
        forces = (self._p_pinv_force @ (self.system.payload_mass * (a + self.gravity * E3))).reshape(-1, 3)
        return PayloadSetpoint(t, p, v, a, j, s, _LEVEL, z, z, forces)


def straight_toward(start: Array, goal: Array, world: World, clearance: float, max_length: float) -> Line:
    """The longest collision-free straight leg from start toward goal (segment clearance >= clearance).

    Bisection on the fraction of the way to the goal (24 steps), capped at max_length.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    d = goal - start
    frac_max = min(1.0, max_length / max(float(np.linalg.norm(d)), 1e-9))
    if world.segment_clearance(start, start + frac_max * d) >= clearance:
        return Line(start, start + frac_max * d)
    lo, hi = 0.0, frac_max
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        if world.segment_clearance(start, start + mid * d) >= clearance:
            lo = mid
        else:
            hi = mid
    return Line(start, start + lo * d)
