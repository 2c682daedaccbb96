"""Planners: every plan replays in CoverageEnv to its figures; the optimum matches an independent
brute force on tiny maps, is never beaten by a heuristic and never below its lower bounds; the
heuristics are deterministic; bad input and impossible coverage are clear errors."""

import functools
import importlib.util
import itertools
import random
from collections import deque

import pytest

from uavswarm.errors import MapError, UavswarmError
from uavswarm.planners import OBJECTIVES, PLANNERS, load_plans, make_plan, read_plan, write_plan
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.grid import Grid
from uavswarm.task.maps import PAPER_MAPS, Map, load_map, make_map
from uavswarm.task.replay import replay

HAS_ORTOOLS = importlib.util.find_spec("ortools") is not None
needs_ortools = pytest.mark.skipif(not HAS_ORTOOLS, reason="OR-Tools not installed (pip install 'uavswarm[exact]')")
HEURISTICS = ("greedy", "partition", "boustrophedon", "stc", "darp")
CASES = [(name, n) for name in PAPER_MAPS for n in (1, 2, 3)]
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))


def planner_param(planner):
    return pytest.param(planner, marks=needs_ortools) if planner == "optimal" else planner


ALL_PLANNERS = [planner_param(p) for p in PLANNERS]
# the two paper cases whose proven optimum takes CP-SAT several seconds (one UAV on 7x7 and 8x8):
# `make test-slow` plans them; the default run proves the other thirteen
SLOW_OPTIMA = {("7x7", 1), ("8x8", 1)}


def optimal_cases():
    """The paper cases for tests of the optimum, the slow ones marked."""
    return [pytest.param(name, n, marks=[pytest.mark.slow] if (name, n) in SLOW_OPTIMA else []) for name, n in CASES]


def planner_cases():
    """(planner, map, UAVs) for every planner and paper case, the slow optima marked."""
    params = []
    for planner in PLANNERS:
        for name, n in CASES:
            marks = [needs_ortools] if planner == "optimal" else []
            if planner == "optimal" and (name, n) in SLOW_OPTIMA:
                marks.append(pytest.mark.slow)
            params.append(pytest.param(planner, name, n, marks=marks))
    return params


@functools.cache
def paper_plan(name, n, planner, objective="total_actions"):
    """Each (case, planner) is planned once per test session."""
    return make_plan(load_map(name, n), planner, objective=objective)


def useful_lengths(layout, actions):
    """Per UAV, its actions up to its last move onto a cell no UAV had visited, and the cells
    those prefixes cover (flown in the env's order, independently of the planners' code)."""
    pos = [tuple(s) for s in layout.starts]
    visited = set(pos)
    useful = [0] * len(pos)
    for k in range(max(len(a) for a in actions)):
        for i, moves in enumerate(actions):
            if k < len(moves):
                r, c = pos[i]
                dr, dc = MOVES[moves[k]]
                if layout.is_free(r + dr, c + dc):
                    pos[i] = (r + dr, c + dc)
                if pos[i] not in visited:
                    visited.add(pos[i])
                    useful[i] = k + 1
    covered = {tuple(s) for s in layout.starts}
    for i, moves in enumerate(actions):
        r, c = layout.starts[i]
        for a in moves[: useful[i]]:
            dr, dc = MOVES[a]
            if layout.is_free(r + dr, c + dc):
                r, c = r + dr, c + dc
            covered.add((r, c))
    return useful, covered


def free_cells(layout):
    return {(r, c) for r in range(layout.height) for c in range(layout.width) if layout.is_free(r, c)}


def assert_replays(plan):
    result = replay(plan.map, plan.actions)
    assert result.covered and plan.covered and result.coverage == 1.0
    assert result.total_actions == plan.total_actions == sum(len(a) for a in plan.actions)
    assert result.cycles == plan.cycles
    assert result.invalid_actions == plan.invalid_actions
    useful, covered = useful_lengths(plan.map, plan.actions)
    assert sum(useful) == plan.sum_path_lengths
    assert covered == free_cells(plan.map)  # the useful prefixes alone cover the map
    assert plan.bound <= plan.value and plan.optimal == (plan.value == plan.bound)


# ---------------------------------------------------------------- every planner, every paper case


@pytest.mark.parametrize(("planner", "name", "n"), planner_cases())
def test_every_plan_replays_in_the_environment_to_its_figures(planner, name, n):
    plan = paper_plan(name, n, planner)
    assert plan.invalid_actions == 0  # no planner makes an invalid move where it can avoid one
    assert_replays(plan)


def size_class_cases():
    """(planner, size, UAVs) on the scale benchmark's maps of 16x16 to 64x64: every planner but
    the policy (its own tests) on each, the slower 64x64 plans marked slow."""
    params = []
    for size, n in ((16, 3), (32, 8), (64, 16)):
        for planner in ("optimal", "greedy", "partition", "boustrophedon", "stc", "darp", "improve"):
            if planner == "optimal" and size > 16:
                continue  # past 16x16 optimal only returns its heuristic plan within the limit
            marks = [needs_ortools] if planner == "optimal" else []
            if size == 64 and planner not in ("stc", "improve"):
                marks.append(pytest.mark.slow)
            params.append(pytest.param(planner, size, n, marks=marks))
    return params


@pytest.mark.parametrize(("planner", "size", "n"), size_class_cases())
def test_every_planner_replays_to_its_figures_on_every_size_class(planner, size, n):
    from uavswarm.planners.scale import scale_map

    options = {"kicks": 20} if planner == "improve" else {}
    plan = make_plan(scale_map(size, n), planner, time_limit=8, **options)
    assert plan.covered and plan.bound <= plan.total_actions
    assert_replays(plan)


@needs_ortools
@pytest.mark.parametrize(("name", "n"), optimal_cases())
def test_optimum_is_proven_and_no_heuristic_beats_it(name, n):
    best = paper_plan(name, n, "optimal")
    assert best.optimal and best.bound == best.total_actions
    for heuristic in HEURISTICS:
        assert best.total_actions <= paper_plan(name, n, heuristic).total_actions
    # lock-step: every UAV acts in every cycle up to the completing one
    assert best.total_actions > n * (best.cycles - 1)
    layout_bounds = Bounds(Grid(load_map(name, n)))
    assert layout_bounds.lower_bound("total_actions") <= best.total_actions
    assert layout_bounds.lower_bound("makespan") <= best.cycles


def test_a_heuristic_is_proven_optimal_when_it_meets_the_counting_bound():
    # 5x5 with one UAV: 12 cells of the start's opposite colour need 23 moves; greedy takes 23.
    plan = paper_plan("5x5", 1, "greedy")
    assert plan.total_actions == 23 and plan.bound == 23 and plan.optimal


# ---------------------------------------------------------------- exactness against brute force

TINY = [  # (name, grid, starts, UAVs): small enough for a breadth-first search over every state
    ("ring", ["...", ".#.", "..."], None, 1),
    ("ring", ["...", ".#.", "..."], None, 2),
    ("plus", [".#.", "...", ".#."], [[1, 0]], 1),
    ("plus", [".#.", "...", ".#."], [[1, 0]], 2),
    ("plus", [".#.", "...", ".#."], [[1, 0]], 3),
    ("corridor", ["....", "#.#.", "...."], None, 1),
    ("corridor", ["....", "#.#.", "...."], None, 2),
    ("two-starts", ["...", "..."], [[0, 0], [1, 2]], 2),
]


def brute_force_total_actions(layout):
    """Fewest actions in lock-step (UAV 0..n-1 in turn; invalid actions allowed, as in the env)."""
    n = len(layout.starts)
    cells = sorted(free_cells(layout))
    bit = {cell: 1 << k for k, cell in enumerate(cells)}
    full = (1 << len(cells)) - 1
    pos = tuple(tuple(s) for s in layout.starts)
    mask = 0
    for p in pos:
        mask |= bit[p]
    if mask == full:
        return 1  # coverage is checked after an action: the first one completes it
    start = (0, pos, mask)
    depth = {start: 0}
    queue = deque([start])
    while queue:
        state = queue.popleft()
        turn, pos, mask = state
        r, c = pos[turn]
        for dr, dc in MOVES:
            cell = (r + dr, c + dc) if layout.is_free(r + dr, c + dc) else (r, c)
            nxt_mask = mask | bit[cell]
            if nxt_mask == full:
                return depth[state] + 1
            nxt = ((turn + 1) % n, (*pos[:turn], cell, *pos[turn + 1 :]), nxt_mask)
            if nxt not in depth:
                depth[nxt] = depth[state] + 1
                queue.append(nxt)
    raise AssertionError("not coverable")


def brute_force_sum_of_lengths(layout):
    """Fewest moves in all when any UAV may move at any time and stop whenever it likes."""
    cells = sorted(free_cells(layout))
    bit = {cell: 1 << k for k, cell in enumerate(cells)}
    full = (1 << len(cells)) - 1
    pos = tuple(tuple(s) for s in layout.starts)
    mask = 0
    for p in pos:
        mask |= bit[p]
    depth = {(pos, mask): 0}
    queue = deque([(pos, mask)])
    while queue:
        state = queue.popleft()
        pos, mask = state
        if mask == full:
            return depth[state]
        for i, (r, c) in enumerate(pos):
            for dr, dc in MOVES:
                if layout.is_free(r + dr, c + dc):
                    cell = (r + dr, c + dc)
                    nxt = ((*pos[:i], cell, *pos[i + 1 :]), mask | bit[cell])
                    if nxt not in depth:
                        depth[nxt] = depth[state] + 1
                        queue.append(nxt)
    raise AssertionError("not coverable")


@needs_ortools
@pytest.mark.parametrize(("name", "grid", "starts", "n"), TINY)
def test_optimal_matches_brute_force_on_tiny_maps(name, grid, starts, n):
    layout = make_map(name, grid, n, starts)
    total = brute_force_total_actions(layout)
    total_plan = make_plan(layout, "optimal")
    assert total_plan.optimal and total_plan.total_actions == total
    assert_replays(total_plan)
    # the fewest cycles follow from the fewest actions: z actions end in cycle ceil(z / n)
    makespan_plan = make_plan(layout, "optimal", objective="makespan")
    assert makespan_plan.optimal and makespan_plan.cycles == -(-total // n)
    assert_replays(makespan_plan)
    lengths = brute_force_sum_of_lengths(layout)
    lengths_plan = make_plan(layout, "optimal", objective="sum_of_lengths")
    assert lengths_plan.optimal and lengths_plan.sum_path_lengths == lengths
    assert_replays(lengths_plan)
    bounds = Bounds(Grid(layout))
    assert bounds.lower_bound("total_actions") <= total
    assert bounds.lower_bound("makespan") <= makespan_plan.cycles
    assert bounds.lower_bound("sum_of_lengths") <= lengths


def test_lower_bounds_are_tight_where_a_counting_argument_decides():
    # a corridor: one UAV walks it end to end; two from the middle each take one side
    assert Bounds(Grid(make_map("line", ["....."], 1))).lower_bound("total_actions") == 4
    middle = make_map("line", ["....."], 2, [[0, 2]])
    assert Bounds(Grid(middle)).lower_bound("makespan") == 2
    assert Bounds(Grid(middle)).lower_bound("sum_of_lengths") == 4
    # dead ends: from the middle of a 1x3 strip one UAV must come back once
    assert Bounds(Grid(make_map("strip", ["..."], 1, [[0, 1]]))).lower_bound("total_actions") == 3


def release_only_bound(layout, objective):
    """The first total (or makespan) at which, for every u up to the fewest moves of a UAV, the
    cells within u moves of a start plus the moves after the u-th reach the cells to enter;
    distances by an independent breadth-first search."""
    free = free_cells(layout)
    starts = {tuple(s) for s in layout.starts}
    earliest = {}
    queue = deque((s, 0) for s in starts)
    while queue:
        (r, c), d = queue.popleft()
        if (r, c) in earliest:
            continue
        earliest[(r, c)] = d
        for dr, dc in MOVES:
            if (r + dr, c + dc) in free:
                queue.append(((r + dr, c + dc), d + 1))
    entries = [d for cell, d in earliest.items() if cell not in starts]
    n = len(layout.starts)
    z = 1
    while True:
        moves = [-(-(z - i) // n) for i in range(n)] if objective == "total_actions" else [z] * n
        if all(sum(d <= u for d in entries) + sum(moves) - n * u >= len(entries) for u in range(min(moves) + 1)):
            return z
        z += 1


@pytest.mark.parametrize("objective", ["total_actions", "makespan"])
@pytest.mark.parametrize(("name", "n"), [("6x6", 3), ("7x7", 3), ("9x9", 3)])
def test_the_release_bound_joins_the_others_and_stays_below_the_optimum(monkeypatch, objective, name, n):
    layout = load_map(name, n)
    bound = Bounds(Grid(layout)).lower_bound(objective)
    with monkeypatch.context() as patched:
        patched.setattr(Bounds, "_released", lambda self, moves: True)
        without = Bounds(Grid(layout)).lower_bound(objective)
    # every condition only gets easier with more moves, so together they ask for the largest
    assert bound == max(without, release_only_bound(layout, objective))
    # three UAVs from one corner queue up through its two neighbours: the bound rises on 6x6
    if (name, objective) == ("6x6", "total_actions"):
        assert (without, bound) == (28, 32)
    if HAS_ORTOOLS:
        assert bound <= paper_plan(name, n, "optimal", objective).value


@needs_ortools
def test_time_limit_returns_the_best_plan_found_with_its_proven_bound():
    layout = make_map("field", big_map(14, seed=3, density=0.15), 2)
    plan = make_plan(layout, "optimal", time_limit=0.5)
    assert plan.covered and plan.bound <= plan.total_actions
    assert plan.optimal == (plan.bound == plan.total_actions)
    assert_replays(plan)


@needs_ortools
@pytest.mark.slow
@pytest.mark.parametrize("objective", ["makespan", "sum_of_lengths"])
@pytest.mark.parametrize(("name", "n"), CASES)
def test_other_objectives_on_the_paper_cases(objective, name, n):
    plan = paper_plan(name, n, "optimal", objective)
    assert plan.optimal
    assert_replays(plan)
    paper = paper_plan(name, n, "optimal")
    if objective == "makespan":
        assert plan.cycles == paper.cycles  # the paper's optimum needs the fewest cycles too
    else:
        assert plan.sum_path_lengths <= paper.sum_path_lengths


# ---------------------------------------------------------------- heuristics


def test_greedy_breaks_ties_by_row_then_column_then_action_order():
    layout = make_map("open", ["...", "...", "..."], 2, [[1, 1]])
    plan = make_plan(layout, "greedy")
    # UAV 0 from the centre: four cells at distance 1, (0,1) is first -> north; UAV 1 then
    # finds (1,0) first among the remaining three -> west
    assert plan.actions[0][0] == 0 and plan.actions[1][0] == 3
    # next cycle: UAV 0 on (0,1) takes (0,0) (west), UAV 1 on (1,0) takes (2,0) (south)
    assert plan.actions[0][1] == 3 and plan.actions[1][1] == 2
    assert make_plan(layout, "greedy").actions == plan.actions


@pytest.mark.parametrize("planner", ALL_PLANNERS)
def test_planners_are_deterministic(planner):
    layout = load_map("6x6", 3)
    assert make_plan(layout, planner).actions == make_plan(layout, planner).actions


def big_map(size=32, seed=0, density=0.2):
    """A connected size x size map with random obstacles (cells cut off are made obstacles)."""
    rng = random.Random(seed)
    rows = [[rng.random() >= density or (r, c) == (0, 0) for c in range(size)] for r in range(size)]
    seen = {(0, 0)}
    queue = deque([(0, 0)])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES:
            cell = (r + dr, c + dc)
            if 0 <= cell[0] < size and 0 <= cell[1] < size and rows[cell[0]][cell[1]] and cell not in seen:
                seen.add(cell)
                queue.append(cell)
    return ["".join("." if (r, c) in seen else "#" for c in range(size)) for r in range(size)]


@pytest.mark.parametrize("planner", HEURISTICS)
def test_heuristics_cover_a_32x32_map_with_obstacles(planner):
    layout = make_map("big", big_map(), 3)
    plan = make_plan(layout, planner)
    assert_replays(plan)


@pytest.mark.parametrize("planner", ALL_PLANNERS)
def test_walled_in_uav_and_separate_components(planner):
    # UAV 1 starts on a free cell with no free neighbour: it can only bump (invalid actions);
    # UAV 2 has a component of its own on the right.
    layout = make_map("rooms", ["..#..", "..#..", "#.#.#", "#.###", "####."], 3, [[0, 0], [4, 4], [0, 3]])
    plan = make_plan(layout, planner)
    assert plan.invalid_actions == len(plan.actions[1]) > 0
    assert_replays(plan)


@pytest.mark.parametrize("planner", ALL_PLANNERS)
@pytest.mark.parametrize(("grid", "starts"), [(["."], None), (["..", ".."], [[0, 0], [0, 1], [1, 0], [1, 1]])])
def test_a_map_its_starts_already_cover_takes_the_one_action_the_environment_counts(planner, grid, starts):
    layout = make_map("covered", grid, len(starts or [None]), starts)
    plan = make_plan(layout, planner)
    assert plan.total_actions == plan.cycles == 1 and plan.sum_path_lengths == 0 and plan.optimal
    assert brute_force_total_actions(layout) == 1
    assert_replays(plan)


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize("planner", ALL_PLANNERS)
def test_impossible_coverage_is_a_clear_error(planner):
    with pytest.raises(MapError, match="cannot be reached"):
        make_map("split", ["..", "##", ".."], 1)
    unchecked = Map("split", ["..", "##", ".."], [(0, 0)])  # built around the validation
    with pytest.raises(UavswarmError, match="coverage is impossible"):
        make_plan(unchecked, planner)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"planner": "astar"}, "unknown planner 'astar'"),
        ({"objective": "energy"}, "unknown objective 'energy'"),
        ({"time_limit": 0}, "time_limit must be a positive number"),
        ({"planner": "greedy", "workers": 2}, "planner 'greedy' has no option 'workers'"),
        ({"planner": "partition", "iterations": 0}, "iterations must be a positive integer"),
        ({"planner": "darp", "iterations": 0}, "iterations must be a positive integer"),
        ({"planner": "improve", "kicks": -1}, "improve: kicks must be a non-negative integer, got -1"),
        ({"planner": "improve", "seed": 1.5}, "improve: seed must be a non-negative integer"),
        ({"planner": "improve", "prove": 1}, "improve: prove must be true or false, got 1"),
        ({"planner": "policy", "endgame": "yes"}, "policy: endgame must be true or false, got 'yes'"),
        ({"planner": "policy", "opening": -1}, "policy: opening must be a non-negative integer, got -1"),
        ({"planner": "policy", "polish": True}, "policy: polish must be a non-negative integer, got True"),
        ({"planner": "stc", "kicks": 5}, "planner 'stc' has no option 'kicks'"),
    ],
)
def test_bad_arguments_are_clear_errors(kwargs, message):
    with pytest.raises(UavswarmError, match=message):
        make_plan(load_map("5x5"), **kwargs)


def test_objectives_are_the_three_documented():
    assert list(OBJECTIVES) == ["total_actions", "makespan", "sum_of_lengths"]


# ---------------------------------------------------------------- plan files


def test_plan_files_round_trip_and_load_from_a_tree(tmp_path):
    plans = {}
    for k, planner in enumerate(HEURISTICS):
        directory = tmp_path / "sweep" / str(k)
        directory.mkdir(parents=True)
        plans[write_plan(directory, paper_plan("6x6", 2, planner))] = paper_plan("6x6", 2, planner)
    loaded = load_plans(tmp_path)
    assert list(loaded) == sorted(plans)
    for path, plan in plans.items():
        assert loaded[path] == plan == read_plan(path.parent)
    (tmp_path / "sweep" / "0" / "plan.json").write_text('{"planner": "greedy"}')
    with pytest.raises(UavswarmError, match="not a plan file"):
        read_plan(tmp_path / "sweep" / "0")


@pytest.mark.parametrize(("name", "n"), [("8x8", 3), ("9x9", 2)])
def test_improve_never_loses_to_its_starting_plans_and_is_deterministic(name, n):
    layout = load_map(name, n)
    plan = make_plan(layout, "improve", time_limit=20, prove=False)  # the local search alone
    again = make_plan(layout, "improve", time_limit=20, prove=False)
    assert plan.details["exact"] == "off"
    assert plan.actions == again.actions and plan.covered
    starts = [make_plan(layout, p).total_actions for p in ("greedy", "boustrophedon", "stc", "partition")]
    assert plan.total_actions <= min(starts)  # the improved routes, or the best starting plan
    assert plan.details["kept"] in ("improve", "greedy", "boustrophedon", "stc", "partition")
    assert plan.details["longest_route"] <= plan.details["longest_route_before"]
    assert_replays(plan)


@pytest.mark.parametrize("objective", ["makespan", "sum_of_lengths"])
def test_improve_optimises_the_objective_it_is_asked_for(objective):
    layout = load_map("9x9", 2)
    plan = make_plan(layout, "improve", objective=objective, time_limit=20)
    assert plan.objective == objective
    starts = [make_plan(layout, p, objective=objective).value for p in ("greedy", "boustrophedon", "stc", "partition")]
    assert plan.value <= min(starts)
    assert plan.value == paper_plan("9x9", 2, "optimal", objective).value if HAS_ORTOOLS else True  # 31 and 62
    assert_replays(plan)


@pytest.mark.skipif(not HAS_ORTOOLS, reason="the exact stage needs OR-Tools")
@pytest.mark.parametrize(("name", "n", "optimum"), [("7x7", 3, 41), ("8x8", 3, 64)])
def test_the_exact_stage_proves_the_improved_plan_optimal(name, n, optimum):
    layout = load_map(name, n)
    local = make_plan(layout, "improve", kicks=0, prove=False)
    plan = make_plan(layout, "improve", kicks=0)
    assert local.total_actions > optimum and not local.optimal  # the local search alone stops short
    assert plan.total_actions == plan.bound == optimum and plan.optimal  # the values below ruled out
    assert plan.details["exact"] == "optimal" and plan.details["kept"] == "exact"
    assert_replays(plan)


@pytest.mark.skipif(not HAS_ORTOOLS, reason="the exact stage needs OR-Tools")
def test_the_exact_stage_is_skipped_where_the_model_would_be_too_large():
    layout = make_map("open", ["." * 40] * 40, 1)  # 1,600 free cells: over the model-size guard
    plan = make_plan(layout, "improve", kicks=0)
    assert plan.details["exact"] == "model too large"
    assert plan.bound == Bounds(Grid(layout)).lower_bound("total_actions")


def test_the_iterated_local_search_is_seeded_and_beats_the_local_optimum():
    layout = load_map("8x8", 3)  # optimum 64
    alone = make_plan(layout, "improve", kicks=0, prove=False)
    kicked = make_plan(layout, "improve", kicks=300, prove=False)
    again = make_plan(layout, "improve", kicks=300, prove=False)
    other = make_plan(layout, "improve", kicks=300, seed=1, prove=False)
    assert alone.details["kicks"] == 0 and kicked.details["kicks"] == 300
    assert kicked.actions == again.actions  # the same seed, every kick within the time limit
    assert kicked.actions != other.actions  # another random stream, another plan
    assert 64 <= kicked.total_actions < alone.total_actions and kicked.details["kicks_improving"] > 0
    assert_replays(kicked)


def test_polish_improves_a_given_plan_and_keeps_it_when_nothing_is_shorter():
    from uavswarm.planners.flight import fly
    from uavswarm.planners.grid import Deadline
    from uavswarm.planners.improve import polish, routes_of, walks_of

    layout = load_map("9x9", 2)  # optimum 62; boustrophedon flies 119
    grid = Grid(layout)
    start = make_plan(layout, "boustrophedon")
    walks = [_walk(grid, start.actions[i], grid.starts[i]) for i in range(2)]
    assert fly(grid, walks).total_actions == start.total_actions == 119
    polished, details = polish(grid, walks, Deadline(60), kicks=50, seed=0)
    again, _ = polish(grid, walks, Deadline(60), kicks=50, seed=0)
    flown = fly(grid, polished)
    assert details["improved"] and details["kicks"] == 50 and details["rounds"] > 0
    assert polished == again  # seeded: the same walks
    assert 62 <= flown.total_actions < 119 and flown.covered
    # a start the search cannot shorten comes back as it was (an optimum: nothing is below it)
    best = [_walk(grid, a, s) for a, s in zip(paper_plan("9x9", 2, "optimal").actions, grid.starts)]
    kept, details = polish(grid, best, Deadline(60), kicks=20, seed=0)
    assert kept == best and not details["improved"]
    # with the deadline already passed nothing is searched: the routes read off the plan are only
    # flown along shortest paths (the cells another UAV covered first dropped), never longer
    late, details = polish(grid, walks, Deadline(0), kicks=50, seed=0)
    assert details["rounds"] == details["kicks"] == 0
    rerouted = walks_of(grid, routes_of(grid, walks))
    assert fly(grid, rerouted).total_actions <= 119 and fly(grid, rerouted).covered
    assert late == (rerouted if fly(grid, rerouted).total_actions < 119 else walks)


def _walk(grid, actions, start):
    """The cells a UAV visits flying ``actions`` from ``start``."""
    from uavswarm.task.maps import MOVES

    walk = [start]
    for action in actions:
        r, c = grid.cells[walk[-1]]
        dr, dc = MOVES[action]
        walk.append(grid.index.get((r + dr, c + dc), walk[-1]))
    return walk


def _route_length(dist, order):
    return sum(dist[a, b] for a, b in itertools.pairwise(order))


def _one_move_better(dist, order):
    """Whether one 2-opt or or-opt move (segments of 1-3, either way round) shortens ``order``,
    by enumerating every such move (independently of :func:`reorder`)."""
    length, k = _route_length(dist, order), len(order)
    candidates = []
    for i in range(1, k):
        for j in range(i + 1, k):
            candidates.append(order[:i] + order[i : j + 1][::-1] + order[j + 1 :])
    for size in (1, 2, 3):
        for i in range(1, k - size + 1):
            segment, rest = order[i : i + size], order[:i] + order[i + size :]
            for q in range(1, len(rest) + 1):
                for piece in (segment, segment[::-1]):
                    candidates.append(rest[:q] + piece + rest[q:])
    return any(_route_length(dist, c) < length for c in candidates)


def test_reorder_leaves_no_shortening_2opt_or_oropt_move():
    import numpy as np

    from uavswarm.planners.improve import reorder

    rng = random.Random(3)
    for _ in range(40):
        layout = make_map("r", ["." * 6] * 5, 1)
        grid = Grid(layout)
        cells = [0, *rng.sample(range(1, len(grid)), rng.randint(2, 8))]
        dist = np.array([[grid.distance(a, b) for b in cells] for a in cells], dtype=float)
        order = reorder(dist)
        assert order[0] == 0 and sorted(order) == list(range(len(cells)))
        assert _route_length(dist, order) <= _route_length(dist, list(range(len(cells))))
        assert not _one_move_better(dist, order)


def test_reorder_takes_out_a_detour_and_respects_forbidden_legs():
    import numpy as np

    from uavswarm.planners.improve import reorder

    line = np.abs(np.subtract.outer(np.arange(5.0), np.arange(5.0)))  # cells on a line
    route = [0, 2, 1, 3, 4]
    # flown as 0, 2, 1, 3, 4 (6 moves); by position (positions 0, 2, 1, 3, 4 of the route): 4 moves
    assert reorder(line[np.ix_(route, route)]) == [0, 2, 1, 3, 4]
    far = line.copy()
    far[far > 1] = np.inf  # only neighbours may follow each other: the route already is one
    assert reorder(far) == [0, 1, 2, 3, 4]


def test_distance_block_is_the_bfs_distance_cut_at_the_radius():
    import numpy as np

    layout = make_map("w", ["......", ".####.", "......"], 1)
    grid = Grid(layout)
    cells = list(range(len(grid)))
    block = grid.distance_block(cells, radius=4)
    for a in cells:
        for b in cells:
            d = grid.distance(a, b)
            assert block[a, b] == (d if d <= 4 else np.inf)
