"""Map files in and out: MovingAI ``.map``, text grids, ``.npy``, plain images and
inline rows, plus :func:`read_map` (any map file by its suffix, ROS included).

Every reader returns a :class:`~jaxnav.maps.grid.GridMap` that keeps the file's line
order (first line = row 0, ``origin = (0, 0)``, ``y_down = True``), so a MovingAI
``.scen`` coordinate ``(x, y)`` is cell ``(row, col) = (y, x)``; ROS maps are read by
:mod:`jaxnav.maps.ros`. Bad input raises :class:`~jaxnav.maps.grid.MapFormatError`
(a ``ValueError``) naming the file, the line, and the offending value. NumPy only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxnav.maps.grid import GridMap, MapFormatError, check_cells
from jaxnav.maps.ros import gray_levels, open_image, read_ros_map

__all__ = [
    "MAP_SUFFIXES",
    "read_lines",
    "read_map",
    "read_movingai_map",
    "read_text_grid",
    "read_npy",
    "read_image",
    "rows_to_grid",
    "write_movingai_map",
    "write_npy",
]

FREE_CHARS = ".GS"  # MovingAI passable terrain
BLOCKED_CHARS = "@OTW"  # MovingAI impassable terrain (out of bounds, trees, water)
_IMAGE_SUFFIXES = (".png", ".pgm", ".jpg", ".jpeg")
# every map suffix, in priority order when several built-in files share a stem
MAP_SUFFIXES = (".map", ".yaml", ".yml", ".txt", ".npy", *_IMAGE_SUFFIXES)

# byte -> 0 free, 1 blocked, 2 not a terrain character
_TERRAIN = np.full(256, 2, dtype=np.uint8)
_TERRAIN[[ord(c) for c in FREE_CHARS]] = 0
_TERRAIN[[ord(c) for c in BLOCKED_CHARS]] = 1


# ----------------------------------------------------------------------------- MovingAI


def read_lines(path: Path) -> list[str]:
    """Lines of a text file without line endings (LF or CRLF); latin-1, so one
    character per byte and no decode errors."""
    try:
        text = path.read_bytes().decode("latin-1")
    except OSError as err:
        raise MapFormatError(f"{path}: cannot read file ({err.strerror})") from err
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _terrain_rows(rows: list[str], where, first_line: int = 1) -> np.ndarray:
    """Bool ``[len(rows), width]`` from MovingAI terrain rows of equal length.

    ``where(i)`` gives the location prefix (e.g. ``"room.map line 7"``) for row ``i``.
    """
    width = len(rows[0])
    for i, row in enumerate(rows):
        if len(row) != width:
            raise MapFormatError(
                f"{where(i)}: expected a row of {width} characters, "
                f"got {len(row)}: {row[:40]!r}"
            )
    codes = np.frombuffer("".join(rows).encode("latin-1"), dtype=np.uint8)
    cells = _TERRAIN[codes].reshape(len(rows), width)
    bad = np.argwhere(cells == 2)
    if len(bad):
        i, j = bad[0]
        raise MapFormatError(
            f"{where(i)} column {j + 1}: unknown terrain character {rows[i][j]!r} "
            f"(free: {FREE_CHARS!r}, blocked: {BLOCKED_CHARS!r})"
        )
    return cells == 1


def read_movingai_map(path, resolution: float = 1.0) -> GridMap:
    """Read a MovingAI ``.map`` file (header ``type octile``, ``height H``,
    ``width W``, ``map``, then H rows of W characters; LF or CRLF).

    Args:
        path: the ``.map`` file.
        resolution: cell size [m/cell].

    Returns:
        A ``[H, W]`` map; file line ``r`` of the grid is row ``r``, origin ``(0, 0)``.
    """
    path = Path(path)
    lines = read_lines(path)
    n = len(lines)

    def header(i: int, expected: str) -> str:
        got = lines[i].strip() if i < n else "<end of file>"
        return f"{path.name} line {i + 1}: expected {expected!r}, got {got!r}"

    if n < 1 or lines[0].split() != ["type", "octile"]:
        raise MapFormatError(header(0, "type octile"))
    dims: dict[str, int] = {}
    for i in (1, 2):
        parts = lines[i].split() if i < n else []
        want = "height" if "height" not in dims else "width"
        if len(parts) != 2 or parts[0] not in ("height", "width") or parts[0] in dims:
            raise MapFormatError(header(i, f"{want} N"))
        try:
            value = int(parts[1])
        except ValueError:
            value = 0
        if value <= 0:
            raise MapFormatError(header(i, f"{parts[0]} N") + " (N a positive integer)")
        dims[parts[0]] = value
    if n < 4 or lines[3].strip() != "map":
        raise MapFormatError(header(3, "map"))
    height, width = dims["height"], dims["width"]
    check_cells(height, width, f"{path.name} lines 2-3")
    rows = lines[4 : 4 + height]
    trailing = [s for s in lines[4 + height :] if s.strip()]
    if len(rows) < height or any(not r.strip() for r in rows):
        got = sum(1 for r in rows if r.strip())
        raise MapFormatError(
            f"{path.name} line {5 + got}: expected {height} map rows "
            f"(height {height}), got {got}"
        )
    if trailing:
        raise MapFormatError(
            f"{path.name} line {5 + height}: expected end of file after {height} rows "
            f"(height {height}), got {trailing[0][:40]!r}"
        )
    rows = [r.rstrip(" \t") for r in rows]
    if len(rows[0]) != width:
        raise MapFormatError(
            f"{path.name} line 5: expected a row of {width} characters (width "
            f"{width}), got {len(rows[0])}: {rows[0][:40]!r}"
        )
    occupied = _terrain_rows(rows, lambda i: f"{path.name} line {i + 5}")
    return GridMap(occupied, resolution, (0.0, 0.0), True, str(path))


def write_movingai_map(grid: GridMap, path) -> None:
    """Write a MovingAI ``.map`` file ('.' free, '@' blocked; row 0 first; LF)."""
    chars = np.where(grid.occupied, "@", ".")
    lines = ["type octile", f"height {grid.rows}", f"width {grid.cols}", "map"]
    lines += ["".join(row) for row in chars]
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")


def rows_to_grid(
    rows: list[str], resolution: float = 1.0, name: str = "<rows>"
) -> GridMap:
    """A map from inline rows of MovingAI characters ('.' free, '@' blocked, also
    'G', 'S' free and 'O', 'T', 'W' blocked); ``rows[0]`` is row 0."""
    if isinstance(rows, str) or not rows:
        raise MapFormatError(f"{name}: expected a non-empty list of row strings")
    for i, row in enumerate(rows):
        if not isinstance(row, str) or not row or not row.isascii():
            raise MapFormatError(
                f"{name} row {i}: expected a non-empty ASCII string, got {row!r}"
            )
    occupied = _terrain_rows(
        [r.rstrip("\r\n") for r in rows], lambda i: f"{name} row {i}"
    )
    return GridMap(occupied, resolution, (0.0, 0.0), True, name)


# ----------------------------------------------------------------------------- arrays


def read_text_grid(path, resolution: float = 1.0) -> GridMap:
    """Read a 0/1 text grid (1 = blocked): whitespace-separated values (``0 1 0``) or
    compact lines (``010``); ``#`` starts a comment; blank lines are skipped. The first
    grid line is row 0 (origin ``(0, 0)``, ``y_down = True``)."""
    path = Path(path)
    rows: list[list[str]] = []
    line_nos: list[int] = []
    for i, line in enumerate(read_lines(path)):
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        if len(tokens) == 1 and len(tokens[0]) > 1:
            tokens = list(tokens[0])
        for j, tok in enumerate(tokens):
            if tok not in ("0", "1"):
                raise MapFormatError(
                    f"{path.name} line {i + 1} column {j + 1}: expected 0 or 1, "
                    f"got {tok!r}"
                )
        if rows and len(tokens) != len(rows[0]):
            raise MapFormatError(
                f"{path.name} line {i + 1}: expected {len(rows[0])} values "
                f"(as on line {line_nos[0]}), got {len(tokens)}"
            )
        rows.append(tokens)
        line_nos.append(i + 1)
    if not rows:
        raise MapFormatError(f"{path.name}: no grid rows found")
    check_cells(len(rows), len(rows[0]), path.name)
    occupied = np.array(rows) == "1"
    return GridMap(occupied, resolution, (0.0, 0.0), True, str(path))


def read_npy(path, resolution: float = 1.0) -> GridMap:
    """Read a 2-D ``.npy`` array: bool, or numbers that are all 0 or 1 (1 = blocked).

    The header is read first: anything but a plain 2-D bool or number array of at
    most :data:`~jaxnav.maps.grid.MAX_CELLS` cells (an empty file, an ``.npz``
    archive, pickled objects) is refused before the data is loaded.
    """
    path = Path(path)
    fmt = np.lib.format
    try:
        with path.open("rb") as f:
            major, _ = fmt.read_magic(f)
            read_header = (
                fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
            )
            shape, _, dtype = read_header(f)
            if len(shape) != 2 or 0 in shape:
                raise MapFormatError(
                    f"{path.name}: expected a 2-D array, got shape {shape}"
                )
            if dtype.kind not in "biuf":
                raise MapFormatError(f"{path.name}: expected bool or 0/1, got {dtype}")
            check_cells(shape[0], shape[1], path.name)
            f.seek(0)
            arr = np.load(f, allow_pickle=False)
    except FileNotFoundError as err:
        raise MapFormatError(f"{path}: no such file") from err
    except OSError as err:
        raise MapFormatError(f"{path}: cannot read file ({err.strerror})") from err
    except (ValueError, EOFError) as err:
        if isinstance(err, MapFormatError):
            raise
        raise MapFormatError(f"{path.name}: not a plain .npy array ({err})") from err
    if arr.dtype != bool:
        bad = np.argwhere((arr != 0) & (arr != 1))
        if len(bad):
            r, c = bad[0]
            raise MapFormatError(
                f"{path.name} element ({r}, {c}): expected 0 or 1, got {arr[r, c]!r}"
            )
    return GridMap(arr.astype(bool), resolution, (0.0, 0.0), True, str(path))


def write_npy(grid: GridMap, path) -> None:
    """Write the occupancy as a bool ``[rows, cols]`` ``.npy`` (frame not stored)."""
    np.save(Path(path), np.asarray(grid.occupied, dtype=bool), allow_pickle=False)


def read_image(path, threshold: float = 0.5, resolution: float = 1.0) -> GridMap:
    """Read a plain image as a map: a pixel whose grey level (mean of R, G, B, in
    [0, 1]; alpha ignored) is below ``threshold`` is blocked. The first image row is
    row 0 (``y_down = True``, no flip; use :func:`read_ros_map` for ROS maps).
    Images above :data:`~jaxnav.maps.grid.MAX_CELLS` pixels are refused before they
    are decoded."""
    path = Path(path)
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"{path.name}: threshold must be in [0, 1], got {threshold!r}")
    with open_image(path, path.name) as img:
        codes, levels, _ = gray_levels(img, trinary=False, where=path.name)
    return GridMap((levels < threshold)[codes], resolution, (0.0, 0.0), True, str(path))


def read_map(path, **kw) -> GridMap:
    """Read a map file by its suffix (``.map``, ``.yaml``/``.yml``, ``.npy``,
    ``.txt``, ``.png``/``.pgm``/``.jpg``); ``kw`` goes to the matching reader."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".map":
        return read_movingai_map(path, **kw)
    if suffix in (".yaml", ".yml"):
        return read_ros_map(path, **kw)
    if suffix == ".npy":
        return read_npy(path, **kw)
    if suffix == ".txt":
        return read_text_grid(path, **kw)
    if suffix in _IMAGE_SUFFIXES:
        return read_image(path, **kw)
    raise MapFormatError(
        f"{path}: unknown map suffix {path.suffix!r} "
        f"(supported: {', '.join(MAP_SUFFIXES)})"
    )
