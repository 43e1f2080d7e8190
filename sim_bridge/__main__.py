"""`python -m sim_bridge` is `sim-bridge`."""

import sys

from .cli import main

sys.exit(main())
