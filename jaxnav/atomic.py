"""Atomic file output: write beside the target, then ``os.replace`` it into place.

A reader (or a resumed run) never sees a half-written file; a failed write leaves the
previous file untouched and no temporary behind. NumPy-free, jax-free.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path"]


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success move it onto ``path``.

    The temporary keeps ``path``'s suffix (writers such as matplotlib's pick the
    format from it). Parent folders are created.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
