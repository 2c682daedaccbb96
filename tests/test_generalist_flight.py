"""The generalist's fast greedy flight (``algorithms/generalist/flight.py``) against the
environment it stands in for: the same observations at every step, the same flights; and the
search's lower bound and endgame (``endgame.py``) against an exhaustive search."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from uavswarm.algorithms.generalist import endgame, flight, paths, policy
from uavswarm.algorithms.generalist.net import LocalQNets, WindowQNet
from uavswarm.algorithms.generalist.policy import branches, flight_budget, fly_policy
from uavswarm.planners.generalist_teacher import TeacherFlight, fly_teacher
from uavswarm.task.generator import MapSpec, generate_map
from uavswarm.task.maps import MOVES, Map, load_map, make_map
from uavswarm.task.replay import replay
from uavswarm.task.turns import TurnCoverageEnv

# two rooms joined by nothing, each with its own UAV: paths between them do not exist
TWO_ROOMS = make_map("two-rooms", ["....#....", "....#....", "..#.#.#..", "....#...."], 2, [[0, 0], [3, 8]])


def maps():
    return [
        load_map("9x9", 3),
        load_map("5x5", 1),
        TWO_ROOMS,
        generate_map(MapSpec(12, 15, 0.25, "walls", "spread", 4, seed=3)),
        generate_map(MapSpec(14, 14, 0.2, "blocks", "corner", 6, seed=1)),
    ]


@pytest.mark.parametrize(
    "layout, radius", [(m, 5) for m in maps()] + [(m, 2) for m in maps()[2:4]], ids=lambda v: getattr(v, "name", v)
)
def test_every_observation_equals_the_environments(layout, radius):
    """Moves towards the nearest uncovered cell, random valid moves and now and then an invalid
    one, until the map is covered; after each, both give the same window, scalars, valid moves
    and fallback move, value for value (also with a smaller window, whose clipping the fast
    flight's pruned fields rely on)."""
    env = TurnCoverageEnv(lambda k: layout, 1, layout.height, layout.width, len(layout.starts), radius=radius)
    td = env.reset()
    fast = flight.WindowFlight(layout, radius)
    rng = random.Random(0)
    for _ in range(10 * layout.free_cells):
        window, scalars, valid = fast.observe()
        assert np.array_equal(window, td["observation"][0].numpy())
        assert np.array_equal(scalars, td["scalars"][0].numpy())
        assert np.array_equal(valid, td["action_mask"][0].numpy())
        assert fast.shortest_move() == int(env.shortest_moves()[0])
        draw = rng.random()
        if draw < 0.05:
            action = rng.randrange(4)
        elif draw < 0.4:
            action = rng.choice(np.flatnonzero(valid).tolist())
        else:
            action = fast.shortest_move()
        done = fast.step(action)
        td = env.step(td.set("action", torch.tensor([action])))["next"]
        assert done == bool(td["terminated"][0, 0]) and fast.actions == int(td["total_actions"][0, 0])
        assert fast.streak.tolist() == env.streak[0, : fast.n].tolist()
        if done:
            break
    assert done, "random moves did not cover the map"


def test_all_pairs_equals_bfs_and_marks_what_no_path_joins():
    dist, index = paths.all_pairs(np.array([[c == "." for c in row] for row in TWO_ROOMS.grid]))
    W = TWO_ROOMS.width
    assert dist[index[0], index[3 * W + 3]] == 6  # round the obstacle at (2, 2)
    assert dist[index[0], index[8]] == paths.FAR  # the other room
    assert dist[index[3 * W + 8], index[5]] == 6 and (np.diag(dist) == 0).all()
    assert (dist == dist.T).all()


def test_all_pairs_in_blocks_of_sources_is_the_whole_search(monkeypatch):
    """The matrix comes from blocks of searches (its float64 peak bounded): whatever the block, the
    same matrix as one search from every cell, unreachable pairs included."""
    from scipy.sparse.csgraph import shortest_path

    for layout in (TWO_ROOMS, generate_map(MapSpec(16, 24, 0.24, "walls", "corner", 6, seed=5))):
        free = paths.free_mask(layout.grid)
        whole = shortest_path(paths.free_graph(free)[0], directed=False, unweighted=True)
        whole[~np.isfinite(whole)] = paths.FAR
        cells = whole.shape[0]
        for entries in (1, 7 * cells, 10**9):  # one source a block, seven (the last one short), all
            monkeypatch.setattr(paths, "SOURCES_PER_BLOCK", entries)
            dist, _ = paths.all_pairs(free)
            assert dist.dtype == np.int16 and (dist == whole.astype(np.int16)).all()


# a corridor that winds over the map: its ends lie 30 steps apart, farther than height + width
SNAKE = make_map(
    "snake", [".......", "######.", ".......", ".######", ".......", "######.", "......."], 2, [[0, 0], [0, 0]]
)


def test_the_diameter_is_the_longest_shortest_path(monkeypatch):
    """From the distance matrix, the longest of the breadth-first path lengths (cells no path joins
    do not count); on a map too large for the matrix, an upper bound at most twice it, exact on
    a corridor."""
    walled = generate_map(MapSpec(16, 24, 0.24, "walls", "corner", 6, seed=5))
    for layout in (SNAKE, TWO_ROOMS, load_map("9x9", 3), walled):
        dist, _ = paths.all_pairs(paths.free_mask(layout.grid))
        longest = int(dist[dist < paths.FAR].max())
        assert paths.diameter(layout) == longest
        monkeypatch.setattr(paths, "EXACT_DIAMETER_CELLS", 0)
        assert longest <= paths.diameter(layout) <= 2 * longest
        monkeypatch.undo()
    assert paths.diameter(SNAKE) == 30 and paths.diameter(TWO_ROOMS) == 6
    monkeypatch.setattr(paths, "EXACT_DIAMETER_CELLS", 0)
    assert paths.diameter(SNAKE) == 30
    # one bound per part of the map, from its first start: other starts in it add nothing
    spread = generate_map(MapSpec(16, 16, 0.2, "mixed", "spread", 5, seed=2))
    first = Map(spread.name, spread.grid, spread.starts[:1])
    assert paths.diameter(spread) == paths.diameter(first)


def test_a_maps_distance_matrix_is_computed_once_and_read_only():
    """Every flight of a map shares one matrix (the stall's diameter too); nothing can write it."""
    dist, index = paths.distances(SNAKE)
    assert flight.WindowFlight(SNAKE, 2).dist is dist and paths.distances(SNAKE)[1] is index
    assert not dist.flags.writeable and not index.flags.writeable
    with pytest.raises(ValueError):
        dist[0, 0] = 1
    paths.forget_distances()
    again = paths.distances(SNAKE)[0]
    assert again is not dist and (again == dist).all()


def test_a_uav_crossing_a_long_way_is_not_stalled(monkeypatch):
    """The stall is a map crossing: height + width, or the longest shortest path where walls make
    it longer. On the snake the teacher's second UAV follows the first along the corridor, 29
    actions without a new cell: no fallback; with a stall of height + width (14) its moves would
    have been counted as the fallback's, the same moves."""
    assert policy.default_stall(SNAKE) == 30 and policy.default_stall(load_map("8x8", 2)) == 16
    flown = fly_teacher(SNAKE)
    assert flown.fallback_moves == 0
    monkeypatch.setattr(policy, "default_stall", lambda layout: layout.height + layout.width)
    assert fly_teacher(SNAKE) == TeacherFlight(flown.actions, 15)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_fast_flight_is_the_environments_flight(monkeypatch, seed):
    """fly_policy's greedy flight, with and without the environment, on maps where an untrained
    network stalls (so the fallback flies too) and where it does not."""
    torch.manual_seed(seed)
    net = WindowQNet(5, 8, 32).eval()
    cases = [load_map("8x8", 2), generate_map(MapSpec(10, 12, 0.2, "mixed", "corner", 4, seed=seed)), TWO_ROOMS]
    fast = [fly_policy(net, layout)[0] for layout in cases]
    monkeypatch.setattr(flight, "MAX_FREE_CELLS", 0)  # every map flies in the environment
    slow = [fly_policy(net, layout)[0] for layout in cases]
    assert fast == slow
    assert any(f.fallback_moves > 0 for f in fast)


def per_uav_networks(shared: WindowQNet, uavs: int) -> LocalQNets:
    """A network per UAV, each ``shared`` moved by its own amount (UAV 0's not at all)."""
    local = LocalQNets.from_shared(shared, uavs).eval()
    with torch.no_grad():
        for u, one in enumerate(local.nets):
            for p in one.parameters():
                p.add_(0.05 * u * torch.randn_like(p))
    return local


def test_a_network_per_uav_flies_each_uav_by_its_own_network(monkeypatch):
    """With a network per UAV, the fast flight (which moves flights by turns of the acting UAV)
    is the environment's (which asks the environment whose turn it is), and it is not the shared
    network's flight: every UAV is flown by its own network."""
    torch.manual_seed(0)
    shared = WindowQNet(5, 8, 32).eval()
    local = per_uav_networks(shared, 4)
    layout = generate_map(MapSpec(10, 12, 0.2, "mixed", "corner", 4, seed=0))
    fast = fly_policy(local, layout)[0]
    monkeypatch.setattr(flight, "MAX_FREE_CELLS", 0)  # every map flies in the environment
    assert fly_policy(local, layout)[0] == fast
    assert fast != fly_policy(shared, layout)[0]


def untrained_greedy_flight():
    """An untrained network (it stalls, so the fallback flies too), 8x8 with 2 UAVs, its window
    flight, stall and budget, and its greedy flight."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("8x8", 2)
    window = flight.WindowFlight(layout, 5)
    stall, budget = flight_budget(layout)
    return net, layout, window, stall, budget, flight.fly(net, window, stall, budget)


def test_a_flight_from_a_prefix_continues_it():
    """Greedy from the first t actions of the greedy flight is that flight, fallback moves
    included (an untrained network stalls, so the prefix holds some); sampled, it keeps the
    prefix and still covers the map."""
    net, layout, window, stall, budget, (actions, fallback) = untrained_greedy_flight()
    assert fallback > 0
    for t in (0, 1, len(actions) // 2, len(actions) - 1):
        assert flight.fly(net, window, stall, budget, prefix=actions[:t]) == (actions, fallback)
    drawn = flight.fly(net, window, stall, budget, 1.0, torch.Generator().manual_seed(1), prefix=actions[:20])
    assert drawn[0][:20] == actions[:20]
    flown = replay(layout, [drawn[0][i::2] for i in range(2)])
    assert flown.covered and flown.total_actions == len(drawn[0])
    assert flight.fly(net, window, stall, budget, deadline=lambda: True) is None


@pytest.mark.parametrize("per_uav", [False, True], ids=["shared", "local"])
def test_flights_side_by_side_are_the_flights_one_by_one(per_uav):
    """fly_many over twins of one map: greedy, each flight is the one fly gives alone, whatever
    its prefix and whatever the others do; drawn, every flight covers the map and the same
    generator seed draws the same flights. With a network per UAV too, whose flights side by side
    move by turns of their acting UAV (the prefixes leave them at different UAVs' turns)."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    if per_uav:
        net = per_uav_networks(net, 4)
    layout = generate_map(MapSpec(10, 12, 0.2, "mixed", "corner", 4, seed=0))
    window = flight.WindowFlight(layout, 5)
    stall, budget = flight_budget(layout)
    greedy = flight.fly(net, window, stall, budget)
    prefixes = [None, greedy[0][:7], [*greedy[0][:30], 3], greedy[0][:1]]
    alone = [flight.fly(net, window, stall, budget, prefix=p) for p in prefixes]
    twins = [window.twin() for _ in prefixes]
    assert flight.fly_many(net, twins, stall, budget, [0.0] * 4, prefixes=prefixes) == alone
    temperatures = [0.0, 0.5, 1.0, 2.0]
    drawn = flight.fly_many(net, twins, stall, budget, temperatures, torch.Generator().manual_seed(4))
    again = flight.fly_many(net, twins, stall, budget, temperatures, torch.Generator().manual_seed(4))
    assert drawn == again and drawn[0] == greedy and drawn[1] != drawn[2]
    for actions, _ in drawn:
        flown = replay(layout, [actions[i::4] for i in range(4)])
        assert flown.covered and flown.total_actions == len(actions)


def test_a_bound_gives_up_only_the_flights_that_cannot_land_below_it():
    """Every action covers at most one cell: a flight of L actions lands under any bound above L
    and is given up under a bound of L or less, from its start or from a prefix."""
    net, layout, window, stall, budget, (actions, fallback) = untrained_greedy_flight()
    L = len(actions)
    for prefix in (None, actions[: L // 2]):
        assert flight.fly_many(net, [window], stall, budget, [0.0], prefixes=[prefix], bound=L + 1) == [
            (actions, fallback)
        ]
        assert flight.fly_many(net, [window], stall, budget, [0.0], prefixes=[prefix], bound=L) == [None]
    # a bound of the free cells gives up a flight at its first move that covers nothing
    assert flight.fly_many(net, [window], stall, budget, [0.0], bound=layout.free_cells) == [None]


def test_the_search_stops_at_a_flight_that_wastes_no_action():
    """A corridor flown east from its west end: the greedy flight covers a cell with every action,
    so no flight can be shorter and the search flies no other; on a map where the greedy flight
    wastes moves it flies them all."""

    class East(torch.nn.Module):
        per_uav, radius = False, 5

        def forward(self, observation, scalars, uav=None):
            return torch.tensor([0.0, 1.0, 0.0, 0.0]).expand(observation.shape[0], 4)

    corridor = make_map("corridor", ["......"], 1, [[0, 0]])
    never = lambda: False  # noqa: E731
    greedy, best, flown = policy.search_alone(East(), corridor, 50, (0.5,), torch.Generator().manual_seed(0), never)
    assert greedy == best and best.total_actions == 5 and flown == 1
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("8x8", 2)
    greedy, best, flown = policy.search_alone(net, layout, 20, (0.5,), torch.Generator().manual_seed(0), never)
    assert flown == 21 and best.total_actions <= greedy.total_actions


def test_branches_change_one_move_of_the_flight_where_the_policy_decides():
    """Every branch is a valid move other than the flight's at a step where the acting UAV is
    not stalled, and there is one for each such move (counted on the grid's own neighbours)."""
    _, layout, window, stall, _, (actions, fallback) = untrained_greedy_flight()
    assert fallback > 0  # an untrained network stalls: some steps are the fallback's
    found = branches(window, actions, stall, torch.Generator().manual_seed(0))
    expected = set()
    cells = [list(s) for s in layout.starts]
    streak = [0] * 2
    seen = {tuple(c) for c in cells}
    for t, action in enumerate(actions):
        u = t % 2
        if streak[u] < stall:
            for move, (dr, dc) in enumerate(MOVES[:4]):
                r, c = cells[u][0] + dr, cells[u][1] + dc
                if move != action and 0 <= r < layout.height and 0 <= c < layout.width and layout.grid[r][c] == ".":
                    expected.add((t, move))
        dr, dc = MOVES[action]
        cells[u] = [cells[u][0] + dr, cells[u][1] + dc]
        streak[u] = 0 if tuple(cells[u]) not in seen else streak[u] + 1
        seen.add(tuple(cells[u]))
    assert len(found) == len(expected) and set(found) == expected
    assert found != branches(window, actions, stall, torch.Generator().manual_seed(1))  # the order is drawn


def opening_states(layout, depth: int) -> set:
    """Every state (UAV cells, covered cells, turn) reached by ``depth`` valid moves from the
    starts, by a walk over the grid itself (no stall comes so early on these maps)."""
    n = len(layout.starts)
    states = {(tuple(map(tuple, layout.starts)), frozenset(map(tuple, layout.starts)), 0)}
    for _ in range(depth):
        deeper = set()
        for cells, covered, turn in states:
            r, c = cells[turn]
            for dr, dc in MOVES[:4]:
                there = (r + dr, c + dc)
                if (
                    0 <= there[0] < layout.height
                    and 0 <= there[1] < layout.width
                    and layout.grid[there[0]][there[1]] == "."
                ):
                    moved = (*cells[:turn], there, *cells[turn + 1 :])
                    deeper.add((moved, covered | {there}, (turn + 1) % n))
        states = deeper
    return states


@pytest.mark.parametrize("most", [1, 10, 60])
def test_openings_are_every_distinct_state_as_deep_as_allowed(most):
    """The openings are one prefix per state reached by that many valid moves, all of them, as
    deep as at most ``most`` of them exist (one level deeper there would be more)."""
    layout = load_map("6x6", 3)  # all three UAVs on (0, 0)
    window = flight.WindowFlight(layout, 5)
    stall, _ = flight_budget(layout)
    found = policy.openings(window, stall, most)
    assert window.actions == 0  # left restarted
    depth = len(found[0])
    assert all(len(prefix) == depth for prefix in found) and len(found) <= most
    reached = set()
    for prefix in found:
        flight.fly_prefix(window, prefix, stall)
        cells = tuple(divmod(int(p), layout.width) for p in window.pos)
        covered = frozenset(
            divmod(int(c), layout.width) for c in np.flatnonzero(window.free & ~window_uncovered(window))
        )
        reached.add((cells, covered, window.turn))
    assert len(reached) == len(found) and reached == opening_states(layout, depth)
    assert len(opening_states(layout, depth + 1)) > most


def window_uncovered(window: flight.WindowFlight) -> np.ndarray:
    """``window``'s uncovered cells as a mask over the whole grid."""
    mask = np.zeros(window.H * window.W, dtype=bool)
    mask[np.flatnonzero(window.free)[window.uncovered]] = True
    return mask


def test_the_search_flies_every_opening_first():
    """With as many flights as openings, the search flies them all (greedily, before any other):
    its best flight is no longer than the greedy completion of any opening, and replays."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("6x6", 2)
    window = flight.WindowFlight(layout, 5)
    stall, budget = flight_budget(layout)
    found = policy.openings(window, stall, 40)
    completions = flight.fly_many(
        net, [window.twin() for _ in found], stall, budget, [0.0] * len(found), prefixes=found
    )
    shortest = min(len(done[0]) for done in completions if done)
    never = lambda: False  # noqa: E731
    _, best, flown = policy.search_alone(
        net, layout, len(found), (0.5,), torch.Generator().manual_seed(0), never, opening=40
    )
    assert best.total_actions <= shortest and flown == len(found) + 1
    moves = replay(layout, [best.actions[i::2] for i in range(2)])
    assert moves.covered and moves.total_actions == best.total_actions


def test_a_plan_of_the_greedy_flight_alone_builds_no_openings(monkeypatch):
    """``rollouts=0`` flies the greedy flight only, so the search does not walk the openings
    (a few tens of milliseconds on a 9x9 map, as long as the flight itself); with flights it does."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("6x6", 2)
    walked = []
    real = policy.openings
    monkeypatch.setattr(policy, "openings", lambda *args: walked.append(args) or real(*args))
    never = lambda: False  # noqa: E731
    greedy, best, flown = policy.search_alone(net, layout, 0, (0.5,), torch.Generator().manual_seed(0), never)
    assert not walked and greedy == best and flown == 1
    policy.search_alone(net, layout, 4, (0.5,), torch.Generator().manual_seed(0), never)
    assert len(walked) == 1


def test_a_search_of_branches_alone_ends_at_a_flight_no_one_move_change_shortens():
    """``kinds=("branch",)``: the best flight replays to its length, is no longer than the greedy
    flight, and no branch of it, completed greedily and flown without a bound, lands shorter;
    with a cap of a few flights it stops at the cap."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("6x6", 2)
    never = lambda: False  # noqa: E731
    greedy, best, flown = policy.search_alone(
        net, layout, 10_000, (0.5,), torch.Generator().manual_seed(0), never, kinds=("branch",)
    )
    assert best.total_actions < greedy.total_actions and 1 < flown < 10_000
    moves = replay(layout, [best.actions[i::2] for i in range(2)])
    assert moves.covered and moves.total_actions == best.total_actions
    window = flight.WindowFlight(layout, net.radius)
    stall, budget = flight_budget(layout)
    for t, move in branches(window, best.actions, stall, torch.Generator().manual_seed(0)):
        (landed,) = flight.fly_many(net, [window], stall, budget, [0.0], prefixes=[[*best.actions[:t], move]])
        assert landed is None or len(landed[0]) >= best.total_actions
    _, _, capped = policy.search_alone(
        net, layout, 3, (0.5,), torch.Generator().manual_seed(0), never, kinds=("branch",)
    )
    assert capped == 4


def fewest_actions_left(window: flight.WindowFlight, stays: bool = True) -> int:
    """The fewest actions that cover the rest of ``window``'s map from its state, by breadth-first
    search over (positions, uncovered cells, turn), every move tried (an invalid one stays; with
    ``stays=False`` only valid moves, unless a UAV has none)."""
    start = (tuple(window.pos.tolist()), frozenset(np.flatnonzero(window.uncovered).tolist()), window.turn)
    frontier, seen, depth = [start], {start}, 0
    while frontier:
        depth += 1
        nxt = []
        for pos, left, turn in frontier:
            here = pos[turn]
            valid = [a for a in range(4) if window.valid[here, a]]
            for action in range(4) if stays or not valid else valid:
                there = here + window.offset[action] if window.valid[here, action] else here
                rest = left - {int(window.index[there])}
                if not rest:
                    return depth
                state = ((*pos[:turn], int(there), *pos[turn + 1 :]), rest, (turn + 1) % window.n)
                if state not in seen:
                    seen.add(state)
                    nxt.append(state)
        frontier = nxt
    raise AssertionError("the map cannot be covered")


TINY = [
    make_map("room", ["...", ".#.", "..."], 2, [[0, 0], [2, 2]]),
    make_map("strip", ["....", "...."], 3, [[0, 0], [0, 0], [1, 3]]),
    make_map("hook", ["....", "##..", "...."], 2, [[0, 0], [0, 0]]),
    make_map("lane", [".....", "#.#.#"], 1, [[0, 2]]),
]


@pytest.mark.parametrize("layout", TINY, ids=lambda m: m.name)
def test_the_lower_bound_on_the_actions_left_never_exceeds_the_fewest(layout):
    """At every state of random flights the bound lies between the cells left and the exact
    fewest actions left (a breadth-first search), and it is above the cells left somewhere."""
    window = flight.WindowFlight(layout, 5)
    rng = random.Random(1)
    above = False
    for _ in range(6):
        window.restart()
        while window.left:
            bound = window.least_actions_left()
            assert window.left <= bound <= fewest_actions_left(window)
            above |= bound > window.left
            window.step(rng.randrange(4))
    assert above


def states_of(window: flight.WindowFlight, rng: random.Random):
    """The state before each action of a random flight (valid moves only) over ``window``'s map,
    the window left in it, as the endgame reads it."""
    window.restart()
    while window.left:
        pos = tuple(int(window.index[p]) for p in window.pos)
        yield pos, frozenset(np.flatnonzero(window.uncovered).tolist()), window.turn
        here = window.pos[window.turn]
        window.step(rng.choice(np.flatnonzero(window.valid[here]).tolist()))


@pytest.mark.parametrize("layout", TINY, ids=lambda m: m.name)
def test_the_endgame_finds_the_fewest_actions_left(layout):
    """From every state of random flights, :meth:`Endgame.finish` with room to spare flies the
    fewest actions of an exhaustive search over valid moves, and the flight it returns covers
    the map from there; asked for fewer than that, it finds nothing."""
    window = flight.WindowFlight(layout, 5)
    finisher = endgame.Endgame(window)
    rng = random.Random(2)
    never = lambda: False  # noqa: E731
    for _ in range(3):
        for pos, left, turn in list(states_of(window, rng)):
            probe = window.twin()
            probe.pos = np.array([np.flatnonzero(window.free)[p] for p in pos])
            probe.uncovered = np.isin(np.arange(window.free_cells), list(left))
            probe.left, probe.turn = len(left), turn
            exact = fewest_actions_left(probe, stays=False)
            finisher.nodes = 0
            rest = finisher.finish(pos, left, turn, exact + 5, never)
            assert rest is not None and len(rest) == exact
            covered = [probe.step(a) for a in rest]
            assert covered[-1] and not any(covered[:-1])
            finisher.nodes = 0
            assert finisher.finish(pos, left, turn, exact, never) is None


def test_the_endgame_shortens_a_flight_that_wastes_its_end():
    """A 1-UAV flight of a corridor that flies to the far end first and back wastes its
    return; the endgame finds the flight without waste from where the waste begins, and leaves
    an optimal flight as it is."""
    layout = make_map("corridor", ["......."], 1, [[0, 2]])
    window = flight.WindowFlight(layout, 5)
    east, west = 1, 3
    assert MOVES[east] == (0, 1) and MOVES[west] == (0, -1)
    wasteful = [east] * 4 + [west] * 6  # 4 cells east, then back over them to the 2 in the west
    short = endgame.Endgame(window).shorten(wasteful, lambda: False)
    assert short == [west] * 2 + [east] * 6  # west first: 8 actions, the bound from the start
    assert endgame.Endgame(window).shorten(short, lambda: False) == short


def test_the_endgame_stops_after_its_nodes_and_gives_the_same_flight_every_time(monkeypatch):
    """With few nodes it returns the flight (or a shorter one) without error; the result is the
    same on every run; and a search with the endgame lands its best flight as counted."""
    torch.manual_seed(0)
    net = WindowQNet(5, 8, 32).eval()
    layout = load_map("8x8", 2)
    window = flight.WindowFlight(layout, 5)
    stall, budget = flight_budget(layout)
    actions, _ = flight.fly(net, window, stall, budget)
    full = endgame.Endgame(window).shorten(actions, lambda: False)
    assert len(full) <= len(actions) and full == endgame.Endgame(window).shorten(actions, lambda: False)
    flown = replay(layout, [full[i::2] for i in range(2)])
    assert flown.covered and flown.total_actions == len(full)
    monkeypatch.setattr(endgame, "ENDGAME_NODES", 10)
    few = endgame.Endgame(window).shorten(actions, lambda: False)
    assert len(full) <= len(few) <= len(actions)
    greedy, best, _ = policy.search_alone(net, layout, 16, (0.5,), torch.Generator().manual_seed(0), lambda: False)
    flown = replay(layout, [best.actions[i::2] for i in range(2)])
    assert flown.covered and flown.total_actions == best.total_actions <= greedy.total_actions
    assert best.fallback_moves == flight.fly_prefix(window, best.actions, stall)


def test_a_flight_leaves_the_networks_output_as_it_was():
    """The flight masks the invalid moves in its own copy of the Q-values: a network that returns
    a view of a tensor it keeps (as this one does) keeps it unchanged, and every flight side by
    side reads the same values."""

    class Kept(torch.nn.Module):
        per_uav, radius = False, 5

        def __init__(self):
            super().__init__()
            self.q = torch.tensor([[0.0, 1.0, 2.0, 3.0]])

        def forward(self, observation, scalars, uav=None):
            return self.q.expand(observation.shape[0], 4)

    net, layout = Kept(), load_map("8x8", 2)
    window = flight.WindowFlight(layout, 5)
    stall, budget = flight_budget(layout)
    flown = flight.fly_many(net, [window, window.twin()], stall, budget, [0.0, 0.0])
    assert torch.equal(net.q, torch.tensor([[0.0, 1.0, 2.0, 3.0]]))
    assert flown[0] == flown[1] == flight.fly(net, window.twin(), stall, budget)
