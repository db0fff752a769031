"""The local planner for one robot and one weight setting (JAX).

Unicycle kinematics, the dynamic window and braking (:mod:`~jaxnav.control.dynamics`);
the closed-form arcs of the velocity samples (:mod:`~jaxnav.control.arcs`); the
static clearance lookup (:mod:`~jaxnav.control.clearance`); the four evaluation terms
(:mod:`~jaxnav.control.costs`); the DWA step (:mod:`~jaxnav.control.dwa`); and a small
NumPy reference of that step, the test oracle and benchmark baseline
(:mod:`~jaxnav.control.reference`). Nothing here applies ``vmap``: see
:mod:`jaxnav.batch`.
"""
