"""A run as a rerun recording, built from its MCAP alone: the 3D scene on simulated time and the paper's time
series (Figs. 4 to 8), laid out by a blueprint.

Entities: `world/obstacles` and `world/workspace` (boxes), `world/reference` and `world/flown` (the payload's
planned and flown paths), `world/payload` and `world/uav<i>` (Transform3D per tick, with a box each),
`world/cables` (a line per cable and tick, coloured by tension from T_l green to T_u red), `world/plan/...`
(the Stage I tree, path and tube and the planned cable forces, when the log holds the plan); `plots/position`,
`plots/attitude`, `plots/config_errors` (log10), `plots/swing`, `plots/tension` (with T_l and T_u),
`plots/thrust`; `events` (TextLog). Everything per tick goes in with `send_columns`, one call per entity.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cable_lift_common.flight.from_mcap import RunRecord
from cable_lift_common.flight.metrics import (
    attitude_errors_rad,
    cable_config_errors_of,
    swing_angles_rad,
    uav_config_errors_of,
)
from cable_lift_common.flight.scene_messages import attach_points_world, tension_share
from cable_lift_common.mission import Mission
from cable_lift_common.vec_kernels import quats_of_rots, rots_of_quats

TIMELINE = "sim_time"
UAV_HALF_SIZE = (0.25, 0.25, 0.05)  # m: a drawn quadrotor body, not a collision volume
LEVELS = {"info": "INFO", "warning": "WARN", "error": "ERROR"}


def quaternions_to_rotations(q_wxyz: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of quaternions (..., 4) (w, x, y, z), normalized first."""
    q = np.ascontiguousarray(q_wxyz, dtype=float)
    return rots_of_quats(q.reshape(-1, 4)).reshape(*q.shape[:-1], 3, 3)


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.concatenate([q_wxyz[..., 1:], q_wxyz[..., :1]], axis=-1)


def tension_colors(tensions: np.ndarray, t_low: float, t_high: float) -> np.ndarray:
    """RGBA (..., 4) uint8: green at T_l, red at T_u, clipped outside."""
    s = tension_share(tensions, t_low, t_high)
    rgba = np.empty((*np.shape(tensions), 4), dtype=np.uint8)
    rgba[..., 0], rgba[..., 1], rgba[..., 2], rgba[..., 3] = 255 * s, 200 * (1 - s), 40, 255
    return rgba


class _Series:
    """Per-tick arrays of the run, over the ticks that have truth (and control, for the reference)."""

    def __init__(self, run: RunRecord) -> None:
        ticks = sorted(run.truth)
        g = [run.truth[k] for k in ticks]
        self.n = len(g[0].tensions)
        self.t = np.array([x.t for x in g])
        self.position = np.array([x.payload_position for x in g])
        self.quaternion = np.array([x.payload_quaternion_wxyz for x in g])
        self.uav_positions = np.array([x.uav_positions for x in g]).reshape(-1, self.n, 3)
        self.uav_quaternions = np.array([x.uav_quaternions_wxyz for x in g]).reshape(-1, self.n, 4)
        self.cable_directions = np.array([x.cable_directions for x in g]).reshape(-1, self.n, 3)
        self.tensions = np.array([x.tensions for x in g])
        self.thrusts = np.array([x.thrusts for x in g])
        both = [k for k in ticks if k in run.control]
        c = [run.control[k] for k in both]
        index = {k: i for i, k in enumerate(ticks)}
        self.ref_rows = np.array([index[k] for k in both], dtype=int)  # rows of the truth arrays with control
        self.ref_position = np.array([x.setpoint_position for x in c]).reshape(-1, 3)
        self.ref_quaternion = np.array([x.setpoint_quaternion_wxyz for x in c]).reshape(-1, 4)
        self.cable_desired = np.array([x.cable_directions_desired for x in c]).reshape(-1, self.n, 3)
        self.uav_quaternions_desired = np.array([x.uav_quaternions_desired_wxyz for x in c]).reshape(-1, self.n, 4)


def _times(t: np.ndarray) -> list[rr.TimeColumn]:
    return [rr.TimeColumn(TIMELINE, duration=t)]


def _scene(rec: rr.RecordingStream, s: _Series, mission: Mission) -> None:
    world, sysp, lim = mission.world, mission.system, mission.limits
    if len(world.boxes):
        rec.log("world/obstacles", rr.Boxes3D(centers=world.centers, half_sizes=world.half_sizes,
                                              quaternions=_xyzw(quats_of_rots(world.rotations)),
                                              colors=[150, 150, 160, 255], fill_mode="solid"), static=True)
    rec.log("world/workspace", rr.Boxes3D(centers=[(world.lower + world.upper) / 2],
                                          half_sizes=[(world.upper - world.lower) / 2], colors=[90, 90, 90, 255]),
            static=True)
    if len(s.ref_position):
        rec.log("world/reference", rr.LineStrips3D([s.ref_position], colors=[40, 40, 40, 255], radii=0.02),
                static=True)
    rec.log("world/flown", rr.LineStrips3D([s.position], colors=[30, 110, 220, 255], radii=0.02), static=True)
    rec.log("world/payload", rr.Boxes3D(half_sizes=[np.asarray(sysp.payload_size) / 2], colors=[230, 160, 40, 255],
                                        fill_mode="solid"), static=True)
    rec.send_columns("world/payload", _times(s.t),
                     rr.Transform3D.columns(translation=s.position, quaternion=_xyzw(s.quaternion)))
    for i in range(s.n):
        rec.log(f"world/uav{i + 1}", rr.Boxes3D(half_sizes=[UAV_HALF_SIZE], colors=[60, 60, 60, 255],
                                                fill_mode="solid"), static=True)
        rec.send_columns(f"world/uav{i + 1}", _times(s.t),
                         rr.Transform3D.columns(translation=s.uav_positions[:, i],
                                                quaternion=_xyzw(s.uav_quaternions[:, i])))
    attach = attach_points_world(s.position, quaternions_to_rotations(s.quaternion), sysp.attach_points)
    strips = np.stack([attach, s.uav_positions], axis=2).reshape(-1, 2, 3)
    colors = tension_colors(s.tensions, lim.tension_min, lim.tension_max).reshape(-1, 4)
    rec.send_columns("world/cables", _times(s.t),
                     rr.LineStrips3D.columns(strips=strips, colors=colors, radii=np.full(len(strips), 0.015))
                     .partition([s.n] * len(s.t)))


def _series(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray, name: str,
            color: tuple[int, int, int] | None = None) -> None:
    rec.log(path, rr.SeriesLines(names=name, colors=None if color is None else [color]), static=True)
    rec.send_columns(path, _times(t), rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _points(line: Any) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in line.points], dtype=float).reshape(-1, 3)


def _plan(rec: rr.RecordingStream, plan: Any) -> None:
    """The plan the log recorded (/plan/scene): Stage I tree, path and tube, the planned cable forces."""
    entities = {e.id: e for e in plan.entities}
    if "tube" in entities:
        spheres = entities["tube"].spheres
        rec.log("world/plan/tube", rr.Ellipsoids3D(
            centers=[[s.pose.position.x, s.pose.position.y, s.pose.position.z] for s in spheres],
            half_sizes=[[s.size.x / 2, s.size.y / 2, s.size.z / 2] for s in spheres], colors=[50, 180, 80, 40],
            fill_mode="solid"), static=True)
    if "stage1_path" in entities:
        rec.log("world/plan/stage1_path", rr.LineStrips3D([_points(entities["stage1_path"].lines[0])],
                                                          colors=[30, 130, 30, 255], radii=0.03), static=True)
    if "stage1_tree" in entities:
        segments = _points(entities["stage1_tree"].lines[0]).reshape(-1, 2, 3)
        rec.log("world/plan/stage1_tree", rr.LineStrips3D(segments, colors=[80, 130, 200, 120], radii=0.005),
                static=True)
    if "planned_cable_forces" in entities:
        segments = _points(entities["planned_cable_forces"].lines[0]).reshape(-1, 2, 3)
        rec.log("world/plan/cable_forces", rr.LineStrips3D(segments, colors=[200, 80, 0, 255], radii=0.01),
                static=True)


def _plots(rec: rr.RecordingStream, s: _Series, mission: Mission) -> None:
    lim = mission.limits
    rows, t_ref = s.ref_rows, s.t[s.ref_rows]
    for k, axis in enumerate("xyz"):
        _series(rec, f"plots/position/{axis}/payload", s.t, s.position[:, k], f"{axis} payload")
        if len(rows):
            _series(rec, f"plots/position/{axis}/reference", t_ref, s.ref_position[:, k], f"{axis} reference",
                    (40, 40, 40))
    if len(rows):
        r, r_ref = quaternions_to_rotations(s.quaternion[rows]), quaternions_to_rotations(s.ref_quaternion)
        _series(rec, "plots/attitude/error_deg", t_ref, np.degrees(attitude_errors_rad(r, r_ref)),
                "payload attitude error (deg)")
        cable_err = cable_config_errors_of(s.cable_directions[rows], s.cable_desired)
        uav_err = uav_config_errors_of(quaternions_to_rotations(s.uav_quaternions[rows]),
                                       quaternions_to_rotations(s.uav_quaternions_desired))
        for i in range(s.n):
            _series(rec, f"plots/config_errors/cable{i + 1}", t_ref, np.log10(np.maximum(cable_err[:, i], 1e-12)),
                    f"log10 cable {i + 1}: 1 - q_d.q")
            _series(rec, f"plots/config_errors/uav{i + 1}", t_ref, np.log10(np.maximum(uav_err[:, i], 1e-12)),
                    f"log10 UAV {i + 1}: tr(I - R_d^T R)/2")
    swing = np.degrees(swing_angles_rad(s.cable_directions))
    for i in range(s.n):
        _series(rec, f"plots/swing/cable{i + 1}", s.t, swing[:, i], f"cable {i + 1} swing (deg)")
        _series(rec, f"plots/tension/cable{i + 1}", s.t, s.tensions[:, i], f"T_{i + 1} (N)")
        _series(rec, f"plots/thrust/uav{i + 1}", s.t, s.thrusts[:, i], f"f_{i + 1} (N)")
    for name, value in (("T_l", lim.tension_min), ("T_u", lim.tension_max)):
        _series(rec, f"plots/tension/{name}", s.t[[0, -1]], [value, value], f"{name} (N)", (200, 0, 0))


def _events(rec: rr.RecordingStream, run: RunRecord) -> None:
    if run.events:
        rec.send_columns("events", _times(np.array([e.t for e in run.events])),
                         rr.TextLog.columns(text=[f"{e.source}: {e.kind}: {e.text}" for e in run.events],
                                            level=[LEVELS.get(e.level, "INFO") for e in run.events]))


def blueprint() -> rrb.Blueprint:
    """The layout: the 3D scene beside the time series of the paper's figures, the events below."""
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial3DView(origin="/world", name="scene"), rrb.TextLogView(origin="/events",
                                                                                        name="events"),
                     row_shares=[4, 1]),
        rrb.Vertical(rrb.TimeSeriesView(origin="/plots/position", name="payload position (cf. Fig. 4a)"),
                     rrb.TimeSeriesView(origin="/plots/attitude", name="payload attitude error (cf. Fig. 4b)"),
                     rrb.TimeSeriesView(origin="/plots/config_errors", name="configuration errors, log10 (Figs. 6-7)"),
                     rrb.TimeSeriesView(origin="/plots/swing", name="swing angles (cf. Fig. 8)"),
                     rrb.TimeSeriesView(origin="/plots/tension", name="tensions with T_l, T_u (cf. Fig. 5)"),
                     rrb.TimeSeriesView(origin="/plots/thrust", name="thrusts")),
        column_shares=[3, 2]))


def record_run(rec: rr.RecordingStream, run: RunRecord, mission: Mission) -> None:
    """Log the whole run into `rec` (which already has its sink: a file or a viewer)."""
    if not run.truth:
        raise ValueError("the log holds no ground truth")
    rec.send_blueprint(blueprint())
    s = _Series(run)
    _scene(rec, s, mission)
    if run.plan is not None:
        _plan(rec, run.plan)
    _plots(rec, s, mission)
    _events(rec, run)
