"""``jaxnav report``: the analysis of a finished sweep's ``results.parquet``, of
either kind, as tables, PNGs (:mod:`jaxnav.plot.report`) and a Markdown summary.

Mission sweeps (:mod:`jaxnav.experiments.sweep`):

* :func:`settings_table`: per setting (planner and weights) the rates and means, the
  Pareto front of success rate vs mean time to goal (per planner and over all), and
  which settings are the paper's weights;
* :func:`best_settings`: the best setting per metric;
* :func:`main_effects`: the sensitivity of each swept weight, the mean over the
  scenarios at each of its levels (the other weights averaged within a scenario)
  with a 95 % confidence interval over the scenarios;
* :func:`pair_grid`: a metric over two weights, for the heat maps.

A* sweeps (:mod:`jaxnav.experiments.astar_sweep`): :func:`astar_tradeoff`, the
expansions and length of each variant relative to the reference, per map family,
with their Pareto front.

:func:`load_results` reads a table and tells the kinds apart; a table that is
neither (a column missing) is refused in one line (``jaxnav report`` exits 2).
:func:`write_report` writes every figure and ``report.md``, after checking that it
can write every one of them (a folder in the way fails before the first figure).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from jaxnav.atomic import check_target
from jaxnav.experiments.astar_sweep import summarize_astar
from jaxnav.experiments.records import write_text
from jaxnav.plot import report as figures
from jaxnav.presets import paper_weights

__all__ = [
    "WEIGHTS",
    "MISSION_NEEDS",
    "ASTAR_NEEDS",
    "ReportResult",
    "load_results",
    "pareto_mask",
    "settings_table",
    "best_settings",
    "swept_weights",
    "main_effects",
    "pair_grid",
    "astar_tradeoff",
    "write_report",
]

WEIGHTS = ("heading", "velocity", "clearance", "smooth")
MISSION_NEEDS = ("mission", "case", "planner", *WEIGHTS, "success", "collided",
                 "time_s", "path_length", "mean_abs_dw")  # fmt: skip
ASTAR_NEEDS = ("query", "family", "map", "problem", "variant", "kind", "weight",
               "success", "expanded", "length", "time_s", "turns")  # fmt: skip
_Z95 = 1.959964  # two-sided 95 % normal quantile


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote."""

    kind: str  # "mission" | "astar"
    out_dir: Path
    files: tuple[Path, ...]  # the figures, then report.md


def load_results(path) -> tuple[pd.DataFrame, str]:
    """``(table, kind)`` of a sweep folder (its ``results.parquet``) or a parquet
    file; ``kind`` is ``"mission"`` or ``"astar"``.

    Raises:
        ValueError: no table there, not parquet, or a column missing (one line
            naming the file and the first missing column).
    """
    p = Path(path)
    file = p / "results.parquet" if p.is_dir() else p
    if not file.is_file():
        raise ValueError(f"{file}: no results table (run jaxnav sweep first)")
    try:
        columns = pq.read_schema(file).names
    except Exception as exc:  # pyarrow raises several kinds
        raise ValueError(f"{file}: not a parquet table: {exc}") from None
    kind = "astar" if "query" in columns else "mission"
    needs = ASTAR_NEEDS if kind == "astar" else MISSION_NEEDS
    missing = [c for c in needs if c not in columns]
    if missing:
        what = "an A* sweep's" if kind == "astar" else "a mission sweep's"
        raise ValueError(
            f"{file}: column {missing[0]!r} missing ({len(missing)} of the "
            f"{len(needs)} columns {what} results need)"
        )
    table = pd.read_parquet(file)
    if table.empty:
        raise ValueError(f"{file}: the results table has no rows")
    return table, kind


def pareto_mask(maximize, minimize) -> np.ndarray:
    """Bool per point: not dominated (no other point at least as good in both and
    better in one). Points with a NaN are never on the front."""
    hi = np.asarray(maximize, float)
    lo = np.asarray(minimize, float)
    ok = np.isfinite(hi) & np.isfinite(lo)
    out = np.zeros(len(hi), bool)
    for i in np.flatnonzero(ok):
        better = ok & (hi >= hi[i]) & (lo <= lo[i]) & ((hi > hi[i]) | (lo < lo[i]))
        out[i] = not better.any()
    return out


def _mean(s) -> float:
    return float(s.mean()) if len(s) else math.nan


def settings_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per planner and weight setting: missions, success and collision rates,
    means over the successes (time to goal, path length, mean ``|dw|``), BARN's score
    where the table has it, ``paper`` (the paper's weights), ``pareto`` (on the
    front of success rate vs time within its planner) and ``pareto_all``."""
    paper = paper_weights()
    rows = []
    for key, g in table.groupby(["planner", *WEIGHTS], sort=False):
        ok = g[g["success"]]
        rows.append({
            **dict(zip(["planner", *WEIGHTS], key, strict=True)),
            "n": len(g),
            "success_rate": float(g["success"].mean()),
            "collision_rate": float(g["collided"].mean()),
            "time_s": _mean(ok["time_s"]),
            "path_length": _mean(ok["path_length"]),
            "mean_abs_dw": _mean(ok["mean_abs_dw"]),
            "score": _mean(g["score"].dropna()) if "score" in g else math.nan,
        })  # fmt: skip
    out = pd.DataFrame(rows)
    out["paper"] = np.logical_and.reduce(
        [np.isclose(out[w], float(getattr(paper, w))) for w in WEIGHTS]
    )
    out["pareto"] = False
    for _, g in out.groupby("planner", sort=False):
        out.loc[g.index, "pareto"] = pareto_mask(g["success_rate"], g["time_s"])
    out["pareto_all"] = pareto_mask(out["success_rate"], out["time_s"])
    return out


_BEST = (  # metric, better, what
    ("success_rate", "max", "success rate"),
    ("collision_rate", "min", "collision rate"),
    ("time_s", "min", "mean time to goal [s]"),
    ("path_length", "min", "mean path length [m]"),
    ("mean_abs_dw", "min", "mean |dw| per step [rad/s]"),
    ("score", "max", "BARN score"),
)


def best_settings(settings: pd.DataFrame) -> pd.DataFrame:
    """The best setting per metric (ties: the first in the table), skipping
    metrics without a finite value."""
    rows = []
    for metric, better, what in _BEST:
        values = settings[metric]
        if not np.isfinite(values).any():
            continue
        i = values.idxmax() if better == "max" else values.idxmin()
        r = settings.loc[i]
        rows.append({
            "metric": what, "best": float(r[metric]), "planner": r["planner"],
            **{w: float(r[w]) for w in WEIGHTS},
            "success_rate": float(r["success_rate"]),
        })  # fmt: skip
    return pd.DataFrame(rows)


def swept_weights(table: pd.DataFrame) -> list[str]:
    """The weights that take at least two values."""
    return [w for w in WEIGHTS if table[w].nunique() > 1]


def main_effects(table: pd.DataFrame, metric: str = "success") -> pd.DataFrame:
    """The main effect of each swept weight on ``metric`` (``"success"``,
    ``"collided"``; ``"time_s"`` and other means over the successes only).

    Returns:
        Rows ``weight, planner, level, mean, ci, n``: ``mean`` over the scenarios
        of the metric's mean within each scenario at that level, ``ci`` the
        half-width of its 95 % normal interval over the ``n`` scenarios (NaN for
        one scenario).
    """
    data = table if metric in ("success", "collided") else table[table["success"]]
    rows = []
    for w in swept_weights(table):
        for planner, g in data.groupby("planner", sort=False):
            per_case = g.groupby([w, "case"])[metric].mean()
            for level, s in per_case.groupby(level=0):
                n = len(s)
                sd = float(s.std(ddof=1)) if n > 1 else math.nan
                rows.append({
                    "weight": w, "planner": planner, "level": float(level),
                    "mean": float(s.mean()), "ci": _Z95 * sd / math.sqrt(n), "n": n,
                })  # fmt: skip
    return pd.DataFrame(rows, columns=["weight", "planner", "level", "mean", "ci", "n"])


def pair_grid(table: pd.DataFrame, a: str, b: str, metric: str = "success"):
    """The mean of ``metric`` over every (``a``, ``b``) pair of levels, all else
    averaged: a DataFrame indexed by ``a``'s levels, ``b``'s as columns."""
    data = table if metric in ("success", "collided") else table[table["success"]]
    return data.pivot_table(index=a, columns=b, values=metric, aggfunc="mean")


def astar_tradeoff(table: pd.DataFrame, reference: str | None = None):
    """:func:`~jaxnav.experiments.astar_sweep.summarize_astar` with ``pareto``:
    on the front of fewer expansions and shorter paths (both relative to the
    reference) within its map family."""
    summary = summarize_astar(table, reference)
    summary["pareto"] = False
    for _, g in summary.groupby("family", sort=False):
        summary.loc[g.index, "pareto"] = pareto_mask(
            -g["expanded_ratio"], g["length_ratio"]
        )
    return summary


def _markdown(df: pd.DataFrame, columns=None) -> str:
    columns = list(columns or df.columns)
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, r in df.iterrows():
        cells = []
        for c in columns:
            v = r[c]
            if isinstance(v, bool | np.bool_):
                cells.append("yes" if v else "")
            elif isinstance(v, float | np.floating):
                cells.append("-" if not math.isfinite(v) else f"{v:.4g}")
            else:
                cells.append(str(v))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def write_report(path, out_dir=None) -> ReportResult:
    """Every figure and ``report.md`` of a sweep's results (:func:`load_results`)
    into ``out_dir`` (default: ``report/`` beside the table)."""
    table, kind = load_results(path)
    p = Path(path)
    source = p / "results.parquet" if p.is_dir() else p
    out = Path(out_dir) if out_dir is not None else source.parent / "report"
    for name in (*_figure_names(table, kind), "report.md"):  # before any is drawn
        check_target(out / name)
    out.mkdir(parents=True, exist_ok=True)
    if kind == "astar":
        files, text = _astar_report(table, out)
    else:
        files, text = _mission_report(table, out)
    head = f"# Sweep report: {source}\n\n{len(table):,} rows ({kind} sweep).\n\n"
    write_text(out / "report.md", head + text)
    return ReportResult(kind, out, (*files, out / "report.md"))


def _figure_names(table: pd.DataFrame, kind: str) -> list[str]:
    """The figures :func:`write_report` draws for ``table``."""
    if kind == "astar":
        return ["astar_tradeoff.png"]
    pairs = itertools.combinations(swept_weights(table), 2)
    return ["pareto.png", "main_effects.png", "main_effects_time.png",
            *(f"heatmap_{a}_{b}.png" for a, b in pairs)]  # fmt: skip


def _mission_report(table: pd.DataFrame, out: Path):
    settings = settings_table(table)
    files = [figures.save(figures.plot_pareto(settings), out / "pareto.png")]
    effects = main_effects(table, "success")
    files.append(figures.save(figures.plot_main_effects(effects),
                              out / "main_effects.png"))  # fmt: skip
    timing = main_effects(table, "time_s")
    files.append(figures.save(
        figures.plot_main_effects(timing, "mean time to goal [s]"),
        out / "main_effects_time.png"))  # fmt: skip
    swept = swept_weights(table)
    for a, b in itertools.combinations(swept, 2):
        fig = figures.plot_heatmap(pair_grid(table, a, b), a, b)
        files.append(figures.save(fig, out / f"heatmap_{a}_{b}.png"))
    cols = ["planner", *WEIGHTS, "n", "success_rate", "collision_rate", "time_s"]
    front = settings[settings["pareto_all"]].sort_values("time_s")
    text = [
        f"{table['case'].nunique()} scenarios, {settings['planner'].nunique()} "
        f"planners, {len(settings)} settings; swept weights: "
        f"{', '.join(swept) or 'none'}.\n",
        "## Best setting per metric\n", _markdown(best_settings(settings)) + "\n",
        "## Pareto front: success rate vs mean time to goal (all planners)\n",
        _markdown(front, cols + ["paper"]) + "\n",
        "![pareto](pareto.png)\n",
        "## The paper's weights\n",
        _markdown(settings[settings["paper"]], cols + ["pareto"])
        if settings["paper"].any() else "Not among the settings of this sweep.",
        "\n## Main effects (95 % CI over scenarios)\n",
        _markdown(effects) + "\n" if len(effects) else "No weight takes two values.\n",
        "![main effects](main_effects.png)\n\n![time](main_effects_time.png)\n",
    ]  # fmt: skip
    if len(swept) > 1:
        text.append("## Heat maps (success rate)\n")
        text += [f"![{f.stem}]({f.name})\n" for f in files if "heatmap" in f.name]
    return files, "\n".join(text)


def _astar_report(table: pd.DataFrame, out: Path):
    summary = astar_tradeoff(table)
    files = [figures.save(figures.plot_astar_tradeoff(summary),
                          out / "astar_tradeoff.png")]  # fmt: skip
    cols = ["family", "variant", "n", "success_rate", "expanded", "length",
            "length_over_optimal", "turns", "key_nodes", "time_ms",
            "expanded_ratio", "length_ratio", "pareto"]  # fmt: skip
    text = [
        f"{table['family'].nunique()} map families, {table['map'].nunique()} maps, "
        f"{table['variant'].nunique()} variants; ratios are to "
        f"`{summary['reference'].iloc[0]}` on the queries both solve.\n",
        "## Per family and variant\n", _markdown(summary, cols) + "\n",
        "## Pareto front: expansions vs length\n",
        _markdown(summary[summary["pareto"]], cols[:2] + cols[-3:-1]) + "\n",
        "![tradeoff](astar_tradeoff.png)\n",
    ]  # fmt: skip
    return files, "\n".join(text)
