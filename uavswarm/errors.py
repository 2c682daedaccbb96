"""The one exception type for user mistakes.

Library code raises :class:`UavswarmError` (or a subclass) for anything a user can fix: a bad
map, an impossible option. Entry points turn it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import sys


class UavswarmError(Exception):
    """A mistake in user input (configuration, map file, command-line value)."""


class MapError(UavswarmError):
    """A map that cannot be loaded or cannot be covered."""


def exit_on_user_error(error: UavswarmError) -> None:
    """Print ``error`` as one line on stderr and exit with status 2 (or the error's
    ``exit_code``, e.g. 130 for a run stopped by Ctrl-C)."""
    message = " ".join(str(error).split())
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(getattr(error, "exit_code", 2))
