"""The simulated lidar against brute-force references: every occupied square's
ray-box intersection and every disc's ray-circle one in float64, and a fine ray
march; REP 117's conventions; the noise's statistics; batched equals single."""

from __future__ import annotations

import functools
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxnav
from jaxnav import batch
from jaxnav.maps.grid import GridMap
from jaxnav.maps.occupancy import cells_crossed, make_occupancy
from jaxnav.maps.random import random_map
from jaxnav.sense import lidar
from jaxnav.types import Obstacles, SensorParams

N_DISCS = 3


def _exact(xy, angles, grid: GridMap, discs):
    """float64 [beams]: the distance to the first occupied square (the map border
    counts) or disc circle along each beam, by testing every square and disc."""
    occ = np.pad(grid.occupied, 1, constant_values=True)
    rr, cc = np.nonzero(occ)
    res = grid.resolution
    x0 = grid.origin[0] + (cc - 1) * res
    y0 = grid.origin[1] + (rr - 1) * res
    out = []
    for a in angles:
        c, s = math.cos(a), math.sin(a)
        t = np.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.sort(np.stack([(x0 - xy[0]) / c, (x0 + res - xy[0]) / c]), 0)
            ty = np.sort(np.stack([(y0 - xy[1]) / s, (y0 + res - xy[1]) / s]), 0)
        if c == 0:
            inside = (x0 <= xy[0]) & (xy[0] <= x0 + res)
            tx = np.stack([np.where(inside, -np.inf, np.inf)] * 2)
            tx[1] = np.where(inside, np.inf, -np.inf)
        if s == 0:
            inside = (y0 <= xy[1]) & (xy[1] <= y0 + res)
            ty = np.stack([np.where(inside, -np.inf, np.inf)] * 2)
            ty[1] = np.where(inside, np.inf, -np.inf)
        t_in = np.maximum(tx[0], ty[0])
        t_out = np.minimum(tx[1], ty[1])
        ok = t_out >= np.maximum(t_in, 0.0)
        if ok.any():
            t = float(np.maximum(t_in[ok], 0.0).min())
        for dx, dy, r in discs:
            ox, oy = dx - xy[0], dy - xy[1]
            b = ox * c + oy * s
            q = ox * ox + oy * oy - r * r
            if q <= 0:
                t = 0.0
            elif b > 0 and b * b >= q:
                t = min(t, b - math.sqrt(b * b - q))
        out.append(t)
    return np.array(out)


def _march(xy, angles, grid: GridMap, discs, step: float, reach: float):
    """float64 [beams]: the first sample at ``k step`` along each beam that lies in
    an occupied cell, outside the map or in a disc (``inf`` within ``reach``)."""
    t = np.arange(0.0, reach, step)
    out = []
    for a in angles:
        px, py = xy[0] + t * math.cos(a), xy[1] + t * math.sin(a)
        col = np.floor((px - grid.origin[0]) / grid.resolution).astype(int)
        row = np.floor((py - grid.origin[1]) / grid.resolution).astype(int)
        inside = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
        blocked = ~inside.copy()
        blocked[inside] = grid.occupied[row[inside], col[inside]]
        for dx, dy, r in discs:
            blocked |= np.hypot(px - dx, py - dy) <= r
        hit = np.flatnonzero(blocked)
        out.append(t[hit[0]] if len(hit) else np.inf)
    return np.array(out)


def _case(seed: int):
    """A random grid (random resolution and origin), a free start, beam angles
    and up to three discs that do not cover the start."""
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(6, 24, 2)
    base = random_map(int(cols), int(rows), float(rng.uniform(0.05, 0.35)), seed=seed)
    res = float(rng.uniform(0.1, 1.0))
    grid = GridMap(base.occupied, res, tuple(rng.uniform(-5, 5, 2)))
    free = np.argwhere(~grid.occupied)
    r, c = free[rng.integers(len(free))]
    xy = np.array(grid.origin) + (np.array([c, r]) + rng.uniform(0.05, 0.95, 2)) * res
    discs = []
    for _ in range(rng.integers(0, N_DISCS + 1)):
        d = (*(xy + rng.normal(0, 3 * res, 2)), float(rng.uniform(0.2, 1.0) * res))
        if math.hypot(d[0] - xy[0], d[1] - xy[1]) > d[2] + 1e-3:
            discs.append(d)
    angles = rng.uniform(-math.pi, math.pi, 40)
    angles[:4] = [0.0, math.pi / 2, math.pi, -math.pi / 2]  # along the grid's axes
    return grid, xy, angles.astype(np.float32), discs


def _obstacles(discs, n=N_DISCS) -> Obstacles:
    xy = np.zeros((n, 2), np.float32)
    radius = np.ones(n, np.float32)
    active = np.zeros(n, bool)
    for i, (x, y, r) in enumerate(discs):
        xy[i], radius[i], active[i] = (x, y), r, True
    return Obstacles(xy, np.zeros((n, 2), np.float32), radius, active)


@functools.cache
def _cast(steps: int):
    return jax.jit(lambda xy, a, g, d: lidar.cast(xy, a, g, d, steps))


def _run(grid, xy, angles, discs):
    world = make_occupancy(grid)
    steps = cells_crossed(64.0 * grid.resolution, grid.resolution)  # the whole map
    grid_shapes = world.cells.shape
    assert steps >= grid_shapes[0] + grid_shapes[1]
    hits = _cast(steps)(
        jnp.asarray(xy, jnp.float32), jnp.asarray(angles), world, _obstacles(discs)
    )
    return np.asarray(hits.dist), np.asarray(hits.kind)


@pytest.mark.parametrize("seed", range(12))
def test_cast_equals_the_first_hit_of_every_square_and_disc(seed):
    grid, xy, angles, discs = _case(seed)
    dist, kind = _run(grid, xy, angles, discs)
    ref = _exact(xy, angles.astype(np.float64), grid, discs)
    assert np.all(np.isfinite(ref))  # the border stops every beam
    np.testing.assert_allclose(dist, ref, rtol=0, atol=2e-5 * (1 + ref.max()))
    assert np.all(kind >= 0)


@pytest.mark.parametrize("seed", [3, 7])
def test_cast_agrees_with_a_fine_ray_march(seed):
    grid, xy, angles, discs = _case(seed)
    dist, _ = _run(grid, xy, angles, discs)
    step = 1e-3 * grid.resolution
    ref = _march(xy, angles.astype(np.float64), grid, discs, step, dist.max() + 1)
    # the march finds each hit at most one step late
    assert np.all(ref >= dist - 1e-5) and np.all(ref <= dist + step + 1e-5)


def test_kind_names_what_each_beam_hit():
    grid = GridMap(np.zeros((10, 10), bool), 1.0)
    discs = [(5.0, 2.0, 0.5)]
    angles = np.array([0.0, -math.pi / 2 + 0.3], np.float32)  # east; toward the disc
    dist, kind = _run(grid, (2.0, 5.0), angles, discs)
    assert kind[0] == lidar.GRID and dist[0] == pytest.approx(8.0, abs=1e-5)
    assert np.isclose(math.atan2(2.0 - 5.0, 3.0), -math.pi / 4)
    angles = np.array([math.atan2(-3.0, 3.0)], np.float32)
    dist, kind = _run(grid, (2.0, 5.0), angles, discs)
    assert kind[0] == 1 and dist[0] == pytest.approx(math.hypot(3, 3) - 0.5, abs=1e-5)


def test_rep117_inf_beyond_range_max_and_minus_inf_too_close():
    grid = GridMap(np.zeros((20, 20), bool), 1.0)
    # 10 m to the east wall, 1.5 m to the south one, 0.05 m to a disc's edge
    s = jaxnav.scan(
        grid,
        (10.0, 1.5, 0.0),
        beams=3,
        fov=math.pi,
        range_max=5.0,
        range_min=0.1,
        discs=[(10.0, 3.05, 1.5)],
    )
    # beams at -pi/2 (south wall, 1.5 m), 0 (east wall, 10 m), +pi/2 (the disc)
    assert s.ranges[0] == pytest.approx(1.5, abs=1e-5)
    assert s.ranges[1] == math.inf  # the wall lies beyond range_max
    assert s.ranges[2] == -math.inf  # 0.05 m < range_min
    assert list(s.angles) == pytest.approx([-math.pi / 2, 0.0, math.pi / 2])


def test_scan_json_writes_null_for_no_return(tmp_path, capsys):
    from jaxnav.cli import main

    path = tmp_path / "room.txt"  # a 12 m x 12 m room of 1 m cells
    path.write_text("\n".join(["0" * 12] * 12) + "\n")
    argv = [
        "scan",
        str(path),
        "--pose",
        "3,6,0",
        "--beams",
        "5",
        "--fov",
        "6.283185307",
        "--range-max",
        "7",
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"angles", "ranges"}
    # west 3 m, south 6 m, east 9 m (beyond 7: no return), north 6 m, west again
    assert out["ranges"][2] is None
    assert out["ranges"][:2] + out["ranges"][3:] == pytest.approx(
        [3, 6, 6, 3], abs=1e-4
    )
    assert out["angles"] == pytest.approx(
        list(np.linspace(-math.pi, math.pi, 5)), abs=1e-6
    )


def _flat_wall_reading(noise, dropout, key, n=4000):
    """Readings of ``n`` beams at the map border 10 m ahead (fov ~ 0)."""
    grid = GridMap(np.zeros((3, 12), bool), 1.0)
    world = make_occupancy(grid)
    hits = _cast(20)(
        jnp.asarray([2.0, 1.5]), jnp.zeros(n, jnp.float32), world, _obstacles([])
    )
    params = SensorParams(
        *(np.float32(v) for v in (0.1, 0.1, 30.0, noise, dropout, 3, 3, 0))
    )
    return np.asarray(lidar.rep117(lidar.measure(hits, params, key)))


def test_noise_has_the_given_mean_and_sigma_and_dropout_rate():
    key = jax.random.PRNGKey(7)
    r = _flat_wall_reading(0.05, 0.2, key)
    lost = np.isposinf(r)
    n = len(r)
    # dropout: binomial(4000, 0.2): sd 25 beams; 5 sd
    assert abs(lost.sum() - 0.2 * n) < 5 * math.sqrt(n * 0.2 * 0.8)
    kept = r[~lost] - 10.0
    se = 0.05 / math.sqrt(len(kept))
    assert abs(kept.mean()) < 5 * se
    assert abs(kept.std() - 0.05) < 5 * 0.05 / math.sqrt(2 * len(kept))
    np.testing.assert_array_equal(r, _flat_wall_reading(0.05, 0.2, key))  # same key
    other = _flat_wall_reading(0.05, 0.2, jax.random.PRNGKey(8))
    assert not np.array_equal(r, other)
    clean = _flat_wall_reading(0.0, 0.0, None)
    np.testing.assert_allclose(clean, 10.0, atol=1e-5)


def test_same_seed_gives_the_same_scan_through_the_public_function():
    grid = random_map(20, 20, 0.2, seed=1)
    kw = dict(beams=64, noise=0.02, dropout=0.1, seed=5)
    a = jaxnav.scan(grid, (10.5, 10.5, 0.3), **kw)
    b = jaxnav.scan(grid, (10.5, 10.5, 0.3), **kw)
    c = jaxnav.scan(grid, (10.5, 10.5, 0.3), **{**kw, "seed": 6})
    np.testing.assert_array_equal(a.ranges, b.ranges)
    assert not np.array_equal(a.ranges, c.ranges)


def test_batched_scans_equal_single_ones():
    grid = random_map(30, 30, 0.2, seed=4)
    world = make_occupancy(grid)
    rng = np.random.default_rng(0)
    free = np.argwhere(~grid.occupied)[rng.choice(900 - grid.occupied.sum(), 11)]
    poses = np.concatenate([free[:, ::-1] + 0.5, rng.uniform(-3, 3, (11, 1))], 1)
    poses = poses.astype(np.float32)
    discs = _obstacles([(15, 15, 0.4)])
    params = jax.tree.map(np.float32, jaxnav.presets.SENSOR)
    steps = cells_crossed(10.0, 1.0)
    many = batch.scans(
        poses,
        world,
        jax.tree.map(lambda a: np.stack([a] * 11), discs),
        params,
        90,
        steps,
    )

    @jax.jit
    def single(pose):
        angles = lidar.beam_angles(pose[2], params.fov, 90)
        return lidar.measure(lidar.cast(pose[:2], angles, world, discs, steps), params)

    for i in range(11):
        one = single(poses[i])
        # the unbatched program rounds differently in the last bits (float32)
        np.testing.assert_allclose(
            np.asarray(many.range[i]), np.asarray(one.range), atol=2e-5
        )
        np.testing.assert_array_equal(np.asarray(many.kind[i]), np.asarray(one.kind))
