"""Helpers of the SITL tests: private port bases, a planned trajectory, process checks, a pymavlink GCS."""

from __future__ import annotations

import contextlib
import os
import random
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

from cable_lift_common.wire import mavlink as mav  # noqa: E402
from cable_lift_common.wire.ports import HIGHEST_OFFSET, PortMap  # noqa: E402

LOWEST_BASE = 10000  # above the well-known and most registered services' ports
BASE_STEP = 50  # the PortMap offsets never overlap between two bases this far apart
WORKER_LANES = 8  # pytest-xdist workers gw0..gw7 draw from disjoint bases


def free_port_base(vehicles: int = 3) -> int:
    """A port base whose every UDP and TCP port is free now: random (parallel suites rarely meet), in this xdist
    worker's own lane (its parallel tests never meet) and below the kernel's ephemeral range, where a socket
    bound to port 0 anywhere on the host may take a port between this check and the run's own bind."""
    top = _ephemeral_low() - HIGHEST_OFFSET - 1
    lane = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0) % WORKER_LANES
    bases = range(LOWEST_BASE + lane * BASE_STEP, top, WORKER_LANES * BASE_STEP)
    rng = random.Random()
    for _ in range(200):
        base = rng.choice(bases)
        if all(_free(p) for p in PortMap(base).all_ports(vehicles)):
            return base
    raise RuntimeError(f"no free port base in {bases}")


def _ephemeral_low(path: Path = Path("/proc/sys/net/ipv4/ip_local_port_range")) -> int:
    """The lowest port the kernel hands to sockets bound to port 0 (Linux's default 32768 where unreadable)."""
    try:
        return int(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _free(port: int) -> bool:
    for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
        s = socket.socket(socket.AF_INET, kind)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        finally:
            s.close()
    return True


def processes_with(text: str) -> list[str]:
    """Command lines of running processes that contain `text` (for the no-orphan checks)."""
    out = subprocess.run(["pgrep", "-af", "--", text], capture_output=True, text=True).stdout  # text may start with -
    return [line for line in out.splitlines() if "pgrep" not in line]


def kill_processes_with(text: str) -> None:
    """SIGKILL every process whose command line contains `text` (a failed test's children: their ground station,
    killed, could not stop them; each runs in its own process group)."""
    for line in processes_with(text):
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(line.split()[0]), signal.SIGKILL)


def wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll until condition() or fail the test after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


@dataclass
class Gcs:
    """A stock pymavlink GCS on the run's GCS port, collecting what the vehicles send, in a thread."""

    port: int
    heartbeats: dict[int, list[tuple[int, int]]] = field(default_factory=dict)  # sysid -> (base_mode, custom_mode)
    messages: list = field(default_factory=list)
    _stop: threading.Event = field(default_factory=threading.Event)

    def __post_init__(self) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=255,
                                               source_component=190)
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.messages.append(msg)
            if msg.get_type() == "HEARTBEAT":
                self.heartbeats.setdefault(msg.get_srcSystem(), []).append((msg.base_mode, msg.custom_mode))

    def flying(self, sysids: tuple[int, ...] = (1, 2, 3)) -> bool:
        """Every vehicle's newest HEARTBEAT says armed in OFFBOARD."""
        offboard = mav.px4_custom_mode(mav.MODE_OFFBOARD)
        newest = [self.heartbeats[s][-1] for s in sysids if self.heartbeats.get(s)]
        return len(newest) == len(sysids) and all(custom == offboard and base & 128 for base, custom in newest)

    def send(self, msg) -> None:
        """Send one pymavlink message to every vehicle the GCS has heard (pymavlink's udpin behaviour)."""
        self.conn.mav.send(msg)

    def close(self) -> None:
        """Stop listening and release the port."""
        self._stop.set()
        self.thread.join(2.0)
        self.conn.close()


def plan_trajectory(repo: Path, mission: Path, out: Path) -> Path:
    """Plan and smooth a mission once (ground-station plan) and return its trajectory.npz."""
    proc = subprocess.run([os.sys.executable, "-m", "ground_station.cli", "plan", str(mission), "--out", str(out)],
                          cwd=repo, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out / "trajectory.npz"
