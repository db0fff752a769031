"""What a result records about how it was made, and the fingerprinted records that
let a rerun resume: provenance, atomic text/JSON output, stages and manifests.

* :func:`versions` and :func:`fingerprint`: the software behind a result, and a
  SHA-256 of canonical JSON.
* :func:`stamp`: a record's data plus the versions its results depend on
  (:data:`RESULT_VERSIONS`), and its fingerprint. Two runs may share results iff
  their stamps match (the fingerprint sees version numbers, not jaxnav's source).
* :func:`stage`: a computed result saved as ``<folder>/stages/<name>.json`` and
  reused by a rerun with the same stamp (``jaxnav reproduce``).
* :func:`claim`: a folder's manifest, written once; a rerun with another stamp is
  refused (``jaxnav sweep``).
* :func:`folder_lock`: one run at a time in an output folder; :func:`lock_held`
  tells, before any work, whether another run holds it.
* :func:`strict` / :func:`dumps`: JSON without NaN or Infinity (non-finite numbers
  become ``null``), the only JSON jaxnav writes or prints.
* :func:`file_digest` / :func:`array_digest`: SHA-256 of an input's content.

Writes go through :func:`jaxnav.atomic.atomic_path`: a reader never sees half a file.
Importing this module does not import jax (only :func:`versions` does).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import platform
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import filelock
import numpy as np

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

from jaxnav import __version__
from jaxnav.atomic import atomic_path
from jaxnav.experiments.config import ScenarioError

__all__ = [
    "RESULT_VERSIONS",
    "LOCK_NAME",
    "FolderBusyError",
    "versions",
    "fingerprint",
    "stamp",
    "strict",
    "dumps",
    "file_digest",
    "array_digest",
    "write_text",
    "saved_fingerprint",
    "read_record",
    "stage",
    "claim",
    "folder_lock",
    "lock_held",
    "busy_error",
]

# what results depend on
RESULT_VERSIONS = ("jax", "numpy", "jaxnav", "exact_loop", "sweep_block")
LOCK_NAME = ".jaxnav.lock"  # the lock file of an output folder


class FolderBusyError(OSError):
    """Another run holds an output folder's lock."""


def versions() -> dict:
    """Versions of the software that produced a result, and the platform."""
    # here, not at the top: the CLI reads and writes records (dumps) without jax
    import jax

    from jaxnav.batch import sweep_block  # jax: imported here, as jax above
    from jaxnav.control.dwa import EXACT  # jax: imported here, as jax above

    return {
        "jax": jax.__version__,
        "numpy": np.__version__,
        "jaxnav": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "backend": jax.default_backend(),
        "exact_loop": EXACT,  # JAXNAV_EXACT: the closed loop without fast math
        "sweep_block": sweep_block(),  # missions per device per call of a sweep
    }


def fingerprint(data) -> str:
    """SHA-256 of ``data`` as canonical JSON (sorted keys; floats by ``repr``)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def strict(data):
    """``data`` as plain JSON types with every non-finite float as ``None``: dicts
    (keys as strings), lists (from tuples and NumPy arrays), NumPy scalars as Python
    numbers. Anything else is left for the encoder's ``default``."""
    if isinstance(data, dict):
        return {str(k): strict(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [strict(v) for v in data]
    if isinstance(data, np.ndarray):
        return strict(data.tolist())
    if isinstance(data, np.bool_):
        return bool(data)
    if isinstance(data, np.integer):
        return int(data)
    if isinstance(data, float | np.floating):
        return float(data) if math.isfinite(data) else None
    return data


def dumps(data, **kw) -> str:
    """Strict JSON text of ``data`` (:func:`strict`; ``allow_nan=False``; other
    objects by ``str``); ``kw`` goes to :func:`json.dumps` (``indent``, ...)."""
    return json.dumps(strict(data), allow_nan=False, default=str, **kw)


def file_digest(path) -> str:
    """SHA-256 of a file's bytes (read in blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def array_digest(a) -> str:
    """SHA-256 of an array's dtype, shape and bytes (bools packed to bits)."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(np.packbits(a).tobytes() if a.dtype == bool else a.tobytes())
    return h.hexdigest()


def stamp(data: dict) -> tuple[str, dict]:
    """``(fingerprint, record)``: ``record`` is ``data`` plus ``"versions"`` (those of
    :data:`RESULT_VERSIONS`), ``fingerprint`` its :func:`fingerprint`."""
    env = versions()
    record = {**data, "versions": {k: env[k] for k in RESULT_VERSIONS}}
    return fingerprint(record), record


def write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) atomically, creating parent folders."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def read_record(path: Path) -> dict | None:
    """The JSON object at ``path``; ``None`` when the file is missing, unreadable or
    holds anything but an object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # ValueError: bad JSON or not UTF-8
        return None
    return data if isinstance(data, dict) else None


def saved_fingerprint(path: Path) -> str | None:
    """The ``"fingerprint"`` of the JSON record at ``path``; ``None`` when the file
    is missing, unreadable or not a record."""
    fp = (read_record(path) or {}).get("fingerprint")
    return fp if isinstance(fp, str) else None


def stage(
    folder: Path,
    name: str,
    key: dict,
    compute: Callable[[], object],
    needs: Iterable[str] = (),
    fresh: bool = False,
):
    """``(result, reused)``: a stage's result, reused from
    ``folder/stages/<name>.json`` when it was saved under the same :func:`stamp` of
    ``{"key": key}`` and the files ``needs`` (relative to ``folder``) still exist;
    else ``compute()``, saved. The result is returned as it reads back from strict
    JSON (:func:`strict`: tuples become lists, NumPy scalars numbers, NaN and
    infinities ``None``), reused or not.
    """
    fp, _ = stamp({"key": key})
    path = folder / "stages" / f"{name}.json"
    if not fresh and all((folder / f).is_file() for f in needs):
        saved = read_record(path)
        if saved is not None and saved.get("fingerprint") == fp and "result" in saved:
            return saved["result"], True
    result = compute()
    record = {"fingerprint": fp, "key": key, "result": result}
    write_text(path, dumps(record))
    return json.loads(dumps(result)), False


def claim(path: Path, manifest: dict) -> None:
    """Write ``manifest`` (which holds its ``"fingerprint"``) at ``path``, or check
    that the manifest already there has the same fingerprint.

    Raises:
        ScenarioError: the folder holds the results of another study or version.
    """
    if path.is_file():
        old = saved_fingerprint(path)
        if old != manifest["fingerprint"]:
            raise ScenarioError(
                f"{path}: fingerprint = {old!r}: the folder holds results of a "
                f"different study or jaxnav/JAX/NumPy version; use another --out"
            )
        return
    write_text(path, dumps(manifest, indent=2))


def lock_held(lock_file: Path) -> bool:
    """Whether another process holds the lock ``lock_file`` (of :func:`folder_lock`
    or a sweep's process); creates nothing (no file: nobody holds it)."""
    lock_file = Path(lock_file)
    if not lock_file.is_file():
        return False
    release = _take_probe(lock_file)
    if release is None:
        return True
    release()
    return False


def _take_probe(path: Path) -> Callable[[], None] | None:
    """Lock ``path`` without blocking, to see whether another process holds it;
    the release leaves the file where it is (unlike :func:`_take`'s)."""
    if fcntl is None:
        lock = filelock.FileLock(path)
        try:
            lock.acquire(timeout=0)
        except filelock.Timeout:
            return None
        return lock.release
    fd = _flock(path, block=False)
    return None if fd is None else (lambda: os.close(fd))


def busy_error(folder: Path, lock_file: Path, who: str = "another jaxnav run"):
    """The :class:`FolderBusyError` of a folder whose ``lock_file`` ``who`` holds."""
    return FolderBusyError(
        f"{folder}: {who} is writing to this folder (it holds {lock_file}); wait "
        "for it or use another --out"
    )


@contextlib.contextmanager
def folder_lock(
    folder: Path, wait: bool = True, notify: Callable[[str], None] | None = None
) -> Iterator[None]:
    """Hold the lock of an output folder (``folder/.jaxnav.lock``, created) for the
    block: a second run into the same folder waits for the first (``notify`` is
    told once) or, with ``wait=False``, fails. The lock is the operating system's
    (``flock``), so a killed run never leaves it held; the holder removes the file
    when the block ends, so a finished run leaves none (a killed one leaves the
    file, unheld: the next run takes it).

    Raises:
        FolderBusyError: ``wait=False`` and another run holds the lock.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    release = _take(path, block=False)
    if release is None:
        if not wait:
            raise busy_error(folder, path) from None
        if notify is not None:
            notify(f"jaxnav: waiting for another run in {folder} to finish")
        release = _take(path, block=True)
    try:
        yield
    finally:
        release()


def _take(path: Path, block: bool) -> Callable[[], None] | None:
    """Lock the file at ``path``; returns the release, or ``None`` when another
    process holds it and ``block`` is false."""
    if fcntl is None:  # Windows: filelock's lock removes its file on release
        lock = filelock.FileLock(path)
        try:
            lock.acquire(timeout=-1 if block else 0)
        except filelock.Timeout:
            return None
        return lock.release
    fd = _flock(path, block)
    if fd is None:
        return None

    def release() -> None:
        # removed while still held: a run that waits on this file finds it gone
        # once it gets the lock and locks the next one (_flock), so no two runs
        # ever hold a lock of the same folder
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        os.close(fd)  # releases the flock

    return release


def _flock(path: Path, block: bool) -> int | None:
    """A descriptor holding ``flock`` on the file at ``path`` now (created if
    missing), or ``None``: another process holds it and ``block`` is false."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
        except OSError as err:
            os.close(fd)
            busy = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES)
            if not block and err.errno in busy:  # another run holds it
                return None
            raise
        except BaseException:  # e.g. Ctrl-C while waiting
            os.close(fd)
            raise
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # its holder removed this file while we waited: take the next
