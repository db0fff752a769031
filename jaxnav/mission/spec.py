"""Mission specs on the NumPy side: the static config, the per-mission pytrees,
their construction from plain values and scenarios, and their stacking for batches.

* :class:`MissionConfig`: the static part (step budget, key-node slots, DWA config).
* :class:`DynamicObstacles`, :class:`MissionParams`, :class:`MissionSpec`: leaves,
  built as NumPy arrays by :func:`make_obstacles`, :func:`make_params`,
  :func:`make_spec` and, from a :class:`~jaxnav.experiments.scenario.Scenario`,
  :func:`scenario_spec` (the global plan, once per scenario, outside ``jit``).
* :func:`stack_pytrees`: specs (or weight settings) stacked for the batched calls
  of :mod:`jaxnav.batch`.

The scan that runs a spec is :mod:`jaxnav.mission.loop`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import jax
import numpy as np

from jaxnav.planning.keynodes import pad_key_nodes
from jaxnav.planning.route import global_plan
from jaxnav.presets import PAPER_OBSTACLE_RADIUS, paper_config
from jaxnav.types import DWAConfig, KeyNodes, RobotParams, State, float32_leaves

__all__ = [
    "REASONS",
    "NEVER",
    "MissionConfig",
    "DynamicObstacles",
    "MissionParams",
    "MissionSpec",
    "make_obstacles",
    "make_params",
    "make_spec",
    "scenario_params",
    "scenario_spec",
    "config_for",
    "stack_pytrees",
]

Array = Any
REASONS = ("success", "collision", "stuck", "timeout", "running")
NEVER = 1e9  # [s] or [m]: finite stand-in for "never" / "infinite"


@dataclass(frozen=True)
class MissionConfig:
    """Static part of a mission (fixes shapes; a new value recompiles).

    Attributes:
        dwa: the DWA config (``dt``, samples, ``max_obstacles`` = dynamic slots).
        max_steps: scan length; trajectories are ``[max_steps + 1, 5]``.
        max_key_nodes: key-node slots (padding repeats the goal).
        turn_rate: [rad/s] ``|w|`` at or above which the robot counts as turning
            (``turns`` counts turn onsets and reversals of the turn direction).
    """

    dwa: DWAConfig = field(default_factory=paper_config)
    max_steps: int = 1200
    max_key_nodes: int = 64
    turn_rate: float = 0.05

    def __post_init__(self):
        if self.max_steps < 1 or self.max_key_nodes < 1 or self.turn_rate < 0:
            raise ValueError(
                f"MissionConfig: need max_steps >= 1, max_key_nodes >= 1 and "
                f"turn_rate >= 0, got {self.max_steps}, {self.max_key_nodes}, "
                f"{self.turn_rate}"
            )


class DynamicObstacles(NamedTuple):
    """Dynamic discs of one mission, padded to ``cfg.dwa.max_obstacles`` slots."""

    xy: Array  # [n, 2] [m] spawn position
    vel: Array  # [n, 2] [m/s] constant velocity once active
    radius: Array  # [n] [m]
    appear_at: Array  # [n] [s] (NEVER: only by trigger)
    trigger: Array  # [n] [m] robot-to-spawn distance that activates (< 0: never)
    valid: Array  # [n] bool, False for padding slots


class MissionParams(NamedTuple):
    """Per-mission thresholds (leaves, so they may differ across a batch)."""

    switch_radius: Array  # [m]
    goal_tolerance: Array  # [m]
    sensor_range: Array  # [m] (NEVER: sees everything)
    max_time: Array  # [s]
    stuck_time: Array  # [s]
    stuck_progress: Array  # [m]


class MissionSpec(NamedTuple):
    """Everything that defines one mission except the map and the weights."""

    start: State
    goal: Array  # [2] [m]
    keys: KeyNodes  # local targets after the start; the last valid one is the goal
    obstacles: DynamicObstacles
    robot: RobotParams
    params: MissionParams


def make_obstacles(obstacles, n_slots: int) -> DynamicObstacles:
    """Pad :class:`~jaxnav.experiments.scenario.ObstacleSpec` items to ``n_slots``
    slots (padding: never active)."""
    if len(obstacles) > n_slots:
        raise ValueError(
            f"{len(obstacles)} dynamic obstacles do not fit max_obstacles={n_slots}"
        )
    n = len(obstacles)
    arr = np.zeros((n_slots, 7), dtype=np.float64)
    arr[:, 2] = PAPER_OBSTACLE_RADIUS
    arr[:, 5] = NEVER
    arr[:, 6] = -1.0
    for i, o in enumerate(obstacles):
        trig = o.trigger if np.isfinite(o.trigger) else -1.0
        arr[i] = (o.x, o.y, o.radius, o.vx, o.vy, min(o.appear_at, NEVER), trig)
    f = arr.astype(np.float32)
    return DynamicObstacles(
        xy=f[:, 0:2],
        vel=f[:, 3:5],
        radius=f[:, 2],
        appear_at=f[:, 5],
        trigger=f[:, 6],
        valid=np.arange(n_slots) < n,
    )


def make_params(
    switch_radius=1.0,
    goal_tolerance=1.0,
    sensor_range=np.inf,
    max_time=120.0,
    stuck_time=20.0,
    stuck_progress=0.1,
) -> MissionParams:
    """:class:`MissionParams` as float32 NumPy scalars (infinities become NEVER)."""
    vals = (switch_radius, goal_tolerance, sensor_range, max_time, stuck_time,
            stuck_progress)  # fmt: skip
    return MissionParams(*(np.float32(min(float(v), NEVER)) for v in vals))


def make_spec(start, goal, targets, obstacles, robot, params, cfg) -> MissionSpec:
    """A :class:`MissionSpec` from plain values (NumPy leaves).

    Args:
        start: ``(x, y, theta)`` [m, m, rad]; the robot starts at rest.
        goal: ``(x, y)`` [m].
        targets: float ``[k, 2]`` local targets
            (:func:`jaxnav.planning.route.global_plan`).
        obstacles: sequence of :class:`~jaxnav.experiments.scenario.ObstacleSpec`.
        robot: :class:`RobotParams`.
        params: :class:`MissionParams` (:func:`make_params`).
        cfg: :class:`MissionConfig` (slot counts).
    """
    return MissionSpec(
        start=State(
            pose=np.asarray(start, dtype=np.float32).reshape(3),
            vel=np.zeros(2, dtype=np.float32),
        ),
        goal=np.asarray(goal, dtype=np.float32).reshape(2),
        keys=pad_key_nodes(targets, cfg.max_key_nodes),
        obstacles=make_obstacles(obstacles, cfg.dwa.max_obstacles),
        robot=float32_leaves(robot),
        params=params,
    )


def scenario_params(scenario) -> MissionParams:
    """The :class:`MissionParams` of a
    :class:`~jaxnav.experiments.scenario.Scenario`."""
    return make_params(
        scenario.switch_radius,
        scenario.goal_tolerance,
        scenario.sensor_range,
        scenario.max_time,
        scenario.stuck_time,
        scenario.stuck_progress,
    )


def scenario_spec(scenario, cfg: MissionConfig):
    """``(MissionSpec, PlanResult | None, targets)`` of a :class:`Scenario`."""
    robot = scenario.robot
    targets, plan = global_plan(
        scenario.grid,
        scenario.start[:2],
        scenario.goal,
        scenario.planner,
        margin=float(robot.radius),
    )
    params = scenario_params(scenario)
    spec = make_spec(
        scenario.start, scenario.goal, targets, scenario.obstacles, robot, params, cfg
    )
    return spec, plan, targets


def config_for(scenario, base: MissionConfig | None = None) -> MissionConfig:
    """A :class:`MissionConfig` with enough steps and obstacle slots for a scenario."""
    base = base or MissionConfig()
    slots = max(base.dwa.max_obstacles, len(scenario.obstacles))
    steps = int(np.ceil(scenario.max_time / base.dwa.dt - 1e-9))
    return replace(base, dwa=replace(base.dwa, max_obstacles=slots), max_steps=steps)


def stack_pytrees(items):
    """Stack same-structure pytrees (e.g. :class:`MissionSpec` or
    :class:`~jaxnav.types.Weights`) along a new leading axis: NumPy leaves
    ``[n, ...]``."""
    return jax.tree.map(lambda *leaves: np.stack(leaves), *items)
