"""MovingAI ``.scen`` files and their runs (NumPy only).

:func:`read_scen` parses a scenario file (current and legacy formats),
:func:`resolve_scen_map` finds the map it names, and :func:`run_scen` plans every
problem and compares the lengths with the listed optima (``jaxnav scen``).
Coordinates are cells ``(x, y) = (col, line)``, as in the files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from jaxnav.maps.formats import read_lines
from jaxnav.maps.grid import GridMap, MapFormatError
from jaxnav.planning.astar import plan
from jaxnav.planning.route import planner_options

__all__ = ["ScenProblem", "read_scen", "resolve_scen_map", "run_scen"]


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
    for i, line in enumerate(read_lines(path)):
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


def run_scen(
    grid: GridMap, problems: list[ScenProblem], planner: str, source: str = "<scen>"
) -> tuple[list[dict], dict]:
    """Plan every problem of a scenario file on its map.

    Args:
        grid: the map the problems are for.
        problems: from :func:`read_scen`.
        planner: ``"traditional"`` or ``"improved"``.
        source: the scenario file, for messages.

    Returns:
        ``(results, summary)``: per problem ``start``, ``goal``, ``optimal``,
        ``length`` (``None`` when no path), ``success``, ``expanded``, ``time_s``,
        ``turns``; and counts, mismatches against the listed optimum (traditional A*
        only, whose lengths must equal it) and mean ratios and times.

    Raises:
        ValueError: a problem is for a map of another size (before any is planned).
    """
    options = planner_options(planner)
    for i, p in enumerate(problems):
        if (p.width, p.height) != (grid.cols, grid.rows):
            raise ValueError(
                f"{source}: problem {i + 1} is for a {p.width}x{p.height} map, "
                f"but {grid.name} is {grid.cols}x{grid.rows}"
            )
    results = []
    for p in problems:
        res = plan(grid, p.start[::-1], p.goal[::-1], options)
        results.append(
            {
                "start": list(p.start),
                "goal": list(p.goal),
                "optimal": p.optimal,
                "length": res.length if math.isfinite(res.length) else None,
                "success": res.success,
                "expanded": res.expanded,
                "time_s": res.time_s,
                "turns": res.turns,
            }
        )
    return results, _summary(results, planner)


def _summary(results: list[dict], planner: str) -> dict:
    solved = [r for r in results if r["success"]]
    times = [r["time_s"] for r in results]
    ratios = [r["length"] / r["optimal"] for r in solved if r["optimal"] > 0]
    mismatches = None
    if planner == "traditional":
        mismatches = sum(
            not r["success"]
            or not math.isclose(r["length"], r["optimal"], rel_tol=1e-5, abs_tol=1e-6)
            for r in results
        )
    return {
        "planner": planner,
        "problems": len(results),
        "solved": len(solved),
        "failed": len(results) - len(solved),
        "mismatches": mismatches,
        "mean_length_ratio": sum(ratios) / len(ratios) if ratios else None,
        "mean_time_s": sum(times) / len(times) if times else None,
        "total_time_s": sum(times),
        "mean_expanded": (
            sum(r["expanded"] for r in results) / len(results) if results else None
        ),
    }
