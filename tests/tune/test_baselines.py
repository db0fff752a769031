"""The black-box baselines: each stays within its budget, counts robot-steps like
the tuner, improves on a known objective, and is skipped cleanly without its
package."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from jaxnav.tune import baselines as bl

TARGET = np.log10([0.3, 0.05, 0.6, 0.1])


def _score(calls):
    """A fake hard evaluation: objective 1 - distance of log10 weights to TARGET;
    every candidate costs 100 robot-steps."""

    def score(ws):
        calls.append(len(ws))
        out = []
        for w in np.asarray(ws):
            obj = 1.0 - float(np.linalg.norm(np.log10(w) - TARGET))
            out.append((obj, 100, {"objective": obj}))
        return out

    return score


@pytest.mark.parametrize("method", bl.METHODS)
def test_each_baseline_stays_within_its_budget(method):
    if bl.available(method) is not None:
        pytest.skip(bl.available(method))
    calls = []
    res = bl.run_baseline(
        method, _score(calls), budget=4000, cost_hint=100, seed=0, batch=8
    )
    assert res.robot_steps <= 4000 and res.robot_steps == 100 * len(res.trials)
    assert len(res.trials) >= 16  # the budget holds 40; a grid uses 2^4
    assert res.best.objective == max(t.objective for t in res.trials)
    low, high = 0.01, 1.0
    w = np.array([t.weights for t in res.trials])
    assert np.all((w >= low * (1 - 1e-9)) & (w <= high * (1 + 1e-9)))


@pytest.mark.parametrize("method", ["random", "cmaes", "optuna"])
def test_searches_beat_their_first_batch(method):
    if bl.available(method) is not None:
        pytest.skip(bl.available(method))
    res = bl.run_baseline(method, _score([]), budget=6400, cost_hint=100, seed=1)
    first = max(t.objective for t in res.trials[:8])
    assert res.best.objective >= first
    if method != "random":
        assert res.best.objective > first


def test_grid_points_cover_the_box_log_spaced():
    pts = bl.grid_points(3, 0.01, 1.0)
    assert pts.shape == (81, 4)
    np.testing.assert_allclose(np.unique(pts), [0.01, 0.1, 1.0])


def test_a_missing_package_skips_its_baseline(monkeypatch):
    real = importlib.util.find_spec

    def fake(name, *a, **k):
        return None if name in ("cma", "optuna") else real(name, *a, **k)

    monkeypatch.setattr(importlib.util, "find_spec", fake)
    assert "pip install" in bl.available("cmaes")
    assert bl.run_baseline("optuna", _score([]), 1000, 100) is None
    assert bl.available("grid") is None
    with pytest.raises(ValueError, match="baseline must be one of"):
        bl.run_baseline("bayes", _score([]), 1000, 100)
