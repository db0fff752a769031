"""Shared test data and helpers (imported by the test modules; no fixtures, no
state)."""

from __future__ import annotations

import contextlib
from pathlib import Path

import jax
import numpy as np
import pytest

from jaxnav.experiments.scenario import Scenario, parse_scenario
from jaxnav.maps.grid import MapFormatError

DATA = Path(__file__).parent / "data"
TINY = np.array(  # tests/data/tiny.map: .G@S. / T...W / ..O..
    [[0, 0, 1, 0, 0], [1, 0, 0, 0, 1], [0, 0, 1, 0, 0]], dtype=bool
)
TINY_TXT = np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 0, 0, 1]], dtype=bool)
TINY_YAML = (DATA / "tiny_ros.yaml").read_text()

# 12 x 18 room with a 2 x 4 block in the middle: the A* path bends around it
ROOM_ROWS = (
    ["@" * 18]
    + ["@" + "." * 16 + "@"] * 3
    + ["@.......@@.......@"] * 4
    + ["@" + "." * 16 + "@"] * 3
    + ["@" * 18]
)
# on the room's path just past the block (the robot passes at y ~ 8.3), pops up 3 m
# ahead of the robot
ROOM_POPUP = {"x": 11.5, "y": 8.6, "trigger": 3.0}


def room_scenario(obstacles=(), sensor_range=None, **start) -> Scenario:
    """A 40 s mission across the room (improved planner, the paper's weights)."""
    planner = {"global": "improved", "max_time": 40.0}
    if sensor_range is not None:
        planner["sensor_range"] = sensor_range
    data = {
        "map": {"rows": ROOM_ROWS},
        "start": {"x": 2.5, "y": 6.0, **start},
        "goal": {"x": 15.5, "y": 6.0},
        "weights": {"heading": 0.4, "velocity": 0.1, "clearance": 0.5, "smooth": 0.2},
        "planner": planner,
        "obstacles": [dict(o) for o in obstacles],
    }
    return parse_scenario(data, "test")


def write_latin1(tmp_path: Path, name: str, text: str) -> Path:
    """Write ``text`` byte for byte (latin-1) to ``tmp_path / name``."""
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    return path


def raises_naming(fn, *parts: str) -> MapFormatError:
    """Call fn, expect a MapFormatError whose message contains every part."""
    with pytest.raises(MapFormatError) as info:
        fn()
    for part in parts:
        assert part in str(info.value), (part, str(info.value))
    return info.value


def sampled_crossings(occ: np.ndarray, points, step: float = 0.01) -> int:
    """Independent fine-sampling checker: number of sample points of the polyline
    (cells ``(row, col)``, vertex = centre) lying strictly inside a blocked cell."""
    xy = np.asarray(points, float)[:, ::-1] + 0.5
    bad = 0
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        n = max(2, int(np.hypot(*(b - a)) / step) + 1)
        s = a + np.linspace(0, 1, n)[:, None] * (b - a)
        inside = (s % 1.0 > 1e-9).all(axis=1)  # not on a cell edge
        r, c = np.floor(s[:, 1]).astype(int), np.floor(s[:, 0]).astype(int)
        bad += int((occ[r, c] & inside).sum())
    return bad


@contextlib.contextmanager
def count_compiles():
    """Yield a list that collects one entry per XLA compilation in the block (the
    backend-compile events of :mod:`jax.monitoring`)."""
    events: list[str] = []

    def listener(event: str, duration: float, **kwargs) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield events
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def point_to_squares(occ, xy):
    """Brute force [cells]: distance from points ``xy`` ``[n, 2]`` (x = col, y = row,
    in cells) to the nearest blocked unit square of ``occ`` and to the map border."""
    occ = np.asarray(occ, bool)
    xy = np.asarray(xy, float)
    rows, cols = occ.shape
    best = np.minimum.reduce([xy[:, 0], xy[:, 1], cols - xy[:, 0], rows - xy[:, 1]])
    for y0, x0 in zip(*np.nonzero(occ), strict=True):
        dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x0 - 1), 0.0)
        dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y0 - 1), 0.0)
        best = np.minimum(best, np.hypot(dx, dy))
    return best
