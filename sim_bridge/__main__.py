"""`python -m sim_bridge` is `sim-bridge`."""

from cable_lift_common.process_signals import exit_without_teardown

from .cli import main

exit_without_teardown(main())
