"""The JAX DWA step against the independent NumPy reference, and its properties:
admissibility, braking, finiteness, Fox's dist."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxnav import batch, presets
from jaxnav.control import dwa, dynamics, reference
from jaxnav.control.clearance import lookup_clearance
from jaxnav.maps.clearance import make_clearance_map
from jaxnav.maps.grid import make_grid
from jaxnav.types import DWAConfig, Obstacles, State, Weights

CFG = DWAConfig(dt=0.1, predict_time=1.0, n_v=3, n_w=5, max_obstacles=2)
CFG_MINMAX = DWAConfig(
    dt=0.1, predict_time=1.0, n_v=3, n_w=5, max_obstacles=2, normalize="minmax"
)
_select = jax.jit(dwa.select_control, static_argnames="cfg")
_lookup = jax.jit(lookup_clearance)


def _robot():
    f = functools.partial(jnp.asarray, dtype=jnp.float32)
    return presets.paper_robot()._replace(
        acc_v=f(1.0), acc_w=f(2.0), w_max=f(1.5), brake_v=f(2.0), brake_w=f(4.0),
        safety=f(0.1), clearance_cap=f(1.0),
    )  # fmt: skip


def _weights(rng):
    return Weights(*(jnp.float32(rng.uniform(0.05, 1.0)) for _ in range(4)))


def _cmap(seed):
    rng = np.random.default_rng(seed)
    return make_clearance_map(make_grid(rng.random((24, 24)) < 0.05, 0.25))


def _case(rng):
    state = State(
        jnp.asarray([*rng.uniform(0.8, 5.2, 2), rng.uniform(-3, 3)], jnp.float32),
        jnp.asarray([rng.uniform(0, 0.8), rng.uniform(-1.2, 1.2)], jnp.float32),
    )
    target = jnp.asarray(rng.uniform(0, 6, 2), jnp.float32)
    obstacles = Obstacles(
        xy=jnp.asarray(rng.uniform(0, 6, (2, 2)), jnp.float32),
        vel=jnp.asarray(rng.uniform(-0.5, 0.5, (2, 2)), jnp.float32),
        radius=jnp.asarray(rng.uniform(0.1, 0.4, 2), jnp.float32),
        active=jnp.asarray(rng.random(2) < 0.7),
    )
    return state, target, obstacles


def _term_tolerance(ref, cfg):
    """1e-5 in raw units: min-max normalisation divides errors by the range."""
    if cfg.normalize == "sum" or ref.admissible.sum() < 2:
        return 1e-5
    raw = ref.raw_terms[ref.admissible]
    span = raw.max(axis=0) - raw.min(axis=0)
    span = span[span > 0]
    return 1e-5 / min(1.0, span.min()) if span.size else 1e-5


def _is_clear_cut(ref, robot, cfg, margin=1e-4):
    """No score ties and no sample near an admissibility threshold."""
    dist = ref.arc_dist
    v, w = ref.vels[:, 0], ref.vels[:, 1]
    margins = np.concatenate(
        [
            ref.clearance - float(robot.safety),
            ref.arc_gaps.ravel() - float(robot.safety),
            2 * dist * float(robot.brake_v) - v * v,
            2 * dist * float(robot.brake_w) - w * w,
        ]
    )
    if np.any(np.abs(margins) < margin):
        return False
    scores = np.sort(ref.score[ref.admissible])[::-1]
    tie = 10 * _term_tolerance(ref, cfg)
    return len(scores) < 2 or scores[0] - scores[1] > max(margin, tie)


def _reference_cases(n_cases, cfg, seed):
    rng = np.random.default_rng(seed)
    robot = _robot()
    out, n_blocked = [], 0
    while len(out) < n_cases:
        cmap = _cmap(int(rng.integers(1 << 30)))
        state, target, obstacles = _case(rng)
        weights = _weights(rng)
        args = (state, target, obstacles, cmap, weights, robot, cfg)
        ref = reference.select_control(*args)
        blocked = ref.best < 0
        if blocked and n_blocked >= n_cases // 4:
            continue  # keep most cases with real selections
        if _is_clear_cut(ref, robot, cfg) and _term_tolerance(ref, cfg) < 1e-3:
            out.append((args, ref))
            n_blocked += blocked
    return out


def _check_against_reference(vel, info, ref, cfg):
    np.testing.assert_array_equal(np.asarray(info.admissible), ref.admissible)
    assert bool(info.any_admissible) == (ref.best >= 0)
    if ref.best >= 0:
        assert int(info.best) == ref.best
    np.testing.assert_allclose(np.asarray(vel), ref.vel, atol=1e-6)
    np.testing.assert_allclose(np.asarray(info.vels), ref.vels, atol=1e-6)
    np.testing.assert_allclose(np.asarray(info.clearance), ref.clearance, atol=1e-5)
    np.testing.assert_allclose(np.asarray(info.arc_dist), ref.arc_dist, atol=1e-5)
    np.testing.assert_allclose(np.asarray(info.raw_terms), ref.raw_terms, atol=1e-5)
    tol = _term_tolerance(ref, cfg)
    np.testing.assert_allclose(np.asarray(info.terms), ref.terms, atol=tol)
    adm = ref.admissible
    np.testing.assert_allclose(np.asarray(info.score)[adm], ref.score[adm], atol=tol)


@pytest.mark.parametrize("cfg", [CFG, CFG_MINMAX], ids=["sum", "minmax"])
def test_select_control_matches_numpy_reference(cfg):
    """Both the plain jit of the single-robot step and the production entry point
    (:func:`jaxnav.batch.select_controls_flat`, compiled with its fast-math options,
    one call over all cases with per-case maps) agree with the NumPy reference."""
    cases = _reference_cases(24, cfg, seed=7 if cfg.normalize == "sum" else 8)
    n_admissible = sum(ref.best >= 0 for _, ref in cases)
    assert n_admissible >= len(cases) // 2  # the comparison covers real selections
    for args, ref in cases:
        _check_against_reference(*_select(*args), ref, cfg)
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *[args[:5] for args, _ in cases])
    axes = (0, 0, 0, 0, 0, None)
    robot = cases[0][0][5]
    vels, infos = batch.select_controls_flat(*stacked, robot, cfg, in_axes=axes)
    for i, (_, ref) in enumerate(cases):
        info = jax.tree.map(lambda a, i=i: a[i], infos)
        _check_against_reference(vels[i], info, ref, cfg)


def test_jit_equals_eager():
    (args, _), *_ = _reference_cases(1, CFG, seed=11)
    vel, info = _select(*args)
    with jax.disable_jit():
        vel_e, info_e = dwa.select_control(*args)
    np.testing.assert_allclose(np.asarray(vel), np.asarray(vel_e), atol=1e-6)
    for a, b in zip(info, info_e, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=2e-6)


_state_strategy = st.tuples(
    st.floats(0.8, 5.2), st.floats(0.8, 5.2), st.floats(-math.pi, math.pi),
    st.floats(0.0, 1.0), st.floats(-1.5, 1.5), st.floats(0.0, 6.0), st.floats(0.0, 6.0),
)  # fmt: skip


@settings(deadline=None, max_examples=40)
@given(_state_strategy)
def test_selected_control_is_admissible_and_inside_the_window(values):
    x, y, th, v, w, tx, ty = values
    robot = _robot()
    cmap = _cmap(5)
    state = State(
        jnp.asarray([x, y, th], jnp.float32), jnp.asarray([v, w], jnp.float32)
    )
    obstacles = Obstacles(
        jnp.asarray([[x + 0.8, y], [0.0, 0.0]], jnp.float32),
        jnp.asarray([[-0.3, 0.0], [0.0, 0.0]], jnp.float32),
        jnp.asarray([0.3, 0.3], jnp.float32),
        jnp.asarray([True, False]),
    )
    target = jnp.asarray([tx, ty], jnp.float32)
    weights = presets.paper_weights()
    vel, info = _select(state, target, obstacles, cmap, weights, robot, CFG)
    vel = np.asarray(vel)
    assert np.all(np.isfinite(vel)) and np.all(np.isfinite(np.asarray(info.score)))
    if bool(info.any_admissible):
        lo, hi = (np.asarray(a) for a in dynamics.dynamic_window(state, robot, CFG))
        assert np.all(vel >= lo - 1e-6) and np.all(vel <= hi + 1e-6)
        assert 0.0 <= vel[0] <= float(robot.v_max) + 1e-6
        assert abs(vel[1]) <= float(robot.w_max) + 1e-6
        best = int(info.best)
        # never a colliding rollout while an admissible one exists
        assert bool(info.admissible[best])
        assert float(info.clearance[best]) >= float(robot.safety)
        adm_scores = np.asarray(info.score)[np.asarray(info.admissible)]
        assert float(info.score[best]) == adm_scores.max()
    else:
        brake = np.asarray(dynamics.braking_command(state, robot, CFG))
        np.testing.assert_array_equal(vel, brake)


@settings(deadline=None, max_examples=15)
@given(st.floats(0.0, 1.0), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))
def test_boxed_in_robot_gets_the_braking_command_without_nan(v, w, th):
    occ = np.ones((9, 9), bool)
    occ[4, 4] = False  # one free cell: clearance 0.125 m < radius + safety
    cmap = make_clearance_map(make_grid(occ, resolution=0.25))
    robot = _robot()
    state = State(
        jnp.asarray([1.125, 1.125, th], jnp.float32), jnp.asarray([v, w], jnp.float32)
    )
    obstacles = Obstacles(
        jnp.zeros((2, 2)), jnp.zeros((2, 2)), jnp.full((2,), 0.3), jnp.zeros(2, bool)
    )
    target = jnp.asarray([1.125, 1.125], jnp.float32)  # on the robot: atan2(0, 0)
    old = jax.config.jax_debug_nans
    jax.config.update("jax_debug_nans", True)
    try:
        vel, info = _select(
            state, target, obstacles, cmap, presets.paper_weights(), robot, CFG
        )
        vel = np.asarray(vel)
    finally:
        jax.config.update("jax_debug_nans", old)
    assert not bool(info.any_admissible)
    np.testing.assert_array_equal(
        vel, np.asarray(dynamics.braking_command(state, robot, CFG))
    )
    for leaf in jax.tree_util.tree_leaves(info):
        assert np.all(np.isfinite(np.asarray(leaf, dtype=np.float64)))


def _wall_scene():
    """2 m x 2 m room (0.05 m cells) with a wall whose face is at x = 1.8 m."""
    occ = np.zeros((40, 40), bool)
    occ[:, 36:] = True
    return make_clearance_map(make_grid(occ, resolution=0.05))


def _no_obstacles():
    return Obstacles(
        jnp.zeros((2, 2)), jnp.zeros((2, 2)), jnp.full((2,), 0.3), jnp.zeros(2, bool)
    )


def _state(x, y, th, v, w):
    return State(jnp.asarray([x, y, th], jnp.float32), jnp.asarray([v, w], jnp.float32))


def test_fox_dist_of_an_arc_straight_at_a_wall_is_the_free_distance_along_it():
    robot, cmap = _robot(), _wall_scene()
    look_ahead = float(robot.v_max) * CFG.dt * CFG.horizon
    ds = look_ahead / CFG.horizon
    for x0 in (0.9, 1.05, 1.2):
        state = _state(x0, 1.0, 0.0, 0.4, 0.0)
        _, info = _select(
            state, jnp.asarray([1.7, 1.0]), _no_obstacles(), cmap,
            presets.paper_weights(), robot, CFG,
        )  # fmt: skip
        vels = np.asarray(info.vels)
        straight = vels[:, 1] == 0.0
        assert straight.sum() == CFG.n_v  # w = 0 is the middle of the window
        # free distance: until the disc is radius + safety from the wall face
        free = 1.8 - x0 - float(robot.radius) - float(robot.safety)
        got = np.asarray(info.arc_dist)[straight]
        assert np.all(got <= free + 1e-5) and np.all(got > free - ds - 1e-5)
        # the same for every speed: no bias toward slow samples
        np.testing.assert_array_equal(got, got[0])


def test_fox_dist_of_an_arc_that_stays_clear_is_the_look_ahead():
    robot, cmap = _robot(), _wall_scene()
    look_ahead = float(robot.v_max) * CFG.dt * CFG.horizon
    # heading away from the wall, and a tight turn (radius v / w <= 0.2 m) in front
    # of it: every point of these arcs stays clear (checked densely below)
    for state in (_state(1.4, 1.0, math.pi, 0.4, 0.0), _state(0.9, 1.0, 0.0, 0.1, 1.3)):
        _, info = _select(
            state, jnp.asarray([0.2, 1.0]), _no_obstacles(), cmap,
            presets.paper_weights(), robot, CFG,
        )  # fmt: skip
        x, y, th = (float(a) for a in state.pose)
        for (v, w), d in zip(info.vels.tolist(), info.arc_dist.tolist(), strict=True):
            pts = reference.arc_points(x, y, th, v, w, look_ahead, 200)
            gaps = np.asarray(_lookup(cmap, jnp.asarray(pts, jnp.float32)))
            assert gaps.min() - float(robot.radius) > float(robot.safety)
            assert d == pytest.approx(look_ahead)


def test_rotation_in_place_scores_the_look_ahead_when_clear_and_zero_when_not():
    robot, cmap = _robot(), _wall_scene()
    look_ahead = float(robot.v_max) * CFG.dt * CFG.horizon
    for x0, expect in ((1.0, look_ahead), (1.55, 0.0)):  # 0.25 m < 0.3 m from the wall
        _, info = _select(
            _state(x0, 1.0, 0.0, 0.0, 0.0), jnp.asarray([0.2, 1.0]), _no_obstacles(),
            cmap, presets.paper_weights(), robot, CFG,
        )  # fmt: skip
        at_rest = np.asarray(info.vels)[:, 0] == 0.0
        assert at_rest.any()
        np.testing.assert_allclose(
            np.asarray(info.arc_dist)[at_rest], expect, atol=1e-6
        )
