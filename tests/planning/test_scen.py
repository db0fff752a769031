"""MovingAI .scen files: current and legacy formats, errors, map resolution."""

from __future__ import annotations

import pytest

from jaxnav.maps.formats import read_movingai_map
from jaxnav.planning.scen import ScenProblem, read_scen, resolve_scen_map
from tests.helpers import DATA, raises_naming, write_latin1


@pytest.mark.parametrize("name", ["tiny.scen", "tiny_legacy.scen"])
def test_scen_current_and_legacy_formats_parse_alike(name):
    problems = read_scen(DATA / name)
    map_name = "tiny.map" if name == "tiny.scen" else "maps/tiny/tiny.map"
    assert problems == [
        ScenProblem(0, map_name, 5, 3, (0, 0), (4, 2), 6.0),
        ScenProblem(1, map_name, 5, 3, (1, 2), (4, 0), 5.0),
    ]
    assert resolve_scen_map(DATA / name, problems[0]) == DATA / "tiny.map"


def test_scen_tolerates_crlf(tmp_path):
    text = (DATA / "tiny.scen").read_text().replace("\n", "\r\n")
    assert read_scen(write_latin1(tmp_path, "c.scen", text)) == read_scen(
        DATA / "tiny.scen"
    )


@pytest.mark.parametrize(
    ("line", "parts"),
    [
        ("0\ttiny.map\t5\t3\t0\t0\t4\t2", ["line 2", "9 fields", "got 8"]),
        ("0\ttiny.map\t5\t3\t0\tzero\t4\t2\t6", ["line 2", "zero"]),
        ("0\ttiny.map\t5\t3\t5\t0\t4\t2\t6", ["line 2", "start (5, 0)", "5x3"]),
        ("0\ttiny.map\t5\t3\t0\t0\t4\t3\t6", ["line 2", "goal (4, 3)"]),
        ("0\ttiny.map\t5\t3\t0\t0\t4\t2\tnan", ["line 2", "nan"]),
    ],
)
def test_scen_errors_name_line_and_value(tmp_path, line, parts):
    path = write_latin1(tmp_path, "bad.scen", f"version 1\n{line}\n")
    raises_naming(lambda: read_scen(path), "bad.scen", *parts)


def test_scen_rejects_unknown_version(tmp_path):
    path = write_latin1(tmp_path, "v.scen", "version 2\n")
    raises_naming(lambda: read_scen(path), "v.scen line 1", "version 2")


def test_resolve_scen_map_names_the_missing_map(tmp_path):
    problem = ScenProblem(0, "nowhere.map", 5, 3, (0, 0), (1, 1), 1.0)
    raises_naming(
        lambda: resolve_scen_map(tmp_path / "x.scen", problem),
        "x.scen",
        "nowhere.map",
    )


@pytest.mark.parametrize(
    ("rel", "count", "first"),
    [
        ("dao/arena2.map.scen", 910, ((99, 159), (101, 162), 3.82842712)),
        ("dao_legacy_scen/arena.map.scen", 160, ((1, 11), (1, 12), 1.0)),
        ("dao_legacy_scen/arena2.map.scen", 929, ((100, 41), (98, 44), 3.82843)),
        ("mapf/random-32-32-10-random-1.scen", 461, ((11, 6), (7, 18), 13.65685425)),
    ],
)
def test_shared_scen_files_parse_with_known_counts(shared_data, rel, count, first):
    path = shared_data / "movingai" / rel
    problems = read_scen(path)
    assert len(problems) == count
    assert (problems[0].start, problems[0].goal, problems[0].optimal) == first
    grid = read_movingai_map(resolve_scen_map(path, problems[0]))
    for p in problems:  # sizes match the map, start and goal on free cells
        assert (p.width, p.height) == (grid.cols, grid.rows)
        assert not grid.occupied[p.start[1], p.start[0]]
        assert not grid.occupied[p.goal[1], p.goal[0]]
