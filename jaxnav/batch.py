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
* :func:`scans`: lidar scans (:mod:`jaxnav.sense.lidar`) of a batch of poses in one
  world; :func:`scan`: one scan of a :class:`~jaxnav.maps.grid.GridMap`, NumPy in
  and out (``jaxnav scan``).
* :func:`local_mesh`: the 1-D :class:`~jax.sharding.Mesh` of this process's devices;
  :func:`simulate_flat` and :func:`simulate_list` take ``mesh=`` to shard the batch
  axis of each chunk over it (``shard_map``: every device runs the vmapped missions
  of its slice, no communication), the batch padded to a multiple of the device
  count, and to at least two missions per device, with missions that are done from
  the start and dropped again. With ``block=b`` the batch runs instead in
  blocks of ``b`` missions on every device (``b x devices`` a call, each block
  until its own missions are done; two calls in flight, so that one's replanning
  on the host overlaps the other's call); with ``slices`` in longer runs, whose
  ``b`` lanes are refilled with the run's next mission as missions end. Every
  device then runs the same compiled shape, and each block or run sees only its
  own missions, whatever the device count, so a mission's row is the same bit for
  bit on 1 and on N devices. Without blocks it
  is not: XLA:CPU's fast math orders float operations by the per-device shape
  (2-4 of 1,000 random-suite rows differed in their last bits between 1 and 2
  devices, 0 with blocks). Sweeps use
  :func:`sweep_block` (:data:`CPU_BLOCK` on CPU).

Inputs are stacked on the NumPy side (:func:`jaxnav.mission.spec.stack_pytrees`,
:func:`jaxnav.maps.clearance.stack_clearance_maps`).
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxnav._compat import moved_names
from jaxnav.control import dwa
from jaxnav.maps import clearance as _clearance
from jaxnav.maps import occupancy as _occupancy
from jaxnav.mission import loop
from jaxnav.mission import spec as _spec
from jaxnav.mission.chunks import IN_FLIGHT, chunk_steps, run_together
from jaxnav.presets import SENSOR, SENSOR_BEAMS
from jaxnav.sense import lidar
from jaxnav.types import (
    ClearanceMap,
    DWAConfig,
    Obstacles,
    OccupancyGrid,
    RobotParams,
    SensorParams,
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
    "BATCH_AXIS",
    "local_mesh",
    "padded_size",
    "CPU_BLOCK",
    "REFILL",
    "block_size",
    "idle_lane_share",
    "sweep_block",
    "Scan",
    "scans",
    "scan",
]

_COMPILER_OPTIONS = dwa.COMPILER_OPTIONS  # the bare DWA step
_LOOP_OPTIONS = dwa.LOOP_COMPILER_OPTIONS  # the closed loop

# in_axes of (states, targets, obstacles, cmap, weights, robot) for the flat batch
FLAT_AXES = (0, 0, 0, None, 0, None)
BATCH_AXIS = "batch"  # the mesh axis the batch of missions is sharded over
# missions per device at least: XLA:CPU compiles a batch of 1 differently (its
# degenerate axis removed), and its rows differ from larger batches' in the last bit
_MIN_PER_DEVICE = 2
# [missions per device per call] of a blocked run on CPU. Measured on 2 cores (500
# random-suite missions, one device, one block at a time): blocks of 64,
# 128 and 512 took 9.3, 9.2 and 9.1 s; each call stops when its own missions are
# done. Changing it changes results' last bits, so sweeps record it.
CPU_BLOCK = 128
# missions initialized together when freed lanes are refilled (one compiled shape)
REFILL = 4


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


def _mission_one(spec, maps, weights, cfg):
    return loop.mission(spec, maps[0], weights, cfg, maps[1])


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "per_robot_map"),
    compiler_options=_LOOP_OPTIONS,
)
def simulate_missions(
    specs, cmap, weights, cfg, per_robot_map: bool = False, world=None
):
    """Whole missions for ``R`` robots (scenarios) under each of ``W`` weight settings.

    Args:
        specs: :class:`~jaxnav.mission.spec.MissionSpec` with leading ``R`` axes.
        cmap: one shared :class:`ClearanceMap`, or with ``per_robot_map=True`` maps
            stacked by :func:`~jaxnav.maps.clearance.stack_clearance_maps`
            (leading ``R``).
        weights: :class:`Weights` with leaves f32[W].
        cfg: static :class:`~jaxnav.mission.spec.MissionConfig`.
        per_robot_map: static; whether ``cmap`` (and ``world``) has a leading robot
            axis.
        world: the true :class:`~jaxnav.types.OccupancyGrid` the lidar casts
            against (a sensed ``cfg`` only), shared or per robot as ``cmap``.

    Returns:
        ``(metrics, trajectories)``: :class:`~jaxnav.mission.loop.MissionMetrics`
        with leaves ``[W, R, ...]`` and f32[W, R, max_steps + 1, 6]. No replanning
        (:func:`simulate_flat` serves it between chunks).

    The ``W x R`` missions run as one flat batch, weight-major, so each row is the
    one :func:`simulate_flat` gives that mission in a batch of the same lanes, bit
    for bit. A second vmap over the weights would make the loop's gated aids
    (:func:`jaxnav.gate.when`: a branch chosen per batch) compute every branch,
    every step (it ran at a third to a half of the flat rate). With
    ``per_robot_map`` the maps are repeated for each weight setting, as a flat
    batch holds them (memory ``W x`` the maps).
    """
    n_w, n_r = _leading(weights, "weights"), _leading(specs, "specs")

    def tiled(a):  # [R, ...] -> [W * R, ...]: lane w * R + r is robot r
        return jnp.broadcast_to(a[None], (n_w, *a.shape)).reshape(-1, *a.shape[1:])

    lanes_w = jax.tree.map(lambda a: jnp.repeat(a, n_r, axis=0), weights)
    maps = (cmap, world)
    if per_robot_map:
        maps = jax.tree.map(tiled, maps)
    one = functools.partial(_mission_one, cfg=cfg)
    out = jax.vmap(one, in_axes=(0, 0 if per_robot_map else None, 0))(
        jax.tree.map(tiled, specs), maps, lanes_w
    )
    return jax.tree.map(lambda a: a.reshape(n_w, n_r, *a.shape[1:]), out)


def _leading(tree, name: str) -> int:
    """The one leading axis length of every leaf of ``tree``."""
    sizes = {jnp.shape(a)[0] if jnp.ndim(a) else None for a in jax.tree.leaves(tree)}
    if len(sizes) != 1 or None in sizes:
        raise ValueError(f"{name}: every leaf needs the same leading axis, got "
                         f"{sorted(sizes, key=str)}")  # fmt: skip
    return sizes.pop()


@functools.partial(
    jax.jit, static_argnames=("cfg", "per_robot_map"), compiler_options=_LOOP_OPTIONS
)
def _init_flat(specs, maps, cfg, per_robot_map):
    def one(spec, m):
        return loop.init_carry(spec, m[0], cfg, m[1])

    return jax.vmap(one, in_axes=(0, 0 if per_robot_map else None))(specs, maps)


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "n_steps", "per_robot_map"),
    compiler_options=_LOOP_OPTIONS,
)
def _advance_flat(carry, specs, maps, weights, cfg, n_steps, per_robot_map):
    map_axis = 0 if per_robot_map else None
    return jax.vmap(_advance_one(cfg, n_steps), in_axes=(0, 0, map_axis, 0))(
        carry, specs, maps, weights
    )


def _advance_one(cfg, n_steps):
    """``advance(carry, spec, maps, weights)`` of one mission, ``maps = (cmap,
    world)`` (``world``: ``None`` unless sensed)."""

    def one(carry, spec, maps, weights):
        return loop.advance(carry, spec, maps[0], weights, cfg, n_steps, maps[1])

    return one


def simulate_flat(
    specs,
    cmap,
    weights,
    cfg,
    per_robot_map=False,
    chunk=100,
    replanner=None,
    mesh: Mesh | None = None,
    block: int | None = None,
    world=None,
    on_done=None,
    slices=None,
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
        mesh: shard the batch over this 1-D mesh of local devices
            (:func:`local_mesh`), padding ``B`` to a multiple of its size (at least
            two missions per device); ``None``: one device, unsharded.
        block: run the batch in blocks of ``block`` missions per device
            (``min(block, B)``, at least 2; the last one's idle lanes hold its last
            mission, done from the start), each until its own missions are done,
            on two pools of one block per device, two calls in flight
            (:func:`~jaxnav.mission.chunks.run_together`); the rows then do not
            depend on the device count (bit for bit on CPU). ``replanner`` must
            then offer ``lanes(index)``, as
            :class:`~jaxnav.mission.replan.Replanner` does. ``None``: one call.
        slices: with ``block``, runs of consecutive missions instead of the blocks
            (their lengths, summing to ``B``): a device's ``block`` lanes take one
            run at a time and give a lane the run's next mission as soon as its
            own is done (refilled), so a run does not wait for its slowest
            mission while others are left; the rows do not depend on the device
            count either (a run's lanes see only its own missions).
        world: the true :class:`~jaxnav.types.OccupancyGrid` the lidar casts
            against (a sensed ``cfg`` only): shared, or stacked per mission as
            ``cmap`` (:func:`jaxnav.maps.occupancy.stack_occupancy`).
        on_done: with ``block``, ``on_done(indices, metrics)`` after each call in
            which missions ended: their batch indices (int[k]) and NumPy
            :class:`~jaxnav.mission.loop.MissionMetrics` (leaves ``[k, ...]``),
            e.g. to save a sweep's parts as they complete.

    Returns:
        ``(metrics, trajectories, steps_run)``: NumPy
        :class:`~jaxnav.mission.loop.MissionMetrics` with leaves ``[B, ...]``,
        f32[B, max_steps + 1, 6] (:data:`~jaxnav.mission.loop.TRAJECTORY_COLUMNS`)
        and the number of scan steps actually executed (the longest call's).
    """
    maps = (cmap, world)
    if block is not None:
        specs, weights = jax.tree.map(np.asarray, (specs, weights))
        if per_robot_map:
            maps = jax.tree.map(np.asarray, maps)

        def take(ks):  # the inputs of missions ks, stacked (writable copies)
            sp, w = jax.tree.map(lambda a: a[ks], (specs, weights))
            return sp, (jax.tree.map(lambda a: a[ks], maps) if per_robot_map
                        else maps), w  # fmt: skip

        n = int(np.shape(specs.goal)[0])
        return _simulate_blocks(n, take, None if per_robot_map else maps, cfg,
                                chunk, replanner, mesh, block, on_done,
                                slices)  # fmt: skip
    if mesh is not None:
        size = padded_size(int(np.shape(specs.goal)[0]), mesh.size)
        return _simulate_sharded(specs, maps, weights, cfg, per_robot_map, chunk,
                                 replanner, mesh, size)  # fmt: skip
    return _simulate_one(specs, maps, weights, cfg, per_robot_map, chunk, replanner)


def _simulate_one(specs, maps, weights, cfg, per_robot_map, chunk, replanner):
    """:func:`simulate_flat` on one device, unsharded, in one call."""
    carry = _init_flat(specs, maps, cfg, per_robot_map)
    first = np.asarray(loop.trajectory_row(carry))[:, None] if cfg.record else None

    def advance(c, sp):
        return _advance_flat(c, sp, maps, weights, cfg, chunk, per_robot_map)

    run = chunk_steps(advance, carry, specs, cfg.max_steps, chunk, replanner)
    carry, rows, steps_run = run_together([run])[0]
    return _finish(carry, [first, *rows], cfg, steps_run)


def _finish(carry, rows, cfg, steps_run, n=None):
    """``(metrics, trajectories, steps_run)`` of a finished carry and its rows (the
    first ``n`` missions; no rows, f32[B, 0, 6], unless ``cfg.record``)."""
    met = jax.tree.map(lambda a: np.asarray(a)[:n], loop.metrics(carry, cfg))
    if not cfg.record:
        width = len(loop.TRAJECTORY_COLUMNS)
        return met, np.zeros((met.steps.shape[0], 0, width), np.float32), steps_run
    traj = _fit_rows(np.concatenate(rows, axis=1)[:n], cfg.max_steps + 1)
    return met, traj, steps_run


def _fit_rows(traj: np.ndarray, length: int) -> np.ndarray:
    """Trajectory rows f32[..., t, 6] as f32[..., length, 6]: cut, or, where the
    run stopped early, the final row repeated (a done mission's carry is frozen)."""
    traj = traj[..., :length, :]
    tail = np.repeat(traj[..., -1:, :], length - traj.shape[-2], axis=-2)
    return np.concatenate([traj, tail], axis=-2)


# -------------------------------------------------------------------- sharding


def local_mesh(devices=None) -> Mesh:
    """The 1-D mesh (axis :data:`BATCH_AXIS`) of ``devices`` (default: every device
    of this process, :func:`jax.local_devices`; with several processes joined by
    :func:`jax.distributed.initialize`, each shards its own chunks over its own
    devices)."""
    devices = jax.local_devices() if devices is None else list(devices)
    return Mesh(np.array(devices), (BATCH_AXIS,))


def padded_size(n: int, n_devices: int, block: int | None = None) -> int:
    """The batch a sharded run of ``n`` missions on ``n_devices`` computes: a
    multiple of ``n_devices``, at least two missions per device; with ``block``
    (:func:`simulate_flat`), a multiple of :func:`block_size` x ``n_devices``."""
    if block is None:
        return max(_MIN_PER_DEVICE, -(-n // n_devices)) * n_devices
    per_call = block_size(n, block) * n_devices
    return -(-n // per_call) * per_call


def block_size(n: int, block: int) -> int:
    """Missions per device per call of a blocked run of ``n`` missions: ``block``,
    or ``n`` when fewer, and at least two. It does not depend on the device count."""
    return max(_MIN_PER_DEVICE, min(block, n))


def idle_lane_share(steps, block: int, chunk: int, n_devices: int = 1,
                    slices=None) -> float:  # fmt: skip
    """The share of the lane-steps a blocked run (:func:`simulate_flat` with
    ``block``) computes for missions already done, or for idle lanes.

    It replays the run's schedule: :data:`~jaxnav.mission.chunks.IN_FLIGHT` pools
    of ``n_devices`` x lanes, taking turns, each call ``chunk`` steps of every lane;
    each device's lanes hold one run of missions (``slices``; default the blocks) at
    a time; a mission holds its lane for ``max(ceil(steps / chunk), 1)`` calls, and
    the run's next mission takes the lane after that call; a device whose run is
    over takes the next run. An unblocked run is one pool of the whole batch
    (``block = B``) with nothing left to take.

    Args:
        steps: int[B], each mission's steps until it was done, in the batch's order
            (:class:`~jaxnav.mission.loop.MissionMetrics` ``steps``).
        block, chunk, n_devices, slices: as the run was given them.

    Returns:
        ``1 - sum(steps) / lane_steps``, in [0, 1).
    """
    steps = np.asarray(steps, np.int64)
    if steps.size == 0:
        return 0.0
    lanes, slices = _lanes_and_slices(steps.size, block, slices)
    calls = np.maximum(-(-steps // chunk), 1).tolist()
    bounds = np.cumsum([0, *slices]).tolist()
    runs = iter(zip(bounds[:-1], bounds[1:], strict=True))

    def new_run():  # [its missions not begun, the calls its busy lanes still need]
        run = next(runs, None)
        if run is None:
            return None
        left = iter(calls[run[0] : run[1]])
        return [left, list(itertools.islice(left, lanes))]

    pools = []
    for _ in range(IN_FLIGHT):
        devices = [new_run() for _ in range(n_devices)]
        if any(d is not None for d in devices):
            pools.append(devices)
    lane_steps = 0
    while pools:
        for devices in list(pools):
            lane_steps += n_devices * lanes * chunk
            for i, dev in enumerate(devices):
                if dev is None:
                    continue
                busy = [c - 1 for c in dev[1] if c > 1]
                busy += list(itertools.islice(dev[0], len(dev[1]) - len(busy)))
                dev[1] = busy
                if not busy:
                    devices[i] = new_run()
            if all(d is None for d in devices):
                pools.remove(devices)
    return 1.0 - float(steps.sum()) / lane_steps


def _lanes_and_slices(n: int, block: int, slices):
    """``(lanes per device, run lengths)`` of a blocked run of ``n`` missions:
    the runs given (``block`` lanes), or blocks of :func:`block_size`."""
    if slices is None:
        lanes = block_size(n, block)
        return lanes, [min(lanes, n - lo) for lo in range(0, n, lanes)]
    slices = [int(x) for x in slices]
    if sum(slices) != n or min(slices) < 1:
        raise ValueError(f"slices {slices} do not split the {n} missions")
    return max(_MIN_PER_DEVICE, block), slices


def sweep_block() -> int | None:
    """The ``block`` sweeps run with: :data:`CPU_BLOCK` on CPU, where rows must not
    depend on the device count; ``None`` (one call, split over the devices) on
    other backends."""
    return CPU_BLOCK if jax.default_backend() == "cpu" else None


@functools.lru_cache(maxsize=64)
def _sharded(mesh: Mesh, cfg, n_steps: int, per_robot_map: bool):
    """``(init, advance)`` jitted over ``mesh``: each device runs the vmapped
    missions of its slice of the batch (``shard_map``; no collectives)."""
    b, rep = P(BATCH_AXIS), P()
    map_spec = b if per_robot_map else rep
    map_axis = 0 if per_robot_map else None
    def init_one(spec, m):
        return loop.init_carry(spec, m[0], cfg, m[1])

    init = jax.vmap(init_one, in_axes=(0, map_axis))
    advance = jax.vmap(_advance_one(cfg, n_steps), in_axes=(0, 0, map_axis, 0))
    init = jax.shard_map(init, mesh=mesh, in_specs=(b, map_spec), out_specs=b)
    advance = jax.shard_map(
        advance, mesh=mesh, in_specs=(b, b, map_spec, b), out_specs=(b, b)
    )
    shard, shared = NamedSharding(mesh, b), NamedSharding(mesh, rep)
    map_shard = shard if per_robot_map else shared
    init = jax.jit(
        init,
        in_shardings=(shard, map_shard),
        out_shardings=shard,
        compiler_options=_LOOP_OPTIONS,
    )
    advance = jax.jit(
        advance,
        in_shardings=(shard, shard, map_shard, shard),
        out_shardings=(shard, shard),
        compiler_options=_LOOP_OPTIONS,
    )
    return init, advance, shard, map_shard


def _pad(tree, n_pad: int):
    """NumPy leaves with the last batch entry repeated ``n_pad`` times."""
    if n_pad == 0:
        return jax.tree.map(np.asarray, tree)
    return jax.tree.map(
        lambda a: np.concatenate([a, np.repeat(np.asarray(a)[-1:], n_pad, 0)]), tree
    )


def _pad_batch(specs, maps, weights, n_pad: int, per_robot_map: bool):
    """``(specs, maps, weights)`` as NumPy, each mission's leaves (and its maps, when
    per mission) with the last mission repeated ``n_pad`` times."""
    maps = _pad(maps, n_pad) if per_robot_map else maps
    return _pad(specs, n_pad), maps, _pad(weights, n_pad)


def _simulate_sharded(specs, maps, weights, cfg, per_robot_map, chunk, replanner,
                      mesh, size):  # fmt: skip
    """:func:`simulate_flat` over ``mesh`` in one call of ``size`` missions (``B``
    padded with missions done from the start)."""
    run = _sharded_run(specs, maps, weights, cfg, per_robot_map, chunk, replanner,
                       mesh, size)  # fmt: skip
    return run_together([run])[0]


def _sharded_run(specs, maps, weights, cfg, per_robot_map, chunk, replanner, mesh,
                 size):  # fmt: skip
    """:func:`_simulate_sharded` as a run for :func:`~jaxnav.mission.chunks.
    run_together`."""
    n = int(np.shape(specs.goal)[0])
    n_pad = size - n
    specs, maps, weights = _pad_batch(specs, maps, weights, n_pad, per_robot_map)
    init, advance_fn, shard, map_shard = _sharded(mesh, cfg, chunk, per_robot_map)
    # host arrays are placed explicitly (with several processes jit refuses them)
    maps = jax.device_put(maps, map_shard)
    weights = jax.device_put(weights, shard)
    carry = init(jax.device_put(specs, shard), maps)
    if n_pad:  # the padding missions are done from the start (they never step)
        carry = _done_from(carry, n)
    first = np.asarray(loop.trajectory_row(carry))[:, None] if cfg.record else None

    def advance(c, sp):  # a no-op put for arrays already there
        return advance_fn(*jax.device_put((c, sp), shard), maps, weights)

    carry, rows, steps_run = yield from chunk_steps(
        advance, carry, specs, cfg.max_steps, chunk, replanner
    )
    return _finish(carry, [first, *rows], cfg, steps_run, n)


def _done_from(carry, n: int):
    """``carry`` on the host with every mission from the ``n``-th on done."""
    carry = jax.tree.map(np.array, carry)
    carry.done[n:] = True
    return carry


def _simulate_blocks(n: int, take, shared, cfg, chunk, replanner, mesh, block,
                     on_done=None, slices=None):  # fmt: skip
    """:func:`simulate_flat` of ``n`` missions in runs (``slices``: consecutive
    runs of missions, by their lengths; default runs of ``block_size``, the
    blocks) on :data:`~jaxnav.mission.chunks.IN_FLIGHT` pools of ``lanes`` per
    device (:func:`_pool`): a device's lanes take one run at a time and refill a
    lane with the run's next mission as soon as its mission is done; when the
    run's missions are all done they take the next run. One pool's replanning on
    the host overlaps the other's call (:func:`~jaxnav.mission.chunks.run_together`).

    ``take(ks)`` gives the stacked NumPy ``(specs, maps, weights)`` of missions
    ``ks`` (``maps = (cmap, world)``; with ``shared`` maps, ``shared`` itself), so
    only the lanes' inputs are ever stacked. A run's lanes see only its own
    missions (its idle lanes hold its last mission, done from the start), so its
    rows do not depend on the device count, nor on which pool or device ran it.
    """
    per_robot_map = shared is None
    lanes, slices = _lanes_and_slices(n, block, slices)
    bounds = np.cumsum([0, *slices])
    runs = iter(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))
    n_dev = 1 if mesh is None else mesh.size
    init, advance, put_maps = _lane_calls(cfg, chunk, per_robot_map, mesh)

    def init_narrow(sp, mp):  # on one device, shared maps or the missions' own
        return _init_flat(sp, mp if per_robot_map else shared, cfg, per_robot_map)

    done: list = []  # per call that ended missions: (their indices, their metrics)
    traces: dict = {}  # mission -> its trajectory rows (cfg.record)
    pools = [_pool(runs, take, lanes, n_dev, init, init_narrow, advance, put_maps,
                   cfg, chunk, replanner, done, traces, on_done)
             for _ in range(IN_FLIGHT)]  # fmt: skip
    steps_run = max(run_together(pools))
    order = np.argsort(np.concatenate([ks for ks, _ in done]), kind="stable")
    met = jax.tree.map(lambda *a: np.concatenate(a)[order], *(m for _, m in done))
    width = len(loop.TRAJECTORY_COLUMNS)
    if not cfg.record:
        return met, np.zeros((n, 0, width), np.float32), steps_run
    traj = np.stack([_fit_rows(np.concatenate(traces[k]), cfg.max_steps + 1)
                     for k in range(n)])  # fmt: skip
    return met, traj, steps_run


def _lane_calls(cfg, chunk: int, per_robot_map: bool, mesh):
    """``(init(specs, maps), advance(carry, specs, maps, weights), put_maps)`` of a
    pool's calls: jitted on one device, or over ``mesh`` (inputs placed there)."""
    if mesh is None:
        def init(sp, m):
            return _init_flat(sp, m, cfg, per_robot_map)

        def advance(c, sp, m, w):
            return _advance_flat(c, sp, m, w, cfg, chunk, per_robot_map)

        return init, advance, jax.device_put
    init_fn, advance_fn, shard, map_shard = _sharded(mesh, cfg, chunk, per_robot_map)

    def init(sp, m):
        return init_fn(jax.device_put(sp, shard), m)

    def advance(c, sp, m, w):  # a no-op put for arrays already there
        return advance_fn(*jax.device_put((c, sp), shard), m, jax.device_put(w, shard))

    return init, advance, lambda m: jax.device_put(m, map_shard)


def _pool(runs, take, lanes: int, n_dev: int, init, init_narrow, advance, put_maps,
          cfg, chunk: int, replanner, done, traces, on_done=None):  # fmt: skip
    """One pool of ``lanes`` missions on each of ``n_dev`` devices as a run for
    :func:`~jaxnav.mission.chunks.run_together` (a generator that returns the steps
    it ran).

    Each device's lanes hold one run of missions (``runs``: an iterator of
    ``(lo, hi)`` batch index ranges, shared with the other pools) at a time. After
    each call of ``chunk`` steps it puts the missions that are done (or at
    ``cfg.max_steps``) into ``done`` (their indices and NumPy metrics; their
    trajectory rows stay in ``traces``; then ``on_done``) and the run's next
    missions into the freed lanes; a device whose run is over takes the next run
    into all its lanes (the lanes no mission is left for hold the run's last
    mission, done from the start). A run's first missions get their initial carries
    from one ``init`` of the whole pool, a refilled lane from ``init_narrow`` of
    :data:`REFILL` missions (one shape each: the sensed robot's first scan costs a
    few robots', not the pool's, and a mission's carry does not depend on how many
    lanes were freed with it). Then it serves the replanning requests. It ends when
    no device has a run left.
    """
    slot = np.full(n_dev * lanes, -1)  # the mission in each lane (-1: idle)
    queues = [iter(())] * n_dev  # each device's run: the missions it has not begun
    live = [False] * n_dev  # whether the device holds a run
    state = {}

    def put(js, sp, mp, w):  # inputs of missions into lanes js
        for dst, src in ((state["specs"], sp), (state["weights"], w)) + (
            ((state["maps"], mp),) if mp is not state["maps"] else ()
        ):
            for a, b in zip(jax.tree.leaves(dst), jax.tree.leaves(src), strict=True):
                a[js] = b[: len(js)]

    def set_carry(js, fresh):
        for a, b in zip(jax.tree.leaves(state["carry"]), jax.tree.leaves(fresh),
                        strict=True):  # fmt: skip
            a[js] = b

    def fill(js, ks):  # a run's missions ks into lanes js: inputs, initial carries
        sp, mp, w = take(np.asarray(ks))
        if not state:
            state.update(specs=sp, maps=mp, weights=w)
            state["dev_maps"] = put_maps(mp)
            state["carry"] = jax.tree.map(np.array, init(sp, state["dev_maps"]))
            return
        put(js, sp, mp, w)
        if mp is not state["maps"]:
            state["dev_maps"] = put_maps(state["maps"])
        fresh = jax.tree.map(np.asarray, init(state["specs"], state["dev_maps"]))
        set_carry(js, jax.tree.map(lambda b: b[js], fresh))

    def refill(js, ks):  # missions ks into freed lanes js, initialized REFILL at once
        changed = False
        for g in range(0, len(ks), REFILL):
            kg, jg = ks[g : g + REFILL], js[g : g + REFILL]
            sp, mp, w = take(np.asarray(kg + [kg[-1]] * (REFILL - len(kg))))
            put(jg, sp, mp, w)
            changed |= mp is not state["maps"]
            fresh = jax.tree.map(np.asarray, init_narrow(sp, mp))
            n = len(kg)
            set_carry(jg, jax.tree.map(lambda b, n=n: b[:n], fresh))
        if changed:
            state["dev_maps"] = put_maps(state["maps"])

    def start_runs(devices):  # a new run on each of these devices (all lanes)
        js_all, ks_all, idle = [], [], []
        for i in devices:
            run = next(runs, None)
            live[i] = run is not None
            if run is None:
                continue
            lo, hi = run
            queues[i] = iter(range(lo, hi))
            ks = list(itertools.islice(queues[i], lanes))
            js = np.arange(i * lanes, (i + 1) * lanes)
            slot[js] = -1
            slot[js[: len(ks)]] = ks
            js_all.append(js)
            ks_all.append(ks + [hi - 1] * (lanes - len(ks)))  # idle: the last one
            idle.append(js[len(ks):])
        if not js_all:
            return np.zeros(0, int)
        js = np.concatenate(js_all)
        if not state:  # the first fill: every lane of the pool, idle ones too
            first = np.concatenate([np.asarray(k) for k in ks_all])
            ks_full = np.full(n_dev * lanes, first[0])
            ks_full[js] = first
            fill(None, ks_full)
        else:
            fill(js, np.concatenate([np.asarray(k) for k in ks_all]))
        carry = state["carry"]
        carry.done[np.concatenate(idle)] = True
        for i in range(n_dev):  # lanes of devices with no run: done
            if not live[i]:
                carry.done[i * lanes : (i + 1) * lanes] = True
        return js[slot[js] >= 0]

    def started(js):
        if cfg.record and len(js):
            row = np.asarray(loop.trajectory_row(state["carry"]))
            for j in js:
                traces[int(slot[j])] = [row[j : j + 1]]

    def serve():
        c = state["carry"]
        if replanner is not None and np.any(c.replan & ~c.done):
            replanner.lanes(slot)(c, state["specs"])  # in place

    started(start_runs(range(n_dev)))
    if not any(live):
        return 0
    serve()  # requests at the start (a first plan)
    steps_run = 0
    while True:
        carry, part = advance(state["carry"], state["specs"], state["dev_maps"],
                              state["weights"])  # fmt: skip
        steps_run += chunk
        yield  # the call runs; the other pool dispatches or replans meanwhile
        carry = state["carry"] = jax.tree.map(np.array, carry)
        busy = slot >= 0
        if part is not None:
            part = np.asarray(part)
            for j in np.flatnonzero(busy):
                traces[int(slot[j])].append(part[j])
        finished = np.flatnonzero(busy & (carry.done | (carry.steps >= cfg.max_steps)))
        if finished.size:
            # elementwise of each mission's frozen carry, as at the end of the run;
            # of the whole pool, so that eager JAX compiles its ops for one shape
            met = jax.tree.map(lambda a, f=finished: np.asarray(a)[f],
                               loop.metrics(carry, cfg))  # fmt: skip
            ks = slot[finished].copy()
            done.append((ks, met))
            if on_done is not None:
                on_done(ks, met)
        slot[finished] = -1
        js_new, ks_new = [], []
        for j in finished.tolist():  # the run's next missions into freed lanes
            k = next(queues[j // lanes], None)
            if k is not None:
                js_new.append(j)
                ks_new.append(k)
        if js_new:
            slot[js_new] = ks_new
            refill(np.asarray(js_new), ks_new)
            started(js_new)
        over = [i for i in range(n_dev) if live[i]
                and not np.any(slot[i * lanes : (i + 1) * lanes] >= 0)]  # fmt: skip
        if over:
            started(start_runs(over))
        if not any(live):
            return steps_run
        serve()


def simulate_list(
    specs,
    cmaps,
    weights,
    cfg,
    chunk=100,
    shape=None,
    replanner=None,
    mesh=None,
    block=None,
    worlds=None,
    on_done=None,
    slices=None,
):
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
        replanner, mesh, block, on_done, slices: as for :func:`simulate_flat`; with
            ``block`` only the lanes' maps are stacked, as missions take them.
        worlds: ``B`` :class:`~jaxnav.types.OccupancyGrid` (a sensed ``cfg`` only),
            padded to one shape (:func:`~jaxnav.maps.occupancy.stack_occupancy`).

    Returns:
        As :func:`simulate_flat`.
    """
    if block is not None:  # the lanes' inputs stacked as they are filled
        if shape is None:
            shape = tuple(max(np.shape(c.field)[i] for c in cmaps) for i in (0, 1))
        w_shape = None if worlds is None else tuple(
            max(np.shape(g.cells)[i] for g in worlds) for i in (0, 1))  # fmt: skip

        def take(ks):
            ks = np.asarray(ks).tolist()
            cm = _clearance.stack_clearance_maps([cmaps[k] for k in ks], shape)
            world = None if worlds is None else _occupancy.stack_occupancy(
                [worlds[k] for k in ks], w_shape)  # fmt: skip
            sp, w = (_spec.stack_pytrees([x[k] for k in ks]) for x in (specs, weights))
            return sp, jax.tree.map(np.asarray, (cm, world)), w

        return _simulate_blocks(len(specs), take, None, cfg, chunk, replanner, mesh,
                                block, on_done, slices)  # fmt: skip
    return simulate_flat(
        _spec.stack_pytrees(specs),
        _clearance.stack_clearance_maps(cmaps, shape),
        _spec.stack_pytrees(weights),
        cfg,
        per_robot_map=True,
        chunk=chunk,
        replanner=replanner,
        mesh=mesh,
        block=block,
        world=None if worlds is None else _occupancy.stack_occupancy(worlds),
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


# ------------------------------------------------------------------------ lidar


@functools.partial(
    jax.jit, static_argnames=("beams", "steps"), compiler_options=_COMPILER_OPTIONS
)
def scans(poses, world: OccupancyGrid, discs: Obstacles, params: SensorParams,
          beams: int, steps: int, keys=None) -> lidar.Reading:  # fmt: skip
    """Lidar scans of ``P`` robots in one world (:mod:`jaxnav.sense.lidar`).

    Args:
        poses: f32[P, 3] sensor poses ``[x, y, theta]`` [m, m, rad].
        world: the shared :class:`~jaxnav.types.OccupancyGrid`.
        discs: per robot, the discs it sees (leaves with a leading ``P``).
        params: the shared :class:`~jaxnav.types.SensorParams`.
        beams: static beams per scan.
        steps: static cells a beam's cast crosses
            (:func:`jaxnav.maps.occupancy.cells_crossed`).
        keys: uint32[P, 2] keys of the noise and dropout, or ``None`` (neither).

    Returns:
        A :class:`~jaxnav.sense.lidar.Reading` with leaves ``[P, beams]``.
    """

    def one(pose, d, key):
        angles = lidar.beam_angles(pose[2], params.fov, beams)
        return lidar.measure(lidar.cast(pose[:2], angles, world, d, steps), params,
                             key)  # fmt: skip

    if keys is None:
        return jax.vmap(lambda p, d: one(p, d, None))(poses, discs)
    return jax.vmap(one)(poses, discs, keys)


class Scan(NamedTuple):
    """One lidar scan (:func:`scan`), NumPy."""

    angles: np.ndarray  # float [beams] [rad]
    ranges: np.ndarray  # float [beams] [m]: +inf no return, -inf too close (REP 117)
    kind: np.ndarray  # int [beams] -1 none, 0 the map, 1 + j disc j of ``discs``


def scan(
    grid,
    pose,
    beams: int = SENSOR_BEAMS,
    fov: float = SENSOR.fov,
    range_min: float = SENSOR.range_min,
    range_max: float = SENSOR.range_max,
    discs=(),
    noise: float = 0.0,
    dropout: float = 0.0,
    seed: int = 0,
) -> Scan:
    """A lidar scan of ``grid`` from ``pose``, exact against the grid's cell
    boundaries and the discs' circles (:mod:`jaxnav.sense.lidar`).

    Args:
        grid: a :class:`~jaxnav.maps.grid.GridMap` (outside it counts as blocked).
        pose: ``(x, y, theta)`` [m, m, rad] in the map's frame.
        beams: beams at ``theta + linspace(-fov / 2, fov / 2, beams)``.
        fov: [rad] the field of view.
        range_min, range_max: [m] (REP 117: nearer reads ``-inf``, no return
            within ``range_max`` ``+inf``).
        discs: ``(x, y, radius)`` [m] discs that block beams.
        noise: [m] Gaussian sigma of each range; dropout: the probability that a
            beam returns nothing; both drawn from ``seed``.

    Returns:
        A :class:`Scan`.
    """
    occ = _occupancy.make_occupancy(grid)
    steps = min(_occupancy.cells_crossed(range_max, grid.resolution),
                occ.cells.shape[0] + occ.cells.shape[1] + 2)  # fmt: skip
    d = np.asarray(discs, np.float32).reshape(-1, 3)
    n = max(len(d), 1)
    obs = Obstacles(
        xy=np.zeros((1, n, 2), np.float32), vel=np.zeros((1, n, 2), np.float32),
        radius=np.ones((1, n), np.float32), active=np.zeros((1, n), bool),
    )  # fmt: skip
    obs.xy[0, : len(d)], obs.radius[0, : len(d)] = d[:, :2], d[:, 2]
    obs.active[0, : len(d)] = True
    params = SensorParams(fov, range_min, range_max, noise, dropout, range_max,
                          range_max, 0.0)  # fmt: skip
    params = jax.tree.map(np.float32, params)
    keys = None
    if noise > 0 or dropout > 0:
        keys = np.asarray(jax.random.key_data(jax.random.PRNGKey(seed)))[None]
    pose = np.asarray(pose, np.float32).reshape(1, 3)
    reading = scans(pose, occ, obs, params, int(beams), steps, keys)
    angles = lidar.beam_angles(pose[0, 2], params.fov, int(beams))
    ranges = lidar.rep117(jax.tree.map(lambda a: a[0], reading))
    return Scan(np.asarray(angles, np.float64), np.asarray(ranges, np.float64),
                np.asarray(reading.kind[0]))  # fmt: skip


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
