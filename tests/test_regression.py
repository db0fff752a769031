"""Known-map results do not change: every metric of every mission of two studies
against tables recorded before the sensing and loop work (commit ebdcab4;
tests/data/regression/). Floats were written with 9 significant digits, enough
to give back each float32 exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jaxnav.experiments.study import load_study
from jaxnav.experiments.sweep import run_study

HERE = Path(__file__).parent / "data" / "regression"


def _compare(name: str, tmp_path):
    recorded = pd.read_csv(HERE / f"{name}.csv", keep_default_na=False,
                           na_values=[""])  # fmt: skip
    table = run_study(load_study(HERE / f"{name}.toml"), tmp_path / name,
                      progress=False).table  # fmt: skip
    assert list(table.columns)[: len(recorded.columns)] == list(recorded.columns)
    assert len(table) == len(recorded)
    differ = []
    for col in recorded.columns:
        a, b = recorded[col].to_numpy(), table[col].to_numpy()
        if col == "case_source":  # a built-in scenario's file: where jaxnav is
            a = np.array([Path(v).name for v in a])
            b = np.array([Path(v).name for v in b])
        if np.issubdtype(b.dtype, np.floating):
            same = (a.astype(np.float32) == b.astype(np.float32)) | (
                np.isnan(a.astype(float)) & np.isnan(b.astype(float))
            )
        else:
            same = a.astype(str) == b.astype(str)
        differ += [(col, int(i)) for i in np.flatnonzero(~same)]
    assert not differ, f"{len(differ)} values differ, e.g. {differ[:10]}"


def test_known_map_missions_give_the_recorded_table(tmp_path):
    _compare("fast", tmp_path)


@pytest.mark.slow
def test_known_map_figures_barn_and_the_paper_loop_give_the_recorded_table(tmp_path):
    _compare("full", tmp_path)
