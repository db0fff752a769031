"""jaxnav: improved A* + DWA fusion planner for batched parameter studies.

The global side (``grid``, ``mapio``, ``astar``, ``keynodes``) is NumPy only; the local
side (``dynamics``, ``dwa``, ``costs``, ``mission``, ``batch``, ``tune``) is JAX;
``study`` and ``sweep`` run weight / planner studies over scenario suites, ``tune``
tunes the weights by gradient (optax).
Public names are re-exported here and imported lazily, so ``import jaxnav`` and the
NumPy planner stay free of jax until a JAX name is used. The main job is reached as a
module: ``from jaxnav.reproduce import reproduce``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # grid
    "GridMap": "grid",
    "MapFormatError": "grid",
    "make_grid": "grid",
    "world_to_cell": "grid",
    "cell_to_world": "grid",
    "inflate": "grid",
    "clearance_field": "grid",
    # mapio
    "load_map": "mapio",
    "builtin_map": "mapio",
    "builtin_maps": "mapio",
    "random_map": "mapio",
    "read_movingai_map": "mapio",
    "read_scen": "mapio",
    "ScenProblem": "mapio",
    "read_text_grid": "mapio",
    "rows_to_grid": "mapio",
    "write_movingai_map": "mapio",
    "write_npy": "mapio",
    # rosmap
    "read_ros_map": "rosmap",
    # astar
    "plan": "astar",
    "plan_xy": "astar",
    "AStarOptions": "astar",
    "HeuristicWeight": "astar",
    "PlanResult": "astar",
    "planner_options": "astar",
    # keynodes
    "extract_key_nodes": "keynodes",
    "segment_free": "keynodes",
    "pad_key_nodes": "keynodes",
    # types
    "RobotParams": "types",
    "Weights": "types",
    "State": "types",
    "Obstacles": "types",
    "ClearanceMap": "types",
    "KeyNodes": "types",
    "DWAConfig": "types",
    # presets
    "preset": "presets",
    "paper_robot": "presets",
    "paper_weights": "presets",
    "paper_config": "presets",
    # dynamics
    "step": "dynamics",
    # dwa
    "select_control": "dwa",
    "make_clearance_map": "dwa",
    "DWAInfo": "dwa",
    # batch
    "select_controls": "batch",
    "simulate_missions": "batch",
    # scenario
    "load_scenario": "scenario",
    "parse_scenario": "scenario",
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    # mission
    "simulate": "mission",
    "MissionConfig": "mission",
    "MissionResult": "mission",
    # study files and sweeps
    "load_study": "study",
    "parse_study": "study",
    "Study": "study",
    "run_study": "sweep",
    # gradient tuning
    "fit": "tune",
    "Episode": "tune",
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
