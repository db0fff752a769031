#!/usr/bin/env python
"""Compare two ``jaxnav reproduce`` output folders, timings masked.

Every CSV, ``results.json``, ``report.md``, ``stages/*.json`` and, with ``--barn``,
each BARN study's ``study.json`` and Parquet rows must be equal once the wall-time
fields are masked (``time_ms`` of the A* tables, ``wall_s``, ``batch_wall_s``, the
planner's ``time_s`` of each figure run's plan). Figures are
compared by what they show: every frame of each PNG and GIF decoded to pixels (the
plotted data rendered by the same matplotlib), and byte equality is reported beside.

``PATH_RENAMES`` lists the source files the report points to that moved in the
package restructuring (issue 8); both reports are read with the new paths, and the
renames are printed, so no other text difference can hide.

Usage: ``python studies/paper/compare_reproduce.py DIR_A DIR_B`` (exit status 1 on any
difference).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image, ImageSequence

MASK = "<timing>"
# report.md prose pointers to modules that moved (old layout -> new layout)
PATH_RENAMES = {
    "see jaxnav/costs.py": "see jaxnav/control/costs.py",
    "see jaxnav/randomstudy.py": "see jaxnav/experiments/random_suite.py",
}
_TIMING_KEYS = {"wall_s", "batch_wall_s", "time_ms"}


def _mask_json(data, path=()):
    """``data`` with timing values replaced by MASK (keys in _TIMING_KEYS anywhere,
    and ``time_s`` inside a ``plan``)."""
    if isinstance(data, dict):
        out = {}
        for k, v in data.items():
            timing = k in _TIMING_KEYS or (k == "time_s" and path[-1:] == ("plan",))
            out[k] = MASK if timing else _mask_json(v, (*path, k))
        return out
    if isinstance(data, list):
        return [_mask_json(v, path) for v in data]
    return data


def _mask_csv(text: str) -> list[dict]:
    rows = list(csv.DictReader(io.StringIO(text)))
    return [{k: MASK if k in _TIMING_KEYS else v for k, v in r.items()} for r in rows]


def _mask_report(text: str) -> str:
    out, columns = [], None
    for line in text.splitlines():
        m = re.match(r"^(Settings|Inputs): `(\{.*?\})`(.*)$", line)
        if m:
            masked = json.dumps(_mask_json(json.loads(m.group(2))))
            line = f"{m.group(1)}: `{masked}`{m.group(3)}"
        elif line.startswith("| ") and columns is None:
            columns = [c.strip() for c in line.strip("|").split("|")]
        elif line.startswith("|---"):
            pass
        elif line.startswith("| ") and columns is not None:
            cells = [c.strip() for c in line.strip("|").split("|")]
            cells = [MASK if col in _TIMING_KEYS else c
                     for col, c in zip(columns, cells, strict=True)]  # fmt: skip
            line = "| " + " | ".join(cells) + " |"
        else:
            columns = None
        out.append(line)
    return "\n".join(out)


def _mask_rows(path: Path) -> list[dict]:
    """A Parquet table's rows, timing columns masked."""
    rows = pd.read_parquet(path).to_dict("records")
    return [{k: MASK if k in _TIMING_KEYS else v for k, v in r.items()} for r in rows]


def _frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as img:
        return [np.asarray(f.convert("RGBA")) for f in ImageSequence.Iterator(img)]


def _first_difference(a, b, where="") -> str:
    if type(a) is not type(b):
        return f"{where}: {a!r} != {b!r}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}.{k}: only in {'B' if k not in a else 'A'}"
            diff = _first_difference(a[k], b[k], f"{where}.{k}")
            if diff:
                return diff
        return ""
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} != {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            diff = _first_difference(x, y, f"{where}[{i}]")
            if diff:
                return diff
        return ""
    return "" if a == b or (a != a and b != b) else f"{where}: {a!r} != {b!r}"


def compare(dir_a: Path, dir_b: Path) -> list[str]:
    """Lines ``OK ...`` / ``DIFF ...``, one per file (and the file lists)."""
    lines = []
    files_a = sorted(str(p.relative_to(dir_a)) for p in dir_a.rglob("*") if p.is_file())
    files_b = sorted(str(p.relative_to(dir_b)) for p in dir_b.rglob("*") if p.is_file())
    if files_a != files_b:
        only = sorted(set(files_a) ^ set(files_b))
        lines.append(f"DIFF file lists: {only}")
    for name in sorted(set(files_a) & set(files_b)):
        a, b = dir_a / name, dir_b / name
        suffix = a.suffix
        if suffix in (".png", ".gif"):
            fa, fb = _frames(a), _frames(b)
            same = len(fa) == len(fb) and all(
                x.shape == y.shape and np.array_equal(x, y)
                for x, y in zip(fa, fb, strict=False)
            )
            exact = a.read_bytes() == b.read_bytes()
            bytes_ = "equal" if exact else "differ"
            note = f"{len(fa)} frame(s), pixels equal, bytes {bytes_}"
            lines.append(f"{'OK  ' if same else 'DIFF'} {name}: "
                         + (note if same else "pixels differ"))  # fmt: skip
            continue
        if suffix == ".parquet":
            diff = _first_difference(_mask_rows(a), _mask_rows(b), name)
            lines.append(f"DIFF {diff}" if diff else f"OK   {name} (timings masked)")
            continue
        ta, tb = a.read_text(encoding="utf-8"), b.read_text(encoding="utf-8")
        if suffix == ".csv":
            diff = _first_difference(_mask_csv(ta), _mask_csv(tb), name)
        elif suffix == ".json":
            diff = _first_difference(_mask_json(json.loads(ta)),
                                     _mask_json(json.loads(tb)), name)  # fmt: skip
        elif suffix == ".md":
            for old, new in PATH_RENAMES.items():
                ta, tb = ta.replace(old, new), tb.replace(old, new)
            ra, rb = _mask_report(ta).splitlines(), _mask_report(tb).splitlines()
            bad = [i for i, (x, y) in enumerate(zip(ra, rb, strict=False)) if x != y]
            diff = (
                ""
                if ra == rb
                else (
                    f"{name} line {bad[0] + 1}: {ra[bad[0]]!r} != {rb[bad[0]]!r}"
                    if bad
                    else f"{name}: {len(ra)} != {len(rb)} lines"
                )
            )
        else:
            diff = "" if ta == tb else f"{name}: text differs"
        lines.append(f"DIFF {diff}" if diff else f"OK   {name} (timings masked)")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir_a", type=Path)
    ap.add_argument("dir_b", type=Path)
    args = ap.parse_args(argv)
    lines = compare(args.dir_a, args.dir_b)
    print("report.md read with the moved module paths: "
          + "; ".join(f"{o!r} -> {n!r}" for o, n in PATH_RENAMES.items()))  # fmt: skip
    print("\n".join(lines))
    n_diff = sum(line.startswith("DIFF") for line in lines)
    print(f"{n_diff} difference(s) in {len(lines)} file(s)")
    return 1 if n_diff else 0


if __name__ == "__main__":
    sys.exit(main())
