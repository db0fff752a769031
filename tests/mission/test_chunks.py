"""run_together: runs in turn, at most ``in_flight`` at once, results in order."""

import numpy as np
import pytest

from jaxnav.mission.chunks import chunk_steps, run_chunks, run_together


def _run(name, n_calls, log):
    """A fake run: ``n_calls`` dispatches, each followed by its host work."""
    log.append((name, "start"))
    for k in range(n_calls):
        log.append((name, "dispatch", k))
        yield
        log.append((name, "host", k))
    return name


@pytest.mark.parametrize("in_flight", [1, 2, 3])
def test_runs_take_turns_and_return_in_order(in_flight):
    log = []
    lengths = {"a": 3, "b": 1, "c": 2, "d": 2}
    runs = (_run(k, n, log) for k, n in lengths.items())  # lazy: made as they start
    assert run_together(runs, in_flight) == list(lengths)
    # every run's own events in order, complete
    for k, n in lengths.items():
        mine = [e[1:] for e in log if e[0] == k]
        assert mine == [("start",)] + [
            x for j in range(n) for x in (("dispatch", j), ("host", j))]  # fmt: skip
    # never more than in_flight runs between their start and their last host work
    live, most = set(), 0
    for e in log:
        if e[1] == "start":
            live.add(e[0])
        most = max(most, len(live))
        if e[1] == "host" and e[2] == lengths[e[0]] - 1:
            live.discard(e[0])
    assert most == min(in_flight, len(lengths))
    if in_flight >= 2:  # a's host work waits until b has dispatched its call
        assert log.index(("b", "dispatch", 0)) < log.index(("a", "host", 0))
        if in_flight == 2:  # b ends; c takes its place and dispatches before a's
            assert log.index(("c", "dispatch", 0)) < log.index(("a", "host", 1))
    else:  # one at a time: a finishes before b starts
        assert log.index(("a", "host", 2)) < log.index(("b", "start"))


class _Carry:
    def __init__(self, steps, done, replan):
        self.steps, self.done, self.replan = steps, done, replan


def test_chunk_steps_returns_what_run_chunks_returns():
    # a mission done after 3 chunks of 10 steps, with a budget of 100 steps
    def advance(carry, specs):
        steps = carry.steps + 10
        return _Carry(steps, steps >= 30, np.zeros_like(steps)), steps[:, None]

    start = _Carry(np.zeros(2), np.zeros(2, bool), np.zeros(2, bool))
    carry, rows, steps_run = run_chunks(advance, start, None, 100, 10)
    assert steps_run == 30 and len(rows) == 3
    np.testing.assert_array_equal(carry.steps, [30, 30])
    gen = chunk_steps(advance, start, None, 100, 10)
    (again,) = run_together([gen])
    assert again[2] == 30 and len(again[1]) == 3
