"""The planning aids of the closed loop, for one robot (JAX): route guidance,
recovery commands and the tests that trigger them. Switches and settings are the
leaves of :class:`~jaxnav.mission.spec.Aids`; :mod:`jaxnav.mission.loop` applies
them, and with all of them off it is the paper's loop.

* Guidance: the target is the current key node (the paper); or the look-ahead point
  of the dense route (:func:`route_target`), either when the straight way to the key
  node is not clear (:func:`segment_clear`) or always.
* Recovery modes of the carry: ``ROTATE`` in place toward the target while the
  heading error exceeds ``rotate_angle`` (until below a quarter of it; a sensed
  robot stalled with no admissible forward sample turns toward free space,
  :func:`ascent_heading`, instead); ``BACKUP``
  for ``backup_time`` when stalled with no admissible forward sample (robots with
  ``v_min < 0`` only); ``WAIT`` while a seen moving disc will cross the way to the
  target (:func:`wait_needed`); ``EVADE`` while a seen moving disc is on a
  collision course with the robot (:func:`threats`): get out of its way
  (:func:`flee_command`). Commands come from the DWA's admissible samples or its
  braking command (:func:`recovery_command`), so a recovery step is as safe as a
  DWA step.
* Replanning requests (:func:`blocked_ahead` and the loop's progress clock) are
  served by the host between scan chunks (:mod:`jaxnav.mission.replan`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxnav.control.clearance import clamp, lookup_clearance
from jaxnav.control.dynamics import sinc, wrap_angle
from jaxnav.types import ClearanceMap, Route

__all__ = [
    "DRIVE",
    "ROTATE",
    "BACKUP",
    "WAIT",
    "EVADE",
    "MODES",
    "segment_clear",
    "route_target",
    "route_index",
    "look_ahead",
    "threats",
    "wait_needed",
    "flee_command",
    "flee_maneuver",
    "blocked_ahead",
    "recovery_command",
    "ascent_heading",
]

DRIVE, ROTATE, BACKUP, WAIT, EVADE = range(5)
MODES = ("drive", "rotate", "backup", "wait", "evade")
N_SIGHT = 12  # clearance samples of a line-of-sight check
N_AHEAD = 24  # route points examined ahead of the robot
# ... of which the look-ahead point's search always tests the first (3 m of a route
# at its 0.25 m spacing: a robot at up to 1.5 m/s with the planner's defaults)
N_NEAR = 12
WAIT_HORIZON = 4.0  # [s] how far ahead a crossing disc is predicted
FLEE_HORIZON = 6.0  # [s] how far ahead EVADE predicts its arcs and the threats
_FLEE_STEPS = 12
MANEUVER_HEADINGS = 16  # headings of :func:`flee_maneuver` (22.5 degrees apart)
MANEUVER_STEP = 0.25  # [s] its integration step
_FAR = 1e6
_STILL = 0.02  # [m/s] a disc slower than this is at rest
_MIN_AHEAD = 0.25  # [m] a look-ahead point nearer than this to the robot is no aim


def _disc_segment_gap(a, b, xy, radius, on):
    """f32[n]: distance from segment ``a -> b`` to each disc's edge (``_FAR`` off)."""
    d = b - a
    den = jnp.maximum(jnp.sum(d * d), 1e-12)
    # the projection as products and a select clamp, not a matrix product and
    # min/max (XLA:CPU runs a small dot apart from its fusion)
    rel = xy - a[None]
    t = clamp((rel[:, 0] * d[0] + rel[:, 1] * d[1]) / den, 0.0, 1.0)
    near = a[None] + t[:, None] * d[None]
    gap = jnp.sqrt(jnp.sum((xy - near) ** 2, axis=1)) - radius
    return jnp.where(on, gap, _FAR)


def segment_clear(cmap: ClearanceMap, a, b, need, xy, radius, on):
    """Whether the segment ``a -> b`` [m] keeps ``need`` [m] from the static map (at
    :data:`N_SIGHT` bilinear samples) and from the discs ``on`` (exact)."""
    frac = jnp.linspace(0.0, 1.0, N_SIGHT, dtype=jnp.float32)[:, None]
    pts = a[None] + frac * (b - a)[None]
    static = jnp.min(lookup_clearance(cmap, pts)) >= need
    return static & jnp.all(_disc_segment_gap(a, b, xy, radius, on) >= need)


def route_target(pos, idx, route: Route, cmap, need, xy, radius, on, lookahead):
    """Advance the route index and pick the look-ahead point.

    Args:
        pos: f32[2] robot position [m].
        idx: int32 current route index (never decreases).
        route: the dense route.
        cmap, need, xy, radius, on: obstacles as for :func:`segment_clear`; where
            the robot itself is closer than ``need`` to the map, its own clearance
            is used instead (what it stands in cannot block its view).
        lookahead: [m] arc length ahead of the robot's route point.

    Returns:
        ``(idx, target, seen)``: the new index (:func:`route_index`), the farthest
        point within ``lookahead`` in clear sight and at least 0.25 m away (the
        point ``lookahead`` ahead if none is), and whether one is
        (:func:`look_ahead`).
    """
    idx = route_index(pos, idx, route)
    target, seen = look_ahead(pos, idx, route, cmap, need, xy, radius, on, lookahead)
    return idx, target, seen


def route_index(pos, idx, route: Route):
    """int32: the route point nearest ``pos`` [m] among the :data:`N_AHEAD` from
    ``idx`` on (the index never decreases)."""
    j = jnp.minimum(idx + jnp.arange(N_AHEAD), route.n_valid - 1)
    d2 = jnp.sum((route.xy[j] - pos[None]) ** 2, axis=1)
    return j[jnp.argmin(d2)].astype(jnp.int32)  # int32 also under x64


def look_ahead(pos, idx, route: Route, cmap, need, xy, radius, on, lookahead,
               only=None):  # fmt: skip
    """``(target, seen)``: the look-ahead point of :func:`route_target` from the
    route index ``idx`` (the line-of-sight tests of :data:`N_AHEAD` segments, the
    costly part of guidance, which a loop does only where it steers by the route).

    The points beyond the first :data:`N_NEAR` matter only where ``lookahead``
    reaches past them (a fast robot's): ``only(pred, fn, default, *args)`` tests
    them, ``fn(*args)`` where ``pred`` holds (a batch's gate,
    :func:`jaxnav.gate.when`, which skips them for the robots that do not reach
    so far); ``None``: everywhere. Either gives the same point.
    """
    j = jnp.minimum(idx + jnp.arange(N_AHEAD), route.n_valid - 1)
    pts = route.xy[j]
    within = route.s[j] - route.s[idx] <= lookahead
    here = lookup_clearance(cmap, pos)
    need = jnp.minimum(need, here - 0.02)
    # the segments on one axis: one gather of their samples, not one per segment
    sight = jax.vmap(segment_clear, in_axes=(None, None, 0, None, None, None, None))
    near = sight(cmap, pos, pts[:N_NEAR], need, xy, radius, on)
    args = (cmap, pos, pts[N_NEAR:], need, xy, radius, on)
    if only is None:
        far = sight(*args)
    else:
        far = only(within[N_NEAR], sight, jnp.zeros(N_AHEAD - N_NEAR, bool), *args)
    clear = jnp.concatenate([near, far])
    away = jnp.sum((pts - pos[None]) ** 2, axis=1) >= _MIN_AHEAD**2
    ok = within & clear & away
    k = jnp.where(ok, jnp.arange(N_AHEAD), -1).max()  # the farthest ok point
    blind = jnp.where(within, jnp.arange(N_AHEAD), 0).max()  # lookahead ahead
    return pts[jnp.where(k >= 0, k, blind)], k >= 0


def _closest_approach(pos, xy, vel):
    """f32[n]: the least future distance [m] between ``pos`` and each disc centre
    moving at constant velocity, and f32[n] the time [s] it is reached (>= 0)."""
    d = xy - pos[None]
    vv = jnp.maximum(jnp.sum(vel * vel, axis=1), 1e-12)
    t = jnp.maximum(-jnp.sum(d * vel, axis=1) / vv, 0.0)
    return jnp.sqrt(jnp.sum((d + vel * t[:, None]) ** 2, axis=1)), t


def threats(pos, xy, vel, radius, on, need, horizon=None):
    """bool[n]: seen moving discs that will pass the robot standing at ``pos``
    closer than their radius plus ``need`` within ``horizon`` seconds (default
    :data:`FLEE_HORIZON`; ``inf``: ever)."""
    horizon = FLEE_HORIZON if horizon is None else horizon
    moving = on & (jnp.sum(vel * vel, axis=1) > _STILL * _STILL)
    d, t = _closest_approach(pos, xy, vel)
    # within the horizon: the closest approach, or where the disc is by then
    late = jnp.sqrt(jnp.sum((xy + vel * horizon - pos[None]) ** 2, axis=1))
    d = jnp.where(t <= horizon, d, late)
    return moving & (d < radius + need)


def wait_needed(pos, target, xy, vel, radius, on, need):
    """Whether a seen moving disc will cross the way ``pos -> target`` within
    :data:`WAIT_HORIZON` seconds and none threatens the robot standing at ``pos``
    (:func:`threats`; those call for :func:`flee_command` instead)."""
    moving = on & (jnp.sum(vel * vel, axis=1) > _STILL * _STILL)
    ts = jnp.linspace(0.0, WAIT_HORIZON, 9, dtype=jnp.float32)
    crosses = jnp.zeros(xy.shape[0], bool)
    for t in ts:
        p = xy + vel * t
        crosses |= _disc_segment_gap(pos, target, p, radius, moving) < need
    hit = threats(pos, xy, vel, radius, on, need, jnp.inf)
    return jnp.any(moving & crosses) & ~jnp.any(hit)


def _usable(info):
    """bool[N]: the samples an evasion may drive: the admissible ones, or every
    valid one when none is (braking in place would be hit)."""
    return jnp.where(jnp.any(info.admissible), info.admissible, info.valid)


def flee_command(state, info, cmap, xy, vel, radius, threat):
    """The command of ``EVADE``: the sample whose constant-command arc keeps the
    largest least gap, over the next :data:`FLEE_HORIZON` seconds, to the
    threatening discs (``threat``) and to the static map, among the admissible
    samples (among all valid ones when none is admissible: braking in place would
    be hit). It looks further ahead than the DWA's horizon, which a slow robot needs
    to get out of the way in time.

    A sensed robot evades by :func:`flee_maneuver` instead.

    Returns:
        f32[2] ``[v, w]``.
    """
    vels = info.vels
    v, w = vels[:, 0:1], vels[:, 1:2]  # [N, 1]
    t = jnp.linspace(0.5, FLEE_HORIZON, _FLEE_STEPS, dtype=jnp.float32)[None]
    half = 0.5 * w * t  # [N, K] half the turn by t
    chord = v * t * sinc(half)  # the exact arc, as dynamics.step
    ang = state.pose[2] + half
    px = state.pose[0] + chord * jnp.cos(ang)  # [N, K]
    py = state.pose[1] + chord * jnp.sin(ang)
    gap = jnp.full(px.shape, _FAR, jnp.float32)
    for j in range(xy.shape[0]):
        ox = xy[j, 0] + vel[j, 0] * t
        oy = xy[j, 1] + vel[j, 1] * t
        d = jnp.sqrt((px - ox) ** 2 + (py - oy) ** 2) - radius[j]
        gap = jnp.minimum(gap, jnp.where(threat[j], d, _FAR))
    gap = jnp.minimum(gap, lookup_clearance(cmap, jnp.stack([px, py], axis=-1)))
    worst = jnp.min(gap, axis=1)  # [N]
    best = jnp.argmax(jnp.where(_usable(info), worst, -_FAR))
    return vels[best]


def flee_maneuver(state, info, cmap, xy, vel, radius, on, need, robot, err, cap):
    """The command of a sensed robot's ``EVADE``: the first step of the best of a
    few escape maneuvers, each followed for :data:`FLEE_HORIZON` seconds under the
    robot's acceleration limits.

    :func:`flee_command` holds each window sample for the whole horizon, so a robot
    that is slow to accelerate and nearly at rest sees every arc end within a few
    centimetres of where it stands, and turns in place while the disc comes on. Here
    each maneuver turns toward one of :data:`MANEUVER_HEADINGS` headings around the
    robot's (at ``w_max``, its ``acc_w``) and drives as its heading comes round
    (toward ``v_max cos`` of the heading error, at ``acc_v``); two more brake to a
    stop and, for a robot with ``v_min < 0``, back up straight. A maneuver is safe
    when its least gap [m] (from the robot's centre) to the tracked discs moving at
    their estimated velocities and to the static map stays at least ``need``
    (where the robot's truncated field reads ``cap``, the map does not count: the
    discs decide there). The
    robot takes the safe maneuver whose heading is nearest its target's, so it
    keeps on its way where it can; the one of the largest least gap when none is
    safe. Its first step is the usable window sample (admissible; valid when none
    is) nearest the maneuver's command, in units of the velocity space's extent.

    Args:
        state: the robot's :class:`~jaxnav.types.State`.
        info: the DWA's step information (its samples and their admissibility).
        cmap: the clearance field the robot knows.
        xy, vel, radius, on: f32[k, 2] [m], f32[k, 2] [m/s], f32[k] [m], bool[k]
            the tracked discs.
        need: [m] robot radius + safety.
        robot: :class:`~jaxnav.types.RobotParams`.
        err: [rad] the heading error to the target.
        cap: [m] where ``cmap`` is truncated (a sensed robot's local field reads
            ``cap`` wherever the map is farther).

    Returns:
        f32[2] ``[v, w]``.
    """
    h = MANEUVER_STEP
    f32 = jnp.float32
    theta0 = state.pose[2]
    off = jnp.linspace(-jnp.pi, jnp.pi, MANEUVER_HEADINGS, endpoint=False, dtype=f32)
    off = jnp.concatenate([off, jnp.zeros((2,), f32)])
    psi = theta0 + off  # [P] the heading each maneuver turns to
    # the speed each drives at: v_max (scaled by its heading's cos), 0, v_min
    turning = jnp.arange(psi.shape[0]) < MANEUVER_HEADINGS
    top = jnp.where(turning, robot.v_max, 0.0).astype(f32)
    top = top.at[-1].set(jnp.minimum(robot.v_min, 0.0))

    def wanted(th):
        e = wrap_angle(psi - th)
        forward = top * jnp.maximum(jnp.cos(e), 0.0)
        return e, jnp.where(turning, forward, top)

    x = jnp.full(psi.shape, state.pose[0])
    y = jnp.full(psi.shape, state.pose[1])
    th = jnp.full(psi.shape, theta0)
    v = jnp.full(psi.shape, state.vel[0])
    w = jnp.full(psi.shape, state.vel[1])
    worst = jnp.full(psi.shape, _FAR, f32)
    for k in range(1, int(round(FLEE_HORIZON / h)) + 1):
        e, v_des = wanted(th)
        w_des = jnp.clip(e / h, -robot.w_max, robot.w_max)
        w = w + jnp.clip(w_des - w, -robot.acc_w * h, robot.acc_w * h)
        v = v + jnp.clip(v_des - v, -robot.acc_v * h, robot.acc_v * h)
        mid = th + 0.5 * w * h
        x, y, th = x + v * h * jnp.cos(mid), y + v * h * jnp.sin(mid), th + w * h
        t = k * h
        ox = xy[:, 0] + vel[:, 0] * t  # [k]
        oy = xy[:, 1] + vel[:, 1] * t
        d = jnp.sqrt((x[:, None] - ox[None]) ** 2 + (y[:, None] - oy[None]) ** 2)
        d = d - radius[None]
        disc = jnp.min(jnp.where(on[None], d, _FAR), axis=1)
        static = lookup_clearance(cmap, jnp.stack([x, y], axis=-1))
        static = jnp.where(static < cap, static, _FAR)
        worst = jnp.minimum(worst, jnp.minimum(disc, static))
    toward = jnp.abs(wrap_angle(psi - (theta0 + err)))
    # safe ones first (|angle| <= pi < 10), the nearest the target's heading
    best = jnp.argmin(jnp.where(worst >= need, toward, 10.0 - worst))
    e0, v_des0 = wanted(theta0)
    want = jnp.stack([v_des0[best], jnp.clip(e0[best] / h, -robot.w_max, robot.w_max)])
    span = jnp.stack([jnp.maximum(robot.v_max - robot.v_min, 1e-6), 2.0 * robot.w_max])
    dist = jnp.sum(((info.vels - want[None]) / span[None]) ** 2, axis=1)
    return info.vels[jnp.argmin(jnp.where(_usable(info), dist, _FAR))]


def blocked_ahead(idx, route: Route, xy, vel, radius, on, need):
    """Whether a seen disc at rest covers one of the next :data:`N_AHEAD` route
    points (within its radius plus ``need``)."""
    j = jnp.minimum(idx + jnp.arange(N_AHEAD), route.n_valid - 1)
    pts = route.xy[j]
    still = on & (jnp.sum(vel * vel, axis=1) <= _STILL * _STILL)
    d = jnp.sqrt(jnp.sum((pts[:, None] - xy[None]) ** 2, axis=2)) - radius[None]
    return jnp.any(still[None] & (d < need))


def recovery_command(mode, info, heading_error, w_max, braking):
    """The command of a recovery mode from the DWA's samples.

    ``ROTATE``: the admissible sample with the least ``|v|``, then nearest to
    ``w = clip(2 heading_error, +-w_max)``; ``BACKUP``: the admissible sample with the
    most negative ``v`` (``w`` nearest 0), if one has ``v < 0``; ``WAIT``: the
    braking command (``EVADE``: :func:`flee_command`). Falls back to ``braking``
    when nothing qualifies.

    Returns:
        ``(vel, ok)``: f32[2] and whether the mode could act (False ends it).
    """
    vels, adm = info.vels, info.admissible
    v, w = vels[:, 0], vels[:, 1]
    w_des = jnp.clip(2.0 * heading_error, -w_max, w_max)
    rot_cost = jnp.abs(v) * 1e3 + jnp.abs(w - w_des)
    back_cost = v * 1e3 + jnp.abs(w)
    cost = jnp.where(mode == ROTATE, rot_cost, back_cost)
    usable = adm & jnp.where(mode == BACKUP, v < 0.0, True)
    best = jnp.argmin(jnp.where(usable, cost, _FAR * 1e3))
    any_ok = jnp.any(usable)
    vel = jnp.where(any_ok & (mode != WAIT), vels[best], braking)
    return vel, any_ok | (mode == WAIT)


def ascent_heading(cmap: ClearanceMap, pos):
    """``(angle, flat)``: the direction [rad] in which the clearance of ``cmap``
    grows fastest at ``pos`` [m] (central differences half a field cell apart), and
    whether it does not grow at all there (then the angle means nothing)."""
    eps = 0.5 * cmap.resolution
    dx = jnp.stack([eps, 0.0 * eps])
    dy = jnp.stack([0.0 * eps, eps])
    gx = lookup_clearance(cmap, pos + dx) - lookup_clearance(cmap, pos - dx)
    gy = lookup_clearance(cmap, pos + dy) - lookup_clearance(cmap, pos - dy)
    return jnp.arctan2(gy, gx), gx * gx + gy * gy < 1e-12
