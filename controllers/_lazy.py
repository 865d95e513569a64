"""Deferred import of heavy optional-at-start-up modules (python-control pulls in scipy.signal and
matplotlib: ~2.7 s, most of a CLI call that only simulates)."""

from __future__ import annotations

import importlib.util
import sys

__all__ = ["lazy_module"]


def lazy_module(name: str):
    """``name`` as a module object that is imported on first attribute access (the standard library's
    :class:`importlib.util.LazyLoader` recipe); the real module if it is imported already."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ModuleNotFoundError(f"No module named '{name}'", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
