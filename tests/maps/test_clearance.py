"""The clearance field on the NumPy side: NumPy float32 leaves, the blocked ring,
stacking maps of different sizes, and the NumPy bilinear lookup."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.maps.clearance import (
    bilinear,
    field_shape,
    make_clearance_map,
    stack_clearance_maps,
    subdivision,
)
from jaxnav.maps.grid import cell_to_world, clearance_field, make_grid


def test_clearance_map_is_numpy_float32_with_a_blocked_ring():
    occ = np.zeros((4, 6), bool)
    occ[1, 2] = True
    cmap = make_clearance_map(make_grid(occ, resolution=0.5), max_cell=0.5)
    leaves = (cmap.field, cmap.origin, cmap.resolution)
    assert all(isinstance(leaf, np.ndarray | np.float32) for leaf in leaves)
    assert cmap.corners is None  # formed by clearance.prepare, for a loop
    assert cmap.field.dtype == np.float32 and cmap.field.shape == (6, 8)
    np.testing.assert_array_equal(cmap.origin, np.float32([-0.5, -0.5]))
    inner = cmap.field[1:-1, 1:-1]
    np.testing.assert_allclose(inner, clearance_field(make_grid(occ, 0.5)))
    ring = np.concatenate([cmap.field[0], cmap.field[-1], cmap.field[:, 0]])
    assert np.all(ring < 0)


def test_bilinear_is_exact_at_centres_linear_between_and_clamped_outside():
    grid = make_grid(np.random.default_rng(0).random((5, 7)) < 0.3, resolution=0.5)
    field = clearance_field(grid).astype(np.float64)
    rows, cols = np.meshgrid(np.arange(5), np.arange(7), indexing="ij")
    x, y = np.moveaxis(cell_to_world(grid, np.stack([rows, cols], -1)), -1, 0)
    np.testing.assert_allclose(bilinear(field, grid.origin, 0.5, x, y), field)
    # halfway between two centres of a row: their mean
    mid = bilinear(field, grid.origin, 0.5, 0.5, 0.25)
    assert mid == pytest.approx(0.5 * (field[0, 0] + field[0, 1]))
    # beyond the outermost centres: the edge values; scalars give scalars
    assert bilinear(field, grid.origin, 0.5, -3.0, 0.25) == field[0, 0]
    assert bilinear(field, grid.origin, 0.5, 99.0, 99.0) == field[-1, -1]


def test_stacked_maps_pad_with_blocked_values_and_keep_their_frames():
    small = make_clearance_map(make_grid(np.zeros((2, 3)), resolution=0.25))
    big = make_clearance_map(make_grid(np.zeros((4, 4)), resolution=0.5))  # f = 3
    both = stack_clearance_maps([small, big])
    assert both.field.shape == (2, 14, 14)
    np.testing.assert_array_equal(both.field[0, :4, :5], small.field)
    assert np.all(both.field[0, 4:] < 0) and np.all(both.field[0, :, 5:] < 0)
    np.testing.assert_array_equal(both.resolution, np.float32([0.25, 0.5 / 3]))
    with pytest.raises(ValueError, match="does not fit"):
        stack_clearance_maps([big], shape=(3, 3))


@pytest.mark.parametrize(
    ("shape", "res", "budget", "want"),
    [
        ((10, 10), 0.05, 10**6, 1),  # fine maps are used as they are
        ((10, 10), 0.25, 10**6, 1),
        ((10, 10), 0.5, 10**6, 3),  # 2 sub-cells wanted: odd, so 3
        ((10, 10), 1.0, 10**6, 5),
        ((10, 10), 1.0, 2500, 5),  # 50 x 50 fits exactly
        ((10, 10), 1.0, 2499, 3),  # lowered in odd steps to fit the budget
        ((10, 10), 1.0, 899, 1),
        ((10, 10), 1e300, 10**6, 99),  # extreme resolutions stay within the budget
    ],
)
def test_subdivision_is_odd_and_never_beyond_the_cell_budget(shape, res, budget, want):
    f = subdivision(shape, res, 0.25, budget)
    assert f == want and f % 2 == 1
    assert f == 1 or f * f * shape[0] * shape[1] <= budget


def test_clearance_map_within_a_cell_budget_is_coarser_but_exact_at_cell_centres():
    occ = np.zeros((6, 8), bool)
    occ[2:4, 3] = True
    grid = make_grid(occ, resolution=1.0)
    fine = make_clearance_map(grid)
    coarse = make_clearance_map(grid, max_cells=6 * 8 * 9)  # f = 3 instead of 5
    assert fine.field.shape == field_shape(grid) == (32, 42)
    assert coarse.field.shape == (20, 26) and coarse.resolution == np.float32(1 / 3)
    np.testing.assert_allclose(coarse.field[2:-1:3, 2:-1:3], clearance_field(grid))
    np.testing.assert_allclose(fine.field[3:-1:5, 3:-1:5], clearance_field(grid))
