"""Spanning-tree coverage: the cycles around the trees, the order, the swarm split and DARP+STC."""

import importlib.util
from itertools import combinations_with_replacement, pairwise, product

import pytest

from uavswarm.planners import make_plan
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.flight import fly
from uavswarm.planners.grid import Grid
from uavswarm.planners.stc import OFFSETS, full_blocks, split_either_end, stc_order, tree_cycles
from uavswarm.task.generator import MapSpec, generate_map
from uavswarm.task.maps import load_map, make_map

OPEN_8 = ["." * 8] * 8
ROOMS = ["......#...", "......#...", "..##......", "..##..#...", "......#...", "#####.####", "..........", ".........."]


def adjacent(grid, a, b):
    (r, c), (q, d) = grid.cells[a], grid.cells[b]
    return abs(r - q) + abs(c - d) == 1


@pytest.mark.parametrize("rows", [OPEN_8, ROOMS])
@pytest.mark.parametrize("offset", OFFSETS)
def test_each_tree_gives_a_hamiltonian_cycle_over_its_blocks(rows, offset):
    grid = Grid(make_map("m", rows, 1))
    blocks = full_blocks(grid, offset)
    cells = [v for square in blocks.values() for v in square]
    assert len(cells) == len(set(cells)) == 4 * len(blocks)
    for square in blocks.values():  # four free cells, clockwise from the top left
        (r, c) = grid.cells[square[0]]
        assert [grid.cells[v] for v in square] == [(r, c), (r, c + 1), (r + 1, c + 1), (r + 1, c)]
        assert (r - offset[0]) % 2 == 0 and (c - offset[1]) % 2 == 0
    cycles = tree_cycles(grid, blocks)
    assert sorted(v for cycle in cycles for v in cycle) == sorted(cells)
    for cycle in cycles:
        assert all(adjacent(grid, a, b) for a, b in zip(cycle, cycle[1:] + cycle[:1]))


def test_an_open_map_is_one_cycle_and_one_uav_flies_it_without_a_revisit():
    grid = Grid(make_map("open", OPEN_8, 1))
    assert len(tree_cycles(grid, full_blocks(grid, (0, 0)))) == 1
    plan = make_plan(make_map("open", OPEN_8, 1), "stc")
    assert plan.total_actions == 63 == plan.bound and plan.optimal


@pytest.mark.parametrize("rows", [OPEN_8, ROOMS, load_map("9x9").grid])
def test_the_order_holds_every_free_cell_once_and_begins_at_the_start(rows):
    layout = make_map("m", rows, 2)
    grid = Grid(layout)
    for offset in OFFSETS:
        order = stc_order(grid, offset)
        assert sorted(order) == list(range(len(grid)))
    region = set(range(len(grid) // 2))
    assert sorted(stc_order(grid, (0, 0), region=region, start=grid.starts[0])) == sorted(region)


def test_cells_outside_full_blocks_cost_few_moves():
    # on a generated 32x32 map with 10% blocks the tour's shortest-path hops stay within 6% of
    # its cells (each cell outside a full block costs at most a detour of a move or two)
    layout = generate_map(MapSpec(32, 32, 0.1, "blocks", "spread", 8, seed=32))
    grid = Grid(layout)
    order = stc_order(grid, (0, 0))
    hops = sum(grid.distance(a, b) for a, b in pairwise(order))
    assert len(grid) - 1 <= hops <= 1.06 * len(grid)


def test_the_split_gives_each_uav_a_stretch_near_its_start_and_balances_them():
    layout = generate_map(MapSpec(32, 32, 0.1, "blocks", "spread", 8, seed=32))
    stc, boustrophedon = (make_plan(layout, p) for p in ("stc", "boustrophedon"))
    assert stc.covered and stc.total_actions < boustrophedon.total_actions
    lengths = [len(a) for a in stc.actions]
    assert max(lengths) - min(lengths) <= 1  # lock-step: every UAV flies until coverage is complete
    assert stc.cycles <= 1.3 * stc.bound / 8


def test_darp_stc_covers_the_map_and_is_deterministic():
    layout = generate_map(MapSpec(16, 16, 0.1, "blocks", "spread", 3, seed=16))
    plan = make_plan(layout, "darp", iterations=20)
    again = make_plan(layout, "darp", iterations=20)
    assert plan.covered and plan.actions == again.actions


def split_cost(grid, order, starts, stretches):
    """The largest (moves from the start to the entry + the hops along the stretch)."""
    worst = 0
    for start, (a, b, backwards) in zip(starts, stretches):
        if a == b:
            continue
        span = sum(grid.distance(x, y) for x, y in pairwise(order[a:b]))
        entry = order[b - 1] if backwards else order[a]
        worst = max(worst, grid.distance(start, entry) + span)
    return worst


@pytest.mark.parametrize("n", [1, 2, 3])
def test_the_either_end_split_is_the_least_largest_cost_of_every_split(n):
    layout = make_map("m", ["....#.", "......", ".#....", "......"], n, [[0, 5], [3, 0], [1, 2]][:n])
    grid = Grid(layout)
    order = stc_order(grid, (0, 0))[:12]
    starts = grid.starts
    stretches = split_either_end(grid, order, starts)
    assert [b for _, b, _ in stretches][-1] == len(order) and stretches[0][0] == 0
    assert all(s[1] == t[0] for s, t in pairwise(stretches))  # contiguous
    brute = min(
        split_cost(grid, order, starts, [(a, b, d) for (a, b), d in zip(pairwise((0, *cuts, len(order))), dirs)])
        for cuts in combinations_with_replacement(range(len(order) + 1), n - 1)
        for dirs in product((False, True), repeat=n)
    )
    assert split_cost(grid, order, starts, stretches) == brute


@pytest.mark.skipif(importlib.util.find_spec("ortools") is None, reason="OR-Tools not installed")
def test_the_routing_formulation_visits_every_cell_once_from_each_start():
    from uavswarm.planners.routing import distance_matrix, routing_walks

    layout = make_map("m", ROOMS, 2, [[0, 0], [7, 9]])
    grid = Grid(layout)
    d = distance_matrix(grid)
    assert [d[grid.starts[0], v] for v in range(len(grid))] == grid.distances(grid.starts[0])
    walks = routing_walks(grid, 2.0)
    assert [w[0] for w in walks] == grid.starts
    assert all(adjacent(grid, a, b) for w in walks for a, b in pairwise(w))
    flight = fly(grid, walks)
    assert flight.covered and flight.total_actions >= Bounds(grid).lower_bound("total_actions")
