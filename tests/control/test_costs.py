"""The evaluation terms: normalisation never produces NaN, |atan2| is accurate."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.control import costs
from jaxnav.control.dwa import COMPILER_OPTIONS

_abs_angle = jax.jit(costs.abs_angle, compiler_options=COMPILER_OPTIONS)


def test_normalize_is_finite_when_sums_and_ranges_are_zero():
    raw = jnp.zeros((5, 4)).at[:, 1].set(0.3)  # Vel constant, others zero
    adm = jnp.asarray([True, True, False, True, False])
    for mode in ("sum", "minmax"):
        out = np.asarray(costs.normalize(raw, adm, mode))
        assert np.all(np.isfinite(out))
        assert np.all(out[~np.asarray(adm)] == 0)
    np.testing.assert_allclose(
        np.asarray(costs.normalize(raw, adm, "sum"))[0, 1], 1 / 3
    )
    none = np.asarray(costs.normalize(raw, jnp.zeros(5, bool), "minmax"))
    assert np.all(none == 0)


def test_abs_angle_matches_numpy_arctan2_in_every_octant_and_at_the_axes():
    rng = np.random.default_rng(11)
    mag = rng.choice(np.float32([1e-30, 1e-6, 1e-2, 1.0, 1e3, 1e30]), (2, 20_000))
    y, x = (rng.normal(size=(2, 20_000)) * mag).astype(np.float32)
    axes = np.float32([[0, 0, 1, -1, 1, 1, -1, -1, 3], [1, -1, 0, 0, 1, -1, 1, -1, 3]])
    y, x = np.r_[y, axes[0]], np.r_[x, axes[1]]
    want = np.abs(np.arctan2(y.astype(np.float64), x.astype(np.float64)))
    got = np.asarray(_abs_angle(y, x), dtype=np.float64)
    np.testing.assert_allclose(got, want, rtol=0, atol=3e-7)
    assert float(_abs_angle(np.float32(0), np.float32(0))) == 0.0
