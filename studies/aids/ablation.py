"""The ablation of the planning aids and of the DWA readings (issue 9), as sweeps.

Every variant is a ``[[planners]]`` entry (jaxnav.mission.planner.Planner): the
paper as written plus one change at a time, and the default (every aid on) minus
one at a time. They run through ``jaxnav sweep``'s machinery on three suites: the
paper robot on seeded random maps at 10 % and 20 % obstacles (pop-up discs), and
the jackal robot on BARN's 50 test worlds. The table (``ablation.md``, printed)
gives success, collision rate, mean time of the successes and, for BARN, the mean
score per variant and suite, with the machine and versions.

    python studies/aids/ablation.py [--quick] [--n 100] [--seed 0] [--barn DIR]
                               [--out ablation_out]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

from jaxnav.experiments import records
from jaxnav.experiments.study import parse_study
from jaxnav.experiments.sweep import run_study
from jaxnav.maps import barn

# name -> [[planners]] keys; "paper = true" switches every aid off first
VARIANTS = {
    "paper (every aid off)": {"paper": True},
    "paper + Dist up to a quarter turn": {"paper": True, "dist_turn": 1.5708},
    "paper + braking-only admissibility": {"paper": True, "admissibility": "braking"},
    "paper + escape the safety buffer": {"paper": True, "escape_buffer": True},
    "paper + min-max normalisation": {"paper": True, "normalize": "minmax"},
    "paper + fixed normalisation": {"paper": True, "normalize": "fixed"},
    "paper + C-space A*": {"paper": True, "cspace": True, "inflation": 3.0},
    "paper + route look-ahead": {"paper": True, "guidance": "lookahead",
                                 "lookahead_time": 1.0},
    "paper + replanning": {"paper": True, "replan": True},
    "default (every aid on)": {},
    "default - C-space A*": {"cspace": False},
    "default - inflation cost": {"inflation": 0.0},
    "default, key node unless out of sight": {"guidance": "fallback"},
    "default, key node only": {"guidance": "key"},
    "default, fixed look-ahead (no speed term)": {"lookahead_time": 0.0},
    "default - rotate in place": {"rotate": False},
    "default - wait and evade": {"wait": False, "evade": False},
    "default - replanning": {"replan": False},
    "default - Dist up to a quarter turn": {"dist_turn": 0.0},
    "default, braking-only admissibility": {"admissibility": "braking"},
    "default - escape the safety buffer": {"escape_buffer": False},
}  # fmt: skip
QUICK = ("paper (every aid off)", "paper + Dist up to a quarter turn",
         "default (every aid on)", "default - replanning")  # fmt: skip


def _study(suite: dict, names, chunk: int) -> dict:
    planners = [{"name": n, "kind": "improved", **VARIANTS[n]} for n in names]
    return {"study": {"chunk": chunk}, "suite": suite, "planners": planners}


def _rates(table, name: str) -> dict:
    g = table[table["planner"] == name]
    ok = g[g["success"]]
    out = {
        "n": len(g),
        "success": float(g["success"].mean()),
        "collision": float((g["reason"] == "collision").mean()),
        "time_s": float(ok["time_s"].mean()) if len(ok) else None,
    }
    if g["score"].notna().any():
        out["score"] = float(g["score"].mean())
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 variants, 20 scenarios")
    ap.add_argument("--n", type=int, default=100, help="random scenarios per suite")
    ap.add_argument("--seed", type=int, default=0, help="first random seed")
    ap.add_argument("--barn", default=str(Path(__file__).resolve().parents[3]
                                          / "shared" / "data" / "barn"))  # fmt: skip
    ap.add_argument("--out", default="ablation_out")
    args = ap.parse_args(argv)
    names = QUICK if args.quick else tuple(VARIANTS)
    n = 20 if args.quick else args.n
    worlds = list(barn.TEST_WORLDS[:10] if args.quick else barn.TEST_WORLDS)
    suites = {
        "random 10 %": {"random": {"n": n, "seed": args.seed, "density": 0.1}},
        "random 20 %": {"random": {"n": n, "seed": args.seed, "density": 0.2}},
    }
    if Path(args.barn).is_dir():
        label = f"BARN ({len(worlds)} test worlds)"
        suites[label] = {"barn": {"data": args.barn, "worlds": worlds}}
    else:
        print(f"no BARN folder at {args.barn}: its column is left out", file=sys.stderr)
    out = Path(args.out)
    results, walls = {}, {}
    for label, suite in suites.items():
        t0 = time.perf_counter()
        study = parse_study(_study(suite, names, 256), source=f"ablation {label}")
        folder = out / label.split(" (")[0].replace(" %", "").replace(" ", "_")
        res = run_study(study, folder, progress=True)
        walls[label] = time.perf_counter() - t0
        results[label] = {name: _rates(res.table, name) for name in names}
    header = "| variant | " + " | ".join(suites) + " |"
    lines = [header, "|---" * (len(suites) + 1) + "|"]
    for name in names:
        cells = []
        for label in suites:
            r = results[label][name]
            t = "-" if r["time_s"] is None else f"{r['time_s']:.0f} s"
            cell = f"{r['success']:.2f} / {r['collision']:.2f} / {t}"
            if "score" in r:
                cell += f" / {r['score']:.3f}"
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    env = records.versions()
    note = (
        f"success / collision rate / mean time of the successes (/ BARN score); "
        f"{n} random scenarios per density from seed {args.seed}, paper robot; "
        f"BARN: jackal robot, {len(worlds)} worlds; machine: {platform.machine()} "
        f"{platform.processor() or ''}, JAX {env['jax']} on {env['backend']}; "
        f"wall time {', '.join(f'{k}: {v:.0f} s' for k, v in walls.items())}."
    )
    text = "\n".join(lines) + "\n\n" + note + "\n"
    print(text)
    records.write_text(out / "ablation.md", text)
    payload = {"results": results, "variants": {k: VARIANTS[k] for k in names},
               "settings": vars(args), "versions": env, "wall_s": walls}  # fmt: skip
    records.write_text(out / "ablation.json", json.dumps(payload, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
