"""Running a process loop until a stop command or SIGTERM/SIGINT, the same way in every process."""

from __future__ import annotations

import signal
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
