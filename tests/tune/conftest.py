"""The room's clearance map and the paper robot, shared by the tune tests."""

from __future__ import annotations

import pytest

from jaxnav.maps.clearance import make_clearance_map
from jaxnav.presets import paper_robot
from tests.helpers import room_scenario


@pytest.fixture(scope="module")
def room():
    return make_clearance_map(room_scenario().grid), paper_robot()
