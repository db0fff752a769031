"""ROS map_server maps: nav2's decoding, the row flip and the origin."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from jaxnav.maps.grid import cell_to_world, world_to_cell
from jaxnav.maps.ros import read_ros_map
from tests.helpers import DATA, TINY_YAML, raises_naming, write_latin1

# tests/data/tiny_ros.pgm, top image row first; p = (255 - v) / 255
TINY_PGM = np.array([[0, 254, 205, 0], [254, 254, 80, 254], [254, 0, 254, 128]])


def _trinary(values: np.ndarray, occ: float, free: float, negate: bool = False):
    """Reference decode: (occupied, unknown) masks in image row order."""
    p = values / 255.0 if negate else (255.0 - values) / 255.0
    return p > occ, ~(p > occ) & ~(p < free)


def test_ros_map_flips_rows_and_keeps_origin():
    grid = read_ros_map(DATA / "tiny_ros.yaml")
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
    grid = read_ros_map(DATA / "tiny_ros.yaml", unknown="free")
    occ, _ = _trinary(TINY_PGM, 0.65, 0.196)
    np.testing.assert_array_equal(grid.occupied, occ[::-1])


def test_ros_map_negate_and_scale_mode(tmp_path):
    (tmp_path / "tiny_ros.pgm").write_bytes((DATA / "tiny_ros.pgm").read_bytes())
    text = TINY_YAML.replace("negate: 0", "negate: 1") + "mode: scale\n"
    grid = read_ros_map(write_latin1(tmp_path, "neg.yaml", text))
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
    tri = read_ros_map(write_latin1(tmp_path, "t.yaml", base))
    assert (tri.meta["n_free"], tri.meta["n_unknown"], tri.meta["n_occupied"]) == (
        1,
        2,
        0,
    )
    scale = read_ros_map(write_latin1(tmp_path, "s.yaml", base + "mode: scale\n"))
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
    path = write_latin1(tmp_path, "bad.yaml", TINY_YAML.replace(old, new))
    raises_naming(lambda: read_ros_map(path), "bad.yaml", *parts)


def test_ros_map_rejects_bad_unknown_option():
    with pytest.raises(ValueError, match="maybe"):
        read_ros_map(DATA / "tiny_ros.yaml", unknown="maybe")


@pytest.mark.parametrize("image", ["testmap.png", "testmap.pgm"])
def test_nav2_testmap_decodes_to_expected_occupancy(shared_data, tmp_path, image):
    folder = shared_data / "ros_maps" / "nav2_map_server_test"
    expected = np.loadtxt(folder / "testmap_expected_occupancy.txt", comments="#")
    text = (folder / "testmap.yaml").read_text()
    assert '"testmap.png"' in text
    yaml_path = tmp_path / "testmap.yaml"
    yaml_path.write_text(text.replace('"testmap.png"', f'"{folder / image}"'))
    grid = read_ros_map(yaml_path)
    # the expected file lists the lower-left (bottom image) row first: our row 0
    np.testing.assert_array_equal(grid.occupied, expected == 100)
    assert grid.meta["n_unknown"] == 0
    assert grid.origin == (2.0, 3.0) and grid.resolution == 0.1
    assert grid.meta["yaw"] == 1.0


def test_nav2_testmap_top_left_pixel_lands_at_max_y(shared_data):
    folder = shared_data / "ros_maps" / "nav2_map_server_test"
    grid = read_ros_map(folder / "testmap.yaml")
    pixels = np.asarray(Image.open(folder / "testmap.pgm"))
    # world point of the top-left image pixel's centre: x = 2.05, y = 3 + 0.95
    cell = world_to_cell(grid, (2.05, 3.95))
    assert tuple(cell) == (9, 0)
    assert grid.occupied[tuple(cell)] == (pixels[0, 0] < 89.25)
    np.testing.assert_array_equal(grid.occupied, (pixels < 89.25)[::-1])


def test_world_cell_round_trip_with_ros_origin(shared_data):
    grid = read_ros_map(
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
    blocked = read_ros_map(path).occupied
    freed = read_ros_map(path, unknown="free").occupied
    assert int(freed.sum()) == n_occ
    assert int((~blocked).sum()) == n_free
    assert int(blocked.sum() - freed.sum()) == n_unk


def test_ros_map_names_an_unreadable_image(tmp_path):
    (tmp_path / "junk.pgm").write_text("P5 nonsense")
    text = TINY_YAML.replace("tiny_ros.pgm", "junk.pgm")
    path = write_latin1(tmp_path, "j.yaml", text)
    raises_naming(lambda: read_ros_map(path), "j.yaml", "'image'", "junk.pgm")


@pytest.mark.parametrize(
    ("text", "value"),
    [("5e-2", 0.05), ("2.5E-1", 0.25), ("1e-1", 0.1), (".5e0", 0.5), ("0.05", 0.05)],
)
def test_ros_map_reads_yaml_12_floats(tmp_path, text, value):
    (tmp_path / "tiny_ros.pgm").write_bytes((DATA / "tiny_ros.pgm").read_bytes())
    path = write_latin1(
        tmp_path, "f.yaml", TINY_YAML.replace("resolution: 0.5", f"resolution: {text}")
    )
    assert read_ros_map(path).resolution == value


@pytest.mark.parametrize(
    ("old", "new", "parts"),
    [
        ("resolution: 0.5", "resolution: 1e300", ["'resolution'", "1e+300", "[0.001"]),
        ("resolution: 0.5", "resolution: 1e-9", ["'resolution'", "1e-09"]),
        ("resolution: 0.5", "resolution: .inf", ["'resolution'", "inf"]),
        ("resolution: 0.5", "resolution: " + "9" * 400, ["'resolution'", "finite"]),
        ("origin: [-1.0, 2.0, 0.3]", "origin: [.nan, 2, 0]", ["'origin'", "nan"]),
        ("origin: [-1.0, 2.0, 0.3]", "origin: [1" + "0" * 400 + ", 2, 0]", ["origin"]),
        ("negate: 0", "negate: 0\nwhen: 2001-13-99", ["not valid YAML"]),
    ],
)
def test_ros_map_refuses_extreme_values_in_one_line(tmp_path, old, new, parts):
    (tmp_path / "tiny_ros.pgm").write_bytes((DATA / "tiny_ros.pgm").read_bytes())
    path = write_latin1(tmp_path, "x.yaml", TINY_YAML.replace(old, new))
    err = raises_naming(lambda: read_ros_map(path), "x.yaml", *parts)
    assert "\n" not in str(err)


def test_ros_map_names_a_yaml_that_is_not_text(tmp_path):
    (tmp_path / "g.yaml").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe garbage")
    err = raises_naming(lambda: read_ros_map(tmp_path / "g.yaml"), "g.yaml", "UTF-8")
    assert "\n" not in str(err)
    write_latin1(tmp_path, "h.yaml", "image: [unclosed\n  resolution: {\n")
    err = raises_naming(lambda: read_ros_map(tmp_path / "h.yaml"), "h.yaml", "YAML")
    assert "\n" not in str(err)
