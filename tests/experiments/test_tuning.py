"""``jaxnav tune``: the study format's [tune] and [holdout] tables, a whole run
(loss curve, tuned.toml, report.json with every method at the same budget), and a
run killed with SIGKILL that resumes to the same weights."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from jaxnav.experiments.config import ScenarioError
from jaxnav.experiments.tuning import (
    REPORT_KEYS,
    load_tune_study,
    parse_tune_study,
    run_tune,
)
from jaxnav.presets import PAPER_WEIGHTS
from jaxnav.tune.search import initial_weights
from tests.helpers import DATA, ROOM_ROWS

TINY = str(DATA / "barn_tiny")  # three worlds in BARN's format

ROOM = """[map]
rows = {rows}
[start]
x = {x}
y = {y}
[goal]
x = 15.5
y = 6.0
[planner]
max_time = 5.0
"""
STARTS = ((7.0, 9.0), (7.5, 3.0), (11.0, 9.0), (10.5, 2.5))


def _study(tmp_path: Path, steps=2, extra="") -> Path:
    for i, (x, y) in enumerate(STARTS):
        (tmp_path / f"room{i}.toml").write_text(
            ROOM.format(rows=json.dumps(ROOM_ROWS), x=x, y=y)
        )
    text = f"""
[suite]
scenarios = ["room0.toml", "room1.toml"]
[holdout]
scenarios = ["room2.toml", "room3.toml"]
[tune]
steps = {steps}
batch_size = 2
starts = 2
checkpoint_every = 1
temperature = [0.5, 0.2]
[tune.baselines]
batch = 2
{extra}
"""
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def _parse(tmp_path, data):
    return parse_tune_study(data, "s.toml", tmp_path)


@pytest.mark.parametrize(
    ("patch", "where"),
    [
        ({"tune": {"optimizer": "adamm"}}, "tune.optimizer"),
        ({"tune": {"steps": 0}}, "tune.steps"),
        ({"tune": {"temperature": [1.0]}}, "tune.temperature"),
        ({"tune": {"init_box": [0.0, 1.0]}}, "tune.init_box"),
        ({"tune": {"init_box": [1.0, 0.5]}}, "tune.init_box"),
        ({"tune": {"init_box": 0.5}}, "tune.init_box"),
        ({"tune": {"bogus": 1}}, "tune.bogus"),
        ({"tune": {"loss": {"time": -1.0}}}, "tune.loss.time"),
        ({"tune": {"mission_clip": -1.0}}, "tune.mission_clip"),
        ({"tune": {"estimator": "hard"}}, "tune.estimator"),
        ({"tune": {"exploit": -0.5, "select_every": 2}}, "tune.exploit"),
        ({"tune": {"exploit": 0.5}}, "tune.exploit"),
        ({"tune": {"planner": "none"}}, "tune.planner"),
        ({"holdout": {"barn": {"data": TINY, "range": [0, 3]}}}, "holdout.barn.range"),
        ({"holdout": {"barn": {"data": TINY, "worlds": [400]}}}, "holdout.barn.worlds"),
        ({"holdout": {"barn": {"data": "/nope"}}}, "holdout.barn.data"),
        ({"weights": {}}, "weights"),
        ({"suite": {"random": {"n": 1, "map": "sensed"}}}, "suite.random.map"),
        ({"holdout": {"barn": {"data": TINY, "map": "sensed"}}}, "holdout.barn.map"),
    ],
)
def test_bad_tune_tables_are_refused_naming_the_key(tmp_path, patch, where):
    data = {"suite": {"random": {"n": 1}}, "holdout": {"random": {"n": 1}}}
    for k, v in patch.items():
        data[k] = {**data.get(k, {}), **v}
    with pytest.raises(ScenarioError, match=where.replace(".", r"\.")):
        _parse(tmp_path, data)


def test_the_estimator_is_read_and_defaults_to_soft(tmp_path):
    data = {"suite": {"random": {"n": 1}}, "holdout": {"random": {"n": 1}}}
    assert _parse(tmp_path, data).settings.estimator == "soft"
    data["tune"] = {"estimator": "straight_through"}
    assert _parse(tmp_path, data).settings.estimator == "straight_through"


def test_the_starts_are_drawn_in_the_init_box(tmp_path):
    data = {"suite": {"random": {"n": 1}}, "holdout": {"random": {"n": 1}},
            "tune": {"starts": 200, "init_box": [0.01, 0.1]}}  # fmt: skip
    settings = _parse(tmp_path, data).settings
    w = initial_weights(settings, PAPER_WEIGHTS)
    np.testing.assert_array_equal(w[0], PAPER_WEIGHTS)  # start 0: the paper's
    assert w[1:].min() >= 0.01 and w[1:].max() <= 0.1
    logs = np.log10(w[1:])  # log-uniform: about a quarter in each quarter decade
    counts = np.histogram(logs, bins=4, range=(-2, -1))[0]
    assert counts.min() > 0.15 * logs.size


def test_holdout_takes_the_keys_of_suite(tmp_path):
    data = {
        "suite": {"random": {"n": 2, "seed": 3}},
        "holdout": {
            "random": {"n": 4, "seed": 9, "density": 0.2},
            "barn": {"data": TINY, "worlds": "0:3:2"},  # the keys of study files
        },
        "tune": {"optimizer": "sgd", "temperature": 0.3, "loss": {"jerk": 0.0}},
    }
    st = _parse(tmp_path, data)
    assert st.holdout.random.n == 4 and st.holdout.random.density == 0.2
    assert st.holdout.barn.worlds == (0, 2) and st.holdout.barn.data == TINY
    assert st.settings.optimizer == "sgd" and st.settings.temperature == (0.3, 0.3)
    assert float(st.settings.loss.jerk) == 0.0
    assert (st.settings.init_low, st.settings.init_high) == (0.05, 1.0)  # defaults
    with pytest.raises(ScenarioError, match=r"\[holdout\] section is missing"):
        _parse(tmp_path, {"suite": {"random": {"n": 1}}})


@pytest.mark.slow  # compiles the soft loop, its gradient and the hard loop
def test_a_whole_run_writes_every_result(tmp_path):
    from jaxnav.experiments.scenario import parse_scenario

    study = load_tune_study(_study(tmp_path))
    out = tmp_path / "out"
    report = run_tune(study, out, baselines=True, progress=False)
    for name in (
        "loss.csv",
        "loss.png",
        "path.csv",
        "tuned.toml",
        "report.json",
        "checkpoint.npz",
        "study.json",
    ):
        assert (out / name).is_file(), name
    assert set(REPORT_KEYS) <= set(report) and report["budget_robot_steps"] > 0
    for key in REPORT_KEYS:
        r = report[key]
        if "skipped" in r:
            continue
        assert {"weights", "success", "collision", "time_to_goal", "smoothness"} <= set(
            r
        )
        if key.endswith("_best"):
            assert r["robot_steps"] <= report["budget_robot_steps"]
        if key != "paper":  # the paired comparison counts the per-mission outcomes
            vs = report["paired_vs_paper"][key]
            mine = np.array(r["per_mission"]["success"])
            base = np.array(report["paper"]["per_mission"]["success"])
            assert vs["only_a"] == int(np.sum(mine & ~base))
            assert vs["only_b"] == int(np.sum(base & ~mine))
            assert vs["common"] == int(np.sum(mine & base))
    tuned = np.array(report["tuned"]["per_mission"]["success"])
    for key, vs in report["paired_tuned_vs"].items():  # the tuned against each
        other = np.array(report[key]["per_mission"]["success"])
        assert vs["only_a"] == int(np.sum(tuned & ~other))
        assert vs["only_b"] == int(np.sum(other & ~tuned))
    ran = [k for k in REPORT_KEYS if k.endswith("_best") and "success" in report[k]]
    assert set(report["paired_tuned_vs"]) == {"paper", *ran}
    best = report["best_black_box"]
    assert report[best]["success"] == max(report[k]["success"] for k in ran)
    weights = tomllib.loads((out / "tuned.toml").read_text())["weights"]
    sc = parse_scenario(
        {
            "map": {"rows": ROOM_ROWS},
            "start": {"x": 7.0, "y": 9.0},
            "goal": {"x": 15.5, "y": 6.0},
            "weights": weights,
        }
    )
    assert sc.weights.heading == pytest.approx(report["tuned"]["weights"][0])
    again = run_tune(study, out, baselines=True, progress=False)  # all reused
    assert again["tuned"]["weights"] == report["tuned"]["weights"]


@pytest.mark.slow  # compiles the soft loop, its gradient and the hard loop
def test_exploit_judges_the_select_points_during_the_run(tmp_path):
    from jaxnav.tune.search import candidates, load_state

    study = load_tune_study(_study(tmp_path, steps=3))
    settings = replace(study.settings, select_every=1, exploit=0.5)
    study = replace(study, settings=settings)
    out = tmp_path / "out"
    report = run_tune(study, out, progress=False)
    state = load_state(out / "checkpoint.npz", settings, PAPER_WEIGHTS)
    rows = [h["exploit"] for h in state.history]
    assert len(rows) == 3
    judged = [json.loads(x) for x in (out / "evals.jsonl").read_text().splitlines()]
    by_w = {tuple(np.float32(r["weights"]).tolist()): r["objective"] for r in judged}
    for k, row in enumerate(rows):  # each start's score at step k is its row's
        for i, score in enumerate(row["scores"]):
            assert by_w[tuple(np.float32(state.path[k][i]).tolist())] == score
        restarted = [i for i, x in enumerate(row["scores"]) if x < row["best"]]
        assert row["restarted"] == restarted
    # every candidate was judged once, mid-run; the pick is the best of them
    keys = {tuple(np.float32(c).tolist()) for c in candidates(state, settings)}
    assert len(judged) == len(by_w) == len(keys)
    assert set(by_w) == keys  # the paper's weights are start 0's first candidate
    best = max(by_w.values())
    assert report["tuned"]["train"]["objective"] == best


@pytest.mark.slow  # three processes, each loading the compiled loop
def test_a_run_killed_with_sigkill_resumes_to_the_same_weights(tmp_path):
    path = _study(tmp_path, steps=5)
    env = {
        **os.environ,
        "JAXNAV_NO_COMPILE_CACHE": "0",
        "XDG_CACHE_HOME": str(tmp_path / "cache"),
    }
    cmd = [sys.executable, "-m", "jaxnav.cli", "tune", str(path), "--no-progress"]
    whole = subprocess.run(
        [*cmd, "--out", str(tmp_path / "whole")],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    tuned_line = next(ln for ln in whole.stdout.splitlines() if "tuned " in ln)
    assert " vs paper +" in tuned_line and "(p " in tuned_line  # the paired summary
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [*cmd, "--out", str(killed)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ck = killed / "checkpoint.npz"
    while proc.poll() is None:
        if ck.is_file() and _step(ck) >= 2:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.2)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it was killed"
    subprocess.run(
        [*cmd, "--out", str(killed)], env=env, check=True, capture_output=True
    )
    a = json.loads((tmp_path / "whole" / "report.json").read_text())["tuned"]
    b = json.loads((killed / "report.json").read_text())["tuned"]
    assert a["weights"] == b["weights"]


def _step(path: Path) -> int:
    try:
        with np.load(path) as z:
            return int(json.loads(str(z["meta"]))["step"])
    except (OSError, ValueError, KeyError):
        return -1


STUDIES = Path(__file__).resolve().parents[2] / "studies" / "tuning"


def test_the_tuning_studies_live_in_studies_tuning():
    found = sorted(STUDIES.parent.rglob("tune*.toml"))
    assert found and all(p.parent == STUDIES for p in found), found


@pytest.mark.parametrize("name", sorted(p.name for p in STUDIES.glob("tune*.toml")))
def test_the_committed_tuning_studies_parse(shared_data, name):
    # their BARN groups read ../shared; the studies of one series differ only
    # where their header says
    study = load_tune_study(STUDIES / name)
    assert study.holdout.random is not None or study.holdout.barn is not None
    if name in ("tune_exploit.toml", "tune_time.toml", "tune_time_confirm.toml"):
        assert study.settings.exploit == 0.5 and study.settings.select_every == 6
        assert float(study.settings.loss.time) == (0.0 if "exploit" in name else 1.0)
