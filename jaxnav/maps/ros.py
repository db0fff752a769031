"""ROS map_server maps: a YAML file plus the PGM/PNG image it names (NumPy only).

Decoding follows nav2's map_server (trinary and scale modes); rows are flipped into
the convention of :mod:`jaxnav.maps.grid`. NumPy only (no jax).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from jaxnav.maps.grid import GridMap, MapFormatError

__all__ = ["read_ros_map", "gray_and_opaque"]


def _yaml_number(yaml_name: str, doc: dict, key: str, lo=None, hi=None) -> float:
    if key not in doc:
        raise MapFormatError(f"{yaml_name}: missing key {key!r}")
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapFormatError(
            f"{yaml_name}: key {key!r}: expected a number, got {value!r}"
        )
    value = float(value)
    if (
        not math.isfinite(value)
        or (lo is not None and value < lo)
        or (hi is not None and value > hi)
    ):
        raise MapFormatError(
            f"{yaml_name}: key {key!r}: expected a number in [{lo}, {hi}], "
            f"got {value!r}"
        )
    return value


def gray_and_opaque(img: Image.Image, trinary: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grey level in [0, 1] and an opaque mask, as nav2's map_server computes them:
    the mean of R, G, B (and, in trinary mode, of the alpha channel too)."""
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):
        gray = np.asarray(img, dtype=np.float64) / 65535.0
        return gray, np.ones(gray.shape, dtype=bool)
    has_alpha = img.mode in ("LA", "RGBA", "PA", "La", "RGBa") or (
        img.mode == "P" and "transparency" in img.info
    )
    arr = np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64)
    if has_alpha:
        opaque = arr[..., 3] == 255
        channels = arr if trinary else arr[..., :3]
    else:
        opaque = np.ones(arr.shape[:2], dtype=bool)
        channels = arr
    return channels.mean(axis=-1) / 255.0, opaque


def read_ros_map(yaml_path, unknown: str = "blocked") -> GridMap:
    """Read a ROS map_server map: a YAML file plus the PGM/PNG image it names.

    Keys: ``image`` (relative to the YAML), ``resolution`` [m/cell], ``origin``
    ``[x, y, yaw]`` [m, m, rad], ``negate`` (0/1), ``occupied_thresh``,
    ``free_thresh`` and optional ``mode`` (``trinary``, the default, or ``scale``;
    ``raw`` is not supported). For each pixel, p = (255 - v) / 255 (v / 255 when
    negated), v being the mean of its colour channels (plus alpha in trinary mode, as
    nav2 does); p > occupied_thresh is occupied, p < free_thresh free, anything else
    unknown. In ``scale`` mode a pixel that is not fully opaque is unknown.

    The image's top row is stored first; rows are flipped so that row 0 is the bottom
    image row at ``y = origin_y`` (``y_down = False``). The origin yaw is recorded in
    ``meta["yaw"]`` but not applied (map_server maps almost always have yaw 0).
    ``meta`` also holds ``n_occupied``, ``n_free`` and ``n_unknown``.

    Args:
        yaml_path: the map YAML.
        unknown: ``"blocked"`` (default) or ``"free"``: what unknown cells become.
    """
    if unknown not in ("blocked", "free"):
        raise ValueError(f"unknown must be 'blocked' or 'free', got {unknown!r}")
    yaml_path = Path(yaml_path)
    name = yaml_path.name
    try:
        doc = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except OSError as err:
        raise MapFormatError(f"{yaml_path}: cannot read file ({err.strerror})") from err
    except yaml.YAMLError as err:
        raise MapFormatError(f"{name}: not valid YAML ({err})") from err
    if not isinstance(doc, dict):
        raise MapFormatError(f"{name}: expected a YAML mapping, got {doc!r}")

    image = doc.get("image")
    if "image" not in doc:
        raise MapFormatError(f"{name}: missing key 'image'")
    if not isinstance(image, str) or not image:
        raise MapFormatError(
            f"{name}: key 'image': expected a file name, got {image!r}"
        )
    resolution = _yaml_number(name, doc, "resolution", lo=0.0)
    if resolution <= 0:
        raise MapFormatError(f"{name}: key 'resolution': must be > 0, got {resolution}")
    origin = doc.get("origin")
    if "origin" not in doc:
        raise MapFormatError(f"{name}: missing key 'origin'")
    if not (
        isinstance(origin, list)
        and len(origin) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)
        and all(math.isfinite(v) for v in origin)
    ):
        raise MapFormatError(
            f"{name}: key 'origin': expected [x, y, yaw], got {origin!r}"
        )
    if "negate" not in doc:
        raise MapFormatError(f"{name}: missing key 'negate'")
    negate = doc["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapFormatError(f"{name}: key 'negate': expected 0 or 1, got {negate!r}")
    occ_th = _yaml_number(name, doc, "occupied_thresh", lo=0.0, hi=1.0)
    free_th = _yaml_number(name, doc, "free_thresh", lo=0.0, hi=1.0)
    if free_th > occ_th:
        raise MapFormatError(
            f"{name}: key 'free_thresh': {free_th} exceeds occupied_thresh {occ_th}"
        )
    mode = doc.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise MapFormatError(
            f"{name}: key 'mode': expected 'trinary' or 'scale', got {mode!r}"
        )

    image_path = yaml_path.parent / image
    try:
        with Image.open(image_path) as img:
            gray, opaque = gray_and_opaque(img, trinary=mode == "trinary")
    except FileNotFoundError as err:
        raise MapFormatError(
            f"{name}: key 'image': file {image!r} not found at {image_path}"
        ) from err
    except (OSError, ValueError, UnidentifiedImageError) as err:
        raise MapFormatError(
            f"{name}: key 'image': cannot read {image!r} ({err})"
        ) from err

    p = gray if negate else 1.0 - gray
    occ = p > occ_th
    free = (p < free_th) & ~occ
    if mode == "scale":
        occ &= opaque
        free &= opaque
    unk = ~(occ | free)
    blocked = occ | unk if unknown == "blocked" else occ
    meta = {
        "yaw": float(origin[2]),
        "image": str(image_path),
        "mode": mode,
        "unknown": unknown,
        "n_occupied": int(occ.sum()),
        "n_free": int(free.sum()),
        "n_unknown": int(unk.sum()),
    }
    return GridMap(
        blocked[::-1], resolution, (origin[0], origin[1]), False, str(yaml_path), meta
    )
