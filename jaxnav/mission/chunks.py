"""The host side of a chunked run: scan a chunk, stop once every mission is done,
replan the missions that ask between chunks.

:func:`run_chunks` drives any compiled ``advance(carry, specs) -> (carry, rows)``
of ``chunk`` steps: one mission (:func:`jaxnav.mission.result.simulate`) or a
vmapped batch (:func:`jaxnav.batch.simulate_flat`), so both take the same steps,
replanning included. ``max_time`` is then a limit, not a cost.
"""

from __future__ import annotations

import jax
import numpy as np

__all__ = ["run_chunks"]


def run_chunks(advance, carry, specs, max_steps: int, chunk: int, replanner=None):
    """Advance until every mission is done or ``max_steps`` steps have run.

    Args:
        advance: ``advance(carry, specs) -> (carry, rows)``, ``chunk`` steps.
        carry: the initial :class:`~jaxnav.mission.loop.MissionCarry` (leading
            batch axes allowed).
        specs: the :class:`~jaxnav.mission.spec.MissionSpec` (same axes).
        max_steps: the step budget.
        chunk: steps per call of ``advance``.
        replanner: ``replanner(carry, specs) -> (carry, specs)`` on writable NumPy
            copies with a leading batch axis (added here for a single mission), or
            ``None``.

    Returns:
        ``(carry, rows, steps_run)``: the final carry, the NumPy rows of each
        chunk (time on the axis after the batch axes), and the steps executed.
    """
    batched = np.ndim(carry.steps) > 0
    rows, steps_run = [], 0
    while steps_run < max_steps:
        carry, part = advance(carry, specs)
        steps_run += chunk
        rows.append(np.asarray(part))
        if bool(np.all(np.asarray(carry.done))):
            break
        if replanner is not None and bool(np.any(np.asarray(carry.replan))):
            carry, specs = _replan(replanner, carry, specs, batched)
    return carry, rows, min(steps_run, max_steps)


def _replan(replanner, carry, specs, batched: bool):
    def writable(tree):
        return jax.tree.map(
            lambda a: np.array(a) if batched else np.array(a)[None], tree
        )

    carry, specs = replanner(writable(carry), writable(specs))
    if not batched:
        carry, specs = jax.tree.map(lambda a: a[0], (carry, specs))
    return carry, specs
