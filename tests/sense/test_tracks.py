"""The discs a robot tracks from its scans: the measured centre and radius against
the true disc, the filtered velocity against the true one, and coasting."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.maps.grid import GridMap
from jaxnav.maps.occupancy import cells_crossed, make_occupancy
from jaxnav.presets import TRACK_COAST
from jaxnav.sense import lidar, tracks
from jaxnav.types import Obstacles, SensorParams

PARAMS = SensorParams(
    *(np.float32(v) for v in (2 * math.pi, 0.1, 30.0, 0.0, 0.0, 2.5, 3.0, 0.0))
)
WORLD = make_occupancy(GridMap(np.zeros((60, 60), bool), 0.25))


@jax.jit
def _step(tr, pose, disc_xy, radius, t):
    discs = Obstacles(disc_xy[None], jnp.zeros((1, 2)), radius[None], jnp.ones(1, bool))
    angles = lidar.beam_angles(pose[2], PARAMS.fov, 720)
    reading = lidar.measure(
        lidar.cast(pose[:2], angles, WORLD, discs, cells_crossed(8.0, 0.25)), PARAMS
    )
    found, centre, r, whole = tracks.measure_discs(pose, reading, PARAMS, 1)
    new = tracks.update(tr, jnp.zeros(1, jnp.int32), found, centre, r, whole, t)
    return new, (found, centre, r, whole)


@pytest.mark.parametrize("dist, radius", [(1.0, 0.3), (3.0, 0.3), (5.0, 0.5)])
def test_a_disc_is_measured_where_it_is(dist, radius):
    pose = jnp.asarray([7.5, 7.5, 0.3])
    for bearing in (0.2, 2.0, -2.5):
        c, s = math.cos(bearing), math.sin(bearing)
        xy = jnp.asarray([7.5 + dist * c, 7.5 + dist * s])
        _, (found, centre, r, whole) = _step(
            tracks.init(1), pose, xy, jnp.float32(radius), jnp.float32(0.0)
        )
        assert bool(found[0]) and bool(whole[0])
        # noise-free returns on the circle: the fit finds it
        assert float(jnp.linalg.norm(centre[0] - xy)) < 1e-3
        assert abs(float(r[0]) - radius) < 1e-3


def test_the_filter_finds_a_constant_velocity_and_coasts_then_drops():
    pose = jnp.asarray([2.0, 7.5, 0.0])
    v = np.array([0.3, -0.4])
    start = np.array([6.0, 9.0])
    tr = tracks.init(1)
    dt = 0.1
    for k in range(40):  # 4 s of scans at 10 Hz
        t = k * dt
        tr, _ = _step(
            tr,
            pose,
            jnp.asarray(start + v * t, jnp.float32),
            jnp.float32(0.3),
            jnp.float32(t),
        )
    np.testing.assert_allclose(np.asarray(tr.vel[0]), v, atol=0.01)
    t_last = 3.9
    seen, gap = tracks.obstacles(tr, jnp.float32(t_last + 0.5), pose[:2], 1)
    expect = start + v * (t_last + 0.5)  # predicted at its velocity
    assert bool(seen.active[0])
    assert float(jnp.linalg.norm(seen.xy[0] - expect)) < 0.05
    later, gap = tracks.obstacles(
        tr, jnp.float32(t_last + TRACK_COAST + 0.01), pose[:2], 1
    )
    assert not bool(later.active[0]) and float(gap[0]) >= 1e5
    never, _ = tracks.obstacles(tracks.init(1), jnp.float32(1.0), pose[:2], 1)
    assert not bool(never.active[0])


def test_a_partly_hidden_disc_keeps_the_size_it_was_seen_with():
    """Behind a nearer disc only its edge shows: the view is not whole, its radius
    is a lower bound, and the track keeps the radius of its whole view."""
    pose = jnp.asarray([2.0, 7.5, 0.0])
    far = jnp.asarray([6.0, 7.5])

    @jax.jit
    def scan(discs_xy, radii, tr, t):
        discs = Obstacles(discs_xy, jnp.zeros((2, 2)), radii, jnp.ones(2, bool))
        angles = lidar.beam_angles(pose[2], PARAMS.fov, 720)
        reading = lidar.measure(
            lidar.cast(pose[:2], angles, WORLD, discs, cells_crossed(8.0, 0.25)), PARAMS
        )
        found, centre, r, whole = tracks.measure_discs(pose, reading, PARAMS, 2)
        return tracks.update(tr, jnp.arange(2), found, centre, r, whole, t), whole

    tr = tracks.init(2)
    hide = jnp.asarray([[3.0, 7.38], [3.0, 7.38]])  # first: a disc far from the view
    tr, whole = scan(
        jnp.stack([far, jnp.asarray([2.0, 14.0])]),
        jnp.asarray([0.4, 0.3]),
        tr,
        jnp.float32(0.0),
    )
    assert bool(whole[0]) and abs(float(tr.radius[0]) - 0.4) < 1e-3
    tr, whole = scan(
        jnp.stack([far, hide[1]]), jnp.asarray([0.4, 0.3]), tr, jnp.float32(0.1)
    )
    assert not bool(whole[0])  # only one edge of it shows past the near disc
    assert abs(float(tr.radius[0]) - 0.4) < 1e-3
