"""Gradient search on the closed-loop loss: several starts at once, temperature
annealing, positive weights, any optax optimiser, checkpoints that resume.

:func:`tune` runs ``steps`` optimiser steps of ``starts`` weight vectors together:
each step draws a minibatch of training missions (by the seed and the step number
only, so a resumed run draws the same ones), runs every start on it in one batched
call of :func:`jaxnav.tune.closed_loop.loop_loss` (starts x missions, vmapped), and
applies one optax update to the stacked ``[starts, 4]`` parameters (elementwise
optimisers keep the starts independent; the gradient is clipped per start).

``mission_clip`` bounds each mission's own gradient (in the unconstrained
parameters' units) before the minibatch mean. A closed loop is chaotic near a
contact or a recovery: there a mission's pathwise gradient can be 10^5 times the
median one and points anywhere, so without the bound a few such missions set the
direction of the whole step (``docs/notes.md``, "Gradients that one mission
decides"). With it each mission moves the step by at most ``mission_clip / k``.
Measured on tune_robust.toml it made the tuned weights worse (README): those
missions near a contact also carry the collision signal. Off by default.

``estimator = "straight_through"`` drives the hard DWA's argmax in the loss's
forward pass and takes the soft selection's gradient in its backward pass
(:func:`jaxnav.control.dwa.straight_through`): the loss is then that of the
trajectories the hard DWA drives. Measured on tune_spread's training suite, its
direction agrees with the soft loop's and its per-mission gradients are larger still
(``docs/notes.md``, "The straight-through estimator").

Weights stay positive through a fixed map of unconstrained parameters
(:func:`from_raw`): ``"log"`` (``w = exp(r)``, the default: the DWA's argmax and the
soft selection ignore the weights' overall scale, and in log space that scale is one
direction the loss's gradient never moves) or ``"softplus"``. The temperature
follows :func:`temperature_at` (constant, linear or geometric from the first value to
the last).

``exploit > 0`` (with ``select_every > 0``) spends what the selection already pays
for: at each select point every start's weights are judged with the hard DWA on the
training suite (the candidates the tuned weights are picked from, so no extra
budget), and each start judged below the best candidate so far restarts from that
candidate, each weight multiplied by ``exp(exploit * z)``, ``z ~ N(0, 1)`` drawn from
the seed and the step, with its optimiser state reset (the exploit and explore steps
of population-based training, Jaderberg et al. 2017). A start the gradient leads
astray then costs at most ``select_every`` steps. Off by default.

:class:`TuneState` is everything a run needs to go on; :func:`save_state` and
:func:`load_state` write it atomically and read it back.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxnav.atomic import atomic_path
from jaxnav.tune.closed_loop import loop_loss, robot_steps
from jaxnav.tune.settings import (
    ESTIMATORS,
    OPTIMIZERS,
    PARAMS,
    SCHEDULES,
    TuneSettings,
)
from jaxnav.types import Weights

__all__ = [
    "ESTIMATORS",
    "OPTIMIZERS",
    "PARAMS",
    "SCHEDULES",
    "TuneSettings",
    "TuneState",
    "make_optimizer",
    "temperature_at",
    "to_raw",
    "from_raw",
    "initial_weights",
    "minibatch",
    "init_state",
    "exploit",
    "tune_step",
    "tune",
    "save_state",
    "load_state",
    "normalized",
    "candidates",
    "training_objective",
]

_MIN = 1e-4  # weights below this start at it


def make_optimizer(name: str, learning_rate: float) -> optax.GradientTransformation:
    """``optax.<name>(learning_rate)`` for a name of
    :data:`~jaxnav.tune.settings.OPTIMIZERS`, e.g. ``"adam"``, ``"sgd"``, ``"adamw"``.

    Raises:
        ValueError: the name is none of them, or this optax lacks it.
    """
    fn = getattr(optax, name, None) if name in OPTIMIZERS else None
    try:
        opt = fn(learning_rate) if callable(fn) else None
        if isinstance(opt, optax.GradientTransformation):
            opt.init(np.zeros(4, np.float32))  # a bad learning rate may fail only here
    except (TypeError, AttributeError, ValueError):
        opt = None
    if not isinstance(opt, optax.GradientTransformation):
        raise ValueError(
            f"optimizer = {name!r}: not an optax optimiser taking a learning rate "
            f"(one of {', '.join(OPTIMIZERS)})"
        )
    return opt


def temperature_at(settings: TuneSettings, step: int) -> float:
    """The temperature of step ``step`` (0-based) of ``settings.steps``."""
    a, b = settings.temperature
    frac = step / max(settings.steps - 1, 1)
    if settings.schedule == "constant":
        return float(a)
    if settings.schedule == "linear":
        return float(a + (b - a) * frac)
    return float(a * (b / a) ** frac)


def to_raw(weights, param: str = "log") -> np.ndarray:
    """Unconstrained parameters f[..., 4] of weights f[..., 4] (below 1e-4: 1e-4)."""
    w = np.maximum(np.asarray(weights, np.float64), _MIN)
    if param == "log":
        return np.log(w)
    return w + np.log(-np.expm1(-w))  # softplus^-1


def from_raw(raw, param: str = "log") -> np.ndarray:
    """The weights (> 0) of unconstrained parameters, and ``dw / draw``."""
    raw = np.asarray(raw, np.float64)
    if param == "log":
        w = np.exp(raw)
        return w, w
    w = np.logaddexp(0.0, raw)
    return w, 0.5 * (1.0 + np.tanh(0.5 * raw))  # sigmoid, no overflow


def normalized(weights) -> np.ndarray:
    """Weights f[..., 4] scaled so that heading + velocity + clearance = 1, as the
    paper's (the DWA's choice does not depend on the overall scale)."""
    w = np.asarray(weights, np.float64)
    return w / np.sum(w[..., :3], axis=-1, keepdims=True)


def initial_weights(settings: TuneSettings, first) -> np.ndarray:
    """f[starts, 4]: ``first`` (the paper's weights), then log-uniform draws in
    ``[init_low, init_high]^4`` from the seed."""
    rng = np.random.default_rng([settings.seed, 1])
    lo, hi = np.log(settings.init_low), np.log(settings.init_high)
    draws = np.exp(rng.uniform(lo, hi, (settings.starts - 1, 4)))
    return np.concatenate([np.asarray(first, np.float64)[None], draws])


def minibatch(settings: TuneSettings, step: int, sizes) -> np.ndarray:
    """The training missions of step ``step``, fixed by the seed and the step:
    about ``batch_size`` indices into the concatenated groups of ``sizes`` missions,
    drawn without replacement, a fixed count from each group (in proportion to its
    size, at least 1), so every step has the same shapes (one compile)."""
    rng = np.random.default_rng([settings.seed, 2, step])
    sizes = np.asarray(sizes, np.int64)
    share = settings.batch_size * sizes / sizes.sum()
    counts = np.minimum(np.maximum(np.round(share).astype(np.int64), 1), sizes)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    picks = [
        o + np.sort(rng.choice(n, size=k, replace=False))
        for o, n, k in zip(offsets, sizes, counts, strict=True)
    ]
    return np.concatenate(picks)


@dataclass
class TuneState:
    """A run in progress: ``step`` steps done."""

    step: int
    raw: np.ndarray  # f[starts, 4]
    opt_state: object  # the optax state (a pytree of arrays)
    history: list  # per step: {"step", "temperature", "loss": [starts], ...}
    robot_steps: int  # budget spent so far
    path: list  # per step: the weights f[starts, 4] before it


def init_state(settings: TuneSettings, first) -> TuneState:
    raw = to_raw(initial_weights(settings, first), settings.param)
    opt = make_optimizer(settings.optimizer, settings.learning_rate)
    return TuneState(0, raw, opt.init(jnp.asarray(raw, jnp.float32)), [], 0, [])


def _shrink(g: np.ndarray, bound: float) -> np.ndarray:
    """f[..., 1]: the factor that bounds each row of ``g`` f[..., 4] to ``bound``."""
    norm = np.linalg.norm(g, axis=-1, keepdims=True)
    return np.minimum(1.0, bound / np.maximum(norm, 1e-30))


def _clip(g: np.ndarray, bound: float) -> np.ndarray:
    return g if bound <= 0 else g * _shrink(g, bound)


def exploit(state: TuneState, settings: TuneSettings, judge):
    """At a select point (``settings.exploit > 0`` and ``state.step`` a multiple of
    ``select_every``), restart every start judged below the best candidate so far
    from that candidate, jittered (module docstring); otherwise nothing.

    Args:
        state: the run so far (before step ``state.step``).
        settings: the settings.
        judge: ``judge(weights f[K, 4]) -> f[K]``, the score of each normalised
            setting (higher is better; the hard DWA's objective on the training
            suite). It sees the select points' weights in :func:`candidates`'
            order; the first best wins ties, as in the final pick.

    Returns:
        ``(state, info)``: the state with the restarted starts' parameters and
        optimiser state (rows) replaced, and ``None`` or ``{"scores": f[S] the
        starts' scores here, "best": the best score so far, "restarted": [start
        indices]}``.
    """
    every = settings.select_every
    if settings.exploit <= 0 or every <= 0 or state.step % every:
        return state, None
    here = weights_of(state, settings)
    pool = np.concatenate(select_points(state, settings) + [here])
    scores = np.asarray(judge(pool), np.float64)
    mine = scores[-len(here) :]
    best = int(np.argmax(scores))
    lose = mine < scores[best]
    info = {
        "scores": mine.tolist(),
        "best": float(scores[best]),
        "restarted": np.flatnonzero(lose).tolist(),
    }
    if not lose.any():
        return state, info
    rng = np.random.default_rng([settings.seed, 3, state.step])
    jitter = np.exp(settings.exploit * rng.standard_normal(here.shape))
    raw = np.array(state.raw, np.float64)
    raw[lose] = to_raw(pool[best] * jitter[lose], settings.param)
    # the restarted rows forget their moments: fresh optimiser state for them
    fresh = make_optimizer(settings.optimizer, settings.learning_rate).init(
        jnp.asarray(raw, jnp.float32)
    )
    mask = jnp.asarray(lose)

    def row(old, new):
        old = jnp.asarray(old)
        if old.ndim == 0 or old.shape[0] != len(lose):
            return old  # e.g. the step count, shared by every start
        m = mask.reshape((-1,) + (1,) * (old.ndim - 1))
        return jnp.where(m, jnp.asarray(new, old.dtype), old)

    opt_state = jax.tree.map(row, state.opt_state, fresh)
    return replace(state, raw=raw, opt_state=opt_state), info


def tune_step(
    state: TuneState, settings: TuneSettings, objective, judge=None
) -> TuneState:
    """One optimiser step of every start.

    Args:
        state: the run so far.
        settings: the settings.
        objective: ``objective(weights f[S, 4], temperature, step) -> (loss f[S],
            grad f[S, 4], robot_steps, info dict)``: the mean loss of each start on
            the step's minibatch and its gradient w.r.t. the weights.
        judge: as for :func:`exploit`; needed when ``settings.exploit > 0``. The
            path records the weights it judged, the step starts from the
            restarted ones.
    """
    opt = make_optimizer(settings.optimizer, settings.learning_rate)
    before = weights_of(state, settings)
    restart = None
    if settings.exploit > 0:
        if judge is None:
            raise ValueError("tune: exploit > 0 needs a judge")
        state, restart = exploit(state, settings, judge)
    w, dw = from_raw(state.raw, settings.param)
    temp = temperature_at(settings, state.step)
    loss, grad_w, spent, info = objective(w, temp, state.step)
    g = _clip(np.asarray(grad_w, np.float64) * dw, settings.clip)
    if not np.all(np.isfinite(g)):
        raise FloatingPointError(f"tune: non-finite gradient at step {state.step}")
    # optax on jax float32 arrays only (NumPy operands would round differently
    # after a resume, whose state is loaded as NumPy)
    g32 = jnp.asarray(g, jnp.float32)
    updates, opt_state = opt.update(g32, state.opt_state, jnp.asarray(state.raw))
    raw = np.asarray(optax.apply_updates(state.raw, updates), np.float64)
    row = {
        "step": state.step,
        "temperature": temp,
        "loss": [float(x) for x in loss],
        "grad_norm": [float(x) for x in np.linalg.norm(g, axis=-1)],
        **info,
    }
    if restart is not None:
        row["exploit"] = restart
    return TuneState(
        step=state.step + 1,
        raw=raw,
        opt_state=opt_state,
        history=state.history + [row],
        robot_steps=state.robot_steps + int(spent),
        path=state.path + [before.tolist()],
    )


def tune(
    settings: TuneSettings,
    objective,
    first,
    state: TuneState | None = None,
    on_step: Callable[[TuneState], None] | None = None,
    judge=None,
) -> TuneState:
    """Run (or go on with) the gradient search to ``settings.steps`` steps.

    Args:
        settings: the settings.
        objective: as for :func:`tune_step`.
        first: the first start's weights (the paper's).
        state: a saved state to go on from (default: a fresh one).
        on_step: called after every step (progress, checkpoints).
        judge: as for :func:`exploit` (with ``settings.exploit > 0``).

    Returns:
        The final :class:`TuneState`; the weights of each start are
        ``from_raw(state.raw)[0]``.
    """
    state = init_state(settings, first) if state is None else state
    while state.step < settings.steps:
        state = tune_step(state, settings, objective, judge)
        if on_step is not None:
            on_step(state)
    return state


def save_state(state: TuneState, path) -> None:
    """Write a :class:`TuneState` atomically (``.npz``: arrays and a JSON part)."""
    leaves = jax.tree.leaves(state.opt_state)
    meta = {
        "step": state.step,
        "history": state.history,
        "robot_steps": state.robot_steps,
        "path": state.path,
    }
    arrays = {f"opt_{i}": np.asarray(a) for i, a in enumerate(leaves)}
    with atomic_path(Path(path)) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, raw=state.raw, meta=np.array(json.dumps(meta)), **arrays)


def load_state(path, settings: TuneSettings, first) -> TuneState | None:
    """The state saved at ``path`` (``None`` when there is none or it does not fit
    these settings' shapes)."""
    path = Path(path)
    if not path.is_file():
        return None
    fresh = init_state(settings, first)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            raw = np.asarray(z["raw"], np.float64)
            leaves, treedef = jax.tree.flatten(fresh.opt_state)
            new = [np.asarray(z[f"opt_{i}"]) for i in range(len(leaves))]
    except (OSError, ValueError, KeyError):
        return None
    if raw.shape != fresh.raw.shape:
        return None
    opt_state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in new])
    return TuneState(
        meta["step"],
        raw,
        opt_state,
        meta["history"],
        meta["robot_steps"],
        meta["path"],
    )


def weights_of(state: TuneState, settings: TuneSettings) -> np.ndarray:
    """f[starts, 4] the current weights, normalised (:func:`normalized`)."""
    return normalized(from_raw(state.raw, settings.param)[0])


def select_points(state: TuneState, settings: TuneSettings) -> list:
    """Each start's weights f[S, 4] (normalised) before steps ``0, select_every,
    2 select_every, ...`` of the steps done (none when ``select_every`` is 0)."""
    if settings.select_every <= 0:
        return []
    every = settings.select_every
    return [np.asarray(state.path[k]) for k in range(0, len(state.path), every)]


def candidates(state: TuneState, settings: TuneSettings) -> np.ndarray:
    """f[K, 4] the weights the tuned ones are picked from (normalised, distinct):
    every start's final weights and, with ``select_every > 0``, its weights before
    steps ``0, select_every, 2 select_every, ...`` (step 0: where it started)."""
    rows = [weights_of(state, settings)] + select_points(state, settings)
    out, seen = [], set()
    for w in np.concatenate(rows):
        key = tuple(np.float32(w).tolist())
        if key not in seen:
            seen.add(key)
            out.append(w)
    return np.array(out)


def as_weights(w) -> Weights:
    """A row f[4] as :class:`~jaxnav.types.Weights` of floats."""
    return Weights(*(float(x) for x in w))


def training_objective(groups, settings: TuneSettings):
    """The objective :func:`tune` descends on a training suite: each start's mean
    closed-loop loss (:func:`jaxnav.tune.closed_loop.loop_loss`, the settings' loss
    weights) over the step's :func:`minibatch`, its gradient w.r.t. the weights
    and the robot-steps spent; every start and mission of a group in one batched
    call (starts x missions).

    Args:
        groups: the training suite (:class:`~jaxnav.tune.closed_loop.Group` s).
        settings: the settings (batch size, seed, loss weights).

    Returns:
        ``objective(weights f[S, 4], temperature, step)`` as :func:`tune_step`
        takes it.
    """
    sizes = [g.n for g in groups]
    offsets = np.cumsum([0] + sizes)
    ste = settings.estimator == "straight_through"

    def objective(w, temperature, step):
        idx = minibatch(settings, step, sizes)
        s, k = len(w), len(idx)
        loss, grad = np.zeros(s), np.zeros((s, 4))
        spent, ok, clipped, dropped, bounded = 0, 0, 0, 0, 0
        # d weights / d raw of each start: the bound is in the raw units
        dw = from_raw(to_raw(w, settings.param), settings.param)[1]
        for gi, g in enumerate(groups):
            local = idx[(idx >= offsets[gi]) & (idx < offsets[gi + 1])] - offsets[gi]
            if not len(local):
                continue
            m = len(local)
            sub = g.take(np.tile(local, s))  # start-major: [S * m]
            ws = Weights(*np.repeat(np.float32(w), m, axis=0).T)
            res = loop_loss(sub, ws, settings.loss, temperature,
                            scale=np.full(s * m, 1.0 / k),
                            straight_through=ste)  # fmt: skip
            loss += res.loss.reshape(s, m).sum(axis=1) / k
            gw = np.stack([np.asarray(x) for x in res.grad], -1).reshape(s, m, 4)
            if settings.mission_clip > 0:  # each mission's own gradient, raw units
                f = _shrink(gw * k * dw[:, None, :], settings.mission_clip)
                gw = gw * f
                bounded += int((f < 1.0).sum())
            grad += gw.sum(axis=1)
            spent += robot_steps(res.steps, grad=True)
            ok += int(res.success.sum())
            clipped += int((res.clipped > 0).sum())
            dropped += int(res.dropped.sum())
        info = {
            "soft_success": ok / (s * k),
            "clipped": clipped,
            "dropped": dropped,
            "mission_clipped": bounded,
        }
        return loss, grad, spent, info

    return objective
