"""Shared test data (imported by the test modules; no fixtures, no state)."""

from __future__ import annotations

# 12 x 18 room with a 2 x 4 block in the middle: the A* path bends around it
ROOM_ROWS = (
    ["@" * 18]
    + ["@" + "." * 16 + "@"] * 3
    + ["@.......@@.......@"] * 4
    + ["@" + "." * 16 + "@"] * 3
    + ["@" * 18]
)
