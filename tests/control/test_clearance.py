"""The JAX clearance lookup on maps from make_clearance_map: exact at the centres,
blocked outside, a bounded corner over-read, and equal to the NumPy lookup."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.control.clearance import lookup_clearance
from jaxnav.maps.clearance import bilinear, make_clearance_map
from jaxnav.maps.grid import cell_to_world, clearance_field, make_grid

_lookup = jax.jit(lookup_clearance)


def test_clearance_map_reads_field_at_centres_and_blocks_outside():
    occ = np.zeros((6, 8), bool)
    occ[2, 3] = True
    grid = make_grid(occ, resolution=0.5, origin=(1.0, -2.0))
    cmap = make_clearance_map(grid, max_cell=0.5)  # no subdivision
    rows, cols = np.meshgrid(np.arange(6), np.arange(8), indexing="ij")
    centres = cell_to_world(grid, np.stack([rows, cols], -1))
    got = np.asarray(_lookup(cmap, jnp.asarray(centres, jnp.float32)))
    np.testing.assert_allclose(got, clearance_field(grid), atol=1e-6)
    # the map border reads ~0; just outside and far outside read as blocked
    outside = jnp.asarray([[1.0 - 0.1, 0.0], [10.0, 0.0], [2.0, -50.0]], jnp.float32)
    assert np.all(np.asarray(_lookup(cmap, outside)) < 0.0)
    edge = np.asarray(_lookup(cmap, jnp.asarray([[1.0, -0.5]], jnp.float32)))
    np.testing.assert_allclose(edge, [0.0], atol=1e-6)


def test_subdivided_clearance_map_bounds_the_corner_over_read():
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True  # one 1 m square at x, y in [2, 3]
    cmap = make_clearance_map(make_grid(occ, resolution=1.0))
    # f = 5 (odd, so cell centres are sub-cell centres): 0.2 m sub-cells
    assert cmap.field.shape == (27, 27)
    assert float(cmap.resolution) == np.float32(0.2)
    rng = np.random.default_rng(3)
    xy = rng.uniform(0.6, 4.4, (4000, 2))
    gap = np.maximum(np.abs(xy - 2.5) - 0.5, 0.0)
    exact = np.hypot(gap[:, 0], gap[:, 1])
    wall = np.min(np.stack([xy[:, 0], xy[:, 1], 5 - xy[:, 0], 5 - xy[:, 1]]), axis=0)
    exact = np.minimum(exact, wall)  # the border counts as blocked
    inside = exact > 0
    got = np.asarray(_lookup(cmap, jnp.asarray(xy, jnp.float32)))
    assert np.max(got[inside] - exact[inside]) <= 0.31 * 0.2  # over-read: unsafe
    # under-reads (conservative) come from ridges between two obstacles
    assert np.max(exact[inside] - got[inside]) <= 0.6 * 0.2


def test_clearance_map_is_exact_on_the_ridge_of_a_one_cell_gap():
    # a gap of one 1 m cell between two blocks: its centre line has clearance 0.5 m,
    # the value the configuration-space planner tests; an even subdivision read it
    # half a sub-cell too low there (0.375 m with 0.25 m sub-cells)
    occ = np.zeros((3, 7), bool)
    occ[0, 3] = occ[2, 3] = True
    cmap = make_clearance_map(make_grid(occ, resolution=1.0))
    line = jnp.asarray([[x, 1.5] for x in np.linspace(3.1, 3.9, 9)], jnp.float32)
    np.testing.assert_allclose(np.asarray(_lookup(cmap, line)), 0.5, atol=1e-6)


def test_jax_lookup_equals_the_numpy_lookup():
    rng = np.random.default_rng(5)
    cmap = make_clearance_map(make_grid(rng.random((20, 30)) < 0.1, resolution=0.25))
    xy = rng.uniform(-1.0, 8.5, (5000, 2)).astype(np.float32)  # inside and out
    got = np.asarray(_lookup(cmap, jnp.asarray(xy)))
    field = np.asarray(cmap.field, np.float64)
    want = bilinear(field, cmap.origin, float(cmap.resolution), xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(got, want, atol=2e-5)
