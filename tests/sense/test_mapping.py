"""The robot's own map: marking and clearing from scans, and its local clearance
field against a brute-force truncated distance to every occupied square."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.maps.grid import GridMap
from jaxnav.maps.occupancy import (
    BORDER,
    DISC,
    FREE,
    OCCUPIED,
    UNKNOWN,
    cells_crossed,
    make_occupancy,
)
from jaxnav.sense import lidar, mapping
from jaxnav.types import Obstacles, SensorConfig, SensorParams


def _params(fov=2 * math.pi, mark=2.5, clear=3.0, range_max=30.0):
    return SensorParams(
        *(np.float32(v) for v in (fov, 0.1, range_max, 0.0, 0.0, mark, clear, 0.0))
    )


def _discs(items=(), n=2) -> Obstacles:
    xy = np.zeros((n, 2), np.float32)
    radius = np.ones(n, np.float32)
    active = np.zeros(n, bool)
    for i, (x, y, r) in enumerate(items):
        xy[i], radius[i], active[i] = (x, y), r, True
    return Obstacles(xy, np.zeros((n, 2), np.float32), radius, active)


@functools.cache
def _scan_and_update(cfg: SensorConfig):
    @jax.jit
    def run(known, world, pose, discs, params):
        angles = lidar.beam_angles(pose[2], params.fov, cfg.beams)
        reading = lidar.measure(
            lidar.cast(pose[:2], angles, world, discs, cfg.steps), params
        )
        return mapping.update(
            known, world.origin, world.resolution, pose, reading, params, cfg
        )

    return run


@functools.cache
def _local(cfg: SensorConfig):
    return jax.jit(lambda c, o, r, xy: mapping.local_clearance(c, o, r, xy, cfg))


def _room(rows=30, cols=30, res=0.2):
    occ = np.zeros((rows, cols), bool)
    occ[10:20, 18] = True  # a wall segment east of the centre
    return GridMap(occ, res, (-1.0, 2.0))


def _cfg(grid, window=41, subdivision=1, cap=0.5):
    return SensorConfig(
        beams=720,
        steps=cells_crossed(3.0, grid.resolution),
        cell=grid.resolution,
        subdivision=subdivision,
        window=window,
        cap=cap,
    )


def test_a_scan_clears_what_it_sees_and_marks_what_it_hits():
    grid = _room()
    cfg = _cfg(grid)
    world = make_occupancy(grid, (cfg.block, cfg.block))
    known0 = mapping.initial_map(jnp.asarray(world.cells))
    assert np.all(np.asarray(known0)[world.cells == BORDER] == BORDER)
    assert np.all(np.asarray(known0)[world.cells != BORDER] == UNKNOWN)
    pose = jnp.asarray([-1.0 + 15 * 0.2 + 0.1, 2.0 + 15 * 0.2 + 0.1, 0.0])  # (15, 15)
    known = np.asarray(
        _scan_and_update(cfg)(known0, world, pose, _discs(), _params(clear=2.0))
    )
    inner = known[1:31, 1:31]  # the map's cells (ring and padding dropped)
    # the wall's near face is hit (within 2.5 m) and marked; behind it stays unknown
    assert np.all(inner[11:19, 18] == OCCUPIED)
    assert np.all(inner[12:18, 19:22] == UNKNOWN)
    # between the robot and the wall: free; the robot's own cell too
    assert np.all(inner[15, 15:18] == FREE)
    # cells beyond the clear range (2 m = 10 cells) stay unknown, nearer ones do not
    assert np.all(inner[15, :5] == UNKNOWN) and np.all(inner[15, 5:15] == FREE)
    assert np.all(known[world.cells == BORDER] == BORDER)  # never cleared
    # nothing is marked that is not there
    assert not np.any((known >= OCCUPIED) & (world.cells < OCCUPIED))


def test_a_moving_disc_leaves_no_occupied_trail():
    grid = GridMap(np.zeros((30, 30), bool), 0.2)
    cfg = _cfg(grid)
    world = make_occupancy(grid, (cfg.block, cfg.block))
    run = _scan_and_update(cfg)
    known = mapping.initial_map(jnp.asarray(world.cells))
    pose = jnp.asarray([3.1, 1.1, math.pi / 2])  # looking north along x = 3.1
    path = [(1.3 + 0.1 * k, 3.0) for k in range(40)]  # crossing 2 m ahead, eastward
    marked = np.zeros(world.cells.shape, bool)
    for x, y in path:
        known = run(known, world, pose, _discs([(x, y, 0.25)]), _params())
        marked |= np.asarray(known) == DISC
    known = np.asarray(known)
    assert marked.sum() > 20  # the disc was seen and marked on its way
    # only the cells at the disc's last position may hold disc marks: the rest of
    # its way, in the robot's view, is free again
    xl, yl = path[-1]
    rows, cols = np.nonzero(known == DISC)
    cx = -0.2 + (cols + 0.5) * 0.2  # ringed grid: cell (0, 0) is the ring's
    cy = -0.2 + (rows + 0.5) * 0.2
    assert np.all(np.hypot(cx - xl, cy - yl) < 0.25 + 0.2)
    trail = marked & (known != DISC)
    assert np.all(known[trail] == FREE)


def _brute_clearance(occupied_ringed, origin, res, f, points, cap):
    """float64 [n]: distance from each point to the nearest occupied square of the
    ringed grid (or outside it), capped at ``cap``; -res / (2 f) inside one."""
    rr, cc = np.nonzero(occupied_ringed)
    x0 = origin[0] + cc * res
    y0 = origin[1] + rr * res
    rows, cols = occupied_ringed.shape
    out = []
    for x, y in points:
        col = math.floor((x - origin[0]) / res)
        row = math.floor((y - origin[1]) / res)
        if not (0 <= row < rows and 0 <= col < cols) or occupied_ringed[row, col]:
            out.append(-0.5 * res / f)
            continue
        dx = np.maximum(np.maximum(x0 - x, x - x0 - res), 0.0)
        dy = np.maximum(np.maximum(y0 - y, y - y0 - res), 0.0)
        d = np.hypot(dx, dy).min() if len(rr) else np.inf
        edge = min(
            x - origin[0],
            origin[0] + cols * res - x,
            y - origin[1],
            origin[1] + rows * res - y,
        )
        out.append(min(d, edge, cap))
    return np.array(out)


@pytest.mark.parametrize("f", [1, 3])
def test_local_clearance_is_the_truncated_distance_to_every_known_obstacle(f):
    rng = np.random.default_rng(f)
    res = 0.3
    rows, cols = 26, 22
    cfg = SensorConfig(beams=8, steps=8, cell=res, subdivision=f, window=11, cap=0.55)
    known = rng.choice(
        [UNKNOWN, FREE, DISC, OCCUPIED], (rows, cols), p=[0.3, 0.5, 0.05, 0.15]
    ).astype(np.uint8)
    known[0], known[-1], known[:, 0], known[:, -1] = BORDER, BORDER, BORDER, BORDER
    origin = np.array([2.0, -1.0], np.float32)
    for xy in (
        [2.0 + 0.4, -1.0 + 0.4],
        [2.0 + 11.5 * res, -1.0 + 13.2 * res],
        [2.0 + 20.5 * res, -1.0 + 24.6 * res],
    ):  # corner, middle, corner
        view = _local(cfg)(
            jnp.asarray(known),
            jnp.asarray(origin),
            np.float32(res),
            jnp.asarray(xy, jnp.float32),
        )
        field = np.asarray(view.field)[1:-1, 1:-1]  # the window, without its ring
        h = res / f
        n = field.shape[0]
        assert n == cfg.window * f
        ox, oy = (float(v) + h for v in view.origin)  # the window's corner
        centres = [
            (ox + (j + 0.5) * h, oy + (i + 0.5) * h) for i in range(n) for j in range(n)
        ]
        blocked = known >= OCCUPIED  # disc marks are left to the tracks
        ref = _brute_clearance(blocked, origin, res, f, centres, cfg.cap)
        np.testing.assert_allclose(field.reshape(-1), ref, atol=1e-5)
        # the ring reads the cap: beyond the window counts as free
        assert np.all(np.asarray(view.field)[0] == np.float32(cfg.cap))


def _visible(occupied_ringed, origin, res, xy, row, col) -> bool:
    """Whether the segment from ``xy`` to the centre of cell ``(row, col)`` meets no
    occupied cell before that one (a brute-force march in 1/200-cell steps)."""
    target = np.array([origin[0] + (col + 0.5) * res, origin[1] + (row + 0.5) * res])
    n = int(np.hypot(*(target - xy)) / res * 200) + 2
    for s in np.linspace(0.0, 1.0, n):
        x, y = xy + s * (target - xy)
        r, c = math.floor((y - origin[1]) / res), math.floor((x - origin[0]) / res)
        if (r, c) == (row, col):
            return True
        if occupied_ringed[r, c]:
            return False
    return True


@pytest.mark.parametrize("dropout", [0.0, 0.3])
def test_noisy_returns_mark_no_free_cell_the_robot_sees(dropout):
    """At 1 m cells a range noise of 2 cm puts many returns across the edge of the
    cell they hit; none may mark a free cell the scan sees (its centre within
    clear_range, a brute-force sight line to it; a few where beams drop out), a mark
    out of view lies beside a wall, and the walls are still marked as the ideal
    sensor marks them (beams that drop out clear nothing a return shows)."""
    rng = np.random.default_rng(7)
    occ = rng.random((16, 16)) < 0.15
    grid = GridMap(occ, 1.0)
    cfg = SensorConfig(beams=720, steps=cells_crossed(6.0, 1.0), cell=1.0, window=13,
                       cap=0.5)  # fmt: skip
    world = make_occupancy(grid, (cfg.block, cfg.block))
    ideal = _params(mark=5.0, clear=5.0)
    params = ideal._replace(noise=np.float32(0.02), dropout=np.float32(dropout))

    @functools.partial(jax.jit, static_argnums=3)
    def run(known, pose, key, noisy):
        p = params if noisy else ideal
        angles = lidar.beam_angles(pose[2], p.fov, cfg.beams)
        hits = lidar.cast(pose[:2], angles, world, _discs(), cfg.steps)
        reading = lidar.measure(hits, p, key if noisy else None)
        return mapping.update(known, world.origin, world.resolution, pose, reading,
                              p, cfg)  # fmt: skip

    truth = np.asarray(world.cells) >= OCCUPIED
    origin = np.asarray(world.origin, float)
    free = np.argwhere(~occ)
    walls = kept = total = in_view = 0
    for i in range(12):
        r, c = free[rng.integers(len(free))]
        xy = np.array([c + rng.uniform(0.3, 0.7), r + rng.uniform(0.3, 0.7)])
        pose = jnp.asarray([*xy, rng.uniform(-np.pi, np.pi)], jnp.float32)
        known0 = mapping.initial_map(jnp.asarray(world.cells))
        known = np.asarray(run(known0, pose, jax.random.PRNGKey(i), True))
        exact = np.asarray(run(known0, pose, jax.random.PRNGKey(i), False))
        marked = np.argwhere((known == OCCUPIED) & ~truth)
        centres = origin + (marked[:, ::-1] + 0.5) * 1.0
        near = np.hypot(*(centres - xy).T) <= float(params.clear_range)
        seen = [n and _visible(truth, origin, 1.0, xy, *rc)
                for n, rc in zip(near, marked, strict=True)]  # fmt: skip
        in_view += sum(seen)
        # out of view, noise moves a mark by one cell at most: off what was hit
        padded = np.pad(truth, 1)
        beside = [padded[r : r + 3, c : c + 3].any() for r, c in marked]
        assert all(beside), f"pose {xy}: marks away from any wall: {marked}"
        walls += int(np.sum((known == OCCUPIED) & truth))
        hit = (exact == OCCUPIED) & truth
        kept += int(np.sum(hit & (known == OCCUPIED)))
        total += int(np.sum(hit))
    assert total > 100  # walls the ideal sensor marks
    # a wall cell is lost where both beams beside its centre drop out (p^2)
    assert kept >= (1.0 - 2.0 * dropout**2) * total
    # a beam that dropped out cannot tell that it saw through a cell
    assert in_view == 0 if dropout == 0 else in_view <= 0.1 * walls
