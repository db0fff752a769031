"""Result tables: batched mission metrics as rows, their summaries, CSV and Markdown.

:func:`metric_rows` is the one conversion of batched
:class:`~jaxnav.mission.loop.MissionMetrics` into plain rows, driven by the metrics'
own fields; :func:`outcome_rates`,
:func:`common_successes` and :func:`mean_of` are the pieces every summary is made
of; :func:`to_csv` and :func:`to_markdown` write rows of dicts.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence

import numpy as np

from jaxnav.mission.loop import MissionMetrics
from jaxnav.mission.spec import FAILURES, REASONS

__all__ = [
    "OUTCOMES",
    "metric_rows",
    "outcome_rates",
    "common_successes",
    "mean_of",
    "to_csv",
    "to_markdown",
]

OUTCOMES = REASONS[:4]  # success, collision, stuck, timeout ("running" never ends)


def metric_rows(metrics: MissionMetrics, fields: Sequence[str] | None = None):
    """One dict per mission of batched metrics (NumPy leaves with a leading ``B``).

    Args:
        metrics: :class:`~jaxnav.mission.loop.MissionMetrics` with leaves ``[B]``
            (``[B, n]`` for per-obstacle fields).
        fields: the fields, in column order (default: every per-mission scalar
            field, in the metrics' order).

    Returns:
        ``B`` dicts of Python values: ``reason`` and ``failure`` by name
        (:data:`~jaxnav.mission.spec.REASONS`, :data:`~jaxnav.mission.spec.FAILURES`),
        every other field as its own type (bool, int, float).
    """
    if fields is None:  # the per-mission scalars (not the per-obstacle obs_t_on)
        fields = [f for f, v in metrics._asdict().items() if np.ndim(v) == 1]
    columns = {f: np.asarray(getattr(metrics, f)).tolist() for f in fields}
    if "reason" in columns:
        columns["reason"] = [REASONS[r] for r in columns["reason"]]
    if "failure" in columns:
        columns["failure"] = [FAILURES[f] for f in columns["failure"]]
    n = len(columns[fields[0]])
    return [{f: columns[f][k] for f in fields} for k in range(n)]


def outcome_rates(reasons: Sequence[str]) -> dict[str, float]:
    """``{"success_rate": ..., "collision_rate": ..., "stuck_rate": ...,
    "timeout_rate": ...}``: the fraction of missions that ended each way."""
    return {f"{r}_rate": sum(x == r for x in reasons) / len(reasons) for r in OUTCOMES}


def common_successes(rows: Iterable[dict], key: str = "seed") -> set:
    """The values of ``key`` (e.g. the scenario's seed) whose rows all succeeded."""
    rows = list(rows)
    keys = {r[key] for r in rows}
    failed = {r[key] for r in rows if r["reason"] != "success"}
    return keys - failed


def mean_of(values: Sequence[float]) -> float:
    """The mean, or NaN for no values."""
    return float(np.mean(values)) if len(values) else math.nan


def to_csv(rows: list[dict], columns: Sequence[str] | None = None) -> str:
    """CSV text of ``rows`` (header: ``columns``, default the first row's keys;
    other keys are left out)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns or rows[0]), extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def to_markdown(
    rows: list[dict], fmt: str = ".3g", columns: Sequence[str] | None = None
) -> str:
    """A Markdown table of ``rows``: floats by ``format(v, fmt)``, the rest by
    ``str``; ``columns`` default to the first row's keys."""
    keys = list(columns or rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        values = [r[k] for k in keys]
        cells = [format(v, fmt) if isinstance(v, float) else str(v) for v in values]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)
