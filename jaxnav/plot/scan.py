"""Lidar figures: one scan's beams over the map (``jaxnav scan --plot``), and the
beams of a scan drawn into another figure (matplotlib Agg canvas, files written
atomically)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from jaxnav.atomic import atomic_path
from jaxnav.maps.grid import GridMap
from jaxnav.plot.grid import draw_grid

__all__ = ["draw_beams", "plot_scan"]


def draw_beams(
    ax,
    pose,
    angles,
    ranges,
    range_max: float,
    color="tab:red",
    every: int = 1,
    label: str | None = "returns",
) -> None:
    """Draw a scan's beams from ``pose`` on ``ax``: a line to each return and a dot
    on it; beams without a return (``+inf``) as faint lines to ``range_max``.

    Args:
        ax: the axes (world metres).
        pose: ``(x, y, theta)`` [m, m, rad] of the sensor.
        angles, ranges: float ``[beams]`` [rad], [m] (REP 117: ``+inf`` no return,
            ``-inf`` too close, drawn as nothing).
        range_max: [m] how far a beam without a return is drawn.
        every: draw every ``every``-th beam (the dots of all of them).
        label: the legend entry of the returns (``None``: none).
    """
    x, y = float(pose[0]), float(pose[1])
    angles, ranges = np.asarray(angles, float), np.asarray(ranges, float)
    hit = np.isfinite(ranges)
    miss = np.isposinf(ranges)
    length = np.where(hit, ranges, range_max)
    ends = np.stack([x + length * np.cos(angles), y + length * np.sin(angles)], 1)
    pick = np.zeros_like(hit)
    pick[::every] = True
    starts = np.broadcast_to([x, y], ends.shape)
    segs = np.stack([starts, ends], 1)
    ax.add_collection(
        LineCollection(segs[pick & hit], colors=color, linewidths=0.4, alpha=0.35)
    )
    ax.add_collection(
        LineCollection(segs[pick & miss], colors=color, linewidths=0.3, alpha=0.08)
    )
    ax.plot(*ends[hit].T, ".", color=color, ms=2, label=label)


def plot_scan(
    grid: GridMap, pose, scan, path, range_max: float, title: str | None = None
) -> Path:
    """Write a PNG of ``grid`` with the beams of ``scan``
    (:class:`jaxnav.batch.Scan`) from ``pose``.

    Returns:
        The written path.
    """
    path = Path(path)
    fig = Figure(figsize=(6, 6 * grid.rows / max(grid.cols, 1) + 0.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_grid(ax, grid)
    reach = min(
        range_max, float(np.hypot(*np.subtract(grid.extent[1::2], grid.extent[::2])))
    )
    draw_beams(ax, pose, scan.angles, scan.ranges, reach)
    x, y, th = (float(v) for v in pose)
    ax.plot(x, y, "o", color="tab:blue", ms=6, label="sensor")
    ax.arrow(
        x,
        y,
        0.6 * np.cos(th),
        0.6 * np.sin(th),
        color="tab:blue",
        width=0.02,
        length_includes_head=True,
    )
    n_hit = int(np.isfinite(scan.ranges).sum())
    ax.set_title(
        title or f"{grid.name}: {len(scan.ranges)} beams, {n_hit} returns", fontsize=9
    )
    ax.legend(loc="best", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    except OSError as err:
        raise OSError(f"cannot write plot {path}: {err.strerror or err}") from err
    return path
