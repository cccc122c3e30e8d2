"""Errors the CLI reports as bad input (exit code 2) rather than as crashes, and how the
evaluations record a bug in one episode."""

import sys
import traceback

INTERNAL_ERROR = "internal error"


class UsageError(ValueError):
    """The user asked for something invalid; the message says what and what is accepted."""


def internal_error(err: BaseException) -> str:
    """The reason an evaluation records for an episode that raised ``err`` (a bug, not a reported
    skill failure), with its traceback on stderr: ``internal error: <type>: <message>``. The
    evaluation goes on, so one episode cannot discard hours of others."""
    traceback.print_exception(err, file=sys.stderr)
    return f"{INTERNAL_ERROR}: {type(err).__name__}: {err}"
