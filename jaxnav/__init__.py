"""jaxnav: improved A* + DWA fusion planner for batched parameter studies.

The global side (``grid``, ``mapio``, ``astar``, ``keynodes``) is NumPy only; the local
side (``dynamics``, ``dwa``, ``costs``, ``mission``, ``batch``, ``tune``) is JAX.
Public names are re-exported here and imported lazily, so ``import jaxnav`` and the
NumPy planner stay free of jax until a JAX name is used.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # grid
    "GridMap": "grid",
    "make_grid": "grid",
    "world_to_cell": "grid",
    "cell_to_world": "grid",
    "inflate": "grid",
    "clearance_field": "grid",
    # types
    "RobotParams": "types",
    "Weights": "types",
    "State": "types",
    "Obstacles": "types",
    "ClearanceMap": "types",
    "KeyNodes": "types",
    "DWAConfig": "types",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxnav' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"jaxnav.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
