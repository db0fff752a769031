"""The differentiable surrogate of the closed loop (JAX): the soft DWA command and
the loss of one episode.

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
plus a smooth penalty for coming closer than ``margin`` to the map. The surrogate
knows no dynamic obstacles, key nodes or stuck detection: judge tuned weights on
real missions (:mod:`jaxnav.experiments.sweep`, :mod:`jaxnav.batch`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import batch
from jaxnav.control import dwa, dynamics
from jaxnav.control.clearance import lookup_clearance
from jaxnav.presets import paper_config
from jaxnav.types import DWAConfig, Obstacles, State

__all__ = [
    "Episode",
    "Surrogate",
    "TuneConfig",
    "soft_control",
    "episode_loss",
    "episode_losses",
]

Array = Any


class Episode(NamedTuple):
    """Where one surrogate rollout starts and where it heads (leading batch axes in
    :func:`episode_losses`)."""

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


@dataclass(frozen=True)
class TuneConfig:
    """Static part of the surrogate (fixes shapes; a new value recompiles).

    Attributes:
        dwa: the DWA config.
        horizon: closed-loop steps per episode.
        per_episode_map: ``cmap`` has a leading episode axis
            (:func:`jaxnav.maps.clearance.stack_clearance_maps`) instead of being
            shared.
    """

    dwa: DWAConfig = field(default_factory=paper_config)
    horizon: int = 60
    per_episode_map: bool = False


def soft_control(state, target, obstacles, cmap, weights, robot, cfg, temperature):
    """The surrogate's command: the softmax expectation of the admissible samples.

    Args:
        state, target, obstacles, cmap, weights, robot, cfg: as for
            :func:`jaxnav.control.dwa.select_control`.
        temperature: f32[] softmax temperature in units of the admissible scores'
            standard deviation: ``p = softmax(E / (temperature * std(E)))``.

    Returns:
        f32[2] ``[v, w]``: inside the dynamic window (a convex combination of
        samples), or the DWA's braking command when no sample is admissible.
    """
    vel, info = dwa.select_control(state, target, obstacles, cmap, weights, robot, cfg)
    return dwa.soft_select(info, vel, temperature)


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
        gap = lookup_clearance(cmap, new.pose[:2]) - robot.radius
        s = surrogate.softness
        pen = s * jax.nn.softplus((surrogate.margin - gap) / s)
        return new, pen

    final, pens = jax.lax.scan(body, episode.start, None, length=cfg.horizon)
    d0 = _safe_norm(episode.start.pose[:2] - goal)
    d_end = _safe_norm(final.pose[:2] - goal)
    reach = robot.v_max * cfg.dwa.dt * cfg.horizon  # [m] the most progress possible
    return 1.0 + (d_end - d0) / reach + surrogate.collision * jnp.mean(pens)


def episode_losses(weights, episodes, cmap, robot, surrogate, cfg: TuneConfig):
    """:func:`episode_loss` of each episode of a batch (leading ``B``), f32[B];
    ``cmap`` shared or, with ``cfg.per_episode_map``, stacked per episode."""
    one = functools.partial(episode_loss, cfg=cfg)
    return batch.map_episodes(
        one,
        weights,
        episodes,
        cmap,
        robot,
        surrogate,
        per_episode_map=cfg.per_episode_map,
    )
