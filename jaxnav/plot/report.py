"""The figures of ``jaxnav report`` (matplotlib Agg canvas, no pyplot state; files
written atomically). Each function draws on a new figure from tables that
:mod:`jaxnav.experiments.report` computes, so a notebook can draw the same figure
from the same library calls; ``path`` writes it (``None``: only return it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from jaxnav.atomic import atomic_path

__all__ = [
    "plot_pareto",
    "plot_main_effects",
    "plot_heatmap",
    "plot_astar_tradeoff",
    "save",
]

WEIGHT_LABELS = {
    "heading": "heading α",
    "velocity": "velocity β",
    "clearance": "clearance γ",
    "smooth": "smooth φ",
}


def save(fig: Figure, path) -> Path:
    """Write ``fig`` as a PNG (atomically; its layout is constrained)."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    except OSError as err:
        raise OSError(f"cannot write figure {path}: {err.strerror or err}") from err
    return path


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")  # room for suptitles
    FigureCanvasAgg(fig)
    return fig


def plot_pareto(settings, path=None) -> Figure:
    """Success rate vs mean time to goal, one point per setting (planner and
    weights), the Pareto front per planner as a line, the paper's weights circled
    (with their legend entry only when they are among the settings).

    Args:
        settings: :func:`jaxnav.experiments.report.settings_table` (columns
            ``planner``, ``success_rate``, ``time_s``, ``pareto``, ``paper``).
        path: write the figure here.
    """
    fig = _figure(6.5, 4.5)
    ax = fig.add_subplot()
    for k, (planner, g) in enumerate(settings.groupby("planner", sort=False)):
        color = f"C{k % 10}"
        ax.scatter(g["time_s"], g["success_rate"], s=14, alpha=0.45, color=color,
                   label=planner)  # fmt: skip
        front = g[g["pareto"]].sort_values("time_s")
        ax.plot(front["time_s"], front["success_rate"], "-", color=color, lw=1.5)
        paper = g[g["paper"]]
        if len(paper):
            ax.scatter(paper["time_s"], paper["success_rate"], s=110,
                       facecolors="none", edgecolors=color, linewidths=2)  # fmt: skip
    if settings["paper"].any():  # no legend entry for a point that is not there
        ax.scatter([], [], s=110, facecolors="none", edgecolors="k",
                   label="paper's weights")  # fmt: skip
    ax.set_xlabel("mean time to goal of the successes [s]")
    ax.set_ylabel("success rate")
    ax.set_title("Pareto front: success rate vs time to goal", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    if path is not None:
        save(fig, path)
    return fig


def plot_main_effects(effects, metric_label: str = "success rate", path=None):
    """The main effect of each swept weight: the metric's mean over the scenarios
    at each level (the other weights averaged), with its 95 % confidence interval
    over the scenarios; one line per planner.

    Args:
        effects: :func:`jaxnav.experiments.report.main_effects` (columns
            ``weight``, ``level``, ``planner``, ``mean``, ``ci``).
        metric_label: the y axis.
        path: write the figure here.
    """
    weights = list(dict.fromkeys(effects["weight"])) if len(effects) else []
    fig = _figure(3.2 * max(len(weights), 1), 3.4)
    if not weights:
        # a figure text: the constrained layout leaves it alone
        fig.text(0.5, 0.5, "nothing to show: no weight takes two values,\nor no "
                 "mission counts (a mean over successes,\nand none succeeded)",
                 ha="center", va="center")  # fmt: skip
    for i, w in enumerate(weights):
        ax = fig.add_subplot(1, len(weights), i + 1)
        g = effects[effects["weight"] == w]
        for k, (planner, p) in enumerate(g.groupby("planner", sort=False)):
            ax.errorbar(p["level"], p["mean"], yerr=p["ci"], fmt="o-", capsize=3,
                        color=f"C{k % 10}", label=planner, ms=4)  # fmt: skip
        ax.set_xlabel(WEIGHT_LABELS.get(w, w))
        if i == 0:
            ax.set_ylabel(metric_label)
            ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
    fig.suptitle(f"main effects on {metric_label} (95 % CI over scenarios)",
                 fontsize=10)  # fmt: skip
    if path is not None:
        save(fig, path)
    return fig


def plot_heatmap(grid, a: str, b: str, metric_label="success rate", path=None):
    """A heat map of the metric over two weights (the others averaged).

    Args:
        grid: :func:`jaxnav.experiments.report.pair_grid`: a DataFrame indexed by
            the levels of ``a`` (rows) with the levels of ``b`` as columns.
        a, b: the weights.
        metric_label: the colour bar.
        path: write the figure here.
    """
    fig = _figure(1.2 + 0.9 * grid.shape[1], 1.2 + 0.7 * grid.shape[0])
    ax = fig.add_subplot()
    values = grid.to_numpy(dtype=float)
    image = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns])
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.index])
    ax.set_xlabel(WEIGHT_LABELS.get(b, b))
    ax.set_ylabel(WEIGHT_LABELS.get(a, a))
    finite = values[np.isfinite(values)]
    middle = float(np.mean(finite)) if finite.size else 0.0
    for (r, c), v in np.ndenumerate(values):
        if math.isfinite(v):
            ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if v < middle else "black")  # fmt: skip
    fig.colorbar(image, ax=ax, label=metric_label)
    if path is not None:
        save(fig, path)
    return fig


def plot_astar_tradeoff(summary, path=None) -> Figure:
    """Expansions vs length per A* variant, one panel per map family: the mean
    ratios to the reference variant over the queries both solve, the Pareto front
    (fewer expansions, shorter paths) joined.

    Args:
        summary: :func:`jaxnav.experiments.report.astar_tradeoff` (columns
            ``family``, ``variant``, ``expanded_ratio``, ``length_ratio``,
            ``pareto``).
        path: write the figure here.
    """
    families = list(dict.fromkeys(summary["family"]))
    n = max(len(families), 1)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = _figure(4.3 * cols, 3.8 * rows)
    variants = list(dict.fromkeys(summary["variant"]))
    colors = {v: f"C{i % 10}" for i, v in enumerate(variants)}
    for i, family in enumerate(families):
        ax = fig.add_subplot(rows, cols, i + 1)
        g = summary[summary["family"] == family]
        for _, r in g.iterrows():
            ax.scatter(r["expanded_ratio"], r["length_ratio"], s=30,
                       color=colors[r["variant"]])  # fmt: skip
            xy = (r["expanded_ratio"], r["length_ratio"])
            ax.annotate(r["variant"], xy, fontsize=6, xytext=(3, 2),
                        textcoords="offset points")  # fmt: skip
        front = g[g["pareto"]].sort_values("expanded_ratio")
        ax.plot(front["expanded_ratio"], front["length_ratio"], "k-", lw=0.8)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(family, fontsize=9)
        ax.set_xlabel("expanded nodes / reference")
        ax.set_ylabel("path length / reference")
        ax.grid(alpha=0.3)
    fig.suptitle("A* variants: expansions vs length", fontsize=10)
    if path is not None:
        save(fig, path)
    return fig
