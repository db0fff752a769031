"""The closed loop: A* key nodes guide the DWA through whole missions (JAX).

:mod:`~jaxnav.mission.spec` builds the per-mission pytrees on the NumPy side,
:mod:`~jaxnav.mission.loop` runs one mission as a ``lax.scan``, and
:mod:`~jaxnav.mission.result` holds a finished mission and
:func:`~jaxnav.mission.result.simulate` (one scenario, planned and run).

The names of the 0.1 module ``jaxnav.mission`` stay reachable here, deprecated, for
one release (CHANGELOG.md).
"""

from jaxnav._compat import moved_names

__getattr__ = moved_names(
    "jaxnav.mission",
    (
        "jaxnav.mission.spec",
        "jaxnav.mission.loop",
        "jaxnav.mission.result",
        "jaxnav.planning.route",
    ),
)
