"""The random suite: blocked scenarios and passable disc placement."""

from __future__ import annotations

import numpy as np

from jaxnav.experiments import random_suite
from jaxnav.maps.grid import GridMap, clearance_field


def _corridor_grid(width_rows: int):
    occ = np.ones((2 + width_rows, 12), dtype=bool)
    occ[1:-1, :] = False
    return GridMap(occ, 1.0, (0.0, 0.0))


def test_blocked_detects_a_disc_filling_a_one_cell_corridor():
    grid = _corridor_grid(1)  # centreline clearance 0.5 m
    start, goal = (0.5, 1.5), (11.5, 1.5)
    assert not random_suite.blocked(grid, start, goal, [], need=0.4)
    assert random_suite.blocked(grid, start, goal, [(6.0, 1.5, 0.3)], need=0.4)
    # a 3-cell corridor leaves 1.2 m beside a centred disc: passable
    wide = _corridor_grid(3)
    assert not random_suite.blocked(wide, (0.5, 2.5), (11.5, 2.5), [(6.0, 1.6, 0.3)],
                                   need=0.4)  # fmt: skip


def test_passable_placement_leaves_room_around_every_disc():
    found = 0
    for seed in range(6):
        sc = random_suite.study_scenario(seed, density=0.2, placement="passable")
        if sc is None:
            continue
        grid, start, goal, obs = sc
        found += 1
        field = clearance_field(grid)
        assert len(obs) == 4
        for o in obs:
            # nearest cell centre's clearance minus the half-diagonal bounds it
            r, c = int(o.y), int(o.x)
            assert field[r, c] >= 0.3 + 0.8 - 0.75
            assert np.hypot(o.x - start[0], o.y - start[1]) >= random_suite.TRIGGER
        discs = [(o.x, o.y, o.radius) for o in obs]
        assert not random_suite.blocked(grid, start[:2], goal, discs, 0.4)
    assert found >= 2
