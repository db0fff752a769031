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
# float32 n in [0, 2**23) -> uint32 n exactly: bits(n + 2**23) - bits(2**23)
_MAGIC = np.float32(2.0**23)
_MAGIC_BITS = np.uint32(0x4B000000)
_MAGIC_LIMIT = 2**23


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
    return _bilinear(cmap, xy[..., 0], xy[..., 1])


def _clamp(a, lo, hi):
    """``a`` clamped to ``[lo, hi]`` by selects (finite ``a``): XLA:CPU's min/max
    propagate NaN, which costs several instructions per scalar at every point."""
    a = jnp.where(a > lo, a, lo)
    return jnp.where(a < hi, a, hi)


def _bilinear(cmap: ClearanceMap, x, y, uv=None):
    """:func:`lookup_clearance` at points ``x``, ``y`` (same shape) [m], or at the
    cell coordinates ``uv = (u, s)`` (column, row; centres at integers) if given.

    Written for XLA:CPU, which scalarises the gather and everything that feeds its
    index: cell coordinates are floored and clamped in float and the flat index is
    formed in float and converted once (by the exact ``+ 2**23`` bit trick where the
    table is small enough); one 4-float row of a corner table is read per point.
    """
    field = cmap.field
    rows, cols = field.shape
    inv = 1.0 / cmap.resolution
    if uv is None:
        uv = ((x - cmap.origin[0]) * inv - 0.5, (y - cmap.origin[1]) * inv - 0.5)
    u = _clamp(uv[0], 0.0, cols - 1.0)  # column coordinate
    s = _clamp(uv[1], 0.0, rows - 1.0)  # row coordinate
    c0 = jnp.floor(u)
    c0 = jnp.where(c0 < cols - 2.0, c0, cols - 2.0)
    r0 = jnp.floor(s)
    r0 = jnp.where(r0 < rows - 2.0, r0, rows - 2.0)
    fu = u - c0
    fs = s - r0
    # one gather of the four corners per point: [cells, 4] table built once per call
    corners = jnp.stack(
        [field[:-1, :-1], field[:-1, 1:], field[1:, :-1], field[1:, 1:]], axis=-1
    ).reshape(-1, 4)
    flat = r0 * (cols - 1) + c0  # exact integer in float32
    if corners.shape[0] < _MAGIC_LIMIT:
        idx = lax.bitcast_convert_type(flat + _MAGIC, jnp.uint32) - _MAGIC_BITS
    else:
        idx = flat.astype(jnp.int32)
    q = corners.at[idx].get(mode="promise_in_bounds")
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


def _per_w(fn, vels, cfg: DWAConfig, grid: bool):
    """``fn(w)`` for each sample's ``w`` [N] -> [N, ...].

    With ``grid`` (``vels`` from :func:`sample_controls`, sample ``i`` has ``w``
    index ``i % n_w``) ``fn`` runs on the ``n_w`` distinct values only, so its trig is
    shared by the ``n_v`` samples of each ``w``; the result is the same.
    """
    if not grid:
        return fn(vels[:, 1])
    out = fn(vels[: cfg.n_w, 1])
    return jnp.tile(out, (cfg.n_v,) + (1,) * (out.ndim - 1))


def _unit_arcs(state: State, vels, cfg: DWAConfig, grid: bool = False):
    """Unit-speed rollout arcs, without trig per step.

    The pose at ``t_k = k dt`` of the arc with constant ``(v, w)`` is
    ``p0 + v t_k sinc(phi_k) e^{i (theta0 + phi_k)}`` with ``phi_k = w t_k / 2``
    (complex notation for the plane). ``e^{i phi_k}`` for ``k = q n_r + r`` is the
    product ``e^{i r b} e^{i q n_r b}`` with ``b = w dt / 2``, so each ``w`` needs
    only ``n_q + n_r`` (about ``2 sqrt(T)``) sin/cos pairs instead of ``T``. The
    part after ``v`` depends on ``w`` only and is computed once per distinct ``w``
    (``grid``) and materialised; each rollout point then costs one multiply-add
    per coordinate in the fused clearance loop.

    Args:
        state: start state.
        vels: f32[N, 2] commands.
        cfg: static config.
        grid: static; ``vels`` is the sample grid of :func:`sample_controls` (trig
            is then computed once per distinct ``w``, see :func:`_per_w`).

    Returns:
        f32[N, 2, T] [s]: position minus start position, divided by ``v``, at
        ``t = dt .. T dt`` (``[:, 0]`` x, ``[:, 1]`` y).
    """
    n_steps = cfg.horizon
    n_q, n_r = _split(n_steps + 1)
    th0 = state.pose[2]
    c0, s0 = jnp.cos(th0), jnp.sin(th0)
    k = jnp.arange(1, n_steps + 1, dtype=jnp.float32)

    def unit_arc(w):
        """Positions relative to the start per unit speed, f32[n, 2, T] [s]."""
        b = 0.5 * cfg.dt * w  # [rad] half heading change per step
        r_ang = b[:, None] * jnp.arange(n_r, dtype=jnp.float32)[None, :]
        q_ang = b[:, None] * (n_r * jnp.arange(n_q, dtype=jnp.float32))[None, :]
        parts = [jnp.cos(r_ang), jnp.sin(r_ang), jnp.cos(q_ang), jnp.sin(q_ang)]
        # XLA counts sin/cos as cheap and would recompute them at every rollout
        # point that uses them (4 calls per point): materialise the table
        trig = _materialize(jnp.concatenate(parts, axis=1))
        rc, rs = trig[:, :n_r], trig[:, n_r : 2 * n_r]  # [n, n_r]
        qc, qs = trig[:, 2 * n_r : 2 * n_r + n_q], trig[:, 2 * n_r + n_q :]
        # e^{i phi_k} for k = q n_r + r, flattened over (q, r), then k = 1..T kept
        pc = qc[:, :, None] * rc[:, None, :] - qs[:, :, None] * rs[:, None, :]
        ps = qs[:, :, None] * rc[:, None, :] + qc[:, :, None] * rs[:, None, :]
        pc = pc.reshape(-1, n_q * n_r)[:, 1 : n_steps + 1]
        ps = ps.reshape(-1, n_q * n_r)[:, 1 : n_steps + 1]
        phi = b[:, None] * k[None, :]
        small = jnp.abs(phi) < 1e-3
        # chord / v = t_k sinc(phi_k) = (dt / b) sin(phi_k): one division per w;
        # for |b| <= 1e-6 every |phi_k| < 1e-3 (T < 1000), the Taylor branch
        scale = cfg.dt / jnp.where(jnp.abs(b) > 1e-6, b, 1.0)
        taylor = (cfg.dt * k)[None, :] * (1.0 - phi * phi / 6.0)
        length = jnp.where(small, taylor, scale[:, None] * ps)  # [s]
        hc = c0 * pc - s0 * ps  # cos(theta0 + phi_k)
        hs = s0 * pc + c0 * ps
        return _materialize(jnp.stack([length * hc, length * hs], axis=1))

    # positions are linear in v: one unit arc per distinct w serves all the v's
    return _per_w(unit_arc, vels, cfg, grid)


def _arcs(state: State, vels, cfg: DWAConfig, grid: bool = False):
    """Rollout positions ``(x, y)``, f32[N, T] [m] at ``t = dt .. T dt``.

    ``p0 + v * unit`` with the unit arcs of :func:`_unit_arcs` (same arguments).
    """
    unit = _unit_arcs(state, vels, cfg, grid)
    v = vels[:, 0][:, None]
    return state.pose[0] + v * unit[:, 0], state.pose[1] + v * unit[:, 1]


def _cell_coords(state: State, vels, unit, cmap: ClearanceMap):
    """The rollout points of :func:`_arcs` in the field's cell coordinates
    (column, row; cell centres at integers), f32[N, T] each.

    Computed from the start pose and the unit arcs directly (one multiply-add per
    coordinate), not from ``x, y``: the clearance lookup's index arithmetic runs as
    scalar code on XLA:CPU, so every operation saved there counts.
    """
    inv = 1.0 / cmap.resolution
    u0 = (state.pose[0] - cmap.origin[0]) * inv - 0.5
    s0 = (state.pose[1] - cmap.origin[1]) * inv - 0.5
    vc = (vels[:, 0] * inv)[:, None]
    return u0 + vc * unit[:, 0], s0 + vc * unit[:, 1]


def _materialize(a):
    """``a`` itself, computed once rather than fused into (and recomputed by) every
    consumer: XLA never fuses a reduce into its consumers (and strips
    ``optimization_barrier`` on CPU). ``max(a, -inf) = a`` exactly."""
    return lax.reduce(
        jnp.stack([a, jnp.full_like(a, -jnp.inf)]),
        jnp.float32(-jnp.inf),
        lax.max,
        (0,),
    )


def _final_pose(state: State, vels, cfg: DWAConfig, grid: bool = False):
    """Pose at ``t = T dt`` in closed form (a few sin/cos per distinct ``w``).

    Computed apart from :func:`_arcs` on purpose: slicing the last step out of the
    fused ``[N, T]`` positions makes XLA materialise them (about 25 % slower).

    Returns:
        ``(x, y, cos_theta, sin_theta)``, each f32[N].
    """
    t_end = cfg.dt * cfg.horizon
    th0 = state.pose[2]

    def trig(w):
        half = 0.5 * w * t_end
        mid = th0 + half
        end = th0 + w * t_end
        parts = [sinc(half), jnp.cos(mid), jnp.sin(mid), jnp.cos(end), jnp.sin(end)]
        return _materialize(jnp.stack(parts, axis=1))

    tab = _per_w(trig, vels, cfg, grid)
    length = vels[:, 0] * t_end * tab[:, 0]
    x = state.pose[0] + length * tab[:, 1]
    y = state.pose[1] + length * tab[:, 2]
    return x, y, tab[:, 3], tab[:, 4]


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


def _rollout_minima(
    x, y, target, cmap: ClearanceMap, obstacles: Obstacles, robot, cfg, uv=None
):
    """Clearance gap and squared target distance, minimised over the rollout.

    One variadic reduction over ``T`` (each rollout point computed once): the
    static clearance, each dynamic disc's squared centre distance (its ``sqrt`` and
    radius applied after the minimum, which is exact as both are monotone) and the
    squared distance to ``target``.

    Args:
        x, y: f32[N, T] positions [m] at ``t = dt .. T dt``.
        target: f32[2] [m].
        uv: optional ``(u, s)`` cell coordinates of the same points
            (:func:`_cell_coords`), used by the static lookup instead of ``x, y``.

    Returns:
        ``(gap, d2_target)``: f32[N] gap [m] (see :func:`clearance_along`) and the
        minimum squared distance [m^2] from the rollout's points to ``target``.
    """
    n_steps = x.shape[1]
    n_obs = obstacles.xy.shape[0]
    t = cfg.dt * jnp.arange(1, n_steps + 1, dtype=jnp.float32)  # [T]
    parts = [_bilinear(cmap, x, y, uv)]
    for j in range(n_obs):  # few slots: [N, T] work per slot
        dx = x - (obstacles.xy[j, 0] + obstacles.vel[j, 0] * t)[None, :]
        dy = y - (obstacles.xy[j, 1] + obstacles.vel[j, 1] * t)[None, :]
        parts.append(dx * dx + dy * dy)
    parts.append((x - target[0]) ** 2 + (y - target[1]) ** 2)
    mins = lax.reduce(
        tuple(parts),
        tuple(jnp.float32(_FAR * _FAR) for _ in parts),
        lambda a, b: tuple(jnp.minimum(p, q) for p, q in zip(a, b, strict=True)),
        (1,),
    )
    g = mins[0]
    for j in range(n_obs):
        d_j = jnp.sqrt(mins[1 + j]) - obstacles.radius[j]
        g = jnp.minimum(g, jnp.where(obstacles.active[j], d_j, _FAR))
    return g - robot.radius, mins[-1]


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
    x, y = traj[:, :, 0], traj[:, :, 1]
    gap, _ = _rollout_minima(
        x, y, jnp.zeros(2, jnp.float32), cmap, obstacles, robot, cfg
    )
    return gap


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
    unit = _unit_arcs(state, vels, cfg, grid=True)
    v = vels[:, 0][:, None]
    x, y = state.pose[0] + v * unit[:, 0], state.pose[1] + v * unit[:, 1]
    uv = _cell_coords(state, vels, unit, cmap)  # the same points, for the lookup
    x_end, y_end, cos_end, sin_end = _final_pose(state, vels, cfg, grid=True)
    gap, d2_min = _rollout_minima(x, y, target, cmap, obstacles, robot, cfg, uv)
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
