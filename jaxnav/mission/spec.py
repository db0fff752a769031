"""Mission specs on the NumPy side: static config, the per-mission pytrees, and
their construction from plain values, scenarios and the global plan.

Nothing here imports jax at module import (``MissionConfig``'s default DWA config
comes from :mod:`jaxnav.presets` lazily), so specs can be built in worker processes
or by the NumPy planner side. The scan that runs a spec is :mod:`jaxnav.mission`,
which re-exports every public name of this module.

* :class:`MissionConfig`: the static part (step budget, key-node slots, DWA config).
* :class:`DynamicObstacles`, :class:`MissionParams`, :class:`MissionSpec`: leaves.
* :class:`MissionResult`: a finished mission as NumPy arrays.
* :func:`global_plan` (A* once per scenario, outside jit), :func:`make_obstacles`,
  :func:`make_params`, :func:`make_spec`, :func:`scenario_spec`, :func:`config_for`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from jaxnav.types import DWAConfig, KeyNodes, RobotParams, State

__all__ = [
    "REASONS",
    "NEVER",
    "MissionConfig",
    "DynamicObstacles",
    "MissionParams",
    "MissionSpec",
    "global_plan",
    "make_obstacles",
    "make_params",
    "make_spec",
    "scenario_params",
    "scenario_spec",
    "config_for",
    "MissionResult",
]

Array = Any
REASONS = ("success", "collision", "stuck", "timeout", "running")
NEVER = 1e9  # [s] or [m]: finite stand-in for "never" / "infinite"


def _default_dwa() -> DWAConfig:
    from jaxnav.presets import paper_config

    return paper_config()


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

    dwa: DWAConfig = field(default_factory=_default_dwa)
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


def global_plan(grid, start_xy, goal_xy, planner, margin: float = 0.0):
    """The global plan of one scenario (NumPy, outside jit).

    Args:
        grid: the :class:`~jaxnav.grid.GridMap`.
        start_xy, goal_xy: world points [m].
        planner: ``"traditional"``, ``"improved"``, ``"none"`` (DWA straight toward
            the goal), or :class:`~jaxnav.astar.AStarOptions` (``None``: ``"none"``).
        margin: [m] line-of-sight clearance of the key nodes (improved planners).

    Returns:
        ``(targets, plan)``: float ``[k, 2]`` local targets after the start (the
        key nodes without the first, the exact goal last) and the
        :class:`~jaxnav.astar.PlanResult` (``None`` for ``"none"``). When A* fails,
        the targets are just the goal (the DWA then heads straight for it) and
        ``plan.success`` is False.
    """
    from jaxnav import astar

    goal = np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)
    if planner is None or planner == "none":
        return goal, None
    if planner == "improved":
        options = astar.AStarOptions.improved(margin=margin)
    elif isinstance(planner, str):
        options = astar.planner_options(planner)
    else:
        options = replace(planner, margin=margin) if planner.key_nodes else planner
    result = astar.plan_xy(grid, start_xy, goal_xy, options)
    if not result.success or len(result.key_xy) < 2:
        return goal, result
    # key nodes are cell centres; the last one is replaced by the exact goal
    return np.concatenate([result.key_xy[1:-1], goal]), result


def make_obstacles(obstacles, n_slots: int) -> DynamicObstacles:
    """Pad :class:`~jaxnav.scenario.ObstacleSpec` items to ``n_slots`` slots."""
    if len(obstacles) > n_slots:
        raise ValueError(
            f"{len(obstacles)} dynamic obstacles do not fit max_obstacles={n_slots}"
        )
    n = len(obstacles)
    arr = np.zeros((n_slots, 7), dtype=np.float64)
    arr[:, 2] = 0.3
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
        targets: float ``[k, 2]`` local targets (:func:`global_plan`).
        obstacles: sequence of :class:`~jaxnav.scenario.ObstacleSpec`.
        robot: :class:`RobotParams`.
        params: :class:`MissionParams` (:func:`make_params`).
        cfg: :class:`MissionConfig` (slot counts).
    """
    from jaxnav.keynodes import pad_key_nodes

    return MissionSpec(
        start=State(
            pose=np.asarray(start, dtype=np.float32).reshape(3),
            vel=np.zeros(2, dtype=np.float32),
        ),
        goal=np.asarray(goal, dtype=np.float32).reshape(2),
        keys=pad_key_nodes(targets, cfg.max_key_nodes),
        obstacles=make_obstacles(obstacles, cfg.dwa.max_obstacles),
        robot=RobotParams(*(np.float32(v) for v in robot)),
        params=params,
    )


def scenario_params(scenario) -> MissionParams:
    """The :class:`MissionParams` of a :class:`~jaxnav.scenario.Scenario`."""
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


@dataclass(frozen=True, eq=False)
class MissionResult:
    """A finished mission on the Python side (NumPy arrays).

    Attributes:
        metrics: :class:`MissionMetrics` of NumPy scalars.
        trajectory: f32 ``[steps + 1, 5]`` ``[x, y, theta, v, w]``, row 0 the start.
        targets: float ``[k, 2]`` local targets (key nodes after the start).
        plan: the :class:`~jaxnav.astar.PlanResult`, or ``None``.
        obstacles: the scenario's obstacle specs.
        dt: [s] step.
        scenario: the :class:`~jaxnav.scenario.Scenario`, if any.
    """

    metrics: Any  # jaxnav.mission.MissionMetrics of NumPy scalars
    trajectory: np.ndarray
    targets: np.ndarray
    plan: Any
    obstacles: tuple
    dt: float
    scenario: Any = None

    @property
    def reason(self) -> str:
        return REASONS[int(self.metrics.reason)]

    def obstacle_xy(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """``(xy [n, 2], active [n])`` of the dynamic discs at a step."""
        t = step * self.dt
        t_on = np.asarray(self.metrics.obs_t_on)[: len(self.obstacles)]
        xy0 = np.array([[o.x, o.y] for o in self.obstacles]).reshape(-1, 2)
        vel = np.array([[o.vx, o.vy] for o in self.obstacles]).reshape(-1, 2)
        active = t_on <= t + 1e-9
        return xy0 + vel * np.maximum(t - t_on, 0.0)[:, None], active

    def to_json(self) -> dict:
        """Plain data: the metrics, ``reason`` by name and the trajectory rows."""
        m = self.metrics
        out = {
            "success": bool(m.success),
            "collided": bool(m.collided),
            "reason": self.reason,
            "time_s": float(m.time_s),
            "path_length": float(m.path_length),
            "min_clearance": float(m.min_clearance),
            "steps": int(m.steps),
            "turns": int(m.turns),
            "mean_abs_dw": float(m.mean_abs_dw),
            "max_abs_dw": float(m.max_abs_dw),
            "mean_abs_curvature": float(m.mean_abs_curvature),
            "key_nodes_reached": int(m.key_idx),
            "braking_steps": int(m.n_braking),
            "targets": np.asarray(self.targets, float).tolist(),
            "trajectory": np.asarray(self.trajectory, float).tolist(),
        }
        if self.plan is not None:
            out["plan"] = {
                "success": bool(self.plan.success),
                "reason": self.plan.reason,
                "length": float(self.plan.length) if self.plan.success else None,
                "turns": int(self.plan.turns),
                "time_s": float(self.plan.time_s),
            }
        return out
