"""Study files: a weight / planner sweep over a scenario suite (TOML -> :class:`Study`).

A study file names the scenarios, the global-planner variants and the DWA weight
settings to cross; :func:`jaxnav.experiments.sweep.run_study` runs every combination
as one mission. Every key is optional except ``suite.scenarios`` or ``suite.random``::

    [study]
    chunk = 64              # missions per compiled call and per saved part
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

    [[planners]]            # global-planner variants (default: each scenario's own)
    name = "trad"           # column value in the results (default: kind)
    kind = "traditional"    # traditional | improved | none (straight to the goal)
    [[planners]]
    name = "improved-lin2"
    kind = "improved"
    weight = "linear"       # the K heuristic w(K): none | constant | exp | linear
    lam = 2.0               # its parameter (default 1; exp with lam = 1 is the paper)
    prune = true            # 5-of-8 direction pruning (default true)
    key_nodes = true        # line-of-sight key nodes (default true)

    [weights]               # crossed (Cartesian product); a number = one value;
    heading = [0.2, 0.4]    #   a missing term takes the paper's value
    velocity = 0.1
    clearance = [0.3, 0.5]
    smooth = [0.0, 0.1, 0.2]

Errors are :class:`~jaxnav.experiments.config.ScenarioError` naming the file, the
key (``planners[1].lam``, ``weights.smooth[2]``) and the value. Parsing imports no
jax; the scenarios themselves are loaded and validated by
:mod:`jaxnav.experiments.scenario`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

from jaxnav import presets
from jaxnav.experiments.config import (
    MAX_RANDOM,
    MAX_STEPS,
    Range,
    ScenarioError,
    Validator,
    read_toml,
)
from jaxnav.experiments.scenario import WEIGHT_FIELDS, Scenario, load_scenario
from jaxnav.planning.astar import WEIGHT_KINDS, AStarOptions, HeuristicWeight
from jaxnav.planning.route import PLANNER_KINDS

__all__ = ["PlannerVariant", "RandomSuite", "Study", "load_study", "parse_study"]

MAX_CHUNK = 2**20  # missions per compiled call (a sweep runs min(chunk, missions))
MAX_SETTINGS = 100_000  # crossed weight settings
_LAM = Range(-100.0, 100.0)  # the heuristic weight's parameter: exp(lam K) finite
_DT = presets.paper_config().dt  # [s] the random suite's step


@dataclass(frozen=True)
class PlannerVariant:
    """One global planner of the study (see the module docstring)."""

    name: str
    kind: str  # traditional | improved | none
    weight: str = "exp"  # heuristic weight family (improved only)
    lam: float = 1.0
    prune: bool = True
    key_nodes: bool = True

    def options(self) -> AStarOptions | None:
        """The A* options (``None`` for ``kind = "none"``)."""
        if self.kind == "none":
            return None
        if self.kind == "traditional":
            return AStarOptions.traditional()
        return AStarOptions.improved(
            prune=self.prune,
            weight=HeuristicWeight(self.weight, self.lam),
            key_nodes=self.key_nodes,
        )


@dataclass(frozen=True)
class RandomSuite:
    """Seeded random scenarios
    (:func:`jaxnav.experiments.random_suite.study_scenario`)."""

    n: int
    seed: int = 0
    density: float = 0.1
    max_time: float = 120.0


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

    def to_dict(self) -> dict:
        """The resolved study as plain data (recorded with the results)."""
        return {
            "source": self.source,
            "chunk": self.chunk,
            "max_steps": self.max_steps,
            "scenarios": [s.to_dict() for s in self.scenarios],
            "scenario_refs": list(self.scenario_refs),
            "random": None if self.random is None else self.random.__dict__.copy(),
            "planners": None
            if self.planners is None
            else [p.__dict__.copy() for p in self.planners],
            "weights": [dict(zip(WEIGHT_FIELDS, w, strict=True)) for w in self.weights],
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
    ctx.table(data, "", ("study", "suite", "planners", "weights"))
    study_t = ctx.section(data, "study")
    ctx.table(study_t, "study", ("chunk", "max_steps"))
    chunk = ctx.integer(study_t, "study.chunk", 64, lo=1, hi=MAX_CHUNK)
    max_steps = ctx.integer(study_t, "study.max_steps", None, lo=1, hi=MAX_STEPS)

    suite_t = ctx.section(data, "suite", required=True)
    ctx.table(suite_t, "suite", ("scenarios", "random"))
    refs = suite_t.get("scenarios", [])
    if not isinstance(refs, list) or not all(isinstance(r, str) for r in refs):
        ctx.fail("suite.scenarios", refs, "must be a list of names or file paths")
    base = Path(base_dir) if base_dir is not None else Path(".")
    scenarios = []
    for i, ref in enumerate(refs):
        file = base / ref
        try:
            scenarios.append(load_scenario(file if file.is_file() else ref))
        except ScenarioError as exc:
            raise ScenarioError(
                f"{source}: suite.scenarios[{i}] = {ref!r}: {exc}"
            ) from None
    random = None
    if "random" in suite_t:
        rt = suite_t["random"]
        ctx.table(rt, "suite.random", ("n", "seed", "density", "max_time"))
        random = RandomSuite(
            n=ctx.integer(rt, "suite.random.n", None, 1, True, hi=MAX_RANDOM),
            seed=ctx.integer(rt, "suite.random.seed", 0, lo=0, hi=2**63 - 1),
            density=ctx.number(
                rt, "suite.random", "density", 0.1, Range(0.0, 0.5, hi_open=True)
            ),
            max_time=ctx.number(
                rt, "suite.random", "max_time", 120.0, Range(_DT, MAX_STEPS * _DT)
            ),
        )
    if not scenarios and random is None:
        raise ScenarioError(
            f"{source}: [suite] needs scenarios = [...] or a [suite.random] table"
        )
    return Study(
        source=source,
        text=text,
        chunk=chunk,
        max_steps=max_steps,
        scenarios=tuple(scenarios),
        scenario_refs=tuple(refs),
        random=random,
        planners=_planners(ctx, data.get("planners")),
        weights=_weights(ctx, ctx.section(data, "weights")),
    )


def _planners(ctx: Validator, items):
    if items is None:
        return None
    if not isinstance(items, list) or not items:
        ctx.fail("planners", items, "must be a non-empty array of [[planners]] tables")
    out, names = [], set()
    keys = ("name", "kind", "weight", "lam", "prune", "key_nodes")
    for i, t in enumerate(items):
        where = f"planners[{i}]"
        ctx.table(t, where, keys)
        kind = t.get("kind")
        if kind not in PLANNER_KINDS:
            ctx.fail(f"{where}.kind", kind, f"must be one of {PLANNER_KINDS}")
        name = t.get("name", kind)
        if not isinstance(name, str) or not name:
            ctx.fail(f"{where}.name", name, "must be a non-empty string")
        if name in names:
            ctx.fail(f"{where}.name", name, "is used twice (names label the results)")
        names.add(name)
        weight = t.get("weight", "exp")
        if weight not in WEIGHT_KINDS:
            ctx.fail(f"{where}.weight", weight, f"must be one of {WEIGHT_KINDS}")
        lam = ctx.number(t, where, "lam", 1.0, _LAM)
        flags = {}
        for k in ("prune", "key_nodes"):
            flags[k] = t.get(k, True)
            if not isinstance(flags[k], bool):
                ctx.fail(f"{where}.{k}", flags[k], "must be true or false")
        out.append(PlannerVariant(name, kind, weight, lam, **flags))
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
            if not (x >= 0 and math.isfinite(x)):
                ctx.fail(key, x, "must be finite and >= 0")
        axes.append([float(x) for x in values])
    n = math.prod(len(a) for a in axes)
    if n > MAX_SETTINGS:
        sizes = " x ".join(str(len(a)) for a in axes)
        raise ScenarioError(
            f"{ctx.source}: [weights]: {sizes} = {n:,} crossed settings, more than "
            f"the {MAX_SETTINGS:,} a study may have"
        )
    return tuple(itertools.product(*axes))
