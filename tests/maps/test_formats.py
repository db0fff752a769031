"""Map loaders, writers, built-in maps and random maps (jaxnav.mapio)."""

from __future__ import annotations

import re
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from jaxnav import mapio
from jaxnav.grid import cell_to_world, world_to_cell
from jaxnav.mapio import MapFormatError, ScenProblem

DATA = Path(__file__).parent / "data"
TINY = np.array(  # tests/data/tiny.map: .G@S. / T...W / ..O..
    [[0, 0, 1, 0, 0], [1, 0, 0, 0, 1], [0, 0, 1, 0, 0]], dtype=bool
)
TINY_HEADER = "type octile\nheight 3\nwidth 5\nmap\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    return path


def _raises(fn, *parts: str):
    """Call fn, expect MapFormatError whose message contains every part."""
    with pytest.raises(MapFormatError) as info:
        fn()
    for part in parts:
        assert part in str(info.value), (part, str(info.value))
    return info.value


# ----------------------------------------------------------------------------- .map


def test_movingai_map_reads_every_terrain_char():
    grid = mapio.read_movingai_map(DATA / "tiny.map", resolution=0.25)
    np.testing.assert_array_equal(grid.occupied, TINY)
    assert grid.resolution == 0.25 and grid.origin == (0.0, 0.0)
    assert grid.y_down and grid.name == str(DATA / "tiny.map")


def test_movingai_map_tolerates_crlf(tmp_path):
    text = (DATA / "tiny.map").read_text().replace("\n", "\r\n")
    grid = mapio.read_movingai_map(_write(tmp_path, "crlf.map", text))
    np.testing.assert_array_equal(grid.occupied, TINY)


@pytest.mark.parametrize(
    ("text", "parts"),
    [
        ("type grid\nheight 3\nwidth 5\nmap\n", ["line 1", "type octile", "type grid"]),
        ("type octile\nheigth 3\nwidth 5\nmap\n", ["line 2", "height N", "heigth 3"]),
        ("type octile\nheight x\nwidth 5\nmap\n", ["line 2", "height x"]),
        ("type octile\nheight 3\nwidth -5\nmap\n", ["line 3", "width -5"]),
        ("type octile\nheight 3\nwidth 5\nmup\n", ["line 4", "'map'", "mup"]),
        (TINY_HEADER + ".....\n.....\n", ["line 7", "3 map rows", "got 2"]),
        (TINY_HEADER + ".....\n.....\n.....\n.....\n", ["line 8", "'.....'"]),
        (TINY_HEADER + ".....\n....\n.....\n", ["line 6", "5 characters", "'....'"]),
        (TINY_HEADER + "......\n.....\n.....\n", ["line 5", "5 characters"]),
        (TINY_HEADER + ".....\n.....\n..x..\n", ["line 7", "column 3", "'x'"]),
    ],
)
def test_movingai_map_errors_name_line_and_value(tmp_path, text, parts):
    path = _write(tmp_path, "bad.map", text)
    _raises(lambda: mapio.read_movingai_map(path), "bad.map", *parts)


def test_movingai_map_accepts_width_before_height(tmp_path):
    text = (
        (DATA / "tiny.map")
        .read_text()
        .replace("height 3\nwidth 5", "width 5\nheight 3")
    )
    grid = mapio.read_movingai_map(_write(tmp_path, "swapped.map", text))
    np.testing.assert_array_equal(grid.occupied, TINY)


def test_movingai_map_round_trips_through_writer(tmp_path):
    grid = mapio.random_map(7, 11, 0.3, seed=3)
    mapio.write_movingai_map(grid, tmp_path / "out.map")
    text = (tmp_path / "out.map").read_text()
    assert text.startswith("type octile\nheight 7\nwidth 11\nmap\n")
    assert set(text.split("map\n", 1)[1]) <= set(".@\n")
    np.testing.assert_array_equal(
        mapio.read_movingai_map(tmp_path / "out.map").occupied, grid.occupied
    )


def test_movingai_maps_in_shared_data_match_their_headers(shared_data):
    for path in sorted((shared_data / "movingai").glob("*/*.map")):
        lines = path.read_text().splitlines()
        height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
        grid = mapio.read_movingai_map(path)
        assert grid.shape == (height, width), path
        expected = np.array([[ch in "@OTW" for ch in row] for row in lines[4:]])
        np.testing.assert_array_equal(grid.occupied, expected)


# ----------------------------------------------------------------------------- .scen


@pytest.mark.parametrize("name", ["tiny.scen", "tiny_legacy.scen"])
def test_scen_current_and_legacy_formats_parse_alike(name):
    problems = mapio.read_scen(DATA / name)
    map_name = "tiny.map" if name == "tiny.scen" else "maps/tiny/tiny.map"
    assert problems == [
        ScenProblem(0, map_name, 5, 3, (0, 0), (4, 2), 6.0),
        ScenProblem(1, map_name, 5, 3, (1, 2), (4, 0), 5.0),
    ]
    assert mapio.resolve_scen_map(DATA / name, problems[0]) == DATA / "tiny.map"


def test_scen_tolerates_crlf(tmp_path):
    text = (DATA / "tiny.scen").read_text().replace("\n", "\r\n")
    assert mapio.read_scen(_write(tmp_path, "c.scen", text)) == mapio.read_scen(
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
    path = _write(tmp_path, "bad.scen", f"version 1\n{line}\n")
    _raises(lambda: mapio.read_scen(path), "bad.scen", *parts)


def test_scen_rejects_unknown_version(tmp_path):
    path = _write(tmp_path, "v.scen", "version 2\n")
    _raises(lambda: mapio.read_scen(path), "v.scen line 1", "version 2")


def test_resolve_scen_map_names_the_missing_map(tmp_path):
    problem = ScenProblem(0, "nowhere.map", 5, 3, (0, 0), (1, 1), 1.0)
    _raises(
        lambda: mapio.resolve_scen_map(tmp_path / "x.scen", problem),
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
    problems = mapio.read_scen(path)
    assert len(problems) == count
    assert (problems[0].start, problems[0].goal, problems[0].optimal) == first
    grid = mapio.read_movingai_map(mapio.resolve_scen_map(path, problems[0]))
    for p in problems:  # sizes match the map, start and goal on free cells
        assert (p.width, p.height) == (grid.cols, grid.rows)
        assert not grid.occupied[p.start[1], p.start[0]]
        assert not grid.occupied[p.goal[1], p.goal[0]]


# ----------------------------------------------------------------------------- ROS


# tests/data/tiny_ros.pgm, top image row first; p = (255 - v) / 255
TINY_PGM = np.array([[0, 254, 205, 0], [254, 254, 80, 254], [254, 0, 254, 128]])
TINY_YAML = (DATA / "tiny_ros.yaml").read_text()


def _trinary(values: np.ndarray, occ: float, free: float, negate: bool = False):
    """Reference decode: (occupied, unknown) masks in image row order."""
    p = values / 255.0 if negate else (255.0 - values) / 255.0
    return p > occ, ~(p > occ) & ~(p < free)


def test_ros_map_flips_rows_and_keeps_origin():
    grid = mapio.read_ros_map(DATA / "tiny_ros.yaml")
    occ, unk = _trinary(TINY_PGM, 0.65, 0.196)
    np.testing.assert_array_equal(grid.occupied, (occ | unk)[::-1])
    assert grid.occupied[0].tolist() == [False, True, False, True]  # bottom image row
    assert grid.resolution == 0.5 and grid.origin == (-1.0, 2.0)
    assert not grid.y_down
    assert grid.meta["yaw"] == 0.3
    assert (grid.meta["n_occupied"], grid.meta["n_free"], grid.meta["n_unknown"]) == (
        4,
        6,
        2,
    )


def test_ros_map_unknown_free_keeps_only_occupied():
    grid = mapio.read_ros_map(DATA / "tiny_ros.yaml", unknown="free")
    occ, _ = _trinary(TINY_PGM, 0.65, 0.196)
    np.testing.assert_array_equal(grid.occupied, occ[::-1])


def test_ros_map_negate_and_scale_mode(tmp_path):
    (tmp_path / "tiny_ros.pgm").write_bytes((DATA / "tiny_ros.pgm").read_bytes())
    text = TINY_YAML.replace("negate: 0", "negate: 1") + "mode: scale\n"
    grid = mapio.read_ros_map(_write(tmp_path, "neg.yaml", text))
    occ, unk = _trinary(TINY_PGM, 0.65, 0.196, negate=True)
    np.testing.assert_array_equal(grid.occupied, (occ | unk)[::-1])
    assert grid.meta["n_unknown"] == 2 and grid.meta["mode"] == "scale"


def test_ros_map_alpha_counts_in_trinary_and_marks_unknown_in_scale(tmp_path):
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (255, 255, 255, 255)  # white opaque: free
    rgba[0, 1] = (255, 255, 255, 0)  # white transparent: mean 191.25, p = 0.25
    rgba[0, 2] = (30, 60, 90, 255)  # mean (30+60+90+255)/4 = 108.75: p = 0.574
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    base = TINY_YAML.replace("tiny_ros.pgm", "a.png")
    tri = mapio.read_ros_map(_write(tmp_path, "t.yaml", base))
    assert (tri.meta["n_free"], tri.meta["n_unknown"], tri.meta["n_occupied"]) == (
        1,
        2,
        0,
    )
    scale = mapio.read_ros_map(_write(tmp_path, "s.yaml", base + "mode: scale\n"))
    # scale: colour mean only; transparent -> unknown; (30+60+90)/3 = 60, p = 0.76
    assert (
        scale.meta["n_free"],
        scale.meta["n_unknown"],
        scale.meta["n_occupied"],
    ) == (
        1,
        1,
        1,
    )


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        ("image: tiny_ros.pgm\n", "", ["missing key 'image'"]),
        ("image: tiny_ros.pgm", "image: gone.pgm", ["'image'", "gone.pgm"]),
        ("image: tiny_ros.pgm", "image: 7", ["'image'", "7"]),
        ("resolution: 0.5", "resolution: fine", ["'resolution'", "fine"]),
        ("resolution: 0.5", "resolution: -0.5", ["'resolution'", "-0.5"]),
        ("origin: [-1.0, 2.0, 0.3]", "origin: [1, 2]", ["'origin'", "[1, 2]"]),
        ("origin: [-1.0, 2.0, 0.3]\n", "", ["missing key 'origin'"]),
        ("negate: 0", "negate: 2", ["'negate'", "2"]),
        ("negate: 0\n", "", ["missing key 'negate'"]),
        ("occupied_thresh: 0.65", "occupied_thresh: 1.5", ["'occupied_thresh'", "1.5"]),
        ("free_thresh: 0.196\n", "", ["missing key 'free_thresh'"]),
        ("free_thresh: 0.196", "free_thresh: 0.9", ["'free_thresh'", "0.9"]),
        ("negate: 0", "negate: 0\nmode: raw", ["'mode'", "raw"]),
        ("negate: 0", "negate: [0", ["not valid YAML"]),
    ],
)
def test_ros_map_errors_name_yaml_key_and_value(tmp_path, old, new, parts):
    (tmp_path / "tiny_ros.pgm").write_bytes((DATA / "tiny_ros.pgm").read_bytes())
    assert old in TINY_YAML
    path = _write(tmp_path, "bad.yaml", TINY_YAML.replace(old, new))
    _raises(lambda: mapio.read_ros_map(path), "bad.yaml", *parts)


def test_ros_map_rejects_bad_unknown_option():
    with pytest.raises(ValueError, match="maybe"):
        mapio.read_ros_map(DATA / "tiny_ros.yaml", unknown="maybe")


@pytest.mark.parametrize("image", ["testmap.png", "testmap.pgm"])
def test_nav2_testmap_decodes_to_expected_occupancy(shared_data, tmp_path, image):
    folder = shared_data / "ros_maps" / "nav2_map_server_test"
    expected = np.loadtxt(folder / "testmap_expected_occupancy.txt", comments="#")
    text = (folder / "testmap.yaml").read_text()
    assert '"testmap.png"' in text
    yaml_path = tmp_path / "testmap.yaml"
    yaml_path.write_text(text.replace('"testmap.png"', f'"{folder / image}"'))
    grid = mapio.read_ros_map(yaml_path)
    # the expected file lists the lower-left (bottom image) row first: our row 0
    np.testing.assert_array_equal(grid.occupied, expected == 100)
    assert grid.meta["n_unknown"] == 0
    assert grid.origin == (2.0, 3.0) and grid.resolution == 0.1
    assert grid.meta["yaw"] == 1.0


def test_nav2_testmap_top_left_pixel_lands_at_max_y(shared_data):
    folder = shared_data / "ros_maps" / "nav2_map_server_test"
    grid = mapio.read_ros_map(folder / "testmap.yaml")
    pixels = np.asarray(Image.open(folder / "testmap.pgm"))
    # world point of the top-left image pixel's centre: x = 2.05, y = 3 + 0.95
    cell = world_to_cell(grid, (2.05, 3.95))
    assert tuple(cell) == (9, 0)
    assert grid.occupied[tuple(cell)] == (pixels[0, 0] < 89.25)
    np.testing.assert_array_equal(grid.occupied, (pixels < 89.25)[::-1])


def test_world_cell_round_trip_with_ros_origin(shared_data):
    grid = mapio.read_ros_map(
        shared_data / "ros_maps" / "nav2_bringup" / "turtlebot3_world.yaml"
    )
    cells = np.stack(np.meshgrid(np.arange(0, 384, 7), np.arange(0, 384, 5)), -1)
    xy = cell_to_world(grid, cells)
    np.testing.assert_allclose(xy[0, 0], (-10.0 + 0.025, -10.0 + 0.025))
    np.testing.assert_array_equal(world_to_cell(grid, xy), cells)
    assert grid.extent == pytest.approx((-10.0, 9.2, -10.0, 9.2))


@pytest.mark.parametrize(
    ("rel", "counts"),
    [
        ("nav2_costmap_2d_test/TenByTen.yaml", (20, 78, 2)),
        ("nav2_bringup/turtlebot3_world.yaml", (870, 7903, 138683)),
        ("nav2_bringup/depot.yaml", (5947, 179481, 0)),
        ("nav2_smoother_benchmarking/smoothers_world.yaml", (10576, 79424, 0)),
        ("turtlebot3_navigation2/map.yaml", (795, 7939, 138722)),
    ],
)
def test_shared_ros_maps_have_documented_cell_counts(shared_data, rel, counts):
    n_occ, n_free, n_unk = counts
    path = shared_data / "ros_maps" / rel
    blocked = mapio.read_ros_map(path).occupied
    freed = mapio.read_ros_map(path, unknown="free").occupied
    assert int(freed.sum()) == n_occ
    assert int((~blocked).sum()) == n_free
    assert int(blocked.sum() - freed.sum()) == n_unk


# ------------------------------------------------------------------ text, npy, png

TINY_TXT = np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1]], dtype=bool)


@pytest.mark.parametrize("name", ["tiny_grid.txt", "tiny_compact.txt"])
def test_text_grid_reads_spaced_and_compact_rows(name):
    grid = mapio.read_text_grid(DATA / name)
    np.testing.assert_array_equal(grid.occupied, TINY_TXT)
    assert grid.origin == (0.0, 0.0) and grid.y_down


@pytest.mark.parametrize(
    ("text", "parts"),
    [
        ("0 0\n0 2\n", ["line 2 column 2", "'2'"]),
        ("# c\n0 0 0\n0 0\n", ["line 3", "expected 3 values", "got 2"]),
        ("01\n0x\n", ["line 2 column 2", "'x'"]),
        ("# only a comment\n\n", ["no grid rows"]),
    ],
)
def test_text_grid_errors_name_line_and_value(tmp_path, text, parts):
    path = _write(tmp_path, "bad.txt", text)
    _raises(lambda: mapio.read_text_grid(path), "bad.txt", *parts)


def test_peer_text_map_has_documented_obstacle_count(shared_data):
    path = shared_data / "peer_maps" / "11k0_ros2-navigation-practice"
    grid = mapio.load_map(path / "MAP1_narrow_channel_20x20.txt")
    assert grid.shape == (20, 20) and int(grid.occupied.sum()) == 209
    assert not grid.occupied[9].any()  # the 1-cell channel


def test_npy_round_trips_and_accepts_01_numbers(tmp_path):
    grid = mapio.random_map(5, 6, 0.4, seed=1)
    mapio.write_npy(grid, tmp_path / "g.npy")
    assert np.load(tmp_path / "g.npy").dtype == bool
    np.testing.assert_array_equal(
        mapio.read_npy(tmp_path / "g.npy").occupied, grid.occupied
    )
    np.save(tmp_path / "f.npy", grid.occupied.astype(np.float32))
    np.testing.assert_array_equal(
        mapio.load_map(tmp_path / "f.npy").occupied, grid.occupied
    )


@pytest.mark.parametrize(
    ("array", "parts"),
    [
        (np.zeros(4), ["2-D", "(4,)"]),
        (np.array([[0, 0.5]]), ["element (0, 1)", "0.5"]),
        (np.array([["a"]]), ["<U1"]),
    ],
)
def test_npy_errors_name_file_and_value(tmp_path, array, parts):
    np.save(tmp_path / "bad.npy", array)
    _raises(lambda: mapio.read_npy(tmp_path / "bad.npy"), "bad.npy", *parts)


def test_image_dark_pixels_are_blocked_first_row_first(tmp_path):
    gray = np.array([[0, 255, 200], [255, 100, 255]], dtype=np.uint8)
    Image.fromarray(gray, "L").save(tmp_path / "g.png")
    grid = mapio.load_map(tmp_path / "g.png")
    np.testing.assert_array_equal(grid.occupied, gray < 127.5)
    assert grid.y_down
    strict = mapio.read_image(tmp_path / "g.png", threshold=0.9)
    np.testing.assert_array_equal(strict.occupied, gray < 0.9 * 255)
    rgb = np.stack([gray, gray, gray], -1)
    rgb[0, 1] = (255, 0, 0)  # mean 85: dark
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.png")
    assert mapio.read_image(tmp_path / "c.png").occupied[0, 1]


def test_image_errors_name_file(tmp_path):
    _write(tmp_path, "junk.png", "not an image")
    _raises(lambda: mapio.read_image(tmp_path / "junk.png"), "junk.png")


# ----------------------------------------------------------------------------- dispatch


def test_load_map_dispatches_on_suffix():
    assert np.array_equal(mapio.load_map(DATA / "tiny.map").occupied, TINY)
    assert np.array_equal(
        mapio.load_map(str(DATA / "tiny_grid.txt")).occupied, TINY_TXT
    )
    ros = mapio.load_map(DATA / "tiny_ros.yaml", unknown="free")
    assert ros.meta["unknown"] == "free" and not ros.y_down
    assert mapio.load_map(DATA / "tiny.map", resolution=2.0).resolution == 2.0


def test_load_map_rejects_missing_file_and_unknown_suffix(tmp_path):
    _raises(lambda: mapio.load_map(tmp_path / "none.map"), "none.map", "built-in")
    path = _write(tmp_path, "m.csv", "0,1\n")
    _raises(lambda: mapio.load_map(path), "m.csv", "'.csv'")


def test_builtin_demo_map_loads_by_name():
    assert "demo_20x20" in mapio.builtin_maps()
    grid = mapio.load_map("demo_20x20")
    assert grid.shape == (20, 20) and grid.name == "demo_20x20"
    assert not grid.occupied[1, 1] and not grid.occupied[18, 18]
    assert grid.occupied[0].all() and grid.occupied[:, 0].all()  # walled border


def test_every_builtin_map_loads():
    for name in mapio.builtin_maps():
        grid = mapio.builtin_map(name)
        assert grid.name == name and grid.occupied.any() and not grid.occupied.all()


def test_unknown_builtin_lists_available_names():
    err = _raises(lambda: mapio.builtin_map("nope"), "'nope'", "demo_20x20")
    assert re.search("available", str(err))


def test_rows_to_grid_reads_inline_rows():
    grid = mapio.rows_to_grid([".G@S.", "T...W", "..O.."], resolution=0.5, name="sc")
    np.testing.assert_array_equal(grid.occupied, TINY)
    assert grid.resolution == 0.5 and grid.name == "sc"


@pytest.mark.parametrize(
    ("rows", "parts"),
    [
        (["...", ".."], ["row 1", "3 characters", "'..'"]),
        (["...", ".#."], ["row 1 column 2", "'#'"]),
        ([], ["non-empty list"]),
        ("...", ["non-empty list"]),
        (["..", 3], ["row 1", "3"]),
    ],
)
def test_rows_to_grid_errors_name_row_and_value(rows, parts):
    _raises(lambda: mapio.rows_to_grid(rows, name="scene.toml"), "scene.toml", *parts)


# ----------------------------------------------------------------------------- random


def test_random_map_is_deterministic_by_seed():
    a = mapio.random_map(30, 40, 0.2, seed=7)
    b = mapio.random_map(30, 40, 0.2, seed=7)
    c = mapio.random_map(30, 40, 0.2, seed=8)
    np.testing.assert_array_equal(a.occupied, b.occupied)
    assert not np.array_equal(a.occupied, c.occupied)
    assert int(a.occupied.sum()) == 240  # exactly round(0.2 * 1200)


def _connected_8_no_corner_cut(occupied, start, goal) -> bool:
    """Independent oracle: networkx on the 8-connected no-corner-cutting graph."""
    rows, cols = occupied.shape
    g = nx.Graph()
    free = {(r, c) for r in range(rows) for c in range(cols) if not occupied[r, c]}
    g.add_nodes_from(free)
    for r, c in free:
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            n = (r + dr, c + dc)
            if n in free and (dr == 0 or dc == 0 or {(r + dr, c), (r, c + dc)} <= free):
                g.add_edge((r, c), n)
    return nx.has_path(g, start, goal)


def test_random_map_connect_guarantees_a_path():
    for seed in range(5):
        grid = mapio.random_map(
            15, 15, 0.4, seed=seed, start=(0, 0), goal=(14, 14), connect=True
        )
        assert not grid.occupied[0, 0] and not grid.occupied[14, 14]
        assert _connected_8_no_corner_cut(grid.occupied, (0, 0), (14, 14))


def test_random_map_gives_up_after_max_tries():
    with pytest.raises(ValueError, match="3 draws"):
        mapio.random_map(
            3, 3, 1.0, seed=0, start=(0, 0), goal=(2, 2), connect=True, max_tries=3
        )


@pytest.mark.parametrize(
    "kw",
    [
        {"density": 1.5},
        {"start": (5, 0)},
        {"connect": True, "start": (0, 0)},
        {"max_tries": 0},
    ],
)
def test_random_map_rejects_bad_arguments(kw):
    args = {"rows": 4, "cols": 4, "density": 0.2, "seed": 0} | kw
    with pytest.raises(ValueError, match="random_map"):
        mapio.random_map(**args)


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**16), density=st.floats(0.1, 0.45))
def test_random_map_connect_matches_networkx_oracle(seed, density):
    """connect=True accepts exactly the maps the 8-connected oracle calls connected."""
    plain = mapio.random_map(8, 9, density, seed=seed, start=(0, 0), goal=(7, 8))
    first = mapio.random_map(
        8,
        9,
        density,
        seed=seed,
        start=(0, 0),
        goal=(7, 8),
        connect=True,
        max_tries=1000,
    )
    connected = _connected_8_no_corner_cut(plain.occupied, (0, 0), (7, 8))
    assert (first.meta["tries"] == 1) == connected
    assert np.array_equal(first.occupied, plain.occupied) == connected
    assert _connected_8_no_corner_cut(first.occupied, (0, 0), (7, 8))


def test_readers_name_a_missing_file(tmp_path):
    for reader in (
        mapio.read_movingai_map,
        mapio.read_scen,
        mapio.read_ros_map,
        mapio.read_text_grid,
        mapio.read_npy,
        mapio.read_image,
    ):
        _raises(lambda r=reader: r(tmp_path / "absent.xyz"), "absent.xyz")


def test_ros_map_names_an_unreadable_image(tmp_path):
    (tmp_path / "junk.pgm").write_text("P5 nonsense")
    path = _write(tmp_path, "j.yaml", TINY_YAML.replace("tiny_ros.pgm", "junk.pgm"))
    _raises(lambda: mapio.read_ros_map(path), "j.yaml", "'image'", "junk.pgm")


def test_paper_problems_name_free_cells_of_the_built_in_maps():
    problems = mapio.paper_problems()
    assert set(problems) == {"paper_15x15", "paper_30x30", "paper_45x45"}
    for name, (start, goal) in problems.items():
        grid = mapio.builtin_map(name)
        n = grid.rows
        assert start == (n - 1, 0) and goal == (0, n - 1)  # lower-left -> upper-right
        assert not grid.occupied[start] and not grid.occupied[goal]
