"""Map and plan figures (matplotlib Agg canvas; no global backend change, no pyplot
state; files written atomically)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from jaxnav.atomic import atomic_path
from jaxnav.maps.grid import GridMap

__all__ = ["draw_grid", "plot_plan", "plot_plans"]


def draw_grid(ax, grid: GridMap) -> None:
    """Draw the occupancy in world metres on ``ax`` (blocked dark), honouring
    ``grid.y_down`` (row 0 on top for MovingAI and text maps)."""
    x0, x1, y0, y1 = grid.extent
    ax.imshow(
        grid.occupied.astype(np.uint8),
        cmap=ListedColormap(["white", "0.25"]),
        vmin=0,
        vmax=1,
        origin="lower",
        extent=(x0, x1, y0, y1),
        interpolation="nearest",
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim((y1, y0) if grid.y_down else (y0, y1))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def plot_plan(grid: GridMap, result, path, title: str | None = None) -> Path:
    """Write a PNG of the map, the cell path and the key nodes of a plan.

    Args:
        grid: the map that was planned on.
        result: a :class:`jaxnav.planning.astar.PlanResult`.
        path: output file (``.png``).
        title: figure title (default: map name, length and turns).

    Returns:
        The written path.
    """
    path = Path(path)
    fig = Figure(figsize=(6, 6 * grid.rows / max(grid.cols, 1) + 0.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_grid(ax, grid)
    if result.success:
        ax.plot(*result.xy.T, color="tab:blue", lw=1.0, label="cell path")
        ax.plot(
            *result.key_xy.T, "o-", color="tab:red", ms=4, lw=1.5, label="key nodes"
        )
        ax.plot(*result.key_xy[0], "s", color="tab:green", ms=8, label="start")
        ax.plot(*result.key_xy[-1], "*", color="tab:orange", ms=12, label="goal")
        ax.legend(loc="best", fontsize=8, framealpha=0.8)
    if title is None:
        title = grid.name
        if result.success:
            title += f": length {result.length:.2f} m, {result.turns} turns"
        else:
            title += f": no path ({result.reason})"
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def plot_plans(grid: GridMap, plans, path, title: str) -> Path:
    """Write a PNG of several plans on one map (e.g. traditional vs improved A*,
    the paper's Figs. 4-6): each plan's cell path (dotted) and its final path
    through its key nodes, the legend giving each one's key nodes, turns and
    length.

    Args:
        grid: the map that was planned on.
        plans: ``(label, PlanResult, color)`` triples
            (:class:`jaxnav.planning.astar.PlanResult`).
        path: output file (``.png``).
        title: figure title.

    Returns:
        The written path.
    """
    path = Path(path)
    fig = Figure(figsize=(6, 6 * grid.rows / max(grid.cols, 1) + 0.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_grid(ax, grid)
    ends = None
    for label, result, color in plans:
        if not result.success:
            ax.plot([], [], " ", label=f"{label}: no path ({result.reason})")
            continue
        ax.plot(*result.xy.T, ":", color=color, lw=1.0)
        key = result.key_xy
        ax.plot(*key.T, "o-", color=color, ms=4, lw=1.8,
                label=f"{label}: {len(key)} key nodes, {result.turns} turns, "
                f"{result.length:.2f} m")  # fmt: skip
        ends = key[0], key[-1]
    if ends is not None:
        ax.plot(*ends[0], "s", color="tab:green", ms=8, label="start")
        ax.plot(*ends[1], "*", color="tab:orange", ms=12, label="goal")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), fontsize=8,
              framealpha=0.9)  # fmt: skip
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    except OSError as err:
        raise OSError(f"cannot write plot {path}: {err.strerror or err}") from err
    return path
