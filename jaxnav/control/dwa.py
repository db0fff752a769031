"""The dynamic window approach for one robot and one weight setting (JAX).

:func:`select_control` is one DWA step: sample the dynamic window
(:func:`sample_controls`), score every sample along its arc (Fox et al.'s
``dist(v, w)``, :mod:`jaxnav.control.arcs`) against the static clearance field and
the dynamic discs, keep the admissible ones (eq. 5), evaluate
``E = alpha Head + beta Vel + gamma Dist + phi Head_smooth``
(:mod:`jaxnav.control.costs`) and command the best, or brake when none is
admissible. Shapes come from the static :class:`~jaxnav.types.DWAConfig`; outputs are
always finite. :mod:`jaxnav.batch` applies the vmaps; every jitted entry point that
runs the step is compiled with :data:`COMPILER_OPTIONS`.
"""

from __future__ import annotations

import functools
import os
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxnav.control import costs
from jaxnav.control.arcs import V_STILL, arc_offsets, final_pose, rollout
from jaxnav.control.clearance import bilinear
from jaxnav.control.dynamics import braking_command, dynamic_window
from jaxnav.types import DWAConfig, Obstacles, RobotParams, State, Weights

__all__ = [
    "COMPILER_OPTIONS",
    "LOOP_COMPILER_OPTIONS",
    "EXACT",
    "DWAInfo",
    "sample_controls",
    "clearance_along",
    "select_control",
    "soft_select",
    "straight_through",
]

Array = Any
_NEG = -1e30  # score of inadmissible samples (finite)
_FAR = 1e6  # [m] distance to an inactive obstacle / a masked point
_H_TOL = 1e-4  # [ds] tolerance of the horizon mask s_k <= v T

# How every jitted entry point that runs the DWA step is compiled (jaxnav.batch,
# jaxnav.mission.loop.run_mission, jaxnav.tune), as jax.jit(compiler_options=...);
# XLA:CPU options, ignored by other backends. YNNPACK fusions split the clearance
# gather into separate, slower kernels, so plain XLA fusions are used. Fast math
# without NaN or infinity semantics (the DWA never produces either: every masked
# value is a finite stand-in) lets LLVM use plain min/max and compares; division and
# library functions (sin, cos, sqrt) stay exact, so results match the NumPy
# reference to float32 rounding (tests/control/test_dwa.py checks the compiled entry
# point). Measured effects: docs/notes.md.
COMPILER_OPTIONS = {
    "xla_cpu_experimental_ynn_fusion_type": "",
    "xla_cpu_enable_fast_math": True,
    "xla_cpu_fast_math_honor_nans": False,
    "xla_cpu_fast_math_honor_infs": False,
    "xla_cpu_fast_math_honor_division": True,
    "xla_cpu_fast_math_honor_functions": True,
}
# The closed loop's entry points (missions, sweeps, the tuning loss). Fast math lets
# XLA:CPU order float operations by the batch's shape, so a mission's last bits, and
# through the closed loop sometimes its outcome, depend on how many missions share a
# device (2-4 of 1,000 random-suite rows differed between a chunk split over 1 and
# over 2 devices). Sweeps therefore run every device on one shape (jaxnav.batch,
# ``block``), which makes them equal. JAXNAV_EXACT=1, read at import, turns fast math
# off for the loop (about 25 % slower); the bare DWA step keeps it.
EXACT = os.environ.get("JAXNAV_EXACT", "0") not in ("", "0")
_EXACT_OPTIONS = {**COMPILER_OPTIONS, "xla_cpu_enable_fast_math": False}
LOOP_COMPILER_OPTIONS = _EXACT_OPTIONS if EXACT else COMPILER_OPTIONS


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
        ``hi`` of :func:`jaxnav.control.dynamics.dynamic_window` (the midpoint when a
        count is 1), and bool[N], False for samples outside the window or the limits.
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
    the time-rollout poses ``p_t`` (:func:`~jaxnav.control.arcs.rollout`) at
    ``t = dt, ..., T dt``, with ``static`` the bilinear clearance of
    :func:`~jaxnav.control.clearance.lookup_clearance` and ``o_j, u_j,
    r_j`` the active dynamic discs' position, velocity and radius. (The selection
    uses the arc points instead, see :func:`select_control`.)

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
        tuple(jnp.asarray(_FAR * _FAR, p.dtype) for p in parts),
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
    :func:`~jaxnav.control.arcs.arc_offsets`, the ``[n_q, 8]`` point grid; points
    past ``M`` are masked).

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
    moving = v > V_STILL
    n_q, n_r = off.shape[2], off.shape[3]
    f = jnp.result_type(state.pose)  # f32 (f64 under x64)
    k = (1.0 + jnp.arange(n_q * n_r, dtype=f).reshape(n_q, n_r))[None]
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

    The step:

    1. :func:`sample_controls`: an ``n_v x n_w`` linspace grid over the dynamic window
       (eq. 4) clipped to the velocity space (eq. 3). Fixed shape ``N = n_v n_w``;
       samples outside the limits (only when the window is empty) are masked, never
       dropped. Sample ``i`` has ``v`` index ``i // n_w`` and ``w`` index ``i % n_w``.
    2. Arc points (Fox et al.'s ``dist(v, w)``): each sample is evaluated at
       ``M = cfg.horizon`` points along its curvature ``kappa = w / v`` at arc
       lengths ``s_k = k ds``, ``k = 1..M``, ``ds = L / M``, with the common
       look-ahead ``L = robot.v_max * T`` (``T = cfg.horizon * cfg.dt``, the predict
       time: the farthest any sample goes in the horizon):
       ``p_k = p0 + s_k sinc(kappa s_k / 2) e^{i (theta0 + kappa s_k / 2)}``
       (:func:`~jaxnav.control.arcs.arc_offsets`). For ``v <= 1e-6`` (rotation in
       place) every point is the start position. The robot reaches ``p_k`` at
       ``t_k = s_k / v``; dynamic discs are predicted at constant velocity at
       ``min(t_k, T)`` (frozen at their horizon position beyond it).
    3. Per point, ``gap_k = min(static(p_k), min_j |p_k - o_j(t_k)| - r_j) - radius``
       (static: bilinear lookup in the :class:`~jaxnav.types.ClearanceMap`; ``j``
       over the active dynamic discs). From one reduction over the points:

       * ``clearance`` (the horizon gap): the minimum of ``gap_k`` over the points the
         robot reaches within the horizon (``s_k <= v T``, up to 1e-4 ds) and of the
         gap at the closed-form pose at ``t = T`` (discs at ``T``);
       * ``arc_dist`` (Fox's dist): ``s_{k*-1}`` with ``k*`` the first ``k`` whose
         ``gap_k < robot.safety`` (``s_0 = 0``), or ``L`` if there is none. A
         rotation in place scores ``L`` when the start position is clear (discs at
         ``T``), else 0. Arcs that miss an obstacle score ``L`` and arcs into it the
         free distance, whatever the speed.
    4. Admissibility (eq. 5): a sample is admissible iff it is inside the window and
       the limits and ``v^2 <= 2 d brake_v``, ``w^2 <= 2 d brake_w`` with
       ``d = arc_dist`` (it can stop before it comes within ``radius + safety`` of
       an obstacle); with ``cfg.admissibility == "horizon"`` its horizon gap must
       also be ``>= robot.safety`` (it never comes that close before ``T`` either).
    5. :mod:`jaxnav.control.costs`: the four terms, normalised over the admissible
       samples (``cfg.normalize``), and ``E``. Head uses the pose at ``t = T``, Dist
       ``min(arc_dist, clearance_cap)`` (and, with ``cfg.dist_turn > 0``, at most
       the arc length of a turn by ``dist_turn``, ``dist_turn v / |w|``: a tight
       curl into free space then no longer outscores heading for the target),
       Head_smooth the minimum distance to the target over the horizon points and
       the end pose. The admissible sample with
       the largest ``E`` wins (the first index on ties); with none admissible the
       command is :func:`jaxnav.control.dynamics.braking_command`.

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
    off = arc_offsets(state, vels, ds, n_points)
    if cfg.escape_buffer:
        # already inside the safety buffer (a disc popped up within the braking
        # distance): admit what comes no closer than now, so the robot can turn and
        # move away instead of freezing (every arc would fail at its first point)
        x0, y0 = state.pose[0], state.pose[1]
        now = jnp.minimum(bilinear(cmap, x0, y0), _disc_gap(x0, y0, 0.0, obstacles))
        robot = robot._replace(
            safety=jnp.minimum(robot.safety, now - robot.radius - 1e-3)
        )
    gap_h, d2_h, first = _arc_minima(
        state, vels, off, target, cmap, obstacles, robot, cfg
    )
    x_end, y_end, cos_end, sin_end = final_pose(state, vels, cfg, grid=True)
    gap_end = jnp.minimum(
        bilinear(cmap, x_end, y_end), _disc_gap(x_end, y_end, t_end, obstacles)
    )
    gap = jnp.minimum(gap_h, gap_end - robot.radius)
    d2_end = (x_end - target[0]) ** 2 + (y_end - target[1]) ** 2
    d_min = jnp.sqrt(jnp.minimum(d2_h, d2_end))
    arc_dist = jnp.minimum((first - 1.0) * ds, look_ahead)
    admissible = (
        valid
        & (vels[:, 0] * vels[:, 0] <= 2.0 * arc_dist * robot.brake_v)
        & (vels[:, 1] * vels[:, 1] <= 2.0 * arc_dist * robot.brake_w)
    )
    if cfg.admissibility == "horizon":
        admissible = admissible & (gap >= robot.safety)
    dist = arc_dist
    if cfg.dist_turn > 0:  # the free arc up to a turn of dist_turn only
        turn = jnp.abs(vels[:, 0]) / jnp.maximum(jnp.abs(vels[:, 1]), 1e-6)
        dist = jnp.minimum(arc_dist, cfg.dist_turn * turn)
    raw = costs.raw_terms(
        x_end, y_end, cos_end, sin_end, vels, dist, d_min, target, robot
    )
    terms = costs.normalize(raw, admissible, cfg.normalize, costs.term_scale(robot))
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


def soft_select(info: DWAInfo, vel, temperature):
    """The differentiable stand-in of the DWA's choice: the softmax expectation of
    the admissible samples, ``sum_i p_i [v_i, w_i]`` with
    ``p = softmax((E - mean E) / (temperature std E))`` over them (``vel``, the
    DWA's braking command, when none is admissible). The temperature is in units of
    the admissible scores' standard deviation, so, like the argmax, it ignores the
    weights' overall scale; as it goes to 0 the command becomes the DWA's choice.

    Args:
        info: :func:`select_control`'s :class:`DWAInfo`.
        vel: f32[2] :func:`select_control`'s command.
        temperature: f32[] > 0.

    Returns:
        f32[2], inside the dynamic window (a convex combination of samples).
    """
    adm = info.admissible
    # inadmissible scores are -1e30: replaced before any arithmetic, as where's
    # other branch still enters the gradient
    n = jnp.maximum(jnp.sum(adm), 1)
    mean = jnp.sum(jnp.where(adm, info.score, 0.0)) / n
    centred = jnp.where(adm, info.score - mean, 0.0)
    scale = temperature * jnp.sqrt(jnp.sum(centred * centred) / n + 1e-24)
    logits = jnp.where(adm, centred / scale, -1e30)
    p = jax.nn.softmax(logits)
    return jnp.where(info.any_admissible, p @ info.vels, vel)


@jax.custom_jvp
def straight_through(hard, soft):
    """``hard`` in the forward pass, ``soft``'s derivative in the backward pass.

    The straight-through estimator of the DWA's choice: the loop drives the argmax
    command (so its trajectory, collisions and arrivals are the hard DWA's) while
    the gradient is that of the softmax expectation (:func:`soft_select`) at the
    same state. It is biased: the argmax is piecewise constant in the weights, and
    this takes the soft choice's slope in its place.

    Args:
        hard: f32[2] the DWA's command.
        soft: f32[2] :func:`soft_select`'s command at the same state.

    Returns:
        ``hard``, exactly.
    """
    return hard


@straight_through.defjvp
def _straight_through_jvp(primals, tangents):
    return primals[0], tangents[1]
