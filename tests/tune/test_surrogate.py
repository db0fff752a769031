"""The surrogate: its soft command becomes the DWA's choice as the temperature
falls, and the batched loss equals the loss of each episode."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from jaxnav.control import dwa
from jaxnav.tune import surrogate
from jaxnav.types import Obstacles
from tests.tune.cases import CFG, DWA_CFG, GOAL, OPEN, W0


def test_soft_command_becomes_the_dwa_choice_as_the_temperature_falls(room):
    cmap, robot = room
    select = jax.jit(dwa.select_control, static_argnames="cfg")
    soft = jax.jit(surrogate.soft_control, static_argnames="cfg")
    none = Obstacles(np.zeros((4, 2), np.float32), np.zeros((4, 2), np.float32),
                     np.zeros(4, np.float32), np.zeros(4, bool))  # fmt: skip
    checked = 0
    for i in range(len(OPEN.goal)):
        state = jax.tree.map(lambda a, i=i: a[i], OPEN.start)
        args = (state, GOAL, none, cmap, W0, robot)
        vel, info = select(*args, cfg=DWA_CFG)
        adm = np.asarray(info.score)[np.asarray(info.admissible)]
        top = np.sort(adm)[::-1]
        if len(top) > 1 and top[0] - top[1] < 1e-2 * np.std(adm):
            continue  # near tie: the limit is a mixture
        cold = soft(*args, cfg=DWA_CFG, temperature=np.float32(1e-5))
        warm = soft(*args, cfg=DWA_CFG, temperature=np.float32(1.0))
        np.testing.assert_allclose(np.asarray(cold), np.asarray(vel), atol=1e-5)
        assert np.max(np.abs(np.asarray(warm) - np.asarray(vel))) > 1e-4
        checked += 1
    assert checked >= 2


def test_episode_losses_equal_the_loss_of_each_episode(room):
    cmap, robot = room
    sur = surrogate.Surrogate.default()
    batched = jax.jit(surrogate.episode_losses, static_argnames="cfg")
    losses = np.asarray(batched(W0, OPEN, cmap, robot, sur, cfg=CFG))
    one = jax.jit(surrogate.episode_loss, static_argnames="cfg")
    for k in range(len(OPEN.goal)):
        episode = jax.tree.map(lambda a, k=k: a[k], OPEN)
        want = float(one(W0, episode, cmap, robot, sur, cfg=CFG))
        assert losses[k] == pytest.approx(want, rel=1e-5, abs=1e-6)
