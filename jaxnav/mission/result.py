"""A finished mission on the Python side, and :func:`simulate`: plan and run one
scenario (``jaxnav simulate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from jaxnav.maps.clearance import make_clearance_map
from jaxnav.mission.loop import MissionMetrics, run_mission
from jaxnav.mission.spec import REASONS, MissionConfig, config_for, scenario_spec

__all__ = ["MissionResult", "to_numpy", "simulate"]


@dataclass(frozen=True, eq=False)
class MissionResult:
    """A finished mission on the Python side (NumPy arrays).

    Attributes:
        metrics: :class:`~jaxnav.mission.loop.MissionMetrics` of NumPy scalars.
        trajectory: f32 ``[steps + 1, 5]`` ``[x, y, theta, v, w]``, row 0 the start.
        targets: float ``[k, 2]`` local targets (key nodes after the start).
        plan: the :class:`~jaxnav.planning.astar.PlanResult`, or ``None``.
        obstacles: the scenario's obstacle specs.
        dt: [s] step.
        scenario: the :class:`~jaxnav.experiments.scenario.Scenario`, if any.
    """

    metrics: MissionMetrics  # of NumPy scalars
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


def to_numpy(tree):
    """A pytree of jax arrays as NumPy arrays."""
    return jax.tree.map(np.asarray, tree)


def simulate(scenario, cfg: MissionConfig | None = None) -> MissionResult:
    """Plan and run one :class:`~jaxnav.experiments.scenario.Scenario`.

    Args:
        scenario: a validated scenario.
        cfg: base static config; its step count and obstacle slots are raised to
            fit the scenario (:func:`~jaxnav.mission.spec.config_for`).
    """
    cfg = config_for(scenario, cfg)
    spec, plan, targets = scenario_spec(scenario, cfg)
    cmap = make_clearance_map(scenario.grid)
    m, traj = to_numpy(run_mission(spec, cmap, scenario.weight_params(), cfg))
    steps = int(m.steps)
    return MissionResult(
        metrics=m,
        trajectory=traj[: steps + 1],
        targets=np.asarray(targets),
        plan=plan,
        obstacles=tuple(scenario.obstacles),
        dt=cfg.dwa.dt,
        scenario=scenario,
    )
