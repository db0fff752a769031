"""Timing a benchmark's rows in turns, so the machine's wandering speed weighs on
them alike."""

from __future__ import annotations

import math
import time

import jax


def best_in_turns(runs: dict, repeats: int) -> dict:
    """name -> the fastest of ``repeats`` wall times [s] of ``runs[name]()`` (a
    function of no arguments), taken in turns: each round times every run once.
    The runs are called once each before, to compile and warm up."""
    for fn in runs.values():
        jax.block_until_ready(fn())
    best = dict.fromkeys(runs, math.inf)
    for _ in range(repeats):
        for k, fn in runs.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            best[k] = min(best[k], time.perf_counter() - t0)
    return best
