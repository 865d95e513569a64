"""Error types shared by every hydrogrip layer.

The CLI turns any :class:`HydrogripError` into one line on stderr and exit code 2.
"""

from __future__ import annotations


class HydrogripError(Exception):
    """Base of all errors hydrogrip reports to a user (bad input, solver failure)."""


class InputError(HydrogripError, ValueError):
    """Invalid user input: the message names the quantity, its unit and its valid range."""


class SolverError(HydrogripError, RuntimeError):
    """A simulation failed: the message gives the time reached and the solver's reason."""

    def __init__(self, message: str, t: float | None = None, reason: str | None = None):
        super().__init__(message)
        self.t = t
        self.reason = reason
