"""The paper preset: the 63-sample window, 30 steps, NumPy float32 leaves."""

from __future__ import annotations

import numpy as np

from jaxnav import presets


def test_paper_preset_has_the_63_sample_window_and_30_steps():
    robot, weights, cfg = presets.preset("paper")
    assert (cfg.n_v, cfg.n_w, cfg.n_samples, cfg.horizon) == (3, 21, 63, 30)
    assert float(weights.heading) == np.float32(0.4)
    assert float(robot.w_max) == np.float32(np.radians(20.0))


def test_preset_leaves_are_numpy_float32_from_the_one_source():
    robot, weights, _ = presets.preset("paper")
    for leaf in (*robot, *weights):
        assert isinstance(leaf, np.float32)
    assert weights == tuple(np.float32(w) for w in presets.PAPER_WEIGHTS)
    assert robot == tuple(np.float32(v) for v in presets.PAPER_ROBOT)
    assert tuple(presets.PAPER_WEIGHTS) == (0.4, 0.1, 0.5, 0.2)
