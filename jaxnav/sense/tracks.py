"""The discs a robot tracks from its scans (JAX, one robot).

A robot of a sensed mission knows a disc only through the returns its lidar gets
off it. The rules:

* **Matching.** A return is matched to the disc it came from: the simulated
  detector segments the scan perfectly (the lidar knows which object each beam hit,
  :data:`jaxnav.sense.lidar.Cast.kind`), as a tracking pipeline's segmentation does
  for discs that stand apart. What the robot does not get is the disc's position,
  size or velocity.
* **Measurement** (:func:`measure_discs`), from a disc's returns: the nearest
  return's beam points at the disc's centre, which lies one radius beyond it; the
  radius follows from the nearest return's range and the bearings the returns span
  (the geometry of a circle seen from outside); two Gauss-Newton steps of a
  least-squares circle fit to all its returns then refine both. A disc seen from
  far away by one beam is a small disc.
* **Tracking** (:func:`update`): an alpha-beta filter per disc (alpha
  :data:`ALPHA`, beta :data:`BETA`): the first measurement starts the track at rest;
  each later one corrects the predicted position by ``alpha`` times the residual and
  the velocity by ``beta / dt`` times it. A track without returns coasts at its
  velocity for :data:`COAST` seconds, then is dropped (until it is seen again).
* **What the DWA gets** (:func:`obstacles`): the tracked discs at their predicted
  positions, with their estimated velocities, the nearest ones first.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from jaxnav.control.dynamics import wrap_angle
from jaxnav.presets import TRACK_ALPHA, TRACK_BETA, TRACK_COAST
from jaxnav.sense.lidar import Reading, beam_angles
from jaxnav.types import Obstacles, SensorParams

__all__ = ["ALPHA", "BETA", "COAST", "Tracks", "init", "measure_discs", "update",
           "obstacles"]  # fmt: skip

Array = Any
ALPHA, BETA = TRACK_ALPHA, TRACK_BETA  # the filter's position and velocity gains
COAST = TRACK_COAST  # [s] a track without returns is kept this long
_NEVER = 1e9  # [s] measurement time of a disc never seen
_FIT_STEPS = 2  # Gauss-Newton steps of a disc's circle fit
_FAR = 1e6  # [m]


class Tracks(NamedTuple):
    """One track per disc slot of the mission (``n`` = its disc slots)."""

    xy: Array  # f32[n, 2] [m] filtered centre at t_meas
    vel: Array  # f32[n, 2] [m/s] filtered velocity
    radius: Array  # f32[n] [m] estimated radius
    t_meas: Array  # f32[n] [s] time of the last measurement (1e9: never)


def init(n: int) -> Tracks:
    """``n`` tracks of discs never seen."""
    f32 = jnp.float32
    return Tracks(
        jnp.zeros((n, 2), f32),
        jnp.zeros((n, 2), f32),
        jnp.zeros((n,), f32),
        jnp.full((n,), _NEVER, f32),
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

    Returns:
        ``(found, centre, radius)``: bool[slots], f32[slots, 2] [m], f32[slots] [m].
    """
    n = reading.range.shape[0]
    ang = beam_angles(pose[2], params.fov, n)
    spacing = params.fov / max(n - 1, 1)
    mine = reading.kind[None, :] == 1 + jnp.arange(slots)[:, None]  # [slots, n]
    rng = jnp.where(mine, reading.range[None, :], _FAR)
    near = jnp.argmin(rng, axis=1)  # the nearest return of each disc
    rho = jnp.take_along_axis(rng, near[:, None], axis=1)[:, 0]
    a0 = ang[near]  # its bearing: toward the centre
    off = jnp.abs(wrap_angle(ang[None, :] - a0[:, None]))  # [slots, n]
    alpha = jnp.max(jnp.where(mine, off, 0.0), axis=1) + 0.5 * spacing
    sin_a = jnp.minimum(jnp.sin(jnp.minimum(alpha, 0.5 * jnp.pi)), 0.95)
    found = jnp.any(mine, axis=1)
    radius = jnp.where(found, rho * sin_a / (1.0 - sin_a), 0.0)
    d = jnp.where(found, rho + radius, 0.0)
    centre = jnp.stack([pose[0] + d * jnp.cos(a0), pose[1] + d * jnp.sin(a0)], axis=1)
    # refined by a geometric circle fit to every return (Gauss-Newton from there):
    # the beams' spacing no longer sets the centre's error
    px = pose[0] + reading.range * jnp.cos(ang)
    py = pose[1] + reading.range * jnp.sin(ang)
    for _ in range(_FIT_STEPS):
        centre, radius = _fit_step(px, py, mine, centre, radius)
    return found, centre, radius


def _fit_step(px, py, mine, centre, radius):
    """One Gauss-Newton step of the least-squares circle through each slot's
    returns (``px, py`` f32[n], ``mine`` bool[slots, n]); a slot with fewer than
    three returns, or whose step is degenerate or moves the radius by more than a
    factor of two, keeps its estimate."""
    dx = px[None, :] - centre[:, 0:1]
    dy = py[None, :] - centre[:, 1:2]
    dist = jnp.maximum(jnp.sqrt(dx * dx + dy * dy), 1e-6)
    ux, uy = dx / dist, dy / dist
    w = mine.astype(jnp.float32)
    e = (dist - radius[:, None]) * w
    jac = jnp.stack([-ux * w, -uy * w, -w], axis=-1)  # [slots, n, 3]
    a = jnp.einsum("snk,snl->skl", jac, jac) + 1e-9 * jnp.eye(3)[None]
    b = -jnp.einsum("snk,sn->sk", jac, e)
    step = jnp.linalg.solve(a, b[..., None])[..., 0]
    new_c = centre + step[:, :2]
    new_r = radius + step[:, 2]
    ok = (jnp.sum(w, axis=1) >= 3) & jnp.all(jnp.isfinite(step), axis=1)
    ok = ok & (new_r > 0.5 * radius) & (new_r < 2.0 * radius)
    return jnp.where(ok[:, None], new_c, centre), jnp.where(ok, new_r, radius)


def update(tracks: Tracks, idx, found, centre, radius, t) -> Tracks:
    """The tracks after the measurements of one scan at time ``t`` [s].

    Args:
        tracks: the tracks before.
        idx: int32[slots] the mission's disc slot of each measured slot (distinct).
        found, centre, radius: :func:`measure_discs`'s result.
        t: f32[] [s] the scan's time.
    """
    xy, vel, r, t_meas = (a[idx] for a in tracks)
    dt = t - t_meas
    alive = (dt >= 0) & (dt <= COAST)  # (never seen: t_meas 1e9, dt < 0)
    pred = xy + vel * jnp.where(alive, dt, 0.0)[:, None]
    resid = centre - pred
    gain = BETA / jnp.where(alive & (dt > 0), dt, 1.0)
    new_xy = jnp.where(alive[:, None], pred + ALPHA * resid, centre)
    new_vel = jnp.where(alive[:, None], vel + gain[:, None] * resid, 0.0)
    new_r = jnp.where(alive, r + ALPHA * (radius - r), radius)
    keep = ~found
    new = Tracks(
        jnp.where(keep[:, None], xy, new_xy),
        jnp.where(keep[:, None], vel, new_vel),
        jnp.where(keep, r, new_r),
        jnp.where(keep, t_meas, t),
    )
    return jax.tree.map(lambda a, b: a.at[idx].set(b), tracks, new)


def obstacles(tracks: Tracks, t, pos, k: int) -> tuple[Obstacles, Array]:
    """The ``k`` nearest live tracks as the DWA's discs at time ``t`` [s].

    Returns:
        ``(discs, gap)``: :class:`~jaxnav.types.Obstacles` (predicted ``xy``, ``vel``,
        ``radius``, ``active``) and f32[n] every track's gap [m] to ``pos`` (centre
        distance minus radius; ``_FAR`` for tracks that are not live).
    """
    dt = t - tracks.t_meas
    live = (dt >= 0) & (dt <= COAST)
    xy = tracks.xy + tracks.vel * jnp.where(live, dt, 0.0)[:, None]
    gap = jnp.sqrt(jnp.sum((xy - pos[None]) ** 2, axis=1)) - tracks.radius
    gap = jnp.where(live, gap, _FAR)
    discs = Obstacles(xy=xy, vel=tracks.vel, radius=tracks.radius, active=live)
    if xy.shape[0] > k:
        _, near = jax.lax.top_k(-gap, k)
        discs = jax.tree.map(lambda a: a[near], discs)
    return discs, gap
