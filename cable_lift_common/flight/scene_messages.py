"""Foxglove SceneUpdates for the run's log, so Foxglove's 3D panel draws what rerun's review draws.

- `plan_scene`, once per run on /plan/scene: the obstacles (oriented cubes) and the workspace (edges);
  the Stage I tree (its edges, when the run planned); the Stage I path and its tube (a sphere per
  waypoint, of its clearance radius) when the run has a path.json; the Stage II reference (a line)
  and its planned cable forces (a segment per cable every second, from the payload along T_i q_i at
  FORCE_SCALE m/N).
- `CableScene.update`, every CABLE_EVERY-th tick on /scene/cables: each cable from its attach point to
  its UAV, coloured from T_l (green) to T_u (red), as protobuf bytes of Foxglove's schema. Every tick
  cost the lockstep flight about 15 % of its speed (x10.0 to x10.8 against x11.5 to x12.4 without,
  paper mission); the poses on /tf stay at every tick.
All in frame "world" (ENU), the parent of /tf's payload and uav<i> frames.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from cable_lift_common.flight.from_mcap import PLAN_TOPIC as FROM_MCAP_PLAN_TOPIC
from cable_lift_common.flight.mcap_reader import protobuf_class
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference
from cable_lift_common.so3 import quat_wxyz_to_rot
from cable_lift_common.vec_kernels import quats_of_rots

PLAN_TOPIC, CABLES_TOPIC = FROM_MCAP_PLAN_TOPIC, "/scene/cables"
FORCE_SCALE = 0.05  # m per N of planned cable force
REFERENCE_RATE_HZ = 10.0  # samples of the reference line
CABLE_EVERY = 10  # ticks between two cable scenes (10 Hz at the default 100 Hz controller)
FRAME = "world"

OBSTACLE, WORKSPACE, TUBE = Color(r=0.6, g=0.6, b=0.65, a=0.9), Color(r=0.4, g=0.4, b=0.4, a=1.0), \
    Color(r=0.2, g=0.7, b=0.3, a=0.15)
PATH, REFERENCE, FORCE = Color(r=0.1, g=0.5, b=0.1, a=1.0), Color(r=0.1, g=0.1, b=0.1, a=1.0), \
    Color(r=0.8, g=0.3, b=0.0, a=1.0)
TREE = Color(r=0.3, g=0.5, b=0.8, a=0.5)


def tension_share(tensions: np.ndarray, t_low: float, t_high: float) -> np.ndarray:
    """Where each tension lies between T_l (0) and T_u (1), clipped: what a cable's colour shows."""
    return np.clip((np.asarray(tensions, dtype=float) - t_low) / (t_high - t_low), 0.0, 1.0)


def attach_points_world(positions: np.ndarray, rotations: np.ndarray, attach_points: np.ndarray) -> np.ndarray:
    """(K, n, 3) cable attach points x_0 + R_0 rho_i in the world, for payload poses (K, 3) and (K, 3, 3)."""
    return np.asarray(positions)[:, None, :] + np.einsum("kab,ib->kia", rotations, np.asarray(attach_points))


def foxglove_timestamp(ns: int) -> Timestamp:
    """A Foxglove timestamp from ns of simulated time."""
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _pose(position: np.ndarray, q_wxyz: np.ndarray = (1.0, 0.0, 0.0, 0.0)) -> Pose:
    return Pose(position=Vector3(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(x=float(q_wxyz[1]), y=float(q_wxyz[2]), z=float(q_wxyz[3]), w=float(q_wxyz[0])))


def _points(xyz: np.ndarray) -> list[Point3]:
    return [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in np.asarray(xyz, dtype=float)]


def _entity(ident: str, ns: int, **primitives: Any) -> SceneEntity:
    return SceneEntity(timestamp=foxglove_timestamp(ns), frame_id=FRAME, id=ident, **primitives)


def _line(kind: Any, xyz: np.ndarray, color: Color, thickness: float) -> LinePrimitive:
    return LinePrimitive(type=kind, points=_points(xyz), color=color, thickness=thickness, scale_invariant=False)


def _workspace_edges(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The 12 edges of the workspace box as 24 points (a line list)."""
    c = np.array([[(lower, upper)[(i >> k) & 1][k] for k in range(3)] for i in range(8)])
    edges = [(i, i ^ (1 << k)) for i in range(8) for k in range(3) if not i & (1 << k)]
    return np.array([c[j] for edge in edges for j in edge])


def plan_scene(mission: Mission, reference: PayloadReference, path_json: Path | None,
               tree_segments: np.ndarray | None = None, ns: int = 0) -> SceneUpdate:
    """The plan as Foxglove draws it (see the module docstring); `tree_segments` (E, 2, 3): the Stage I tree's
    edges, when this run planned."""
    world = mission.world
    quats = quats_of_rots(world.rotations)
    cubes = [CubePrimitive(pose=_pose(c, q), size=Vector3(x=float(2 * h[0]), y=float(2 * h[1]), z=float(2 * h[2])),
                           color=OBSTACLE)
             for c, h, q in zip(world.centers, world.half_sizes, quats)]
    entities = [_entity("obstacles", ns, cubes=cubes),
                _entity("workspace", ns, lines=[_line(LinePrimitiveLineType.LineList,
                                                      _workspace_edges(world.lower, world.upper), WORKSPACE, 0.03)])]
    if path_json is not None and path_json.is_file():
        path = json.loads(path_json.read_text(encoding="utf-8"))
        waypoints, radii = np.asarray(path["waypoints"], dtype=float), np.asarray(path["radii"], dtype=float)
        spheres = [SpherePrimitive(pose=_pose(p), size=Vector3(x=2 * float(r), y=2 * float(r), z=2 * float(r)),
                                   color=TUBE)
                   for p, r in zip(waypoints, radii)]
        entities += [_entity("stage1_path", ns, lines=[_line(LinePrimitiveLineType.LineStrip, waypoints, PATH, 0.04)]),
                     _entity("tube", ns, spheres=spheres)]
    if tree_segments is not None and len(tree_segments):
        entities.append(_entity("stage1_tree", ns, lines=[_line(LinePrimitiveLineType.LineList,
                                                                np.asarray(tree_segments).reshape(-1, 3), TREE,
                                                                0.01)]))
    times = np.append(np.arange(0.0, reference.duration, 1.0 / REFERENCE_RATE_HZ), reference.duration)
    samples = [reference.sample(float(t)) for t in times]
    line = np.array([s.position for s in samples])
    forces = []
    for s in samples[::int(REFERENCE_RATE_HZ)]:
        for f in np.asarray(s.cable_forces):
            forces += [s.position, s.position + FORCE_SCALE * f]
    entities += [_entity("reference", ns, lines=[_line(LinePrimitiveLineType.LineStrip, line, REFERENCE, 0.04)]),
                 _entity("planned_cable_forces", ns, lines=[_line(LinePrimitiveLineType.LineList, np.array(forces),
                                                                  FORCE, 0.02)])]
    return SceneUpdate(entities=entities)


class CableScene:
    """The cables of one tick as an encoded SceneUpdate: attach point (payload pose and rho_i) to UAV, coloured
    from T_l to T_u. Filled into one protobuf message built from Foxglove's own schema and serialized by
    protobuf's encoder: a fifth of the cost of building foxglove-sdk's objects each tick (measured)."""

    SCHEMA = SceneUpdate.get_schema()

    def __init__(self, attach_points: np.ndarray, tension_min: float, tension_max: float) -> None:
        self.attach_points = np.asarray(attach_points, dtype=float)
        self.low, self.high = float(tension_min), float(tension_max)
        self._message = protobuf_class(bytes(self.SCHEMA.data), self.SCHEMA.name)()
        entity = self._message.entities.add(frame_id=FRAME, id="cables")
        self._stamp = entity.timestamp
        self._line = entity.lines.add(thickness=0.03, scale_invariant=False)
        self._line.type = self._line.LINE_LIST
        n = len(self.attach_points)
        for _ in range(2 * n):
            self._line.points.add()
            self._line.colors.add(b=0.15, a=1.0)

    @classmethod
    def for_mission(cls, mission: Any) -> "CableScene":
        """The cables of a mission's system, coloured over its [T_l, T_u]."""
        return cls(mission.system.attach_points, mission.limits.tension_min, mission.limits.tension_max)

    def update(self, truth: Any, ns: int) -> bytes:
        """The encoded SceneUpdate of one GroundTruth (payload pose, UAV positions, tensions)."""
        r = quat_wxyz_to_rot(truth.payload_quaternion_wxyz)
        attach = attach_points_world(np.asarray([truth.payload_position]), r[None], self.attach_points)[0].tolist()
        uavs = truth.uav_positions
        share = tension_share(truth.tensions, self.low, self.high).tolist()
        self._stamp.seconds, self._stamp.nanos = ns // 1_000_000_000, ns % 1_000_000_000
        points, colors = self._line.points, self._line.colors
        for i, s in enumerate(share):
            a, u = points[2 * i], points[2 * i + 1]
            a.x, a.y, a.z = attach[i]
            u.x, u.y, u.z = uavs[3 * i], uavs[3 * i + 1], uavs[3 * i + 2]
            for c in (colors[2 * i], colors[2 * i + 1]):
                c.r, c.g = s, 0.8 * (1.0 - s)
        return self._message.SerializeToString()
