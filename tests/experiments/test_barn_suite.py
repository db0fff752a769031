"""BARN as a study suite: [suite.barn] on a tiny folder of BARN's format, and the
real folder when it is there."""

from __future__ import annotations

from pathlib import Path

import pytest

from jaxnav.experiments.config import ScenarioError
from jaxnav.experiments.study import load_study, parse_study
from jaxnav.experiments.sweep import run_study
from jaxnav.maps import barn
from tests.helpers import DATA

TINY = str(DATA / "barn_tiny")
STUDIES = Path(__file__).resolve().parents[2] / "studies"


def _study(**barn_keys):
    suite = {"barn": {"data": TINY, **barn_keys}}
    return parse_study({"study": {"chunk": 4}, "suite": suite}, "barn.toml")


def test_worlds_take_a_range_or_a_list_and_bad_ones_name_the_key():
    assert _study().barn.worlds == (0, 1, 2)
    assert _study(worlds="0:3:2").barn.worlds == (0, 2)
    assert _study(worlds=[2, 1]).barn.worlds == (2, 1)
    st = _study(radius=0.25, safety=0.05)
    assert (st.barn.radius, st.barn.safety) == (0.25, 0.05)
    for worlds, why in (("0:9", "must pick worlds in [0, 3)"),
                        ("a:b", "start:stop[:step] or a list"),
                        ([True], "start:stop[:step] or a list")):  # fmt: skip
        with pytest.raises(ScenarioError) as err:
            _study(worlds=worlds)
        assert "suite.barn.worlds = " in str(err.value) and why in str(err.value)
    with pytest.raises(ScenarioError, match=r"suite\.barn\.data = .*not found"):
        parse_study({"suite": {"barn": {"data": "/nope"}}}, "barn.toml")


@pytest.mark.slow  # ~20 s: a BARN sweep, compiled
def test_a_barn_sweep_applies_the_protocol_and_scores_each_run(tmp_path):
    res = run_study(_study(worlds=[0, 2]), tmp_path / "out", progress=False)
    table = res.table
    assert table["case"].tolist() == ["barn-0", "barn-2"]
    assert table["success"].all()  # open synthetic worlds
    # BARN's score of each run: success * OT / clip(AT, 2 OT, 8 OT)
    for _, row in table.iterrows():
        length = 10.5 if row["case"] == "barn-0" else 12.5
        want = barn.score(True, row["time_s"], length)
        assert row["score"] == pytest.approx(want)
    assert (table["time_s"] < barn.TIME_LIMIT).all()


@pytest.mark.slow
def test_the_barn_study_file_reads_the_real_folder(shared_data):
    st = load_study(STUDIES / "barn" / "barn.toml")
    assert st.barn.worlds == barn.TEST_WORLDS and st.barn.radius == 0.2
