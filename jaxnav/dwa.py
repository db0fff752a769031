"""The dynamic window approach for one robot and one weight setting (JAX).

One control step (:func:`select_control`):

1. :func:`sample_controls`: an ``n_v x n_w`` linspace grid over the dynamic window
   (eq. 4) clipped to the velocity space (eq. 3). Fixed shape ``N = n_v n_w``; samples
   outside the limits (only when the window is empty) are masked, never dropped.
   Sample ``i`` has ``v`` index ``i // n_w`` and ``w`` index ``i % n_w``.
2. :func:`rollout`: each ``(v, w)`` held for ``T = cfg.horizon`` steps of ``cfg.dt``
   along exact arcs in closed form, with about ``2 sqrt(T)`` sin/cos pairs per
   sample (angle-addition products) instead of trig at every step and no serial
   recurrence (which XLA:CPU fuses badly).
3. :func:`clearance_along`: the gap between the robot's disc and the nearest
   obstacle over the rollout's poses at ``t = dt, ..., T dt``: static obstacles by a
   bilinear lookup in the :class:`~jaxnav.types.ClearanceMap`, dynamic discs
   predicted at constant velocity at each rollout time.
4. Admissibility (eq. 5): a sample is admissible iff it is inside the window and the
   limits, its gap is ``>= robot.safety`` (it never comes within ``radius + safety``
   of an obstacle), and ``|v| <= sqrt(2 dist brake_v)``, ``|w| <= sqrt(2 dist
   brake_w)`` with ``dist = max(gap, 0)``.
5. :mod:`jaxnav.costs`: the four terms, normalised over the admissible samples, and
   ``E``. The admissible sample with the largest ``E`` wins (the first index on
   ties); with none admissible the command is :func:`jaxnav.dynamics.braking_command`.

Outputs are always finite. :mod:`jaxnav.batch` is the only place that applies vmap.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxnav import costs
from jaxnav.dynamics import braking_command, dynamic_window, sinc
from jaxnav.grid import GridMap, clearance_field
from jaxnav.types import (
    ClearanceMap,
    DWAConfig,
    Obstacles,
    RobotParams,
    State,
    Weights,
)

__all__ = [
    "DWAInfo",
    "make_clearance_map",
    "lookup_clearance",
    "sample_controls",
    "rollout",
    "clearance_along",
    "select_control",
]

Array = Any
_NEG = -1e30  # score of inadmissible samples (finite)
_FAR = 1e6  # [m] distance to an inactive obstacle


class DWAInfo(NamedTuple):
    """Everything :func:`select_control` computed (one robot, one weight setting)."""

    vels: Array  # f32[N, 2] sampled [v, w]
    valid: Array  # bool[N] inside the window and the limits
    raw_terms: Array  # f32[N, 4] Head, Vel, Dist, Head_smooth before normalisation
    terms: Array  # f32[N, 4] normalised over the admissible samples (0 elsewhere)
    score: Array  # f32[N] E for admissible samples, -1e30 elsewhere
    admissible: Array  # bool[N]
    clearance: Array  # f32[N] gap along each rollout [m]
    best: Array  # int32 index of the chosen sample (0 when none is admissible)
    any_admissible: Array  # bool
    best_traj: Array  # f32[T, 3] rollout of the chosen sample


def make_clearance_map(grid: GridMap) -> ClearanceMap:
    """Convert a grid into the static-obstacle field used by the DWA.

    The :func:`jaxnav.grid.clearance_field` is padded by one ring of cells whose value
    is one cell below the neighbouring edge cell (at most ``-res / 2``), so bilinear
    lookups cross zero at the map border and everything outside the map reads as
    blocked; the origin moves out by one cell accordingly.

    Args:
        grid: the occupancy grid.

    Returns:
        A :class:`ClearanceMap` of float32 jax arrays, field ``[rows + 2, cols + 2]``.
    """
    field = clearance_field(grid)
    res = grid.resolution
    padded = np.pad(field, 1, mode="edge")
    ring = np.ones(padded.shape, dtype=bool)
    ring[1:-1, 1:-1] = False
    padded[ring] = np.minimum(padded[ring] - res, -0.5 * res)
    origin = np.asarray(grid.origin, dtype=np.float64) - res
    return ClearanceMap(
        field=jnp.asarray(padded, dtype=jnp.float32),
        origin=jnp.asarray(origin, dtype=jnp.float32),
        resolution=jnp.asarray(res, dtype=jnp.float32),
    )


def lookup_clearance(cmap: ClearanceMap, xy):
    """Bilinear clearance [m] at world points ``xy`` f32[..., 2] -> f32[...].

    Interpolates between cell centres; points beyond the outermost centres take the
    edge value (negative for a map from :func:`make_clearance_map`). The field must
    have at least 2 rows and 2 columns.
    """
    field = cmap.field
    rows, cols = field.shape
    u = (xy[..., 0] - cmap.origin[0]) / cmap.resolution - 0.5  # column coordinate
    s = (xy[..., 1] - cmap.origin[1]) / cmap.resolution - 0.5  # row coordinate
    u = jnp.clip(u, 0.0, cols - 1.0)
    s = jnp.clip(s, 0.0, rows - 1.0)
    c0 = jnp.minimum(u.astype(jnp.int32), cols - 2)  # floor, as u >= 0
    r0 = jnp.minimum(s.astype(jnp.int32), rows - 2)
    fu = u - c0.astype(jnp.float32)
    fs = s - r0.astype(jnp.float32)
    # one gather of the four corners per point: [cells, 4] table built once per call
    corners = jnp.stack(
        [field[:-1, :-1], field[:-1, 1:], field[1:, :-1], field[1:, 1:]], axis=-1
    ).reshape(-1, 4)
    idx = r0 * (cols - 1) + c0
    q = jnp.take(corners, idx, axis=0, mode="clip")
    top = q[..., 0] + fu * (q[..., 1] - q[..., 0])
    bottom = q[..., 2] + fu * (q[..., 3] - q[..., 2])
    return top + fs * (bottom - top)


def sample_controls(state: State, robot: RobotParams, cfg: DWAConfig):
    """The fixed-shape velocity samples of the clipped dynamic window.

    Args:
        state: current state.
        robot: limits.
        cfg: static config (``n_v``, ``n_w``, ``dt``).

    Returns:
        ``(vels, valid)``: f32[N, 2] ``[v, w]`` on a linspace grid from ``lo`` to
        ``hi`` of :func:`jaxnav.dynamics.dynamic_window` (the midpoint when a count is
        1), and bool[N], False for samples outside the window or the limits.
    """
    lo, hi = dynamic_window(state, robot, cfg)

    def axis(n, a, b):
        frac = jnp.linspace(0.0, 1.0, n) if n > 1 else jnp.full((1,), 0.5)
        return jnp.minimum(a + (b - a) * frac.astype(jnp.float32), b)

    vs = axis(cfg.n_v, lo[0], hi[0])
    ws = axis(cfg.n_w, lo[1], hi[1])
    vels = jnp.stack([jnp.repeat(vs, cfg.n_w), jnp.tile(ws, cfg.n_v)], axis=1)
    # lo >= the lower limits and hi <= the upper ones by construction, so every
    # sample is inside the window and the limits unless the window is empty
    window_ok = (lo[0] <= hi[0]) & (lo[1] <= hi[1])
    valid = jnp.broadcast_to(window_ok, (cfg.n_samples,))
    return vels, valid


def _split(n_steps: int) -> tuple[int, int]:
    """``(n_q, n_r)`` with ``n_q * n_r >= n_steps`` and ``n_q + n_r`` small."""
    n_r = max(1, int(round(np.sqrt(n_steps))))
    return -(-n_steps // n_r), n_r


def _arcs(state: State, vels, cfg: DWAConfig):
    """Rollout positions without trig per step.

    The pose at ``t_k = k dt`` of the arc with constant ``(v, w)`` is
    ``p0 + v t_k sinc(phi_k) e^{i (theta0 + phi_k)}`` with ``phi_k = w t_k / 2``
    (complex notation for the plane). ``e^{i phi_k}`` for ``k = q n_r + r`` is the
    product ``e^{i r b} e^{i q n_r b}`` with ``b = w dt / 2``, so each sample needs
    only ``n_q + n_r`` (about ``2 sqrt(T)``) sin/cos pairs instead of ``T``.

    Returns:
        ``(x, y)``: f32[N, T] positions [m] at ``t = dt .. T dt``.
    """
    n_steps = cfg.horizon
    n_q, n_r = _split(n_steps + 1)
    x0, y0, th0 = state.pose[0], state.pose[1], state.pose[2]
    v, w = vels[:, 0], vels[:, 1]
    b = 0.5 * cfg.dt * w  # [rad] half heading change per step
    r_ang = b[:, None] * jnp.arange(n_r, dtype=jnp.float32)[None, :]
    q_ang = b[:, None] * (n_r * jnp.arange(n_q, dtype=jnp.float32))[None, :]
    rc, rs = jnp.cos(r_ang), jnp.sin(r_ang)  # [N, n_r]
    qc, qs = jnp.cos(q_ang), jnp.sin(q_ang)  # [N, n_q]
    # e^{i phi_k} for k = q n_r + r, flattened over (q, r), then k = 1..T kept
    pc = qc[:, :, None] * rc[:, None, :] - qs[:, :, None] * rs[:, None, :]
    ps = qs[:, :, None] * rc[:, None, :] + qc[:, :, None] * rs[:, None, :]
    pc = pc.reshape(-1, n_q * n_r)[:, 1 : n_steps + 1]
    ps = ps.reshape(-1, n_q * n_r)[:, 1 : n_steps + 1]
    k = jnp.arange(1, n_steps + 1, dtype=jnp.float32)
    phi = b[:, None] * k[None, :]
    small = jnp.abs(phi) < 1e-3
    sinc_phi = jnp.where(small, 1.0 - phi * phi / 6.0, ps / jnp.where(small, 1.0, phi))
    length = (v[:, None] * (cfg.dt * k)[None, :]) * sinc_phi  # chord length [m]
    c0, s0 = jnp.cos(th0), jnp.sin(th0)
    hc = c0 * pc - s0 * ps  # cos(theta0 + phi_k)
    hs = s0 * pc + c0 * ps
    x = x0 + length * hc
    y = y0 + length * hs
    return x, y


def _final_pose(state: State, vels, cfg: DWAConfig):
    """Pose at ``t = T dt`` in closed form (a few sin/cos per sample).

    Computed apart from :func:`_arcs` on purpose: slicing the last step out of the
    fused ``[N, T]`` positions makes XLA materialise them (about 25 % slower).

    Returns:
        ``(x, y, cos_theta, sin_theta)``, each f32[N].
    """
    t_end = cfg.dt * cfg.horizon
    v, w = vels[:, 0], vels[:, 1]
    half = 0.5 * w * t_end
    mid = state.pose[2] + half
    length = v * t_end * sinc(half)
    end = state.pose[2] + w * t_end
    x = state.pose[0] + length * jnp.cos(mid)
    y = state.pose[1] + length * jnp.sin(mid)
    return x, y, jnp.cos(end), jnp.sin(end)


def rollout(state: State, vels, cfg: DWAConfig):
    """Poses along each sample's arc at ``t = dt, 2 dt, ..., T dt``.

    Exact arcs (straight lines for ``w = 0``) in closed form, with about
    ``2 sqrt(T)`` sin/cos pairs per sample rather than ``T`` (see :func:`_arcs`).

    Args:
        state: start state (uses ``pose``).
        vels: f32[N, 2] constant commands ``[v, w]``.
        cfg: static config (``dt``, ``horizon``).

    Returns:
        f32[N, T, 3] poses ``[x, y, theta]``, theta unwrapped (``theta0 + k w dt``).
    """
    x, y = _arcs(state, vels, cfg)
    k = jnp.arange(1, cfg.horizon + 1, dtype=jnp.float32)
    theta = state.pose[2] + (cfg.dt * vels[:, 1])[:, None] * k[None, :]
    return jnp.stack([x, y, theta], axis=2)


def _point_gap(x, y, cmap: ClearanceMap, obstacles: Obstacles, robot, cfg):
    """Gap [m] between the robot's disc and the nearest obstacle at each rollout point.

    Args:
        x, y: f32[N, T] positions [m] at ``t = dt .. T dt``.

    Returns:
        f32[N, T].
    """
    n_steps = x.shape[1]
    t = cfg.dt * jnp.arange(1, n_steps + 1, dtype=jnp.float32)  # [T]
    g = lookup_clearance(cmap, jnp.stack([x, y], axis=-1))
    for j in range(obstacles.xy.shape[0]):  # few slots: [N, T] work per slot
        dx = x - (obstacles.xy[j, 0] + obstacles.vel[j, 0] * t)[None, :]
        dy = y - (obstacles.xy[j, 1] + obstacles.vel[j, 1] * t)[None, :]
        d_j = jnp.sqrt(dx * dx + dy * dy) - obstacles.radius[j]
        g = jnp.minimum(g, jnp.where(obstacles.active[j], d_j, _FAR))
    return g - robot.radius


def clearance_along(traj, cmap: ClearanceMap, obstacles: Obstacles, robot, cfg):
    """The gap [m] between the robot's disc and the nearest obstacle along each rollout.

    ``min_t min(static(p_t), min_j |p_t - (o_j + u_j t)| - r_j) - robot.radius`` over
    the rollout poses ``p_t`` at ``t = dt, ..., T dt``, with ``static`` the bilinear
    clearance of :func:`lookup_clearance` and ``o_j, u_j, r_j`` the active dynamic
    discs' position, velocity and radius.

    Args:
        traj: f32[N, T, 3] rollout poses.
        cmap: static clearance field.
        obstacles: dynamic discs, f32[M, 2] xy and vel, f32[M] radius, bool[M] active.
        robot: limits (uses ``radius``).
        cfg: static config (``dt``).

    Returns:
        f32[N] gap [m] (negative when the robot's disc overlaps an obstacle).
    """
    g = _point_gap(traj[:, :, 0], traj[:, :, 1], cmap, obstacles, robot, cfg)
    return jnp.min(g, axis=1)


def select_control(
    state: State,
    target,
    obstacles: Obstacles,
    cmap: ClearanceMap,
    weights: Weights,
    robot: RobotParams,
    cfg: DWAConfig,
):
    """One DWA step for one robot and one weight setting.

    Args:
        state: current state.
        target: f32[2] local target [m] (goal or current key node) used by Head and
            Head_smooth.
        obstacles: dynamic discs, padded to ``cfg.max_obstacles``.
        cmap: static clearance field.
        weights: alpha, beta, gamma, phi.
        robot: limits.
        cfg: static config.

    Returns:
        ``(vel, info)``: f32[2] command ``[v, w]`` and a :class:`DWAInfo`.
    """
    vels, valid = sample_controls(state, robot, cfg)
    x, y = _arcs(state, vels, cfg)
    x_end, y_end, cos_end, sin_end = _final_pose(state, vels, cfg)
    g = _point_gap(x, y, cmap, obstacles, robot, cfg)
    d2 = (x - target[0]) ** 2 + (y - target[1]) ** 2
    # one variadic reduction over T, so XLA computes each rollout point once
    gap, d2_min = lax.reduce(
        (g, d2),
        (jnp.float32(_FAR), jnp.float32(_FAR * _FAR)),
        lambda a, b: (jnp.minimum(a[0], b[0]), jnp.minimum(a[1], b[1])),
        (1,),
    )
    dist = jnp.maximum(gap, 0.0)
    admissible = (
        valid
        & (gap >= robot.safety)
        & (vels[:, 0] * vels[:, 0] <= 2.0 * dist * robot.brake_v)
        & (vels[:, 1] * vels[:, 1] <= 2.0 * dist * robot.brake_w)
    )
    raw = costs.raw_terms(
        x_end, y_end, cos_end, sin_end, vels, gap, jnp.sqrt(d2_min), target, robot
    )
    terms = costs.normalize(raw, admissible, cfg.normalize)
    score = jnp.where(admissible, costs.weighted_sum(terms, weights), _NEG)
    best = jnp.argmax(score).astype(jnp.int32)
    any_admissible = jnp.any(admissible)
    vel = jnp.where(any_admissible, vels[best], braking_command(state, robot, cfg))
    info = DWAInfo(
        vels=vels,
        valid=valid,
        raw_terms=raw,
        terms=terms,
        score=score,
        admissible=admissible,
        clearance=gap,
        best=best,
        any_admissible=any_admissible,
        best_traj=rollout(state, vels[best][None, :], cfg)[0],
    )
    return vel, info
