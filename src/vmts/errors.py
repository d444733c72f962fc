"""The error type of bad input.

``ConfigError`` is raised for what a user can fix: a config value out of range, an unknown name, a
missing or malformed file. The command line prints it as one line naming the value and exits 2;
any other exception is a bug and keeps its traceback. It is a ``ValueError``, so callers that catch
``ValueError`` keep working.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad input, named with the value it got and what was expected."""
