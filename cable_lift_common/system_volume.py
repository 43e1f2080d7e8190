"""Collision volume of the whole system with python-fcl: payload box, cable capsules, UAV cylinders.

One call answers whether a configuration collides with the world (obstacles and
the workspace walls) and its minimum distance; another sweeps a time-sampled
trajectory and reports the first violation. Poses are ENU; q_i points from the
attach point to UAV i (docs/design.md, "Frames and signs").
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np
from numpy.typing import ArrayLike

from .so3 import Array
from .system_model import SystemParams
from .world import World

_WALL = 10.0  # thickness of the slabs that stand for the workspace boundary, m


@dataclass(frozen=True)
class ConfigurationCheck:
    """Result for one configuration: collision flag, minimum distance and the closest part."""

    collides: bool
    min_distance: float
    closest_part: str


@dataclass(frozen=True)
class TrajectoryCheck:
    """Result for a sampled trajectory: overall minimum distance and the first violation."""

    ok: bool
    min_distance: float
    min_distance_time: float
    first_violation_index: int | None
    first_violation_time: float | None
    first_violation_part: str | None
    first_violation_distance: float | None


def rotation_aligning_z(direction: ArrayLike) -> Array:
    """A rotation whose third column is the unit vector `direction` (shortest arc from e3)."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, d)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def _wall_boxes(world: World) -> list[tuple[Array, Array]]:
    """(centre, size) of six slabs of thickness _WALL just outside the workspace."""
    lo, hi = world.lower, world.upper
    span = hi - lo + 2 * _WALL
    mid = (lo + hi) / 2.0
    walls = []
    for axis in range(3):
        for side, face in ((-1, lo[axis]), (1, hi[axis])):
            c = mid.copy()
            c[axis] = face + side * _WALL / 2.0
            s = span.copy()
            s[axis] = _WALL
            walls.append((c, s))
    return walls


class SystemVolume:
    """The system's collision geometry against one world's obstacles and walls."""

    def __init__(self, world: World, system: SystemParams) -> None:
        self.world = world
        self.system = system
        objects = []
        for c, s, r in zip(world.centers, world.half_sizes * 2.0, world.rotations):
            objects.append(fcl.CollisionObject(fcl.Box(*s), fcl.Transform(r, c)))
        for c, s in _wall_boxes(world):
            objects.append(fcl.CollisionObject(fcl.Box(*s), fcl.Transform(np.eye(3), c)))
        self._env = fcl.DynamicAABBTreeCollisionManager()
        self._env.registerObjects(objects)
        self._env.setup()
        self._payload = fcl.CollisionObject(fcl.Box(*system.payload_size), fcl.Transform())
        self._cables = [fcl.CollisionObject(fcl.Capsule(system.cable_radius, float(l)), fcl.Transform())
                        for l in system.cable_lengths]
        self._uavs = [fcl.CollisionObject(fcl.Cylinder(u.radius, u.height), fcl.Transform()) for u in system.uavs]
        self._parts = [("payload", self._payload)] + [(f"cable {i + 1}", c) for i, c in enumerate(self._cables)] + \
            [(f"uav {i + 1}", u) for i, u in enumerate(self._uavs)]

    def _place(self, position: Array, rotation: Array, cable_dirs: Array, uav_rotations: Array | None) -> None:
        self._payload.setTransform(fcl.Transform(rotation, position))
        for i, (q, l) in enumerate(zip(cable_dirs, self.system.cable_lengths)):
            attach = position + rotation @ self.system.attach_points[i]
            uav_pos = attach + l * q
            self._cables[i].setTransform(fcl.Transform(rotation_aligning_z(q), (attach + uav_pos) / 2.0))
            r_uav = uav_rotations[i] if uav_rotations is not None else rotation_aligning_z(q)
            self._uavs[i].setTransform(fcl.Transform(r_uav, uav_pos))

    def check(self, position: ArrayLike, rotation: ArrayLike, cable_dirs: ArrayLike,
              uav_rotations: ArrayLike | None = None) -> ConfigurationCheck:
        """Distance from the system at this configuration to the world (0 when touching).

        uav_rotations defaults to each UAV's thrust axis along its cable.
        """
        self._place(np.asarray(position, float), np.asarray(rotation, float), np.asarray(cable_dirs, float),
                    None if uav_rotations is None else np.asarray(uav_rotations, float))
        best, part = np.inf, ""
        for name, obj in self._parts:
            data = fcl.DistanceData(request=fcl.DistanceRequest())
            self._env.distance(obj, data, fcl.defaultDistanceCallback)
            d = float(data.result.min_distance)
            if d < best:
                best, part = d, name
        collides = best <= 0.0
        if not collides:
            for _, obj in self._parts:
                data = fcl.CollisionData(request=fcl.CollisionRequest())
                self._env.collide(obj, data, fcl.defaultCollisionCallback)
                if data.result.is_collision:
                    collides, best = True, 0.0
                    break
        return ConfigurationCheck(collides=collides, min_distance=max(best, 0.0), closest_part=part)

    def check_trajectory(self, times: ArrayLike, positions: ArrayLike, rotations: ArrayLike,
                         cable_dirs: ArrayLike, uav_rotations: ArrayLike | None = None,
                         min_clearance: float = 0.0) -> TrajectoryCheck:
        """Check every sample; a violation is a collision or a distance below min_clearance."""
        times = np.asarray(times, float)
        best, best_t = np.inf, float(times[0]) if len(times) else 0.0
        first: tuple[int, float, str, float] | None = None
        for k in range(len(times)):
            res = self.check(positions[k], rotations[k], cable_dirs[k],
                             None if uav_rotations is None else uav_rotations[k])
            if res.min_distance < best:
                best, best_t = res.min_distance, float(times[k])
            if first is None and (res.collides or res.min_distance < min_clearance):
                first = (k, float(times[k]), res.closest_part, res.min_distance)
        return TrajectoryCheck(ok=first is None, min_distance=float(best), min_distance_time=best_t,
                               first_violation_index=None if first is None else first[0],
                               first_violation_time=None if first is None else first[1],
                               first_violation_part=None if first is None else first[2],
                               first_violation_distance=None if first is None else first[3])
