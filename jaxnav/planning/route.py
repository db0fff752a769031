"""The named global planners and the route a mission follows (NumPy only).

:data:`PLANNER_KINDS` is the one list of planner names used by scenario and study
files and the command line: ``"traditional"`` and ``"improved"`` A*
(:func:`planner_options`), and ``"none"``, no global plan (the DWA heads straight
for the goal). :func:`global_plan` turns a kind (or explicit
:class:`~jaxnav.planning.astar.AStarOptions`) into what one mission follows, once
per scenario (and again when the mission asks to replan), outside ``jit``: the key
nodes (the paper's local targets) and the dense route (the cell path, for guidance
when a key node is out of sight).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from jaxnav.planning.astar import AStarOptions, PlanResult, plan_xy
from jaxnav.planning.costmap import Inflation

__all__ = [
    "PLANNER_KINDS",
    "A_STAR_KINDS",
    "GlobalPlan",
    "planner_options",
    "global_plan",
    "follow",
]

PLANNER_KINDS = ("traditional", "improved", "none")
A_STAR_KINDS = PLANNER_KINDS[:2]  # the kinds that run A*


class GlobalPlan(NamedTuple):
    """What a mission follows.

    Attributes:
        targets: float ``[k, 2]`` local targets after the start [m]: the key nodes
            without the first, the exact goal last.
        route: float ``[n, 2]`` the dense route [m]: the start, the cell centres of
            the path, the exact goal (start -> targets without a plan).
        plan: the :class:`~jaxnav.planning.astar.PlanResult`, or ``None`` for
            ``"none"``.
    """

    targets: np.ndarray
    route: np.ndarray
    plan: PlanResult | None


def planner_options(
    name: str,
    margin: float | None = None,
    clearance: float = 0.0,
    inflation: Inflation | None = None,
) -> AStarOptions:
    """Options of a named A* planner: ``"traditional"`` or ``"improved"``.

    Args:
        name: the kind.
        margin: [m] clearance of the improved planner's line-of-sight key nodes
            (``None``: ``clearance``).
        clearance: [m] plan in the configuration space of a disc of this radius.
        inflation: Nav2-style inflation cost (default off).
    """
    inflation = inflation or Inflation()
    if name == "traditional":
        return AStarOptions(clearance=clearance, inflation=inflation)
    if name == "improved":
        return AStarOptions.improved(
            margin=margin, clearance=clearance, inflation=inflation
        )
    raise ValueError(f"unknown planner {name!r} (expected traditional or improved)")


def global_plan(
    grid,
    start_xy,
    goal_xy,
    planner,
    margin: float | None = None,
    clearance: float | None = None,
    inflation: Inflation | None = None,
    discs=(),
) -> GlobalPlan:
    """The global plan of one mission.

    Args:
        grid: the :class:`~jaxnav.maps.grid.GridMap`.
        start_xy, goal_xy: world points [m].
        planner: a name of :data:`PLANNER_KINDS`, or
            :class:`~jaxnav.planning.astar.AStarOptions` (``None``: ``"none"``).
        margin, clearance, inflation: override the options' line-of-sight margin,
            configuration-space clearance and inflation cost when given.
        discs: ``(x, y, r)`` [m] discs that count as obstacles
            (:func:`~jaxnav.planning.astar.plan`).

    Returns:
        A :class:`GlobalPlan`. When A* fails, the targets are just the goal (the DWA
        then heads straight for it) and ``plan.success`` is False.
    """
    start = np.asarray(start_xy, dtype=np.float64).reshape(1, 2)
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)
    if planner is None or planner == "none":
        return GlobalPlan(goal, np.concatenate([start, goal]), None)
    options = planner_options(planner) if isinstance(planner, str) else planner
    given = {"margin": margin, "clearance": clearance, "inflation": inflation}
    options = replace(options, **{k: v for k, v in given.items() if v is not None})
    return follow(plan_xy(grid, start_xy, goal_xy, options, discs), start, goal)


def follow(result: PlanResult, start_xy, goal_xy) -> GlobalPlan:
    """The :class:`GlobalPlan` of an A* ``result`` between world points [m] in its
    start and goal cells (what :func:`global_plan` returns for it; a result found
    once serves every start and goal in those cells).

    Args:
        result: the :class:`~jaxnav.planning.astar.PlanResult` (not modified).
        start_xy, goal_xy: world points [m], the exact ends of the route.
    """
    start = np.asarray(start_xy, dtype=np.float64).reshape(1, 2)
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)
    if not result.success or len(result.key_xy) < 2:
        return GlobalPlan(goal, np.concatenate([start, goal]), result)
    # key nodes are cell centres; the last one is replaced by the exact goal
    targets = np.concatenate([result.key_xy[1:-1], goal])
    route = np.concatenate([start, result.xy[:-1], goal])
    return GlobalPlan(targets, route, result)
