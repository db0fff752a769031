"""Closed-loop throughput: robot-steps per second of whole batched missions.

1024 missions (improved-A* key nodes + DWA, 4 dynamic obstacles each) on one 45x45
map at the paper window (N = 63 samples, T = 30 rollout steps), vmapped and scanned
in one compiled call (``jaxnav.batch.simulate_missions``). One robot-step is one
closed-loop step of one mission: obstacle update, one full DWA step, motion and
event checks. Beside it, in the same run, the bare DWA step at the same batch
(``jaxnav.batch.select_controls_flat``).

Usage: python studies/bench/mission.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import batch, presets
from jaxnav.experiments.scenario import ObstacleSpec
from jaxnav.maps.builtin import builtin_map
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.grid import cell_to_world
from jaxnav.maps.random import random_map
from jaxnav.mission.spec import MissionConfig, make_params, make_spec, stack_pytrees
from jaxnav.planning.route import global_plan
from jaxnav.types import Obstacles, State


def _map():
    try:
        return builtin_map("paper_45x45")
    except ValueError:
        return random_map(45, 45, 0.2, seed=0)


def make_specs(grid, n, cfg, seed=0):
    """``n`` seeded missions: random free start/goal, key nodes, 4 obstacles."""
    rng = np.random.default_rng(seed)
    free = np.argwhere(~grid.occupied)
    robot = presets.paper_robot()
    params = make_params(max_time=1e6, stuck_time=1e6)  # run every step
    specs = []
    while len(specs) < n:
        a, b = free[rng.choice(len(free), 2, replace=False)]
        start, goal = cell_to_world(grid, a), cell_to_world(grid, b)
        targets, plan = global_plan(grid, start, goal, "improved", 0.2)
        if plan is None or not plan.success or len(targets) > cfg.max_key_nodes:
            continue
        path = plan.xy
        obs = []
        for _ in range(4):
            x, y = path[rng.integers(len(path))] + rng.normal(0, 0.3, 2)
            vx, vy = rng.normal(0, 0.2, 2)
            obs.append(ObstacleSpec(x, y, 0.3, vx, vy, rng.uniform(0, 20)))
        theta = rng.uniform(-np.pi, np.pi)
        specs.append(make_spec((*start, theta), goal, targets, obs, robot, params, cfg))
    return stack_pytrees(specs)


def _time(fn, repeats):
    jax.block_until_ready(fn())  # compile + warm up
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps, one batch")
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    args = ap.parse_args()
    steps = 50 if args.quick else 200
    batches = (1024,) if args.quick else (64, 1024)
    repeats = 1 if args.quick else 2
    grid = _map()
    cmap = make_clearance_map(grid)
    cfg = MissionConfig(max_steps=steps, max_key_nodes=32)
    weights1 = presets.paper_weights()
    rows = []
    for b in batches:
        specs = make_specs(grid, b, cfg)
        weights = jax.tree.map(lambda a: jnp.reshape(a, (1,)), weights1)
        specs_j = jax.tree.map(jnp.asarray, specs)

        def run_missions(s=specs_j, w=weights):
            return batch.simulate_missions(s, cmap, w, cfg)

        secs = _time(run_missions, repeats)
        # the bare DWA step at the same batch, same map, 4 active discs
        states = State(jnp.asarray(specs.start.pose), jnp.zeros((b, 2)) + 0.5)
        obs = Obstacles(
            xy=jnp.asarray(specs.obstacles.xy),
            vel=jnp.asarray(specs.obstacles.vel),
            radius=jnp.asarray(specs.obstacles.radius),
            active=jnp.ones((b, 4), bool),
        )
        targets = jnp.asarray(specs.keys.xy[:, 0])
        wflat = jax.tree.map(lambda a, b=b: jnp.full((b,), a), weights1)
        robot = presets.paper_robot()
        n_dwa = 20

        def dwa_steps(
            states=states, obs=obs, targets=targets, wflat=wflat, robot=robot, n=n_dwa
        ):
            out = None
            for _ in range(n):
                out = batch.select_controls_flat(
                    states, targets, obs, cmap, wflat, robot, cfg.dwa, with_info=False
                )
            return out

        dwa_secs = _time(dwa_steps, repeats)
        rows.append(
            {
                "batch": b,
                "max_steps": steps,
                "n_samples": cfg.dwa.n_samples,
                "horizon": cfg.dwa.horizon,
                "map": grid.name,
                "seconds": secs,
                "robot_steps_per_s": b * steps / secs,
                "dwa_robot_steps_per_s": b * n_dwa / dwa_secs,
            }
        )
        r = rows[-1]
        ratio = r["robot_steps_per_s"] / r["dwa_robot_steps_per_s"]
        print(
            f"B={b:5d}  steps={steps}  mission {r['robot_steps_per_s']:10.0f} "
            f"robot-steps/s   bare DWA step {r['dwa_robot_steps_per_s']:10.0f} "
            f"robot-steps/s   ratio {ratio:.2f}"
        )
    out = {
        "rows": rows,
        "jax": jax.__version__,
        "numpy": np.__version__,
        "backend": jax.default_backend(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
