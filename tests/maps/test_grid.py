"""The map type, coordinate conversions, inflation and the clearance field."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from jaxnav.maps.grid import (
    GridMap,
    MapFormatError,
    cell_to_world,
    check_resolution,
    clearance_at,
    clearance_field,
    free_clearance,
    in_bounds,
    inflate,
    is_free,
    make_grid,
    world_to_cell,
)

ROOM = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [0, 1, 1, 0, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0],
    ],
    dtype=bool,
)


def _square_distance(p: np.ndarray, squares: np.ndarray) -> float:
    """Distance from point ``p`` to the nearest closed unit square centred at
    ``squares`` [k, 2] (cell units)."""
    gap = np.maximum(np.abs(squares - p) - 0.5, 0.0)
    return float(np.min(np.hypot(gap[:, 0], gap[:, 1])))


def _brute_clearance(occupied: np.ndarray, res: float) -> np.ndarray:
    """Reference: distance from each centre to the nearest square of the other kind,
    by brute force, with a one-cell blocked ring around the map; negative inside."""
    rows, cols = occupied.shape
    padded = np.pad(occupied, 1, constant_values=True)
    centres = np.argwhere(np.ones_like(padded)).astype(float)
    blocked = centres[padded.ravel()]
    free = centres[~padded.ravel()]
    out = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            p = np.array([r + 1.0, c + 1.0])
            if occupied[r, c]:
                out[r, c] = -_square_distance(p, free) if len(free) else -(rows + cols)
            else:
                out[r, c] = _square_distance(p, blocked)
    return out * res


def test_gridmap_copies_and_freezes_occupancy():
    src = ROOM.copy()
    grid = GridMap(src, resolution=0.5, origin=(1, 2))
    src[0, 0] = True
    assert not grid.occupied[0, 0]
    with pytest.raises(ValueError):
        grid.occupied[0, 0] = True
    assert grid.shape == (5, 6) and (grid.rows, grid.cols) == (5, 6)
    assert grid.origin == (1.0, 2.0)
    assert grid.extent == (1.0, 4.0, 2.0, 4.5)


@pytest.mark.parametrize(
    "kw", [{"occupied": np.zeros((0, 3))}, {"occupied": np.zeros(3)}, {"resolution": 0}]
)
def test_gridmap_rejects_bad_shape_and_resolution(kw):
    args = {"occupied": ROOM, "resolution": 1.0} | kw
    with pytest.raises(ValueError, match="<array>"):
        GridMap(**args)


def test_with_occupancy_keeps_frame_and_checks_shape():
    grid = GridMap(ROOM, resolution=0.2, origin=(-1.0, 3.0), y_down=False)
    other = grid.with_occupancy(~ROOM)
    assert other.resolution == 0.2 and other.origin == (-1.0, 3.0) and not other.y_down
    np.testing.assert_array_equal(other.occupied, ~ROOM)
    with pytest.raises(ValueError, match="shape"):
        grid.with_occupancy(ROOM[:2])


def test_cell_centres_follow_the_documented_convention():
    grid = GridMap(ROOM, resolution=0.5, origin=(2.0, -1.0))
    # cell (row 3, col 1): x = 2 + 1.5 * 0.5, y = -1 + 3.5 * 0.5
    np.testing.assert_allclose(cell_to_world(grid, (3, 1)), (2.75, 0.75))
    assert tuple(world_to_cell(grid, (2.75, 0.75))) == (3, 1)
    # cell edges belong to the larger index; the origin is the corner of (0, 0)
    assert tuple(world_to_cell(grid, (2.0, -1.0))) == (0, 0)
    assert tuple(world_to_cell(grid, (2.5, -0.5))) == (1, 1)
    assert tuple(world_to_cell(grid, (1.99, -1.01))) == (-1, -1)


@settings(deadline=None, max_examples=50)
@given(
    rows=st.integers(0, 40),
    cols=st.integers(0, 40),
    res=st.sampled_from([0.03, 0.05, 0.1, 0.25, 1.0]),
    ox=st.floats(-50, 50),
    oy=st.floats(-50, 50),
)
def test_world_to_cell_inverts_cell_to_world(rows, cols, res, ox, oy):
    grid = GridMap(np.zeros((41, 41), bool), resolution=res, origin=(ox, oy))
    assert tuple(world_to_cell(grid, cell_to_world(grid, (rows, cols)))) == (rows, cols)


def test_in_bounds_and_is_free_treat_outside_as_blocked():
    grid = make_grid(ROOM)
    cells = np.array([[0, 0], [1, 1], [-1, 0], [0, 6], [5, 0], [4, 5]])
    assert in_bounds(grid, cells).tolist() == [True, True, False, False, False, True]
    assert is_free(grid, cells).tolist() == [True, False, False, False, False, True]


@pytest.mark.parametrize("x", [9.223372036854776e18, -1e300, np.inf, -np.inf, np.nan])
def test_points_far_outside_map_to_cells_outside_without_a_cast_warning(x):
    # found by the CLI fuzz test: a goal at x = 2**63 raised "invalid value
    # encountered in cast" (under -W error) instead of "outside the map"
    grid = make_grid(ROOM)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cell = world_to_cell(grid, (x, 1.5))
    assert not in_bounds(grid, cell)
    assert not is_free(grid, cell)


@pytest.mark.parametrize("res", [1.0, 0.05])
def test_clearance_matches_brute_force(res):
    grid = make_grid(ROOM)
    grid = GridMap(grid.occupied, resolution=res)
    np.testing.assert_allclose(
        clearance_field(grid), _brute_clearance(ROOM, res), rtol=1e-6, atol=1e-6
    )
    assert clearance_field(grid).dtype == np.float32


@settings(deadline=None, max_examples=30)
@given(occ=arrays(bool, st.tuples(st.integers(1, 7), st.integers(1, 7))))
def test_clearance_matches_brute_force_on_random_maps(occ):
    np.testing.assert_allclose(
        clearance_field(make_grid(occ)), _brute_clearance(occ, 1.0), atol=1e-5
    )


@settings(deadline=None, max_examples=30)
@given(occ=arrays(bool, st.tuples(st.integers(1, 7), st.integers(1, 7))))
def test_free_clearance_is_the_brute_force_clearance_of_free_cells_and_0_inside(occ):
    grid = GridMap(occ, resolution=0.15)
    free = free_clearance(grid)
    want = np.where(occ, 0.0, _brute_clearance(occ, 0.15))
    np.testing.assert_allclose(free, want, atol=1e-6)
    assert free.dtype == np.float32
    assert np.all(free[~occ] >= 0.075 - 1e-6)  # half a cell at least: the sign tells


def test_clearance_of_a_map_seen_before_is_its_own_among_others():
    # the distances are remembered for the last few occupancies (a replanning
    # robot asks twice per plan): a map asked for again, after others and after
    # the caller has written over its field, still gets its own field
    rng = np.random.default_rng(3)
    maps = [rng.random((9, 11)) < 0.3 for _ in range(6)]
    for k in (0, 1, 2, 0, 3, 4, 5, 1, 0, 0):
        field = clearance_field(GridMap(maps[k], resolution=0.15))
        np.testing.assert_allclose(field, _brute_clearance(maps[k], 0.15), atol=1e-6)
        field[:] = 99.0  # the caller's own array


def test_clearance_counts_the_map_border_as_blocked():
    clear = clearance_field(GridMap(np.zeros((5, 7), bool), resolution=0.1))
    # distance from each centre to the nearest map edge
    r, c = np.mgrid[0:5, 0:7]
    edge = np.minimum.reduce([r + 0.5, 5 - r - 0.5, c + 0.5, 7 - c - 0.5]) * 0.1
    np.testing.assert_allclose(clear, edge, atol=1e-6)


def test_clearance_of_fully_blocked_map_is_finite_and_negative():
    clear = clearance_field(make_grid(np.ones((2, 3))))
    assert np.all(np.isfinite(clear)) and np.all(clear < 0)


def test_inflate_radius_zero_returns_the_map_unchanged():
    grid = make_grid(ROOM)
    np.testing.assert_array_equal(inflate(grid, 0.0).occupied, ROOM)
    np.testing.assert_array_equal(inflate(grid, -1.0).occupied, ROOM)


def test_inflate_blocks_cells_within_radius_of_obstacles_and_border():
    grid = GridMap(ROOM, resolution=0.5)
    out = inflate(grid, 0.25)  # exactly half a cell: every cell touching a wall
    ref = _brute_clearance(ROOM, 0.5) <= 0.25 + 1e-9
    np.testing.assert_array_equal(out.occupied, ROOM | ref)
    assert out.occupied[0].all() and out.occupied[:, 0].all()  # border rows
    assert out.resolution == 0.5
    big = inflate(GridMap(np.zeros((9, 9), bool)), 4.0)
    assert big.occupied.sum() == 80 and not big.occupied[4, 4]


def test_inflate_is_monotone_in_radius():
    grid = GridMap(np.pad(ROOM, 3), resolution=0.1)
    prev = grid.occupied
    for radius in np.linspace(0.0, 0.6, 13):
        cur = inflate(grid, float(radius)).occupied
        assert np.all(cur >= prev)  # never frees a cell
        assert np.all(cur >= grid.occupied)
        prev = cur
    assert prev.sum() > grid.occupied.sum()


def test_clearance_at_a_convex_corner_is_the_distance_to_the_corner():
    occ = np.zeros((5, 5), bool)
    occ[3, 3] = True  # the free cell (2, 2) sees only this square's corner
    clear = clearance_field(GridMap(occ, resolution=0.5))
    # centre (2.5, 2.5) to corner (3, 3) in cells: sqrt(0.5); the centre-to-centre
    # distance minus half a cell would say sqrt(2) - 0.5, 0.207 cells too much
    assert clear[2, 2] == pytest.approx(np.sqrt(0.5) * 0.5, abs=1e-6)
    assert clear[2, 3] == pytest.approx(0.25, abs=1e-6)  # straight above: edge


def test_clearance_at_agrees_with_the_field_at_centres_and_stops_at_reach():
    occ = np.random.default_rng(3).random((9, 11)) < 0.2
    grid = GridMap(occ, resolution=0.5, origin=(-1.0, 2.0))
    field = clearance_field(grid)
    for r, c in np.argwhere(~occ):
        xy = cell_to_world(grid, (r, c))
        assert clearance_at(grid, xy, 99.0) == pytest.approx(field[r, c], abs=1e-6)
        assert clearance_at(grid, xy, 0.1) == pytest.approx(min(0.1, field[r, c]))
    assert clearance_at(grid, (-5.0, 0.0), 1.0) < 0  # outside the map
    r, c = np.argwhere(occ)[0]
    assert clearance_at(grid, cell_to_world(grid, (r, c)), 1.0) == 0.0


@pytest.mark.parametrize("value", [0.0, 1e-4, 101.0, float("inf"), float("nan")])
def test_check_resolution_names_where_and_the_value(value):
    with pytest.raises(MapFormatError, match=r"^m.yaml: key 'resolution' = "):
        check_resolution(value, "m.yaml: key 'resolution'")
    assert check_resolution(0.05, "m") == 0.05
