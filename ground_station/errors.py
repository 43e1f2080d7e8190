"""Re-export of the shared user-facing errors (cable_lift_common.errors) for ground-station modules."""

from cable_lift_common.errors import EXIT_BAD_INPUT, EXIT_NO_SOLUTION, NoSolutionError, UserError

__all__ = ["EXIT_BAD_INPUT", "EXIT_NO_SOLUTION", "NoSolutionError", "UserError"]
