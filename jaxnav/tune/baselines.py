"""What a user would otherwise try, at the same budget: a grid, random search,
CMA-ES (the ``cma`` package) and Optuna's TPE.

Every method proposes weight settings in the box ``[low, high]^4`` (log-uniform:
the DWA's choice depends on the weights' ratios only), scores each with ``score``
(:func:`jaxnav.tune.evaluation.hard_eval` on the training suite and
:func:`~jaxnav.tune.evaluation.objective`, batched: a population is one flat batch of
candidates x missions) and stops before the robot-steps it has spent would pass
``budget``. A candidate's cost is known only once it has run, so each method
estimates it from ``cost_hint`` (robot-steps of one candidate on the suite) and
updates the estimate from what it has measured.

``cma`` and ``optuna`` are optional (the ``tune`` extra): without them
:func:`run_baseline` returns ``None`` for that method and says why.
"""

from __future__ import annotations

import importlib.util
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "METHODS",
    "Trial",
    "BaselineResult",
    "available",
    "run_baseline",
    "grid_points",
]

METHODS = ("grid", "random", "cmaes", "optuna")
_NEEDS = {"cmaes": "cma", "optuna": "optuna"}


@dataclass(frozen=True)
class Trial:
    weights: tuple  # 4 floats
    objective: float
    robot_steps: int
    summary: dict


@dataclass
class BaselineResult:
    method: str
    trials: list = field(default_factory=list)
    robot_steps: int = 0
    note: str = ""

    @property
    def best(self) -> Trial | None:
        if not self.trials:
            return None
        return max(self.trials, key=lambda t: t.objective)  # first on ties


def available(method: str) -> str | None:
    """``None`` when ``method`` can run, else why not."""
    mod = _NEEDS.get(method)
    if mod and importlib.util.find_spec(mod) is None:
        return f"{mod} is not installed (pip install 'jaxnav[tune]')"
    return None


def grid_points(n: int, low: float, high: float) -> np.ndarray:
    """f[n^4, 4]: the full grid of ``n`` log-spaced values per weight."""
    axis = np.geomspace(low, high, n) if n > 1 else np.array([np.sqrt(low * high)])
    return np.array(list(itertools.product(axis, repeat=4)))


class _Runner:
    """Scores batches within the budget and keeps the trials."""

    def __init__(self, method, score, budget, cost_hint):
        self.res = BaselineResult(method)
        self.score, self.budget = score, budget
        self.cost = float(cost_hint)

    def room(self) -> int:
        """How many more candidates fit the budget by the current estimate."""
        left = self.budget - self.res.robot_steps
        return max(int(left // max(self.cost, 1.0)), 0)

    def run(self, batch) -> list[Trial]:
        batch = np.asarray(batch, np.float64)[: self.room()]
        if not len(batch):
            return []
        out = [
            Trial(tuple(map(float, w)), float(obj), int(steps), summ)
            for w, (obj, steps, summ) in zip(batch, self.score(batch), strict=True)
        ]
        self.res.trials += out
        self.res.robot_steps += sum(t.robot_steps for t in out)
        self.cost = self.res.robot_steps / len(self.res.trials)
        return out


def _grid(r: _Runner, low, high, seed, batch):
    n = 1
    while (n + 1) ** 4 <= r.room():
        n += 1
    pts = grid_points(n, low, high)
    r.res.note = f"{n} values per weight ({len(pts)} points)"
    order = np.random.default_rng([seed, 3]).permutation(len(pts))
    for lo in range(0, len(pts), batch):
        if not r.run(pts[order[lo : lo + batch]]):
            break


def _random(r: _Runner, low, high, seed, batch):
    rng = np.random.default_rng([seed, 4])
    while r.room():
        r.run(np.exp(rng.uniform(np.log(low), np.log(high), (batch, 4))))


def _cmaes(r: _Runner, low, high, seed, batch, x0):
    import cma

    lo, hi = np.log10(low), np.log10(high)
    start = np.clip(np.log10(np.asarray(x0, float)), lo, hi)
    es = cma.CMAEvolutionStrategy(
        start,
        0.3 * (hi - lo),
        {"bounds": [lo, hi], "seed": seed + 1, "verbose": -9, "popsize": batch},
    )
    while r.room() >= batch and not es.stop():
        xs = es.ask()
        done = r.run(10.0 ** np.asarray(xs))
        es.tell(xs, [-t.objective for t in done])  # cma minimises


def _optuna(r: _Runner, low, high, seed, batch):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, constant_liar=True)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    names = ("heading", "velocity", "clearance", "smooth")
    while r.room():
        k = min(batch, r.room())
        trials = [study.ask() for _ in range(k)]
        xs = [[t.suggest_float(n, low, high, log=True) for n in names] for t in trials]
        done = r.run(xs)
        for t, d in zip(trials, done, strict=False):
            study.tell(t, d.objective)


def run_baseline(
    method: str,
    score: Callable,
    budget: int,
    cost_hint: float,
    low: float = 0.01,
    high: float = 1.0,
    seed: int = 0,
    batch: int = 8,
    x0=(0.4, 0.1, 0.5, 0.2),
) -> BaselineResult | None:
    """Run one black-box method within ``budget`` robot-steps.

    Args:
        method: one of :data:`METHODS`.
        score: ``score(weights f[K, 4]) -> [(objective, robot_steps, summary)]``
            (higher objective is better).
        budget: robot-steps the method may spend.
        cost_hint: robot-steps one candidate is expected to cost.
        low, high: the search box of every weight (log-uniform).
        seed: the method's seed.
        batch: candidates per batched call (CMA-ES: the population size).
        x0: CMA-ES's start (the paper's weights).

    Returns:
        The :class:`BaselineResult`, or ``None`` when the method's package is
        missing (:func:`available`).
    """
    if method not in METHODS:
        raise ValueError(f"baseline must be one of {METHODS}, got {method!r}")
    if available(method) is not None:
        return None
    r = _Runner(method, score, budget, cost_hint)
    if method == "grid":
        _grid(r, low, high, seed, batch)
    elif method == "random":
        _random(r, low, high, seed, batch)
    elif method == "cmaes":
        _cmaes(r, low, high, seed, batch, x0)
    else:
        _optuna(r, low, high, seed, batch)
    return r.res
