"""The lockstep tick benchmark runs the runtime's own objects and reports a tick's CPU per side."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO
from sitl_helpers import free_port_base


def test_bench_tick_flies_the_runtime_objects_and_reports_each_side():
    out = subprocess.run([sys.executable, "-m", "closed_loop.bench_tick", "missions/quick_small.toml", "--ticks",
                          "200", "--port-base", str(free_port_base())], cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "200 ticks, state track" in out.stdout  # timed while tracking, past the pre-flight sequence
    figures = {side: int(re.search(rf"{side}[^│]*│\s+(\d+)", out.stdout).group(1))
               for side in ("onboard", "sim bridge", "both")}
    assert 0 < figures["onboard"] < figures["both"] and 0 < figures["sim bridge"] < figures["both"]
    too_many = subprocess.run([sys.executable, "-m", "closed_loop.bench_tick", "missions/quick_small.toml",
                               "--ticks", "10000000", "--port-base", str(free_port_base())], cwd=REPO,
                              capture_output=True, text=True, timeout=120)
    assert too_many.returncode == 2 and "ask for fewer" in too_many.stderr and "Traceback" not in too_many.stderr
