"""The dynamic window approach for one robot and one weight setting (JAX).

One control step (:func:`select_control`):

1. :func:`sample_controls`: an ``n_v x n_w`` linspace grid over the dynamic window
   (eq. 4) clipped to the velocity space (eq. 3). Fixed shape ``N = n_v n_w``; samples
   outside the limits (only when the window is empty) are masked, never dropped.
   Sample ``i`` has ``v`` index ``i // n_w`` and ``w`` index ``i % n_w``.
2. Arc points (Fox et al.'s ``dist(v, w)``): each sample is evaluated at
   ``M = cfg.horizon`` points along its curvature ``kappa = w / v`` at arc lengths
   ``s_k = k ds``, ``k = 1..M``, ``ds = L / M``, with the common look-ahead
   ``L = robot.v_max * T`` (``T = cfg.horizon * cfg.dt``, the predict time: the
   farthest any sample goes in the horizon):
   ``p_k = p0 + s_k sinc(kappa s_k / 2) e^{i (theta0 + kappa s_k / 2)}``. For
   ``v <= 1e-6`` (rotation in place) every point is the start position. The robot
   reaches ``p_k`` at ``t_k = s_k / v``; dynamic discs are predicted at constant
   velocity at ``min(t_k, T)`` (frozen at their horizon position beyond it). Closed
   form with 2 sin/cos per sample (``e^{i k b}`` by angle addition from complex
   powers, see :func:`_arc_offsets`), no trig per point and no serial recurrence
   over the points (which XLA:CPU fuses badly); the point tables are recomputed in
   the fused point loop rather than materialised (memory traffic costs more). The
   points are laid out as an ``[n_q, 8]`` grid (``_LANES``) so that XLA:CPU runs
   the point loop as full 8-wide vectors.
3. Per point, ``gap_k = min(static(p_k), min_j |p_k - o_j(t_k)| - r_j) - radius``
   (static: bilinear lookup in the :class:`~jaxnav.types.ClearanceMap`; ``j`` over
   the active dynamic discs). From one reduction over the points:

   * ``clearance`` (the horizon gap): the minimum of ``gap_k`` over the points the
     robot reaches within the horizon (``s_k <= v T``, up to 1e-4 ds) and of the gap
     at the closed-form pose at ``t = T`` (discs at ``T``);
   * ``arc_dist`` (Fox's dist): ``s_{k*-1}`` with ``k*`` the first ``k`` whose
     ``gap_k < robot.safety`` (``s_0 = 0``), or ``L`` if there is none. A rotation in
     place scores ``L`` when the start position is clear (discs at ``T``), else 0.
4. Admissibility (eq. 5): a sample is admissible iff it is inside the window and the
   limits, its horizon gap is ``>= robot.safety`` (it never comes within
   ``radius + safety`` of an obstacle before ``T``), and ``v^2 <= 2 d brake_v``,
   ``w^2 <= 2 d brake_w`` with ``d = arc_dist``.
5. :mod:`jaxnav.costs`: the four terms, normalised over the admissible samples, and
   ``E``. Head uses the pose at ``t = T``, Dist ``min(arc_dist, clearance_cap)``,
   Head_smooth the minimum distance to the target over the horizon points and the
   end pose. The admissible sample with the largest ``E`` wins (the first index on
   ties); with none admissible the command is :func:`jaxnav.dynamics.braking_command`.

Why arc points: a min gap over a fixed-*time* rollout rewards slowing down (shorter
rollouts stay farther from an obstacle ahead) and barely changes with a turn inside
one window, so with the paper's weights the robot crept up to obstacles and stalled.
Along the curvature, arcs that miss an obstacle score ``L`` and arcs into it score
the free distance, independent of the speed. :func:`rollout` stays the time rollout
(``DWAInfo.best_traj``). Outputs are always finite. :mod:`jaxnav.batch` is the only
place that applies vmap.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxnav import costs
from jaxnav.dynamics import braking_command, dynamic_window, sinc_given_sin
from jaxnav.lookup import bilinear, lookup_clearance, make_clearance_map, materialize
from jaxnav.types import DWAConfig, Obstacles, RobotParams, State, Weights

__all__ = [
    "COMPILER_OPTIONS",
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
_FAR = 1e6  # [m] distance to an inactive obstacle / a masked point
_V_EPS = 1e-6  # [m/s] at or below: rotation in place
_H_TOL = 1e-4  # [ds] tolerance of the horizon mask s_k <= v T
_TINY = 1e-20  # [rad] |b| below: straight (no 0 / 0)
# Points per row of the point grid: XLA:CPU vectorises the innermost axis of the point
# reduction 8 floats wide (AVX2), so a [n_q, 8] grid runs as full vectors; a flat
# point axis of 30 ran 4 wide plus a scalar tail (about 8 % slower end to end), and
# rows of 6 or 16 were slower still.
_LANES = 8

# How every jitted entry point that runs the DWA step is compiled (jaxnav.batch,
# jaxnav.mission.run_mission), as jax.jit(compiler_options=...); XLA:CPU options,
# ignored by other backends. YNNPACK fusions split the clearance gather into
# separate, slower kernels (about 2x on the full step on 2 cores), so plain XLA
# fusions are used. Fast math without NaN or infinity semantics (the DWA never
# produces either: every masked value is a finite stand-in) lets LLVM use plain
# min/max and compares (about +10 % on the full step); division and library
# functions (sin, cos, sqrt) stay exact, so results match the NumPy reference to
# float32 rounding (tests/test_dwa.py checks the compiled entry point).
COMPILER_OPTIONS = {
    "xla_cpu_experimental_ynn_fusion_type": "",
    "xla_cpu_enable_fast_math": True,
    "xla_cpu_fast_math_honor_nans": False,
    "xla_cpu_fast_math_honor_infs": False,
    "xla_cpu_fast_math_honor_division": True,
    "xla_cpu_fast_math_honor_functions": True,
}


class DWAInfo(NamedTuple):
    """Everything :func:`select_control` computed (one robot, one weight setting)."""

    vels: Array  # f32[N, 2] sampled [v, w]
    valid: Array  # bool[N] inside the window and the limits
    raw_terms: Array  # f32[N, 4] Head, Vel, Dist, Head_smooth before normalisation
    terms: Array  # f32[N, 4] normalised over the admissible samples (0 elsewhere)
    score: Array  # f32[N] E for admissible samples, -1e30 elsewhere
    admissible: Array  # bool[N]
    clearance: Array  # f32[N] horizon gap of each sample [m]
    best: Array  # int32 index of the chosen sample (0 when none is admissible)
    any_admissible: Array  # bool
    best_traj: Array  # f32[T, 3] time rollout of the chosen sample
    arc_dist: Array  # f32[N] Fox's dist along the curvature, in [0, L] [m]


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


def _point_grid(n_points: int) -> tuple[int, int]:
    """``(n_q, _LANES)``: the ``[n_q, 8]`` grid holding points ``k = 1 + 8 q + r``,
    ``n_q = ceil(n_points / 8)`` (points past ``n_points`` are masked)."""
    return -(-n_points // _LANES), _LANES


def _per_w(fn, vels, cfg: DWAConfig, grid: bool):
    """``fn(w)`` for each sample's ``w``: ``fn`` maps f32[n] to f32[K, n]; the result
    is f32[K, N].

    With ``grid`` (``vels`` from :func:`sample_controls`, sample ``i`` has ``w``
    index ``i % n_w``) ``fn`` runs on the ``n_w`` distinct values only, so its trig is
    shared by the ``n_v`` samples of each ``w``; the result is the same. (Tiled along
    the minor axis: a tiled ``[N, K]`` table is materialised, ``[K, N]`` rows fuse.)
    """
    if not grid:
        return fn(vels[:, 1])
    return jnp.tile(fn(vels[: cfg.n_w, 1]), (1, cfg.n_v))


def _powers(c1, s1, n: int, c0=None, s0=None):
    """``(cos(a0 + j a), sin(a0 + j a))`` for ``j = 0..n-1`` as f32[N, n] each, from
    ``c1, s1 = cos(a), sin(a)`` f32[N] and ``c0, s0 = cos(a0), sin(a0)`` (default
    ``a0 = 0``) by repeated complex multiplication (relative error about ``j``
    float32 ulps, also for small angles). Stacked on the leading axis and transposed:
    XLA:CPU emits a minor-axis stack as scalar code (about 2x slower here)."""
    cs = [jnp.ones_like(c1) if c0 is None else c0]
    ss = [jnp.zeros_like(s1) if s0 is None else s0]
    for _ in range(n - 1):
        cs.append(cs[-1] * c1 - ss[-1] * s1)
        ss.append(ss[-1] * c1 + cs[-2] * s1)
    return jnp.stack(cs, axis=0).T, jnp.stack(ss, axis=0).T


def _cpow(c, s, n: int):
    """``e^{i n a}`` from ``c, s = cos(a), sin(a)`` by binary powering (``n >= 1``)."""
    out = None
    while n:
        if n & 1:
            out = (
                (c, s)
                if out is None
                else (out[0] * c - out[1] * s, out[1] * c + out[0] * s)
            )
        n >>= 1
        if n:
            c, s = c * c - s * s, 2.0 * c * s
    return out


def _arc_offsets(state: State, vels, ds, n_points: int):
    """Arc points relative to the start, f32[N, 2, n_q, 8] [m] (``[:, 0]`` x,
    ``[:, 1]`` y; point ``k = 1 + 8 q + r`` at ``[..., q, r]``, see
    :func:`_point_grid`; the grid's points past ``n_points`` continue the arc).

    Point ``k`` lies at arc length ``s_k = k ds`` on the curvature ``w / v``:
    ``s_k sinc(phi_k) e^{i (theta0 + phi_k)} = (ds / b) sin(phi_k)
    e^{i (theta0 + phi_k)}`` with ``phi_k = k b`` and ``b = w ds / (2 v)``.
    ``e^{i phi_k}`` is the product ``e^{i r b} e^{i (1 + 8 q) b}``, so each sample
    needs 2 sin/cos and ``n_q + 8`` complex powers, and each point 9 multiply-adds
    (fused into the point loop). ``sin(phi_k) / b`` needs no Taylor branch: the
    angle-addition products keep ``sin`` of small angles to float32 relative
    precision, and ``|b| < 1e-20`` is replaced by ``1e-20`` (a straight line). Zero
    for ``v <= 1e-6``.

    Args:
        state: start state (uses ``pose[2]``).
        vels: f32[N, 2] commands.
        ds: f32[] or f32[N] arc-length step [m].
        n_points: static number of points needed.
    """
    n_q, n_r = _point_grid(n_points)
    th0 = state.pose[2]
    v, w = vels[:, 0], vels[:, 1]
    moving = v > _V_EPS
    b = 0.5 * ds * w / jnp.where(moving, v, 1.0)  # [rad] half heading change / step
    b = jnp.where(jnp.abs(b) < _TINY, _TINY, b)
    scale = jnp.where(moving, ds / b, 0.0)  # [m / rad]
    # sin/cos of b only (materialised: XLA counts trig as cheap and would recompute
    # it in every consumer); e^{i r b} and e^{i (1 + 8 q) b} by complex powers, the
    # heading part by rotating with theta0
    base = materialize(jnp.stack([jnp.cos(b), jnp.sin(b)], 0))
    step = _cpow(base[0], base[1], n_r)  # e^{i 8 b}
    rc, rs = _powers(base[0], base[1], n_r)
    qc, qs = _powers(step[0], step[1], n_q, base[0], base[1])
    c0, s0 = jnp.cos(th0), jnp.sin(th0)
    hqc, hqs = c0 * qc - s0 * qs, s0 * qc + c0 * qs  # e^{i (theta0 + (1 + 8 q) b)}
    rc, rs = rc[:, None, :], rs[:, None, :]  # [N, 1, 8]
    qc, qs, hqc, hqs = (a[:, :, None] for a in (qc, qs, hqc, hqs))  # [N, n_q, 1]
    length = scale[:, None, None] * (qs * rc + qc * rs)  # (ds / b) sin(k b)
    hc = hqc * rc - hqs * rs  # cos(theta0 + k b)
    hs = hqs * rc + hqc * rs
    # not materialised: recomputing an entry (9 flops) in the fused point loop is
    # cheaper than writing and reading back the [N, 2, n_q, 8] table
    return jnp.stack([length * hc, length * hs], axis=1)


def _final_pose(state: State, vels, cfg: DWAConfig, grid: bool = False):
    """Pose at ``t = T dt`` in closed form (a few sin/cos per distinct ``w``).

    Computed apart from :func:`_arcs` on purpose: slicing the last step out of the
    fused ``[N, T]`` positions makes XLA materialise them (about 25 % slower).

    Returns:
        ``(x, y, cos_theta, sin_theta)``, each f32[N].
    """
    t_end = cfg.dt * cfg.horizon
    th0 = state.pose[2]

    c0, s0 = jnp.cos(th0), jnp.sin(th0)

    def trig(w):
        # sin/cos of the half turn only; e^{i theta(T / 2)} and e^{i theta(T)} by
        # rotating e^{i theta0} (stacked on the leading axis: see _powers)
        half = 0.5 * w * t_end
        ch, sh = jnp.cos(half), jnp.sin(half)
        sinc_h = sinc_given_sin(half, sh)
        cm, sm = c0 * ch - s0 * sh, s0 * ch + c0 * sh
        ce, se = cm * ch - sm * sh, sm * ch + cm * sh
        return materialize(jnp.stack([sinc_h, cm, sm, ce, se], axis=0))

    tab = _per_w(trig, vels, cfg, grid)  # [5, N]
    length = vels[:, 0] * t_end * tab[0]
    x = state.pose[0] + length * tab[1]
    y = state.pose[1] + length * tab[2]
    return x, y, tab[3], tab[4]


def rollout(state: State, vels, cfg: DWAConfig):
    """Poses along each sample's time rollout at ``t = dt, 2 dt, ..., T dt``.

    Exact arcs (straight lines for ``w = 0``) in closed form,
    ``p0 + v t sinc(w t / 2) e^{i (theta0 + w t / 2)}``: the arc points of
    :func:`_arc_offsets` with the per-sample step ``ds = v dt`` (2 sin/cos per
    sample, no trig per step). Not on the hot path (:func:`select_control` evaluates
    arc points instead); used for ``DWAInfo.best_traj``.

    Args:
        state: start state (uses ``pose``).
        vels: f32[N, 2] constant commands ``[v, w]``.
        cfg: static config (``dt``, ``horizon``).

    Returns:
        f32[N, T, 3] poses ``[x, y, theta]``, theta unwrapped (``theta0 + k w dt``).
    """
    off = _arc_offsets(state, vels, vels[:, 0] * cfg.dt, cfg.horizon)
    off = off.reshape(off.shape[0], 2, -1)[:, :, : cfg.horizon]  # [N, 2, T]
    k = jnp.arange(1, cfg.horizon + 1, dtype=jnp.float32)[None, :]
    theta = state.pose[2] + (cfg.dt * vels[:, 1])[:, None] * k
    x, y = state.pose[0] + off[:, 0], state.pose[1] + off[:, 1]
    return jnp.stack([x, y, theta], axis=2)


def _disc_gap(x, y, t, obstacles: Obstacles):
    """``min_j |p - o_j(t)| - r_j`` over the active discs (``_FAR`` if none)."""
    g = jnp.full(jnp.shape(x), _FAR, jnp.float32)
    for j in range(obstacles.xy.shape[0]):
        dx = x - (obstacles.xy[j, 0] + obstacles.vel[j, 0] * t)
        dy = y - (obstacles.xy[j, 1] + obstacles.vel[j, 1] * t)
        d = jnp.sqrt(dx * dx + dy * dy) - obstacles.radius[j]
        g = jnp.minimum(g, jnp.where(obstacles.active[j], d, _FAR))
    return g


def clearance_along(traj, cmap, obstacles: Obstacles, robot, cfg):
    """The gap [m] between the robot's disc and the nearest obstacle along each rollout.

    ``min_t min(static(p_t), min_j |p_t - (o_j + u_j t)| - r_j) - robot.radius`` over
    the time-rollout poses ``p_t`` (:func:`rollout`) at ``t = dt, ..., T dt``, with
    ``static`` the bilinear clearance of :func:`lookup_clearance` and ``o_j, u_j,
    r_j`` the active dynamic discs' position, velocity and radius. (The selection
    uses the arc points instead, see the module docstring.)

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
    t = cfg.dt * jnp.arange(1, traj.shape[1] + 1, dtype=jnp.float32)[None, :]
    g = jnp.minimum(bilinear(cmap, x, y), _disc_gap(x, y, t, obstacles))
    return jnp.min(g, axis=1) - robot.radius


@functools.partial(jax.custom_jvp, nondiff_argnums=(1,))
def _row_minima(parts, axes):
    """``tuple(min(p, axes) for p in parts)`` as one variadic reduction (one pass
    over the points for all parts). JAX cannot differentiate a variadic reduce, so
    the JVP is given: each minimum's tangent is the mean tangent over the positions
    that attain it (as for ``jnp.min``)."""
    return lax.reduce(
        parts,
        tuple(jnp.float32(_FAR * _FAR) for _ in parts),
        lambda a, b: tuple(jnp.minimum(p, q) for p, q in zip(a, b, strict=True)),
        axes,
    )


@_row_minima.defjvp
def _row_minima_jvp(axes, primals, tangents):
    (parts,), (dparts,) = primals, tangents
    mins = _row_minima(parts, axes)
    out = []
    for p, t, m in zip(parts, dparts, mins, strict=True):
        at = p == jnp.expand_dims(m, axes)
        n = jnp.sum(at, axis=axes)
        out.append(jnp.sum(jnp.where(at, t, 0.0), axis=axes) / jnp.maximum(n, 1))
    return mins, tuple(out)


def _arc_minima(state, vels, off, target, cmap, obstacles: Obstacles, robot, cfg):
    """One variadic reduction over the ``M`` arc points of every sample (``off`` from
    :func:`_arc_offsets`, the ``[n_q, 8]`` point grid; points past ``M`` are masked).

    Per point: the static clearance and each disc's squared centre distance, masked
    to the horizon points (``sqrt`` and radius applied after the minimum, exact as
    both are monotone), the squared distance to ``target`` (masked likewise) and the
    index of the first point with ``gap_k < safety`` (decided on squared distances:
    ``|p - o_j| < r_j + radius + safety``, no ``sqrt`` per point).

    Returns:
        ``(gap_h, d2_h, first)``: f32[N] horizon gap over the arc points [m]
        (``_FAR``-based when none is in the horizon), minimum squared target distance
        [m^2], and the first hit index in ``1..M+1`` (``M + 1``: none), as float.
    """
    n_points = cfg.horizon
    t_end = cfg.dt * cfg.horizon
    ds = robot.v_max * t_end / n_points
    v = vels[:, 0]
    moving = v > _V_EPS
    n_q, n_r = off.shape[2], off.shape[3]
    k = (1.0 + jnp.arange(n_q * n_r, dtype=jnp.float32).reshape(n_q, n_r))[None]
    tau = jnp.where(moving, ds / jnp.where(moving, v, 1.0), 2.0 * t_end)  # [s / pt]
    t = jnp.minimum(k * tau[:, None, None], t_end)  # [N, n_q, 8]
    k_max = n_points * v / robot.v_max + _H_TOL  # last horizon point, in units of ds
    h = k <= k_max[:, None, None]
    x, y = state.pose[0] + off[:, 0], state.pose[1] + off[:, 1]
    inv = 1.0 / cmap.resolution
    u0 = (state.pose[0] - cmap.origin[0]) * inv - 0.5
    s0 = (state.pose[1] - cmap.origin[1]) * inv - 0.5
    static = bilinear(cmap, x, y, (u0 + inv * off[:, 0], s0 + inv * off[:, 1]))
    reach = robot.radius + robot.safety
    hit = static < reach
    far2 = jnp.float32(_FAR * _FAR)
    parts = [jnp.where(h, static, _FAR)]
    for j in range(obstacles.xy.shape[0]):  # few slots: [N, M] work per slot
        dx = x - (obstacles.xy[j, 0] + obstacles.vel[j, 0] * t)
        dy = y - (obstacles.xy[j, 1] + obstacles.vel[j, 1] * t)
        d2 = dx * dx + dy * dy
        r_hit = obstacles.radius[j] + reach
        r2 = jnp.where(obstacles.active[j] & (r_hit > 0), r_hit * r_hit, -1.0)
        hit = hit | (d2 < r2)
        parts.append(jnp.where(h, d2, far2))
    parts.append(jnp.where(h, (x - target[0]) ** 2 + (y - target[1]) ** 2, far2))
    parts.append(jnp.where(hit & (k <= n_points), k, n_points + 1.0))
    mins = _row_minima(tuple(parts), (1, 2))
    g = mins[0]
    for j in range(obstacles.xy.shape[0]):
        d_j = jnp.sqrt(mins[1 + j]) - obstacles.radius[j]
        g = jnp.minimum(g, jnp.where(obstacles.active[j], d_j, _FAR))
    return g - robot.radius, mins[-2], mins[-1]


def select_control(
    state: State,
    target,
    obstacles: Obstacles,
    cmap,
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
    n_points = cfg.horizon
    t_end = cfg.dt * cfg.horizon
    look_ahead = robot.v_max * t_end  # L [m]
    ds = look_ahead / n_points
    off = _arc_offsets(state, vels, ds, n_points)
    gap_h, d2_h, first = _arc_minima(
        state, vels, off, target, cmap, obstacles, robot, cfg
    )
    x_end, y_end, cos_end, sin_end = _final_pose(state, vels, cfg, grid=True)
    gap_end = jnp.minimum(
        bilinear(cmap, x_end, y_end), _disc_gap(x_end, y_end, t_end, obstacles)
    )
    gap = jnp.minimum(gap_h, gap_end - robot.radius)
    d2_end = (x_end - target[0]) ** 2 + (y_end - target[1]) ** 2
    d_min = jnp.sqrt(jnp.minimum(d2_h, d2_end))
    arc_dist = jnp.minimum((first - 1.0) * ds, look_ahead)
    admissible = (
        valid
        & (gap >= robot.safety)
        & (vels[:, 0] * vels[:, 0] <= 2.0 * arc_dist * robot.brake_v)
        & (vels[:, 1] * vels[:, 1] <= 2.0 * arc_dist * robot.brake_w)
    )
    raw = costs.raw_terms(
        x_end, y_end, cos_end, sin_end, vels, arc_dist, d_min, target, robot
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
        arc_dist=arc_dist,
    )
    return vel, info
