"""Stage II end to end: pre-checks, knots, time allocation, SOCP, dense check, tighten-and-resolve, output.

`smooth_path(mission, waypoints, radii, out_dir=None, console=None) -> Stage2Result` is the one
public entry (also used by `ground-station smooth` and `plan`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from cable_lift_common.errors import NoSolutionError, UserError
from cable_lift_common.mission import Mission
from cable_lift_common.so3 import Array
from cable_lift_common.system_model import E3, GRAVITY, hover_equilibrium
from cable_lift_common.system_volume import SystemVolume
from cable_lift_common.trajectory_file import PiecewisePolynomial, Trajectory

from .attitude import level_reference, moment_map, moment_reference
from .basis import segment_samples
from .closed_form import min_derivative_trajectory
from .constraints import equality_constraints
from .corridor import Corridor, assign_balls, build_corridor
from .pinned_knots import pinned_allocation
from .prechecks import check_physics
from .socp import INFEASIBLE_STATUSES, SocpInputs, SocpResult, solve_socp
from .timing import (
    SampleLimits,
    allocate_durations,
    cone_contains,
    every_knot_stops,
    paper_durations,
    project_to_tilt_cone,
    stop_and_go_allocation,
    trapezoid_durations,
)
from .verify import DenseCheck, dense_check, interpolate_forces

_MAX_SAMPLES_PER_SEGMENT = 96
_MIN_BALL_ROOM = 0.1  # m: smallest corridor ball preferred (before the margin)
_RADIUS_TOLERANCE = 0.01  # m: rounding allowed in a path file's radii


@dataclass
class Attempt:
    """One solve + dense check: what was tried and what came out."""

    duration_s: float
    samples: int
    margin: float
    socp: SocpResult
    check: DenseCheck | None
    check_time_s: float


@dataclass
class Stage2Result:
    """The verified trajectory, its reference, and the figures of the `stage2` JSON object."""

    status: str
    verified: bool
    poly: PiecewisePolynomial
    sample_times: Array
    forces: Array
    check: DenseCheck
    reference: Trajectory
    attempts: list[Attempt]
    waypoints: Array
    radii: Array
    knots: Array
    pinned_knots: dict[int, float]
    allocation_rounds: int
    closed_form_time_s: float
    initial_feasible: bool
    derivative_order: int
    files: dict[str, str] = field(default_factory=dict)

    def equality_residual(self) -> float:
        """How exactly the knots, continuity and rest conditions hold (eq:waypoint_continuity_cn)."""
        return _equality_residual(self.poly, self.knots, self.derivative_order)

    def summary(self) -> dict[str, Any]:
        """The issue's "stage2" object (first twelve keys) plus details under other keys."""
        last = self.attempts[-1]
        c = self.check
        return {
            "status": self.status, "verified": self.verified, "duration_s": self.poly.duration,
            "segments": int(len(self.poly.durations)),
            "compile_time_s": last.socp.compile_time_s, "solve_time_s": last.socp.solve_time_s,
            "max_speed_mps": c.max_speed, "max_accel_mps2": c.max_accel, "min_tension_n": c.min_tension,
            "max_tension_n": c.max_tension, "max_tilt_deg": c.max_tilt_deg, "min_clearance_m": c.min_clearance,
            "solver": last.socp.solver, "solver_status": last.socp.status, "iterations": last.socp.iterations,
            "solver_note": last.socp.note, "attempts": len(self.attempts),
            "total_compile_time_s": sum(a.socp.compile_time_s for a in self.attempts),
            "total_solve_time_s": sum(a.socp.solve_time_s for a in self.attempts),
            "dense_check_time_s": sum(a.check_time_s for a in self.attempts),
            "closed_form_time_s": self.closed_form_time_s, "samples": int(len(self.sample_times)),
            "dense_samples": c.samples, "fcl_checks": c.fcl_checks, "min_clearance_exact": c.min_clearance_exact,
            "min_vertical_force_n": c.min_vertical, "max_payload_tilt_deg": c.max_payload_tilt_deg,
            "tube_waypoints": int(len(self.waypoints)), "initial_feasible": self.initial_feasible,
            "pinned_knots": [[k, f] for k, f in sorted(self.pinned_knots.items())],
            "allocation_rounds": self.allocation_rounds,
            "waypoint_continuity_residual": self.equality_residual(),
            "attempt_log": [{"duration_s": a.duration_s, "samples": a.samples, "status": a.socp.status,
                             "violations": list(a.check.violations) if a.check is not None else []}
                            for a in self.attempts],
            "violations": list(c.violations), "files": dict(self.files),
        }


def _equality_residual(poly: PiecewisePolynomial, knots: Array, r: int) -> float:
    """Largest residual of the paper's A_eq c = b_eq (eq:waypoint_continuity_cn, rows normalized)."""
    a, b = equality_constraints(knots, poly.durations, poly.degree, r)
    return float(np.abs(a @ poly.coefficients.reshape(-1, 3) - b).max())


def _validate_tube(mission: Mission, waypoints: Array, radii: Array) -> None:
    """Refuse a malformed tube (exit 2): shapes, waypoints closer than r_min to obstacles, radii above the clearance.

    The corridor uses exact clearances, so radii only have to be consistent with this world (a
    radius above the clearance by more than rounding means another world).
    """
    if waypoints.ndim != 2 or waypoints.shape[1] != 3 or len(waypoints) < 2 or radii.shape != (len(waypoints),):
        raise UserError("the path needs at least two [x, y, z] waypoints and one radius per waypoint")
    if np.any(np.linalg.norm(np.diff(waypoints, axis=0), axis=1) < 1e-6):
        raise UserError("the path repeats a waypoint; remove consecutive duplicates")
    r_min = mission.r_min
    clear = mission.world.clearance(waypoints)
    if np.any(clear < r_min - 1e-6):
        k = int(np.argmin(clear))
        raise UserError(f"waypoint {k} {waypoints[k].round(3).tolist()} has clearance {clear[k]:.3f} m, below the "
                        f"system radius r_min = {r_min:.3f} m; re-plan the path with the same mission")
    if np.any(radii > clear + _RADIUS_TOLERANCE):
        k = int(np.argmax(radii - clear))
        raise UserError(f"tube radius {radii[k]:.3f} m at waypoint {k} exceeds its clearance {clear[k]:.3f} m: "
                        "the path was not planned in this mission's world")


def _sample_limits(mission: Mission, margin: float, tilt_margin_deg: float) -> SampleLimits:
    """The mission limits tightened by the margins, for use at the samples.

    Tension bounds move towards the hover tension by the fraction `margin` of their distance to it,
    so tightening never removes hover itself from the feasible set.
    """
    lim = mission.limits
    hover = hover_equilibrium(mission.system).tensions
    return SampleLimits(v_max=lim.v_max * (1.0 - margin), a_max=lim.a_max * (1.0 - margin),
                        tension_min=lim.tension_min + margin * (float(hover.min()) - lim.tension_min),
                        tension_max=lim.tension_max - margin * (lim.tension_max - float(hover.max())),
                        tilt_max_rad=np.deg2rad(max(lim.tilt_max_deg - tilt_margin_deg, 0.5 * lim.tilt_max_deg)))


def _relax_hint(kinds: set[str], status: str) -> str:
    """Which bound to relax, from the violations of the last attempt."""
    if status in INFEASIBLE_STATUSES:
        return ("no trajectory fits these durations and the corridor: raise smoother.max_attempts (each attempt "
                "lengthens the durations) or smoother.time_scale; if it persists the tube is too narrow: lower "
                "limits.clearance_margin or smoother.corridor_margin, or re-plan with a wider tube")
    hints = {"speed": "raise limits.v_max", "accel": "raise limits.a_max",
             "tension": "raise limits.tension_max (T_u) or lower limits.tension_min (T_l)",
             "tilt": "raise limits.tilt_max_deg (alpha_u)", "payload_tilt": "raise limits.payload_tilt_max_deg",
             "clearance": "re-plan with a wider tube or raise smoother.corridor_margin"}
    return "; ".join(hints[k] for k in sorted(kinds)) or "raise smoother.max_attempts"


def smooth_path(mission: Mission, waypoints: Any, radii: Any, out_dir: str | Path | None = None,
                console: Console | None = None) -> Stage2Result:
    """Stage II: the verified tension-aware trajectory through the Stage I tube (NoSolutionError: exit 3)."""
    console = console or Console(quiet=True)
    params, system, lim = mission.spec.smoother, mission.system, mission.limits
    check_physics(lim, system)
    waypoints, radii = np.asarray(waypoints, float), np.asarray(radii, float)
    _validate_tube(mission, waypoints, radii)
    n, r, nc, m0 = params.poly_degree, params.derivative_order, system.n, system.payload_mass
    if n < 2 * r - 1:
        raise UserError(f"smoother.poly_degree = {n} is below 2 r - 1 = {2 * r - 1}; raise it")
    r_min = mission.r_min
    corridor = build_corridor(mission.world, waypoints, r_min, params.knot_slack, params.merge_waypoints,
                              params.max_segment_length)
    knots = corridor.knots
    lengths = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    yaw = np.deg2rad(params.reference_yaw_deg)
    volume = SystemVolume(mission.world, system)

    margin = params.limit_margin
    per_seg = np.maximum(params.samples_per_segment, np.ceil(lengths / params.sample_spacing)).astype(int)
    slim = _sample_limits(mission, margin, params.tilt_margin_deg)
    t0 = time.perf_counter()
    min_derivative_trajectory(knots, trapezoid_durations(knots, lim.v_max, lim.a_max), n, r)
    closed_form_time = time.perf_counter() - t0  # the floor: one unconstrained solve

    def samples(durations: Array) -> Array:
        return np.clip(np.maximum(per_seg, np.ceil(durations / params.sample_interval_s)), None,
                       _MAX_SAMPLES_PER_SEGMENT).astype(int)

    def allocate(pinned: Mapping[int, float]) -> Array:
        if params.time_allocation == "paper":
            return params.time_scale * paper_durations(knots, params.v_ref)
        return params.time_scale * allocate_durations(knots, slim, m0, nc, per_seg * params.dense_factor, n, r,
                                                      params.time_iterations, params.max_duration_ratio, pinned)

    def room(points: Array) -> Array:
        return mission.world.clearance(points) - r_min

    try:
        plan = pinned_allocation(knots, allocate, samples, room, n, r)
    except ValueError:
        raise NoSolutionError("no time scaling makes the cable forces of the initial trajectory feasible; "
                              "raise limits.tension_max or limits.tilt_max_deg") from None
    durations, pinned = plan.durations, plan.pinned
    every_knot = every_knot_stops(len(knots))
    stop_and_go = stop_and_go_allocation(knots, slim, m0, nc, per_seg * params.dense_factor, n, r)
    if params.time_allocation == "limits" and stop_and_go.sum() < durations.sum():
        durations, pinned = (1.0 + 1e-6) * stop_and_go, every_knot  # stopping everywhere is even faster
    attempts: list[Attempt] = []
    initial_feasible = False
    for attempt in range(params.max_attempts):
        per_seg = samples(durations)
        inp, times, initial_feasible = prepare_inputs(mission, corridor, durations, per_seg, slim, pinned)
        sol = solve_socp(inp, params)
        if sol.note:
            console.print(f"[yellow]{sol.note}[/yellow]")
        if sol.poly is None:
            attempts.append(Attempt(float(durations.sum()), len(times), margin, sol, None, 0.0))
            console.print(f"attempt {attempt + 1}: {sol.solver} status {sol.status}; stretching durations and "
                          "keeping the corridor around the stop-at-knots reference")
            # from now on: balls that contain the stop-at-every-knot reference, and at least its durations,
            # at which that reference is feasible, so the program is feasible again
            stop_and_go = (1.0 + 1e-6) * stop_and_go_allocation(knots, slim, m0, nc, per_seg * params.dense_factor,
                                                                 n, r)
            durations = np.maximum(durations * params.time_stretch, stop_and_go) if pinned == every_knot \
                else stop_and_go
            pinned = every_knot
            continue
        t1 = time.perf_counter()
        _, _, dense_times = segment_samples(durations, per_seg * params.dense_factor)
        chk = dense_check(mission, volume, sol.poly, times, sol.forces, lambda t: level_reference(t, yaw),
                          dense_times, params.fcl_max_checks)
        attempts.append(Attempt(float(durations.sum()), len(times), margin, sol, chk, time.perf_counter() - t1))
        if chk.ok:
            result = Stage2Result(status=sol.status, verified=True, poly=sol.poly, sample_times=times,
                                  forces=sol.forces, check=chk, reference=_reference(mission, sol, times, yaw),
                                  attempts=attempts, waypoints=waypoints, radii=radii, knots=knots,
                                  pinned_knots=pinned, allocation_rounds=plan.rounds,
                                  closed_form_time_s=closed_form_time, initial_feasible=initial_feasible,
                                  derivative_order=r)
            return _write(mission, result, out_dir, console)
        console.print(f"attempt {attempt + 1}: dense check failed ({'; '.join(chk.violations)}); tightening")
        per_seg = np.minimum(2 * per_seg, _MAX_SAMPLES_PER_SEGMENT)
        margin = min(2 * margin if margin > 0 else 0.02, 0.3)
        slim = _sample_limits(mission, margin, 2 * params.tilt_margin_deg * (attempt + 1))
        if chk.kinds & {"speed", "accel", "tension", "tilt"}:
            durations = durations * params.time_stretch
    last = attempts[-1]
    kinds = last.check.kinds if last.check is not None else set()
    raise NoSolutionError(f"no verified trajectory after {len(attempts)} attempts (last: {last.socp.solver} "
                          f"{last.socp.status}, duration {last.duration_s:.1f} s"
                          + (f"; {'; '.join(last.check.violations)}" if last.check is not None else "")
                          + f"). To relax: {_relax_hint(kinds, last.socp.status)}")


def prepare_inputs(mission: Mission, corridor: Corridor, durations: Array, per_seg: Array, slim: SampleLimits,
                   pinned: Mapping[int, float]) -> tuple[SocpInputs, Array, bool]:
    """SOCP inputs for these durations: samples, the reference r_k^(0) and its F^(0) (eq:F0_guess_cn), corridor
    balls holding that reference, fixed attitude references.

    r_k^(0) is the minimum-derivative shape pinned at the knots `pinned` (pinned_knots.py). Returns the
    inputs, the sample times and whether F^(0) already meets the force bounds.
    """
    params, system = mission.spec.smoother, mission.system
    n, r, nc, m0 = params.poly_degree, params.derivative_order, system.n, system.payload_mass
    knots = corridor.knots
    seg, tau, times = segment_samples(durations, per_seg)
    init = min_derivative_trajectory(knots, durations, n, r, pinned)
    share = m0 * (init.evaluate(times, 2) + GRAVITY * E3) / nc
    f0 = np.repeat(project_to_tilt_cone(share, slim.tilt_max_rad)[:, None, :], nc, axis=1)
    p0 = init.evaluate(times)
    centres, radii = assign_balls(corridor, p0, mission.world.clearance(p0) - mission.r_min, seg, tau, _MIN_BALL_ROOM,
                                  params.corridor_margin)
    att = level_reference(times, np.deg2rad(params.reference_yaw_deg))
    inp = SocpInputs(knots=knots, durations=durations, segments=seg, tau=tau, limits=slim,
                     corridor_centres=centres, corridor_radii=radii,
                     moment_blocks=moment_map(att, system.attach_points),
                     moment_ref=moment_reference(att, system.payload_inertia), payload_mass=m0, cables=nc,
                     initial_forces=f0, pinned=dict(pinned))
    return inp, times, bool(np.all(cone_contains(f0, slim)))


def sampled_reference(poly: PiecewisePolynomial, sample_times: Array, forces: Array, m0: float, yaw: float,
                      rate_hz: float) -> dict[str, Array]:
    """The reference at a fixed rate (last sample at the end): derivatives, attitude, rates, forces."""
    t = np.arange(0.0, poly.duration, 1.0 / rate_hz)
    t = np.append(t, poly.duration) if poly.duration - t[-1] > 1e-9 else t
    d = [poly.evaluate(t, q) for q in range(5)]
    att = level_reference(t, yaw)
    return {"t": t, "position": d[0], "velocity": d[1], "acceleration": d[2], "jerk": d[3], "snap": d[4],
            "rotation": att.rotations, "angular_velocity": att.angular_velocity,
            "angular_acceleration": att.angular_acceleration,
            "cable_forces": interpolate_forces(sample_times, forces, t, d[2], m0)}


def _reference(mission: Mission, sol: SocpResult, times: Array, yaw: float) -> Trajectory:
    """The verified trajectory as a PayloadReference sampled at the output rate."""
    params = mission.spec.smoother
    samples = sampled_reference(sol.poly, times, sol.forces, mission.system.payload_mass, yaw, params.output_rate_hz)
    header = {"mission": mission.name, "derivative_order": params.derivative_order, "rate_hz": params.output_rate_hz,
              "status": sol.status, "verified": True, "solver": sol.solver}
    return Trajectory(sol.poly, samples, header)


def _write(mission: Mission, result: Stage2Result, out_dir: str | Path | None, console: Console) -> Stage2Result:
    """Write the trajectory file and plots when out_dir is given, and say what was found."""
    if out_dir is not None:
        from .plots import write_plots  # matplotlib only when plotting

        out = Path(out_dir)
        result.files["trajectory"] = str(result.reference.save(out / "trajectory.npz"))
        result.files.update(write_plots(mission, result, out))
    last = result.attempts[-1].socp
    console.print(f"Stage II: {last.status} ({last.solver}), verified, duration {result.poly.duration:.1f} s, "
                  f"{len(result.poly.durations)} segments, {len(result.attempts)} attempt(s)")
    return result
