"""jaxnav: improved A* + DWA fusion planner for batched parameter studies.

The layers are the subpackages, and imports only go downward::

    types, presets  ->  maps  ->  planning  ->  control  ->  mission  ->  batch
                    ->  tune  ->  plot  ->  experiments  ->  cli

``maps`` and ``planning`` are NumPy only; ``control`` (the DWA for one robot and one
weight setting) and ``mission`` (the closed loop) are JAX; ``batch`` holds every
vmap; ``tune`` tunes the weights by gradient; ``experiments`` reads scenario and
study files and runs sweeps and the paper reproduction (``jaxnav reproduce``:
:func:`jaxnav.experiments.paper.reproduce`).

Every public name below is re-exported here and imported lazily, so ``import
jaxnav`` and the NumPy side stay free of jax until a JAX name is used. The modules
of the 0.1 flat layout (``jaxnav.dwa``, ``jaxnav.scenario``, ...) still import, as
deprecated aliases of their new homes, until 0.3 (CHANGELOG.md).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

from jaxnav._compat import moved_names

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # maps
    "GridMap": "maps.grid",
    "MapFormatError": "maps.grid",
    "make_grid": "maps.grid",
    "world_to_cell": "maps.grid",
    "cell_to_world": "maps.grid",
    "inflate": "maps.grid",
    "clearance_field": "maps.grid",
    "load_map": "maps.builtin",
    "builtin_map": "maps.builtin",
    "builtin_maps": "maps.builtin",
    "read_movingai_map": "maps.formats",
    "read_text_grid": "maps.formats",
    "rows_to_grid": "maps.formats",
    "write_movingai_map": "maps.formats",
    "write_npy": "maps.formats",
    "read_ros_map": "maps.ros",
    "load_barn": "maps.barn",
    "barn_grid": "maps.barn",
    "random_map": "maps.random",
    "make_clearance_map": "maps.clearance",
    "stack_clearance_maps": "maps.clearance",
    # planning
    "plan": "planning.astar",
    "plan_xy": "planning.astar",
    "AStarOptions": "planning.astar",
    "HeuristicWeight": "planning.astar",
    "PlanResult": "planning.astar",
    "extract_key_nodes": "planning.keynodes",
    "segment_free": "planning.keynodes",
    "pad_key_nodes": "planning.keynodes",
    "PLANNER_KINDS": "planning.route",
    "planner_options": "planning.route",
    "global_plan": "planning.route",
    "GlobalPlan": "planning.route",
    "Inflation": "planning.costmap",
    "read_scen": "planning.scen",
    "ScenProblem": "planning.scen",
    # types and presets
    "RobotParams": "types",
    "Weights": "types",
    "State": "types",
    "Obstacles": "types",
    "ClearanceMap": "types",
    "KeyNodes": "types",
    "DWAConfig": "types",
    "preset": "presets",
    "paper_robot": "presets",
    "paper_weights": "presets",
    "paper_config": "presets",
    # control
    "step": "control.dynamics",
    "select_control": "control.dwa",
    "DWAInfo": "control.dwa",
    "lookup_clearance": "control.clearance",
    # missions
    "REASONS": "mission.spec",
    "FAILURES": "mission.spec",
    "Planner": "mission.planner",
    "Replanner": "mission.replan",
    "MissionConfig": "mission.spec",
    "MissionSpec": "mission.spec",
    "make_spec": "mission.spec",
    "config_for": "mission.spec",
    "scenario_spec": "mission.spec",
    "stack_pytrees": "mission.spec",
    "simulate": "mission.result",
    "MissionResult": "mission.result",
    # batch
    "select_controls": "batch",
    "simulate_missions": "batch",
    "simulate_flat": "batch",
    "simulate_list": "batch",
    "scan": "batch",
    "scans": "batch",
    "Scan": "batch",
    # gradient tuning
    "Episode": "tune.surrogate",
    "Surrogate": "tune.surrogate",
    "TuneConfig": "tune.surrogate",
    "fit": "tune.optimize",
    "LossWeights": "tune.settings",
    "loop_loss": "tune.closed_loop",
    "TuneSettings": "tune.settings",
    "load_tune_study": "experiments.tune_study",
    "run_tune": "experiments.tuning",
    # scenario and study files, sweeps, the random suite
    "load_scenario": "experiments.scenario",
    "parse_scenario": "experiments.scenario",
    "Scenario": "experiments.scenario",
    "ObstacleSpec": "experiments.scenario",
    "ScenarioError": "experiments.config",
    "load_study": "experiments.study",
    "parse_study": "experiments.study",
    "Study": "experiments.study",
    "run_study": "experiments.sweep",
    "random_study": "experiments.random_suite",
}

# the layers, bottom up
_SUBMODULES = (
    "types",
    "presets",
    "atomic",
    "maps",
    "planning",
    "control",
    "mission",
    "batch",
    "tune",
    "plot",
    "experiments",
    "cli",
)

# 0.1 flat module -> (the modules its public names live in now, renamed names)
_MOVED: dict[str, tuple[tuple[str, ...], dict[str, tuple[str, str]]]] = {
    "astar": (("planning.astar", "planning.route"), {}),
    "costs": (("control.costs",), {}),
    "dwa": (("control.dwa", "control.arcs", "control.clearance", "maps.clearance"), {}),
    "dwa_numpy": (("control.reference",), {}),
    "dynamics": (("control.dynamics",), {}),
    "grid": (("maps.grid",), {}),
    "keynodes": (("planning.keynodes", "planning.geometry"), {}),
    "lookup": (("control.clearance", "maps.clearance"), {}),
    "mapio": (
        (
            "maps.formats",
            "maps.builtin",
            "maps.random",
            "maps.ros",
            "maps.grid",
            "planning.scen",
        ),
        {},
    ),
    "missionspec": (("mission.spec", "mission.result", "planning.route"), {}),
    "plot_mission": (("plot.mission", "planning.geometry"), {}),
    "provenance": (("experiments.records",), {}),
    "randomstudy": (("experiments.random_suite",), {}),
    "reproduce": (
        ("experiments.paper", "experiments.random_suite"),
        {"STUDY_WEIGHTS": ("presets", "PAPER_WEIGHTS")},
    ),
    "rosmap": (("maps.ros",), {}),
    "scenario": (
        ("experiments.scenario",),
        {"PLANNERS": ("planning.route", "PLANNER_KINDS")},
    ),
    "study": (("experiments.study",), {}),
    "sweep": (("experiments.sweep", "experiments.tables"), {}),
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def _module(name: str):
    return importlib.import_module(f"jaxnav.{name}")


class _FlatLayout(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``jaxnav.<old>`` of the 0.1 layout as a module whose every attribute
    comes from its new home, with a DeprecationWarning (:mod:`jaxnav._compat`)."""

    def find_spec(self, fullname, path=None, target=None):
        old = fullname.removeprefix("jaxnav.")
        if old != fullname and old in _MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return None  # a plain, empty module

    def exec_module(self, module):
        targets, renamed = _MOVED[module.__name__.removeprefix("jaxnav.")]
        modules = [_module(t) for t in targets]
        new = ", ".join(m.__name__ for m in modules)
        module.__doc__ = f"Deprecated (removed in 0.3): moved to {new}."
        module.__getattr__ = moved_names(
            module.__name__,
            modules,
            {old: (_module(m), new) for old, (m, new) in renamed.items()},
        )


if not any(isinstance(f, _FlatLayout) for f in sys.meta_path):
    sys.meta_path.insert(0, _FlatLayout())


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES or name in _MOVED:
        return _module(name)
    raise AttributeError(f"module 'jaxnav' has no attribute {name!r}")


def __dir__():
    return __all__
