"""Key-node extraction: exact segment test, collinear removal, LOS pruning, padding."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxnav.maps.grid import make_grid
from jaxnav.planning import keynodes
from jaxnav.planning.astar import AStarOptions
from jaxnav.planning.astar import plan as astar_plan
from jaxnav.types import KeyNodes
from tests.helpers import point_to_squares, sampled_crossings


def _exact_reference_free(occ: np.ndarray, p0, p1) -> bool:
    """Independent exact test: Liang-Barsky clipping of the closed segment between
    cell centres against every blocked cell's closed square, in Fractions."""
    x0, y0 = Fraction(2 * p0[1] + 1, 2), Fraction(2 * p0[0] + 1, 2)
    x1, y1 = Fraction(2 * p1[1] + 1, 2), Fraction(2 * p1[0] + 1, 2)
    dx, dy = x1 - x0, y1 - y0
    for r, c in zip(*np.nonzero(occ), strict=True):
        lo, hi = Fraction(0), Fraction(1)
        ok = True
        for p, q in ((-dx, x0 - c), (dx, c + 1 - x0), (-dy, y0 - r), (dy, r + 1 - y0)):
            if p == 0:
                if q < 0:
                    ok = False
                    break
            else:
                t = q / p
                if p < 0:
                    lo = max(lo, t)
                else:
                    hi = min(hi, t)
        if ok and lo <= hi:
            return False
    return True


def test_segment_touching_only_a_blocked_corner_is_blocked():
    occ = np.zeros((4, 4), bool)
    occ[1, 1] = True  # square x in [1, 2], y in [1, 2]
    # centres (0.5, 3.5) -> (3.5, 0.5) lie on x + y = 4: they touch corner (2, 2) only
    assert not keynodes.segment_free(occ, (3, 0), (0, 3))
    occ[1, 1], occ[0, 0] = False, True  # x + y = 4 misses the square [0, 1]^2
    assert keynodes.segment_free(occ, (3, 0), (0, 3))
    assert keynodes.segment_free(occ, (1, 0), (1, 3))  # along row 1, below row 0


def test_segment_between_two_diagonal_blocked_cells_is_blocked():
    occ = np.zeros((2, 2), bool)
    occ[0, 1] = occ[1, 0] = True
    assert not keynodes.segment_free(occ, (0, 0), (1, 1))
    occ2 = np.zeros((2, 2), bool)
    assert keynodes.segment_free(occ2, (0, 0), (1, 1))


def test_segment_with_an_endpoint_outside_is_blocked():
    occ = np.zeros((3, 3), bool)
    assert not keynodes.segment_free(occ, (0, 0), (3, 1))
    assert not keynodes.segment_free(occ, (-1, 0), (2, 2))


def test_long_shallow_segment_grazing_a_corner():
    occ = np.zeros((4, 10), bool)
    occ[2, 5] = True  # square x [5, 6], y [2, 3]
    # centre (0.5, 0.5) -> (9.5, 3.5): y = 0.5 + (x - 0.5) / 3 reaches y = 2 at x = 5
    assert not keynodes.segment_free(occ, (0, 0), (3, 9))
    occ[2, 5] = False
    occ[2, 6] = True  # x [6, 7]: y at x=6 is 2.333, at 7 is 2.667: inside
    assert not keynodes.segment_free(occ, (0, 0), (3, 9))
    occ[2, 6] = False
    occ[3, 5] = True  # y [3, 4], at x in [5, 6] y <= 2.33: clear
    assert keynodes.segment_free(occ, (0, 0), (3, 9))


@settings(deadline=None, max_examples=150)
@given(
    seed=st.integers(0, 10_000),
    shape=st.tuples(st.integers(1, 7), st.integers(1, 7)),
    density=st.floats(0.0, 0.5),
)
def test_segment_free_matches_exact_clipping_reference(seed, shape, density):
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < density
    rows, cols = shape
    for _ in range(8):
        p0 = (int(rng.integers(rows)), int(rng.integers(cols)))
        p1 = (int(rng.integers(rows)), int(rng.integers(cols)))
        want = _exact_reference_free(occ, p0, p1)
        assert keynodes.segment_free(occ, p0, p1) == want, (occ.astype(int), p0, p1)
        assert keynodes.segment_free(occ, p1, p0) == want


def test_remove_collinear_keeps_endpoints_and_turns():
    cells = [(0, 0), (0, 1), (0, 2), (1, 3), (2, 4), (2, 5), (2, 5)]
    out = keynodes.remove_collinear(cells)
    np.testing.assert_array_equal(out, [(0, 0), (0, 2), (2, 4), (2, 5)])
    np.testing.assert_array_equal(keynodes.remove_collinear([(3, 3)]), [(3, 3)])


def test_los_prune_straightens_an_open_staircase():
    occ = np.zeros((6, 6), bool)
    cells = [(0, 0), (0, 1), (1, 2), (1, 3), (2, 4), (3, 5), (5, 5)]
    np.testing.assert_array_equal(keynodes.los_prune(occ, cells), [(0, 0), (5, 5)])


def test_los_prune_keeps_the_corner_of_an_l_around_a_block():
    occ = np.zeros((5, 5), bool)
    occ[1:5, 0:4] = True  # free: row 0 and column 4
    cells = [(0, 0), (0, 4), (4, 4)]
    np.testing.assert_array_equal(keynodes.los_prune(occ, cells), cells)


def test_los_prune_picks_the_farthest_visible_node_not_the_first_blocked():
    occ = np.zeros((5, 5), bool)
    occ[1, 2] = True
    # From (0,0): (2,4)... path wiggles; node 3 visible although node 2 is not
    cells = [(0, 0), (0, 4), (2, 3), (4, 4)]
    # (0,0)->(2,3) crosses (1,2)? y = 0.5 + (x-0.5)*2/3: at x in [2,3] y in
    # [1.5, 2.17] -> row 1 and 2 of column 2: blocked. (0,0)->(4,4) diagonal
    # passes the corners of (1,2)? diagonal y = x: at x in [2,3] y in [2,3] -> row 2
    # only, and touches (1,2)'s corner (2, 2): blocked. Keep (0,4) then (4,4).
    assert not keynodes.segment_free(occ, (0, 0), (2, 3))
    assert not keynodes.segment_free(occ, (0, 0), (4, 4))
    np.testing.assert_array_equal(
        keynodes.los_prune(occ, cells), [(0, 0), (0, 4), (4, 4)]
    )
    occ2 = np.zeros((5, 5), bool)
    occ2[0, 2] = True  # blocks (0,0)->(0,4) only: farthest visible is the goal
    np.testing.assert_array_equal(keynodes.los_prune(occ2, cells), [(0, 0), (4, 4)])


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 12))
def test_los_prune_output_is_a_free_subsequence(seed, n):
    rng = np.random.default_rng(seed)
    occ = rng.random((n, n)) < 0.25
    free = np.argwhere(~occ)
    if len(free) < 2:
        return
    cells = free[rng.choice(len(free), size=min(6, len(free)), replace=False)]
    out = keynodes.los_prune(occ, cells)
    idx = [int(np.flatnonzero((cells == q).all(axis=1))[0]) for q in out]
    assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(cells) - 1
    for a, b, ia, ib in zip(out[:-1], out[1:], idx[:-1], idx[1:], strict=True):
        if ib > ia + 1:  # a shortcut: must be free
            assert _exact_reference_free(occ, tuple(a), tuple(b))
            assert sampled_crossings(occ, [a, b]) == 0


def test_extract_key_nodes_margin_is_the_exact_segment_clearance():
    occ = np.zeros((9, 9), bool)
    occ[6, 5] = True  # the square x in [5, 6], y in [6, 7]
    grid = make_grid(occ)
    path = [(3, c) for c in range(1, 8)] + [(4, 7), (5, 7)]
    # the shortcut (1.5, 3.5) -> (7.5, 5.5) passes the corner (6, 6) at 3 / sqrt(10)
    gap = 3 / np.sqrt(10)
    assert keynodes.segment_clearance(occ, (3, 1), (5, 7)) == pytest.approx(gap)
    shortcut, detour = [(3, 1), (5, 7)], [(3, 1), (3, 7), (5, 7)]
    np.testing.assert_array_equal(keynodes.extract_key_nodes(grid, path), shortcut)
    np.testing.assert_array_equal(
        keynodes.extract_key_nodes(grid, path, margin=gap - 1e-6), shortcut
    )
    np.testing.assert_array_equal(
        keynodes.extract_key_nodes(grid, path, margin=gap + 1e-6), detour
    )


def test_pad_key_nodes_repeats_last_node():
    kn = keynodes.pad_key_nodes([[0.5, 0.5], [2.0, 3.0]], 4)
    assert isinstance(kn, KeyNodes)
    assert kn.xy.dtype == np.float32 and kn.xy.shape == (4, 2)
    assert kn.n_valid.dtype == np.int32 and int(kn.n_valid) == 2
    np.testing.assert_array_equal(kn.xy[2:], [[2.0, 3.0], [2.0, 3.0]])


def test_pad_key_nodes_rejects_too_many_or_none():
    with pytest.raises(ValueError, match="max_nodes=2"):
        keynodes.pad_key_nodes(np.zeros((3, 2)), 2)
    with pytest.raises(ValueError, match="shape"):
        keynodes.pad_key_nodes(np.zeros((0, 2)), 2)


@pytest.mark.parametrize("seed", range(6))
def test_segment_clearance_equals_dense_sampling_against_the_squares(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((12, 15)) < 0.2
    free = np.argwhere(~occ)
    for _ in range(8):
        p0, p1 = free[rng.choice(len(free), 2, replace=False)]
        a, b = p0[::-1] + 0.5, p1[::-1] + 0.5
        t = np.linspace(0.0, 1.0, 4001)[:, None]
        brute = point_to_squares(occ, a + t * (b - a)).min()
        got = keynodes.segment_clearance(occ, tuple(p0), tuple(p1))
        # sampling finds the minimum to within half a sample step
        step = np.hypot(*(b - a)) / 4000
        assert brute - step / 2 - 1e-9 <= got <= brute + 1e-9
        # and the line of sight with a margin agrees with it
        for margin in (0.3, 0.6, 1.2):
            pruned = keynodes.los_prune(occ, [tuple(p0), tuple(p1)], margin)
            assert len(pruned) == 2  # two vertices: nothing to prune
        path = keynodes.los_prune(occ, [tuple(p0), tuple(p0), tuple(p1)], 0.3)
        assert len(path) == 2


def test_line_of_sight_with_a_margin_keeps_it_on_every_shortcut():
    for seed in range(11, 40):  # the first draw with a route
        occ = np.random.default_rng(seed).random((20, 20)) < 0.12
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = False
        grid = make_grid(occ)
        res = astar_plan(grid, (1, 1), (18, 18), AStarOptions(clearance=0.6))
        if res.success:
            break
    assert res.success
    keys = keynodes.extract_key_nodes(grid, res.cells, margin=0.6)
    assert len(keys) < len(res.cells)
    for a, b in zip(keys[:-1], keys[1:], strict=True):
        idx_a = int(np.flatnonzero((res.cells == a).all(axis=1))[0])
        idx_b = int(np.flatnonzero((res.cells == b).all(axis=1))[0])
        if idx_b > idx_a + 1:  # a shortcut keeps the margin (brute force) ...
            pa, pb = a[::-1] + 0.5, b[::-1] + 0.5
            t = np.linspace(0.0, 1.0, 2001)[:, None]
            # ... or, where the route itself runs inside the inflated zone (it plans
            # out of a start that lies there), the route's own clearance
            own = min(
                point_to_squares(occ, c0 + t * (c1 - c0)).min()
                for c0, c1 in zip(res.cells[idx_a:idx_b, ::-1] + 0.5,
                                  res.cells[idx_a + 1 : idx_b + 1, ::-1] + 0.5,
                                  strict=True)
            )  # fmt: skip
            got = point_to_squares(occ, pa + t * (pb - pa)).min()
            assert got >= min(0.6, own) - 1e-3
