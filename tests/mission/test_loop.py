"""The closed loop (through :func:`jaxnav.mission.result.simulate`): determinism,
pop-up obstacles, collision-freedom, and the JSON contract of a result."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.mission.result import simulate
from jaxnav.mission.spec import FAILURES, REASONS, MissionConfig
from tests.helpers import ROOM_POPUP, room_scenario

CFG = MissionConfig(max_steps=400, max_key_nodes=16)  # shared: one compile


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
    return simulate(room_scenario([ROOM_POPUP]), CFG)


def test_fusion_goes_around_a_popup_that_blind_path_following_hits(fusion_popup):
    # sensor_range ~ 0: the DWA never sees the disc, so it follows the key nodes
    blind = simulate(room_scenario([ROOM_POPUP], sensor_range=1e-3), CFG)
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
    again = simulate(room_scenario([ROOM_POPUP]), CFG)
    np.testing.assert_array_equal(again.trajectory, fusion_popup.trajectory)
    a, b = again.to_json(), fusion_popup.to_json()
    a["plan"].pop("time_s"), b["plan"].pop("time_s")  # wall time of the A* call
    assert a == b


def test_json_has_the_cli_contract(fusion_popup):
    out = fusion_popup.to_json()
    for key in ("success", "collided", "reason", "time_s", "path_length",
                "min_clearance", "steps", "trajectory"):  # fmt: skip
        assert key in out
    assert len(out["trajectory"]) == out["steps"] + 1
    # x, y, theta, v, w and the recovery mode (TRAJECTORY_COLUMNS)
    assert all(len(row) == 6 for row in out["trajectory"])
    assert out["reason"] in REASONS and out["failure"] in FAILURES
    assert set(out["recoveries"]) == {"rotate", "backup", "wait", "evade"}
