"""The ``jaxnav`` command: parse, call the library, print; no logic of its own.

Each subcommand is a pair ``_add_<cmd>(subparsers)`` / ``_cmd_<cmd>(args) -> int``
registered in :data:`COMMANDS`. Bad input (unreadable files, bad coordinates, a
blocked start) exits with status 2 and one line ``jaxnav: error: ...`` on stderr.
Coordinates on the command line are cells ``X,Y`` = ``(col, line)``, as in MovingAI
``.scen`` files. Only the NumPy side is imported at the top: ``jaxnav --help``,
``plan`` and ``scen`` never load jax; the other commands import what they run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable

from jaxnav.maps.builtin import load_map
from jaxnav.planning import astar, scen
from jaxnav.planning.route import A_STAR_KINDS, planner_options

__all__ = ["main", "COMMANDS"]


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
        print(json.dumps(out))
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
        print(json.dumps({"map": grid.name, "scen": str(args.scen),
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


# --------------------------------------------------------------------- simulate


def _add_simulate(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="run one closed-loop mission from a scenario TOML file"
    )
    p.add_argument("scenario", help="a scenario .toml file or a built-in name (fig10)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure of the run")
    p.add_argument("--gif", metavar="FILE.gif", help="write an animation of the run")


def _cmd_simulate(args) -> int:
    from jaxnav.experiments.scenario import load_scenario
    from jaxnav.mission.result import simulate
    from jaxnav.plot.mission import animate_mission, plot_mission

    scenario = load_scenario(args.scenario)
    result = simulate(scenario)
    if args.plot:
        plot_mission(scenario.grid, result, args.plot)
    if args.gif:
        animate_mission(scenario.grid, result, args.gif)
    out = result.to_json()
    if args.json:
        print(json.dumps(out))
    else:
        for key in ("success", "collided", "reason", "time_s", "path_length",
                    "min_clearance", "steps"):  # fmt: skip
            value = out[key]
            text = f"{value:.3f}" if isinstance(value, float) else str(value)
            print(f"{key:<14} {text}")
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


def _cmd_reproduce(args) -> int:
    from jaxnav.experiments.paper import reproduce

    res = reproduce(
        args.out, quick=args.quick, progress=not args.no_progress, fresh=args.fresh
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


def _cmd_sweep(args) -> int:
    from jaxnav.experiments.study import load_study
    from jaxnav.experiments.sweep import run_study

    res = run_study(load_study(args.study), args.out, progress=not args.no_progress)
    best = res.summary.sort_values("success_rate", ascending=False, kind="stable")
    print(
        f"{len(res.table)} missions in {res.n_chunks} chunks ({res.n_resumed} "
        f"resumed) -> {os.path.join(args.out, 'results.parquet')}, summary.csv"
    )
    print(best.head(5).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return 0


# ---------------------------------------------------------------------- driver

COMMANDS: list[tuple[str, Callable, Callable]] = [
    ("plan", _add_plan, _cmd_plan),
    ("scen", _add_scen, _cmd_scen),
    ("simulate", _add_simulate, _cmd_simulate),
    ("reproduce", _add_reproduce, _cmd_reproduce),
    ("sweep", _add_sweep, _cmd_sweep),
]


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="jaxnav", description="Improved A* + DWA path planning (jaxnav)."
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="CMD")
    for _, add, _ in COMMANDS:
        add(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 no path, 2 bad input)."""
    try:
        args = _parser().parse_args(argv)
        run = {name: cmd for name, _, cmd in COMMANDS}[args.command]
        return run(args)
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        sys.stdout = open(os.devnull, "w")  # as the Python docs advise
        return 1
    except (ValueError, OSError) as err:
        message = str(err).strip().splitlines()[0] if str(err).strip() else repr(err)
        if isinstance(err, _UsageError) and message.startswith("jaxnav"):
            message = message.split(": ", 1)[-1]
        print(f"jaxnav: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
