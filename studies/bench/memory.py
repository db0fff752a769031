"""Peak memory of one mission: against map cells, and against dynamic discs.

Each row is one ``jaxnav.mission.result.simulate`` in a fresh process (its peak RSS
from ``getrusage``): a building-like floor (rooms of 5 m, 0.2 m walls, 1 m doors) at
0.05 m per cell from 500 x 500 to 4000 x 4000 cells, then a 30 x 30 m room at 0.5 m
with 4 to 1,000 discs. Measured in the same run as baselines: the same process
doing nothing but the imports and a 30 x 30 mission (the runtime), and, for the
clearance field alone, the exact distance transform as jaxnav 0.1 computed it
(float64 distances on the whole half-cell lattice) beside the current one. The
``estimate`` column is :mod:`jaxnav.memory`'s, which ``--memory-budget`` checks.

Usage: python studies/bench/memory.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap

_CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    kind, n, res = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    t0 = time.perf_counter()
    from jaxnav.experiments.scenario import parse_scenario, scenario_needs
    from jaxnav import memory
    out = {}
    if kind in ("map", "field", "field_v01"):
        occ = np.zeros((n, n), bool)
        room, wall, door = 100, 4, 20
        for k in range(0, n, room):
            occ[k : k + wall] = True
            occ[:, k : k + wall] = True
        for k in range(0, n, room):
            for j in range(room // 2, n, room):
                occ[k : k + wall, j - door // 2 : j + door // 2] = False
                occ[j - door // 2 : j + door // 2, k : k + wall] = False
        occ[:wall] = occ[-wall:] = True
        occ[:, :wall] = occ[:, -wall:] = True
        path = sys.argv[4]
        np.save(path, occ)
        data = {"map": {"file": path, "resolution": res},
                "start": {"x": 2.5, "y": 2.5}, "goal": {"x": 7.5, "y": 2.5},
                "planner": {"max_time": 30.0}}
    else:  # discs in a 30 x 30 m room at 0.5 m
        rng = np.random.default_rng(0)
        xy = rng.uniform(4.0, 29.0, (n, 2))
        vel = rng.normal(0.0, 0.2, (n, 2))
        obstacles = [{"x": float(a), "y": float(b), "vx": float(c), "vy": float(d)}
                     for (a, b), (c, d) in zip(xy, vel)]
        rows = ["@" * 60] + ["@" + "." * 58 + "@"] * 58 + ["@" * 60]
        data = {"map": {"rows": rows, "resolution": 0.5},
                "start": {"x": 1.5, "y": 1.5}, "goal": {"x": 28.5, "y": 28.5},
                "planner": {"max_time": 20.0}, "obstacles": obstacles}
    sc = parse_scenario(data, "bench")
    out["estimate_mb"] = memory.peak_bytes(scenario_needs(sc)) / 2**20
    if kind == "field":
        from jaxnav.maps.grid import clearance_field
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        clearance_field(sc.grid)
        out["base_mb"] = before
    elif kind == "field_v01":  # jaxnav 0.1: float64 distances on the lattice
        from scipy import ndimage
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        for cells in (np.pad(sc.grid.occupied, 1, constant_values=True),
                      ~sc.grid.occupied):
            r, c = cells.shape
            nodes = np.zeros((2 * r + 1, 2 * c + 1), bool)
            nodes[1::2, 1::2] = cells
            nodes = ndimage.binary_dilation(nodes, structure=np.ones((3, 3), bool))
            ndimage.distance_transform_edt(~nodes)[1::2, 1::2] / 2.0
        out["base_mb"] = before
    else:
        from jaxnav.mission.result import simulate
        out["reason"] = simulate(sc).reason
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["seconds"] = time.perf_counter() - t0
    print(json.dumps(out))
    """
)


def _measure(kind: str, n: int, res: float, folder: str) -> dict:
    path = os.path.join(folder, f"floor-{n}.npy")
    try:
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, kind, str(n), str(res), path],
            capture_output=True,
            text=True,
            env={**os.environ, "JAXNAV_NO_COMPILE_CACHE": "1"},
            timeout=900,
        )
    except subprocess.TimeoutExpired:
        return {"error": "no result within 900 s"}
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1][:200]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="up to 2000 x 2000, 256 discs")
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    args = ap.parse_args()
    sizes = [500, 1000, 2000] if args.quick else [500, 1000, 2000, 4000]
    discs = [4, 64, 256] if args.quick else [4, 64, 300, 1000]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        runtime = _measure("discs", 0, 0.5, folder)  # the imports, one small mission
        rows.append({"case": "runtime (60 x 60, no discs)", **runtime})
        for n in sizes:
            got = {"cells": n * n, **_measure("map", n, 0.05, folder)}
            rows.append({"case": f"simulate {n} x {n} at 0.05 m", **got})
        n = sizes[-1]
        for kind, label in (("field_v01", "jaxnav 0.1"), ("field", "now")):
            got = _measure(kind, n, 0.05, folder)
            got["field_bytes_per_cell"] = (
                (got["peak_mb"] - got.pop("base_mb")) * 2**20 / (n * n)
                if "peak_mb" in got
                else None
            )
            rows.append({"case": f"clearance field {n} x {n} ({label})", **got})
        for k in discs:
            got = _measure("discs", k, 0.5, folder)
            rows.append({"case": f"simulate {k} discs (60 x 60 at 0.5 m)", **got})
    print(f"{'case':<40} {'peak RSS':>10} {'estimate':>10} {'B/cell':>8} {'s':>7}")
    base = rows[0].get("peak_mb", 0.0)
    for r in rows:
        if "error" in r:
            print(f"{r['case']:<40} error: {r['error']}")
            continue
        per_cell = r.get("field_bytes_per_cell")
        if per_cell is None and "cells" in r:
            per_cell = (r["peak_mb"] - base) * 2**20 / r["cells"]
        est = f"{r['estimate_mb']:.0f} MB" if "estimate_mb" in r else "-"
        cell = f"{per_cell:.0f}" if per_cell is not None else "-"
        print(f"{r['case']:<40} {r['peak_mb']:>7.0f} MB {est:>10} {cell:>8} "
              f"{r['seconds']:>7.1f}")  # fmt: skip
    if args.json:
        meta = {"python": platform.python_version(), "cpus": os.cpu_count()}
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "machine": meta}, f, indent=1)


if __name__ == "__main__":
    main()
