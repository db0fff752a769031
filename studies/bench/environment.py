"""What a benchmark's JSON records of the software and the machine it ran on."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import jax
import numpy as np

from jaxnav.atomic import atomic_path


def environment() -> dict:
    """The JAX and NumPy versions, the backend, the CPU count and the platform."""
    return {
        "jax": jax.__version__,
        "numpy": np.__version__,
        "backend": jax.default_backend(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
    }


def write_json(path, out: dict) -> None:
    """``out`` as indented JSON at ``path``, written atomically
    (:func:`jaxnav.atomic.atomic_path`)."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(out, indent=2))
