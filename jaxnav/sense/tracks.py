"""The discs a robot tracks from its scans (JAX, one robot).

A robot of a sensed mission knows a disc only through the returns its lidar gets
off it. The rules:

* **Matching.** A return is matched to the disc it came from: the simulated
  detector segments the scan perfectly (the lidar knows which object each beam hit:
  the ``kind`` of :class:`jaxnav.sense.lidar.Cast`), as a tracking pipeline's
  segmentation does for discs that stand apart. What the robot does not get is the
  disc's position, size or velocity.
* **Measurement** (:func:`measure_discs`), from a disc's returns: the nearest
  return's beam points at the disc's centre, which lies one radius beyond it; the
  radius follows from the nearest return's range and the bearings the returns span
  (the geometry of a circle seen from outside); a Gauss-Newton step of a
  least-squares circle fit to all its returns then refines both. A disc seen from
  far away by one beam is a small disc.
* **Partial views** (:func:`observe`): where something nearer hides part of a disc
  its track has sized, the circle through its returns is fitted again with the
  track's radius held (:func:`fit_centre`, from the predicted centre): the radius
  is known, so the visible arc places the centre without the bias of a free fit,
  and the filter corrects the track with it (along the view; across it only as
  far as the arc's spread of bearings fixes it).
* **Tracking** (:func:`update`): an alpha-beta filter per disc (alpha
  :data:`ALPHA`, beta :data:`BETA`): the first measurement starts the track at rest,
  the second starts its velocity at the difference of the two; each later one
  corrects the predicted position by ``alpha`` times the residual and the velocity
  by ``beta / dt`` times it. A track without returns coasts at its
  velocity for :data:`COAST` seconds, then is dropped (until it is seen again).
* **What the DWA gets** (:func:`obstacles`): the tracked discs at their predicted
  positions, with their estimated velocities, the nearest ones first.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jaxnav.presets import TRACK_ALPHA, TRACK_BETA, TRACK_COAST
from jaxnav.sense.lidar import Reading, beam_angles
from jaxnav.types import Obstacles, SensorParams

__all__ = [
    "ALPHA",
    "BETA",
    "COAST",
    "Tracks",
    "init",
    "measure_discs",
    "fit_centre",
    "update",
    "observe",
    "obstacles",
]

Array = Any
ALPHA, BETA = TRACK_ALPHA, TRACK_BETA  # the filter's position and velocity gains
COAST = TRACK_COAST  # [s] a track without returns is kept this long
_NEVER = 1e9  # [s] measurement time of a disc never seen
_TWO_PI = 2.0 * jnp.pi


def _wrap(a):
    """Angles [rad] in (-3 pi, 3 pi) wrapped to [-pi, pi] (rounding, which XLA:CPU
    vectorises; a float remainder it does not)."""
    return a - _TWO_PI * jnp.round(a / _TWO_PI)


_FIT_STEPS = 1  # Gauss-Newton steps of a disc's circle fit
_CENTRE_STEPS = 2  # Gauss-Newton steps of a partial view's fit, its radius held
_DAMPING = 1e-3  # their damping per return (of the normal matrix's 1 per return)
_FAR = 1e6  # [m]


class Tracks(NamedTuple):
    """One track per disc slot of the mission (``n`` = its disc slots)."""

    xy: Array  # f32[n, 2] [m] filtered centre at t_meas
    vel: Array  # f32[n, 2] [m/s] filtered velocity
    radius: Array  # f32[n] [m] estimated radius
    t_meas: Array  # f32[n] [s] time of the last measurement (1e9: never)
    n_meas: Array  # int32[n] measurements since the track (re)started, at most 2
    sized: Array  # bool[n] its radius came from a whole view


def init(n: int) -> Tracks:
    """``n`` tracks of discs never seen."""
    f32 = jnp.float32
    return Tracks(
        jnp.zeros((n, 2), f32),
        jnp.zeros((n, 2), f32),
        jnp.zeros((n,), f32),
        jnp.full((n,), _NEVER, f32),
        jnp.zeros((n,), jnp.int32),
        jnp.zeros((n,), bool),
    )


def measure_discs(pose, reading: Reading, params: SensorParams, slots: int):
    """The discs seen in one scan, one per slot of the lidar's cast (module
    docstring).

    A circle of radius ``r`` whose centre is ``D`` away is seen over the bearings
    within ``alpha`` of its centre's, ``sin(alpha) = r / D``, and its nearest point
    is ``rho = D - r`` away, so ``r = rho sin(alpha) / (1 - sin(alpha))``: ``rho`` is
    the nearest return, ``alpha`` the largest bearing of its returns from that one's
    plus half a beam spacing (the extreme beams lie inside the disc's bearings).

    Args:
        pose: f32[3] the sensor pose at the scan.
        reading: the scan; ``kind == 1 + s`` marks returns off the cast's disc ``s``.
        params: the sensor (``fov``).
        slots: static, the discs the cast tested.

    A view is *whole* when the disc's returns span at least three beams and the
    beam beside each extreme one returns from farther away (or nothing): nothing
    nearer hides part of the disc and the field of view does not cut it; otherwise
    the measured radius is a lower bound (:func:`update`).

    Returns:
        ``(found, centre, radius, whole)``: bool[slots], f32[slots, 2] [m],
        f32[slots] [m], bool[slots].
    """
    n = reading.range.shape[0]
    ang = beam_angles(pose[2], params.fov, n)
    spacing = params.fov / max(n - 1, 1)
    mine = reading.kind[None, :] == 1 + jnp.arange(slots)[:, None]  # [slots, n]
    rng = jnp.where(mine, reading.range[None, :], _FAR)
    near = jnp.argmin(rng, axis=1)  # the nearest return of each disc
    rho = jnp.take_along_axis(rng, near[:, None], axis=1)[:, 0]
    a0 = ang[near]  # its bearing: toward the centre
    off = jnp.abs(_wrap(ang[None, :] - a0[:, None]))  # [slots, n]
    alpha = jnp.max(jnp.where(mine, off, 0.0), axis=1) + 0.5 * spacing
    sin_a = jnp.minimum(jnp.sin(jnp.minimum(alpha, 0.5 * jnp.pi)), 0.95)
    found = jnp.any(mine, axis=1)
    radius = jnp.where(found, rho * sin_a / (1.0 - sin_a), 0.0)
    d = jnp.where(found, rho + radius, 0.0)
    centre = jnp.stack([pose[0] + d * jnp.cos(a0), pose[1] + d * jnp.sin(a0)], axis=1)
    # refined by a geometric circle fit to every return (a Gauss-Newton step from
    # there): the beams' spacing no longer sets the centre's error
    px, py = _returns(pose, reading, ang)
    for _ in range(_FIT_STEPS):
        centre, radius = _fit_step(px, py, mine, centre, radius)
    return found, centre, radius, _whole(reading, mine, ang, a0, params.fov)


def _returns(pose, reading: Reading, ang):
    """f32[n] x and y [m] of every beam's end (far away for beams without return:
    the fits weigh only a slot's own returns)."""
    return (pose[0] + reading.range * jnp.cos(ang),
            pose[1] + reading.range * jnp.sin(ang))  # fmt: skip


def fit_centre(pose, reading: Reading, params: SensorParams, centre, radius):
    """Each slot's centre [m] from its returns with its radius held: Gauss-Newton
    steps (:data:`_CENTRE_STEPS`) of the least-squares circle of radius ``radius``
    through them, from ``centre``.

    The steps are damped (:data:`_DAMPING` per return), so a direction the returns
    do not fix (across the view, where a narrow arc's bearings barely spread) keeps
    its start; a slot with fewer than two returns, or whose step is degenerate or
    longer than its radius, keeps ``centre``.

    Args:
        pose: f32[3] the sensor pose at the scan.
        reading: the scan (``kind == 1 + s``: slot ``s``'s returns).
        params: the sensor (``fov``).
        centre: f32[slots, 2] [m] the start (the track's prediction).
        radius: f32[slots] [m] the radius held.

    Returns:
        f32[slots, 2] [m].
    """
    slots = centre.shape[0]
    ang = beam_angles(pose[2], params.fov, reading.range.shape[0])
    mine = reading.kind[None, :] == 1 + jnp.arange(slots)[:, None]  # [slots, n]
    px, py = _returns(pose, reading, ang)
    w = mine.astype(jnp.float32)
    count = jnp.sum(w, axis=1)
    start = centre
    for _ in range(_CENTRE_STEPS):
        jx, jy, e = _residuals(px, py, mine, centre, radius)
        q = jnp.stack([jx * jx, jx * jy, jy * jy, jx * e, jy * e])
        sxx, sxy, syy, bx, by = q @ w.T  # [slots] each (as _fit_step)
        lam = _DAMPING * count
        sxx, syy = sxx + lam, syy + lam
        det = sxx * syy - sxy * sxy
        det = jnp.where(jnp.abs(det) > 1e-30, det, 1e-30)
        step = jnp.stack([-(syy * bx - sxy * by), -(sxx * by - sxy * bx)], -1)
        centre = centre + step / det[:, None]
    moved = jnp.sqrt(jnp.sum((centre - start) ** 2, axis=1))
    ok = (count >= 2) & jnp.all(jnp.isfinite(centre), axis=1) & (moved <= radius)
    return jnp.where(ok[:, None], centre, start)


def _whole(reading: Reading, mine, ang, a0, fov):
    """bool[slots]: whether each disc's view is whole (:func:`measure_discs`)."""
    n = reading.range.shape[0]
    signed = _wrap(ang[None, :] - a0[:, None])  # [slots, n]
    lo = jnp.argmin(jnp.where(mine, signed, _FAR), axis=1)  # the extreme beams
    hi = jnp.argmax(jnp.where(mine, signed, -_FAR), axis=1)
    full = fov >= 2.0 * jnp.pi - 1e-4  # beam n - 1 points where beam 0 does

    def beside(b, step):
        nb = b + step
        wrapped = jnp.where(nb < 0, nb + n - 1, jnp.where(nb > n - 1, nb - n + 1, nb))
        inside = (nb >= 0) & (nb <= n - 1)
        clear = reading.range[wrapped] > reading.range[b]  # farther, or nothing
        clear = clear & (reading.kind[wrapped] != reading.kind[b])
        return jnp.where(inside, clear, full & clear)

    return (jnp.sum(mine, axis=1) >= 3) & beside(lo, -1) & beside(hi, 1)


def _residuals(px, py, mine, centre, radius):
    """f32[n] each: for every return (``px, py``), ``e``, its distance [m] from its
    slot's circle (``centre`` f32[slots, 2], ``radius`` f32[slots]; ``mine``
    bool[slots, n]), and ``jx, jy``, the derivatives of ``e`` by the centre's x and
    y. A return that is nobody's is measured against any slot (its weight is 0)."""
    slot = jnp.argmax(mine, axis=0)  # [n]
    dx, dy = px - centre[slot, 0], py - centre[slot, 1]
    dist = jnp.maximum(jnp.sqrt(dx * dx + dy * dy), 1e-6)
    return -dx / dist, -dy / dist, dist - radius[slot]


def _fit_step(px, py, mine, centre, radius):
    """One Gauss-Newton step of the least-squares circle through each slot's
    returns (``px, py`` f32[n], ``mine`` bool[slots, n]); a slot with fewer than
    three returns, or whose step is degenerate or moves the radius by more than a
    factor of two, keeps its estimate.

    Each return belongs to one slot at most, so the step needs one pass over the
    beams (with its slot's centre and radius) and the normal equations' sums per
    slot are one matrix product with the slots' one-hot masks (XLA:CPU's dot is
    fast where its minor-axis sums are not)."""
    w = mine.astype(jnp.float32)  # [slots, n]
    jx, jy, e = _residuals(px, py, mine, centre, radius)  # d e / d r = -1
    one = jnp.ones_like(e)
    q = jnp.stack([jx * jx, jx * jy, -jx, jy * jy, -jy, one, jx * e, jy * e, -e])
    sxx, sxy, sxr, syy, syr, srr, bx, by, br = q @ w.T  # [slots] each
    a = (
        jnp.stack(
            [
                jnp.stack([sxx, sxy, sxr], -1),
                jnp.stack([sxy, syy, syr], -1),
                jnp.stack([sxr, syr, srr], -1),
            ],
            -2,
        )
        + 1e-9 * jnp.eye(3)[None]
    )
    step = _solve3(a, -jnp.stack([bx, by, br], -1))
    new_c = centre + step[:, :2]
    new_r = radius + step[:, 2]
    ok = (srr >= 3) & jnp.all(jnp.isfinite(step), axis=1)
    ok = ok & (new_r > 0.5 * radius) & (new_r < 2.0 * radius)
    return jnp.where(ok[:, None], new_c, centre), jnp.where(ok, new_r, radius)


def _solve3(a, b):
    """``a x = b`` for stacks of 3 x 3 systems (``a`` [..., 3, 3], ``b`` [..., 3]) by
    Cramer's rule: closed form, no LAPACK call per system."""
    c0, c1, c2 = a[..., :, 0], a[..., :, 1], a[..., :, 2]
    det = jnp.sum(c0 * jnp.cross(c1, c2), axis=-1)
    det = jnp.where(jnp.abs(det) > 1e-30, det, 1e-30)
    x0 = jnp.sum(b * jnp.cross(c1, c2), axis=-1)
    x1 = jnp.sum(c0 * jnp.cross(b, c2), axis=-1)
    x2 = jnp.sum(c0 * jnp.cross(c1, b), axis=-1)
    return jnp.stack([x0, x1, x2], axis=-1) / det[..., None]


def _predict(xy, vel, t_meas, t):
    """``(dt, alive, pred)`` of tracks at time ``t`` [s]: the time since each was
    measured, whether it is live (measured within :data:`COAST`; never seen:
    ``t_meas`` 1e9, ``dt < 0``) and where it is predicted [m] (where it was
    measured, for a track that is not live)."""
    dt = t - t_meas
    alive = (dt >= 0) & (dt <= COAST)
    return dt, alive, xy + vel * jnp.where(alive, dt, 0.0)[:, None]


def update(tracks: Tracks, idx, found, centre, radius, whole, t) -> Tracks:
    """The tracks after the measurements of one scan at time ``t`` [s].

    A radius from a whole view sizes the track (smoothed by ``alpha``); one from a
    partial view (part of the disc hidden, :func:`measure_discs`) is a lower bound:
    the track keeps the larger of it and what it had. A sized track's partial view
    corrects it as a whole one does: its centre is expected to come from
    :func:`fit_centre` with the track's radius (:func:`observe`), as a free fit's
    is biased.

    Args:
        tracks: the tracks before.
        idx: int32[slots] the mission's disc slot of each measured slot (distinct).
        found, centre, radius, whole: :func:`measure_discs`'s result.
        t: f32[] [s] the scan's time.
    """
    xy, vel, r, t_meas, n_meas, sized = (a[idx] for a in tracks)
    dt, alive, pred = _predict(xy, vel, t_meas, t)
    step = jnp.where(alive & (dt > 0), dt, 1.0)
    resid = centre - pred
    new_xy = jnp.where(alive[:, None], pred + ALPHA * resid, centre)
    new_vel = jnp.where(alive[:, None], vel + (BETA / step)[:, None] * resid, 0.0)
    # the second measurement starts the velocity at the difference of the two
    second = alive & (n_meas == 1)
    new_xy = jnp.where(second[:, None], centre, new_xy)
    new_vel = jnp.where(second[:, None], (centre - xy) / step[:, None], new_vel)
    sized = alive & sized
    smoothed = jnp.where(sized, r + ALPHA * (radius - r), radius)
    new_r = jnp.where(whole, smoothed, jnp.maximum(jnp.where(alive, r, 0.0), radius))
    new_n = jnp.where(alive, jnp.minimum(n_meas + 1, 2), 1)
    keep = ~found
    new = Tracks(
        jnp.where(keep[:, None], xy, new_xy),
        jnp.where(keep[:, None], vel, new_vel),
        jnp.where(keep, r, new_r),
        jnp.where(keep, t_meas, t),
        jnp.where(keep, n_meas, new_n).astype(jnp.int32),
        jnp.where(keep, sized, sized | whole),
    )
    return jax.tree.map(lambda a, b: a.at[idx].set(b), tracks, new)


def observe(tracks: Tracks, idx, pose, reading: Reading, params: SensorParams, t):
    """The tracks after one scan at time ``t`` [s] from ``pose`` (f32[3]): its discs
    measured (:func:`measure_discs`), those a sized track sees only in part fitted
    again with the track's radius (:func:`fit_centre`, from the track's prediction),
    and the filter's update (:func:`update`).

    Args:
        idx: int32[slots] the mission's disc slot of each of the cast's slots
            (distinct; ``reading.kind == 1 + s`` marks returns off slot ``s``).
    """
    found, centre, radius, whole = measure_discs(pose, reading, params, idx.shape[0])
    xy, vel, r, t_meas, _, sized = (a[idx] for a in tracks)
    _, alive, pred = _predict(xy, vel, t_meas, t)
    hidden = found & ~whole & alive & sized
    refit = fit_centre(pose, reading, params, pred, r)
    centre = jnp.where(hidden[:, None], refit, centre)
    return update(tracks, idx, found, centre, radius, whole, t)


def obstacles(tracks: Tracks, t, pos, k: int) -> tuple[Obstacles, Array]:
    """The ``k`` nearest live tracks as the DWA's discs at time ``t`` [s].

    Returns:
        ``(discs, gap)``: :class:`~jaxnav.types.Obstacles` (predicted ``xy``, ``vel``,
        ``radius``, ``active``) and f32[n] every track's gap [m] to ``pos`` (centre
        distance minus radius; ``_FAR`` for tracks that are not live).
    """
    _, live, xy = _predict(tracks.xy, tracks.vel, tracks.t_meas, t)
    gap = jnp.sqrt(jnp.sum((xy - pos[None]) ** 2, axis=1)) - tracks.radius
    gap = jnp.where(live, gap, _FAR)
    discs = Obstacles(xy=xy, vel=tracks.vel, radius=tracks.radius, active=live)
    if xy.shape[0] > k:
        _, near = jax.lax.top_k(-gap, k)
        discs = jax.tree.map(lambda a: a[near], discs)
    return discs, gap
