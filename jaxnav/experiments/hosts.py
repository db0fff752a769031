"""Several processes (hosts) of one run, joined by :func:`jax.distributed.initialize`.

A sweep started on ``N`` processes is ``N`` copies of the same command; JAX's
distributed runtime (its coordination service) connects them, and everything else
goes through the output folder they share:

* :func:`join` starts or joins the runtime, from arguments or the environment
  (:data:`COORDINATOR_ENV`, :data:`NUM_PROCESSES_ENV`, :data:`PROCESS_ID_ENV`; under
  Slurm, Open MPI or Kubernetes JAX finds them itself). It must run before any JAX
  computation.
* :func:`team` is ``(process_id, n_processes)``; :func:`share` the chunks a process
  runs (round-robin by number: deterministic, so a rerun takes the same ones).
* :func:`agree_min` and :func:`barrier` are the only collectives: the chunk size
  every process uses (the smallest any of them can hold) and "every process has
  written its parts" (then process 0 merges them). Single-process runs skip them.

A process that dies (``kill -9``, a lost host) loses only the chunk it was running:
JAX's coordination service notices the missing heartbeats and stops the other
processes (:data:`HEARTBEAT_ENV` seconds, default 100), and the same command run
again resumes from the parts on disk.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = [
    "COORDINATOR_ENV",
    "NUM_PROCESSES_ENV",
    "PROCESS_ID_ENV",
    "HEARTBEAT_ENV",
    "join",
    "team",
    "share",
    "agree_min",
    "barrier",
]

COORDINATOR_ENV = "JAX_COORDINATOR_ADDRESS"  # host:port of process 0 (read by JAX)
NUM_PROCESSES_ENV = "JAXNAV_NUM_PROCESSES"
PROCESS_ID_ENV = "JAXNAV_PROCESS_ID"
HEARTBEAT_ENV = "JAXNAV_HEARTBEAT_TIMEOUT"  # [s] how soon a dead process is noticed


def _env_int(name: str) -> int | None:
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"${name} = {text!r}: must be an integer") from None


def join(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    auto: bool = False,
    timeout_s: int = 300,
) -> tuple[int, int]:
    """Join the processes of a run (:func:`jax.distributed.initialize`) when asked
    to: ``auto`` or any of the three values given here or in the environment.

    Args:
        coordinator: ``host:port`` of process 0 (default ``$JAX_COORDINATOR_ADDRESS``).
        num_processes: how many processes (default ``$JAXNAV_NUM_PROCESSES``).
        process_id: this one's number in ``[0, num_processes)`` (default
            ``$JAXNAV_PROCESS_ID``).
        auto: join even when none is given (JAX's cluster detection: Slurm, Open
            MPI, Kubernetes).
        timeout_s: [s] how long to wait for the others to join.

    Returns:
        :func:`team` after joining (``(0, 1)`` when not asked to).

    Raises:
        ValueError: inconsistent values (one line).
    """
    coordinator = coordinator or os.environ.get(COORDINATOR_ENV) or None
    if num_processes is None:
        num_processes = _env_int(NUM_PROCESSES_ENV)
    if process_id is None:
        process_id = _env_int(PROCESS_ID_ENV)
    if not auto and coordinator is None and num_processes is None:
        if process_id is not None:
            raise ValueError("--process-id needs --num-processes and --coordinator")
        return 0, 1
    if num_processes is not None and num_processes < 1:
        raise ValueError(f"--num-processes = {num_processes}: must be >= 1")
    if process_id is not None and num_processes is not None:
        if not 0 <= process_id < num_processes:
            raise ValueError(
                f"--process-id = {process_id}: must be in [0, {num_processes})"
            )
    if num_processes == 1 and not auto:
        return 0, 1
    import jax

    kw = {}
    heartbeat = _env_int(HEARTBEAT_ENV)
    if heartbeat is not None:
        kw["heartbeat_timeout_seconds"] = max(heartbeat, 1)
    jax.distributed.initialize(
        coordinator, num_processes, process_id, initialization_timeout=timeout_s, **kw
    )
    return team()


def team() -> tuple[int, int]:
    """``(process_id, n_processes)`` of this run (``(0, 1)``: one process)."""
    import jax

    return jax.process_index(), jax.process_count()


def share(n_items: int, process_id: int, n_processes: int) -> list[int]:
    """The items (chunk numbers) process ``process_id`` of ``n_processes`` runs:
    ``process_id, process_id + n_processes, ...``."""
    return list(range(process_id, n_items, n_processes))


def agree_min(value: int) -> int:
    """The smallest ``value`` over all processes (every process must call it)."""
    import jax

    if jax.process_count() == 1:
        return int(value)
    from jax.experimental import multihost_utils

    values = multihost_utils.process_allgather(np.asarray(value, np.int64))
    return int(np.min(values))


def barrier(name: str) -> None:
    """Wait until every process has reached ``barrier(name)``."""
    import jax

    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)
