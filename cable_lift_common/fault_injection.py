"""A process's own [faults.process] entries: a real SIGKILL or SIGSTOP of itself at a simulated time.

The process checks once a tick; the first tick at or after `at_s` announces the fault (an event,
given a moment to leave) and signals the process. A frozen process is continued (SIGCONT) by the
ground station after `for_s`, or stays frozen until the run ends (docs/design.md, "Faults").
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable

from .params.faults import FaultsParams, ProcessFault

ANNOUNCE_S = 0.05  # wall time the fault's event gets to leave over zenoh before the signal


class SelfFaults:
    """The process faults of one process, in the order they fall due."""

    def __init__(self, faults: FaultsParams, process: str) -> None:
        self.pending: list[ProcessFault] = sorted((f for f in faults.process if f.process == process),
                                                  key=lambda f: f.at_s)

    def check(self, t: float, announce: Callable[[str], None]) -> None:
        """At simulated time t, apply every fault now due (a kill does not return)."""
        while self.pending and t >= self.pending[0].at_s - 1e-9:
            fault = self.pending.pop(0)
            announce(f"[faults.process] {fault.action} of this process at t = {t:.3f} s")
            time.sleep(ANNOUNCE_S)
            os.kill(os.getpid(), signal.SIGKILL if fault.action == "kill" else signal.SIGSTOP)
