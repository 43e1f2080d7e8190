"""`python -m onboard` is `onboard`."""

from .cli import entry_point

entry_point()
