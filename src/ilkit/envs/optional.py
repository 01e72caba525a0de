"""Optional packages behind the real-benchmark adapters: a missing one is a one-line error with the fix."""

from __future__ import annotations

import importlib
from types import ModuleType

from ilkit.errors import IlkitError


def require(module: str, extra: str, env: str) -> ModuleType:
    """Imports ``module`` or raises a one-line IlkitError naming the pip command that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise IlkitError(f"env {env!r} needs the optional package {module!r} ({e.name or e}): "
                         f"pip install 'ilkit[{extra}]'") from None
