"""The seeded random-scenario suite: scenario generation, disc placement, the
classification of failures, and the three-method study run on it
(:func:`random_study`, part of ``jaxnav reproduce``).

Scenarios: ``size x size`` random maps at ``density`` (start and goal >= 15 m apart,
4-connected), 4 pop-up discs of 0.3 m on or near the improved A* path, half of them
moving at 0.1-0.2 m/s, each appearing when the robot comes within 3 m of its spawn.

Disc placement (``placement``):

* ``"passable"`` (default): a disc is placed only where the DWA can pass beside it:
  the static clearance at the disc centre is at least ``r + 2 (radius + safety)``
  (a ring of free robot positions, each at least ``radius + safety`` from the map
  and from the disc, goes all around it), and it is at least
  ``trigger + r + radius`` (path distance) from the start, so it never appears
  within reach of the robot. With all discs at their spawn points the free
  configuration space (robot centres with gap >= ``safety`` to the map and to every
  disc) must still connect start and goal.
* ``"legacy"``: the earlier rule (a path point with N(0, 0.25 m) jitter, anywhere
  on 20-85 % of the path), kept to compare.

Failure classes (:func:`blocked`, :func:`collision_kind`): a mission is
``blocked`` when the discs at their spawn points disconnect start and goal in that
configuration space on a 0.1 m raster (no local planner can pass; there is no
replanning), so its "stuck" is unavoidable. A collision is attributed to the map, a
resting disc, or a moving disc, and flagged when the robot was (nearly) at rest,
i.e. hit by a moving disc it could not escape at 0.2 m/s^2.

The study (:func:`random_study`): three methods on the same scenarios, traditional
A* + traditional DWA (phi = 0, the traditional path's key nodes as targets), improved
A* + traditional DWA, and the fusion (improved A* + Head_smooth, phi > 0), each in
two configurations (:data:`CONFIGS`): the paper as written (every aid off,
:meth:`~jaxnav.mission.planner.Planner.paper`) and with the planning aids
(:class:`~jaxnav.mission.planner.Planner` defaults: configuration space, guidance,
recovery, replanning). The missions of a configuration run in one flat batch
(:func:`jaxnav.batch.simulate_list`), replanned between chunks.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy import ndimage
from tqdm import tqdm

from jaxnav.batch import simulate_list
from jaxnav.experiments.scenario import ObstacleSpec
from jaxnav.experiments.tables import (
    common_successes,
    mean_of,
    metric_rows,
    outcome_rates,
)
from jaxnav.maps.clearance import bilinear, make_clearance_map
from jaxnav.maps.grid import clearance_field
from jaxnav.maps.random import random_map
from jaxnav.mission.planner import Planner
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import MissionConfig, make_params, make_spec
from jaxnav.planning.geometry import arc_lengths
from jaxnav.planning.route import global_plan
from jaxnav.presets import PAPER_ROBOT, PAPER_WEIGHTS, paper_config, paper_robot
from jaxnav.types import Weights

__all__ = [
    "DISC_RADIUS",
    "TRIGGER",
    "DENSITY",
    "METHODS",
    "CONFIGS",
    "study_scenario",
    "study_scenarios",
    "blocked",
    "collision_kind",
    "random_study",
]

DISC_RADIUS = 0.3  # [m]
TRIGGER = 3.0  # [m] robot-to-spawn distance at which a disc appears
DENSITY = 0.1  # obstacle fraction of the study's maps (why not 20 %: docs/notes.md)
METHODS = (
    "traditional A* + traditional DWA",
    "improved A* + traditional DWA",
    "fusion (improved A* + Head_smooth)",
)
_METHOD_SETUP = (("traditional", 0.0), ("improved", 0.0), ("improved", 1.0))
CONFIGS = ("paper", "aids")  # every aid off (the paper as written); the defaults
_RASTER = 0.1  # [m] raster of the configuration-space checks
_MISSION_FIELDS = (
    "reason",
    "time_s",
    "path_length",
    "mean_abs_dw",
    "max_abs_dw",
    "mean_abs_curvature",
    "min_clearance",
    "turns",
    "failure",
    "n_replans",
)


def _static_clearance(grid, xy):
    """Bilinear :func:`jaxnav.maps.grid.clearance_field` [m] at points ``xy``
    [..., 2]; -1 outside the map."""
    field = clearance_field(grid).astype(np.float64)
    res, (ox, oy) = grid.resolution, grid.origin
    val = bilinear(field, grid.origin, res, xy[..., 0], xy[..., 1])
    u = (xy[..., 0] - ox) / res - 0.5
    s = (xy[..., 1] - oy) / res - 0.5
    inside = (u >= -0.5) & (u <= grid.cols - 0.5) & (s >= -0.5) & (s <= grid.rows - 0.5)
    return np.where(inside, val, -1.0)


def blocked(grid, start_xy, goal_xy, discs, need: float) -> bool:
    """Whether discs at their spawn points cut every route from start to goal.

    Args:
        grid: the map.
        start_xy, goal_xy: world points [m].
        discs: sequence of ``(x, y, radius)`` [m].
        need: [m] the clearance a robot centre needs (robot radius + safety).

    Returns:
        True when no 8-connected chain of 0.1 m raster points with static clearance
        and disc clearance ``>= need`` joins the raster points nearest start and goal.
    """
    ox, oy = grid.origin
    nx = int(round(grid.cols * grid.resolution / _RASTER))
    ny = int(round(grid.rows * grid.resolution / _RASTER))
    px = ox + (np.arange(nx) + 0.5) * _RASTER
    py = oy + (np.arange(ny) + 0.5) * _RASTER
    xx, yy = np.meshgrid(px, py)
    free = _static_clearance(grid, np.stack([xx, yy], -1)) >= need
    for x, y, r in discs:
        free &= np.hypot(xx - x, yy - y) >= r + need
    lab, _ = ndimage.label(free, structure=np.ones((3, 3)))

    def label_at(p):
        i = min(max(int((p[1] - oy) / _RASTER), 0), ny - 1)
        j = min(max(int((p[0] - ox) / _RASTER), 0), nx - 1)
        return lab[i, j]

    a, b = label_at(start_xy), label_at(goal_xy)
    return a == 0 or a != b


def study_scenario(
    seed,
    size=30,
    density=0.1,
    n_obstacles=4,
    placement="passable",
    robot_radius=PAPER_ROBOT.radius,
    safety=PAPER_ROBOT.safety,
):
    """One seeded random scenario: ``(grid, start, goal, obstacles)`` or ``None``.

    ``None`` when the map draw fails, A* fails, or (``"passable"``) not every disc
    finds an admissible spot within 50 draws. See the module docstring.
    """
    rng = np.random.default_rng(seed)
    for _ in range(20):
        s, g = rng.integers(1, size - 1, (2, 2))
        if np.hypot(*(s - g)) >= 15:
            break
    try:
        grid = random_map(size, size, density, seed, tuple(s), tuple(g), connect=True)
    except ValueError:
        return None
    start = (s[1] + 0.5, s[0] + 0.5, rng.uniform(-np.pi, np.pi))
    goal = (g[1] + 0.5, g[0] + 0.5)
    plan = global_plan(grid, start[:2], goal, "improved", robot_radius).plan
    if plan is None or not plan.success:
        return None
    path = plan.xy
    need = robot_radius + safety
    obstacles = []
    if placement == "legacy":
        for frac in np.sort(rng.uniform(0.2, 0.85, n_obstacles)):
            x, y = path[int(frac * (len(path) - 1))] + rng.normal(0.0, 0.25, 2)
            obstacles.append(_disc(rng, x, y))
        return grid, start, goal, obstacles
    if placement != "passable":
        raise ValueError(f"study_scenario: unknown placement {placement!r}")
    # dense samples along the path, beyond the reach of the robot at the start
    arc = arc_lengths(path)
    fine = np.linspace(0.0, arc[-1], max(2, int(arc[-1] / 0.1)))
    pts = np.stack([np.interp(fine, arc, path[:, i]) for i in (0, 1)], -1)
    lo = max(0.2 * arc[-1], TRIGGER + DISC_RADIUS + robot_radius)
    hi = min(0.85 * arc[-1], arc[-1] - DISC_RADIUS - robot_radius - 1.0)
    for _ in range(n_obstacles):
        for _ in range(50):
            k = int(np.searchsorted(fine, rng.uniform(lo, hi)))
            x, y = pts[min(k, len(pts) - 1)] + rng.normal(0.0, 0.25, 2)
            ok = _static_clearance(grid, np.array([x, y])) >= DISC_RADIUS + 2 * need
            ok &= np.hypot(x - start[0], y - start[1]) >= TRIGGER
            discs = [(o.x, o.y, o.radius) for o in obstacles] + [(x, y, DISC_RADIUS)]
            if ok and not blocked(grid, start[:2], goal, discs, need):
                obstacles.append(_disc(rng, x, y))
                break
        else:
            return None
    obstacles.sort(key=lambda o: np.min(np.hypot(path[:, 0] - o.x, path[:, 1] - o.y)))
    return grid, start, goal, obstacles


def study_scenarios(n: int, first_seed: int = 0, **kwargs):
    """The first ``n`` seeds from ``first_seed`` on that give a scenario: yields
    ``(seed, grid, start, goal, obstacles)`` (``kwargs`` go to :func:`study_scenario`;
    seeds that give ``None`` are skipped)."""
    seed, found = first_seed, 0
    while found < n:
        sc = study_scenario(seed, **kwargs)
        if sc is not None:
            yield (seed, *sc)
            found += 1
        seed += 1


def _disc(rng, x, y) -> ObstacleSpec:
    speed = rng.uniform(0.1, 0.2) if rng.random() < 0.5 else 0.0
    ang = rng.uniform(-np.pi, np.pi)
    vx, vy = speed * np.cos(ang), speed * np.sin(ang)
    return ObstacleSpec(float(x), float(y), DISC_RADIUS, vx, vy, np.inf, TRIGGER)


def collision_kind(grid, obstacles, t_on, pose_v, t, robot_radius) -> dict:
    """What the robot hit at its collision time.

    Args:
        grid: the map.
        obstacles: the scenario's
            :class:`~jaxnav.experiments.scenario.ObstacleSpec` items.
        t_on: f[n] activation times [s] (``>= 1e8``: never active).
        pose_v: ``[x, y, theta, v, w]`` of the robot at the collision.
        t: [s] collision time.
        robot_radius: [m].

    Returns:
        ``{"hit": "map" | "resting disc" | "moving disc", "robot_at_rest": bool,
        "disc_age_s": float}`` (age of the hit disc since it appeared; nan for map).
    """
    pos = np.asarray(pose_v[:2], float)
    static = float(_static_clearance(grid, pos)) - robot_radius
    best, hit, age = static, "map", float("nan")
    for o, ton in zip(obstacles, t_on, strict=False):
        if ton > t + 1e-6:
            continue
        c = np.array([o.x, o.y]) + np.array([o.vx, o.vy]) * (t - ton)
        gap = float(np.hypot(*(pos - c))) - o.radius - robot_radius
        if gap < best:
            moving = o.vx != 0.0 or o.vy != 0.0
            best, hit, age = gap, "moving disc" if moving else "resting disc", t - ton
    at_rest = bool(abs(pose_v[3]) < 0.05)
    return {"hit": hit, "robot_at_rest": at_rest, "disc_age_s": float(age)}


def _planner(config: str, kind: str) -> Planner:
    return Planner.paper(kind) if config == "paper" else Planner(kind=kind)


def random_study(
    n: int = 200,
    seed: int = 0,
    max_steps: int = 1200,
    progress=True,
    density=None,
    placement: str = "passable",
    configs=CONFIGS,
):
    """The >= 200-scenario statistics (module docstring): 30x30 maps at ``density``
    (default :data:`DENSITY`) obstacle fraction, start and goal >= 15 m apart, 4
    discs of 0.3 m that pop up 3 m ahead of the robot, placed by ``placement``; each
    method in each of ``configs``.

    Returns:
        ``(rows, summary, info)``: one dict per mission (with ``blocked``: the discs
        cut every route at their spawn points, and for collisions what was hit), one
        per (configuration, method), and the settings used.
    """
    robot = paper_robot()
    params = make_params(max_time=max_steps * paper_config().dt)
    a, b, c, phi = PAPER_WEIGHTS
    density = DENSITY if density is None else density
    need = float(robot.radius + robot.safety)
    cases, last = [], seed - 1
    bar = tqdm(total=n, desc="random scenarios", disable=not progress, file=sys.stderr)
    for s, grid, start, goal, obs in study_scenarios(
        n, seed, density=density, placement=placement
    ):
        last = s
        cut = blocked(grid, start[:2], goal, [(o.x, o.y, o.radius) for o in obs], need)
        cases.append((s, grid, start, goal, obs, cut, make_clearance_map(grid)))
        bar.update(1)
    bar.close()
    rows, steps_run, wall = [], {}, {}
    for config in configs:
        base = _planner(config, "improved")
        cfg = MissionConfig(
            dwa=base.dwa_config(paper_config()), max_steps=max_steps, max_key_nodes=64
        )
        specs, cmaps, weights, grids, options, meta = [], [], [], [], [], []
        for s, grid, start, goal, obs, cut, cm in cases:
            for method, (kind, use_phi) in zip(METHODS, _METHOD_SETUP, strict=True):
                planner = _planner(config, kind)
                opts = planner.astar_options(robot)
                plan = global_plan(grid, start[:2], goal, opts)
                specs.append(
                    make_spec(
                        start,
                        goal,
                        plan.targets,
                        obs,
                        robot,
                        params,
                        cfg,
                        route=plan.route,
                        aids=planner.aids(),
                    )
                )
                cmaps.append(cm)
                grids.append(grid)
                options.append(opts)
                weights.append(Weights(*np.float32([a, b, c, phi * use_phi])))
                meta.append(
                    {
                        "seed": s,
                        "config": config,
                        "method": method,
                        "plan_length": plan.plan.length,
                        "plan_turns": plan.plan.turns,
                        "blocked": cut,
                    }
                )
        t0 = time.perf_counter()
        replanner = Replanner.for_batch(grids, options, cfg)
        met, traj, steps_run[config] = simulate_list(
            specs, cmaps, weights, cfg, chunk=50, replanner=replanner
        )
        wall[config] = time.perf_counter() - t0
        outcomes = metric_rows(met, _MISSION_FIELDS)
        by_seed = {case[0]: case for case in cases}
        for k, (info, m) in enumerate(zip(meta, outcomes, strict=True)):
            row = {
                **info,
                **m,
                "hit": "",
                "robot_at_rest": "",
                "disc_age_s": float("nan"),
            }
            if row["reason"] == "collision":
                _, grid, _, _, obs, _, _ = by_seed[info["seed"]]
                st = int(met.steps[k])
                t_hit = st * cfg.dwa.dt
                kind = collision_kind(
                    grid, obs, met.obs_t_on[k], traj[k, st], t_hit, float(robot.radius)
                )
                row.update(kind)
            rows.append(row)
    info = {
        "n_scenarios": n,
        "first_seed": seed,
        "seeds_tried": last - seed + 1,
        "max_steps": max_steps,
        "dt": paper_config().dt,
        "weights": tuple(PAPER_WEIGHTS),
        "density": density,
        "placement": placement,
        "configs": list(configs),
        "missions": len(rows),
        "scan_steps_run": steps_run,
        "batch_wall_s": wall,
    }
    return rows, _summary(rows, configs), info


def _summary(rows: list[dict], configs=CONFIGS) -> list[dict]:
    """Per configuration and method: outcome rates, blocked scenarios, and means
    over the scenarios every method of that configuration solved (``_common``) and
    over the method's own successes."""
    out = []
    for config in configs:
        in_config = [r for r in rows if r["config"] == config]
        out += [_method_summary(in_config, config, name) for name in METHODS]
    return out


def _method_summary(rows: list[dict], config: str, name: str) -> dict:
    ok_all = common_successes(rows)
    rs = [r for r in rows if r["method"] == name]
    succ = [r for r in rs if r["reason"] == "success"]
    common = [r for r in succ if r["seed"] in ok_all]
    n = len(rs)
    failures = [r["failure"] for r in rs if r["failure"] != "none"]
    return {
        "config": config,
        "method": name,
        "n": n,
        **outcome_rates([r["reason"] for r in rs]),
        "blocked_rate": sum(r["blocked"] for r in rs) / n,
        "stuck_blocked_rate": sum(r["reason"] == "stuck" and r["blocked"] for r in rs)
        / n,
        "success_rate_unblocked": len([r for r in succ if not r["blocked"]])
        / max(1, sum(not r["blocked"] for r in rs)),
        "collisions_at_rest": sum(
            r["reason"] == "collision" and r["robot_at_rest"] is True for r in rs
        ),
        "main_failure": max(set(failures), key=failures.count) if failures else "",
        "n_common_success": len(common),
        "time_s_common": mean_of([r["time_s"] for r in common]),
        "path_length_common": mean_of([r["path_length"] for r in common]),
        "mean_abs_dw_common": mean_of([r["mean_abs_dw"] for r in common]),
        "curvature_common": mean_of([r["mean_abs_curvature"] for r in common]),
        "time_s_success": mean_of([r["time_s"] for r in succ]),
        "path_length_success": mean_of([r["path_length"] for r in succ]),
    }
