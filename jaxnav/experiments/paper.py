"""The main job (``jaxnav reproduce``): the paper's tables and figures plus the
seeded random study.

:func:`reproduce` writes into ``out_dir``: ``tables.csv`` (Tables I-III, traditional
vs improved A* on the built-in 15x15, 30x30, 45x45 maps), ``fig4.png`` ...
``fig6.png`` (both A* paths on each of those maps), ``fig7.png`` ... ``fig10.png``,
``fig10.gif``, ``random_scenarios.csv`` (one row per mission of
:func:`~jaxnav.experiments.random_suite.random_study`), ``random_summary.csv``,
``results.json`` and ``report.md`` (every figure embedded, every table at most 10
columns wide), every file atomically. Progress goes to stderr.

Resuming: each of the three stages (A* tables, figure runs, random study) is a
:func:`~jaxnav.experiments.records.stage` in ``out_dir/stages/<name>.json``, reused by
a rerun with the same settings and versions (and, for the figures, their files still
there); ``fresh=True`` recomputes everything (use it after editing jaxnav's code: the
fingerprint sees the version number, not the source).

Every input is checked before the first stage (:func:`check_inputs`): the output
folder, BARN's folder and the BARN stage's saved results, so that a typo in
``--barn`` fails at once, not after the other stages.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from jaxnav.atomic import check_target
from jaxnav.experiments import records
from jaxnav.experiments.random_suite import CONFIGS, DENSITY, random_study
from jaxnav.experiments.scenario import load_scenario
from jaxnav.experiments.study import parse_study
from jaxnav.experiments.sweep import check_out, run_study
from jaxnav.experiments.tables import mean_of, outcome_rates, to_csv, to_markdown
from jaxnav.maps import barn
from jaxnav.maps.builtin import builtin_map, paper_problems
from jaxnav.mission.planner import Planner
from jaxnav.mission.result import simulate
from jaxnav.mission.spec import MissionConfig
from jaxnav.planning import astar
from jaxnav.planning.geometry import polyline_curvature, turn_angles
from jaxnav.planning.route import A_STAR_KINDS, planner_options
from jaxnav.plot import mission as plot_mission
from jaxnav.plot.grid import plot_plans
from jaxnav.presets import PAPER_WEIGHTS
from jaxnav.types import Weights

__all__ = ["reproduce", "check_inputs", "astar_tables", "figure_runs", "report"]

_PLAN_COLORS = {"traditional": "tab:purple", "improved": "tab:red"}
_ASTAR_FIGURES = {"I": 4, "II": 5, "III": 6}  # Table -> the paper's figure of its map
# the files of the figure stage and their captions in report.md
_FIGURE_CAPTIONS = {
    "fig7.png": "Fig. 7: discs on both A* paths (the paper as written)",
    "fig8.png": "Fig. 8: traditional DWA, improved DWA and improved DWA with the "
    "planning aids around a wide obstacle group",
    "fig9.png": "Fig. 9: improved A* polyline vs the fusion trajectory, and their "
    "curvature",
    "fig10.png": "Fig. 10: four pop-up discs, as written and with the planning aids",
    "fig10.gif": "Fig. 10 as an animation (the paper as written)",
}
_FIGURE_FILES = tuple(_FIGURE_CAPTIONS)
_FIGURE_COLUMNS = (
    "reason",
    "failure",
    "time_s",
    "path_length",
    "min_clearance",
    "turns",
    "mean_abs_dw",
    "mean_abs_curvature",
)


def astar_tables(repeats: int = 20, figures: Path | None = None) -> list[dict]:
    """Tables I-III: traditional vs improved A* on the built-in paper maps, and,
    into the folder ``figures``, the paper's Figs. 4-6 (``fig4.png`` ...
    ``fig6.png``): on each map both paths, drawn from the same plans.

    Returns one row per (map, planner): median planning time over ``repeats`` calls,
    path length [m], turning points, nodes expanded.
    """
    problems = paper_problems()
    rows = []
    for table, name in zip(("I", "II", "III"), sorted(problems), strict=False):
        grid = builtin_map(name)
        start, goal = problems[name]
        plans = []
        for planner in A_STAR_KINDS:
            opts = planner_options(planner)
            times = []
            for _ in range(repeats):
                res = astar.plan(grid, start, goal, opts)
                times.append(res.time_s)
            plans.append((f"{planner} A*", res, _PLAN_COLORS[planner]))
            rows.append(
                {
                    "table": table,
                    "map": name,
                    "planner": planner,
                    "time_ms": 1e3 * statistics.median(times),
                    "length_m": res.length,
                    "turns": res.turns,
                    "expanded": res.expanded,
                    "success": res.success,
                }
            )
        if figures is not None:
            file, caption = _astar_figure(table, name)
            plot_plans(grid, plans, Path(figures) / file, caption)
    return rows


def _astar_figure(table: str, name: str) -> tuple[str, str]:
    """The file and caption of the figure of Table ``table``'s map ``name``."""
    k = _ASTAR_FIGURES[table]
    caption = f"Fig. {k} (Table {table}): traditional vs improved A* on {name}"
    return f"fig{k}.png", caption


def _planner_record(config: str) -> dict:
    return (Planner.paper() if config == "paper" else Planner()).to_dict()


def _paper(scenario):
    """The scenario with every aid off: the paper's method as written."""
    return replace(scenario, planner=Planner.paper(scenario.planner.kind))


_CONFIG_LABELS = ("the paper as written", "with the planning aids")


def figure_runs(out: Path, cfg: MissionConfig, progress: bool) -> dict:
    """Figs 7-10 and the GIF from the built-in scenarios, each run as the paper
    wrote it (every aid off) and with the planning aids (the scenario files'
    defaults); returns each run's
    :meth:`~jaxnav.mission.result.MissionResult.to_json` (without the trajectory)
    and the figure-specific numbers. Keys: ``fig7`` (paper) and ``fig7_aids``."""
    results = {}
    steps = tqdm(total=5, desc="figures", disable=not progress, file=sys.stderr)
    sc7 = load_scenario("fig7")
    r7, r7a = simulate(_paper(sc7), cfg), simulate(sc7, cfg)
    paths = {
        name: astar.plan_xy(sc7.grid, sc7.start[:2], sc7.goal, planner_options(name))
        for name in A_STAR_KINDS
    }
    blocked = {}
    for name, p in paths.items():
        d = [np.min(np.hypot(*(p.xy - (o.x, o.y)).T)) for o in sc7.obstacles]
        near = zip(d, sc7.obstacles, strict=True)
        blocked[name] = [bool(x < o.radius + 0.7) for x, o in near]
    plot_mission.plot_mission(
        sc7.grid,
        r7,
        out / "fig7.png",
        title=f"Fig. 7: discs on both A* paths; fusion: {r7.reason}",
        paths=[("traditional A* path", paths["traditional"].xy, "tab:purple")],
    )
    results["fig7"] = {**r7.to_json(), "discs_on_path": blocked}
    results["fig7_aids"] = r7a.to_json()
    steps.update(1)
    sc8 = load_scenario("fig8")
    trad = replace(
        sc8, planner=Planner.paper("none"), weights=Weights(*sc8.weights[:3], 0.0)
    )
    r8t, r8i, r8a = simulate(trad, cfg), simulate(_paper(sc8), cfg), simulate(sc8, cfg)
    labels = [
        "traditional DWA (phi = 0, goal as target)",
        "improved DWA (phi > 0, improved A* key nodes)",
        "improved DWA with the planning aids",
    ]
    plot_mission.plot_missions(
        sc8.grid,
        [r8t, r8i, r8a],
        labels,
        out / "fig8.png",
        "Fig. 8: a wide obstacle group",
    )
    results["fig8_traditional"], results["fig8_improved"] = r8t.to_json(), r8i.to_json()
    results["fig8_improved_aids"] = r8a.to_json()
    steps.update(1)
    sc9 = load_scenario("fig9")
    r9, r9a = simulate(_paper(sc9), cfg), simulate(sc9, cfg)
    title = "Fig. 9: improved A* polyline vs fusion trajectory"
    plot_mission.plot_curvature(sc9.grid, r9, out / "fig9.png", title)
    _, kappa = polyline_curvature(r9.plan.key_xy)
    results["fig9"] = {
        **r9.to_json(),
        "polyline_max_vertex_curvature": float(kappa.max()),
        "polyline_turn_angles_deg": np.degrees(turn_angles(r9.plan.key_xy)).tolist(),
    }
    results["fig9_aids"] = r9a.to_json()
    steps.update(1)
    sc10 = load_scenario("fig10")
    r10, r10a = simulate(_paper(sc10), cfg), simulate(sc10, cfg)
    title = f"Fig. 10: four pop-up discs ({r10.reason} / {r10a.reason})"
    plot_mission.plot_missions(
        sc10.grid, [r10, r10a], list(_CONFIG_LABELS), out / "fig10.png", title
    )
    results["fig10"], results["fig10_aids"] = r10.to_json(), r10a.to_json()
    steps.update(1)
    plot_mission.animate_mission(sc10.grid, r10, out / "fig10.gif")
    steps.update(1)
    steps.close()
    for v in results.values():
        v.pop("trajectory", None)
    return results


# the random study's summary in report.md, a table per group of columns (all of
# them are in random_summary.csv)
_SUMMARY_TABLES = (
    ("Outcomes", ("n", "success_rate", "collision_rate", "stuck_rate",
                  "timeout_rate", "collisions_at_rest", "main_failure")),
    ("Blocked routes", ("blocked_rate", "stuck_blocked_rate",
                        "success_rate_unblocked")),
    ("Time, length and smoothness", ("n_common_success", "time_s_common",
                                     "path_length_common", "mean_abs_dw_common",
                                     "curvature_common", "time_s_success",
                                     "path_length_success")),
)  # fmt: skip


def _image(file: str, caption: str) -> str:
    return f"![{caption}]({file})"  # relative: the report renders where it lies


def report(tables, figs, study, versions, settings, barn_rows=None) -> str:
    """The text of ``report.md``: every figure of the folder embedded (relative
    paths), every table at most 10 columns wide (the CSV files hold them whole)."""
    rows, summary, info = study
    fig_rows = [
        {"run": k, **{f: v[f] for f in _FIGURE_COLUMNS}} for k, v in figs.items()
    ]
    turn_angles_deg = [round(a, 1) for a in figs["fig9"]["polyline_turn_angles_deg"]]
    maps = {r["table"]: r["map"] for r in tables}
    astar_figures = [_image(*_astar_figure(t, maps[t])) for t in _ASTAR_FIGURES]
    summary_tables = []
    for title, columns in _SUMMARY_TABLES:
        summary_tables += [
            f"### {title}",
            to_markdown(summary, columns=("config", "method", *columns)),
        ]
    parts = [
        "# jaxnav reproduce report",
        f"Settings: `{json.dumps(settings)}`  \nVersions: `{json.dumps(versions)}`",
        "## Tables I-III: traditional vs improved A* (built-in maps; the paper's "
        "maps are not published, see jaxnav/maps/paper_maps.toml)",
        to_markdown(tables),
        "## Figs. 4-6: the paths of Tables I-III",
        "Both A* paths on each map (dotted: the cell path; solid: the final path "
        "through its key nodes; the legend gives each one's key nodes, turns and "
        "length).",
        *astar_figures,
        "## Figs. 7-10 (built-in scenarios jaxnav/scenarios/fig*.toml)",
        "Each run as the paper wrote it (every aid off) and, `_aids`, with the "
        "planning aids (configuration-space A*, route guidance, recovery, "
        "replanning; jaxnav/mission/planner.py). The figures show the paper's runs "
        "(Figs. 8 and 10 beside the aided ones).",
        to_markdown(fig_rows),
        "Fig. 7 discs within 0.7 m of each A* path (traditional, improved): "
        f"`{figs['fig7']['discs_on_path']}`. Fig. 9 improved A* turn angles [deg]: "
        f"`{turn_angles_deg}`.",
        *(_image(f, c) for f, c in _FIGURE_CAPTIONS.items()),
        "## Random scenarios",
        f"Inputs: `{json.dumps(info)}`. Weights (alpha, beta, gamma, phi) = "
        f"{tuple(PAPER_WEIGHTS)}; the traditional-DWA methods use phi = 0. Each "
        "method as the paper wrote it (`config = paper`) and with the planning aids "
        "(`aids`). Time, length, |dw| and curvature `_common` are means over the "
        "scenarios that all three methods of the configuration solved; `_success` "
        "over each method's own successes; `main_failure` the most common failure "
        "class. Every column is also in `random_summary.csv`, one row per method, "
        "and every mission in `random_scenarios.csv`.",
        *summary_tables,
        "`blocked_rate`: scenarios whose discs, at their spawn points, cut every route "
        "(configuration space of robot centres with gap >= safety, 0.1 m raster); "
        "`stuck_blocked_rate`: stuck missions among them (unavoidable without "
        "replanning). `collisions_at_rest`: collisions where a moving disc hit the "
        "robot while it stood (|v| < 0.05 m/s), see "
        "jaxnav/experiments/random_suite.py.",
        "Note: every run uses the paper's weights (0.4, 0.1, 0.5) and phi = 0.2 "
        "(phi = 0 for traditional DWA). Dist is Fox et al.'s dist(v, w), the arc "
        "length along the curvature w / v to the first point closer than the safety "
        "distance, capped (see jaxnav/control/costs.py); with the earlier Dist, the "
        "minimum clearance over a fixed-time rollout, slower samples always scored "
        "higher and these weights made the DWA stall in front of obstacles. "
        "Results are reported as they come out.",
    ]
    if barn_rows:
        base = BARN_BASELINE
        parts += [
            "## BARN (jaxnav/maps/barn.py)",
            "The Jackal's disc (radius 0.2 m + safety 0.1 m), the paper's weights, "
            "BARN's start, goal, 1 m goal radius and 100 s limit; one run per world "
            "(the simulation is deterministic; BARN's protocol averages 10 Gazebo "
            "runs). `jackal`: v <= 0.5 m/s (move_base's limits); `jackal_fast`: "
            "v <= 2 m/s, the Jackal's full speed. `paper`: the paper's method as "
            "written; `known`: every aid on, given the map; `sensed`: every aid on, "
            "knowing only what its lidar has seen (the Jackal's Hokuyo, 720 beams "
            "over 270 degrees a step, BARN's costmap ranges). `score`: BARN's "
            "`success * OT / clip(AT, 2 OT, 8 OT)`, at most 0.5. The published "
            "move_base DWA baseline on the 50 protocol worlds: success "
            f"{base['success']}, collision {base['collision']}, timeout "
            f"{base['timeout']}, through a 2-D lidar alone; the BARN Challenge's "
            "entries, also lidar-only at up to 2 m/s, report "
            "simulation scores of about 0.40-0.45. Those ran in Gazebo (physics, "
            "wheel slip, a rectangular footprint); here the robot is a kinematic "
            "unicycle disc, so compare the rows, not the decimals.",
            to_markdown(barn_rows),
        ]
    return "\n\n".join(parts) + "\n"


BARN_BASELINE = {"success": 0.88, "collision": 0.048, "timeout": 0.072}  # move_base
# The BARN stage's configurations: (label, robot preset, planner variant); each
# preset's planners run as one study in its own folder (out/barn, out/barn_fast).
BARN_CONFIGS = (
    ("paper", "jackal", {"name": "paper", "kind": "improved", "paper": True}),
    ("known", "jackal", {"name": "known", "kind": "improved", "map": "known"}),
    ("sensed", "jackal", {"name": "sensed", "kind": "improved", "map": "sensed"}),
    ("known, fast", "jackal_fast",
     {"name": "known, fast", "kind": "improved", "map": "known"}),
    ("sensed, fast", "jackal_fast",
     {"name": "sensed, fast", "kind": "improved", "map": "sensed"}),
)  # fmt: skip
_BARN_FOLDERS = {"jackal": "barn", "jackal_fast": "barn_fast"}
# what each row is compared with (BARN's README and the BARN Challenge's reports)
BARN_REFERENCE = {
    "paper": "",
    "known": "",
    "sensed": "move_base DWA (lidar only, v <= 0.5): success 0.88 on the 50 worlds",
    "known, fast": "",
    "sensed, fast": "challenge entries (lidar only, v <= 2, Gazebo): score about "
    "0.40-0.45 of 0.5",
}


def barn_study(barn_dir, worlds=None, preset: str = "jackal"):
    """One BARN study of the BARN stage (:func:`barn_stage`): BARN's worlds (default
    all 300) with one robot preset (``"jackal"``, v <= 0.5 m/s, or
    ``"jackal_fast"``, v <= 2 m/s) and the paper's weights, under that preset's
    configurations of :data:`BARN_CONFIGS` (the paper as written, the robot given the
    map, the robot that sees only its lidar); validating it reads BARN's folder.

    Raises:
        ScenarioError: the folder is not BARN's or lacks some of the ``worlds``
            (one line naming ``--barn``).
    """
    worlds = "0:300" if worlds is None else list(worlds)  # a short error message
    planners = [p for _, robot, p in BARN_CONFIGS if robot == preset]
    return parse_study(
        {
            "study": {"chunk": 300},
            "suite": {"barn": {"data": str(barn_dir), "worlds": worlds,
                               "preset": preset}},  # fmt: skip
            "planners": planners,
        },
        source=f"jaxnav reproduce --barn {barn_dir}",
    )


def barn_stage(barn_dir, out: Path, progress: bool, fresh: bool, worlds=None):
    """BARN's worlds (default all 300) under :data:`BARN_CONFIGS`, the paper's
    weights, as sweeps in ``out/barn`` and ``out/barn_fast`` (resumable); returns
    the summary rows: per configuration, all the worlds run and the 50-world
    protocol among them, beside what each is compared with."""
    tables = []
    for preset, folder in _BARN_FOLDERS.items():
        study = barn_study(barn_dir, worlds, preset)  # the study check_inputs checked
        tables.append(run_study(study, out / folder, progress=progress,
                                fresh=fresh).table)  # fmt: skip
    table = pd.concat(tables, ignore_index=True)
    n_worlds = table["case"].nunique()
    world = table["case"].str.removeprefix("barn-").astype(int)
    rows = []
    for config, preset, _ in BARN_CONFIGS:
        for label, pick in (
            (f"{n_worlds} worlds", world >= 0),
            ("50-world protocol", world.isin(barn.TEST_WORLDS)),
        ):
            g = table[(table["planner"] == config) & pick]
            if not len(g):
                continue
            ok = g[g["success"]]
            rows.append(
                {
                    "config": config,
                    "robot": preset,
                    "worlds": label,
                    "n": len(g),
                    **outcome_rates(g["reason"].tolist()),
                    "score": float(g["score"].mean()),
                    "time_s_success": mean_of(ok["time_s"].tolist()),
                    "main_failure": _most([f for f in g["failure"] if f != "none"]),
                    "reference": BARN_REFERENCE[config],
                }
            )
    return rows


def _most(items) -> str:
    return max(sorted(set(items)), key=list(items).count) if items else ""


def reproduce(
    out_dir="reproduce_out",
    quick: bool = False,
    progress: bool = True,
    fresh=False,
    barn_dir=None,
):
    """Run the main job and write every output (see the module docstring).

    Args:
        out_dir: output folder (created).
        quick: reduced setting for tests (3 A* repeats, 6 random scenarios, shorter
            missions); the figures still come from the full built-in scenarios.
        progress: tqdm progress bars on stderr.
        fresh: recompute every stage even if ``out_dir/stages`` holds it.
        barn_dir: BARN's folder: add the BARN stage (:func:`barn_stage`; with
            ``quick``, the first 10 protocol worlds only).

    Returns:
        A dict with ``tables``, ``figures``, ``summary``, ``info``, ``files`` and
        ``settings["resumed_stages"]``.
    """
    out = Path(out_dir)
    check_inputs(out, quick, fresh, barn_dir)  # before the first stage runs
    out.mkdir(parents=True, exist_ok=True)
    with records.folder_lock(out):  # one run at a time in a folder
        return _reproduce(out, quick, progress, fresh, barn_dir)


_OUTPUT_FILES = ("tables.csv", *_FIGURE_FILES, "random_scenarios.csv",
                 "random_summary.csv", "barn_summary.csv", "results.json",
                 "report.md", "stages/tables.json")  # fmt: skip


def _barn_worlds(quick: bool):
    return barn.TEST_WORLDS[:10] if quick else None


def check_inputs(out_dir, quick: bool = False, fresh: bool = False, barn_dir=None):
    """Refuse, before any stage runs, what :func:`reproduce` would refuse only
    later: an output it cannot write (``out_dir`` a file, no permission, an output
    that is a folder), BARN's folder (``barn_dir``: not BARN's, too few worlds) and
    ``out_dir/barn`` holding another BARN stage's results (unless ``fresh``; e.g.
    a ``quick`` run's). Writes nothing.

    Raises:
        OSError, ScenarioError: one line naming the path or ``--barn``.
    """
    out = Path(out_dir)
    for name in _OUTPUT_FILES:
        check_target(out / name)
    if barn_dir is not None:
        for preset, folder in _BARN_FOLDERS.items():
            study = barn_study(barn_dir, _barn_worlds(quick), preset)
            check_out(study, out / folder, fresh)


def _reproduce(out: Path, quick: bool, progress: bool, fresh: bool, barn_dir):
    t0 = time.perf_counter()
    settings = {
        "quick": quick,
        "a_star_repeats": 3 if quick else 20,
        "n_random": 6 if quick else 200,
        "random_max_steps": 300 if quick else 1200,
    }
    resumed = []
    reps = settings["a_star_repeats"]
    tables, hit = records.stage(
        out,
        "tables",
        {"repeats": reps},
        lambda: astar_tables(reps, out),
        [f"fig{k}.png" for k in _ASTAR_FIGURES.values()],
        fresh,
    )
    resumed += ["tables"] * hit
    records.write_text(out / "tables.csv", to_csv(tables))
    cfg = MissionConfig(max_steps=1200, max_key_nodes=64)
    planners = {c: _planner_record(c) for c in CONFIGS}  # a new default re-runs
    figs, hit = records.stage(
        out,
        "figures",
        {"max_steps": cfg.max_steps, "planners": planners},
        lambda: figure_runs(out, cfg, progress),
        _FIGURE_FILES,
        fresh,
    )
    resumed += ["figures"] * hit
    n, steps = settings["n_random"], settings["random_max_steps"]
    key = {
        "n": n,
        "seed": 0,
        "max_steps": steps,
        "density": DENSITY,
        "placement": "passable",
        "planners": planners,
    }
    study, hit = records.stage(
        out, "random", key, lambda: random_study(n, 0, steps, progress), fresh=fresh
    )
    resumed += ["random"] * hit
    settings["resumed_stages"] = resumed
    rows, summary, info = study
    records.write_text(out / "random_scenarios.csv", to_csv(rows))
    records.write_text(out / "random_summary.csv", to_csv(summary))
    versions = records.versions()
    settings["wall_s"] = time.perf_counter() - t0
    result = {
        "tables": tables,
        "figures": figs,
        "summary": summary,
        "info": info,
        "settings": settings,
        "versions": versions,
    }
    if barn_dir is not None:
        worlds = _barn_worlds(quick)
        result["barn"] = barn_stage(barn_dir, out, progress, fresh, worlds)
        records.write_text(out / "barn_summary.csv", to_csv(result["barn"]))
    records.write_text(out / "results.json", records.dumps(result, indent=1))
    text = report(tables, figs, study, versions, settings, result.get("barn"))
    records.write_text(out / "report.md", text)
    result["files"] = sorted(p.name for p in out.iterdir() if p.name[0] != ".")
    return result
