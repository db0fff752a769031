"""Batched entry points: vmap equals a loop, and new values compile nothing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import batch, dwa, presets
from jaxnav.grid import make_grid
from jaxnav.types import DWAConfig, Obstacles, RobotParams, State, Weights

CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=5, max_obstacles=2)
_select = jax.jit(dwa.select_control, static_argnames="cfg")


def _inputs(n_robots, n_weights, seed):
    rng = np.random.default_rng(seed)
    f32 = np.float32
    n = n_robots
    states = State(
        jnp.asarray(np.c_[rng.uniform(1, 5, (n, 2)), rng.uniform(-3, 3, n)], f32),
        jnp.asarray(np.c_[rng.uniform(0, 0.5, n), rng.uniform(-1, 1, n)], f32),
    )
    targets = jnp.asarray(rng.uniform(0, 6, (n_robots, 2)), f32)
    obstacles = Obstacles(
        jnp.asarray(rng.uniform(0, 6, (n_robots, 2, 2)), f32),
        jnp.asarray(rng.uniform(-0.5, 0.5, (n_robots, 2, 2)), f32),
        jnp.full((n_robots, 2), 0.3, f32),
        jnp.asarray(rng.random((n_robots, 2)) < 0.7),
    )
    weights = Weights(
        *(jnp.asarray(rng.uniform(0.05, 1, n_weights), f32) for _ in "abcd")
    )
    robot = presets.paper_robot()._replace(
        acc_v=jnp.float32(1.0), acc_w=jnp.float32(2.0), brake_v=jnp.float32(2.0),
        brake_w=jnp.float32(4.0), w_max=jnp.float32(1.5), safety=jnp.float32(0.1),
    )  # fmt: skip
    occ = np.random.default_rng(seed + 1).random((24, 24)) < 0.05
    cmap = dwa.make_clearance_map(make_grid(occ, resolution=0.25))
    return states, targets, obstacles, cmap, weights, robot


def _item(tree, i):
    return jax.tree_util.tree_map(lambda a: a[i], tree)


def _assert_info_close(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)


def test_select_controls_over_robots_and_weights_matches_loop():
    states, targets, obstacles, cmap, weights, robot = _inputs(5, 3, seed=0)
    vels, info = batch.select_controls(
        states, targets, obstacles, cmap, weights, robot, CFG
    )
    assert vels.shape == (3, 5, 2) and info.score.shape == (3, 5, CFG.n_samples)
    assert bool(jnp.any(info.any_admissible))
    for i in range(3):
        for j in range(5):
            args = (_item(states, j), targets[j], _item(obstacles, j))
            vel, one = _select(*args, cmap, _item(weights, i), robot, CFG)
            np.testing.assert_allclose(
                np.asarray(vels[i, j]), np.asarray(vel), atol=1e-6
            )
            _assert_info_close(_item(info, (i, j)), one)


def test_select_controls_flat_matches_loop_and_sweeps_a_robot_leaf():
    states, targets, obstacles, cmap, weights, robot = _inputs(6, 6, seed=1)
    vels, info = batch.select_controls_flat(
        states, targets, obstacles, cmap, weights, robot, CFG
    )
    for b in range(6):
        args = (_item(states, b), targets[b], _item(obstacles, b), cmap)
        vel, one = _select(*args, _item(weights, b), robot, CFG)
        np.testing.assert_allclose(np.asarray(vels[b]), np.asarray(vel), atol=1e-6)
        _assert_info_close(_item(info, b), one)
    # sweep the safety distance only: one robot, one weight setting, six values
    safeties = jnp.linspace(0.0, 1.0, 6, dtype=jnp.float32)
    robots = robot._replace(safety=safeties)
    robot_axes = RobotParams(*([None] * len(robot)))._replace(safety=0)
    axes = (None, None, None, None, None, robot_axes)
    one_w = _item(weights, 0)
    args = (_item(states, 0), targets[0], _item(obstacles, 0), cmap, one_w)
    swept, _ = batch.select_controls_flat(*args, robots, CFG, in_axes=axes)
    for b in range(6):
        vel, _ = _select(*args, robot._replace(safety=safeties[b]), CFG)
        np.testing.assert_allclose(np.asarray(swept[b]), np.asarray(vel), atol=1e-6)


def test_new_weight_and_limit_values_compile_nothing():
    states, targets, obstacles, cmap, weights, robot = _inputs(4, 2, seed=2)
    fn = batch.select_controls
    fn(states, targets, obstacles, cmap, weights, robot, CFG)
    n_before = fn._cache_size()
    new_weights = jax.tree_util.tree_map(lambda a: a * 1.7 + 0.1, weights)
    new_robot = robot._replace(
        v_max=jnp.float32(0.7), w_max=jnp.float32(0.9), safety=jnp.float32(0.05)
    )
    out_a, _ = fn(states, targets, obstacles, cmap, new_weights, robot, CFG)
    out_b, _ = fn(states, targets, obstacles, cmap, weights, new_robot, CFG)
    assert fn._cache_size() == n_before
    assert np.all(np.asarray(out_b)[..., 0] <= 0.7 + 1e-6)
    # a new static config does compile (the count is real)
    fn(states, targets, obstacles, cmap, weights, robot, CFG, with_info=False)
    assert fn._cache_size() == n_before + 1


def test_paper_preset_has_the_63_sample_window_and_30_steps():
    robot, weights, cfg = presets.preset("paper")
    assert (cfg.n_v, cfg.n_w, cfg.n_samples, cfg.horizon) == (3, 21, 63, 30)
    assert float(weights.heading) == np.float32(0.4)
    assert float(robot.w_max) == np.float32(np.radians(20.0))
    assert all(leaf.dtype == jnp.float32 for leaf in (*robot, *weights))
