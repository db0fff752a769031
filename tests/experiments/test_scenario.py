"""Scenario files: the TOML contract and its error messages."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from jaxnav.experiments.scenario import ScenarioError, load_scenario, parse_scenario
from jaxnav.mission.planner import Planner

ROWS = ["@@@@@@@@", "@......@", "@..@@..@", "@......@", "@@@@@@@@"]


def _base() -> dict:
    return {
        "map": {"rows": list(ROWS), "resolution": 1.0},
        "start": {"x": 1.5, "y": 1.5, "theta": 0.0},
        "goal": {"x": 6.5, "y": 3.5},
        "planner": {"global": "improved"},
        "obstacles": [
            {"x": 4.0, "y": 1.5, "radius": 0.3, "appear_at": 2.0},
            {"x": 5.0, "y": 3.0, "vx": -0.1, "trigger": 2.0},
        ],
    }


def test_parse_fills_defaults_and_reads_every_field():
    sc = parse_scenario(_base(), "s.toml")
    assert sc.grid.shape == (5, 8)
    assert sc.start == (1.5, 1.5, 0.0) and sc.goal == (6.5, 3.5)
    assert sc.planner == Planner() and sc.robot_preset == "paper"  # aids on
    assert sc.weights.heading == pytest.approx(0.4)
    assert sc.weights.smooth == pytest.approx(0.2)
    o0, o1 = sc.obstacles
    assert (o0.appear_at, o0.trigger, o0.vx) == (2.0, math.inf, 0.0)
    # a trigger without appear_at pops up only by the trigger
    assert (o1.appear_at, o1.trigger, o1.vx) == (math.inf, 2.0, -0.1)


def test_robot_and_weight_overrides_replace_only_named_fields():
    data = _base()
    data["robot"] = {"preset": "paper", "v_max": 0.5, "radius": 0.25}
    data["weights"] = {"smooth": 0.0}
    sc = parse_scenario(data, "s.toml")
    assert sc.robot.v_max == 0.5 and sc.robot.radius == 0.25
    assert sc.robot.acc_v == pytest.approx(0.2)
    assert sc.weights.smooth == 0.0 and sc.weights.clearance == pytest.approx(0.5)
    assert sc.robot_params().v_max.dtype == np.float32


@pytest.mark.parametrize(
    "edit, key, value",
    [
        (lambda d: d["obstacles"][1].update(vx="fast"), "obstacles[1].vx", "'fast'"),
        (lambda d: d["obstacles"][0].update(colour=1), "obstacles[0].colour", "1"),
        (lambda d: d["obstacles"][0].update(radius=-1), "obstacles[0].radius", "-1"),
        (lambda d: d["start"].update(x=True), "start.x", "True"),
        (lambda d: d["start"].update(x=40.0), "start", "[40.0, 1.5]"),
        (lambda d: d["goal"].update(x=3.5, y=2.5), "goal", "[3.5, 2.5]"),
        (lambda d: d.update(extra={}), "extra", "{}"),
        (lambda d: d["planner"].update(**{"global": "rrt"}), "planner.global", "'rrt'"),
        (lambda d: d.update(robot={"preset": "tank"}), "robot.preset", "'tank'"),
        (lambda d: d.update(robot={"wheels": 3}), "robot.wheels", "3"),
        (lambda d: d.update(weights={"heading": -1}), "weights.heading", "-1"),
        (lambda d: d["map"].update(rows=["..", ".x"]), "map.rows", "'.x'"),
        (lambda d: d["map"].update(file="a.map"), "map", "['file', 'resolution'"),
    ],
)
def test_bad_input_names_file_key_and_value(edit, key, value):
    data = _base()
    edit(data)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    assert key in msg and value in msg


def test_start_overlapping_an_active_obstacle_is_rejected():
    data = _base()
    data["obstacles"] = [{"x": 1.8, "y": 1.5}]
    with pytest.raises(ScenarioError, match=r"start .*obstacles\[0\]"):
        parse_scenario(data, "s.toml")
    data["obstacles"] = [{"x": 1.8, "y": 1.5, "appear_at": 5.0}]  # later: fine
    assert len(parse_scenario(data, "s.toml").obstacles) == 1


def test_load_scenario_reads_toml_and_map_files_relative_to_it(tmp_path: Path):
    (tmp_path / "room.map").write_text(
        "type octile\nheight 3\nwidth 4\nmap\n@@@@\n@..@\n@@@@\n"
    )
    (tmp_path / "s.toml").write_text(
        '[map]\nfile = "room.map"\nresolution = 0.5\n'
        "[start]\nx = 0.75\ny = 0.75\n[goal]\nx = 1.25\ny = 0.75\n"
    )
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.grid.shape == (3, 4) and sc.grid.resolution == 0.5
    assert sc.map_ref == "room.map"


def test_load_scenario_reports_toml_syntax_and_missing_files(tmp_path: Path):
    p = tmp_path / "broken.toml"
    p.write_text("[map\nrows = 1\n")
    with pytest.raises(ScenarioError, match="broken.toml: invalid TOML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="nope.toml"):
        load_scenario(tmp_path / "nope.toml")
    p.write_text('[map]\nfile = "missing.map"\n[start]\nx=1\ny=1\n[goal]\nx=1\ny=1\n')
    with pytest.raises(ScenarioError, match=r"map\.file = 'missing\.map'"):
        load_scenario(p)


@pytest.mark.parametrize(
    "key, value",
    [
        ("start.theta", math.inf),
        ("start.x", -math.inf),
        ("goal.y", math.nan),
        ("robot.radius", math.inf),
        ("robot.v_max", math.inf),
        ("robot.w_max", 1e300),
        ("robot.safety", -0.1),
        ("robot.clearance_cap", 0),
        ("weights.smooth", math.inf),
        ("weights.clearance", 1e300),
        ("planner.max_time", 1e8),
        ("planner.max_time", 1e-300),
        ("planner.max_time", 10**400),
        ("planner.goal_tolerance", math.inf),
        ("map.resolution", 1e300),
        ("map.resolution", 1000.0),
        ("obstacles[0].radius", math.inf),
        ("obstacles[0].vx", 1e9),
        ("obstacles[1].trigger", 0),
    ],
)
def test_extreme_values_are_refused_naming_key_and_value(key, value):
    data = _base()
    section, field = key.split(".")
    if section.startswith("obstacles"):
        data["obstacles"][int(section[-2])][field] = value
    else:
        data.setdefault(section, {})[field] = value
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "bad.toml")
    msg = str(err.value)
    assert msg.startswith(f"bad.toml: {key} = {value!r}: ") and "\n" not in msg, msg


def test_infinite_sensor_range_stuck_time_and_appear_at_stay_allowed():
    data = _base()
    data["planner"].update(sensor_range=math.inf, stuck_time=math.inf)
    data["obstacles"][0].update(appear_at=math.inf, trigger=3.0)
    data["obstacles"][1].update(trigger=math.inf)  # never by distance: at t = 0
    sc = parse_scenario(data, "s.toml")
    assert sc.sensor_range == math.inf and sc.obstacles[0].appear_at == math.inf
    assert sc.obstacles[1].appear_at == 0.0


def test_the_longest_mission_time_is_a_million_steps():
    data = _base()
    data["planner"]["max_time"] = 1e5  # 10^6 steps of 0.1 s
    assert parse_scenario(data, "s.toml").max_time == 1e5
    data["planner"]["max_time"] = 1e5 + 1
    with pytest.raises(ScenarioError, match=r"planner.max_time = 100001.0: must be in"):
        parse_scenario(data, "s.toml")


def test_too_many_obstacles_are_refused_before_they_are_read():
    data = _base()
    data["obstacles"] = [{"x": 4.0, "y": 1.5}] * 10_001
    with pytest.raises(ScenarioError, match="10,001 .* more than the 10,000"):
        parse_scenario(data, "s.toml")


@pytest.mark.parametrize(
    ("start", "ok"),
    [
        ({"x": 1.5, "y": 1.5}, True),  # 0.5 m from the walls: the 0.2 m disc fits
        ({"x": 1.1, "y": 1.5}, False),  # 0.1 m from the wall at x = 1
        ({"x": 1.25, "y": 1.5}, True),  # 0.05 m to spare
        ({"x": 2.9, "y": 1.85}, False),  # next to the block's corner at (3, 2)
    ],
)
def test_a_start_whose_robot_disc_overlaps_a_wall_is_refused(start, ok):
    data = _base()
    data["start"] = start
    if ok:
        assert parse_scenario(data, "s.toml").start[:2] == (start["x"], start["y"])
        return
    with pytest.raises(ScenarioError, match="start = .*robot disc .* overlaps"):
        parse_scenario(data, "s.toml")
