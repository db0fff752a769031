"""The named global planners and the route a mission follows (NumPy only).

:data:`PLANNER_KINDS` is the one list of planner names used by scenario and study
files and the command line: ``"traditional"`` and ``"improved"`` A*
(:func:`planner_options`), and ``"none"``, no global plan (the DWA heads straight
for the goal). :func:`global_plan` turns a kind (or explicit
:class:`~jaxnav.planning.astar.AStarOptions`) into the local targets of one mission,
once per scenario, outside ``jit``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from jaxnav.planning.astar import AStarOptions, PlanResult, plan_xy

__all__ = ["PLANNER_KINDS", "A_STAR_KINDS", "planner_options", "global_plan"]

PLANNER_KINDS = ("traditional", "improved", "none")
A_STAR_KINDS = PLANNER_KINDS[:2]  # the kinds that run A*


def planner_options(name: str, margin: float = 0.0) -> AStarOptions:
    """Options of a named A* planner: ``"traditional"`` or ``"improved"`` (whose
    line-of-sight key nodes keep ``margin`` [m] of clearance)."""
    if name == "traditional":
        return AStarOptions.traditional()
    if name == "improved":
        return AStarOptions.improved(margin=margin)
    raise ValueError(f"unknown planner {name!r} (expected traditional or improved)")


def global_plan(
    grid, start_xy, goal_xy, planner, margin: float = 0.0
) -> tuple[np.ndarray, PlanResult | None]:
    """The global plan of one scenario.

    Args:
        grid: the :class:`~jaxnav.maps.grid.GridMap`.
        start_xy, goal_xy: world points [m].
        planner: a name of :data:`PLANNER_KINDS`, or
            :class:`~jaxnav.planning.astar.AStarOptions` (``None``: ``"none"``).
        margin: [m] line-of-sight clearance of the key nodes (improved planners).

    Returns:
        ``(targets, plan)``: float ``[k, 2]`` local targets after the start (the
        key nodes without the first, the exact goal last) and the
        :class:`~jaxnav.planning.astar.PlanResult` (``None`` for ``"none"``). When A*
        fails, the targets are just the goal (the DWA then heads straight for it) and
        ``plan.success`` is False.
    """
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)
    if planner is None or planner == "none":
        return goal, None
    if isinstance(planner, str):
        options = planner_options(planner, margin)
    else:
        options = replace(planner, margin=margin) if planner.key_nodes else planner
    result = plan_xy(grid, start_xy, goal_xy, options)
    if not result.success or len(result.key_xy) < 2:
        return goal, result
    # key nodes are cell centres; the last one is replaced by the exact goal
    return np.concatenate([result.key_xy[1:-1], goal]), result
