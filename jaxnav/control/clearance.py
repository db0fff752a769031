"""Static-obstacle lookups for the DWA (JAX): the bilinear clearance lookup written
for XLA:CPU, and :func:`materialize` (compute once, never fuse).

The field itself is built on the NumPy side
(:func:`jaxnav.maps.clearance.make_clearance_map`); :func:`lookup_clearance` reads it
as :func:`jaxnav.maps.clearance.bilinear` does, in float32.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxnav.types import ClearanceMap

__all__ = ["lookup_clearance", "bilinear", "prepare", "materialize", "clamp"]

# float32 n in [0, 2**23) -> uint32 n exactly: bits(n + 2**23) - bits(2**23)
_MAGIC = np.float32(2.0**23)
_MAGIC_BITS = np.uint32(0x4B000000)
_MAGIC_LIMIT = 2**23
_LOWEST = np.float32(-3e38)  # finite stand-in for -inf


def lookup_clearance(cmap: ClearanceMap, xy):
    """Bilinear clearance [m] at world points ``xy`` f32[..., 2] -> f32[...].

    Interpolates between cell centres; points beyond the outermost centres take the
    edge value (negative for a map from
    :func:`~jaxnav.maps.clearance.make_clearance_map`). The field must have at least
    2 rows and 2 columns.
    """
    return bilinear(cmap, xy[..., 0], xy[..., 1])


def clamp(a, lo, hi):
    """``a`` (any shape) clamped to ``[lo, hi]`` by selects (finite ``a``): XLA:CPU's
    min/max propagate NaN, which costs several instructions per scalar at every
    point."""
    a = jnp.where(a > lo, a, lo)
    return jnp.where(a < hi, a, hi)


def bilinear(cmap: ClearanceMap, x, y, uv=None):
    """:func:`lookup_clearance` at points ``x``, ``y`` (same shape) [m], or at the
    cell coordinates ``uv = (u, s)`` (column, row; centres at integers) if given.

    Written for XLA:CPU, which scalarises the gather and everything that feeds its
    index: cell coordinates are floored and clamped in float and the flat index is
    formed in float and converted once (by the exact ``+ 2**23`` bit trick where the
    table is small enough); one 4-float row of a corner table is read per point.
    """
    field = cmap.field
    rows, cols = field.shape
    inv = 1.0 / cmap.resolution
    if uv is None:
        uv = ((x - cmap.origin[0]) * inv - 0.5, (y - cmap.origin[1]) * inv - 0.5)
    u = clamp(uv[0], 0.0, cols - 1.0)  # column coordinate
    s = clamp(uv[1], 0.0, rows - 1.0)  # row coordinate
    c0 = jnp.floor(u)
    c0 = jnp.where(c0 < cols - 2.0, c0, cols - 2.0)
    r0 = jnp.floor(s)
    r0 = jnp.where(r0 < rows - 2.0, r0, rows - 2.0)
    fu = u - c0
    fs = s - r0
    # one gather of the four corners per point: a [cells, 4] table, built once per
    # call unless the map was prepared (prepare)
    corners = _corners(field) if cmap.corners is None else cmap.corners
    flat = r0 * (cols - 1) + c0  # exact integer in float32
    if corners.shape[0] < _MAGIC_LIMIT and flat.dtype == jnp.float32:
        idx = lax.bitcast_convert_type(flat + _MAGIC, jnp.uint32) - _MAGIC_BITS
    else:
        idx = flat.astype(jnp.int32)
    q = corners.at[idx].get(mode="promise_in_bounds")
    top = q[..., 0] + fu * (q[..., 1] - q[..., 0])
    bottom = q[..., 2] + fu * (q[..., 3] - q[..., 2])
    return top + fs * (bottom - top)


def _corners(field):
    """f32[(rows - 1) (cols - 1), 4]: the corner values of each cell of centres."""
    return jnp.stack(
        [field[:-1, :-1], field[:-1, 1:], field[1:, :-1], field[1:, 1:]], axis=-1
    ).reshape(-1, 4)


def prepare(cmap: ClearanceMap) -> ClearanceMap:
    """``cmap`` with its corner table (:class:`~jaxnav.types.ClearanceMap`'s
    ``corners``) formed once, for the many lookups of a loop: every lookup reads the
    same values, so it gives what it gave, without forming the table again (XLA
    does not hoist a table four times the field's size out of a loop)."""
    if cmap.corners is not None:
        return cmap
    return cmap._replace(corners=materialize(_corners(cmap.field)))


def materialize(a):
    """``a`` itself, computed once rather than fused into (and recomputed by) every
    consumer: XLA never fuses a reduce into its consumers (and strips
    ``optimization_barrier`` on CPU). ``max(a, -3e38) = a`` exactly for finite
    float32 ``a`` (finite, as the DWA kernels are compiled assuming no infinities)."""
    return lax.reduce(
        jnp.stack([a, jnp.full_like(a, _LOWEST)]),
        jnp.asarray(_LOWEST, a.dtype),
        lax.max,
        (0,),
    )
