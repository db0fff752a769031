"""Benchmark: jaxnav traditional / improved A* against networkx and pyastar2d.

The same queries go through every planner: seeded random maps (45x45, 256x256,
1024x1024, 20% obstacles, corner to corner, start and goal connected) and the
longest-bucket problems of each MovingAI map in ../shared/data/movingai. Times are
medians over repeats of one query (graph building for networkx is not timed).
networkx ``astar_path`` runs on the same 8-connected no-corner-cutting graph with the
same Euclidean heuristic, so its length equals traditional A*'s. pyastar2d (C++) is a
speed reference only: it cuts corners and its diagonal step costs 1 (weights), so its
path differs; its Euclidean cell-path length is reported.

    python studies/bench/astar.py [--quick] [--json FILE] [--out DIR]

Prints a table; ``--json`` writes the rows; ``--out`` writes astar_bench.csv/.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from jaxnav.maps.formats import read_movingai_map
from jaxnav.maps.random import random_map
from jaxnav.planning import astar
from jaxnav.planning.geometry import polyline_length, turning_points
from jaxnav.planning.route import A_STAR_KINDS, planner_options
from jaxnav.planning.scen import read_scen

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "movingai"
MOVINGAI = [
    ("dao", "arena2"),
    ("maze", "maze512-1-0"),
    ("random", "random512-10-0"),
    ("room", "8room_000"),
    ("street", "Berlin_0_512"),
]


def _median_time(repeats: int, fn, *args) -> tuple[float, object]:
    """Median wall time [s] of ``fn(*args)`` over ``repeats`` calls, and its result."""
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _nx_graph(occ: np.ndarray):
    """networkx graph of the 8-connected, no-corner-cutting grid (nodes (row, col))."""
    import networkx as nx

    rows, cols = occ.shape
    free = np.pad(~occ, 1, constant_values=False)
    r, c = np.nonzero(~occ)
    edges = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ok = free[r + 1 + dr, c + 1 + dc]
        if dr and dc:
            ok &= free[r + 1 + dr, c + 1] & free[r + 1, c + 1 + dc]
        w = math.sqrt(2.0) if dr and dc else 1.0
        for a, b in zip(r[ok].tolist(), c[ok].tolist(), strict=True):
            edges.append(((a, b), (a + dr, b + dc), w))
    g = nx.Graph()
    g.add_nodes_from(zip(r.tolist(), c.tolist(), strict=True))
    g.add_weighted_edges_from(edges)
    return g


def _queries(quick: bool):
    """(case, grid, start, goal, repeats) in (row, col) cells."""
    sizes = [(45, 20), (256, 5)] if quick else [(45, 30), (256, 7), (1024, 3)]
    for n, reps in sizes:
        grid = random_map(
            n, n, 0.2, seed=1, start=(0, 0), goal=(n - 1, n - 1), connect=True
        )
        yield f"random{n}x{n}-20%", grid, (0, 0), (n - 1, n - 1), reps
    if not SHARED.is_dir():
        return
    maps = MOVINGAI[:2] if quick else MOVINGAI
    for folder, name in maps:
        grid = read_movingai_map(SHARED / folder / f"{name}.map")
        problems = read_scen(SHARED / folder / f"{name}.map.scen")
        top = max(p.bucket for p in problems)
        longest = [p for p in problems if p.bucket == top][: 1 if quick else 2]
        for k, p in enumerate(longest):
            yield (f"{name}#{k}", grid, p.start[::-1], p.goal[::-1], 1 if quick else 3)


def run(quick: bool) -> list[dict]:
    try:
        import networkx as nx
    except ImportError:
        nx = None
    try:
        import pyastar2d
    except ImportError:
        pyastar2d = None
    rows = []
    for case, grid, start, goal, reps in _queries(quick):
        base = {"case": case, "size": f"{grid.rows}x{grid.cols}", "repeats": reps}
        timings = {}
        for name in A_STAR_KINDS:
            opts = planner_options(name)
            astar.plan(grid, start, goal, opts)  # warm the per-grid move cache
            t, res = _median_time(reps, astar.plan, grid, start, goal, opts)
            timings[name] = t
            rows.append(
                {
                    **base,
                    "planner": f"jaxnav {name}",
                    "time_ms": t * 1e3,
                    "length": res.length,
                    "turns": res.turns,
                    "expanded": res.expanded,
                }
            )
        if nx is not None:
            g = _nx_graph(grid.occupied)

            def h(a, b):
                return math.hypot(a[0] - b[0], a[1] - b[1])

            q = (tuple(start), tuple(goal), h, "weight")
            t, p = _median_time(reps, nx.astar_path, g, *q)
            timings["networkx"] = t
            cells = np.array(p)
            rows.append(
                {
                    **base,
                    "planner": "networkx astar_path",
                    "time_ms": t * 1e3,
                    "length": polyline_length(cells),
                    "turns": len(turning_points(cells)),
                    "expanded": None,
                }
            )
            del g
        if pyastar2d is not None:
            weights = np.where(grid.occupied, np.inf, 1.0).astype(np.float32)

            q = (weights, tuple(start), tuple(goal), True)
            t, p = _median_time(max(reps, 5), pyastar2d.astar_path, *q)
            timings["pyastar2d"] = t
            rows.append(
                {
                    **base,
                    "planner": "pyastar2d (C++, cuts corners)",
                    "time_ms": t * 1e3,
                    "length": polyline_length(p),
                    "turns": len(turning_points(p)),
                    "expanded": None,
                }
            )
        for row in rows:
            if row["case"] == case:
                for ref in ("networkx", "pyastar2d"):
                    row[f"x_{ref}"] = (
                        row["time_ms"] / 1e3 / timings[ref] if ref in timings else None
                    )
        print(f"  done {case}", flush=True)
    return rows


COLUMNS = [
    "case",
    "size",
    "planner",
    "repeats",
    "time_ms",
    "x_networkx",
    "x_pyastar2d",
    "length",
    "turns",
    "expanded",
]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def markdown(rows: list[dict]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, < 1 min")
    ap.add_argument("--json", metavar="FILE", help="write the rows as JSON")
    ap.add_argument("--out", metavar="DIR", help="write astar_bench.csv and .md")
    args = ap.parse_args(argv)
    rows = run(args.quick)
    table = markdown(rows)
    note = (
        f"x_networkx / x_pyastar2d: time ratio to that planner on the same query "
        f"(< 1 is faster). Machine: {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}."
    )
    print(table)
    print(note)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"rows": rows, "note": note}, indent=1))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "astar_bench.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows({c: r.get(c) for c in COLUMNS} for r in rows)
        (out / "astar_bench.md").write_text(table + "\n\n" + note + "\n")
        (out / "astar_bench_config.json").write_text(
            json.dumps({"quick": args.quick, "density": 0.2, "seed": 1}, indent=1)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
