"""Study files: every key validated, errors naming the file, key and value."""

from __future__ import annotations

import pytest

from jaxnav.experiments import study
from jaxnav.experiments.scenario import ScenarioError
from tests.experiments.rooms import toml_room

WEIGHTS = ("heading", "velocity", "clearance", "smooth")


def _parse(tmp_path, **sections):
    (tmp_path / "room.toml").write_text(toml_room(), encoding="utf-8")
    data = {"suite": {"scenarios": ["room.toml"]}, **sections}
    return study.parse_study(data, source="s.toml", base_dir=tmp_path)


@pytest.mark.parametrize(
    "sections, needle",
    [
        ({"weights": {"alpha": [1.0]}}, "weights.alpha = [1.0]: unknown key"),
        ({"weights": {"smooth": [0.1, -1]}}, "weights.smooth[1] = -1"),
        ({"weights": {"heading": []}}, "weights.heading = []"),
        ({"weights": {"heading": ["x"]}}, "weights.heading[0] = 'x'"),
        ({"study": {"chunk": 0}}, "study.chunk = 0"),
        ({"study": {"chunk": 2.5}}, "study.chunk = 2.5"),
        ({"planners": [{"kind": "dijkstra"}]}, "planners[0].kind = 'dijkstra'"),
        ({"planners": [{"kind": "improved", "weight": "cubic"}]}, "planners[0].weight"),
        ({"planners": [{"kind": "improved"}, {"kind": "improved"}]}, "used twice"),
        ({"suite": {"scenarios": ["nope.toml"]}}, "suite.scenarios[0] = 'nope.toml'"),
        ({"suite": {"random": {"seed": 1}}}, "suite.random.n is required"),
        ({"suite": {}}, "needs scenarios"),
        ({"study": {"chunk": 2**40}}, "study.chunk = 1099511627776: must be <="),
        ({"study": {"max_steps": 10**10}}, "study.max_steps = 10000000000"),
        ({"suite": {"random": {"n": 10**9}}}, "suite.random.n = 1000000000"),
        ({"suite": {"random": {"n": 1, "max_time": 1e9}}}, "max_time = 1000000000.0"),
        ({"suite": {"random": {"n": 1, "density": 0.5}}}, "random.density = 0.5"),
        ({"planners": [{"kind": "improved", "lam": 710.0}]}, "planners[0].lam = 710.0"),
        ({"planners": [{"kind": "improved", "lam": 10**400}]}, "planners[0].lam"),
        ({"weights": {"smooth": [float("inf")]}}, "weights.smooth[0] = inf"),
        ({"weights": {"clearance": 1e300}}, "weights.clearance = 1e+300"),
        ({"weights": dict.fromkeys(WEIGHTS, [0.1] * 20)}, "160,000 crossed"),
    ],
)
def test_bad_study_names_file_key_and_value(tmp_path, sections, needle):
    with pytest.raises(ScenarioError) as err:
        _parse(tmp_path, **sections)
    assert str(err.value).startswith("s.toml: ") and "\n" not in str(err.value)
    assert needle in str(err.value)
