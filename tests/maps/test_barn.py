"""BARN's worlds as grid maps: the frame, the exit area, errors, the score; the real
folder (``../shared/data/barn``) when it is there."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxnav.maps import barn
from jaxnav.maps.grid import MapFormatError, cell_to_world, is_free, world_to_cell
from tests.helpers import DATA

TINY = DATA / "barn_tiny"


def test_a_world_keeps_gazebo_s_frame():
    data = barn.load_barn(TINY)
    assert data.n_worlds == 3 and data.path_length.tolist() == [10.5, 11.5, 12.5]
    grid = barn.barn_grid(data, 1)
    assert grid.resolution == barn.RESOLUTION
    raw = data.grids[1]
    # the centre of grids_extended[w, r, k] is (-4.425 + 0.15 r, 0.075 + 0.15 k)
    for r, k in [(0, 0), (14, 19), (29, 63), (5, 80)]:
        xy = (-4.425 + 0.15 * r, 0.075 + 0.15 * k)
        cell = world_to_cell(grid, xy)
        np.testing.assert_allclose(cell_to_world(grid, cell), xy, atol=1e-9)
        assert grid.occupied[tuple(cell)] == bool(raw[r, k])
    # BARN's start and goal are free cells of the map
    assert is_free(grid, world_to_cell(grid, barn.START[:2]))
    assert is_free(grid, world_to_cell(grid, barn.GOAL))
    # beside the field it is solid; beside and past the exit area it is open
    assert grid.occupied[world_to_cell(grid, (-5.0, 5.0))[0],
                         world_to_cell(grid, (-5.0, 5.0))[1]]  # fmt: skip
    past = world_to_cell(grid, (0.5, 14.5))
    assert not grid.occupied[past[0], past[1]]


def test_bad_folders_name_the_file():
    with pytest.raises(MapFormatError, match="grids_extended.npy: BARN file not found"):
        barn.load_barn(DATA)
    with pytest.raises(MapFormatError, match="world 3 out of range"):
        barn.barn_grid(barn.load_barn(TINY), 3)


def test_the_score_follows_barn_s_formula():
    # success * OT / clip(AT, 2 OT, 8 OT), OT = length / 2 m/s
    assert barn.score(False, 10.0, 10.0) == 0.0
    assert barn.score(True, 5.0, 10.0) == pytest.approx(0.5)  # AT below 2 OT
    assert barn.score(True, 20.0, 10.0) == pytest.approx(5.0 / 20.0)
    assert barn.score(True, 100.0, 10.0) == pytest.approx(1 / 8)  # above 8 OT


@pytest.mark.slow
def test_the_real_worlds_hold_their_reference_paths(shared_data):
    data = barn.load_barn(shared_data / "barn")
    assert data.n_worlds == 300
    for w in range(0, 300, 7):
        grid = barn.barn_grid(data, w)
        path = np.load(shared_data / "barn" / "path_files" / f"path_{w}.npy")
        # (row, col) of the 30 x 30 field; the field starts at k = 34
        xy = np.stack([-4.425 + 0.15 * path[:, 0], 0.075 + 0.15 * (path[:, 1] + 34)], 1)
        assert is_free(grid, world_to_cell(grid, xy)).all(), w
        assert math.isfinite(data.path_length[w]) and data.path_length[w] > 10
