"""Optimisation of the DWA weights on the surrogate (JAX + optax).

Weights are optimised through ``softplus`` (always > 0, :func:`to_raw` /
:func:`from_raw`); :func:`update` is one jitted optax step on the mean
:func:`~jaxnav.tune.surrogate.episode_loss` over a batch of episodes, and :func:`fit`
runs it (default Adam). Tune on the surrogate, then judge the tuned weights on real
missions: the surrogate knows no dynamic obstacles, key nodes or stuck detection.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxnav.control.dwa import COMPILER_OPTIONS
from jaxnav.tune.surrogate import Episode, Surrogate, TuneConfig, episode_losses
from jaxnav.types import ClearanceMap, RobotParams, Weights

__all__ = [
    "TuneResult",
    "loss",
    "to_raw",
    "from_raw",
    "update",
    "evaluate",
    "fit",
]

_MIN_WEIGHT = 1e-4  # weights below this start at it (softplus^-1(0) = -inf)


@dataclass(frozen=True, eq=False)
class TuneResult:
    """What :func:`fit` found: the final weights and the loss before each step."""

    weights: Weights  # float32 NumPy scalars
    history: np.ndarray  # f32[n_steps + 1]: loss before each step and after the last
    raw: Weights  # the unconstrained parameters


def to_raw(weights: Weights) -> Weights:
    """Unconstrained parameters of ``weights`` (inverse softplus; weights below 1e-4
    start at 1e-4)."""
    w = [np.maximum(np.asarray(x, np.float64), _MIN_WEIGHT) for x in weights]
    return Weights(*(np.float32(x + np.log(-np.expm1(-x))) for x in w))


def from_raw(raw: Weights) -> Weights:
    """The weights (``softplus``, always > 0) of unconstrained parameters."""
    return Weights(*(jax.nn.softplus(r) for r in raw))


def loss(raw, episodes, cmap, robot, surrogate, cfg: TuneConfig):
    """Mean :func:`~jaxnav.tune.surrogate.episode_loss` over a batch of episodes
    (leading ``B``), at the weights ``from_raw(raw)``."""
    weights = from_raw(raw)
    return jnp.mean(episode_losses(weights, episodes, cmap, robot, surrogate, cfg))


@functools.partial(
    jax.jit,
    static_argnames=("optimizer", "cfg"),
    compiler_options=COMPILER_OPTIONS,
)
def update(raw, opt_state, episodes, cmap, robot, surrogate, optimizer, cfg):
    """One optax step on the mean loss: ``(raw, opt_state, loss before the step,
    gradient)``."""
    value, grad = jax.value_and_grad(loss)(raw, episodes, cmap, robot, surrogate, cfg)
    updates, opt_state = optimizer.update(grad, opt_state, raw)
    return optax.apply_updates(raw, updates), opt_state, value, grad


@functools.partial(jax.jit, static_argnames="cfg", compiler_options=COMPILER_OPTIONS)
def evaluate(raw, episodes, cmap, robot, surrogate, cfg):
    """:func:`loss`, jitted (one compile per ``cfg`` and shapes)."""
    return loss(raw, episodes, cmap, robot, surrogate, cfg)


def fit(
    weights: Weights,
    episodes: Episode,
    cmap: ClearanceMap,
    robot: RobotParams,
    surrogate: Surrogate | None = None,
    cfg: TuneConfig | None = None,
    optimizer: optax.GradientTransformation | None = None,
    n_steps: int = 50,
) -> TuneResult:
    """Tune the weights on a batch of episodes by gradient descent.

    Args:
        weights: starting weights.
        episodes: :class:`~jaxnav.tune.surrogate.Episode` with leading batch axes.
        cmap: the static clearance map shared by the episodes (or one per episode,
            stacked, with ``cfg.per_episode_map``).
        robot: limits.
        surrogate: surrogate leaves (default
            :meth:`~jaxnav.tune.surrogate.Surrogate.default`).
        cfg: static :class:`~jaxnav.tune.surrogate.TuneConfig` (default: paper DWA,
            60 steps).
        optimizer: an optax optimiser (default ``optax.adam(0.05)``).
        n_steps: optimiser steps.

    Returns:
        A :class:`TuneResult` (one compile per ``cfg``, optimiser and shapes).
    """
    surrogate = Surrogate.default() if surrogate is None else surrogate
    cfg = TuneConfig() if cfg is None else cfg
    optimizer = optax.adam(0.05) if optimizer is None else optimizer
    raw = to_raw(weights)
    opt_state = optimizer.init(raw)
    history = []
    for _ in range(n_steps):
        raw, opt_state, value, _ = update(
            raw, opt_state, episodes, cmap, robot, surrogate, optimizer, cfg
        )
        history.append(float(value))
    history.append(float(evaluate(raw, episodes, cmap, robot, surrogate, cfg)))
    final = Weights(*(np.float32(w) for w in from_raw(raw)))
    return TuneResult(final, np.asarray(history, np.float32), raw)
