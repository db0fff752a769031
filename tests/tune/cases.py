"""Shared tuning cases: the room's episodes, the weights and the static config (one
compile per function across the tune tests)."""

from __future__ import annotations

import numpy as np
import optax

from jaxnav.tune.surrogate import Episode, TuneConfig
from jaxnav.types import DWAConfig, State, Weights

DWA_CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=7)
CFG = TuneConfig(dwa=DWA_CFG, horizon=30)
GOAL = np.float32([15.5, 6.0])
OPT = optax.adam(0.1)


def episodes(poses) -> Episode:
    """Episodes from the poses toward GOAL, each starting at 0.3 m/s."""
    poses = np.asarray(poses, np.float32)
    b = len(poses)
    vel = np.tile(np.float32([0.3, 0.0]), (b, 1))
    return Episode(State(poses, vel), np.tile(GOAL, (b, 1)))


OPEN = episodes([[2.5, 3.0, 0.3], [3.0, 9.0, -0.4], [2.0, 6.0, 0.0], [4.0, 2.5, 0.8]])
# 0.55-0.6 m from a wall (0.15-0.2 m of gap for the robot's disc), some samples
# admissible: the collision penalty is active
NEAR_WALLS = episodes(
    [[1.6, 2.0, 0.0], [7.45, 3.0, 1.2], [16.4, 9.0, 1.57], [5.0, 1.6, 0.0]]
)
W0 = Weights(*np.float32([0.05, 0.6, 0.5, 0.1]))
