"""A plain NumPy DWA step for one robot: the test oracle and the benchmark baseline.

It implements the semantics of :func:`jaxnav.control.dwa.select_control` and
:mod:`jaxnav.control.costs` independently of the JAX code (float64, loops over
samples and arc points with trig at every point), in the style of PythonRobotics'
``dwa_control``: each sample is scored at ``M = cfg.horizon`` points along its
curvature ``w / v`` at arc lengths ``k L / M`` (``L = v_max T``); the horizon gap
covers the points within ``v T`` and the pose at ``T``; Fox's dist is the arc length
of the last point before the first one closer than the safety distance. Static
clearance is :func:`jaxnav.maps.clearance.bilinear`. Inputs are the same pytrees as
the JAX side, holding NumPy or JAX arrays. NumPy only (no jax).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxnav.maps.clearance import bilinear

__all__ = ["ReferenceResult", "select_control", "trajectory", "arc_points"]


class ReferenceResult(NamedTuple):
    vel: np.ndarray  # [2]
    vels: np.ndarray  # [N, 2]
    raw_terms: np.ndarray  # [N, 4]
    terms: np.ndarray  # [N, 4]
    score: np.ndarray  # [N], -inf where inadmissible
    admissible: np.ndarray  # [N] bool
    clearance: np.ndarray  # [N] horizon gap
    best: int  # -1 when none admissible
    traj: np.ndarray  # [N, T, 3] time rollouts
    arc_dist: np.ndarray  # [N] Fox's dist [m]
    arc_gaps: np.ndarray  # [N, M] gap at each arc point [m]


def _f(x) -> float:
    return float(np.asarray(x))


def _window_samples(v, w, robot, cfg):
    """Samples of the dynamic window (eq. 4) clipped to the limits (eq. 3)."""
    v_lo = max(_f(robot.v_min), v - _f(robot.acc_v) * cfg.dt)
    v_hi = min(_f(robot.v_max), v + _f(robot.acc_v) * cfg.dt)
    w_lo = max(-_f(robot.w_max), w - _f(robot.acc_w) * cfg.dt)
    w_hi = min(_f(robot.w_max), w + _f(robot.acc_w) * cfg.dt)
    vs = [v_lo + (v_hi - v_lo) * i / (cfg.n_v - 1) for i in range(cfg.n_v)]
    ws = [w_lo + (w_hi - w_lo) * j / (cfg.n_w - 1) for j in range(cfg.n_w)]
    if cfg.n_v == 1:
        vs = [0.5 * (v_lo + v_hi)]
    if cfg.n_w == 1:
        ws = [0.5 * (w_lo + w_hi)]
    ok = v_lo <= v_hi and w_lo <= w_hi
    return [(a, b) for a in vs for b in ws], ok


def trajectory(x, y, th, v, w, cfg):
    """Poses at t = dt .. T dt, exact arcs evaluated with trig at every step."""
    out = []
    for k in range(1, cfg.horizon + 1):
        t = k * cfg.dt
        if abs(w) > 1e-9:
            xk = x + v / w * (math.sin(th + w * t) - math.sin(th))
            yk = y - v / w * (math.cos(th + w * t) - math.cos(th))
        else:
            xk = x + v * t * math.cos(th)
            yk = y + v * t * math.sin(th)
        out.append((xk, yk, th + w * t))
    return np.array(out)


_V_EPS = 1e-6  # [m/s] rotation in place at or below
_H_TOL = 1e-4  # [ds] horizon mask tolerance


def arc_points(x, y, th, v, w, look_ahead, m):
    """Points at arc lengths k L / m, k = 1..m, on the curvature w / v."""
    out = []
    for k in range(1, m + 1):
        s = k * look_ahead / m
        if v <= _V_EPS:
            out.append((x, y))
            continue
        kappa = w / v
        if abs(kappa * s) > 1e-9:
            out.append(
                (
                    x + (math.sin(th + kappa * s) - math.sin(th)) / kappa,
                    y - (math.cos(th + kappa * s) - math.cos(th)) / kappa,
                )
            )
        else:
            out.append((x + s * math.cos(th), y + s * math.sin(th)))
    return out


class _Scene:
    """Obstacles as float64 NumPy; ``gaps(points, times)`` the robot disc's gap [m]
    at each point ``(x, y)`` at its time ``t``."""

    def __init__(self, cmap, obstacles, robot):
        self.field = np.asarray(cmap.field, dtype=np.float64)
        self.origin = np.asarray(cmap.origin, dtype=np.float64)
        self.res = _f(cmap.resolution)
        self.oxy = np.asarray(obstacles.xy, dtype=np.float64)
        self.ovel = np.asarray(obstacles.vel, dtype=np.float64)
        self.orad = np.asarray(obstacles.radius, dtype=np.float64)
        self.active = np.asarray(obstacles.active, dtype=bool)
        self.radius = _f(robot.radius)

    def gaps(self, points, times) -> list[float]:
        xy = np.asarray(points, dtype=np.float64)
        static = bilinear(self.field, self.origin, self.res, xy[:, 0], xy[:, 1])
        out = []
        for (px, py), t, best in zip(points, times, static.tolist(), strict=True):
            for j in range(len(self.orad)):
                if self.active[j]:
                    ox, oy = self.oxy[j] + self.ovel[j] * t
                    best = min(best, math.hypot(px - ox, py - oy) - self.orad[j])
            out.append(best - self.radius)
        return out


def _normalize(raw, adm, mode, scale):
    out = np.zeros_like(raw)
    if not adm.any():
        return out
    for i in range(raw.shape[1]):
        col = raw[adm, i]
        if mode == "fixed":
            out[adm, i] = col / scale[i]
        elif mode == "sum":
            total = col.sum()
            if total != 0:
                out[adm, i] = col / total
        else:
            span = col.max() - col.min()
            if span > 0:
                out[adm, i] = (col - col.min()) / span
    return out


def select_control(state, target, obstacles, cmap, weights, robot, cfg):
    """One DWA step (same arguments as :func:`jaxnav.control.dwa.select_control`)."""
    x, y, th = (float(a) for a in np.asarray(state.pose, dtype=np.float64))
    v0, w0 = (float(a) for a in np.asarray(state.vel, dtype=np.float64))
    tx, ty = (float(a) for a in np.asarray(target, dtype=np.float64))
    samples, window_ok = _window_samples(v0, w0, robot, cfg)
    scene = _Scene(cmap, obstacles, robot)
    m = cfg.horizon
    t_end = cfg.dt * cfg.horizon
    v_max, safety = _f(robot.v_max), _f(robot.safety)
    look_ahead = v_max * t_end
    n = len(samples)
    raw = np.zeros((n, 4))
    adm = np.zeros(n, dtype=bool)
    gaps = np.zeros(n)
    dists = np.zeros(n)
    arc_gaps = np.zeros((n, m))
    trajs = []
    for i, (v, w) in enumerate(samples):
        traj = trajectory(x, y, th, v, w, cfg)
        trajs.append(traj)
        fx, fy, fth = traj[-1]
        points = arc_points(x, y, th, v, w, look_ahead, m)
        times = [
            min((k + 1) * look_ahead / m / v, t_end) if v > _V_EPS else t_end
            for k in range(m)
        ]
        gap, *point_gaps = scene.gaps([(fx, fy), *points], [t_end, *times])
        d_min = math.hypot(fx - tx, fy - ty)  # gap and d_min: the pose at the horizon
        dist, hit = look_ahead, False
        for k, ((px, py), g) in enumerate(zip(points, point_gaps, strict=True)):
            arc_gaps[i, k] = g
            if g < safety and not hit:  # the first point too close
                dist, hit = k * look_ahead / m, True  # arc length of the one before
            if k + 1 <= m * v / v_max + _H_TOL:  # reached within the horizon
                gap = min(gap, g)
                d_min = min(d_min, math.hypot(px - tx, py - ty))
        gaps[i] = gap
        dists[i] = dist
        adm[i] = (
            window_ok
            and (gap >= safety or cfg.admissibility == "braking")
            and v * v <= 2 * dist * _f(robot.brake_v)
            and w * w <= 2 * dist * _f(robot.brake_w)
        )
        if cfg.dist_turn > 0:  # Dist ends after a turn of dist_turn
            dist = min(dist, cfg.dist_turn * abs(v) / max(abs(w), 1e-6))
        angle = math.atan2(ty - fy, tx - fx) - fth
        angle = math.atan2(math.sin(angle), math.cos(angle))
        if fx == tx and fy == ty:
            angle = 0.0
        raw[i] = [
            (math.pi - abs(angle)) / math.pi,
            v,
            min(dist, _f(robot.clearance_cap)),
            1.0 / (1.0 + d_min),
        ]
    cap = _f(robot.clearance_cap)
    terms = _normalize(raw, adm, cfg.normalize, (1.0, v_max, cap, 1.0))
    wts = np.array([_f(weights.heading), _f(weights.velocity)])
    wts = np.concatenate([wts, [_f(weights.clearance), _f(weights.smooth)]])
    score = np.where(adm, terms @ wts, -np.inf)
    vels = np.array(samples)
    if adm.any():
        best = int(np.argmax(score))
        vel = vels[best]
    else:
        best = -1
        vel = _braking(v0, w0, robot, cfg)
    trajs = np.stack(trajs)
    return ReferenceResult(
        vel, vels, raw, terms, score, adm, gaps, best, trajs, dists, arc_gaps
    )


def _braking(v, w, robot, cfg):
    """Brake toward standstill at brake_v / brake_w, within the limits."""
    v_min, v_max, w_max = _f(robot.v_min), _f(robot.v_max), _f(robot.w_max)
    v_stop = min(max(0.0, v_min), v_max)
    dv = _f(robot.brake_v) * cfg.dt
    dw = _f(robot.brake_w) * cfg.dt
    v_new = v + min(max(v_stop - v, -dv), dv)
    w_new = w + min(max(-w, -dw), dw)
    return np.array([min(max(v_new, v_min), v_max), min(max(w_new, -w_max), w_max)])
