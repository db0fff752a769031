"""ROS map_server maps: a YAML file plus the PGM/PNG image it names (NumPy only).

Decoding follows nav2's map_server (trinary and scale modes); rows are flipped into
the convention of :mod:`jaxnav.maps.grid`. The YAML is read with ``safe_load``
semantics plus YAML 1.2 floats (``resolution: 5e-2``, which YAML 1.1 reads as a
string). Images are opened by :func:`open_image` (size checked before decoding) and
reduced to grey levels by :func:`gray_levels` (a few bytes per pixel, no float
image). NumPy only (no jax).
"""

from __future__ import annotations

import contextlib
import math
import re
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from jaxnav.maps.grid import GridMap, MapFormatError, check_cells, check_resolution

__all__ = ["read_ros_map", "open_image", "gray_levels", "gray_and_opaque"]


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also resolves YAML 1.2 floats without a dot or with
    an unsigned exponent (``5e-2``, ``1e3``, ``2.5e3``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+"
        r"|[-+]?\.[0-9][0-9_]*[eE][-+]?[0-9]+)$"
    ),
    list("-+0123456789."),
)


def _one_line(err) -> str:
    return " ".join(str(err).split())


def _finite(value) -> bool:
    """A YAML number (not a bool) that converts to a finite float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an integer beyond float range
        return False


def _yaml_number(yaml_name: str, doc: dict, key: str, lo=None, hi=None) -> float:
    if key not in doc:
        raise MapFormatError(f"{yaml_name}: missing key {key!r}")
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapFormatError(
            f"{yaml_name}: key {key!r}: expected a number, got {value!r}"
        )
    if not _finite(value):
        raise MapFormatError(
            f"{yaml_name}: key {key!r}: expected a finite number, got {value!r}"
        )
    value = float(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise MapFormatError(
            f"{yaml_name}: key {key!r}: expected a number in [{lo}, {hi}], "
            f"got {value!r}"
        )
    return value


@contextlib.contextmanager
def open_image(path: Path, where: str) -> Iterator[Image.Image]:
    """Open an image for reading (lazily: nothing is decoded yet), refusing one
    above :data:`~jaxnav.maps.grid.MAX_CELLS` pixels or Pillow's decompression-bomb
    limit; any failure to open or decode it inside the block becomes a
    :class:`MapFormatError` naming ``where``."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(path)
    except FileNotFoundError as err:
        raise MapFormatError(f"{where}: file {str(path)!r} not found") from err
    except Image.DecompressionBombError as err:
        raise MapFormatError(f"{where}: image too large ({_one_line(err)})") from err
    except Exception as err:  # any undecodable file is bad input
        raise MapFormatError(f"{where}: cannot read image ({_one_line(err)})") from err
    with img:
        check_cells(img.size[1], img.size[0], where)
        try:
            yield img
        except MapFormatError:
            raise
        except Exception as err:  # truncated or corrupt data
            raise MapFormatError(
                f"{where}: cannot read image ({_one_line(err) or type(err).__name__})"
            ) from err


def gray_levels(
    img: Image.Image, trinary: bool, where: str = "image"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grey levels as nav2's map_server computes them (the mean of R, G, B, and in
    trinary mode of the alpha channel too, over 255), as integer codes into a table:
    the grey level of a pixel is ``levels[codes[r, c]]``.

    Returns:
        ``(codes [H, W] (uint8, uint16 or int64), levels float64 [n], opaque bool
        [H, W])``; each grey level equals what the mean of the float channels gives.
    """
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = np.asarray(img)
        opaque = np.ones(arr.shape, dtype=bool)
        if arr.min(initial=0) >= 0 and arr.max(initial=0) <= 65535:
            return arr.astype(np.uint16), np.arange(65536) / 65535.0, opaque
        values, codes = np.unique(arr, return_inverse=True)  # 32-bit: its own levels
        return codes.reshape(arr.shape), values / 65535.0, opaque
    has_alpha = img.mode in ("LA", "RGBA", "PA", "La", "RGBa") or (
        img.mode == "P" and "transparency" in img.info
    )
    if not has_alpha and img.mode in ("1", "L"):
        codes = np.asarray(img.convert("L"))  # R = G = B: the mean is L itself
        return codes, np.arange(256) / 1.0 / 255.0, np.ones(codes.shape, dtype=bool)
    arr = np.asarray(img.convert("RGBA" if has_alpha else "RGB"))
    if has_alpha:
        opaque = arr[..., 3] == 255
        channels = arr if trinary else arr[..., :3]
    else:
        opaque = np.ones(arr.shape[:2], dtype=bool)
        channels = arr
    n = channels.shape[-1]
    codes = channels.sum(axis=-1, dtype=np.uint16)
    return codes, np.arange(255 * n + 1) / n / 255.0, opaque


def gray_and_opaque(img: Image.Image, trinary: bool) -> tuple[np.ndarray, np.ndarray]:
    """Grey level in [0, 1] (float64 ``[H, W]``) and an opaque mask, as nav2's
    map_server computes them (see :func:`gray_levels`, which the readers use)."""
    codes, levels, opaque = gray_levels(img, trinary)
    return levels[codes], opaque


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
        doc = yaml.load(yaml_path.read_text(encoding="utf-8"), Loader=_Loader)
    except OSError as err:
        raise MapFormatError(f"{yaml_path}: cannot read file ({err.strerror})") from err
    except UnicodeDecodeError as err:
        raise MapFormatError(f"{name}: not UTF-8 text ({err.reason} at byte "
                             f"{err.start})") from err  # fmt: skip
    except (yaml.YAMLError, ValueError) as err:  # ValueError: e.g. a bad timestamp
        raise MapFormatError(f"{name}: not valid YAML ({_one_line(err)})") from err
    if not isinstance(doc, dict):
        raise MapFormatError(f"{name}: expected a YAML mapping, got {doc!r}")

    image = doc.get("image")
    if "image" not in doc:
        raise MapFormatError(f"{name}: missing key 'image'")
    if not isinstance(image, str) or not image:
        raise MapFormatError(
            f"{name}: key 'image': expected a file name, got {image!r}"
        )
    resolution = check_resolution(
        _yaml_number(name, doc, "resolution"), f"{name}: key 'resolution'"
    )
    origin = doc.get("origin")
    if "origin" not in doc:
        raise MapFormatError(f"{name}: missing key 'origin'")
    if not (
        isinstance(origin, list) and len(origin) == 3 and all(map(_finite, origin))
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
    with open_image(image_path, f"{name}: key 'image' = {image!r}") as img:
        codes, gray, opaque = gray_levels(img, mode == "trinary", name)

    # classify the grey levels once, then look each pixel's class up
    p = gray if negate else 1.0 - gray
    occ = (p > occ_th)[codes]
    free = ((p < free_th) & ~(p > occ_th))[codes]
    del codes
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
