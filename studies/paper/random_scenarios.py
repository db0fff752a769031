"""The >= 200 seeded random-scenario statistics (also run by ``jaxnav reproduce``).

Traditional A* + traditional DWA vs improved A* + traditional DWA vs the fusion with
Head_smooth, on the same seeded 30x30 scenarios (see
jaxnav.experiments.random_suite.random_study).

Usage: python studies/paper/random_scenarios.py [--n 200] [--seed 0] [--max-steps 1200]
       [--density 0.1] [--placement passable|legacy] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jaxnav.experiments.random_suite import random_study
from jaxnav.experiments.records import write_text
from jaxnav.experiments.tables import to_csv, to_markdown


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="scenarios (>= 200)")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--max-steps", type=int, default=1200, help="steps of 0.1 s")
    ap.add_argument("--density", type=float, default=None, help="map obstacle fraction")
    ap.add_argument("--placement", default="passable", choices=("passable", "legacy"))
    ap.add_argument("--out", default="random_scenarios_out", help="output folder")
    args = ap.parse_args()
    rows, summary, info = random_study(
        args.n,
        args.seed,
        args.max_steps,
        density=args.density,
        placement=args.placement,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "missions.csv", to_csv(rows))
    write_text(out / "summary.csv", to_csv(summary))
    write_text(out / "summary.json", json.dumps({"summary": summary, "info": info}))
    print(to_markdown(summary))
    print(json.dumps(info))


if __name__ == "__main__":
    main()
