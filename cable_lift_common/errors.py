"""Errors every process turns into one-paragraph messages and exit codes (never tracebacks)."""

from __future__ import annotations

EXIT_BAD_INPUT = 2
EXIT_NO_SOLUTION = 3


class UserError(Exception):
    """A failure the user can act on: message plus the exit code to leave with."""

    def __init__(self, message: str, exit_code: int = EXIT_BAD_INPUT) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class NoSolutionError(UserError):
    """No path or trajectory exists within the budget or bounds (exit code 3)."""

    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_NO_SOLUTION)
