"""A finished mission on the Python side, and :func:`simulate`: plan and run one
scenario (``jaxnav simulate``), in chunks that stop once it is done and between
which it is replanned when it asks (:mod:`jaxnav.mission.replan`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from jaxnav.control.dwa import LOOP_COMPILER_OPTIONS
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.occupancy import make_occupancy
from jaxnav.mission import loop
from jaxnav.mission.aids import MODES
from jaxnav.mission.chunks import SENSED_CHUNK, run_chunks
from jaxnav.mission.loop import MissionMetrics
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import (
    FAILURES,
    REASONS,
    MissionConfig,
    config_for,
    scenario_spec,
)

__all__ = ["MissionResult", "to_numpy", "simulate"]


@dataclass(frozen=True, eq=False)
class MissionResult:
    """A finished mission on the Python side (NumPy arrays).

    Attributes:
        metrics: :class:`~jaxnav.mission.loop.MissionMetrics` of NumPy scalars.
        trajectory: f32 ``[steps + 1, 6]`` rows
            (:data:`~jaxnav.mission.loop.TRAJECTORY_COLUMNS`: ``x, y, theta, v, w``
            and the recovery mode), row 0 the start.
        targets: float ``[k, 2]`` local targets (key nodes after the start).
        plan: the :class:`~jaxnav.planning.astar.PlanResult`, or ``None``.
        obstacles: the scenario's obstacle specs.
        dt: [s] step.
        scenario: the :class:`~jaxnav.experiments.scenario.Scenario`, if any.
        route: float ``[n, 2]`` the dense route of the first plan [m] (a sensed
            robot's: made from its first scan).
        replans: ``(step, route [n, 2])`` of every replan.
        known: ``(step, uint8 [rows, cols])`` snapshots of a sensed robot's own map
            (:mod:`jaxnav.sense.mapping`; the ring and padding of its grid
            included), at the start and after each chunk; empty when the robot is
            given the map.
    """

    metrics: MissionMetrics  # of NumPy scalars
    trajectory: np.ndarray
    targets: np.ndarray
    plan: Any
    obstacles: tuple
    dt: float
    scenario: Any = None
    route: np.ndarray | None = None
    replans: tuple = ()
    known: tuple = ()

    @property
    def reason(self) -> str:
        return REASONS[int(self.metrics.reason)]

    @property
    def failure(self) -> str:
        """Why it failed (:data:`~jaxnav.mission.spec.FAILURES`; ``"none"``)."""
        return FAILURES[int(self.metrics.failure)]

    @property
    def modes(self) -> np.ndarray:
        """int ``[steps + 1]``: the recovery mode at each step
        (:data:`~jaxnav.mission.aids.MODES`)."""
        return self.trajectory[:, 5].astype(np.int64)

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
            "failure": self.failure,
            "recoveries": {
                "rotate": int(m.n_rotate),
                "backup": int(m.n_backup),
                "wait": int(m.n_wait),
                "evade": int(m.n_evade),
            },
            "replans": int(m.n_replans),
            "lookahead_steps": int(m.n_lookahead),
            "modes": list(MODES),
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


def to_numpy(tree):
    """A pytree of jax arrays as NumPy arrays."""
    return jax.tree.map(np.asarray, tree)


@functools.partial(
    jax.jit, static_argnames=("cfg", "n_steps"), compiler_options=LOOP_COMPILER_OPTIONS
)
def _advance(carry, spec, cmap, weights, cfg, n_steps, world):
    return loop.advance(carry, spec, cmap, weights, cfg, n_steps, world)


_init = jax.jit(
    loop.init_carry, static_argnames="cfg", compiler_options=LOOP_COMPILER_OPTIONS
)


def simulate(scenario, cfg: MissionConfig | None = None, chunk: int = 200):
    """Plan and run one :class:`~jaxnav.experiments.scenario.Scenario`.

    The scan runs ``chunk`` steps at a time and stops once the mission is done;
    between chunks the mission is replanned when it asks
    (:mod:`jaxnav.mission.replan`, its planner's ``replan`` aid). A sensed mission
    (``[planner] map = "sensed"``) runs in chunks of
    :data:`~jaxnav.mission.chunks.SENSED_CHUNK` steps, as its plans come from what
    it sees.

    Args:
        scenario: a validated scenario.
        cfg: base static config (default: the robot preset's); its DWA readings,
            step count and obstacle slots are set to fit the scenario
            (:func:`~jaxnav.mission.spec.config_for`).
        chunk: scan steps per compiled call.

    Raises:
        ValueError: the map has a route, but none wide enough for the robot disc
            (radius + safety) when the planner plans in its configuration space.
    """
    cfg = config_for(scenario, cfg)
    spec, plan = scenario_spec(scenario, cfg)
    if plan.plan is not None and plan.plan.reason == "too narrow":
        need = float(scenario.robot.radius + scenario.robot.safety)
        raise ValueError(
            f"{scenario.source}: no route from start {list(scenario.start[:2])} to "
            f"goal {list(scenario.goal)} is wide enough for this robot (radius + "
            f"safety = {need:g} m); a point robot would get through"
        )
    cmap = make_clearance_map(scenario.grid)
    weights = scenario.weight_params()
    replanner = Replanner.for_batch(
        [scenario.grid], [scenario.planner.astar_options(scenario.robot)], cfg
    )
    sensed = cfg.sensor is not None
    world = None
    if sensed:
        world = make_occupancy(scenario.grid, (cfg.sensor.block,) * 2)
        chunk = SENSED_CHUNK
    carry = _init(spec, cmap, cfg, world)
    first = np.asarray(loop.trajectory_row(carry))[None]
    known = [(0, carry.known)] if sensed else []

    def advance(c, sp):
        c, rows = _advance(c, sp, cmap, weights, cfg, chunk, world)
        if sensed:  # the robot's map after each chunk, for the figures
            known.append((len(known) * chunk, c.known))
        return c, rows

    carry, rows, _ = run_chunks(advance, carry, spec, cfg.max_steps, chunk, replanner)
    m = to_numpy(loop.metrics(carry, cfg))
    traj = np.concatenate([first, *rows], axis=0)
    steps = int(m.steps)
    events = [(step, route) for _, step, route in replanner.events]
    route = np.asarray(plan.route)
    if sensed and events and events[0][0] == 0:  # the first plan, from the first scan
        route = np.asarray(events.pop(0)[1])
    return MissionResult(
        metrics=m,
        trajectory=traj[: steps + 1],
        targets=np.asarray(plan.targets),
        plan=plan.plan,
        obstacles=tuple(scenario.obstacles),
        dt=cfg.dwa.dt,
        scenario=scenario,
        route=route,
        replans=tuple(events),
        known=tuple((min(k, steps), np.asarray(a)) for k, a in known),
    )
