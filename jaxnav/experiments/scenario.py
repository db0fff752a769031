"""TOML scenario files -> validated frozen dataclasses.

A scenario is one mission: a map, a start pose, a goal, a robot, evaluation weights, a
global planner and a list of dynamic obstacles. The contract (every key is checked;
unknown keys are errors)::

    [map]                 # exactly one of file / rows
    file = "room.map"     # MovingAI .map, ROS .yaml, .npy, .txt, .png, relative to
                          # the scenario file, or a built-in map name
    rows = ["..@.", "...."]   # inline rows: '.' free, '@' blocked (MovingAI
                              # characters), first row at y = 0
    resolution = 1.0      # [m/cell], default 1.0 (a ROS yaml carries its own)

    [start]               # x, y [m] required; theta [rad] default 0
    [goal]                # x, y [m] required

    [robot]               # preset = "paper" (default) or "jackal" + any
                          # RobotParams field (v_min, v_max, w_max, acc_v, acc_w,
                          # brake_v, brake_w, radius, safety, clearance_cap)
    [weights]             # heading, velocity, clearance, smooth; missing: preset's

    [planner]
    global = "improved"   # "traditional" | "improved" | "none" (default "improved")
    switch_radius = 1.0   # [m] advance to the next key node within this distance
    goal_tolerance = 1.0  # [m] success when the robot centre is this close to the goal
    sensor_range = inf    # [m] the DWA sees dynamic obstacles within this range
    max_time = 120.0      # [s] mission time limit (timeout); steps = max_time / dt
    stuck_time = 20.0     # [s] window for the "stuck" check
    stuck_progress = 0.1  # [m] least progress toward the goal over that window
    paper = false         # true: the paper as written, every aid below off
    # the aids (jaxnav.mission.planner.Planner; defaults: on), e.g.
    cspace = true         # A* and line of sight in the robot disc's C-space
    inflation = 3.0       # Nav2-style inflation cost weight (0: off); also
                          # inflation_decay [1/m], inflation_radius [m]
    guidance = "lookahead"   # "key" | "fallback" | "lookahead"; lookahead [m]
    rotate = true         # rotate_angle [rad]; backup, backup_time [s];
    wait = true           # max_wait [s]; evade; replan, replan_time [s],
                          # replan_period [s]
    dist_turn = 1.5708    # the DWA's readings: dist_turn [rad], admissibility
                          # ("horizon" | "braking"), normalize ("sum" |
                          # "minmax" | "fixed")

    map = "known"         # "known": the robot is given the map; "sensed": it
                          # knows only what its lidar has seen ([sensor])

    [sensor]              # the 2-D lidar (jaxnav.sense; defaults: the Jackal's
    beams = 720           #   Hokuyo UST-10 and BARN's costmap ranges)
    fov = 4.712389        # [rad] centred on the heading (<= 2 pi)
    range_min = 0.1       # [m] nearer returns read -inf (REP 117)
    range_max = 30.0      # [m] no return within it reads +inf
    rate = 10.0           # [Hz] scans per second, at most 1 / dt (default: every
                          #   step); rounded to whole steps
    noise = 0.0           # [m] Gaussian sigma of each range
    dropout = 0.0         # probability that a beam returns nothing
    mark_range = 2.5      # [m] a return within this marks its cell occupied
    clear_range = 3.0     # [m] a beam clears the cells it passes up to this
    seed = 0              # the noise's seed (with the scenario's name)

    [[obstacles]]         # dynamic discs, unknown to the global planner
    x = 7.5               # [m] position at the time it appears (required)
    y = 7.0               # [m] (required)
    radius = 0.3          # [m] default 0.3 (the paper's obstacle radius)
    vx = 0.0              # [m/s] constant velocity once active, default 0
    vy = 0.0
    appear_at = 0.0       # [s] pops up at this time (default 0, or never when a
                          #     trigger is given) ...
    trigger = 2.0         # [m] ... or when the robot centre comes within this
                          #     distance of (x, y) (default: never)

An obstacle is active from the first step at which ``t >= appear_at`` or the robot is
within ``trigger`` of it, and then stays active, moving at (vx, vy) from (x, y).

Every number has a range (``_ROBOT_RANGES``, ``_PLANNER_RANGES``,
``_OBSTACLE_RANGES``; a robot field without a row must be finite): positions, angles,
limits and weights are finite (``sensor_range``, ``stuck_time``, ``appear_at`` and
``trigger`` may be ``inf``), ``max_time`` lies in [dt, 10^6 dt], ``map.resolution`` in
[0.001, 100] m/cell, at most 10,000 obstacles; the start's robot disc may not overlap
a blocked cell or the map border.

Coordinates are world metres in the map's convention (:mod:`jaxnav.maps.grid`).
Every error is a :class:`~jaxnav.experiments.config.ScenarioError` naming the file,
the key (``obstacles[2].vx``) and the value. Parsing imports no jax.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from jaxnav import memory, presets
from jaxnav.experiments.config import (
    FINITE,
    MAX_OBSTACLES,
    MAX_STEPS,
    Range,
    ScenarioError,
    Validator,
    read_toml,
)
from jaxnav.maps import grid as gridmod
from jaxnav.maps.builtin import load_map
from jaxnav.maps.clearance import field_shape
from jaxnav.maps.formats import rows_to_grid
from jaxnav.mission.planner import PLANNER_FIELDS, Planner
from jaxnav.mission.spec import sensed_sizes
from jaxnav.planning.route import PLANNER_KINDS
from jaxnav.types import RobotParams, SensorParams, Weights, float32_leaves

__all__ = [
    "ScenarioError",
    "ObstacleSpec",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "ROBOT_FIELDS",
    "WEIGHT_FIELDS",
    "BUILTIN_SCENARIOS",
    "scenario_needs",
    "parse_planner",
    "AID_KEYS",
    "SensorSpec",
    "SENSOR_KEYS",
    "parse_sensor",
]

ROBOT_FIELDS = RobotParams._fields
WEIGHT_FIELDS = Weights._fields
BUILTIN_SCENARIOS = Path(__file__).parent.parent / "scenarios"  # jaxnav/scenarios

_SECTIONS = (
    "map", "start", "goal", "robot", "weights", "planner", "sensor", "obstacles"
)  # fmt: skip
_PLANNER_DEFAULTS = {
    "global": "improved",
    "switch_radius": 1.0,
    "goal_tolerance": 1.0,
    "sensor_range": math.inf,
    "max_time": 120.0,
    "stuck_time": 20.0,
    "stuck_progress": 0.1,
}
_OBSTACLE_KEYS = ("x", "y", "radius", "vx", "vy", "appear_at", "trigger")
# the range each number must lie in (table-driven: a new key is one row; a robot
# field without a row must be finite; planner.max_time: _time_range)
_POSITIVE = Range(0.0, 1e6, lo_open=True)
_ROBOT_RANGES = {
    "v_min": Range(-100.0, 100.0),
    "v_max": Range(0.0, 100.0, lo_open=True),
    "w_max": Range(0.0, 100.0, lo_open=True),
    "acc_v": Range(0.0, 1e3, lo_open=True),
    "acc_w": Range(0.0, 1e3, lo_open=True),
    "brake_v": Range(0.0, 1e3, lo_open=True),
    "brake_w": Range(0.0, 1e3, lo_open=True),
    "radius": Range(0.0, 100.0, lo_open=True),
    "safety": Range(0.0, 100.0),
    "clearance_cap": Range(0.0, 1e3, lo_open=True),
}
WEIGHT_RANGE = Range(0.0, 1e6)  # the DWA scores in float32: far from its overflow
_PLANNER_RANGES = {
    "switch_radius": _POSITIVE,
    "goal_tolerance": _POSITIVE,
    "sensor_range": Range(0.0, math.inf, lo_open=True),  # inf: sees every disc
    "stuck_time": Range(0.0, math.inf, lo_open=True),  # inf: never stuck
    "stuck_progress": _POSITIVE,
}
_OBSTACLE_RANGES = {
    "x": FINITE,
    "y": FINITE,
    "radius": Range(0.0, 1e4, lo_open=True),
    "vx": Range(-1e3, 1e3),
    "vy": Range(-1e3, 1e3),
    "appear_at": Range(0.0, math.inf),  # inf: only by trigger
    "trigger": Range(0.0, math.inf, lo_open=True),  # inf: never by distance
}
# [planner] keys that set Planner fields ("global" sets its kind)
AID_KEYS = ("paper",) + tuple(f for f in PLANNER_FIELDS if f != "kind")
_ROBOTS = {
    "paper": presets.PAPER_ROBOT,
    "jackal": presets.JACKAL_ROBOT,
    "jackal_fast": presets.JACKAL_FAST_ROBOT,
}
SENSOR_KEYS = (
    "beams", "fov", "range_min", "range_max", "rate", "noise", "dropout",
    "mark_range", "clear_range", "seed",
)  # fmt: skip
MAX_BEAMS = 16384
_SENSOR_RANGES = {
    "fov": Range(0.0, 2.0 * math.pi + 1e-6, lo_open=True),
    "range_min": Range(0.0, 1e4),
    "range_max": Range(0.0, 1e4, lo_open=True),
    "noise": Range(0.0, 100.0),
    "dropout": Range(0.0, 1.0),
    "mark_range": Range(0.0, 1e4, lo_open=True),
    "clear_range": Range(0.0, 1e4, lo_open=True),
}


@dataclass(frozen=True)
class SensorSpec:
    """A resolved ``[sensor]`` table (NumPy side): the beam count, the lidar's
    :class:`~jaxnav.types.SensorParams` as floats, and the noise's seed."""

    beams: int = presets.SENSOR_BEAMS
    params: SensorParams = presets.SENSOR
    seed: int = 0

    def to_dict(self) -> dict:
        return {"beams": self.beams, **self.params._asdict(), "seed": self.seed}


def parse_sensor(ctx: Validator, t, where: str, dt: float) -> SensorSpec:
    """A :class:`SensorSpec` from a ``[sensor]`` table (``where`` names it in
    errors; ``dt`` [s] bounds ``rate``). Missing keys take the values of
    :data:`jaxnav.presets.SENSOR` (a scan at every step)."""
    ctx.table(t, where, SENSOR_KEYS)
    base = presets.SENSOR
    beams = ctx.integer(t, f"{where}.beams", presets.SENSOR_BEAMS, lo=1, hi=MAX_BEAMS)
    values = {
        k: ctx.number(t, where, k, getattr(base, k), r)
        for k, r in _SENSOR_RANGES.items()
    }
    if values["range_min"] >= values["range_max"]:
        ctx.fail(f"{where}.range_min", values["range_min"],
                 f"must be < range_max = {values['range_max']:g}")  # fmt: skip
    period = base.period
    if "rate" in t:
        rate = ctx.number(t, where, "rate", within=Range(0.0, 1e6, lo_open=True))
        if rate > 1.0 / dt + 1e-9:
            why = f"must be <= 1 / dt = {1.0 / dt:g} Hz (one scan a step)"
            ctx.fail(f"{where}.rate", t["rate"], why)
        period = 1.0 / rate
    seed = ctx.integer(t, f"{where}.seed", 0, lo=0, hi=2**32 - 1)
    return SensorSpec(beams, SensorParams(**values, period=period), seed)


@dataclass(frozen=True)
class ObstacleSpec:
    """One dynamic disc obstacle (world metres, seconds)."""

    x: float
    y: float
    radius: float = presets.PAPER_OBSTACLE_RADIUS
    vx: float = 0.0
    vy: float = 0.0
    appear_at: float = 0.0  # [s] active from this time (inf: only by trigger)
    trigger: float = math.inf  # [m] or once the robot is this close


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario. ``robot`` and ``weights`` hold plain floats."""

    source: str
    grid: gridmod.GridMap
    map_ref: str  # the map file / built-in name, or "<rows>"
    start: tuple[float, float, float]  # x [m], y [m], theta [rad]
    goal: tuple[float, float]  # [m]
    robot_preset: str
    robot: RobotParams  # floats
    weights: Weights  # floats
    planner: Planner  # the global planner and the aids
    switch_radius: float
    goal_tolerance: float
    sensor_range: float
    max_time: float
    stuck_time: float
    stuck_progress: float
    obstacles: tuple[ObstacleSpec, ...]
    sensor: SensorSpec = SensorSpec()

    def robot_params(self) -> RobotParams:
        """The robot limits as float32 NumPy scalars (pytree leaves)."""
        return float32_leaves(self.robot)

    def weight_params(self) -> Weights:
        """The weights as float32 NumPy scalars (pytree leaves)."""
        return float32_leaves(self.weights)

    def to_dict(self) -> dict:
        """The resolved scenario as plain data (for reports)."""
        return {
            "source": self.source,
            "map": self.map_ref,
            "map_shape": list(self.grid.shape),
            "resolution": self.grid.resolution,
            "start": list(self.start),
            "goal": list(self.goal),
            "robot_preset": self.robot_preset,
            "robot": dict(zip(ROBOT_FIELDS, map(float, self.robot), strict=True)),
            "weights": dict(zip(WEIGHT_FIELDS, map(float, self.weights), strict=True)),
            "planner": self.planner.to_dict(),
            "switch_radius": self.switch_radius,
            "goal_tolerance": self.goal_tolerance,
            "sensor_range": self.sensor_range,
            "max_time": self.max_time,
            "stuck_time": self.stuck_time,
            "stuck_progress": self.stuck_progress,
            "obstacles": [o.__dict__.copy() for o in self.obstacles],
            # only a sensed robot reads it (and records before it stay the same)
            **({"sensor": self.sensor.to_dict()} if self.planner.map == "sensed"
               else {}),  # fmt: skip
        }


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file (map paths relative to it).

    A bare name without a directory that is not a file is looked up among the
    built-in scenarios shipped in ``jaxnav/scenarios`` (``"fig10"`` or
    ``"fig10.toml"``).
    """
    path = Path(path)
    if not path.is_file():
        builtin = BUILTIN_SCENARIOS / path.name
        if builtin.suffix != ".toml":
            builtin = builtin.with_suffix(".toml")
        if path.parent == Path(".") and builtin.is_file():
            path = builtin
        else:
            raise ScenarioError(f"{path}: scenario file not found")
    _, data = read_toml(path, "scenario")
    return parse_scenario(data, source=str(path), base_dir=path.parent)


def parse_scenario(data: dict, source: str = "<dict>", base_dir=None) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML).

    Args:
        data: the parsed TOML table.
        source: name used in error messages (the file path).
        base_dir: directory map files are relative to (default: current directory).
    """
    ctx = Validator(source)
    ctx.table(data, "", _SECTIONS)
    grid, map_ref = _parse_map(ctx, data.get("map"), base_dir)

    start_t = ctx.section(data, "start", required=True)
    ctx.table(start_t, "start", ("x", "y", "theta"))
    start = (
        ctx.number(start_t, "start", "x", within=FINITE),
        ctx.number(start_t, "start", "y", within=FINITE),
        ctx.number(start_t, "start", "theta", 0.0, FINITE),
    )
    goal_t = ctx.section(data, "goal", required=True)
    ctx.table(goal_t, "goal", ("x", "y"))
    goal = tuple(ctx.number(goal_t, "goal", k, within=FINITE) for k in ("x", "y"))

    robot_t = ctx.section(data, "robot")
    ctx.table(robot_t, "robot", ("preset", *ROBOT_FIELDS))
    preset = robot_t.get("preset", "paper")
    if not isinstance(preset, str) or preset not in _ROBOTS:  # (a list: unhashable)
        known = list(_ROBOTS)
        ctx.fail("robot.preset", preset, f"unknown robot preset (known: {known})")
    base = _ROBOTS[preset]
    robot = RobotParams(
        *(
            ctx.number(
                robot_t, "robot", f, getattr(base, f), _ROBOT_RANGES.get(f, FINITE)
            )
            for f in ROBOT_FIELDS
        )
    )
    if robot.v_min > robot.v_max:
        ctx.fail("robot.v_min", robot.v_min, f"must be <= v_max = {robot.v_max}")

    weights_t = ctx.section(data, "weights")
    ctx.table(weights_t, "weights", WEIGHT_FIELDS)
    base_w = presets.paper_weights()
    weights = Weights(
        *(
            ctx.number(weights_t, "weights", f, getattr(base_w, f), WEIGHT_RANGE)
            for f in WEIGHT_FIELDS
        )
    )

    planner_t = ctx.section(data, "planner")
    ctx.table(planner_t, "planner", (*_PLANNER_DEFAULTS, *AID_KEYS))
    kind = planner_t.get("global", _PLANNER_DEFAULTS["global"])
    if kind not in PLANNER_KINDS:
        ctx.fail("planner.global", kind, f"must be one of {PLANNER_KINDS}")
    aid_t = {k: v for k, v in planner_t.items() if k in AID_KEYS}
    planner = parse_planner(ctx, aid_t, "planner", kind)
    ranges = {**_PLANNER_RANGES, "max_time": _time_range(preset)}
    opts = {
        k: ctx.number(planner_t, "planner", k, d, ranges.get(k, _POSITIVE))
        for k, d in _PLANNER_DEFAULTS.items()
        if k != "global"
    }

    dt = presets.preset(preset)[2].dt
    sensor = parse_sensor(ctx, ctx.section(data, "sensor"), "sensor", dt)
    obstacles = _parse_obstacles(ctx, data.get("obstacles", []))
    _check_point(ctx, grid, "start", start[:2], robot.radius, obstacles, True)
    _check_point(ctx, grid, "goal", goal, robot.radius, obstacles, False)
    return Scenario(
        source=source,
        grid=grid,
        map_ref=map_ref,
        start=start,
        goal=goal,
        robot_preset=preset,
        robot=robot,
        weights=weights,
        planner=planner,
        obstacles=obstacles,
        sensor=sensor,
        **opts,
    )


def parse_planner(ctx: Validator, t: dict, where: str, kind: str) -> Planner:
    """A :class:`~jaxnav.mission.planner.Planner` of ``kind`` from the aid keys in
    ``t`` (``paper = true`` first switches every aid off; the keys then given
    override). Errors name ``<where>.<key>`` and the value."""
    paper = t.get("paper", False)
    if not isinstance(paper, bool):
        ctx.fail(f"{where}.paper", paper, "must be true or false")
    base = Planner.paper(kind) if paper else Planner(kind=kind)
    changes = {}
    for key, value in t.items():
        if key == "paper":
            continue
        default = getattr(base, key)
        full = f"{where}.{key}"
        if isinstance(default, bool):
            if not isinstance(value, bool):
                ctx.fail(full, value, "must be true or false")
        elif isinstance(default, str):
            if not isinstance(value, str):
                ctx.fail(full, value, "must be a string")
        else:
            value = ctx.number(t, where, key)
        changes[key] = value
    try:
        return replace(base, **changes)
    except ValueError as exc:  # a choice or range the Planner refuses
        key = next((k for k in changes if f"Planner.{k} " in str(exc)), "")
        ctx.fail(f"{where}.{key}" if key else where, changes.get(key, t), str(exc))


def scenario_needs(scenario: Scenario) -> list[memory.Need]:
    """The parts of the peak memory of simulating one scenario
    (:mod:`jaxnav.memory`: its map, the clearance field, planning, the trajectory),
    each naming the key that causes it."""
    grid = scenario.grid
    rows, cols = field_shape(grid)
    key = "map.rows" if scenario.map_ref == "<rows>" else "map.file"
    where = (
        f"{scenario.source}: {key} = {scenario.map_ref!r} "
        f"({grid.cols} x {grid.rows} cells)"
    )
    dt = presets.preset(scenario.robot_preset)[2].dt
    steps = math.ceil(scenario.max_time / dt - 1e-9)
    needs = memory.map_needs(grid.rows * grid.cols, rows * cols, where) + (
        memory.batch_needs(
            1,
            steps,
            rows * cols,
            1,
            f"{scenario.source}: one mission",
            f"{scenario.source}: planner.max_time = {scenario.max_time!r}",
            where,
        )
    )
    if scenario.planner.map == "sensed":
        dwa = scenario.planner.dwa_config(presets.preset(scenario.robot_preset)[2])
        _, cells, window, local = sensed_sizes(
            grid, scenario.sensor, scenario.robot, scenario.planner, dwa,
            max(4, len(scenario.obstacles)),
        )  # fmt: skip
        cause = (f"{scenario.source}: planner.map = 'sensed' (sensor.beams = "
                 f"{scenario.sensor.beams}; {where})")  # fmt: skip
        needs += memory.sensed_needs(1, cells, window, local, scenario.sensor.beams,
                                     cause)  # fmt: skip
    return needs


def _time_range(robot_preset: str) -> Range:
    """``planner.max_time`` [s]: at least one step, at most :data:`MAX_STEPS`."""
    dt = presets.preset(robot_preset)[2].dt
    return Range(dt, MAX_STEPS * dt)


def _parse_map(ctx: Validator, t, base_dir):
    if t is None:
        raise ScenarioError(f"{ctx.source}: [map] section is missing")
    ctx.table(t, "map", ("file", "rows", "resolution"))
    if ("file" in t) == ("rows" in t):
        ctx.fail("map", sorted(t), "give exactly one of 'file' or 'rows'")
    res = ctx.number(t, "map", "resolution", 1.0, Range(*gridmod.RESOLUTION_RANGE))
    if "rows" in t:
        rows = t["rows"]
        if not (isinstance(rows, list) and rows and _all_str(rows)):
            ctx.fail("map.rows", rows, "must be a non-empty list of strings")
        try:
            grid = rows_to_grid(rows, res, name=f"{ctx.source} map.rows")
        except ValueError as exc:
            ctx.fail("map.rows", rows, str(exc))
        return grid, "<rows>"
    ref = t["file"]
    if not isinstance(ref, str) or not ref:
        ctx.fail("map.file", ref, "must be a non-empty string")
    path = Path(base_dir or ".") / ref
    target = str(path) if path.exists() else ref  # else: a built-in map name
    try:
        grid = load_map(target)
    except (ValueError, OSError) as exc:
        ctx.fail("map.file", ref, f"cannot load map: {exc}")
    if "resolution" in t and not str(target).endswith((".yaml", ".yml")):
        grid = gridmod.GridMap(grid.occupied, res, grid.origin, grid.y_down, grid.name)
    return grid, ref


def _all_str(items) -> bool:
    return all(isinstance(r, str) for r in items)


def _parse_obstacles(ctx: Validator, items) -> tuple[ObstacleSpec, ...]:
    if not isinstance(items, list):
        ctx.fail("obstacles", items, "must be an array of tables [[obstacles]]")
    if len(items) > MAX_OBSTACLES:
        raise ScenarioError(
            f"{ctx.source}: obstacles: {len(items):,} [[obstacles]] tables, more "
            f"than the {MAX_OBSTACLES:,} a scenario may have"
        )
    defaults = {"radius": presets.PAPER_OBSTACLE_RADIUS, "vx": 0.0, "vy": 0.0}
    out = []
    for i, t in enumerate(items):
        name = f"obstacles[{i}]"
        ctx.table(t, name, _OBSTACLE_KEYS)
        values = {
            k: ctx.number(t, name, k, defaults.get(k, math.inf), _OBSTACLE_RANGES[k])
            for k in _OBSTACLE_KEYS
            if k in t or k in defaults
        }
        for k in ("x", "y"):
            if k not in values:
                raise ScenarioError(f"{ctx.source}: {name}.{k} is required")
        if "appear_at" not in values:  # at t = 0, or only by its trigger if any
            trigger = values.get("trigger", math.inf)
            values["appear_at"] = math.inf if math.isfinite(trigger) else 0.0
        out.append(ObstacleSpec(**values))
    return tuple(out)


def _check_point(ctx, grid, name, xy, radius, obstacles, is_start):
    cell = gridmod.world_to_cell(grid, np.asarray(xy))
    if not gridmod.in_bounds(grid, cell):
        x0, x1, y0, y1 = grid.extent
        ctx.fail(name, list(xy), f"outside the map [{x0}, {x1}) x [{y0}, {y1})")
    if not gridmod.is_free(grid, cell):
        ctx.fail(name, list(xy), f"inside a blocked cell (row, col) = {tuple(cell)}")
    if is_start and gridmod.clearance_at(grid, xy, radius) < radius:
        ctx.fail(
            name,
            list(xy),
            f"the robot disc (radius {radius:g} m) overlaps a blocked cell or the "
            "map border",
        )
    for i, o in enumerate(obstacles):
        # the robot's start disc may not overlap an obstacle active at t = 0; the
        # goal may not lie inside a disc that never moves (it could never be reached)
        d = math.hypot(xy[0] - o.x, xy[1] - o.y)
        if is_start:
            triggered = math.isfinite(o.trigger) and d <= o.trigger
            bad = d < o.radius + radius and (o.appear_at == 0 or triggered)
        else:
            bad = d < o.radius and o.vx == 0 and o.vy == 0
        if bad:
            ctx.fail(
                name, list(xy), f"inside obstacles[{i}] at ({o.x}, {o.y}) r={o.radius}"
            )
