"""Map files in and out, built-in maps and seeded random maps (NumPy only).

Every loader returns a :class:`jaxnav.grid.GridMap` in the convention of
:mod:`jaxnav.grid`. MovingAI ``.map`` files, text grids, ``.npy`` arrays, plain images
and inline rows keep the file's line order (first line = row 0, ``origin = (0, 0)``,
``y_down = True``), so a MovingAI ``.scen`` coordinate ``(x, y)`` is cell
``(row, col) = (y, x)``. ROS map_server maps are flipped so that row 0 is the bottom
image row at ``y = origin_y`` (``y_down = False``).

Bad input raises :class:`MapFormatError` (a ``ValueError``) whose message names the
file, the line or YAML key, and the offending value.

This module never imports jax.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

from jaxnav.grid import GridMap, MapFormatError
from jaxnav.rosmap import gray_and_opaque, read_ros_map

__all__ = [
    "MapFormatError",
    "ScenProblem",
    "read_movingai_map",
    "read_scen",
    "resolve_scen_map",
    "read_ros_map",
    "read_text_grid",
    "read_npy",
    "read_image",
    "load_map",
    "rows_to_grid",
    "write_movingai_map",
    "write_npy",
    "builtin_maps",
    "builtin_map",
    "paper_problems",
    "random_map",
]

FREE_CHARS = ".GS"  # MovingAI passable terrain
BLOCKED_CHARS = "@OTW"  # MovingAI impassable terrain (out of bounds, trees, water)
_IMAGE_SUFFIXES = (".png", ".pgm", ".jpg", ".jpeg")
# suffix -> priority when several built-in files share a stem (lower wins)
_SUFFIXES = (".map", ".yaml", ".yml", ".txt", ".npy", *_IMAGE_SUFFIXES)

# byte -> 0 free, 1 blocked, 2 not a terrain character
_TERRAIN = np.full(256, 2, dtype=np.uint8)
_TERRAIN[[ord(c) for c in FREE_CHARS]] = 0
_TERRAIN[[ord(c) for c in BLOCKED_CHARS]] = 1


# ----------------------------------------------------------------------------- MovingAI


def _read_lines(path: Path) -> list[str]:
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
    lines = _read_lines(path)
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


@dataclass(frozen=True)
class ScenProblem:
    """One MovingAI scenario problem. Coordinates are cells ``(x, y) = (col, line)``."""

    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]  # (x, y) = (col, line)
    goal: tuple[int, int]  # (x, y) = (col, line)
    optimal: float  # octile length, no corner cutting [cells]


def read_scen(path) -> list[ScenProblem]:
    """Read a MovingAI ``.scen`` file, in file order.

    Handles the current format (``version 1`` then tab-separated lines
    ``bucket map width height sx sy gx gy optimal``) and the legacy one (no version
    line, or a map path such as ``maps/dao/arena.map`` and 6-digit lengths; fields
    may be separated by tabs or spaces).
    """
    path = Path(path)
    problems: list[ScenProblem] = []
    for i, line in enumerate(_read_lines(path)):
        where = f"{path.name} line {i + 1}"
        if not line.strip():
            continue
        if i == 0 and line.split()[0] == "version":
            if line.split()[1:] not in (["1"], ["1.0"]):
                raise MapFormatError(f"{where}: expected 'version 1', got {line!r}")
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        fields = [f.strip() for f in fields if f.strip()]
        if len(fields) != 9:
            raise MapFormatError(
                f"{where}: expected 9 fields (bucket map width height sx sy gx gy "
                f"optimal), got {len(fields)}: {line[:60]!r}"
            )
        try:
            b, w, h, sx, sy, gx, gy = (int(fields[k]) for k in (0, 2, 3, 4, 5, 6, 7))
            optimal = float(fields[8])
        except ValueError as err:
            raise MapFormatError(f"{where}: bad number in {line!r} ({err})") from err
        if not (math.isfinite(optimal) and optimal >= 0) or w <= 0 or h <= 0:
            raise MapFormatError(f"{where}: bad size or length in {line!r}")
        for name, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= x < w and 0 <= y < h):
                raise MapFormatError(
                    f"{where}: {name} ({x}, {y}) outside the {w}x{h} map"
                )
        problems.append(ScenProblem(b, fields[1], w, h, (sx, sy), (gx, gy), optimal))
    return problems


def resolve_scen_map(scen_path, problem: ScenProblem) -> Path:
    """Find the ``.map`` file a scenario problem refers to.

    Tries, in order: the scen's folder joined with the map name and with its basename,
    then up to three parent folders joined with the map name, with its leading
    ``maps/`` removed (legacy names such as ``maps/dao/arena.map``) and with its last
    folder and basename (``dao/arena.map``).
    """
    folder = Path(scen_path).resolve().parent
    name = Path(problem.map_name)
    tails = [name]
    if name.parts[:1] == ("maps",):
        tails.append(Path(*name.parts[1:]))
    if len(name.parts) >= 2:
        tails.append(Path(*name.parts[-2:]))
    candidates = [folder / name, folder / name.name]
    for parent in list(folder.parents)[:3]:
        candidates += [parent / t for t in tails]
    for cand in candidates:
        if cand.is_file():
            return cand
    raise MapFormatError(
        f"{Path(scen_path).name}: map {problem.map_name!r} not found; tried "
        + ", ".join(str(c) for c in dict.fromkeys(candidates))
    )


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
    for i, line in enumerate(_read_lines(path)):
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
    occupied = np.array(rows) == "1"
    return GridMap(occupied, resolution, (0.0, 0.0), True, str(path))


def read_npy(path, resolution: float = 1.0) -> GridMap:
    """Read a 2-D ``.npy`` array: bool, or numbers that are all 0 or 1 (1 = blocked)."""
    path = Path(path)
    try:
        arr = np.load(path, allow_pickle=False)
    except OSError as err:
        raise MapFormatError(f"{path}: cannot read file ({err})") from err
    except ValueError as err:
        raise MapFormatError(f"{path.name}: not a plain .npy array ({err})") from err
    if arr.ndim != 2 or arr.size == 0:
        raise MapFormatError(
            f"{path.name}: expected a 2-D array, got shape {arr.shape}"
        )
    if arr.dtype != bool:
        if arr.dtype.kind not in "iuf":
            raise MapFormatError(f"{path.name}: expected bool or 0/1, got {arr.dtype}")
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
    row 0 (``y_down = True``, no flip; use :func:`read_ros_map` for ROS maps)."""
    path = Path(path)
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"{path.name}: threshold must be in [0, 1], got {threshold!r}")
    try:
        with Image.open(path) as img:
            gray, _ = gray_and_opaque(img, trinary=False)
    except FileNotFoundError as err:
        raise MapFormatError(f"{path}: no such file") from err
    except (OSError, ValueError, UnidentifiedImageError) as err:
        raise MapFormatError(f"{path.name}: cannot read image ({err})") from err
    return GridMap(gray < threshold, resolution, (0.0, 0.0), True, str(path))


# ----------------------------------------------------------------------------- dispatch


def _read_by_suffix(path: Path, **kw) -> GridMap:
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
        f"(supported: {', '.join(_SUFFIXES)})"
    )


def load_map(path, **kw) -> GridMap:
    """Load a map file by suffix (``.map``, ``.yaml``/``.yml``, ``.npy``, ``.txt``,
    ``.png``/``.pgm``/``.jpg``) or a built-in map by name (see :func:`builtin_maps`).
    Keyword arguments go to the matching reader."""
    p = Path(path)
    if p.is_file():
        return _read_by_suffix(p, **kw)
    if isinstance(path, str) and path in builtin_maps():
        return builtin_map(path, **kw)
    raise MapFormatError(
        f"{path}: no such map file or built-in map "
        f"(built-in: {', '.join(builtin_maps()) or 'none'})"
    )


def _builtin_files() -> dict[str, str]:
    """Built-in map name (file stem) -> file name in jaxnav/maps/."""
    folder = resources.files("jaxnav") / "maps"
    if not folder.is_dir():
        return {}
    best: dict[str, tuple[int, str]] = {}
    for entry in folder.iterdir():
        suffix = Path(entry.name).suffix.lower()
        if entry.is_file() and suffix in _SUFFIXES:
            stem, rank = Path(entry.name).stem, _SUFFIXES.index(suffix)
            if stem not in best or rank < best[stem][0]:
                best[stem] = (rank, entry.name)
    return {stem: fname for stem, (_, fname) in best.items()}


def builtin_maps() -> list[str]:
    """Sorted names of the maps shipped in the package (jaxnav/maps/)."""
    return sorted(_builtin_files())


def builtin_map(name: str, **kw) -> GridMap:
    """A built-in map by name (its file stem); ``kw`` goes to the reader."""
    files = _builtin_files()
    if name not in files:
        raise MapFormatError(
            f"built-in map {name!r} not found (available: {', '.join(sorted(files))})"
        )
    entry = resources.files("jaxnav") / "maps" / files[name]
    with resources.as_file(entry) as p:
        grid = _read_by_suffix(Path(p), **kw)
    return GridMap(
        grid.occupied, grid.resolution, grid.origin, grid.y_down, name, grid.meta
    )


# ----------------------------------------------------------------------------- random


def paper_problems() -> dict[str, tuple[tuple[int, int], tuple[int, int]]]:
    """The paper study's queries on the built-in maps, from ``maps/paper_maps.toml``.

    Returns:
        Map name -> ``(start, goal)`` cells ``(row, col)``, in the file's order (the
        file stores ``[x, y]`` = ``[col, line]``).
    """
    text = (resources.files("jaxnav") / "maps" / "paper_maps.toml").read_text(
        encoding="utf-8"
    )
    return {
        name: (tuple(v["start"][::-1]), tuple(v["goal"][::-1]))
        for name, v in tomllib.loads(text).items()
    }


def random_map(
    rows: int,
    cols: int,
    density: float,
    seed,
    start: tuple[int, int] | None = None,
    goal: tuple[int, int] | None = None,
    connect: bool = False,
    max_tries: int = 100,
    resolution: float = 1.0,
) -> GridMap:
    """A seeded random map with exactly ``round(density * rows * cols)`` blocked
    cells (fewer if start/goal leave no room), drawn uniformly among the cells other
    than ``start`` and ``goal``, which stay free.

    Args:
        rows, cols: map size [cells].
        density: obstacle fraction in [0, 1].
        seed: int seed (or a ``numpy.random.Generator``); same seed, same map.
        start, goal: cells ``(row, col)`` forced free.
        connect: redraw (up to ``max_tries`` times) until start and goal are
            connected. Moves are 8-connected without corner cutting, which connects
            exactly the 4-connected components, so 4-connected labelling decides it.
        resolution: cell size [m/cell].

    Raises:
        ValueError: bad arguments, or no connected map within ``max_tries`` draws.
    """
    label = f"random_map({rows}x{cols}, density={density}, seed={seed})"
    if rows < 1 or cols < 1 or not 0.0 <= density <= 1.0:
        raise ValueError(f"{label}: need rows, cols >= 1 and density in [0, 1]")
    keep = [c for c in (start, goal) if c is not None]
    for cell in keep:
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"{label}: cell {cell} (row, col) outside the map")
    if connect and (start is None or goal is None):
        raise ValueError(f"{label}: connect=True needs both start and goal")
    if max_tries < 1:
        raise ValueError(f"{label}: max_tries must be >= 1, got {max_tries}")
    rng = np.random.default_rng(seed)
    candidates = np.setdiff1d(np.arange(rows * cols), [r * cols + c for r, c in keep])
    n_blocked = min(int(round(density * rows * cols)), candidates.size)
    four = ndimage.generate_binary_structure(2, 1)
    for attempt in range(1, max_tries + 1):
        flat = np.zeros(rows * cols, dtype=bool)
        flat[rng.choice(candidates, size=n_blocked, replace=False)] = True
        occupied = flat.reshape(rows, cols)
        if connect:
            labels, _ = ndimage.label(~occupied, structure=four)
            if labels[start] != labels[goal]:
                continue
        meta = {"seed": seed, "density": density, "tries": attempt}
        return GridMap(occupied, resolution, (0.0, 0.0), True, label, meta)
    raise ValueError(
        f"{label}: start {start} and goal {goal} were not connected in any of "
        f"{max_tries} draws; lower the density or raise max_tries"
    )
