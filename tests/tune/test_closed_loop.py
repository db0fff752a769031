"""The closed-loop loss: its gradient against central finite differences in
float64, finite gradients without admissible samples and at the temperature
limits, jit against eager, and the budget count."""

from __future__ import annotations

from dataclasses import replace

import jax
import numpy as np
import pytest

from jaxnav.tune import closed_loop
from jaxnav.tune.closed_loop import LossWeights, loop_loss
from jaxnav.types import Obstacles, State, Weights
from tests.tune.cases import LOOP_CFG, PAPER_W, as_dtype, room_group, weights_rows


def _lw(dtype):
    return LossWeights(*(np.asarray(v, dtype) for v in LossWeights.every_term()))


@pytest.fixture(scope="module")
def group64():
    with jax.enable_x64(True):
        yield room_group(dtype=np.float64)


@pytest.mark.slow  # two float64 compiles of the soft loop and its gradient
def test_gradient_matches_central_finite_differences_in_float64(group64):
    g = group64
    lw = _lw(np.float64)
    with jax.enable_x64(True):
        w = weights_rows(PAPER_W, g.n, np.float64)
        res = loop_loss(g, w, lw, 0.5)
        # the missions switch key node and meet a pop-up disc
        assert np.any(res.key_idx >= 1) and np.any(res.discs_on >= 1)
        grad = np.stack([np.asarray(x) for x in res.grad], -1)  # [B, 4]
        base = np.stack([np.asarray(x) for x in w], -1)
        rng = np.random.default_rng(0)
        h = 1e-7
        for d in rng.normal(size=(3, 4)):
            d /= np.linalg.norm(d)
            plus = loop_loss(
                g, weights_rows(base + h * d, g.n, np.float64), lw, 0.5, grad=False
            ).loss
            minus = loop_loss(
                g, weights_rows(base - h * d, g.n, np.float64), lw, 0.5, grad=False
            ).loss
            fd = (plus - minus) / (2 * h)
            np.testing.assert_allclose(grad @ d, fd, rtol=1e-3, atol=1e-6)


@pytest.mark.slow  # compiles the soft loop and its gradient (~50 s)
def test_gradient_is_finite_when_no_sample_is_admissible():
    # 0.35 m from the wall (inside radius + safety) at the DWA's horizon reading
    # and without the escape buffer: no sample is admissible, the DWA brakes
    cfg = replace(
        LOOP_CFG,
        dwa=replace(LOOP_CFG.dwa, admissibility="horizon", escape_buffer=False),
        max_steps=20,
    )
    g = room_group(starts=((1.35, 6.0, np.pi),), obstacles=(), cfg=cfg)
    res = loop_loss(g, weights_rows(PAPER_W, 1), LossWeights.every_term(), 0.3)
    assert res.n_braking[0] > 0
    assert all(np.all(np.isfinite(x)) for x in res.grad)
    assert np.all(np.isfinite(res.loss))


@pytest.mark.slow  # compiles the soft loop and its gradient (~50 s)
@pytest.mark.parametrize("temperature", [1e-6, 1e6])
def test_gradient_is_finite_at_the_temperature_limits(temperature):
    g = room_group()
    res = loop_loss(
        g, weights_rows(PAPER_W, g.n), LossWeights.every_term(), temperature
    )
    assert all(np.all(np.isfinite(x)) for x in res.grad)
    assert np.all(np.isfinite(res.terms))


@pytest.mark.slow  # ~45 s: two compiled mission losses and their gradients
def test_scale_of_the_weights_does_not_change_the_loss():
    # the softmax temperature is in units of the scores' spread: only ratios count
    g = room_group()
    lw = LossWeights.every_term()
    a = loop_loss(g, weights_rows(PAPER_W, g.n), lw, 0.3)
    b = loop_loss(g, weights_rows(3.0 * PAPER_W, g.n), lw, 0.3, grad=False)
    np.testing.assert_allclose(a.loss, b.loss, rtol=1e-5)
    grad = np.stack([np.asarray(x) for x in a.grad], -1)
    assert np.all(np.abs(grad @ PAPER_W) <= 1e-3 * np.abs(grad).sum(axis=1) + 1e-6)


def _jit_and_eager(grad: bool):
    cfg = replace(LOOP_CFG, max_steps=2)
    g = room_group(starts=((6.5, 9.0, 0.2),), cfg=cfg)
    lw = LossWeights.every_term()
    w = weights_rows(PAPER_W, 1)
    jitted = loop_loss(g, w, lw, 0.3, chunk=1, grad=grad)
    with jax.disable_jit():
        eager = loop_loss(g, w, lw, 0.3, chunk=1, grad=grad)
    np.testing.assert_allclose(jitted.loss, eager.loss, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(jitted.terms, eager.terms, rtol=1e-5, atol=1e-6)
    return jitted, eager


@pytest.mark.slow  # compiles the soft loop and its gradient (~50 s)
def test_jit_gives_the_same_loss_as_eager():
    _jit_and_eager(grad=False)


@pytest.mark.slow  # the eager backward pass takes minutes
def test_jit_gives_the_same_gradient_as_eager():
    jitted, eager = _jit_and_eager(grad=True)
    for a, b in zip(jitted.grad, eager.grad, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_a_mission_loss_does_not_depend_on_its_batch():
    g = room_group()
    lw = LossWeights.every_term()
    full = loop_loss(g, weights_rows(PAPER_W, g.n), lw, 0.3, grad=False)
    one = loop_loss(g.take([1]), weights_rows(PAPER_W, 1), lw, 0.3, grad=False)
    np.testing.assert_allclose(one.loss, full.loss[1:2], rtol=1e-5)


def test_robot_steps_count_the_missions_steps_and_the_gradient_three_times():
    assert closed_loop.robot_steps(np.array([10, 5]), grad=False) == 15
    assert closed_loop.robot_steps(np.array([10, 5]), grad=True) == 45
    g = as_dtype(room_group(), np.float32)
    res = loop_loss(
        g, weights_rows(PAPER_W, g.n), LossWeights.every_term(), 0.3, grad=False
    )
    assert np.all(res.steps <= LOOP_CFG.max_steps) and np.all(res.steps > 0)


def test_a_chunk_boundary_bounds_the_state_cotangent_and_drops_what_is_not_finite():
    pose = np.float32([[3e3, 0, 4e3], [0.3, 0.0, 0.4], [np.nan, 0, 0]])
    g_state = State(pose, np.zeros((3, 2), np.float32))
    zero = Weights(*np.zeros((4, 3), np.float32))
    g_w = Weights(*np.float32([[1, 2, 3], [1, 2, 3], [1, 2, 3], [1, 2, np.inf]]))
    s, g, hit, bad = closed_loop._bound(g_state, zero, g_w)
    norms = np.linalg.norm(np.concatenate([s.pose, s.vel], axis=-1), axis=-1)
    # the first is scaled down to the bound, the direction kept; the second is left
    np.testing.assert_allclose(norms[:2], [closed_loop.STATE_BOUND, 0.5], rtol=1e-6)
    np.testing.assert_allclose(s.pose[0] / norms[0], [0.6, 0.0, 0.8], rtol=1e-6)
    # the third (a NaN cotangent, an infinite weight gradient) adds nothing
    assert norms[2] == 0.0 and hit.tolist() == [True, False, False]
    assert bad.tolist() == [False, False, True]
    np.testing.assert_array_equal(np.stack(g)[:, 2], 0.0)
    np.testing.assert_array_equal(np.stack(g)[:, :2], np.stack(g_w)[:, :2])
    # a normal mission: nothing bound, nothing dropped
    res = loop_loss(room_group(), weights_rows(PAPER_W, room_group().n),
                    LossWeights.default(), 0.3)  # fmt: skip
    assert not res.dropped.any() and np.all(np.isfinite(np.stack(res.grad)))


def test_straight_through_commands_the_argmax_with_the_soft_gradient(room):
    # one DWA step in float64: the value is the argmax command, exactly; the
    # derivative in the weights is soft_select's, by central finite differences
    from jaxnav.control import dwa

    cmap, robot = room
    with jax.enable_x64(True):
        f64 = lambda t: jax.tree.map(lambda a: np.asarray(a, np.float64), t)  # noqa: E731
        cmap64, robot64 = f64(cmap), f64(robot)
        state = State(np.float64([6.5, 9.0, 0.2]), np.float64([0.3, 0.1]))
        target = np.float64([12.0, 7.0])
        none = Obstacles(np.zeros((4, 2)), np.zeros((4, 2)), np.zeros(4),
                         np.zeros(4, bool))  # fmt: skip
        cfg = LOOP_CFG.dwa

        def commands(w):
            vel, info = dwa.select_control(
                state, target, none, cmap64, Weights(*w), robot64, cfg
            )
            soft = dwa.soft_select(info, vel, np.float64(0.5))
            return vel, soft, dwa.straight_through(vel, soft)

        run = jax.jit(commands)
        w = np.float64(PAPER_W)
        hard, soft, ste = (np.asarray(x) for x in run(w))
        np.testing.assert_array_equal(ste, hard)
        assert np.max(np.abs(soft - hard)) > 1e-4  # the two commands differ here
        jac = np.asarray(jax.jit(jax.jacrev(lambda w: commands(w)[2]))(w))  # [2, 4]
        h = 1e-6
        fd = np.stack(
            [
                (np.asarray(run(w + h * e)[1]) - np.asarray(run(w - h * e)[1]))
                / (2 * h)
                for e in np.eye(4)
            ],
            -1,
        )
        assert np.max(np.abs(fd)) > 1e-3  # the soft command moves with the weights
        np.testing.assert_allclose(jac, fd, rtol=1e-4, atol=1e-7)


@pytest.mark.slow  # compiles the soft loop and its gradient (~50 s)
def test_the_straight_through_loop_drives_the_hard_dwa():
    # the loss's forward pass is the hard DWA's run, replanning included: the same
    # steps and outcomes as the hard evaluation; the soft loop drives otherwise
    from jaxnav.tune.evaluation import hard_eval

    g = room_group()
    lw = LossWeights.every_term()
    w = weights_rows(PAPER_W, g.n)
    ste = loop_loss(g, w, lw, 0.3, straight_through=True)
    hard = hard_eval([g], PAPER_W[None])[0]
    np.testing.assert_array_equal(ste.steps, hard.steps)
    np.testing.assert_array_equal(ste.success, hard.success)
    np.testing.assert_array_equal(ste.collided, hard.collided)
    soft = loop_loss(g, w, lw, 0.3, grad=False)
    assert np.any(soft.steps != hard.steps) or np.any(
        np.abs(soft.loss - ste.loss) > 1e-4
    )
    assert all(np.all(np.isfinite(x)) for x in ste.grad)
    assert np.any(np.abs(np.stack(list(ste.grad))) > 0)


@pytest.mark.slow  # compiles the soft loop and its gradient (~50 s)
def test_a_mission_that_arrived_has_the_terminal_terms_of_the_tolerance_circle():
    # arrival is an event: how deep inside the circle the arrival step ends (the
    # step length) must not reach the gradient, or every arrival rewards speed
    g = room_group(starts=((14.3, 6.0, 0.0), (6.5, 9.0, 0.2)), obstacles=())
    only = dict(arrival=1.0, time=0.0, final=1.0, collision=0.0, jerk=0.0)
    lw = LossWeights(**{k: np.float32(v) for k, v in only.items()},
                     margin=np.float32(0.1), softness=np.float32(0.05))  # fmt: skip
    res = loop_loss(g, weights_rows(PAPER_W, g.n), lw, 0.5)
    assert res.success.tolist() == [True, False]
    tol = float(np.asarray(g.specs.params.goal_tolerance)[0])
    d0 = np.linalg.norm(np.asarray(g.specs.goal)[0] - [14.3, 6.0])  # straight route
    np.testing.assert_allclose(res.terms[0, 0], 1.0 / (1.0 + np.exp(3.0)), rtol=1e-5)
    np.testing.assert_allclose(res.terms[0, 2], tol / d0, rtol=1e-4)
    grad = np.stack([np.asarray(x) for x in res.grad], -1)
    assert np.all(grad[0] == 0.0)
    assert np.linalg.norm(grad[1]) > 1e-4  # a robot still on its way is pulled
