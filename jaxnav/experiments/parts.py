"""The resumable output folder of a sweep (missions or A* queries): its manifest,
its parts, the locks of its processes and the merge.

A sweep writes ``study.json`` (its manifest, with a fingerprint of every input) once,
then each chunk's rows as ``parts/part-NNNNN.parquet`` (atomically, with the
fingerprint in the parquet metadata), then ``results.parquet``. A rerun reuses a part
only when its fingerprint and row numbers match (:func:`part_done`), so an
interrupted run loses at most the chunks in flight. With several processes
(:mod:`jaxnav.experiments.hosts`), process 0 holds the folder's lock and claims it
(:func:`claim_team`); the others hold locks of their own and check its claim.
:func:`check_folder` and :func:`check_claim` tell what these would refuse before
any work, and write nothing.
NumPy, pandas and pyarrow only (the collectives import jax when there are several
processes).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from pathlib import Path

import filelock
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from jaxnav.atomic import atomic_path, check_target
from jaxnav.experiments import hosts, records
from jaxnav.experiments.config import ScenarioError

__all__ = [
    "PART_KEY",
    "strip_sources",
    "strip_ref",
    "changed",
    "check_folder",
    "check_claim",
    "claim",
    "claim_team",
    "discard",
    "write_parquet",
    "part_done",
    "part_path",
    "process_lock",
    "merge",
]

PART_KEY = b"jaxnav"  # parquet metadata key of a part's fingerprint
# what a sweep writes in its folder (a part stands for every part)
_OUTPUTS = ("study.json", "parts/part-00000.parquet", "results.parquet", "summary.csv")


def strip_sources(data):
    """``data`` without its ``source`` keys (file paths: a moved study file or
    another working directory must still resume)."""
    if isinstance(data, dict):
        return {k: strip_sources(v) for k, v in data.items() if k != "source"}
    if isinstance(data, list):
        return [strip_sources(v) for v in data]
    return data


def strip_ref(v):
    """An input's digests without its ``ref`` (as written in the study)."""
    return {k: x for k, x in v.items() if k != "ref"} if isinstance(v, dict) else v


def changed(old: dict | None, new: dict) -> str:
    """What differs between a saved manifest and this run's, in words."""
    saved = (old or {}).get("inputs")
    if isinstance(saved, dict):
        for key, digests in new["inputs"].items():
            was = saved.get(key)
            if was == digests:
                continue
            if not isinstance(digests, dict) or not isinstance(was, dict):
                return "the study file changed" if key == "study_text" else key
            what = [k for k in digests if k != "ref" and was.get(k) != digests[k]]
            return f"{key} = {digests['ref']!r}: its {' and '.join(what)} changed"
    return "other settings or jaxnav/JAX/NumPy versions"


def _lock_file(out: Path, pid: int) -> Path:
    return out / (records.LOCK_NAME if pid == 0 else f".jaxnav-{pid}.lock")


def check_folder(out, pid: int | None = 0, wait: bool = True) -> None:
    """Refuse, before any work, what the sweep would find wrong with its folder
    ``out`` only when it writes there: ``out`` a file or in a folder without write
    permission, one of its outputs (``study.json``, ``parts/``, ``results.parquet``,
    ``summary.csv``) a folder, and with ``wait=False`` another run holding process
    ``pid``'s lock (:func:`process_lock`; ``None``: not known yet). Creates nothing.

    Raises:
        OSError: one line naming the path (:func:`jaxnav.atomic.check_target`).
        FolderBusyError: ``wait=False`` and another run holds the lock.
    """
    out = Path(out)
    for name in _OUTPUTS:
        check_target(out / name)
    if not wait and pid is not None and records.lock_held(_lock_file(out, pid)):
        who = "another jaxnav run" + (f"'s process {pid}" if pid else "")
        raise records.busy_error(out, _lock_file(out, pid), who)


def check_claim(out: Path, manifest: dict) -> None:
    """Refuse what :func:`claim` would refuse (another study's results, or parts
    without a manifest), without writing.

    Raises:
        ScenarioError: one line naming ``study.json`` or ``parts/``.
    """
    path = out / "study.json"
    saved = records.read_record(path)
    if path.is_file() and records.saved_fingerprint(path) != manifest["fingerprint"]:
        raise ScenarioError(
            f"{path}: fingerprint = {(saved or {}).get('fingerprint')!r}: the folder "
            f"holds the results of a different study ({changed(saved, manifest)}); "
            f"rerun with --fresh to discard them, or use another --out"
        )
    parts = sorted((out / "parts").glob("part-*.parquet"))
    if not path.is_file() and parts:
        raise ScenarioError(
            f"{out / 'parts'}: {len(parts)} saved parts but no study.json to check "
            f"them against; rerun with --fresh to discard them, or use another --out"
        )


def claim(out: Path, manifest: dict) -> None:
    """Write ``out/study.json`` or check that the one there is this study's.

    Raises:
        ScenarioError: another study's results, or parts without a manifest.
    """
    check_claim(out, manifest)
    records.claim(out / "study.json", manifest)


def claim_team(out: Path, manifest: dict, pid: int) -> None:
    """:func:`claim` by process 0; every process of the run stops if it refuses,
    and the others check its manifest against theirs."""
    err = None
    if pid == 0:
        try:
            claim(out, manifest)
        except ScenarioError as exc:
            err = exc
    ok = hosts.agree_min(int(err is None))
    if err is not None:
        raise err
    if not ok:
        raise ScenarioError(
            f"{out / 'study.json'}: process 0 of this run refused the folder "
            "(see its error)"
        )
    if pid > 0:
        saved = records.saved_fingerprint(out / "study.json")
        if saved != manifest["fingerprint"]:
            raise ScenarioError(
                f"{out / 'study.json'}: fingerprint = {saved!r}: process {pid} "
                "resolved a different study than process 0 (another study file, "
                "input or version on this host)"
            )


def discard(out: Path) -> None:
    """Remove what a sweep wrote in ``out`` (for ``fresh``); nothing else."""
    for p in sorted((out / "parts").glob("part-*.parquet")):
        p.unlink()
    for name in ("study.json", "results.parquet", "summary.csv"):
        (out / name).unlink(missing_ok=True)


def part_path(out: Path, number: int) -> Path:
    """``out/parts/part-NNNNN.parquet``."""
    return out / "parts" / f"part-{number:05d}.parquet"


def write_parquet(table, path: Path, fingerprint: str | None = None) -> None:
    """Write ``table`` atomically; a part also stores its study's fingerprint."""
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    if fingerprint is not None:
        note = records.dumps({"fingerprint": fingerprint}).encode("utf-8")
        arrow = arrow.replace_schema_metadata(
            {**(arrow.schema.metadata or {}), PART_KEY: note}
        )
    with atomic_path(path) as tmp:
        pq.write_table(arrow, tmp)


def part_done(path: Path, expected, fingerprint: str, column: str = "mission") -> bool:
    """Whether the part at ``path`` holds the rows ``expected`` (numbers in
    ``column``) of the study with this fingerprint (else it is recomputed)."""
    if not path.is_file():
        return False
    try:
        meta = pq.read_schema(path).metadata or {}
        saved = json.loads(meta.get(PART_KEY, b"{}"))
        if not isinstance(saved, dict) or saved.get("fingerprint") != fingerprint:
            return False
        got = pd.read_parquet(path, columns=[column])[column].tolist()
    except Exception:  # unreadable part: recompute it
        return False
    return got == expected


def process_lock(
    out: Path, pid: int, wait: bool, notify: Callable[[str], None] | None = None
):
    """The lock a process holds on ``out`` for the run: process 0 the folder's
    (:func:`jaxnav.experiments.records.folder_lock`), process ``i > 0``
    ``.jaxnav-<i>.lock`` (the processes of one run must not wait for each other)."""
    if pid == 0:
        return records.folder_lock(out, wait=wait, notify=notify)
    return _own_lock(Path(out), pid, wait)


@contextlib.contextmanager
def _own_lock(out: Path, pid: int, wait: bool):
    out.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(_lock_file(out, pid))
    try:
        lock.acquire(timeout=-1 if wait else 0)
    except filelock.Timeout:
        who = f"another jaxnav run's process {pid}"
        raise records.busy_error(out, Path(lock.lock_file), who) from None
    try:
        yield
    finally:
        lock.release()


def merge(out: Path, paths: list[Path], column: str):
    """The rows of every part, sorted by ``column``, once every process has written
    its parts (:func:`jaxnav.experiments.hosts.barrier`).

    Raises:
        ScenarioError: a part is missing (a process lost it; rerun to resume).
    """
    hosts.barrier("jaxnav: every part written")
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise ScenarioError(
            f"{out / 'parts'}: {len(missing)} parts missing after every process "
            f"finished ({missing[0]}, ...); rerun the same command to resume"
        )
    table = pd.concat([pd.read_parquet(p) for p in paths], ignore_index=True)
    return table.sort_values(column, kind="stable", ignore_index=True)
