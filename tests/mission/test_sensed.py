"""The sensed robot (``[planner] map = "sensed"``) in closed loop: it cannot know what
it has not seen, it plans from what it has, and the judge still reads the true
world."""

from __future__ import annotations

import numpy as np
import pytest

from jaxnav.experiments.scenario import parse_scenario
from jaxnav.maps.clearance import bilinear, make_clearance_map
from jaxnav.maps.occupancy import OCCUPIED, make_occupancy
from jaxnav.mission.chunks import SENSED_CHUNK
from jaxnav.mission.replan import Replanner
from jaxnav.mission.result import simulate

RES = 0.25
# a 12 m x 8 m hall; a pocket open to the west, closed 9 m in: the straight way from
# the start (1, 4) to the goal (11, 4) runs into it
POCKET = (5.0, 9.0, 3.0, 5.0)  # x0, x1, y0, y1 [m]


def _hall_rows():
    occ = np.zeros((32, 48), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    x0, x1, y0, y1 = (int(v / RES) for v in POCKET)
    occ[y0, x0 : x1 + 1] = occ[y1, x0 : x1 + 1] = True
    occ[y0 : y1 + 1, x1] = True
    return ["".join("@" if v else "." for v in row) for row in occ]


def _hall(mode: str, **sensor):
    return parse_scenario(
        {
            "map": {"rows": _hall_rows(), "resolution": RES},
            "start": {"x": 1.0, "y": 4.0},
            "goal": {"x": 11.0, "y": 4.0},
            "robot": {"preset": "jackal"},
            "planner": {"map": mode, "max_time": 100.0, "switch_radius": 0.5},
            "sensor": sensor,
        },
        f"hall-{mode}",
    )


@pytest.fixture(scope="module")
def runs():
    """The known robot's run and the sensed one's, whose lidar sees 3 m: the
    pocket's end lies beyond its range_max from the start."""
    return simulate(_hall("known")), simulate(_hall("sensed", range_max=3.0))


def _in_pocket(traj):
    x0, x1, y0, y1 = POCKET
    xy = traj[:, :2]
    return (
        (xy[:, 0] > x0 + 0.6)
        & (xy[:, 0] < x1 - 0.2)
        & (xy[:, 1] > y0 + 0.3)
        & (xy[:, 1] < y1 - 0.3)
    )


def test_a_sensed_robot_drives_into_a_dead_end_it_cannot_see_and_leaves_it(runs):
    known, sensed = runs
    assert known.reason == "success" and sensed.reason == "success"
    assert not _in_pocket(known.trajectory).any()  # given the map, it never enters
    inside = _in_pocket(sensed.trajectory)
    assert inside.any()  # it had not seen the far wall
    assert not inside[-20:].any()  # and left again
    assert int(sensed.metrics.n_replans) >= 1
    # its first plan, made from its first scan, runs into the pocket
    assert sensed.route is not None and (sensed.route[:, 0] > POCKET[1] - 1).any()
    assert float(sensed.metrics.time_s) > float(known.metrics.time_s)


def test_a_sensed_robot_knows_only_what_it_saw(runs):
    _, sensed = runs
    sc = _hall("sensed", range_max=3.0)
    world = make_occupancy(sc.grid, sensed.known[-1][1].shape)
    first, last = sensed.known[0][1], sensed.known[-1][1]
    truth = world.cells >= OCCUPIED
    # nothing it marked is absent from the world; its first map lacks the far wall
    assert not np.any((last >= OCCUPIED) & ~truth)
    x1 = int(POCKET[1] / RES) + 1  # the pocket's end wall, in the ringed grid
    wall = slice(int(POCKET[2] / RES) + 1, int(POCKET[3] / RES) + 2)
    assert not np.any(first[wall, x1] >= OCCUPIED)
    assert np.any(last[wall, x1] >= OCCUPIED)
    assert len(sensed.known) > 2  # its map after each chunk, for the figures


def test_the_judge_reads_the_true_map(runs):
    _, sensed = runs
    sc = _hall("sensed", range_max=3.0)
    cmap = make_clearance_map(sc.grid)
    xy = sensed.trajectory[:, :2].astype(np.float64)
    gap = bilinear(
        np.asarray(cmap.field, np.float64),
        cmap.origin,
        float(cmap.resolution),
        xy[:, 0],
        xy[:, 1],
    )
    gap = gap - float(sc.robot.radius)
    assert float(sensed.metrics.min_clearance) == pytest.approx(gap.min(), abs=1e-4)
    # success by the true goal distance
    assert np.hypot(*(xy[-1] - np.asarray(sc.goal))) <= sc.goal_tolerance + 1e-6


def test_a_slow_robot_at_rest_gets_out_of_the_way_of_a_disc_it_tracks():
    """The paper robot (0.2 m/s^2, 20 deg/s) stands facing away from its goal while
    a disc it sees comes straight at it at 0.17 m/s: it evades by a maneuver it can
    drive from rest (turning and speeding up), so the disc never comes within its
    safety margin; holding window samples from rest, it let the disc pass 8 cm off."""
    sc = parse_scenario(
        {
            "map": {"rows": ["." * 48] * 48, "resolution": RES},
            "start": {"x": 6.0, "y": 6.0, "theta": 3.14},
            "goal": {"x": 10.5, "y": 6.0},
            "robot": {"preset": "paper"},
            "planner": {"map": "sensed", "max_time": 60.0},
            "sensor": {"fov": 2 * np.pi, "range_max": 5.0},
            "obstacles": [
                {"x": 6.0, "y": 3.0, "radius": 0.3, "vy": 0.17, "appear_at": 0.0}
            ],
        },
        "evade",
    )
    run = simulate(sc)
    assert run.reason == "success"
    assert int(run.metrics.n_evade) >= 1
    assert float(run.metrics.min_clearance) >= float(sc.robot.safety)


@pytest.mark.slow  # ~25 s: a sensed sweep compiled beside the single missions
def test_a_sensed_sweep_gives_the_single_missions_rows(runs, tmp_path):
    import json

    from jaxnav.experiments.study import load_study
    from jaxnav.experiments.sweep import run_study

    rows = json.dumps(_hall_rows())
    (tmp_path / "hall.toml").write_text(
        f"[map]\nrows = {rows}\nresolution = {RES}\n[start]\nx = 1.0\ny = 4.0\n"
        '[goal]\nx = 11.0\ny = 4.0\n[robot]\npreset = "jackal"\n[planner]\n'
        'map = "sensed"\nmax_time = 100.0\nswitch_radius = 0.5\n[sensor]\n'
        "range_max = 3.0\n"
    )
    (tmp_path / "study.toml").write_text(
        '[study]\nchunk = 4\n[suite]\nscenarios = ["hall.toml"]\n[weights]\n'
        "heading = [0.4, 0.6]\n"
    )
    table = run_study(
        load_study(tmp_path / "study.toml"), tmp_path / "out", progress=False
    ).table
    assert list(table["success"]) == [True, True]
    row = table.iloc[0]  # the paper's weights, as the single run
    single = runs[1]
    assert row["reason"] == single.reason and row["n_replans"] >= 1
    assert row["time_s"] == pytest.approx(float(single.metrics.time_s), abs=0.25)
    assert np.isnan(row["plan_length"]) and row["plan_turns"] == -1  # no prior plan


@pytest.mark.slow
def test_a_sensed_runs_last_mission_is_steered_alone_as_in_the_full_batch():
    # once the other lane's mission is done, the batch steers (its DWA) the last one
    # alone (gathered, jaxnav.gate.when); its mission is the one it drives beside a
    # twin that keeps the batch full
    from jaxnav import batch
    from jaxnav.mission.spec import config_for, scenario_spec

    hall = _hall("sensed", range_max=3.0)
    parked = parse_scenario(  # starts on its goal: done at once
        {
            "map": {"rows": _hall_rows(), "resolution": RES},
            "start": {"x": 11.0, "y": 4.0},
            "goal": {"x": 11.0, "y": 4.0},
            "robot": {"preset": "jackal"},
            "planner": {"map": "sensed", "max_time": 100.0, "switch_radius": 0.5},
            "sensor": {"range_max": 3.0},
        },
        "parked",
    )
    cfg = config_for(hall)

    def run(scenarios):
        specs = [scenario_spec(sc, cfg)[0] for sc in scenarios]
        cmaps = [make_clearance_map(sc.grid) for sc in scenarios]
        worlds = [make_occupancy(sc.grid, (cfg.sensor.block,) * 2) for sc in scenarios]
        rp = Replanner.for_batch(
            [sc.grid for sc in scenarios],
            [sc.planner.astar_options(sc.robot) for sc in scenarios],
            cfg,
        )
        met, _, _ = batch.simulate_list(
            specs, cmaps, [sc.weight_params() for sc in scenarios], cfg,
            chunk=SENSED_CHUNK, replanner=rp, worlds=worlds,
        )  # fmt: skip
        return met

    full, tail = run([hall, hall]), run([hall, parked])
    assert int(tail.steps[1]) <= SENSED_CHUNK < int(tail.steps[0])  # alone after
    assert bool(full.success[0]) and bool(tail.success[0])
    assert int(tail.steps[0]) == int(full.steps[0])
    for name in ("path_length", "min_clearance", "time_s"):
        np.testing.assert_allclose(
            getattr(tail, name)[0], getattr(full, name)[0], rtol=1e-5, atol=1e-5
        )
