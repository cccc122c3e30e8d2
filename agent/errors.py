"""Errors the CLI reports as bad input (exit code 2) rather than as crashes."""


class UsageError(ValueError):
    """The user asked for something invalid; the message says what and what is accepted."""
