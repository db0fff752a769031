"""The robot's own map, built from its scans, and the local clearance field its DWA
reads (JAX, one robot).

The map is an :class:`~jaxnav.types.OccupancyGrid` at the world map's resolution
(one byte per cell, the world's ring of border cells included, as the robot knows
its map's extent): every cell starts :data:`~jaxnav.maps.occupancy.UNKNOWN`.
:func:`update` applies one scan the way costmap_2d's obstacle layer does, clearing
first, then marking:

* **clearing**: a cell whose centre lies within ``clear_range`` of the sensor is
  marked :data:`~jaxnav.maps.occupancy.FREE` when a beam passes through it, i.e. the
  beam nearest its centre's bearing passes within half a cell of the centre and its
  reading lies beyond the centre (a beam with no return clears to ``clear_range``).
  The beams are much denser than the cells where this matters (720 beams over 270
  degrees are 2 cm apart at 3 m), so this is costmap_2d's ray tracing at the grid's
  resolution, computed for the cells of a window around the robot instead of along
  each beam. A disc that moves on thus leaves no trail: the beams that pass where it
  was clear its cells.
* **marking**: a return within ``mark_range`` marks the cell it falls in:
  :data:`~jaxnav.maps.occupancy.OCCUPIED` for a return off the grid,
  :data:`~jaxnav.maps.occupancy.DISC` for one off a disc (the return is matched to
  the object it came from, :mod:`jaxnav.sense.tracks`). A return off the grid of
  an ideal sensor (no noise or dropout) lies on the edge of the cell it hit and
  marks that one. Any other (its reported range) is first pushed
  :data:`MARK_SIGMAS` noise sigmas along its beam, at most half a cell: what it hit
  bounds the cell beyond, and a reading that noise has shortened would else mark the
  free cell before it. And it marks no cell that the same scan saw through: either
  beam beside the bearing of the cell's centre passes within half a cell of it and
  reads beyond it (where the sensor drops beams, a beam with a return, or both: one
  without may have dropped out, both seldom do). A true wall cell never is seen
  through, as its beams stop before its centre. So noise moves a mark by a cell at
  most, and only out of the scan's view (near a cell's corner the push can cross
  into the cell beside), or where beams have dropped out.

:func:`local_clearance` is the static-obstacle field the robot's DWA, admissibility,
braking, escape buffer and recovery checks read in place of the true map's: a
:class:`~jaxnav.types.ClearanceMap` over a window of ``window`` map cells around the
robot, at the true field's resolution, whose value at each field-cell centre is the
exact distance to the nearest :data:`~jaxnav.maps.occupancy.OCCUPIED` or
``BORDER`` cell of the robot's map (unknown cells count as free, as navfn's
``allow_unknown`` plans through them; disc cells are left to the discs' tracks), and
``cap`` where that is farther (a truncated Euclidean distance transform, in two
separable passes). Beyond the window it reads ``cap``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax

from jaxnav.control.clearance import materialize
from jaxnav.control.costs import abs_angle
from jaxnav.maps.occupancy import BORDER, DISC, FREE, OCCUPIED, UNKNOWN
from jaxnav.sense.lidar import FAR, GRID, NONE, Reading, beam_angles
from jaxnav.types import ClearanceMap, SensorConfig, SensorParams

__all__ = [
    "MARK_SIGMAS",
    "initial_map",
    "window_origin",
    "update",
    "local_clearance",
]

MARK_SIGMAS = 3.0  # a return marks the cell this many noise sigmas beyond it
_BIG = 1e9  # squared distance [field cells^2] of no occupied cell in reach
_TWO_PI = 2.0 * jnp.pi


def initial_map(world_cells):
    """uint8 [rows, cols]: the robot's map before its first scan: it knows its map's
    extent (the world's :data:`~jaxnav.maps.occupancy.BORDER` cells) and nothing
    inside it (:data:`~jaxnav.maps.occupancy.UNKNOWN`)."""
    return jnp.where(world_cells == BORDER, jnp.uint8(BORDER), jnp.uint8(UNKNOWN))


def window_origin(cells_shape, xy, grid_origin, resolution, size: int):
    """int32 ``(row, col)`` of the first cell of the ``size x size`` window centred
    on the cell of ``xy`` [m], kept inside the grid (as ``lax.dynamic_slice``
    keeps it)."""
    rows, cols = cells_shape
    col = jnp.floor((xy[0] - grid_origin[0]) / resolution).astype(jnp.int32)
    row = jnp.floor((xy[1] - grid_origin[1]) / resolution).astype(jnp.int32)
    r0 = jnp.clip(row - size // 2, 0, rows - size)
    c0 = jnp.clip(col - size // 2, 0, cols - size)
    return r0, c0


def update(
    cells,
    origin,
    resolution,
    pose,
    reading: Reading,
    params: SensorParams,
    cfg: SensorConfig,
):
    """The robot's map after one scan (module docstring).

    Args:
        cells: uint8 [rows, cols] the robot's map (rows and cols at least
            ``cfg.window``).
        origin: f32[2] [m] world corner of cell (0, 0); resolution: [m/cell].
        pose: f32[3] the sensor pose (the robot's) at the scan.
        reading: the scan (:func:`jaxnav.sense.lidar.measure`), beams at
            :func:`~jaxnav.sense.lidar.beam_angles` of ``pose[2]`` and
            ``params.fov``.
        params: the sensor (``fov``, ``mark_range``, ``clear_range``).
        cfg: static (``beams``, ``window``).

    Returns:
        uint8 [rows, cols]: the updated map (only the window around the robot
        changes; it holds every cell within ``clear_range`` and ``mark_range``).
    """
    size = cfg.window
    r0, c0 = window_origin(cells.shape, pose[:2], origin, resolution, size)
    block = lax.dynamic_slice(cells, (r0, c0), (size, size))
    # clearing, per cell of the window
    k = jnp.arange(size, dtype=jnp.float32)
    cx = origin[0] + (c0.astype(jnp.float32) + k + 0.5) * resolution - pose[0]
    cy = origin[1] + (r0.astype(jnp.float32) + k + 0.5) * resolution - pose[1]
    dx = jnp.broadcast_to(cx[None, :], (size, size))  # [row, col]
    dy = jnp.broadcast_to(cy[:, None], (size, size))
    dist = jnp.sqrt(dx * dx + dy * dy)
    bearing = _atan2(dy, dx) - pose[2]
    bearing = bearing - _TWO_PI * jnp.round(bearing / _TWO_PI)  # [rad] from the heading
    n = cfg.beams
    spacing = params.fov / max(n - 1, 1)

    def passes(beam):
        """Whether beam ``beam`` (f32 indices) crosses each centre's disc of half a
        cell and reads beyond it, and whether it returned at all (a reading too
        close reads 0: never beyond a centre)."""
        off = jnp.abs(bearing - (beam * spacing - 0.5 * params.fov))
        r_k = reading.range[beam.astype(jnp.int32)]
        return (off * dist <= 0.5 * resolution) & (r_k > dist), r_k < FAR

    # the two beams beside each centre's bearing; the nearest is one of them
    pos = (bearing + 0.5 * params.fov) / spacing
    lo = jnp.clip(jnp.floor(pos), 0, n - 1)
    hi = jnp.minimum(lo + 1, n - 1)
    ok, returned = zip(passes(lo), passes(hi), strict=True)
    b = jnp.round(pos)
    in_fov = (b >= 0) & (b <= n - 1) if n > 1 else jnp.abs(bearing) < 1e-6
    # the beam nearest the bearing
    through = jnp.where(jnp.clip(b, 0, n - 1) == lo, ok[0], ok[1])
    clear = in_fov & through & (dist <= params.clear_range)
    block = jnp.where(clear & (block != BORDER), jnp.uint8(FREE), block)
    # seen through (what a noisy return may not mark): by either beam beside the
    # centre's bearing; where the sensor drops beams, by one with a return or by
    # both (one without a return may have dropped out; both, seldom)
    seen = (ok[0] & returned[0]) | (ok[1] & returned[1]) | (ok[0] & ok[1])
    seen = seen | ((params.dropout <= 0.0) & (ok[0] | ok[1]))
    seen = seen & in_fov & (dist <= params.clear_range)
    # marking, per beam: a noise-free return off the grid marks the cell the cast
    # entered (its point lies on that cell's edge); any other the cell its point
    # falls in once pushed MARK_SIGMAS noise sigmas (at most half a cell) along its
    # beam: what it hit lies at the edge of that cell, and a reading that noise has
    # shortened would else mark the free cell before it
    angles = beam_angles(pose[2], params.fov, n)
    push = jnp.minimum(MARK_SIGMAS * params.noise, 0.5 * resolution)
    r = reading.range + jnp.maximum(push, 1e-4 * resolution)
    px = pose[0] + r * jnp.cos(angles)
    py = pose[1] + r * jnp.sin(angles)
    mc = jnp.floor((px - origin[0]) / resolution).astype(jnp.int32)
    mr = jnp.floor((py - origin[1]) / resolution).astype(jnp.int32)
    cols = cells.shape[1]
    exact = reading.cell >= 0
    mc = jnp.where(exact, reading.cell % cols, mc) - c0
    mr = jnp.where(exact, reading.cell // cols, mr) - r0
    mark = (reading.kind != NONE) & (reading.range <= params.mark_range)
    mark = mark & (reading.range < FAR) & (mc >= 0) & (mc < size)
    mark = mark & (mr >= 0) & (mr < size)
    # a noisy return off the grid does not mark a cell this scan saw through (a
    # true wall cell never is: its beam stops before its centre)
    seen_through = seen.reshape(-1)[jnp.clip(mr * size + mc, 0, size * size - 1)]
    mark = mark & ~((reading.kind == GRID) & ~exact & seen_through)
    value = jnp.where(reading.kind == GRID, OCCUPIED, DISC).astype(jnp.uint8)
    flat = jnp.where(mark, mr * size + mc, size * size)  # masked: dropped
    # a mark never lowers a cell (BORDER > OCCUPIED > DISC > FREE): a disc's return
    # in a wall cell leaves it a wall
    block = block.reshape(-1).at[flat].max(value, mode="drop").reshape(size, size)
    return lax.dynamic_update_slice(cells, block, (r0, c0))


def _atan2(y, x):
    """``atan2(y, x)`` in (-pi, pi] from :func:`jaxnav.control.costs.abs_angle` (a
    polynomial XLA:CPU vectorises; jnp.arctan2 is scalar code there)."""
    a = abs_angle(y, x)
    return jnp.where(y < 0, -a, a)


def local_clearance(cells, origin, resolution, xy, cfg: SensorConfig) -> ClearanceMap:
    """The robot's static-obstacle field around ``xy`` (module docstring).

    Args:
        cells: uint8 [rows, cols] the robot's map (at least ``cfg.block`` cells
            along each axis).
        origin: f32[2] [m]; resolution: [m/cell] of the map.
        xy: f32[2] [m] the robot's position.
        cfg: static (``window``, ``subdivision``, ``cap``).

    Returns:
        A :class:`~jaxnav.types.ClearanceMap` of ``window * subdivision + 2`` field
        cells a side (a ring of ``cap`` around the window), resolution
        ``resolution / subdivision``.
    """
    f = cfg.subdivision
    k, m, size = cfg.stencil, cfg.margin, cfg.block
    r0, c0 = window_origin(cells.shape, xy, origin, resolution, size)
    block = lax.dynamic_slice(cells, (r0, c0), (size, size)) >= OCCUPIED
    if f > 1:
        block = jnp.repeat(jnp.repeat(block, f, axis=0), f, axis=1)
    h = resolution / f
    # squared box distance [field cells^2] from a centre to the square k cells away
    a2 = [max(abs(d) - 0.5, 0.0) ** 2 for d in range(-k, k + 1)]
    side = size * f
    inner = side - 2 * k
    big = jnp.float32(_BIG)
    g = jnp.full((inner, side), big)  # pass 1, along the rows
    for i, d2 in enumerate(a2):
        g = jnp.minimum(g, jnp.where(block[i : i + inner, :], d2, big))
    g = materialize(g)  # once: every entry is read by 2 k + 1 of the second pass
    d2_min = jnp.full((inner, inner), big)  # pass 2, along the columns
    for j, d2 in enumerate(a2):
        d2_min = jnp.minimum(d2_min, g[:, j : j + inner] + d2)
    cap = jnp.float32(cfg.cap)
    field = jnp.minimum(h * jnp.sqrt(d2_min), cap)
    occupied = block[k : k + inner, k : k + inner]
    field = jnp.where(occupied, -0.5 * h, field)
    # keep the window proper (drop what the margin adds beyond it), ring it with cap
    trim = m * f - k
    w = cfg.window * f
    field = field[trim : trim + w, trim : trim + w]
    field = jnp.pad(field, 1, constant_values=cap)
    corner_col = (c0 + m).astype(jnp.float32) * resolution - h
    corner_row = (r0 + m).astype(jnp.float32) * resolution - h
    return ClearanceMap(
        field=field,
        origin=jnp.stack([origin[0] + corner_col, origin[1] + corner_row]),
        resolution=h,
    )
