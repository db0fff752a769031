"""The room as a scenario dict, a scenario file and a small study (shared by the
study and sweep tests)."""

from __future__ import annotations

from tests.helpers import ROOM_ROWS

ROOM = {
    "map": {"rows": ROOM_ROWS},
    "start": {"x": 2.5, "y": 6.0},
    "goal": {"x": 15.5, "y": 6.0},
    "planner": {"max_time": 30.0},
}
STUDY = """
[study]
chunk = 8
[suite]
scenarios = ["room.toml"]
[[planners]]
kind = "traditional"
[[planners]]
name = "improved-lin2"
kind = "improved"
weight = "linear"
lam = 2.0
[weights]
heading = [0.2, 0.4]
clearance = [0.3, 0.5]
smooth = [0.0, 0.2]
"""


def toml_room() -> str:
    rows = ",\n  ".join(f'"{r}"' for r in ROOM_ROWS)
    return (
        f"[map]\nrows = [\n  {rows},\n]\n[start]\nx = 2.5\ny = 6.0\n"
        "[goal]\nx = 15.5\ny = 6.0\n[planner]\nmax_time = 30.0\n"
    )
