"""The replanner against direct calls of the global planner: what it writes into a
mission's spec, and that the A* results it remembers serve only requests with the
same map, cells, options and discs."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.grid import world_to_cell
from jaxnav.mission import loop
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import config_for, make_route, scenario_spec, stack_pytrees
from jaxnav.planning.keynodes import pad_key_nodes
from jaxnav.planning.route import global_plan

from .test_aids import CORRIDORS, PARKED, _scenario

# (x, y) [m] of each mission when it asks: 0 and 1 at one point, 2 elsewhere in the
# same cell, 3 in another cell; 4 at 0's point with the disc not seen
POSITIONS = [(3.2, 2.1), (3.2, 2.1), (3.45, 2.35), (5.5, 1.6), (3.2, 2.1)]


@pytest.fixture(scope="module")
def asked():
    sc = _scenario(CORRIDORS, (2.0, 2.0, 0.0), (14.0, 2.0), obstacles=[PARKED])
    cfg = config_for(sc)
    spec, _ = scenario_spec(sc, cfg)
    cmap = make_clearance_map(sc.grid)
    carry = jax.tree.map(np.asarray, loop.init_carry(spec, cmap))
    n = len(POSITIONS)
    carry = jax.tree.map(np.array, stack_pytrees([carry] * n))
    specs = jax.tree.map(np.array, stack_pytrees([spec] * n))
    carry.state.pose[:, :2] = np.float32(POSITIONS)
    carry.steps[:] = 40  # the disc (no trigger time) has been on since t = 0
    carry.obs_on[:, 0] = True
    carry.obs_seen[:, 0] = True
    carry.obs_seen[4, 0] = False
    carry.obs_t_on[:, 0] = 0.0
    carry.replan[:] = True
    options = [sc.planner.astar_options(sc.robot)] * n
    return sc, cfg, carry, specs, options


def test_each_request_gets_the_plan_of_a_direct_call(asked):
    sc, cfg, carry, specs, options = asked
    rp = Replanner.for_batch([sc.grid] * len(POSITIONS), options, cfg)
    c, s = rp(jax.tree.map(np.array, carry), jax.tree.map(np.array, specs))
    xy = specs.obstacles.xy[0, 0]
    disc = (float(xy[0]), float(xy[1]), float(specs.obstacles.radius[0, 0]))
    for i, pos in enumerate(POSITIONS):
        discs = [] if i == 4 else [disc]
        at = np.float32(pos).astype(np.float64)  # where the carry has the robot
        ref = global_plan(sc.grid, at, specs.goal[i], options[i], discs=discs)
        keys = pad_key_nodes(ref.targets, cfg.max_key_nodes)
        np.testing.assert_array_equal(s.keys.xy[i], keys.xy)
        assert s.keys.n_valid[i] == keys.n_valid
        route = make_route(np.concatenate([at[None], ref.route]), cfg.max_route_points)
        np.testing.assert_array_equal(s.route.xy[i], route.xy)
        assert not c.replan[i] and c.key_idx[i] == 0 and c.n_replans[i] == 1
    # the disc turns missions 0-3 to the upper corridor; 4 did not see it
    assert max(s.keys.xy[0, : s.keys.n_valid[0], 1]) > 5.0
    assert max(s.keys.xy[4, : s.keys.n_valid[4], 1]) < 3.0
    # 0, 1 and 2 share a cell and the disc: one search serves the three
    same = [tuple(world_to_cell(sc.grid, np.float64(p))) for p in POSITIONS[:3]]
    assert len(set(same)) == 1
    info = rp.plans.cache_info()
    assert (info.misses, info.hits) == (3, 2)
    assert len(rp.events) == len(POSITIONS)


def test_a_pools_lanes_share_the_replanners_memory(asked):
    sc, cfg, carry, specs, options = asked
    rp = Replanner.for_batch([sc.grid] * len(POSITIONS), options, cfg)
    lanes = rp.lanes([2, -1, 1])  # missions 2 and 1, and an idle lane
    sub = jax.tree.map(lambda a: np.array(a[[2, 0, 1]]), (carry, specs))
    sub[0].done[1] = True  # an idle lane is done
    lanes(*sub)
    _, full = rp(jax.tree.map(np.array, carry), jax.tree.map(np.array, specs))
    assert lanes.plans is rp.plans
    assert rp.plans.cache_info().misses == 3  # 1-2 planned once, in the lanes
    assert [e[0] for e in rp.events[:2]] == [2, 1]  # the lanes', by batch index
    np.testing.assert_array_equal(sub[1].keys.xy[0], full.keys.xy[2])
    np.testing.assert_array_equal(sub[1].keys.xy[2], full.keys.xy[1])
    assert sub[0].replan[1] and not sub[0].replan[0]  # the idle lane is not served
    rp.forget()  # what it remembers is dropped; a request gets the same plan again
    assert rp.plans.cache_info().currsize == 0 == lanes.plans.cache_info().currsize
    _, again = rp(jax.tree.map(np.array, carry), jax.tree.map(np.array, specs))
    np.testing.assert_array_equal(again.keys.xy, full.keys.xy)
    assert rp.plans.cache_info().misses == 3  # searched again (its counts restart)


def _signed_brute(occ: np.ndarray, res: float, discs) -> np.ndarray:
    """Reference: signed clearance [m] of each centre (minus the depth inside a
    blocked cell; the border blocked), by brute force over squares, with discs."""
    pad = np.pad(occ, 1, constant_values=True)
    cells = np.argwhere(np.ones_like(pad)).astype(float)
    out = np.zeros(occ.shape)
    for r, c in np.ndindex(occ.shape):
        other = cells[pad.ravel() != occ[r, c]]
        gap = np.maximum(np.abs(other - (r + 1.0, c + 1.0)) - 0.5, 0.0)
        d = np.hypot(gap[:, 0], gap[:, 1]).min() * res
        out[r, c] = -d if occ[r, c] else d
        x, y = (c + 0.5) * res, (r + 0.5) * res
        for dx, dy, rad in discs:
            out[r, c] = min(out[r, c], np.hypot(x - dx, y - dy) - rad)
    return out


@pytest.mark.parametrize("where", ["deep in a block", "beside a disc"])
def test_a_start_with_no_free_neighbour_is_the_least_deep_one(where):
    # the replanner's clearance is 0 in every blocked cell (its tests read the sign);
    # where no neighbour is free, the start is the neighbour least deep inside
    from jaxnav.maps.grid import GridMap, cell_to_world
    from jaxnav.mission.replan import _start_cell
    from jaxnav.planning import costmap

    occ = np.zeros((9, 10), bool)
    occ[2:7, 2:6] = True  # a 5 x 4 block
    res = 0.5
    grid = GridMap(occ, resolution=res)
    if where == "deep in a block":
        cell, discs = (5, 4), ()  # its first neighbour (4, 3) is deeper
    else:  # in the block's corner, a disc over the free cells beside it
        cell, discs = (2, 5), ((3.0, 1.0, 1.0),)
    pos = cell_to_world(grid, cell)
    clear = costmap.clearance_with(grid, discs)
    assert np.all(clear[occ] <= 0)
    got = _start_cell(grid, pos, clear, discs)
    ref = _signed_brute(occ, res, discs)
    r0, c0 = cell
    near = [(r, c) for r in range(r0 - 1, r0 + 2) for c in range(c0 - 1, c0 + 2)]
    assert all(ref[rc] <= 0 for rc in near)  # no free neighbour
    best = max(near, key=lambda rc: ref[rc])  # the first of the largest
    np.testing.assert_allclose(got, cell_to_world(grid, best))
    assert ref[best] > ref[cell]  # less deep than where it stands
