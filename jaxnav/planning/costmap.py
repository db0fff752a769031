"""The configuration space of a disc robot on a grid, and Nav2-style inflation costs.

A robot disc of radius ``clearance`` (robot radius + safety distance) centred at a
cell centre keeps the safety distance from every blocked square iff the exact
distance from that centre to the blocked squares
(:func:`jaxnav.maps.grid.clearance_field`) is ``>= clearance``: the same test the
DWA applies to its poses (``gap >= safety``), and the DWA's clearance field is exact
at every cell centre (:func:`jaxnav.maps.clearance.make_clearance_map`), so a route
through free configuration-space cells never asks the DWA for an inadmissible pose.

The inflation cost (Nav2's inflation layer) multiplies the length of every A* step
into a cell whose clearance is ``d`` [m]::

    1 + weight * exp(-decay * (d - clearance))     for d < radius,   1 beyond,

so routes keep away from walls where there is room and still pass gaps that are just
wide enough. ``weight = 0`` turns it off. Multipliers are >= 1, so the Euclidean
heuristic stays admissible.

Dynamic discs seen by a mission (when it replans) are obstacles too: a cell is
blocked when its centre is closer than ``clearance`` to a disc's edge, and so is
every A* step whose segment comes that close (:func:`disc_step_mask`: a disc,
unlike a blocked square, can sit between two free centres); the clearance ``d`` of
the inflation cost is the smaller of the two.

Starts and goals inside the inflated zone (closer than ``clearance`` to a wall or a
disc, in a free cell) are not refused: the free cells around them out to the nearest
unblocked cell are opened at :data:`ESCAPE_COST` times the step length, so the route
leaves the zone by the shortest way (:func:`escape_cells`).

NumPy only (no jax).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from jaxnav.maps.grid import GridMap, clearance_field, free_clearance

__all__ = [
    "Inflation",
    "ESCAPE_COST",
    "cached_clearance",
    "disc_clearance",
    "clearance_with",
    "blocked_cells",
    "escape_cells",
    "disc_step_mask",
    "step_costs",
]

ESCAPE_COST = 10.0  # step-length multiplier inside the inflated zone near an endpoint

_FIELDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_DISC_FIELDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Inflation:
    """Nav2-style inflation cost (see the module docstring); hashable config.

    Attributes:
        weight: extra cost at the edge of the configuration-space obstacle, relative
            to the step length (0: off).
        decay: [1/m] exponential decay with the clearance beyond ``clearance``
            (Nav2's ``cost_scaling_factor``).
        radius: [m] clearance at and beyond which the extra cost is 0 (Nav2's
            ``inflation_radius``).
    """

    weight: float = 0.0
    decay: float = 3.0
    radius: float = 1.0

    def __post_init__(self):
        for name in ("weight", "decay", "radius"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"Inflation.{name} must be finite and >= 0, got {v!r}")

    @property
    def enabled(self) -> bool:
        return self.weight > 0 and self.radius > 0


def cached_clearance(grid: GridMap) -> np.ndarray:
    """The clearance [m] of the free cells, 0 in the blocked ones
    (:func:`jaxnav.maps.grid.free_clearance`: every test here reads its sign or a
    threshold above 0), computed once per (read-only) grid object."""
    field = _FIELDS.get(grid)
    if field is None:
        field = free_clearance(grid)
        field.setflags(write=False)
        _FIELDS[grid] = field
    return field


def disc_clearance(grid: GridMap, discs) -> np.ndarray | None:
    """Float ``[rows, cols]``: distance [m] from each cell centre to the nearest
    disc edge of ``discs`` (``(x, y, r)`` [m] each), read-only, or ``None``
    without discs."""
    if not len(discs):
        return None
    # one query reads it for its blocked cells, escape cells and step costs: the
    # last discs' field of each grid is kept (read-only)
    key = np.asarray(discs, dtype=np.float64).tobytes()
    last = _DISC_FIELDS.get(grid)
    if last is not None and last[0] == key:
        return last[1]
    res, (ox, oy) = grid.resolution, grid.origin
    x = ox + (np.arange(grid.cols) + 0.5) * res
    y = oy + (np.arange(grid.rows) + 0.5) * res
    out = np.full(grid.shape, np.inf)
    for dx, dy, r in discs:
        d = np.hypot(x[None, :] - dx, y[:, None] - dy) - r
        out = np.minimum(out, d)
    out.setflags(write=False)
    _DISC_FIELDS[grid] = (key, out)
    return out


def clearance_with(grid: GridMap, discs=(), signed: bool = False) -> np.ndarray:
    """[m] clearance of each cell centre to the map and to ``discs``
    (:func:`cached_clearance`: 0 in a blocked cell, or less inside a disc; with
    ``signed``, :func:`jaxnav.maps.grid.clearance_field`: minus the depth inside
    a blocked cell, not remembered)."""
    field = clearance_field(grid) if signed else cached_clearance(grid)
    near = disc_clearance(grid, discs)
    return field if near is None else np.minimum(field, near)


def blocked_cells(grid: GridMap, clearance: float, discs=()) -> np.ndarray:
    """Bool ``[rows, cols]``: the blocked cells and the cells whose centre is closer
    than ``clearance`` [m] to a blocked square, the map border or a disc edge of
    ``discs`` (``(x, y, r)`` [m])."""
    near = disc_clearance(grid, discs)
    out = grid.occupied
    if clearance > 0:
        out = out | (cached_clearance(grid) < clearance)
    if near is not None:
        out = out | (near < clearance)
    return out


def escape_cells(grid: GridMap, blocked: np.ndarray, cells, discs=()) -> np.ndarray:
    """Bool ``[rows, cols]``: for each endpoint ``(row, col)`` of ``cells`` that is
    blocked in ``blocked`` but free in the map (inside the inflated zone), the cells
    that ``blocked`` blocks within one cell beyond the nearest unblocked cell and
    whose centre is outside every square and disc, so that a route can leave the
    zone by the shortest way (and not, say, pass a gap too narrow elsewhere)."""
    out = np.zeros(grid.shape, bool)
    if blocked.all():
        return out
    to_free = None  # [cells] from every cell to the nearest unblocked one
    rr, cc = np.ogrid[: grid.rows, : grid.cols]
    for r, c in cells:
        r, c = int(r), int(c)
        inside = 0 <= r < grid.rows and 0 <= c < grid.cols
        if inside and blocked[r, c] and not grid.occupied[r, c]:
            if to_free is None:  # only for an endpoint in the zone
                to_free = ndimage.distance_transform_edt(blocked)
            reach = to_free[r, c] + 1.0
            out |= ((rr - r) ** 2 + (cc - c) ** 2 <= reach * reach) & ~grid.occupied
    if not out.any():  # no endpoint in the zone (most queries)
        return out
    return out & blocked & (clearance_with(grid, discs) > 0)


def disc_step_mask(grid: GridMap, clearance: float, discs, directions) -> np.ndarray:
    """uint8 ``[rows, cols]``: bit ``k`` set where the step from a cell centre in
    direction ``directions[k]`` (``(d_row, d_col)``) passes closer than
    ``clearance`` [m] to the edge of a disc ``(x, y, r)`` [m] and closer than its
    start is (a step away from a disc, out of its zone, stays; exact
    segment-to-centre distance; only cells near a disc are tested)."""
    out = np.zeros(grid.shape, np.uint8)
    res, (ox, oy) = grid.resolution, grid.origin
    # the directions on a leading axis: one array expression per disc, not one per
    # direction (each cell's arithmetic is the same)
    step = np.asarray(directions, dtype=float).reshape(-1, 2)
    dr, dc = step[:, 0, None, None], step[:, 1, None, None]
    den = dr * dr + dc * dc
    bits = (np.uint8(1) << np.arange(len(step), dtype=np.uint8))[:, None, None]
    for x, y, r in discs:
        reach = (r + clearance) / res + 1.5  # [cells] the steps that can come close
        c = (x - ox) / res - 0.5  # the disc centre in centre coordinates
        q = (y - oy) / res - 0.5
        c0, c1 = max(int(c - reach), 0), min(int(c + reach) + 1, grid.cols - 1)
        r0, r1 = max(int(q - reach), 0), min(int(q + reach) + 1, grid.rows - 1)
        if c0 > c1 or r0 > r1:
            continue
        rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1].astype(float)
        limit = (r + clearance) / res
        d0 = np.hypot(cc - c, rr - q)  # at the start of each step
        t = np.minimum(np.maximum(((c - cc) * dc + (q - rr) * dr) / den, 0.0), 1.0)
        d = np.hypot(cc + t * dc - c, rr + t * dr - q)  # [k, h, w]
        cut = (d < limit) & (d < d0 - 1e-9)
        out[r0 : r1 + 1, c0 : c1 + 1] |= np.bitwise_or.reduce(cut * bits, axis=0)
    return out


def step_costs(
    grid: GridMap, clearance: float, inflation: Inflation, escape=None, discs=()
) -> np.ndarray | None:
    """Float ``[rows, cols]``: the multiplier of the length of a step into each cell
    (module docstring), or ``None`` when every multiplier is 1.

    Args:
        grid: the map.
        clearance: [m] robot radius + safety.
        inflation: the cost's shape.
        escape: bool ``[rows, cols]`` cells opened around endpoints
            (:func:`escape_cells`), charged :data:`ESCAPE_COST`.
        discs: ``(x, y, r)`` [m] discs that count as obstacles.
    """
    if not inflation.enabled and (escape is None or not escape.any()):
        return None
    cost = np.ones(grid.shape)
    if inflation.enabled:
        d = clearance_with(grid, discs).astype(np.float64)
        excess = np.maximum(d - clearance, 0.0)
        extra = inflation.weight * np.exp(-inflation.decay * excess)
        cost += np.where(d < inflation.radius, extra, 0.0)
    if escape is not None:
        cost[escape] = ESCAPE_COST
    return cost
