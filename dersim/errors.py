"""The errors a user's input causes, which the command line prints as one line with exit status 2 and no
traceback. They live in a module of their own, below everything that raises them, so that the engine's
modules and the subcommands of ``studies`` can raise them without importing the command line or each other.
"""

from __future__ import annotations


class UserError(Exception):
    """An error caused by a command's arguments (names the flag, the value and what is allowed)."""


class InitialStateError(ValueError):
    """An initial state that cannot be built (names the scene key at fault)."""


__all__ = ["InitialStateError", "UserError"]
