"""Result tables: metrics as rows driven by their own fields, summaries, CSV and
Markdown."""

from __future__ import annotations

import math

import numpy as np

from jaxnav.experiments import tables
from jaxnav.mission.loop import MissionMetrics


def _metrics() -> MissionMetrics:
    n = 3
    f32, i32 = np.float32, np.int32
    return MissionMetrics(
        success=np.array([True, False, False]),
        collided=np.array([False, True, False]),
        reason=np.array([0, 1, 2], i32),
        steps=np.array([10, 20, 30], i32),
        time_s=np.array([1.0, 2.0, 3.0], f32),
        path_length=np.array([0.5, 0.25, 0.1], f32),
        turns=np.array([1, 2, 3], i32),
        mean_abs_dw=np.full(n, 0.1, f32),
        max_abs_dw=np.full(n, 0.2, f32),
        mean_abs_curvature=np.full(n, 0.3, f32),
        min_clearance=np.full(n, 0.4, f32),
        key_idx=np.array([4, 1, 0], i32),
        n_braking=np.zeros(n, i32),
        obs_t_on=np.zeros((n, 4), f32),  # per obstacle: not a column
        failure=np.array([0, 6, 3], i32),
        n_rotate=np.zeros(n, i32),
        n_backup=np.zeros(n, i32),
        n_wait=np.zeros(n, i32),
        n_evade=np.zeros(n, i32),
        n_replans=np.array([0, 1, 2], i32),
        n_lookahead=np.zeros(n, i32),
    )


def test_metric_rows_take_every_per_mission_field_as_a_python_value():
    rows = tables.metric_rows(_metrics())
    assert list(rows[0]) == [f for f in MissionMetrics._fields if f != "obs_t_on"]
    assert rows[1]["reason"] == "collision" and rows[2]["reason"] == "stuck"
    assert rows[0]["failure"] == "none" and rows[1]["failure"] == "collision (dynamic)"
    assert rows[2]["failure"] == "oscillating" and rows[2]["n_replans"] == 2
    assert type(rows[0]["success"]) is bool and type(rows[0]["steps"]) is int
    assert rows[0]["time_s"] == 1.0 and type(rows[0]["time_s"]) is float
    assert rows[2]["mean_abs_dw"] == float(np.float32(0.1))  # float32 value, exactly


def test_metric_rows_keep_the_requested_fields_in_order():
    rows = tables.metric_rows(_metrics(), ["turns", "reason"])
    assert rows == [
        {"turns": 1, "reason": "success"},
        {"turns": 2, "reason": "collision"},
        {"turns": 3, "reason": "stuck"},
    ]


def test_outcome_rates_common_successes_and_means():
    rows = [
        {"seed": 0, "reason": "success"},
        {"seed": 0, "reason": "success"},
        {"seed": 1, "reason": "success"},
        {"seed": 1, "reason": "timeout"},
    ]
    rates = tables.outcome_rates([r["reason"] for r in rows])
    assert rates == {"success_rate": 0.75, "collision_rate": 0.0,
                     "stuck_rate": 0.0, "timeout_rate": 0.25}  # fmt: skip
    assert tables.common_successes(rows) == {0}
    assert tables.mean_of([1.0, 2.0]) == 1.5 and math.isnan(tables.mean_of([]))


def test_csv_and_markdown_of_rows():
    rows = [{"a": 1, "b": 0.123456, "c": "x"}, {"a": 2, "b": 2.0, "c": True}]
    assert tables.to_csv(rows) == "a,b,c\r\n1,0.123456,x\r\n2,2.0,True\r\n"
    assert tables.to_csv(rows, columns=["c"]) == "c\r\nx\r\nTrue\r\n"
    md = tables.to_markdown(rows).splitlines()
    assert md == ["| a | b | c |", "|---|---|---|", "| 1 | 0.123 | x |",
                  "| 2 | 2 | True |"]  # fmt: skip
    assert tables.to_markdown(rows, ".2f", ["b"]).splitlines()[2] == "| 0.12 |"
