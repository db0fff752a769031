"""Every vmap over robots x weight settings x missions: the only module that
applies ``vmap``.

Everything in :mod:`jaxnav.control`, :mod:`jaxnav.mission.loop` and
:mod:`jaxnav.tune` handles one robot (one mission, one episode) and one weight
setting. Here it is vmapped and jitted once per static config; weights, robot limits
and specs are array leaves, so new values never recompile (new shapes or a new
config do). Axis order: weight settings, then robots.

* :func:`select_controls`: DWA steps of robots x weight settings, outputs
  ``[n_weights, n_robots, ...]``.
* :func:`select_controls_flat`: DWA steps of one flat batch ``B``; by default every
  leaf of ``states``, ``targets``, ``obstacles`` and ``weights`` has a leading ``B``
  axis and ``cmap`` and ``robot`` are shared. Pass ``in_axes`` (a hashable pytree
  prefix, as in :func:`jax.vmap`) to batch other leaves, e.g.
  ``robot=RobotParams(0, None, ...)`` to sweep one limit.
* :func:`simulate_missions`: whole missions of robots x weight settings.
* :func:`simulate_flat`: a flat batch of missions, scanned in chunks on the host and
  stopped once all are done; :func:`simulate_list` stacks lists of per-mission specs,
  maps and weight settings for it.
* :func:`map_episodes`: a per-episode function (the tuning loss of
  :mod:`jaxnav.tune`, passed in) over a batch of episodes.

Inputs are stacked on the NumPy side (:func:`jaxnav.mission.spec.stack_pytrees`,
:func:`jaxnav.maps.clearance.stack_clearance_maps`).
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from jaxnav._compat import moved_names
from jaxnav.control import dwa
from jaxnav.maps import clearance as _clearance
from jaxnav.mission import loop
from jaxnav.mission import spec as _spec
from jaxnav.mission.chunks import run_chunks
from jaxnav.types import (
    ClearanceMap,
    DWAConfig,
    Obstacles,
    RobotParams,
    State,
    Weights,
)

__all__ = [
    "FLAT_AXES",
    "select_controls",
    "select_controls_flat",
    "simulate_missions",
    "simulate_flat",
    "simulate_list",
    "map_episodes",
]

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
        with_info: also return the :class:`~jaxnav.control.dwa.DWAInfo` (static).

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
        with_info: also return the :class:`~jaxnav.control.dwa.DWAInfo` (static).
        in_axes: static, hashable ``in_axes`` for ``(states, targets, obstacles, cmap,
            weights, robot)``; NamedTuples of ints/None select single leaves.

    Returns:
        ``vels`` f32[B, 2] (and ``info`` with leaves ``[B, ...]``).
    """
    one = functools.partial(_one, cfg=cfg, with_info=with_info)
    return jax.vmap(one, in_axes=in_axes)(
        states, targets, obstacles, cmap, weights, robot
    )


# -------------------------------------------------------------------- missions


def _mission_one(spec, cmap, weights, cfg):
    return loop.mission(spec, cmap, weights, cfg)


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "per_robot_map"),
    compiler_options=_COMPILER_OPTIONS,
)
def simulate_missions(specs, cmap, weights, cfg, per_robot_map: bool = False):
    """Whole missions for ``R`` robots (scenarios) under each of ``W`` weight settings.

    Args:
        specs: :class:`~jaxnav.mission.spec.MissionSpec` with leading ``R`` axes.
        cmap: one shared :class:`ClearanceMap`, or with ``per_robot_map=True`` maps
            stacked by :func:`~jaxnav.maps.clearance.stack_clearance_maps`
            (leading ``R``).
        weights: :class:`Weights` with leaves f32[W].
        cfg: static :class:`~jaxnav.mission.spec.MissionConfig`.
        per_robot_map: static; whether ``cmap`` has a leading robot axis.

    Returns:
        ``(metrics, trajectories)``: :class:`~jaxnav.mission.loop.MissionMetrics`
        with leaves ``[W, R, ...]`` and f32[W, R, max_steps + 1, 6]. No replanning
        (:func:`simulate_flat` serves it between chunks).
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
    return jax.vmap(loop.init_carry, in_axes=(0, 0 if per_robot_map else None))(
        specs, cmap
    )


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "n_steps", "per_robot_map"),
    compiler_options=_COMPILER_OPTIONS,
)
def _advance_flat(carry, specs, cmap, weights, cfg, n_steps, per_robot_map):
    one = functools.partial(loop.advance, cfg=cfg, n_steps=n_steps)
    map_axis = 0 if per_robot_map else None
    return jax.vmap(one, in_axes=(0, 0, map_axis, 0))(carry, specs, cmap, weights)


def simulate_flat(
    specs, cmap, weights, cfg, per_robot_map=False, chunk=100, replanner=None
):
    """A flat batch of ``B`` missions, stopped early once all are done.

    The scan runs in chunks of ``chunk`` steps (one compile per ``(cfg, chunk)`` and
    batch shape) and stops after the first chunk in which every mission is done.
    Between chunks, ``replanner`` serves the missions that ask for a new plan (on
    the host, for those missions only; the batch stays one compiled call per chunk).

    Args:
        specs: :class:`~jaxnav.mission.spec.MissionSpec`, leading ``B``.
        cmap: shared :class:`ClearanceMap`, or stacked per mission
            (``per_robot_map=True``).
        weights: :class:`Weights`, leaves f32[B].
        cfg: static :class:`~jaxnav.mission.spec.MissionConfig`.
        per_robot_map: whether ``cmap`` has a leading ``B`` axis.
        chunk: steps per compiled call (replanning happens between them).
        replanner: ``replanner(carry, specs) -> (carry, specs)`` on writable NumPy
            copies (:class:`jaxnav.mission.replan.Replanner`), or ``None``: missions
            that ask for a new plan go on with the old one.

    Returns:
        ``(metrics, trajectories, steps_run)``: NumPy
        :class:`~jaxnav.mission.loop.MissionMetrics` with leaves ``[B, ...]``,
        f32[B, max_steps + 1, 6] (:data:`~jaxnav.mission.loop.TRAJECTORY_COLUMNS`)
        and the number of scan steps actually executed.
    """
    carry = _init_flat(specs, cmap, per_robot_map)
    first = np.asarray(loop.trajectory_row(carry))[:, None]

    def advance(c, sp):
        return _advance_flat(c, sp, cmap, weights, cfg, chunk, per_robot_map)

    carry, rows, steps_run = run_chunks(
        advance, carry, specs, cfg.max_steps, chunk, replanner
    )
    rows = [first, *rows]
    traj = np.concatenate(rows, axis=1)[:, : cfg.max_steps + 1]
    if traj.shape[1] < cfg.max_steps + 1:  # stopped early: repeat the final rows
        tail = np.repeat(traj[:, -1:], cfg.max_steps + 1 - traj.shape[1], axis=1)
        traj = np.concatenate([traj, tail], axis=1)
    met = jax.tree.map(np.asarray, loop.metrics(carry, cfg))
    return met, traj, steps_run


def simulate_list(specs, cmaps, weights, cfg, chunk=100, shape=None, replanner=None):
    """:func:`simulate_flat` of missions given as lists, each with its own map and
    weight setting.

    Args:
        specs: ``B`` :class:`~jaxnav.mission.spec.MissionSpec` (NumPy leaves).
        cmaps: ``B`` :class:`ClearanceMap`, padded to one ``shape`` (default: the
            largest) by :func:`~jaxnav.maps.clearance.stack_clearance_maps`.
        weights: ``B`` :class:`Weights` of scalars.
        cfg: static :class:`~jaxnav.mission.spec.MissionConfig`.
        chunk: scan steps per compiled call.
        shape: ``(rows, cols)`` of the stacked fields.
        replanner: as for :func:`simulate_flat`.

    Returns:
        As :func:`simulate_flat`.
    """
    return simulate_flat(
        _spec.stack_pytrees(specs),
        _clearance.stack_clearance_maps(cmaps, shape),
        _spec.stack_pytrees(weights),
        cfg,
        per_robot_map=True,
        chunk=chunk,
        replanner=replanner,
    )


# -------------------------------------------------------------------- episodes


def map_episodes(fn, weights, episodes, cmap, *shared, per_episode_map=False):
    """``fn(weights, episode, cmap, *shared)`` for each episode of a batch (not
    jitted: traced inside the caller's jit, e.g. :func:`jaxnav.tune.optimize.update`).

    Args:
        fn: a function of one episode, e.g. :func:`jaxnav.tune.surrogate.episode_loss`
            with its static config bound.
        weights: one weight setting (shared).
        episodes: a pytree with leading ``B`` axes.
        cmap: shared :class:`ClearanceMap`, or stacked per episode
            (``per_episode_map=True``).
        shared: further arguments shared by every episode.
        per_episode_map: static; whether ``cmap`` has a leading ``B`` axis.

    Returns:
        ``fn``'s outputs with a leading ``B`` axis.
    """
    map_axis = 0 if per_episode_map else None
    in_axes = (None, 0, map_axis) + (None,) * len(shared)
    return jax.vmap(fn, in_axes=in_axes)(weights, episodes, cmap, *shared)


# the stacking helpers moved to the NumPy side (deprecated here for one release,
# CHANGELOG.md; imported above as modules, so that these names stay deprecated)
__getattr__ = moved_names(
    "jaxnav.batch",
    (),
    {
        "stack_pytrees": (_spec, "stack_pytrees"),
        "stack_clearance_maps": (_clearance, "stack_clearance_maps"),
    },
)
