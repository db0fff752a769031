"""The configuration space of a disc robot: blocked cells and steps against brute
force, planning out of the inflated zone, the inflation cost, discs as obstacles."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.maps.grid import cell_to_world, make_grid
from jaxnav.planning import costmap
from jaxnav.planning.astar import DIRECTIONS, AStarOptions, plan
from jaxnav.planning.costmap import Inflation
from tests.helpers import point_to_squares


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("resolution", [1.0, 0.15])
def test_blocked_cells_are_the_disc_robot_configuration_space(seed, resolution):
    rng = np.random.default_rng(seed)
    occ = rng.random((14, 17)) < 0.2
    grid = make_grid(occ, resolution)
    clearance = rng.uniform(0.3, 2.0) * resolution
    centres = np.stack(np.meshgrid(np.arange(17) + 0.5, np.arange(14) + 0.5), -1)
    exact = point_to_squares(occ, centres.reshape(-1, 2)).reshape(14, 17)
    want = occ | (exact * resolution < clearance)
    np.testing.assert_array_equal(costmap.blocked_cells(grid, clearance), want)
    # discs: a cell is blocked when its centre is within r + clearance of one
    discs = [(*rng.uniform(0, 14 * resolution, 2), 0.3 * resolution)]
    xy = cell_to_world(grid, np.argwhere(np.ones(occ.shape, bool)))
    d = np.hypot(*(xy - discs[0][:2]).T).reshape(14, 17) - discs[0][2]
    np.testing.assert_array_equal(
        costmap.blocked_cells(grid, clearance, discs), want | (d < clearance)
    )


def test_disc_step_mask_removes_steps_that_pass_a_disc_between_two_centres():
    grid = make_grid(np.zeros((9, 9), bool), 1.0)
    discs = [(4.0, 4.0, 0.3)]  # on the corner shared by four centres
    mask = costmap.disc_step_mask(grid, 0.4, discs, DIRECTIONS)
    t = np.linspace(0, 1, 2001)[:, None]
    n_cut = 0
    for r in range(9):
        for c in range(9):
            for k, (dr, dc) in enumerate(DIRECTIONS):
                a = np.array([c + 0.5, r + 0.5])
                pts = a + t * np.array([dc, dr])  # the step, densely sampled
                d = np.min(np.hypot(*(pts - discs[0][:2]).T)) - discs[0][2]
                cut = bool(mask[r, c] >> k & 1)
                if abs(d - 0.4) > 1e-3:
                    assert cut == (d < 0.4), (r, c, k, d)
                n_cut += cut
    # among them the diagonals across the disc, whose ends are 0.41 m from it
    assert n_cut > 0 and mask[3, 3] >> 1 & 1


def test_disc_clearance_is_each_query_s_own_on_one_grid():
    # a grid remembers its last discs' field: asking in turn for other discs on the
    # same grid, and for the first ones again, gives each its own brute-force field
    grid = make_grid(np.zeros((6, 8), bool), 0.5)
    xy = cell_to_world(grid, np.argwhere(np.ones((6, 8), bool)))
    queries = ([(1.0, 1.0, 0.2)], [(2.0, 0.5, 0.3), (0.5, 2.5, 0.1)],
               ((2.0, 0.5, 0.3),), [(1.0, 1.0, 0.2)])  # fmt: skip
    for discs in queries:
        want = np.min([np.hypot(*(xy - d[:2]).T) - d[2] for d in discs], axis=0)
        got = costmap.disc_clearance(grid, discs)
        np.testing.assert_allclose(got, want.reshape(6, 8), rtol=0, atol=1e-12)
        assert not got.flags.writeable
    assert costmap.disc_clearance(grid, ()) is None


def test_a_start_inside_the_inflated_zone_is_planned_out_of():
    occ = np.zeros((7, 12), bool)
    occ[0, :] = occ[-1, :] = True
    grid = make_grid(occ, 1.0)
    opts = AStarOptions(clearance=1.2)  # the row next to each wall is too close
    res = plan(grid, (1, 1), (3, 10), opts)
    assert res.success and res.reason == ""
    blocked = costmap.blocked_cells(grid, 1.2)
    assert blocked[1, 1]  # the start is in the inflated zone ...
    inside = [blocked[r, c] for r, c in res.cells]
    assert inside[0] and not any(inside[2:])  # ... and the route leaves it at once


def test_too_narrow_is_reported_when_only_a_point_robot_gets_through():
    rows = ["@@@@@@@@@", "@.......@", "@@@@.@@@@", "@.......@", "@@@@@@@@@"]
    grid = make_grid([[ch == "@" for ch in r] for r in rows], 1.0)
    assert plan(grid, (1, 1), (3, 7)).success  # a one-cell gap: 0.5 m of clearance
    narrow = plan(grid, (1, 1), (3, 7), AStarOptions(clearance=0.6))
    assert not narrow.success and narrow.reason == "too narrow"
    rows[2] = "@@@@@@@@@"  # no gap at all: unreachable even for a point robot
    closed = make_grid([[ch == "@" for ch in r] for r in rows], 1.0)
    none = plan(closed, (1, 1), (3, 7), AStarOptions(clearance=0.6))
    assert not none.success and none.reason == "unreachable"


def test_the_inflation_cost_keeps_the_route_away_from_walls_where_there_is_room():
    occ = np.zeros((11, 30), bool)
    occ[0, :] = occ[-1, :] = True
    occ[1:4, 12:18] = True  # a block next to the straight line
    grid = make_grid(occ, 0.5)
    field = costmap.cached_clearance(grid)
    plain = plan(grid, (4, 1), (4, 28), AStarOptions(clearance=0.3))
    cost = AStarOptions(clearance=0.3, inflation=Inflation(3.0, 5.0, 1.5))
    wide = plan(grid, (4, 1), (4, 28), cost)
    assert plain.success and wide.success
    low = [field[r, c] for r, c in plain.cells if 10 <= c <= 20]
    high = [field[r, c] for r, c in wide.cells if 10 <= c <= 20]
    assert min(high) > min(low)  # passing the block, it keeps farther away
    assert wide.cell_length <= plain.cell_length * 1.2  # for a modest detour
