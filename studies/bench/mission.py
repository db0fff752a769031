"""Closed-loop throughput: robot-steps per second of whole batched missions.

Missions (improved-A* key nodes + DWA, 4 dynamic obstacles each) on one 45x45 map at
the paper window (N = 63 samples, T = 30 rollout steps), run for a fixed number of
steps. One robot-step is one closed-loop step of one mission: obstacle update, one
full DWA step, motion and event checks. Rows, all in the same run:

* ``paper``: the paper's loop (every aid off), vmapped and scanned in one compiled
  call (``jaxnav.batch.simulate_missions``);
* ``paper, chunked``: the same through the host loop of chunks
  (``jaxnav.batch.simulate_flat``, 50 steps a call);
* ``aids``: every planning aid on (``jaxnav.mission.planner.Planner()``: route
  guidance, recovery, configuration-space plans), in chunks, replanned on the host
  between them when a mission asks;
* ``aids, no replanner``: the same missions with no replanner (their requests
  dropped: the compiled step alone, on trajectories that differ after a request);
* the bare DWA step at the same batch (``jaxnav.batch.select_controls_flat``),

the host's time serving the aids row's requests (``aids_replan_host_s``, in its
fastest run) and the share of the aids row's lane-steps spent on missions that had
already arrived (``idle_lane_share``, :func:`jaxnav.batch.idle_lane_share`).

Usage: python studies/bench/mission.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from environment import environment, write_json  # (this folder)

from jaxnav import batch, presets
from jaxnav.experiments.scenario import ObstacleSpec
from jaxnav.maps.builtin import builtin_map
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.grid import cell_to_world
from jaxnav.maps.random import random_map
from jaxnav.mission.planner import Planner
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import MissionConfig, make_params, make_spec, stack_pytrees
from jaxnav.planning.route import global_plan
from jaxnav.types import Obstacles, State


def _map():
    try:
        return builtin_map("paper_45x45")
    except ValueError:
        return random_map(45, 45, 0.2, seed=0)


def make_specs(grid, n, cfg, planner, seed=0):
    """``n`` seeded missions: random free start/goal, key nodes, 4 obstacles; and
    their A* options (for replanning)."""
    rng = np.random.default_rng(seed)
    free = np.argwhere(~grid.occupied)
    robot = presets.paper_robot()
    params = make_params(max_time=1e6, stuck_time=1e6)  # run every step
    opts = planner.astar_options(robot)
    specs = []
    while len(specs) < n:
        a, b = free[rng.choice(len(free), 2, replace=False)]
        start, goal = cell_to_world(grid, a), cell_to_world(grid, b)
        targets, route, plan = global_plan(grid, start, goal, opts)
        if plan is None or not plan.success or len(targets) > cfg.max_key_nodes:
            continue
        path = plan.xy
        obs = []
        for _ in range(4):
            x, y = path[rng.integers(len(path))] + rng.normal(0, 0.3, 2)
            vx, vy = rng.normal(0, 0.2, 2)
            obs.append(ObstacleSpec(x, y, 0.3, vx, vy, rng.uniform(0, 20)))
        theta = rng.uniform(-np.pi, np.pi)
        specs.append(
            make_spec((*start, theta), goal, targets, obs, robot, params, cfg,
                      route=route, aids=planner.aids())  # fmt: skip
        )
    return stack_pytrees(specs), opts


def _time(fn, repeats, spent=None):
    """Best wall time [s] of ``repeats`` runs after a warm-up; with ``spent`` (a
    replanner class), also its host time [s] in that run."""
    jax.block_until_ready(fn())  # compile + warm up
    best, host = np.inf, 0.0
    for _ in range(repeats):
        if spent is not None:
            spent.spent = 0.0
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        t = time.perf_counter() - t0
        if t < best:
            best, host = t, (spent.spent if spent is not None else 0.0)
    return (best, host) if spent is not None else best


class _TimedReplanner(Replanner):
    """A replanner that adds its time serving requests [s] to ``spent``."""

    spent = 0.0

    def __call__(self, carry, specs):
        t0 = time.perf_counter()
        try:
            return super().__call__(carry, specs)
        finally:
            _TimedReplanner.spent += time.perf_counter() - t0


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
    weights1 = presets.paper_weights()
    paper, aids = Planner.paper(), Planner()
    cfgs = {
        p: MissionConfig(
            dwa=p.dwa_config(presets.paper_config()), max_steps=steps, max_key_nodes=32
        )
        for p in (paper, aids)
    }
    rows = []
    for b in batches:
        specs, _ = make_specs(grid, b, cfgs[paper], paper)
        aided, opts = make_specs(grid, b, cfgs[aids], aids)
        weights = jax.tree.map(lambda a: jnp.reshape(a, (1,)), weights1)
        wflat = jax.tree.map(lambda a, b=b: jnp.full((b,), a), weights1)
        specs_j = jax.tree.map(jnp.asarray, specs)

        def run_missions(s=specs_j, w=weights, cfg=cfgs[paper]):
            return batch.simulate_missions(s, cmap, w, cfg)

        def run_chunked(s=specs, w=wflat, cfg=cfgs[paper]):
            return batch.simulate_flat(s, cmap, w, cfg, chunk=50)[0]

        def run_aids(s=aided, w=wflat, cfg=cfgs[aids], b=b, opts=opts):
            replanner = _TimedReplanner.for_batch([grid] * b, [opts] * b, cfg)
            met = batch.simulate_flat(s, cmap, w, cfg, chunk=50, replanner=replanner)
            run_aids.replans = int(np.sum(met[0].n_replans))
            run_aids.idle = batch.idle_lane_share(met[0].steps, block=b, chunk=50)
            return met[0]

        def run_unplanned(s=aided, w=wflat, cfg=cfgs[aids]):
            return batch.simulate_flat(s, cmap, w, cfg, chunk=50)[0]

        secs = _time(run_missions, repeats)
        chunked = _time(run_chunked, repeats)
        aided_secs, host = _time(run_aids, repeats, spent=_TimedReplanner)
        unplanned = _time(run_unplanned, repeats)
        # the bare DWA step at the same batch, same map, 4 active discs
        states = State(jnp.asarray(specs.start.pose), jnp.zeros((b, 2)) + 0.5)
        obs = Obstacles(
            xy=jnp.asarray(specs.obstacles.xy),
            vel=jnp.asarray(specs.obstacles.vel),
            radius=jnp.asarray(specs.obstacles.radius),
            active=jnp.ones((b, 4), bool),
        )
        targets = jnp.asarray(specs.keys.xy[:, 0])
        robot = presets.paper_robot()
        n_dwa = 20
        cfg = cfgs[paper]

        def dwa_steps(
            states=states, obs=obs, targets=targets, wflat=wflat, robot=robot,
            n=n_dwa, dwa_cfg=cfg.dwa,
        ):  # fmt: skip
            out = None
            for _ in range(n):
                out = batch.select_controls_flat(
                    states, targets, obs, cmap, wflat, robot, dwa_cfg, with_info=False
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
                "chunked_robot_steps_per_s": b * steps / chunked,
                "aids_robot_steps_per_s": b * steps / aided_secs,
                "aids_replans": run_aids.replans,
                "aids_replan_host_s": host,
                "aids_seconds": aided_secs,
                "aids_no_replanner_robot_steps_per_s": b * steps / unplanned,
                # lane-steps of missions already done (arrived), of the aids row
                "idle_lane_share": run_aids.idle,
                "dwa_robot_steps_per_s": b * n_dwa / dwa_secs,
            }
        )
        r = rows[-1]
        dwa = r["dwa_robot_steps_per_s"]
        print(
            f"B={b:5d}  steps={steps}  paper {r['robot_steps_per_s']:8.0f}  "
            f"paper, chunked {r['chunked_robot_steps_per_s']:8.0f}  aids "
            f"{r['aids_robot_steps_per_s']:8.0f} ({r['aids_replans']} replans, "
            f"{host:.2f} s of {aided_secs:.2f} s on the host, idle lanes "
            f"{r['idle_lane_share']:.3f})  aids, no replanner "
            f"{r['aids_no_replanner_robot_steps_per_s']:8.0f}  robot-steps/s; bare "
            f"DWA step {dwa:8.0f}; of it: paper (chunked) "
            f"{r['chunked_robot_steps_per_s'] / dwa:.2f}, aids "
            f"{r['aids_robot_steps_per_s'] / dwa:.2f}, aids with no replanner "
            f"{r['aids_no_replanner_robot_steps_per_s'] / dwa:.2f}"
        )
    out = {
        "rows": rows,
        **environment(),
    }
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
