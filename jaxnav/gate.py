"""Work that only matters where its condition holds, written for one robot and
skipped by a batch in which it holds for no robot (JAX).

:func:`when` is ``fn(*args) if pred else default`` for one robot: a
``lax.cond``. Under ``vmap`` (:mod:`jaxnav.batch`) a ``lax.cond`` on a per-robot
predicate becomes a select that computes ``fn`` for every robot, every step; the
batching rule here instead runs the vmapped ``fn`` only when the predicate holds
for some robot of the batch (``lax.cond`` on ``any``), and keeps ``default`` for
the robots where it does not. The results are those of the select, robot by robot,
up to float rounding (XLA compiles the branch on its own).
Used for the sensed loop's scan, which a lidar slower than the control loop skips
on most steps. Not for what is differentiated (``jax.custom_batching.custom_vmap``
has no reverse-mode rule).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax
from jax.custom_batching import custom_vmap

__all__ = ["when"]


def when(pred, fn, default, *args):
    """``fn(*args)`` where ``pred`` holds, else ``default`` (same structure).

    Args:
        pred: bool[] (one robot).
        fn: a function of ``args``; called only where ``pred`` may hold. It must
            take every traced value it reads as an argument (a batched value it
            closed over would have no batch axis in the batched rule).
        default: what to return otherwise (a pytree like ``fn``'s result).
        args: ``fn``'s arguments (pytrees of arrays).
    """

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
        axes = jax.tree.map(lambda b: 0 if b else None, a_b)

        def run():
            out = jax.vmap(lambda *a: fn(*a), in_axes=tuple(axes))(*args)
            return jax.tree.map(
                lambda o, d: jnp.where(
                    pred.reshape((axis_size,) + (1,) * (o.ndim - 1)), o, d
                ),
                out,
                default,
            )

        default = _like(pred, default)
        out = lax.cond(jnp.any(pred), run, lambda: default)
        return out, jax.tree.map(lambda _: True, out)

    return gated(pred, default, args)


def _like(pred, default):
    """``default`` as it is, with the type of what ``pred`` depends on: under
    ``shard_map`` a constant default is device-invariant while ``fn``'s result
    varies by device, and ``lax.cond`` needs both branches of one type."""
    any_pred = jnp.any(pred)
    return jax.tree.map(lambda d: jnp.where(any_pred, d, d), default)
