"""The occupancy grid the simulated lidar casts against, built on the NumPy side.

:func:`make_occupancy` turns a :class:`~jaxnav.maps.grid.GridMap` into an
:class:`~jaxnav.types.OccupancyGrid` of NumPy leaves: the map's cells at its own
resolution with one ring of blocked cells around them (outside the map counts as
blocked, as everywhere in jaxnav), so a beam always stops at the map border.
:func:`stack_occupancy` pads grids of different sizes into one batch. NumPy only
(no jax).
"""

from __future__ import annotations

import math

import numpy as np

from jaxnav.maps.grid import GridMap
from jaxnav.types import OccupancyGrid

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "DISC",
    "BORDER",
    "cells_crossed",
    "make_occupancy",
    "stack_occupancy",
]

# cell values of an OccupancyGrid, ordered so that a later mark wins by max: the
# world's cells are FREE or OCCUPIED inside a ring of BORDER; the robot's own map
# (jaxnav.sense.mapping) knows the BORDER and starts UNKNOWN inside it, and marks a
# return off a disc as DISC. A beam stops at OCCUPIED and BORDER (>= OCCUPIED).
UNKNOWN, FREE, DISC, OCCUPIED, BORDER = 0, 1, 2, 3, 4


def cells_crossed(reach: float, cell: float) -> int:
    """The most grid cells of side ``cell`` [m] a straight beam of length ``reach``
    [m] passes through, its start cell included: it crosses at most
    ``ceil(reach |cos| / cell) + ceil(reach |sin| / cell)`` cell boundaries, and
    ``|cos| + |sin| <= sqrt(2)``."""
    if not (reach >= 0 and cell > 0):
        raise ValueError(
            f"cells_crossed: need reach >= 0, cell > 0, got {reach}, {cell}"
        )
    return int(math.ceil(reach * math.sqrt(2.0) / cell - 1e-9)) + 3


def make_occupancy(grid: GridMap, min_shape=(0, 0)) -> OccupancyGrid:
    """The ringed occupancy grid of ``grid``.

    Args:
        grid: the map.
        min_shape: ``(rows, cols)`` the result has at least (padded with
            :data:`BORDER` at its high-row / high-column side), e.g. for a window
            that must fit inside it.

    Returns:
        An :class:`~jaxnav.types.OccupancyGrid`: ``cells`` uint8
        ``[max(rows + 2, min_rows), max(cols + 2, min_cols)]`` (:data:`OCCUPIED` or
        :data:`FREE`; the ring and any padding :data:`BORDER`), ``origin`` float32
        [2] the world corner of the ring's cell ``(0, 0)`` (the map's origin minus
        one cell), ``resolution`` float32.
    """
    cells = np.where(grid.occupied, OCCUPIED, FREE).astype(np.uint8)
    rows = max(grid.rows + 2, int(min_shape[0]))
    cols = max(grid.cols + 2, int(min_shape[1]))
    pad = ((1, rows - grid.rows - 1), (1, cols - grid.cols - 1))
    cells = np.pad(cells, pad, constant_values=BORDER)
    res = float(grid.resolution)
    origin = np.asarray(grid.origin, dtype=np.float64) - res
    return OccupancyGrid(
        cells=cells,
        origin=origin.astype(np.float32),
        resolution=np.float32(res),
    )


def stack_occupancy(grids, shape=None) -> OccupancyGrid:
    """Stack :class:`~jaxnav.types.OccupancyGrid` of different sizes along a new
    leading axis, padding each at its high-row / high-column side with
    :data:`BORDER` cells to ``shape`` (default: the largest)."""
    cells = [np.asarray(g.cells, dtype=np.uint8) for g in grids]
    if shape is None:
        shape = tuple(max(c.shape[i] for c in cells) for i in (0, 1))
    out = []
    for c in cells:
        if c.shape[0] > shape[0] or c.shape[1] > shape[1]:
            raise ValueError(f"occupancy grid {c.shape} does not fit shape {shape}")
        pad = ((0, shape[0] - c.shape[0]), (0, shape[1] - c.shape[1]))
        out.append(np.pad(c, pad, constant_values=BORDER))
    return OccupancyGrid(
        cells=np.stack(out),
        origin=np.stack([np.asarray(g.origin, np.float32) for g in grids]),
        resolution=np.stack([np.asarray(g.resolution, np.float32) for g in grids]),
    )
