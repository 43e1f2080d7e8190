"""`python -m closed_loop.bench [MISSION] [--reference FILE]`: the figures of docs/benchmarks.md, "Dynamics and control".

1. integrator: RK4 + projection against DOP853 (rtol = atol = 1e-12) on a forced 2 s manoeuvre,
   per physics step, with the cost of one step (the default step is chosen from this table);
   and the closed loop's sensitivity to the step;
2. fidelity on the mission's default analytic reference at the default rates, with the
   real-time factor of the in-process loop;
3. convergence from 0.5 m payload offset and 15 deg per cable;
4. a steady 3 N wind plus a 2 N gust on the same reference;
5. gain margins: controller and autopilot gain variants, nominal and from the initial error.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from rich.console import Console
from rich.table import Table
from scipy.integrate import solve_ivp

from cable_lift_common.flight.metrics import (
    cable_config_errors,
    fidelity_violations,
    tracking_metrics,
    uav_config_errors,
)
from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.system_model import hover_equilibrium
from sim_bridge.dynamics import CascadedDynamics, SystemState
from sim_bridge.dynamics.model import derivative

from .reference import default_reference, load_reference
from .runner import run_closed_loop

HOLD = 0.002


def _manoeuvre_start(n: int) -> SystemState:
    rng = np.random.default_rng(1)
    s = SystemState.zeros(n)
    s.payload_velocity[:] = 0.5 * rng.normal(size=3)
    s.payload_omega[:] = 0.3 * rng.normal(size=3)
    for i in range(n):
        w = 0.5 * rng.normal(size=3)
        s.cable_omegas[i] = w - w[2] * s.cable_directions[i]
        s.uav_omegas[i] = 0.5 * rng.normal(size=3)
    return s


def _inputs(k: int, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = k * HOLD
    return (base + 3.0 * np.sin(2 * np.pi * t * np.array([0.7, 1.1, 1.3])),
            0.05 * np.array([np.sin(t * np.array([1.0, 2.0, 3.0]) + i) for i in range(3)]))


def integrator_table(mission: Mission, seconds: float = 2.0) -> list[tuple[float, float, float]]:
    """(dt, max state error vs DOP853, wall microseconds per 2 ms input tick) for several physics steps."""
    system, base = mission.system, hover_equilibrium(mission.system).thrusts
    ticks = int(round(seconds / HOLD))
    s = _manoeuvre_start(system.n)
    dyn = CascadedDynamics(system, s, 0.001)
    y = s.y.copy()
    ten, z3, zn = np.empty(system.n), np.zeros(3), np.zeros((system.n, 3))
    for k in range(ticks):
        f, m = _inputs(k, base)

        def fun(_t, yy, f=f, m=m):
            out = np.empty_like(yy)
            derivative(yy, out, ten, dyn._m0, dyn._j0, dyn._rho, dyn._m, dyn._l, dyn._j, dyn._jinv, dyn.gravity,
                       f, m, z3, z3, zn, zn)
            return out
        y = solve_ivp(fun, (0.0, HOLD), y, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    rows = []
    for dt in (0.002, 0.001, 0.0005, 0.00025):
        s = _manoeuvre_start(system.n)
        dyn = CascadedDynamics(system, s, dt)
        sub = int(round(HOLD / dt))
        t0 = time.perf_counter()
        for k in range(ticks):
            dyn.step(*_inputs(k, base), steps=sub)
        wall = time.perf_counter() - t0
        rows.append((dt, float(np.max(np.abs(s.y - y))), 1e6 * wall / ticks))
    return rows


def closed_loop_step_table(mission: Mission, ref) -> Table:
    """Closed-loop payload position and cable-direction difference from a 0.5 ms run, 10 s from the initial error."""
    logs = {}
    for dt in (0.0005, 0.001, 0.002):
        m = _variant(mission, physics_dt=dt, initial_position_error=(0.5, 0.0, 0.0), initial_cable_error_deg=15.0)
        logs[dt] = run_closed_loop(m, ref, duration=10.0)
    t = Table(title="closed loop vs a 0.5 ms physics step (10 s from 0.5 m / 15 deg)")
    for c in ("physics dt (s)", "max payload position difference (m)", "max cable direction difference"):
        t.add_column(c)
    for dt in (0.001, 0.002):
        t.add_row(f"{dt:g}", f"{np.abs(logs[dt].position - logs[0.0005].position).max():.2e}",
                  f"{np.abs(logs[dt].cable_directions - logs[0.0005].cable_directions).max():.2e}")
    return t


def _variant(mission: Mission, **sim_changes) -> Mission:
    sim = dataclasses.replace(mission.spec.simulation, **sim_changes)
    return dataclasses.replace(mission, spec=dataclasses.replace(mission.spec, simulation=sim))


def _gains(mission: Mission, controller: dict, simulation: dict) -> Mission:
    ctl = dataclasses.replace(mission.spec.controller, **controller)
    sim = dataclasses.replace(mission.spec.simulation, **simulation)
    return dataclasses.replace(mission, spec=dataclasses.replace(mission.spec, controller=ctl, simulation=sim))


GAIN_VARIANTS: list[tuple[str, dict, dict]] = [
    ("default", {}, {}),
    ("k_q 50, k_w 12", {"k_q": 50.0, "k_w": 12.0}, {}),
    ("k_q 150, k_w 20", {"k_q": 150.0, "k_w": 20.0}, {}),
    ("k_q 200, k_w 24", {"k_q": 200.0, "k_w": 24.0}, {}),
    ("k_x 8, k_v 5.6", {"k_x": 8.0, "k_v": 5.6}, {}),
    ("no saturations, k_q 150", {"k_q": 150.0, "k_w": 20.0, "feedback_accel_max": 1e9, "cable_accel_max": 1e9}, {}),
    ("no saturations, k_x 8", {"k_x": 8.0, "k_v": 5.6, "feedback_accel_max": 1e9, "cable_accel_max": 1e9}, {}),
    ("no cable feed-forward", {"cable_feedforward": False}, {}),
    ("autopilot 400 / 36", {}, {"attitude_k_r": 400.0, "attitude_k_omega": 36.0}),
    ("autopilot 600 / 44", {}, {"attitude_k_r": 600.0, "attitude_k_omega": 44.0}),
]


def gain_table(mission: Mission, ref) -> Table:
    """Nominal tracking and convergence from 0.5 m / 15 deg for each gain variant."""
    t = Table(title="gain margins (nominal run; and from 0.5 m / 15 deg: last time an error >= 1e-3)")
    for c in ("variant", "pos RMS (cm)", "att RMS (deg)", "nominal bounds", "cable conv. (s)", "UAV conv. (s)",
              "max tension from error (N)"):
        t.add_column(c)
    for name, ctl, sim in GAIN_VARIANTS:
        m = _gains(mission, ctl, sim)
        r = tracking_metrics(m, run_closed_loop(m, ref))
        bad = fidelity_violations(m, r)
        mi = _variant(m, initial_position_error=(0.5, 0.0, 0.0), initial_cable_error_deg=15.0)
        log = run_closed_loop(mi, ref, duration=6.0)
        conv = []
        for e in (cable_config_errors(log).max(axis=1), uav_config_errors(log).max(axis=1)):
            late = np.nonzero(e >= 1e-3)[0]
            conv.append("0" if len(late) == 0 else "not in 6 s" if late[-1] == len(e) - 1 else f"{log.t[late[-1]]:.2f}")
        t.add_row(name, f"{100 * r['tracking']['pos_rms_m']:.2f}", f"{r['tracking']['att_rms_deg']:.2f}",
                  "met" if not bad else f"{len(bad)} broken", *conv, f"{log.max_tensions.max():.1f}")
    return t


def main(argv: list[str] | None = None) -> int:
    """Print every table."""
    parser = argparse.ArgumentParser(prog="python -m closed_loop.bench", description=__doc__.splitlines()[0])
    parser.add_argument("mission", nargs="?", default="missions/paper_dense_cubes.toml")
    parser.add_argument("--reference", metavar="FILE", help="also fly this Stage II trajectory.npz (e.g. from "
                                                             "`ground-station plan MISSION`)")
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    planned = load_reference(args.reference, mission) if args.reference else None
    console = Console(width=170)
    t = Table(title="integrator vs DOP853 (forced 2 s manoeuvre)")
    for c in ("physics dt (s)", "max state error", "wall us per 2 ms tick"):
        t.add_column(c)
    for dt, err, us in integrator_table(mission):
        t.add_row(f"{dt:g}", f"{err:.2e}", f"{us:.1f}")
    console.print(t)
    ref = default_reference(mission)
    console.print(closed_loop_step_table(mission, ref))
    console.print(f"default reference: {len(ref.legs)} legs, {sum(leg.length for leg in ref.legs):.1f} m, "
                  f"{ref.duration:.1f} s")
    t = Table(title=f"closed loop on {mission.name}")
    t.add_column("case")
    for c in ("pos RMS / max (cm)", "att RMS / max (deg)", "T min..max (N)", "swing (deg)", "slack", "collision free",
              "final (cm)", "x real time", "bounds"):
        t.add_column(c)
    cases = [("default", mission, ref), ("wind 3 N + 2 N gust", _variant(mission, wind_force=(3.0, 0.0, 0.0),
                                                                         wind_gust=(0.0, 2.0, 0.0)), ref)]
    if planned is not None:
        cases.append((f"Stage II trajectory ({planned.duration:.0f} s)", mission, planned))
    for name, m, reference in cases:
        log = run_closed_loop(m, reference)
        r = tracking_metrics(m, log)
        tr = r["tracking"]
        bad = fidelity_violations(m, r)
        t.add_row(name, f"{100 * tr['pos_rms_m']:.2f} / {100 * tr['pos_max_m']:.2f}",
                  f"{tr['att_rms_deg']:.2f} / {tr['att_max_deg']:.2f}",
                  f"{tr['min_tension_n']:.2f}..{tr['max_tension_n']:.2f}", f"{tr['max_swing_deg']:.2f}",
                  str(tr["slack_events"]), str(tr["collision_free"]), f"{100 * tr['final_pos_err_m']:.3f}",
                  f"{r['real_time_factor']:.1f} ({r['sim_time_s']:.1f} s in {r['wall_time_s']:.2f} s)",
                  "all met" if not bad else "; ".join(bad))
    console.print(t)
    m = _variant(mission, initial_position_error=(0.5, 0.0, 0.0), initial_cable_error_deg=15.0)
    log = run_closed_loop(m, ref, duration=6.0)
    cable, uav = cable_config_errors(log).max(axis=1), uav_config_errors(log).max(axis=1)
    t = Table(title="convergence from 0.5 m and 15 deg per cable (worst cable / UAV)")
    for c in ("error", "at t=0", "at 1 s", "at 2 s", "at 3 s", "last time >= 1e-3 (s)", "last time >= 1e-4 (s)"):
        t.add_column(c)
    for name, e in (("cable 1 - q_d.q", cable), ("UAV tr(I - R_d^T R)/2", uav)):
        at = [e[np.searchsorted(log.t, x)] for x in (0.0, 1.0, 2.0, 3.0)]
        last = [float(log.t[np.nonzero(e >= th)[0][-1]]) if np.any(e >= th) else 0.0 for th in (1e-3, 1e-4)]
        t.add_row(name, *[f"{v:.1e}" for v in at], f"{last[0]:.2f}", f"{last[1]:.2f}")
    console.print(t)
    console.print(f"slack events {log.slack_events}, tensions {log.min_tensions.min():.2f}.."
                  f"{log.max_tensions.max():.2f} N, saturated autopilot ticks {log.saturated_ticks}")
    console.print(gain_table(mission, ref))
    return 0


if __name__ == "__main__":
    sys.exit(main())
