"""Gradient tuning of the DWA weights (JAX + optax).

:mod:`~jaxnav.tune.surrogate`: the soft DWA command and the loss of one episode;
:mod:`~jaxnav.tune.optimize`: the softplus parametrisation, the optax update and
:func:`~jaxnav.tune.optimize.fit`. The batch over episodes is
:func:`jaxnav.batch.map_episodes`.

The names of the 0.1 module ``jaxnav.tune`` stay reachable here, deprecated, for one
release (CHANGELOG.md).
"""

from jaxnav._compat import moved_names
from jaxnav.tune import optimize, surrogate

__getattr__ = moved_names("jaxnav.tune", (surrogate, optimize))
