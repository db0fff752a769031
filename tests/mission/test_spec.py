"""Mission specs on the NumPy side: padding, leaf types, stacking, config sizing."""

from __future__ import annotations

import numpy as np

from jaxnav.experiments.scenario import ObstacleSpec
from jaxnav.mission.spec import (
    NEVER,
    MissionConfig,
    config_for,
    make_obstacles,
    make_params,
    make_spec,
    stack_pytrees,
)
from jaxnav.presets import paper_robot
from tests.helpers import ROOM_POPUP, room_scenario


def test_obstacles_are_padded_with_never_active_slots():
    obs = make_obstacles([ObstacleSpec(1.0, 2.0, trigger=3.0, appear_at=np.inf)], 3)
    assert obs.valid.tolist() == [True, False, False]
    assert obs.trigger.tolist() == [3.0, -1.0, -1.0]
    assert obs.appear_at[0] == np.float32(NEVER) and obs.appear_at[1] == NEVER
    assert all(leaf.dtype in (np.float32, bool) for leaf in obs)


def test_spec_leaves_are_numpy_and_stack_along_a_new_axis():
    cfg = MissionConfig(max_steps=10, max_key_nodes=4)
    spec = make_spec((0.5, 0.5, 0.0), (3.0, 1.0), [[2.0, 1.0], [3.0, 1.0]], [],
                     paper_robot(), make_params(), cfg)  # fmt: skip
    leaves = [spec.start.pose, spec.keys.xy, spec.robot.radius, spec.params.max_time]
    assert all(isinstance(leaf, np.ndarray | np.generic) for leaf in leaves)
    assert int(spec.keys.n_valid) == 2 and spec.keys.xy.shape == (4, 2)
    both = stack_pytrees([spec, spec])
    assert both.start.pose.shape == (2, 3) and both.keys.n_valid.tolist() == [2, 2]
    assert both.robot.radius.dtype == np.float32


def test_config_for_fits_the_scenario_steps_and_obstacle_slots():
    scen = room_scenario([ROOM_POPUP] * 5)
    cfg = config_for(scen, MissionConfig(max_steps=7))
    assert cfg.max_steps == 400  # 40 s at 0.1 s
    assert cfg.max_discs == 5  # every disc has a slot ...
    assert cfg.dwa.max_obstacles == 4  # ... and the robot sees the nearest 4
