"""Several processes (hosts) of one run, joined by :func:`jax.distributed.initialize`.

A sweep started on ``N`` processes is ``N`` copies of the same command; JAX's
distributed runtime (its coordination service) connects them, and everything else
goes through the output folder they share:

* :func:`join` starts or joins the runtime, from arguments or the environment
  (:data:`COORDINATOR_ENV`, :data:`NUM_PROCESSES_ENV`, :data:`PROCESS_ID_ENV`; under
  Slurm, Open MPI or Kubernetes JAX finds them itself, :data:`CLUSTER_ENVS`). It must
  run before any JAX computation. It says what it waits for (``process I of N:
  joining the coordinator at HOST:PORT (timeout T s)``) and waits at most ``T``
  seconds: a process whose partners do not all join in time ends with status
  :data:`TIMEOUT_STATUS` and one line naming the coordinator, its number and what to
  check (JAX itself would abort it with a C++ stack trace a little later). Nothing
  is written before the join, so a process that times out leaves no parts behind.
  After the join every process checks that all were started with the same
  ``--num-processes``.
* :func:`requested` is what a run asks for, validated, without joining.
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
import sys
import threading
from collections.abc import Callable

import numpy as np

__all__ = [
    "COORDINATOR_ENV",
    "NUM_PROCESSES_ENV",
    "PROCESS_ID_ENV",
    "HEARTBEAT_ENV",
    "CLUSTER_ENVS",
    "TIMEOUT_STATUS",
    "cluster_environment",
    "requested",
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
# the cluster environments JAX detects by itself, by the variables that tell it so
# (jax._src.clusters: each needs all of its variables)
CLUSTER_ENVS = (
    ("Slurm", ("SLURM_JOB_ID", "SLURM_STEP_NODELIST", "SLURM_NTASKS", "SLURM_PROCID",
               "SLURM_LOCALID")),
    ("Open MPI", ("OMPI_MCA_orte_hnp_uri",)),
    ("Kubernetes", ("KUBERNETES_SERVICE_HOST",)),
)  # fmt: skip
TIMEOUT_STATUS = 2  # exit status of a process whose partners did not join in time
_JAX_GRACE = 10  # [s] JAX's own deadline this much later: the clean line comes first


def _env_int(name: str) -> int | None:
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"${name} = {text!r}: must be an integer") from None


def cluster_environment() -> str | None:
    """The cluster environment of :data:`CLUSTER_ENVS` this process runs in (the
    first whose variables are all set), or ``None``."""
    for name, variables in CLUSTER_ENVS:
        if all(v in os.environ for v in variables):
            return name
    return None


def _no_cluster(what: str) -> ValueError:
    found = [f"{name} (${', $'.join(v)})" for name, v in CLUSTER_ENVS]
    looked = ", ".join(found[:-1]) + " and " + found[-1]
    return ValueError(
        f"{what}: no cluster environment found (looked for {looked}); pass "
        "--coordinator HOST:PORT --num-processes N --process-id I, or set "
        f"${COORDINATOR_ENV}, ${NUM_PROCESSES_ENV} and ${PROCESS_ID_ENV}"
    )


def requested(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    auto: bool = False,
) -> tuple[str | None, int | None, int | None] | None:
    """What a run asks for: ``(coordinator, num_processes, process_id)`` from the
    arguments or the environment (``None`` where a cluster environment is to supply
    it), or ``None`` when it runs alone. Validates without joining.

    Raises:
        ValueError: inconsistent values, or one missing with no cluster environment
            to supply it (one line naming what was looked for and what to pass).
    """
    coordinator = coordinator or os.environ.get(COORDINATOR_ENV) or None
    if num_processes is None:
        num_processes = _env_int(NUM_PROCESSES_ENV)
    if process_id is None:
        process_id = _env_int(PROCESS_ID_ENV)
    if not auto and coordinator is None and num_processes is None:
        if process_id is not None:
            raise ValueError("--process-id needs --num-processes and --coordinator")
        return None
    if num_processes is not None and num_processes < 1:
        raise ValueError(f"--num-processes = {num_processes}: must be >= 1")
    if process_id is not None and num_processes is not None:
        if not 0 <= process_id < num_processes:
            raise ValueError(
                f"--process-id = {process_id}: must be in [0, {num_processes})"
            )
    if num_processes == 1 and not auto:
        return None
    missing = [
        flag
        for flag, value in (
            ("--coordinator", coordinator),
            ("--num-processes", num_processes),
            ("--process-id", process_id),
        )
        if value is None
    ]
    if missing and cluster_environment() is None and not _jax_detects():
        given = [f for f in ("--coordinator", "--num-processes", "--process-id")
                 if f not in missing]  # fmt: skip
        what = "--distributed" if auto else f"{' and '.join(given)} without "
        if not auto:
            what += " and ".join(missing)
        raise _no_cluster(what)
    return coordinator, num_processes, process_id


def _jax_detects() -> bool:
    """Whether JAX finds a cluster environment that :data:`CLUSTER_ENVS` does not
    name (a Cloud TPU pod); ``False`` when its detection cannot be asked."""
    params = _jax_cluster_params(None, None, None, 1)
    return params is not None and None not in params[:3]


def _jax_cluster_params(coordinator, num_processes, process_id, timeout_s):
    """JAX's own cluster detection (a private API, guarded): ``(coordinator,
    num_processes, process_id, local_device_ids)`` with what it found filled in, or
    ``None`` when it cannot be asked."""
    try:
        from jax._src.clusters import ClusterEnv

        return ClusterEnv.auto_detect_unset_distributed_params(
            coordinator, num_processes, process_id, None, None, timeout_s
        )
    except (ImportError, AttributeError, TypeError):
        return None


def _deadline(seconds: float, message: str) -> threading.Event:
    """Start a watchdog: unless the returned event is set within ``seconds``, it
    writes ``jaxnav: error: message`` to stderr and ends the process with
    :data:`TIMEOUT_STATUS` (the join is blocked in JAX's C++ client, which releases
    the GIL)."""
    done = threading.Event()

    def watch():
        if not done.wait(seconds):
            sys.stdout.flush()
            print(f"jaxnav: error: {message}", file=sys.stderr, flush=True)
            os._exit(TIMEOUT_STATUS)  # nothing to clean: no part, claim or lock yet

    threading.Thread(target=watch, name="jaxnav-join-deadline", daemon=True).start()
    return done


def _timeout_message(coordinator, num_processes, process_id, timeout_s) -> str:
    where = f"process {process_id} of {num_processes}"
    if process_id == 0:
        others = (
            "process 1 runs"
            if num_processes == 2
            else f"processes 1 to {num_processes - 1} run"
        )
        return (
            f"{where}: the other processes did not all join the coordinator at "
            f"{coordinator} within {timeout_s} s (--init-timeout): check that "
            f"{others} with --coordinator {coordinator} and the same "
            f"--num-processes {num_processes}, and that no firewall blocks the port"
        )
    return (
        f"{where}: the coordinator at {coordinator} did not start the run within "
        f"{timeout_s} s (--init-timeout): check that process 0 is running and "
        "reachable at that address, that every process has the same "
        f"--num-processes {num_processes}, and that no firewall blocks the port"
    )


def join(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    auto: bool = False,
    timeout_s: int = 300,
    notify: Callable[[str], None] | None = None,
) -> tuple[int, int]:
    """Join the processes of a run (:func:`jax.distributed.initialize`) when asked
    to: ``auto`` or any of the three values given here or in the environment
    (:func:`requested`).

    Args:
        coordinator: ``host:port`` of process 0 (default ``$JAX_COORDINATOR_ADDRESS``).
        num_processes: how many processes (default ``$JAXNAV_NUM_PROCESSES``).
        process_id: this one's number in ``[0, num_processes)`` (default
            ``$JAXNAV_PROCESS_ID``).
        auto: join even when none is given (JAX's cluster detection: Slurm, Open
            MPI, Kubernetes).
        timeout_s: [s] how long to wait for the others to join; then the process
            ends with status :data:`TIMEOUT_STATUS` and one line on stderr.
        notify: told ``"process I of N: joining the coordinator at HOST:PORT
            (timeout T s)"`` before the join.

    Returns:
        :func:`team` after joining (``(0, 1)`` when not asked to).

    Raises:
        ValueError: inconsistent values, no cluster environment to supply a missing
            one, or processes started with different ``num_processes`` (one line).
    """
    want = requested(coordinator, num_processes, process_id, auto)
    if want is None:
        return 0, 1
    if timeout_s < 1:
        raise ValueError(f"--init-timeout = {timeout_s}: must be >= 1 s")
    coordinator, num_processes, process_id = want
    local_ids = None
    if None in want:  # a cluster environment supplies the rest: ask JAX for it now
        found = _jax_cluster_params(*want, timeout_s)
        if found is not None:
            coordinator, num_processes, process_id, local_ids = found
    import jax

    kw = {}
    heartbeat = _env_int(HEARTBEAT_ENV)
    if heartbeat is not None:
        kw["heartbeat_timeout_seconds"] = max(heartbeat, 1)
    if local_ids is not None:
        kw["local_device_ids"] = local_ids
    show = [("?" if v is None else v) for v in (coordinator, num_processes, process_id)]
    if notify is not None:
        notify(f"process {show[2]} of {show[1]}: joining the coordinator at "
               f"{show[0]} (timeout {timeout_s} s)")  # fmt: skip
    done = _deadline(timeout_s, _timeout_message(*show, timeout_s))
    try:
        jax.distributed.initialize(
            coordinator,
            num_processes,
            process_id,
            initialization_timeout=timeout_s + _JAX_GRACE,
            **kw,
        )
    finally:
        done.set()
    _same_count(num_processes, show[0])
    return team()


def _same_count(num_processes: int | None, coordinator) -> None:
    """Every process of the run was started with the run's process count (JAX lets
    a process that asks for more join a smaller run)."""
    import jax

    count = jax.process_count()
    if num_processes is None or count == 1:
        return
    from jax.experimental import multihost_utils

    asked = multihost_utils.process_allgather(np.asarray(num_processes, np.int64))
    asked = sorted({int(n) for n in np.ravel(asked)})
    if asked != [count]:
        raise ValueError(
            f"process {jax.process_index()} of {num_processes}: the coordinator at "
            f"{coordinator} runs {count} processes, started with --num-processes "
            f"{' and '.join(map(str, asked))}: give every process the same "
            "--num-processes"
        )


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
