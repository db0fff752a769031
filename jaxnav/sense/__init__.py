"""What a robot knows of the world through its sensor (JAX, one robot).

* :mod:`jaxnav.sense.lidar`: the simulated 2-D lidar, exact against the grid's cell
  boundaries and the discs' circles.
* :mod:`jaxnav.sense.mapping`: the robot's own occupancy grid, marked and cleared
  from its scans, and the local clearance field its DWA reads.
* :mod:`jaxnav.sense.tracks`: the discs the robot tracks from their returns.

The judge of a mission (collision, success, clearance) never reads what is here;
the robot of a ``[planner] map = "sensed"`` mission reads only this.
"""
