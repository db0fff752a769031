"""The A* family: known answers, failures, fallback, networkx oracle, MovingAI."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxnav.maps.formats import read_movingai_map, rows_to_grid
from jaxnav.maps.grid import GridMap, make_grid
from jaxnav.planning import astar
from jaxnav.planning.astar import AStarOptions, HeuristicWeight, plan
from jaxnav.planning.geometry import turning_points
from jaxnav.planning.keynodes import segment_free
from jaxnav.planning.scen import read_scen
from tests.helpers import sampled_crossings

SQ2 = math.sqrt(2.0)
ALL_OPTIONS = [
    AStarOptions(prune=p, weight=HeuristicWeight(w), key_nodes=k)
    for p in (False, True)
    for w in ("none", "exp")
    for k in (False, True)
]


def _graph(occ: np.ndarray, corner_cutting: bool = False) -> nx.Graph:
    """Oracle: the 8-connected grid graph (no corner cutting by default)."""
    g = nx.Graph()
    rows, cols = occ.shape
    for r, c in zip(*np.nonzero(~occ), strict=True):
        g.add_node((int(r), int(c)))
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            rr, cc = r + dr, c + dc
            if not (0 <= rr < rows and 0 <= cc < cols) or occ[rr, cc]:
                continue
            if dr and dc and not corner_cutting and (occ[r + dr, c] or occ[r, c + dc]):
                continue
            g.add_edge(
                (int(r), int(c)), (int(rr), int(cc)), weight=SQ2 if dr and dc else 1.0
            )
    return g


def _assert_steps_legal(occ: np.ndarray, cells: np.ndarray) -> None:
    for (r0, c0), (r1, c1) in zip(cells[:-1], cells[1:], strict=True):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1, (r0, c0, r1, c1)
        assert not occ[r1, c1]
        if dr and dc:
            assert not occ[r0 + dr, c0] and not occ[r0, c0 + dc], "corner cut"


def test_open_grid_diagonal_is_straight_with_no_turns():
    grid = make_grid(np.zeros((5, 5)))
    res = plan(grid, (0, 0), (4, 4))
    assert res.success and res.reason == ""
    assert res.length == pytest.approx(4 * SQ2) and res.cell_length == res.length
    assert res.turns == 0 and len(res.cells) == 5
    np.testing.assert_array_equal(res.key_cells, [(0, 0), (4, 4)])
    np.testing.assert_allclose(res.key_xy, [(0.5, 0.5), (4.5, 4.5)])


def test_wall_with_gap_known_length_and_key_nodes():
    grid = rows_to_grid([".....", "@@@.@", "....."])
    # no corner cutting: the gap (1, 3) is entered and left straight
    res = plan(grid, (0, 0), (2, 0))
    np.testing.assert_array_equal(
        res.cells,
        [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (2, 3), (2, 2), (2, 1), (2, 0)],
    )
    assert res.length == pytest.approx(8.0) and res.turns == 2 and not res.fallback
    imp = plan(grid, (0, 0), (2, 0), AStarOptions.improved())
    np.testing.assert_array_equal(imp.key_cells, [(0, 0), (0, 3), (2, 3), (2, 0)])
    assert imp.length == pytest.approx(8.0) and imp.turns == 2


def test_key_nodes_cut_across_an_open_room_known_answer():
    grid = rows_to_grid([".......", "...@..."])
    trad = plan(grid, (1, 0), (1, 6))
    assert trad.length == pytest.approx(4 + 2 * SQ2)
    res = plan(grid, (1, 0), (1, 6), AStarOptions(key_nodes=True))
    # (1, 0) -> (0, 4) clears the block (1, 3) (y <= 0.875 over its column);
    # (1, 0) -> (1, 5) runs through the block: blocked
    np.testing.assert_array_equal(res.key_cells, [(1, 0), (0, 4), (1, 6)])
    assert res.length == pytest.approx(math.sqrt(17) + math.sqrt(5))
    assert res.turns == 1 and res.cell_length == pytest.approx(trad.length)
    np.testing.assert_allclose(res.key_xy, [(0.5, 1.5), (4.5, 0.5), (6.5, 1.5)])


def test_no_corner_cutting_by_default_and_corner_cutting_option():
    grid = rows_to_grid(
        [
            ".@",
            "@.",
        ]
    )
    assert plan(grid, (0, 0), (1, 1)).reason == "unreachable"
    cut = plan(grid, (0, 0), (1, 1), AStarOptions(corner_cutting=True))
    assert cut.success and cut.cell_length == pytest.approx(SQ2)
    grid2 = rows_to_grid(["..", "@."])
    around = plan(grid2, (0, 0), (1, 1))
    assert around.cell_length == pytest.approx(2.0)  # the diagonal is not legal


def test_resolution_scales_lengths_and_plan_xy_uses_world_metres():
    occ = np.zeros((4, 6), bool)
    occ[1:3, 2] = True
    cells = plan(make_grid(occ), (0, 0), (3, 5))
    grid = GridMap(occ, resolution=0.5, origin=(-1.0, 2.0))
    res = astar.plan_xy(grid, (-0.75, 2.2), (1.9, 3.9))  # cells (0, 0) and (3, 5)
    assert res.success
    np.testing.assert_array_equal(res.cells, cells.cells)
    assert res.length == pytest.approx(0.5 * cells.length)
    np.testing.assert_allclose(res.xy[0], (-0.75, 2.25))
    np.testing.assert_allclose(res.xy[-1], (1.75, 3.75))


def test_start_equal_goal_is_a_one_node_path():
    grid = make_grid(np.zeros((3, 3)))
    for options in ALL_OPTIONS:
        res = plan(grid, (1, 1), (1, 1), options)
        assert res.success and res.length == 0.0 and res.turns == 0
        np.testing.assert_array_equal(res.cells, [(1, 1)])
        np.testing.assert_array_equal(res.key_cells, [(1, 1)])


def test_failure_reasons():
    grid = rows_to_grid(["..@..", "..@..", "..@.."])
    for options in ALL_OPTIONS:
        res = plan(grid, (0, 0), (0, 4), options)
        assert not res.success and res.reason == "unreachable"
        assert res.cells.shape == (0, 2) and math.isinf(res.length)
        assert res.expanded == 6 * (1 + options.prune)  # the pruned try, then all 8
        assert res.fallback == options.prune
    assert plan(grid, (0, 2), (0, 0)).reason == "start blocked"
    assert plan(grid, (0, 0), (1, 2)).reason == "goal blocked"
    assert plan(grid, (3, 0), (0, 0)).reason == "start out of bounds"
    assert plan(grid, (0, 0), (0, -1)).reason == "goal out of bounds"


def test_u_trap_needs_the_fallback_and_then_succeeds():
    grid = rows_to_grid(
        [
            "..........",
            "..........",
            "..@@@@@@..",
            "..@....@..",
            "..@....@..",
            "..@....@..",
            "..........",
            "..........",
            "..........",
        ]
    )
    # start inside the U (open at the bottom), goal above its closed top
    for weight in ("none", "exp"):
        pruned = plan(
            grid,
            (3, 4),
            (0, 4),
            AStarOptions(prune=True, weight=HeuristicWeight(weight)),
        )
        assert pruned.success and pruned.fallback
        _assert_steps_legal(grid.occupied, pruned.cells)
    full = plan(grid, (3, 4), (0, 4))
    assert not full.fallback
    want = nx.dijkstra_path_length(_graph(grid.occupied), (3, 4), (0, 4))
    assert full.length == pytest.approx(want)
    assert plan(grid, (3, 4), (0, 4), AStarOptions(prune=True)).length == pytest.approx(
        want
    )


def test_pruning_keeps_the_five_nearest_directions():
    for d_row in range(-9, 10):
        for d_col in range(-9, 10):
            if d_row == d_col == 0:
                continue
            kept = astar.kept_directions(d_row, d_col)
            # the search's bit-mask rule keeps the same set as the reference rule
            assert astar.pruned_directions(d_row, d_col) == kept, (d_row, d_col)
            arcs = [tuple(sorted((k + j) % 8 for j in range(-2, 3))) for k in range(8)]
            assert kept in arcs  # 5 consecutive directions


def test_pruning_on_an_axis_keeps_the_two_perpendicular_directions():
    # straight +x: deviations 0, 45, 45, 90, 90 deg -> directions 6, 7, 0, 1, 2
    assert astar.kept_directions(0, 1) == (0, 1, 2, 6, 7)
    # +x+y diagonal: directions 7, 0, 1, 2, 3
    assert astar.kept_directions(1, 1) == (0, 1, 2, 3, 7)
    # slightly above +x toward -y: nearest direction 0, arc 6..2
    assert astar.kept_directions(-1, 5) == (0, 1, 2, 6, 7)


def test_heuristic_weight_families():
    assert HeuristicWeight()(0.7) == 1.0
    assert HeuristicWeight("constant", 1.5)(0.3) == 1.5
    assert HeuristicWeight("exp", 1.0)(1.0) == pytest.approx(math.e)
    assert HeuristicWeight("linear", 2.0)(0.25) == pytest.approx(1.5)
    with pytest.raises(ValueError, match="kind"):
        HeuristicWeight("quadratic")


def test_options_are_hashable_static_config():
    assert hash(AStarOptions.improved()) == hash(AStarOptions.improved())


def test_weighted_search_expands_fewer_nodes_on_an_open_map():
    grid = make_grid(np.zeros((40, 40)))
    trad = plan(grid, (0, 0), (39, 25))
    weighted = plan(grid, (0, 0), (39, 25), AStarOptions(weight=HeuristicWeight("exp")))
    assert weighted.success and weighted.expanded <= trad.expanded


# ----------------------------------------------------------- properties vs networkx


@st.composite
def _random_problem(draw):
    rows = draw(st.integers(1, 10))
    cols = draw(st.integers(1, 10))
    density = draw(st.sampled_from([0.0, 0.1, 0.25, 0.4]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    occ = rng.random((rows, cols)) < density
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    goal = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    occ[start] = occ[goal] = False
    return occ, start, goal


@settings(deadline=None, max_examples=120)
@given(_random_problem())
def test_traditional_length_equals_networkx_and_steps_are_legal(problem):
    occ, start, goal = problem
    graph = _graph(occ)
    res = plan(make_grid(occ), start, goal)
    if not nx.has_path(graph, start, goal):
        assert not res.success and res.reason == "unreachable"
        return
    want = nx.dijkstra_path_length(graph, start, goal)
    assert res.success
    assert res.length == pytest.approx(want, abs=1e-9)
    assert res.cell_length == pytest.approx(want, abs=1e-9)
    np.testing.assert_array_equal(res.cells[0], start)
    np.testing.assert_array_equal(res.cells[-1], goal)
    _assert_steps_legal(occ, res.cells)


@settings(deadline=None, max_examples=120)
@given(_random_problem(), st.sampled_from(ALL_OPTIONS[1:]))
def test_every_variant_succeeds_iff_a_path_exists_and_key_path_is_free(
    problem, options
):
    occ, start, goal = problem
    res = plan(make_grid(occ), start, goal, options)
    assert res.success == nx.has_path(_graph(occ), start, goal)
    if not res.success:
        return
    _assert_steps_legal(occ, res.cells)
    assert sampled_crossings(occ, res.key_cells) == 0
    for a, b in zip(res.key_cells[:-1], res.key_cells[1:], strict=True):
        assert segment_free(occ, a, b)
    assert res.length <= res.cell_length + 1e-9
    assert res.turns == len(turning_points(res.key_cells))
    np.testing.assert_array_equal(res.key_cells[[0, -1]], [start, goal])


@settings(deadline=None, max_examples=40)
@given(_random_problem())
def test_corner_cutting_length_equals_networkx_on_the_cutting_graph(problem):
    occ, start, goal = problem
    graph = _graph(occ, corner_cutting=True)
    res = plan(make_grid(occ), start, goal, AStarOptions(corner_cutting=True))
    assert res.success == nx.has_path(graph, start, goal)
    if res.success:
        assert res.length == pytest.approx(
            nx.dijkstra_path_length(graph, start, goal), abs=1e-9
        )


# ------------------------------------------------------------------ MovingAI data


def _check_scen(map_path, scen_path, problems, abs_tol=0.0, rel_tol=0.0):
    grid = read_movingai_map(map_path)
    bad = []
    for p in problems:
        res = plan(grid, (p.start[1], p.start[0]), (p.goal[1], p.goal[0]))
        if not res.success or not math.isclose(
            res.length, p.optimal, abs_tol=abs_tol, rel_tol=rel_tol
        ):
            bad.append((p.start, p.goal, p.optimal, res.length, res.reason))
        elif not math.isclose(res.cell_length, res.length, abs_tol=1e-9):
            bad.append(("cell length", p.start, p.goal))
    assert not bad, f"{scen_path.name}: {len(bad)} mismatches, e.g. {bad[:3]}"


@pytest.mark.slow  # ~15 s: 910 problems (arena's 160 stay in the main suite)
def test_arena2_every_problem_matches_optimal(shared_data):
    scen = shared_data / "movingai/dao/arena2.map.scen"
    problems = read_scen(scen)
    assert len(problems) == 910
    _check_scen(shared_data / "movingai/dao/arena2.map", scen, problems, abs_tol=1e-6)


@pytest.mark.parametrize(
    ("map_name", "count"),
    [("arena", 160), pytest.param("arena2", 929, marks=pytest.mark.slow)],  # ~17 s
)
def test_legacy_arena_scen_matches_optimal(shared_data, map_name, count):
    scen = shared_data / f"movingai/dao_legacy_scen/{map_name}.map.scen"
    problems = read_scen(scen)
    assert len(problems) == count
    _check_scen(
        shared_data / f"movingai/dao/{map_name}.map", scen, problems, rel_tol=1e-5
    )


SAMPLED = [
    ("maze", "maze512-1-0"),
    ("random", "random512-10-0"),
    ("room", "8room_000"),
    ("street", "Berlin_0_512"),
]


def _longest(problems, n):
    top = max(p.bucket for p in problems)
    return [p for p in problems if p.bucket == top][:n]


@pytest.mark.parametrize(("folder", "name"), SAMPLED)
def test_512_maps_sample_matches_optimal(shared_data, folder, name):
    scen = shared_data / f"movingai/{folder}/{name}.map.scen"
    problems = read_scen(scen)
    sample = _longest(problems, 3) + problems[:: max(1, len(problems) // 10)][:10]
    _check_scen(shared_data / f"movingai/{folder}/{name}.map", scen, sample, 1e-6)


def test_mapf_scen_sample_matches_optimal(shared_data):
    scen = shared_data / "movingai/mapf/random-32-32-10-random-1.scen"
    problems = read_scen(scen)
    _check_scen(shared_data / "movingai/mapf/random-32-32-10.map", scen, problems, 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(("folder", "name"), SAMPLED)
def test_512_maps_longest_bucket_matches_optimal(shared_data, folder, name):
    scen = shared_data / f"movingai/{folder}/{name}.map.scen"
    sample = _longest(read_scen(scen), 20)
    _check_scen(shared_data / f"movingai/{folder}/{name}.map", scen, sample, 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(("folder", "name"), SAMPLED)
def test_512_maps_improved_variants_succeed(shared_data, folder, name):
    scen = shared_data / f"movingai/{folder}/{name}.map.scen"
    grid = read_movingai_map(shared_data / f"movingai/{folder}/{name}.map")
    for p in _longest(read_scen(scen), 5):
        res = plan(grid, p.start[::-1], p.goal[::-1], AStarOptions.improved())
        assert res.success
        assert res.length <= res.cell_length + 1e-9
        assert sampled_crossings(grid.occupied, res.key_cells, step=0.05) == 0
