"""The maps shipped with jaxnav (the map files beside this module), the paper
study's queries on them, and :func:`load_map`: a map file by its suffix or a
built-in map by name. NumPy only (no jax).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from jaxnav.maps.formats import MAP_SUFFIXES, read_map
from jaxnav.maps.grid import GridMap, MapFormatError

__all__ = ["load_map", "builtin_maps", "builtin_map", "paper_problems"]


def load_map(path, **kw) -> GridMap:
    """Load a map file by suffix (``.map``, ``.yaml``/``.yml``, ``.npy``, ``.txt``,
    ``.png``/``.pgm``/``.jpg``) or a built-in map by name (see :func:`builtin_maps`).
    Keyword arguments go to the matching reader."""
    p = Path(path)
    if p.is_file():
        return read_map(p, **kw)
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
        if entry.is_file() and suffix in MAP_SUFFIXES:
            stem, rank = Path(entry.name).stem, MAP_SUFFIXES.index(suffix)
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
        grid = read_map(Path(p), **kw)
    return GridMap(
        grid.occupied, grid.resolution, grid.origin, grid.y_down, name, grid.meta
    )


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
