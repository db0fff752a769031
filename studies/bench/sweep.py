"""Whole-sweep throughput: a 1,000-setting x 100-scenario study, on 1 and 2 devices.

The study: 100 seeded random scenarios (30 x 30 maps at 10 % obstacles, 4 pop-up
discs; ``[suite.random]``) x 1,000 DWA weight settings (heading 10 x velocity 5 x
clearance 5 x smooth 4), one planner (improved A*), 100,000 missions of at most
``max_steps`` steps, ``chunk`` missions per saved part (on CPU in calls of 128 per
device, ``jaxnav.batch.CPU_BLOCK``). Each device count runs
in a fresh process (``XLA_FLAGS=--xla_force_host_platform_device_count=D``):
``jaxnav.run_study`` into an empty folder (planning, compiling, every chunk with
its replanning, the parquet parts and the merge), then, in the same process and
warm, the study's first chunk again on its own. Reported per device count:

* the wall time of the sweep;
* the whole-sweep robot-steps/s (the missions' steps until each is done, over the
  sweep's wall time) beside the single-batch closed-loop rate (the same count for
  the one chunk, over its time): the target is >= 80 %;
* the peak RSS of the process (``getrusage``) and the memory model's estimate;
* the cores the sweep kept busy (process CPU time over wall time): what a second
  device can add is bounded by the cores one leaves idle;
* whether the results table equals the 1-device one (bit for bit);
* the machine's 15-minute load average at the end (other processes compete).

And the speed-up of 2 devices over 1 (target on a 2-core CPU: >= 1.3x).

``--medium`` runs 100 of the settings (heading 10 x velocity 5 x clearance 2) on the
same 100 scenarios, 10,000 missions, for machines where the full study takes hours.

``--barn DIR`` runs BARN's 50 test worlds (``DIR``: BARN's folder) x 200 weight
settings (heading 5 x velocity 4 x clearance 5 x smooth 2), the ``jackal`` given
the map, every aid on, 10,000 missions, and adds the cold command's missions per
hour: from the process's start (interpreter, imports, planning, compiling, every
chunk, the parts and the merge) to the merged table.

Usage: python studies/bench/sweep.py [--quick | --medium | --barn DIR] [--json FILE]
[--devices 1,2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIZES = {  # settings axes, scenarios, max_steps, chunk
    "full": ({"heading": 10, "velocity": 5, "clearance": 5, "smooth": 4}, 100, 600,
             1024),
    "medium": ({"heading": 10, "velocity": 5, "clearance": 2, "smooth": 1}, 100, 600,
               1024),
    "quick": ({"heading": 5, "velocity": 2, "clearance": 2, "smooth": 1}, 10, 200,
              100),
    "barn": ({"heading": 5, "velocity": 4, "clearance": 5, "smooth": 2}, None, None,
             256),
}  # fmt: skip
BARN_ENV = "JAXNAV_BENCH_BARN"  # the --barn folder, for the child process
_RANGES = {  # the values of each weight axis: evenly spaced in [lo, hi]
    "heading": (0.1, 1.0),
    "velocity": (0.05, 0.25),
    "clearance": (0.1, 0.9),
    "smooth": (0.0, 0.4),
}


def study_dict(size: str) -> dict:
    """The benchmark's study as the dict of a study file."""
    import numpy as np

    axes, n, steps, chunk = SIZES[size]
    weights = {}
    for name, k in axes.items():
        lo, hi = _RANGES[name]
        values = np.linspace(lo, hi, k) if k > 1 else [0.5 * (lo + hi)]
        weights[name] = [round(float(v), 4) for v in values]
    if size == "barn":  # BARN's 50-world protocol, its own time limit
        suite = {"barn": {"data": os.environ[BARN_ENV], "worlds": "0:300:6",
                          "preset": "jackal"}}  # fmt: skip
        return {"study": {"chunk": chunk}, "suite": suite,
                "planners": [{"name": "aids", "kind": "improved"}],
                "weights": weights}  # fmt: skip
    return {
        "study": {"chunk": chunk, "max_steps": steps},
        "suite": {"random": {"n": n, "seed": 0}},
        "planners": [{"name": "improved", "kind": "improved"}],
        "weights": weights,
    }


def _cpu_s() -> float:
    """[s] this process's CPU time, user and system, all threads."""
    t = os.times()
    return t.user + t.system


def child(size: str, out: str, result: str) -> None:
    """One device count: the sweep, then its first chunk alone (warm)."""
    import jax

    from jaxnav import memory
    from jaxnav.batch import local_mesh
    from jaxnav.experiments import study as study_mod
    from jaxnav.experiments import sweep

    st = study_mod.parse_study(study_dict(size), source=f"bench-{size}")
    t0, cpu0 = time.perf_counter(), _cpu_s()
    res = sweep.run_study(st, out, progress=False, memory_budget=None, fresh=True)
    wall, cpu = time.perf_counter() - t0, _cpu_s() - cpu0
    table_at = time.time()  # [s] since the epoch: the cold command's end
    steps = int(res.table["steps"].sum())
    # the single batch: the first chunk again, compiled and warm
    cases = sweep.study_cases(st)
    rows, specs, cmaps, cfgs, options, _ = sweep.missions(st, cases)
    shape = tuple(max(c.field.shape[i] for c in cmaps) for i in (0, 1))
    first = [r for r in rows if r["group"] == 0][: res.chunk]
    t1 = time.perf_counter()
    done = sweep.run_chunk(first, specs, cmaps, shape, cfgs[0], res.chunk, cases,
                           options, local_mesh())  # fmt: skip
    batch_wall = time.perf_counter() - t1
    batch_steps = sum(int(r["steps"]) for r in done)
    estimate = memory.peak_bytes(sweep.memory_needs(st, cases, res.chunk,
                                                    res.n_devices))  # fmt: skip
    Path(result).write_text(json.dumps({
        "devices": len(jax.local_devices()),
        "missions": len(res.table),
        "chunks": res.n_chunks,
        "chunk": res.chunk,
        "wall_s": wall,
        "robot_steps": steps,
        "sweep_steps_per_s": steps / wall,
        "sweep_cores_busy": cpu / wall,  # process CPU time over wall time
        "batch_missions": len(first),
        "batch_wall_s": batch_wall,
        "batch_steps_per_s": batch_steps / batch_wall,
        "sweep_over_batch": (steps / wall) / (batch_steps / batch_wall),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "estimate_mb": estimate / 2**20,
        "success_rate": float(res.table["success"].mean()),
        "load_avg_15min": os.getloadavg()[2],  # other work on the machine
        "table_at": table_at,
    }))  # fmt: skip


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 missions (< 1 min)")
    ap.add_argument("--medium", action="store_true",
                    help="100 settings x 100 scenarios")  # fmt: skip
    ap.add_argument("--barn", metavar="DIR",
                    help="BARN's 50 test worlds x 200 settings, cold")  # fmt: skip
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    ap.add_argument("--devices", default="1,2", help="device counts (default 1,2)")
    ap.add_argument("--child", nargs=3, metavar=("SIZE", "OUT", "RESULT"),
                    help=argparse.SUPPRESS)  # fmt: skip
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return
    size = ("barn" if args.barn else "quick" if args.quick
            else "medium" if args.medium else "full")  # fmt: skip
    if args.barn:
        os.environ[BARN_ENV] = str(Path(args.barn).resolve())
    rows, tables = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for d in (int(x) for x in args.devices.split(",")):
            out, result = Path(tmp) / f"out{d}", Path(tmp) / f"r{d}.json"
            flags = f"--xla_force_host_platform_device_count={d}"
            env = {**os.environ, "JAXNAV_NO_COMPILE_CACHE": "1", "XLA_FLAGS": flags}
            started = time.time()
            subprocess.run([sys.executable, __file__, "--child", size, str(out),
                            str(result)], env=env, check=True)  # fmt: skip
            row = json.loads(result.read_text())
            # the cold command: from the process's start to its merged table
            row["cold_wall_s"] = row.pop("table_at") - started
            row["cold_missions_per_h"] = row["missions"] / row["cold_wall_s"] * 3600
            import pandas as pd

            tables[d] = pd.read_parquet(out / "results.parquet")
            base = tables[min(tables)]
            row["table_equals_first"] = bool(tables[d].equals(base))
            rows.append(row)
            print(json.dumps(row), flush=True)
    base = rows[0]["sweep_steps_per_s"]
    head = (f"{'devices':>7} {'missions':>9} {'wall s':>8} {'sweep steps/s':>14} "
            f"{'batch steps/s':>14} {'sweep/batch':>11} {'vs 1 dev':>8} "
            f"{'cores busy':>10} {'peak RSS':>9} {'estimate':>9} "
            f"{'same rows':>9} {'cold missions/h':>15}")  # fmt: skip
    print(head)
    for r in rows:
        r["speedup"] = r["sweep_steps_per_s"] / base
        print(f"{r['devices']:>7} {r['missions']:>9,} {r['wall_s']:>8.1f} "
              f"{r['sweep_steps_per_s']:>14,.0f} {r['batch_steps_per_s']:>14,.0f} "
              f"{r['sweep_over_batch']:>10.0%} {r['speedup']:>7.2f}x "
              f"{r['sweep_cores_busy']:>10.2f} "
              f"{r['peak_rss_mb']:>6.0f} MB {r['estimate_mb']:>6.0f} MB "
              f"{str(r['table_equals_first']):>9} "
              f"{r['cold_missions_per_h']:>15,.0f}")  # fmt: skip
    if args.json:
        import jax

        meta = {"size": size, "study": study_dict(size), "cpu_count": os.cpu_count(),
                "platform": platform.platform(), "jax": jax.__version__}  # fmt: skip
        Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
