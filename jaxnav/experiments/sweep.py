"""Chunked, resumable sweeps: every (scenario, planner, weight setting) of a
:class:`~jaxnav.experiments.study.Study` as one closed-loop mission, in batched
chunks.

:func:`run_study` plans each scenario once per planner variant (NumPy), then runs the
missions through :func:`jaxnav.batch.simulate_list` and saves them ``study.chunk``
at a time, replanning those that ask between scan chunks
(:mod:`jaxnav.mission.replan`). One compile per DWA configuration (the robot
preset's sampling and the planner's readings; most studies have one): on CPU the
chunks of a configuration take turns on the devices, each on lanes refilled as
its missions end (:func:`run_stream`), and a chunk is saved once its last mission
has ended; elsewhere they run a chunk a call, the last one padded and the padding
dropped.
Output folder::

    study.json       the study (file text and resolved values), versions, fingerprint
                     (the folder's manifest, :func:`jaxnav.experiments.records.claim`)
    parts/part-00003.parquet   the rows of chunk 3, written atomically when it is done
    results.parquet  one row per mission (RESULT_COLUMNS), when all chunks are done
    summary.csv      per planner and weight setting: rates and means

A rerun with the same study and versions skips the chunks already on disk, so an
interrupted sweep loses at most the chunks in flight; a different study (or another
jaxnav / JAX / NumPy version) in the same folder is refused. Rows are in a fixed
order (scenario, then planner, then weight setting) and the same inputs give the
same table.

What "the same study" means is a fingerprint of every input's content
(:func:`input_digests`: the study text, each scenario file, each map file and the
grid read from it) with the resolved study and the versions; it is stored in
``study.json`` and in each part's parquet metadata, and a part is reused only when
its fingerprint and mission numbers match. Parts without a ``study.json`` are
refused (``fresh=True`` discards them). One run at a time holds the folder
(:func:`jaxnav.experiments.records.folder_lock`); a second one waits or, with
``wait=False``, fails.

Scale-out, with the same study file and the same rows:

* **Devices.** Each chunk's batch is sharded over every local device
  (:func:`jaxnav.batch.local_mesh`); on CPU in calls of the same shape on every
  device (``block`` of :func:`jaxnav.batch.simulate_flat`), so that the rows are the
  same bit for bit on any device count.
* **Hosts.** Processes joined by :func:`jaxnav.experiments.hosts.join`
  (:func:`jax.distributed.initialize`) share the chunks round-robin
  (:func:`~jaxnav.experiments.hosts.share`), each writing its own parts into the
  shared folder; after a barrier process 0 merges them into ``results.parquet`` and
  ``summary.csv``. Process 0 holds the folder's lock and writes ``study.json``;
  process ``i > 0`` holds ``.jaxnav-<i>.lock``.
* **Memory.** Before anything is planned the run's peak memory is estimated
  (:func:`memory_needs`, :mod:`jaxnav.memory`) and the chunk is the largest up to
  ``study.chunk`` whose estimate fits the budget (:func:`fit_chunk`; on several
  processes the smallest of theirs); a run in which not even one mission per chunk
  fits is refused in one line before it starts.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from jaxnav import memory
from jaxnav.atomic import atomic_path
from jaxnav.batch import (
    block_size,
    local_mesh,
    padded_size,
    simulate_list,
    sweep_block,
)
from jaxnav.experiments import hosts, parts, records
from jaxnav.experiments.random_suite import study_scenarios
from jaxnav.experiments.scenario import SensorSpec
from jaxnav.experiments.tables import mean_of, metric_rows, outcome_rates
from jaxnav.maps import barn
from jaxnav.maps.clearance import field_shape, make_clearance_map, subdivision
from jaxnav.maps.occupancy import make_occupancy
from jaxnav.mission.chunks import SENSED_CHUNK
from jaxnav.mission.planner import Planner
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import (
    MissionConfig,
    make_params,
    make_spec,
    mission_key,
    scenario_params,
    sensed_sizes,
    sensor_config,
)
from jaxnav.planning.route import global_plan
from jaxnav.presets import JACKAL_FAST_ROBOT, JACKAL_ROBOT, paper_robot, preset
from jaxnav.types import RobotParams, Weights

__all__ = [
    "RESULT_COLUMNS",
    "SWEEP_RUNTIME",
    "SweepResult",
    "check_out",
    "fit_chunk",
    "input_digests",
    "memory_needs",
    "missions",
    "run_chunk",
    "run_stream",
    "run_study",
    "study_cases",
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
    "failure",
    "n_rotate",
    "n_backup",
    "n_wait",
    "n_evade",
    "n_replans",
    "score",
)
_SCAN_CHUNK = 100  # scan steps per compiled call (replanning between them)
BARN_ROBOTS = {"jackal": JACKAL_ROBOT, "jackal_fast": JACKAL_FAST_ROBOT}
# held by a sweep beyond memory.RUNTIME: pandas and pyarrow, the compiled batch, the
# result tables. Peak RSS of `jaxnav sweep` on 1,024 random-suite missions at 600
# steps (2-core CPU, JAX 0.10.2) was 704 / 781 / 824 / 1,258 MiB at chunks of 16 /
# 64 / 256 / 1,024 against memory_needs' 655 / 685 / 805 / 1,285 MiB without it:
# the per-mission slope holds (0.57 measured, 0.63 MiB modelled), the offset not.
# The offset varies by machine and over time: a 6-mission sweep peaked at 707 MiB
# here and at 818 MiB on the CI machine, and later at 889-930 MiB here (the code
# before and after the refilled lanes alike, against 897 MiB modelled with 256 MiB
# here), so it is set with room above all of them.
SWEEP_RUNTIME = 384 * memory.MiB


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_study` wrote and found."""

    table: object  # pandas.DataFrame, RESULT_COLUMNS
    summary: object  # pandas.DataFrame
    out_dir: Path
    n_chunks: int
    n_resumed: int  # chunks found on disk and not rerun (by this process)
    chunk: int = 0  # missions per chunk (study.chunk or fewer, by the budget)
    n_devices: int = 1  # local devices each chunk was sharded over
    process_id: int = 0
    n_processes: int = 1


@dataclass(frozen=True, eq=False)
class _Case:
    """One scenario of a suite, before any planning (:func:`study_cases`)."""

    name: str
    source: str
    grid: object
    start: tuple
    goal: tuple
    obstacles: tuple
    robot: object  # RobotParams of floats
    params: object  # MissionParams
    planner: Planner  # the scenario's own planner
    max_time: float
    preset: str = "paper"  # the robot preset (its DWA sampling)
    barn_length: float = math.nan  # [m] BARN's reference path (its score)
    sensor: SensorSpec = SensorSpec()  # the lidar of a sensed mission


def study_cases(study) -> list[_Case]:
    """The scenarios of a study's (or a tuning suite's) ``[suite]``, in order: the
    scenario files, the seeded random scenarios (paper robot), then the BARN worlds
    (jackal robot, BARN's protocol); each with its robot, mission parameters, own
    planner, time limit and robot preset."""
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
                sc.robot_preset,
                sensor=sc.sensor,
            )
        )
    if study.random is not None:
        r = study.random
        robot = paper_robot()
        params = make_params(max_time=r.max_time)
        planner = Planner(map=r.map)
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
                    planner,
                    r.max_time,
                    sensor=r.sensor,
                )
            )
    if study.barn is not None:
        b = study.barn
        data = barn.load_barn(b.data)
        robot = BARN_ROBOTS[b.preset]._replace(radius=b.radius, safety=b.safety)
        params = make_params(
            switch_radius=barn.SWITCH_RADIUS,
            goal_tolerance=barn.GOAL_RADIUS,
            max_time=barn.TIME_LIMIT,
        )
        for w in b.worlds:
            out.append(
                _Case(
                    f"barn-{w}",
                    f"barn(world={w})",
                    barn.barn_grid(data, w),
                    barn.START,
                    barn.GOAL,
                    (),
                    robot,
                    params,
                    Planner(map=b.map),
                    barn.TIME_LIMIT,
                    b.preset,
                    float(data.path_length[w]),
                    sensor=b.sensor,
                )
            )
    return out


def missions(study, cases=None):
    """Plan every (scenario, planner) once and list the missions (NumPy side).

    Args:
        study: the :class:`~jaxnav.experiments.study.Study`.
        cases: its cases, if already made (the random suite is generated once).

    Returns:
        ``(rows, specs, cmaps, cfgs, options, worlds)``: one dict per mission (the
        study columns of :data:`RESULT_COLUMNS` and ``spec``, ``case_index`` and
        ``group`` for batching), the :class:`~jaxnav.mission.spec.MissionSpec` and
        A* options (for replanning) per (scenario, planner), the clearance map per
        scenario, the :class:`~jaxnav.mission.spec.MissionConfig` of each group of
        missions that share a DWA configuration (and, sensed, a beam count and map
        resolution), and per scenario the world's occupancy grid its lidar casts
        against (``None`` where no mission of it is sensed). A sensed mission has
        no plan before its first scan (:func:`~jaxnav.mission.spec.scenario_spec`):
        its ``plan_*`` columns are empty.
    """
    cases = study_cases(study) if cases is None else cases
    steps = _mission_steps(study, cases)
    slots = max([MissionConfig().max_discs] + [len(c.obstacles) for c in cases])
    plans, groups, members = [], {}, {}
    for ci, case in enumerate(cases):
        for variant in study.planners or [None]:
            own = variant is None
            planner = case.planner if own else variant.for_case(case.planner)
            name = planner.kind if own else variant.name
            dwa = planner.dwa_config(preset(case.preset)[2])
            sensed = planner.map == "sensed"
            res = case.grid.resolution
            lidar = (case.sensor.beams, res, subdivision(case.grid.shape, res))
            group = groups.setdefault((dwa, lidar if sensed else None), len(groups))
            robot = RobotParams(*map(float, case.robot))
            opts = planner.astar_options(robot)
            plan = global_plan(case.grid, case.start[:2], case.goal,
                               None if sensed else opts)  # fmt: skip
            plans.append((ci, name, planner, opts, plan, group))
            members.setdefault(group, []).append((case, planner))
    n_keys = max(len(p[4].targets) for p in plans)
    cfgs = []
    for (dwa, lidar), g in groups.items():
        cfg = MissionConfig(dwa=dwa, max_steps=steps,
                            max_key_nodes=16 * math.ceil(n_keys / 16),
                            max_discs=slots)  # fmt: skip
        if lidar is not None:  # its plans come from its scans: the default slots
            cases_g = [c for c, _ in members[g]]
            sensor = sensor_config(
                [c.sensor.params for c in cases_g], lidar[0],
                [c.robot for c in cases_g], [p for _, p in members[g]], dwa,
                lidar[1], lidar[2], slots,
            )  # fmt: skip
            slots_k = max(cfg.max_key_nodes, MissionConfig().max_key_nodes)
            cfg = replace(cfg, sensor=sensor, max_key_nodes=slots_k)
        cfgs.append(cfg)
    specs, options, rows = [], [], []
    blocks = [0] * len(cases)  # the largest sensed window of each case
    for si, (ci, name, planner, opts, plan, group) in enumerate(plans):
        case = cases[ci]
        cfg = cfgs[group]
        if cfg.sensor is not None:
            blocks[ci] = max(blocks[ci], cfg.sensor.block)
        specs.append(
            make_spec(
                case.start,
                case.goal,
                plan.targets,
                case.obstacles,
                case.robot,
                case.params,
                cfg,
                route=plan.route,
                aids=planner.aids(),
                sensor=case.sensor.params,
                key=mission_key(case.sensor.seed, case.name),
            )
        )
        options.append(opts)
        result = plan.plan
        for w in study.weights:
            rows.append(
                {
                    "mission": len(rows),
                    "case": case.name,
                    "case_source": case.source,
                    "planner": name,
                    **dict(zip(Weights._fields, w, strict=True)),
                    "plan_success": result is None or bool(result.success),
                    "plan_length": math.nan if result is None else float(result.length),
                    "plan_turns": -1 if result is None else int(result.turns),
                    "spec": si,
                    "case_index": ci,
                    "group": group,
                }
            )
    cmaps = [make_clearance_map(c.grid) for c in cases]
    worlds = [make_occupancy(c.grid, (b, b)) if b else None
              for c, b in zip(cases, blocks, strict=True)]  # fmt: skip
    return rows, specs, cmaps, cfgs, options, worlds


def run_chunk(rows, specs, cmaps, shape, cfg, chunk: int, cases, options, mesh=None,
              worlds=None):  # fmt: skip
    """Run one chunk of missions (``rows`` of :func:`missions`, at most ``chunk``,
    all of one group, whose config is ``cfg``) and return its result rows
    (:data:`RESULT_COLUMNS`): :func:`run_stream` of that one chunk."""
    return run_stream([rows], specs, cmaps, shape, cfg, chunk, cases, options, mesh,
                      worlds)[0]  # fmt: skip


def run_stream(batches, specs, cmaps, shape, cfg, chunk: int, cases, options,
               mesh=None, worlds=None, done=None):  # fmt: skip
    """Run chunks of missions of one group (each a list of ``rows`` of
    :func:`missions`, at most ``chunk``; the group's config is ``cfg``), replanning
    between scan chunks, sharded over ``mesh`` (:func:`jaxnav.batch.local_mesh`;
    ``None``: one device), and return each chunk's result rows
    (:data:`RESULT_COLUMNS`). ``done(i, rows)`` is called with chunk ``i``'s rows
    as soon as its last mission has ended. A sensed group (``cfg.sensor``) needs
    ``worlds`` (:func:`missions`) and runs in scan chunks of
    :data:`~jaxnav.mission.chunks.SENSED_CHUNK` steps.

    On CPU each chunk is a run of :func:`jaxnav.batch.simulate_list` (``slices``)
    on :func:`jaxnav.batch.block_size` lanes per device
    (:func:`~jaxnav.batch.sweep_block`; every call of the study has that shape):
    the lanes take the chunk's missions in order, a lane freed by a mission taking
    the next one, so a chunk does not wait block by block for its slowest
    missions, and the chunks take turns on the devices' pools as they end. A
    chunk's lanes see only its own missions (a chunk smaller than the lanes is
    padded with its last mission, dropped), so a row does not depend on the
    device or process count, nor on which chunks a resumed run has left.
    Elsewhere each chunk is padded to ``chunk`` and split over the devices.
    """
    block = sweep_block()
    if block is None:
        out = []
        for i, rows in enumerate(batches):
            pad = rows + [rows[-1]] * (chunk - len(rows))  # one shape; dropped below
            met = _simulate(pad, specs, cmaps, shape, cfg, cases, options, mesh,
                            worlds)  # fmt: skip
            out.append(_result_rows(rows, metric_rows(met), cases))
            if done is not None:
                done(i, out[-1])
        return out
    block = block_size(chunk, block)  # the same lanes in every call of the study
    # each chunk a run; one smaller than the lanes padded with its last mission
    runs = [b + [b[-1]] * (block - len(b)) for b in batches]
    rows = [r for b in runs for r in b]
    where = [(i, j) for i, b in enumerate(runs) for j in range(len(b))]
    out = [[None] * len(b) for b in batches]
    left = [len(b) for b in batches]

    replanner = _replanner(rows, cases, options, cfg)

    def ended(ks, met):
        for k, m in zip(ks.tolist(), metric_rows(met), strict=True):
            i, j = where[k]
            if j >= len(batches[i]):  # padding
                continue
            out[i][j] = _result_rows([rows[k]], [m], cases)[0]
            left[i] -= 1
            if left[i] == 0:
                # its memory of plans, as a chunk's own replanner's, ends with it
                replanner.forget()
                if done is not None:
                    done(i, out[i])

    _simulate(rows, specs, cmaps, shape, cfg, cases, options, mesh, worlds, block,
              ended, [len(b) for b in runs], replanner)  # fmt: skip
    return out


def _replanner(rows, cases, options, cfg) -> Replanner:
    """The replanner of missions ``rows``."""
    return Replanner.for_batch(
        [cases[r["case_index"]].grid for r in rows],
        [options[r["spec"]] for r in rows],
        cfg,
    )


def _simulate(rows, specs, cmaps, shape, cfg, cases, options, mesh, worlds,
              block=None, on_done=None, slices=None, replanner=None):  # fmt: skip
    """:func:`jaxnav.batch.simulate_list` of the missions ``rows``, replanned
    (by ``replanner``, default a new one), recording no trajectories; its
    metrics."""
    if replanner is None:
        replanner = _replanner(rows, cases, options, cfg)
    sensed = cfg.sensor is not None
    cfg = replace(cfg, record=False)  # a sweep keeps the metrics, not the trajectories
    met, _, _ = simulate_list(
        [specs[r["spec"]] for r in rows],
        [cmaps[r["case_index"]] for r in rows],
        [Weights(*(np.float32(r[f]) for f in Weights._fields)) for r in rows],
        cfg,
        chunk=SENSED_CHUNK if sensed else _SCAN_CHUNK,
        shape=shape,
        replanner=replanner,
        mesh=mesh,
        block=block,
        worlds=[worlds[r["case_index"]] for r in rows] if sensed else None,
        on_done=on_done,
        slices=slices,
    )
    return met


def _result_rows(rows, metrics, cases) -> list[dict]:
    """The result rows (:data:`RESULT_COLUMNS`) of missions ``rows`` with their
    :func:`~jaxnav.experiments.tables.metric_rows` (the BARN score where the case
    has a reference length)."""
    study_columns = [c for c in RESULT_COLUMNS if c in rows[0]]
    out = []
    for r, m in zip(rows, metrics, strict=False):
        length = cases[r["case_index"]].barn_length
        score = (
            barn.score(m["success"], m["time_s"], length)
            if length == length
            else math.nan
        )
        out.append({**{c: r[c] for c in study_columns}, **m, "score": score})
    return out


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
                "score": mean_of(g["score"].dropna().tolist()),
                "main_failure": _main_failure(g["failure"].tolist()),
            }
        )
    return pd.DataFrame(groups)


def _main_failure(failures) -> str:
    """The most common failure class ("" when nothing failed)."""
    failed = [f for f in failures if f != "none"]
    return max(sorted(set(failed)), key=failed.count) if failed else ""


def input_digests(study) -> dict:
    """SHA-256 of the content of every input of a study: its text, and per
    scenario its file, its map file (a ROS map's image too) and the grid read from
    them (occupancy, resolution, origin). Built-in maps have no file of their own:
    their grid stands for them."""
    out = {"study_text": hashlib.sha256(study.text.encode("utf-8")).hexdigest()}
    for i, (ref, sc) in enumerate(
        zip(study.scenario_refs, study.scenarios, strict=True)
    ):
        grid = sc.grid
        files = {"ref": ref}
        for what, name in (
            ("scenario file", sc.source),
            ("map file", grid.name),
            ("image file", grid.meta.get("image")),
        ):
            if name and Path(name).is_file():
                files[what] = records.file_digest(name)
        frame = json.dumps([grid.resolution, list(grid.origin)])
        files["grid"] = records.array_digest(grid.occupied) + ":" + frame
        out[f"suite.scenarios[{i}]"] = files
    return out


def _mission_steps(study, cases) -> int:
    """Scan steps per mission: ``study.max_steps`` or the longest time limit."""
    dt = MissionConfig().dwa.dt
    return study.max_steps or max(math.ceil(c.max_time / dt - 1e-9) for c in cases)


def _manifest(study, cases) -> dict:
    """The folder's manifest, from the inputs alone (nothing planned yet): as many
    missions as :func:`missions` lists, each of :func:`_mission_steps` steps."""
    inputs = input_digests(study)
    n_missions = len(cases) * len(study.planners or [None]) * len(study.weights)
    fp, record = records.stamp(
        {
            "study": parts.strip_sources(study.to_dict()),
            "n_missions": n_missions,
            "max_steps": _mission_steps(study, cases),
            "inputs": {k: parts.strip_ref(v) for k, v in inputs.items()},
        }
    )
    return {
        "fingerprint": fp,
        "study_file": study.source,
        "study_text": study.text,
        "environment": records.versions(),
        "resolved": study.to_dict(),
        **record,
        "inputs": inputs,
    }


def memory_needs(study, cases=None, chunk=None, n_devices=1) -> list[memory.Need]:
    """The parts of a sweep's peak memory (:mod:`jaxnav.memory`), from its inputs
    alone: each scenario's map and clearance field, the missions' rows, and one
    chunk of ``chunk`` missions (default ``min(study.chunk, missions)``), padded for
    ``n_devices`` (:func:`jaxnav.batch.padded_size`), with a field copy per mission;
    each part names its input."""
    cases = study_cases(study) if cases is None else cases
    dt = MissionConfig().dwa.dt
    n_planners = len(study.planners or [None])
    n_missions = len(cases) * n_planners * len(study.weights)
    chunk = min(study.chunk, n_missions) if chunk is None else chunk
    batch = padded_size(chunk, n_devices, sweep_block())
    longest = max(cases, key=lambda c: c.max_time)
    steps = study.max_steps or math.ceil(longest.max_time / dt - 1e-9)
    needs, biggest, biggest_cells = [], None, 0
    for i, case in enumerate(cases):  # the study's scenarios first, then generated
        rows, cols = field_shape(case.grid)
        if i < len(study.scenarios):
            cause = (
                f"{study.source}: suite.scenarios[{i}] = {study.scenario_refs[i]!r}: "
                f"map = {study.scenarios[i].map_ref!r} ({case.grid.cols} x "
                f"{case.grid.rows} cells)"
            )
        else:  # a random or BARN case: its source says which
            cause = f"{study.source}: {case.name} ({case.source})"
        needs += memory.map_needs(case.grid.rows * case.grid.cols, rows * cols, cause)
        if rows * cols > biggest_cells:
            biggest, biggest_cells = cause, rows * cols
    where = f"{study.source}: "
    needs.append(memory.Need("sweep runtime", SWEEP_RUNTIME, ""))  # no input sets it
    needs.append(
        memory.Need(
            "mission rows",
            memory.ROW * n_missions,
            f"{where}{n_missions:,} missions ({len(cases)} scenarios x "
            f"{n_planners} planners x {len(study.weights)} weight settings)",
        )
    )
    steps_cause = (
        f"{where}study.max_steps = {study.max_steps}"
        if study.max_steps
        else f"{longest.source}: planner.max_time = {longest.max_time}"
    )
    needs += memory.batch_needs(
        batch,
        steps,
        biggest_cells,
        batch,
        f"{where}study.chunk = {study.chunk} ({chunk} missions per call)",
        steps_cause,
        f"{where}study.chunk = {study.chunk}, one field per mission ({biggest})",
    )
    sensed = _sensed_sizes(study, cases)
    if sensed is not None:
        cells, window, local, beams = sensed
        needs += memory.sensed_needs(
            batch, cells, window, local, beams,
            f"{where}sensed missions ({beams} beams; study.chunk = {study.chunk})",
        )  # fmt: skip
    return needs


def _sensed_sizes(study, cases):
    """The largest sizes of the study's sensed missions (:func:`jaxnav.mission.
    spec.sensed_sizes`: map cells, window cells, local field cells, beams), or
    ``None`` when none is sensed."""
    out = None
    for case in cases:
        for variant in study.planners or [None]:
            own = variant is None
            planner = case.planner if own else variant.for_case(case.planner)
            if planner.map != "sensed":
                continue
            dwa = planner.dwa_config(preset(case.preset)[2])
            _, cells, window, local = sensed_sizes(
                case.grid, case.sensor, case.robot, planner, dwa,
                max(MissionConfig().max_discs, len(case.obstacles)),
            )  # fmt: skip
            sizes = (cells, window, local, case.sensor.beams)
            out = sizes if out is None else tuple(map(max, out, sizes))
    return out


def fit_chunk(study, cases=None, budget=None, n_devices: int = 1) -> int:
    """The missions per chunk: the largest up to ``min(study.chunk, missions)`` whose
    estimated peak (:func:`memory_needs`) fits ``budget`` [bytes] (``None``: no
    budget).

    Raises:
        MemoryBudgetError: not even one mission per chunk fits (one line naming
            the input that needs the most).
    """
    cases = study_cases(study) if cases is None else cases
    n_missions = len(cases) * len(study.planners or [None]) * len(study.weights)
    top = min(study.chunk, n_missions)

    def peak(chunk):
        return memory.peak_bytes(memory_needs(study, cases, chunk, n_devices))

    if budget is None or peak(top) <= budget:
        return top
    if peak(1) > budget:  # the run as the study sets it, named by its largest input
        try:
            memory.check(memory_needs(study, cases, top, n_devices), budget)
        except memory.MemoryBudgetError as err:
            raise memory.MemoryBudgetError(
                f"{err}; not even one mission per chunk fits (about "
                f"{memory.format_size(peak(1))})"
            ) from None
    lo, hi = 1, top  # peak(lo) fits, peak(hi) does not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if peak(mid) <= budget else (lo, mid)
    return lo


def check_out(study, out_dir, fresh: bool = False, cases=None) -> None:
    """Refuse, before any work, what :func:`run_study` would refuse about
    ``out_dir`` only later (:func:`jaxnav.experiments.parts.check_folder`: a file,
    no write permission, an output that is a folder; unless ``fresh``,
    :func:`jaxnav.experiments.parts.check_claim`: another study's results or parts
    without a manifest). Writes nothing; ``cases``: :func:`study_cases`, if made.
    """
    out = Path(out_dir)
    parts.check_folder(out)
    if not fresh:
        parts.check_claim(out, _manifest(study, study_cases(study) if cases is None
                                         else cases))  # fmt: skip


def run_study(
    study,
    out_dir,
    progress: bool = True,
    memory_budget="default",
    wait: bool = True,
    fresh: bool = False,
    devices=None,
) -> SweepResult:
    """Run (or resume) a study; see the module docstring for what is written.

    On several processes (:func:`jaxnav.experiments.hosts.join` first) every process
    calls this with the same arguments; each runs its share of the chunks and
    returns the whole table once all are done (process 0 writes it).

    Args:
        study: a :class:`~jaxnav.experiments.study.Study`
            (:func:`~jaxnav.experiments.study.load_study`).
        out_dir: output folder (created; reused to resume).
        progress: show a tqdm bar over the chunks on stderr.
        memory_budget: [bytes], ``None`` for none, or a ``--memory-budget`` text
            (:func:`jaxnav.memory.resolve_budget`; ``"default"``: 80 % of the
            machine's memory); sizes the chunk (:func:`fit_chunk`).
        wait: wait for another run holding ``out_dir`` (else fail at once).
        fresh: discard what an earlier sweep left in ``out_dir`` first.
        devices: the local devices to shard each chunk over (default: all of
            this process's, :func:`jax.local_devices`).

    Raises:
        ScenarioError: ``out_dir`` holds another study's results, or parts without
            a ``study.json``.
        MemoryBudgetError: not even one mission per chunk fits the budget.
        FolderBusyError: ``wait=False`` and another run holds ``out_dir``.
        OSError: ``out_dir`` cannot hold the outputs (a file, no permission).

    Every refusal comes before the first mission runs (the folder's before the
    scenarios are generated, the manifest's before they are planned).
    """
    out = Path(out_dir)
    if isinstance(memory_budget, str):
        text = None if memory_budget == "default" else memory_budget
        memory_budget = memory.resolve_budget(text)
    pid, n_proc = hosts.team()
    parts.check_folder(out, pid, wait)  # before the scenarios are generated
    mesh = local_mesh(devices)
    cases = study_cases(study)
    try:
        chunk = fit_chunk(study, cases, memory_budget, mesh.size)
    except memory.MemoryBudgetError:
        hosts.agree_min(0)  # the others stop too
        raise
    chunk = hosts.agree_min(chunk)
    if chunk == 0:
        raise memory.MemoryBudgetError(
            f"{study.source}: another process of this run cannot fit one mission "
            "per chunk in its memory budget (see its error)"
        )
    notify = (lambda m: print(m, file=sys.stderr)) if progress else None
    with parts.process_lock(out, pid, wait, notify):
        if fresh and pid == 0:
            parts.discard(out)
        return _run(study, out, cases, chunk, mesh, pid, n_proc, progress)


def _run(study, out: Path, cases, chunk: int, mesh, pid: int, n_proc: int,
         progress: bool) -> SweepResult:  # fmt: skip
    """Claim the folder, plan, run this process's chunks, merge."""
    manifest = _manifest(study, cases)
    parts.claim_team(out, manifest, pid)  # before planning: a refusal comes early
    fp = manifest["fingerprint"]
    rows, specs, cmaps, cfgs, options, worlds = missions(study, cases)
    shape = tuple(max(c.field.shape[i] for c in cmaps) for i in (0, 1))
    # chunks of one group (DWA configuration) each, in the order of their
    # missions; the same on every process
    chunks = []
    for g in range(len(cfgs)):
        members = [r for r in rows if r["group"] == g]
        chunks += [(g, members[i : i + chunk]) for i in range(0, len(members), chunk)]
    paths = [parts.part_path(out, c) for c in range(len(chunks))]
    mine = hosts.share(len(chunks), pid, n_proc)
    todo = [c for c in mine if not parts.part_done(
        paths[c], [r["mission"] for r in chunks[c][1]], fp)]  # fmt: skip
    resumed = len(mine) - len(todo)
    desc = "sweep chunks" + (f" (process {pid})" if n_proc > 1 else "")
    bar = tqdm(total=len(mine), initial=resumed, desc=desc, disable=not progress,
               file=sys.stderr)  # fmt: skip
    # each group's chunks as one stream; a part is saved when its last mission ends
    for g, group in itertools.groupby(todo, key=lambda c: chunks[c][0]):
        group = list(group)

        def save(i, rows, group=group):
            table = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
            parts.write_parquet(table, paths[group[i]], fp)
            bar.update(1)

        run_stream([chunks[c][1] for c in group], specs, cmaps, shape, cfgs[g],
                   chunk, cases, options, mesh, worlds, done=save)  # fmt: skip
    bar.close()
    table = parts.merge(out, paths, "mission")
    summary = summarize(table)
    if pid == 0:
        parts.write_parquet(table, out / "results.parquet")
        with atomic_path(out / "summary.csv") as tmp:
            summary.to_csv(tmp, index=False)
    return SweepResult(table, summary, out, len(chunks), resumed, chunk,
                       mesh.size, pid, n_proc)  # fmt: skip
