"""The loss of the closed loop itself, and its gradient in the weights (JAX + host).

The mission scan of :mod:`jaxnav.mission.loop` runs with ``MissionConfig.soft``: the
DWA commands the softmax expectation of its admissible samples
(:func:`jaxnav.control.dwa.soft_select`, the temperature
``MissionParams.temperature`` in units of the admissible scores' standard
deviation) instead of their argmax, so the trajectory is differentiable in the
weights (with ``straight_through``, the loop drives the argmax and only the
gradient is the soft selection's: :func:`jaxnav.control.dwa.straight_through`).
Everything else runs as it happens: pop-up and moving discs, key-node
switching, route guidance, recovery modes, collision / arrival / stuck events, and
replanning, which :class:`~jaxnav.mission.replan.Replanner` serves on the host
between chunks of :data:`CHUNK` steps exactly as for the hard runs
(:func:`jaxnav.batch.simulate_flat`). Discrete events are piecewise constant in the
weights; their gradient is zero and is taken as zero (the new key nodes and route of
a replan are constants).

Per mission, with ``d(t)`` the remaining route at step ``t`` (distance to the current
key node plus the key-node polyline beyond it, as the loop's progress measure),
``d0 = d(0)``, ``S`` the step budget, ``gap(t)`` the robot disc's clearance to the
map and the active discs [m] and ``u(t) = [v, w]`` the command::

    L = arrival * sigmoid((r - goal_tolerance) / softness - 3)
                                             (a smooth miss: 0.047 on arrival)
      + time    * mean_t d(t) / d0           (area under the remaining route:
                                              earlier progress = sooner arrival)
      + final   * r / d0
      + collision * mean_t softness * softplus((margin - gap(t)) / softness) / margin
      + jerk    * mean_t (dv / (acc_v dt))^2 + (dw / (acc_w dt))^2

with ``r = |p_S - goal|``, or ``goal_tolerance`` for a mission that arrived: the
arrival is an event, and how far inside the tolerance circle its step ends (the
step length) would otherwise reward speed on every mission that arrives
(``docs/notes.md``, "Arrival held").

The barrier and jerk terms count the steps before the mission ended; after an
event the carry is frozen, so a robot that collided or got stuck keeps paying the
time term for the rest of the budget. Every term is finite: the loop never divides
by zero or returns ``inf``, and only the robot state carries gradient from one step
to the next (the loop's counters and metrics are held constant, so a robot at rest,
whose step length has an infinite derivative, adds no NaN).

Exploding gradients: a closed loop can amplify the state's cotangent from step to
step; at each chunk boundary a mission's state cotangent is bounded to a norm of
:data:`STATE_BOUND` (``LoopLoss.clipped`` counts where it was), and a chunk whose
gradient is not finite even so adds none, nor do the chunks before it
(``LoopLoss.dropped``).

Memory: each step is rematerialised (``jax.checkpoint``); the forward pass keeps
one carry per chunk on the host, and the backward pass recomputes one chunk at a
time from it, so memory grows with ``B x CHUNK`` carries and one step's
intermediates, not with the mission length.

Budget (:func:`robot_steps`): every simulated mission step counts once; a gradient
evaluation counts its forward steps :data:`GRAD_COST` times.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.control.clearance import lookup_clearance
from jaxnav.control.dwa import LOOP_COMPILER_OPTIONS
from jaxnav.mission import loop
from jaxnav.mission.replan import Replanner
from jaxnav.mission.spec import MissionConfig, MissionSpec
from jaxnav.tune.settings import LossWeights
from jaxnav.types import ClearanceMap, Weights

__all__ = [
    "CHUNK",
    "GRAD_COST",
    "TERMS",
    "LossWeights",
    "Group",
    "LoopLoss",
    "step_terms",
    "combine",
    "loop_loss",
    "robot_steps",
]

Array = Any
CHUNK = 50  # scan steps per compiled call (replanning happens between them)
# a gradient evaluation counts its forward mission-steps this often: the forward
# pass, and the backward pass that recomputes each chunk and runs its reverse
GRAD_COST = 3
TERMS = ("arrival", "time", "final", "collision", "jerk")
STATE_BOUND = 1e3  # bound of a mission's state cotangent at a chunk boundary
_FAR = 1e6


@dataclass(frozen=True, eq=False)
class Group:
    """Missions that share one static config (one compiled loop), NumPy side.

    Attributes:
        specs: :class:`~jaxnav.mission.spec.MissionSpec`, leaves with a leading
            ``M`` axis.
        cmaps: :class:`~jaxnav.types.ClearanceMap` stacked per mission.
        cfg: the hard :class:`~jaxnav.mission.spec.MissionConfig`.
        grids: the ``M`` static maps (for replanning).
        options: the ``M`` A* options (``None``: no replanning).
        names: a label per mission.
    """

    specs: MissionSpec
    cmaps: ClearanceMap
    cfg: MissionConfig
    grids: tuple
    options: tuple
    names: tuple

    @property
    def n(self) -> int:
        return len(self.names)

    def take(self, idx) -> Group:
        """The missions ``idx`` (in that order, repeats allowed)."""
        idx = np.asarray(idx, dtype=np.int64)
        pick = functools.partial(_take, idx=idx)
        return Group(
            jax.tree.map(pick, self.specs),
            jax.tree.map(pick, self.cmaps),
            self.cfg,
            tuple(self.grids[i] for i in idx),
            tuple(self.options[i] for i in idx),
            tuple(self.names[i] for i in idx),
        )


def _take(a, idx):
    return np.asarray(a)[idx]


class LoopLoss(NamedTuple):
    """What :func:`loop_loss` returns (NumPy)."""

    loss: np.ndarray  # f[B] per mission
    terms: np.ndarray  # f[B, len(TERMS)] the unweighted terms
    grad: Weights | None  # leaves f[B]: d loss_b / d weights_b
    steps: np.ndarray  # int[B] mission steps until each ended (or the budget)
    success: np.ndarray  # bool[B] the soft loop's own outcome
    collided: np.ndarray  # bool[B]
    key_idx: np.ndarray  # int[B] the key node reached
    n_braking: np.ndarray  # int[B] steps with no admissible sample
    discs_on: np.ndarray  # int[B] dynamic discs that became active
    clipped: np.ndarray  # int[B] chunk boundaries where the state cotangent was bound
    dropped: np.ndarray  # bool[B] a chunk's gradient was not finite (left out)


def _safe_norm(d, axis=-1):
    return jnp.sqrt(jnp.sum(d * d, axis=axis) + 1e-12)


def _remaining(pos, spec: MissionSpec, key_idx):
    """[m] distance to the current key node plus the key-node polyline beyond it."""
    keys = spec.keys
    seg = _safe_norm(keys.xy[1:] - keys.xy[:-1])
    valid = jnp.arange(seg.shape[0]) < keys.n_valid - 1
    seg = jnp.where(valid, seg, 0.0)
    tail = jnp.cumsum(seg[::-1])[::-1]  # tail[i]: polyline from node i to the goal
    tail = jnp.concatenate([tail, jnp.zeros((1,), tail.dtype)])
    return _safe_norm(pos - keys.xy[key_idx]) + tail[key_idx]


def step_terms(prev: loop.MissionCarry, new: loop.MissionCarry, spec, cmap, lw, dt):
    """Per-step loss integrands of one mission, f[4]: remaining route [m], barrier
    [m], jerk and whether the step ran (before the mission ended)."""
    robot = spec.robot
    pos = new.state.pose[:2]
    obs = spec.obstacles
    t = new.steps.astype(pos.dtype) * dt
    age = jnp.maximum(t - new.obs_t_on, 0.0)
    xy = obs.xy + obs.vel * age[:, None]
    d_dyn = _safe_norm(xy - pos[None, :]) - obs.radius
    dyn = jnp.min(jnp.where(new.obs_on, d_dyn, _FAR))
    gap = jnp.minimum(lookup_clearance(cmap, pos), dyn) - robot.radius
    s = lw.softness
    barrier = s * jax.nn.softplus((lw.margin - gap) / s)
    du = new.state.vel - prev.state.vel
    jerk = (du[0] / (robot.acc_v * dt)) ** 2 + (du[1] / (robot.acc_w * dt)) ** 2
    live = (~prev.done).astype(pos.dtype)
    rem = _remaining(pos, spec, new.key_idx)
    return jnp.stack([rem, barrier * live, jerk * live, live])


def _hold(c: loop.MissionCarry) -> loop.MissionCarry:
    """The carry with every leaf but the robot state held constant (module
    docstring)."""
    held = jax.tree.map(jax.lax.stop_gradient, c)
    return held._replace(state=c.state)


def _chunk_one(
    carry, spec, cmap, weights, lw, cfg: MissionConfig, n_steps: int, remat: bool = True
):
    """``n_steps`` checkpointed steps of one mission: ``(carry, f[4] sums)``."""

    def one(c, w):
        new, _ = loop.advance(c, spec, cmap, w, cfg, 1)
        new = _hold(new)
        return new, step_terms(c, new, spec, cmap, lw, cfg.dwa.dt)

    body = jax.checkpoint(one) if remat else one

    def scan_body(c, _):
        return body(c, weights)

    carry, terms = jax.lax.scan(scan_body, carry, None, length=n_steps)
    return carry, jnp.sum(terms, axis=0)


def _final_one(carry, spec, cmap, lw, d0):
    """Terminal terms of one mission, f[2]: the smooth miss indicator and the final
    goal distance / d0 (for a mission that arrived, those of a robot on the
    tolerance circle)."""
    d_goal = _safe_norm(carry.state.pose[:2] - spec.goal)
    tol = spec.params.goal_tolerance
    # arrival is an event, piecewise constant in the weights: how far inside the
    # circle the arrival step ends is the step length, so it would reward speed
    d_goal = jnp.where(carry.reason == loop.SUCCESS, tol, d_goal)
    # centred 3 softness past the tolerance: 0.047 on the circle
    miss = jax.nn.sigmoid((d_goal - tol - 3.0 * lw.softness) / lw.softness)
    return jnp.stack([miss, d_goal / d0])


def combine(sums, final, d0, lw, n_steps: int, margin):
    """The loss and its terms from the accumulated sums (any leading axes).

    Args:
        sums: f[..., 4] from :func:`step_terms`, summed over the budget.
        final: f[..., 2] terminal terms.
        d0: f[...] initial remaining route [m].
        lw: :class:`LossWeights`.
        n_steps: the step budget ``S``.
        margin: [m] the barrier's margin (normalises it).

    Returns:
        ``(loss f[...], terms f[..., 5])`` in :data:`TERMS` order.
    """
    time = sums[..., 0] / (n_steps * d0)
    collision = sums[..., 1] / (n_steps * margin)
    jerk = sums[..., 2] / n_steps
    terms = jnp.stack([final[..., 0], time, final[..., 1], collision, jerk], -1)
    w = jnp.stack([lw.arrival, lw.time, lw.final, lw.collision, lw.jerk])
    return terms @ w, terms


def _vmapped(fn, n_extra):
    return jax.vmap(fn, in_axes=(0, 0, 0, 0) + (None,) * n_extra)


@functools.partial(jax.jit, compiler_options=LOOP_COMPILER_OPTIONS)
def _init(specs, cmaps):
    carry = jax.vmap(loop.init_carry)(specs, cmaps)
    # the carry in the specs' float type (float64 under x64: the loop's init is
    # float32, its steps keep their inputs' type)
    f = jnp.result_type(specs.start.pose)
    carry = jax.tree.map(
        lambda a: a.astype(f) if jnp.issubdtype(a.dtype, jnp.floating) else a, carry
    )
    d0 = jax.vmap(lambda c, s: _remaining(c.state.pose[:2], s, c.key_idx))(carry, specs)
    return carry, d0


def _forward_impl(carry, specs, cmaps, weights, lw, cfg, n_steps, remat=True):
    one = functools.partial(_chunk_one, cfg=cfg, n_steps=n_steps, remat=remat)
    return _vmapped(one, 1)(carry, specs, cmaps, weights, lw)


_forward = jax.jit(
    _forward_impl,
    static_argnames=("cfg", "n_steps"),
    compiler_options=LOOP_COMPILER_OPTIONS,
)


@functools.partial(
    jax.jit,
    static_argnames=("cfg", "n_steps", "remat"),
    compiler_options=LOOP_COMPILER_OPTIONS,
)
def _backward(carry, specs, cmaps, weights, lw, g_state, g_sums, cfg, n_steps, remat):
    """Recompute one chunk from its first carry and pull the cotangents of its last
    state and of its sums back to its first state and to the weights."""

    def f(state, w):
        out, sums = _forward_impl(
            carry._replace(state=state), specs, cmaps, w, lw, cfg, n_steps, remat
        )
        return out.state, sums

    _, vjp = jax.vjp(f, carry.state, weights)
    return vjp((g_state, g_sums))


def _final(carry, specs, cmaps, lw, d0):
    return jax.vmap(_final_one, in_axes=(0, 0, 0, None, 0))(carry, specs, cmaps, lw, d0)


@functools.partial(
    jax.jit, static_argnames=("n_steps", "dt"), compiler_options=LOOP_COMPILER_OPTIONS
)
def _loss_and_cotangents(carry, specs, cmaps, lw, d0, sums, rest, scale, n_steps, dt):
    """Loss per mission and the cotangents of ``sum_b scale_b loss_b`` w.r.t. the
    final state and the accumulated sums; the ``rest`` steps not run (every mission
    done) add the frozen final carry's integrands."""

    def total(state, sums):
        c = carry._replace(state=state)
        tail = jax.vmap(step_terms, in_axes=(0, 0, 0, 0, None, None))(
            c, c, specs, cmaps, lw, dt
        )
        final = _final(c, specs, cmaps, lw, d0)
        sums = sums + rest * tail
        loss, terms = combine(sums, final, d0, lw, n_steps, lw.margin)
        return jnp.sum(scale * loss), (loss, terms)

    (_, (loss, terms)), (g_state, g_sums) = jax.value_and_grad(
        total, argnums=(0, 1), has_aux=True
    )(carry.state, sums)
    return loss, terms, g_state, g_sums


def _writable(tree):
    return jax.tree.map(np.array, tree)


def loop_loss(
    group: Group,
    weights: Weights,
    lw: LossWeights,
    temperature,
    scale=None,
    grad: bool = True,
    chunk: int = CHUNK,
    replan: bool = True,
    remat: bool = True,
    straight_through: bool = False,
) -> LoopLoss:
    """The closed-loop loss of a batch of missions, and its gradient.

    Args:
        group: ``B`` missions (:class:`Group`).
        weights: :class:`~jaxnav.types.Weights`, leaves f[B] (one setting per
            mission).
        lw: :class:`LossWeights`.
        temperature: the soft selection's temperature (scalar or f[B]).
        scale: f[B] the weight of each mission's loss in the objective whose
            gradient is returned (default 1 each): ``grad`` is the gradient of
            ``sum_b scale_b loss_b`` w.r.t. each mission's weights.
        grad: also compute the gradient (else the forward pass only).
        chunk: scan steps per compiled call.
        replan: serve replanning requests between chunks (as the hard runs do).
        remat: rematerialise every step in the backward pass (``jax.checkpoint``;
            else a chunk's backward pass keeps all its steps' intermediates).
        straight_through: drive the hard DWA's argmax and take the soft
            selection's gradient (:func:`jaxnav.control.dwa.straight_through`), so
            the loss is the hard trajectory's; else drive the soft selection.

    Returns:
        A :class:`LoopLoss` (the forward pass stops once every mission is done).
    """
    cfg = replace(group.cfg, soft=True, straight_through=straight_through)
    n = group.n
    specs = group.specs._replace(
        params=group.specs.params._replace(
            temperature=np.broadcast_to(np.float32(temperature), (n,)).copy()
        )
    )
    cmaps = group.cmaps
    scale = np.ones(n, np.float32) if scale is None else np.asarray(scale, np.float32)
    replanner = Replanner.for_batch(group.grids, group.options, cfg) if replan else None
    carry, d0 = _init(specs, cmaps)
    sums = jnp.zeros((n, 4), jnp.float32)
    saved = []
    run = 0
    total = -(-cfg.max_steps // chunk) * chunk  # the budget in whole chunks
    while run < total:
        saved.append((carry, specs))
        carry, part = _forward(carry, specs, cmaps, weights, lw, cfg=cfg, n_steps=chunk)
        sums = sums + part
        run += chunk
        if bool(np.all(np.asarray(carry.done))):
            break
        if replanner is not None and bool(np.any(np.asarray(carry.replan))):
            carry, specs = replanner(_writable(carry), _writable(specs))
    # steps past max_steps are frozen no-ops (the mission timed out); the chunks
    # not run (every mission done) add the frozen carry's integrands
    loss, terms, g_state, g_sums = _loss_and_cotangents(
        carry,
        specs,
        cmaps,
        lw,
        d0,
        sums,
        np.float32(total - run),
        scale,
        n_steps=total,
        dt=cfg.dwa.dt,
    )
    g = None
    clipped = np.zeros(n, np.int64)
    dropped = np.zeros(n, bool)
    if grad:
        g = jax.tree.map(jnp.zeros_like, weights)
        for c_in, sp in reversed(saved):
            g_state, g_w = _backward(
                c_in,
                sp,
                cmaps,
                weights,
                lw,
                g_state,
                g_sums,
                cfg=cfg,
                n_steps=chunk,
                remat=remat,
            )
            g_state, g, hit, bad = _bound(g_state, g, g_w)
            clipped = clipped + np.asarray(hit)
            dropped = dropped | np.asarray(bad)
        g = Weights(*(np.asarray(x) for x in g))
    met = loop.metrics(carry, cfg)
    return LoopLoss(
        loss=np.asarray(loss),
        terms=np.asarray(terms),
        grad=g,
        steps=np.asarray(carry.steps),
        success=np.asarray(met.success),
        collided=np.asarray(met.collided),
        key_idx=np.asarray(met.key_idx),
        n_braking=np.asarray(met.n_braking),
        discs_on=np.asarray(np.sum(np.asarray(carry.obs_on), axis=-1)),
        clipped=clipped,
        dropped=dropped,
    )


@jax.jit
def _bound(g_state, g, g_w):
    """Add a chunk's weight gradient ``g_w`` to ``g`` and bound each mission's state
    cotangent to a norm of :data:`STATE_BOUND` (a closed loop can amplify it from
    chunk to chunk, up to overflow); where either is not finite, the chunk adds
    nothing and the earlier chunks get no cotangent. Returns ``(g_state, g,
    bound bool[B], dropped bool[B])``."""
    flat = jnp.concatenate([g_state.pose, g_state.vel], axis=-1)
    w = jnp.stack(list(g_w), -1)
    ok = jnp.all(jnp.isfinite(flat), axis=-1) & jnp.all(jnp.isfinite(w), axis=-1)
    norm = jnp.sqrt(jnp.sum(jnp.where(ok[:, None], flat, 0.0) ** 2, axis=-1))
    factor = jnp.where(ok, jnp.minimum(1.0, STATE_BOUND / jnp.maximum(norm, 1e-30)), 0)
    g_state = jax.tree.map(
        lambda a: jnp.where(ok[:, None], a, 0.0) * factor[:, None], g_state
    )
    g = jax.tree.map(lambda a, b: a + jnp.where(ok, b, 0.0), g, g_w)
    return g_state, g, ok & (factor < 1.0), ~ok


def robot_steps(steps, grad: bool) -> int:
    """The budget a loss evaluation spends: the missions' steps (each until it
    ended), times :data:`GRAD_COST` with the gradient."""
    return int(np.sum(steps)) * (GRAD_COST if grad else 1)
