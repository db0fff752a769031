"""Resumable sweeps: the crossed missions, agreement with single missions, resuming,
refusing a different study, and the CLI."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from jaxnav import batch, cli, memory
from jaxnav.experiments import records, study, sweep
from jaxnav.experiments.scenario import ScenarioError, parse_scenario
from jaxnav.maps.formats import write_movingai_map
from jaxnav.maps.grid import make_grid
from jaxnav.mission.planner import Planner
from jaxnav.mission.result import simulate
from jaxnav.planning.route import global_plan
from tests.experiments.rooms import ROOM, STUDY, toml_room
from tests.helpers import ROOM_ROWS


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    (d / "room.toml").write_text(toml_room(), encoding="utf-8")
    (d / "study.toml").write_text(STUDY, encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def first_run(study_dir):
    st = study.load_study(study_dir / "study.toml")
    return st, sweep.run_study(st, study_dir / "out", progress=False)


def test_study_crosses_weights_with_paper_defaults_and_lists_missions(first_run):
    st, _ = first_run
    assert len(st.weights) == 8  # 2 x 1 x 2 x 2, velocity from the paper preset
    assert all(w[1] == pytest.approx(0.1) for w in st.weights)
    rows, specs, cmaps, cfgs, options, _ = sweep.missions(st)
    assert len(rows) == 1 * 2 * 8 and len(specs) == 2 and len(cmaps) == 1
    assert [r["mission"] for r in rows] == list(range(16))
    assert [r["planner"] for r in rows] == ["traditional"] * 8 + ["improved-lin2"] * 8
    assert len(cfgs) == 1 and cfgs[0].max_steps == 300  # max_time 30 s / dt 0.1 s
    assert len(options) == 2 and options[1].weight.kind == "linear"


def test_sweep_rows_equal_single_missions(first_run):
    st, res = first_run
    table = res.table
    assert list(table.columns) == list(sweep.RESULT_COLUMNS)
    assert len(table) == 16 and res.n_resumed == 0
    for k in (0, 5):  # traditional planner rows: the same mission run on its own
        row = table.iloc[k]
        weights = {f: float(row[f]) for f in ("heading", "velocity", "clearance")}
        weights["smooth"] = float(row["smooth"])
        scen = parse_scenario(
            {**ROOM, "weights": weights, "planner": {**ROOM["planner"],
             "global": "traditional"}}, "room"
        )  # fmt: skip
        single = simulate(scen)
        assert row["reason"] == single.reason
        np.testing.assert_allclose(row["time_s"], float(single.metrics.time_s))
        np.testing.assert_allclose(
            row["path_length"], float(single.metrics.path_length), rtol=1e-5
        )
    # the improved-lin2 variant planned with w(K) = 1 + 2K: a different plan
    lin = table[table["planner"] == "improved-lin2"]
    trad = table[table["planner"] == "traditional"]
    assert lin["plan_length"].iloc[0] != trad["plan_length"].iloc[0]
    summary = pd.read_csv(res.out_dir / "summary.csv")
    assert len(summary) == 16 and set(summary["n"]) == {1}


def test_resume_recomputes_only_the_missing_chunk_and_gives_the_same_table(
    first_run, study_dir, monkeypatch
):
    st, res = first_run
    (res.out_dir / "parts" / "part-00001.parquet").unlink()
    (res.out_dir / "results.parquet").unlink()
    calls = []
    original = sweep.run_stream

    def counted(batches, *a, **k):
        calls.append(len(batches))
        return original(batches, *a, **k)

    monkeypatch.setattr(sweep, "run_stream", counted)
    again = sweep.run_study(study.load_study(study_dir / "study.toml"), res.out_dir,
                            progress=False)  # fmt: skip
    assert calls == [1] and again.n_resumed == 1  # one stream of the one chunk
    pd.testing.assert_frame_equal(again.table, res.table)
    pd.testing.assert_frame_equal(pd.read_parquet(res.out_dir / "results.parquet"),
                                  res.table)  # fmt: skip


def test_interrupted_sweep_keeps_finished_chunks_and_resumes(
    first_run, study_dir, tmp_path, monkeypatch
):
    st, res = first_run
    original = sweep.run_stream

    def stop_after_first_part(batches, *a, done, **k):
        def save_then_stop(i, rows):
            done(i, rows)
            raise KeyboardInterrupt  # as the first chunk is saved, the second running

        assert len(batches) == 2  # both chunks in one stream
        return original(batches, *a, done=save_then_stop, **k)

    monkeypatch.setattr(sweep, "run_stream", stop_after_first_part)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_study(st, tmp_path / "out", progress=False)
    files = sorted(p.name for p in (tmp_path / "out").rglob("*") if p.is_file())
    # no temporaries, no table, no lock file (its holder removed it as it left)
    assert files == ["part-00000.parquet", "study.json"]
    monkeypatch.setattr(sweep, "run_stream", original)
    done = sweep.run_study(st, tmp_path / "out", progress=False)
    assert done.n_resumed == 1
    pd.testing.assert_frame_equal(done.table, res.table)  # same inputs, same rows


def test_a_different_study_in_the_same_folder_is_refused(first_run):
    st, res = first_run
    other = dataclasses.replace(st, weights=st.weights[:4])
    with pytest.raises(ScenarioError, match="study.json: fingerprint"):
        sweep.run_study(other, res.out_dir, progress=False)


def test_a_different_study_is_refused_before_anything_is_planned(
    first_run, monkeypatch
):
    st, res = first_run
    other = dataclasses.replace(st, weights=st.weights[:4])

    def planned(*args, **kwargs):
        raise AssertionError("the missions were planned before the refusal")

    monkeypatch.setattr(sweep, "missions", planned)
    with pytest.raises(ScenarioError, match="study.json: fingerprint"):
        sweep.run_study(other, res.out_dir, progress=False)


def test_cli_sweep_runs_and_reports_bad_input_in_one_line(
    first_run, study_dir, tmp_path, capsys
):
    _, res = first_run
    assert cli.main(["sweep", str(study_dir / "study.toml"), "--out",
                     str(res.out_dir), "--no-progress"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "16 missions in 2 chunks (2 resumed)" in out
    (tmp_path / "room.toml").write_text(toml_room(), encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text('[suite]\nscenarios = ["room.toml"]\n[weights]\nphi = 1\n')
    assert cli.main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "weights.phi" in err[0]


def _map_study(folder, rows) -> study.Study:
    """The room study with the room as a .map file (so that it can be edited)."""
    write_movingai_map(make_grid(np.array([[c == "@" for c in r] for r in rows])),
                       folder / "room.map")  # fmt: skip
    text = toml_room().split("[start]")[1]
    (folder / "room_file.toml").write_text(f'[map]\nfile = "room.map"\n[start]{text}')
    (folder / "study.toml").write_text(STUDY.replace("room.toml", "room_file.toml"))
    return study.load_study(folder / "study.toml")


def test_a_map_edit_is_refused_then_recomputed_never_answered_from_stale_parts(
    first_run, tmp_path
):
    _, res = first_run
    st = _map_study(tmp_path, ROOM_ROWS)
    before = sweep.run_study(st, tmp_path / "out", progress=False)
    labels = ["case", "case_source"]  # the same room as a file: the same results
    pd.testing.assert_frame_equal(
        before.table.drop(columns=labels), res.table.drop(columns=labels)
    )
    taller = list(ROOM_ROWS)
    taller[3] = taller[8] = taller[4]  # the block grows by a row each way; same size
    edited = _map_study(tmp_path, taller)
    with pytest.raises(ScenarioError) as err:
        sweep.run_study(edited, tmp_path / "out", progress=False)
    why = "suite.scenarios[0] = 'room_file.toml': its map file and grid changed"
    assert why in str(err.value) and "--fresh" in str(err.value)
    after = sweep.run_study(edited, tmp_path / "out", progress=False, fresh=True)
    assert after.n_resumed == 0
    # planned again on the edited map, not answered from the old parts
    edited_grid = edited.scenarios[0].grid
    direct = global_plan(edited_grid, (2.5, 6.0), (15.5, 6.0), "traditional",
                         clearance=0.4, inflation=Planner().astar_options(
                             edited.scenarios[0].robot).inflation)  # fmt: skip
    traditional = after.table[after.table["planner"] == "traditional"]
    np.testing.assert_allclose(traditional["plan_length"], direct.plan.length)
    assert not np.allclose(after.table["plan_length"], before.table["plan_length"])


def test_a_part_of_another_study_is_recomputed_not_reused(first_run, tmp_path):
    st, res = first_run
    other = dataclasses.replace(st, weights=tuple((*w[:3], 0.4) for w in st.weights))
    done = sweep.run_study(other, tmp_path / "other", progress=False)
    assert not done.table["smooth"].equals(res.table["smooth"])
    foreign = tmp_path / "other" / "parts" / "part-00001.parquet"
    shutil.copy(foreign, res.out_dir / "parts" / "part-00001.parquet")
    again = sweep.run_study(st, res.out_dir, progress=False)
    assert again.n_resumed == 1  # part 0 only: part 1 has the other fingerprint
    pd.testing.assert_frame_equal(again.table, res.table)


def test_chunks_are_never_larger_than_the_missions(first_run, tmp_path, monkeypatch):
    st, _ = first_run
    big = dataclasses.replace(st, chunk=200_000)
    calls = []

    def record(batches, specs, cmaps, shape, cfg, chunk, *rest, **kw):
        calls.extend((len(rows), chunk) for rows in batches)
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_stream", record)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_study(big, tmp_path / "out", progress=False)
    assert calls == [(16, 16)]
    need = {n.what: n.bytes for n in sweep.memory_needs(big)}
    assert need["mission state"] == 16 * memory.MISSION


def test_a_sweep_over_the_memory_budget_is_refused_before_it_writes(
    first_run, tmp_path
):
    st, _ = first_run
    with pytest.raises(memory.MemoryBudgetError) as err:
        sweep.run_study(st, tmp_path / "out", progress=False, memory_budget=10**6)
    assert str(err.value).startswith(f"{st.source}: ")
    assert "more than the memory budget of 977 KiB" in str(err.value)
    assert not (tmp_path / "out").exists()


def test_a_busy_folder_waits_or_fails_in_one_line(first_run, study_dir, capsys):
    _, res = first_run
    argv = ["sweep", str(study_dir / "study.toml"), "--out", str(res.out_dir),
            "--no-progress"]  # fmt: skip
    with records.folder_lock(res.out_dir):  # another run holds the folder
        assert cli.main([*argv, "--no-wait"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another jaxnav run is writing to this folder" in err[0]
    assert cli.main(argv) == 0  # the lock is free again


@pytest.mark.slow  # ~25 s: two sweep processes, each compiling
def test_two_concurrent_sweeps_into_one_folder_both_finish(tmp_path):
    (tmp_path / "room.toml").write_text(
        toml_room().replace("max_time = 30.0", "max_time = 3.0"), encoding="utf-8"
    )
    (tmp_path / "s.toml").write_text(
        '[study]\nchunk = 1\n[suite]\nscenarios = ["room.toml"]\n[[planners]]\n'
        'kind = "traditional"\n[weights]\nsmooth = [0.0, 0.2, 0.4]\n'
    )
    cmd = [sys.executable, "-m", "jaxnav.cli", "sweep", "s.toml", "--out", "out",
           "--no-progress"]  # fmt: skip
    env = {**os.environ, cli.NO_CACHE_ENV: "1"}
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    runs = [subprocess.Popen(cmd, cwd=tmp_path, env=env, **pipes) for _ in range(2)]
    outs = [r.communicate(timeout=600) for r in runs]
    assert [r.returncode for r in runs] == [0, 0], outs
    assert sorted("(3 resumed)" in out for out, _ in outs) == [False, True], outs
    table = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert table["mission"].tolist() == [0, 1, 2]
    leftovers = [p.name for p in (tmp_path / "out").rglob(".*") if p.is_file()]
    assert leftovers == []  # no temporaries, no lock file


@pytest.mark.slow  # ~20 s: a stream of chunks and each chunk alone
def test_a_stream_of_chunks_gives_each_chunk_the_rows_it_has_alone(
    first_run, monkeypatch
):
    # on 4 lanes: each chunk of 8 missions refills them as its missions end, and
    # the two chunks take turns on the two pools; each sees only its own missions
    st, res = first_run
    monkeypatch.setattr(batch, "CPU_BLOCK", 4)
    rows, specs, cmaps, cfgs, options, worlds = sweep.missions(st)
    cases = sweep.study_cases(st)
    shape = cmaps[0].field.shape
    args = (specs, cmaps, shape, cfgs[0], 8, cases, options, None, worlds)
    saved = []
    both = sweep.run_stream([rows[:8], rows[8:]], *args,
                            done=lambda i, r: saved.append(i))  # fmt: skip
    assert sorted(saved) == [0, 1]
    for i, lo in enumerate((0, 8)):
        alone = sweep.run_chunk(rows[lo : lo + 8], *args)
        pd.testing.assert_frame_equal(pd.DataFrame(both[i]), pd.DataFrame(alone))
    # and the rows of the default lanes (the first run) within float32 rounding
    streamed = pd.DataFrame(both[0] + both[1])
    np.testing.assert_allclose(streamed["path_length"], res.table["path_length"],
                               rtol=1e-5)  # fmt: skip
    assert list(streamed["reason"]) == list(res.table["reason"])
