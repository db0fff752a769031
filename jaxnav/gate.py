"""Work that only matters where its condition holds, written for one robot and
done by a batch only for the robots where it holds (JAX).

:func:`when` is ``fn(*args) if pred else default`` for one robot: a
``lax.cond``. Under ``vmap`` (:mod:`jaxnav.batch`) a ``lax.cond`` on a per-robot
predicate becomes a select that computes ``fn`` for every robot, every step. The
batching rule here instead

* skips ``fn`` on a step where the predicate holds for no robot of the batch;
* with ``share``, where it holds for at most ``ceil(share B)`` of the ``B`` robots,
  gathers those robots' arguments, runs the vmapped ``fn`` on them alone and
  scatters the results back (work that one robot in a few needs, such as an
  evasion search, then costs a few robots' worth, not the batch's); with several
  shares, on the smallest that holds them all (each is one compiled branch);
* else runs the vmapped ``fn`` on the whole batch;

and keeps ``default`` for the robots where the predicate does not hold. Each robot
gets what the select gives it: ``fn`` is the same per-robot computation however
many robots a branch runs (XLA compiles each branch on its own, so a result may
differ in its last bit where XLA vectorizes a function differently; the mission
tables are checked to be identical, tests/test_regression.py).
The rule batches one vmap: under a second one (a batch of batches) the branch index
is itself batched, and XLA computes every branch for every robot, so a batch of
missions is one flat axis (:func:`jaxnav.batch.simulate_missions`).
Used for the sensed loop's scan, which a lidar slower than the control loop skips
on most steps, and for the loop's aids that only some robots need on a step. Not
for what is differentiated (``jax.custom_batching.custom_vmap`` has no
reverse-mode rule).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.custom_batching import custom_vmap

__all__ = ["when"]


def when(pred, fn, default, *args, share: float | None = None):
    """``fn(*args)`` where ``pred`` holds, else ``default`` (same structure).

    Args:
        pred: bool[] (one robot).
        fn: a function of ``args``; called only where ``pred`` may hold. It must
            take every traced value it reads as an argument (a batched value it
            closed over would have no batch axis in the batched rule).
        default: what to return otherwise (a pytree like ``fn``'s result).
        args: ``fn``'s arguments (pytrees of arrays).
        share: in (0, 1]: a batch in which ``pred`` holds for at most this share
            of its robots computes ``fn`` for those robots only (static; ``None``:
            all robots or none); or a tuple of such shares: the smallest that
            holds the robots where ``pred`` holds.
    """
    shares = () if share is None else tuple(np.atleast_1d(share).tolist())
    if not all(0.0 < s <= 1.0 for s in shares):
        raise ValueError(f"when: share must lie in (0, 1], got {share!r}")

    @custom_vmap
    def gated(pred, default, args):
        default = _like(pred, default)
        return lax.cond(pred, lambda: fn(*args), lambda: default)

    @gated.def_vmap
    def _batched(axis_size, in_batched, pred, default, args):
        p_b, d_b, a_b = in_batched
        pred = pred if p_b else jnp.broadcast_to(pred, (axis_size,))
        default = jax.tree.map(
            lambda d, b: d if b else jnp.broadcast_to(d, (axis_size,) + jnp.shape(d)),
            default,
            d_b,
        )
        axes = tuple(jax.tree.map(lambda b: 0 if b else None, a_b))

        def keep(out, default, hold):
            return jax.tree.map(
                lambda o, d: jnp.where(hold.reshape(hold.shape + (1,) * (o.ndim - 1)),
                                       o, d),  # fmt: skip
                out,
                default,
            )

        def everyone():
            return keep(jax.vmap(fn, in_axes=axes)(*args), default, pred)

        default = _like(pred, default)
        n = jnp.sum(pred.astype(jnp.int32))
        sizes = sorted({max(1, math.ceil(s * axis_size)) for s in shares})
        sizes = [k for k in sizes if k < axis_size]
        if not sizes:
            out = lax.cond(n > 0, everyone, lambda: default)
            return out, jax.tree.map(lambda _: True, out)

        def few(k):
            # the first k robots where pred holds; the rest of the k slots point
            # past the batch (gathered clipped, dropped when scattered)
            (idx,) = jnp.nonzero(pred, size=k, fill_value=axis_size)
            sub = jax.tree.map(
                lambda a, b: jnp.take(a, idx, axis=0, mode="clip") if b else a,
                args,
                a_b,
            )
            out = jax.vmap(fn, in_axes=axes)(*sub)
            return jax.tree.map(
                lambda d, o: d.at[idx].set(o.astype(d.dtype), mode="drop"),
                default,
                out,
            )

        # 0: nobody; 1 + i: the i-th size holds them; 1 + len(sizes): everyone
        branch = jnp.where(n == 0, 0, 1 + jnp.sum(n > jnp.asarray(sizes)))
        fews = [lambda k=k: few(k) for k in sizes]
        out = lax.switch(branch, [lambda: default, *fews, everyone])
        return out, jax.tree.map(lambda _: True, out)

    return gated(pred, default, args)


def _like(pred, default):
    """``default`` as it is, with the type of what ``pred`` depends on: under
    ``shard_map`` a constant default is device-invariant while ``fn``'s result
    varies by device, and ``lax.cond`` needs both branches of one type."""
    any_pred = jnp.any(pred)
    return jax.tree.map(lambda d: jnp.where(any_pred, d, d), default)
