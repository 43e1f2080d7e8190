"""Shared fixtures: repository paths and the shipped missions."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from cable_lift_common.mission import Mission, load_mission

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
DATA = REPO / "tests" / "data"
SHORT = DATA / "quick_short.toml"  # quick_small with a nearer goal: the SITL tests' 10.8 s trajectory
SHORT_PATH = DATA / "quick_short_path.json"  # its stored Stage I path: the first 14 waypoints of quick_small's


def pytest_configure(config: pytest.Config) -> None:
    """Undo an inherited SIGINT ignore. A background job of a non-interactive shell (`make test &` in a script)
    starts with SIGINT and SIGQUIT ignored, and so would every process a test starts: Python installs no Ctrl-C
    handler where SIGINT is ignored, so the Ctrl-C tests' ground station and study would carry on (seen: both
    failed in every backgrounded full run, never in a foreground one)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def paper_mission() -> Mission:
    """missions/paper_dense_cubes.toml, loaded once."""
    return load_mission(MISSIONS / "paper_dense_cubes.toml")


@pytest.fixture(scope="session")
def quick_mission() -> Mission:
    """missions/quick_small.toml, loaded once."""
    return load_mission(MISSIONS / "quick_small.toml")


def smoothed(mission: Path, path: Path, out: Path) -> Path:
    """Stage II of a mission on a stored Stage I path (one smooth, about 2 s): the trajectory file."""
    proc = subprocess.run([sys.executable, "-m", "ground_station.cli", "smooth", str(mission), "--path", str(path),
                           "--out", str(out)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out / "trajectory.npz"


@pytest.fixture(scope="session")
def trajectory(tmp_path_factory) -> Path:
    """SHORT's trajectory (10.8 s) on its stored path, the first 14 waypoints of quick_small's; once per worker."""
    return smoothed(SHORT, SHORT_PATH, tmp_path_factory.mktemp("traj"))


@pytest.fixture(scope="session")
def long_trajectory(tmp_path_factory) -> Path:
    """quick_small's trajectory (24 s) on its stored Stage I path, for the tests that need a long flight."""
    return smoothed(MISSIONS / "quick_small.toml", DATA / "quick_small_path.json", tmp_path_factory.mktemp("long"))
