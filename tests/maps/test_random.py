"""Seeded random maps: determinism, connectivity against a networkx oracle."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxnav.maps.random import random_map


def test_random_map_is_deterministic_by_seed():
    a = random_map(30, 40, 0.2, seed=7)
    b = random_map(30, 40, 0.2, seed=7)
    c = random_map(30, 40, 0.2, seed=8)
    np.testing.assert_array_equal(a.occupied, b.occupied)
    assert not np.array_equal(a.occupied, c.occupied)
    assert int(a.occupied.sum()) == 240  # exactly round(0.2 * 1200)


def _connected_8_no_corner_cut(occupied, start, goal) -> bool:
    """Independent oracle: networkx on the 8-connected no-corner-cutting graph."""
    rows, cols = occupied.shape
    g = nx.Graph()
    free = {(r, c) for r in range(rows) for c in range(cols) if not occupied[r, c]}
    g.add_nodes_from(free)
    for r, c in free:
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            n = (r + dr, c + dc)
            if n in free and (dr == 0 or dc == 0 or {(r + dr, c), (r, c + dc)} <= free):
                g.add_edge((r, c), n)
    return nx.has_path(g, start, goal)


def test_random_map_connect_guarantees_a_path():
    for seed in range(5):
        grid = random_map(
            15, 15, 0.4, seed=seed, start=(0, 0), goal=(14, 14), connect=True
        )
        assert not grid.occupied[0, 0] and not grid.occupied[14, 14]
        assert _connected_8_no_corner_cut(grid.occupied, (0, 0), (14, 14))


def test_random_map_gives_up_after_max_tries():
    with pytest.raises(ValueError, match="3 draws"):
        random_map(
            3, 3, 1.0, seed=0, start=(0, 0), goal=(2, 2), connect=True, max_tries=3
        )


@pytest.mark.parametrize(
    "kw",
    [
        {"density": 1.5},
        {"start": (5, 0)},
        {"connect": True, "start": (0, 0)},
        {"max_tries": 0},
    ],
)
def test_random_map_rejects_bad_arguments(kw):
    args = {"rows": 4, "cols": 4, "density": 0.2, "seed": 0} | kw
    with pytest.raises(ValueError, match="random_map"):
        random_map(**args)


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**16), density=st.floats(0.1, 0.45))
def test_random_map_connect_matches_networkx_oracle(seed, density):
    """connect=True accepts exactly the maps the 8-connected oracle calls connected."""
    plain = random_map(8, 9, density, seed=seed, start=(0, 0), goal=(7, 8))
    first = random_map(
        8,
        9,
        density,
        seed=seed,
        start=(0, 0),
        goal=(7, 8),
        connect=True,
        max_tries=1000,
    )
    connected = _connected_8_no_corner_cut(plain.occupied, (0, 0), (7, 8))
    assert (first.meta["tries"] == 1) == connected
    assert np.array_equal(first.occupied, plain.occupied) == connected
    assert _connected_8_no_corner_cut(first.occupied, (0, 0), (7, 8))
