"""The closed loop: determinism, batching, pop-up obstacles and collision-freedom."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from helpers import ROOM_ROWS

from jaxnav import batch, dwa, mission
from jaxnav.scenario import parse_scenario

ROWS = ROOM_ROWS  # the 12 x 18 room of tests/helpers.py
# the paper's weights (phi = 0.2)
WEIGHTS = {"heading": 0.4, "velocity": 0.1, "clearance": 0.5, "smooth": 0.2}
# on the path just past the block (the robot passes at y ~ 8.3), pops up 3 m ahead
POPUP = {"x": 11.5, "y": 8.6, "trigger": 3.0}
CFG = mission.MissionConfig(max_steps=400, max_key_nodes=16)  # shared: one compile


def _scenario(obstacles=(), sensor_range=None, **start):
    planner = {"global": "improved", "max_time": 40.0}
    if sensor_range is not None:
        planner["sensor_range"] = sensor_range
    data = {
        "map": {"rows": ROWS},
        "start": {"x": 2.5, "y": 6.0, **start},
        "goal": {"x": 15.5, "y": 6.0},
        "weights": dict(WEIGHTS),
        "planner": planner,
        "obstacles": [dict(o) for o in obstacles],
    }
    return parse_scenario(data, "test")


def _exact_overlap(result, radius):
    """Independent NumPy check: least gap [m] between the robot disc and the blocked
    cell squares and the dynamic discs over the whole trajectory."""
    occ = result.scenario.grid.occupied
    rows, cols = np.nonzero(occ)
    worst = np.inf
    for k, (x, y) in enumerate(result.trajectory[:, :2]):
        dx = np.maximum(np.maximum(cols - x, x - (cols + 1)), 0.0)
        dy = np.maximum(np.maximum(rows - y, y - (rows + 1)), 0.0)
        worst = min(worst, np.min(np.hypot(dx, dy)) - radius)
        xy, active = result.obstacle_xy(k)
        for (ox, oy), on, o in zip(xy, active, result.obstacles, strict=True):
            if on:
                worst = min(worst, np.hypot(x - ox, y - oy) - o.radius - radius)
    return worst


@pytest.fixture(scope="module")
def fusion_popup():
    return mission.simulate(_scenario([POPUP]), CFG)


def test_fusion_goes_around_a_popup_that_blind_path_following_hits(fusion_popup):
    # sensor_range ~ 0: the DWA never sees the disc, so it follows the key nodes
    blind = mission.simulate(_scenario([POPUP], sensor_range=1e-3), CFG)
    assert blind.reason == "collision" and blind.metrics.collided
    assert fusion_popup.reason == "success"
    assert float(fusion_popup.metrics.min_clearance) > 0.0
    # the disc did pop up, and the fusion passed it
    assert float(fusion_popup.metrics.obs_t_on[0]) < float(fusion_popup.metrics.time_s)


def test_successful_run_never_overlaps_an_obstacle(fusion_popup):
    res = fusion_popup
    assert res.reason == "success"
    radius = float(res.scenario.robot.radius)
    gap = _exact_overlap(res, radius)
    assert gap > 0.0
    # the reported minimum clearance agrees with the exact geometry up to the
    # bilinear over-read at convex corners: about 0.3 field cells (0.25 m cells)
    corner = 0.31 * 0.25
    assert float(res.metrics.min_clearance) <= gap + corner + 1e-3
    # the metrics agree with the trajectory
    xy = res.trajectory[:, :2]
    length = np.sum(np.hypot(*np.diff(xy, axis=0).T))
    assert float(res.metrics.path_length) == pytest.approx(length, rel=1e-4)
    goal = np.array(res.scenario.goal)
    assert np.hypot(*(xy[-1] - goal)) <= res.scenario.goal_tolerance
    assert int(res.metrics.steps) == len(res.trajectory) - 1


def test_same_scenario_gives_identical_results(fusion_popup):
    again = mission.simulate(_scenario([POPUP]), CFG)
    np.testing.assert_array_equal(again.trajectory, fusion_popup.trajectory)
    a, b = again.to_json(), fusion_popup.to_json()
    a["plan"].pop("time_s"), b["plan"].pop("time_s")  # wall time of the A* call
    assert a == b


def test_batched_missions_equal_single_runs():
    scenarios = [
        _scenario([POPUP]),
        _scenario([{"x": 9.0, "y": 2.5, "vx": 0.0, "vy": 0.3}], y=5.0),
    ]
    cfg = CFG
    specs = [mission.scenario_spec(s, cfg)[0] for s in scenarios]
    cmap = dwa.make_clearance_map(scenarios[0].grid)
    w0 = scenarios[0].weight_params()
    w1 = w0._replace(smooth=np.float32(0.0), velocity=np.float32(0.25))
    singles = {
        (i, j): mission.to_numpy(mission.run_mission(s, cmap, w, cfg))
        for i, w in enumerate((w0, w1))
        for j, s in enumerate(specs)
    }
    stacked = jax.tree.map(lambda *a: np.stack(a), *specs)
    weights = jax.tree.map(lambda *a: np.stack(a), w0, w1)
    met, traj = mission.to_numpy(batch.simulate_missions(stacked, cmap, weights, cfg))
    # over different maps padded to a common shape, as a flat early-exit batch
    bigger = dwa.make_clearance_map(_scenario().grid.with_occupancy(np.zeros((12, 18))))
    common = (bigger.field.shape[0] + 4, bigger.field.shape[1] + 4)  # pads all four
    cmaps = batch.stack_clearance_maps([cmap, cmap, cmap, bigger], shape=common)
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
    assert int(fmet.reason[3]) in range(len(mission.REASONS) - 1)


def test_json_has_the_cli_contract(fusion_popup):
    out = fusion_popup.to_json()
    for key in ("success", "collided", "reason", "time_s", "path_length",
                "min_clearance", "steps", "trajectory"):  # fmt: skip
        assert key in out
    assert len(out["trajectory"]) == out["steps"] + 1
    assert all(len(row) == 5 for row in out["trajectory"])
    assert out["reason"] in mission.REASONS
