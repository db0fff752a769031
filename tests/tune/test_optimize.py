"""Gradient tuning: the soft command's limit, gradients against finite differences,
finiteness near walls, and an optax fit that lowers the loss."""

from __future__ import annotations

import jax
import numpy as np
import optax
import pytest
from helpers import ROOM_ROWS

from jaxnav import dwa, presets, tune
from jaxnav.scenario import parse_scenario
from jaxnav.types import DWAConfig, Obstacles, State, Weights

ROWS = ROOM_ROWS  # the 12 x 18 room of tests/helpers.py
DWA_CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=7)
CFG = tune.TuneConfig(dwa=DWA_CFG, horizon=30)  # shared: one compile per function
GOAL = np.float32([15.5, 6.0])
OPT = optax.adam(0.1)


@pytest.fixture(scope="module")
def room():
    scen = parse_scenario(
        {"map": {"rows": ROWS}, "start": {"x": 2.5, "y": 6.0},
         "goal": {"x": 15.5, "y": 6.0}}, "room"
    )  # fmt: skip
    return dwa.make_clearance_map(scen.grid), presets.paper_robot()


def _episodes(poses):
    poses = np.asarray(poses, np.float32)
    b = len(poses)
    vel = np.tile(np.float32([0.3, 0.0]), (b, 1))
    return tune.Episode(State(poses, vel), np.tile(GOAL, (b, 1)))


OPEN = _episodes([[2.5, 3.0, 0.3], [3.0, 9.0, -0.4], [2.0, 6.0, 0.0], [4.0, 2.5, 0.8]])
# 0.55-0.6 m from a wall (0.15-0.2 m of gap for the robot's disc), some samples
# admissible: the collision penalty is active
NEAR_WALLS = _episodes(
    [[1.6, 2.0, 0.0], [7.45, 3.0, 1.2], [16.4, 9.0, 1.57], [5.0, 1.6, 0.0]]
)
W0 = Weights(*np.float32([0.05, 0.6, 0.5, 0.1]))


def _grad(raw, episodes, cmap, robot, surrogate):
    _, _, value, grad = tune.update(
        raw, OPT.init(raw), episodes, cmap, robot, surrogate, OPT, CFG
    )
    return float(value), np.asarray(grad, np.float64)


def _loss(raw, episodes, cmap, robot, surrogate):
    return float(tune.evaluate(raw, episodes, cmap, robot, surrogate, CFG))


def test_soft_command_becomes_the_dwa_choice_as_the_temperature_falls(room):
    cmap, robot = room
    select = jax.jit(dwa.select_control, static_argnames="cfg")
    soft = jax.jit(tune.soft_control, static_argnames="cfg")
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


def test_gradient_matches_central_finite_differences(room):
    cmap, robot = room
    sur = tune.Surrogate.default()._replace(temperature=np.float32(1.0))
    raw = tune.to_raw(W0)
    value, grad = _grad(raw, OPEN, cmap, robot, sur)
    assert np.isclose(value, _loss(raw, OPEN, cmap, robot, sur), rtol=1e-5)
    rng = np.random.default_rng(0)
    directions = [grad / np.linalg.norm(grad), *rng.normal(size=(2, 4))]
    for d in directions:
        d = d / np.linalg.norm(d)
        h = 0.02
        plus = Weights(*(np.float32(r + h * di) for r, di in zip(raw, d, strict=True)))
        minus = Weights(*(np.float32(r - h * di) for r, di in zip(raw, d, strict=True)))
        fd = (_loss(plus, OPEN, cmap, robot, sur) - _loss(minus, OPEN, cmap, robot,
                                                          sur)) / (2 * h)  # fmt: skip
        assert fd == pytest.approx(
            float(grad @ d), rel=0.15, abs=0.05 * np.linalg.norm(grad)
        )


def test_gradients_stay_finite_next_to_walls(room):
    cmap, robot = room
    raw = tune.to_raw(Weights(*np.float32([0.4, 0.1, 0.5, 0.0])))  # phi = 0 too
    value, grad = _grad(raw, NEAR_WALLS, cmap, robot, tune.Surrogate.default())
    assert np.isfinite(value) and np.all(np.isfinite(grad))
    assert np.any(grad != 0)  # the collision penalty and the progress both act


def test_fit_lowers_the_loss_and_keeps_the_weights_positive(room):
    cmap, robot = room
    heading_only = Weights(*np.float32([1.0, 0.02, 0.02, 0.02]))  # slow, wary start
    res = tune.fit(heading_only, OPEN, cmap, robot, cfg=CFG, optimizer=OPT, n_steps=12)
    assert res.history.shape == (13,) and np.all(np.isfinite(res.history))
    assert res.history[-1] < res.history[0] - 0.05  # 0.63 -> 0.48 when written
    assert all(float(w) > 0 for w in res.weights)
    # softplus round trip of the parametrisation
    back = tune.from_raw(tune.to_raw(res.weights))
    np.testing.assert_allclose(np.float32(back), np.float32(res.weights), rtol=1e-4)
