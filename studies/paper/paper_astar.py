"""The paper's Tables I-III (traditional vs improved A*), an ablation, and the gap to
the true any-angle shortest path, on jaxnav's built-in paper maps.

The paper's 15x15 / 30x30 / 45x45 maps are not published; jaxnav ships its own maps of
similar density (jaxnav/maps/paper_*.map, start and goal in paper_maps.toml).

* Tables I-III: time (median over ``--repeats`` >= 20 runs), path length, turning
  points, nodes expanded; traditional vs improved A*.
* Ablation: all 8 on/off combinations of direction pruning (P), the dynamic weight
  w = exp(K) (W) and key-node extraction (K).
* Any-angle optimum: Dijkstra (scipy.sparse.csgraph) on the visibility graph of the
  start, the goal and the convex corners of blocked cells (outside the map counts as
  blocked). Two points see each other when the segment enters no blocked cell's
  interior and does not squeeze through a vertex shared by two diagonally touching
  blocked cells; touching corners and edges is allowed. Exact integer arithmetic.
  Key-node segments are more conservative (they may not touch blocked cells), so a
  small gap remains by construction.

    python studies/paper/paper_astar.py [--quick] [--repeats N] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from itertools import product
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from jaxnav.experiments.records import write_text
from jaxnav.experiments.tables import to_csv, to_markdown
from jaxnav.maps.builtin import builtin_map, paper_problems
from jaxnav.planning import astar
from jaxnav.planning.astar import AStarOptions, HeuristicWeight

MAPS = ("paper_15x15", "paper_30x30", "paper_45x45")


# ------------------------------------------------------------ any-angle optimum


def _sees(blocked: np.ndarray, p, q) -> bool:
    """Exact visibility between points p, q in doubled coordinates (ints; cell (r, c)
    is the open square (2c, 2c+2) x (2r, 2r+2)); ``blocked`` is padded by one cell,
    so doubled coordinates are shifted by 2."""
    (x0, y0), (x1, y1) = p, q
    if (x0, y0) > (x1, y1):
        (x0, y0), (x1, y1) = (x1, y1), (x0, y0)
    dx, dy = x1 - x0, y1 - y0
    # 1. interiors: the open segment, column strip by column strip
    if dx == 0:
        if x0 % 2 == 0:
            cols_ranges = []  # on a grid line: touches only
        else:
            lo, hi = min(y0, y1), max(y0, y1)
            cols_ranges = [((x0 - 1) // 2, lo, hi)]
    else:
        cols_ranges = []
        for k in range(x0 // 2 - (x0 % 2 == 0), (x1 + 1) // 2):
            xa, xb = max(2 * k, x0), min(2 * k + 2, x1)
            if xa >= xb:
                continue
            ya = (y0 * dx + (xa - x0) * dy, dx)  # fractions num/den
            yb = (y0 * dx + (xb - x0) * dy, dx)
            cols_ranges.append((k, ya, yb))
    for item in cols_ranges:
        k = item[0]
        if dx == 0:
            lo, hi = item[1], item[2]
            rows = range(lo // 2, (hi + 1) // 2)  # open (lo, hi) meets (2r, 2r+2)
        else:
            (na, d), (nb, _) = item[1], item[2]
            lo, hi = min(na, nb), max(na, nb)
            if lo == hi:  # horizontal: inside a row iff y is not on a grid line
                if lo % (2 * d) == 0:
                    continue
                rows = [lo // (2 * d)]
            else:  # open (lo, hi)/d meets (2r, 2r+2): 2r d < hi and (2r+2) d > lo
                rows = range(lo // (2 * d), -((-hi) // (2 * d)))
        for r in rows:
            if blocked[r, k]:
                return False
    # 2. squeezing through a vertex between two diagonal blocked cells
    g = math.gcd(dx, dy)
    for i in range(1, g):
        vx, vy = x0 + dx * i // g, y0 + dy * i // g
        if vx % 2 == 0 and vy % 2 == 0:
            c, r = vx // 2, vy // 2
            quad = blocked[r - 1 : r + 1, c - 1 : c + 1]
            if quad[0, 0] and quad[1, 1] or quad[0, 1] and quad[1, 0]:
                return False
    return True


def any_angle_length(occupied: np.ndarray, start, goal) -> float:
    """Exact any-angle shortest path [cells] between two cell centres (row, col)."""
    blocked = np.pad(occupied, 1, constant_values=True)
    rows, cols = blocked.shape
    # vertices (doubled coords of the padded map) with exactly one blocked quadrant
    quads = (
        blocked[:-1, :-1].astype(int)
        + blocked[1:, :-1]
        + blocked[:-1, 1:]
        + blocked[1:, 1:]
    )
    vr, vc = np.nonzero(quads == 1)  # vertex (vr + 1, vc + 1) in cell corners
    pts = [(2 * start[1] + 3, 2 * start[0] + 3), (2 * goal[1] + 3, 2 * goal[0] + 3)]
    pts += [(2 * (c + 1), 2 * (r + 1)) for r, c in zip(vr, vc, strict=True)]
    n = len(pts)
    ii, jj, ww = [], [], []
    for a in range(n):
        for b in range(a + 1, n):
            if _sees(blocked, pts[a], pts[b]):
                ii.append(a)
                jj.append(b)
                ww.append(math.dist(pts[a], pts[b]) / 2)
    graph = csr_matrix((ww, (ii, jj)), shape=(n, n))
    return float(dijkstra(graph, directed=False, indices=0)[1])


# -------------------------------------------------------------------- tables


def _timed(grid, start, goal, options, repeats):
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = astar.plan(grid, start, goal, options)
        times.append(time.perf_counter() - t0)
    return res, statistics.median(times)


def _variant_name(p: bool, w: bool, k: bool) -> str:
    on = [n for n, f in (("P", p), ("W", w), ("K", k)) if f]
    return "+".join(on) if on else "none (traditional)"


def run(repeats: int, maps=MAPS) -> tuple[list[dict], list[dict]]:
    problems = paper_problems()
    main_rows, ablation = [], []
    for name in maps:
        grid = builtin_map(name)
        start, goal = problems[name]
        opt = any_angle_length(grid.occupied, start, goal) * grid.resolution
        for label, options in (
            ("traditional", AStarOptions.traditional()),
            ("improved", AStarOptions.improved()),
        ):
            res, t = _timed(grid, start, goal, options, repeats)
            main_rows.append(
                {
                    "map": name,
                    "density": round(float(grid.occupied.mean()), 3),
                    "planner": label,
                    "time_ms": t * 1e3,
                    "length": res.length,
                    "turns": res.turns,
                    "expanded": res.expanded,
                    "any_angle_opt": opt,
                    "gap_pct": 100 * (res.length / opt - 1),
                }
            )
        for p, w, k in product((False, True), repeat=3):
            options = AStarOptions(
                prune=p, weight=HeuristicWeight("exp" if w else "none"), key_nodes=k
            )
            res, t = _timed(grid, start, goal, options, repeats)
            ablation.append(
                {
                    "map": name,
                    "variant": _variant_name(p, w, k),
                    "prune": p,
                    "weight_exp": w,
                    "key_nodes": k,
                    "time_ms": t * 1e3,
                    "length": res.length,
                    "turns": res.turns,
                    "expanded": res.expanded,
                    "fallback": res.fallback,
                    "gap_pct": 100 * (res.length / opt - 1),
                }
            )
        print(f"  done {name} (any-angle optimum {opt:.3f} m)", flush=True)
    return main_rows, ablation


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (< 1 min)")
    ap.add_argument("--repeats", type=int, default=None, help="default 25 (quick 5)")
    ap.add_argument("--out", metavar="DIR", default="results/paper_astar")
    args = ap.parse_args(argv)
    repeats = args.repeats or (5 if args.quick else 25)
    main_rows, ablation = run(repeats)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    main_cols = [
        "map",
        "density",
        "planner",
        "time_ms",
        "length",
        "turns",
        "expanded",
        "any_angle_opt",
        "gap_pct",
    ]
    abl_cols = [
        "map",
        "variant",
        "time_ms",
        "length",
        "turns",
        "expanded",
        "fallback",
        "gap_pct",
    ]
    md = [f"# Improved A* on the paper maps (median of {repeats} runs)\n"]
    for i, name in enumerate(MAPS):
        md.append(f"## Table {'I' * (i + 1) if i < 3 else i + 1}: {name}\n")
        rows = [r for r in main_rows if r["map"] == name]
        md.append(to_markdown(rows, ".3f", main_cols))
        md.append("")
    md.append("## Ablation (P: direction pruning, W: w = exp(K), K: key nodes)\n")
    md.append(to_markdown(ablation, ".3f", abl_cols))
    text = "\n".join(md) + "\n"
    write_text(out / "paper_astar.md", text)
    write_text(out / "paper_astar.csv", to_csv(main_rows, main_cols))
    write_text(out / "paper_astar_ablation.csv", to_csv(ablation, abl_cols))
    config = {"repeats": repeats, "maps": list(MAPS), "problems": paper_problems()}
    write_text(out / "config.json", json.dumps(config, indent=1))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
