"""Study files: a weight / planner sweep over a scenario suite (TOML -> :class:`Study`).

A study file names the scenarios, the global-planner variants and the DWA weight
settings to cross; :func:`jaxnav.experiments.sweep.run_study` runs every combination
as one mission. Every key is optional except ``suite.scenarios`` or ``suite.random``::

    [study]
    chunk = 64              # missions per saved part (on CPU run in calls of at
                            #   most 128 per device; elsewhere one call)
    max_steps = 1200        # scan steps per mission (default: the longest
                            #   scenario's max_time / dt)

    [suite]
    scenarios = ["fig7", "rooms/a.toml"]  # built-in names or TOML files (relative to
                                          #   the study file)
    [suite.random]          # seeded random scenarios (jaxnav.experiments.random_suite)
    n = 20                  # how many
    seed = 0                # first seed tried
    density = 0.1           # obstacle fraction of the 30 x 30 maps
    max_time = 120.0        # [s] mission time limit
    map = "known"           # "sensed": the robot knows only what its lidar sees
    [suite.random.sensor]   #   (the [sensor] table of scenario files)
    fov = 6.283185
    [suite.barn]            # BARN's worlds (jaxnav.maps.barn), the jackal robot,
    data = "../barn"        #   BARN's start, goal, 1 m goal radius and 100 s limit
    worlds = "0:300:6"      # start:stop:step, or a list of world numbers
    radius = 0.2            # [m] the robot disc (default: the jackal preset's)
    safety = 0.1            # [m]
    preset = "jackal"       # or "jackal_fast" (v <= 2 m/s)
    map = "known"           # or "sensed", with a [suite.barn.sensor] table

    [[planners]]            # planner variants (default: each scenario's own)
    name = "trad"           # column value in the results (default: kind)
    kind = "traditional"    # traditional | improved | none (straight to the goal)
    [[planners]]
    name = "improved-lin2"
    kind = "improved"
    weight = "linear"       # the K heuristic w(K): none | constant | exp | linear
    lam = 2.0               # its parameter (default 1; exp with lam = 1 is the paper)
    prune = true            # 5-of-8 direction pruning (default true)
    key_nodes = true        # line-of-sight key nodes (default true)
    [[planners]]
    name = "paper"
    kind = "improved"
    paper = true            # every planning aid off; any [planner] aid key of the
                            #   scenario files (cspace, guidance, replan, ...) may
                            #   be set per variant (jaxnav.mission.planner.Planner);
                            #   a variant without a map key keeps each scenario's

    [weights]               # crossed (Cartesian product); a number = one value;
    heading = [0.2, 0.4]    #   a missing term takes the paper's value
    velocity = 0.1
    clearance = [0.3, 0.5]
    smooth = [0.0, 0.1, 0.2]

A study with an ``[astar]`` table instead crosses map suites (MovingAI ``.scen``
problems, random maps, BARN) with A* variants and plans queries, not missions
(:mod:`jaxnav.experiments.astar_study`, :mod:`jaxnav.experiments.astar_sweep`).

Bounds: ``chunk`` <= 2^20 (a sweep runs ``min(chunk, missions)``), ``max_steps`` <=
10^6, ``suite.random.n`` <= 100,000, ``|lam|`` <= 100, weights in [0, 10^6], at most
100,000 crossed weight settings. Errors are
:class:`~jaxnav.experiments.config.ScenarioError` naming the file, the key
(``planners[1].lam``, ``weights.smooth[2]``) and the value. Parsing imports no jax;
the scenarios themselves are loaded and validated by
:mod:`jaxnav.experiments.scenario`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path

from jaxnav import presets
from jaxnav.experiments.astar_study import AStarStudy, barn_worlds, parse_astar
from jaxnav.experiments.config import (
    MAX_RANDOM,
    MAX_STEPS,
    Range,
    ScenarioError,
    Validator,
    read_toml,
)
from jaxnav.experiments.scenario import (
    AID_KEYS,
    WEIGHT_FIELDS,
    WEIGHT_RANGE,
    Scenario,
    SensorSpec,
    load_scenario,
    parse_planner,
    parse_sensor,
)
from jaxnav.maps import barn
from jaxnav.mission.planner import KNOWLEDGE, Planner
from jaxnav.planning.astar import WEIGHT_KINDS
from jaxnav.planning.route import PLANNER_KINDS

__all__ = [
    "PlannerVariant",
    "RandomSuite",
    "BarnSuite",
    "Study",
    "load_study",
    "parse_study",
    "parse_suite",
]

MAX_CHUNK = 2**20  # missions per saved part (a sweep runs min(chunk, missions))
MAX_SETTINGS = 100_000  # crossed weight settings
_LAM = Range(-100.0, 100.0)  # the heuristic weight's parameter: exp(lam K) finite
_DT = presets.paper_config().dt  # [s] the random suite's step


@dataclass(frozen=True)
class PlannerVariant:
    """One planner of the study: a name (labels the results) and a
    :class:`~jaxnav.mission.planner.Planner`; ``own_map``: the variant sets no
    ``map`` key and keeps each scenario's knowledge mode (:meth:`for_case`)."""

    name: str
    planner: Planner
    own_map: bool = False

    @property
    def kind(self) -> str:
        return self.planner.kind

    def for_case(self, case_planner: Planner) -> Planner:
        """The planner this variant runs a scenario with."""
        if self.own_map:
            return replace(self.planner, map=case_planner.map)
        return self.planner

    def to_dict(self) -> dict:
        return {"name": self.name, **self.planner.to_dict()}


@dataclass(frozen=True)
class RandomSuite:
    """Seeded random scenarios
    (:func:`jaxnav.experiments.random_suite.study_scenario`)."""

    n: int
    seed: int = 0
    density: float = 0.1
    max_time: float = 120.0
    map: str = "known"  # KNOWLEDGE
    sensor: SensorSpec = SensorSpec()

    def to_dict(self) -> dict:
        return _suite_dict(self, ("map", "sensor"))


def _suite_dict(suite, new: tuple[str, ...]) -> dict:
    """A suite as plain data. The keys in ``new`` came with the sensing modes: at
    their defaults (a known map) they are left out, so a study's record and its
    fingerprint are what they were before them."""
    out = {k: v for k, v in suite.__dict__.items() if k not in new}
    if suite.map != "known":
        out.update({k: getattr(suite, k) for k in new})
        out["sensor"] = suite.sensor.to_dict()
    elif getattr(suite, "preset", "jackal") != "jackal":
        out["preset"] = suite.preset
    return out


@dataclass(frozen=True)
class BarnSuite:
    """BARN's worlds as a suite (:mod:`jaxnav.maps.barn`; the jackal robot)."""

    data: str  # the folder, as resolved
    worlds: tuple[int, ...]
    radius: float = barn.ROBOT_RADIUS  # [m]
    safety: float = barn.ROBOT_SAFETY  # [m]
    preset: str = "jackal"  # BARN_PRESETS
    map: str = "known"  # KNOWLEDGE
    sensor: SensorSpec = SensorSpec()

    def to_dict(self) -> dict:
        return _suite_dict(self, ("preset", "map", "sensor"))


@dataclass(frozen=True, eq=False)
class Study:
    """A validated study. ``weights`` is the crossed list of weight settings."""

    source: str
    text: str  # the file as read (recorded with the results)
    chunk: int
    max_steps: int | None
    scenarios: tuple[Scenario, ...]
    scenario_refs: tuple[str, ...]  # as written in the file
    random: RandomSuite | None
    planners: tuple[PlannerVariant, ...] | None  # None: each scenario's own planner
    weights: tuple[tuple[float, float, float, float], ...]  # WEIGHT_FIELDS order
    barn: BarnSuite | None = None
    astar: AStarStudy | None = None  # an A* variant sweep ([astar]; no missions)

    def to_dict(self) -> dict:
        """The resolved study as plain data (recorded with the results)."""
        return {
            "source": self.source,
            "chunk": self.chunk,
            "max_steps": self.max_steps,
            "scenarios": [s.to_dict() for s in self.scenarios],
            "scenario_refs": list(self.scenario_refs),
            "random": None if self.random is None else self.random.to_dict(),
            "barn": None if self.barn is None else self.barn.to_dict(),
            "planners": None
            if self.planners is None
            else [p.to_dict() for p in self.planners],
            "weights": [dict(zip(WEIGHT_FIELDS, w, strict=True)) for w in self.weights],
            **({} if self.astar is None else {"astar": self.astar.to_dict()}),
        }


def load_study(path) -> Study:
    """Read and validate a study TOML file (scenario paths relative to it)."""
    path = Path(path)
    text, data = read_toml(path, "study")
    return parse_study(data, source=str(path), base_dir=path.parent, text=text)


def parse_study(data: dict, source: str = "<dict>", base_dir=None, text="") -> Study:
    """Validate a study given as a dict (the parsed TOML).

    Args:
        data: the parsed TOML table.
        source: name used in error messages (the file path).
        base_dir: directory scenario files are relative to (default: current).
        text: the file's text, kept for the record.
    """
    ctx = Validator(source)
    ctx.table(data, "", ("study", "suite", "planners", "weights", "astar"))
    study_t = ctx.section(data, "study")
    ctx.table(study_t, "study", ("chunk", "max_steps"))
    chunk = ctx.integer(study_t, "study.chunk", 64, lo=1, hi=MAX_CHUNK)
    max_steps = ctx.integer(study_t, "study.max_steps", None, lo=1, hi=MAX_STEPS)

    if "astar" in data:  # an A* variant sweep (jaxnav.experiments.astar_study)
        return _astar_study(ctx, data, study_t, source, base_dir, text, chunk)
    suite_t = ctx.section(data, "suite", required=True)
    scenarios, refs, random, barn_suite = parse_suite(ctx, suite_t, "suite", base_dir)
    return Study(
        source=source,
        text=text,
        chunk=chunk,
        max_steps=max_steps,
        scenarios=tuple(scenarios),
        scenario_refs=tuple(refs),
        random=random,
        barn=barn_suite,
        planners=_planners(ctx, data.get("planners")),
        weights=_weights(ctx, ctx.section(data, "weights")),
    )


def _astar_study(ctx, data, study_t, source, base_dir, text, chunk) -> Study:
    for key in ("suite", "planners", "weights"):
        if key in data:
            ctx.fail(key, data[key], "an [astar] study plans queries: no missions")
    if "max_steps" in study_t:
        ctx.fail("study.max_steps", study_t["max_steps"], "not used by [astar]")
    astar = parse_astar(ctx, data["astar"], base_dir)
    return Study(source, text, chunk, None, (), (), None, None, (), astar=astar)


def parse_suite(ctx: Validator, t: dict, where: str, base_dir=None):
    """``(scenarios, refs, random, barn)`` of a ``[suite]``-like table (``where``
    names it in errors): scenario files, ``random`` and ``barn`` suites."""
    ctx.table(t, where, ("scenarios", "random", "barn"))
    refs = t.get("scenarios", [])
    if not isinstance(refs, list) or not all(isinstance(r, str) for r in refs):
        ctx.fail(f"{where}.scenarios", refs, "must be a list of names or file paths")
    base = Path(base_dir) if base_dir is not None else Path(".")
    scenarios = []
    for i, ref in enumerate(refs):
        file = base / ref
        try:
            scenarios.append(load_scenario(file if file.is_file() else ref))
        except ScenarioError as exc:
            raise ScenarioError(
                f"{ctx.source}: {where}.scenarios[{i}] = {ref!r}: {exc}"
            ) from None
    random = None
    if "random" in t:
        rt, w = t["random"], f"{where}.random"
        ctx.table(rt, w, ("n", "seed", "density", "max_time", "map", "sensor"))
        random = RandomSuite(
            n=ctx.integer(rt, f"{w}.n", None, 1, True, hi=MAX_RANDOM),
            seed=ctx.integer(rt, f"{w}.seed", 0, lo=0, hi=2**63 - 1),
            density=ctx.number(rt, w, "density", 0.1, Range(0.0, 0.5, hi_open=True)),
            max_time=ctx.number(rt, w, "max_time", 120.0, Range(_DT, MAX_STEPS * _DT)),
            map=_knowledge(ctx, rt, w),
            sensor=parse_sensor(ctx, rt.get("sensor", {}), f"{w}.sensor", _DT),
        )
    barn_suite = _barn(ctx, t["barn"], f"{where}.barn", base) if "barn" in t else None
    if not scenarios and random is None and barn_suite is None:
        raise ScenarioError(
            f"{ctx.source}: [{where}] needs scenarios = [...], a [{where}.random] or "
            f"a [{where}.barn] table"
        )
    return tuple(scenarios), tuple(refs), random, barn_suite


BARN_PRESETS = ("jackal", "jackal_fast")  # [suite.barn] preset: BARN's robot


def _knowledge(ctx: Validator, t: dict, where: str) -> str:
    value = t.get("map", "known")
    if value not in KNOWLEDGE:
        ctx.fail(f"{where}.map", value, f"must be one of {KNOWLEDGE}")
    return value


def _barn(ctx: Validator, t, where: str, base: Path) -> BarnSuite:
    ctx.table(t, where, ("data", "worlds", "radius", "safety", "preset", "map",
                         "sensor"))  # fmt: skip
    path, picked = barn_worlds(ctx, t, where, base)
    size = Range(0.0, 10.0, lo_open=True)
    robot = t.get("preset", "jackal")
    if robot not in BARN_PRESETS:
        ctx.fail(f"{where}.preset", robot, f"must be one of {BARN_PRESETS}")
    return BarnSuite(
        data=str(path),
        worlds=picked,
        radius=ctx.number(t, where, "radius", barn.ROBOT_RADIUS, size),
        safety=ctx.number(t, where, "safety", barn.ROBOT_SAFETY, Range(0.0, 10.0)),
        preset=robot,
        map=_knowledge(ctx, t, where),
        sensor=parse_sensor(ctx, t.get("sensor", {}), f"{where}.sensor", _DT),
    )


def _planners(ctx: Validator, items):
    if items is None:
        return None
    if not isinstance(items, list) or not items:
        ctx.fail("planners", items, "must be a non-empty array of [[planners]] tables")
    out, names = [], set()
    for i, t in enumerate(items):
        where = f"planners[{i}]"
        ctx.table(t, where, ("name", "kind", *AID_KEYS))
        kind = t.get("kind")
        if kind not in PLANNER_KINDS:
            ctx.fail(f"{where}.kind", kind, f"must be one of {PLANNER_KINDS}")
        name = t.get("name", kind)
        if not isinstance(name, str) or not name:
            ctx.fail(f"{where}.name", name, "must be a non-empty string")
        if name in names:
            ctx.fail(f"{where}.name", name, "is used twice (names label the results)")
        names.add(name)
        if t.get("weight", "exp") not in WEIGHT_KINDS:
            ctx.fail(f"{where}.weight", t["weight"], f"must be one of {WEIGHT_KINDS}")
        ctx.number(t, where, "lam", 1.0, _LAM)  # range checked with its key
        aid_t = {k: v for k, v in t.items() if k not in ("name", "kind")}
        planner = parse_planner(ctx, aid_t, where, kind)
        out.append(PlannerVariant(name, planner, own_map="map" not in t))
    return tuple(out)


def _weights(ctx: Validator, t: dict):
    ctx.table(t, "weights", WEIGHT_FIELDS)
    paper = presets.paper_weights()
    axes = []
    for f in WEIGHT_FIELDS:
        v = t.get(f, float(getattr(paper, f)))
        values = v if isinstance(v, list) else [v]
        if not values:
            ctx.fail(f"weights.{f}", v, "must not be empty")
        for i, x in enumerate(values):
            key = f"weights.{f}[{i}]" if isinstance(v, list) else f"weights.{f}"
            if isinstance(x, bool) or not isinstance(x, int | float):
                ctx.fail(key, x, "must be a number")
            if x not in WEIGHT_RANGE:
                ctx.fail(key, x, WEIGHT_RANGE.describe())
        axes.append([float(x) for x in values])
    n = math.prod(len(a) for a in axes)
    if n > MAX_SETTINGS:
        sizes = " x ".join(str(len(a)) for a in axes)
        raise ScenarioError(
            f"{ctx.source}: [weights]: {sizes} = {n:,} crossed settings, more than "
            f"the {MAX_SETTINGS:,} a study may have"
        )
    return tuple(itertools.product(*axes))
