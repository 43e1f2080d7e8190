"""Errors every process turns into one-paragraph messages and exit codes (never tracebacks)."""

from __future__ import annotations

import sys
from collections.abc import Callable

EXIT_BAD_INPUT = 2
EXIT_NO_SOLUTION = 3
#: the flight was flown but failed: it left the workspace, diverged (non-finite state), a cable went slack or the
#: system collided; the report (JSON, plots, flight.mcap) is written first and names why (tracking.failed)
EXIT_FLIGHT_FAILED = 4
EXIT_RUNTIME = 5  # a SITL process, link or lockstep failed (a child died, a link was lost, a tick stalled)
EXIT_FAILSAFE = 6  # the flight was ended by the onboard's failsafe (hold, then descent): log and report written


class UserError(Exception):
    """A failure the user can act on: message plus the exit code to leave with."""

    def __init__(self, message: str, exit_code: int = EXIT_BAD_INPUT) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class NoSolutionError(UserError):
    """No path or trajectory exists within the budget or bounds (exit code 3)."""

    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_NO_SOLUTION)


class RuntimeFailure(UserError):
    """A SITL process, link or lockstep failure (exit code 5)."""

    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_RUNTIME)


def exit_code_of(action: Callable[[], int | None]) -> int:
    """Run a process's main action; print user-facing errors as one paragraph and return the exit code.

    Mission-file errors and `UserError`s become their message on stderr (no traceback) and
    their exit code; Ctrl-C exits 130. Anything else is a bug and keeps its traceback.
    """
    from .schema import MissionError  # schema imports nothing from here; kept local to stay one-way

    try:
        return int(action() or 0)
    except MissionError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
