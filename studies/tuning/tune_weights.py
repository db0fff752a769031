#!/usr/bin/env python
"""Which closed-loop loss terms predict the hard DWA's outcome on held-out missions?

For ``--settings`` weight settings (the paper's and log-uniform draws in
[0.01, 1]^4, seeded), on the hold-out suite of a tuning study (``[holdout]`` of
``studies/tuning/tune.toml`` by default, its first ``--missions`` missions of each
group): the soft closed loop's loss terms (:mod:`jaxnav.tune.closed_loop`, forward
only, at ``--temperature``) and the hard DWA's outcome (success, collision, time to
goal) of every (setting, mission). Prints the Spearman correlation of each term, and
of the loss with the study's ``[tune.loss]`` weights, with the hard outcomes: across
the settings (each averaged over the missions: what a tuner compares) and across the
(setting, mission) pairs. Writes ``OUT/loss_correlation.json``.

Usage: ``studies/tuning/tune_weights.py [--study FILE] [--settings 12] [--missions 20]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from jaxnav import presets
from jaxnav.experiments import records
from jaxnav.experiments.tuning import load_tune_study, suite_groups
from jaxnav.tune.closed_loop import TERMS, loop_loss
from jaxnav.tune.evaluation import TIME_BONUS, hard_eval
from jaxnav.tune.search import normalized
from jaxnav.types import Weights

# candidate loss weightings (arrival, time, final, collision, jerk), compared by
# how well their loss ranks the settings by the hard objective
COMBOS = {
    "A": (1.0, 1.0, 0.5, 1.0, 0.01),
    "B": (1.0, 0.5, 1.0, 3.0, 0.01),
    "C": (2.0, 0.5, 1.0, 1.0, 0.0),
    "D": (1.0, 0.0, 1.0, 1.0, 0.0),
    "E": (0.0, 1.0, 0.0, 0.0, 0.0),
    "F": (1.0, 0.25, 1.0, 2.0, 0.0),
}


def objective_pair(o, i) -> float:
    """The hard objective of one mission (:func:`jaxnav.tune.evaluation.objective`)."""
    return float(o.success[i] * (1.0 - TIME_BONUS * o.time_s[i] / o.max_time[i]))


def _rho(a, b) -> float | None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.ptp(a[ok]) == 0 or np.ptp(b[ok]) == 0:
        return None
    return float(spearmanr(a[ok], b[ok]).statistic)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = Path(__file__).parent
    parser.add_argument("--study", default=str(here / "tune.toml"))
    parser.add_argument("--settings", type=int, default=12)
    parser.add_argument("--missions", type=int, default=20, help="per group")
    parser.add_argument("--temperature", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="tune_out", metavar="DIR")
    args = parser.parse_args(argv)
    study = load_tune_study(args.study)
    lw = study.settings.loss
    groups = [
        g.take(np.arange(min(args.missions, g.n)))
        for g in suite_groups(study.holdout, study.planner)
    ]
    rng = np.random.default_rng(args.seed)
    ws = np.concatenate(
        [
            np.array(presets.PAPER_WEIGHTS)[None],
            np.exp(rng.uniform(np.log(0.01), 0.0, (args.settings - 1, 4))),
        ]
    )
    ws = normalized(ws)
    t0 = time.perf_counter()
    terms, loss = [], []
    for g in groups:  # soft loss of every (setting, mission)
        k, m = len(ws), g.n
        sub = g.take(np.tile(np.arange(m), k))
        res = loop_loss(
            sub,
            Weights(*np.repeat(np.float32(ws), m, axis=0).T),
            lw,
            args.temperature,
            grad=False,
        )
        terms.append(res.terms.reshape(k, m, -1))
        loss.append(res.loss.reshape(k, m))
    terms, loss = np.concatenate(terms, axis=1), np.concatenate(loss, axis=1)
    soft_s = time.perf_counter() - t0
    outs = hard_eval(groups, ws)
    hard_s = time.perf_counter() - t0 - soft_s
    succ = np.array([o.success for o in outs], float)  # [K, M]
    coll = np.array([o.collided for o in outs], float)
    tnorm = np.array(
        [np.where(o.success, o.time_s, o.max_time) / o.max_time for o in outs]
    )
    score = np.array(
        [[objective_pair(o, i) for i in range(len(o.success))] for o in outs]
    )  # the tuners' per-mission objective
    rows = []
    names = list(TERMS) + ["loss"] + [f"loss {c}" for c in COMBOS]
    for j, name in enumerate(names):
        if name == "loss":
            x = loss
        elif name.startswith("loss "):
            x = terms @ np.array(COMBOS[name[5:]])
        else:
            x = terms[:, :, j]
        rows.append(
            {
                "term": name,
                "settings_vs_objective": _rho(x.mean(1), score.mean(1)),
                "settings_vs_success": _rho(x.mean(1), succ.mean(1)),
                "settings_vs_collision": _rho(x.mean(1), coll.mean(1)),
                "settings_vs_time": _rho(x.mean(1), tnorm.mean(1)),
                "pairs_vs_success": _rho(x.ravel(), succ.ravel()),
                "pairs_vs_time": _rho(x.ravel(), tnorm.ravel()),
            }
        )
    print(
        f"{len(ws)} settings x {succ.shape[1]} hold-out missions; soft {soft_s:.0f}"
        f" s, hard {hard_s:.0f} s; hard success {succ.mean():.3f}"
    )
    print(
        "Spearman rho (loss term vs hard outcome; time: time to goal / limit, "
        "failures at the limit)"
    )
    cols = [k for k in rows[0] if k != "term"]
    print(f"{'term':16} " + " ".join(f"{c:>22}" for c in cols))
    for r in rows:
        print(
            f"{r['term']:16} "
            + " ".join(
                f"{r[c]:22.3f}" if r[c] is not None else f"{'-':>22}" for c in cols
            )
        )
    out = {
        "settings": ws.tolist(),
        "temperature": args.temperature,
        "loss_weights": {k: float(v) for k, v in lw._asdict().items()},
        "n_missions": int(succ.shape[1]),
        "correlations": rows,
        "hard_success": succ.mean(1).tolist(),
        "combos": {k: list(v) for k, v in COMBOS.items()},
        "terms": terms.tolist(),
        "success": succ.tolist(),
        "time": tnorm.tolist(),
        "versions": records.versions(),
    }
    path = Path(args.out) / "loss_correlation.json"
    records.write_text(path, records.dumps(out, indent=2))
    print(f"wrote {path}")
    return out


if __name__ == "__main__":
    main()
