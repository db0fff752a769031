"""Mission figures and the mission GIF (matplotlib Agg canvas, Pillow writer).

Every run is drawn with its recovery modes (markers on the trajectory where the
robot rotated in place, backed up, waited or evaded) and its replans (the new
routes, thin, and where they were made). A sensed run (``[planner] map =
"sensed"``) also shows what its robot knew: its own map at the end (unknown cells
grey, the cells it marked from returns off discs red) with a few of its scans along
the path, and in the GIF its map as it grew. Every writer renders to a temporary file
beside the target and moves it into place (:func:`jaxnav.atomic.atomic_path`), so a
reader never sees a half-written file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from jaxnav.atomic import atomic_path
from jaxnav.maps.grid import GridMap
from jaxnav.maps.occupancy import BORDER, DISC, FREE, OCCUPIED, UNKNOWN
from jaxnav.planning.geometry import arc_lengths, polyline_curvature, turn_angles
from jaxnav.plot.grid import draw_grid
from jaxnav.plot.scan import draw_beams

__all__ = [
    "plot_mission",
    "plot_missions",
    "plot_curvature",
    "animate_mission",
    "draw_known",
]

# the robot's own map: unknown grey, free white, disc marks light red, occupied dark
_KNOWN_COLOURS = {UNKNOWN: "0.78", FREE: "white", DISC: "#f4a6a6", OCCUPIED: "0.2",
                  BORDER: "0.2"}  # fmt: skip
_SCANS_DRAWN = 4  # scans along the path in a sensed run's figure

# recovery mode (jaxnav.mission.aids.MODES, 0 = drive) -> marker colour
_MODE_COLOURS = {1: "magenta", 2: "saddlebrown", 3: "gold", 4: "crimson"}
_MODE_NAMES = ("drive", "rotate", "backup", "wait", "evade")


def _save(fig: Figure, path) -> Path:
    FigureCanvasAgg(fig)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    return Path(path)


def _draw_obstacles(ax, result, step: int | None = None, label=True):
    """Dynamic discs: at ``step`` (active only), or, when ``None``, every disc at its
    spawn point (dashed) and at the end of the run."""
    if not result.obstacles:
        return
    if step is None:
        for i, o in enumerate(result.obstacles):
            ax.add_patch(Circle((o.x, o.y), o.radius, fill=False, ls="--", ec="red"))
            ax.annotate(str(i + 1), (o.x, o.y), fontsize=7, color="red")
        step = len(result.trajectory) - 1
    xy, active = result.obstacle_xy(step)
    for (x, y), on, o in zip(xy, active, result.obstacles, strict=True):
        if on:
            ax.add_patch(Circle((x, y), o.radius, color="red", alpha=0.6))
    if label:
        ax.plot([], [], "o", color="red", alpha=0.6, label="dynamic obstacles")


def _draw_run(ax, result, color, label, plan_color=None, plan_label=None):
    traj = result.trajectory
    if plan_color and result.plan is not None and result.plan.success:
        k = np.asarray(result.plan.key_xy)
        ax.plot(k[:, 0], k[:, 1], "--", color=plan_color, lw=1.2, label=plan_label)
    for i, (step, route) in enumerate(getattr(result, "replans", ())):
        route = np.asarray(route)
        ax.plot(route[:, 0], route[:, 1], "-", color="tab:green", lw=0.7,
                label="replanned route" if i == 0 else None)  # fmt: skip
        ax.plot(*traj[min(step, len(traj) - 1), :2], "x", color="tab:green", ms=7)
    ax.plot(traj[:, 0], traj[:, 1], "-", color=color, lw=1.8, label=label)
    if traj.shape[1] > 5:  # the recovery modes
        modes = traj[:, 5].astype(int)
        for mode, colour in _MODE_COLOURS.items():
            on = modes == mode
            if on.any():
                ax.plot(traj[on, 0], traj[on, 1], ".", color=colour, ms=3,
                        label=_MODE_NAMES[mode])  # fmt: skip
    ax.plot(traj[0, 0], traj[0, 1], "go", ms=6)
    goal = result.scenario.goal if result.scenario is not None else traj[-1, :2]
    ax.plot(goal[0], goal[1], "b*", ms=10)


def draw_known(ax, grid: GridMap, known) -> None:
    """Draw a robot's own map (uint8, :mod:`jaxnav.maps.occupancy` values, with the
    ring and padding of its grid) over ``grid``'s extent on ``ax``."""
    cells = np.asarray(known)[1 : grid.rows + 1, 1 : grid.cols + 1]
    values = sorted(_KNOWN_COLOURS)
    x0, x1, y0, y1 = grid.extent
    ax.imshow(cells, cmap=ListedColormap([_KNOWN_COLOURS[v] for v in values]),
              vmin=values[0] - 0.5, vmax=values[-1] + 0.5, origin="lower",
              extent=(x0, x1, y0, y1), interpolation="nearest")  # fmt: skip
    ax.set_xlim(x0, x1)
    ax.set_ylim((y1, y0) if grid.y_down else (y0, y1))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _draw_scans(ax, grid: GridMap, result) -> None:
    """A few of the robot's scans along its path (the true world, as the lidar saw
    it; the discs where they were)."""
    from jaxnav.batch import scan  # jax only where a sensed run is drawn

    sensor = result.scenario.sensor
    traj = result.trajectory
    p = sensor.params
    for i, k in enumerate(np.linspace(0, len(traj) - 1, _SCANS_DRAWN).astype(int)):
        xy, on = result.obstacle_xy(int(k))
        discs = [(*c, o.radius) for c, a, o in zip(xy, on, result.obstacles,
                                                   strict=True) if a]  # fmt: skip
        s = scan(grid, traj[k, :3], sensor.beams, p.fov, p.range_min, p.range_max,
                 discs)  # fmt: skip
        reach = max(p.mark_range, p.clear_range)
        ranges = np.where(s.ranges <= reach, s.ranges, np.inf)
        draw_beams(ax, traj[k, :3], s.angles, ranges, reach, color="tab:purple",
                   every=max(1, sensor.beams // 90),
                   label="scans (marking range)" if i == 0 else None)  # fmt: skip


def plot_mission(grid: GridMap, result, path, title: str | None = None, paths=()):
    """PNG of one mission: map, global key-node path, trajectory, obstacles; for a
    sensed mission also the robot's own map at the end, with a few scans.

    Args:
        grid: the map.
        result: a :class:`jaxnav.mission.result.MissionResult`.
        path: output PNG.
        title: figure title (default: the outcome).
        paths: extra ``(label, xy [n, 2], color)`` polylines (e.g. other A* paths).
    """
    sensed = bool(getattr(result, "known", ()))
    fig = Figure(figsize=(11.5 if sensed else 6, 6))
    ax = fig.add_subplot(1, 2 if sensed else 1, 1)
    draw_grid(ax, grid)
    for label, xy, color in paths:
        xy = np.asarray(xy)
        ax.plot(xy[:, 0], xy[:, 1], ":", color=color, lw=1.5, label=label)
    _draw_run(ax, result, "tab:blue", "fusion trajectory", "tab:orange", "global path")
    _draw_obstacles(ax, result)
    m = result.metrics
    ax.set_title(
        title
        or f"{result.reason}: t = {float(m.time_s):.1f} s, "
        f"L = {float(m.path_length):.1f} m"
    )
    ax.legend(loc="best", fontsize=7)
    if sensed:
        ax2 = fig.add_subplot(1, 2, 2)
        draw_known(ax2, grid, result.known[-1][1])
        _draw_scans(ax2, grid, result)
        _draw_run(ax2, result, "tab:blue", "trajectory")
        ax2.set_title("what the robot knew at the end (grey: unknown)", fontsize=9)
        ax2.legend(loc="best", fontsize=7)
    return _save(fig, path)


def plot_missions(grid: GridMap, results, labels, path, title: str = ""):
    """PNG of several runs side by side (e.g. traditional vs improved DWA, or the
    paper as written vs the planning aids)."""
    fig = Figure(figsize=(5.5 * len(results), 5))
    for i, (res, label) in enumerate(zip(results, labels, strict=True)):
        ax = fig.add_subplot(1, len(results), i + 1)
        draw_grid(ax, grid)
        _draw_run(ax, res, "tab:blue", "trajectory", "tab:orange", "global path")
        _draw_obstacles(ax, res)
        m = res.metrics
        ax.set_title(
            f"{label}\n{res.reason}, t = {float(m.time_s):.1f} s, "
            f"min clearance {float(m.min_clearance):.2f} m",
            fontsize=9,
        )
        ax.legend(loc="best", fontsize=7)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_curvature(grid: GridMap, result, path, title: str = ""):
    """PNG: improved A* polyline vs fusion trajectory, and curvature along each."""
    fig = Figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1)
    draw_grid(ax, grid)
    _draw_run(ax, result, "tab:blue", "fusion trajectory", "tab:orange",
              "improved A* key nodes")  # fmt: skip
    ax.legend(loc="best", fontsize=7)
    ax2 = fig.add_subplot(1, 2, 2)
    if result.plan is not None and result.plan.success:
        key = np.asarray(result.plan.key_xy, float)
        s = arc_lengths(key)[1:-1]  # at the interior vertices
        ax2.stem(s, turn_angles(key), linefmt="C1-", markerfmt="C1o", basefmt=" ",
                 label="improved A* polyline: turn angle [rad] at each vertex "
                 "(curvature there is unbounded, 0 elsewhere)")  # fmt: skip
    traj = result.trajectory
    s, k = polyline_curvature(traj[:, :2], traj[:, 2])
    ax2.plot(s, k, "C0-", lw=1.2, label="fusion trajectory")
    ax2.set_xlabel("arc length [m]")
    ax2.set_ylabel("|curvature| [1/m]  /  turn angle [rad]")
    ax2.set_yscale("symlog", linthresh=0.5)
    ax2.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def animate_mission(grid: GridMap, result, path, fps: int = 10, max_frames: int = 150):
    """Animated GIF of a mission: the robot, its trail and the dynamic discs (for a
    sensed mission over its own map as it grew)."""
    path = Path(path)
    traj = result.trajectory
    n = len(traj)
    frames = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    fig = Figure(figsize=(5, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    radius = float(result.scenario.robot.radius) if result.scenario else 0.2

    snapshots = list(getattr(result, "known", ()))  # a sensed robot's growing map
    steps = np.array([k for k, _ in snapshots])

    def draw(k):
        ax.clear()
        if snapshots:
            i = max(int(np.searchsorted(steps, k, side="right")) - 1, 0)
            draw_known(ax, grid, snapshots[i][1])
        else:
            draw_grid(ax, grid)
        if result.plan is not None and result.plan.success:
            key = np.asarray(result.plan.key_xy)
            ax.plot(key[:, 0], key[:, 1], "--", color="tab:orange", lw=1)
        ax.plot(traj[: k + 1, 0], traj[: k + 1, 1], "-", color="tab:blue", lw=1.5)
        ax.add_patch(Circle(traj[k, :2], radius, color="tab:blue"))
        _draw_obstacles(ax, result, step=int(k), label=False)
        ax.set_title(f"t = {k * result.dt:5.1f} s", fontsize=9)

    anim = FuncAnimation(fig, draw, frames=frames)
    with atomic_path(path) as tmp:
        anim.save(tmp, writer=PillowWriter(fps=fps))
    return path
