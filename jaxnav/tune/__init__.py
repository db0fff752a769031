"""Tuning the DWA weights (JAX + optax).

* :mod:`~jaxnav.tune.settings`: the ``[tune]`` table's settings and the loss's
  weights, NumPy only (a tuning study is read without jax).
* :mod:`~jaxnav.tune.closed_loop`: the loss of the closed loop itself (the mission
  scan with the soft DWA selection, replanning between chunks) and its gradient.
* :mod:`~jaxnav.tune.search`: the multi-start gradient search (temperature
  annealing, positive weights, any optax optimiser, resumable state).
* :mod:`~jaxnav.tune.evaluation`: judging weight settings with the hard DWA.
* :mod:`~jaxnav.tune.baselines`: grid, random search, CMA-ES and Optuna's TPE at the
  same budget of robot-steps.
* :mod:`~jaxnav.tune.surrogate`, :mod:`~jaxnav.tune.optimize`: the 0.1 surrogate (a
  short soft rollout toward the goal on a static map) and its fit, kept for
  comparison; the closed-loop loss supersedes it.

The runner behind ``jaxnav tune`` is :mod:`jaxnav.experiments.tuning`. The names of
the 0.1 module ``jaxnav.tune`` stay reachable here, deprecated, for one release
(CHANGELOG.md); they import their modules at the first lookup, so that importing
this package imports no jax.
"""

from jaxnav._compat import moved_names

__getattr__ = moved_names(
    "jaxnav.tune", ("jaxnav.tune.surrogate", "jaxnav.tune.optimize")
)
