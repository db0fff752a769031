#!/usr/bin/env python
"""Tune the DWA weights by gradient on the surrogate, then judge them on missions.

Training: seeded random scenarios (30x30 maps at 10 % obstacles, as in the random
study); one :class:`jaxnav.tune.surrogate.Episode` per leg between consecutive
improved-A* key nodes at least 2 m apart (start at rest on one key node facing the next,
the next as the goal), on that scenario's map. :func:`jaxnav.tune.optimize.fit` runs
Adam from the paper's weights. Judging: full closed-loop missions (pop-up discs,
key-node switching, stuck detection) on held-out seeds with the paper's and the tuned
weights, through :func:`jaxnav.batch.simulate_list`; the surrogate never sees those
scenarios.

Usage: ``studies/tune_weights.py [--quick] [--out DIR]`` (prints a table; writes
``tune_weights.json`` with every input, seed, version and number).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import optax

from jaxnav import presets
from jaxnav.batch import simulate_list
from jaxnav.experiments import records
from jaxnav.experiments.random_suite import study_scenarios
from jaxnav.experiments.tables import (
    common_successes,
    mean_of,
    metric_rows,
    outcome_rates,
)
from jaxnav.maps.clearance import make_clearance_map, stack_clearance_maps
from jaxnav.mission.spec import MissionConfig, make_params, make_spec
from jaxnav.planning.route import global_plan
from jaxnav.tune.optimize import fit
from jaxnav.tune.surrogate import Episode, Surrogate, TuneConfig
from jaxnav.types import State


def _scenarios(first_seed: int, n: int):
    return list(study_scenarios(n, first_seed))


def _episodes(scenarios, max_episodes: int):
    starts, goals, cmaps = [], [], []
    for _, grid, start, goal, _ in scenarios:
        keys, _ = global_plan(grid, start[:2], goal, "improved", 0.2)
        pts = np.concatenate([np.asarray(start[:2])[None], keys])
        cm = make_clearance_map(grid)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            if np.hypot(*(b - a)) >= 2.0:
                starts.append([a[0], a[1], np.arctan2(b[1] - a[1], b[0] - a[0])])
                goals.append(b)
                cmaps.append(cm)
    starts, goals, cmaps = (
        starts[:max_episodes],
        goals[:max_episodes],
        cmaps[:max_episodes],
    )
    n = len(starts)
    ep = Episode(
        State(np.float32(starts), np.zeros((n, 2), np.float32)), np.float32(goals)
    )
    return ep, stack_clearance_maps(cmaps)


def _missions(scenarios, weights_list, max_steps: int):
    cfg = MissionConfig(max_steps=max_steps, max_key_nodes=64)
    robot = presets.paper_robot()
    params = make_params(max_time=max_steps * cfg.dwa.dt)
    specs, cmaps, ws, tags = [], [], [], []
    for seed, grid, start, goal, obs in scenarios:
        targets, _ = global_plan(grid, start[:2], goal, "improved", 0.2)
        spec = make_spec(start, goal, targets, obs, robot, params, cfg)
        cm = make_clearance_map(grid)
        for name, w in weights_list:
            specs.append(spec)
            cmaps.append(cm)
            ws.append(w)
            tags.append({"seed": seed, "weights": name})
    met, _, _ = simulate_list(specs, cmaps, ws, cfg, chunk=200)
    fields = ("reason", "time_s", "path_length", "mean_abs_dw")
    return [{**t, **m} for t, m in zip(tags, metric_rows(met, fields), strict=True)]


def _summary(rows, names):
    ok_all = common_successes(rows)
    out = []
    for name in names:
        rs = [r for r in rows if r["weights"] == name]
        common = [r for r in rs if r["seed"] in ok_all]
        out.append(
            {
                "weights": name,
                "n": len(rs),
                **outcome_rates([r["reason"] for r in rs]),
                "n_common_success": len(common),
                "time_s_common": mean_of([r["time_s"] for r in common]),
                "mean_abs_dw_common": mean_of([r["mean_abs_dw"] for r in common]),
            }
        )
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small run (~1 minute)")
    parser.add_argument("--out", default="tune_out", metavar="DIR")
    parser.add_argument(
        "--collision",
        type=float,
        default=1.0,
        help="weight of the surrogate's collision penalty (default 1)",
    )
    parser.add_argument(
        "--margin",
        type=float,
        default=0.2,
        help="[m] clearance where the penalty starts (default 0.2)",
    )
    args = parser.parse_args(argv)
    surrogate = Surrogate.default()._replace(
        collision=np.float32(args.collision), margin=np.float32(args.margin)
    )
    n_train, n_test = (6, 10) if args.quick else (40, 100)
    steps, horizon = (8, 30) if args.quick else (40, 40)
    max_episodes = 32 if args.quick else 256
    settings = {
        "train_seeds_from": 0,
        "n_train": n_train,
        "test_seeds_from": 10_000,
        "n_test": n_test,
        "adam_lr": 0.05,
        "steps": steps,
        "horizon": horizon,
        "max_episodes": max_episodes,
        "surrogate": {k: float(v) for k, v in Surrogate.default()._asdict().items()},
        "mission_max_steps": 1200,
    }

    t0 = time.perf_counter()
    episodes, cmaps = _episodes(_scenarios(0, n_train), max_episodes)
    cfg = TuneConfig(horizon=horizon, per_episode_map=True)
    paper = presets.paper_weights()
    res = fit(
        paper,
        episodes,
        cmaps,
        presets.paper_robot(),
        surrogate,
        cfg=cfg,
        optimizer=optax.adam(0.05),
        n_steps=steps,
    )
    fit_s = time.perf_counter() - t0
    tuned = res.weights
    t0 = time.perf_counter()
    names = ("paper", "tuned")
    rows = _missions(
        _scenarios(10_000, n_test), list(zip(names, (paper, tuned), strict=True)), 1200
    )
    summary = _summary(rows, names)
    eval_s = time.perf_counter() - t0

    fields = ("heading", "velocity", "clearance", "smooth")
    print(
        f"episodes {len(episodes.goal)}, fit {fit_s:.0f} s, surrogate loss "
        f"{res.history[0]:.4f} -> {res.history[-1]:.4f}"
    )
    print("weights  " + " ".join(f"{f:>9}" for f in fields))
    for name, w in zip(names, (paper, tuned), strict=True):
        print(f"{name:8} " + " ".join(f"{float(x):9.3f}" for x in w))
    print(f"\nmissions on {n_test} held-out scenarios ({eval_s:.0f} s)")
    print(
        f"{'weights':8} {'success':>8} {'collision':>9} {'stuck':>6} "
        f"{'time (common)':>14}"
    )
    for s in summary:
        print(
            f"{s['weights']:8} {s['success_rate']:8.3f} {s['collision_rate']:9.3f} "
            f"{s['stuck_rate']:6.3f} {s['time_s_common']:14.1f}"
        )
    out = {
        "settings": settings,
        "versions": records.versions(),
        "n_episodes": int(len(episodes.goal)),
        "loss_history": [float(x) for x in res.history],
        "weights": {
            n: dict(zip(fields, map(float, w), strict=True))
            for n, w in zip(names, (paper, tuned), strict=True)
        },
        "summary": summary,
        "missions": rows,
        "fit_s": fit_s,
        "eval_s": eval_s,
    }
    path = Path(args.out) / "tune_weights.json"
    records.write_text(path, json.dumps(out, indent=2))
    print(f"wrote {path}")
    return out


if __name__ == "__main__":
    main()
