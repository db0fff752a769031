"""Gradient tuning of the DWA evaluation weights (JAX + optax): a smooth surrogate of
the closed loop, its loss, and the optax update step.

The DWA commands the admissible sample with the largest score ``E`` (an argmax, so
the command is piecewise constant in the weights and its gradient is zero almost
everywhere). The surrogate commands the softmax expectation instead,
``u = sum_i p_i [v_i, w_i]`` with ``p = softmax(E / (temperature std(E)))`` over the
admissible samples, the temperature in units of their standard deviation (the DWA's
braking command when none is admissible); as the temperature goes to 0 it becomes the
DWA's own choice. The normalised terms do not depend on the weights, so ``u`` is
smooth in them, and so is the rolled-out trajectory between the (state-dependent)
changes of the admissible set.

Loss of one :class:`Episode` (a start state and a goal on a static map; no dynamic
obstacles), over ``cfg.horizon`` steps of the soft closed loop with exact arc motion::

    L = 1 + (|p_H - goal| - |p_0 - goal|) / (v_max H dt)
        + collision * mean_t  s softplus((margin - gap_t) / s)

with ``gap_t`` the static clearance of the robot's disc at step ``t`` [m] and ``s``
the softness [m]: 0 for straight full-speed progress toward the goal (1 for none),
plus a smooth penalty for coming closer than ``margin`` to the map. Weights are
optimised through ``softplus`` (always > 0). :func:`fit` runs an optax optimiser
(default Adam) on the mean loss over a batch of episodes; tune on the surrogate, then
judge the tuned weights on real missions (:mod:`jaxnav.sweep`,
:func:`jaxnav.batch.simulate_missions`): the surrogate knows no dynamic obstacles,
key nodes or stuck detection.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxnav import dwa, dynamics
from jaxnav.types import ClearanceMap, DWAConfig, Obstacles, RobotParams, State, Weights

__all__ = [
    "Episode",
    "Surrogate",
    "TuneConfig",
    "TuneResult",
    "soft_control",
    "episode_loss",
    "loss",
    "to_raw",
    "from_raw",
    "update",
    "evaluate",
    "fit",
]

Array = Any
_MIN_WEIGHT = 1e-4  # weights below this start at it (softplus^-1(0) = -inf)


class Episode(NamedTuple):
    """Where one surrogate rollout starts and where it heads (leading batch axes
    under :func:`jaxnav.batch.surrogate_losses`)."""

    start: State
    goal: Array  # f32[2] [m]


class Surrogate(NamedTuple):
    """Array leaves of the surrogate (sweepable, never recompile)."""

    temperature: Array  # softmax(E / (temperature * std of the admissible E))
    margin: Array  # [m] clearance below which the collision penalty grows
    softness: Array  # [m] width of the penalty's softplus
    collision: Array  # weight of the collision penalty

    @classmethod
    def default(cls) -> Surrogate:
        """Temperature 0.3, margin 0.2 m, softness 0.05 m, collision weight 1."""
        f = np.float32
        return cls(f(0.3), f(0.2), f(0.05), f(1.0))


def _paper_dwa() -> DWAConfig:
    from jaxnav.presets import paper_config

    return paper_config()


@dataclass(frozen=True)
class TuneConfig:
    """Static part of the surrogate (fixes shapes; a new value recompiles).

    Attributes:
        dwa: the DWA config.
        horizon: closed-loop steps per episode.
        per_episode_map: ``cmap`` has a leading episode axis
            (:func:`jaxnav.batch.stack_clearance_maps`) instead of being shared.
    """

    dwa: DWAConfig = field(default_factory=_paper_dwa)
    horizon: int = 60
    per_episode_map: bool = False


@dataclass(frozen=True, eq=False)
class TuneResult:
    """What :func:`fit` found: the final weights and the loss before each step."""

    weights: Weights  # float32 NumPy scalars
    history: np.ndarray  # f32[n_steps + 1]: loss before each step and after the last
    raw: Weights  # the unconstrained parameters


def soft_control(state, target, obstacles, cmap, weights, robot, cfg, temperature):
    """The surrogate's command: the softmax expectation of the admissible samples.

    Args:
        state, target, obstacles, cmap, weights, robot, cfg: as for
            :func:`jaxnav.dwa.select_control`.
        temperature: f32[] softmax temperature in units of the admissible scores'
            standard deviation: ``p = softmax(E / (temperature * std(E)))``.

    Returns:
        f32[2] ``[v, w]``: inside the dynamic window (a convex combination of
        samples), or the DWA's braking command when no sample is admissible.
    """
    vel, info = dwa.select_control(state, target, obstacles, cmap, weights, robot, cfg)
    adm = info.admissible
    # temperature in units of the admissible scores' standard deviation: the softmax,
    # like the argmax, ignores the weights' overall scale (E is linear in them)
    # (inadmissible scores are -1e30: replaced before any arithmetic, as where's
    # other branch still enters the gradient)
    n = jnp.maximum(jnp.sum(adm), 1)
    mean = jnp.sum(jnp.where(adm, info.score, 0.0)) / n
    centred = jnp.where(adm, info.score - mean, 0.0)
    scale = temperature * jnp.sqrt(jnp.sum(centred * centred) / n + 1e-24)
    logits = jnp.where(adm, centred / scale, -1e30)
    p = jax.nn.softmax(logits)
    soft = p @ info.vels
    return jnp.where(info.any_admissible, soft, vel)


def _safe_norm(d):
    return jnp.sqrt(jnp.sum(d * d) + 1e-12)


def episode_loss(weights, episode, cmap, robot, surrogate, cfg: TuneConfig):
    """The surrogate loss of one episode (module docstring). f32[]."""
    n = cfg.dwa.max_obstacles
    none = Obstacles(
        xy=jnp.zeros((n, 2), jnp.float32),
        vel=jnp.zeros((n, 2), jnp.float32),
        radius=jnp.zeros((n,), jnp.float32),
        active=jnp.zeros((n,), bool),
    )
    goal = episode.goal

    def body(state, _):
        u = soft_control(state, goal, none, cmap, weights, robot, cfg.dwa,
                         surrogate.temperature)  # fmt: skip
        new = dynamics.step(state, u, cfg.dwa.dt)
        gap = dwa.lookup_clearance(cmap, new.pose[:2]) - robot.radius
        s = surrogate.softness
        pen = s * jax.nn.softplus((surrogate.margin - gap) / s)
        return new, pen

    final, pens = jax.lax.scan(body, episode.start, None, length=cfg.horizon)
    d0 = _safe_norm(episode.start.pose[:2] - goal)
    d_end = _safe_norm(final.pose[:2] - goal)
    reach = robot.v_max * cfg.dwa.dt * cfg.horizon  # [m] the most progress possible
    return 1.0 + (d_end - d0) / reach + surrogate.collision * jnp.mean(pens)


def to_raw(weights: Weights) -> Weights:
    """Unconstrained parameters of ``weights`` (inverse softplus; weights below 1e-4
    start at 1e-4)."""
    w = [np.maximum(np.asarray(x, np.float64), _MIN_WEIGHT) for x in weights]
    return Weights(*(np.float32(x + np.log(-np.expm1(-x))) for x in w))


def from_raw(raw: Weights) -> Weights:
    """The weights (``softplus``, always > 0) of unconstrained parameters."""
    return Weights(*(jax.nn.softplus(r) for r in raw))


def loss(raw, episodes, cmap, robot, surrogate, cfg: TuneConfig):
    """Mean :func:`episode_loss` over a batch of episodes (leading ``B``)."""
    from jaxnav import batch

    return jnp.mean(
        batch.surrogate_losses(from_raw(raw), episodes, cmap, robot, surrogate, cfg)
    )


@functools.partial(
    jax.jit,
    static_argnames=("optimizer", "cfg"),
    compiler_options=dwa.COMPILER_OPTIONS,
)
def update(raw, opt_state, episodes, cmap, robot, surrogate, optimizer, cfg):
    """One optax step on the mean loss: ``(raw, opt_state, loss before the step,
    gradient)``."""
    value, grad = jax.value_and_grad(loss)(raw, episodes, cmap, robot, surrogate, cfg)
    updates, opt_state = optimizer.update(grad, opt_state, raw)
    return optax.apply_updates(raw, updates), opt_state, value, grad


@functools.partial(
    jax.jit, static_argnames="cfg", compiler_options=dwa.COMPILER_OPTIONS
)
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
        episodes: :class:`Episode` with leading batch axes.
        cmap: the static clearance map shared by the episodes (or one per episode,
            stacked, with ``cfg.per_episode_map``).
        robot: limits.
        surrogate: surrogate leaves (default :meth:`Surrogate.default`).
        cfg: static :class:`TuneConfig` (default: paper DWA, 60 steps).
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
