"""The lidar's cost: scans per second, and sensed against known missions on BARN.

Rows, all in the same run (2-core CPU figures: docs/benchmarks.md):

* ``scans``: lidar scans (:func:`jaxnav.batch.scans`) of ``B`` robots at once on a
  BARN world, 720 beams, cast to 3 m (what a mission's scan reads: BARN's costmap
  ranges) and to 30 m (the whole ``range_max``), beside the bare DWA step of the
  jackal preset at the same batch (the unit the closed loop is measured in);
* ``missions``: BARN's worlds (``../shared/data/barn``; without it, seeded random
  worlds of the same size and cells) run as a sweep runs them (the worlds one
  chunk, 128 lanes refilled as missions end, replanned on the host; ``--runs N``:
  in N chunks, which take turns on the two pools; ``--blocks``:
  in blocks of 128 instead, each until its slowest mission is done, as before the
  refill): the robot given the map (``known``), and sensed with the
  default sensor (720 beams, a scan every step) and with 180 / 360 beams and 5 Hz;
  robot-steps/s counts each mission's own steps (``sum(steps) / wall``), and the
  ratio to the known-map row is the sensing issue's target (>= 0.30); each row also
  gives the share of its lane-steps spent on missions already done
  (:func:`jaxnav.batch.idle_lane_share`).

Each timing is the fastest of ``--repeats`` calls after one that compiles; the
mission rows are all compiled first and then timed in turns (each round times each
row once), so that the machine's speed, which wanders by minutes, weighs on the
known and the sensed rows alike.

Usage: python studies/bench/sense.py [--quick] [--json FILE] [--worlds N] [--runs N]
[--blocks]
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from environment import environment, write_json  # (this folder)
from timing import best_in_turns  # (this folder)

from jaxnav import batch, presets
from jaxnav.maps import barn
from jaxnav.maps.clearance import make_clearance_map, subdivision
from jaxnav.maps.grid import GridMap
from jaxnav.maps.occupancy import cells_crossed, make_occupancy
from jaxnav.maps.random import random_map
from jaxnav.mission.chunks import SENSED_CHUNK
from jaxnav.mission.planner import Planner
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import MissionConfig, make_params, make_spec, sensor_config
from jaxnav.planning.route import global_plan
from jaxnav.types import Obstacles, State

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "barn"


def _worlds(n: int):
    """``n`` BARN worlds (their grids and reference path lengths), or seeded random
    worlds of BARN's size and cells when the data is absent."""
    if SHARED.is_dir():
        data = barn.load_barn(SHARED)
        picked = np.linspace(0, data.n_worlds - 1, n).astype(int)
        return [barn.barn_grid(data, int(w)) for w in picked], "BARN"
    grids = []
    for seed in range(n):
        occ = random_map(50, 104, 0.15, seed=seed).occupied.copy()
        occ[:12, 15:35] = occ[90:, 15:35] = False  # room at the start and the goal
        grids.append(GridMap(occ, barn.RESOLUTION, (-6.0, 0.0)))
    return grids, "random (BARN-sized)"


def _best(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # compile and warm up
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def _scan_rows(grid, b: int, repeats: int) -> list[dict]:
    world = make_occupancy(grid)
    rng = np.random.default_rng(0)
    free = np.argwhere(~grid.occupied)[rng.choice(int((~grid.occupied).sum()), b)]
    xy = np.asarray(grid.origin) + (free[:, ::-1] + 0.5) * grid.resolution
    poses = np.concatenate([xy, rng.uniform(-np.pi, np.pi, (b, 1))], 1)
    poses = poses.astype(np.float32)
    discs = Obstacles(
        np.zeros((b, 4, 2), np.float32),
        np.zeros((b, 4, 2), np.float32),
        np.full((b, 4), 0.3, np.float32),
        np.zeros((b, 4), bool),
    )
    params = jax.tree.map(np.float32, presets.SENSOR)
    rows = []
    for reach in (3.0, 30.0):
        steps = cells_crossed(reach, grid.resolution)
        secs = _best(
            lambda s=steps: batch.scans(
                poses, world, discs, params, presets.SENSOR_BEAMS, s
            ),
            repeats,
        )
        rows.append(
            {
                "row": "scans",
                "batch": b,
                "beams": presets.SENSOR_BEAMS,
                "reach_m": reach,
                "steps": steps,
                "scans_per_s": b / secs,
            }
        )
    robot, weights, cfg = presets.preset("jackal")
    cmap = make_clearance_map(grid)
    states = State(jnp.asarray(poses), jnp.full((b, 2), 0.3, jnp.float32))
    targets = jnp.asarray(xy + 1.0, jnp.float32)
    wflat = jax.tree.map(lambda a: jnp.full((b,), a), weights)
    n = 10

    def dwa():
        out = None
        for _ in range(n):
            out = batch.select_controls_flat(
                states, targets, discs, cmap, wflat, robot, cfg, with_info=False
            )
        return out

    rows.append(
        {
            "row": "bare DWA step (jackal)",
            "batch": b,
            "robot_steps_per_s": b * n / _best(dwa, repeats),
        }
    )
    return rows


def _split(n: int, runs: int) -> list[int]:
    """``n`` missions in ``runs`` runs of (nearly) equal length."""
    return [len(r) for r in np.array_split(np.arange(n), runs) if len(r)]


def _missions(grids, mode: str, beams: int, rate: float | None, blocks: bool = False,
              runs: int = 1):
    """``(run, row)`` of one BARN mission per grid (the jackal, the paper's
    weights), run as a sweep runs them: ``run()`` runs them (compiled here, by a
    first call), ``row(seconds)`` is the bench's row of the last run timed at
    ``seconds``."""
    robot_f = presets.JACKAL_ROBOT
    planner = Planner(map=mode)
    dwa = planner.dwa_config(presets.jackal_config())
    params = make_params(
        switch_radius=barn.SWITCH_RADIUS,
        goal_tolerance=barn.GOAL_RADIUS,
        max_time=barn.TIME_LIMIT,
    )
    sensor = (
        presets.SENSOR if rate is None else presets.SENSOR._replace(period=1.0 / rate)
    )
    cfg = MissionConfig(
        dwa=dwa, max_steps=int(barn.TIME_LIMIT / dwa.dt), max_key_nodes=64
    )
    sensed = mode == "sensed"
    if sensed:
        g = grids[0]
        cfg = replace(
            cfg,
            sensor=sensor_config(
                [sensor],
                beams,
                [robot_f],
                [planner],
                dwa,
                g.resolution,
                subdivision(g.shape, g.resolution),
                cfg.max_discs,
            ),
        )
    opts = planner.astar_options(robot_f)
    specs, cmaps, worlds = [], [], []
    for g in grids:
        plan = global_plan(g, barn.START[:2], barn.GOAL, None if sensed else opts)
        specs.append(
            make_spec(
                barn.START,
                barn.GOAL,
                plan.targets,
                (),
                robot_f,
                params,
                cfg,
                route=plan.route,
                aids=planner.aids(),
                sensor=sensor,
            )
        )
        cmaps.append(make_clearance_map(g))
        if sensed:
            worlds.append(make_occupancy(g, (cfg.sensor.block,) * 2))
    weights = [presets.paper_weights()] * len(grids)

    def run():
        rp = Replanner.for_batch(grids, [opts] * len(grids), cfg)
        met, _, _ = batch.simulate_list(
            specs,
            cmaps,
            weights,
            cfg,
            chunk=SENSED_CHUNK if sensed else 100,
            replanner=rp,
            block=batch.CPU_BLOCK,
            worlds=worlds if sensed else None,
            slices=None if blocks else _split(len(specs), runs),
        )
        run.met = met
        return met.steps

    def row(secs: float) -> dict:
        met = run.met
        steps = int(np.sum(met.steps))
        return {
            "row": "missions",
            "map": mode,
            "beams": beams if sensed else None,
            "rate_hz": (rate or 1.0 / dwa.dt) if sensed else None,
            "missions": len(grids),
            "robot_steps": steps,
            "seconds": secs,
            "robot_steps_per_s": steps / secs,
            "success": float(np.mean(met.success)),
            "replans": int(np.sum(met.n_replans)),
            "idle_lane_share": batch.idle_lane_share(
                met.steps, batch.CPU_BLOCK, SENSED_CHUNK if sensed else 100,
                slices=None if blocks else _split(len(grids), runs),
            ),
            "idle_lane_share_blocks": batch.idle_lane_share(
                met.steps, batch.CPU_BLOCK, SENSED_CHUNK if sensed else 100
            ),
        }

    jax.block_until_ready(run())  # compile and warm up
    return run, row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer worlds and rows")
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    ap.add_argument("--worlds", type=int, help="missions per row (default 300)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--runs", type=int, default=1,
                    help="the worlds in this many refilled runs (chunks)")  # fmt: skip
    ap.add_argument("--blocks", action="store_true",
                    help="in blocks of 128 (no refill), as before")  # fmt: skip
    args = ap.parse_args()
    n = args.worlds or (20 if args.quick else 300)
    grids, source = _worlds(n)
    rows = _scan_rows(grids[0], 256 if args.quick else 1024, args.repeats)
    configs = [("known", 0, None), ("sensed", 720, None)]
    if not args.quick:
        configs += [
            ("sensed", 360, None),
            ("sensed", 180, None),
            ("sensed", 720, 5.0),
            ("sensed", 360, 5.0),
            ("sensed", 180, 5.0),
        ]
    # every row compiled first, then timed in turns
    built = [_missions(grids, mode, beams, rate, args.blocks, args.runs)
             for mode, beams, rate in configs]  # fmt: skip
    secs = list(best_in_turns(dict(enumerate(fn for fn, _ in built)),
                              args.repeats).values())
    rows += [row(t) for (_, row), t in zip(built, secs, strict=True)]
    known = next(r for r in rows if r.get("map") == "known")["robot_steps_per_s"]
    dwa = next(r for r in rows if r["row"].startswith("bare"))["robot_steps_per_s"]
    print(
        f"{source} worlds, {n} missions per row; 2-core CPU figures: docs/benchmarks.md"
    )
    for r in rows:
        if r["row"] == "scans":
            print(
                f"scans     B={r['batch']}  {r['beams']} beams to {r['reach_m']:g} m "
                f"({r['steps']} cells): {r['scans_per_s']:10.0f} scans/s  "
                f"({dwa / r['scans_per_s']:.2f} DWA steps a scan)"
            )
        elif r["row"].startswith("bare"):
            rate = r["robot_steps_per_s"]
            print(f"bare DWA  B={r['batch']}: {rate:10.0f} robot-steps/s")
        else:
            what = (
                "known map"
                if r["map"] == "known"
                else (f"sensed, {r['beams']} beams, {r['rate_hz']:g} Hz")
            )
            r["vs_known"] = r["robot_steps_per_s"] / known
            print(
                f"missions  {what:28s} {r['robot_steps_per_s']:10.0f} robot-steps/s "
                f"({r['vs_known']:.2f} of known; success {r['success']:.3f}, "
                f"{r['replans']} replans, idle lanes {r['idle_lane_share']:.3f}, "
                f"{r['idle_lane_share_blocks']:.3f} in blocks)"
            )
    out = {
        "rows": rows,
        "source": source,
        **environment(),
    }
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
