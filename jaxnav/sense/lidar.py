"""The simulated 2-D lidar of one robot (JAX): exact ranges against the grid's cell
boundaries and the discs' circles.

A scan has ``beams`` beams at the angles ``theta + linspace(-fov / 2, fov / 2,
beams)`` (:func:`beam_angles`) from the robot centre. :func:`cast` finds each
beam's first hit:

* the grid (an :class:`~jaxnav.types.OccupancyGrid` with its ring of blocked border
  cells): a voxel walk (Amanatides and Woo's DDA) through the cells the beam crosses,
  ``steps`` of them (static), so a beam is exact up to the distance those cells
  cover (:func:`jaxnav.maps.occupancy.cells_crossed`); the range is the distance at
  which the beam enters the first occupied cell;
* the discs: the ray-circle intersection in closed form (the stable form of the
  quadratic's smaller root).

:func:`measure` turns the hits into what the sensor reports: Gaussian noise of
sigma ``noise`` on each range and a beam lost with probability ``dropout`` (drawn
from a key, so the same key gives the same scan), then REP 117's conventions: no
return within ``range_max`` (or a lost beam) reads ``+inf`` and a return nearer
than ``range_min`` ``-inf`` (:func:`rep117`). Inside the loop the readings stay
finite (:data:`FAR`), as everything the loop differentiates must.

Batching: :mod:`jaxnav.batch` vmaps :func:`cast` with everything else of a
mission; the walk of every beam of the batch then runs as one vectorised loop.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxnav.maps.occupancy import OCCUPIED
from jaxnav.types import Obstacles, OccupancyGrid, SensorParams

__all__ = [
    "FAR",
    "NONE",
    "GRID",
    "Cast",
    "Reading",
    "beam_angles",
    "cast",
    "measure",
    "rep117",
]

Array = Any
FAR = 1e9  # [m] no hit within the cast (a finite stand-in for +inf)
NONE, GRID = -1, 0  # what a beam hit first; disc j of the cast is 1 + j
_BIG = 1e30  # [m] a walk's next boundary along an axis it never crosses
_UNROLL = 8  # cells a beam's walk crosses per loop iteration


class Cast(NamedTuple):
    """The first hit of each beam (geometry only, before the sensor's noise)."""

    dist: Array  # f32[beams] [m] distance to the first hit (FAR: none in reach)
    kind: Array  # int32[beams] NONE, GRID, or 1 + j for disc j
    cell: Array  # int32[beams] flat index of the grid cell hit (-1: none or a disc)


class Reading(NamedTuple):
    """What the sensor reports for each beam (finite: see :func:`rep117`)."""

    range: Array  # f32[beams] [m] FAR: no return; 0: too close
    kind: Array  # int32[beams] what the return came from (NONE: no usable return)
    too_close: Array  # bool[beams] a return nearer than range_min
    cell: Array  # int32[beams] the grid cell a noise-free return came from (-1)


def beam_angles(theta, fov, beams: int):
    """f32[beams] [rad]: ``theta + linspace(-fov / 2, fov / 2, beams)``."""
    frac = jnp.linspace(-0.5, 0.5, beams, dtype=jnp.float32) if beams > 1 else None
    if frac is None:  # linspace's single point is its start
        frac = jnp.full((1,), -0.5, jnp.float32)
    return theta + fov * frac


def _walk(x, y, cos, sin, grid: OccupancyGrid, steps: int):
    """``(f32[n], int32[n])``: the distance [m] at which each beam from ``(x, y)``
    enters its first occupied cell within ``steps`` crossed cells (:data:`FAR` if
    none), and that cell's flat index (-1 if none).

    The walk carries the flat index of its cell (a step along x moves it by one,
    along y by a row): before its first hit a beam never leaves the grid, whose
    ring of border cells stops it, and after it the walk's cells are not read.
    """
    rows, cols = grid.cells.shape
    flat = jnp.asarray(grid.cells).reshape(-1)
    n_cells = rows * cols
    res = grid.resolution
    u = (x - grid.origin[0]) / res  # the start in cell units
    v = (y - grid.origin[1]) / res
    col0, row0 = jnp.floor(u), jnp.floor(v)
    ac, as_ = jnp.abs(cos), jnp.abs(sin)
    along_x, along_y = ac > 1e-12, as_ > 1e-12
    dx = jnp.where(along_x, res / jnp.where(along_x, ac, 1.0), _BIG)  # per column
    dy = jnp.where(along_y, res / jnp.where(along_y, as_, 1.0), _BIG)
    next_x = jnp.where(cos >= 0, col0 + 1.0 - u, u - col0) * dx  # first boundary
    next_y = jnp.where(sin >= 0, row0 + 1.0 - v, v - row0) * dy
    step_c = jnp.where(cos >= 0, 1, -1).astype(jnp.int32)
    step_r = jnp.where(sin >= 0, cols, -cols).astype(jnp.int32)
    inside = (col0 >= 0) & (col0 < cols) & (row0 >= 0) & (row0 < rows)
    start = jnp.where(inside, row0 * cols + col0, -1.0).astype(jnp.int32)

    def body(carry, _):
        idx, tx, ty, t_in, dist, cell = carry
        here = jnp.clip(idx, 0, n_cells - 1)
        first = (flat[here] >= OCCUPIED) & (dist >= FAR)  # OCCUPIED or BORDER
        dist = jnp.where(first, t_in, dist)
        cell = jnp.where(first, here, cell)
        by_x = tx <= ty
        t_in = jnp.minimum(tx, ty)
        idx = idx + jnp.where(by_x, step_c, step_r)
        tx = jnp.where(by_x, tx + dx, tx)
        ty = jnp.where(by_x, ty, ty + dy)
        return (idx, tx, ty, t_in, dist, cell), None

    n = cos.shape[0]
    idx = jnp.broadcast_to(start, (n,))
    dist = jnp.where(start < 0, 0.0, FAR) * jnp.ones((n,), jnp.float32)
    t0 = jnp.zeros_like(next_x)  # (of the inputs' type: varying under shard_map)
    init = (idx, next_x, next_y, t0, dist, idx)
    # unrolled: the body is a few vector ops over the beams, and XLA:CPU's loop
    # costs as much per iteration (the same ops in the same order: the same ranges)
    carry, _ = lax.scan(body, init, None, length=steps, unroll=_UNROLL)
    return carry[4], carry[5]


def _disc_hits(x, y, cos, sin, discs: Obstacles):
    """f32[D, n]: distance [m] along each beam to each active disc's circle
    (:data:`FAR` if it misses; 0 from inside the disc)."""
    ox = discs.xy[:, 0:1] - x  # [D, 1]
    oy = discs.xy[:, 1:2] - y
    b = ox * cos[None] + oy * sin[None]  # [D, n] along-beam distance of the centre
    c = ox * ox + oy * oy - discs.radius[:, None] ** 2  # > 0: the start is outside
    disc = b * b - c
    root = jnp.sqrt(jnp.maximum(disc, 0.0))
    # the smaller root b - sqrt(b^2 - c) as c / (b + sqrt(.)): no cancellation
    t = c / jnp.where(b + root > 0, b + root, 1.0)
    hit = (disc >= 0) & (b > 0) & discs.active[:, None]
    t = jnp.where(hit, t, FAR)
    return jnp.where((c <= 0) & discs.active[:, None], 0.0, t)


def _cast_one(xy, angles, grid: OccupancyGrid, discs: Obstacles, steps: int) -> Cast:
    cos, sin = jnp.cos(angles), jnp.sin(angles)
    d_grid, cell = _walk(xy[0], xy[1], cos, sin, grid, steps)
    d_disc = _disc_hits(xy[0], xy[1], cos, sin, discs)
    j = jnp.argmin(d_disc, axis=0)
    d_best = jnp.min(d_disc, axis=0)
    disc_first = d_best < d_grid
    dist = jnp.where(disc_first, d_best, d_grid)
    kind = jnp.where(disc_first, 1 + j, jnp.where(d_grid < FAR, GRID, NONE))
    cell = jnp.where(kind == GRID, cell, -1)
    return Cast(
        dist.astype(jnp.float32), kind.astype(jnp.int32), cell.astype(jnp.int32)
    )


def cast(xy, angles, grid: OccupancyGrid, discs: Obstacles, steps: int) -> Cast:
    """The first hit of each beam from ``xy`` (one robot).

    Args:
        xy: f32[2] the sensor's position [m] (the robot centre).
        angles: f32[beams] beam angles [rad] (:func:`beam_angles`).
        grid: the world's ringed occupancy grid
            (:func:`jaxnav.maps.occupancy.make_occupancy`).
        discs: discs (``xy`` f32[D, 2], ``radius`` f32[D], ``active`` bool[D];
            ``vel`` is not read).
        steps: static, cells crossed per beam: the cast is exact up to the
            distance they cover (:func:`jaxnav.maps.occupancy.cells_crossed`),
            and a beam that hits nothing in them reads :data:`FAR`.

    Returns:
        A :class:`Cast`. A start inside an occupied cell, outside the grid or inside
        a disc gives distance 0.
    """
    return _cast_one(xy, angles, grid, discs, steps)


def measure(hits: Cast, params: SensorParams, key=None) -> Reading:
    """What the sensor reports for ``hits``: noise and dropout (when ``key`` is given),
    then ``range_max`` and ``range_min`` (module docstring).

    Args:
        hits: :func:`cast`'s result.
        params: the sensor (``noise`` [m] sigma, ``dropout`` probability,
            ``range_min``, ``range_max`` [m]).
        key: a PRNG key for the noise and the dropout (``None``: neither).

    Returns:
        A :class:`Reading` (finite).
    """
    r = hits.dist
    lost = jnp.zeros(r.shape, bool)
    if key is not None:
        k_noise, k_drop = jax.random.split(key)
        r = r + params.noise * jax.random.normal(k_noise, r.shape, jnp.float32)
        lost = jax.random.uniform(k_drop, r.shape, jnp.float32) < params.dropout
    none = (hits.kind == NONE) | (hits.dist > params.range_max) | lost
    none = none | (r > params.range_max)
    close = ~none & (r < params.range_min)
    kind = jnp.where(none | close, NONE, hits.kind)
    r = jnp.where(none, FAR, jnp.where(close, 0.0, r))
    cell = (
        jnp.where(kind == GRID, hits.cell, -1)
        if key is None
        else -jnp.ones_like(hits.cell)
    )
    return Reading(r.astype(jnp.float32), kind.astype(jnp.int32), close, cell)


def rep117(reading: Reading):
    """f32[beams]: the ranges as REP 117 writes them: ``+inf`` no return within
    ``range_max``, ``-inf`` too close, else the range [m]."""
    inf = jnp.float32(jnp.inf)
    out = jnp.where(reading.range >= FAR, inf, reading.range)
    return jnp.where(reading.too_close, -inf, out)
