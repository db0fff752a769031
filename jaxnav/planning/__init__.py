"""Global planning (NumPy only, never jax).

The A* family (:mod:`~jaxnav.planning.astar`); key nodes and
:func:`~jaxnav.planning.keynodes.pad_key_nodes`, the one object that crosses to the
JAX side (:mod:`~jaxnav.planning.keynodes`); path geometry
(:mod:`~jaxnav.planning.geometry`); the named planner kinds and the route a mission
follows (:mod:`~jaxnav.planning.route`); MovingAI ``.scen`` runs
(:mod:`~jaxnav.planning.scen`). Plans run once per scenario, outside ``jit``.
"""
