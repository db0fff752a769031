"""Memory estimates and the memory budget (plain Python: no NumPy, no jax).

Before a run allocates anything large (planning on a map, its clearance field, a
batch of missions), its peak resident memory is estimated from its inputs as a list
of :class:`Need`, each naming the input that causes it; :func:`check` refuses an
estimate above the budget with one line naming the largest need's input, e.g.
``room.toml: map.file = 'floor.yaml' (4000 x 4000 cells): needs about 3.1 GiB
(...), more than the memory budget of 2 GiB (--memory-budget)``.

The model: peak = :data:`RUNTIME` + everything held + the largest transient. The
coefficients were measured with ``studies/bench/memory.py`` (peak RSS against map
cells, steps and batch size) on a 2-core x86-64 CPU with JAX 0.10.2; they round up.
``jaxnav simulate`` and ``jaxnav sweep`` share the budget (``--memory-budget``,
default :func:`default_budget`).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable
from typing import NamedTuple

__all__ = [
    "MemoryBudgetError",
    "Need",
    "map_needs",
    "batch_needs",
    "sensed_needs",
    "peak_bytes",
    "check",
    "parse_size",
    "format_size",
    "default_budget",
    "resolve_budget",
]

KiB, MiB, GiB = 2**10, 2**20, 2**30

RUNTIME = 640 * MiB  # the interpreter, NumPy, SciPy, JAX and compiling a mission
MAP_CELL = 8  # held per map cell: the map and the planner's cached copies
PLAN_CELL = 56  # transient per map cell: A* and its configuration space
FIELD_BUILD_CELL = 48  # transient per field cell: the exact distance transform
FIELD_CELL = 4  # held per field cell: a float32 clearance field on the host
DEVICE_FIELD_CELL = 20  # per field cell and copy: the field on the device + corners
STEP = 60  # per mission and step: its trajectory row (device, host, concatenation)
MISSION = 64 * KiB  # per mission in a batch: the DWA's working set
ROW = 2 * KiB  # per mission of a sweep: its row before and after the run
# a sensed mission (jaxnav.sense), per mission of a batch:
KNOWN_CELL = 6  # per map cell: the robot's own map (copies in the carry, on the
# host between chunks) and the world's grid its lidar casts against
LOCAL_CELL = 48  # per field cell of the local clearance's block, every step
WINDOW_CELL = 32  # per map cell of the marking window, every scan
BEAM = 32  # per beam: the cast and the reading


class MemoryBudgetError(ValueError):
    """An estimate exceeds the memory budget; the message names the input."""


class Need(NamedTuple):
    """One part of an estimate.

    Attributes:
        what: what is allocated (``"clearance field"``).
        bytes: how much.
        cause: the input that causes it (``"s.toml: map.file = 'x.map' (...)"``);
            ``""`` for a fixed overhead of the run that no input sets (counted,
            never named as the cause).
        transient: freed again before the next part (only the largest transient
            counts toward the peak).
    """

    what: str
    bytes: int
    cause: str
    transient: bool = False


def map_needs(map_cells: int, field_cells: int, cause: str) -> list[Need]:
    """The needs of one map: held (the map, its clearance field) and transient
    (global planning, building the field).

    Args:
        map_cells: the grid's cells.
        field_cells: its clearance field's cells
            (:func:`jaxnav.maps.clearance.field_shape`).
        cause: the input, e.g. ``"s.toml: map.file = 'x.map' (300 x 200 cells)"``.
    """
    return [
        Need("map", MAP_CELL * map_cells, cause),
        Need("clearance field", FIELD_CELL * field_cells, cause),
        Need("global planning", PLAN_CELL * map_cells, cause, transient=True),
        Need("building the field", FIELD_BUILD_CELL * field_cells, cause, True),
    ]


def batch_needs(
    batch: int,
    steps: int,
    field_cells: int,
    field_copies: int,
    cause_batch: str,
    cause_steps: str,
    cause_fields: str,
) -> list[Need]:
    """The needs of one compiled batch of missions.

    Args:
        batch: missions per call.
        steps: scan steps per mission (the trajectory rows kept).
        field_cells: cells of the (largest) clearance field.
        field_copies: how many fields the batch holds on the device (1 when the
            missions share a map, ``batch`` when each has its own copy).
        cause_batch, cause_steps, cause_fields: the inputs that set ``batch``,
            ``steps`` and the fields.
    """
    return [
        Need("mission state", MISSION * batch, cause_batch),
        Need("trajectories", STEP * batch * steps, cause_steps),
        Need(
            "fields on the device",
            (DEVICE_FIELD_CELL + FIELD_CELL * (field_copies > 1))
            * field_cells
            * field_copies,
            cause_fields,
        ),
    ]


def sensed_needs(
    batch: int,
    map_cells: int,
    window_cells: int,
    local_cells: int,
    beams: int,
    cause: str,
) -> list[Need]:
    """The needs of a batch of sensed missions beyond :func:`batch_needs`: each
    robot's own map and the world's grid it scans, and what a step computes from
    them (the local clearance field, the marking window, the scan).

    Args:
        batch: missions per call.
        map_cells: cells of the (largest, ringed) map.
        window_cells: map cells of the marking window.
        local_cells: field cells of the local clearance's block.
        beams: beams per scan.
        cause: the input that sets them (the sensed planner and ``[sensor]``).
    """
    per_mission = (
        KNOWN_CELL * map_cells
        + LOCAL_CELL * local_cells
        + WINDOW_CELL * window_cells
        + BEAM * beams
    )
    return [Need("what sensed robots know and scan", per_mission * batch, cause)]


def peak_bytes(needs: Iterable[Need]) -> int:
    """:data:`RUNTIME` + the held needs + the largest transient one."""
    needs = list(needs)
    held = sum(n.bytes for n in needs if not n.transient)
    transient = max((n.bytes for n in needs if n.transient), default=0)
    return RUNTIME + held + transient


def check(needs: Iterable[Need], budget: int | None) -> int:
    """The estimated peak [bytes]; raises when it exceeds ``budget``.

    Raises:
        MemoryBudgetError: one line naming the input of the largest need, the
            estimate with its three largest parts, and the budget.
    """
    needs = list(needs)
    peak = peak_bytes(needs)
    if budget is None or peak <= budget:
        return peak
    by_cause: dict[str, int] = {}
    for n in needs:
        if n.cause:  # "": a fixed overhead, no input to name
            by_cause[n.cause] = by_cause.get(n.cause, 0) + n.bytes
    cause = max(by_cause, key=by_cause.get) if by_cause else "the run"
    parts = sorted(needs, key=lambda n: -n.bytes)[:3]
    detail = ", ".join(f"{n.what} {format_size(n.bytes)}" for n in parts)
    raise MemoryBudgetError(
        f"{cause}: needs about {format_size(peak)} ({detail}), more than the "
        f"memory budget of {format_size(budget)} (--memory-budget)"
    )


_UNITS = {"": 1, "k": KiB, "m": MiB, "g": GiB, "t": 2**40}


def parse_size(text: str) -> int:
    """``"2G"``, ``"512M"``, ``"1.5GiB"``, ``"3e9"`` -> bytes (binary units)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kmgt]?)(i?b)?\s*",
                     str(text), re.IGNORECASE)  # fmt: skip
    if not m:
        raise ValueError(
            f"--memory-budget = {text!r}: expected a size such as 2G, 512M or 3e9 "
            "(bytes), or 'none'"
        )
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not (math.isfinite(value) and value >= 1):
        raise ValueError(f"--memory-budget = {text!r}: must be at least 1 byte")
    return int(value)


def format_size(n: float) -> str:
    """Bytes as ``"1.5 GiB"`` / ``"320 MiB"``."""
    for unit, size in (("TiB", 2**40), ("GiB", GiB), ("MiB", MiB), ("KiB", KiB)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _cgroup_limit() -> int | None:
    for path in ("/sys/fs/cgroup/memory.max",
                 "/sys/fs/cgroup/memory/memory.limit_in_bytes"):  # fmt: skip
        try:
            with open(path, encoding="ascii") as f:
                text = f.read().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 2**60:
            return int(text)
    return None


def default_budget() -> int | None:
    """80 % of the machine's memory (or of the cgroup's limit, if lower); ``None``
    where neither can be read."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = None
    limit = _cgroup_limit()
    known = [v for v in (total, limit) if v]
    return int(0.8 * min(known)) if known else None


def resolve_budget(text: str | None) -> int | None:
    """The budget of a ``--memory-budget`` value: ``None`` (not given) ->
    :func:`default_budget`; ``"none"`` -> no budget; else :func:`parse_size`."""
    if text is None:
        return default_budget()
    if str(text).strip().lower() in ("none", "off"):
        return None
    return parse_size(text)
