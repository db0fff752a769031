"""Closed-form arcs of the DWA's velocity samples (JAX, one robot).

A constant command ``[v, w]`` from pose ``p0, theta0`` follows the arc
``p(s) = p0 + s sinc(kappa s / 2) e^{i (theta0 + kappa s / 2)}``, ``kappa = w / v``.
:func:`arc_offsets` evaluates it at ``M`` points ``s_k = k ds`` of every sample on an
``[n_q, 8]`` point grid, with 2 sin/cos per sample and no trig per point;
:func:`final_pose` gives the pose at ``t = T``; :func:`rollout` the time rollout.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxnav.control.clearance import materialize
from jaxnav.control.dynamics import sinc_given_sin
from jaxnav.types import DWAConfig, State

__all__ = ["V_STILL", "arc_offsets", "final_pose", "rollout"]

V_STILL = 1e-6  # [m/s] at or below: rotation in place (every arc point is the start)
_TINY = 1e-20  # [rad] |b| below: straight (no 0 / 0)
# Points per row of the point grid: XLA:CPU vectorises the innermost axis of the point
# reduction 8 floats wide (AVX2), so a [n_q, 8] grid runs as full vectors (measured
# layouts: docs/notes.md).
_LANES = 8


def _point_grid(n_points: int) -> tuple[int, int]:
    """``(n_q, _LANES)``: the ``[n_q, 8]`` grid holding points ``k = 1 + 8 q + r``,
    ``n_q = ceil(n_points / 8)`` (points past ``n_points`` are masked)."""
    return -(-n_points // _LANES), _LANES


def _per_w(fn, vels, cfg: DWAConfig, grid: bool):
    """``fn(w)`` for each sample's ``w``: ``fn`` maps f32[n] to f32[K, n]; the result
    is f32[K, N].

    With ``grid`` (``vels`` from :func:`jaxnav.control.dwa.sample_controls`: sample
    ``i`` has ``w`` index ``i % n_w``) ``fn`` runs on the ``n_w`` distinct values
    only, so its trig is shared by the ``n_v`` samples of each ``w``; the result is
    the same. (Tiled along the minor axis: a tiled ``[N, K]`` table is materialised,
    ``[K, N]`` rows fuse.)
    """
    if not grid:
        return fn(vels[:, 1])
    return jnp.tile(fn(vels[: cfg.n_w, 1]), (1, cfg.n_v))


def _powers(c1, s1, n: int, c0=None, s0=None):
    """``(cos(a0 + j a), sin(a0 + j a))`` for ``j = 0..n-1`` as f32[N, n] each, from
    ``c1, s1 = cos(a), sin(a)`` f32[N] and ``c0, s0 = cos(a0), sin(a0)`` (default
    ``a0 = 0``) by repeated complex multiplication (relative error about ``j``
    float32 ulps, also for small angles). Stacked on the leading axis and transposed:
    XLA:CPU emits a minor-axis stack as scalar code."""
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


def arc_offsets(state: State, vels, ds, n_points: int):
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
    moving = v > V_STILL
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


def final_pose(state: State, vels, cfg: DWAConfig, grid: bool = False):
    """Pose at ``t = T dt`` in closed form (a few sin/cos per distinct ``w``).

    Computed on its own rather than sliced out of the arc points: slicing the last
    point out of a fused table makes XLA materialise the whole table.

    Args:
        state: start state.
        vels: f32[N, 2] commands.
        cfg: static config (``dt``, ``horizon``, and ``n_v``, ``n_w`` with ``grid``).
        grid: ``vels`` is the sample grid of
            :func:`jaxnav.control.dwa.sample_controls` (trig per distinct ``w``).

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
    :func:`arc_offsets` with the per-sample step ``ds = v dt`` (2 sin/cos per
    sample, no trig per step). Not on the hot path
    (:func:`jaxnav.control.dwa.select_control` evaluates arc points instead); used for
    ``DWAInfo.best_traj``.

    Args:
        state: start state (uses ``pose``).
        vels: f32[N, 2] constant commands ``[v, w]``.
        cfg: static config (``dt``, ``horizon``).

    Returns:
        f32[N, T, 3] poses ``[x, y, theta]``, theta unwrapped (``theta0 + k w dt``).
    """
    off = arc_offsets(state, vels, vels[:, 0] * cfg.dt, cfg.horizon)
    off = off.reshape(off.shape[0], 2, -1)[:, :, : cfg.horizon]  # [N, 2, T]
    k = jnp.arange(1, cfg.horizon + 1, dtype=jnp.float32)[None, :]
    theta = state.pose[2] + (cfg.dt * vels[:, 1])[:, None] * k
    x, y = state.pose[0] + off[:, 0], state.pose[1] + off[:, 1]
    return jnp.stack([x, y, theta], axis=2)
