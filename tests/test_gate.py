"""jaxnav.gate.when: a per-robot conditional whose batch skips the work when no
robot needs it, with the results of the select it replaces."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.gate import when


def _fn(x, y):
    return jnp.sin(x) * y + 1.0, {"sq": x * x}


def _default(x):
    return jnp.zeros_like(x), {"sq": -jnp.ones_like(x)}


def test_one_robot_takes_the_branch_its_predicate_names():
    x, y = jnp.float32(0.7), jnp.float32(2.0)
    got = jax.jit(lambda p: when(p, _fn, _default(x), x, y))(True)
    np.testing.assert_allclose(got[0], np.sin(0.7) * 2 + 1, rtol=1e-6)
    got = jax.jit(lambda p: when(p, _fn, _default(x), x, y))(False)
    assert float(got[0]) == 0.0 and float(got[1]["sq"]) == -1.0


def test_a_batch_gives_each_robot_what_a_select_gives_it():
    xs = jnp.linspace(-1.0, 1.0, 7)
    pred = jnp.array([True, False, True, False, False, True, False])
    y = jnp.float32(3.0)  # shared by the batch

    def one(p, x):
        return when(p, _fn, _default(x), x, y)

    got = jax.jit(jax.vmap(one))(pred, xs)
    ref = jax.vmap(
        lambda p, x: jax.tree.map(
            lambda a, b: jnp.where(p, a, b), _fn(x, y), _default(x)
        )
    )(pred, xs)
    # (the branch is compiled on its own: float results agree to their rounding)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, atol=1e-6), got, ref)


def test_a_batch_where_no_robot_needs_it_skips_the_work():
    calls = []

    def counted(x):
        jax.debug.callback(lambda: calls.append(1))
        return x + 1.0

    def one(p, x):
        return when(p, counted, jnp.zeros_like(x), x)

    run = jax.jit(jax.vmap(one))
    xs = jnp.arange(5.0)
    out = run(jnp.zeros(5, bool), xs)
    jax.block_until_ready(out)
    assert calls == [] and float(out.sum()) == 0.0
    out = run(jnp.array([False, True, False, False, False]), xs)
    jax.block_until_ready(out)
    assert len(calls) == 1 and list(np.asarray(out)) == [0, 2, 0, 0, 0]


def _lanes_computed(pred, share):
    """How many robots' worth of ``fn`` a batch computes (the sizes a debug
    callback sees), checking its results against the select's."""
    calls = []

    def counted(x, y):
        jax.debug.callback(lambda v: calls.append(np.size(v)), x)
        return _fn(x, y)

    xs = jnp.linspace(-1.0, 1.0, pred.shape[0])
    ys = jnp.linspace(2.0, 3.0, pred.shape[0])

    def one(p, x, y):
        return when(p, counted, _default(x), x, y, share=share)

    out = jax.block_until_ready(jax.jit(jax.vmap(one))(pred, xs, ys))
    ref = jax.vmap(
        lambda p, x, y: jax.tree.map(
            lambda a, b: jnp.where(p, a, b), _fn(x, y), _default(x)
        )
    )(pred, xs, ys)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, atol=1e-6), out, ref)
    return sum(calls)


def test_a_batch_with_few_robots_in_need_computes_only_theirs():
    b = 16  # share 0.25: up to 4 robots are gathered
    few = np.zeros(b, bool)
    few[[3, 11, 15]] = True
    assert _lanes_computed(jnp.asarray(few), 0.25) == 4  # 3 robots, 4 slots
    assert _lanes_computed(jnp.asarray(few), None) == b
    many = np.zeros(b, bool)
    many[::2] = True  # 8 > 4: the whole batch
    assert _lanes_computed(jnp.asarray(many), 0.25) == b
    assert _lanes_computed(jnp.zeros(b, bool), 0.25) == 0
    every = jnp.ones(b, bool)
    assert _lanes_computed(every, 0.25) == b


def test_several_shares_gather_onto_the_smallest_that_holds_the_robots():
    b = 16  # shares 0.25 and 0.5: 4 or 8 slots
    for n, lanes in ((0, 0), (1, 4), (4, 4), (5, 8), (8, 8), (9, b), (b, b)):
        pred = np.zeros(b, bool)
        pred[np.random.default_rng(n).choice(b, n, replace=False)] = True
        assert _lanes_computed(jnp.asarray(pred), (0.25, 0.5)) == lanes, n
        assert _lanes_computed(jnp.asarray(pred), (0.5, 0.25)) == lanes, n  # any order


def test_share_outside_zero_one_is_refused():
    import pytest

    with pytest.raises(ValueError, match="share"):
        when(jnp.bool_(True), _fn, _default(jnp.float32(0)), 1.0, 2.0, share=0.0)
    with pytest.raises(ValueError, match="share"):
        when(jnp.bool_(True), _fn, _default(jnp.float32(0)), 1.0, 2.0,
             share=(0.5, 1.5))  # fmt: skip
