"""The A* family on occupancy grids: traditional and the paper's improved A* (NumPy).

Graph: 8-connected cells, a straight step costs 1 and a diagonal step sqrt(2) (times
the resolution, so all lengths are metres). By default a diagonal step needs both
orthogonally adjacent cells free (no corner cutting: the MovingAI rule); with
``corner_cutting=True`` it needs only its target free.

Traditional A*: F = G + H with the Euclidean H. Improved A* switches on, each on its own
(:class:`AStarOptions`):

1. direction pruning: of the 8 neighbours keep the 5 whose move direction deviates
   least from the direction current -> goal (see :func:`kept_directions`);
2. a dynamic heuristic weight F = G + w(K) H, K = D/S (:class:`HeuristicWeight`);
3. key-node extraction (:mod:`jaxnav.planning.keynodes`).

Both kinds can plan in the configuration space of a disc robot
(``AStarOptions.clearance``: cells closer than that to an obstacle are blocked,
:mod:`jaxnav.planning.costmap`) with an optional Nav2-style inflation cost on the
step lengths; the key-node line of sight then keeps the same clearance (exact).

Completeness: when the pruned search exhausts its open list, the search is redone with
all 8 neighbours and the result says ``fallback=True``.

Implementation: flat cell indices ``i = row * cols + col``; g in a Python list, closed
flags and parent directions in bytearrays (O(cells) memory, no per-node objects);
heapq entries ``(f, h, i)`` with lazy deletion (ties on f prefer the node nearer the
goal, then the lower index). The legal moves of every cell are precomputed with NumPy
as an 8-bit mask, so the inner loop only tests the closed flag. NumPy only (no jax);
the named planner kinds are in :mod:`jaxnav.planning.route`.
"""

from __future__ import annotations

import functools
import heapq
import math
import time
import weakref
from array import array
from dataclasses import dataclass, field, replace

import numpy as np

from jaxnav.maps.grid import GridMap, cell_to_world, world_to_cell
from jaxnav.planning import costmap
from jaxnav.planning.costmap import Inflation
from jaxnav.planning.geometry import polyline_length, turning_points
from jaxnav.planning.keynodes import extract_key_nodes, remove_collinear

__all__ = [
    "WEIGHT_KINDS",
    "HeuristicWeight",
    "AStarOptions",
    "PlanResult",
    "plan",
    "plan_xy",
    "kept_directions",
    "pruned_directions",
    "DIRECTIONS",
]

SQRT2 = math.sqrt(2.0)

# Neighbour k = 0..7 at angle k * 45 deg, counterclockwise from +x toward +y
# (x = col, y = row): (d_row, d_col).
DIRECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1),
)  # fmt: skip
_N_KEEP = 5  # neighbours kept by direction pruning
_MAX_EXP = 700.0  # exp() of more overflows a float
WEIGHT_KINDS = ("none", "constant", "exp", "linear")  # families of HeuristicWeight


@dataclass(frozen=True)
class HeuristicWeight:
    """The weight family w(K) of F = G + w(K) H, with K = D / S in [0, ~1].

    Attributes:
        kind: ``"none"`` (w = 1), ``"constant"`` (w = lam), ``"exp"`` (w = exp(lam K),
            the paper with lam = 1) or ``"linear"`` (w = 1 + lam K).
        lam: the family's parameter.
    """

    kind: str = "none"
    lam: float = 1.0

    def __post_init__(self):
        if self.kind not in WEIGHT_KINDS:
            raise ValueError(
                f"HeuristicWeight.kind must be none|constant|exp|linear, got "
                f"{self.kind!r}"
            )
        if not math.isfinite(self.lam):
            raise ValueError(f"HeuristicWeight.lam must be finite, got {self.lam!r}")

    def __call__(self, k: float) -> float:
        """w(K) for K = D / S (distance to goal over start-goal distance)."""
        if self.kind == "none":
            return 1.0
        if self.kind == "constant":
            return float(self.lam)
        if self.kind == "exp":
            return math.exp(min(self.lam * k, _MAX_EXP))  # K can reach hundreds
        return 1.0 + self.lam * k


@dataclass(frozen=True)
class AStarOptions:
    """Which improvements are on (a frozen, hashable config).

    Attributes:
        prune: direction pruning to 5 of 8 neighbours (with fallback).
        weight: the heuristic weight family.
        key_nodes: line-of-sight pruning of the path. Off: the key nodes are the cell
            path with collinear cells removed (same geometry as the cell path).
        corner_cutting: allow a diagonal step past a blocked orthogonal neighbour.
        clearance: [m] plan in the configuration space of a disc of this radius
            (robot radius + safety): cells whose centre is closer than this to a
            blocked square are blocked (0: the grid as it is). Endpoints inside that
            zone are planned out of, not refused.
        inflation: Nav2-style inflation cost on the step lengths (off by default).
        margin: [m] clearance every key-node segment keeps (exact); ``None``: the
            same as ``clearance``.
    """

    prune: bool = False
    weight: HeuristicWeight = field(default_factory=HeuristicWeight)
    key_nodes: bool = False
    corner_cutting: bool = False
    clearance: float = 0.0
    inflation: Inflation = field(default_factory=Inflation)
    margin: float | None = None

    def __post_init__(self):
        for name in ("clearance", "margin"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(
                    f"AStarOptions.{name} must be finite and >= 0, got {v!r}"
                )

    @property
    def los_margin(self) -> float:
        """[m] the clearance of the key-node line of sight."""
        return self.clearance if self.margin is None else self.margin

    @classmethod
    def traditional(cls) -> AStarOptions:
        """F = G + H, all 8 neighbours, the cell path as is."""
        return cls()

    @classmethod
    def improved(
        cls,
        prune: bool = True,
        weight: HeuristicWeight | None = None,
        key_nodes: bool = True,
        margin: float | None = None,
        clearance: float = 0.0,
        inflation: Inflation | None = None,
    ) -> AStarOptions:
        """The paper's improved A*: pruning, w = exp(K), key nodes (each switchable),
        in the configuration space of ``clearance`` if > 0."""
        if weight is None:
            weight = HeuristicWeight("exp", 1.0)
        return cls(
            prune=prune,
            weight=weight,
            key_nodes=key_nodes,
            margin=margin,
            clearance=clearance,
            inflation=inflation or Inflation(),
        )


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What :func:`plan` found.

    Attributes:
        success: whether a path was found.
        reason: ``""`` on success, else why not (``"start out of bounds"``,
            ``"goal out of bounds"``, ``"start blocked"``, ``"goal blocked"``,
            ``"unreachable"``, or ``"too narrow"``: the grid has a route but none
            is wide enough for a disc of radius ``options.clearance``).
        cells: int ``[n, 2]`` (row, col) cell path, start to goal (``[0, 2]`` on
            failure).
        xy: float ``[n, 2]`` world centres of ``cells`` [m].
        key_cells: int ``[k, 2]`` key nodes (first = start, last = goal).
        key_xy: float ``[k, 2]`` their world centres [m].
        length: Euclidean length of the final path (the key-node polyline) [m];
            ``inf`` on failure.
        cell_length: length of the cell path [m]; ``inf`` on failure.
        turns: interior vertices of the final path where the direction changes.
        expanded: nodes expanded (both searches when it fell back).
        time_s: wall time of the whole call [s].
        fallback: the pruned search failed and was redone with all 8 neighbours.
    """

    success: bool
    reason: str
    cells: np.ndarray
    xy: np.ndarray
    key_cells: np.ndarray
    key_xy: np.ndarray
    length: float
    cell_length: float
    turns: int
    expanded: int
    time_s: float
    fallback: bool = False


def kept_directions(d_row: int, d_col: int) -> tuple[int, ...]:
    """Reference rule of direction pruning: the 5 neighbour indices kept.

    The neighbours (see :data:`DIRECTIONS`) are sorted by the angle between their move
    direction and the vector ``(d_col, d_row)`` = goal - current in (x, y), ties by the
    lower neighbour index (counterclockwise from +x); the first 5 are kept. For integer
    offsets no tie reaches the 5th place (that needs an angle of 22.5 deg + k 45 deg,
    whose tangent is irrational), so the kept set is always the arc of 5 around the
    nearest direction. ``(0, 0)`` counts as +x (the search never prunes at the goal).
    """
    theta = math.atan2(d_row, d_col)
    devs = []
    for k in range(8):
        dev = abs((k * math.pi / 4 - theta + math.pi) % (2 * math.pi) - math.pi)
        devs.append((round(dev, 12), k))
    return tuple(sorted(k for _, k in sorted(devs)[:_N_KEEP]))


def _nearest_direction(d_row: int, d_col: int) -> int:
    """Index of the neighbour direction nearest to ``(d_col, d_row)`` (x, y); the
    5 kept by pruning are this one +-2. Inlined in :func:`_search`."""
    return math.floor(math.atan2(d_row, d_col) * (4.0 / math.pi) + 0.5) & 7


def _arc_mask(k: int) -> int:
    """Bit mask of the 5 directions k-2 .. k+2 (mod 8)."""
    return sum(1 << ((k + j) % 8) for j in range(-2, 3))


_ARC_MASKS = tuple(_arc_mask(k) for k in range(8))


def pruned_directions(d_row: int, d_col: int) -> tuple[int, ...]:
    """The neighbour indices the pruned search keeps for the offset goal - current
    ``(d_row, d_col)``: the nearest direction +-2, by the bit mask :func:`_search`
    uses; the same set as :func:`kept_directions`."""
    mask = _ARC_MASKS[_nearest_direction(d_row, d_col)]
    return tuple(k for k in range(8) if mask >> k & 1)


@functools.lru_cache(maxsize=16)  # the same few map widths, planned again and again
def _move_table(cols: int) -> tuple[tuple[tuple[int, float, int, int, int], ...], ...]:
    """For each 8-bit legal-move mask, the tuple of moves
    ``(index offset, cost [cells], direction, d_row, d_col)``."""
    moves = [
        (dr * cols + dc, SQRT2 if dr and dc else 1.0, k, dr, dc)
        for k, (dr, dc) in enumerate(DIRECTIONS)
    ]
    return tuple(tuple(m for m in moves if mask >> m[2] & 1) for mask in range(256))


def _legal_moves(occupied: np.ndarray, corner_cutting: bool) -> bytes:
    """Flat uint8 mask per cell: bit k set when move k from that free cell is legal."""
    rows, cols = occupied.shape
    free = np.pad(~occupied, 1, constant_values=False)

    def at(dr, dc):
        return free[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]

    mask = np.zeros((rows, cols), np.uint8)
    for k, (dr, dc) in enumerate(DIRECTIONS):
        ok = at(dr, dc).copy()
        if dr and dc and not corner_cutting:
            ok &= at(dr, 0) & at(0, dc)
        mask |= ok.astype(np.uint8) << k
    mask[occupied] = 0
    return mask.tobytes()


_PREPARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _prepare(grid: GridMap, options: AStarOptions, endpoints, discs=()):
    """``(legal-move masks, move table, step-cost multipliers or None)`` of a query.

    Cached per (read-only) grid object, corner rule, clearance and inflation, unless
    an endpoint lies in the inflated zone (then its escape cells are opened for this
    query only, :func:`jaxnav.planning.costmap.escape_cells`) or there are discs.
    """
    blocked = costmap.blocked_cells(grid, options.clearance, discs)
    escape = None
    if options.clearance > 0 or len(discs):
        escape = costmap.escape_cells(grid, blocked, endpoints, discs)
        if not escape.any():
            escape = None
    cacheable = escape is None and not len(discs)
    key = (options.corner_cutting, options.clearance, options.inflation)
    per_grid = _PREPARED.setdefault(grid, {})
    if cacheable and key in per_grid:
        return per_grid[key]
    if escape is not None:
        blocked = blocked & ~escape
    cost = costmap.step_costs(
        grid, options.clearance, options.inflation, escape, discs
    )
    moves = _legal_moves(blocked, options.corner_cutting)
    if len(discs):  # steps that pass a disc between two free centres
        mask = costmap.disc_step_mask(grid, options.clearance, discs, DIRECTIONS)
        moves = (np.frombuffer(moves, np.uint8) & ~mask.ravel()).tobytes()
    prepared = (
        moves,
        _move_table(grid.cols),
        # 8 bytes a cell, from the float64 buffer (not element by element)
        None if cost is None else array("d", np.asarray(cost, np.float64).tobytes()),
    )
    if cacheable:
        per_grid[key] = prepared
    return prepared


def _search(moves, table, rows, cols, start, goal, prune, weight, cost=None):
    """One A* search in cell units (``cost``: per-cell step multipliers, or None).
    Returns (parent-direction bytearray or None, nodes expanded)."""
    n = rows * cols
    mult = cost if cost is not None else [1.0] * n
    g = [math.inf] * n
    closed = bytearray(n)
    pdir = bytearray(n)
    gr, gc = divmod(goal, cols)
    sr, sc = divmod(start, cols)
    s_dist = math.hypot(gr - sr, gc - sc)
    wfun = None if weight.kind == "none" else weight
    # e^(lam K) inlined (the improved A*'s weight, called for every push)
    lam = float(weight.lam) if weight.kind == "exp" else None
    exp = math.exp
    arcs = _ARC_MASKS
    pop, push, sqrt, atan2, floor = (
        heapq.heappop, heapq.heappush, math.sqrt, math.atan2, math.floor,
    )  # fmt: skip
    quarter = 4.0 / math.pi
    h0 = s_dist * (wfun(1.0) if wfun is not None else 1.0)
    g[start] = 0.0
    heap = [(h0, s_dist, start)]
    expanded = 0
    while heap:
        _, _, cur = pop(heap)
        if closed[cur]:
            continue
        closed[cur] = 1
        expanded += 1
        if cur == goal:
            return pdir, expanded
        r, c = divmod(cur, cols)
        dy = gr - r
        dx = gc - c
        if prune:
            k = floor(atan2(dy, dx) * quarter + 0.5) & 7  # _nearest_direction
            nbrs = table[moves[cur] & arcs[k]]
        else:
            nbrs = table[moves[cur]]
        gcur = g[cur]
        for off, step, d, dr, dc in nbrs:
            nb = cur + off
            if closed[nb]:
                continue
            ng = gcur + step * mult[nb]
            if ng < g[nb]:
                g[nb] = ng
                pdir[nb] = d
                ey = dy - dr
                ex = dx - dc
                h = sqrt(ex * ex + ey * ey)
                if wfun is None:
                    push(heap, (ng + h, h, nb))
                elif lam is not None:
                    push(heap, (ng + exp(min(lam * (h / s_dist), _MAX_EXP)) * h, h, nb))
                else:
                    push(heap, (ng + wfun(h / s_dist) * h, h, nb))
    return None, expanded


def _walk_back(pdir: bytearray, cols: int, start: int, goal: int) -> np.ndarray:
    """Cell path (row, col) from the parent directions, start to goal."""
    back = [dr * cols + dc for dr, dc in DIRECTIONS]
    path = [goal]
    cur = goal
    while cur != start:
        cur -= back[pdir[cur]]
        path.append(cur)
    idx = np.array(path[::-1], dtype=np.int64)
    return np.stack([idx // cols, idx % cols], axis=1)


def _check_endpoint(grid: GridMap, cell, what: str) -> str:
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < grid.rows and 0 <= c < grid.cols):
        return f"{what} out of bounds"
    if grid.occupied[r, c]:
        return f"{what} blocked"
    return ""


def _failure(reason: str, expanded: int, t0: float, fallback: bool) -> PlanResult:
    empty_i = np.zeros((0, 2), np.int64)
    empty_f = np.zeros((0, 2), float)
    return PlanResult(
        False, reason, empty_i, empty_f, empty_i, empty_f, math.inf, math.inf, 0,
        expanded, time.perf_counter() - t0, fallback,
    )  # fmt: skip


def plan(
    grid: GridMap, start, goal, options: AStarOptions | None = None, discs=()
) -> PlanResult:
    """Plan from cell ``start`` to cell ``goal``, both ``(row, col)``.

    Args:
        grid: the map.
        start: start cell ``(row, col)``.
        goal: goal cell ``(row, col)``.
        options: which improvements are on (default: traditional A*).
        discs: ``(x, y, r)`` [m] discs that count as obstacles too (a mission's
            seen dynamic obstacles when it replans), kept ``options.clearance`` from
            (:mod:`jaxnav.planning.costmap`) and by the key nodes' line of sight.

    Returns:
        A :class:`PlanResult`; ``success=False`` with a ``reason`` when there is no
        path or an endpoint is out of bounds or blocked. Never raises for those.
    """
    t0 = time.perf_counter()
    options = options or AStarOptions.traditional()
    for cell, what in ((start, "start"), (goal, "goal")):
        reason = _check_endpoint(grid, cell, what)
        if reason:
            return _failure(reason, 0, t0, False)
    rows, cols = grid.shape
    s = int(start[0]) * cols + int(start[1])
    e = int(goal[0]) * cols + int(goal[1])
    moves, table, cost = _prepare(grid, options, (start, goal), discs)
    pdir, expanded = _search(
        moves, table, rows, cols, s, e, options.prune, options.weight, cost
    )
    fallback = False
    if pdir is None and options.prune:
        fallback = True
        pdir, more = _search(
            moves, table, rows, cols, s, e, False, options.weight, cost
        )
        expanded += more
    if pdir is None:
        reason = "unreachable"
        if options.clearance > 0:  # would a point robot get through?
            raw = replace(options, clearance=0.0, inflation=Inflation(), prune=False)
            if plan(grid, start, goal, raw, discs).success:
                reason = "too narrow"
        return _failure(reason, expanded, t0, fallback)
    cells = _walk_back(pdir, cols, s, e)
    res = grid.resolution
    cell_length = polyline_length(cells) * res
    if options.key_nodes:
        key_cells = extract_key_nodes(grid, cells, options.los_margin, discs)
    else:
        key_cells = remove_collinear(cells)
    return PlanResult(
        success=True,
        reason="",
        cells=cells,
        xy=cell_to_world(grid, cells),
        key_cells=key_cells,
        key_xy=cell_to_world(grid, key_cells),
        length=polyline_length(key_cells) * res,
        cell_length=cell_length,
        turns=len(turning_points(key_cells)),
        expanded=expanded,
        time_s=time.perf_counter() - t0,
        fallback=fallback,
    )


def plan_xy(
    grid: GridMap, start_xy, goal_xy, options: AStarOptions | None = None, discs=()
):
    """:func:`plan` between world points ``(x, y)`` [m], each snapped to its cell."""
    start = world_to_cell(grid, np.asarray(start_xy, float))
    goal = world_to_cell(grid, np.asarray(goal_xy, float))
    return plan(grid, tuple(start), tuple(goal), options, discs)
