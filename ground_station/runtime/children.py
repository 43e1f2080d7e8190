"""The sim bridge and onboard processes that `fly` starts: each in its own process group, always reaped.

Each child runs `python -m <package> ...` with its output in `<run>/<name>.log`. `stop_all` ends
every group still alive (SIGTERM, then SIGKILL after a grace period) and reaps it, so no exit path
of the ground station (an error, Ctrl-C, a failed child) leaves a process behind; and a child gets
SIGTERM from the kernel if the ground station itself dies (process_signals.stop_with_parent).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from cable_lift_common.process_signals import PARENT_ENV

GRACE_S = 3.0  # SIGTERM -> SIGKILL


@dataclass
class Child:
    """One started process."""

    name: str
    proc: subprocess.Popen
    log_path: Path
    stopped_since: float | None = None  # monotonic time it was first seen stopped (state T), None while it runs

    def exit_code(self) -> int | None:
        """Its exit code once it ended (negative: killed by that signal), else None."""
        return self.proc.poll()

    def stopped_for(self, now: float) -> float | None:
        """Wall seconds it has been seen stopped (SIGSTOP, state T) up to `now`; None while it runs or once ended."""
        if self.exit_code() is None and process_state(self.proc.pid) == "T":
            self.stopped_since = self.stopped_since or now
            return now - self.stopped_since
        self.stopped_since = None
        return None

    def last_words(self, lines: int = 3) -> str:
        """The last non-empty lines of its log, for an error message."""
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(line.strip() for line in text[-lines:] if line.strip())


class Children:
    """The children of one run."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.children: list[Child] = []

    def start(self, name: str, module: str, args: list[str]) -> Child:
        """Start `python -m module args...` in its own process group, output to <name>.log.

        Its own group: a terminal's Ctrl-C reaches only the ground station, which then stops the children in
        order. The same session: the scheduler weighs them with the ground station (see recorder.py).
        """
        log_path = self.run_dir / f"{name}.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen([sys.executable, "-m", module, *args], stdin=subprocess.DEVNULL, stdout=log,
                                    stderr=subprocess.STDOUT, process_group=0,
                                    env={**os.environ, PARENT_ENV: str(os.getpid())})
        child = Child(name, proc, log_path)
        self.children.append(child)
        return child

    def named(self, name: str) -> Child | None:
        """The child called `name`, if started."""
        return next((c for c in self.children if c.name == name), None)

    @staticmethod
    def resume(child: Child) -> None:
        """Continue a stopped (frozen) child."""
        _signal_group(child.proc, signal.SIGCONT)

    def first_dead(self) -> Child | None:
        """A child that has ended, if any."""
        return next((c for c in self.children if c.exit_code() is not None), None)

    def wait_all(self, timeout_s: float) -> bool:
        """Wait up to timeout_s for every child to end by itself; True when all did."""
        deadline = time.monotonic() + timeout_s
        for c in self.children:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return False
        return True

    def stop_all(self) -> None:
        """SIGTERM every live group, SIGKILL what is left after GRACE_S, reap everything."""
        live = [c for c in self.children if c.proc.poll() is None]
        for c in live:
            _signal_group(c.proc, signal.SIGTERM)
            _signal_group(c.proc, signal.SIGCONT)  # a frozen child handles its SIGTERM once continued
        deadline = time.monotonic() + GRACE_S
        for c in live:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(c.proc, signal.SIGKILL)
                c.proc.wait()
        for c in self.children:
            _signal_group(c.proc, signal.SIGKILL)  # anything the child itself left in its group


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    """Signal a child's whole process group (it leads one: process_group=0)."""
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def process_state(pid: int) -> str:
    """The kernel's one-letter state of a process (R, S, T for stopped, Z ...), or '' when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[-1].split()[0]
