"""Unicycle step, dynamic window and braking command against hand-made references."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import presets
from jaxnav.control import dynamics
from jaxnav.types import DWAConfig, State

_step = jax.jit(dynamics.step)


def _euler(pose, v, w, dt, n_sub=20000):
    x, y, th = (float(a) for a in pose)
    h = dt / n_sub
    for _ in range(n_sub):
        x += v * math.cos(th) * h
        y += v * math.sin(th) * h
        th += w * h
    return np.array([x, y, th])


def _angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@pytest.mark.parametrize(
    "pose, v, w",
    [
        ((0.0, 0.0, 0.0), 1.0, 0.5),
        ((1.0, -2.0, 2.5), 0.7, -1.3),
        ((3, 1, -1), 0.4, 3.0),
    ],
)
def test_step_matches_small_dt_euler_integration(pose, v, w):
    dt = 0.5
    state = State(jnp.asarray(pose, jnp.float32), jnp.zeros(2, jnp.float32))
    out = _step(state, jnp.asarray([v, w], jnp.float32), dt)
    ref = _euler(pose, v, w, dt)
    np.testing.assert_allclose(np.asarray(out.pose[:2]), ref[:2], atol=1e-4)
    assert _angle_diff(float(out.pose[2]), ref[2]) < 1e-5
    np.testing.assert_array_equal(np.asarray(out.vel), np.float32([v, w]))


@pytest.mark.parametrize("w", [0.0, 1e-9, -1e-6])
def test_step_with_zero_turn_rate_is_a_straight_line(w):
    th = 0.8
    state = State(jnp.asarray([1.0, 2.0, th], jnp.float32), jnp.zeros(2, jnp.float32))
    out = np.asarray(_step(state, jnp.asarray([0.6, w], jnp.float32), 2.0).pose)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(
        out, [1.0 + 1.2 * math.cos(th), 2.0 + 1.2 * math.sin(th), th + 2 * w], atol=1e-6
    )


def test_dynamic_window_is_the_velocity_space_intersected_with_reachable_set():
    robot = presets.paper_robot()
    cfg = DWAConfig(dt=0.1)
    # near the upper speed limit and turning left fast: both upper edges clip
    state = State(jnp.zeros(3), jnp.asarray([0.99, math.radians(18.0)], jnp.float32))
    lo, hi = dynamics.dynamic_window(state, robot, cfg)
    np.testing.assert_allclose(np.asarray(lo), [0.97, math.radians(13.0)], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(hi), [1.0, math.radians(20.0)], rtol=1e-6)
    # at rest: the lower speed edge clips at v_min = 0
    rest = State(jnp.zeros(3), jnp.zeros(2))
    lo, hi = dynamics.dynamic_window(rest, robot, cfg)
    np.testing.assert_allclose(np.asarray(lo), [0.0, -math.radians(5.0)], atol=1e-7)
    np.testing.assert_allclose(np.asarray(hi), [0.02, math.radians(5.0)], rtol=1e-6)


def test_braking_command_decelerates_within_limits_without_overshoot():
    robot = presets.paper_robot()
    cfg = DWAConfig(dt=0.1)
    fast = State(jnp.zeros(3), jnp.asarray([0.5, -0.2], jnp.float32))
    np.testing.assert_allclose(
        np.asarray(dynamics.braking_command(fast, robot, cfg)),
        [0.48, -0.2 + math.radians(5.0)],
        rtol=1e-6,
    )
    slow = State(jnp.zeros(3), jnp.asarray([0.01, 0.03], jnp.float32))
    np.testing.assert_array_equal(
        np.asarray(dynamics.braking_command(slow, robot, cfg)), [0.0, 0.0]
    )
    # beyond the limits: pulled back inside them
    wild = State(jnp.zeros(3), jnp.asarray([3.0, 2.0], jnp.float32))
    out = np.asarray(dynamics.braking_command(wild, robot, cfg))
    assert out[0] == pytest.approx(1.0) and out[1] == pytest.approx(math.radians(20))
