"""The occupancy-grid map type and its one coordinate convention (NumPy only).

Convention, used everywhere in jaxnav:

* ``occupied[row, col]`` is a bool array of shape ``[rows, cols]``; ``True`` is blocked.
* Cell ``(row r, col c)`` covers the world square
  ``x in [ox + c*res, ox + (c+1)*res)`` and ``y in [oy + r*res, oy + (r+1)*res)``,
  where ``(ox, oy) = origin`` [m] and ``res = resolution`` [m/cell]. Its centre is
  ``origin + (c + 0.5, r + 0.5) * res``.
* Points are ``xy = (x, y)`` in metres; cells are ``(row, col) = (y, x)`` indices.
  Convert only through :func:`world_to_cell` and :func:`cell_to_world`.

MovingAI ``.map`` files, inline rows and text grids use ``origin = (0, 0)`` and keep the
file's line order: line ``r`` of the file is row ``r`` (y grows with the line number, no
flip), so a MovingAI ``.scen`` coordinate ``(x, y)`` is ``(col, line)``. ROS map_server
images store the top (max-y) row first; their loader flips the rows so that row 0 is the
bottom image row at ``y = origin_y``, and ``y_down`` is ``False`` (it only tells plots
which way up to draw the map).

Everything outside the map counts as blocked. NumPy only (no jax).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage

__all__ = [
    "MAX_CELLS",
    "RESOLUTION_RANGE",
    "GridMap",
    "MapFormatError",
    "check_cells",
    "check_resolution",
    "make_grid",
    "world_to_cell",
    "cell_to_world",
    "in_bounds",
    "is_free",
    "clearance_at",
    "inflate",
    "clearance_field",
    "free_clearance",
]


# the largest map a loader reads (8192 x 8192 cells, checked before decoding) and
# the resolutions map files may give [m/cell]
MAX_CELLS = 8192 * 8192
RESOLUTION_RANGE = (1e-3, 100.0)


class MapFormatError(ValueError):
    """A map or scenario file (or inline map) that cannot be read.

    The message names the file, the line number or YAML key, and the offending value.
    """


def check_cells(rows: int, cols: int, where: str) -> None:
    """Refuse a map of ``rows x cols`` cells above :data:`MAX_CELLS` before it is
    decoded; ``where`` names the file (and key) in the message.

    Raises:
        MapFormatError: the map is too large.
    """
    if rows * cols > MAX_CELLS:
        raise MapFormatError(
            f"{where}: {cols} x {rows} = {rows * cols:,} cells, more than the "
            f"{MAX_CELLS:,} a map may have"
        )


def check_resolution(value: float, where: str) -> float:
    """``value`` [m/cell] if it lies in :data:`RESOLUTION_RANGE`.

    Raises:
        MapFormatError: naming ``where`` and the value.
    """
    lo, hi = RESOLUTION_RANGE
    if not lo <= value <= hi:  # False for NaN
        raise MapFormatError(f"{where} = {value!r}: must be in [{lo:g}, {hi:g}] m/cell")
    return value


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid.

    Attributes:
        occupied: bool ``[rows, cols]``, ``True`` where blocked (read-only copy).
        resolution: cell edge length [m/cell].
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)`` [m].
        y_down: display hint only: ``True`` draws row 0 at the top (MovingAI files,
            text grids), ``False`` at the bottom (ROS maps).
        name: where the map came from (a path or a built-in name), for messages.
        meta: loader-specific extras (e.g. the ROS origin yaw, which is recorded but
            not applied).
    """

    occupied: np.ndarray
    resolution: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    y_down: bool = True
    name: str = "<array>"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        occ = np.array(self.occupied, dtype=bool, copy=True)
        if occ.ndim != 2 or occ.shape[0] == 0 or occ.shape[1] == 0:
            raise ValueError(
                f"{self.name}: occupancy must be a non-empty 2-D array, "
                f"got shape {occ.shape}"
            )
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(
                f"{self.name}: resolution must be > 0 m/cell, got {self.resolution!r}"
            )
        occ.setflags(write=False)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(
            self, "origin", (float(self.origin[0]), float(self.origin[1]))
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.occupied.shape

    @property
    def rows(self) -> int:
        return self.occupied.shape[0]

    @property
    def cols(self) -> int:
        return self.occupied.shape[1]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World bounds ``(x_min, x_max, y_min, y_max)`` [m]."""
        ox, oy = self.origin
        return (
            ox,
            ox + self.cols * self.resolution,
            oy,
            oy + self.rows * self.resolution,
        )

    def with_occupancy(self, occupied: np.ndarray, name: str | None = None) -> GridMap:
        """A copy with another occupancy of the same shape and frame."""
        occupied = np.asarray(occupied, dtype=bool)
        if occupied.shape != self.shape:
            raise ValueError(
                f"{self.name}: new occupancy has shape {occupied.shape}, "
                f"expected {self.shape}"
            )
        return replace(self, occupied=occupied, name=name or self.name)


def make_grid(
    occupied,
    resolution: float = 1.0,
    origin: tuple[float, float] = (0.0, 0.0),
    name: str = "<array>",
) -> GridMap:
    """A :class:`GridMap` from any array-like of 0/1 or bools (row 0 = first line)."""
    return GridMap(np.asarray(occupied).astype(bool), resolution, origin, True, name)


def world_to_cell(grid: GridMap, xy) -> np.ndarray:
    """World points [m] ``[..., 2]`` (x, y) -> int cells ``[..., 2]`` (row, col).

    Uses floor, so a point on a cell edge belongs to the cell with the larger index.
    No bounds check: see :func:`in_bounds` (points far outside, or NaN, give cells
    outside every map rather than an undefined integer cast).
    """
    xy = np.asarray(xy, dtype=float)
    ox, oy = grid.origin

    def index(v):
        v = np.floor(v)
        if not np.isfinite(v).all():
            v = np.nan_to_num(v, nan=-1.0, posinf=_FAR_CELL, neginf=-_FAR_CELL)
        return np.clip(v, -_FAR_CELL, _FAR_CELL).astype(np.int64)

    col = index((xy[..., 0] - ox) / grid.resolution)
    row = index((xy[..., 1] - oy) / grid.resolution)
    return np.stack([row, col], axis=-1)


_FAR_CELL = float(2**62)  # [cells] beyond any map, and exact in int64


def cell_to_world(grid: GridMap, cells) -> np.ndarray:
    """Cells ``[..., 2]`` (row, col) -> world xy [m] ``[..., 2]`` of their centres."""
    cells = np.asarray(cells, dtype=float)
    ox, oy = grid.origin
    x = ox + (cells[..., 1] + 0.5) * grid.resolution
    y = oy + (cells[..., 0] + 0.5) * grid.resolution
    return np.stack([x, y], axis=-1)


def in_bounds(grid: GridMap, cells) -> np.ndarray:
    """Bool ``[...]``: whether cells ``[..., 2]`` (row, col) lie inside the map."""
    cells = np.asarray(cells)
    r, c = cells[..., 0], cells[..., 1]
    return (r >= 0) & (r < grid.rows) & (c >= 0) & (c < grid.cols)


def is_free(grid: GridMap, cells) -> np.ndarray:
    """Bool ``[...]``: inside the map and not blocked."""
    cells = np.asarray(cells, dtype=np.int64)
    ok = in_bounds(grid, cells)
    r = np.where(ok, cells[..., 0], 0)
    c = np.where(ok, cells[..., 1], 0)
    return ok & ~grid.occupied[r, c]


def clearance_at(grid: GridMap, xy, reach: float) -> float:
    """Exact distance [m] from the world point ``xy`` to the nearest blocked square
    or the map border (negative outside the map, 0 inside a blocked cell), looked for
    within ``reach`` [m]: ``reach`` when nothing is nearer. Reads only the cells
    within ``reach`` of the point, so it costs nothing on a large map."""
    x, y = float(xy[0]), float(xy[1])
    x_min, x_max, y_min, y_max = grid.extent
    best = min(x - x_min, x_max - x, y - y_min, y_max - y, float(reach))
    if not best > 0:
        return best
    corners = [[x - best, y - best], [x + best, y + best]]
    (r0, c0), (r1, c1) = world_to_cell(grid, corners)
    r0, c0 = max(r0, 0), max(c0, 0)
    r1, c1 = min(r1, grid.rows - 1), min(c1, grid.cols - 1)
    rows, cols = np.nonzero(grid.occupied[r0 : r1 + 1, c0 : c1 + 1])
    if len(rows):
        ox, oy, res = grid.origin[0], grid.origin[1], grid.resolution
        left, bottom = ox + (cols + c0) * res, oy + (rows + r0) * res
        dx = np.maximum(np.maximum(left - x, x - left - res), 0.0)
        dy = np.maximum(np.maximum(bottom - y, y - bottom - res), 0.0)
        best = min(best, float(np.sqrt(dx * dx + dy * dy).min()))
    return best


def _square_nodes(cells: np.ndarray) -> np.ndarray:
    """Bool ``[2 rows + 1, 2 cols + 1]``: the nodes of the half-cell lattice (corners,
    edge midpoints and centres) that lie on a closed unit square of a ``True`` cell."""
    rows, cols = cells.shape
    nodes = np.zeros((2 * rows + 1, 2 * cols + 1), dtype=bool)
    for a in range(3):
        for b in range(3):
            nodes[a : a + 2 * rows : 2, b : b + 2 * cols : 2] |= cells
    return nodes


# the distances of the last few occupancies: a replanning robot's A* asks for the
# clearance of its map twice (its cost, and its key nodes' line of sight, in cells);
# a map larger than _SQUARES_CELLS is not kept (8 bytes a cell)
_SQUARES: OrderedDict = OrderedDict()
_SQUARES_KEPT = 4
_SQUARES_CELLS = 1 << 20


def remembered(store: OrderedDict, kept: int, cells: np.ndarray, compute):
    """``compute(cells)`` (an array, made read-only), remembered in ``store`` by the
    content of the bool array ``cells`` for the last ``kept`` occupancies asked for
    (least recently used dropped): a replanning robot asks again and again for
    what its map gives."""
    key = (cells.shape, hashlib.blake2b(np.packbits(cells).tobytes()).digest())
    got = store.get(key)
    if got is None:
        got = compute(cells)
        got.flags.writeable = False
        store[key] = got
        if len(store) > kept:
            store.popitem(last=False)
    else:
        store.move_to_end(key)
    return got


def _distance_to_squares(cells: np.ndarray) -> np.ndarray:
    """Exact Euclidean distance [cells] from every cell centre to the union of the
    closed unit squares of the ``True`` cells (0 at their own centres), float64,
    read-only: computed once for the last :data:`_SQUARES_KEPT` occupancies of at
    most :data:`_SQUARES_CELLS` cells (:func:`_squares_distance`)."""
    cells = np.asarray(cells, dtype=bool)
    if cells.size > _SQUARES_CELLS:
        return _squares_distance(cells)
    return remembered(_SQUARES, _SQUARES_KEPT, cells, _squares_distance)


def _squares_distance(cells: np.ndarray) -> np.ndarray:
    """:func:`_distance_to_squares`, computed.

    The nearest point of a union of grid squares to a cell centre is a square corner
    or, for a square in the same row or column, the midpoint of its near edge. Both
    are nodes of the half-cell lattice, so the feature transform of
    ``distance_transform_edt`` on that lattice (``[2 rows + 1, 2 cols + 1]``, the
    squares' nodes as zeros) is exact. Only the nearest node of each centre is
    kept (the distances are formed at the centres, a quarter of the lattice): the
    peak is about 40 bytes per cell (scipy's int64 copy of the lattice, then its
    int32 feature transform), not the 160 of its float64 distances on the lattice.
    """
    rows, cols = cells.shape
    free_nodes = _square_nodes(cells)
    np.logical_not(free_nodes, out=free_nodes)
    ft = ndimage.distance_transform_edt(
        free_nodes, return_distances=False, return_indices=True
    )
    del free_nodes
    d_row = ft[0, 1::2, 1::2] - (2 * np.arange(rows, dtype=np.int32) + 1)[:, None]
    d_col = ft[1, 1::2, 1::2] - (2 * np.arange(cols, dtype=np.int32) + 1)[None, :]
    del ft
    squared = np.square(d_row, dtype=np.float64)
    squared += np.square(d_col, dtype=np.float64)
    del d_row, d_col
    return np.sqrt(squared, out=squared) / 2.0


def inflate(grid: GridMap, radius: float) -> GridMap:
    """Block every free cell whose centre lies within ``radius`` [m] of an obstacle.

    A cell is blocked when its :func:`clearance_field` value (distance from its centre
    to the nearest blocked cell's edge, or the map border) is ``<= radius``, so a robot
    disc of that radius centred in any remaining free cell touches no blocked cell.
    ``radius <= 0`` returns the map unchanged.
    """
    if radius <= 0:
        return grid
    clear = clearance_field(grid)
    return grid.with_occupancy(grid.occupied | (clear <= radius))


def free_clearance(grid: GridMap) -> np.ndarray:
    """The clearance [m] of the free cells, float32 ``[rows, cols]``: for a free cell
    the exact Euclidean distance from its centre to the nearest point of a blocked
    cell's square or the map border (``>= res / 2``), 0 for a blocked cell.

    :func:`clearance_field` without the distances inside the obstacles: one
    distance transform instead of two, for the tests that read only its free cells
    (the sign, or a threshold above 0: a robot's configuration space, a route's
    line of sight)."""
    padded = np.pad(grid.occupied, 1, constant_values=True)  # outside is blocked
    return (_distance_to_squares(padded)[1:-1, 1:-1] * grid.resolution).astype(
        np.float32
    )


def clearance_field(grid: GridMap) -> np.ndarray:
    """Signed clearance [m] at each cell centre, float32 ``[rows, cols]``.

    For a free cell: the exact Euclidean distance from its centre to the nearest point
    of a blocked cell's square (the map border counts as blocked). For a blocked cell:
    minus the distance from its centre to the nearest point of a free cell's square.
    The field crosses zero on obstacle boundaries (+-res/2 at the centres either side of
    an edge), so bilinear interpolation between centres is continuous. A map with no
    free cell gets ``-(rows + cols) * res`` everywhere. Computed with
    ``scipy.ndimage.distance_transform_edt`` on the half-cell lattice
    (:func:`free_clearance` is its free cells alone).
    """
    res = grid.resolution
    occ = grid.occupied
    out = free_clearance(grid)
    if occ.all():  # no free square to measure to
        out[:] = -float(grid.rows + grid.cols) * res
    else:
        d_blocked = _distance_to_squares(~occ)[occ] * res
        out[occ] = -d_blocked.astype(np.float32)
    return out
