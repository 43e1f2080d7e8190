"""Write tests/data/<mission>_path.json: a collision-free tube path for a mission, made without Stage I.

OMPL RRTConnect (seeded) with validity clearance >= r_min + 0.4 m and path shortcutting (--raw: + 0.1 m,
no shortcutting, states about 1 m apart: a tight zigzag like a Stage I tube), then every
edge is split until consecutive tube spheres satisfy the Stage I overlap rule
d_k <= r_k + r_{k+1} - 2 r_min; radii are the exact world clearances. Run from the repository root:
    PYTHONPATH=$PWD .venv/bin/python tests/data/make_tube_path.py paper_dense_cubes   (then quick_small,
    and paper_dense_cubes --raw for the tight zigzag variant)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from cable_lift_common.mission import load_mission

REPO = Path(__file__).resolve().parents[2]
BUFFER = 0.4  # extra clearance for OMPL's validity, so edges can be split into overlapping spheres
RAW_BUFFER = 0.1  # the raw variant: a tight, zigzag tube


def plan_polyline(mission, seed: int = 1, raw: bool = False) -> np.ndarray:
    """Seeded RRTConnect in the free space clearance >= r_min + buffer, simplified unless raw.

    raw: the unsimplified zigzag with only RAW_BUFFER of room, like a tight Stage I tube.
    """
    ou.RNG.setSeed(seed)
    ou.setLogLevel(ou.LOG_ERROR)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(mission.world.lower[i]))
        bounds.setHigh(i, float(mission.world.upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    need = mission.r_min + (RAW_BUFFER if raw else BUFFER)
    ss.setStateValidityChecker(lambda s: mission.world.clearance_at([s[0], s[1], s[2]]) >= need)
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.002)
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i], goal[i] = float(mission.start[i]), float(mission.goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    if not ss.solve(10.0):
        raise SystemExit("no path")
    if not raw:
        ss.simplifySolution(2.0)
    path = ss.getSolutionPath()
    if raw:
        path.interpolate(int(np.ceil(path.length() / 1.0)) + 1)  # states about 1 m apart
    return np.array([[path.getState(k)[i] for i in range(3)] for k in range(path.getStateCount())])


def split_edges(mission, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert points on every edge until consecutive spheres overlap by the Stage I rule."""
    world, r_min = mission.world, mission.r_min
    pts = [poly[0]]
    for a, b in zip(poly[:-1], poly[1:]):
        if world.segment_clearance(a, b) < r_min:
            raise SystemExit("edge below r_min")
        pieces = 1
        while True:
            cand = a + np.linspace(0.0, 1.0, pieces + 1)[:, None] * (b - a)
            r = world.clearance(cand)
            d = np.linalg.norm(np.diff(cand, axis=0), axis=1)
            if np.all(d <= r[:-1] + r[1:] - 2.0 * r_min - 2e-6):
                break
            pieces += 1
        pts.extend(cand[1:])
    w = np.array(pts)
    return w, world.clearance(w)


def write_fixture(name: str, raw: bool) -> None:
    """Plan, split, write the fixture for missions/<name>.toml (<name>_raw_path.json when raw)."""
    mission = load_mission(REPO / "missions" / f"{name}.toml")
    w, r = split_edges(mission, plan_polyline(mission, raw=raw))
    out = {"waypoints": w.round(6).tolist(), "radii": (np.floor(r * 1e6) / 1e6).tolist(), "mission": mission.name,
           "planner": "ompl-rrtconnect-raw-fixture" if raw else "ompl-rrtconnect-fixture", "seed": 1}
    path = REPO / "tests" / "data" / f"{name}{'_raw' if raw else ''}_path.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{path}: {len(w)} waypoints, min radius {r.min():.3f} m (r_min {mission.r_min:.3f} m)")


if __name__ == "__main__":
    write_fixture(sys.argv[1], "--raw" in sys.argv[2:])  # one per process: OMPL's seed takes effect once
