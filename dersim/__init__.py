"""dersim: discrete elastic rods. The library API (docs/api.md) is what this package exports:
``make_scene``, ``load_scene``, ``Simulation``, ``State``, ``Scene`` and ``SceneError``.

The names are loaded on first use, so importing an engine module (``dersim.model``, ...) does not
pull in the simulation loop and Warp.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {"Simulation": "dersim.api", "State": "dersim.api", "load_scene": "dersim.api",
            "make_scene": "dersim.api", "SceneError": "scenarios.errors", "Scene": "scenarios.spec"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'dersim' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
