"""Map file readers and writers: MovingAI, text grids, .npy, images, inline rows."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from jaxnav.maps import grid as grid_module
from jaxnav.maps.builtin import load_map
from jaxnav.maps.formats import (
    read_image,
    read_movingai_map,
    read_npy,
    read_text_grid,
    rows_to_grid,
    write_movingai_map,
    write_npy,
)
from jaxnav.maps.random import random_map
from jaxnav.maps.ros import gray_levels, read_ros_map
from jaxnav.planning.scen import read_scen
from tests.helpers import DATA, TINY, TINY_TXT, raises_naming, write_latin1

TINY_HEADER = "type octile\nheight 3\nwidth 5\nmap\n"


# ----------------------------------------------------------------------------- .map


def test_movingai_map_reads_every_terrain_char():
    grid = read_movingai_map(DATA / "tiny.map", resolution=0.25)
    np.testing.assert_array_equal(grid.occupied, TINY)
    assert grid.resolution == 0.25 and grid.origin == (0.0, 0.0)
    assert grid.y_down and grid.name == str(DATA / "tiny.map")


def test_movingai_map_tolerates_crlf(tmp_path):
    text = (DATA / "tiny.map").read_text().replace("\n", "\r\n")
    grid = read_movingai_map(write_latin1(tmp_path, "crlf.map", text))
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
    path = write_latin1(tmp_path, "bad.map", text)
    raises_naming(lambda: read_movingai_map(path), "bad.map", *parts)


def test_movingai_map_accepts_width_before_height(tmp_path):
    text = (
        (DATA / "tiny.map")
        .read_text()
        .replace("height 3\nwidth 5", "width 5\nheight 3")
    )
    grid = read_movingai_map(write_latin1(tmp_path, "swapped.map", text))
    np.testing.assert_array_equal(grid.occupied, TINY)


def test_movingai_map_round_trips_through_writer(tmp_path):
    grid = random_map(7, 11, 0.3, seed=3)
    write_movingai_map(grid, tmp_path / "out.map")
    text = (tmp_path / "out.map").read_text()
    assert text.startswith("type octile\nheight 7\nwidth 11\nmap\n")
    assert set(text.split("map\n", 1)[1]) <= set(".@\n")
    np.testing.assert_array_equal(
        read_movingai_map(tmp_path / "out.map").occupied, grid.occupied
    )


def test_movingai_maps_in_shared_data_match_their_headers(shared_data):
    for path in sorted((shared_data / "movingai").glob("*/*.map")):
        lines = path.read_text().splitlines()
        height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
        grid = read_movingai_map(path)
        assert grid.shape == (height, width), path
        expected = np.array([[ch in "@OTW" for ch in row] for row in lines[4:]])
        np.testing.assert_array_equal(grid.occupied, expected)


@pytest.mark.parametrize("name", ["tiny_grid.txt", "tiny_compact.txt"])
def test_text_grid_reads_spaced_and_compact_rows(name):
    grid = read_text_grid(DATA / name)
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
    path = write_latin1(tmp_path, "bad.txt", text)
    raises_naming(lambda: read_text_grid(path), "bad.txt", *parts)


def test_peer_text_map_has_documented_obstacle_count(shared_data):
    path = shared_data / "peer_maps" / "11k0_ros2-navigation-practice"
    grid = load_map(path / "MAP1_narrow_channel_20x20.txt")
    assert grid.shape == (20, 20) and int(grid.occupied.sum()) == 209
    assert not grid.occupied[9].any()  # the 1-cell channel


def test_npy_round_trips_and_accepts_01_numbers(tmp_path):
    grid = random_map(5, 6, 0.4, seed=1)
    write_npy(grid, tmp_path / "g.npy")
    assert np.load(tmp_path / "g.npy").dtype == bool
    np.testing.assert_array_equal(read_npy(tmp_path / "g.npy").occupied, grid.occupied)
    np.save(tmp_path / "f.npy", grid.occupied.astype(np.float32))
    np.testing.assert_array_equal(load_map(tmp_path / "f.npy").occupied, grid.occupied)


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
    raises_naming(lambda: read_npy(tmp_path / "bad.npy"), "bad.npy", *parts)


def test_image_dark_pixels_are_blocked_first_row_first(tmp_path):
    gray = np.array([[0, 255, 200], [255, 100, 255]], dtype=np.uint8)
    Image.fromarray(gray, "L").save(tmp_path / "g.png")
    grid = load_map(tmp_path / "g.png")
    np.testing.assert_array_equal(grid.occupied, gray < 127.5)
    assert grid.y_down
    strict = read_image(tmp_path / "g.png", threshold=0.9)
    np.testing.assert_array_equal(strict.occupied, gray < 0.9 * 255)
    rgb = np.stack([gray, gray, gray], -1)
    rgb[0, 1] = (255, 0, 0)  # mean 85: dark
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.png")
    assert read_image(tmp_path / "c.png").occupied[0, 1]


def test_image_errors_name_file(tmp_path):
    write_latin1(tmp_path, "junk.png", "not an image")
    raises_naming(lambda: read_image(tmp_path / "junk.png"), "junk.png")


def test_rows_to_grid_reads_inline_rows():
    grid = rows_to_grid([".G@S.", "T...W", "..O.."], resolution=0.5, name="sc")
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
    raises_naming(lambda: rows_to_grid(rows, name="scene.toml"), "scene.toml", *parts)


def test_readers_name_a_missing_file(tmp_path):
    for reader in (
        read_movingai_map,
        read_scen,
        read_ros_map,
        read_text_grid,
        read_npy,
        read_image,
    ):
        raises_naming(lambda r=reader: r(tmp_path / "absent.xyz"), "absent.xyz")


def _npz_bytes() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, a=np.zeros((2, 2)))
    return buf.getvalue()


@pytest.mark.parametrize(
    ("make", "parts"),
    [
        (lambda p: p.write_bytes(b""), ["not a plain .npy array"]),
        (lambda p: p.write_bytes(_npz_bytes()), ["not a plain .npy array"]),
        (lambda p: np.save(p, np.array([[None]], dtype=object)), ["object"]),
        (lambda p: np.save(p, np.zeros((0, 3))), ["2-D", "(0, 3)"]),
    ],
)
def test_npy_refuses_empty_archives_and_objects_before_loading(tmp_path, make, parts):
    make(tmp_path / "bad.npy")
    raises_naming(lambda: read_npy(tmp_path / "bad.npy"), "bad.npy", *parts)


def test_npy_too_many_cells_is_refused_from_its_header_alone(tmp_path):
    path = tmp_path / "huge.npy"
    header = {"descr": "|b1", "fortran_order": False, "shape": (100_000, 100_000)}
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, header)  # and no data at all
    raises_naming(lambda: read_npy(path), "huge.npy", "100000 x 100000", "cells")


def test_images_above_the_cell_limit_are_refused_before_decoding(
    tmp_path, monkeypatch
):
    Image.new("L", (40, 30), 255).save(tmp_path / "big.png")
    monkeypatch.setattr(grid_module, "MAX_CELLS", 40 * 30 - 1)
    raises_naming(lambda: read_image(tmp_path / "big.png"), "big.png", "40 x 30")
    monkeypatch.setattr(grid_module, "MAX_CELLS", 40 * 30)
    assert read_image(tmp_path / "big.png").shape == (30, 40)
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)  # Pillow's own bomb check
    raises_naming(lambda: read_image(tmp_path / "big.png"), "big.png", "too large")


def test_movingai_header_beyond_the_cell_limit_is_refused(tmp_path):
    text = "type octile\nheight 99999\nwidth 99999\nmap\n"
    path = write_latin1(tmp_path, "w.map", text)
    raises_naming(lambda: read_movingai_map(path), "w.map", "99999 x 99999")


@pytest.mark.parametrize("mode", ["1", "L", "LA", "RGB", "RGBA", "P", "I;16", "I"])
@pytest.mark.parametrize("trinary", [True, False])
def test_gray_levels_equal_the_float_mean_of_the_channels(mode, trinary):
    pixels = np.random.default_rng(0).integers(0, 256, (7, 9, 4), dtype=np.uint8)
    if mode == "I;16":
        img = Image.fromarray(pixels[..., 0].astype(np.uint16) * 257)
    else:
        img = Image.fromarray(pixels).convert(mode)
    if mode == "P":
        img.info["transparency"] = 3
    codes, levels, opaque = gray_levels(img, trinary)
    if mode in ("I;16", "I"):
        want, want_opaque = np.asarray(img, np.float64) / 65535.0, True
    else:
        alpha = mode in ("LA", "RGBA", "P")
        arr = np.asarray(img.convert("RGBA" if alpha else "RGB"), np.float64)
        want = (arr if trinary or not alpha else arr[..., :3]).mean(-1) / 255.0
        want_opaque = arr[..., 3] == 255 if alpha else True
    np.testing.assert_array_equal(levels[codes], want)
    np.testing.assert_array_equal(opaque, np.broadcast_to(want_opaque, want.shape))
