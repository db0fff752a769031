"""Replanning between scan chunks (NumPy side): serve the missions' requests.

A mission asks for a new plan by raising ``carry.replan``
(:mod:`jaxnav.mission.loop`). Between two chunks of the batched scan
(:func:`jaxnav.batch.simulate_flat`), :class:`Replanner` plans each asking mission
again from its current position, with the discs it has seen marked as obstacles at
their current positions (kept the planner's configuration-space clearance from, like
the map: :mod:`jaxnav.planning.costmap`), and writes the new key nodes and route into
that mission's spec; the mission restarts at its first key node. A mission that
did not ask is untouched, so a mission's result does not depend on the batch it
runs in. When no route exists with the discs marked, the old plan stays.

A sweep's missions share few maps, and many of them ask from the same cell with
the same discs seen (the weight settings of one scenario stuck at one place), so a
replanner remembers its A* results by what they depend on, the map, the start and
goal cells, the options and the discs: a request served from memory gets the same
plan, bit for bit, without the search.

A sensed mission (``MissionConfig.sensor``) is planned on what its robot knows: its
own map (``carry.known``: the occupied cells it has seen; unknown cells are free, as
navfn's ``allow_unknown``) and the discs it tracks, at their predicted positions
(``carry.tracks``); never on the true map. Its first plan is made from its first
scan, at step 0 (not counted as a replan). The memory keys a sensed map by its
content: two requests with the same known cells share one map, and so its plans.
"""

from __future__ import annotations

import functools
import hashlib
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

from jaxnav.maps.grid import GridMap, cell_to_world, world_to_cell
from jaxnav.maps.occupancy import OCCUPIED
from jaxnav.mission.spec import make_route
from jaxnav.planning import astar, costmap
from jaxnav.planning.keynodes import pad_key_nodes
from jaxnav.planning.route import follow
from jaxnav.presets import TRACK_COAST

__all__ = ["Replanner"]

MEMORY = 4096  # A* results a replanner remembers (least recently used dropped)


@dataclass
class Replanner:
    """Serves the replanning requests of a batch of missions.

    Attributes:
        grids: the static map of each mission (``B`` entries).
        options: the :class:`~jaxnav.planning.astar.AStarOptions` of each
            (``None``: no global planner; requests are dropped).
        dt: [s] the step.
        max_key_nodes: the specs' key-node slots.
        max_route_points: the specs' route slots.
        events: what it did, ``(mission, step, route [n, 2])`` per new plan.
        index: the batch index of each of its missions, the mission index of its
            events (see :meth:`lanes`), or ``None``: its own order.
        plans: ``plans(grid, start_cell, goal_cell, options, discs)``: A*
            (:func:`jaxnav.planning.astar.plan`) remembering its last
            :data:`MEMORY` results; shared by the lanes of this replanner.
        clearances: ``clearances(grid, discs)``: the clearance with the discs
            (:func:`jaxnav.planning.costmap.clearance_with`), remembered likewise.
        sensed: plan on what each robot knows (module docstring).
        known_maps: the sensed maps by content (the last :data:`MEMORY`), shared
            by the lanes of this replanner.
    """

    grids: list
    options: list
    dt: float
    max_key_nodes: int
    max_route_points: int
    events: list = field(default_factory=list)
    index: tuple | None = None
    plans: object = field(default=None, repr=False, compare=False)
    clearances: object = field(default=None, repr=False, compare=False)
    sensed: bool = False
    known_maps: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        # keyed by the arguments (maps by identity: GridMap is frozen and read-only)
        if self.plans is None:
            self.plans = functools.lru_cache(MEMORY)(astar.plan)
        if self.clearances is None:
            self.clearances = functools.lru_cache(MEMORY)(costmap.clearance_with)
        if self.known_maps is None:
            self.known_maps = OrderedDict()

    @classmethod
    def for_batch(cls, grids, options, cfg) -> Replanner:
        """A replanner for a batch run with the static ``cfg``
        (:class:`~jaxnav.mission.spec.MissionConfig`)."""
        return cls(
            list(grids),
            list(options),
            cfg.dwa.dt,
            cfg.max_key_nodes,
            cfg.max_route_points,
            sensed=cfg.sensor is not None,
        )

    def forget(self) -> None:
        """Drop the results it remembers (shared with its lanes), to bound its
        memory over a long run; later requests give the same plans, searched
        again."""
        self.plans.cache_clear()
        self.clearances.cache_clear()
        self.known_maps.clear()

    def lanes(self, index) -> Replanner:
        """The replanner of a call whose ``j``-th mission is mission ``index[j]``
        of the batch (a refilled run's lanes, :func:`jaxnav.batch.simulate_flat`
        with ``block``; an index < 0: an idle lane, never served); its events go to
        this replanner's list, with their batch index."""
        index = tuple(int(k) for k in index)
        first = next((k for k in index if k >= 0), 0)
        return replace(
            self,
            grids=[self.grids[k if k >= 0 else first] for k in index],
            options=[self.options[k if k >= 0 else first] for k in index],
            index=tuple(k if self.index is None or k < 0 else self.index[k]
                        for k in index),  # fmt: skip
        )

    def __call__(self, carry, specs):
        """Serve the requests in ``carry`` (writable NumPy pytrees with a leading
        batch axis); returns ``(carry, specs)``, updated in place."""
        ask = np.flatnonzero(np.asarray(carry.replan) & ~np.asarray(carry.done))
        for i in ask.tolist():
            carry.replan[i] = False
            if self.options[i] is not None:
                self._replan(i, carry, specs)
        return carry, specs

    def _known_map(self, i: int, carry) -> GridMap:
        """Mission ``i``'s own map as a grid: its occupied cells (ring and padding
        dropped), one object per content."""
        grid = self.grids[i]
        occupied = carry.known[i][1 : grid.rows + 1, 1 : grid.cols + 1] >= OCCUPIED
        key = (hashlib.sha256(np.packbits(occupied).tobytes()).hexdigest(),
               grid.shape, grid.resolution, tuple(grid.origin))  # fmt: skip
        known = self.known_maps.get(key)
        if known is None:
            known = GridMap(occupied, grid.resolution, grid.origin, grid.y_down,
                            f"{grid.name} (as sensed)")  # fmt: skip
            self.known_maps[key] = known
            if len(self.known_maps) > MEMORY:
                self.known_maps.popitem(last=False)
        else:
            self.known_maps.move_to_end(key)
        return known

    def _discs(self, i: int, carry, specs, t: float) -> tuple:
        """``(x, y, r)`` of the discs mission ``i`` has seen, where they are at time
        ``t`` [s]: known mode, the seen discs' true positions; sensed, its tracks'
        predictions (:mod:`jaxnav.sense.tracks`)."""
        if self.sensed:
            tr = carry.tracks
            age = t - tr.t_meas[i]
            live = np.flatnonzero((age >= 0) & (age <= TRACK_COAST))
            xy = tr.xy[i] + tr.vel[i] * np.maximum(age, 0.0)[:, None]
            return tuple((*xy[j], float(tr.radius[i, j])) for j in live)
        obs = specs.obstacles
        seen = np.flatnonzero(carry.obs_seen[i] & carry.obs_on[i])
        age = np.maximum(t - carry.obs_t_on[i], 0.0)
        xy = obs.xy[i] + obs.vel[i] * age[:, None]
        return tuple((*xy[j], float(obs.radius[i, j])) for j in seen)

    def _replan(self, i: int, carry, specs) -> None:
        t = float(carry.steps[i]) * self.dt
        pos = carry.state.pose[i, :2].astype(np.float64)
        discs = self._discs(i, carry, specs, t)
        grid = self._known_map(i, carry) if self.sensed else self.grids[i]
        start = _start_cell(grid, pos, self.clearances(grid, discs), discs)
        goal = np.asarray(specs.goal[i], dtype=np.float64)
        cells = (tuple(world_to_cell(grid, p).tolist()) for p in (start, goal))
        result = self.plans(grid, *cells, self.options[i], discs)
        plan = follow(result, start, goal)
        if plan.plan is None or not plan.plan.success:
            return
        if len(plan.targets) > self.max_key_nodes:
            return
        keys = pad_key_nodes(plan.targets, self.max_key_nodes)
        specs.keys.xy[i], specs.keys.n_valid[i] = keys.xy, keys.n_valid
        dense = np.concatenate([pos[None], plan.route])  # from where the robot is
        route = make_route(dense, self.max_route_points)
        specs.route.xy[i], specs.route.s[i] = route.xy, route.s
        specs.route.n_valid[i] = route.n_valid
        carry.key_idx[i] = 0
        carry.route_idx[i] = 0
        legs = np.diff(np.concatenate([pos[None], plan.targets]), axis=0)
        carry.best_remaining[i] = np.float32(np.hypot(*legs.T).sum())
        carry.n_replans[i] += int(carry.steps[i] > 0)  # a sensed first plan: not
        k = i if self.index is None else self.index[i]
        self.events.append((k, int(carry.steps[i]), plan.route))


def _start_cell(grid, pos, clear, discs=()) -> np.ndarray:
    """[m] where to plan from: the robot's position, or, when its cell's centre is
    inside a disc or a square (the robot stands beside a disc on a coarse grid), the
    centre of the neighbouring cell with the most clearance (``clear``: [m] per
    cell, :func:`jaxnav.planning.costmap.clearance_with`; where no neighbour is
    free, the signed clearance with ``discs``, the least deep inside)."""
    cell = world_to_cell(grid, pos)
    r0, c0 = int(cell[0]), int(cell[1])
    if 0 <= r0 < grid.rows and 0 <= c0 < grid.cols and clear[r0, c0] > 0:
        return pos
    rows = range(max(r0 - 1, 0), min(r0 + 2, grid.rows))
    cols = range(max(c0 - 1, 0), min(c0 + 2, grid.cols))
    if not any(clear[r, c] > 0 for r in rows for c in cols):
        clear = costmap.clearance_with(grid, discs, signed=True)
    best, where = -np.inf, pos
    for r in rows:
        for c in cols:
            if clear[r, c] > best:
                best, where = clear[r, c], cell_to_world(grid, (r, c))
    return np.asarray(where, dtype=np.float64)
