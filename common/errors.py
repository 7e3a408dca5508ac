"""The two error types every command turns into a one-line message (exit code 2)."""

from __future__ import annotations


class ConfigError(ValueError):
    """A bad setting; the message is one line that says what to change."""


class DataError(ValueError):
    """A missing, unreadable or corrupt input; the message names the file (and line)."""
