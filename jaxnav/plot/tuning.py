"""The figure of ``jaxnav tune`` (matplotlib Agg canvas, no pyplot state; written
atomically): the closed-loop loss of every start, step by step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxnav.plot.report import save

__all__ = ["plot_loss"]


def plot_loss(history, path=None) -> Figure:
    """The minibatch loss per step, one line per start.

    Args:
        history: :attr:`jaxnav.tune.search.TuneState.history`: per step a dict whose
            ``"loss"`` holds one value per start.
        path: write the figure here (``None``: only return it).
    """
    loss = np.array([h["loss"] for h in history])  # [steps, starts]
    fig = Figure(figsize=(6, 3.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for s in range(loss.shape[1]):
        ax.plot(loss[:, s], label=f"start {s}")
    ax.set_xlabel("step")
    ax.set_ylabel("closed-loop loss (minibatch)")
    ax.legend()
    if path is not None:
        save(fig, Path(path))
    return fig
