"""Fill numba's on-disk cache once before a parallel test session starts its workers.

On a cold cache (a fresh clone, or any change to compiled code: cable_lift_common/compiled.py) every
process compiles the kernels it calls, 15 to 20 s for the onboard's or the sim bridge's tick. Without
this, the two workers' first flights and planning tests compile the same kernels side by side. Here three
processes compile the three sides' kernels once, in parallel, by the functions those processes call at
their own start; everything after loads them. A failure is left to the tests that use the kernel.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from cable_lift_common.compiled import numba_cache_dir

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "missions" / "quick_small.toml"
PAPER = REPO / "missions" / "paper_dense_cubes.toml"  # more boxes than the candidate grid's threshold
TIMEOUT_S = 600.0
MARKER = "warmed-by-tests"

#: what each process compiles at its start, run without its sockets (`quick`, `paper`: the missions, loaded)
SIDES = {
    "onboard": "from onboard.runtime import load_tick_kernels; load_tick_kernels(quick)",
    "sim bridge": "from sim_bridge.runtime import load_tick_kernels; load_tick_kernels(quick)",
    "ground station": "from ground_station.planning import warm_up; warm_up(); "
                      "from cable_lift_common.wire.mavlink_schema import load_kernels; load_kernels(); "
                      "import numpy as np; paper.world.prepare_queries(); "
                      "paper.world.clearance(np.zeros((2, 3))); paper.world.clearance_at(np.zeros(3))",
}


def warm_up_numba_cache() -> str | None:
    """Compile every side's kernels into the cache unless this cache was warmed before; a line saying what it
    did (for the session header), None when there was nothing to do."""
    cache = numba_cache_dir()
    if cache is None or (cache / MARKER).exists():
        return None
    start = time.perf_counter()
    load = f"from cable_lift_common.mission import load_mission; quick, paper = load_mission({str(QUICK)!r}), " \
           f"load_mission({str(PAPER)!r}); "
    procs = {side: subprocess.Popen([sys.executable, "-c", load + code],
                                    cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for side, code in SIDES.items()}
    failed = []
    for side, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=max(1.0, TIMEOUT_S - (time.perf_counter() - start)))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            failed.append(f"{side} (timed out)")
            continue
        if proc.returncode != 0:
            failed.append(f"{side} ({err.strip().splitlines()[-1] if err.strip() else proc.returncode})")
    if failed:
        return f"numba cache: warm-up failed for {', '.join(failed)}; the tests compile what they need"
    (cache / MARKER).touch()
    return f"numba cache: the onboard, sim bridge and ground station kernels compiled or loaded in " \
           f"{time.perf_counter() - start:.0f} s ({cache})"
