"""Generated scenario and study files through the command line (Hypothesis): every
key, wrong types, extreme floats, inf and nan. Each run exits 0 with strict JSON
or 2 with one error line naming the file, never with a traceback.

The maps, step counts and batch sizes that pass validation are few and small, so
the missions that do run share a handful of compiled functions.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from jaxnav import cli
from jaxnav.experiments.scenario import ROBOT_FIELDS, WEIGHT_FIELDS
from jaxnav.mission.planner import PLANNER_FIELDS, Planner
from jaxnav.planning.astar import WEIGHT_KINDS
from jaxnav.planning.route import PLANNER_KINDS

ROWS = ["@@@@@@@@", "@......@", "@..@@..@", "@......@", "@@@@@@@@"]
EXTREME = st.sampled_from(
    [math.inf, -math.inf, math.nan, 0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324,
     10**30, -(10**30), 2**63, -1]
)  # fmt: skip
JUNK = st.one_of(
    st.text(max_size=4),
    st.booleans(),
    st.lists(st.integers(-3, 3), max_size=2),
    st.dictionaries(st.sampled_from(["a", "x"]), st.integers(0, 2), max_size=1),
)
_SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}
FUZZ = settings(max_examples=12, **_SETTINGS)  # the main suite
LONG = settings(max_examples=300, **_SETTINGS)  # pytest -m slow


BAD = st.one_of(EXTREME, EXTREME, st.floats(), JUNK)  # what a mutation writes


def _good(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


# every key a generated file may hold: (section, key) -> strategy of good values;
# a list section ("obstacles", "planners") holds one table of these keys
SCENARIO_KEYS = {
    ("map", "rows"): st.just(ROWS),
    ("map", "resolution"): st.just(1.0),
    ("start", "x"): _good(1.3, 2.5),
    ("start", "y"): _good(1.3, 1.7),
    ("start", "theta"): _good(-4.0, 4.0),
    ("goal", "x"): _good(5.5, 6.7),
    ("goal", "y"): _good(3.3, 3.7),
    ("robot", "preset"): st.just("paper"),
    **{("robot", f): _good(0.25, 0.3) for f in ROBOT_FIELDS},
    **{("weights", f): _good(0.0, 1.0) for f in WEIGHT_FIELDS},
    ("planner", "global"): st.just("improved"),  # other kinds: other compiles
    ("planner", "max_time"): st.just(2.0),
    ("planner", "goal_tolerance"): _good(0.2, 1.0),
    ("planner", "sensor_range"): st.sampled_from([math.inf, 2.0]),
    ("planner", "stuck_time"): _good(0.5, 5.0),
    ("planner", "paper"): st.just(False),
    **{("planner", f): st.just(getattr(Planner(), f)) for f in PLANNER_FIELDS[1:]},
    ("obstacles", "x"): _good(4.0, 5.0),
    ("obstacles", "y"): _good(3.2, 3.7),
    ("obstacles", "radius"): _good(0.1, 0.3),
    ("obstacles", "vx"): _good(-0.2, 0.2),
    ("obstacles", "appear_at"): _good(0.0, 1.0),
}
SCENARIO_REQUIRED = {("map", "rows"), ("start", "x"), ("start", "y"),
                     ("goal", "x"), ("goal", "y")}  # fmt: skip
STUDY_KEYS = {
    ("study", "chunk"): st.just(1),
    ("study", "max_steps"): st.just(20),
    ("suite", "scenarios"): st.just(["room.toml"]),
    ("planners", "kind"): st.sampled_from(PLANNER_KINDS),
    ("planners", "weight"): st.sampled_from(WEIGHT_KINDS),
    ("planners", "lam"): _good(-2.0, 2.0),
    ("planners", "prune"): st.booleans(),
    **{("weights", f): st.lists(_good(0.0, 1.0), min_size=1, max_size=1)
       for f in WEIGHT_FIELDS[:-1]},
    ("weights", WEIGHT_FIELDS[-1]): st.lists(_good(0.0, 1.0), min_size=1, max_size=2),
}  # fmt: skip (at most 2 missions: chunks of 1 are a host loop each)
STUDY_REQUIRED = {("suite", "scenarios"), ("planners", "kind")}
_LISTS = ("obstacles", "planners")


@st.composite
def _files(draw, keys: dict, required: set):
    """A valid file (the required keys and some others, good values), then up to
    two mutations: a key set to an extreme number or junk, an unknown key, or a
    required key removed."""
    data: dict = {}
    for (section, key), good in keys.items():
        if (section, key) in required or draw(st.booleans()):
            data.setdefault(section, {})[key] = draw(good)
    for _ in range(draw(st.integers(0, 2))):
        section, key = draw(st.sampled_from(sorted(keys)))
        what = draw(st.sampled_from(["bad", "bad", "unknown", "remove"]))
        table = data.setdefault(section, {})
        if what == "bad":
            table[key] = draw(BAD)
        elif what == "unknown":
            table["colour"] = draw(JUNK)
        else:
            table.pop(key, None)
    for section in _LISTS:  # one [[table]] (or none, if it came out empty)
        if section in data:
            data[section] = [data[section]] if data[section] else []
    return data


SCENARIO = _files(SCENARIO_KEYS, SCENARIO_REQUIRED)
STUDY = _files(STUDY_KEYS, STUDY_REQUIRED)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v > 0 else "-inf")
            if (math.isinf(v))
            else repr(v)
        )
    if isinstance(v, int | str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return (
        "{"
        + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items())
        + "}"
    )


def _toml(data: dict) -> str:
    """TOML text of a two-level dict (lists of dicts as arrays of tables)."""
    out = []
    for name, section in data.items():
        if isinstance(section, list) and all(isinstance(t, dict) for t in section):
            for t in section:
                out.append(f"[[{name}]]")
                out += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in t.items()]
        elif isinstance(section, dict):
            out.append(f"[{name}]")
            out += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in section.items()]
        else:
            out.append(f"{json.dumps(name)} = {_toml_value(section)}")
    return "\n".join(out) + "\n"


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(argv)
    return status, out.getvalue(), err.getvalue()


def _strict(text: str):
    def refuse(constant):
        raise AssertionError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def _check(status: int, out: str, err: str, source: str) -> None:
    assert status in (0, 2), (status, err)
    event(f"exit {status}")
    if status == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("jaxnav: error: "), err
        assert source in lines[0] and out == "", err


@pytest.fixture(autouse=True)
def _no_cache(monkeypatch):
    monkeypatch.setenv(cli.NO_CACHE_ENV, "1")


def _scenario_run(data) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gen.toml"
        path.write_text(_toml(data), encoding="utf-8")
        status, out, err = _run(["simulate", str(path), "--json"])
        _check(status, out, err, "gen.toml")
        if status == 0:
            assert _strict(out)["reason"] in ("success", "collision", "stuck",
                                              "timeout")  # fmt: skip


def _study_run(data) -> None:
    room = {"map": {"rows": ROWS}, "start": {"x": 1.5, "y": 1.5}}
    room = _toml({**room, "goal": {"x": 6.5, "y": 3.5}, "planner": {"max_time": 2.0}})
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "room.toml").write_text(room, encoding="utf-8")
        path = Path(tmp) / "gen.toml"
        path.write_text(_toml(data), encoding="utf-8")
        status, out, err = _run(
            ["sweep", str(path), "--out", str(Path(tmp) / "out"), "--no-progress"]
        )
        _check(status, out, err, "gen.toml")
        if status == 0:
            _strict((Path(tmp) / "out" / "study.json").read_text(encoding="utf-8"))
            assert (Path(tmp) / "out" / "results.parquet").is_file()


@FUZZ
@given(SCENARIO)
def test_generated_scenarios_exit_0_with_strict_json_or_2_in_one_line(data):
    _scenario_run(data)


@FUZZ
@given(STUDY)
def test_generated_studies_exit_0_with_strict_json_or_2_in_one_line(data):
    _study_run(data)


@pytest.mark.slow
@LONG
@given(SCENARIO)
def test_many_generated_scenarios(data):
    _scenario_run(data)


@pytest.mark.slow
@LONG
@given(STUDY)
def test_many_generated_studies(data):
    _study_run(data)


def test_the_toml_writer_round_trips():
    import tomllib

    data = {"a": {"x": math.inf, "s": 'q"', "l": [1, -0.5]}, "o": [{"y": 2}, {}]}
    back = tomllib.loads(_toml(data))
    assert back["a"] == data["a"] and back["o"] == data["o"]
