"""Judging weight settings with the hard DWA: candidates x missions in batched runs.

:func:`hard_eval` runs every candidate weight setting on every mission of a suite
(a list of :class:`~jaxnav.tune.closed_loop.Group`, one per static config), with the
argmax DWA and replanning between chunks, as :func:`jaxnav.batch.simulate_flat`
runs a sweep; a population is one flat batch (candidates x missions), cut into
calls of at most :data:`MAX_BATCH` missions. :func:`summarize` turns the per-mission
outcomes into the numbers the tuners compare: success and collision rates, mean time
to goal and smoothness over the successes, and the scalar :func:`objective`;
:func:`paired` compares two settings mission by mission.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from jaxnav.batch import simulate_flat
from jaxnav.mission.replan import Replanner
from jaxnav.types import Weights

__all__ = [
    "MAX_BATCH",
    "TIME_BONUS",
    "Outcome",
    "hard_eval",
    "summarize",
    "objective",
    "paired",
]

MAX_BATCH = 512  # missions per compiled call
PER_CALL = 8  # candidates per compiled call (fewer are padded)
TIME_BONUS = 0.1  # objective: a success scores 1 - TIME_BONUS * time / max_time


@dataclass(frozen=True, eq=False)
class Outcome:
    """The hard-DWA outcome of one weight setting on a suite (NumPy, per mission,
    in suite order)."""

    weights: np.ndarray  # f[4]
    success: np.ndarray  # bool[M]
    collided: np.ndarray  # bool[M]
    time_s: np.ndarray  # f[M] [s]
    max_time: np.ndarray  # f[M] [s] each mission's limit
    mean_abs_dw: np.ndarray  # f[M] [rad/s] per step
    steps: np.ndarray  # int[M] steps until each mission ended

    @property
    def robot_steps(self) -> int:
        return int(self.steps.sum())


def objective(o: Outcome) -> float:
    """The scalar every black-box tuner maximises and the tuner's start selection
    uses: the mean over missions of ``success * (1 - 0.1 time / max_time)`` (success
    first, then the time to goal)."""
    score = o.success * (1.0 - TIME_BONUS * o.time_s / o.max_time)
    return float(np.mean(score))


def summarize(o: Outcome) -> dict:
    """``{"weights", "success", "collision", "time_to_goal", "smoothness",
    "objective", "n", "robot_steps"}``; means over the successes (null if none)."""
    ok = o.success
    mean = (lambda a: float(np.mean(a[ok]))) if ok.any() else (lambda a: None)
    return {
        "weights": dict(zip(Weights._fields, map(float, o.weights), strict=True)),
        "success": float(np.mean(o.success)),
        "collision": float(np.mean(o.collided)),
        "time_to_goal": mean(o.time_s),
        "smoothness": mean(o.mean_abs_dw),
        "objective": objective(o),
        "n": int(len(o.success)),
        "robot_steps": o.robot_steps,
    }


def paired(success_a, time_a, success_b, time_b, n_boot: int = 2000, seed: int = 0):
    """Setting A against setting B on the same missions (both in suite order).

    Success: the missions only one of them solves, and the exact two-sided McNemar
    test on them (a binomial test of the discordant pairs at 1/2; 1.0 when there
    are none). Time to goal: over the missions both solve, the ratio of the mean
    times A / B with a 95 % percentile bootstrap interval over those missions
    (``n_boot`` resamples from ``seed``: the same inputs give the same interval).

    Args:
        success_a, success_b: bool[M].
        time_a, time_b: f[M] [s] (only the common successes are read).

    Returns:
        ``{"missions", "only_a", "only_b", "success_diff", "mcnemar_p", "common",
        "time_a", "time_b", "time_ratio", "time_ratio_ci95"}``; the time entries
        are None when no mission is solved by both.
    """
    from scipy.stats import binomtest

    sa, sb = np.asarray(success_a, bool), np.asarray(success_b, bool)
    ta, tb = np.asarray(time_a, np.float64), np.asarray(time_b, np.float64)
    only_a, only_b = int(np.sum(sa & ~sb)), int(np.sum(sb & ~sa))
    k = only_a + only_b
    p = float(binomtest(only_a, k, 0.5).pvalue) if k else 1.0
    both = sa & sb
    out = {
        "missions": int(len(sa)),
        "only_a": only_a,
        "only_b": only_b,
        "success_diff": float(np.mean(sa) - np.mean(sb)),
        "mcnemar_p": min(p, 1.0),
        "common": int(both.sum()),
        "time_a": None,
        "time_b": None,
        "time_ratio": None,
        "time_ratio_ci95": None,
    }
    if not both.any():
        return out
    xa, xb = ta[both], tb[both]
    idx = np.random.default_rng(seed).integers(0, len(xa), (n_boot, len(xa)))
    ratios = xa[idx].mean(axis=1) / xb[idx].mean(axis=1)
    lo, hi = np.percentile(ratios, [2.5, 97.5])
    out.update(
        time_a=float(xa.mean()),
        time_b=float(xb.mean()),
        time_ratio=float(xa.mean() / xb.mean()),
        time_ratio_ci95=[float(lo), float(hi)],
    )
    return out


def _tile(tree, k):
    return jax.tree.map(lambda a: np.concatenate([np.asarray(a)] * k), tree)


def _run_group(group, weights: np.ndarray, chunk: int):
    """Every candidate on every mission of one group: metrics ``[K * M]``."""
    k, m = len(weights), group.n
    # every call has the same shape (one compile per group): padded with the last
    # candidate, whose copies are dropped
    n = min(max(1, MAX_BATCH // m), PER_CALL)
    parts = []
    for lo in range(0, k, n):
        w = weights[lo : lo + n]
        w = np.concatenate([w, np.repeat(w[-1:], n - len(w), axis=0)])
        specs = _tile(group.specs, n)
        cmaps = _tile(group.cmaps, n)
        ws = Weights(*np.repeat(w.astype(np.float32), m, axis=0).T)
        replanner = Replanner.for_batch(
            list(group.grids) * n, list(group.options) * n, group.cfg
        )
        met, _, _ = simulate_flat(
            specs,
            cmaps,
            ws,
            group.cfg,
            per_robot_map=True,
            chunk=chunk,
            replanner=replanner,
        )
        parts.append(met)
    return jax.tree.map(lambda *a: np.concatenate(a)[: k * m], *parts)


def hard_eval(groups, weights, chunk: int = 50) -> list[Outcome]:
    """The hard-DWA outcome of each weight setting on every mission of ``groups``.

    Args:
        groups: :class:`~jaxnav.tune.closed_loop.Group` list (the suite).
        weights: f[K, 4] candidate settings (:class:`~jaxnav.types.Weights`
            order).
        chunk: scan steps per compiled call (replanning between them).

    Returns:
        ``K`` :class:`Outcome` (missions in group order).
    """
    weights = np.atleast_2d(np.asarray(weights, np.float64))
    k = len(weights)
    cols = {f: [] for f in ("success", "collided", "time_s", "mean_abs_dw", "steps")}
    limits = []
    for g in groups:
        met = _run_group(g, weights, chunk)
        for f in cols:
            cols[f].append(np.asarray(getattr(met, f)).reshape(k, g.n))
        lim = np.asarray(g.specs.params.max_time, np.float64)
        limits.append(np.minimum(lim, g.cfg.max_steps * g.cfg.dwa.dt))
    cat = {f: np.concatenate(v, axis=1) for f, v in cols.items()}
    max_time = np.concatenate(limits)
    return [
        Outcome(
            weights=weights[i],
            success=cat["success"][i].astype(bool),
            collided=cat["collided"][i].astype(bool),
            time_s=cat["time_s"][i].astype(np.float64),
            max_time=max_time,
            mean_abs_dw=cat["mean_abs_dw"][i].astype(np.float64),
            steps=cat["steps"][i].astype(np.int64),
        )
        for i in range(k)
    ]


def n_missions(groups) -> int:
    """Missions in a suite."""
    return int(sum(g.n for g in groups))
