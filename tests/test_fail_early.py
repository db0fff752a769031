"""Every command checks its inputs before its first long step: a bad input that is
used late (an output written at the end, BARN's folder, a map read by a worker)
exits 2 with its one line before the long step starts. The long step is replaced by
a function that fails the test if it is reached, and nothing it writes may exist."""

from __future__ import annotations

import csv

import numpy as np
import pandas as pd
import pytest

from jaxnav import cli
from jaxnav.cli import main
from jaxnav.maps.formats import write_movingai_map
from jaxnav.maps.grid import make_grid
from tests.experiments.rooms import toml_room
from tests.helpers import DATA


def _error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("jaxnav: error: ") and "Traceback" not in captured.err
    assert captured.out == ""  # nothing of the long step was printed
    return lines[0]


def _never(what: str):
    def reached(*args, **kwargs):
        raise AssertionError(f"{what} ran before the bad input was refused")

    return reached


@pytest.fixture(autouse=True)
def _no_cache(monkeypatch):
    monkeypatch.setenv(cli.NO_CACHE_ENV, "1")


def test_plan_refuses_an_unwritable_plot_before_it_plans(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli.astar, "plan", _never("A*"))
    (tmp_path / "file").write_text("")
    plot = tmp_path / "file" / "plan.png"
    argv = ["plan", "paper_45x45", "--start", "0,44", "--goal", "44,0"]
    assert main([*argv, "--plot", str(plot)]) == 2
    assert f"cannot write {plot}: {tmp_path / 'file'} is not a folder" in (
        _error_line(capsys)
    )


def test_scen_refuses_a_problem_of_another_map_size_before_it_plans_any(
    tmp_path, monkeypatch, capsys
):
    from jaxnav.planning import scen

    write_movingai_map(make_grid(np.zeros((64, 64), bool)), tmp_path / "open.map")
    lines = ["version 1"]
    for i in range(499):  # 499 problems to plan, then one for a 32 x 32 map
        lines.append(f"0\topen.map\t64\t64\t0\t{i % 64}\t63\t{63 - i % 64}\t63.0")
    lines.append("0\topen.map\t32\t32\t0\t0\t31\t31\t43.8")
    (tmp_path / "open.map.scen").write_text("\n".join(lines) + "\n")
    monkeypatch.setattr(scen, "plan", _never("A*"))
    argv = ["scen", str(tmp_path / "open.map"), str(tmp_path / "open.map.scen")]
    assert main(argv) == 2
    assert "problem 500 is for a 32x32 map, but" in _error_line(capsys)


def test_simulate_refuses_an_unwritable_gif_before_the_mission(
    tmp_path, monkeypatch, capsys
):
    from jaxnav.mission import result

    monkeypatch.setattr(result, "simulate", _never("the mission"))
    (tmp_path / "file").write_text("")
    gif = tmp_path / "file" / "run.gif"
    assert main(["simulate", "fig10", "--gif", str(gif)]) == 2
    assert f"cannot write {gif}" in _error_line(capsys)


@pytest.fixture
def no_stages(monkeypatch):
    """``jaxnav reproduce`` with every stage replaced by a test failure."""
    from jaxnav.experiments import paper

    for name in ("astar_tables", "figure_runs", "random_study", "barn_stage"):
        monkeypatch.setattr(paper, name, _never(f"the {name} stage"))


@pytest.mark.parametrize(
    ("barn", "expect"),
    [
        ("nonexistent", "suite.barn.data = '{barn}': {barn}/grids_extended.npy: "
                        "BARN file not found"),
        (str(DATA / "barn_tiny"), "suite.barn.worlds = '0:300': must pick worlds in "
                                  "[0, 3)"),
    ],
)  # fmt: skip
def test_reproduce_refuses_a_bad_barn_folder_before_the_first_stage(
    tmp_path, no_stages, capsys, barn, expect
):
    barn = barn if barn != "nonexistent" else str(tmp_path / barn)
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--barn", barn, "--no-progress"]) == 2
    line = _error_line(capsys)
    assert f"jaxnav reproduce --barn {barn}: " in line
    assert expect.format(barn=barn) in line
    assert not out.exists()  # not even the folder: no stage ran


def _barn_300(folder):
    """BARN's format with 300 worlds: the tiny folder's three, repeated."""
    from jaxnav.maps import barn

    tiny = barn.load_barn(DATA / "barn_tiny")
    folder.mkdir()
    np.save(folder / "grids_extended.npy", np.resize(tiny.grids, (300, 30, 94))
            .astype(np.uint8))  # fmt: skip
    with open(folder / "worlds.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["world", "path_len_m_init_x-2.25"])
        w.writerows([i, tiny.path_length[i % 3]] for i in range(300))
    return folder


def test_reproduce_refuses_another_barn_stage_in_its_folder_before_the_first_stage(
    tmp_path, no_stages, capsys
):
    data = _barn_300(tmp_path / "barn300")
    out = tmp_path / "out"
    (out / "barn").mkdir(parents=True)
    (out / "barn" / "study.json").write_text('{"fingerprint": "a quick run"}')
    assert main(["reproduce", "--out", str(out), "--barn", str(data)]) == 2
    line = _error_line(capsys)
    assert f"{out / 'barn' / 'study.json'}: fingerprint = 'a quick run'" in line
    assert "--fresh" in line
    assert sorted(p.name for p in out.iterdir()) == ["barn"]


_BIG_SWEEP = """
[study]
chunk = 64
[suite]
scenarios = ["room.toml"]
[suite.random]
n = 100000
"""


def test_sweep_refuses_an_output_in_the_way_before_it_generates_the_suite(
    tmp_path, monkeypatch, capsys
):
    from jaxnav.experiments import sweep

    monkeypatch.setattr(sweep, "study_cases", _never("the suite's generation"))
    (tmp_path / "room.toml").write_text(toml_room())
    (tmp_path / "s.toml").write_text(_BIG_SWEEP)
    out = tmp_path / "out"
    (out / "results.parquet").mkdir(parents=True)  # written last, after every chunk
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out)]) == 2
    assert f"cannot write {out / 'results.parquet'}: it is a folder" in (
        _error_line(capsys)
    )
    assert sorted(p.name for p in out.iterdir()) == ["results.parquet"]


def test_astar_sweep_refuses_an_unreadable_map_before_its_workers_start(
    tmp_path, monkeypatch, capsys
):
    from jaxnav.experiments import astar_sweep

    monkeypatch.setattr(astar_sweep, "plan_queries", _never("A*"))
    (tmp_path / "bad.map").write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.X\n")
    (tmp_path / "bad.map.scen").write_text(
        "version 1\n0\tbad.map\t2\t2\t0\t0\t1\t0\t1.0\n"
    )
    (tmp_path / "a.toml").write_text(
        '[astar.movingai]\nscen = ["bad.map.scen"]\n[[astar.variants]]\n'
        'kind = "traditional"\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "a.toml"), "--out", str(out)]) == 2
    line = _error_line(capsys)
    assert "astar.movingai.scen[0] = 'bad.map.scen': " in line and "bad.map" in line
    assert not out.exists()


def test_tune_refuses_an_output_in_the_way_before_the_first_step(
    tmp_path, monkeypatch, capsys
):
    from jaxnav.experiments import tuning

    monkeypatch.setattr(tuning, "suite_groups", _never("planning the suite"))
    (tmp_path / "t.toml").write_text(
        "[suite.random]\nn = 100\n[holdout.random]\nn = 100\n[tune]\nsteps = 1000\n"
    )
    out = tmp_path / "out"
    (out / "report.json").mkdir(parents=True)  # written last, after the hold-out
    assert main(["tune", str(tmp_path / "t.toml"), "--out", str(out)]) == 2
    assert f"cannot write {out / 'report.json'}: it is a folder" in (
        _error_line(capsys)
    )
    assert sorted(p.name for p in out.iterdir()) == ["report.json"]


def test_report_refuses_an_output_in_the_way_before_the_first_figure(
    tmp_path, capsys
):
    rows = [
        {"mission": i, "case": f"c{i % 2}", "planner": "p", "heading": h,
         "velocity": 0.1, "clearance": 0.5, "smooth": s, "success": True,
         "collided": False, "time_s": 10.0 + i, "path_length": 5.0,
         "mean_abs_dw": 0.01}
        for i, (h, s) in enumerate([(0.2, 0.0), (0.2, 0.2), (0.4, 0.0), (0.4, 0.2)])
    ]  # fmt: skip
    pd.DataFrame(rows).to_parquet(tmp_path / "results.parquet")
    out = tmp_path / "rep"
    (out / "report.md").mkdir(parents=True)  # written after every figure
    assert main(["report", str(tmp_path), "--out", str(out)]) == 2
    assert f"cannot write {out / 'report.md'}: it is a folder" in _error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]  # no figure drawn
