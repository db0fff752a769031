"""Named parameter presets: ``preset(name) -> (robot, weights, cfg)`` for
``"paper"`` and ``"jackal"``.

The ``paper`` preset takes the values the paper gives (section IV): linear velocity
resolution 0.02 m/s, angular 0.5 deg/s, predict time 3 s, safety distance 0.2 m,
alpha 0.4, beta 0.1, gamma 0.5, v in [0, 1] m/s, linear acceleration 0.2 m/s^2,
``|w|`` <= 20 deg/s, angular acceleration 50 deg/s^2, dynamic obstacle radius 0.3 m.

The paper leaves these open; the values chosen here are:

* ``dt = 0.1 s`` (control period and rollout step, so T = 30 steps). The window is
  then ``2 * 0.2 * 0.1 = 0.04 m/s`` wide (3 samples at 0.02 m/s) and
  ``2 * 50 * 0.1 = 10 deg/s`` wide (21 samples at 0.5 deg/s): 63 samples, derived by
  :func:`config_from_resolutions`.
* ``phi = 0.2`` (the Head_smooth weight; ``phi = 0`` is traditional DWA).
* robot radius 0.2 m.
* braking decelerations equal to the accelerations (0.2 m/s^2 and 50 deg/s^2).
* ``clearance_cap = 2 m``: the Dist term (Fox's arc distance to the first point
  closer than the safety distance, at most ``L = v_max T = 3 m``) stops growing at
  2 m (how 1, 2 and 3 m compare: docs/notes.md).

The ``jackal`` preset is the robot of the BARN benchmark (a Clearpath Jackal; see
``../shared/data/barn/README.md`` and :mod:`jaxnav.maps.barn`) with move_base-like
limits, as issue 9's protocol fixes them: v in [0, 0.5] m/s and ``|w|`` <= 1.57 rad/s
(BARN's DWA baseline: ``max_vel_x 0.5``, ``max_vel_theta 1.57``), accelerations
2.0 m/s^2 and 3.14 rad/s^2 (the issue's values: BARN's baseline lets move_base
command 10 m/s^2 and 20 rad/s^2, which the real robot does not follow), braking
equal to them, a disc of radius 0.2 m (between the footprint's inscribed 0.165 m
and circumscribed 0.27 m) plus a 0.1 m safety distance (BARN's footprint padding).
Its window sampling: dt 0.1 s (the baseline's controller runs at 20 Hz; 10 Hz here,
as for the paper robot), predict time 2 s (``sim_time 2.0``), 5 x 21 samples of the
0.4 m/s x 0.63 rad/s window (0.1 m/s and 0.031 rad/s apart; the baseline samples 6
x 20 of its whole velocity range). ``clearance_cap`` is the look-ahead
``v_max T = 1 m``. It uses the paper's weights.

:data:`PAPER_ROBOT`, :data:`PAPER_WEIGHTS` and :data:`JACKAL_ROBOT` hold the values
as Python floats (the one source of these numbers); the functions return them as
NumPy float32 leaves, which compiled functions take without recompiling. NumPy only
(no jax).
"""

from __future__ import annotations

import math

from jaxnav.types import DWAConfig, RobotParams, SensorParams, Weights, float32_leaves

__all__ = [
    "PAPER_OBSTACLE_RADIUS",
    "PAPER_ROBOT",
    "PAPER_WEIGHTS",
    "JACKAL_ROBOT",
    "JACKAL_FAST_ROBOT",
    "SENSOR",
    "SENSOR_BEAMS",
    "TRACK_ALPHA",
    "TRACK_BETA",
    "TRACK_COAST",
    "config_from_resolutions",
    "paper_robot",
    "paper_weights",
    "paper_config",
    "jackal_robot",
    "jackal_config",
    "jackal_fast_robot",
    "jackal_fast_config",
    "PRESETS",
    "preset",
]

PAPER_OBSTACLE_RADIUS = 0.3  # [m] radius of the paper's dynamic obstacles
JACKAL_FAST_PREDICT = 1.5  # [s] jackal_fast's prediction time
JACKAL_FAST_LOOKAHEAD = 2.0 * JACKAL_FAST_PREDICT  # [m] v_max T
PAPER_ROBOT = RobotParams(
    v_min=0.0,
    v_max=1.0,
    w_max=math.radians(20.0),
    acc_v=0.2,
    acc_w=math.radians(50.0),
    brake_v=0.2,  # chosen here (module doc)
    brake_w=math.radians(50.0),  # chosen here
    radius=0.2,  # chosen here
    safety=0.2,
    clearance_cap=2.0,  # chosen here
)
# alpha, beta, gamma (paper) and phi (chosen here)
PAPER_WEIGHTS = Weights(heading=0.4, velocity=0.1, clearance=0.5, smooth=0.2)
JACKAL_ROBOT = RobotParams(
    v_min=0.0,
    v_max=0.5,
    w_max=1.57,
    acc_v=2.0,
    acc_w=3.14,
    brake_v=2.0,
    brake_w=3.14,
    radius=0.2,
    safety=0.1,
    clearance_cap=1.0,
)
# the Jackal at its full speed (jackal_fast_config: why its window is sampled so)
JACKAL_FAST_ROBOT = JACKAL_ROBOT._replace(
    v_max=2.0, w_max=2.0, acc_v=2.0, acc_w=3.0, brake_v=2.0, brake_w=3.0,
    clearance_cap=JACKAL_FAST_LOOKAHEAD,
)  # fmt: skip
# The Jackal's lidar as the Jackal simulator describes it (a Hokuyo UST-10: 720
# samples over +-2.35619 rad, 0.1-30 m, 50 Hz, so a scan at every step of 0.1 s),
# noise-free, with BARN's costmap ranges (jackal_helper/configs/params/
# costmap_common_params.yaml: obstacle_range 2.5 m, raytrace_range 3.0 m).
SENSOR = SensorParams(
    fov=4.712389,
    range_min=0.1,
    range_max=30.0,
    noise=0.0,
    dropout=0.0,
    mark_range=2.5,
    clear_range=3.0,
    period=0.0,  # every step
)
SENSOR_BEAMS = 720
# the disc tracker of a sensed robot (jaxnav.sense.tracks): its alpha-beta filter's
# gains (critically damped: beta = alpha^2 / (2 - alpha); it settles on a constant
# velocity within about 2 s of scans at 10 Hz while damping the centre's jitter from
# the beams' spacing) and how long [s] a track without returns is kept
TRACK_ALPHA, TRACK_BETA, TRACK_COAST = 0.4, 0.1, 1.0


def _count(width: float, resolution: float) -> int:
    """Samples of a linspace of ``width`` at ``resolution`` (endpoints included)."""
    if not (resolution > 0 and width >= 0):
        raise ValueError(
            f"presets: need resolution > 0 and window width >= 0, got "
            f"resolution={resolution!r}, width={width!r}"
        )
    return int(math.floor(width / resolution + 1e-6)) + 1


def config_from_resolutions(
    acc_v: float,
    acc_w: float,
    v_resolution: float,
    w_resolution: float,
    dt: float = 0.1,
    predict_time: float = 3.0,
    max_obstacles: int = 4,
    normalize: str = "sum",
) -> DWAConfig:
    """A :class:`DWAConfig` whose sample counts cover the window at given resolutions.

    The dynamic window is ``2 acc dt`` wide in each component, so
    ``n = floor(2 acc dt / resolution) + 1`` samples (endpoints included).

    Args:
        acc_v: [m/s^2] linear acceleration limit.
        acc_w: [rad/s^2] angular acceleration limit.
        v_resolution: [m/s] linear velocity resolution.
        w_resolution: [rad/s] angular velocity resolution.
        dt: [s] control period and rollout step.
        predict_time: [s] rollout horizon.
        max_obstacles: dynamic obstacle slots.
        normalize: ``"sum"`` or ``"minmax"``.
    """
    return DWAConfig(
        dt=dt,
        predict_time=predict_time,
        n_v=_count(2.0 * acc_v * dt, v_resolution),
        n_w=_count(2.0 * acc_w * dt, w_resolution),
        max_obstacles=max_obstacles,
        normalize=normalize,
    )


def paper_robot() -> RobotParams:
    """:data:`PAPER_ROBOT` as float32 leaves."""
    return float32_leaves(PAPER_ROBOT)


def paper_weights() -> Weights:
    """:data:`PAPER_WEIGHTS` (alpha 0.4, beta 0.1, gamma 0.5, phi 0.2) as float32
    leaves."""
    return float32_leaves(PAPER_WEIGHTS)


def paper_config() -> DWAConfig:
    """dt 0.1 s, predict time 3 s, 3 x 21 = 63 samples, 4 dynamic obstacle slots."""
    return config_from_resolutions(
        acc_v=0.2,
        acc_w=math.radians(50.0),
        v_resolution=0.02,
        w_resolution=math.radians(0.5),
        dt=0.1,
        predict_time=3.0,
    )


def jackal_robot() -> RobotParams:
    """:data:`JACKAL_ROBOT` as float32 leaves."""
    return float32_leaves(JACKAL_ROBOT)


def jackal_config() -> DWAConfig:
    """dt 0.1 s, predict time 2 s, 5 x 21 = 105 samples, 4 dynamic obstacle slots
    (module docstring)."""
    return DWAConfig(dt=0.1, predict_time=2.0, n_v=5, n_w=21, max_obstacles=4)


def jackal_fast_robot() -> RobotParams:
    """:data:`JACKAL_FAST_ROBOT` as float32 leaves."""
    return float32_leaves(JACKAL_FAST_ROBOT)


def jackal_fast_config() -> DWAConfig:
    """dt 0.1 s, predict time :data:`JACKAL_FAST_PREDICT` s, 5 x 21 = 105 samples, 4
    dynamic obstacle slots (module docstring: why)."""
    return DWAConfig(
        dt=0.1, predict_time=JACKAL_FAST_PREDICT, n_v=5, n_w=21, max_obstacles=4
    )


PRESETS = {
    "paper": (paper_robot, paper_weights, paper_config),
    "jackal": (jackal_robot, paper_weights, jackal_config),
    "jackal_fast": (jackal_fast_robot, paper_weights, jackal_fast_config),
}


def preset(name: str) -> tuple[RobotParams, Weights, DWAConfig]:
    """``(robot, weights, cfg)`` of a named preset (:data:`PRESETS`: ``"paper"``,
    ``"jackal"``)."""
    if name not in PRESETS:
        raise ValueError(f"presets: unknown preset {name!r}; known: {sorted(PRESETS)}")
    make_robot, make_weights, make_cfg = PRESETS[name]
    return make_robot(), make_weights(), make_cfg()
