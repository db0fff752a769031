"""Shared tuning cases: the room's episodes (the surrogate) and small closed-loop
missions in the room (one compile per function across the tune tests)."""

from __future__ import annotations

from dataclasses import replace

import jax
import numpy as np
import optax

from jaxnav.maps.clearance import make_clearance_map, stack_clearance_maps
from jaxnav.mission.planner import Planner
from jaxnav.mission.spec import MissionConfig, make_params, make_spec, stack_pytrees
from jaxnav.planning.route import global_plan
from jaxnav.presets import paper_robot
from jaxnav.tune.closed_loop import Group
from jaxnav.tune.surrogate import Episode, TuneConfig
from jaxnav.types import DWAConfig, State, Weights
from tests.helpers import room_scenario

DWA_CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=7)
CFG = TuneConfig(dwa=DWA_CFG, horizon=30)
GOAL = np.float32([15.5, 6.0])
OPT = optax.adam(0.1)


def episodes(poses) -> Episode:
    """Episodes from the poses toward GOAL, each starting at 0.3 m/s."""
    poses = np.asarray(poses, np.float32)
    b = len(poses)
    vel = np.tile(np.float32([0.3, 0.0]), (b, 1))
    return Episode(State(poses, vel), np.tile(GOAL, (b, 1)))


OPEN = episodes([[2.5, 3.0, 0.3], [3.0, 9.0, -0.4], [2.0, 6.0, 0.0], [4.0, 2.5, 0.8]])
# 0.55-0.6 m from a wall (0.15-0.2 m of gap for the robot's disc), some samples
# admissible: the collision penalty is active
NEAR_WALLS = episodes(
    [[1.6, 2.0, 0.0], [7.45, 3.0, 1.2], [16.4, 9.0, 1.57], [5.0, 1.6, 0.0]]
)
W0 = Weights(*np.float32([0.05, 0.6, 0.5, 0.1]))

# closed-loop missions: a small DWA (fast to compile), the aids on
LOOP_DWA = replace(Planner().dwa_config(DWA_CFG), predict_time=1.5)
LOOP_CFG = MissionConfig(
    dwa=LOOP_DWA, max_steps=60, max_key_nodes=8, max_route_points=64
)
PAPER_W = np.array([0.4, 0.1, 0.5, 0.2])
# a fast robot (1 m/s^2, 1 rad/s) so that 6 s hold a key-node switch
FAST = paper_robot()._replace(
    acc_v=np.float32(1.0),
    acc_w=np.float32(2.0),
    brake_v=np.float32(1.0),
    brake_w=np.float32(2.0),
    w_max=np.float32(1.0),
)
# a disc that pops up in front of the robot on its way past the block
POPUP = {"x": 11.5, "y": 8.6, "trigger": 3.0, "vx": -0.1}
STARTS = ((6.5, 9.0, 0.2), (7.0, 2.8, -0.2), (6.0, 8.0, 0.5))


def room_group(
    starts=STARTS, obstacles=(POPUP,), cfg=LOOP_CFG, robot=FAST, dtype=np.float32
) -> Group:
    """Missions across the room from ``starts`` (one Group, leaves of ``dtype``)."""
    planner = Planner()
    specs, cmaps, grids, opts = [], [], [], []
    for x, y, th in starts:
        sc = room_scenario(obstacles, x=x, y=y, theta=th)
        o = planner.astar_options(robot)
        gp = global_plan(sc.grid, (x, y), sc.goal, o)
        specs.append(
            make_spec(
                (x, y, th),
                sc.goal,
                gp.targets,
                sc.obstacles,
                robot,
                make_params(max_time=cfg.max_steps * cfg.dwa.dt),
                cfg,
                route=gp.route,
                aids=planner.aids(),
            )
        )
        cmaps.append(make_clearance_map(sc.grid))
        grids.append(sc.grid)
        opts.append(o)
    group = Group(
        stack_pytrees(specs),
        stack_clearance_maps(cmaps),
        cfg,
        tuple(grids),
        tuple(opts),
        tuple(range(len(starts))),
    )
    return as_dtype(group, dtype)


def as_dtype(group: Group, dtype) -> Group:
    def cast(a):
        a = np.asarray(a)
        return a.astype(dtype) if np.issubdtype(a.dtype, np.floating) else a

    return replace(
        group,
        specs=jax.tree.map(cast, group.specs),
        cmaps=jax.tree.map(cast, group.cmaps),
    )


def weights_rows(w, n, dtype=np.float32) -> Weights:
    """Weights with leaves [n] (the same row for each mission)."""
    w = np.broadcast_to(np.asarray(w, dtype), (n, 4))
    return Weights(*w.T.copy())
