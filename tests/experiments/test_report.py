"""`jaxnav report`: every figure and the summary for both kinds of sweep, the
numbers behind them, and one-line refusals of bad tables."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from jaxnav import cli
from jaxnav.experiments import astar_sweep, report, study, sweep
from tests.experiments.rooms import toml_room
from tests.helpers import DATA

MISSION_STUDY = """
[study]
chunk = 8
[suite]
scenarios = ["room.toml"]
[[planners]]
kind = "improved"
[weights]
heading = [0.2, 0.4]
clearance = [0.3, 0.5]
smooth = [0.0, 0.2]
"""
ASTAR_STUDY = f"""
[astar.movingai]
scen = ["{DATA / "tiny.scen"}"]
[astar.random]
n = 2
rows = 20
density = [0.1, 0.3]
queries = 2
[[astar.variants]]
kind = "traditional"
[[astar.variants]]
name = "exp"
kind = "improved"
lam = [0.5, 2.0]
"""


@pytest.fixture(scope="module")
def mission_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    room = toml_room().replace("max_time = 30.0", "max_time = 8.0")
    (d / "room.toml").write_text(room, encoding="utf-8")
    (d / "s.toml").write_text(MISSION_STUDY, encoding="utf-8")
    sweep.run_study(study.load_study(d / "s.toml"), d / "out", progress=False)
    return d / "out"


def test_report_on_a_mission_sweep_writes_every_figure(mission_dir, tmp_path, capsys):
    out = tmp_path / "rep"
    assert cli.main(["report", str(mission_dir), "--out", str(out)]) == 0
    assert "mission sweep: 6 figures" in capsys.readouterr().out
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["heatmap_clearance_smooth.png", "heatmap_heading_clearance.png",
                    "heatmap_heading_smooth.png", "main_effects.png",
                    "main_effects_time.png", "pareto.png"]  # fmt: skip
    assert all((out / p).stat().st_size > 5_000 for p in pngs)  # drawn, not blank
    text = (out / "report.md").read_text()
    for name in pngs:
        assert f"({name})" in text
    assert "## Best setting per metric" in text and "## The paper's weights" in text
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporaries


def test_report_on_an_astar_sweep_plots_expansions_vs_length(tmp_path):
    (tmp_path / "a.toml").write_text(ASTAR_STUDY, encoding="utf-8")
    st = study.load_study(tmp_path / "a.toml")
    astar_sweep.run_astar_study(st, tmp_path / "out", progress=False, workers=1)
    res = report.write_report(tmp_path / "out")  # default: out/report
    assert res.kind == "astar" and res.out_dir == tmp_path / "out" / "report"
    assert [f.name for f in res.files] == ["astar_tradeoff.png", "report.md"]
    text = (res.out_dir / "report.md").read_text()
    assert "exp[lam=2]" in text and "Pareto front: expansions vs length" in text


def test_a_table_missing_a_column_exits_2_with_one_line(mission_dir, tmp_path, capsys):
    table = pd.read_parquet(mission_dir / "results.parquet").drop(columns="time_s")
    table.to_parquet(tmp_path / "results.parquet")
    assert cli.main(["report", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "results.parquet: column 'time_s' missing" in err[0]
    assert not (tmp_path / "r").exists()
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "results.parquet").write_text("not parquet")
    assert cli.main(["report", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a parquet table" in err[0]
    assert cli.main(["report", str(tmp_path / "nothing")]) == 2
    assert "no results table" in capsys.readouterr().err


def _synthetic():
    """2 scenarios x heading {0.2, 0.4} x smooth {0, 0.2}, known outcomes."""
    rows = []
    for case in ("a", "b"):
        for h in (0.2, 0.4):
            for s in (0.0, 0.2):
                ok = (case == "a") or (h == 0.4)
                rows.append({
                    "mission": len(rows), "case": case, "planner": "p",
                    "heading": h, "velocity": 0.1, "clearance": 0.5, "smooth": s,
                    "success": ok, "collided": not ok,
                    "time_s": 10.0 + 10 * h + s if ok else 30.0,
                    "path_length": 5.0, "mean_abs_dw": 0.01,
                })  # fmt: skip
    return pd.DataFrame(rows)


def test_main_effects_average_within_scenarios_then_over_them():
    effects = report.main_effects(_synthetic(), "success")
    heading = effects[effects["weight"] == "heading"].set_index("level")
    # heading 0.2: scenario a 1.0, b 0.0 -> mean 0.5, CI 1.96 * sd / sqrt(2)
    assert heading.loc[0.2, "mean"] == 0.5 and heading.loc[0.4, "mean"] == 1.0
    sd = np.std([1.0, 0.0], ddof=1)
    assert math.isclose(heading.loc[0.2, "ci"], 1.959964 * sd / math.sqrt(2))
    assert heading.loc[0.4, "ci"] == 0.0 and set(heading["n"]) == {2}
    assert set(effects["weight"]) == {"heading", "smooth"}  # the swept ones


def test_settings_mark_the_front_and_the_paper_weights():
    settings = report.settings_table(_synthetic())
    assert len(settings) == 4
    paper = settings[settings["paper"]]
    assert paper[["heading", "smooth"]].values.tolist() == [[0.4, 0.2]]
    front = settings[settings["pareto"]]
    # success 1.0 at heading 0.4; the faster of those (smooth 0) dominates
    assert front[["heading", "smooth"]].values.tolist() == [[0.2, 0.0], [0.4, 0.0]]
    best = report.best_settings(settings).set_index("metric")
    assert best.loc["success rate", "heading"] == 0.4
    grid = report.pair_grid(_synthetic(), "heading", "smooth")
    assert grid.loc[0.2, 0.0] == 0.5 and grid.loc[0.4, 0.2] == 1.0


def test_pareto_mask_keeps_exactly_the_undominated_points():
    hi = [1.0, 0.9, 1.0, 0.5, math.nan]
    lo = [20.0, 10.0, 25.0, 5.0, 1.0]
    assert report.pareto_mask(hi, lo).tolist() == [True, True, False, True, False]


def _legend(fig) -> list[str]:
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def _paper_circles(fig) -> list[list[float]]:
    """The points circled as the paper's weights (the open markers of size 110)."""
    return [xy.tolist() for c in fig.axes[0].collections
            if list(c.get_sizes()) == [110] for xy in c.get_offsets()]  # fmt: skip


def test_the_paper_marker_and_its_legend_entry_only_when_its_weights_were_run(
    tmp_path,
):
    from jaxnav.plot.report import plot_pareto

    settings = report.settings_table(_synthetic())
    paper = settings[settings["paper"]].iloc[0]
    fig = plot_pareto(settings)
    assert "paper's weights" in _legend(fig)
    assert _paper_circles(fig) == [[paper["time_s"], paper["success_rate"]]]
    table = _synthetic()
    table = table[~((table["heading"] == 0.4) & (table["smooth"] == 0.2))]
    fig = plot_pareto(report.settings_table(table))
    assert "paper's weights" not in _legend(fig) and _paper_circles(fig) == []
    assert _legend(fig) == ["p"]
    table.to_parquet(tmp_path / "results.parquet")
    res = report.write_report(tmp_path)
    text = (res.out_dir / "report.md").read_text()
    assert "## The paper's weights\n\nNot among the settings of this sweep." in text
