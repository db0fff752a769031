"""``jaxnav tune STUDY.toml --out DIR``: gradient tuning of the weights on a training
suite, black-box baselines at the same budget, and a judgement of all of them with
the hard DWA on a hold-out suite.

The study file's format (its ``[suite]``, ``[holdout]`` and ``[tune]`` tables) and
its reader are :mod:`jaxnav.experiments.tune_study`; this module runs it.

Output folder: ``study.json`` (the study and its fingerprint; a different study in
the same folder is refused), ``checkpoint.npz`` (every ``checkpoint_every`` steps;
a rerun resumes from it), ``loss.csv`` / ``loss.png`` (the loss curve),
``path.csv`` (every start's weights per step), ``tuned.toml`` (a ``[weights]`` table
for scenario and study files), ``evals.jsonl`` (every hard evaluation, reused on a
rerun) and ``report.json``: per method (``tuned``, ``paper``, ``grid_best``,
``random_best``, ``cmaes_best``, ``optuna_best``) the weights and, on the hold-out
suite with the hard DWA, success, collision, mean time to goal and smoothness (means
over the successes), ``budget_robot_steps``, and ``paired_vs_paper``: each method
against the paper's weights mission by mission on the hold-out
(:func:`jaxnav.tune.evaluation.paired`: the missions only one of them solves with
McNemar's exact p, and the ratio of the mean times to goal on the missions both
solve with a bootstrap 95 % interval); ``paired_tuned_vs``: the same with the tuned
weights against each other method (``only_a``: the missions only the tuned weights
solve), and ``best_black_box``: the baseline most successful on the hold-out
(``null`` without ``--baselines``; the first in the order above on ties).

Budget: robot-steps (:mod:`jaxnav.tune.closed_loop`): every simulated mission step
until the mission ended counts once, a gradient evaluation's steps count
:data:`~jaxnav.tune.closed_loop.GRAD_COST` times; the tuner's budget includes the
hard evaluations of its final starts on the training suite that pick the tuned
weights. Each baseline then gets the tuner's budget.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from jaxnav import presets
from jaxnav.atomic import check_target
from jaxnav.experiments import records
from jaxnav.experiments.sweep import study_cases
from jaxnav.experiments.tables import to_csv
from jaxnav.experiments.tune_study import (
    Suite,
    TuneStudy,
    load_tune_study,
    parse_tune_study,
)
from jaxnav.maps.clearance import make_clearance_map, stack_clearance_maps
from jaxnav.mission.planner import Planner
from jaxnav.mission.spec import (
    MissionConfig,
    config_for,
    make_spec,
    scenario_spec,
    stack_pytrees,
)
from jaxnav.planning.route import global_plan
from jaxnav.plot.tuning import plot_loss
from jaxnav.tune import baselines as bl
from jaxnav.tune.closed_loop import Group
from jaxnav.tune.evaluation import hard_eval, paired, summarize
from jaxnav.tune.search import (
    candidates,
    init_state,
    load_state,
    normalized,
    save_state,
    training_objective,
    tune_step,
)
from jaxnav.types import RobotParams

__all__ = [
    "Suite",
    "TuneStudy",
    "REPORT_KEYS",
    "load_tune_study",
    "parse_tune_study",
    "suite_groups",
    "check_out",
    "run_tune",
]

REPORT_KEYS = (
    "tuned",
    "paper",
    "grid_best",
    "random_best",
    "cmaes_best",
    "optuna_best",
)


# ------------------------------------------------------------------ missions


def _planner(kind: str):
    return Planner.paper() if kind == "paper" else Planner()


def suite_groups(suite: Suite, planner: str = "aids", progress=None) -> list:
    """The missions of a suite as :class:`~jaxnav.tune.closed_loop.Group` s, one
    per static config (planned here, once, on the NumPy side). The scenarios are the
    sweep's (:func:`jaxnav.experiments.sweep.study_cases`); scenario files keep their
    own planner, the random and BARN scenarios take ``planner`` ("aids" or
    "paper"), each with as many steps as its own time limit."""
    items = {}  # cfg -> [(spec, cmap, grid, options, name)]

    def add(cfg, spec, grid, opts, name):
        items.setdefault(cfg, []).append(
            (spec, make_clearance_map(grid), grid, opts, name)
        )

    plan = _planner(planner)
    files = len(suite.scenarios)
    for i, case in enumerate(study_cases(suite)):
        if i < files:  # a scenario file: its own planner and config
            sc = suite.scenarios[i]
            cfg = config_for(sc)
            spec, _ = scenario_spec(sc, cfg)
            add(cfg, spec, sc.grid, sc.planner.astar_options(sc.robot), case.name)
            continue
        dwa = plan.dwa_config(presets.preset(case.preset)[2])
        steps = math.ceil(case.max_time / dwa.dt - 1e-9)
        cfg = MissionConfig(dwa=dwa, max_steps=steps, max_key_nodes=64)
        robot = RobotParams(*(np.float32(v) for v in case.robot))
        opts = plan.astar_options(robot)
        gp = global_plan(case.grid, np.asarray(case.start[:2]), case.goal, opts)
        spec = make_spec(case.start, case.goal, gp.targets, list(case.obstacles),
                         robot, case.params, cfg, route=gp.route,
                         aids=plan.aids())  # fmt: skip
        add(cfg, spec, case.grid, opts, case.name)
    groups = []
    for cfg, rows in items.items():
        specs, cmaps, grids, options, names = zip(*rows, strict=True)
        groups.append(
            Group(
                stack_pytrees(list(specs)),
                stack_clearance_maps(list(cmaps)),
                cfg,
                grids,
                options,
                names,
            )
        )
    return groups


def _digests(suite: Suite) -> dict:
    out = {}
    for ref, sc in zip(suite.scenario_refs, suite.scenarios, strict=True):
        out[ref] = records.array_digest(sc.grid.occupied)
    if suite.barn is not None:
        f = Path(suite.barn.data) / "grids_extended.npy"
        out["barn"] = records.file_digest(f) if f.is_file() else None
    return out


# -------------------------------------------------------------------- runner


class _Evals:
    """Hard evaluations on the training suite, kept in ``evals.jsonl`` and reused
    by a rerun (keyed by the weights' float32 values)."""

    def __init__(self, path: Path, groups):
        self.path, self.groups, self.seen = path, groups, {}
        if path.is_file():
            for line in path.read_text(encoding="utf-8").splitlines():
                try:
                    row = json.loads(line)
                except ValueError:  # a line cut by a kill
                    continue
                w = row.get("weights")
                if isinstance(w, dict):  # Weights fields by name
                    w = [
                        w.get(f) for f in ("heading", "velocity", "clearance", "smooth")
                    ]
                if not isinstance(w, list) or len(w) != 4:
                    continue
                row["weights"] = w
                self.seen[self._key(w)] = row

    @staticmethod
    def _key(w):
        return tuple(float(np.float32(x)) for x in w)

    def __call__(self, weights) -> list:
        weights = np.asarray(weights, np.float64)
        todo = [w for w in weights if self._key(w) not in self.seen]
        if todo:
            todo = np.unique(np.float32(todo), axis=0).astype(np.float64)
            new = [summarize(o) for o in hard_eval(self.groups, todo)]
            with open(self.path, "a", encoding="utf-8") as fh:
                for w, s in zip(todo, new, strict=True):
                    row = {**s, "weights": [float(x) for x in w]}
                    self.seen[self._key(w)] = row
                    fh.write(records.dumps(row) + "\n")
                fh.flush()
        out = []
        for w in weights:
            s = self.seen[self._key(w)]
            out.append((s["objective"], s["robot_steps"], s))
        return out


def _tuned_toml(w, source: str) -> str:
    lines = [
        f"# jaxnav tune {source}: the tuned weights (paste into a scenario or",
        "# study file)",
        "[weights]",
    ]
    names = ("heading", "velocity", "clearance", "smooth")
    # the shortest decimal that reads back as the same float32 (the weights' type)
    values = [
        np.format_float_positional(np.float32(x), unique=True, trim="0") for x in w
    ]
    rows = [f"{n} = {v}" for n, v in zip(names, values, strict=True)]
    return "\n".join(lines + rows) + "\n"


_OUTPUTS = ("study.json", "checkpoint.npz", "evals.jsonl", "loss.csv", "loss.png",
            "path.csv", "tuned.toml", "report.json")  # fmt: skip


def check_out(out_dir) -> None:
    """Refuse, before any work, an output folder :func:`run_tune` could not write
    its results in (a file, no permission, an output that is a folder); the study's
    tables are checked when it is read (:func:`parse_tune_study`). Writes nothing.

    Raises:
        OSError: one line naming the path.
    """
    for name in _OUTPUTS:
        check_target(Path(out_dir) / name)


def run_tune(
    study: TuneStudy,
    out_dir,
    baselines: bool = False,
    progress: bool = True,
    fresh: bool = False,
    wait: bool = True,
) -> dict:
    """Run (or resume) a tuning study; returns the report (module docstring)."""
    out = Path(out_dir)
    check_out(out)  # before the first step
    settings = study.settings
    paper = np.array(presets.PAPER_WEIGHTS, np.float64)
    notify = (lambda m: print(m, file=sys.stderr)) if progress else None
    with records.folder_lock(out, wait=wait, notify=notify):
        if fresh:
            for name in ("study.json", "checkpoint.npz", "evals.jsonl", "report.json"):
                (out / name).unlink(missing_ok=True)
        fp, record = records.stamp(
            {
                "study": study.to_dict(),
                "inputs": {
                    "train": _digests(study.train),
                    "holdout": _digests(study.holdout),
                },
            }
        )
        records.claim(
            out / "study.json",
            {
                "fingerprint": fp,
                "study_file": study.source,
                "study_text": study.text,
                **record,
            },
        )
        t0 = time.perf_counter()
        train = suite_groups(study.train, study.planner)
        objective = training_objective(train, settings)
        ck = out / "checkpoint.npz"
        state = load_state(ck, settings, paper)
        state = init_state(settings, paper) if state is None else state
        evals = _Evals(out / "evals.jsonl", train)

        def judge(w):
            return [s[0] for s in evals(w)]

        bar = tqdm(
            total=settings.steps,
            initial=state.step,
            desc="tune",
            disable=not progress,
            file=sys.stderr,
        )
        while state.step < settings.steps:
            state = tune_step(state, settings, objective, judge)
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(state.history[-1]['loss']):.4f}")
            if (
                state.step % settings.checkpoint_every == 0
                or state.step == settings.steps
            ):
                save_state(state, ck)
        bar.close()
        tune_wall = time.perf_counter() - t0
        finals = candidates(state, settings)
        scored = evals(finals)
        pick = int(np.argmax([s[0] for s in scored]))  # the first on ties
        tuned = finals[pick]
        budget = state.robot_steps + sum(s[1] for s in scored)
        _write_curves(out, state, settings)
        records.write_text(out / "tuned.toml", _tuned_toml(tuned, study.source))
        results = {
            "tuned": {
                "weights": tuned,
                "train": scored[pick][2],
                "wall_s": tune_wall,
                "candidates": len(finals),
                "gradient_robot_steps": state.robot_steps,
                "robot_steps": budget,
            },
            "paper": {
                "weights": normalized(paper),
                "train": evals(normalized(paper)[None])[0][2],
            },
        }
        cost = float(np.mean([s[1] for s in scored]))
        for method in bl.METHODS:
            key = f"{'grid' if method == 'grid' else method}_best"
            if not baselines:
                results[key] = None
                continue
            t1 = time.perf_counter()
            res = bl.run_baseline(
                method,
                evals,
                budget,
                cost,
                low=study.baselines["low"],
                high=study.baselines["high"],
                seed=settings.seed,
                batch=study.baselines["batch"],
                x0=paper,
            )
            if res is None or res.best is None:
                results[key] = {"skipped": bl.available(method) or "no candidate fit"}
                continue
            results[key] = {
                "weights": normalized(np.array(res.best.weights)),
                "train": res.best.summary,
                "robot_steps": res.robot_steps,
                "candidates": len(res.trials),
                "note": res.note,
                "wall_s": time.perf_counter() - t1,
            }
        hold = suite_groups(study.holdout, study.planner)
        todo = [k for k in results if results[k] and "weights" in results[k]]
        outcomes = hard_eval(hold, np.array([results[k]["weights"] for k in todo]))
        by_key = dict(zip(todo, outcomes, strict=True))
        for k, o in by_key.items():
            hold_summary = summarize(o)
            hold_summary["holdout_robot_steps"] = hold_summary.pop("robot_steps")
            hold_summary.pop("weights")
            results[k] = {
                **results[k],
                **hold_summary,
                "per_mission": {"success": o.success, "time_s": o.time_s},
            }
        base = by_key["paper"]
        vs_paper = {
            k: paired(o.success, o.time_s, base.success, base.time_s)
            for k, o in by_key.items()
            if k != "paper"
        }
        # target 1 of the benchmark: the tuned weights against every other method
        mine = by_key["tuned"]
        tuned_vs = {
            k: paired(mine.success, mine.time_s, o.success, o.time_s)
            for k, o in by_key.items()
            if k != "tuned"
        }
        boxes = [k for k in REPORT_KEYS if k.endswith("_best") and k in by_key]
        best = max(boxes, key=lambda k: results[k]["success"]) if boxes else None
        common = {
            "missions": vs_paper["tuned"]["common"],
            "tuned_time_to_goal": vs_paper["tuned"]["time_a"],
            "paper_time_to_goal": vs_paper["tuned"]["time_b"],
        }
        full = study.baselines["full_grid"] ** 4
        report = {
            **{k: results.get(k) for k in REPORT_KEYS},
            "budget_robot_steps": budget,
            "full_grid": {"settings": full, "robot_steps_estimate": full * cost},
            "holdout_missions": int(sum(g.n for g in hold)),
            "holdout_names": [n for g in hold for n in g.names],
            "tuned_vs_paper_common_successes": common,
            "paired_vs_paper": vs_paper,
            "paired_tuned_vs": tuned_vs,
            "best_black_box": best,
            "train_missions": int(sum(g.n for g in train)),
            "budget_definition": "mission steps until each mission ended; gradient "
            "evaluations count their forward steps 3x",
        }
        text = records.dumps(report, indent=2)
        records.write_text(out / "report.json", text)
        return json.loads(text)  # what the file holds: lists, not arrays


def _write_curves(out: Path, state, settings) -> None:
    rows = []
    for h in state.history:
        for s, v in enumerate(h["loss"]):
            rows.append(
                {
                    "step": h["step"],
                    "start": s,
                    "loss": v,
                    "temperature": h["temperature"],
                    "grad_norm": h["grad_norm"][s],
                }
            )
    records.write_text(out / "loss.csv", to_csv(rows))
    path_rows = []
    for step, ws in enumerate(state.path):
        for s, w in enumerate(ws):
            path_rows.append(
                {
                    "step": step,
                    "start": s,
                    **dict(
                        zip(
                            ("heading", "velocity", "clearance", "smooth"),
                            w,
                            strict=True,
                        )
                    ),
                }
            )
    records.write_text(out / "path.csv", to_csv(path_rows))
    plot_loss(state.history, out / "loss.png")
