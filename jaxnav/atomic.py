"""Atomic file output: write beside the target, then ``os.replace`` it into place.

A reader (or a resumed run) never sees a half-written file; a failed write leaves the
previous file untouched and no temporary behind. Temporary names are unique per
process and call, so concurrent writers never share one. :func:`check_target` tells
before any work whether a path can be written at all. NumPy-free, jax-free.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator, Sequence
from pathlib import Path

__all__ = ["atomic_path", "check_target"]


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success move it onto ``path``.

    The temporary (``.<stem>.<pid>-<random>.tmp<suffix>``) keeps ``path``'s suffix
    (writers such as matplotlib's pick the format from it). Parent folders are
    created. An ``OSError`` about the temporary is raised again naming ``path``.
    """
    path = Path(path)
    check_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tag = f"{os.getpid()}-{secrets.token_hex(4)}"
    tmp = path.with_name(f".{path.stem}.{tag}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        if str(tmp) not in (str(err.filename), str(err.filename2)):
            raise
        raise type(err)(f"cannot write {path} ({err.strerror})") from err
    finally:
        tmp.unlink(missing_ok=True)


def check_target(path, suffixes: Sequence[str] = ()) -> Path:
    """``path`` if a file can be written there: not a folder, its nearest existing
    ancestor a folder we may write in, and (when ``suffixes`` are given) one of
    those suffixes.

    Raises:
        ValueError: a wrong suffix.
        OSError: the path cannot be written; the message names it.
    """
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(
            f"{path}: expected a {' or '.join(suffixes)} file, got suffix "
            f"{path.suffix or '(none)'!r}"
        )
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {path}: it is a folder")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"cannot write {path}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write {path}: no permission in {folder}")
    return path
