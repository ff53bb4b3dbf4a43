"""Libraries imported when first used: ``pd = LazyModule("pandas")`` imports pandas at ``pd.DataFrame``.

The procedures and the analysis need pandas and scipy only to analyse and tabulate runs, not to
be listed, validated or planned: with their imports deferred, ``rtahs procedures`` starts
without either (~0.3 s saved). Annotations naming ``pd.DataFrame`` are strings (``from
__future__ import annotations``) and import nothing.
"""

from __future__ import annotations

import importlib
from typing import Any


class LazyModule:
    """Stands for the module ``name`` until an attribute is read, then imports it (once: Python's
    import system caches it) and answers from it."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attribute: str) -> Any:
        return getattr(importlib.import_module(self._name), attribute)

    def __repr__(self) -> str:
        return f"LazyModule({self._name!r})"
