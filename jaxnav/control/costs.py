"""The four DWA evaluation terms, their normalisation and the weighted sum (JAX).

``E = alpha Head + beta Vel + gamma Dist + phi Head_smooth`` (paper eq. 7 and eq. 10),
evaluated for the ``N`` velocity samples of one robot. Raw terms (all larger is
better, all finite):

* ``Head``: ``(pi - |a|) / pi`` in ``[0, 1]``, ``a`` the angle between the rollout's
  final heading and the direction from its final position to the target (the
  ``180 deg - theta`` form of Fox et al.; ``a = 0`` when the final position is the
  target).
* ``Vel``: the sampled linear velocity ``v`` [m/s].
* ``Dist``: Fox et al.'s ``dist(v, w)``, the arc length along the sample's
  curvature ``w / v`` to the last point before the first one closer than the safety
  distance to an obstacle, over the common look-ahead ``L = v_max T``
  (``DWAInfo.arc_dist``, see :func:`jaxnav.control.dwa.select_control`), capped at
  ``robot.clearance_cap`` [m] so that far-away obstacles stop mattering. Arcs that
  miss an obstacle score high, arcs into it low, whatever the speed (why not the
  clearance of a fixed-time rollout: docs/notes.md).
* ``Head_smooth``: ``1 / (1 + d)`` in ``(0, 1]`` with ``d`` [m] the minimum distance
  from the arc points reached within the horizon and the pose at ``T`` to the
  target (the current key node): smooth, positive, closer is better.

Normalisation runs over the admissible samples only; inadmissible samples get
normalised terms 0. ``"sum"`` (Fox et al., default) divides each term by its sum, which
presumes non-negative terms (true for ``v_min >= 0``); ``"minmax"`` maps each term's
admissible range to ``[0, 1]``. A zero sum or range gives 0 for that term, never NaN.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxnav.types import RobotParams, Weights

__all__ = [
    "TERM_NAMES",
    "abs_angle",
    "heading_term",
    "velocity_term",
    "clearance_term",
    "smooth_term",
    "raw_terms",
    "term_scale",
    "normalize",
    "weighted_sum",
]

TERM_NAMES = ("heading", "velocity", "clearance", "smooth")
_BIG = 1e30  # finite stand-in for +-inf in masked reductions


def abs_angle(y, x):
    """``|atan2(y, x)|`` in ``[0, pi]`` (elementwise, float32, absolute error below
    about 2e-7 rad).

    Cephes' single-precision ``atanf`` (range reduction to ``|t| <= tan(pi / 8)`` and a
    degree-9 odd polynomial) in plain arithmetic and selects: XLA:CPU emits
    ``jnp.arctan2`` as scalar code while this vectorises. ``(0, 0)`` gives 0.
    """
    ay, ax = jnp.abs(y), jnp.abs(x)
    hi = jnp.maximum(ax, ay)
    lo = jnp.minimum(ax, ay)
    t = lo / jnp.where(hi > 0.0, hi, 1.0)  # in [0, 1]
    big = t > 0.41421356  # tan(pi / 8)
    u = jnp.where(big, (t - 1.0) / (t + 1.0), t)
    z = u * u
    poly = ((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z
    r = (poly - 3.33329491539e-1) * z * u + u + jnp.where(big, jnp.pi / 4, 0.0)
    r = jnp.where(ay > ax, jnp.pi / 2 - r, r)
    return jnp.where(x < 0.0, jnp.pi - r, r)


def heading_term(x_end, y_end, cos_end, sin_end, target):
    """Head for each sample: ``(pi - |angle to target|) / pi``.

    Args:
        x_end, y_end: f32[N] final rollout position [m].
        cos_end, sin_end: f32[N] cos and sin of the final heading.
        target: f32[2] local target [m].

    Returns:
        f32[N] in ``[0, 1]``.
    """
    ux = target[0] - x_end
    uy = target[1] - y_end
    angle = abs_angle(cos_end * uy - sin_end * ux, cos_end * ux + sin_end * uy)
    return (jnp.pi - angle) / jnp.pi


def velocity_term(vels):
    """Vel for each sample: the linear velocity. ``vels`` f32[N, 2] -> f32[N]."""
    return vels[:, 0]


def clearance_term(arc_dist, robot: RobotParams):
    """Dist for each sample: ``min(arc_dist, clearance_cap)``. f32[N] [m]."""
    return jnp.minimum(arc_dist, robot.clearance_cap)


def smooth_term(d_min):
    """Head_smooth for each sample: ``1 / (1 + d_min)``.

    Args:
        d_min: f32[N] minimum distance [m] from the sample's horizon points (see
            :mod:`jaxnav.control.dwa`) to the target (the current key node).

    Returns:
        f32[N] in ``(0, 1]``.
    """
    return 1.0 / (1.0 + jnp.maximum(d_min, 0.0))


def raw_terms(
    x_end, y_end, cos_end, sin_end, vels, arc_dist, d_min, target, robot: RobotParams
):
    """The four raw terms, f32[N, 4] in the order of :data:`TERM_NAMES`.

    Args:
        x_end, y_end: f32[N] final rollout position [m].
        cos_end, sin_end: f32[N] cos and sin of the final heading.
        vels: f32[N, 2] sampled ``[v, w]``.
        arc_dist: f32[N] Fox's dist along each sample's curvature [m].
        d_min: f32[N] minimum distance from each sample's horizon points to the
            target [m].
        target: f32[2] local target / key node [m].
        robot: limits (uses ``clearance_cap``).
    """
    return jnp.stack(
        [
            heading_term(x_end, y_end, cos_end, sin_end, target),
            velocity_term(vels),
            clearance_term(arc_dist, robot),
            smooth_term(d_min),
        ],
        axis=1,
    )


def term_scale(robot: RobotParams):
    """f32[4]: the largest value of each raw term (Head 1, Vel ``v_max``, Dist
    ``clearance_cap``, Head_smooth 1), the divisors of ``"fixed"`` normalisation."""
    one = jnp.ones((), jnp.float32)
    return jnp.stack([one, robot.v_max * one, robot.clearance_cap * one, one])


def normalize(raw, admissible, mode: str = "sum", scale=None):
    """Normalise each term over the admissible samples.

    Args:
        raw: f32[N, K] raw terms.
        admissible: bool[N].
        mode: ``"sum"`` (divide by the admissible sum), ``"minmax"`` (map the
            admissible range to [0, 1]) or ``"fixed"`` (divide by ``scale``: a
            weight then means the same whatever the samples are).
        scale: f32[K] for ``"fixed"`` (:func:`term_scale`).

    Returns:
        f32[N, K]; 0 for inadmissible samples and for terms whose admissible sum
        (``"sum"``) or range (``"minmax"``) is 0.
    """
    adm = admissible[:, None]
    if mode == "sum":
        total = jnp.sum(jnp.where(adm, raw, 0.0), axis=0, keepdims=True)
        ok = total != 0.0
        out = raw / jnp.where(ok, total, 1.0)
        return jnp.where(adm & ok, out, 0.0)
    if mode == "minmax":
        lo = jnp.min(jnp.where(adm, raw, _BIG), axis=0, keepdims=True)
        hi = jnp.max(jnp.where(adm, raw, -_BIG), axis=0, keepdims=True)
        span = hi - lo
        ok = span > 0.0
        out = (raw - lo) / jnp.where(ok, span, 1.0)
        return jnp.where(adm & ok, out, 0.0)
    if mode == "fixed":
        return jnp.where(adm, raw / scale[None, :], 0.0)
    raise ValueError(
        f"costs.normalize: mode must be 'sum', 'minmax' or 'fixed', got {mode!r}"
    )


def weighted_sum(terms, weights: Weights):
    """``E = alpha Head + beta Vel + gamma Dist + phi Head_smooth``: [N, 4] -> [N]."""
    return (
        weights.heading * terms[:, 0]
        + weights.velocity * terms[:, 1]
        + weights.clearance * terms[:, 2]
        + weights.smooth * terms[:, 3]
    )
