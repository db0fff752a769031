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


def test_a_sized_disc_that_moves_while_half_hidden_is_followed():
    """A disc sized in a whole view, then mostly hidden behind a nearer one, starts
    to move away along its line of sight: its returns are fitted with the track's
    radius, so the track follows it (a track that only predicted would keep it where
    it stood)."""
    pose = jnp.asarray([2.0, 7.5, 0.0])
    bearing = math.asin(0.3 / 1.0) - 0.05  # a sliver shows past the near disc
    ray = np.array([math.cos(bearing), math.sin(bearing)])
    near = np.array([3.0, 7.5])

    @jax.jit
    def scan(discs_xy, tr, t):
        discs = Obstacles(discs_xy, jnp.zeros((2, 2)), jnp.asarray([0.4, 0.3]),
                          jnp.ones(2, bool))  # fmt: skip
        angles = lidar.beam_angles(pose[2], PARAMS.fov, 720)
        reading = lidar.measure(
            lidar.cast(pose[:2], angles, WORLD, discs, cells_crossed(8.0, 0.25)), PARAMS
        )
        _, _, _, whole = tracks.measure_discs(pose, reading, PARAMS, 2)
        return tracks.observe(tr, jnp.arange(2), pose, reading, PARAMS, t), whole

    far0 = np.asarray(pose[:2]) + 4.0 * ray
    tr, whole = scan(jnp.asarray([far0, [2.0, 14.0]], jnp.float32), tracks.init(2),
                     jnp.float32(0.0))  # fmt: skip
    assert bool(whole[0])
    v = 0.2 * ray
    dt = 0.1
    for k in range(1, 41):  # 1 s at rest, then 3 s moving away at 0.2 m/s
        t = k * dt
        far = far0 + v * max(t - 1.0, 0.0)
        tr, whole = scan(jnp.asarray([far, near], jnp.float32), tr, jnp.float32(t))
        assert not bool(whole[0])  # partly hidden all along
    assert float(np.linalg.norm(np.asarray(tr.xy[0]) - far)) < 0.03
    np.testing.assert_allclose(np.asarray(tr.vel[0]), v, atol=0.05)
    assert abs(float(tr.radius[0]) - 0.4) < 1e-3


def test_fit_centre_finds_a_half_hidden_circle_of_known_radius():
    """Against the true centre, from a start 10 cm off: the fit with the radius held
    is exact on the sliver that shows (6 returns); the free fit of measure_discs,
    which must also find the radius there, is off by more than 5 cm."""
    pose = jnp.asarray([2.0, 7.5, 0.0])
    bearing = math.asin(0.3 / 1.0) - 0.05  # most of it behind the near disc
    far = np.asarray(pose[:2]) + 4.0 * np.array([math.cos(bearing), math.sin(bearing)])
    discs = Obstacles(jnp.asarray([far, [3.0, 7.5]], jnp.float32), jnp.zeros((2, 2)),
                      jnp.asarray([0.4, 0.3]), jnp.ones(2, bool))  # fmt: skip
    angles = lidar.beam_angles(pose[2], PARAMS.fov, 720)
    reading = lidar.measure(
        lidar.cast(pose[:2], angles, WORLD, discs, cells_crossed(8.0, 0.25)), PARAMS
    )
    _, free_fit, _, whole = tracks.measure_discs(pose, reading, PARAMS, 2)
    assert not bool(whole[0])
    start = jnp.asarray([far + [0.07, -0.07], [3.0, 7.5]], jnp.float32)
    held = tracks.fit_centre(pose, reading, PARAMS, start, jnp.asarray([0.4, 0.3]))
    assert float(np.linalg.norm(np.asarray(held[0]) - far)) < 0.01
    assert float(np.linalg.norm(np.asarray(free_fit[0]) - far)) > 0.05
