"""A* variant sweeps: every query of a study's map suites planned by every variant
(:mod:`jaxnav.experiments.astar_study`), across CPU cores, resumable.

:func:`queries` lists the queries (NumPy side, in a fixed order: map, problem,
variant); :func:`run_astar_study` plans them ``study.chunk`` at a time in a process
pool (one part per task; a worker loads each map once) and writes the same folder
as a mission sweep (:mod:`jaxnav.experiments.parts`)::

    study.json       the study, versions, fingerprint of every input
    parts/part-00003.parquet   the rows of part 3, written atomically when done
    results.parquet  one row per query (ASTAR_COLUMNS)
    summary.csv      per map family and variant: rates, means, and the ratios of
                     expansions and length to the reference variant

A rerun resumes from the parts on disk (an interrupted sweep loses the parts in
flight); several processes (:mod:`jaxnav.experiments.hosts`) share the parts as a
mission sweep shares its chunks. Every column but ``time_s`` is deterministic, and
equals what ``jaxnav plan`` prints for the same map, cells and options.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
import math
import multiprocessing
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import ndimage
from tqdm import tqdm

from jaxnav.atomic import atomic_path
from jaxnav.experiments import hosts, parts, records
from jaxnav.maps import barn
from jaxnav.maps.builtin import load_map
from jaxnav.maps.grid import world_to_cell
from jaxnav.maps.random import random_map
from jaxnav.planning import scen
from jaxnav.planning.astar import plan

__all__ = [
    "ASTAR_COLUMNS",
    "AStarSweepResult",
    "queries",
    "plan_queries",
    "summarize_astar",
    "run_astar_study",
]

ASTAR_COLUMNS = (
    "query",
    "family",
    "map",
    "problem",
    "bucket",
    "start_x",
    "start_y",
    "goal_x",
    "goal_y",
    "optimal",
    "variant",
    "kind",
    "weight",
    "lam",
    "prune",
    "key_nodes",
    "clearance",
    "inflation",
    "success",
    "reason",
    "expanded",
    "time_s",
    "length",
    "cell_length",
    "turns",
    "n_key_nodes",
    "fallback",
)


@dataclass(frozen=True)
class AStarSweepResult:
    """What :func:`run_astar_study` wrote and found."""

    table: object  # pandas.DataFrame, ASTAR_COLUMNS
    summary: object  # pandas.DataFrame
    out_dir: Path
    n_chunks: int  # parts
    n_resumed: int  # parts found on disk (by this process)
    process_id: int = 0
    n_processes: int = 1


# a map a worker can load by itself: ("file", path) | ("random", rows, cols,
# density, seed) | ("barn", folder, world)
def _load(ref):
    kind = ref[0]
    if kind == "file":
        return load_map(ref[1])
    if kind == "random":
        return random_map(ref[1], ref[2], ref[3], ref[4])
    return barn.barn_grid(_barn_data(ref[1]), ref[2])


@functools.lru_cache(maxsize=2)
def _barn_data(folder: str):
    return barn.load_barn(folder)


@functools.lru_cache(maxsize=4)
def _grid(ref):
    return _load(ref)


def _maps(astar):
    """``(family, name, ref, problems)`` per map; problems are ``(number, bucket,
    start (x, y), goal (x, y), optimal)`` in cells (col, line)."""
    out = []
    if astar.movingai is not None:
        suite = astar.movingai
        for file, map_file in zip(suite.files, suite.maps, strict=True):
            problems = scen.read_scen(file)
            picked = range(len(problems))
            if suite.problems is not None and suite.problems < len(problems):
                picked = np.linspace(0, len(problems) - 1, suite.problems)
                picked = sorted({int(round(i)) for i in picked})
            family = "movingai/" + Path(map_file).parent.name
            out.append((family, Path(map_file).name, ("file", map_file), [
                (i, problems[i].bucket, problems[i].start, problems[i].goal,
                 problems[i].optimal) for i in picked
            ]))  # fmt: skip
    if astar.random is not None:
        r = astar.random
        for d in r.densities:
            for k in range(r.n):
                seed = r.seed + k
                ref = ("random", r.rows, r.cols, d, seed)
                pairs = _random_queries(_load(ref), r.queries, seed)
                out.append((f"random/{d:g}", f"random-{r.rows}x{r.cols}-{d:g}-{seed}",
                            ref, [(i, -1, s, g, math.nan) for i, (s, g) in
                                  enumerate(pairs)]))  # fmt: skip
    if astar.barn is not None:
        data = _barn_data(astar.barn.data)
        for w in astar.barn.worlds:
            grid = barn.barn_grid(data, w)
            s = world_to_cell(grid, barn.START[:2])
            g = world_to_cell(grid, barn.GOAL)
            start, goal = (int(s[1]), int(s[0])), (int(g[1]), int(g[0]))
            ref = ("barn", astar.barn.data, w)
            out.append(("barn", f"barn-{w}", ref, [(0, -1, start, goal, math.nan)]))
    return out


def _random_queries(grid, n: int, seed: int):
    """``n`` seeded (start, goal) pairs of free cells (x, y) of the largest
    4-connected free region, at least half the map's side apart (when it can)."""
    labels, count = ndimage.label(~grid.occupied)
    if count == 0:
        return []
    sizes = np.bincount(labels.ravel())[1:]
    cells = np.argwhere(labels == 1 + int(np.argmax(sizes)))
    rng = np.random.default_rng([seed, 1])
    far = 0.5 * max(grid.rows, grid.cols)
    pairs = []
    for _ in range(n):
        for _attempt in range(50):
            a, b = cells[rng.integers(len(cells), size=2)]
            if np.hypot(*(a - b)) >= far:
                break
        pairs.append(((int(a[1]), int(a[0])), (int(b[1]), int(b[0]))))
    return pairs


def queries(study) -> list[dict]:
    """Every query of an A* study, one dict per (map, problem, variant) with the
    study columns of :data:`ASTAR_COLUMNS` and ``ref`` and ``options`` (to plan)."""
    out = []
    for family, name, ref, problems in _maps(study.astar):
        for number, bucket, start, goal, optimal in problems:
            for v in study.astar.variants:
                o = v.options
                out.append({
                    "query": len(out), "family": family, "map": name,
                    "problem": number, "bucket": bucket,
                    "start_x": start[0], "start_y": start[1],
                    "goal_x": goal[0], "goal_y": goal[1], "optimal": optimal,
                    "variant": v.name, "kind": v.kind, "weight": o.weight.kind,
                    "lam": o.weight.lam, "prune": o.prune, "key_nodes": o.key_nodes,
                    "clearance": o.clearance, "inflation": o.inflation.weight,
                    "ref": ref, "options": o,
                })  # fmt: skip
    return out


def plan_queries(rows: list[dict]) -> list[dict]:
    """Plan ``rows`` of :func:`queries` (in this process); their result rows."""
    out = []
    for q in rows:
        grid = _grid(q["ref"])
        res = plan(grid, (q["start_y"], q["start_x"]), (q["goal_y"], q["goal_x"]),
                   q["options"])  # fmt: skip
        out.append({
            **{c: q[c] for c in ASTAR_COLUMNS[:18]},
            "success": bool(res.success), "reason": res.reason,
            "expanded": int(res.expanded), "time_s": float(res.time_s),
            "length": float(res.length) if res.success else math.nan,
            "cell_length": float(res.cell_length) if res.success else math.nan,
            "turns": int(res.turns), "n_key_nodes": int(len(res.key_cells)),
            "fallback": bool(res.fallback),
        })  # fmt: skip
    return out


def _mean(values) -> float:
    """The mean, or NaN for no values (``jaxnav.experiments.tables`` would import
    jax into every worker)."""
    return float(np.mean(values)) if len(values) else math.nan


def summarize_astar(table, reference: str | None = None):
    """Per map family and variant: queries, success rate, means (expanded nodes,
    time, length, turns, key nodes, length / optimal where the .scen gives it) and,
    over the queries both solve, the mean ratios of expansions and length to the
    ``reference`` variant (default: the first traditional one, else the first)."""
    variants = list(dict.fromkeys(table["variant"]))
    if reference is None:
        trad = table[(table["kind"] == "traditional") & (table["weight"] == "none")]
        reference = trad["variant"].iloc[0] if len(trad) else variants[0]
    key = ["family", "map", "problem"]
    ref = table[table["variant"] == reference][[*key, "expanded", "length", "success"]]
    ref = ref.rename(columns={c: f"{c}_ref" for c in ("expanded", "length", "success")})
    out = []
    for (family, variant), g in table.groupby(["family", "variant"], sort=False):
        ok = g[g["success"]]
        both = ok.merge(ref, on=key, how="inner")
        both = both[both["success_ref"]]
        opt = ok[ok["optimal"] > 0]
        out.append({
            "family": family, "variant": variant, "n": len(g),
            "success_rate": float(g["success"].mean()),
            "expanded": _mean(ok["expanded"].tolist()),
            "time_ms": 1e3 * _mean(ok["time_s"].tolist()),
            "length": _mean(ok["length"].tolist()),
            "turns": _mean(ok["turns"].tolist()),
            "key_nodes": _mean(ok["n_key_nodes"].tolist()),
            "length_over_optimal": _mean((opt["length"] / opt["optimal"]).tolist()),
            "expanded_ratio": _mean(
                (both["expanded"] / both["expanded_ref"].clip(lower=1)).tolist()),
            "length_ratio": _mean((both["length"] / both["length_ref"]).tolist()),
            "reference": reference,
        })  # fmt: skip
    return pd.DataFrame(out)


def input_digests(study) -> dict:
    """SHA-256 of the study text and of every file its suites read."""
    out = {"study_text": hashlib.sha256(study.text.encode("utf-8")).hexdigest()}
    a = study.astar
    if a.movingai is not None:
        for i, (ref, file, map_file) in enumerate(
            zip(a.movingai.refs, a.movingai.files, a.movingai.maps, strict=True)
        ):
            out[f"astar.movingai.scen[{i}]"] = {
                "ref": ref,
                "scen file": records.file_digest(file),
                "map file": records.file_digest(map_file),
            }
    if a.barn is not None:
        folder = Path(a.barn.data)
        out["astar.barn.data"] = {
            "ref": a.barn.data,
            **{f: records.file_digest(folder / f)
               for f in ("grids_extended.npy", "worlds.csv")},
        }  # fmt: skip
    return out


def _manifest(study, n_queries: int) -> dict:
    inputs = input_digests(study)
    fp, record = records.stamp({
        "astar": parts.strip_sources(study.astar.to_dict()),
        "chunk": study.chunk,
        "n_queries": n_queries,
        "inputs": {k: parts.strip_ref(v) for k, v in inputs.items()},
    })  # fmt: skip
    return {
        "fingerprint": fp,
        "kind": "astar",
        "study_file": study.source,
        "study_text": study.text,
        "environment": records.versions(),
        "resolved": study.to_dict(),
        **record,
        "inputs": inputs,
    }


def _workers(workers: int | None) -> int:
    if workers is not None:
        return max(1, int(workers))
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_astar_study(
    study,
    out_dir,
    progress: bool = True,
    workers: int | None = None,
    wait: bool = True,
    fresh: bool = False,
) -> AStarSweepResult:
    """Run (or resume) an A* study (``study.astar``); see the module docstring.

    Args:
        study: a :class:`~jaxnav.experiments.study.Study` with an ``[astar]`` table.
        out_dir: output folder (created; reused to resume).
        progress: a tqdm bar over the parts on stderr.
        workers: processes of the pool (default: this process's CPU cores; 1
            plans in this process).
        wait: wait for another run holding ``out_dir`` (else fail at once).
        fresh: discard what an earlier sweep left in ``out_dir`` first.
    """
    out = Path(out_dir)
    pid, n_proc = hosts.team()
    parts.check_folder(out, pid, wait)
    notify = (lambda m: print(m, file=sys.stderr)) if progress else None
    with parts.process_lock(out, pid, wait, notify):
        if fresh and pid == 0:
            parts.discard(out)
        rows = queries(study)
        manifest = _manifest(study, len(rows))
        parts.claim_team(out, manifest, pid)
        fp = manifest["fingerprint"]
        chunks = [rows[i : i + study.chunk] for i in range(0, len(rows), study.chunk)]
        paths = [parts.part_path(out, c) for c in range(len(chunks))]
        todo, resumed = [], 0
        for c in hosts.share(len(chunks), pid, n_proc):
            numbers = [q["query"] for q in chunks[c]]
            if parts.part_done(paths[c], numbers, fp, "query"):
                resumed += 1
            else:
                todo.append(c)
        bar = tqdm(total=len(todo), desc="A* parts", disable=not progress,
                   file=sys.stderr)  # fmt: skip

        def save(c, done):
            table = pd.DataFrame(done, columns=list(ASTAR_COLUMNS))
            parts.write_parquet(table, paths[c], fp)
            bar.update()

        n_workers = min(_workers(workers), len(todo))
        if n_workers <= 1:
            for c in todo:
                save(c, plan_queries(chunks[c]))
        else:
            context = multiprocessing.get_context("spawn")  # no fork under jax
            with concurrent.futures.ProcessPoolExecutor(n_workers, context) as pool:
                futures = {pool.submit(plan_queries, chunks[c]): c for c in todo}
                try:
                    for f in concurrent.futures.as_completed(futures):
                        save(futures[f], f.result())
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
        bar.close()
        table = parts.merge(out, paths, "query")
        summary = summarize_astar(table)
        if pid == 0:
            parts.write_parquet(table, out / "results.parquet")
            with atomic_path(out / "summary.csv") as tmp:
                summary.to_csv(tmp, index=False)
    return AStarSweepResult(table, summary, out, len(chunks), resumed, pid, n_proc)
