"""Batched, jitted DWA entry points: the only module that applies ``vmap``.

Every function in :mod:`jaxnav.dwa` handles one robot and one weight setting. Here
they are vmapped and jitted once per static :class:`~jaxnav.types.DWAConfig`; weights
and robot limits are array leaves, so new values never recompile (new shapes or a new
``cfg`` do).

* :func:`select_controls`: robots x weight settings, outputs ``[n_weights, n_robots,
  ...]`` (weights axis first).
* :func:`select_controls_flat`: one flat batch ``B``; by default every leaf of
  ``states``, ``targets``, ``obstacles`` and ``weights`` has a leading ``B`` axis and
  ``cmap`` and ``robot`` are shared. Pass ``in_axes`` (a hashable pytree prefix, as
  in :func:`jax.vmap`) to batch other leaves, e.g. ``robot=RobotParams(0, None, ...)``
  to sweep one limit.
"""

from __future__ import annotations

import functools

import jax

from jaxnav import dwa
from jaxnav.types import (
    ClearanceMap,
    DWAConfig,
    Obstacles,
    RobotParams,
    State,
    Weights,
)

__all__ = ["FLAT_AXES", "select_controls", "select_controls_flat"]

_COMPILER_OPTIONS = dwa.COMPILER_OPTIONS

# in_axes of (states, targets, obstacles, cmap, weights, robot) for the flat batch
FLAT_AXES = (0, 0, 0, None, 0, None)


def _one(states, targets, obstacles, cmap, weights, robot, cfg, with_info):
    vel, info = dwa.select_control(
        states, targets, obstacles, cmap, weights, robot, cfg
    )
    return (vel, info) if with_info else vel


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "with_info"),
    compiler_options=_COMPILER_OPTIONS,
)
def select_controls(
    states: State,
    targets,
    obstacles: Obstacles,
    cmap: ClearanceMap,
    weights: Weights,
    robot: RobotParams,
    cfg: DWAConfig,
    with_info: bool = True,
):
    """DWA steps for ``n_robots`` robots under each of ``n_weights`` weight settings.

    Args:
        states: per robot, ``pose`` f32[R, 3] and ``vel`` f32[R, 2].
        targets: f32[R, 2] local targets [m].
        obstacles: per robot, padded dynamic discs (leaves with leading ``R``).
        cmap: shared static clearance field.
        weights: leaves f32[W].
        robot: shared limits (scalar leaves).
        cfg: static config.
        with_info: also return the :class:`~jaxnav.dwa.DWAInfo` (static).

    Returns:
        ``vels`` f32[W, R, 2] (and ``info`` with leaves ``[W, R, ...]``).
    """
    one = functools.partial(_one, cfg=cfg, with_info=with_info)
    over_robots = jax.vmap(one, in_axes=(0, 0, 0, None, None, None))
    over_weights = jax.vmap(over_robots, in_axes=(None, None, None, None, 0, None))
    return over_weights(states, targets, obstacles, cmap, weights, robot)


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "with_info", "in_axes"),
    compiler_options=_COMPILER_OPTIONS,
)
def select_controls_flat(
    states: State,
    targets,
    obstacles: Obstacles,
    cmap: ClearanceMap,
    weights: Weights,
    robot: RobotParams,
    cfg: DWAConfig,
    with_info: bool = True,
    in_axes=FLAT_AXES,
):
    """DWA steps for a flat batch of ``B`` (robot, weight setting) pairs.

    Args:
        states, targets, obstacles, weights: leaves with a leading ``B`` axis (by
            default; see ``in_axes``).
        cmap: static clearance field (shared by default).
        robot: limits (shared by default).
        cfg: static config.
        with_info: also return the :class:`~jaxnav.dwa.DWAInfo` (static).
        in_axes: static, hashable ``in_axes`` for ``(states, targets, obstacles, cmap,
            weights, robot)``; NamedTuples of ints/None select single leaves.

    Returns:
        ``vels`` f32[B, 2] (and ``info`` with leaves ``[B, ...]``).
    """
    one = functools.partial(_one, cfg=cfg, with_info=with_info)
    return jax.vmap(one, in_axes=in_axes)(
        states, targets, obstacles, cmap, weights, robot
    )


# ------------------------------------------------------------- closed-loop missions
# (appended by the mission helper; the DWA entry points above are unchanged)


def stack_pytrees(items):
    """Stack same-structure pytrees (e.g. :class:`jaxnav.mission.MissionSpec` or
    :class:`~jaxnav.types.Weights`) along a new leading axis: NumPy leaves ``[n, ...]``.
    """
    import numpy as np

    return jax.tree.map(lambda *leaves: np.stack(leaves), *items)


def stack_clearance_maps(cmaps, shape=None) -> ClearanceMap:
    """Stack clearance maps of different sizes into one batched :class:`ClearanceMap`.

    Each field is padded at its high-row / high-column side to a common shape with
    a blocked value (``min(field) - resolution``, always negative), so lookups in the
    padding read as obstacles; origins and resolutions stay per map.

    Args:
        cmaps: sequence of :class:`ClearanceMap` (from ``dwa.make_clearance_map``).
        shape: ``(rows, cols)`` to pad to (default: the largest of the inputs).

    Returns:
        A :class:`ClearanceMap` with leaves ``[n, rows, cols]``, ``[n, 2]``, ``[n]``.
    """
    import numpy as np

    fields = [np.asarray(c.field, dtype=np.float32) for c in cmaps]
    if shape is None:
        shape = tuple(max(f.shape[i] for f in fields) for i in (0, 1))
    out = []
    for f, c in zip(fields, cmaps, strict=True):
        if f.shape[0] > shape[0] or f.shape[1] > shape[1]:
            raise ValueError(f"clearance field {f.shape} does not fit shape {shape}")
        blocked = min(float(f.min()), 0.0) - float(c.resolution)
        pad = ((0, shape[0] - f.shape[0]), (0, shape[1] - f.shape[1]))
        out.append(np.pad(f, pad, constant_values=blocked))
    return ClearanceMap(
        field=np.stack(out),
        origin=np.stack([np.asarray(c.origin, np.float32) for c in cmaps]),
        resolution=np.stack([np.asarray(c.resolution, np.float32) for c in cmaps]),
    )


def _mission_one(spec, cmap, weights, cfg):
    from jaxnav import mission

    return mission.mission(spec, cmap, weights, cfg)


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "per_robot_map"),
    compiler_options=_COMPILER_OPTIONS,
)
def simulate_missions(specs, cmap, weights, cfg, per_robot_map: bool = False):
    """Whole missions for ``R`` robots (scenarios) under each of ``W`` weight settings.

    Args:
        specs: :class:`jaxnav.mission.MissionSpec` with leading ``R`` axes.
        cmap: one shared :class:`ClearanceMap`, or with ``per_robot_map=True`` maps
            stacked by :func:`stack_clearance_maps` (leading ``R``).
        weights: :class:`Weights` with leaves f32[W].
        cfg: static :class:`jaxnav.mission.MissionConfig`.
        per_robot_map: static; whether ``cmap`` has a leading robot axis.

    Returns:
        ``(metrics, trajectories)``: :class:`jaxnav.mission.MissionMetrics` with
        leaves ``[W, R, ...]`` and f32[W, R, max_steps + 1, 5].
    """
    one = functools.partial(_mission_one, cfg=cfg)
    map_axis = 0 if per_robot_map else None
    over_robots = jax.vmap(one, in_axes=(0, map_axis, None))
    over_weights = jax.vmap(over_robots, in_axes=(None, None, 0))
    return over_weights(specs, cmap, weights)


@functools.partial(
    jax.jit, static_argnames=("per_robot_map",), compiler_options=_COMPILER_OPTIONS
)
def _init_flat(specs, cmap, per_robot_map):
    from jaxnav import mission

    return jax.vmap(mission.init_carry, in_axes=(0, 0 if per_robot_map else None))(
        specs, cmap
    )


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "n_steps", "per_robot_map"),
    compiler_options=_COMPILER_OPTIONS,
)
def _advance_flat(carry, specs, cmap, weights, cfg, n_steps, per_robot_map):
    from jaxnav import mission

    one = functools.partial(mission.advance, cfg=cfg, n_steps=n_steps)
    map_axis = 0 if per_robot_map else None
    return jax.vmap(one, in_axes=(0, 0, map_axis, 0))(carry, specs, cmap, weights)


def simulate_flat(specs, cmap, weights, cfg, per_robot_map=False, chunk=100):
    """A flat batch of ``B`` missions, stopped early once all are done.

    The scan runs in chunks of ``chunk`` steps (one compile per ``(cfg, chunk)`` and
    batch shape) and stops after the first chunk in which every mission is done.

    Args:
        specs: :class:`jaxnav.mission.MissionSpec`, leading ``B``.
        cmap: shared :class:`ClearanceMap`, or stacked per mission
            (``per_robot_map=True``).
        weights: :class:`Weights`, leaves f32[B].
        cfg: static :class:`jaxnav.mission.MissionConfig`.
        per_robot_map: whether ``cmap`` has a leading ``B`` axis.
        chunk: steps per compiled call.

    Returns:
        ``(metrics, trajectories, steps_run)``: NumPy
        :class:`jaxnav.mission.MissionMetrics` with leaves ``[B, ...]``,
        f32[B, max_steps + 1, 5] and the number of scan steps actually executed.
    """
    import numpy as np

    from jaxnav import mission

    carry = _init_flat(specs, cmap, per_robot_map)
    rows = [np.concatenate([carry.state.pose, carry.state.vel], axis=-1)[:, None]]
    steps_run = 0
    while steps_run < cfg.max_steps:
        carry, part = _advance_flat(
            carry, specs, cmap, weights, cfg, chunk, per_robot_map
        )
        steps_run += chunk
        rows.append(np.asarray(part))
        if bool(np.all(np.asarray(carry.done))):
            break
    traj = np.concatenate(rows, axis=1)[:, : cfg.max_steps + 1]
    if traj.shape[1] < cfg.max_steps + 1:  # stopped early: repeat the final rows
        tail = np.repeat(traj[:, -1:], cfg.max_steps + 1 - traj.shape[1], axis=1)
        traj = np.concatenate([traj, tail], axis=1)
    met = jax.tree.map(np.asarray, mission.metrics(carry, cfg))
    return met, traj, min(steps_run, cfg.max_steps)


__all__ += [
    "stack_pytrees",
    "stack_clearance_maps",
    "simulate_missions",
    "simulate_flat",
]


# ------------------------------------------------------------ gradient tuning


def _surrogate_one(weights, episode, cmap, robot, surrogate, cfg):
    from jaxnav import tune

    return tune.episode_loss(weights, episode, cmap, robot, surrogate, cfg)


def surrogate_losses(weights, episodes, cmap, robot, surrogate, cfg):
    """:func:`jaxnav.tune.episode_loss` for a batch of episodes (not jitted: it is
    traced inside :func:`jaxnav.tune.update`).

    Args:
        weights: one weight setting (scalar leaves).
        episodes: :class:`jaxnav.tune.Episode` with leading ``B``.
        cmap: shared, or stacked per episode (``cfg.per_episode_map``).
        robot, surrogate: shared.
        cfg: static :class:`jaxnav.tune.TuneConfig`.

    Returns:
        f32[B] losses.
    """
    one = functools.partial(_surrogate_one, cfg=cfg)
    map_axis = 0 if cfg.per_episode_map else None
    return jax.vmap(one, in_axes=(None, 0, map_axis, None, None))(
        weights, episodes, cmap, robot, surrogate
    )


__all__ += ["surrogate_losses"]
