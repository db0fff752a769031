"""A* variant sweeps: the [astar] table, rows equal to single `jaxnav plan` calls,
resuming, and the parquet the report reads."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from jaxnav import cli
from jaxnav.experiments import astar_sweep, study
from jaxnav.experiments.config import ScenarioError
from jaxnav.maps.builtin import load_map
from jaxnav.maps.random import random_map
from jaxnav.planning.astar import AStarOptions, HeuristicWeight, plan
from tests.helpers import DATA

STUDY = f"""
[study]
chunk = 7
[astar.movingai]
scen = ["{DATA / "tiny.scen"}"]
[astar.random]
n = 2
rows = 24
density = [0.1, 0.25]
queries = 2
[[astar.variants]]
kind = "traditional"
[[astar.variants]]
kind = "improved"
[[astar.variants]]
name = "lin"
kind = "improved"
weight = "linear"
lam = [1.0, 3.0]
prune = [true, false]
"""


@pytest.fixture(scope="module")
def astar_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("astar")
    (d / "a.toml").write_text(STUDY, encoding="utf-8")
    st = study.load_study(d / "a.toml")
    return st, astar_sweep.run_astar_study(st, d / "out", progress=False, workers=2)


def test_the_astar_table_crosses_list_valued_keys_into_named_variants(astar_run):
    st, _ = astar_run
    names = [v.name for v in st.astar.variants]
    assert names == ["traditional", "improved", "lin[lam=1,prune=true]",
                     "lin[lam=1,prune=false]", "lin[lam=3,prune=true]",
                     "lin[lam=3,prune=false]"]  # fmt: skip
    assert st.astar.variants[4].options.weight == HeuristicWeight("linear", 3.0)
    assert not st.astar.variants[5].options.prune
    assert st.astar.variants[1].options == AStarOptions.improved()


def test_rows_equal_single_jaxnav_plan_calls(astar_run, capsys):
    _, res = astar_run
    table = res.table
    assert list(table.columns) == list(astar_sweep.ASTAR_COLUMNS)
    assert table["query"].tolist() == list(range(len(table)))
    tiny = table[table["family"] == "movingai/data"]
    assert len(tiny) and tiny["optimal"].notna().all()
    for _, row in tiny[tiny["variant"].isin(["traditional", "improved"])].iterrows():
        argv = ["plan", str(DATA / "tiny.map"), "--start",
                f"{row['start_x']},{row['start_y']}", "--goal",
                f"{row['goal_x']},{row['goal_y']}", "--planner", row["variant"],
                "--json"]  # fmt: skip
        cli.main(argv)
        single = json.loads(capsys.readouterr().out)
        assert single["success"] == row["success"]
        assert single["expanded"] == row["expanded"]
        assert single["turns"] == row["turns"]
        assert len(single["key_nodes"]) == row["n_key_nodes"]
        if row["success"]:
            assert single["length"] == row["length"]  # exact: the same float
            assert single["cell_length"] == row["cell_length"]


def test_random_map_rows_equal_direct_plans(astar_run):
    st, res = astar_run
    rows = res.table[res.table["family"] == "random/0.25"]
    variants = {v.name: v.options for v in st.astar.variants}
    for _, row in rows.iloc[::5].iterrows():
        seed = int(row["map"].rsplit("-", 1)[1])
        grid = random_map(24, 24, 0.25, seed)
        start, goal = (row["start_y"], row["start_x"]), (row["goal_y"], row["goal_x"])
        got = plan(grid, start, goal, variants[row["variant"]])
        assert (got.expanded, got.turns, len(got.key_cells)) == (
            row["expanded"], row["turns"], row["n_key_nodes"])  # fmt: skip
        assert got.length == row["length"] or not got.success


def test_resume_recomputes_only_the_missing_part(astar_run, tmp_path):
    st, res = astar_run
    (res.out_dir / "parts" / "part-00001.parquet").unlink()
    again = astar_sweep.run_astar_study(st, res.out_dir, progress=False, workers=1)
    assert again.n_resumed == again.n_chunks - 1
    cols = [c for c in astar_sweep.ASTAR_COLUMNS if c != "time_s"]
    pd.testing.assert_frame_equal(again.table[cols], res.table[cols])
    saved = pd.read_parquet(res.out_dir / "results.parquet")
    assert saved["query"].tolist() == list(range(len(saved)))


def test_summary_ratios_are_to_the_traditional_variant(astar_run):
    _, res = astar_run
    s = res.summary
    trad = s[s["variant"] == "traditional"]
    np.testing.assert_allclose(trad["expanded_ratio"], 1.0)
    np.testing.assert_allclose(trad["length_ratio"], 1.0)
    improved = s[s["variant"] == "improved"].set_index("family")["expanded_ratio"]
    assert improved["movingai/data"] <= 1  # 5 x 3 cells: nothing to prune
    assert improved["random/0.1"] < 0.6 and improved["random/0.25"] < 0.8
    movingai = trad[trad["family"] == "movingai/data"]
    assert math.isclose(movingai["length_over_optimal"].iloc[0], 1.0, rel_tol=1e-6)


def test_cli_sweep_runs_an_astar_study_and_bad_tables_exit_2(tmp_path, capsys):
    (tmp_path / "a.toml").write_text(STUDY.replace("n = 2", "n = 1"))
    out = str(tmp_path / "o")
    assert cli.main(["sweep", str(tmp_path / "a.toml"), "--out", out,
                     "--no-progress"]) == 0  # fmt: skip
    assert "queries in" in capsys.readouterr().out
    bad = STUDY.replace('kind = "improved"\n[[', 'kind = "improved"\nweight = "x"\n[[')
    (tmp_path / "b.toml").write_text(bad)
    assert cli.main(["sweep", str(tmp_path / "b.toml"), "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "astar.variants[1].weight = 'x'" in err[0]


@pytest.mark.parametrize(
    "text, key",
    [
        ("[astar]\n[[astar.variants]]\nkind = 'improved'\n", "[astar] needs"),
        (STUDY + "[suite]\nscenarios = ['fig7']\n", "suite = "),
        (
            STUDY.replace('kind = "traditional"', 'kind = "none"'),
            "astar.variants[0].kind = 'none'",
        ),
        (
            STUDY.replace("density = [0.1, 0.25]", "density = [0.1, 2]"),
            "astar.random.density[1] = 2",
        ),
        (STUDY.replace("tiny.scen", "missing.scen"), "astar.movingai.scen[0] = "),
        (STUDY.replace("lam = [1.0, 3.0]", "lam = []"), "astar.variants[2].lam = []"),
    ],
)
def test_bad_astar_tables_name_the_key(tmp_path, text, key):
    (tmp_path / "a.toml").write_text(text)
    with pytest.raises(ScenarioError) as err:
        study.load_study(tmp_path / "a.toml")
    assert key in str(err.value)


def test_movingai_problems_are_evenly_spaced_over_the_file(shared_data, tmp_path):
    scen = shared_data / "movingai" / "room" / "8room_000.map.scen"
    (tmp_path / "a.toml").write_text(
        f'[astar.movingai]\nscen = ["{scen}"]\nproblems = 4\n'
        '[[astar.variants]]\nkind = "traditional"\n'
    )
    rows = astar_sweep.queries(study.load_study(tmp_path / "a.toml"))
    numbers = [r["problem"] for r in rows]
    assert len(numbers) == 4 and numbers[0] == 0 and numbers[-1] > 100
    grid = load_map(str(scen)[: -len(".scen")])
    assert all(not grid.occupied[r["start_y"], r["start_x"]] for r in rows)
