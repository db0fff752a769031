"""A tuning study file (``jaxnav tune STUDY.toml``), read and validated; NumPy
only (no jax). The runner is :mod:`jaxnav.experiments.tuning`.

A tuning study is a study file (:mod:`jaxnav.experiments.study`) whose ``[suite]``
is the training suite, plus::

    [suite.barn]          # BARN worlds, as in study files (jaxnav.experiments.study)
    data = "../../shared/data/barn"   # relative to the study file
    worlds = "1:300:12"   # start:stop[:step], or a list of world numbers

    [holdout]             # the same keys as [suite]: scenarios never trained on
    scenarios = []
    [holdout.random]
    n = 100
    seed = 5000
    [holdout.barn]
    data = "../../shared/data/barn"
    worlds = "0:300:3"

    [tune]
    planner = "aids"      # the random and BARN missions' planner: "aids"
                          #   (Planner defaults) or "paper" (every aid off)
    optimizer = "adam"    # an optax optimiser taking a learning rate
                          #   (jaxnav.tune.settings.OPTIMIZERS)
    learning_rate = 0.1
    steps = 20
    batch_size = 8        # training missions per start and step
    starts = 3            # start 0: the paper's weights
    init_box = [0.05, 1.0]  # the other starts: log-uniform draws in [low, high]^4
    seed = 0
    temperature = [1.0, 0.2]   # first and last step
    schedule = "geometric"     # constant | linear | geometric
    param = "log"         # log | softplus
    clip = 1.0            # per-start gradient norm bound (0: none)
    mission_clip = 0.0    # per-mission gradient norm bound before the minibatch
                          #   mean (0: none; jaxnav.tune.search)
    estimator = "soft"    # soft | straight_through (drive the hard DWA, take
                          #   the soft selection's gradient; jaxnav.tune.search)
    checkpoint_every = 5  # steps
    select_every = 6      # also judge each start's weights every 6 steps (0: only
                          #   the final ones); the best on the training suite wins
    exploit = 0.0         # > 0: at each select point, the starts judged below the
                          #   best candidate so far restart from it, each weight
                          #   times exp(exploit * N(0, 1)) (jaxnav.tune.search)
    [tune.loss]           # jaxnav.tune.settings.LossWeights (these defaults)
    arrival = 1.0
    time = 0.0
    final = 1.0
    collision = 1.0
    jerk = 0.0
    margin = 0.1          # [m]
    softness = 0.05       # [m]
    [tune.baselines]
    low = 0.01            # the black-box search box of every weight (log-uniform)
    high = 1.0
    batch = 8             # candidates per batched call (CMA-ES population)
    full_grid = 5         # values per weight of the full grid the budget is compared
                          #   with (5^4 = 625 settings)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jaxnav.experiments.config import Range, Validator, read_toml
from jaxnav.experiments.study import BarnSuite, RandomSuite, parse_suite
from jaxnav.tune.settings import (
    ESTIMATORS,
    OPTIMIZERS,
    PARAMS,
    SCHEDULES,
    LossWeights,
    TuneSettings,
)

__all__ = [
    "Suite",
    "TuneStudy",
    "load_tune_study",
    "parse_tune_study",
]

_TUNE_KEYS = (
    "planner",
    "optimizer",
    "learning_rate",
    "steps",
    "batch_size",
    "starts",
    "init_box",
    "seed",
    "temperature",
    "schedule",
    "param",
    "clip",
    "mission_clip",
    "estimator",
    "checkpoint_every",
    "select_every",
    "exploit",
    "loss",
    "baselines",
)
_LOSS_KEYS = ("arrival", "time", "final", "collision", "jerk", "margin", "softness")
_BASE_KEYS = ("low", "high", "batch", "full_grid")


@dataclass(frozen=True, eq=False)
class Suite:
    """A suite of missions: scenario files, seeded random scenarios, BARN worlds."""

    scenarios: tuple  # Scenario
    scenario_refs: tuple
    random: RandomSuite | None
    barn: BarnSuite | None

    def to_dict(self) -> dict:
        return {
            "scenarios": list(self.scenario_refs),
            "random": None if self.random is None else self.random.__dict__.copy(),
            "barn": None
            if self.barn is None
            else {**self.barn.__dict__, "worlds": list(self.barn.worlds)},
        }


@dataclass(frozen=True, eq=False)
class TuneStudy:
    source: str
    text: str
    train: Suite
    holdout: Suite
    planner: str
    settings: TuneSettings
    baselines: dict

    def to_dict(self) -> dict:
        return {
            "train": self.train.to_dict(),
            "holdout": self.holdout.to_dict(),
            "planner": self.planner,
            "tune": self.settings.to_dict(),
            "baselines": dict(self.baselines),
        }


def load_tune_study(path) -> TuneStudy:
    """Read and validate a tuning study (module docstring)."""
    path = Path(path)
    text, data = read_toml(path, "study")
    return parse_tune_study(data, str(path), path.parent, text)


def _suite(ctx, table, where, base) -> Suite:
    scen, refs, rnd, barn_suite = parse_suite(ctx, table, where, base)
    # the loss differentiates the loop through the map it reads: the known one
    sensed = [f"{where}.scenarios[{i}]" for i, s in enumerate(scen)
              if s.planner.map == "sensed"]  # fmt: skip
    sensed += [f"{where}.{k}.map" for k, t in (("random", rnd), ("barn", barn_suite))
               if t is not None and t.map == "sensed"]  # fmt: skip
    if sensed:
        ctx.fail(sensed[0], "sensed", "gradient tuning runs on known maps only "
                 "(map = \"known\"); judge tuned weights on sensed missions with "
                 "jaxnav sweep")  # fmt: skip
    return Suite(tuple(scen), tuple(refs), rnd, barn_suite)


def _is_pair(value, ok) -> bool:
    """Whether ``value`` is a list of two real numbers (not bools), each ``ok``."""
    return (
        isinstance(value, list)
        and len(value) == 2
        and all(
            isinstance(x, int | float) and not isinstance(x, bool) and ok(x)
            for x in value
        )
    )


def parse_tune_study(data: dict, source="<dict>", base_dir=None, text="") -> TuneStudy:
    """Validate a tuning study given as a dict (the parsed TOML)."""
    ctx = Validator(source)
    ctx.table(data, "", ("suite", "holdout", "tune"))
    base = Path(base_dir) if base_dir is not None else Path(".")
    train = _suite(ctx, ctx.section(data, "suite", True), "suite", base)
    hold = _suite(ctx, ctx.section(data, "holdout", True), "holdout", base)
    t = ctx.section(data, "tune")
    ctx.table(t, "tune", _TUNE_KEYS)
    planner = t.get("planner", "aids")
    if planner not in ("aids", "paper"):
        ctx.fail("tune.planner", planner, "must be 'aids' or 'paper'")
    d = TuneSettings()
    pos = Range(0.0, 1e6, lo_open=True)
    name = t.get("optimizer", d.optimizer)
    lr = ctx.number(t, "tune", "learning_rate", d.learning_rate, pos)
    if name not in OPTIMIZERS:
        ctx.fail(
            "tune.optimizer",
            name,
            f"not an optax optimiser taking a learning rate (one of "
            f"{', '.join(OPTIMIZERS)})",
        )
    temps = t.get("temperature", list(d.temperature))
    if isinstance(temps, int | float) and not isinstance(temps, bool):
        temps = [temps, temps]
    if not _is_pair(temps, lambda x: 1e-6 <= x <= 1e6):
        ctx.fail(
            "tune.temperature", temps, "must be [first, last], each in [1e-6, 1e6]"
        )
    box = t.get("init_box", [d.init_low, d.init_high])
    if not (_is_pair(box, lambda x: 0 < x <= 1e6) and box[0] <= box[1]):
        ctx.fail(
            "tune.init_box", box, "must be [low, high] with 0 < low <= high <= 1e6"
        )
    for key, choices in (
        ("schedule", SCHEDULES),
        ("param", PARAMS),
        ("estimator", ESTIMATORS),
    ):
        v = t.get(key, getattr(d, key))
        if v not in choices:
            ctx.fail(f"tune.{key}", v, f"must be one of {choices}")
    lt = ctx.section(t, "loss")
    ctx.table(lt, "tune.loss", _LOSS_KEYS)
    dl = LossWeights.default()
    nonneg = Range(0.0, 1e6)
    loss = LossWeights(
        *(
            np.float32(
                ctx.number(
                    lt,
                    "tune.loss",
                    k,
                    float(getattr(dl, k)),
                    pos if k in ("margin", "softness") else nonneg,
                )
            )
            for k in _LOSS_KEYS
        )
    )
    select_every = ctx.integer(t, "tune.select_every", d.select_every, 0, hi=100_000)
    exploit = ctx.number(t, "tune", "exploit", d.exploit, Range(0.0, 10.0))
    if exploit > 0 and select_every <= 0:
        ctx.fail("tune.exploit", exploit, "needs tune.select_every > 0")
    settings = TuneSettings(
        optimizer=name,
        learning_rate=lr,
        steps=ctx.integer(t, "tune.steps", d.steps, 1, hi=100_000),
        batch_size=ctx.integer(t, "tune.batch_size", d.batch_size, 1, hi=100_000),
        starts=ctx.integer(t, "tune.starts", d.starts, 1, hi=1024),
        init_low=float(box[0]),
        init_high=float(box[1]),
        seed=ctx.integer(t, "tune.seed", d.seed, 0, hi=2**63 - 1),
        temperature=(float(temps[0]), float(temps[1])),
        schedule=t.get("schedule", d.schedule),
        param=t.get("param", d.param),
        clip=ctx.number(t, "tune", "clip", d.clip, Range(0.0, 1e6)),
        mission_clip=ctx.number(
            t, "tune", "mission_clip", d.mission_clip, Range(0.0, 1e6)
        ),
        estimator=t.get("estimator", d.estimator),
        checkpoint_every=ctx.integer(
            t, "tune.checkpoint_every", d.checkpoint_every, 1, hi=100_000
        ),
        select_every=select_every,
        exploit=exploit,
        loss=loss,
    )
    bt = ctx.section(t, "baselines")
    ctx.table(bt, "tune.baselines", _BASE_KEYS)
    low = ctx.number(bt, "tune.baselines", "low", 0.01, Range(0.0, 1e6, lo_open=True))
    high = ctx.number(bt, "tune.baselines", "high", 1.0, Range(low, 1e6, lo_open=True))
    baselines = {
        "low": low,
        "high": high,
        "batch": ctx.integer(bt, "tune.baselines.batch", 8, 1, hi=4096),
        "full_grid": ctx.integer(bt, "tune.baselines.full_grid", 5, 2, hi=100),
    }
    return TuneStudy(source, text, train, hold, planner, settings, baselines)
