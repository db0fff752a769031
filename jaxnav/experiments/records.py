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

Writes go through :func:`jaxnav.atomic.atomic_path`: a reader never sees half a file.
"""

from __future__ import annotations

import hashlib
import json
import platform
from collections.abc import Callable, Iterable
from pathlib import Path

import jax
import numpy as np

from jaxnav import __version__
from jaxnav.atomic import atomic_path
from jaxnav.experiments.config import ScenarioError

__all__ = [
    "RESULT_VERSIONS",
    "versions",
    "fingerprint",
    "stamp",
    "write_text",
    "saved_fingerprint",
    "stage",
    "claim",
]

RESULT_VERSIONS = ("jax", "numpy", "jaxnav")  # whose versions results depend on


def versions() -> dict:
    """Versions of the software that produced a result, and the platform."""
    return {
        "jax": jax.__version__,
        "numpy": np.__version__,
        "jaxnav": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "backend": jax.default_backend(),
    }


def fingerprint(data) -> str:
    """SHA-256 of ``data`` as canonical JSON (sorted keys; floats by ``repr``)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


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


def saved_fingerprint(path: Path) -> str | None:
    """The ``"fingerprint"`` of the JSON record at ``path``; ``None`` when the file
    is missing or unreadable."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("fingerprint")
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None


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
    else ``compute()``, saved. The result is returned as it reads back from JSON
    (tuples become lists, NumPy scalars floats), reused or not.
    """
    fp, _ = stamp({"key": key})
    path = folder / "stages" / f"{name}.json"
    if not fresh and all((folder / f).is_file() for f in needs):
        if saved_fingerprint(path) == fp:
            return json.loads(path.read_text(encoding="utf-8"))["result"], True
    result = compute()
    record = {"fingerprint": fp, "key": key, "result": result}
    write_text(path, json.dumps(record, default=float))
    return json.loads(json.dumps(result, default=float)), False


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
    write_text(path, json.dumps(manifest, indent=2, default=str))
