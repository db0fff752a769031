"""Maps (NumPy only, never jax).

The occupancy grid and its one coordinate convention (:mod:`~jaxnav.maps.grid`),
map files (:mod:`~jaxnav.maps.formats`, :mod:`~jaxnav.maps.ros`), the built-in maps
and :func:`~jaxnav.maps.builtin.load_map` (:mod:`~jaxnav.maps.builtin`; the map
files lie beside these modules), seeded random maps (:mod:`~jaxnav.maps.random`) and
the clearance field the DWA reads (:mod:`~jaxnav.maps.clearance`).
"""
