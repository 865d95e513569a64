"""Error types shared by every hydrogrip layer.

The CLI turns any :class:`HydrogripError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = ["HydrogripError", "InputError", "SolverError", "EXTRAS", "optional_import"]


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


#: optional dependency (top-level import name) → the extra of pyproject.toml that installs it
EXTRAS = {"dask": "dask", "distributed": "dask", "libcosimpy": "cosim", "tqdm": "progress"}


def optional_import(module: str, feature: str):
    """Import an optional dependency, or raise a one-line :class:`InputError` naming the extra to install
    (``pip install "hydrogrip[dask]"``)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        top = module.split(".")[0]
        extra = EXTRAS.get(top, top)
        raise InputError(f"{feature} needs the optional package '{top}': pip install \"hydrogrip[{extra}]\" "
                         f"(from a checkout: pip install -e \".[{extra}]\")") from None
