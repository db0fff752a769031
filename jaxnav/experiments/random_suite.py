"""The seeded random-scenario study: scenario generation, disc placement and the
classification of failures (NumPy side; the missions run in :mod:`jaxnav.batch`).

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
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = [
    "DISC_RADIUS",
    "TRIGGER",
    "study_scenario",
    "study_scenarios",
    "blocked",
    "collision_kind",
]

DISC_RADIUS = 0.3  # [m]
TRIGGER = 3.0  # [m] robot-to-spawn distance at which a disc appears
_RASTER = 0.1  # [m] raster of the configuration-space checks


def _static_clearance(grid, xy):
    """Bilinear :func:`jaxnav.grid.clearance_field` [m] at points ``xy`` [..., 2]."""
    from jaxnav.grid import clearance_field

    field = clearance_field(grid).astype(np.float64)
    res, (ox, oy) = grid.resolution, grid.origin
    u = (xy[..., 0] - ox) / res - 0.5
    s = (xy[..., 1] - oy) / res - 0.5
    coords = [s.ravel(), u.ravel()]
    val = ndimage.map_coordinates(field, coords, order=1, mode="nearest")
    inside = (u >= -0.5) & (u <= grid.cols - 0.5) & (s >= -0.5) & (s <= grid.rows - 0.5)
    return np.where(inside, val.reshape(u.shape), -1.0)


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


def _arc_length(path):
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def study_scenario(seed, size=30, density=0.1, n_obstacles=4, placement="passable",
                   robot_radius=0.2, safety=0.2):  # fmt: skip
    """One seeded random scenario: ``(grid, start, goal, obstacles)`` or ``None``.

    ``None`` when the map draw fails, A* fails, or (``"passable"``) not every disc
    finds an admissible spot within 50 draws. See the module docstring.
    """
    from jaxnav import mapio, mission
    from jaxnav.scenario import ObstacleSpec

    rng = np.random.default_rng(seed)
    for _ in range(20):
        s, g = rng.integers(1, size - 1, (2, 2))
        if np.hypot(*(s - g)) >= 15:
            break
    try:
        grid = mapio.random_map(size, size, density, seed, tuple(s), tuple(g),
                                connect=True)  # fmt: skip
    except ValueError:
        return None
    start = (s[1] + 0.5, s[0] + 0.5, rng.uniform(-np.pi, np.pi))
    goal = (g[1] + 0.5, g[0] + 0.5)
    _, plan = mission.global_plan(grid, start[:2], goal, "improved", robot_radius)
    if plan is None or not plan.success:
        return None
    path = plan.xy
    need = robot_radius + safety
    obstacles = []
    if placement == "legacy":
        for frac in np.sort(rng.uniform(0.2, 0.85, n_obstacles)):
            x, y = path[int(frac * (len(path) - 1))] + rng.normal(0.0, 0.25, 2)
            obstacles.append(_disc(rng, x, y, ObstacleSpec))
        return grid, start, goal, obstacles
    if placement != "passable":
        raise ValueError(f"study_scenario: unknown placement {placement!r}")
    # dense samples along the path, beyond the reach of the robot at the start
    arc = _arc_length(path)
    fine = np.linspace(0.0, arc[-1], max(2, int(arc[-1] / 0.1)))
    pts = np.stack([np.interp(fine, arc, path[:, 0]), np.interp(fine, arc, path[:, 1])],
                   -1)  # fmt: skip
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
                obstacles.append(_disc(rng, x, y, ObstacleSpec))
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


def _disc(rng, x, y, obstacle_spec):
    speed = rng.uniform(0.1, 0.2) if rng.random() < 0.5 else 0.0
    ang = rng.uniform(-np.pi, np.pi)
    return obstacle_spec(float(x), float(y), DISC_RADIUS, speed * np.cos(ang),
                         speed * np.sin(ang), np.inf, TRIGGER)  # fmt: skip


def collision_kind(grid, obstacles, t_on, pose_v, t, robot_radius) -> dict:
    """What the robot hit at its collision time.

    Args:
        grid: the map.
        obstacles: the scenario's :class:`~jaxnav.scenario.ObstacleSpec` items.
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
    return {"hit": hit, "robot_at_rest": bool(abs(pose_v[3]) < 0.05),
            "disc_age_s": float(age)}  # fmt: skip
