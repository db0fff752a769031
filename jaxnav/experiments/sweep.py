"""Chunked, resumable sweeps: every (scenario, planner, weight setting) of a
:class:`~jaxnav.experiments.study.Study` as one closed-loop mission, in batched
chunks.

:func:`run_study` plans each scenario once per planner variant (NumPy), then runs the
missions ``study.chunk`` at a time through :func:`jaxnav.batch.simulate_list` (one
compile for the whole study: every chunk has the same shapes; the last one is padded
and the padding dropped). Output folder::

    study.json       the study (file text and resolved values), versions, fingerprint
                     (the folder's manifest, :func:`jaxnav.experiments.records.claim`)
    parts/part-00003.parquet   the rows of chunk 3, written atomically when it is done
    results.parquet  one row per mission (RESULT_COLUMNS), when all chunks are done
    summary.csv      per planner and weight setting: rates and means

A rerun with the same study and versions skips the chunks already on disk, so an
interrupted sweep loses at most the chunk in flight; a different study (or another
jaxnav / JAX / NumPy version) in the same folder is refused. Rows are in a fixed
order (scenario, then planner, then weight setting) and the same inputs give the
same table.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from jaxnav.atomic import atomic_path
from jaxnav.batch import simulate_list
from jaxnav.experiments import records
from jaxnav.experiments.random_suite import study_scenarios
from jaxnav.experiments.tables import mean_of, metric_rows, outcome_rates
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.mission.spec import MissionConfig, make_params, make_spec, scenario_params
from jaxnav.planning.route import global_plan
from jaxnav.presets import paper_robot
from jaxnav.types import Weights

__all__ = [
    "RESULT_COLUMNS",
    "SweepResult",
    "missions",
    "run_chunk",
    "run_study",
    "summarize",
]

RESULT_COLUMNS = (
    "mission",
    "case",
    "case_source",
    "planner",
    "heading",
    "velocity",
    "clearance",
    "smooth",
    "plan_success",
    "plan_length",
    "plan_turns",
    "reason",
    "success",
    "collided",
    "time_s",
    "path_length",
    "turns",
    "mean_abs_dw",
    "max_abs_dw",
    "mean_abs_curvature",
    "min_clearance",
    "steps",
    "n_braking",
)
_SCAN_CHUNK = 200  # scan steps per compiled call inside simulate_flat


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_study` wrote and found."""

    table: object  # pandas.DataFrame, RESULT_COLUMNS
    summary: object  # pandas.DataFrame
    out_dir: Path
    n_chunks: int
    n_resumed: int  # chunks found on disk and not rerun


@dataclass(frozen=True, eq=False)
class _Case:
    name: str
    source: str
    grid: object
    start: tuple
    goal: tuple
    obstacles: tuple
    robot: object  # RobotParams of floats
    params: object  # MissionParams
    planner: str  # the scenario's own global planner
    max_time: float


def _cases(study) -> list[_Case]:
    out = []
    for ref, sc in zip(study.scenario_refs, study.scenarios, strict=True):
        params = scenario_params(sc)
        out.append(
            _Case(
                Path(ref).stem,
                sc.source,
                sc.grid,
                sc.start,
                sc.goal,
                sc.obstacles,
                sc.robot,
                params,
                sc.planner,
                sc.max_time,
            )
        )
    if study.random is not None:
        r = study.random
        robot = paper_robot()
        params = make_params(max_time=r.max_time)
        for seed, grid, start, goal, obs in study_scenarios(
            r.n, r.seed, density=r.density
        ):
            out.append(
                _Case(
                    f"random-{seed}",
                    # the 0.1 label, kept so that result tables stay comparable
                    f"randomstudy(seed={seed}, density={r.density})",
                    grid,
                    tuple(start),
                    tuple(goal),
                    tuple(obs),
                    robot,
                    params,
                    "improved",
                    r.max_time,
                )
            )
    return out


def missions(study):
    """Plan every (scenario, planner) once and list the missions (NumPy side).

    Returns:
        ``(rows, specs, cmaps, cfg)``: one dict per mission (the study columns of
        :data:`RESULT_COLUMNS` and ``spec``/``case_index`` for batching), the
        :class:`~jaxnav.mission.spec.MissionSpec` per (scenario, planner), the
        clearance map per scenario and the shared
        :class:`~jaxnav.mission.spec.MissionConfig`.
    """
    cases = _cases(study)
    base = MissionConfig()
    dt = base.dwa.dt
    steps = study.max_steps or max(math.ceil(c.max_time / dt - 1e-9) for c in cases)
    slots = max([base.dwa.max_obstacles] + [len(c.obstacles) for c in cases])
    plans = []
    for ci, case in enumerate(cases):
        variants = study.planners or [None]
        for variant in variants:
            opts = case.planner if variant is None else variant.options()
            name = case.planner if variant is None else variant.name
            targets, plan = global_plan(
                case.grid, case.start[:2], case.goal, opts, float(case.robot.radius)
            )
            plans.append((ci, name, targets, plan))
    n_keys = max(len(t) for _, _, t, _ in plans)
    cfg = MissionConfig(
        dwa=replace(base.dwa, max_obstacles=slots),
        max_steps=steps,
        max_key_nodes=16 * math.ceil(n_keys / 16),
    )
    specs, rows = [], []
    for si, (ci, name, targets, plan) in enumerate(plans):
        case = cases[ci]
        specs.append(
            make_spec(
                case.start,
                case.goal,
                targets,
                case.obstacles,
                case.robot,
                case.params,
                cfg,
            )
        )
        for w in study.weights:
            rows.append(
                {
                    "mission": len(rows),
                    "case": case.name,
                    "case_source": case.source,
                    "planner": name,
                    **dict(
                        zip(
                            ("heading", "velocity", "clearance", "smooth"),
                            w,
                            strict=True,
                        )
                    ),
                    "plan_success": plan is None or bool(plan.success),
                    "plan_length": float("nan") if plan is None else float(plan.length),
                    "plan_turns": -1 if plan is None else int(plan.turns),
                    "spec": si,
                    "case_index": ci,
                }
            )
    cmaps = [make_clearance_map(c.grid) for c in cases]
    return rows, specs, cmaps, cfg


def run_chunk(rows, specs, cmaps, shape, cfg, chunk: int) -> list[dict]:
    """Run one chunk of missions (``rows`` of :func:`missions`, at most ``chunk``;
    padded to ``chunk`` so every chunk has the same shapes) and return its result
    rows (:data:`RESULT_COLUMNS`)."""
    pad = rows + [rows[-1]] * (chunk - len(rows))  # fixed shape; padding dropped below
    met, _, _ = simulate_list(
        [specs[r["spec"]] for r in pad],
        [cmaps[r["case_index"]] for r in pad],
        [Weights(*(np.float32(r[f]) for f in Weights._fields)) for r in pad],
        cfg,
        chunk=_SCAN_CHUNK,
        shape=shape,
    )
    study_columns = [c for c in RESULT_COLUMNS if c in rows[0]]
    return [
        {**{c: r[c] for c in study_columns}, **m}
        for r, m in zip(rows, metric_rows(met), strict=False)
    ]


def summarize(table):
    """Per planner and weight setting: mission count, outcome rates, and means of
    time, path length and ``mean_abs_dw`` over the successful missions."""
    keys = ["planner", *Weights._fields]
    groups = []
    for key, g in table.groupby(keys, sort=False):
        ok = g[g["success"]]
        groups.append(
            {
                **dict(zip(keys, key, strict=True)),
                "n": len(g),
                **outcome_rates(g["reason"].tolist()),
                **{
                    f"{f}_success": mean_of(ok[f].tolist())
                    for f in ("time_s", "path_length", "mean_abs_dw")
                },
            }
        )
    return pd.DataFrame(groups)


def _strip_sources(data):
    """``data`` without its ``source`` keys (file paths: a moved study file or
    another working directory must still resume)."""
    if isinstance(data, dict):
        return {k: _strip_sources(v) for k, v in data.items() if k != "source"}
    if isinstance(data, list):
        return [_strip_sources(v) for v in data]
    return data


def _manifest(study, rows, cfg) -> dict:
    fp, record = records.stamp(
        {
            "study": _strip_sources(study.to_dict()),
            "n_missions": len(rows),
            "max_steps": cfg.max_steps,
        }
    )
    return {
        "fingerprint": fp,
        "study_file": study.source,
        "study_text": study.text,
        "environment": records.versions(),
        "resolved": study.to_dict(),
        **record,
    }


def _write_parquet(table, path: Path) -> None:
    with atomic_path(path) as tmp:
        table.to_parquet(tmp, index=False)


def _part_done(path: Path, expected) -> bool:
    if not path.is_file():
        return False
    try:
        got = pd.read_parquet(path, columns=["mission"])["mission"].tolist()
    except Exception:  # unreadable part: recompute it
        return False
    return got == expected


def run_study(study, out_dir, progress: bool = True) -> SweepResult:
    """Run (or resume) a study; see the module docstring for what is written.

    Args:
        study: a :class:`~jaxnav.experiments.study.Study`
            (:func:`~jaxnav.experiments.study.load_study`).
        out_dir: output folder (created; reused to resume).
        progress: show a tqdm bar over the chunks on stderr.

    Raises:
        ScenarioError: ``out_dir`` holds another study's results.
    """
    out = Path(out_dir)
    rows, specs, cmaps, cfg = missions(study)
    records.claim(out / "study.json", _manifest(study, rows, cfg))
    shape = tuple(max(c.field.shape[i] for c in cmaps) for i in (0, 1))
    n_chunks = math.ceil(len(rows) / study.chunk)
    resumed = 0
    parts = []
    bar = tqdm(
        range(n_chunks), desc="sweep chunks", disable=not progress, file=sys.stderr
    )
    for c in bar:
        chunk_rows = rows[c * study.chunk : (c + 1) * study.chunk]
        path = out / "parts" / f"part-{c:05d}.parquet"
        if _part_done(path, [r["mission"] for r in chunk_rows]):
            resumed += 1
        else:
            done = run_chunk(chunk_rows, specs, cmaps, shape, cfg, study.chunk)
            _write_parquet(pd.DataFrame(done, columns=list(RESULT_COLUMNS)), path)
        parts.append(path)
    bar.close()
    table = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    _write_parquet(table, out / "results.parquet")
    summary = summarize(table)
    with atomic_path(out / "summary.csv") as tmp:
        summary.to_csv(tmp, index=False)
    return SweepResult(table, summary, out, n_chunks, resumed)
