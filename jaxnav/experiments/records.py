"""What a result records about how it was made: versions and input fingerprints.

NumPy-free except for its version string; jax is imported only when asked for.
"""

from __future__ import annotations

import hashlib
import json
import platform

__all__ = ["versions", "fingerprint"]


def versions() -> dict:
    """Versions of the software that produced a result, and the platform."""
    import jax
    import numpy as np

    import jaxnav

    return {
        "jax": jax.__version__,
        "numpy": np.__version__,
        "jaxnav": jaxnav.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "backend": jax.default_backend(),
    }


def fingerprint(data) -> str:
    """SHA-256 of ``data`` as canonical JSON (sorted keys; floats by ``repr``)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
