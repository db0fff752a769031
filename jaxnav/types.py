"""Pytrees and static config: the contract between the NumPy and the JAX side.

Anything that may differ between runs, be swept or be tuned is an array leaf of a
NamedTuple; anything that fixes a shape or a code path is a field of a frozen
dataclass passed as a static argument. A new leaf value never recompiles; a new
config field does. The NumPy side hands leaves over as NumPy float32 scalars and
arrays (:func:`float32_leaves`); ``jit`` converts them once, at its boundary.

Units are SI: metres, seconds, radians; angles from +x toward +y in the map frame of
:mod:`jaxnav.maps.grid`. NumPy only (no jax).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, TypeVar

import numpy as np

Array = Any  # jax.Array or np.ndarray; shapes are given in comments.
_Leaves = TypeVar("_Leaves", bound=tuple)

__all__ = [
    "float32_leaves",
    "RobotParams",
    "Weights",
    "State",
    "Obstacles",
    "ClearanceMap",
    "OccupancyGrid",
    "KeyNodes",
    "Route",
    "SensorParams",
    "DWAConfig",
    "SensorConfig",
    "NORMALIZATIONS",
    "ADMISSIBILITY",
]

NORMALIZATIONS = ("sum", "minmax", "fixed")  # DWAConfig.normalize
ADMISSIBILITY = ("horizon", "braking")  # DWAConfig.admissibility


class RobotParams(NamedTuple):
    """Kinematic limits of one robot (each leaf a scalar for one robot)."""

    v_min: Array  # [m/s] lowest linear velocity (0: no reversing)
    v_max: Array  # [m/s]
    w_max: Array  # [rad/s] |w| <= w_max
    acc_v: Array  # [m/s^2] linear acceleration limit (dynamic window)
    acc_w: Array  # [rad/s^2] angular acceleration limit (dynamic window)
    brake_v: Array  # [m/s^2] linear braking deceleration (admissibility, eq. 5)
    brake_w: Array  # [rad/s^2] angular braking deceleration (admissibility, eq. 5)
    radius: Array  # [m] robot disc radius
    safety: Array  # [m] safety distance added to the radius
    clearance_cap: Array  # [m] the Dist term saturates at this clearance


class Weights(NamedTuple):
    """Weights of E = alpha Head + beta Vel + gamma Dist + phi Head_smooth."""

    heading: Array  # alpha
    velocity: Array  # beta
    clearance: Array  # gamma
    smooth: Array  # phi (0: traditional DWA)


class State(NamedTuple):
    """Robot state."""

    pose: Array  # [3] x [m], y [m], theta [rad]
    vel: Array  # [2] v [m/s], w [rad/s]


class Obstacles(NamedTuple):
    """Dynamic disc obstacles, padded to ``DWAConfig.max_obstacles``.

    Positions are at the current time; they are predicted at constant velocity along a
    rollout. Inactive entries are ignored (their values must still be finite).
    """

    xy: Array  # [n_obs, 2] [m]
    vel: Array  # [n_obs, 2] [m/s]
    radius: Array  # [n_obs] [m]
    active: Array  # [n_obs] bool


class ClearanceMap(NamedTuple):
    """Static obstacles as a signed clearance field (from
    :func:`jaxnav.maps.clearance.make_clearance_map`).

    ``field[row, col]`` is the clearance [m] at the centre of cell (row, col), whose
    world position is ``origin + (col + 0.5, row + 0.5) * resolution``; lookups are
    bilinear between centres; outside the map counts as blocked. ``corners`` holds
    the four corners of every cell of centres, when computed once for many lookups
    (:func:`jaxnav.control.clearance.prepare`); ``None``: each lookup forms them.
    """

    field: Array  # [rows, cols] float32 [m]
    origin: Array  # [2] [m]
    resolution: Array  # [] [m/cell]
    corners: Array | None = None  # [(rows - 1) (cols - 1), 4] float32 [m]


class OccupancyGrid(NamedTuple):
    """An occupancy grid on the JAX side (from
    :func:`jaxnav.maps.occupancy.make_occupancy`): the true world the simulated
    lidar casts against, or the robot's own map built from its scans.

    ``cells[row, col]`` covers the world square of side ``resolution`` whose corner
    is ``origin + (col, row) * resolution`` (the convention of
    :mod:`jaxnav.maps.grid`); the outermost ring of cells is the map border
    (blocked). Values: :data:`jaxnav.maps.occupancy.UNKNOWN`, ``FREE``, ``DISC``,
    ``OCCUPIED`` and ``BORDER``.
    """

    cells: Array  # [rows, cols] uint8
    origin: Array  # [2] [m] world corner of cell (0, 0)
    resolution: Array  # [] [m/cell]


class KeyNodes(NamedTuple):
    """Guidance points from the global planner, padded to a fixed count.

    Padding repeats the last valid node (the goal).
    """

    xy: Array  # [max_nodes, 2] float32 [m]
    n_valid: Array  # [] int32, >= 1


class Route(NamedTuple):
    """The dense global route, resampled at a fixed spacing and padded to a fixed
    count (padding repeats the last point, the goal)."""

    xy: Array  # [max_points, 2] float32 [m]
    s: Array  # [max_points] float32 arc length from the first point [m]
    n_valid: Array  # [] int32, >= 1


class SensorParams(NamedTuple):
    """The simulated 2-D lidar of one robot and how its scans build the robot's map
    (:mod:`jaxnav.sense`); the ``[sensor]`` table of scenario and study files."""

    fov: Array  # [rad] field of view, centred on the heading
    range_min: Array  # [m] returns nearer than this are too close (REP 117: -inf)
    range_max: Array  # [m] no return within this is +inf (REP 117)
    noise: Array  # [m] Gaussian sigma added to each range
    dropout: Array  # probability that a beam returns nothing
    mark_range: Array  # [m] a return within this marks its cell occupied
    clear_range: Array  # [m] a beam clears the cells it passes up to this
    period: Array  # [s] time between scans (1 / rate, at least one step)


def float32_leaves(params: _Leaves) -> _Leaves:
    """The same NamedTuple (e.g. :class:`RobotParams` of floats) with every leaf a
    NumPy float32 scalar."""
    return type(params)(*(np.float32(v) for v in params))


@dataclass(frozen=True)
class DWAConfig:
    """What fixes shapes and code paths of the DWA (a static argument).

    The velocity samples are ``n_v x n_w`` points of a ``linspace`` over the dynamic
    window (eq. 4) clipped to the velocity space (eq. 3); samples outside the limits
    are masked, never dropped. The last three fields choose among readings of the
    evaluation the paper leaves open (:mod:`jaxnav.control.dwa`; the defaults are
    the reading of jaxnav 0.1, measured against the others in the README).
    """

    dt: float = 0.1  # [s] control period and rollout step
    predict_time: float = 3.0  # [s] rollout horizon
    n_v: int = 3  # linear velocity samples
    n_w: int = 21  # angular velocity samples
    max_obstacles: int = 4  # dynamic obstacle slots
    normalize: str = "sum"  # NORMALIZATIONS: "sum" (Fox et al.), "minmax", "fixed"
    # ADMISSIBILITY: "horizon" (the braking test of eq. 5 and gap >= safety over
    # the whole horizon) or "braking" (eq. 5 only, as Fox et al.)
    admissibility: str = "horizon"
    dist_turn: float = 0.0  # [rad] Dist counts the free arc up to this turn (0: all)
    # inside the safety buffer, admit what comes no closer (False: nothing moves)
    escape_buffer: bool = False

    @property
    def horizon(self) -> int:
        """Rollout steps T = round(predict_time / dt)."""
        return int(round(self.predict_time / self.dt))

    @property
    def n_samples(self) -> int:
        return self.n_v * self.n_w

    def __post_init__(self):
        if self.dt <= 0 or self.predict_time < self.dt:
            raise ValueError(
                f"DWAConfig: need dt > 0 and predict_time >= dt, got dt={self.dt}, "
                f"predict_time={self.predict_time}"
            )
        if self.n_v < 1 or self.n_w < 1 or self.max_obstacles < 1:
            raise ValueError(
                f"DWAConfig: n_v, n_w, max_obstacles must be >= 1, got "
                f"{self.n_v}, {self.n_w}, {self.max_obstacles}"
            )
        if self.normalize not in NORMALIZATIONS:
            raise ValueError(
                f"DWAConfig.normalize must be one of {NORMALIZATIONS}, got "
                f"{self.normalize!r}"
            )
        if self.admissibility not in ADMISSIBILITY:
            raise ValueError(
                f"DWAConfig.admissibility must be one of {ADMISSIBILITY}, got "
                f"{self.admissibility!r}"
            )
        if not (0.0 <= self.dist_turn < 1e3):
            raise ValueError(
                f"DWAConfig.dist_turn must be in [0, 1000) rad, got {self.dist_turn!r}"
            )


@dataclass(frozen=True)
class SensorConfig:
    """What fixes the shapes of the sensed loop (a static argument): the lidar's
    beam count, how far its cast looks, and the robot's local clearance window
    (:mod:`jaxnav.sense`). Built for a group of missions on the NumPy side
    (:func:`jaxnav.mission.spec.sensor_config`), which guarantees that ``steps``
    covers every beam to ``reach`` and that the window covers what the robot's
    obstacle terms read.

    Attributes:
        beams: beams per scan.
        steps: grid cells a beam's cast crosses at most: enough for ``reach`` at
            ``cell`` (:func:`jaxnav.maps.occupancy.cells_crossed`).
        cell: [m] the maps' resolution (the robot's map has the map's cells).
        subdivision: clearance-field cells per map cell along each axis (odd; the
            true field's, :func:`jaxnav.maps.clearance.subdivision`).
        window: map cells along each side of the local clearance field around the
            robot.
        cap: [m] the local clearance is exact below this and ``cap`` beyond
            (more than the largest radius + safety of the group).
        discs: the nearest discs the lidar tests.
        noisy: draw range noise and dropout (some mission has noise or dropout).
    """

    beams: int = 720
    steps: int = 32
    cell: float = 0.15
    subdivision: int = 1
    window: int = 48
    cap: float = 0.5
    discs: int = 4
    noisy: bool = False

    @property
    def stencil(self) -> int:
        """The local clearance's stencil in field cells on each side (every square
        nearer than ``cap`` lies within it)."""
        return int(math.ceil(self.cap / (self.cell / self.subdivision) - 1e-9)) + 1

    @property
    def margin(self) -> int:
        """Map cells the local clearance reads beyond its window on each side."""
        return -(-self.stencil // self.subdivision)

    @property
    def block(self) -> int:
        """The map cells along each side of what the local clearance reads (the
        world's and the robot's maps have at least this many along each axis)."""
        return self.window + 2 * self.margin

    def __post_init__(self):
        if min(self.beams, self.steps, self.subdivision, self.window, self.discs) < 1:
            raise ValueError(
                f"SensorConfig: beams, steps, subdivision, window and discs must be "
                f">= 1, got {self.beams}, {self.steps}, {self.subdivision}, "
                f"{self.window}, {self.discs}"
            )
        if not (self.cell > 0 and self.cap > 0):
            raise ValueError(
                f"SensorConfig: need cell > 0 and cap > 0, got {self.cell}, {self.cap}"
            )
