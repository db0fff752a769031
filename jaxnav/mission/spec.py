"""Mission specs on the NumPy side: the static config, the per-mission pytrees,
their construction from plain values and scenarios, and their stacking for batches.

* :class:`MissionConfig`: the static part (step budget, key-node and route slots,
  DWA config).
* :class:`DynamicObstacles`, :class:`MissionParams`, :class:`Aids`,
  :class:`MissionSpec`: leaves, built as NumPy arrays by :func:`make_obstacles`,
  :func:`make_params`, :func:`make_aids`, :func:`make_spec` and, from a
  :class:`~jaxnav.experiments.scenario.Scenario`, :func:`scenario_spec` (the global
  plan, once per scenario, outside ``jit``).
* :data:`REASONS` (how a mission ended) and :data:`FAILURES` (why it failed).
* :func:`stack_pytrees`: specs (or weight settings) stacked for the batched calls
  of :mod:`jaxnav.batch`.

The scan that runs a spec is :mod:`jaxnav.mission.loop`. NumPy only (no jax).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from jaxnav.maps.clearance import subdivision
from jaxnav.maps.occupancy import cells_crossed
from jaxnav.planning.geometry import arc_lengths
from jaxnav.planning.keynodes import pad_key_nodes
from jaxnav.planning.route import global_plan
from jaxnav.presets import PAPER_OBSTACLE_RADIUS, SENSOR, paper_config, preset
from jaxnav.types import (
    DWAConfig,
    KeyNodes,
    RobotParams,
    Route,
    SensorConfig,
    SensorParams,
    State,
    float32_leaves,
)

__all__ = [
    "REASONS",
    "FAILURES",
    "GUIDANCE",
    "NEVER",
    "MissionConfig",
    "DynamicObstacles",
    "MissionParams",
    "Aids",
    "MissionSpec",
    "make_obstacles",
    "make_params",
    "make_aids",
    "paper_aids",
    "make_route",
    "make_spec",
    "scenario_params",
    "scenario_spec",
    "config_for",
    "sensor_config",
    "sensed_sizes",
    "mission_key",
    "stack_pytrees",
]

Array = Any
REASONS = ("success", "collision", "stuck", "timeout", "running")
# why a mission failed ("none": it did not); see jaxnav.mission.loop
FAILURES = (
    "none",
    "stalled at a static obstacle",
    "stuck in open space",
    "oscillating",
    "blocked by a dynamic obstacle",
    "collision (static)",
    "collision (dynamic)",
    "timeout",
)
# Aids.guidance: the paper's key node; the route look-ahead when the key node is
# out of sight; always the route look-ahead
GUIDANCE = ("key", "fallback", "lookahead")
NEVER = 1e9  # [s] or [m]: finite stand-in for "never" / "infinite"


@dataclass(frozen=True)
class MissionConfig:
    """Static part of a mission (fixes shapes; a new value recompiles).

    Attributes:
        dwa: the DWA config (``dt``, samples; ``max_obstacles``: the nearest discs
            the robot sees).
        max_steps: scan length; trajectories are ``[max_steps + 1, 5]``.
        max_key_nodes: key-node slots (padding repeats the goal).
        turn_rate: [rad/s] ``|w|`` at or above which the robot counts as turning
            (``turns`` counts turn onsets and reversals of the turn direction).
        max_route_points: points of the resampled dense route (:func:`make_route`).
        max_discs: dynamic disc slots of a mission (its discs, padded).
        soft: command the softmax expectation of the admissible samples
            (:func:`jaxnav.control.dwa.soft_select`, ``MissionParams.temperature``)
            instead of the DWA's argmax: the loop is then differentiable in the
            weights (between its discrete events), for tuning.
        straight_through: with ``soft``, drive the argmax command and take the
            soft command's gradient (:func:`jaxnav.control.dwa.straight_through`):
            the trajectory is the hard DWA's.
        sensor: ``None``: the robot is given the map (``[planner] map =
            "known"``); else the shapes of its lidar and its own map (``"sensed"``,
            :mod:`jaxnav.sense`; :func:`sensor_config`).
        record: keep each step's trajectory row (figures, ``simulate``); a sweep,
            which keeps only the metrics, runs without them.
    """

    dwa: DWAConfig = field(default_factory=paper_config)
    max_steps: int = 1200
    max_key_nodes: int = 64
    turn_rate: float = 0.05
    max_route_points: int = 256
    soft: bool = False
    max_discs: int = 4
    straight_through: bool = False
    sensor: SensorConfig | None = None
    record: bool = True

    def __post_init__(self):
        if (
            self.max_steps < 1
            or self.max_key_nodes < 1
            or self.turn_rate < 0
            or self.max_route_points < 2
        ):
            raise ValueError(
                f"MissionConfig: need max_steps >= 1, max_key_nodes >= 1, "
                f"turn_rate >= 0 and max_route_points >= 2, got {self.max_steps}, "
                f"{self.max_key_nodes}, {self.turn_rate}, {self.max_route_points}"
            )


class DynamicObstacles(NamedTuple):
    """Dynamic discs of one mission, padded to ``cfg.max_discs`` slots."""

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
    temperature: Array  # soft selection (MissionConfig.soft): std units of E


class Aids(NamedTuple):
    """The planning aids of the closed loop (:mod:`jaxnav.mission.aids`): switches
    and settings as leaves, so a batch may mix them. All off is the paper's
    method as written (:func:`paper_aids`)."""

    guidance: Array  # int32 index into GUIDANCE
    lookahead: Array  # [m] arc length of the route look-ahead point at rest
    lookahead_time: Array  # [s] ... plus the distance at the current speed
    rotate: Array  # bool rotate in place when the heading error is large
    rotate_angle: Array  # [rad] ... larger than this
    backup: Array  # bool back up when stalled with no way forward (v_min < 0)
    backup_time: Array  # [s]
    wait: Array  # bool wait for a moving disc that crosses the way ahead
    max_wait: Array  # [s]
    evade: Array  # bool step aside from a moving disc on a collision course
    replan: Array  # bool ask the host for a new plan (stalled, blocked, periodic)
    replan_time: Array  # [s] no progress for this long: stalled
    replan_period: Array  # [s] also replan this often (NEVER: never)


class MissionSpec(NamedTuple):
    """Everything that defines one mission except the map and the weights."""

    start: State
    goal: Array  # [2] [m]
    keys: KeyNodes  # local targets after the start; the last valid one is the goal
    obstacles: DynamicObstacles
    robot: RobotParams
    params: MissionParams
    route: Route  # the dense global route (guidance, blocked-route checks)
    aids: Aids
    sensor: SensorParams  # the lidar (read only by a sensed MissionConfig)
    key: Array  # uint32[2] PRNG key of the sensor's noise and dropout


def make_obstacles(obstacles, n_slots: int) -> DynamicObstacles:
    """Pad :class:`~jaxnav.experiments.scenario.ObstacleSpec` items to ``n_slots``
    slots (padding: never active)."""
    if len(obstacles) > n_slots:
        raise ValueError(
            f"{len(obstacles)} dynamic obstacles do not fit max_discs={n_slots}"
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
    temperature=0.3,
) -> MissionParams:
    """:class:`MissionParams` as float32 NumPy scalars (infinities become NEVER)."""
    vals = (
        switch_radius,
        goal_tolerance,
        sensor_range,
        max_time,
        stuck_time,
        stuck_progress,
        temperature,
    )
    return MissionParams(*(np.float32(min(float(v), NEVER)) for v in vals))


def make_aids(
    guidance="lookahead",
    lookahead=1.5,
    lookahead_time=0.0,
    rotate=True,
    rotate_angle=1.0,
    backup=True,
    backup_time=1.0,
    wait=True,
    max_wait=10.0,
    evade=True,
    replan=True,
    replan_time=4.0,
    replan_period=np.inf,
) -> Aids:
    """:class:`Aids` as NumPy leaves (the defaults: every aid on).

    ``guidance`` is a name of :data:`GUIDANCE`; infinities become :data:`NEVER`.
    """
    if guidance not in GUIDANCE:
        raise ValueError(f"guidance must be one of {GUIDANCE}, got {guidance!r}")
    b, f = np.bool_, np.float32
    return Aids(
        guidance=np.int32(GUIDANCE.index(guidance)),
        lookahead=f(lookahead),
        lookahead_time=f(lookahead_time),
        rotate=b(rotate),
        rotate_angle=f(rotate_angle),
        backup=b(backup),
        backup_time=f(backup_time),
        wait=b(wait),
        max_wait=f(max_wait),
        evade=b(evade),
        replan=b(replan),
        replan_time=f(replan_time),
        replan_period=f(min(float(replan_period), NEVER)),
    )


def paper_aids() -> Aids:
    """Every aid off: the paper's closed loop as written."""
    return make_aids(
        "key", rotate=False, backup=False, wait=False, evade=False, replan=False
    )


def make_route(xy, max_points: int, spacing: float = 0.25) -> Route:
    """A :class:`~jaxnav.types.Route` of the polyline ``xy`` [m] ``[n, 2]``: points
    every ``spacing`` [m] along it (farther apart when ``max_points`` would not
    hold them), padded with the last point."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    arc = arc_lengths(xy)
    total = float(arc[-1])
    n = int(min(max_points, max(2, math.ceil(total / spacing) + 1))) if total else 1
    s = np.linspace(0.0, total, n)
    pts = np.stack([np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1])], -1)
    pad = max_points - n
    return Route(
        xy=np.concatenate([pts, np.repeat(pts[-1:], pad, 0)]).astype(np.float32),
        s=np.concatenate([s, np.full(pad, total)]).astype(np.float32),
        n_valid=np.int32(n),
    )


def make_spec(
    start,
    goal,
    targets,
    obstacles,
    robot,
    params,
    cfg,
    route=None,
    aids=None,
    sensor=None,
    key=None,
) -> MissionSpec:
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
        route: float ``[n, 2]`` the dense route [m] (default: start, then the
            targets).
        aids: :class:`Aids` (default: :func:`paper_aids`, all off).
        sensor: :class:`~jaxnav.types.SensorParams` (default:
            :data:`jaxnav.presets.SENSOR`).
        key: uint32[2] the sensor noise's PRNG key (default: zeros).
    """
    if route is None:
        route = np.concatenate([np.asarray(start, float).reshape(3)[None, :2], targets])
    return MissionSpec(
        start=State(
            pose=np.asarray(start, dtype=np.float32).reshape(3),
            vel=np.zeros(2, dtype=np.float32),
        ),
        goal=np.asarray(goal, dtype=np.float32).reshape(2),
        keys=pad_key_nodes(targets, cfg.max_key_nodes),
        obstacles=make_obstacles(obstacles, cfg.max_discs),
        robot=float32_leaves(robot),
        params=params,
        route=make_route(route, cfg.max_route_points),
        aids=paper_aids() if aids is None else aids,
        sensor=float32_leaves(SENSOR if sensor is None else sensor),
        key=np.zeros(2, np.uint32) if key is None else np.asarray(key, np.uint32),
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
    """``(MissionSpec, GlobalPlan)`` of a
    :class:`~jaxnav.experiments.scenario.Scenario`: its planner
    (:class:`~jaxnav.mission.planner.Planner`) plans once, here, on the NumPy side.
    A sensed robot (``planner.map == "sensed"``) has no map to plan on: its spec
    starts with the straight way to the goal, and its first plan is made from its
    first scan (:mod:`jaxnav.mission.replan`).
    """
    robot = scenario.robot
    planner = scenario.planner
    sensed = planner.map == "sensed"
    options = None if sensed else planner.astar_options(robot)
    plan = global_plan(scenario.grid, scenario.start[:2], scenario.goal, options)
    spec = make_spec(
        scenario.start,
        scenario.goal,
        plan.targets,
        scenario.obstacles,
        robot,
        scenario_params(scenario),
        cfg,
        route=plan.route,
        aids=planner.aids(),
        sensor=scenario.sensor.params,
        key=mission_key(scenario.sensor.seed, Path(scenario.source).stem),
    )
    return spec, plan


def config_for(scenario, base: MissionConfig | None = None) -> MissionConfig:
    """A :class:`MissionConfig` for a scenario: ``base`` (default: the DWA config of
    the scenario's robot preset) with the scenario planner's readings of the DWA,
    enough disc slots, and ``max(max_time / dt, base.max_steps)`` steps, so
    that scenarios of different lengths share one compiled scan (a mission still
    ends at its own ``max_time``, and the chunked runs stop when it has)."""
    base = base or MissionConfig(dwa=preset(scenario.robot_preset)[2])
    dwa = scenario.planner.dwa_config(base.dwa)
    discs = max(base.max_discs, len(scenario.obstacles))
    steps = max(int(np.ceil(scenario.max_time / dwa.dt - 1e-9)), base.max_steps)
    sensor = None
    if scenario.planner.map == "sensed":
        sensor = sensed_sizes(scenario.grid, scenario.sensor, scenario.robot,
                              scenario.planner, dwa, discs)[0]  # fmt: skip
    return replace(base, dwa=dwa, max_steps=steps, max_discs=discs, sensor=sensor)


CAP_MARGIN = 0.01  # [m] the local clearance's cap beyond what bilinear reads need


def sensor_config(
    sensors,
    beams: int,
    robots,
    planners,
    dwa: DWAConfig,
    cell: float,
    subdivision: int,
    max_discs: int,
) -> SensorConfig:
    """The static :class:`~jaxnav.types.SensorConfig` of a group of sensed missions
    that share their beam count, map resolution and field subdivision.

    The cast reaches the farthest distance a scan is used to (``min(range_max,
    max(mark_range, clear_range))``); the local window covers that and what the
    robot's obstacle terms read around it (the DWA's look-ahead ``v_max T`` and the
    route look-ahead point's reach ``lookahead + v_max lookahead_time``), plus the
    cap; the cap is :data:`CAP_MARGIN` beyond the largest radius + safety.

    Args:
        sensors: the missions' :class:`~jaxnav.types.SensorParams` (floats).
        beams: beams per scan.
        robots: their :class:`~jaxnav.types.RobotParams`.
        planners: their :class:`~jaxnav.mission.planner.Planner` (the route
            look-ahead).
        dwa: the group's DWA config (``predict_time``).
        cell: [m] the maps' resolution; subdivision: their fields' factor.
        max_discs: the missions' disc slots.
    """
    reach = max(min(s.range_max, max(s.mark_range, s.clear_range)) for s in sensors)
    spread = math.sqrt(2.0) * cell / subdivision  # [m] a field cell's diagonal
    cap = max(float(r.radius + r.safety) for r in robots) + spread + CAP_MARGIN
    look = max(float(r.v_max) * dwa.predict_time for r in robots)
    look = max([look] + [p.lookahead + float(r.v_max) * p.lookahead_time
                         for p, r in zip(planners, robots, strict=True)])  # fmt: skip
    half = max(reach, look) + cap
    return SensorConfig(
        beams=int(beams),
        steps=cells_crossed(reach, cell),
        cell=float(cell),
        subdivision=int(subdivision),
        window=2 * int(math.ceil(half / cell - 1e-9)) + 1,
        cap=cap,
        discs=max(1, min(max_discs, 2 * dwa.max_obstacles)),
        noisy=any(s.noise > 0 or s.dropout > 0 for s in sensors),
    )


def sensed_sizes(grid, sensor, robot, planner, dwa: DWAConfig, max_discs: int):
    """``(SensorConfig, map_cells, window_cells, local_cells)`` of one sensed
    mission on ``grid`` (:func:`sensor_config`; ``sensor`` a
    :class:`~jaxnav.experiments.scenario.SensorSpec`): for its memory estimate
    (:func:`jaxnav.memory.sensed_needs`)."""
    res = grid.resolution
    cfg = sensor_config([sensor.params], sensor.beams, [robot], [planner], dwa, res,
                        subdivision(grid.shape, res), max_discs)  # fmt: skip
    cells = max(grid.rows + 2, cfg.block) * max(grid.cols + 2, cfg.block)
    local = (cfg.block * cfg.subdivision) ** 2
    return cfg, cells, cfg.window**2, local


def mission_key(seed: int, name: str) -> np.ndarray:
    """uint32[2]: the PRNG key of a mission's sensor noise: from the ``[sensor]``
    seed and the scenario's name (so every weight setting and planner of a sweep
    sees the same noise on the same scenario, and the key does not depend on the
    batch)."""
    return np.array([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode())], np.uint32)


def stack_pytrees(items):
    """Stack same-structure pytrees of NumPy leaves (NamedTuples, tuples, lists,
    dicts; e.g. :class:`MissionSpec` or :class:`~jaxnav.types.Weights`) along a new
    leading axis: NumPy leaves ``[n, ...]``."""
    first = items[0]
    if isinstance(first, tuple) and hasattr(first, "_fields"):
        return type(first)(*(stack_pytrees(p) for p in zip(*items, strict=True)))
    if isinstance(first, tuple | list):
        return type(first)(stack_pytrees(p) for p in zip(*items, strict=True))
    if isinstance(first, dict):
        return {k: stack_pytrees([it[k] for it in items]) for k in first}
    return np.stack([np.asarray(a) for a in items])
