"""The fusion in closed loop: A* key nodes guide the DWA through one mission (JAX).

One mission is one robot under one weight setting, written as a ``lax.scan`` over a
fixed ``MissionConfig.max_steps`` with a done mask (:func:`run_mission`). Each step at
time ``t = k dt``:

1. Pop-up obstacles activate: a disc becomes active (and stays so) at the first step
   with ``t >= appear_at`` or the robot centre within ``trigger`` of its spawn point;
   from then on it moves at constant velocity from there.
2. The robot sees the active discs whose gap to the robot centre (centre distance
   minus their radius) is ``<= sensor_range``, the nearest ``cfg.dwa.max_obstacles``
   of them (a mission may have many more, ``MissionConfig.max_discs``); static
   obstacles come from the clearance map.
3. Guidance (:mod:`jaxnav.mission.aids`): the target is the current key node or, by
   ``Aids.guidance``, the route look-ahead point.
4. :func:`jaxnav.control.dwa.select_control` steers toward the target (a sensed
   batch steers only its running missions once they are at most a sixteenth of
   it), unless a recovery mode (rotate, back up, wait, evade a disc on a collision
   course) commands instead, and
   :func:`jaxnav.control.dynamics.step` advances the robot by ``dt``.
5. The robot advances to the next key node when within ``switch_radius`` of the
   current one, or once it has passed it (nearer the next node than the current one
   is, with a clear straight segment to the next node); the last key node is the
   goal.
6. Events at ``t + dt``, in this priority: ``collision`` (the robot disc overlaps the
   static map, by the clearance lookup at its centre, or an active disc),
   ``success`` (centre within ``goal_tolerance`` of the goal), ``stuck`` (the remaining
   route, distance to the current key node plus the key-node polyline beyond it, has
   not dropped by ``stuck_progress`` within ``stuck_time``), ``timeout``
   (``t + dt >= max_time`` or the step budget is spent). A failure is classified
   (:data:`~jaxnav.mission.spec.FAILURES`, :func:`_classify`).
7. A replanning request (``carry.replan``) is raised after ``Aids.replan_time``
   without progress, when a seen disc at rest covers the route ahead, or every
   ``Aids.replan_period``; the host serves it between chunks
   (:mod:`jaxnav.mission.replan`).

After the first event the carry is frozen. Swept values (start, goal, key nodes,
obstacles, robot limits, thresholds, weights, the clearance map) are pytree leaves
(:mod:`jaxnav.mission.spec`); :class:`~jaxnav.mission.spec.MissionConfig` is the
static part. Batching over missions and weight settings: :mod:`jaxnav.batch`.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jaxnav.control import dwa, dynamics
from jaxnav.control.clearance import lookup_clearance, prepare
from jaxnav.gate import when
from jaxnav.mission import aids as help_
from jaxnav.mission.aids import BACKUP, DRIVE, EVADE, ROTATE, WAIT
from jaxnav.mission.spec import (
    NEVER,
    DynamicObstacles,
    MissionConfig,
    MissionSpec,
)
from jaxnav.sense import lidar, mapping
from jaxnav.sense import tracks as tracking
from jaxnav.types import (
    ClearanceMap,
    KeyNodes,
    Obstacles,
    OccupancyGrid,
    State,
    Weights,
)

__all__ = [
    "TRAJECTORY_COLUMNS",
    "MissionCarry",
    "MissionMetrics",
    "init_carry",
    "trajectory_row",
    "advance",
    "metrics",
    "mission",
    "run_mission",
]

Array = Any
SUCCESS, COLLISION, STUCK, TIMEOUT, RUNNING = range(5)
# FAILURES
F_NONE, F_STALLED, F_OPEN, F_OSCILLATING, F_BLOCKED, F_HIT_STATIC = range(6)
F_HIT_DYNAMIC, F_TIMEOUT = 6, 7
TRAJECTORY_COLUMNS = ("x", "y", "theta", "v", "w", "mode")  # mode: aids.MODES
_NEAR_OBSTACLE = 0.25  # [m] gap beyond the safety distance that is "at an obstacle"
_OSCILLATIONS = 4  # turn reversals without progress: oscillating
_FAR = 1e6  # [m] gap to an inactive obstacle
_LOS_SAMPLES = 16  # clearance lookups of the key-node skip test
# [s] a sensed robot asks again for a plan around what it has seen after at least
# this long (what it sees changes every scan; a route that stays blocked is asked
# about once a second, as a 1 Hz global planner would)
SENSED_REPLAN_GAP = 1.0
# an aid that at most this share of a batch's robots needs on a step (an evasion,
# the route's line-of-sight search, a failure class) is computed for those robots
# alone (gathered); more, and for the whole batch
_GATHER_SHARE = 0.125
# the scans (and local clearance fields) of a batch in which at most these shares
# of its robots take one (the missions still running at the end of a refilled run,
# a lidar slower than the loop) are computed for those robots alone: the scan costs
# about five DWA steps, the field one and a half; a refilled run's last mission or
# two (a timeout among them) often run alone for a third of its calls, so a sensed
# batch also steers (the DWA) its running missions alone at the smallest share
_SCAN_SHARES = (0.0625, 0.25, 0.5)


class MissionCarry(NamedTuple):
    """The scan carry; also the state of a mission between chunks."""

    state: State
    steps: Array  # int32 steps taken (frozen once done)
    key_idx: Array  # int32 current key node
    obs_on: Array  # bool[n] activated
    obs_t_on: Array  # f32[n] activation time [s] (NEVER if not yet)
    done: Array  # bool
    reason: Array  # int32 index into REASONS
    best_remaining: Array  # [m] remaining route at the last progress
    last_progress: Array  # int32 step of the last progress
    path_length: Array  # [m]
    abs_turn: Array  # [rad] sum of |dtheta|
    sum_dw: Array  # [rad/s] sum of |w_k - w_{k-1}|
    max_dw: Array  # [rad/s]
    turns: Array  # int32
    min_clearance: Array  # [m] robot disc to the nearest obstacle; < 0: overlap
    n_braking: Array  # int32 steps with no admissible sample
    obs_seen: Array  # bool[n] ever visible to the DWA
    route_idx: Array  # int32 nearest route point (never decreases)
    mode: Array  # int32 index into aids.MODES
    mode_steps: Array  # int32 steps in the current mode
    n_recover: Array  # int32[4] rotate, back-up, wait, evade entries
    replan: Array  # bool: the host should replan before the next chunk
    last_replan: Array  # int32 step of the last replanning request
    n_replans: Array  # int32 replans the host made
    n_lookahead: Array  # int32 steps steered by the route look-ahead point
    win_length: Array  # [m] path length since the last progress
    win_reversals: Array  # int32 turn reversals since the last progress
    failure: Array  # int32 index into FAILURES
    known: Array  # uint8[rows, cols] the robot's own map (sensed; [0, 0] known)
    tracks: tracking.Tracks  # the discs it tracks (sensed; no slots known)


class MissionMetrics(NamedTuple):
    """Per-mission results (leaves gain leading batch axes under vmap)."""

    success: Array  # bool
    collided: Array  # bool
    reason: Array  # int32 index into REASONS
    steps: Array  # int32
    time_s: Array  # [s] mission time (time to goal on success)
    path_length: Array  # [m]
    turns: Array  # int32
    mean_abs_dw: Array  # [rad/s] mean |w_k - w_{k-1}| per step
    max_abs_dw: Array  # [rad/s]
    mean_abs_curvature: Array  # [1/m] total |dtheta| / path length
    min_clearance: Array  # [m]
    key_idx: Array  # int32 key node reached
    n_braking: Array  # int32
    obs_t_on: Array  # f32[n] activation times [s] (NEVER: never active)
    failure: Array  # int32 index into FAILURES
    n_rotate: Array  # int32 rotate-in-place recoveries
    n_backup: Array  # int32 back-up recoveries
    n_wait: Array  # int32 waits for a crossing disc
    n_evade: Array  # int32 steps aside from a disc on a collision course
    n_replans: Array  # int32
    n_lookahead: Array  # int32 steps steered by the route look-ahead point


def _remaining_table(keys: KeyNodes):
    """f32[M]: key-node polyline length from node i to the last node [m]."""
    seg = jnp.sqrt(jnp.sum((keys.xy[1:] - keys.xy[:-1]) ** 2, axis=1))
    idx = jnp.arange(1, keys.xy.shape[0])
    seg = jnp.where(idx < keys.n_valid, seg, 0.0)
    tail = jnp.cumsum(seg[::-1])[::-1]
    return jnp.concatenate([tail, jnp.zeros((1,), seg.dtype)])


def _remaining(pos, key_idx, keys: KeyNodes, table):
    d = jnp.sqrt(jnp.sum((pos - keys.xy[key_idx]) ** 2))
    return d + table[key_idx]


def _obstacle_xy(obs: DynamicObstacles, t_on, t):
    """Positions f32[n, 2] at time ``t`` of discs activated at ``t_on``."""
    age = jnp.maximum(t - t_on, 0.0)
    return obs.xy + obs.vel * age[:, None]


def _gap(pos, obs: DynamicObstacles, on, xy, cmap: ClearanceMap, robot):
    """Robot disc to the nearest obstacle [m] (static field and active discs)."""
    static = lookup_clearance(cmap, pos)
    d = jnp.sqrt(jnp.sum((xy - pos[None, :]) ** 2, axis=1)) - obs.radius
    dyn = jnp.min(jnp.where(on, d, _FAR))
    return jnp.minimum(static, dyn) - robot.radius


def _switch(pos, idx, keys: KeyNodes, cmap, robot, radius):
    """Advance to the next key node when within ``radius`` of the current one, or
    when the robot has passed it: it is already nearer the next node than the
    current node is, and the straight segment to the next node is clear (16
    clearance lookups >= robot radius)."""
    nxt = jnp.minimum(idx + 1, keys.n_valid - 1)
    cur_xy, nxt_xy = keys.xy[idx], keys.xy[nxt]
    near = jnp.sqrt(jnp.sum((pos - cur_xy) ** 2)) <= radius
    ahead = jnp.sum((pos - nxt_xy) ** 2) < jnp.sum((cur_xy - nxt_xy) ** 2)
    frac = jnp.linspace(0.0, 1.0, _LOS_SAMPLES, dtype=jnp.float32)[:, None]
    seg = pos[None, :] + frac * (nxt_xy - pos)[None, :]
    clear = jnp.min(lookup_clearance(cmap, seg)) >= robot.radius
    go = (near | (ahead & clear)) & (idx < keys.n_valid - 1)
    return jnp.where(go, nxt, idx)


def _route_crosses(idx, route, view: ClearanceMap, robot):
    """Whether one of the next route points (:data:`~jaxnav.mission.aids.N_AHEAD`)
    lies within the robot radius plus half its safety distance of an obstacle the
    robot knows (``view``): the route runs into what it has seen since it was
    planned (a planned route keeps the whole safety distance)."""
    j = jnp.minimum(idx + jnp.arange(help_.N_AHEAD), route.n_valid - 1)
    near = lookup_clearance(view, route.xy[j]) < robot.radius + 0.5 * robot.safety
    return jnp.any(near)


def init_carry(
    spec: MissionSpec,
    cmap: ClearanceMap,
    cfg: MissionConfig | None = None,
    world: OccupancyGrid | None = None,
) -> MissionCarry:
    """The carry at ``t = 0`` (one mission).

    With a sensed ``cfg`` (``cfg.sensor``), the robot's map and tracks hold its
    first scan, at the start, and the carry asks the host for the first plan, made
    from that scan (``replan``, when the mission replans); ``world`` is then the
    true occupancy grid the lidar casts against.
    """
    n = spec.obstacles.radius.shape[0]
    pos = spec.start.pose[:2]
    obs = spec.obstacles
    on0 = obs.valid & (obs.appear_at <= 0.0)
    gap0 = _gap(pos, obs, on0, obs.xy, cmap, spec.robot)
    table = _remaining_table(spec.keys)
    f32, i32 = jnp.float32, jnp.int32
    c0 = MissionCarry(
        state=State(spec.start.pose.astype(f32), spec.start.vel.astype(f32)),
        steps=jnp.zeros((), i32),
        key_idx=jnp.zeros((), i32),
        obs_on=jnp.zeros((n,), bool),
        obs_t_on=jnp.full((n,), NEVER, f32),
        done=jnp.zeros((), bool),
        reason=jnp.full((), RUNNING, i32),
        best_remaining=_remaining(pos, 0, spec.keys, table).astype(f32),
        last_progress=jnp.zeros((), i32),
        path_length=jnp.zeros((), f32),
        abs_turn=jnp.zeros((), f32),
        sum_dw=jnp.zeros((), f32),
        max_dw=jnp.zeros((), f32),
        turns=jnp.zeros((), i32),
        min_clearance=gap0.astype(f32),
        n_braking=jnp.zeros((), i32),
        obs_seen=jnp.zeros((n,), bool),
        route_idx=jnp.zeros((), i32),
        mode=jnp.full((), DRIVE, i32),
        mode_steps=jnp.zeros((), i32),
        n_recover=jnp.zeros((4,), i32),
        replan=jnp.zeros((), bool),
        last_replan=jnp.zeros((), i32),
        n_replans=jnp.zeros((), i32),
        n_lookahead=jnp.zeros((), i32),
        win_length=jnp.zeros((), f32),
        win_reversals=jnp.zeros((), i32),
        failure=jnp.full((), F_NONE, i32),
        known=jnp.zeros((0, 0), jnp.uint8),
        tracks=tracking.init(0),
    )
    if cfg is None or cfg.sensor is None:
        return c0
    known, tracks = _look(
        mapping.initial_map(world.cells), tracking.init(n), spec.start.pose.astype(f32),
        jnp.zeros((), i32), jnp.zeros((), f32), spec, world, obs.xy, on0, cfg
    )  # the first scan, at the start
    return c0._replace(known=known, tracks=tracks, replan=spec.aids.replan)


def _sense(known, tracks, pose, steps, t, spec: MissionSpec, world, xy, on, cfg,
           running=True):  # fmt: skip
    """The robot's map and tracks after a scan at ``pose`` and time ``t`` [s] of
    the world (its grid and its active discs ``on`` at ``xy`` f32[n, 2]), when the
    sensor's period calls for one at step ``steps`` (and the mission is
    ``running``); else both as they are. A batch skips the scan on a step where no
    robot takes one, and scans only the robots that take one where they are few
    (:data:`_SCAN_SHARES`, :func:`jaxnav.gate.when`)."""
    period = jnp.maximum(jnp.round(spec.sensor.period / cfg.dwa.dt), 1.0)
    due = ((steps % period.astype(jnp.int32)) == 0) & running

    def look(known, tracks, pose, steps, t, spec, world, xy, on):
        return _look(known, tracks, pose, steps, t, spec, world, xy, on, cfg)

    return when(due, look, (known, tracks), known, tracks, pose, steps, t, spec,
                world, xy, on, share=_SCAN_SHARES)  # fmt: skip


def _local_view(known, world, pos, running, cfg: MissionConfig):
    """The sensed robot's local clearance field (:func:`jaxnav.sense.mapping.
    local_clearance`, its corner table formed), for a mission still ``running``;
    a done mission's step is discarded, so a batch forms it only for the running
    robots where they are few (:data:`_SCAN_SHARES`) and gives the others zeros."""

    def local(known, origin, resolution, pos):
        return prepare(
            mapping.local_clearance(known, origin, resolution, pos, cfg.sensor)
        )

    return _for_running(cfg, running, local, known, world.origin, world.resolution,
                        pos, share=_SCAN_SHARES)  # fmt: skip


def _look(known, tracks, pose, steps, t, spec: MissionSpec, world, xy, on, cfg):
    """One scan and what the robot learns from it (:func:`_sense`)."""
    sensor, scfg = spec.sensor, cfg.sensor
    pose = jax.lax.stop_gradient(pose)  # what the robot learns is not differentiable
    obs = spec.obstacles
    gap = jnp.sqrt(jnp.sum((xy - pose[None, :2]) ** 2, axis=1)) - obs.radius
    k = min(scfg.discs, obs.radius.shape[0])
    _, idx = jax.lax.top_k(-jnp.where(on, gap, _FAR), k)
    discs = Obstacles(xy=xy[idx], vel=obs.vel[idx], radius=obs.radius[idx],
                      active=on[idx])  # fmt: skip
    angles = lidar.beam_angles(pose[2], sensor.fov, scfg.beams)
    hits = lidar.cast(pose[:2], angles, world, discs, scfg.steps)
    key = jax.random.fold_in(spec.key, steps) if scfg.noisy else None
    reading = lidar.measure(hits, sensor, key)
    known = mapping.update(known, world.origin, world.resolution, pose, reading,
                           sensor, scfg)  # fmt: skip

    # only a scan with returns off a disc changes the tracks (BARN's have none)
    tracks = when(jnp.any(reading.kind > 0), tracking.observe, tracks, tracks, idx,
                  pose, reading, sensor, t)  # fmt: skip
    return known, tracks


def _only(cfg: MissionConfig, pred, fn, default, *args, share=_GATHER_SHARE):
    """``fn(*args)`` where ``pred`` holds; elsewhere ``default``, or whatever
    ``fn`` gives (the caller reads the result only where ``pred`` holds). A hard
    batch computes ``fn`` only for the robots that need it (:func:`jaxnav.gate.when`,
    gathering them when they are at most ``share`` of the batch); a soft
    (differentiated) loop computes it everywhere, as ``when`` has no reverse
    rule."""
    if cfg.soft:
        return fn(*args)
    return when(pred, fn, default, *args, share=share)


def _for_running(cfg: MissionConfig, running, fn, *args, share):
    """``fn(*args)`` for a mission still ``running``, zeros of its shapes for a
    done one (whose step is discarded): :func:`_only`, so that a batch computes
    ``fn`` for its running robots alone where they are at most ``share`` of it."""
    idle = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype),
                        jax.eval_shape(fn, *args))  # fmt: skip
    return _only(cfg, running, fn, idle, *args, share=share)


def _nearest(seen: Obstacles, gap, k: int) -> Obstacles:
    """The ``k`` visible discs nearest the robot by ``gap`` (all of them when there
    are at most ``k`` slots): only they enter the DWA's rollout and the aids, so a
    step costs ``O(n)`` in the number of discs and compiles for ``k``."""
    if seen.xy.shape[0] <= k:
        return seen
    _, idx = jax.lax.top_k(-jnp.where(seen.active, gap, _FAR), k)
    return jax.tree.map(lambda a: a[idx], seen)


def _heading_error(state: State, target):
    """[rad] from the heading to the direction of ``target`` (0 on top of it)."""
    d = target - state.pose[:2]
    ahead = jnp.stack([jnp.cos(state.pose[2]), jnp.sin(state.pose[2])])
    d = jnp.where(jnp.sum(d * d) > 1e-4, d, ahead)
    return dynamics.wrap_angle(jnp.arctan2(d[1], d[0]) - state.pose[2])


def _mode(c: MissionCarry, aids, info, err, stalled, wait, evading, robot, dt):
    """The recovery mode of this step (leave the current one, enter a new one)."""
    in_mode = c.mode_steps.astype(jnp.float32) * dt
    mode = jnp.where(c.mode == EVADE, DRIVE, c.mode)  # evading is decided anew
    done = (
        ((mode == ROTATE) & (jnp.abs(err) < 0.25 * aids.rotate_angle))
        | ((mode == BACKUP) & (in_mode >= aids.backup_time))
        | ((mode == WAIT) & (~wait | (in_mode >= aids.max_wait)))
    )
    mode = jnp.where(done, DRIVE, mode)
    driving = (mode == DRIVE) & ~done
    no_forward = ~jnp.any(info.admissible & (info.vels[:, 0] > 1e-3))
    go_wait = driving & aids.wait & wait
    go_back = (
        driving & aids.backup & stalled & no_forward & (robot.v_min < 0.0)
    ) & ~go_wait
    go_rotate = (driving & aids.rotate & (jnp.abs(err) > aids.rotate_angle)) & ~(
        go_wait | go_back
    )
    mode = jnp.select([go_wait, go_back, go_rotate], [WAIT, BACKUP, ROTATE], mode)
    return jnp.where(evading & (mode != BACKUP), EVADE, mode)


def _step(c: MissionCarry, spec: MissionSpec, cmap, weights: Weights, cfg, world=None):
    dt = cfg.dwa.dt
    obs, prm, robot, keys, aids = (
        spec.obstacles,
        spec.params,
        spec.robot,
        spec.keys,
        spec.aids,
    )
    need = robot.radius + robot.safety
    t = c.steps.astype(jnp.float32) * dt
    pos = c.state.pose[:2]
    # 1. activation (by time or by the robot's distance to the spawn point)
    d_spawn = jnp.sqrt(jnp.sum((obs.xy - pos[None, :]) ** 2, axis=1))
    fire = obs.valid & ~c.obs_on & ((t >= obs.appear_at) | (d_spawn <= obs.trigger))
    on = c.obs_on | fire
    t_on = jnp.where(fire, t, c.obs_t_on)
    xy_now = _obstacle_xy(obs, t_on, t)
    # 2. what the robot knows: the nearest visible discs (cfg.dwa.max_obstacles)
    # and the static map; sensed: its tracks and its own map's local field
    if cfg.sensor is None:
        view = cmap
        gap_c = jnp.sqrt(jnp.sum((xy_now - pos[None, :]) ** 2, axis=1)) - obs.radius
        visible_all = on & (gap_c <= prm.sensor_range)
        seen = _nearest(
            Obstacles(
                xy=jnp.where(on[:, None], xy_now, obs.xy),
                vel=jnp.where(on[:, None], obs.vel, 0.0),
                radius=obs.radius,
                active=visible_all,
            ),
            gap_c,
            cfg.dwa.max_obstacles,
        )
    else:
        view = _local_view(c.known, world, pos, ~c.done, cfg)
        seen, track_gap = tracking.obstacles(c.tracks, t, pos, cfg.dwa.max_obstacles)
        visible_all = track_gap < _FAR
    visible, vel_now = seen.active, seen.vel
    # 3. guidance: the key node, or the route look-ahead point (what the robot
    # stands in cannot block its view: clearance below its own counts as clear)
    sight = jnp.minimum(need, lookup_clearance(view, pos) - 0.02)
    key_xy = keys.xy[c.key_idx]
    key_clear = help_.segment_clear(
        view, pos, key_xy, sight, seen.xy, seen.radius, visible
    )
    reach = aids.lookahead + jnp.abs(c.state.vel[0]) * aids.lookahead_time
    route_idx = help_.route_index(pos, c.route_idx, spec.route)
    use_look = (aids.guidance == 2) | ((aids.guidance == 1) & ~key_clear)

    def look(pos, route_idx, route, view, sight, xy, radius, visible, reach):
        return help_.look_ahead(
            pos, route_idx, route, view, sight, xy, radius, visible, reach,
            only=functools.partial(_only, cfg),
        )[0]  # fmt: skip

    look_xy = _only(cfg, use_look, look, key_xy, pos, route_idx, spec.route, view,
                    sight, seen.xy, seen.radius, visible, reach)  # fmt: skip
    target = jnp.where(use_look, look_xy, key_xy)
    threat = help_.threats(pos, seen.xy, vel_now, seen.radius, visible, need)
    evading = aids.evade & jnp.any(threat)
    # 4. control: the DWA, or the command of a recovery mode
    if cfg.sensor is None:
        vel, info = dwa.select_control(
            c.state, target, seen, view, weights, robot, cfg.dwa
        )
    else:  # a done mission's step is discarded: a run's tail steers its last alone

        def steer(*args):
            return dwa.select_control(*args, cfg.dwa)

        vel, info = _for_running(cfg, ~c.done, steer, c.state, target, seen, view,
                                 weights, robot, share=_SCAN_SHARES[0])  # fmt: skip
    if cfg.soft:
        soft = dwa.soft_select(info, vel, prm.temperature)
        vel = dwa.straight_through(vel, soft) if cfg.straight_through else soft
    err = _heading_error(c.state, target)
    stalled = (c.steps - c.last_progress).astype(jnp.float32) * dt >= aids.replan_time
    if cfg.sensor is not None:
        # stalled facing what it has just seen, with no way forward: a sensed robot
        # turns toward free space (its rotate aid, toward the ascent of its
        # clearance) instead of the target, and its DWA finds a way from there
        boxed = stalled & ~jnp.any(info.admissible & (info.vels[:, 0] > 1e-3))
        away, flat = help_.ascent_heading(view, pos)
        err = jnp.where(boxed & ~flat, dynamics.wrap_angle(away - c.state.pose[2]), err)
    wait = help_.wait_needed(pos, target, seen.xy, vel_now, seen.radius, visible, need)
    mode = _mode(c, aids, info, err, stalled, wait, evading, robot, dt)
    braking = dynamics.braking_command(c.state, robot, cfg.dwa)
    rec_vel, rec_ok = help_.recovery_command(mode, info, err, robot.w_max, braking)
    if cfg.sensor is None:
        # only for the robots that evade: the search over 6 s arcs costs as much as
        # a third of the DWA step, and few robots need it in a step
        flee = _only(cfg, mode == EVADE, help_.flee_command, braking, c.state,
                     info, view, seen.xy, vel_now, seen.radius, threat)  # fmt: skip
    else:
        # a sensed robot searches maneuvers under its acceleration limits (a slow
        # one at rest would else turn in place as the disc comes on), keeps away
        # from every disc it tracks, not only the threatening ones (it knows them
        # only as well as it sees them), and reads its field as truncated
        flee = _only(cfg, mode == EVADE, help_.flee_maneuver, braking, c.state,
                     info, view, seen.xy, vel_now, seen.radius, visible, need,
                     robot, err, cfg.sensor.cap)  # fmt: skip
    rec_vel = jnp.where(mode == EVADE, flee, rec_vel)
    mode = jnp.where(rec_ok | (mode == EVADE), mode, DRIVE)
    vel = jnp.where(mode == DRIVE, vel, rec_vel)
    entered = mode != c.mode
    new = dynamics.step(c.state, vel, dt)
    new_pos = new.pose[:2]
    # 5. key-node switching
    key_idx = _switch(new_pos, c.key_idx, keys, view, robot, prm.switch_radius)
    # 6. events at t + dt
    xy_next = _obstacle_xy(obs, t_on, t + dt)
    static_gap = lookup_clearance(cmap, new_pos) - robot.radius
    d_dyn = jnp.sqrt(jnp.sum((xy_next - new_pos[None, :]) ** 2, axis=1)) - obs.radius
    dyn_gap = jnp.min(jnp.where(on, d_dyn, _FAR)) - robot.radius
    gap = jnp.minimum(static_gap, dyn_gap)
    steps = c.steps + 1
    collided = gap < 0.0
    arrived = jnp.sqrt(jnp.sum((new_pos - spec.goal) ** 2)) <= prm.goal_tolerance
    remaining = _remaining(new_pos, key_idx, keys, _remaining_table(keys))
    progressed = remaining < c.best_remaining - prm.stuck_progress
    best = jnp.where(progressed, remaining, c.best_remaining)
    last = jnp.where(progressed, steps, c.last_progress)
    stuck = (steps - last).astype(jnp.float32) * dt >= prm.stuck_time
    t_end = steps.astype(jnp.float32) * dt
    timeout = (steps >= cfg.max_steps) | (t_end >= prm.max_time - 1e-4)
    reason = jnp.select(
        [collided, arrived, stuck, timeout],
        [COLLISION, SUCCESS, STUCK, TIMEOUT],
        RUNNING,
    ).astype(jnp.int32)
    # 7. replanning requests
    idle = (steps - jnp.maximum(last, c.last_replan)).astype(jnp.float32) * dt
    blocked = help_.blocked_ahead(
        route_idx, spec.route, seen.xy, vel_now, seen.radius, visible, need
    )
    since = (steps - c.last_replan).astype(jnp.float32) * dt
    periodic = since >= aids.replan_period
    why = (idle >= aids.replan_time) | blocked | periodic
    if cfg.sensor is not None:  # the route runs into what the robot has seen
        why = why | (_route_crosses(route_idx, spec.route, view, robot)
                     & (since >= SENSED_REPLAN_GAP))  # fmt: skip
    ask = aids.replan & ~c.replan & why
    # metrics
    w_old, w_new = c.state.vel[1], vel[1]
    dw = jnp.abs(w_new - w_old)
    turning = jnp.abs(w_new) >= cfg.turn_rate
    was_turning = jnp.abs(w_old) >= cfg.turn_rate
    flipped = jnp.sign(w_new) != jnp.sign(w_old)
    onset = turning & (~was_turning | flipped)
    reversal = (turning & was_turning & flipped).astype(jnp.int32)
    step_length = jnp.sqrt(jnp.sum((new_pos - pos) ** 2))
    win_reversals = jnp.where(progressed, 0, c.win_reversals + reversal)
    failure = _only(cfg, reason != RUNNING, _classify, jnp.int32(F_NONE), reason,
                    static_gap, dyn_gap, robot, win_reversals, new_pos, route_idx,
                    spec.route, seen, visible, need)  # fmt: skip
    dtheta = jnp.abs(dynamics.wrap_angle(new.pose[2] - c.state.pose[2]))
    stepped = MissionCarry(
        state=new,
        steps=steps,
        key_idx=key_idx,
        obs_on=on,
        obs_t_on=t_on,
        done=reason != RUNNING,
        reason=reason,
        best_remaining=best,
        last_progress=last,
        path_length=c.path_length + step_length,
        abs_turn=c.abs_turn + dtheta,
        sum_dw=c.sum_dw + dw,
        max_dw=jnp.maximum(c.max_dw, dw),
        turns=c.turns + onset.astype(jnp.int32),
        min_clearance=jnp.minimum(c.min_clearance, gap),
        n_braking=c.n_braking + (~info.any_admissible).astype(jnp.int32),
        obs_seen=c.obs_seen | visible_all,
        route_idx=route_idx,
        mode=mode,
        mode_steps=jnp.where(entered, 0, c.mode_steps + 1),
        n_recover=c.n_recover
        + jnp.stack(
            [entered & (mode == m) for m in (ROTATE, BACKUP, WAIT, EVADE)]
        ).astype(jnp.int32),
        replan=c.replan | ask,
        last_replan=jnp.where(ask, steps, c.last_replan),
        n_replans=c.n_replans,
        n_lookahead=c.n_lookahead + (use_look & (mode == DRIVE)).astype(jnp.int32),
        win_length=jnp.where(progressed, 0.0, c.win_length + step_length),
        win_reversals=win_reversals,
        failure=failure,
        known=c.known,
        tracks=c.tracks,
    )
    if cfg.sensor is not None:  # the scan at t + dt, where the robot now is
        known, tracks = _sense(c.known, c.tracks, new.pose, steps, t + dt, spec,
                               world, xy_next, on, cfg, ~c.done)  # fmt: skip
        stepped = stepped._replace(known=known, tracks=tracks)
    out = jax.tree.map(lambda a, b: jnp.where(c.done, a, b), c, stepped)
    return out, (trajectory_row(out) if cfg.record else None)


def trajectory_row(c: MissionCarry):
    """f32[..., 6]: the trajectory row of a carry (:data:`TRAJECTORY_COLUMNS`)."""
    mode = c.mode.astype(c.state.pose.dtype)[..., None]
    return jnp.concatenate([c.state.pose, c.state.vel, mode], axis=-1)


def _classify(
    reason,
    static_gap,
    dyn_gap,
    robot,
    reversals,
    pos,
    route_idx,
    route,
    seen,
    visible,
    need,
):
    """The failure class (:data:`~jaxnav.mission.spec.FAILURES`) of an outcome.

    A collision is static or dynamic by the nearer obstacle. A mission stuck with a
    seen disc on the route ahead or next to the robot was blocked by it; else it
    was oscillating after :data:`_OSCILLATIONS` turn reversals without progress;
    else stalled at a static obstacle when within ``safety + 0.25`` m of the map;
    else stuck in open space.
    """
    still = jnp.zeros_like(seen.xy)  # every seen disc counts, moving or not
    blocker = help_.blocked_ahead(
        route_idx, route, seen.xy, still, seen.radius, visible, need
    )
    d = jnp.sqrt(jnp.sum((seen.xy - pos[None]) ** 2, axis=1)) - seen.radius
    near = d - robot.radius < robot.safety + _NEAR_OBSTACLE
    blocker = blocker | jnp.any(visible & near)
    stuck_class = jnp.select(
        [
            blocker,
            reversals >= _OSCILLATIONS,
            static_gap < robot.safety + _NEAR_OBSTACLE,
        ],
        [F_BLOCKED, F_OSCILLATING, F_STALLED],
        F_OPEN,
    )
    hit = jnp.where(static_gap <= dyn_gap, F_HIT_STATIC, F_HIT_DYNAMIC)
    return jnp.select(
        [reason == COLLISION, reason == STUCK, reason == TIMEOUT],
        [hit, stuck_class, F_TIMEOUT],
        F_NONE,
    ).astype(jnp.int32)


def advance(
    carry: MissionCarry,
    spec: MissionSpec,
    cmap: ClearanceMap,
    weights: Weights,
    cfg: MissionConfig,
    n_steps: int,
    world: OccupancyGrid | None = None,
):
    """Run ``n_steps`` (static) more steps of one mission (``world``: the true
    occupancy grid, for a sensed ``cfg``).

    Returns:
        ``(carry, rows)``: the new carry and f32[n_steps, 6] trajectory rows
        (:data:`TRAJECTORY_COLUMNS`) after each step (repeating the final state
        once done); ``rows`` is ``None`` unless ``cfg.record``.
    """

    cmap = prepare(cmap)  # the corner table once, not at every lookup of every step

    def body(c, _):
        return _step(c, spec, cmap, weights, cfg, world)

    return jax.lax.scan(body, carry, None, length=n_steps)


def metrics(carry: MissionCarry, cfg: MissionConfig) -> MissionMetrics:
    """The metrics of a (finished) mission's carry."""
    steps = carry.steps
    return MissionMetrics(
        success=carry.reason == SUCCESS,
        collided=carry.reason == COLLISION,
        reason=carry.reason,
        steps=steps,
        time_s=steps.astype(jnp.float32) * cfg.dwa.dt,
        path_length=carry.path_length,
        turns=carry.turns,
        mean_abs_dw=carry.sum_dw / jnp.maximum(steps, 1).astype(jnp.float32),
        max_abs_dw=carry.max_dw,
        mean_abs_curvature=carry.abs_turn / jnp.maximum(carry.path_length, 1e-6),
        min_clearance=carry.min_clearance,
        key_idx=carry.key_idx,
        n_braking=carry.n_braking,
        obs_t_on=carry.obs_t_on,
        failure=carry.failure,
        n_rotate=carry.n_recover[..., 0],
        n_backup=carry.n_recover[..., 1],
        n_wait=carry.n_recover[..., 2],
        n_evade=carry.n_recover[..., 3],
        n_replans=carry.n_replans,
        n_lookahead=carry.n_lookahead,
    )


def mission(spec: MissionSpec, cmap: ClearanceMap, weights: Weights, cfg, world=None):
    """One whole mission, unjitted (for vmapping), with no replanning (that needs
    the host between chunks, :func:`jaxnav.batch.simulate_flat`): ``(metrics,
    trajectory)``, the trajectory f32[max_steps + 1, 6] (:data:`TRAJECTORY_COLUMNS`),
    row 0 the start.
    """
    c0 = init_carry(spec, cmap, cfg, world)
    c, rows = advance(c0, spec, cmap, weights, cfg, cfg.max_steps, world)
    if rows is None:  # cfg.record off
        return metrics(c, cfg), None
    return metrics(c, cfg), jnp.concatenate([trajectory_row(c0)[None], rows], axis=0)


@functools.partial(
    jax.jit, static_argnames="cfg", compiler_options=dwa.LOOP_COMPILER_OPTIONS
)
def run_mission(
    spec: MissionSpec, cmap: ClearanceMap, weights: Weights, cfg, world=None
):
    """One whole mission, jitted once per ``cfg``: ``(MissionMetrics, f32[S+1, 6])``
    (:func:`mission`).

    Args:
        spec: the mission (:func:`~jaxnav.mission.spec.make_spec`,
            :func:`~jaxnav.mission.spec.scenario_spec`).
        cmap: static clearance field
            (:func:`jaxnav.maps.clearance.make_clearance_map`).
        weights: one weight setting.
        cfg: static :class:`~jaxnav.mission.spec.MissionConfig`.
        world: the true occupancy grid the lidar casts against (a sensed
            ``cfg`` only, :func:`jaxnav.maps.occupancy.make_occupancy`).
    """
    return mission(spec, cmap, weights, cfg, world)
