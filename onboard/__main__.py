"""`python -m onboard` is `onboard`."""

import sys

from .cli import main

sys.exit(main())
