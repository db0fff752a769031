#!/usr/bin/env python
"""Peak memory of one closed-loop gradient: 64 missions x 1,000 steps.

64 BARN worlds (jackal robot, 105 samples, 2 s horizon, the aids on) for 1,000 steps
each: the goal tolerance is set to 1 mm and the stuck check off, so no mission ends
early and every one runs the whole budget (the soft loop and its gradient,
:func:`jaxnav.tune.closed_loop.loop_loss`). Each setting runs in a fresh process and
reports its peak resident memory (``resource.getrusage``), with every step
rematerialised (``jax.checkpoint``, the default) and without (a chunk's backward
pass then keeps its 50 steps' intermediates).

Usage: ``studies/bench/tune_memory.py [--missions 64] [--steps 1000] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

_CHILD = r"""
import resource, sys, time, json
from dataclasses import replace
import numpy as np
from jaxnav.experiments.study import BarnSuite
from jaxnav.experiments.tuning import Suite, suite_groups
from jaxnav.tune.closed_loop import LossWeights, loop_loss
from jaxnav.types import Weights
n, steps = int(sys.argv[1]), int(sys.argv[2])
remat, path, chunk = sys.argv[3] == "1", sys.argv[4], int(sys.argv[5])
(g,) = suite_groups(Suite((), (), None, BarnSuite(path, tuple(range(n)))))
p = g.specs.params
g = replace(g, cfg=replace(g.cfg, max_steps=steps), specs=g.specs._replace(
    params=p._replace(goal_tolerance=np.full(n, 1e-3, np.float32),
                      stuck_time=np.full(n, 1e9, np.float32),
                      max_time=np.full(n, 1e9, np.float32))))
w = Weights(*np.tile(np.float32([0.4, 0.1, 0.5, 0.2]), (n, 1)).T)
t0 = time.perf_counter()
r = loop_loss(g, w, LossWeights.default(), 0.3, remat=remat, chunk=chunk)
wall = time.perf_counter() - t0
finite = all(np.all(np.isfinite(x)) for x in r.grad)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"missions": n, "steps": int(r.steps.max()),
                  "min_steps": int(r.steps.min()), "remat": remat, "chunk": chunk,
                  "peak_rss_mb": round(rss), "wall_s": round(wall, 1),
                  "finite": bool(finite)}))
"""


def main(argv=None) -> list:
    here = Path(__file__).resolve().parents[2]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=64)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--barn", default=str(here.parent / "shared/data/barn"))
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    rows = []
    for remat, chunk in ((1, 50), (0, 50), (1, args.steps), (0, args.steps)):
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                _CHILD,
                str(args.missions),
                str(args.steps),
                str(remat),
                args.barn,
                str(chunk),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(rows[-1], flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
