"""load_map, the built-in maps and the paper study's queries."""

from __future__ import annotations

import re

import numpy as np

from jaxnav.maps.builtin import builtin_map, builtin_maps, load_map, paper_problems
from tests.helpers import DATA, TINY, TINY_TXT, raises_naming, write_latin1


def test_load_map_dispatches_on_suffix():
    assert np.array_equal(load_map(DATA / "tiny.map").occupied, TINY)
    assert np.array_equal(load_map(str(DATA / "tiny_grid.txt")).occupied, TINY_TXT)
    ros = load_map(DATA / "tiny_ros.yaml", unknown="free")
    assert ros.meta["unknown"] == "free" and not ros.y_down
    assert load_map(DATA / "tiny.map", resolution=2.0).resolution == 2.0


def test_load_map_rejects_missing_file_and_unknown_suffix(tmp_path):
    raises_naming(lambda: load_map(tmp_path / "none.map"), "none.map", "built-in")
    path = write_latin1(tmp_path, "m.csv", "0,1\n")
    raises_naming(lambda: load_map(path), "m.csv", "'.csv'")


def test_builtin_demo_map_loads_by_name():
    assert "demo_20x20" in builtin_maps()
    grid = load_map("demo_20x20")
    assert grid.shape == (20, 20) and grid.name == "demo_20x20"
    assert not grid.occupied[1, 1] and not grid.occupied[18, 18]
    assert grid.occupied[0].all() and grid.occupied[:, 0].all()  # walled border


def test_every_builtin_map_loads():
    for name in builtin_maps():
        grid = builtin_map(name)
        assert grid.name == name and grid.occupied.any() and not grid.occupied.all()


def test_unknown_builtin_lists_available_names():
    err = raises_naming(lambda: builtin_map("nope"), "'nope'", "demo_20x20")
    assert re.search("available", str(err))


def test_paper_problems_name_free_cells_of_the_built_in_maps():
    problems = paper_problems()
    assert set(problems) == {"paper_15x15", "paper_30x30", "paper_45x45"}
    for name, (start, goal) in problems.items():
        grid = builtin_map(name)
        n = grid.rows
        assert start == (n - 1, 0) and goal == (0, n - 1)  # lower-left -> upper-right
        assert not grid.occupied[start] and not grid.occupied[goal]
