"""Batched entry points: vmap equals a loop (DWA steps, whole missions, a
per-episode function), and new values compile nothing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import batch, presets
from jaxnav.control import dwa
from jaxnav.maps.clearance import make_clearance_map, stack_clearance_maps
from jaxnav.maps.grid import make_grid
from jaxnav.mission.loop import run_mission
from jaxnav.mission.result import to_numpy
from jaxnav.mission.spec import REASONS, MissionConfig, scenario_spec, stack_pytrees
from jaxnav.types import DWAConfig, Obstacles, RobotParams, State, Weights
from tests.helpers import ROOM_POPUP, count_compiles, room_scenario

CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=5, max_obstacles=2)
_select = jax.jit(dwa.select_control, static_argnames="cfg")


def _inputs(n_robots, n_weights, seed):
    rng = np.random.default_rng(seed)
    f32 = np.float32
    n = n_robots
    states = State(
        jnp.asarray(np.c_[rng.uniform(1, 5, (n, 2)), rng.uniform(-3, 3, n)], f32),
        jnp.asarray(np.c_[rng.uniform(0, 0.5, n), rng.uniform(-1, 1, n)], f32),
    )
    targets = jnp.asarray(rng.uniform(0, 6, (n_robots, 2)), f32)
    obstacles = Obstacles(
        jnp.asarray(rng.uniform(0, 6, (n_robots, 2, 2)), f32),
        jnp.asarray(rng.uniform(-0.5, 0.5, (n_robots, 2, 2)), f32),
        jnp.full((n_robots, 2), 0.3, f32),
        jnp.asarray(rng.random((n_robots, 2)) < 0.7),
    )
    weights = Weights(
        *(jnp.asarray(rng.uniform(0.05, 1, n_weights), f32) for _ in "abcd")
    )
    robot = presets.paper_robot()._replace(
        acc_v=jnp.float32(1.0), acc_w=jnp.float32(2.0), brake_v=jnp.float32(2.0),
        brake_w=jnp.float32(4.0), w_max=jnp.float32(1.5), safety=jnp.float32(0.1),
    )  # fmt: skip
    occ = np.random.default_rng(seed + 1).random((24, 24)) < 0.05
    cmap = make_clearance_map(make_grid(occ, resolution=0.25))
    return states, targets, obstacles, cmap, weights, robot


def _item(tree, i):
    return jax.tree_util.tree_map(lambda a: a[i], tree)


def _assert_info_close(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6)


def test_select_controls_over_robots_and_weights_matches_loop():
    states, targets, obstacles, cmap, weights, robot = _inputs(5, 3, seed=0)
    vels, info = batch.select_controls(
        states, targets, obstacles, cmap, weights, robot, CFG
    )
    assert vels.shape == (3, 5, 2) and info.score.shape == (3, 5, CFG.n_samples)
    assert bool(jnp.any(info.any_admissible))
    for i in range(3):
        for j in range(5):
            args = (_item(states, j), targets[j], _item(obstacles, j))
            vel, one = _select(*args, cmap, _item(weights, i), robot, CFG)
            np.testing.assert_allclose(
                np.asarray(vels[i, j]), np.asarray(vel), atol=1e-6
            )
            _assert_info_close(_item(info, (i, j)), one)


def test_select_controls_flat_matches_loop_and_sweeps_a_robot_leaf():
    states, targets, obstacles, cmap, weights, robot = _inputs(6, 6, seed=1)
    vels, info = batch.select_controls_flat(
        states, targets, obstacles, cmap, weights, robot, CFG
    )
    for b in range(6):
        args = (_item(states, b), targets[b], _item(obstacles, b), cmap)
        vel, one = _select(*args, _item(weights, b), robot, CFG)
        np.testing.assert_allclose(np.asarray(vels[b]), np.asarray(vel), atol=1e-6)
        _assert_info_close(_item(info, b), one)
    # sweep the safety distance only: one robot, one weight setting, six values
    safeties = jnp.linspace(0.0, 1.0, 6, dtype=jnp.float32)
    robots = robot._replace(safety=safeties)
    robot_axes = RobotParams(*([None] * len(robot)))._replace(safety=0)
    axes = (None, None, None, None, None, robot_axes)
    one_w = _item(weights, 0)
    args = (_item(states, 0), targets[0], _item(obstacles, 0), cmap, one_w)
    swept, _ = batch.select_controls_flat(*args, robots, CFG, in_axes=axes)
    for b in range(6):
        vel, _ = _select(*args, robot._replace(safety=safeties[b]), CFG)
        np.testing.assert_allclose(np.asarray(swept[b]), np.asarray(vel), atol=1e-6)


def test_new_weight_and_limit_values_compile_nothing():
    states, targets, obstacles, cmap, weights, robot = _inputs(4, 2, seed=2)
    fn = batch.select_controls
    fn(states, targets, obstacles, cmap, weights, robot, CFG)
    new_weights = jax.tree_util.tree_map(lambda a: a * 1.7 + 0.1, weights)
    new_robot = robot._replace(
        v_max=np.float32(0.7), w_max=jnp.float32(0.9), safety=np.float32(0.05)
    )
    with count_compiles() as compiles:
        fn(states, targets, obstacles, cmap, new_weights, robot, CFG)
        out_b, _ = fn(states, targets, obstacles, cmap, weights, new_robot, CFG)
    assert compiles == []
    assert np.all(np.asarray(out_b)[..., 0] <= 0.7 + 1e-6)
    # a new static config does compile (the count is real)
    with count_compiles() as compiles:
        fn(states, targets, obstacles, cmap, weights, robot, CFG, with_info=False)
    assert len(compiles) == 1


@pytest.mark.slow  # ~40 s; the sweep's rows equal single missions in test_sweep.py
def test_batched_missions_equal_single_runs():
    scenarios = [
        room_scenario([ROOM_POPUP]),
        room_scenario([{"x": 9.0, "y": 2.5, "vx": 0.0, "vy": 0.3}], y=5.0),
    ]
    cfg = MissionConfig(max_steps=400, max_key_nodes=16)
    specs = [scenario_spec(s, cfg)[0] for s in scenarios]
    cmap = make_clearance_map(scenarios[0].grid)
    w0 = scenarios[0].weight_params()
    w1 = w0._replace(smooth=np.float32(0.0), velocity=np.float32(0.25))
    singles = {
        (i, j): to_numpy(run_mission(s, cmap, w, cfg))
        for i, w in enumerate((w0, w1))
        for j, s in enumerate(specs)
    }
    stacked = stack_pytrees(specs)
    weights = stack_pytrees([w0, w1])
    met, traj = to_numpy(batch.simulate_missions(stacked, cmap, weights, cfg))
    # the same lanes as one flat batch, as a sweep runs them: the same rows, bit for
    # bit (weight-major: lane 2 i + j is weight setting i, robot j)
    lanes = jax.tree.map(lambda a: np.concatenate([a, a]), stacked)
    lane_w = jax.tree.map(lambda a: np.repeat(a, 2), weights)
    smet, _, _ = batch.simulate_flat(lanes, cmap, lane_w, cfg, chunk=200)
    for name, got, want in zip(met._fields, met, smet, strict=True):
        np.testing.assert_array_equal(np.reshape(got, np.shape(want)), want, name)
    # over different maps padded to a common shape, as a flat early-exit batch
    bigger = make_clearance_map(room_scenario().grid.with_occupancy(np.zeros((12, 18))))
    common = (bigger.field.shape[0] + 4, bigger.field.shape[1] + 4)  # pads all four
    cmaps = stack_clearance_maps([cmap, cmap, cmap, bigger], shape=common)
    flat_specs = jax.tree.map(lambda a: np.concatenate([a, a]), stacked)
    flat_w = jax.tree.map(lambda a: np.repeat(a, 2), weights)
    fmet, ftraj, _ = batch.simulate_flat(
        flat_specs, cmaps, flat_w, cfg, per_robot_map=True, chunk=200
    )
    for (i, j), (m, tr) in singles.items():
        np.testing.assert_allclose(traj[i, j], tr, rtol=1e-5, atol=1e-5)
        assert int(met.reason[i, j]) == int(m.reason)
        assert int(met.steps[i, j]) == int(m.steps)
        k = 2 * i + j
        if k < 3:  # the fourth flat mission runs on the empty map
            np.testing.assert_allclose(ftraj[k], tr, rtol=1e-5, atol=1e-5)
            assert int(fmet.steps[k]) == int(m.steps)
    assert int(fmet.reason[3]) in range(len(REASONS) - 1)


def test_simulate_missions_names_inputs_without_their_leading_axis():
    cfg = MissionConfig(max_steps=4, max_key_nodes=16)
    scenario = room_scenario()
    specs = stack_pytrees([scenario_spec(scenario, cfg)[0]] * 2)
    cmap = make_clearance_map(scenario.grid)
    w = scenario.weight_params()  # one setting, no W axis
    with pytest.raises(ValueError, match="weights: every leaf needs"):
        batch.simulate_missions(specs, cmap, w, cfg)
    one = scenario_spec(scenario, cfg)[0]  # one mission, no R axis
    with pytest.raises(ValueError, match="specs: every leaf needs"):
        batch.simulate_missions(one, cmap, stack_pytrees([w]), cfg)


def test_map_episodes_equals_a_loop_with_shared_or_stacked_maps():
    def fn(weights, episode, cmap, scale):
        return scale * weights.heading * jnp.sum(episode) + cmap.field[0, 0]

    w = presets.paper_weights()
    episodes = jnp.arange(12.0).reshape(4, 3)
    cm = make_clearance_map(make_grid(np.zeros((3, 3))))
    shared = batch.map_episodes(fn, w, episodes, cm, 2.0)
    cms = stack_clearance_maps([cm] * 4)
    offsets = np.arange(4.0, dtype=np.float32)[:, None, None]
    cms = cms._replace(field=cms.field + offsets)
    stacked = batch.map_episodes(fn, w, episodes, cms, 2.0, per_episode_map=True)
    for k in range(4):
        assert float(shared[k]) == pytest.approx(float(fn(w, episodes[k], cm, 2.0)))
        one = cms._replace(field=cms.field[k])
        assert float(stacked[k]) == pytest.approx(float(fn(w, episodes[k], one, 2.0)))


def _three_room_missions():
    """``(specs, cmaps, weights, cfg)`` of three room missions (one with a pop-up
    disc), 100 steps at most."""
    scenarios = [room_scenario([ROOM_POPUP]), room_scenario(y=5.0)]
    scenarios.append(room_scenario(y=7.0))
    cfg = MissionConfig(max_steps=100, max_key_nodes=16)
    specs = [scenario_spec(s, cfg)[0] for s in scenarios]
    cmaps = [make_clearance_map(s.grid) for s in scenarios]
    return specs, cmaps, [s.weight_params() for s in scenarios], cfg


@pytest.mark.slow  # ~40 s; the sweep's rows equal single missions in test_sweep.py
def test_a_sharded_batch_equals_the_unsharded_one_and_padding_changes_no_row():
    specs, cmaps, ws, cfg = _three_room_missions()
    mesh = batch.local_mesh()  # this process's one CPU device (conftest)
    plain = batch.simulate_list(specs, cmaps, ws, cfg, chunk=50)
    sharded = batch.simulate_list(specs, cmaps, ws, cfg, chunk=50, mesh=mesh)
    # one mission alone is padded to two (a padding mission, done from the start)
    alone = batch.simulate_list(specs[:1], cmaps[:1], ws[:1], cfg, chunk=50, mesh=mesh)
    for a, b, c in zip(*(jax.tree.leaves(r[0]) for r in (plain, sharded, alone)),
                       strict=True):  # fmt: skip
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a[:1], c)
    np.testing.assert_array_equal(plain[1], sharded[1])
    assert alone[1].shape == (1, 101, 6)
    assert [batch.padded_size(n, d) for n, d in ((1, 1), (3, 1), (5, 4), (9, 4))] == [
        2, 3, 8, 12]  # fmt: skip
    # blocked: calls of block_size(n, block) missions per device
    assert [batch.padded_size(n, d, b) for n, d, b in
            ((1, 1, 8), (3, 1, 2), (5, 4, 2), (9, 4, 8), (300, 2, 128))] == [
        2, 4, 8, 32, 512]  # fmt: skip


@pytest.mark.slow  # ~1 min: 1,000 missions, blocked, on 1 and 2 devices
def test_blocked_runs_give_the_same_rows_with_and_without_a_mesh():
    # three missions in blocks of two: a call of missions 0-1, then one of mission 2
    # and a padding mission done from the start; the same shapes on and off the mesh
    specs, cmaps, ws, cfg = _three_room_missions()
    plain = batch.simulate_list(specs, cmaps, ws, cfg, chunk=50)
    runs = [batch.simulate_list(specs, cmaps, ws, cfg, chunk=50, block=2, mesh=m)
            for m in (None, batch.local_mesh())]  # fmt: skip
    for a, b, c in zip(*(jax.tree.leaves(r[0]) for r in (plain, *runs)), strict=True):
        np.testing.assert_array_equal(b, c)
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_allclose(plain[1], runs[0][1], rtol=1e-5, atol=1e-5)
    assert runs[0][1].shape == (3, 101, 6)


def test_a_refilled_run_gives_each_mission_the_row_it_has_alone(monkeypatch):
    # seven missions of different lengths (the three room missions, which time
    # out, and four that start near the goal) in two runs (4 + 3) on two lanes:
    # each freed lane takes its run's next mission
    specs, cmaps, ws, cfg = _three_room_missions()
    near = [room_scenario(x=x, y=y) for x, y in ((14.0, 6.0), (12.0, 4.0),
                                                  (13.0, 8.0), (9.0, 10.0))]
    specs += [scenario_spec(s, cfg)[0] for s in near]
    cmaps += [make_clearance_map(s.grid) for s in near]
    ws += [s.weight_params() for s in near]
    order = [3, 0, 4, 5, 1, 6, 2]
    specs, cmaps, ws = ([x[k] for k in order] for x in (specs, cmaps, ws))
    advance, lane_steps = batch._advance_flat, []

    def counted(c, sp, maps, weights, cfg, chunk, per_robot_map):
        lane_steps.append(np.shape(c.steps)[0] * chunk)
        return advance(c, sp, maps, weights, cfg, chunk, per_robot_map)

    monkeypatch.setattr(batch, "_advance_flat", counted)
    met, traj, _ = batch.simulate_list(specs, cmaps, ws, cfg, chunk=50, block=2,
                                       slices=[4, 3])  # fmt: skip
    computed = sum(lane_steps)  # the refilled run's lane-steps
    assert len(lane_steps) > 4  # some lanes were refilled
    # each alone, in a call of the same shape (two lanes, one idle)
    for k in range(len(specs)):
        m1, t1, _ = batch.simulate_list(specs[k : k + 1], cmaps[k : k + 1],
                                        ws[k : k + 1], cfg, chunk=50, block=2)
        for a, b in zip(jax.tree.leaves(m1), jax.tree.leaves(met), strict=True):
            np.testing.assert_array_equal(a[0], b[k])
        np.testing.assert_array_equal(t1[0], traj[k])
    assert len(set(met.steps.tolist())) > 1
    # the idle-lane share replays the schedule: the lane-steps the calls computed
    done = int(np.sum(met.steps))
    share = batch.idle_lane_share(met.steps, block=2, chunk=50, slices=[4, 3])
    assert share == pytest.approx(1 - done / computed)
    # one run of five on two lanes: the long one holds lane 0 for 3 calls, lane 1
    # takes three short ones meanwhile, the fifth runs in call 4 (the other pool
    # has no run)
    assert batch.idle_lane_share([120, 10, 10, 10, 10], block=2, chunk=50,
                                 slices=[5]) == pytest.approx(1 - 160 / (4 * 100))
    # in blocks of two: [120, 10] 3 calls, [10, 10] 1, [10] 1 (the pools in turn)
    assert batch.idle_lane_share([120, 10, 10, 10, 10], block=2, chunk=50) == (
        pytest.approx(1 - 160 / (5 * 100)))  # fmt: skip
    with pytest.raises(ValueError, match="slices"):
        batch.idle_lane_share([1, 2, 3], block=2, chunk=50, slices=[2])
