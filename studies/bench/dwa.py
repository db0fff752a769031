#!/usr/bin/env python
"""Benchmark: full DWA steps per second, batched JAX vs the NumPy reference.

One robot-step is one full DWA step (all N samples x all T rollout steps x the four
evaluation terms, normalisation and selection) for one robot and one weight setting.
Settings: T = 30 (dt 0.1 s, predict time 3 s), a 256 x 256 clearance field
(0.1 m cells, 2 % random obstacles), 4 active dynamic obstacles per robot,
N = 63 (3 x 21, the paper's window) and N = 451 (11 x 41), batch
B in {1, 64, 1024, 8192} (robots x weight settings, flattened), through
:func:`jaxnav.batch.select_controls_flat` with its full info output. The NumPy
reference (:mod:`jaxnav.control.reference`) runs in the same process; it is slow, so
only a few calls are timed. Rates use the median call time (``robot_steps_per_s``) and
the fastest call (``robot_steps_per_s_best``); speed-ups are against PythonRobotics'
61 robot-steps/s at N = 63 (measured on this machine, issue 3). Peak RSS is the
process peak so far (rows run in order of increasing size), from
``resource.getrusage``.

Usage: ``studies/bench/dwa.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import batch, presets
from jaxnav.control import reference
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.grid import make_grid
from jaxnav.types import DWAConfig, Obstacles, State, Weights

PYTHONROBOTICS_STEPS_PER_S = 61.0  # dwa_control at N = 63 on this 2-core CPU (issue 3)


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _inputs(n_batch: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    f32 = np.float32
    grid = make_grid(rng.random((256, 256)) < 0.02, resolution=0.1)
    cmap = make_clearance_map(grid)
    pose = np.c_[rng.uniform(2, 23, (n_batch, 2)), rng.uniform(-np.pi, np.pi, n_batch)]
    vel = np.c_[rng.uniform(0, 1, n_batch), rng.uniform(-0.3, 0.3, n_batch)]
    states = State(jnp.asarray(pose, f32), jnp.asarray(vel, f32))
    targets = jnp.asarray(rng.uniform(0, 25.6, (n_batch, 2)), f32)
    obstacles = Obstacles(
        xy=jnp.asarray(rng.uniform(0, 25.6, (n_batch, 4, 2)), f32),
        vel=jnp.asarray(rng.uniform(-0.5, 0.5, (n_batch, 4, 2)), f32),
        radius=jnp.full((n_batch, 4), presets.PAPER_OBSTACLE_RADIUS, f32),
        active=jnp.ones((n_batch, 4), bool),
    )
    base = presets.paper_weights()
    scale = rng.uniform(0.5, 1.5, (n_batch, 4)).astype(f32)
    weights = Weights(*(jnp.asarray(scale[:, i] * base[i]) for i in range(4)))
    return states, targets, obstacles, cmap, weights


def _time_jax(cfg: DWAConfig, n_batch: int, min_seconds: float, min_calls: int):
    states, targets, obstacles, cmap, weights = _inputs(n_batch)
    robot = presets.paper_robot()
    args = (states, targets, obstacles, cmap, weights, robot, cfg)
    jax.block_until_ready(batch.select_controls_flat(*args))  # compile
    times = []
    while len(times) < min_calls or sum(times) < min_seconds:
        t0 = time.perf_counter()
        jax.block_until_ready(batch.select_controls_flat(*args))
        times.append(time.perf_counter() - t0)
    return n_batch / float(np.median(times)), n_batch / min(times), len(times)


def _time_numpy(cfg: DWAConfig, n_calls: int):
    states, targets, obstacles, cmap, weights = _inputs(n_calls)
    robot = presets.paper_robot()
    np_cmap = cmap._replace(field=np.asarray(cmap.field))
    t0 = time.perf_counter()
    for i in range(n_calls):
        item = jax.tree_util.tree_map(lambda a, i=i: np.asarray(a[i]), (
            states, targets, obstacles, weights
        ))  # fmt: skip
        reference.select_control(
            item[0], item[1], item[2], np_cmap, item[3], robot, cfg
        )
    return n_calls / (time.perf_counter() - t0)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small run, < 1 minute")
    parser.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    args = parser.parse_args(argv)

    paper = presets.paper_config()
    configs = {63: paper, 451: DWAConfig(n_v=11, n_w=41)}
    batches = [1, 64, 1024] if args.quick else [1, 64, 1024, 8192]
    min_seconds = 0.5 if args.quick else 2.0
    numpy_calls = {63: 3, 451: 1} if args.quick else {63: 10, 451: 3}

    rows = []
    for n_samples, cfg in configs.items():
        assert cfg.n_samples == n_samples and cfg.horizon == 30
        rate = _time_numpy(cfg, numpy_calls[n_samples])
        rows.append(dict(impl="numpy", n_samples=n_samples, batch=1,
                         robot_steps_per_s=rate, peak_rss_mb=_peak_rss_mb(),
                         calls=numpy_calls[n_samples]))  # fmt: skip
        for n_batch in batches:
            rate, best, calls = _time_jax(cfg, n_batch, min_seconds, 3)
            rows.append(dict(impl="jax", n_samples=n_samples, batch=n_batch,
                             robot_steps_per_s=rate, peak_rss_mb=_peak_rss_mb(),
                             robot_steps_per_s_best=best, calls=calls))  # fmt: skip

    print(f"{'impl':6} {'N':>4} {'B':>6} {'steps/s':>12} {'best/s':>10} "
          f"{'x PyRobotics':>13} {'peak MB':>8}")  # fmt: skip
    for r in rows:
        speedup = r["robot_steps_per_s"] / PYTHONROBOTICS_STEPS_PER_S
        best = r.get("robot_steps_per_s_best", r["robot_steps_per_s"])
        print(f"{r['impl']:6} {r['n_samples']:4d} {r['batch']:6d} "
              f"{r['robot_steps_per_s']:12.1f} {best:10.1f} {speedup:13.1f} "
              f"{r['peak_rss_mb']:8.0f}")  # fmt: skip
    out = {
        "rows": rows,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpu_count": os.cpu_count(),
            "device": str(jax.devices()[0]),
        },
        "jax_version": jax.__version__,
        "settings": {
            "horizon": 30, "dt": paper.dt, "field": [256, 256], "resolution": 0.1,
            "dynamic_obstacles": 4, "entry_point": "batch.select_controls_flat",
            "with_info": True, "quick": args.quick,
            "pythonrobotics_steps_per_s_n63": PYTHONROBOTICS_STEPS_PER_S,
        },
    }  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
