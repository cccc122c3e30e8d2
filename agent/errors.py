"""Errors the CLI reports as bad input (exit code 2) rather than as crashes, and how the
evaluations record a bug in one episode."""

import sys
import traceback


class UsageError(ValueError):
    """The user asked for something invalid; the message says what and what is accepted."""


def error_summary(err: BaseException) -> str:
    """``<type>: <message>``, the one line of a bug an episode's reason shows."""
    return f"{type(err).__name__}: {err}"


def traceback_text(err: BaseException) -> str:
    """``err`` with its traceback, as Python prints it."""
    return "".join(traceback.format_exception(err)).rstrip()


def internal_error(err: BaseException) -> str:
    """The traceback of ``err`` (a bug in one episode, not a reported skill failure), printed on
    stderr and returned for the episode's record. The evaluation goes on, so one episode cannot
    discard hours of others; the record's reason is ``internal error: <type>: <message>``."""
    text = traceback_text(err)
    print(text, file=sys.stderr)
    return text
