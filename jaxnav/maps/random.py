"""Seeded random occupancy maps (NumPy only, no jax)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from jaxnav.maps.grid import GridMap

__all__ = ["random_map"]


def random_map(
    rows: int,
    cols: int,
    density: float,
    seed,
    start: tuple[int, int] | None = None,
    goal: tuple[int, int] | None = None,
    connect: bool = False,
    max_tries: int = 100,
    resolution: float = 1.0,
) -> GridMap:
    """A seeded random map with exactly ``round(density * rows * cols)`` blocked
    cells (fewer if start/goal leave no room), drawn uniformly among the cells other
    than ``start`` and ``goal``, which stay free.

    Args:
        rows, cols: map size [cells].
        density: obstacle fraction in [0, 1].
        seed: int seed (or a ``numpy.random.Generator``); same seed, same map.
        start, goal: cells ``(row, col)`` forced free.
        connect: redraw (up to ``max_tries`` times) until start and goal are
            connected. Moves are 8-connected without corner cutting, which connects
            exactly the 4-connected components, so 4-connected labelling decides it.
        resolution: cell size [m/cell].

    Raises:
        ValueError: bad arguments, or no connected map within ``max_tries`` draws.
    """
    label = f"random_map({rows}x{cols}, density={density}, seed={seed})"
    if rows < 1 or cols < 1 or not 0.0 <= density <= 1.0:
        raise ValueError(f"{label}: need rows, cols >= 1 and density in [0, 1]")
    keep = [c for c in (start, goal) if c is not None]
    for cell in keep:
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"{label}: cell {cell} (row, col) outside the map")
    if connect and (start is None or goal is None):
        raise ValueError(f"{label}: connect=True needs both start and goal")
    if max_tries < 1:
        raise ValueError(f"{label}: max_tries must be >= 1, got {max_tries}")
    rng = np.random.default_rng(seed)
    candidates = np.setdiff1d(np.arange(rows * cols), [r * cols + c for r, c in keep])
    n_blocked = min(int(round(density * rows * cols)), candidates.size)
    four = ndimage.generate_binary_structure(2, 1)
    for attempt in range(1, max_tries + 1):
        flat = np.zeros(rows * cols, dtype=bool)
        flat[rng.choice(candidates, size=n_blocked, replace=False)] = True
        occupied = flat.reshape(rows, cols)
        if connect:
            labels, _ = ndimage.label(~occupied, structure=four)
            if labels[start] != labels[goal]:
                continue
        meta = {"seed": seed, "density": density, "tries": attempt}
        return GridMap(occupied, resolution, (0.0, 0.0), True, label, meta)
    raise ValueError(
        f"{label}: start {start} and goal {goal} were not connected in any of "
        f"{max_tries} draws; lower the density or raise max_tries"
    )
