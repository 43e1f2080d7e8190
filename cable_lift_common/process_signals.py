"""Running a process loop until a stop command or SIGTERM/SIGINT, waking its select() and ending the process, the
same way in every process."""

from __future__ import annotations

import atexit
import ctypes
import os
import selectors
import signal
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Generic, TypeVar

T = TypeVar("T")
PARENT_ENV = "CABLE_LIFT_PARENT_PID"  # set by the ground station for the children it starts
PR_SET_PDEATHSIG = 1


def stop_with_parent() -> None:
    """A child that `fly` started gets SIGTERM when `fly` dies (Linux), so a crashed or killed ground station leaves
    no process behind; started by hand (no PARENT_ENV), it lives on its own."""
    parent = os.environ.get(PARENT_ENV)
    if parent is None or not sys.platform.startswith("linux"):
        return
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != int(parent):  # it died before the request was made
        os.kill(os.getpid(), signal.SIGTERM)


def exit_without_teardown(code: int) -> None:
    """End the process as Python's own exit does, less its last step: join the non-daemon threads, run the atexit
    handlers (multiprocessing's ends a pool's daemon workers), flush stdout and stderr, then os._exit(code). The
    step skipped, freeing every module and object, takes about half a second once numba's kernels are loaded,
    which every flight waited for three times. An uncaught exception never gets here: it keeps its traceback."""
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()  # CPython's own call at exit; there is no public one
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken pipe: nothing more can be said on it
            pass
    os._exit(code)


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


class ReadyWaiter(Generic[T]):
    """Waits for any of a fixed set of sockets (each with a tag) or a Waker, registered once with the system's
    selector (epoll on Linux) instead of handing select() every socket on every call; the per-tick loops wait a
    few times per tick."""

    def __init__(self, waker: Waker, sockets: Sequence[tuple[socket.socket, T]]) -> None:
        self._waker = waker
        self._selector = selectors.DefaultSelector()
        self._selector.register(waker, selectors.EVENT_READ, None)
        for order, (sock, tag) in enumerate(sockets):
            self._selector.register(sock, selectors.EVENT_READ, (order, tag))

    def wait(self, timeout: float) -> list[T]:
        """The tags of the sockets readable within `timeout` s (none: timed out or woken), in registration order
        (so what is handled first never depends on the kernel's event order)."""
        ready = []
        for key, _ in self._selector.select(max(0.0, timeout)):
            if key.data is None:
                self._waker.drain()
            else:
                ready.append(key.data)
        ready.sort(key=lambda item: item[0])
        return [tag for _, tag in ready]

    def close(self) -> None:
        """Release the selector (the sockets and the waker stay open)."""
        self._selector.close()
