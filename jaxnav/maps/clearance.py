"""The clearance field the DWA reads, built on the NumPy side (no jax).

:func:`make_clearance_map` turns a grid into a :class:`~jaxnav.types.ClearanceMap`
of NumPy float32 leaves (``jit`` converts them at its boundary);
:func:`stack_clearance_maps` pads maps of different sizes into one batch;
:func:`bilinear` is the NumPy lookup (float64), the twin of the JAX lookup in
:mod:`jaxnav.control.clearance`: bilinear between cell centres, clamped at the
outermost centres.
"""

from __future__ import annotations

import numpy as np

from jaxnav.maps.grid import GridMap, clearance_field
from jaxnav.types import ClearanceMap

__all__ = [
    "MAX_FIELD_CELLS",
    "subdivision",
    "field_shape",
    "make_clearance_map",
    "stack_clearance_maps",
    "bilinear",
]

# the cell budget of a clearance field: 4096 x 4096 cells (64 MB of float32; the
# exact distance transform that builds it peaks at about 45 bytes per cell)
MAX_FIELD_CELLS = 4096 * 4096


def subdivision(
    shape: tuple[int, int],
    resolution: float,
    max_cell: float = 0.25,
    max_cells: int = MAX_FIELD_CELLS,
) -> int:
    """The sub-cell factor ``f`` of :func:`make_clearance_map`: the smallest odd
    integer ``>= resolution / max_cell``, lowered (in odd steps, at least 1) until
    the field's ``f rows x f cols`` cells fit ``max_cells``.

    Args:
        shape: the grid's ``(rows, cols)``.
        resolution: [m/cell] the grid's.
        max_cell: [m] largest field cell wanted.
        max_cells: the cell budget of the field.
    """
    if not max_cell > 0:
        raise ValueError(f"make_clearance_map: max_cell must be > 0, got {max_cell!r}")
    cells = int(shape[0]) * int(shape[1])
    ratio = resolution / max_cell
    want = 1 if ratio <= 1 else int(min(np.ceil(ratio - 1e-9), 2**31 - 1))
    want += 1 - want % 2  # odd: every cell centre is a sub-cell centre
    fit = int(np.sqrt(max(max_cells, 1) / max(cells, 1)))  # f^2 cells <= budget
    fit -= 1 - fit % 2
    return max(1, min(want, fit))


def field_shape(grid: GridMap, max_cell: float = 0.25) -> tuple[int, int]:
    """``(rows, cols)`` of the field :func:`make_clearance_map` builds for ``grid``
    (its ring included), without building it."""
    f = subdivision(grid.shape, grid.resolution, max_cell)
    return f * grid.rows + 2, f * grid.cols + 2


def make_clearance_map(
    grid: GridMap, max_cell: float = 0.25, max_cells: int = MAX_FIELD_CELLS
) -> ClearanceMap:
    """Convert a grid into the static-obstacle field used by the DWA.

    Bilinear interpolation of the exact distance field between cell centres reads
    too high near convex obstacle corners, by up to about 0.3 field cells (0.3 m on a
    1 m grid, more than the paper's 0.2 m safety distance). So the grid is first
    subdivided into ``f x f`` sub-cells, ``f`` the smallest odd integer
    ``>= res / max_cell``, and :func:`jaxnav.maps.grid.clearance_field` is taken on
    that finer grid (it is exact at every sub-cell centre): the over-read is then at
    most about ``0.3 * max_cell``. ``f`` is odd so that every cell centre is a
    sub-cell centre: the field is exact where the configuration-space planner tests
    cells (:mod:`jaxnav.planning.costmap`), so the ridge of a gap just wide enough
    for the robot reads its true clearance (with an even ``f`` it would read half a
    sub-cell too low, and the DWA would refuse a gap the planner routes through).

    Memory stays proportional to the map: ``f`` is lowered (odd, at least 1) until
    the field fits ``max_cells`` (:func:`subdivision`), so a large coarse map gets a
    coarser field (its over-read grows toward ``0.3 res``) rather than more cells;
    the field is float32 throughout.

    The field is padded by one ring of cells whose value is one cell below the
    neighbouring edge cell (at most ``-res_f / 2``), so bilinear lookups cross zero at
    the map border and everything outside the map reads as blocked; the origin moves
    out by one field cell accordingly.

    Args:
        grid: the occupancy grid.
        max_cell: [m] largest field cell; grids at or below it are used as they are.
        max_cells: the cell budget of the field (without its ring).

    Returns:
        A :class:`ClearanceMap` of float32 NumPy leaves, field
        ``[f rows + 2, f cols + 2]`` at resolution ``res / f``.
    """
    factor = subdivision(grid.shape, grid.resolution, max_cell, max_cells)
    if factor > 1:
        fine = np.repeat(np.repeat(grid.occupied, factor, axis=0), factor, axis=1)
        grid = GridMap(fine, grid.resolution / factor, grid.origin, grid.y_down)
        del fine
    field = clearance_field(grid)
    res = grid.resolution
    padded = np.pad(field, 1, mode="edge")
    del field
    for edge in (padded[0], padded[-1], padded[1:-1, 0], padded[1:-1, -1]):
        np.minimum(edge - res, -0.5 * res, out=edge)
    origin = np.asarray(grid.origin, dtype=np.float64) - res
    return ClearanceMap(
        field=padded,
        origin=origin.astype(np.float32),
        resolution=np.float32(res),
    )


def stack_clearance_maps(cmaps, shape=None) -> ClearanceMap:
    """Stack clearance maps of different sizes into one batched :class:`ClearanceMap`.

    Each field is padded at its high-row / high-column side to a common shape with
    a blocked value (``min(field) - resolution``, always negative), so lookups in the
    padding read as obstacles; origins and resolutions stay per map.

    Args:
        cmaps: sequence of :class:`ClearanceMap` (from :func:`make_clearance_map`).
        shape: ``(rows, cols)`` to pad to (default: the largest of the inputs).

    Returns:
        A :class:`ClearanceMap` with leaves ``[n, rows, cols]``, ``[n, 2]``, ``[n]``.
    """
    fields = [np.asarray(c.field, dtype=np.float32) for c in cmaps]
    if shape is None:
        shape = tuple(max(f.shape[i] for f in fields) for i in (0, 1))
    out = []
    for f, c in zip(fields, cmaps, strict=True):
        if f.shape[0] > shape[0] or f.shape[1] > shape[1]:
            raise ValueError(f"clearance field {f.shape} does not fit shape {shape}")
        blocked = min(float(f.min()), 0.0) - float(c.resolution)
        pad = ((0, shape[0] - f.shape[0]), (0, shape[1] - f.shape[1]))
        out.append(np.pad(f, pad, constant_values=blocked))
    return ClearanceMap(
        field=np.stack(out),
        origin=np.stack([np.asarray(c.origin, np.float32) for c in cmaps]),
        resolution=np.stack([np.asarray(c.resolution, np.float32) for c in cmaps]),
    )


def bilinear(field, origin, resolution: float, x, y):
    """Bilinear clearance [m] at world points ``x``, ``y`` (floats or arrays of one
    shape), float64.

    Args:
        field: float64 ``[rows, cols]`` (rows, cols >= 2), the value at cell
            ``(r, c)`` is at world ``origin + (c + 0.5, r + 0.5) * resolution``.
        origin: world ``(x, y)`` [m] of the field's corner.
        resolution: [m/cell].
        x, y: [m].

    Returns:
        The interpolation between the four surrounding centres; beyond the outermost
        centres, the edge values (clamped).
    """
    rows, cols = field.shape
    u = (x - origin[0]) / resolution - 0.5  # column coordinate
    s = (y - origin[1]) / resolution - 0.5  # row coordinate
    c0 = np.clip(np.floor(u), 0, cols - 2).astype(np.int64)
    r0 = np.clip(np.floor(s), 0, rows - 2).astype(np.int64)
    fu = np.clip(u - c0, 0.0, 1.0)
    fs = np.clip(s - r0, 0.0, 1.0)
    f00, f01 = field[r0, c0], field[r0, c0 + 1]
    f10, f11 = field[r0 + 1, c0], field[r0 + 1, c0 + 1]
    return (1 - fs) * ((1 - fu) * f00 + fu * f01) + fs * ((1 - fu) * f10 + fu * f11)
