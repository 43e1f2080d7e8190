"""Every shipped mission validates and `check` summarizes it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import MISSIONS, REPO

SHIPPED = sorted(MISSIONS.glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_mission_passes_check(path, tmp_path):
    out = tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "check", str(path), "--json", str(out)],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(out.read_text())
    assert summary["start"]["clearance_m"] >= summary["r_min_m"]
    assert summary["goal"]["clearance_m"] >= summary["r_min_m"]
    assert summary["tension_margin_n"] > 0


def test_paper_mission_blocks_the_straight_line(paper_mission):
    assert paper_mission.world.segment_clearance(paper_mission.start, paper_mission.goal) < paper_mission.r_min
