"""A flown flight's record, tracking metrics and plots, shared by the in-process loop and the SITL."""

from .log import FlightLog

__all__ = ["FlightLog"]
