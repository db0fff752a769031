"""Named planners and the global route of one mission."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.maps.formats import rows_to_grid
from jaxnav.planning import route
from jaxnav.planning.astar import AStarOptions, HeuristicWeight
from tests.helpers import ROOM_ROWS


def test_planner_kinds_are_the_two_a_star_variants_and_none():
    assert route.PLANNER_KINDS == ("traditional", "improved", "none")
    assert route.A_STAR_KINDS == ("traditional", "improved")


def test_planner_options_by_name():
    assert route.planner_options("traditional") == AStarOptions.traditional()
    imp = route.planner_options("improved")
    assert imp.prune and imp.key_nodes and imp.weight == HeuristicWeight("exp", 1.0)
    with pytest.raises(ValueError, match="unknown planner 'fast'"):
        route.planner_options("fast")


def test_global_plan_targets_and_route_end_at_the_exact_goal():
    grid = rows_to_grid(ROOM_ROWS)
    start, goal = (2.5, 6.0), (15.3, 6.2)
    targets, dense, plan = route.global_plan(grid, start, goal, "improved", margin=0.2)
    assert plan.success and len(targets) == len(plan.key_xy) - 1
    np.testing.assert_array_equal(targets[-1], goal)
    np.testing.assert_array_equal(targets[:-1], plan.key_xy[1:-1])
    # the dense route: the exact start, the cell path, the exact goal
    np.testing.assert_array_equal(dense[0], start)
    np.testing.assert_array_equal(dense[1:-1], plan.xy[:-1])
    np.testing.assert_array_equal(dense[-1], goal)
    # "none": straight to the goal, no plan
    targets, dense, plan = route.global_plan(grid, start, goal, "none")
    assert plan is None and targets.tolist() == [list(goal)]
    assert dense.tolist() == [list(start), list(goal)]


def test_global_plan_applies_the_margin_to_key_node_options_only():
    grid = rows_to_grid(ROOM_ROWS)
    start, goal = (2.5, 6.0), (15.5, 6.0)
    options = AStarOptions.improved()
    wide = route.global_plan(grid, start, goal, options, margin=0.9).plan
    narrow = route.global_plan(grid, start, goal, options, margin=0.0).plan
    assert wide.length >= narrow.length
    trad = AStarOptions.traditional()
    a = route.global_plan(grid, start, goal, trad, margin=0.9).plan
    b = route.global_plan(grid, start, goal, "traditional").plan
    np.testing.assert_array_equal(a.key_xy, b.key_xy)


def test_a_failed_plan_heads_straight_for_the_goal():
    grid = rows_to_grid(["..@..", "..@..", "..@.."])
    targets, _, plan = route.global_plan(grid, (0.5, 0.5), (4.5, 0.5), "traditional")
    assert not plan.success and plan.reason == "unreachable"
    assert targets.tolist() == [[4.5, 0.5]]
