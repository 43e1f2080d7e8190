"""User text (a mission name, a path) in a matplotlib label, shown as typed.

matplotlib reads `$...$` as mathtext, and an unbalanced or malformed one (a mission named
`a$\\frac{$b`) raises inside savefig, after the planning work is done: escape every dollar sign.
"""

from __future__ import annotations


def literal(text: str) -> str:
    """The text with each `$` escaped, so matplotlib draws it verbatim."""
    return text.replace("$", r"\$")
