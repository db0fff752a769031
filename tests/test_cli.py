"""The ``jaxnav`` command line: plan and scen output contracts, bad-input handling."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from jaxnav import cli
from jaxnav.cli import main
from jaxnav.maps.builtin import builtin_map
from jaxnav.maps.formats import write_movingai_map
from jaxnav.maps.grid import make_grid
from jaxnav.planning import astar
from jaxnav.planning.route import planner_options
from jaxnav.planning.scen import read_scen
from tests.helpers import DATA


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("jaxnav: error: ")
    assert "Traceback" not in captured.err
    return lines[0]


def _small_occupancy() -> np.ndarray:
    occ = np.zeros((4, 6), bool)
    occ[0:3, 2] = True  # a wall with its gap at the bottom line
    return occ


@pytest.fixture
def small_map(tmp_path):
    path = tmp_path / "small.map"
    write_movingai_map(make_grid(_small_occupancy()), path)
    return path


def test_plan_json_matches_the_library(capsys, small_map):
    assert (
        main(
            [
                "plan",
                str(small_map),
                "--start",
                "0,0",
                "--goal",
                "5,0",
                "--planner",
                "traditional",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    res = astar.plan(make_grid(_small_occupancy()), (0, 0), (0, 5))
    assert out["success"] and out["reason"] == ""
    assert out["length"] == pytest.approx(res.length)
    assert out["turns"] == res.turns and out["expanded"] == res.expanded
    assert out["start"] == [0, 0] and out["goal"] == [5, 0]
    assert out["cells"][0] == [0, 0] and out["cells"][-1] == [5, 0]
    assert [2, 3] in out["cells"]  # through the gap at x = 2, line 3
    assert out["key_nodes"][0] == [0, 0] and out["key_nodes"][-1] == [5, 0]


def test_plan_on_a_builtin_map_prints_a_readable_summary(capsys):
    assert main(["plan", "paper_15x15", "--start", "0,14", "--goal", "14,0"]) == 0
    out = capsys.readouterr().out
    want = astar.plan(
        builtin_map("paper_15x15"), (14, 0), (0, 14), planner_options("improved")
    )
    assert "planner  improved" in out
    assert f"length   {want.length:.6f} m" in out
    assert f"turns    {want.turns}" in out


def test_plan_writes_a_png(tmp_path, capsys):
    png = tmp_path / "plan.png"
    assert (
        main(
            [
                "plan",
                "paper_15x15",
                "--start",
                "0,14",
                "--goal",
                "14,0",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()


def test_plan_unreachable_exits_1_with_reason(capsys, tmp_path):
    occ = np.zeros((3, 3), bool)
    occ[:, 1] = True
    path = tmp_path / "split.map"
    write_movingai_map(make_grid(occ), path)
    assert main(["plan", str(path), "--start", "0,0", "--goal", "2,0", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is False and out["reason"] == "unreachable"
    assert out["length"] is None and out["cells"] == []


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        ("plan no_such_map --start 0,0 --goal 1,1", "no_such_map"),
        ("plan paper_15x15 --start 0,x --goal 1,1", "'0,x'"),
        ("plan paper_15x15 --start 0,1,2 --goal 1,1", "X,Y"),
        ("plan paper_15x15 --start 15,0 --goal 1,1", "start out of bounds"),
        ("plan paper_15x15 --start 0,14 --goal=-1,0", "goal out of bounds"),
        ("plan paper_15x15 --start 0,14", "--goal"),
        ("plan paper_15x15 --start 0,0 --goal 1,1 --planner fast", "fast"),
        ("scen paper_15x15 no_such.scen", "no_such.scen"),
        ("frobnicate", "frobnicate"),
        ("", "required"),
    ],
)
def test_bad_input_exits_2_with_one_error_line(capsys, argv, needle):
    assert main(argv.split()) == 2
    assert needle in _one_error_line(capsys)


def test_blocked_start_exits_2_naming_the_cell(capsys):
    grid = builtin_map("paper_15x15")
    r, c = map(int, np.argwhere(grid.occupied)[0])
    assert main(["plan", "paper_15x15", "--start", f"{c},{r}", "--goal", "14,0"]) == 2
    line = _one_error_line(capsys)
    assert "start blocked" in line and f"{c},{r}" in line


def test_unreadable_map_file_exits_2(capsys, tmp_path):
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.X\n")
    assert main(["plan", str(bad), "--start", "0,0", "--goal", "1,0"]) == 2
    assert "bad.map" in _one_error_line(capsys)


def test_scen_json_contract_on_the_mapf_file(capsys, shared_data):
    folder = shared_data / "movingai/mapf"
    scen = folder / "random-32-32-10-random-1.scen"
    assert (
        main(
            [
                "scen",
                str(folder / "random-32-32-10.map"),
                str(scen),
                "--limit",
                "25",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    problems = read_scen(scen)[:25]
    assert len(out["results"]) == 25
    keys = {
        "start",
        "goal",
        "optimal",
        "length",
        "success",
        "expanded",
        "time_s",
        "turns",
    }
    for r, p in zip(out["results"], problems, strict=True):
        assert keys <= set(r)
        assert r["start"] == list(p.start) and r["goal"] == list(p.goal)
        assert r["optimal"] == p.optimal and r["success"] is True
        assert math.isclose(r["length"], p.optimal, abs_tol=1e-6)
        assert isinstance(r["expanded"], int) and isinstance(r["turns"], int)
    s = out["summary"]
    assert s["problems"] == 25 and s["solved"] == 25 and s["mismatches"] == 0
    assert s["mean_time_s"] > 0


def test_scen_improved_is_never_longer_than_traditional_on_mapf(capsys, shared_data):
    folder = shared_data / "movingai/mapf"
    args = [
        str(folder / "random-32-32-10.map"),
        str(folder / "random-32-32-10-random-1.scen"),
        "--limit",
        "15",
        "--json",
    ]
    assert main(["scen", *args, "--planner", "improved"]) == 0
    imp = json.loads(capsys.readouterr().out)
    assert imp["summary"]["mismatches"] is None and imp["summary"]["solved"] == 15
    for r in imp["results"]:
        # key-node polylines may beat the octile optimum, never the straight line
        dx, dy = np.subtract(r["goal"], r["start"])
        assert math.hypot(dx, dy) - 1e-9 <= r["length"]


def test_scen_table_output_and_map_size_mismatch(capsys, shared_data):
    folder = shared_data / "movingai/mapf"
    scen = str(folder / "random-32-32-10-random-1.scen")
    assert (
        main(["scen", str(folder / "random-32-32-10.map"), scen, "--limit", "3"]) == 0
    )
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["#", "start", "goal"] and len(out) == 5
    assert "mismatches=0" in out[-1]
    assert main(["scen", "paper_15x15", scen]) == 2
    assert "32x32" in _one_error_line(capsys)


def test_module_and_console_script_run(tmp_path):
    args = ["plan", "paper_15x15", "--start", "0,14", "--goal", "14,0", "--json"]
    for cmd in (
        [sys.executable, "-m", "jaxnav.cli", *args],
        [str(Path(sys.executable).with_name("jaxnav")), *args],
    ):
        if not Path(cmd[0]).exists():
            pytest.skip(f"console script not installed next to {sys.executable}")
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["success"] is True
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "jaxnav.cli",
            "plan",
            "nope",
            "--start",
            "0,0",
            "--goal",
            "0,0",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


BAD = DATA / "bad"  # the corpus of bad inputs and the message each must give
BAD_CASES = tomllib.loads((BAD / "cases.toml").read_text(encoding="utf-8"))["case"]


@pytest.fixture
def bad_corpus(tmp_path, monkeypatch):
    """A copy of tests/data/bad as the working directory (runs may write there)."""
    shutil.copytree(BAD, tmp_path / "bad")
    monkeypatch.chdir(tmp_path / "bad")
    monkeypatch.setenv(cli.NO_CACHE_ENV, "1")


@pytest.mark.parametrize("case", BAD_CASES, ids=lambda c: " ".join(c["argv"][:2]))
def test_bad_input_corpus_exits_2_with_its_one_line(bad_corpus, capsys, case):
    assert main(case["argv"]) == 2
    line = _one_error_line(capsys)
    assert case["expect"] in line, line
    assert capsys.readouterr().out == ""


def test_bad_input_exits_2_in_one_line_under_python_w_error(tmp_path):
    shutil.copytree(BAD, tmp_path / "bad")
    env = {**os.environ, cli.NO_CACHE_ENV: "1"}
    for argv, needle in [
        (["plan", "bomb.png", "--start", "0,0", "--goal", "1,1"], "too large"),
        (["simulate", "start_inf.toml", "--json"], "start.x = inf"),
        (["simulate", "ok.toml", "--gif", "ok.toml/x.gif"], "not a folder"),
    ]:
        done = subprocess.run(
            [sys.executable, "-W", "error", "-m", "jaxnav.cli", *argv],
            capture_output=True, text=True, timeout=300, cwd=tmp_path / "bad", env=env,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and needle in done.stderr, done.stderr
        assert done.stderr.startswith("jaxnav: error: ") and done.stdout == ""
