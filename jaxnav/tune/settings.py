"""The settings of a tuning run, NumPy only: what a study's ``[tune]`` table holds
(:class:`TuneSettings`), the loss's weights (:class:`LossWeights`) and the names
each choice may take.

They live apart from :mod:`jaxnav.tune.search` and :mod:`jaxnav.tune.closed_loop`
(which re-export them) so that reading a tuning study
(:mod:`jaxnav.experiments.tune_study`) imports no jax or optax. That is also why
:data:`OPTIMIZERS` is a list of names and not a lookup in optax:
:func:`jaxnav.tune.search.make_optimizer` builds them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "ESTIMATORS",
    "OPTIMIZERS",
    "PARAMS",
    "SCHEDULES",
    "LossWeights",
    "TuneSettings",
]

Array = Any  # jax.Array or np.ndarray
PARAMS = ("log", "softplus")
ESTIMATORS = ("soft", "straight_through")
SCHEDULES = ("constant", "linear", "geometric")
# the optimisers of optax >= 0.2 (optax.<name>(learning_rate)) that follow a gradient
# alone: optax's other callables are transforms (clip, ema, ...) or need the loss's
# value in their update (lbfgs, polyak_sgd)
OPTIMIZERS = (
    "adabelief",
    "adadelta",
    "adafactor",
    "adagrad",
    "adam",
    "adamax",
    "adamaxw",
    "adamw",
    "amsgrad",
    "fromage",
    "lamb",
    "lars",
    "lion",
    "nadam",
    "nadamw",
    "novograd",
    "optimistic_gradient_descent",
    "radam",
    "rmsprop",
    "sgd",
    "sm3",
    "yogi",
)


class LossWeights(NamedTuple):
    """The loss's weights and shape parameters (leaves: new values never
    recompile). See :mod:`jaxnav.tune.closed_loop`."""

    arrival: Array
    time: Array
    final: Array
    collision: Array
    jerk: Array
    margin: Array  # [m] clearance below which the barrier grows
    softness: Array  # [m] width of the barrier's softplus and the arrival sigmoid

    @classmethod
    def default(cls) -> LossWeights:
        """The weights chosen by their correlation with the hard outcome
        (``studies/tuning/tune_weights.py``, README): arrival 1, time 0, final 1,
        collision 1, jerk 0; margin 0.1 m, softness 0.05 m."""
        f = np.float32
        return cls(f(1.0), f(0.0), f(1.0), f(1.0), f(0.0), f(0.1), f(0.05))

    @classmethod
    def every_term(cls) -> LossWeights:
        """Every term on (arrival 1, time 1, final 0.5, collision 1, jerk 0.01)."""
        f = np.float32
        return cls(f(1.0), f(1.0), f(0.5), f(1.0), f(0.01), f(0.1), f(0.05))


@dataclass(frozen=True)
class TuneSettings:
    """The ``[tune]`` table (see :mod:`jaxnav.experiments.tune_study`)."""

    optimizer: str = "adam"  # one of OPTIMIZERS
    learning_rate: float = 0.1
    steps: int = 20
    batch_size: int = 8  # training missions per start and step
    starts: int = 3  # start 0: the paper's weights; others log-uniform draws
    seed: int = 0
    temperature: tuple[float, float] = (1.0, 0.2)  # first and last step
    schedule: str = "geometric"
    param: str = "log"
    clip: float = 1.0  # per-start gradient norm bound (0: none)
    mission_clip: float = 0.0  # per-mission gradient bound, before the mean (0: none)
    estimator: str = "soft"  # the loop's command: soft, or hard with the soft gradient
    checkpoint_every: int = 5
    select_every: int = 0  # also judge every start's weights every this many steps
    exploit: float = 0.0  # restart jitter [log weight] of the starts judged below
    #   the best candidate so far, at each select point (0: off)
    init_low: float = 0.05  # the random starts' box (log-uniform)
    init_high: float = 1.0
    loss: LossWeights = field(default_factory=LossWeights.default)

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"TuneSettings.optimizer must be one of {OPTIMIZERS}")
        if self.param not in PARAMS:
            raise ValueError(f"TuneSettings.param must be one of {PARAMS}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"TuneSettings.schedule must be one of {SCHEDULES}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"TuneSettings.estimator must be one of {ESTIMATORS}")
        if self.exploit < 0 or (self.exploit > 0 and self.select_every <= 0):
            raise ValueError(
                "TuneSettings.exploit must be >= 0, and > 0 only with select_every > 0"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["loss"] = {k: float(v) for k, v in self.loss._asdict().items()}
        d["temperature"] = list(self.temperature)
        return d
