"""The gradient search: optimisers by name, the temperature schedule, positive
weights, fixed minibatches, the same tuned weights for the same seed, and a
resumed run that ends where an uninterrupted one does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from jaxnav.tune import search
from jaxnav.tune.search import TuneSettings
from tests.tune.cases import PAPER_W, room_group


def _quadratic(target):
    """A fake objective: squared distance of the normalised weights to ``target``."""

    def objective(w, temperature, step):
        d = search.normalized(w) - target
        return (d**2).sum(1), 2 * d / w[:, :3].sum(1, keepdims=True), 10, {}

    return objective


@pytest.mark.parametrize("name", search.OPTIMIZERS)
def test_every_listed_optimiser_builds_and_descends(name):
    opt = search.make_optimizer(name, 0.05)
    x = np.full(4, 2.0, np.float32)
    state = opt.init(x)
    for _ in range(3):  # on |x|^2: the updates lower it
        updates, state = opt.update(2 * x, state, x)
        x = x + np.asarray(updates)
    assert np.sum(x**2) < 16.0


@pytest.mark.parametrize(
    "name", ["no_such", "chain", "__import__", "adam w", "ema", "clip", "lbfgs"]
)
def test_unknown_optimiser_names_are_refused(name):
    with pytest.raises(ValueError, match="optax optimiser"):
        search.make_optimizer(name, 0.1)


def test_temperature_schedules_run_from_the_first_value_to_the_last():
    for schedule in ("linear", "geometric"):
        s = TuneSettings(steps=5, temperature=(1.0, 0.1), schedule=schedule)
        temps = [search.temperature_at(s, k) for k in range(5)]
        assert temps[0] == pytest.approx(1.0) and temps[-1] == pytest.approx(0.1)
        assert all(a > b for a, b in zip(temps, temps[1:], strict=False))
    s = TuneSettings(temperature=(0.3, 0.1), schedule="constant")
    assert search.temperature_at(s, 7) == 0.3


@pytest.mark.parametrize("param", search.PARAMS)
def test_weights_stay_positive_and_round_trip(param):
    w = np.array([[0.4, 0.1, 0.5, 0.2], [1e-3, 2.0, 0.3, 1e-4]])
    back, _ = search.from_raw(search.to_raw(w, param), param)
    np.testing.assert_allclose(back, w, rtol=1e-9)
    huge = search.from_raw(np.array([-50.0, 50.0, 0.0, -1e3]), param)[0]
    assert np.all(huge >= 0) and huge[1] > 0
    assert np.all(search.from_raw(np.array([-20.0, 0, 0, 0]), param)[0] > 0)


def test_minibatches_are_fixed_by_seed_and_step_with_fixed_counts():
    s = TuneSettings(batch_size=8, seed=3)
    a = search.minibatch(s, 4, [25, 24])
    assert np.array_equal(a, search.minibatch(s, 4, [25, 24]))
    assert not np.array_equal(a, search.minibatch(s, 5, [25, 24]))
    for step in range(5):
        idx = search.minibatch(s, step, [25, 24])
        assert (idx < 25).sum() == 4 and (idx >= 25).sum() == 4
        assert len(set(idx.tolist())) == 8


def test_multistart_descends_a_quadratic_from_every_start():
    target = np.array([0.5, 0.2, 0.3, 0.4])
    s = TuneSettings(steps=60, starts=4, learning_rate=0.1, clip=0.0)
    state = search.tune(s, _quadratic(target), PAPER_W)
    first = np.array(state.history[0]["loss"])
    last = np.array(state.history[-1]["loss"])
    assert np.all(last < 0.1 * first)
    assert len(state.path) == 60 and np.array(state.path[0]).shape == (4, 4)


def test_resumed_run_ends_where_an_uninterrupted_one_does(tmp_path):
    target = np.array([0.5, 0.2, 0.3, 0.4])
    s = TuneSettings(steps=8, starts=2, seed=5)
    whole = search.tune(s, _quadratic(target), PAPER_W)
    stopped = []

    def stop_at_3(state):
        search.save_state(state, tmp_path / "ck.npz")
        if state.step == 3:
            stopped.append(state.step)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        search.tune(s, _quadratic(target), PAPER_W, on_step=stop_at_3)
    state = search.load_state(tmp_path / "ck.npz", s, PAPER_W)
    assert state.step == 3
    resumed = search.tune(s, _quadratic(target), PAPER_W, state=state)
    np.testing.assert_array_equal(resumed.raw, whole.raw)
    assert resumed.history == whole.history
    assert search.load_state(tmp_path / "none.npz", s, PAPER_W) is None


@pytest.mark.slow  # tunes on the closed loop (~40 s)
def test_the_same_seed_gives_the_same_tuned_weights_on_the_closed_loop():
    g = room_group()
    s = TuneSettings(steps=2, starts=1, batch_size=3, seed=1, learning_rate=0.2)
    objective = search.training_objective([g], s)
    a = search.tune(s, objective, PAPER_W)
    b = search.tune(s, objective, PAPER_W)
    np.testing.assert_array_equal(a.raw, b.raw)
    assert not np.allclose(a.raw, search.to_raw(PAPER_W[None]))  # it moved
    assert a.robot_steps > 0


@pytest.mark.parametrize("param", search.PARAMS)
def test_mission_clip_bounds_each_missions_gradient_before_the_mean(param):
    # reference: the minibatch's per-mission gradients (scale 1), each bounded by
    # hand in the raw parameters' units, then averaged
    from jaxnav.tune.closed_loop import loop_loss
    from jaxnav.types import Weights

    g = room_group()
    s0 = TuneSettings(starts=1, batch_size=3, seed=1, param=param)
    idx = search.minibatch(s0, 0, [g.n])
    k = len(idx)
    w = PAPER_W[None]
    ws = Weights(*np.repeat(np.float32(w), k, axis=0).T)
    res = loop_loss(g.take(idx), ws, s0.loss, 1.0, scale=np.ones(k, np.float32))
    own = np.stack([np.asarray(x) for x in res.grad], -1)  # f[k, 4] per mission
    dw = search.from_raw(search.to_raw(w, param), param)[1]
    norms = np.linalg.norm(own * dw, axis=-1)
    assert np.ptp(norms) > 0
    bound = float(np.mean(np.sort(norms)[:2]))  # bounds all but the smallest
    scale = np.minimum(1.0, bound / norms)
    want = (own * scale[:, None]).sum(0) / k

    free = search.training_objective([g], s0)(w, 1.0, 0)
    s1 = TuneSettings(starts=1, batch_size=3, seed=1, param=param, mission_clip=bound)
    loss, grad, spent, info = search.training_objective([g], s1)(w, 1.0, 0)
    np.testing.assert_allclose(grad[0], want, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(free[1][0], own.sum(0) / k, rtol=1e-5, atol=1e-9)
    assert info["mission_clipped"] == int((norms > bound).sum()) >= 1
    assert free[3]["mission_clipped"] == 0
    np.testing.assert_array_equal(loss, free[0])  # the loss is not touched
    assert spent == free[2]


@pytest.mark.slow  # tunes on the closed loop (~40 s)
def test_the_straight_through_estimator_reaches_the_objective():
    # the objective's loss, gradient and success are those of the loop driven by
    # the hard DWA (tests/tune/test_closed_loop.py checks that loop)
    from jaxnav.tune.closed_loop import loop_loss
    from jaxnav.types import Weights

    g = room_group()
    s = TuneSettings(starts=1, batch_size=3, seed=1, estimator="straight_through")
    idx = search.minibatch(s, 0, [g.n])
    k = len(idx)
    w = PAPER_W[None]
    ws = Weights(*np.repeat(np.float32(w), k, axis=0).T)
    ref = loop_loss(g.take(idx), ws, s.loss, 0.3, scale=np.full(k, 1.0 / k),
                    straight_through=True)  # fmt: skip
    loss, grad, _, info = search.training_objective([g], s)(w, 0.3, 0)
    np.testing.assert_allclose(loss[0], ref.loss.mean(), rtol=1e-6)
    want = np.stack([np.asarray(x) for x in ref.grad], -1).sum(0)
    np.testing.assert_allclose(grad[0], want, rtol=1e-6, atol=1e-12)
    assert info["soft_success"] == ref.success.mean()
    soft = search.training_objective([g], replace(s, estimator="soft"))(w, 0.3, 0)
    assert not np.allclose(soft[0], loss)  # the soft loop's loss is another
    with pytest.raises(ValueError, match="estimator"):
        TuneSettings(estimator="hard")


def _judge_by(target):
    """A fake judge: minus the distance of each normalised setting to ``target``,
    and the settings it saw."""
    seen = []

    def judge(w):
        seen.append(np.array(w))
        return -np.linalg.norm(np.asarray(w) - target, axis=1)

    return judge, seen


def test_exploit_restarts_the_starts_judged_below_the_best_from_it():
    target = np.array([0.5, 0.2, 0.3, 0.4])
    s = TuneSettings(steps=5, starts=3, seed=2, select_every=2, exploit=0.3)
    judge, seen = _judge_by(target)
    state = search.init_state(s, PAPER_W)
    w0 = search.weights_of(state, s)
    scores = -np.linalg.norm(w0 - target, axis=1)
    best = int(np.argmax(scores))
    lost = [i for i in range(3) if i != best]
    new, info = search.exploit(state, s, judge)
    assert info["restarted"] == lost and info["best"] == scores[best]
    # restarted: the best setting times exp(0.3 z), z from the seed and the step
    z = np.random.default_rng([s.seed, 3, 0]).standard_normal((3, 4))
    want = search.to_raw(w0[best] * np.exp(s.exploit * z), s.param)
    np.testing.assert_allclose(new.raw[lost], want[lost], rtol=1e-12)
    np.testing.assert_array_equal(new.raw[best], state.raw[best])
    # the step records what was judged and steps from the restarted weights
    stepped = search.tune_step(state, s, _quadratic(target), judge)
    np.testing.assert_array_equal(np.array(stepped.path[0]), w0)
    np.testing.assert_array_equal(seen[1], w0)
    assert stepped.history[0]["exploit"]["restarted"] == lost
    from_new = search.tune_step(new, replace(s, exploit=0.0), _quadratic(target))
    np.testing.assert_array_equal(stepped.raw, from_new.raw)
    # no select point at step 1: nothing judged
    state = search.tune_step(stepped, s, _quadratic(target), judge)
    assert "exploit" not in state.history[1] and len(seen) == 2
    # at step 2 the pool is every select point so far: step 0's and step 2's
    state = search.tune_step(state, s, _quadratic(target), judge)
    assert len(seen[2]) == 6
    np.testing.assert_array_equal(seen[2][:3], w0)


def test_exploit_keeps_every_start_when_none_is_below_the_best():
    s = TuneSettings(steps=3, starts=2, select_every=1, exploit=0.5)
    state = search.init_state(s, PAPER_W)
    target = _quadratic(np.full(4, 0.3))
    flat = search.tune_step(state, s, target, lambda w: [1.0] * len(w))
    plain = search.tune_step(state, replace(s, exploit=0.0), target)
    np.testing.assert_array_equal(flat.raw, plain.raw)
    assert flat.history[0]["exploit"]["restarted"] == []


def test_a_restarted_start_forgets_its_optimiser_moments():
    target = np.array([0.5, 0.2, 0.3, 0.4])
    s = TuneSettings(steps=4, starts=3, seed=1, select_every=2, exploit=0.2)
    judge, _ = _judge_by(target)
    state = search.init_state(s, PAPER_W)
    for _ in range(2):
        state = search.tune_step(state, s, _quadratic(target), judge)
    new, info = search.exploit(state, s, judge)
    lost = info["restarted"]
    assert lost  # three different starts are not equally far from the target
    fresh = search.make_optimizer(s.optimizer, s.learning_rate).init(
        np.zeros((3, 4), np.float32)
    )
    for old, got, zero in zip(
        *(jax_leaves(x) for x in (state.opt_state, new.opt_state, fresh)), strict=True
    ):
        if old.ndim and old.shape[0] == 3:
            kept = [i for i in range(3) if i not in lost]
            np.testing.assert_array_equal(got[lost], zero[lost])
            np.testing.assert_array_equal(got[kept], old[kept])
        else:
            np.testing.assert_array_equal(got, old)  # the shared step count


def jax_leaves(tree):
    import jax

    return [np.asarray(a) for a in jax.tree.leaves(tree)]


def test_a_resumed_run_with_exploit_ends_where_an_uninterrupted_one_does(tmp_path):
    target = np.array([0.5, 0.2, 0.3, 0.4])
    s = TuneSettings(steps=8, starts=3, seed=4, select_every=3, exploit=0.4)
    whole = search.tune(s, _quadratic(target), PAPER_W, judge=_judge_by(target)[0])

    def stop_at_4(state):
        search.save_state(state, tmp_path / "ck.npz")
        if state.step == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        search.tune(s, _quadratic(target), PAPER_W, on_step=stop_at_4,
                    judge=_judge_by(target)[0])  # fmt: skip
    state = search.load_state(tmp_path / "ck.npz", s, PAPER_W)
    resumed = search.tune(s, _quadratic(target), PAPER_W, state=state,
                          judge=_judge_by(target)[0])  # fmt: skip
    np.testing.assert_array_equal(resumed.raw, whole.raw)
    assert resumed.history == whole.history
    assert any(h.get("exploit", {}).get("restarted") for h in whole.history)


def test_exploit_needs_select_points_and_a_judge():
    with pytest.raises(ValueError, match="exploit"):
        TuneSettings(exploit=0.5)
    s = TuneSettings(select_every=2, exploit=0.5)
    with pytest.raises(ValueError, match="judge"):
        search.tune_step(search.init_state(s, PAPER_W), s, _quadratic(np.ones(4)))
