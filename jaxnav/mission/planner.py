"""How a mission is planned and run: the global planner, its configuration space,
the planning aids of the loop and the DWA's readings of the evaluation, as one
frozen :class:`Planner` (the ``[planner]`` table of scenario files, one
``[[planners]]`` entry of study files).

Every aid can be switched off; :meth:`Planner.paper` switches all of them off and
takes jaxnav 0.1's readings of the DWA, which is the paper's method as written
(A* on the grid as it is, key nodes whose line of sight keeps the robot radius, the
DWA toward the key node, no recovery, no replanning). The defaults are the aids
that raise success (measured in the README):

* ``cspace``: A* and the key-node line of sight in the configuration space of the
  robot disc (radius + safety; :mod:`jaxnav.planning.costmap`), with a Nav2-style
  inflation cost (``inflation``, ``inflation_decay``, ``inflation_radius``);
* guidance, recovery and replanning (:class:`~jaxnav.mission.spec.Aids`);
* the DWA readings ``dist_turn``, ``admissibility`` and ``normalize``
  (:class:`~jaxnav.types.DWAConfig`).

NumPy only (no jax).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from jaxnav.mission.spec import GUIDANCE, Aids, make_aids
from jaxnav.planning.astar import WEIGHT_KINDS, AStarOptions, HeuristicWeight
from jaxnav.planning.costmap import Inflation
from jaxnav.planning.route import PLANNER_KINDS
from jaxnav.types import ADMISSIBILITY, NORMALIZATIONS, DWAConfig, RobotParams

__all__ = ["Planner", "PLANNER_FIELDS", "KNOWLEDGE"]

# Planner.map: the robot is given the map, or knows only what its lidar has seen
KNOWLEDGE = ("known", "sensed")


@dataclass(frozen=True)
class Planner:
    """The planner setup of a mission (hashable; see the module docstring).

    Attributes:
        kind: :data:`~jaxnav.planning.route.PLANNER_KINDS`.
        weight, lam: the improved A*'s heuristic weight family w(K) and parameter.
        prune: the improved A*'s 5-of-8 direction pruning.
        key_nodes: the improved A*'s line-of-sight key nodes.
        cspace: plan in the configuration space of radius + safety (else on the
            grid, with key nodes keeping the robot radius, as jaxnav 0.1).
        inflation, inflation_decay, inflation_radius: the inflation cost's weight,
            decay [1/m] and reach [m] (weight 0: off).
        guidance: :data:`~jaxnav.mission.spec.GUIDANCE`.
        lookahead: [m] arc length of the route look-ahead point at rest.
        lookahead_time: [s] ... plus the distance covered in this time at the
            current speed.
        rotate, rotate_angle: rotate in place beyond this heading error [rad].
        backup, backup_time: back up for this long [s] when stalled (v_min < 0).
        wait, max_wait: wait up to this long [s] for a crossing disc.
        evade: step aside from a disc on a collision course.
        replan, replan_time, replan_period: replan after this long without
            progress [s], when a disc blocks the route, and every period [s].
        normalize, admissibility, dist_turn, escape_buffer: the DWA's readings
            (:class:`~jaxnav.types.DWAConfig`).
        map: :data:`KNOWLEDGE`: ``"known"`` plans on and reads the true map;
            ``"sensed"`` starts with no map and reads only what the robot's lidar
            has seen (:mod:`jaxnav.sense`, the ``[sensor]`` table).
    """

    kind: str = "improved"
    weight: str = "exp"
    lam: float = 1.0
    prune: bool = True
    key_nodes: bool = True
    cspace: bool = True
    inflation: float = 3.0
    inflation_decay: float = 5.0
    inflation_radius: float = 1.0
    guidance: str = "lookahead"
    lookahead: float = 1.5
    lookahead_time: float = 1.0
    rotate: bool = True
    rotate_angle: float = 1.0
    backup: bool = True
    backup_time: float = 1.0
    wait: bool = True
    max_wait: float = 10.0
    evade: bool = True
    replan: bool = True
    replan_time: float = 4.0
    replan_period: float = math.inf
    normalize: str = "sum"
    admissibility: str = "horizon"
    dist_turn: float = math.pi / 2
    escape_buffer: bool = True
    map: str = "known"

    def __post_init__(self):
        choices = {
            "kind": PLANNER_KINDS,
            "weight": WEIGHT_KINDS,
            "guidance": GUIDANCE,
            "normalize": NORMALIZATIONS,
            "admissibility": ADMISSIBILITY,
            "map": KNOWLEDGE,
        }
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in choices:
                if v not in choices[f.name]:
                    raise ValueError(
                        f"Planner.{f.name} must be one of {choices[f.name]}, got {v!r}"
                    )
            elif f.type == "bool":
                if not isinstance(v, bool):
                    raise ValueError(f"Planner.{f.name} must be a bool, got {v!r}")
            elif not isinstance(v, int | float) or isinstance(v, bool) or v != v:
                raise ValueError(f"Planner.{f.name} must be a number, got {v!r}")
            elif v < 0 or (math.isinf(v) and f.name != "replan_period"):
                raise ValueError(f"Planner.{f.name} must be finite and >= 0, got {v!r}")

    @classmethod
    def paper(cls, kind: str = "improved", **changes) -> Planner:
        """The paper as written: every aid off, jaxnav 0.1's DWA readings."""
        off = dict(
            cspace=False,
            inflation=0.0,
            guidance="key",
            rotate=False,
            backup=False,
            lookahead_time=0.0,
            wait=False,
            evade=False,
            replan=False,
            normalize="sum",
            admissibility="horizon",
            dist_turn=0.0,
            escape_buffer=False,
        )
        return cls(kind=kind, **{**off, **changes})

    def astar_options(self, robot: RobotParams) -> AStarOptions | None:
        """The A* options for ``robot`` (``None`` for ``kind = "none"``)."""
        if self.kind == "none":
            return None
        clearance = float(robot.radius + robot.safety) if self.cspace else 0.0
        margin = None if self.cspace else float(robot.radius)
        inflation = Inflation(
            self.inflation if self.cspace else 0.0,
            self.inflation_decay,
            self.inflation_radius,
        )
        if self.kind == "traditional":
            return AStarOptions(clearance=clearance, inflation=inflation)
        return AStarOptions.improved(
            prune=self.prune,
            weight=HeuristicWeight(self.weight, self.lam),
            key_nodes=self.key_nodes,
            margin=margin,
            clearance=clearance,
            inflation=inflation,
        )

    def aids(self) -> Aids:
        """The loop's :class:`~jaxnav.mission.spec.Aids` (NumPy leaves)."""
        return make_aids(
            guidance=self.guidance,
            lookahead=self.lookahead,
            lookahead_time=self.lookahead_time,
            rotate=self.rotate,
            rotate_angle=self.rotate_angle,
            backup=self.backup,
            backup_time=self.backup_time,
            wait=self.wait,
            max_wait=self.max_wait,
            evade=self.evade,
            replan=self.replan and self.kind != "none",
            replan_time=self.replan_time,
            replan_period=self.replan_period,
        )

    def dwa_config(self, base: DWAConfig) -> DWAConfig:
        """``base`` with this planner's readings of the evaluation."""
        return replace(
            base,
            normalize=self.normalize,
            admissibility=self.admissibility,
            dist_turn=float(self.dist_turn),
            escape_buffer=self.escape_buffer,
        )

    def to_dict(self) -> dict:
        """Plain data (infinity as ``None``, for strict JSON). ``map`` is left out
        when it is ``"known"``, so that the records (and fingerprints) of the
        studies before the sensed mode stay as they were."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = None if isinstance(v, float) and math.isinf(v) else v
        if out["map"] == "known":
            del out["map"]
        return out


PLANNER_FIELDS = tuple(f.name for f in fields(Planner))
