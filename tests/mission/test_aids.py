"""The planning aids in closed loop: replanning around a parked disc, recovery from
a wall, batched runs equal single ones with replanning on, and the failure classes
of constructed missions."""

from __future__ import annotations

import math
from dataclasses import replace

import jax
import numpy as np
import pytest

from jaxnav import batch
from jaxnav.experiments.scenario import parse_scenario
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.mission.planner import Planner
from jaxnav.mission.replan import Replanner
from jaxnav.mission.result import simulate
from jaxnav.mission.spec import FAILURES, config_for, scenario_spec

# two corridors around a block: the lower one (rows 1-2) is the shorter way
CORRIDORS = [
    "@@@@@@@@@@@@@@@@",
    "@..............@",
    "@..............@",
    "@...@@@@@@@@...@",
    "@...@@@@@@@@...@",
    "@...@@@@@@@@...@",
    "@..............@",
    "@..............@",
    "@@@@@@@@@@@@@@@@",
]
# a disc that fills the lower corridor, seen from 3 m away
PARKED = {"x": 8.0, "y": 2.0, "radius": 0.75, "trigger": 3.0}


def _scenario(rows, start, goal, planner=None, obstacles=(), max_time=60.0, **robot):
    data = {
        "map": {"rows": list(rows)},
        "start": dict(zip(("x", "y", "theta"), start, strict=False)),
        "goal": {"x": goal[0], "y": goal[1]},
        "robot": {"preset": "jackal", **robot},
        "planner": {"max_time": max_time, "stuck_time": 10.0},
        "obstacles": [dict(o) for o in obstacles],
    }
    scenario = parse_scenario(data, "test")
    return scenario if planner is None else replace(scenario, planner=planner)


@pytest.fixture(scope="module")
def detour():
    sc = _scenario(
        CORRIDORS, (2.0, 2.0, 0.0), (14.0, 2.0), obstacles=[PARKED], max_time=90.0
    )
    return sc, simulate(sc)


def test_a_disc_parked_in_a_corridor_is_passed_through_the_other_one(detour):
    sc, res = detour
    assert res.plan.success and max(res.plan.xy[:, 1]) < 3.0  # planned below
    assert res.reason == "success" and int(res.metrics.n_replans) >= 1
    route = np.asarray(res.replans[-1][1])
    assert max(route[:, 1]) > 5.0  # the new route takes the upper corridor
    assert max(res.trajectory[:, 1]) > 5.0 and float(res.metrics.min_clearance) > 0


def test_without_replanning_it_is_stuck_and_blocked_by_the_disc(detour):
    sc, _ = detour
    res = simulate(replace(sc, planner=replace(sc.planner, replan=False)))
    assert res.reason == "stuck"
    assert res.failure == "blocked by a dynamic obstacle"
    assert int(res.metrics.n_replans) == 0


def test_a_robot_facing_a_wall_rotates_in_place_toward_the_route():
    # the goal is behind the robot, which faces the wall 0.6 m ahead
    sc = _scenario(CORRIDORS, (14.0, 1.5, 0.0), (2.0, 1.5), max_time=40.0)
    res = simulate(sc)
    assert res.reason == "success" and int(res.metrics.n_rotate) >= 1
    modes, v = res.modes, res.trajectory[:, 3]
    turning = np.flatnonzero(modes == 1)
    assert turning[0] < 5  # it starts by turning ...
    assert np.all(np.abs(v[turning]) < 0.21)  # ... in place (braking to v ~ 0)
    # without the aid the DWA starts along an arc instead
    literal = simulate(replace(sc, planner=replace(sc.planner, rotate=False)))
    assert int(literal.metrics.n_rotate) == 0


@pytest.mark.slow  # ~25 s; test_sensed.py: a replanned sweep's rows = single runs
def test_batched_missions_equal_single_missions_with_replanning_on(detour):
    sc, single = detour
    scenarios = [
        sc,
        _scenario(CORRIDORS, (2.0, 6.5, 0.0), (14.0, 6.5)),
        _scenario(CORRIDORS, (2.0, 2.0, 0.0), (14.0, 1.5), obstacles=[PARKED]),
    ]
    cfg = config_for(sc)
    specs = [scenario_spec(s, cfg)[0] for s in scenarios]
    options = [s.planner.astar_options(s.robot) for s in scenarios]
    grids = [s.grid for s in scenarios]
    cmaps = [make_clearance_map(g) for g in grids]
    weights = [s.weight_params() for s in scenarios]
    met, traj, _ = batch.simulate_list(
        specs, cmaps, weights, cfg, chunk=200,
        replanner=Replanner.for_batch(grids, options, cfg),
    )  # fmt: skip
    # in blocks of two: missions 0-1, then 2 with a padding mission; each call has
    # the replanner of its own missions, whose events keep their batch index
    blocked_replanner = Replanner.for_batch(grids, options, cfg)
    b_met, b_traj, _ = batch.simulate_list(
        specs, cmaps, weights, cfg, chunk=200, replanner=blocked_replanner, block=2
    )
    assert b_traj.shape == traj.shape
    for k, s in enumerate(scenarios):
        one = single if k == 0 else simulate(s)
        steps = int(one.metrics.steps)
        for m, t in ((met, traj), (b_met, b_traj)):
            assert int(m.steps[k]) == steps and int(m.reason[k]) == one.metrics.reason
            assert int(m.n_replans[k]) == int(one.metrics.n_replans)
            np.testing.assert_allclose(
                t[k, : steps + 1], one.trajectory, rtol=1e-5, atol=1e-5
            )
    assert int(met.n_replans[0]) >= 1 and int(met.n_replans[2]) >= 1
    events = [e[0] for e in blocked_replanner.events]
    assert sorted(set(events)) == [0, 2]
    assert len(events) == int(b_met.n_replans.sum())
    # the two blocks ran in flight together; each alone gives the same rows, bit
    # for bit (mission 2's block is padded to two missions either way)
    shape = tuple(max(c.field.shape[i] for c in cmaps) for i in (0, 1))
    for lo, hi in ((0, 2), (2, 3)):
        alone = batch.simulate_list(
            specs[lo:hi], cmaps[lo:hi], weights[lo:hi], cfg, chunk=200,
            replanner=Replanner.for_batch(grids[lo:hi], options[lo:hi], cfg),
            block=2, shape=shape,
        )  # fmt: skip
        np.testing.assert_array_equal(alone[1], b_traj[lo:hi])
        for a, b in zip(jax.tree.leaves(alone[0]), jax.tree.leaves(b_met),
                        strict=True):  # fmt: skip
            np.testing.assert_array_equal(a, b[lo:hi])
    # refilled: five missions in runs of three and two on two lanes, the third
    # taking the lane the first freed; each row and each mission's replanning
    # events as alone
    order = [0, 1, 2, 0, 2]
    pick = [[x[k] for k in order] for x in (specs, cmaps, weights, grids, options)]
    rp = Replanner.for_batch(pick[3], pick[4], cfg)
    r_met, r_traj, _ = batch.simulate_list(*pick[:3], cfg, chunk=200, replanner=rp,
                                           block=2, shape=shape,
                                           slices=[3, 2])  # fmt: skip
    for i, k in enumerate(order):
        alone = (b_met, b_traj)
        np.testing.assert_array_equal(r_traj[i], alone[1][k])
        for a, b in zip(jax.tree.leaves(r_met), jax.tree.leaves(alone[0]),
                        strict=True):  # fmt: skip
            np.testing.assert_array_equal(a[i], b[k])
        mine = [e[1] for e in rp.events if e[0] == i]
        assert mine == [e[1] for e in blocked_replanner.events if e[0] == k]


# ------------------------------------------------------------------ failure classes

ROOM = ["@" * 12] + ["@" + "." * 10 + "@"] * 8 + ["@" * 12]


def test_failure_timeout():
    res = simulate(_scenario(ROOM, (1.5, 1.5, 0.0), (10.5, 8.5), max_time=3.0))
    assert (res.reason, res.failure) == ("timeout", "timeout")


def test_failure_collision_with_a_disc_the_robot_cannot_see():
    planner = replace(Planner(), evade=False)
    fast = {"x": 9.0, "y": 4.5, "vx": -1.5, "radius": 0.3, "appear_at": 1.0}
    sc = _scenario(ROOM, (2.0, 4.5, 0.0), (10.5, 4.5), planner, [fast])
    res = simulate(replace(sc, sensor_range=1e-3))
    assert (res.reason, res.failure) == ("collision", "collision (dynamic)")


def test_failure_collision_with_the_map():
    # a start overlapping the wall (possible from the library, not from a file)
    sc = _scenario(ROOM, (1.5, 1.5, 0.0), (10.5, 8.5))
    cfg = config_for(sc)
    spec, plan = scenario_spec(sc, cfg)
    spec = spec._replace(start=spec.start._replace(pose=np.float32([1.1, 4.5, 0.0])))
    res_cmap = make_clearance_map(sc.grid)
    met, _, _ = batch.simulate_list([spec], [res_cmap], [sc.weight_params()], cfg)
    assert int(met.reason[0]) == 1 and int(met.failure[0]) == 5  # collision (static)


WALL = [r[:6] + "@" + r[7:] if 0 < i < 9 else r for i, r in enumerate(ROOM)]


def test_failure_stalled_at_a_static_obstacle():
    # no global plan: the DWA heads straight for a goal behind a wall and stops
    planner = Planner.paper("none", dist_turn=math.pi / 2)
    res = simulate(_scenario(WALL, (2.5, 4.5, 0.0), (9.5, 4.5), planner))
    assert (res.reason, res.failure) == ("stuck", "stalled at a static obstacle")


def test_failure_oscillating():
    # the same with the paper's Dist: curls into free space win by turns, left and
    # right, in front of the wall
    res = simulate(_scenario(WALL, (2.5, 4.5, 0.0), (9.5, 4.5), Planner.paper("none")))
    assert (res.reason, res.failure) == ("stuck", "oscillating")


def test_failure_stuck_in_open_space():
    # a robot too slow to make progress, in the middle of the room
    res = simulate(
        _scenario(ROOM, (5.5, 4.5, 0.0), (9.5, 4.5), Planner.paper(), v_max=0.005)
    )
    assert (res.reason, res.failure) == ("stuck", "stuck in open space")


def test_failure_blocked_by_a_dynamic_obstacle_is_also_seen_without_a_plan():
    disc = {"x": 6.0, "y": 4.0, "radius": 0.8}  # fills the 2 m corridor
    corridor = ["@" * 12, "@" * 12, "@" * 12]
    corridor += ["@" + "." * 10 + "@"] * 2 + ["@" * 12] * 3
    sc = _scenario(corridor, (2.0, 4.0, 0.0), (10.5, 4.0), Planner.paper(), [disc])
    res = simulate(sc)
    assert (res.reason, res.failure) == ("stuck", "blocked by a dynamic obstacle")


def test_every_failure_class_has_a_constructed_case_above():
    tested = {"timeout", "collision (dynamic)", "collision (static)", "oscillating",
              "stalled at a static obstacle", "stuck in open space",
              "blocked by a dynamic obstacle"}  # fmt: skip
    assert set(FAILURES) == tested | {"none"}


@pytest.mark.parametrize("far_share", [0.0, 0.05, 0.5])
def test_the_look_ahead_point_is_the_same_when_a_batch_tests_the_far_points_only_where_they_are_reached(far_share):  # noqa: E501
    # robots on a bent route among random discs; those whose reach passes the first
    # N_NEAR points (far_share of them) are the ones the gate tests further
    import jax.numpy as jnp

    from jaxnav import gate
    from jaxnav.maps.grid import make_grid
    from jaxnav.mission import aids
    from jaxnav.mission.spec import make_route

    grid = make_grid(np.zeros((48, 48), bool), 0.25)
    cmap = make_clearance_map(grid)
    route = jax.tree.map(jnp.asarray, make_route([(1.0, 1.0), (7.0, 2.0), (9.0, 10.0)],
                                                 128))  # fmt: skip
    rng = np.random.default_rng(int(100 * far_share))
    n = 40
    far = rng.random(n) < far_share
    spacing = float(route.s[1] - route.s[0])
    reach = np.where(far, rng.uniform(aids.N_NEAR + 0.5, aids.N_AHEAD, n),
                     rng.uniform(0.5, aids.N_NEAR - 0.5, n)) * spacing  # fmt: skip
    xy = np.asarray(route.xy)
    pos = xy[None, 0] + rng.normal(0.0, 0.2, (n, 2))
    discs = xy[rng.integers(2, 30, (n, 3))] + rng.normal(0.0, 0.3, (n, 3, 2))
    radius = rng.uniform(0.1, 0.3, (n, 3))
    on = rng.random((n, 3)) < 0.5
    args = jax.tree.map(jnp.asarray, (pos, reach, discs, radius, on))

    def point(pos, reach, xy, r, on, gated):
        def only(pred, fn, default, *a):
            return gate.when(pred, fn, default, *a, share=0.125)

        return aids.look_ahead(pos, jnp.int32(0), route, cmap, jnp.float32(0.3), xy,
                               r, on, reach, only=only if gated else None)  # fmt: skip

    got = jax.jit(jax.vmap(lambda *a: point(*a, gated=True)))(*args)
    want = jax.jit(jax.vmap(lambda *a: point(*a, gated=False)))(*args)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    # the far robots aim beyond the first N_NEAR points, which the gate tested
    d = np.linalg.norm(xy[None] - np.asarray(got[0])[:, None], axis=2)
    index = d.argmin(axis=1)
    assert (index[far & np.asarray(got[1])] >= aids.N_NEAR).any() == bool(far.any())
    assert (index[~far] < aids.N_NEAR).all()
