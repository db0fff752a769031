"""``jaxnav tune STUDY.toml --out DIR``: gradient tuning of the weights on a training
suite, black-box baselines at the same budget, and a judgement of all of them with
the hard DWA on a hold-out suite.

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
    optimizer = "adam"    # any optax optimiser taking a learning rate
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
    [tune.loss]           # jaxnav.tune.closed_loop.LossWeights (these defaults)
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jaxnav import presets
from jaxnav.atomic import check_target
from jaxnav.experiments import records
from jaxnav.experiments.config import Validator, read_toml
from jaxnav.experiments.study import BarnSuite, parse_suite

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
    random: object  # RandomSuite | None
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
    settings: object  # jaxnav.tune.search.TuneSettings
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
    from jaxnav.tune.closed_loop import LossWeights
    from jaxnav.tune.search import (
        ESTIMATORS,
        PARAMS,
        SCHEDULES,
        TuneSettings,
        make_optimizer,
    )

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
    from jaxnav.experiments.config import Range

    pos = Range(0.0, 1e6, lo_open=True)
    name = t.get("optimizer", d.optimizer)
    lr = ctx.number(t, "tune", "learning_rate", d.learning_rate, pos)
    if not isinstance(name, str):
        ctx.fail("tune.optimizer", name, "must be an optax optimiser's name")
    try:
        make_optimizer(name, lr)
    except ValueError as exc:
        ctx.fail("tune.optimizer", name, str(exc).split(": ", 1)[-1])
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


# ------------------------------------------------------------------ missions


def _planner(kind: str):
    from jaxnav.mission.planner import Planner

    return Planner.paper() if kind == "paper" else Planner()


def suite_groups(suite: Suite, planner: str = "aids", progress=None) -> list:
    """The missions of a suite as :class:`~jaxnav.tune.closed_loop.Group` s, one
    per static config (planned here, once, on the NumPy side). The scenarios are the
    sweep's (:func:`jaxnav.experiments.sweep.study_cases`); scenario files keep their
    own planner, the random and BARN scenarios take ``planner`` ("aids" or
    "paper"), each with as many steps as its own time limit."""
    from jaxnav.experiments.sweep import study_cases
    from jaxnav.maps.clearance import make_clearance_map, stack_clearance_maps
    from jaxnav.mission.spec import (
        MissionConfig,
        config_for,
        make_spec,
        scenario_spec,
        stack_pytrees,
    )
    from jaxnav.planning.route import global_plan
    from jaxnav.tune.closed_loop import Group
    from jaxnav.types import RobotParams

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
        from jaxnav.tune.evaluation import hard_eval, summarize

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


def _plot_loss(history, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loss = np.array([h["loss"] for h in history])
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for s in range(loss.shape[1]):
        ax.plot(loss[:, s], label=f"start {s}")
    ax.set_xlabel("step")
    ax.set_ylabel("closed-loop loss (minibatch)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    from tqdm import tqdm

    from jaxnav.tune import baselines as bl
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
    from jaxnav.experiments.tables import to_csv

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
    _plot_loss(state.history, out / "loss.png")
