"""The modules ``--import`` brought in (a user's robots), imported as ``python -m`` finds
them, and recorded in each run's ``train.json`` so that ``eval RUN`` and ``rollout`` of a run
find its id without being told again."""

from __future__ import annotations

import importlib
import os
import sys

__all__ = ["IMPORTED", "import_modules"]

IMPORTED: list[str] = []
"""The modules imported by ``--import`` in this process, in order (``config_json`` records
them as a run's ``imports``)."""


def import_modules(modules) -> None:
    """Import each of ``modules`` with the working folder on the path (as ``python -m`` has
    it), once each, and record it in :data:`IMPORTED`; ``ValueError`` in one line naming the
    module and what it raised."""
    modules = list(modules)
    if modules and "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    for module in modules:
        if not isinstance(module, str) or not module:
            raise ValueError(f"--import needs a module name, got {module!r}")
        try:
            importlib.import_module(module)
        except Exception as exc:  # whatever the module raised: one line naming it
            raise ValueError(f"--import {module}: {type(exc).__name__}: {exc}") from None
        if module not in IMPORTED:
            IMPORTED.append(module)
