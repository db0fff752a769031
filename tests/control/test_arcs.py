"""Closed-form arcs: the time rollout against per-step trig, and w = 0 is straight."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.control import arcs, reference
from jaxnav.types import DWAConfig, State

CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=5, max_obstacles=2)
_rollout = jax.jit(arcs.rollout, static_argnames="cfg")


def test_rollout_matches_per_step_trig_reference_and_w0_is_straight():
    rng = np.random.default_rng(3)
    for _ in range(5):
        pose = [*rng.uniform(0.8, 5.2, 2), rng.uniform(-3, 3)]
        state = State(jnp.asarray(pose, jnp.float32), jnp.zeros(2, jnp.float32))
        vels = np.c_[rng.uniform(0, 1, 16), rng.uniform(-2, 2, 16)].astype(np.float32)
        vels[0, 1] = 0.0
        traj = np.asarray(_rollout(state, jnp.asarray(vels), CFG))
        x, y, th = (float(a) for a in state.pose)
        for i, (v, w) in enumerate(vels.astype(np.float64)):
            ref = reference.trajectory(x, y, th, v, w, CFG)
            np.testing.assert_allclose(traj[i], ref, atol=2e-6)
        t = CFG.dt * np.arange(1, CFG.horizon + 1)
        v0 = float(vels[0, 0])
        np.testing.assert_allclose(traj[0, :, 0], x + v0 * t * math.cos(th), atol=1e-6)
        np.testing.assert_allclose(traj[0, :, 1], y + v0 * t * math.sin(th), atol=1e-6)


def test_arc_offsets_lie_on_the_arcs_of_the_reference():
    state = State(jnp.asarray([1.0, 2.0, 0.4], jnp.float32), jnp.zeros(2, jnp.float32))
    vels = jnp.asarray([[0.5, 0.0], [0.8, 1.2], [0.3, -2.0], [0.0, 1.0]], jnp.float32)
    ds, m = 0.1, 30
    off = np.asarray(jax.jit(arcs.arc_offsets, static_argnums=3)(state, vels, ds, m))
    off = off.reshape(len(vels), 2, -1)[:, :, :m]  # point k = 1 + 8 q + r, in order
    for i, (v, w) in enumerate(np.asarray(vels, np.float64)):
        ref = np.asarray(reference.arc_points(1.0, 2.0, 0.4, v, w, ds * m, m))
        got = off[i].T + np.float32([1.0, 2.0])
        np.testing.assert_allclose(got, ref, atol=2e-6)
