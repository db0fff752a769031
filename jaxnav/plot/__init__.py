"""Figures (matplotlib, Agg canvas): maps and plans (:mod:`~jaxnav.plot.grid`),
missions and their GIF (:mod:`~jaxnav.plot.mission`). Every file is written
atomically. No jax.

The names of the 0.1 module ``jaxnav.plot`` stay reachable here, deprecated, for one
release (CHANGELOG.md).
"""

from jaxnav._compat import moved_names
from jaxnav.plot import grid

__getattr__ = moved_names("jaxnav.plot", (grid,))
