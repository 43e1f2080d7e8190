"""Physical model of the cascaded system: payload, cables, three quadrotors.

Defaults are the paper's Table "param_cn" (m0 = 5 kg, J0, m_i = 1 kg, J_1..J_3,
l_i = 0.75 m). The paper gives no payload size, attach points, UAV size or
maximum thrust; docs/design.md says what we chose and why.
Frame: ENU world, FLU bodies, e3 = (0, 0, 1) points up, gravity is -g e3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .so3 import Array

GRAVITY = 9.81  # m/s^2, magnitude; the gravity vector is (0, 0, -GRAVITY) in ENU
E3 = np.array([0.0, 0.0, 1.0])


def box_size_from_inertia(mass: float, inertia_diag: ArrayLike) -> Array:
    """Edge lengths (x, y, z) of the solid box with this mass and principal inertia.

    For a solid box J_x = m (b^2 + c^2) / 12 and cyclically; solving the three
    equations gives a^2 = 6 (J_y + J_z - J_x) / m, and so on.
    """
    jx, jy, jz = np.asarray(inertia_diag, dtype=float)
    squares = 6.0 / mass * np.array([jy + jz - jx, jx + jz - jy, jx + jy - jz])
    if np.any(squares <= 0.0):
        raise ValueError("inertia violates the triangle inequality: no solid box has it")
    return np.sqrt(squares)


def equilateral_attach_points(box_size: ArrayLike, inset: float = 0.85) -> Array:
    """Three attach points on the payload's top face at 90, 210 and 330 deg (body frame).

    The triangle is centred above the centre of mass, so vertical cables share the
    weight equally, and scaled to `inset` of the largest circle that fits the face.
    """
    sx, sy, sz = np.asarray(box_size, dtype=float) / 2.0
    angles = np.deg2rad([90.0, 210.0, 330.0])
    # largest radius such that every vertex stays on the face
    limits = []
    for a in angles:
        c, s = abs(np.cos(a)), abs(np.sin(a))
        limits.append(min(sx / c if c > 1e-12 else np.inf, sy / s if s > 1e-12 else np.inf))
    radius = inset * min(limits)
    return np.stack([radius * np.cos(angles), radius * np.sin(angles), np.full(3, sz)], axis=1)


@dataclass(frozen=True)
class UavParams:
    """One quadrotor: mass, inertia, thrust limit and the cylinder that bounds its body."""

    mass: float
    inertia: Array  # 3 x 3, body FLU
    max_thrust: float  # N
    radius: float  # m, rotor-disc radius of the bounding cylinder
    height: float  # m, height of the bounding cylinder

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest sphere about the UAV centre containing its cylinder."""
        return float(np.hypot(self.radius, self.height / 2.0))


@dataclass(frozen=True)
class SystemParams:
    """Payload, cables and UAVs: everything the planner, smoother, controller and sim share."""

    payload_mass: float
    payload_inertia: Array  # 3 x 3
    payload_size: Array  # (x, y, z) edge lengths of the payload box, m
    attach_points: Array  # (n, 3) rho_i in the payload frame, m
    uavs: tuple[UavParams, ...]
    cable_lengths: Array  # (n,), m
    cable_radius: float = 0.005  # m, capsule radius used for collision checks

    @property
    def n(self) -> int:
        """Number of UAV-cable pairs (n_C in the paper)."""
        return len(self.uavs)

    @property
    def uav_masses(self) -> Array:
        """(n,) UAV masses, kg."""
        return np.array([u.mass for u in self.uavs])

    @property
    def total_mass(self) -> float:
        """Payload plus UAVs, kg."""
        return float(self.payload_mass + self.uav_masses.sum())


@dataclass(frozen=True)
class HoverEquilibrium:
    """Static hover with vertical cables: tension per cable and thrust per UAV."""

    tensions: Array  # (n,), N
    thrusts: Array  # (n,), N
    feasible: bool  # every tension positive


def hover_equilibrium(system: SystemParams) -> HoverEquilibrium:
    """Tensions and thrusts that hold the level payload still under vertical cables.

    Force balance sum T_i = m0 g and moment balance sum rho_i x (T_i e3) = 0 give
    three linear equations (z force, x and y moments) in the tensions T_i; with more
    than three cables the minimum-norm solution is taken.
    """
    rho = system.attach_points
    a = np.vstack([np.ones(system.n), rho[:, 1], rho[:, 0]])
    rhs = np.array([system.payload_mass * GRAVITY, 0.0, 0.0])
    tensions = np.linalg.lstsq(a, rhs, rcond=None)[0]
    thrusts = system.uav_masses * GRAVITY + tensions
    return HoverEquilibrium(tensions=tensions, thrusts=thrusts, feasible=bool(np.all(tensions > 0.0)))


def tilted_tension(system: SystemParams, tilt_rad: float) -> float:
    """Tension per cable when all cables lean by `tilt_rad` and share the weight equally."""
    return float(system.payload_mass * GRAVITY / system.n / np.cos(tilt_rad))


def system_radius(system: SystemParams, cable_tilt_max: float, payload_tilt_max: float) -> float:
    """r_min: radius of the smallest sphere about the payload centre that holds the system.

    The payload box lies within its half-diagonal at any attitude. UAV i sits at
    R0 rho_i + l_i q_i; with the payload tilted by at most `payload_tilt_max` (any
    yaw) and the cable within `cable_tilt_max` of vertical, |R0 rho_i + l_i q_i| is
    largest when the angle between R0 rho_i and q_i is smallest, max(0, phi_i -
    payload_tilt_max - cable_tilt_max), phi_i being the angle of rho_i from e3. The
    UAV adds the radius of its bounding sphere; the cable lies inside the same sphere.
    """
    half_diagonal = float(np.linalg.norm(system.payload_size) / 2.0)
    radii = [half_diagonal]
    for rho, l_i, uav in zip(system.attach_points, system.cable_lengths, system.uavs):
        r_rho = float(np.linalg.norm(rho))
        phi = float(np.arccos(np.clip(rho[2] / r_rho, -1.0, 1.0))) if r_rho > 0 else 0.0
        gap = max(0.0, phi - payload_tilt_max - cable_tilt_max)
        reach = np.sqrt(r_rho**2 + l_i**2 + 2.0 * l_i * r_rho * np.cos(gap))
        radii.append(float(reach) + max(uav.bounding_radius, system.cable_radius))
    return max(radii)
