"""The one exception type for user mistakes.

Library code raises :class:`UavswarmError` (or a subclass) for anything a user can fix: a bad
map, an impossible option. Entry points turn it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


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


def one_line_parser_errors(parser: argparse.ArgumentParser) -> None:
    """Make ``parser``'s own errors (a missing or unknown argument) one line and exit status 2."""
    parser.error = lambda message: exit_on_user_error(UavswarmError(message))  # type: ignore[method-assign]


def run_or_exit(action: Callable[[], T], writes: str) -> T:
    """``action()``'s result; a :class:`UavswarmError`, or an ``OSError`` while it writes ``writes``
    (say a sweep directory the user may read but not write), is one line and exit status 2."""
    try:
        try:
            return action()
        except OSError as error:
            raise UavswarmError(f"cannot write {writes}: {error}") from None
    except UavswarmError as error:
        exit_on_user_error(error)
        raise  # unreachable: exit_on_user_error always raises SystemExit
