"""Key nodes of a cell path (collinear removal, line-of-sight pruning with exact
segment tests) and :func:`pad_key_nodes`, the one object that crosses to JAX.

Geometry is in cell units: cell ``(row r, col c)`` is the closed square
``[c, c+1] x [r, r+1]`` in (x, y), and a path vertex is a cell centre
``(c + 0.5, r + 0.5)``. :func:`segment_free` is exact and conservative: a segment is
blocked iff the closed segment meets the closed square of a blocked cell (so touching
a blocked corner, or passing through the corner shared by two diagonally adjacent
blocked cells, is blocked) or an endpoint lies outside the map. Every legal A* step (no
corner cutting) is free under this test, so line-of-sight pruning can always fall back
to consecutive path vertices. :func:`segment_clearance` is the exact distance from a
segment to the blocked squares (and the map border), for line of sight with a margin
(the robot disc: radius + safety).

NumPy only: :func:`pad_key_nodes` returns NumPy arrays in the
:class:`~jaxnav.types.KeyNodes` pytree.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from jaxnav.maps.grid import GridMap, free_clearance, make_grid, remembered
from jaxnav.planning.geometry import drop_repeats, turning_points
from jaxnav.types import KeyNodes

__all__ = [
    "remove_collinear",
    "segment_free",
    "segment_clearance",
    "los_prune",
    "extract_key_nodes",
    "pad_key_nodes",
]


def _as_cells(cells) -> np.ndarray:
    cells = np.asarray(cells)
    if cells.ndim != 2 or cells.shape[1] != 2:
        raise ValueError(f"cells must have shape [n, 2], got {cells.shape}")
    return cells.astype(np.int64)


def remove_collinear(cells) -> np.ndarray:
    """The path's endpoints and turning vertices, int ``[k, 2]`` (row, col)."""
    cells = drop_repeats(_as_cells(cells))
    if len(cells) < 3:
        return cells.copy()
    idx = np.concatenate([[0], turning_points(cells), [len(cells) - 1]])
    return cells[idx]


_WITNESS_REACH = 3.0  # [cells] sampled from each end by the line-of-sight pre-filter
_WITNESS_S = np.arange(0.5, _WITNESS_REACH + 0.25, 0.5)[None, :]  # [1, n_s] [cells]
_WITNESS_T = np.linspace(0.0, 1.0, 18)[None, 1:-1]  # [1, 16] evenly along the segment
_NEAR_S = _WITNESS_S[:, :3]  # [1, 3] the first pass: 0.5, 1, 1.5 cells from the start


class _Blocked:
    """Flat blocked mask for fast repeated exact segment tests."""

    def __init__(self, occupied: np.ndarray):
        occ = np.asarray(occupied, dtype=bool)
        if occ.ndim != 2:
            raise ValueError(f"occupied must be 2-D, got shape {occ.shape}")
        self.rows, self.cols = occ.shape
        self.flat = occ.tobytes()

    def free(self, p0, p1) -> bool:
        """Exact closed-segment test between the centres of cells p0, p1 (row, col)."""
        rows, cols, flat = self.rows, self.cols, self.flat
        r0, c0 = int(p0[0]), int(p0[1])
        r1, c1 = int(p1[0]), int(p1[1])
        inside = 0 <= r0 < rows and 0 <= r1 < rows and 0 <= c0 < cols and 0 <= c1 < cols
        if not inside:
            return False
        if c0 == c1:  # vertical: the cells of one column
            step = 1 if r1 >= r0 else -1
            return not any(flat[r * cols + c0] for r in range(r0, r1 + step, step))
        # Doubled coordinates: centres are odd integers, cell edges even ones.
        x0, y0, x1, y1 = 2 * c0 + 1, 2 * r0 + 1, 2 * c1 + 1, 2 * r1 + 1
        dx, dy = x1 - x0, y1 - y0
        if dx < 0:  # walk from p0 either way; keep the algebra for dx > 0
            x0, y0, dx, dy = x1, y1, -dx, -dy
            cols_order = range(c0, c1 - 1, -1)
        else:
            cols_order = range(c0, c1 + 1)
        hi_x = x0 + dx
        den = 2 * dx
        for k in cols_order:
            xa = max(2 * k, x0)
            xb = min(2 * k + 2, hi_x)
            # y = y0 + (x - x0) dy / dx; numerators over dx
            na = y0 * dx + (xa - x0) * dy
            nb = y0 * dx + (xb - x0) * dy
            nlo, nhi = (na, nb) if na <= nb else (nb, na)
            # rows r with 2r <= y_hi and 2r + 2 >= y_lo
            r_lo = -((-nlo) // den) - 1
            r_hi = nhi // den
            for r in range(max(r_lo, 0), min(r_hi, rows - 1) + 1):
                if flat[r * cols + k]:
                    return False
        return True


_CENTRES: OrderedDict = OrderedDict()  # occupancy digest -> clearance [cells]
_CENTRES_KEPT = 8  # maps: replanning asks again and again for the same one


def _centre_clearance(occ: np.ndarray) -> np.ndarray:
    """Exact clearance [cells] at the free cell centres of ``occ``, 0 at the blocked
    ones (float64, read-only; a sample in a blocked cell is too close at any margin
    above 0), computed once per occupancy (a replanning mission's static map)."""
    def field(o):
        return free_clearance(make_grid(o)).astype(float)

    return remembered(_CENTRES, _CENTRES_KEPT, occ, field)


class _Squares:
    """The blocked squares of a map that can be nearest to a free point (those with a
    free 4-neighbour) and discs, for exact segment-to-obstacle distances in cell
    units."""

    def __init__(self, occupied: np.ndarray, discs=()):
        occ = np.asarray(occupied, dtype=bool)
        self.discs = np.asarray(discs, dtype=float).reshape(-1, 3)  # x, y, r
        self.rows, self.cols = occ.shape
        # a blocked square whose 4 neighbours are blocked is covered by theirs
        pad = np.pad(occ, 1, constant_values=True)
        inner = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        # their cells (lower-left corners x = col, y = row); a segment's are those
        # of a window of this mask
        self.edge = occ & ~inner
        # the sound line-of-sight pre-filter: exact clearance [cells] at the centres
        self.centre = _centre_clearance(occ)
        if len(self.discs):
            xc = np.arange(self.cols) + 0.5
            yc = np.arange(self.rows) + 0.5
            for x, y, r in self.discs:
                d = np.hypot(xc[None, :] - x, yc[:, None] - y) - r
                self.centre = np.minimum(self.centre, d)

    def clearance(self, a, b, reach: float) -> float:
        """Exact distance [cells] from the segment ``a -> b`` ((x, y) in cells) to the
        blocked squares and the map border, or any value ``>= reach`` when it is at
        least ``reach``."""
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        # the border is linear along the segment: nearest at an end
        border = min(ax, ay, b[0], b[1], self.cols - ax, self.cols - b[0])
        border = min(border, self.rows - ay, self.rows - b[1])
        if len(self.discs):  # discs: distance from their centres, less the radius
            den = max(dx * dx + dy * dy, 1e-300)
            cx, cy, r = self.discs.T
            t = ((cx - ax) * dx + (cy - ay) * dy) / den
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            gap = np.hypot(ax + t * dx - cx, ay + t * dy - cy) - r
            border = min(border, float(gap.min()))
        # squares within reach of the segment's bounding box: x0 in [lo_x, hi_x],
        # y0 in [lo_y, hi_y]
        c0 = max(math.ceil(min(ax, b[0]) - reach - 1.0), 0)
        c1 = min(math.floor(max(ax, b[0]) + reach), self.cols - 1)
        r0 = max(math.ceil(min(ay, b[1]) - reach - 1.0), 0)
        r1 = min(math.floor(max(ay, b[1]) + reach), self.rows - 1)
        if c0 > c1 or r0 > r1:
            return border
        rs, cs = np.nonzero(self.edge[r0 : r1 + 1, c0 : c1 + 1])
        if not len(rs):
            return border
        x0, y0 = (cs + c0).astype(float)[:, None], (rs + r0).astype(float)[:, None]
        x1, y1 = x0 + 1.0, y0 + 1.0
        # dist(a + t d, square) is convex in t and, piecewise, 0, a squared linear
        # function or the squared distance to a corner: its minimum over [0, 1] is at
        # an end, where x(t) or y(t) crosses an edge line, or at a corner's projection
        # (each square's edges and corners on a trailing axis)
        ex, ey = np.hstack([x0, x1]), np.hstack([y0, y1])
        cand = [np.zeros_like(x0), np.ones_like(x0)]
        den = dx * dx + dy * dy
        if dx != 0.0:
            cand.append((ex - ax) / dx)
        if den > 0.0:
            corner = ((ex - ax) * dx)[:, :, None] + ((ey - ay) * dy)[:, None, :]
            cand.append(corner.reshape(-1, 4) / den)
        if dy != 0.0:
            cand.append((ey - ay) / dy)
        t = np.minimum(np.maximum(np.hstack(cand), 0.0), 1.0)
        px, py = ax + t * dx, ay + t * dy
        ox = np.maximum(np.maximum(x0 - px, px - x1), 0.0)
        oy = np.maximum(np.maximum(y0 - py, py - y1), 0.0)
        return min(border, float(np.sqrt(np.min(ox * ox + oy * oy))))

    def witness_blocked(self, p0, p1, margin: float) -> np.ndarray:
        """Sound rejection of segments ``p0 -> p1[j]`` at ``margin`` [cells]: True
        where a sample point ``p`` has ``clearance(centre of its cell) + |p - centre|
        < margin`` (clearance is 1-Lipschitz, so ``p`` is too close). False proves
        nothing."""
        d = p1 - p0
        t = _WITNESS_T[0][None, :]
        x = p0[0] + t * d[:, :1]
        y = p0[1] + t * d[:, 1:]
        c = np.clip(x.astype(np.int64), 0, self.cols - 1)
        r = np.clip(y.astype(np.int64), 0, self.rows - 1)
        off = np.hypot(x - (c + 0.5), y - (r + 0.5))
        return (self.centre[r, c] + off < margin).any(axis=1)


def segment_clearance(occupied, p0, p1, discs=()) -> float:
    """Exact distance [cells] from the segment between the centres of cells ``p0``
    and ``p1`` (``(row, col)``) to the blocked squares, the map border and the edges
    of ``discs`` (``(x, y, r)`` in cells; 0 when it touches a square). Independent
    of :func:`segment_free`, which is the exact test at margin 0 in integer
    arithmetic."""
    sq = _Squares(occupied, discs)
    a = (p0[1] + 0.5, p0[0] + 0.5)
    b = (p1[1] + 0.5, p1[0] + 0.5)
    return sq.clearance(a, b, reach=float(sq.rows + sq.cols))


def segment_free(occupied, p0, p1) -> bool:
    """Whether the segment between the centres of cells ``p0`` and ``p1`` is free.

    Args:
        occupied: bool ``[rows, cols]``, ``True`` blocked.
        p0: ``(row, col)`` of one end.
        p1: ``(row, col)`` of the other end.

    Returns:
        ``False`` iff the closed segment meets the closed square of a blocked cell or
        an endpoint is outside the map (exact integer arithmetic, no sampling).
    """
    return _Blocked(occupied).free(p0, p1)


def los_prune(occupied, cells, margin: float = 0.0, discs=()) -> np.ndarray:
    """Greedy line-of-sight pruning of a vertex path.

    From the current key node Q_i, the next key node is the farthest later vertex Q_x
    whose segment from Q_i is free: it touches no blocked square
    (:func:`segment_free`) or, with ``margin > 0``, it keeps a distance of at least
    ``margin`` from every blocked square and the map border
    (:func:`segment_clearance`). If none is, the next vertex is kept anyway (so a
    path that itself comes closer, e.g. near a start inside the inflated zone, is
    returned unchanged there). Repeats from Q_x until the goal.

    Args:
        occupied: bool ``[rows, cols]``.
        cells: int ``[n, 2]`` (row, col) path vertices.
        margin: [cells] clearance the segments keep (0: the exact touching test).
        discs: ``(x, y, r)`` discs [cells] the segments keep ``margin`` from too
            (with ``margin > 0``).

    Returns:
        int ``[k, 2]`` key nodes, a subsequence of ``cells`` with the same endpoints.
    """
    cells = drop_repeats(_as_cells(cells))
    n = len(cells)
    if n < 3:
        return cells.copy()
    occ = np.asarray(occupied, dtype=bool)
    centres = cells[:, ::-1] + 0.5  # (x, y) [cells]
    if margin > 0:
        squares = _Squares(occ, discs)

        def test(i, j):
            return squares.clearance(centres[i], centres[j], margin) >= margin

        def reject(i, cand):
            return squares.witness_blocked(centres[i], centres[cand], margin)
    else:
        free = _Blocked(occ).free
        pts = cells.tolist()

        def test(i, j):
            return free(pts[i], pts[j])

        def reject(i, cand):
            # first the 3 half-cell samples next to Q_i, then all of them
            out = _witness_blocked(occ, centres[i], centres[cand], _NEAR_S)
            rest = ~out
            out[rest] = _witness_blocked(occ, centres[i], centres[cand[rest]])
            return out

    keep = [0]
    i = 0
    while i < n - 1:
        nxt = i + 1
        cand = np.arange(n - 1, i + 1, -1)  # farthest first
        if len(cand):
            cand = cand[~reject(i, cand)]
        for j in cand.tolist():
            if test(i, j):
                nxt = j
                break
        keep.append(nxt)
        i = nxt
    return cells[keep]


def _witness_blocked(occ: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                     near=None) -> np.ndarray:  # fmt: skip
    """Cheap sound rejection: bool ``[m]``, True where a sample point of segment
    p0 -> p1[j] (every half cell up to ``_WITNESS_REACH`` from either end, and 16
    evenly spread ones; or, with ``near``, only the points at those distances from
    p0) lies in a blocked cell, which proves the segment blocked. False proves
    nothing."""
    d = p1 - p0  # [m, 2]
    length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])[:, None]  # [m, 1]
    if near is not None:
        t = np.minimum(near / length, 1.0)
    else:
        t = np.minimum(_WITNESS_S / length, 1.0)  # [m, n_s]
        spread = np.broadcast_to(_WITNESS_T, (len(d), _WITNESS_T.shape[1]))
        t = np.concatenate([t, 1.0 - t, spread], axis=1)  # near p0, near p1, spread
    r = (p0[1] + t * d[:, 1:]).astype(np.int64)  # coordinates >= 0: trunc = floor
    c = (p0[0] + t * d[:, :1]).astype(np.int64)
    return occ[r, c].any(axis=1)


def extract_key_nodes(grid: GridMap, cells, margin: float = 0.0, discs=()):
    """Key nodes of a cell path: collinear removal, then :func:`los_prune`.

    Args:
        grid: the map.
        cells: int ``[n, 2]`` (row, col) cell path.
        margin: clearance [m] every key-node segment keeps from the blocked squares
            (exact, :func:`segment_clearance`; 0: segments may not touch them).
        discs: ``(x, y, r)`` [m] discs the segments keep ``margin`` from too.

    Returns:
        int ``[k, 2]`` key cells, first = start, last = goal.
    """
    res, (ox, oy) = grid.resolution, grid.origin
    in_cells = [((x - ox) / res, (y - oy) / res, r / res) for x, y, r in discs]
    return los_prune(
        grid.occupied, remove_collinear(cells), margin / res, in_cells
    )


def pad_key_nodes(xy, max_nodes: int) -> KeyNodes:
    """Pad key nodes [m] to a fixed count for the JAX side.

    Args:
        xy: float ``[k, 2]`` key nodes in world metres, ``1 <= k <= max_nodes``.
        max_nodes: the padded length (``DWAConfig``-style static size).

    Returns:
        :class:`KeyNodes` with ``xy`` float32 ``[max_nodes, 2]`` (the last node
        repeated) and ``n_valid`` int32 ``= k``.
    """
    xy = np.asarray(xy, dtype=np.float32)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise ValueError(f"key nodes must have shape [k >= 1, 2], got {xy.shape}")
    if len(xy) > max_nodes:
        raise ValueError(
            f"{len(xy)} key nodes do not fit max_nodes={max_nodes}; raise max_nodes"
        )
    pad = np.repeat(xy[-1:], max_nodes - len(xy), axis=0)
    return KeyNodes(xy=np.concatenate([xy, pad]), n_valid=np.int32(len(xy)))
