"""BARN's 300 constrained worlds as grid maps (NumPy only).

BARN (Perille et al., "Benchmarking Metric Ground Navigation", SSRR 2020) is read
from a folder of its arrays (``../shared/data/barn``, see its README): the whole
arena of each world, ``grids_extended.npy`` ``uint8 [300, 30, 94]``, and the
reference paths' lengths in ``worlds.csv``. In Gazebo's world frame the centre of
``grids_extended[w, r, k]`` is ``x = -4.425 + 0.15 r``, ``y = 0.075 + 0.15 k``
(cells of 0.15 m; the robot drives along +y). The grid keeps that frame: column
``r``, row ``k``, origin ``(-4.5, 0)``, so BARN's start ``(-2.25, 3.0)`` and goal
``(-2.25, 13.0)`` are world points of the map as they are.

Beyond the field (``k >= 64``) Gazebo has no walls: the exit area is widened by
:data:`EXIT_PAD` free cells on each side and past its end, so the map border does not
act as a wall there. Elsewhere outside counts as blocked, as everywhere in jaxnav.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jaxnav.maps.grid import GridMap, MapFormatError

__all__ = [
    "RESOLUTION",
    "START",
    "GOAL",
    "GOAL_RADIUS",
    "TIME_LIMIT",
    "SWITCH_RADIUS",
    "TEST_WORLDS",
    "ROBOT_RADIUS",
    "ROBOT_SAFETY",
    "EXIT_PAD",
    "BarnData",
    "load_barn",
    "barn_grid",
    "score",
]

RESOLUTION = 0.15  # [m/cell]
START = (-2.25, 3.0, math.pi / 2)  # x [m], y [m], yaw [rad]
GOAL = (-2.25, 13.0)  # start + (0, 10 m)
GOAL_RADIUS = 1.0  # [m] success: the robot centre within this of the goal
TIME_LIMIT = 100.0  # [s]
SWITCH_RADIUS = 0.5  # [m] jaxnav's key-node switch radius on BARN's 0.15 m cells
TEST_WORLDS = tuple(range(0, 300, 6))  # the 50-world protocol
ROBOT_RADIUS = 0.2  # [m] the disc of the Jackal (footprint 0.42 x 0.33 m)
ROBOT_SAFETY = 0.1  # [m] BARN's DWA baseline's footprint padding
EXIT_PAD = 10  # free cells added around the exit area
_FIELD_END = 64  # k of the first row past the field (the exit area)
_ORIGIN = (-4.5, 0.0)  # world corner of cell (k = 0, r = 0)


@dataclass(frozen=True, eq=False)
class BarnData:
    """BARN's arrays as read from its folder.

    Attributes:
        path: the folder.
        grids: uint8 ``[n, 30, 94]`` (1 occupied), ``grids_extended.npy``.
        path_length: float ``[n]`` [m] the reference path length of each world
            (start at x = -2.25), for BARN's optimal time (length / 2 m/s).
    """

    path: Path
    grids: np.ndarray
    path_length: np.ndarray

    @property
    def n_worlds(self) -> int:
        return int(self.grids.shape[0])


def load_barn(path) -> BarnData:
    """Read a BARN folder (``grids_extended.npy`` and ``worlds.csv``).

    Raises:
        MapFormatError: a file is missing or malformed (names the file and value).
    """
    path = Path(path)
    grids_file, table_file = path / "grids_extended.npy", path / "worlds.csv"
    for f in (grids_file, table_file):
        if not f.is_file():
            raise MapFormatError(f"{f}: BARN file not found")
    try:
        grids = np.load(grids_file, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise MapFormatError(f"{grids_file}: not a NumPy array file: {exc}") from None
    if grids.ndim != 3 or grids.shape[1] != 30 or grids.shape[2] < _FIELD_END:
        raise MapFormatError(
            f"{grids_file}: shape {grids.shape}: expected [worlds, 30, >= 64]"
        )
    key = "path_len_m_init_x-2.25"
    lengths = {}
    with table_file.open(newline="", encoding="utf-8") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            try:
                lengths[int(row["world"])] = float(row[key])
            except (KeyError, TypeError, ValueError):
                raise MapFormatError(
                    f"{table_file} line {line}: need numeric 'world' and '{key}', "
                    f"got {row!r}"
                ) from None
    missing = [w for w in range(grids.shape[0]) if w not in lengths]
    if missing:
        raise MapFormatError(
            f"{table_file}: no reference path length for world(s) {missing[:5]}"
        )
    length = np.array([lengths[w] for w in range(grids.shape[0])], dtype=float)
    return BarnData(path, grids.astype(bool), length)


def barn_grid(data: BarnData, world: int) -> GridMap:
    """The map of one world in Gazebo's frame (module docstring)."""
    if not 0 <= world < data.n_worlds:
        raise MapFormatError(
            f"{data.path}: world {world} out of range [0, {data.n_worlds})"
        )
    occ = data.grids[world].T  # rows = k (y), cols = r (x)
    rows, cols = occ.shape
    pad = EXIT_PAD
    full = np.zeros((rows + pad, cols + 2 * pad), dtype=bool)
    full[:rows, pad : pad + cols] = occ
    full[:_FIELD_END, :pad] = True  # beside the walled corridor and field: solid
    full[:_FIELD_END, pad + cols :] = True
    origin = (_ORIGIN[0] - pad * RESOLUTION, _ORIGIN[1])
    return GridMap(full, RESOLUTION, origin, y_down=False, name=f"barn world {world}")


def score(success: bool, time_s: float, path_length: float) -> float:
    """BARN's score of one run: ``success * OT / clip(AT, 2 OT, 8 OT)`` with the
    optimal time ``OT = path_length / 2 m/s`` and ``AT`` the time taken [s]
    (at most 0.5)."""
    if not success:
        return 0.0
    ot = path_length / 2.0
    return float(ot / min(max(time_s, 2.0 * ot), 8.0 * ot))
