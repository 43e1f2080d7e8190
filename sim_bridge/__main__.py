"""`python -m sim_bridge` is `sim-bridge`."""

from .cli import entry_point

entry_point()
