"""The ground station's zenoh link session: setpoint uploads, commands and its liveliness token.

It is the session a lost radio link takes away: a [[faults.ground_link]] window closes it (the
onboard sees the token go) and opens it again on the same endpoint (the children reconnect within
their retry period), while the log session records on. The cuts are logged as ground-station events.
"""

from __future__ import annotations

import time
from typing import Any

import zenoh

from cable_lift_common.params.faults import GroundLinkFault
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import encode
from cable_lift_common.wire.zenoh_session import ZenohAccess, open_session, reliable_publisher

PROCESS = "ground_station"
READY_QUERY_S = 0.2  # wall: how long one look for the children's tokens on the link may take


class GroundLink:
    """The link session, closed and opened again as the [[faults.ground_link]] windows say."""

    def __init__(self, endpoint: str, log_session: zenoh.Session, children: tuple[str, ...],
                 access: ZenohAccess) -> None:
        self.endpoint, self.children, self.access = endpoint, children, access
        self.events = reliable_publisher(log_session, topics.GROUND_EVENTS)
        self.session: zenoh.Session | None = None
        self.cuts: list[tuple[float, float | None]] = []  # (closed, opened again: None when never) in simulated time
        self._cut: tuple[int, float] | None = None  # the window being played and when it began
        self._played: set[int] = set()
        self._ready = False
        self._open()

    def _open(self) -> None:
        self.session = open_session(listen=[self.endpoint], access=self.access)
        self.token = self.session.liveliness().declare_token(topics.alive_key(PROCESS))
        self._ready = False

    def _close(self) -> None:
        if self.session is not None:
            self.token.undeclare()
            self.session.close()
            self.session = None

    def ready(self) -> bool:
        """Open, and every child is connected to it (their tokens are seen through this session)."""
        if self.session is not None and not self._ready:
            replies = self.session.liveliness().get(f"{topics.ALIVE}/*", timeout=READY_QUERY_S)
            seen = {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None}
            self._ready = seen >= set(self.children)
        return self.session is not None and self._ready

    def wait_ready(self, timeout_s: float) -> bool:
        """Until every child is connected again (after a reopening), at most timeout_s of wall time."""
        deadline = time.monotonic() + timeout_s
        while not self.ready():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)
        return True

    def follow_faults(self, faults: tuple[GroundLinkFault, ...], t: float, uploader: Any) -> None:
        """At simulated time t (the onboard's status): close the session when a window begins, open it again (and
        hand it to the uploader) when it ends."""
        if self._cut is not None:
            index, since = self._cut
            if t >= faults[index].end_s:
                self._open()
                uploader.session = self.session
                self._cut = None
                self.cuts.append((since, t))
                self._event(t, "info", f"fault: the ground station's zenoh link session is open again (closed "
                            f"{t - since:.2f} s)")
            return
        for i, fault in enumerate(faults):
            if i not in self._played and t >= fault.start_s:
                self._played.add(i)
                self._close()
                self._cut = (i, t)
                self._event(t, "warning", f"fault: the ground station closed its zenoh link session (setpoints, "
                            f"commands) until t = {fault.end_s:g} s ([[faults.ground_link]] {i})")
                return

    def cut_open(self) -> bool:
        """A window is being played: the session is closed."""
        return self._cut is not None

    def restore(self) -> bool:
        """Open again if a window is still being played (for the commands that end the run): whether it was."""
        if not self.cut_open():
            return False
        self.cuts.append((self._cut[1], None))
        self._cut = None
        self._open()
        return True

    def _event(self, t: float, level: str, text: str) -> None:
        self.events.put(encode("Event", t=t, source=PROCESS, level=level, kind="fault", text=text))

    def close(self) -> None:
        """Release the session."""
        self._close()
