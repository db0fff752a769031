"""The host side of a chunked run: scan a chunk, stop once every mission is done,
replan the missions that ask between chunks.

:func:`run_chunks` drives any compiled ``advance(carry, specs) -> (carry, rows)``
of ``chunk`` steps: one mission (:func:`jaxnav.mission.result.simulate`) or a
vmapped batch (:func:`jaxnav.batch.simulate_flat`), so both take the same steps,
replanning included. ``max_time`` is then a limit, not a cost.

:func:`chunk_steps` is the same run as a generator that pauses after each call is
dispatched, and :func:`run_together` drives several such runs in turn: JAX
dispatches a call and returns at once, so one run's replanning on the host overlaps
another run's call on the devices, which would otherwise wait. Each run takes the
same calls as alone, so its results are the same, bit for bit.
"""

from __future__ import annotations

from collections.abc import Generator, Iterable

import jax
import numpy as np

__all__ = ["run_chunks", "chunk_steps", "run_together", "IN_FLIGHT", "SENSED_CHUNK"]

# runs in flight in :func:`run_together`: one computing while another's requests
# are served; more would only hold more batches in memory
IN_FLIGHT = 2
# [steps] per call of a sensed run (MissionConfig.sensor): its plans come from what
# it sees, so the host serves its requests within a second (at dt = 0.1 s)
SENSED_CHUNK = 10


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
    steps = chunk_steps(advance, carry, specs, max_steps, chunk, replanner)
    return run_together([steps])[0]


def chunk_steps(
    advance, carry, specs, max_steps: int, chunk: int, replanner=None
) -> Generator[None, None, tuple]:
    """:func:`run_chunks` as a generator: it yields after dispatching each call of
    ``advance`` (before waiting for its result) and returns what
    :func:`run_chunks` returns (``StopIteration.value``; :func:`run_together`)."""
    batched = np.ndim(carry.steps) > 0
    rows, steps_run = [], 0
    if replanner is not None and bool(np.any(np.asarray(carry.replan))):
        # requests at the start: a sensed robot's first plan, from its first scan
        carry, specs = _replan(replanner, carry, specs, batched)
    while steps_run < max_steps:
        carry, part = advance(carry, specs)
        steps_run += chunk
        yield  # the call runs; other runs dispatch theirs or replan meanwhile
        if part is not None:  # (a run that records no trajectory rows)
            rows.append(np.asarray(part))
        if bool(np.all(np.asarray(carry.done))):
            break
        if replanner is not None and bool(np.any(np.asarray(carry.replan))):
            carry, specs = _replan(replanner, carry, specs, batched)
    return carry, rows, min(steps_run, max_steps)


def run_together(runs: Iterable[Generator], in_flight: int = IN_FLIGHT) -> list:
    """Drive generators (:func:`chunk_steps`, or generators that ``yield from`` it)
    in turn, at most ``in_flight`` at a time, started in order as others finish
    (a run's inputs are made when it starts: pass a lazy iterable to keep fewer in
    memory). Returns their return values, in the order of ``runs``."""
    pending = iter(enumerate(runs))
    results: dict[int, object] = {}
    active: list[tuple[int, Generator]] = []

    def start():
        item = next(pending, None)
        if item is not None:
            active.append(item)
        return item

    def step(item):
        # a run that ends is replaced at once, and the new one dispatches its
        # first call before the other runs' host work, so the devices keep a call
        while item is not None:
            try:
                next(item[1])
                return
            except StopIteration as stop:
                results[item[0]] = stop.value
                active.remove(item)
                item = start()

    for _ in range(max(in_flight, 1)):
        start()
    while active:
        for item in list(active):
            step(item)
    return [results[i] for i in range(len(results))]


def _replan(replanner, carry, specs, batched: bool):
    def writable(tree):
        return jax.tree.map(
            lambda a: np.array(a) if batched else np.array(a)[None], tree
        )

    carry, specs = replanner(writable(carry), writable(specs))
    if not batched:
        carry, specs = jax.tree.map(lambda a: a[0], (carry, specs))
    return carry, specs
