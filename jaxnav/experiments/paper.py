"""The main job: the paper's tables and figures plus a seeded statistical study.

:func:`reproduce` writes into ``out_dir``: ``tables.csv`` (Tables I-III, traditional
vs improved A* on the built-in 15x15, 30x30, 45x45 maps), ``fig7.png`` ...
``fig10.png``, ``fig10.gif``, ``random_scenarios.csv`` (one row per mission),
``random_summary.csv``, ``results.json`` and ``report.md``. All writes are atomic
(temporary file, then ``os.replace``). Progress goes to stderr through tqdm.

Resuming: each of the three stages (A* tables, figure runs, random study) saves its
result in ``stages/<name>.json`` with a fingerprint of its settings and the
jax/numpy/jaxnav versions; a rerun into the same folder reuses every stage whose
fingerprint matches (and whose files are still there) and recomputes the rest, so an
interrupted run loses at most the stage in flight. ``fresh=True`` (``jaxnav
reproduce --fresh``) recomputes everything; use it after editing jaxnav's code (the
fingerprint sees the version number, not the source).

The statistical study (:func:`random_study`): seeded 30x30 random maps, random start
and goal, 4 pop-up discs (half of them moving) placed on or near the improved A*
path; three methods on the same scenarios: traditional A* + traditional DWA
(phi = 0, the traditional path's key nodes as targets), improved A* + traditional
DWA, and the fusion (improved A* + Head_smooth, phi > 0). All missions run in one
flat vmapped batch (:func:`jaxnav.batch.simulate_flat`).
"""

from __future__ import annotations

import csv
import io
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from jaxnav import provenance
from jaxnav.atomic import atomic_path

__all__ = ["reproduce", "astar_tables", "random_study", "STUDY_WEIGHTS", "METHODS"]

# weights of the built-in scenarios and the study (alpha, beta, gamma, phi): the
# paper's alpha, beta, gamma and the preset's phi (presets.paper_weights())
STUDY_WEIGHTS = (0.4, 0.1, 0.5, 0.2)
METHODS = ("traditional A* + traditional DWA", "improved A* + traditional DWA",
           "fusion (improved A* + Head_smooth)")  # fmt: skip
# obstacle fraction of the random 30x30 maps: the 20 % gives 61-77 % "stuck"
# missions (DWA local minima among the dense blocks, none of them blocked by the discs),
# so the study runs at 10 %; random_study(density=0.2) reproduces the 20 % numbers
DENSITY = 0.1
_METHOD_SETUP = (("traditional", 0.0), ("improved", 0.0), ("improved", 1.0))


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def astar_tables(repeats: int = 20) -> list[dict]:
    """Tables I-III: traditional vs improved A* on the built-in paper maps.

    Returns one row per (map, planner): median planning time over ``repeats`` calls,
    path length [m], turning points, nodes expanded.
    """
    from jaxnav import astar, mapio

    problems = mapio.paper_problems()
    rows = []
    for table, name in zip(("I", "II", "III"), sorted(problems), strict=False):
        grid = mapio.builtin_map(name)
        start, goal = problems[name]
        for planner in ("traditional", "improved"):
            opts = astar.planner_options(planner)
            times = []
            for _ in range(repeats):
                res = astar.plan(grid, start, goal, opts)
                times.append(res.time_s)
            rows.append({
                "table": table, "map": name, "planner": planner,
                "time_ms": 1e3 * statistics.median(times),
                "length_m": res.length, "turns": res.turns,
                "expanded": res.expanded, "success": res.success,
            })  # fmt: skip
    return rows


def random_study(n: int = 200, seed: int = 0, max_steps: int = 1200, progress=True,
                 density=None, placement: str = "passable"):  # fmt: skip
    """The >= 200-scenario statistics (see the module docstring and
    :mod:`jaxnav.randomstudy`): 30x30 maps at ``density`` (default ``DENSITY``)
    obstacle fraction, start and goal >= 15 m apart, 4 discs of 0.3 m that pop up
    3 m ahead of the robot, placed by ``placement``.

    Returns:
        ``(rows, summary, info)``: one dict per mission (with ``blocked``: the discs
        cut every route, and for collisions what was hit), one per method, and the
        settings used.
    """
    from tqdm import tqdm

    from jaxnav import batch, dwa, mission, presets, randomstudy
    from jaxnav.types import Weights

    cfg = mission.MissionConfig(max_steps=max_steps, max_key_nodes=64)
    robot = presets.paper_robot()
    params = mission.make_params(max_time=max_steps * cfg.dwa.dt)
    specs, cmaps, weights, meta = [], [], [], []
    a, b, c, phi = STUDY_WEIGHTS
    bar = tqdm(total=n, desc="random scenarios", disable=not progress, file=sys.stderr)
    density = DENSITY if density is None else density
    need = float(robot.radius + robot.safety)
    scen = {}
    last = seed - 1
    for s, grid, start, goal, obs in randomstudy.study_scenarios(
        n, seed, density=density, placement=placement
    ):
        last = s
        discs = [(o.x, o.y, o.radius) for o in obs]
        cut = randomstudy.blocked(grid, start[:2], goal, discs, need)
        scen[s] = (grid, obs)
        cm = dwa.make_clearance_map(grid)
        for m, (planner, use_phi) in enumerate(_METHOD_SETUP):
            targets, plan = mission.global_plan(grid, start[:2], goal, planner, 0.2)
            spec = mission.make_spec(start, goal, targets, obs, robot, params, cfg)
            specs.append(spec)
            cmaps.append(cm)
            weights.append(Weights(*np.float32([a, b, c, phi * use_phi])))
            meta.append({"seed": s, "method": METHODS[m],
                         "plan_length": plan.length, "plan_turns": plan.turns,
                         "blocked": cut})
        bar.update(1)
    bar.close()
    t0 = time.perf_counter()
    met, traj, steps_run = batch.simulate_flat(
        batch.stack_pytrees(specs), batch.stack_clearance_maps(cmaps),
        batch.stack_pytrees(weights), cfg,
        per_robot_map=True, chunk=150,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    rows = []
    for k, info in enumerate(meta):
        rows.append({**info, "reason": mission.REASONS[int(met.reason[k])],
                     **{f: float(getattr(met, f)[k]) for f in (
                         "time_s", "path_length", "mean_abs_dw", "max_abs_dw",
                         "mean_abs_curvature", "min_clearance")},
                     "turns": int(met.turns[k]), "hit": "", "robot_at_rest": "",
                     "disc_age_s": float("nan")})  # fmt: skip
        if rows[-1]["reason"] == "collision":
            grid, obs = scen[info["seed"]]
            st = int(met.steps[k])
            rows[-1].update(randomstudy.collision_kind(
                grid, obs, met.obs_t_on[k], traj[k, st], st * cfg.dwa.dt,
                float(robot.radius)))  # fmt: skip
    ok_all = {
        s for s in {r["seed"] for r in rows}
        if all(r["reason"] == "success" for r in rows if r["seed"] == s)
    }
    summary = []
    for name in METHODS:
        rs = [r for r in rows if r["method"] == name]
        succ = [r for r in rs if r["reason"] == "success"]
        common = [r for r in succ if r["seed"] in ok_all]
        def mean(xs, f):
            return float(np.mean([x[f] for x in xs])) if xs else float("nan")

        summary.append({
            "method": name, "n": len(rs),
            "success_rate": len(succ) / len(rs),
            "collision_rate": sum(r["reason"] == "collision" for r in rs) / len(rs),
            "stuck_rate": sum(r["reason"] == "stuck" for r in rs) / len(rs),
            "timeout_rate": sum(r["reason"] == "timeout" for r in rs) / len(rs),
            "blocked_rate": sum(r["blocked"] for r in rs) / len(rs),
            "stuck_blocked_rate": sum(r["reason"] == "stuck" and r["blocked"]
                                      for r in rs) / len(rs),
            "success_rate_unblocked": len([r for r in succ if not r["blocked"]])
            / max(1, sum(not r["blocked"] for r in rs)),
            "collisions_at_rest": sum(r["reason"] == "collision"
                                      and r["robot_at_rest"] is True for r in rs),
            "n_common_success": len(common),
            "time_s_common": mean(common, "time_s"),
            "path_length_common": mean(common, "path_length"),
            "mean_abs_dw_common": mean(common, "mean_abs_dw"),
            "curvature_common": mean(common, "mean_abs_curvature"),
            "time_s_success": mean(succ, "time_s"),
            "path_length_success": mean(succ, "path_length"),
        })  # fmt: skip
    info = {"n_scenarios": n, "first_seed": seed, "seeds_tried": last - seed + 1,
            "max_steps": max_steps, "dt": cfg.dwa.dt, "weights": STUDY_WEIGHTS,
            "density": density, "placement": placement,
            "missions": len(rows), "scan_steps_run": steps_run,
            "batch_wall_s": wall}  # fmt: skip
    return rows, summary, info


def _figure_runs(out: Path, cfg, progress: bool) -> dict:
    """Figs 7-10 and the GIF from the built-in scenarios."""
    from dataclasses import replace

    from tqdm import tqdm

    from jaxnav import mission, plot_mission
    from jaxnav.astar import plan_xy, planner_options
    from jaxnav.scenario import load_scenario
    from jaxnav.types import Weights

    results = {}
    steps = tqdm(total=5, desc="figures", disable=not progress, file=sys.stderr)
    sc7 = load_scenario("fig7")
    r7 = mission.simulate(sc7, cfg)
    trad = plan_xy(sc7.grid, sc7.start[:2], sc7.goal, planner_options("traditional"))
    impr = plan_xy(sc7.grid, sc7.start[:2], sc7.goal, planner_options("improved"))
    blocked = {}
    for name, p in (("traditional", trad), ("improved", impr)):
        d = [np.min(np.hypot(*(p.xy - (o.x, o.y)).T)) for o in sc7.obstacles]
        near = zip(d, sc7.obstacles, strict=True)
        blocked[name] = [bool(x < o.radius + 0.7) for x, o in near]
    plot_mission.plot_mission(
        sc7.grid, r7, out / "fig7.png",
        title=f"Fig. 7: discs on both A* paths; fusion: {r7.reason}",
        paths=[("traditional A* path", trad.xy, "tab:purple")],
    )  # fmt: skip
    results["fig7"] = {**r7.to_json(), "discs_on_path": blocked}
    steps.update(1)
    sc8 = load_scenario("fig8")
    w_trad = Weights(*(sc8.weights[:3] + (0.0,)))
    sc8_trad = replace(sc8, planner="none", weights=w_trad)
    r8t, r8i = mission.simulate(sc8_trad, cfg), mission.simulate(sc8, cfg)
    plot_mission.plot_missions(
        sc8.grid, [r8t, r8i],
        ["traditional DWA (phi = 0, goal as target)",
         "improved DWA (phi > 0, improved A* key nodes)"],
        out / "fig8.png", "Fig. 8: a wide obstacle group",
    )  # fmt: skip
    results["fig8_traditional"], results["fig8_improved"] = r8t.to_json(), r8i.to_json()
    steps.update(1)
    sc9 = load_scenario("fig9")
    r9 = mission.simulate(sc9, cfg)
    plot_mission.plot_curvature(sc9.grid, r9, out / "fig9.png",
                                "Fig. 9: improved A* polyline vs fusion trajectory")
    s, k = plot_mission.polyline_curvature(r9.plan.key_xy)
    results["fig9"] = {**r9.to_json(), "polyline_max_vertex_curvature": float(k.max()),
                       "polyline_turn_angles_deg": np.degrees(
                           np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(
                               *np.diff(r9.plan.key_xy, axis=0).T[::-1])))))).tolist()}
    steps.update(1)
    sc10 = load_scenario("fig10")
    r10 = mission.simulate(sc10, cfg)
    plot_mission.plot_mission(sc10.grid, r10, out / "fig10.png",
                              title=f"Fig. 10: four pop-up discs; {r10.reason}")
    results["fig10"] = r10.to_json()
    steps.update(1)
    plot_mission.animate_mission(sc10.grid, r10, out / "fig10.gif")
    steps.update(1)
    steps.close()
    for v in results.values():
        v.pop("trajectory", None)
    return results


def _md_table(rows: list[dict], fmt: str = ".3g") -> str:
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        cells = [format(v, fmt) if isinstance(v, float) else str(v) for v in r.values()]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _report(tables, figs, study, versions, settings) -> str:
    rows, summary, info = study
    fig_rows = [
        {"run": k, **{f: v[f] for f in ("reason", "time_s", "path_length",
                                         "min_clearance", "turns", "mean_abs_dw",
                                         "mean_abs_curvature")}}
        for k, v in figs.items()
    ]  # fmt: skip
    return "\n\n".join([
        "# jaxnav reproduce report",
        f"Settings: `{json.dumps(settings)}`  \nVersions: `{json.dumps(versions)}`",
        "## Tables I-III: traditional vs improved A* (built-in maps; the paper's "
        "maps are not published, see jaxnav/maps/paper_maps.toml)",
        _md_table(tables),
        "## Figs. 7-10 (built-in scenarios jaxnav/scenarios/fig*.toml)",
        _md_table(fig_rows),
        "Fig. 7 discs within 0.7 m of each A* path (traditional, improved): "
        f"`{figs['fig7']['discs_on_path']}`. Fig. 9 improved A* turn angles [deg]: "
        f"`{[round(a, 1) for a in figs['fig9']['polyline_turn_angles_deg']]}`.",
        "## Random scenarios",
        f"Inputs: `{json.dumps(info)}`. Weights (alpha, beta, gamma, phi) = "
        f"{STUDY_WEIGHTS}; the traditional-DWA methods use phi = 0. Time, length, "
        "|dw| and curvature `_common` are means over the scenarios that all three "
        "methods solved; `_success` over each method's own successes.",
        _md_table(summary),
        "`blocked_rate`: scenarios whose discs, at their spawn points, cut every route "
        "(configuration space of robot centres with gap >= safety, 0.1 m raster); "
        "`stuck_blocked_rate`: stuck missions among them (unavoidable: there is no "
        "replanning). `collisions_at_rest`: collisions where a moving disc hit the "
        "robot while it stood (|v| < 0.05 m/s), see jaxnav/randomstudy.py.",
        "Note: every run uses the paper's weights (0.4, 0.1, 0.5) and phi = 0.2 "
        "(phi = 0 for traditional DWA). Dist is Fox et al.'s dist(v, w), the arc "
        "length along the curvature w / v to the first point closer than the safety "
        "distance, capped (see jaxnav/costs.py); with the earlier Dist, the minimum "
        "clearance over a fixed-time rollout, slower samples always scored higher and "
        "these weights made the DWA stall in front of obstacles. "
        "Results are reported as they come out.",
    ]) + "\n"  # fmt: skip


_STAGE_VERSIONS = ("jax", "numpy", "jaxnav")


def _stage(out: Path, name: str, key: dict, compute, needs=(), fresh=False):
    """``(result, reused)``: a stage's result, reused from ``out/stages/<name>.json``
    when it was computed with the same ``key`` and versions and the files ``needs``
    still exist; else computed and saved (JSON: tuples come back as lists)."""
    env = provenance.versions()
    fp = provenance.fingerprint(
        {"key": key, "versions": {k: env[k] for k in _STAGE_VERSIONS}}
    )
    path = out / "stages" / f"{name}.json"
    if not fresh and path.is_file() and all((out / f).is_file() for f in needs):
        try:
            saved = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            saved = {}
        if saved.get("fingerprint") == fp:
            return saved["result"], True
    result = compute()
    record = {"fingerprint": fp, "key": key, "result": result}
    _write_text(path, json.dumps(record, default=float))
    return json.loads(json.dumps(result, default=float)), False


def reproduce(
    out_dir="reproduce_out", quick: bool = False, progress: bool = True, fresh=False
):
    """Run the main job and write every output (see the module docstring).

    Args:
        out_dir: output folder (created).
        quick: reduced setting for tests (3 A* repeats, 6 random scenarios, shorter
            missions); the figures still come from the full built-in scenarios.
        progress: tqdm progress bars on stderr.
        fresh: recompute every stage even if ``out_dir/stages`` holds it.

    Returns:
        A dict with ``tables``, ``figures``, ``summary``, ``info``, ``files`` and
        ``settings["resumed_stages"]``.
    """
    from jaxnav import mission

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"quick": quick, "a_star_repeats": 3 if quick else 20,
                "n_random": 6 if quick else 200,
                "random_max_steps": 300 if quick else 1200}  # fmt: skip
    resumed = []
    reps = settings["a_star_repeats"]
    tables, hit = _stage(out, "tables", {"repeats": reps},
                         lambda: astar_tables(reps), fresh=fresh)  # fmt: skip
    resumed += ["tables"] * hit
    _write_text(out / "tables.csv", _csv(tables))
    cfg = mission.MissionConfig(max_steps=1200, max_key_nodes=64)
    figure_files = ("fig7.png", "fig8.png", "fig9.png", "fig10.png", "fig10.gif")
    figs, hit = _stage(out, "figures", {"max_steps": cfg.max_steps},
                       lambda: _figure_runs(out, cfg, progress), figure_files,
                       fresh)  # fmt: skip
    resumed += ["figures"] * hit
    n, steps = settings["n_random"], settings["random_max_steps"]
    key = {"n": n, "seed": 0, "max_steps": steps, "density": DENSITY,
           "placement": "passable"}  # fmt: skip
    study, hit = _stage(out, "random", key, lambda: random_study(n, 0, steps, progress),
                        fresh=fresh)  # fmt: skip
    resumed += ["random"] * hit
    settings["resumed_stages"] = resumed
    rows, summary, info = study
    _write_text(out / "random_scenarios.csv", _csv(rows))
    _write_text(out / "random_summary.csv", _csv(summary))
    versions = provenance.versions()
    settings["wall_s"] = time.perf_counter() - t0
    result = {"tables": tables, "figures": figs, "summary": summary, "info": info,
              "settings": settings, "versions": versions}  # fmt: skip
    _write_text(out / "results.json", json.dumps(result, indent=1, default=float))
    _write_text(out / "report.md", _report(tables, figs, study, versions, settings))
    files = [p.name for p in out.iterdir() if not p.name.startswith(".")]
    result["files"] = sorted(files)
    return result
