"""Shared test fixtures. No module-level state, no calls at import beyond config."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import pytest

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
if platform.machine().lower() in ("x86_64", "amd64") and (
    "xla_cpu_max_isa" not in os.environ["XLA_FLAGS"]
):
    # XLA:CPU's floats depend in their last bits on the vector instructions it
    # compiles for (AVX-512 sums in another order than AVX2), and a mission that
    # turns on a near tie then differs by millimetres: the recorded tables
    # (tests/data/regression) were written under AVX2, so every x86-64 CPU runs
    # the tests as one with AVX2 at most does
    os.environ["XLA_FLAGS"] += " --xla_cpu_max_isa=AVX2"
os.environ.setdefault("JAXNAV_NO_COMPILE_CACHE", "1")  # tests never use the cache

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


TESTS = Path(__file__).resolve().parent
# folders whose modules share compiled functions (the tuner's mission losses): one
# xdist worker runs them all, so they compile once
SHARED_WORKER = ("tune",)


def pytest_collection_modifyitems(config, items):
    """Each test module is one unit of work for pytest-xdist (``--dist loadgroup``),
    as ``--dist loadfile`` would make it, except that the modules of a
    :data:`SHARED_WORKER` folder are one unit together."""
    for item in items:
        path = item.path.resolve()
        if not path.is_relative_to(TESTS):  # e.g. the notebooks (--nbmake)
            continue
        rel = path.relative_to(TESTS)
        group = rel.parts[0] if rel.parts[0] in SHARED_WORKER else rel.as_posix()
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data, or skip the test when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared benchmark data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(autouse=True, scope="session")
def _jax_strict_config():
    """Rank promotion raises (equinox, diffrax), if jax is importable."""
    try:
        import jax
    except ImportError:  # the NumPy side does not need it
        yield
        return
    jax.config.update("jax_numpy_rank_promotion", "raise")
    yield
