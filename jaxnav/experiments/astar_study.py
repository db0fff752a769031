"""The ``[astar]`` table of a study file: map suites crossed with A* variants
(TOML -> :class:`AStarStudy`; NumPy only, no jax).

A study with an ``[astar]`` table is an A* variant sweep
(:func:`jaxnav.experiments.astar_sweep.run_astar_study`): every query of every map
suite is planned by every variant; it has no ``[suite]``, ``[planners]`` or
``[weights]``. At least one suite and one variant::

    [study]
    chunk = 200                 # queries per saved part (and per pool task)

    [astar.movingai]            # MovingAI maps with their .scen problems
    scen = ["maps/room/8room_000.map.scen"]  # each names its map (found beside it)
    problems = 20               # per file, evenly spaced over it (default: all)

    [astar.random]              # seeded random maps (jaxnav.maps.random)
    n = 10                      # maps per density
    rows = 64
    cols = 64
    density = [0.1, 0.2]        # a number or a list
    seed = 0
    queries = 10                # random free start/goal pairs per map

    [astar.barn]                # BARN's grids, BARN's start -> goal (jaxnav.maps.barn)
    data = "../barn"
    worlds = "0:300:6"          # start:stop[:step], or a list of world numbers

    [[astar.variants]]
    name = "traditional"        # labels the rows (default: kind)
    kind = "traditional"        # traditional | improved (its defaults, then the keys)
    [[astar.variants]]
    name = "exp"
    kind = "improved"
    weight = "exp"              # the K heuristic w(K): none | constant | exp | linear
    lam = [0.5, 1.0, 2.0]       # any key may be a list: crossed, one variant per
                                #   value, named exp[lam=0.5], ...
    prune = true                # 5-of-8 direction pruning
    key_nodes = true            # line-of-sight key nodes
    corner_cutting = false
    clearance = 0.0             # [m] configuration-space clearance
    inflation = 0.0             # inflation cost weight (0: off)
    inflation_decay = 3.0       # [1/m]
    inflation_radius = 1.0      # [m]

Paths are relative to the study file; every map file is read while the study is
validated (a map the sweep could not read is refused before it starts). Errors are
:class:`~jaxnav.experiments.config.ScenarioError` naming the file, the key and the
value.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

from jaxnav.experiments.config import Range, ScenarioError, Validator
from jaxnav.maps import barn
from jaxnav.maps.builtin import load_map
from jaxnav.maps.grid import MapFormatError
from jaxnav.planning import scen
from jaxnav.planning.astar import WEIGHT_KINDS, AStarOptions, HeuristicWeight
from jaxnav.planning.costmap import Inflation

__all__ = [
    "VARIANT_KEYS",
    "ScenSuite",
    "RandomMaps",
    "BarnMaps",
    "AStarVariant",
    "AStarStudy",
    "parse_astar",
]

MAX_QUERIES = 10_000_000  # queries of one A* study
VARIANT_KEYS = (
    "weight",
    "lam",
    "prune",
    "key_nodes",
    "corner_cutting",
    "clearance",
    "inflation",
    "inflation_decay",
    "inflation_radius",
)
_KINDS = ("traditional", "improved")
_LAM = Range(-100.0, 100.0)
_METRES = Range(0.0, 100.0)


@dataclass(frozen=True)
class ScenSuite:
    """MovingAI ``.scen`` files (each names its map) and how many problems of each."""

    files: tuple[str, ...]  # resolved .scen paths
    maps: tuple[str, ...]  # the map file of each
    refs: tuple[str, ...]  # as written
    problems: int | None = None  # per file, evenly spaced (None: all)


@dataclass(frozen=True)
class RandomMaps:
    """Seeded random maps (:func:`jaxnav.maps.random.random_map`) and queries."""

    n: int
    rows: int
    cols: int
    densities: tuple[float, ...]
    seed: int = 0
    queries: int = 10


@dataclass(frozen=True)
class BarnMaps:
    """BARN's grids (:func:`jaxnav.maps.barn.barn_grid`), start -> goal."""

    data: str
    worlds: tuple[int, ...]


@dataclass(frozen=True)
class AStarVariant:
    """One planner variant: a name and its :class:`AStarOptions`."""

    name: str
    kind: str
    options: AStarOptions

    def to_dict(self) -> dict:
        o = self.options
        return {
            "name": self.name,
            "kind": self.kind,
            "weight": o.weight.kind,
            "lam": o.weight.lam,
            "prune": o.prune,
            "key_nodes": o.key_nodes,
            "corner_cutting": o.corner_cutting,
            "clearance": o.clearance,
            "inflation": o.inflation.weight,
            "inflation_decay": o.inflation.decay,
            "inflation_radius": o.inflation.radius,
        }


@dataclass(frozen=True)
class AStarStudy:
    """A validated ``[astar]`` table."""

    variants: tuple[AStarVariant, ...]
    movingai: ScenSuite | None = None
    random: RandomMaps | None = None
    barn: BarnMaps | None = None

    def to_dict(self) -> dict:
        return {
            "movingai": None if self.movingai is None else self.movingai.__dict__,
            "random": None if self.random is None else self.random.__dict__,
            "barn": None if self.barn is None else self.barn.__dict__,
            "variants": [v.to_dict() for v in self.variants],
        }


def parse_astar(ctx: Validator, t, base_dir=None) -> AStarStudy:
    """Validate an ``[astar]`` table (``base_dir``: what paths are relative to)."""
    ctx.table(t, "astar", ("movingai", "random", "barn", "variants"))
    base = Path(base_dir) if base_dir is not None else Path(".")
    movingai = _movingai(ctx, t["movingai"], base) if "movingai" in t else None
    random = _random(ctx, t["random"]) if "random" in t else None
    barn_maps = _barn(ctx, t["barn"], base) if "barn" in t else None
    if movingai is None and random is None and barn_maps is None:
        raise ScenarioError(
            f"{ctx.source}: [astar] needs an [astar.movingai], [astar.random] or "
            "[astar.barn] table"
        )
    variants = _variants(ctx, t.get("variants"))
    return AStarStudy(variants, movingai, random, barn_maps)


def _movingai(ctx: Validator, t, base: Path) -> ScenSuite:
    where = "astar.movingai"
    ctx.table(t, where, ("scen", "problems"))
    refs = t.get("scen")
    if (
        not isinstance(refs, list)
        or not refs
        or not all(isinstance(r, str) for r in refs)
    ):
        ctx.fail(f"{where}.scen", refs, "must be a non-empty list of .scen files")
    files, maps = [], []
    for i, ref in enumerate(refs):
        path = Path(ref) if Path(ref).is_absolute() else base / ref
        try:
            problems = scen.read_scen(path)
            if not problems:
                raise MapFormatError("no problems in the file")
            map_file = scen.resolve_scen_map(path, problems[0])
            load_map(map_file)  # read here, not first in a worker of the sweep
            maps.append(str(map_file))
        except (OSError, MapFormatError) as exc:
            ctx.fail(f"{where}.scen[{i}]", ref, str(exc))
        files.append(str(path))
    problems = ctx.integer(t, f"{where}.problems", None, lo=1, hi=MAX_QUERIES)
    return ScenSuite(tuple(files), tuple(maps), tuple(refs), problems)


def _random(ctx: Validator, t) -> RandomMaps:
    where = "astar.random"
    ctx.table(t, where, ("n", "rows", "cols", "density", "seed", "queries"))
    n = ctx.integer(t, f"{where}.n", None, 1, True, hi=MAX_QUERIES)
    rows = ctx.integer(t, f"{where}.rows", 64, lo=2, hi=4096)
    cols = ctx.integer(t, f"{where}.cols", rows, lo=2, hi=4096)
    dens = t.get("density", 0.2)
    values = dens if isinstance(dens, list) else [dens]
    if not values:
        ctx.fail(f"{where}.density", dens, "must not be empty")
    within = Range(0.0, 0.9)
    for i, v in enumerate(values):
        key = f"{where}.density[{i}]" if isinstance(dens, list) else f"{where}.density"
        if isinstance(v, bool) or not isinstance(v, int | float) or v not in within:
            ctx.fail(key, v, within.describe())
    densities = tuple(float(v) for v in values)
    return RandomMaps(
        n=n,
        rows=rows,
        cols=cols,
        densities=densities,
        seed=ctx.integer(t, f"{where}.seed", 0, lo=0, hi=2**63 - 1),
        queries=ctx.integer(t, f"{where}.queries", 10, lo=1, hi=MAX_QUERIES),
    )


def _barn(ctx: Validator, t, base: Path) -> BarnMaps:
    ctx.table(t, "astar.barn", ("data", "worlds"))
    path, picked = barn_worlds(ctx, t, "astar.barn", base)
    return BarnMaps(str(path), picked)


def barn_worlds(ctx: Validator, t: dict, where: str, base: Path):
    """``(folder, worlds)`` of a BARN table's ``data`` (BARN's folder, relative to
    ``base``) and ``worlds`` (``"start:stop[:step]"`` or a list; default all), as
    ``[astar.barn]`` and the studies' ``[suite.barn]`` take them."""
    folder = t.get("data")
    if not isinstance(folder, str) or not folder:
        ctx.fail(f"{where}.data", folder, "must be the path of BARN's folder")
    path = Path(folder) if Path(folder).is_absolute() else base / folder
    try:
        n = barn.load_barn(path).n_worlds
    except ValueError as exc:
        ctx.fail(f"{where}.data", folder, str(exc))
    worlds = t.get("worlds", f"0:{n}:1")
    picked = None
    if isinstance(worlds, str):
        try:
            ints = [int(p) for p in worlds.split(":")]
            if len(ints) in (2, 3):
                picked = tuple(range(*ints))
        except ValueError:
            pass
    elif isinstance(worlds, list) and all(
        isinstance(w, int) and not isinstance(w, bool) for w in worlds
    ):
        picked = tuple(worlds)
    if picked is None:
        ctx.fail(f"{where}.worlds", worlds, "must be start:stop[:step] or a list")
    if not picked or any(not 0 <= w < n for w in picked):
        ctx.fail(f"{where}.worlds", worlds, f"must pick worlds in [0, {n})")
    return path, picked


def _variants(ctx: Validator, items) -> tuple[AStarVariant, ...]:
    if not isinstance(items, list) or not items:
        ctx.fail("astar.variants", items, "must be a non-empty array of tables")
    out, names = [], set()
    for i, t in enumerate(items):
        where = f"astar.variants[{i}]"
        ctx.table(t, where, ("name", "kind", *VARIANT_KEYS))
        kind = t.get("kind")
        if kind not in _KINDS:
            ctx.fail(f"{where}.kind", kind, f"must be one of {_KINDS}")
        name = t.get("name", kind)
        if not isinstance(name, str) or not name:
            ctx.fail(f"{where}.name", name, "must be a non-empty string")
        crossed = [k for k in VARIANT_KEYS if isinstance(t.get(k), list)]
        for k in crossed:
            if not t[k]:
                ctx.fail(f"{where}.{k}", t[k], "must not be empty")
        for combo in itertools.product(*(t[k] for k in crossed)):
            values = {**t, **dict(zip(crossed, combo, strict=True))}
            label = name
            if crossed:
                label += (
                    "["
                    + ",".join(
                        f"{k}={_show(v)}" for k, v in zip(crossed, combo, strict=True)
                    )
                    + "]"
                )
            if label in names:
                ctx.fail(f"{where}.name", label, "is used twice (names label rows)")
            names.add(label)
            out.append(AStarVariant(label, kind, _options(ctx, values, where, kind)))
    return tuple(out)


def _show(v) -> str:
    """A crossed value in a variant's name: ``true``, ``0.5``, ``exp``."""
    if isinstance(v, bool):
        return str(v).lower()
    return f"{v:g}" if isinstance(v, int | float) else str(v)


def _options(ctx: Validator, t: dict, where: str, kind: str) -> AStarOptions:
    base = AStarOptions.improved() if kind == "improved" else AStarOptions()
    for key in ("prune", "key_nodes", "corner_cutting"):
        if key in t and not isinstance(t[key], bool):
            ctx.fail(f"{where}.{key}", t[key], "must be true or false")
    family = t.get("weight", base.weight.kind)
    if family not in WEIGHT_KINDS:
        ctx.fail(f"{where}.weight", family, f"must be one of {WEIGHT_KINDS}")
    lam = ctx.number(t, where, "lam", base.weight.lam, _LAM)
    inflation = Inflation(
        weight=ctx.number(t, where, "inflation", 0.0, Range(0.0, 1000.0)),
        decay=ctx.number(t, where, "inflation_decay", 3.0, Range(0.0, 1000.0)),
        radius=ctx.number(t, where, "inflation_radius", 1.0, _METRES),
    )
    return replace(
        base,
        prune=t.get("prune", base.prune),
        key_nodes=t.get("key_nodes", base.key_nodes),
        corner_cutting=t.get("corner_cutting", base.corner_cutting),
        weight=HeuristicWeight(family, lam),
        clearance=ctx.number(t, where, "clearance", 0.0, Range(0.0, 100.0)),
        inflation=inflation,
    )
