"""Chunked, resumable sweeps: every (scenario, planner, weight setting) of a
:class:`~jaxnav.study.Study` as one closed-loop mission, in batched chunks.

:func:`run_study` plans each scenario once per planner variant (NumPy), then runs the
missions ``study.chunk`` at a time through :func:`jaxnav.batch.simulate_flat` (one
compile for the whole study: every chunk has the same shapes; the last one is padded
and the padding dropped). Output folder::

    study.json       the study (file text and resolved values), versions, fingerprint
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

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from jaxnav import provenance
from jaxnav.atomic import atomic_path
from jaxnav.scenario import ScenarioError

__all__ = ["RESULT_COLUMNS", "SweepResult", "missions", "run_study", "summarize"]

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
_METRICS = (
    "time_s",
    "path_length",
    "mean_abs_dw",
    "max_abs_dw",
    "mean_abs_curvature",
    "min_clearance",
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
    from jaxnav import mission, presets, randomstudy

    out = []
    for ref, sc in zip(study.scenario_refs, study.scenarios, strict=True):
        params = mission.scenario_params(sc)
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
        robot = presets.paper_robot()
        params = mission.make_params(max_time=r.max_time)
        for seed, grid, start, goal, obs in randomstudy.study_scenarios(
            r.n, r.seed, density=r.density
        ):
            out.append(
                _Case(
                    f"random-{seed}",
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
        :class:`~jaxnav.mission.MissionSpec` per (scenario, planner), the clearance
        map per scenario and the shared :class:`~jaxnav.mission.MissionConfig`.
    """
    from jaxnav import dwa, mission

    cases = _cases(study)
    base = mission.MissionConfig()
    dt = base.dwa.dt
    steps = study.max_steps or max(math.ceil(c.max_time / dt - 1e-9) for c in cases)
    slots = max([base.dwa.max_obstacles] + [len(c.obstacles) for c in cases])
    plans = []
    for ci, case in enumerate(cases):
        variants = study.planners or [None]
        for variant in variants:
            opts = case.planner if variant is None else variant.options()
            name = case.planner if variant is None else variant.name
            targets, plan = mission.global_plan(
                case.grid, case.start[:2], case.goal, opts, float(case.robot.radius)
            )
            plans.append((ci, name, targets, plan))
    n_keys = max(len(t) for _, _, t, _ in plans)
    cfg = mission.MissionConfig(
        dwa=replace(base.dwa, max_obstacles=slots),
        max_steps=steps,
        max_key_nodes=16 * math.ceil(n_keys / 16),
    )
    specs, rows = [], []
    for si, (ci, name, targets, plan) in enumerate(plans):
        case = cases[ci]
        specs.append(
            mission.make_spec(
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
    cmaps = [dwa.make_clearance_map(c.grid) for c in cases]
    return rows, specs, cmaps, cfg


def _run_chunk(rows, specs, cmaps, shape, cfg, chunk: int) -> list[dict]:

    from jaxnav import batch, mission
    from jaxnav.types import Weights

    pad = rows + [rows[-1]] * (chunk - len(rows))  # fixed shape; padding dropped below
    weights = Weights(
        *(
            np.float32([r[f] for r in pad])
            for f in ("heading", "velocity", "clearance", "smooth")
        )
    )
    cm = batch.stack_clearance_maps([cmaps[r["case_index"]] for r in pad], shape)
    met, _, _ = batch.simulate_flat(
        batch.stack_pytrees([specs[r["spec"]] for r in pad]),
        cm,
        weights,
        cfg,
        per_robot_map=True,
        chunk=_SCAN_CHUNK,
    )
    out = []
    for k, r in enumerate(rows):
        row = {c: r[c] for c in RESULT_COLUMNS if c in r}
        row.update(
            reason=mission.REASONS[int(met.reason[k])],
            success=bool(met.success[k]),
            collided=bool(met.collided[k]),
            turns=int(met.turns[k]),
            steps=int(met.steps[k]),
            n_braking=int(met.n_braking[k]),
            **{f: float(getattr(met, f)[k]) for f in _METRICS},
        )
        out.append(row)
    return out


def summarize(table):
    """Per planner and weight setting: mission count, outcome rates, and means of
    time, path length and ``mean_abs_dw`` over the successful missions."""
    import pandas as pd

    keys = ["planner", "heading", "velocity", "clearance", "smooth"]
    groups = []
    for key, g in table.groupby(keys, sort=False):
        ok = g[g["success"]]
        groups.append(
            {
                **dict(zip(keys, key, strict=True)),
                "n": len(g),
                **{
                    f"{r}_rate": float((g["reason"] == r).mean())
                    for r in ("success", "collision", "stuck", "timeout")
                },
                "time_s_success": float(ok["time_s"].mean()) if len(ok) else math.nan,
                "path_length_success": float(ok["path_length"].mean())
                if len(ok)
                else math.nan,
                "mean_abs_dw_success": float(ok["mean_abs_dw"].mean())
                if len(ok)
                else math.nan,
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
    env = provenance.versions()
    record = {
        "study": _strip_sources(study.to_dict()),
        "n_missions": len(rows),
        "max_steps": cfg.max_steps,
        "versions": {k: env[k] for k in ("jax", "numpy", "jaxnav")},
    }
    return {
        "fingerprint": provenance.fingerprint(record),
        "study_file": study.source,
        "study_text": study.text,
        "environment": env,
        "resolved": study.to_dict(),
        **record,
    }


def _write_parquet(table, path: Path) -> None:
    with atomic_path(path) as tmp:
        table.to_parquet(tmp, index=False)


def _part_done(path: Path, expected) -> bool:
    import pandas as pd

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
        study: a :class:`~jaxnav.study.Study` (:func:`jaxnav.study.load_study`).
        out_dir: output folder (created; reused to resume).
        progress: show a tqdm bar over the chunks on stderr.

    Raises:
        ScenarioError: ``out_dir`` holds another study's results.
    """
    import sys

    import pandas as pd
    from tqdm import tqdm

    out = Path(out_dir)
    rows, specs, cmaps, cfg = missions(study)
    man = _manifest(study, rows, cfg)
    man_path = out / "study.json"
    if man_path.is_file():
        try:
            old = json.loads(man_path.read_text(encoding="utf-8")).get("fingerprint")
        except (json.JSONDecodeError, UnicodeDecodeError):
            old = None
        if old != man["fingerprint"]:
            raise ScenarioError(
                f"{man_path}: fingerprint = {old!r}: the folder holds results of a "
                f"different study or jaxnav/JAX/NumPy version; use another --out"
            )
    else:
        with atomic_path(man_path) as tmp:
            tmp.write_text(json.dumps(man, indent=2, default=str), encoding="utf-8")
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
            done = _run_chunk(chunk_rows, specs, cmaps, shape, cfg, study.chunk)
            _write_parquet(pd.DataFrame(done, columns=list(RESULT_COLUMNS)), path)
        parts.append(path)
    bar.close()
    table = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    _write_parquet(table, out / "results.parquet")
    summary = summarize(table)
    with atomic_path(out / "summary.csv") as tmp:
        summary.to_csv(tmp, index=False)
    return SweepResult(table, summary, out, n_chunks, resumed)
