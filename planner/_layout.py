"""Make ``planner.problems`` importable from a source checkout as well as when installed.

The wheel installs the top-level ``problems/`` folder as ``planner.problems``. Run from a
checkout (``python -m planner`` in the repository, which puts the checkout first on
``sys.path``), ``planner`` is the source folder and ``problems/`` sits beside it, not inside:
register it under the same name so both layouts import alike.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def ensure_problems_package() -> None:
    """Register ``../problems`` as ``planner.problems`` when the package has no such folder."""
    name = f"{__package__}.problems"
    if name in sys.modules:
        return
    here = Path(__file__).resolve().parent
    if (here / "problems").is_dir() or importlib.util.find_spec(name) is not None:
        return
    sibling = here.parent / "problems"
    init = sibling / "__init__.py"
    if not init.is_file():
        return
    spec = importlib.util.spec_from_file_location(
        name, init, submodule_search_locations=[str(sibling)]
    )
    if spec is None or spec.loader is None:
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
