"""The ``jaxnav`` command: parse, call the library, print; no logic of its own.

Each subcommand is a pair ``_add_<cmd>(subparsers)`` / ``_cmd_<cmd>(args) -> int``
registered in :data:`COMMANDS`. Bad input (unreadable files, bad coordinates, a
blocked start, a run over the memory budget) exits with status 2 and one line
``jaxnav: error: ...`` on stderr, also under ``python -W error`` (a warning turned
into an error is reported the same way); every input is checked before the first
long step (an output folder that cannot be written, BARN's folder, a study's every
table), so a bad one used late fails at once. Warnings of a run that succeeds follow
its output as ``jaxnav: warning: ...`` lines. JSON output is strict (no NaN or
Infinity: :func:`jaxnav.experiments.records.dumps`). Coordinates on the command
line are cells ``X,Y`` = ``(col, line)``, as in MovingAI ``.scen`` files; negative
ones may follow their option (``--start -1,0``). Only the NumPy side is imported at
the top: ``jaxnav --help``, ``plan`` and ``scen`` never load jax; the other commands
import what they run, after :func:`enable_compile_cache`.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from jaxnav import memory
from jaxnav.atomic import check_target
from jaxnav.experiments.records import dumps
from jaxnav.maps.builtin import load_map
from jaxnav.planning import astar, scen
from jaxnav.planning.route import A_STAR_KINDS, planner_options

__all__ = ["main", "COMMANDS", "enable_compile_cache", "NO_CACHE_ENV"]

NO_CACHE_ENV = "JAXNAV_NO_COMPILE_CACHE"  # set to 1: no persistent compilation cache
# options whose value may start with "-" (negative cells)
_NEGATIVE_OK = ("--start", "--goal")
_PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


class _UsageError(ValueError):
    """A command-line error (reported like any bad input: one line, status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise _UsageError(f"{self.prog}: {message}")


def _cell(text: str) -> tuple[int, int]:
    """``"X,Y"`` -> ``(x, y)`` cell (col, line)."""
    parts = text.split(",")
    try:
        x, y = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected cell X,Y (two integers), got {text!r}"
        ) from None
    return x, y


def _num(value: float) -> float | None:
    """JSON-safe float: non-finite (failed plans) -> null."""
    return float(value) if math.isfinite(value) else None


def _add_budget(p) -> None:
    p.add_argument(
        "--memory-budget",
        metavar="SIZE",
        help="refuse a run whose estimated peak memory exceeds SIZE (e.g. 4G, 512M; "
        "'none': no limit; default: 80%% of this machine's memory)",
    )


def enable_compile_cache() -> str | None:
    """Turn on JAX's persistent compilation cache in a per-user folder
    (``$XDG_CACHE_HOME/jaxnav/jax``, default ``~/.cache/jaxnav/jax``), unless
    ``JAXNAV_NO_COMPILE_CACHE=1``; a second run of the same command then loads its
    compiled code instead of compiling it. Called before a command imports what
    runs jax. Returns the folder, or ``None`` when off or not writable."""
    if os.environ.get(NO_CACHE_ENV, "") not in ("", "0"):
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join("~", ".cache")
    folder = Path(base).expanduser() / "jaxnav" / "jax"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home: run without the cache
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return str(folder)


def _pair(xy) -> str:
    return f"{xy[0]},{xy[1]}"


def _xy_list(cells) -> list[list[int]]:
    """(row, col) cells -> [[x, y], ...] (col, line)."""
    return [[int(c), int(r)] for r, c in cells]


# ------------------------------------------------------------------------- plan


def _add_plan(subparsers) -> None:
    p = subparsers.add_parser("plan", help="plan one path on a map")
    p.add_argument("map", help="a map file (.map, .yaml, .npy, .txt, .png) or built-in")
    p.add_argument("--start", type=_cell, required=True, metavar="X,Y")
    p.add_argument("--goal", type=_cell, required=True, metavar="X,Y")
    p.add_argument("--planner", choices=A_STAR_KINDS, default="improved")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of the plan")


def _cmd_plan(args) -> int:
    if args.plot:
        check_target(args.plot, _PLOT_SUFFIXES)
    grid = load_map(args.map)
    start, goal = args.start[::-1], args.goal[::-1]  # (x, y) -> (row, col)
    res = astar.plan(grid, start, goal, planner_options(args.planner))
    if res.reason and res.reason != "unreachable":
        point = args.start if res.reason.startswith("start") else args.goal
        raise ValueError(
            f"{grid.name}: {res.reason}: cell {point[0]},{point[1]} "
            f"(map is {grid.cols}x{grid.rows})"
        )
    if args.plot:
        from jaxnav.plot.grid import plot_plan  # matplotlib only when asked for

        plot_plan(grid, res, args.plot)
    if args.json:
        out = {
            "map": grid.name,
            "planner": args.planner,
            "start": list(args.start),
            "goal": list(args.goal),
            "success": res.success,
            "reason": res.reason,
            "length": _num(res.length),
            "cell_length": _num(res.cell_length),
            "turns": res.turns,
            "expanded": res.expanded,
            "time_s": res.time_s,
            "fallback": res.fallback,
            "cells": _xy_list(res.cells),
            "key_nodes": _xy_list(res.key_cells),
            "key_xy": res.key_xy.tolist(),
        }
        print(dumps(out))
    else:
        print(f"map      {grid.name} ({grid.cols}x{grid.rows}, {grid.resolution} m)")
        print(f"planner  {args.planner}")
        if res.success:
            keys = " ".join(f"{x},{y}" for x, y in _xy_list(res.key_cells))
            print(f"length   {res.length:.6f} m (cell path {res.cell_length:.6f} m)")
            print(f"turns    {res.turns}")
            print(f"key      {keys}")
        else:
            print(f"no path  {res.reason}")
        print(f"expanded {res.expanded}{' (fallback)' if res.fallback else ''}")
        print(f"time     {res.time_s * 1e3:.3f} ms")
        if args.plot:
            print(f"plot     {args.plot}")
    return 0 if res.success else 1


# ------------------------------------------------------------------------- scen


def _add_scen(subparsers) -> None:
    p = subparsers.add_parser("scen", help="run every problem of a MovingAI .scen")
    p.add_argument("map", help="the scenario's map (file or built-in name)")
    p.add_argument("scen", help="a MovingAI .scen file")
    p.add_argument("--planner", choices=A_STAR_KINDS, default="traditional")
    p.add_argument("--limit", type=int, metavar="N", help="only the first N problems")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _cmd_scen(args) -> int:
    grid = load_map(args.map)
    problems = scen.read_scen(args.scen)
    if args.limit is not None:
        if args.limit < 0:
            raise ValueError(f"--limit must be >= 0, got {args.limit}")
        problems = problems[: args.limit]
    results, summary = scen.run_scen(grid, problems, args.planner, str(args.scen))
    if args.json:
        print(dumps({"map": grid.name, "scen": str(args.scen),
                     "results": results, "summary": summary}))  # fmt: skip
    else:
        print(f"{'#':>5} {'start':>11} {'goal':>11} {'optimal':>12} {'length':>12} "
              f"{'ok':>3} {'expanded':>9} {'time_ms':>9} {'turns':>5}")  # fmt: skip
        for i, r in enumerate(results):
            length = "-" if r["length"] is None else f"{r['length']:.6f}"
            print(
                f"{i + 1:>5} {_pair(r['start']):>11} "
                f"{_pair(r['goal']):>11} {r['optimal']:>12.6f} "
                f"{length:>12} {'yes' if r['success'] else 'no':>3} "
                f"{r['expanded']:>9} {r['time_s'] * 1e3:>9.3f} {r['turns']:>5}"
            )
        print(" ".join(f"{k}={v}" for k, v in summary.items()))
    return 0


# ------------------------------------------------------------------------- scan


def _pose(text: str) -> tuple[float, float, float]:
    """``"X,Y,THETA"`` -> ``(x, y, theta)`` [m, m, rad]."""
    parts = text.split(",")
    try:
        x, y, th = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected pose X,Y,THETA (three numbers: metres, metres, radians), "
            f"got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in (x, y, th)):
        raise argparse.ArgumentTypeError(f"pose values must be finite, got {text!r}")
    return x, y, th


def _add_scan(subparsers) -> None:
    from jaxnav.presets import SENSOR, SENSOR_BEAMS  # NumPy only

    p = subparsers.add_parser(
        "scan",
        help="one 2-D lidar scan of a map from a pose",
        description="One scan of the simulated 2-D lidar (exact against the map's "
        "cell boundaries; REP 117: no return within --range-max is null in the "
        "JSON, +inf in Python). Defaults: the Jackal's Hokuyo UST-10.",
    )
    p.add_argument("map", help="a map file (.map, .yaml, .npy, .txt, .png) or built-in")
    p.add_argument("--pose", type=_pose, required=True, metavar="X,Y,THETA",
                   help="the sensor pose in metres and radians, in the map's frame "
                   "(as in scenario files)")  # fmt: skip
    p.add_argument("--beams", type=int, default=SENSOR_BEAMS, metavar="N",
                   help=f"beams (default {SENSOR_BEAMS})")  # fmt: skip
    p.add_argument("--fov", type=float, default=SENSOR.fov, metavar="RAD",
                   help=f"field of view centred on the heading (default "
                   f"{SENSOR.fov})")  # fmt: skip
    p.add_argument("--range-min", type=float, default=SENSOR.range_min, metavar="M",
                   help=f"default {SENSOR.range_min}")  # fmt: skip
    p.add_argument("--range-max", type=float, default=SENSOR.range_max, metavar="M",
                   help=f"default {SENSOR.range_max}")  # fmt: skip
    p.add_argument("--json", action="store_true",
                   help='print {"angles": [...], "ranges": [...]} (null: no return)')
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of the beams")


def _cmd_scan(args) -> int:
    if args.plot:
        check_target(args.plot, _PLOT_SUFFIXES)
    from jaxnav.maps import grid as gridmod

    if not 1 <= args.beams <= 16384:
        raise ValueError(f"--beams must be in [1, 16384], got {args.beams}")
    if not 0 < args.fov <= 2 * math.pi + 1e-6:
        raise ValueError(f"--fov must be in (0, 2 pi] rad, got {args.fov}")
    if not 0 <= args.range_min < args.range_max <= 1e4:
        raise ValueError(
            f"need 0 <= --range-min < --range-max <= 10000 m, got {args.range_min}, "
            f"{args.range_max}"
        )
    grid = load_map(args.map)
    x, y, th = args.pose
    cell = gridmod.world_to_cell(grid, (x, y))
    if not gridmod.in_bounds(grid, cell):
        x0, x1, y0, y1 = grid.extent
        raise ValueError(f"{grid.name}: --pose {x},{y}: outside the map "
                         f"[{x0}, {x1}) x [{y0}, {y1})")  # fmt: skip
    if not gridmod.is_free(grid, cell):
        raise ValueError(f"{grid.name}: --pose {x},{y}: inside a blocked cell "
                         f"(row, col) = {tuple(int(c) for c in cell)}")  # fmt: skip
    from jaxnav.batch import scan

    res = scan(grid, args.pose, args.beams, args.fov, args.range_min, args.range_max)
    if args.plot:
        from jaxnav.plot.scan import plot_scan

        plot_scan(grid, args.pose, res, args.plot, args.range_max)
    ranges = [float(r) if math.isfinite(r) else None for r in res.ranges]
    if args.json:
        out = {"angles": res.angles.tolist(), "ranges": ranges}
        close = [i for i, r in enumerate(res.ranges) if r == -math.inf]
        if close:  # REP 117's -inf: a return nearer than range_min
            out["too_close"] = close
        print(dumps(out))
    else:
        hits = [(r, a) for r, a in zip(ranges, res.angles.tolist(), strict=True)
                if r is not None]  # fmt: skip
        print(f"map      {grid.name} ({grid.cols}x{grid.rows}, {grid.resolution} m)")
        print(f"pose     {x:g}, {y:g}, {th:g}")
        print(f"beams    {args.beams} over {args.fov:g} rad, "
              f"{args.range_min:g}-{args.range_max:g} m")  # fmt: skip
        print(f"returns  {len(hits)}")
        if hits:
            r, a = min(hits)
            print(f"nearest  {r:.4f} m at {a:.4f} rad")
        if args.plot:
            print(f"plot     {args.plot}")
    return 0


# --------------------------------------------------------------------- simulate


def _add_simulate(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run one closed-loop mission from a scenario TOML file",
        description="Run one closed-loop mission. Robot presets ([robot] preset = "
        "...): 'paper' (the paper's robot: v <= 1 m/s, 20 deg/s, 63 samples, 3 s "
        "horizon) and 'jackal' (BARN's Clearpath Jackal: v <= 0.5 m/s, 1.57 rad/s, "
        "105 samples, 2 s horizon); see jaxnav/presets.py. The planning aids are on "
        "by default; --paper runs the paper's method as written.",
    )
    p.add_argument("scenario", help="a scenario .toml file or a built-in name (fig10)")
    p.add_argument(
        "--paper",
        action="store_true",
        help="every planning aid off: the paper's method as written",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of the run")
    p.add_argument("--gif", metavar="FILE.gif", help="write an animation of the run")
    _add_budget(p)


def _cmd_simulate(args) -> int:
    for path, suffixes in ((args.plot, _PLOT_SUFFIXES), (args.gif, (".gif",))):
        if path:  # before the mission runs
            check_target(path, suffixes)
    from jaxnav.experiments.scenario import load_scenario, scenario_needs

    scenario = load_scenario(args.scenario)
    memory.check(scenario_needs(scenario), memory.resolve_budget(args.memory_budget))
    from jaxnav.mission.result import simulate

    if args.paper:
        from dataclasses import replace

        from jaxnav.mission.planner import Planner

        scenario = replace(scenario, planner=Planner.paper(scenario.planner.kind))
    result = simulate(scenario)
    out = result.to_json()
    if args.json:
        print(dumps(out))
    else:
        for key in ("success", "collided", "reason", "failure", "time_s",
                    "path_length", "min_clearance", "steps", "replans"):  # fmt: skip
            value = out[key]
            text = f"{value:.3f}" if isinstance(value, float) else str(value)
            print(f"{key:<14} {text}")
    sys.stdout.flush()  # the result stands even if a figure cannot be written
    if args.plot or args.gif:
        from jaxnav.plot.mission import animate_mission, plot_mission

        if args.plot:
            plot_mission(scenario.grid, result, args.plot)
        if args.gif:
            animate_mission(scenario.grid, result, args.gif)
    return 0


# -------------------------------------------------------------------- reproduce


def _add_reproduce(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce", help="the paper's experiments on built-in maps (main job)"
    )
    p.add_argument("--out", default="reproduce_out", metavar="DIR",
                   help="output folder (default: reproduce_out)")  # fmt: skip
    p.add_argument(
        "--quick", action="store_true", help="reduced setting for a smoke test"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="recompute every stage (default: reuse the stages saved in --out)",
    )
    p.add_argument(
        "--barn",
        metavar="DIR",
        help="also run BARN's 300 worlds from this folder (the 50-world protocol "
        "among them), as the paper wrote the method and with the planning aids; "
        "the folder (and every other input) is checked before the first stage",
    )


def _cmd_reproduce(args) -> int:
    from jaxnav.experiments.paper import reproduce

    res = reproduce(
        args.out,
        quick=args.quick,
        progress=not args.no_progress,
        fresh=args.fresh,
        barn_dir=args.barn,
    )
    reused = res["settings"]["resumed_stages"]
    print(f"wrote {len(res['files'])} files to {args.out}/ (report: "
          f"{os.path.join(args.out, 'report.md')})"
          + (f"; reused stages: {', '.join(reused)}" if reused else ""))  # fmt: skip
    return 0


# ------------------------------------------------------------------------ sweep


def _add_sweep(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run (or resume) a weight / planner study over a scenario suite"
    )
    p.add_argument("study", help="a study .toml file (see jaxnav/experiments/study.py)")
    p.add_argument(
        "--out",
        default="sweep_out",
        metavar="DIR",
        help="output folder, reused to resume (default: sweep_out)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_budget(p)
    p.add_argument(
        "--no-wait",
        action="store_true",
        help="fail at once if another run is writing to --out (default: wait for it)",
    )
    p.add_argument(
        "--fresh",
        action="store_true",
        help="discard the parts an earlier sweep left in --out and run all again",
    )
    hosts = p.add_argument_group(
        "several processes (hosts)",
        "run the same command once per process, all with the same --out (a shared "
        "folder); they join through jax.distributed.initialize and share the chunks",
    )
    hosts.add_argument("--coordinator", metavar="HOST:PORT",
                       help="process 0's address (default: $JAX_COORDINATOR_ADDRESS)")
    hosts.add_argument("--num-processes", type=int, metavar="N",
                       help="how many processes (default: $JAXNAV_NUM_PROCESSES)")
    hosts.add_argument("--process-id", type=int, metavar="I",
                       help="this process's number, 0..N-1 (default: "
                       "$JAXNAV_PROCESS_ID)")  # fmt: skip
    hosts.add_argument("--distributed", action="store_true",
                       help="join even without the three above (JAX detects Slurm, "
                       "Open MPI and Kubernetes jobs; none found: exit 2)")  # fmt: skip
    hosts.add_argument("--init-timeout", type=_seconds, default=300,
                       metavar="SECONDS",
                       help="how long to wait for every process to join (default: "
                       "300); each process first prints 'process I of N: joining "
                       "the coordinator at HOST:PORT (timeout T s)', and one whose "
                       "partners do not all join in time exits 2 saying what to "
                       "check")  # fmt: skip


def _seconds(text: str) -> int:
    """A whole number of seconds >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of seconds >= 1, got {text!r}"
        )
    return value


def _stderr(message: str) -> None:
    print(f"jaxnav: {message}", file=sys.stderr, flush=True)


def _cmd_sweep(args) -> int:
    from jaxnav.experiments import hosts, parts
    from jaxnav.experiments.study import load_study

    study = load_study(args.study)
    budget = memory.resolve_budget(args.memory_budget)
    # every input before the join (which may wait up to --init-timeout)
    want = hosts.requested(args.coordinator, args.num_processes, args.process_id,
                           auto=args.distributed)  # fmt: skip
    pid = 0 if want is None else want[2]  # None: the cluster environment says
    parts.check_folder(args.out, pid, wait=not args.no_wait)
    hosts.join(args.coordinator, args.num_processes, args.process_id,
               auto=args.distributed, timeout_s=args.init_timeout,
               notify=_stderr)  # fmt: skip
    if study.astar is not None:
        from jaxnav.experiments.astar_sweep import run_astar_study

        res = run_astar_study(study, args.out, progress=not args.no_progress,
                              wait=not args.no_wait, fresh=args.fresh)  # fmt: skip
        print(f"{len(res.table)} queries in {res.n_chunks} parts ({res.n_resumed} "
              f"resumed) -> {os.path.join(args.out, 'results.parquet')}, "
              "summary.csv")  # fmt: skip
        print(res.summary.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        return 0
    from jaxnav.experiments.sweep import run_study

    res = run_study(
        study,
        args.out,
        progress=not args.no_progress,
        memory_budget=budget,
        wait=not args.no_wait,
        fresh=args.fresh,
    )
    where = f" on {res.n_devices} devices" if res.n_devices > 1 else ""
    if res.n_processes > 1:
        where += f", process {res.process_id} of {res.n_processes}"
    if res.process_id > 0:
        print(f"{len(res.table)} missions in {res.n_chunks} chunks{where} "
              f"({res.n_resumed} resumed); process 0 writes the results")  # fmt: skip
        return 0
    print(
        f"{len(res.table)} missions in {res.n_chunks} chunks ({res.n_resumed} "
        f"resumed){where} -> {os.path.join(args.out, 'results.parquet')}, summary.csv"
    )
    if res.chunk < min(study.chunk, len(res.table)):
        print(f"chunk: {res.chunk} missions (study.chunk = {study.chunk}; fewer to "
              f"fit the memory budget of {memory.format_size(budget)})")  # fmt: skip
    best = res.summary.sort_values("success_rate", ascending=False, kind="stable")
    print(best.head(5).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return 0


# ------------------------------------------------------------------------- tune


def _add_tune(subparsers) -> None:
    p = subparsers.add_parser(
        "tune", help="tune the weights by gradient through the closed loop"
    )
    p.add_argument(
        "study", help="a tuning study .toml (jaxnav/experiments/tune_study.py)"
    )
    p.add_argument(
        "--out",
        default="tune_out",
        metavar="DIR",
        help="output folder, reused to resume (default: tune_out)",
    )
    p.add_argument(
        "--baselines",
        action="store_true",
        help="also run the grid, random search, CMA-ES and Optuna at the same budget",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="discard a checkpoint and evaluations left in --out",
    )


def _vs(vs: dict, other: str = "paper") -> str:
    """``"  vs paper +a/-b (p 0.50), time x0.95 [0.92, 0.98]"`` (a paired comparison
    against ``other``)."""
    text = f"  vs {other} +{vs['only_a']}/-{vs['only_b']} (p {vs['mcnemar_p']:.2f})"
    if vs["time_ratio"] is not None:
        lo, hi = vs["time_ratio_ci95"]
        text += f", time x{vs['time_ratio']:.3f} [{lo:.3f}, {hi:.3f}]"
    return text


def _cmd_tune(args) -> int:
    from jaxnav.experiments.tuning import REPORT_KEYS, load_tune_study, run_tune

    report = run_tune(
        load_tune_study(args.study),
        args.out,
        baselines=args.baselines,
        progress=not args.no_progress,
        fresh=args.fresh,
    )
    print(f"budget {report['budget_robot_steps']:,} robot-steps; hold-out "
          f"({report['holdout_missions']} missions, hard DWA):")  # fmt: skip
    for key in REPORT_KEYS:
        r = report[key]
        if r and "success" in r:
            t = r["time_to_goal"]
            vs = report["paired_vs_paper"].get(key)
            print(f"  {key:12} success {r['success']:.3f}  collision "
                  f"{r['collision']:.3f}  time "
                  + (f"{t:.1f} s" if t is not None else "-")
                  + (_vs(vs) if vs else ""))  # fmt: skip
    best = report.get("best_black_box")
    if best:
        print("  tuned" + _vs(report["paired_tuned_vs"][best], best))
    print(f"wrote {os.path.join(args.out, 'report.json')}, tuned.toml, loss.csv")
    return 0


# ----------------------------------------------------------------------- report


def _add_report(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="figures and a Markdown summary of a sweep's results.parquet"
    )
    p.add_argument("dir", help="a sweep's --out folder (or its results.parquet)")
    p.add_argument("--out", metavar="DIR2",
                   help="where to write (default: DIR/report)")  # fmt: skip


def _cmd_report(args) -> int:
    from jaxnav.experiments.report import write_report

    res = write_report(args.dir, args.out)
    figures = [f for f in res.files if f.suffix == ".png"]
    print(f"{res.kind} sweep: {len(figures)} figures and "
          f"{res.files[-1]} in {res.out_dir}/")  # fmt: skip
    return 0


# ---------------------------------------------------------------------- driver

COMMANDS: list[tuple[str, Callable, Callable]] = [
    ("plan", _add_plan, _cmd_plan),
    ("scen", _add_scen, _cmd_scen),
    ("scan", _add_scan, _cmd_scan),
    ("simulate", _add_simulate, _cmd_simulate),
    ("reproduce", _add_reproduce, _cmd_reproduce),
    ("sweep", _add_sweep, _cmd_sweep),
    ("tune", _add_tune, _cmd_tune),
    ("report", _add_report, _cmd_report),
]
# the commands that run jax (enable_compile_cache() first)
_USES_JAX = {"simulate", "reproduce", "sweep", "tune", "scan"}
# what the command line reports as bad input (one line, status 2), not as a bug
_BAD_INPUT = (ValueError, OSError, ArithmeticError, MemoryError, Warning)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jaxnav",
        description="Improved A* + DWA path planning (jaxnav). Every command checks "
        "all of its inputs before its first long step; bad input exits 2 with one "
        "line 'jaxnav: error: ...'.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="CMD")
    for _, add, _ in COMMANDS:
        add(subparsers)
    return parser


def _negatives(argv: list[str]) -> list[str]:
    """``--start -1,0`` as ``--start=-1,0`` (argparse takes ``-1,0`` for an
    option)."""
    out, it = [], iter(argv)
    for tok in it:
        nxt = next(it, None) if tok in _NEGATIVE_OK else None
        if nxt is not None and re.match(r"-[0-9.]", nxt):
            out.append(f"{tok}={nxt}")
        else:
            out += [tok] if nxt is None else [tok, nxt]
    return out


def _message(err: BaseException) -> str:
    """The error as one line."""
    text = " ".join(str(err).split())
    if isinstance(err, _UsageError) and text.startswith("jaxnav"):
        text = text.split(": ", 1)[-1]
    if isinstance(err, Warning):  # raised by -W error
        return f"{type(err).__name__}: {text}"
    if isinstance(err, MemoryError):
        return f"out of memory ({text or 'MemoryError'}); see --memory-budget"
    return text or repr(err)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 no path, 2 bad input)."""
    argv = _negatives(list(sys.argv[1:] if argv is None else argv))
    with warnings.catch_warnings(record=True) as caught:
        try:
            args = _parser().parse_args(argv)
            if args.command in _USES_JAX:
                enable_compile_cache()
            status = {name: cmd for name, _, cmd in COMMANDS}[args.command](args)
        except BrokenPipeError:  # e.g. piped into head: stop quietly
            devnull = os.open(os.devnull, os.O_WRONLY)  # as the Python docs advise
            os.dup2(devnull, sys.stdout.fileno())
            return 1
        except KeyboardInterrupt:
            print("jaxnav: interrupted", file=sys.stderr)
            return 130
        except _BAD_INPUT as err:
            print(f"jaxnav: error: {_message(err)}", file=sys.stderr)
            return 2
    seen = set()
    for w in caught:  # after the output, one line each
        line = f"jaxnav: warning: {_message(w.message)}"
        if line not in seen:
            seen.add(line)
            print(line, file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
