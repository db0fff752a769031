"""Optimising the weights: gradients against finite differences, finiteness near
walls, and an optax fit that lowers the loss."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.tune import optimize
from jaxnav.tune.surrogate import Surrogate
from jaxnav.types import Weights
from tests.tune.cases import CFG, NEAR_WALLS, OPEN, OPT, W0


def _grad(raw, episodes, cmap, robot, surrogate):
    _, _, value, grad = optimize.update(
        raw, OPT.init(raw), episodes, cmap, robot, surrogate, OPT, CFG
    )
    return float(value), np.asarray(grad, np.float64)


def _loss(raw, episodes, cmap, robot, surrogate):
    return float(optimize.evaluate(raw, episodes, cmap, robot, surrogate, CFG))


def test_gradient_matches_central_finite_differences(room):
    cmap, robot = room
    sur = Surrogate.default()._replace(temperature=np.float32(1.0))
    raw = optimize.to_raw(W0)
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
    raw = optimize.to_raw(Weights(*np.float32([0.4, 0.1, 0.5, 0.0])))  # phi = 0 too
    value, grad = _grad(raw, NEAR_WALLS, cmap, robot, Surrogate.default())
    assert np.isfinite(value) and np.all(np.isfinite(grad))
    assert np.any(grad != 0)  # the collision penalty and the progress both act


def test_fit_lowers_the_loss_and_keeps_the_weights_positive(room):
    cmap, robot = room
    heading_only = Weights(*np.float32([1.0, 0.02, 0.02, 0.02]))  # slow, wary start
    res = optimize.fit(
        heading_only, OPEN, cmap, robot, cfg=CFG, optimizer=OPT, n_steps=12
    )
    assert res.history.shape == (13,) and np.all(np.isfinite(res.history))
    assert res.history[-1] < res.history[0] - 0.05  # 0.63 -> 0.48 when written
    assert all(float(w) > 0 for w in res.weights)
    # softplus round trip of the parametrisation
    back = optimize.from_raw(optimize.to_raw(res.weights))
    np.testing.assert_allclose(np.float32(back), np.float32(res.weights), rtol=1e-4)
