"""Unicycle kinematics, the dynamic window and the braking command (JAX, one robot).

The robot is a unicycle with state ``pose = [x, y, theta]`` and ``vel = [v, w]``. A
velocity command is assumed to be reached at once (it is always taken from inside the
dynamic window, which the accelerations allow within one control period) and held for
the period, so the robot follows an exact circular arc (a straight line when w = 0).

Everything here is written for one robot; :mod:`jaxnav.batch` applies ``vmap``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxnav.types import DWAConfig, RobotParams, State

__all__ = [
    "step",
    "dynamic_window",
    "braking_command",
    "sinc",
    "sinc_given_sin",
    "wrap_angle",
]

_TAYLOR_BELOW = 1e-3  # [rad] |x| below which sinc uses its Taylor series


def sinc(x):
    """Unnormalised ``sin(x) / x``, exact at and near 0 (no NaN, finite gradients).

    Args:
        x: any shape [rad].

    Returns:
        Same shape as ``x``.
    """
    small = jnp.abs(x) < _TAYLOR_BELOW
    x_safe = jnp.where(small, jnp.ones_like(x), x)
    return jnp.where(small, 1.0 - x * x / 6.0, jnp.sin(x_safe) / x_safe)


def sinc_given_sin(x, sin_x):
    """:func:`sinc` when ``sin_x = sin(x)`` is at hand (no further trig).

    Args:
        x: any shape [rad].
        sin_x: ``sin(x)``, same shape.
    """
    small = jnp.abs(x) < _TAYLOR_BELOW
    return jnp.where(small, 1.0 - x * x / 6.0, sin_x / jnp.where(small, 1.0, x))


def wrap_angle(theta):
    """Angles [rad] wrapped to ``[-pi, pi)``."""
    return (theta + jnp.pi) % (2.0 * jnp.pi) - jnp.pi


def step(state: State, vel, dt) -> State:
    """Advance one robot by ``dt`` [s] under the constant command ``vel = [v, w]``.

    Exact arc: with ``dtheta = w dt`` the robot moves along the chord of length
    ``v dt sinc(dtheta / 2)`` in the direction ``theta + dtheta / 2``. This is the
    closed form ``x + (v / w)(sin(theta + w dt) - sin theta)`` etc. rewritten so that
    it is stable (and exact to float precision) as ``w -> 0``.

    Args:
        state: current state; ``pose`` f32[3], ``vel`` f32[2] (ignored but replaced).
        vel: f32[2] command ``[v [m/s], w [rad/s]]``.
        dt: [s] scalar duration.

    Returns:
        The new state: pose after the arc (theta wrapped to ``[-pi, pi)``) and
        ``vel`` equal to the command.
    """
    vel = jnp.asarray(vel, dtype=jnp.result_type(state.pose))  # f32 (f64 under x64)
    x, y, theta = state.pose[0], state.pose[1], state.pose[2]
    v, w = vel[0], vel[1]
    dtheta = w * dt
    chord = v * dt * sinc(0.5 * dtheta)
    mid = theta + 0.5 * dtheta
    pose = jnp.stack(
        [x + chord * jnp.cos(mid), y + chord * jnp.sin(mid), wrap_angle(theta + dtheta)]
    )
    return State(pose=pose.astype(vel.dtype), vel=vel)


def dynamic_window(state: State, robot: RobotParams, cfg: DWAConfig):
    """The velocity space Vs (eq. 3) intersected with the dynamic window Vd (eq. 4).

    ``Vd = [v - acc_v dt, v + acc_v dt] x [w - acc_w dt, w + acc_w dt]`` around the
    current velocity, ``Vs = [v_min, v_max] x [-w_max, w_max]``.

    Args:
        state: current state (uses ``state.vel``).
        robot: limits (scalar leaves).
        cfg: static config (uses ``cfg.dt``).

    Returns:
        ``(lo, hi)``, each f32[2] ``[v, w]``. If the current velocity lies so far
        outside the limits that the intersection is empty, ``lo > hi`` in that
        component; :func:`jaxnav.control.dwa.sample_controls` then masks every sample.
    """
    v, w = state.vel[0], state.vel[1]
    dv = robot.acc_v * cfg.dt
    dw = robot.acc_w * cfg.dt
    lo = jnp.stack(
        [jnp.maximum(robot.v_min, v - dv), jnp.maximum(-robot.w_max, w - dw)]
    )
    hi = jnp.stack([jnp.minimum(robot.v_max, v + dv), jnp.minimum(robot.w_max, w + dw)])
    f = jnp.result_type(state.vel)
    return lo.astype(f), hi.astype(f)


def _toward(x, target, max_step):
    """``x`` moved toward ``target`` by at most ``max_step`` (>= 0)."""
    return x + jnp.clip(target - x, -max_step, max_step)


def braking_command(state: State, robot: RobotParams, cfg: DWAConfig):
    """The command used when no sample is admissible: brake as hard as allowed.

    ``v`` moves toward the standstill speed ``clip(0, v_min, v_max)`` by at most
    ``brake_v dt`` and ``w`` toward 0 by at most ``brake_w dt``; the result is then
    clipped to the velocity space ``[v_min, v_max] x [-w_max, w_max]`` (never beyond
    the limits). With the paper preset (brake = acceleration) this is the corner of
    the dynamic window closest to standstill.

    Args:
        state: current state (uses ``state.vel``).
        robot: limits.
        cfg: static config (uses ``cfg.dt``).

    Returns:
        f32[2] ``[v, w]``.
    """
    v, w = state.vel[0], state.vel[1]
    v_stop = jnp.clip(0.0, robot.v_min, robot.v_max)
    v_new = _toward(v, v_stop, robot.brake_v * cfg.dt)
    w_new = _toward(w, 0.0, robot.brake_w * cfg.dt)
    v_new = jnp.clip(v_new, robot.v_min, robot.v_max)
    w_new = jnp.clip(w_new, -robot.w_max, robot.w_max)
    return jnp.stack([v_new, w_new]).astype(jnp.result_type(state.vel))
