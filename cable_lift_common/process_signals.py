"""Running a process loop until a stop command or SIGTERM/SIGINT, and waking its select(), the same way in every
process."""

from __future__ import annotations

import signal
import socket
from collections.abc import Callable


def run_until_stopped(run: Callable[[], None], stop: Callable[[], None], close: Callable[[], None]) -> None:
    """run(); SIGTERM and SIGINT call stop() (the loop ends cleanly); close() always runs after."""
    previous = {sig: signal.signal(sig, lambda *_: stop()) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        run()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        close()


class Waker:
    """A socket pair that wakes a select() loop from another thread or a signal handler (select it, then drain)."""

    def __init__(self) -> None:
        self._r, self._w = socket.socketpair()
        self._r.setblocking(False)

    def fileno(self) -> int:
        """The end select() watches."""
        return self._r.fileno()

    def wake(self) -> None:
        """Make the next (or current) select() return."""
        try:
            self._w.send(b"x")
        except OSError:
            pass

    def drain(self) -> None:
        """Consume the wake-ups, so the next select() waits again."""
        try:
            while self._r.recv(64):
                pass
        except BlockingIOError:
            pass

    def close(self) -> None:
        """Release both ends."""
        self._r.close()
        self._w.close()
