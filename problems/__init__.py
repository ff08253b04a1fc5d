"""Built-in problem definitions, installed as ``planner.problems``.

Each module defines one problem: ``make(**params)`` returns it with the thesis' values,
every value overridable; :func:`get` finds a module by its CLI name.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from planner.exceptions import UnknownNameError

__all__ = ["NAMES", "get"]

NAMES = {"card": "card", "hemi-ellipsoid": "hemi_ellipsoid"}
"""CLI name → module name."""


def get(name: str) -> ModuleType:
    """The problem module called ``name`` (one of :data:`NAMES`)."""
    if name not in NAMES:
        raise UnknownNameError("problem", name, list(NAMES))
    return importlib.import_module(f"{__name__}.{NAMES[name]}")
