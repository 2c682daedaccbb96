"""``planner=improve``: route local search from the best heuristic plans, then iterated local search.

A plan is read as one *route* per UAV: the cells it is the first to cover, in order, joined by
shortest paths; every free cell belongs to exactly one route, so every plan covers the map. A
route's length is the sum of its legs (shortest-path moves), and the longest route is what the
lock-step figures follow (the makespan, and the total actions, about ``n`` times it). Each round
takes the longest route and tries its cells, those whose removal shortens it most first: a cell
moves to the position in another route where it lengthens that route least, when the route lengths,
longest first, then compare lower (the longest shorter, or as long with the next one shorter, and
so on). When no cell can move, each route changed since it was last reordered (the longest
first) is reordered within itself (:func:`reorder`: 2-opt, and or-opt of one to three cells,
until neither shortens it), which shortens it without touching the others, and the moves between
routes go on. The search stops at the time limit or when neither is left (a local optimum). The
local search itself draws no random number: ties go by cell index.

Starting plans: spanning-tree coverage (:mod:`uavswarm.planners.stc`), boustrophedon and greedy,
each while time is left, then partition with at most a third of the time left. Each is improved to
its local optimum in turn, the one with the shortest longest route first, while time is left; the
best plan flown, improved or not, is kept. For ``sum_of_lengths`` (UAVs may stop after their last
new cell) each search, at its local optimum, goes on moving cells out of any route while the sum of
the route lengths falls, and the better of the two local optima by that objective is the start's
result. Then, with the time left, an iterated local search from the best of them
(:meth:`RouteSearch.kick`): up to ``kicks`` times, one to four random cells move to their cheapest
place in another route whatever the cost, the local search runs again, and the result replaces the
current routes when its key is no worse (so the search also walks along plateaus). The random
stream is ``seed``'s; with the same seed the plan is the same whenever every kick finishes within
the time limit (``details`` counts the kicks done). Distances are breadth-first searches from the
cells tried (the grid keeps the last few tables) and searches that stop at their target for the
legs, so a round costs a few searches of the map.

Last, the exact stage (``prove``, on by default), where the exact planner's model fits
(:data:`~uavswarm.planners.optimal.MAX_MODEL_BOOLEANS`) and OR-Tools is installed: with the time
left, :func:`~uavswarm.planners.optimal.deepen` rules out the values from the proven bound up to
the plan's, one CP-SAT probe at a time, and returns a better plan if a probe finds one. The plan
is then proven optimal, or its bound raised as far as the time allowed (``details["exact"]``
says which, or why the stage did not run). On the paper's maps it finishes in seconds; on large
maps the local search takes the whole time limit and the stage does not run.

:func:`polish` is the local search and its kicks from one given plan (no starting planners, no
exact stage): ``planner=policy``'s ``polish`` runs it from the learned policy's best flight.
"""

from __future__ import annotations

import contextlib
import random
from itertools import pairwise

import numpy as np

from uavswarm.errors import UavswarmError
from uavswarm.planners import optimal as exact
from uavswarm.planners.bounds import Bounds
from uavswarm.planners.boustrophedon import boustrophedon
from uavswarm.planners.flight import Walk, fly, objective_value
from uavswarm.planners.greedy import greedy
from uavswarm.planners.grid import UNREACHABLE, Deadline, Grid, OutOfTimeError
from uavswarm.planners.partition import partition
from uavswarm.planners.stc import stc

# the length of a leg between cells of different components: no move ever creates one
FAR = 10**9
# reordering a route never makes a leg longer than this (the distances it reads stop there)
REORDER_RADIUS = 32
# or-opt moves segments of up to this many consecutive cells
SEGMENT = 3


def routes_of(grid: Grid, walks: list[Walk]) -> list[list[int]]:
    """Per UAV its start, then the cells it is the first to cover, in the order flown."""
    flight = fly(grid, walks)
    position = list(grid.starts)
    seen = set(position)
    routes = [[s] for s in position]
    for cycle in range(max(len(a) for a in flight.actions)):
        for i, actions in enumerate(flight.actions):
            if cycle < len(actions):
                position[i] = _step(grid, position[i], actions[cycle])
                if position[i] not in seen:
                    seen.add(position[i])
                    routes[i].append(position[i])
    return routes


def _step(grid: Grid, cell: int, action: int) -> int:
    for v in grid.neighbours[cell]:
        if grid.action(cell, v) == action:
            return v
    return cell  # an invalid action leaves the UAV in place


def walks_of(grid: Grid, routes: list[list[int]]) -> list[Walk]:
    """Each route flown along shortest paths between its consecutive cells."""
    walks = []
    for route in routes:
        walk = [route[0]]
        for a, b in pairwise(route):
            walk += grid.path(a, b)[1:]
        walks.append(walk)
    return walks


def _value(grid: Grid, walks: list[Walk], objective: str) -> int:
    return objective_value(fly(grid, walks), objective)


class RouteSearch:
    """The local search over ``routes`` (see the module docstring); with ``by_sum`` it shortens
    the sum of the routes instead (the ``sum_of_lengths`` objective), taking cells from any route."""

    def __init__(self, grid: Grid, routes: list[list[int]], by_sum: bool = False):
        self.grid = grid
        self.by_sum = by_sum
        self.routes = [list(r) for r in routes]
        self.legs = [[self.d(a, b) for a, b in pairwise(r)] for r in self.routes]
        self.lengths = [sum(legs) for legs in self.legs]
        self.unordered = set(range(len(self.routes)))  # routes changed since their last reorder

    def d(self, a: int, b: int) -> int:
        d = self.grid.distance(a, b)  # searches only as far as b: consecutive cells are mostly near
        return FAR if d == UNREACHABLE else d

    def key(self, lengths: list[int]) -> tuple[int, ...]:
        # the lengths longest first, compared in order: shortening one of several longest routes
        # counts, so ties at the top do not stop the search (after their sum, for sum_of_lengths)
        ordered = tuple(sorted(lengths, reverse=True))
        return (sum(lengths), *ordered) if self.by_sum else ordered

    def round(self, deadline: Deadline | None = None) -> bool:
        """One improving move, if there is one; False at a local optimum (or the deadline)."""
        order = sorted(range(len(self.routes)), key=lambda i: (-self.lengths[i], i))
        if len(order) > 1 and any(self._round_from(i, deadline) for i in (order if self.by_sum else order[:1])):
            return True
        # a shorter route lowers the key whichever it is (the lengths are compared longest first)
        for i in [i for i in order if i in self.unordered]:
            if deadline is not None and deadline.passed():
                return False
            self.unordered.discard(i)
            if self._reorder(i):
                return True
        return False

    def _reorder(self, i: int) -> bool:
        """Reorder route ``i`` within itself (:func:`reorder`); True if that shortened it."""
        route = self.routes[i]
        if len(route) < 3:
            return False
        dist = self.grid.distance_block(route, REORDER_RADIUS)
        for k, leg in enumerate(self.legs[i]):  # the legs flown now, however long
            dist[k, k + 1] = dist[k + 1, k] = leg
        order = reorder(dist)
        legs = [int(dist[a, b]) for a, b in pairwise(order)]
        if sum(legs) >= self.lengths[i]:
            return False
        self.routes[i], self.legs[i], self.lengths[i] = [route[k] for k in order], legs, sum(legs)
        return True

    def _round_from(self, longest: int, deadline: Deadline | None) -> bool:
        """One improving move of a cell out of route ``longest``, if there is one."""
        route, legs = self.routes[longest], self.legs[longest]
        savings = []
        for k in range(1, len(route)):
            after = legs[k] if k < len(legs) else 0
            bridge = self.d(route[k - 1], route[k + 1]) if k + 1 < len(route) else 0
            savings.append((legs[k - 1] + after - bridge, -route[k], k, bridge))
        savings.sort(reverse=True)
        before = self.key(self.lengths)
        for saving, _, k, bridge in savings:
            if deadline is not None and deadline.passed():
                return False
            cell = route[k]
            from_cell = self._from(cell)
            best = None
            for j in range(len(self.routes)):
                if j == longest:
                    continue
                # only route j changes with the position: its cheapest one, then the whole key
                delta, pos = self._cheapest(from_cell, j)
                lengths = list(self.lengths)
                lengths[longest] -= saving
                lengths[j] += delta
                candidate = (self.key(lengths), j, pos)
                if best is None or candidate < best:
                    best = candidate
            if best is not None and best[0] < before:
                self._move(longest, k, bridge, best[1], best[2])
                return True
        return False

    def _cheapest(self, from_cell: list[int], j: int) -> tuple[int, int]:
        """The least lengthening of route ``j`` by a cell (distances ``from_cell``), and where."""
        other, legs = self.routes[j], self.legs[j]
        delta, pos = from_cell[other[-1]], len(other)
        for p in range(1, len(other)):
            d = from_cell[other[p - 1]] + from_cell[other[p]] - legs[p - 1]
            if d < delta or (d == delta and p < pos):
                delta, pos = d, p
        return delta, pos

    def copy(self) -> RouteSearch:
        """An independent copy of the routes and their legs."""
        twin = RouteSearch.__new__(RouteSearch)
        twin.grid, twin.by_sum = self.grid, self.by_sum
        twin.routes = [list(r) for r in self.routes]
        twin.legs = [list(legs) for legs in self.legs]
        twin.lengths = list(self.lengths)
        twin.unordered = set(self.unordered)
        return twin

    def kick(self, rng: random.Random, moves: int) -> None:
        """Move ``moves`` random cells, each to its cheapest position in another route, whatever
        that does to the key: the perturbation of the iterated local search."""
        for _ in range(moves):
            i = rng.randrange(len(self.routes))
            route = self.routes[i]
            if len(route) < 2:
                continue
            k = rng.randrange(1, len(route))
            from_cell = self._from(route[k])
            options = [(*self._cheapest(from_cell, j), j) for j in range(len(self.routes)) if j != i]
            if not options:
                continue
            delta, pos, j = min(options)
            if delta >= FAR:  # no other route in its component
                continue
            bridge = self.d(route[k - 1], route[k + 1]) if k + 1 < len(route) else 0
            self._move(i, k, bridge, j, pos)

    def _from(self, cell: int) -> list[int]:
        return [FAR if d == UNREACHABLE else d for d in self.grid.distances(cell)]

    def _move(self, i: int, k: int, bridge: int, j: int, pos: int) -> None:
        route, legs = self.routes[i], self.legs[i]
        cell = route.pop(k)
        if k < len(route):  # it had a successor: its two legs become one
            legs[k - 1 : k + 1] = [bridge]
        else:
            legs.pop(k - 1)
        self.lengths[i] = sum(legs)
        other, other_legs = self.routes[j], self.legs[j]
        other.insert(pos, cell)
        new = [self.d(other[pos - 1], cell)] + ([self.d(cell, other[pos + 1])] if pos + 1 < len(other) else [])
        other_legs[pos - 1 : pos] = new if pos + 1 < len(other) else new[:1]
        self.lengths[j] = sum(other_legs)
        self.unordered |= {i, j}


def reorder(dist: np.ndarray) -> list[int]:
    """An order of a route's cells ``0..k-1`` (cell 0, the start, first; the end open) that
    neither 2-opt (reversing a stretch) nor or-opt (moving one to :data:`SEGMENT` consecutive
    cells elsewhere, either way round) can shorten, starting from ``0..k-1``.

    ``dist[a, b]``: the leg from cell ``a`` to ``b`` (symmetric; ``inf`` forbids the leg; the
    legs of ``0..k-1`` must be finite). Every move taken shortens the route by at least one, so
    the loop ends; the first best move of each position is taken, so the order is deterministic.
    """
    k = len(dist)
    order = np.arange(k)
    improved = True
    while improved:
        improved = False
        for i in range(1, k - 1):  # 2-opt: reverse order[i..j]
            a, b, c = order[i - 1], order[i], order[i + 1 :]
            e = np.append(order[i + 2 :], -1)  # each j's successor, none after the last
            tail = e >= 0
            old = dist[a, b] + np.where(tail, dist[c, e], 0.0)
            new = dist[a, c] + np.where(tail, dist[b, e], 0.0)
            j = int(np.argmax(old - new))
            if old[j] - new[j] > 0:
                order[i : i + j + 2] = order[i : i + j + 2][::-1].copy()
                improved = True
        for size in range(1, SEGMENT + 1):  # or-opt: move order[i..i+size-1]
            i = 1
            while i + size <= k:
                segment, before = order[i : i + size], order[i - 1]
                after = order[i + size] if i + size < k else -1
                joined = dist[segment[-1], after] - dist[before, after] if after >= 0 else 0.0
                saved = dist[before, segment[0]] + joined
                if not np.isfinite(saved):  # its neighbours cannot be joined: it stays
                    i += 1
                    continue
                rest = np.concatenate([order[:i], order[i + size :]])
                left, right = rest, np.append(rest[1:], -1)  # insert between left[q] and right[q]
                inner = right >= 0
                base = np.where(inner, dist[left, np.maximum(right, 0)], 0.0)
                best = None
                for first, last in ((segment[0], segment[-1]), (segment[-1], segment[0])):
                    cost = dist[left, first] + np.where(inner, dist[last, np.maximum(right, 0)], 0.0) - base
                    q = int(np.argmin(cost))
                    if cost[q] < saved and (best is None or cost[q] < best[0]):
                        best = (cost[q], q, first == segment[0])
                if best is None:
                    i += 1
                    continue
                _, q, forward = best
                moved = segment if forward else segment[::-1]
                order = np.concatenate([rest[: q + 1], moved, rest[q + 1 :]])
                improved = True
    return [int(x) for x in order]


def improve(
    grid: Grid,
    deadline: Deadline,
    objective: str = "total_actions",
    kicks: int = 1000,
    seed: int = 0,
    prove: bool = True,
) -> tuple[list[Walk], int | None, dict]:
    """The improved walks, the bound the exact stage proved (None with ``prove=False``), and the
    plan's details (starting planner, rounds, longest routes, kicks, the exact stage).

    The improved routes are flown and compared, by ``objective``, with every starting plan as
    flown: the best of them is returned (``details["kept"]`` names it; ``exact`` when the exact
    stage found a better plan still)."""
    # the strongest start at scale first: on 256x256 with 100 UAVs each takes 15-30 s
    starts: dict[str, list[Walk]] = {}
    for name, planner in (("stc", stc), ("boustrophedon", boustrophedon), ("greedy", greedy)):
        if starts and deadline.passed():
            break
        try:
            starts[name] = planner(grid, deadline)
        except OutOfTimeError:
            if name == "greedy" and not starts:
                raise  # no plan at all within the time limit: one error line from make_plan
    if not deadline.passed():
        with contextlib.suppress(OutOfTimeError):  # no partition in time: the other two
            starts["partition"] = partition(grid, deadline=Deadline(deadline.left() / 3))
    searches = {name: RouteSearch(grid, routes_of(grid, walks)) for name, walks in starts.items()}
    # the most promising start first (shortest longest route); then the others while time is left
    ranked = sorted(searches, key=lambda n: searches[n].key(searches[n].lengths))
    before = {name: max(searches[name].lengths) for name in ranked}
    rounds = dict.fromkeys(ranked, 0)
    flown = {}
    for name in ranked if movable(grid) else ():
        search = searches[name]
        rounds[name] = descend(search, deadline)
        if rounds[name]:
            flown[f"improve:{name}"] = walks_of(grid, search.routes)
        if objective == "sum_of_lengths" and not deadline.passed():
            # then the sum of the routes, from there, on a copy: the better of the two is kept
            second = search.copy()
            second.by_sum = True
            rounds[name] += descend(second, deadline)
            walks = walks_of(grid, second.routes)
            if _value(grid, walks, objective) < _value(grid, flown.get(f"improve:{name}", starts[name]), objective):
                flown[f"improve:{name}"], searches[name] = walks, second
        if deadline.passed():
            break
    # the kicks start from the best local optimum, judged by the key of the objective
    for search in searches.values():
        search.by_sum = objective == "sum_of_lengths"
    base = min(ranked, key=lambda n: (searches[n].key(searches[n].lengths), ranked.index(n)))
    current, done, kept_kicks = iterate(searches[base], random.Random(seed), kicks if movable(grid) else 0, deadline)
    if kept_kicks:
        flown[f"improve:{base}+kicks"] = walks_of(grid, current.routes)
    flown.update(starts)
    kept = min(flown, key=lambda n: (_value(grid, flown[n], objective), not n.startswith("improve"), n))
    start = kept.removeprefix("improve:").removesuffix("+kicks")
    final = current if kept.endswith("+kicks") else searches[start]
    details = {
        "start": start,
        "rounds": rounds.get(start, 0),
        "longest_route_before": before[start],
        "longest_route": max(final.lengths) if kept.startswith("improve") else before[start],
        "kept": "improve" if kept.startswith("improve") else kept,
        "kicked": kept.endswith("+kicks"),  # the kept routes came out of the kicks
        "improved": [name for name in ranked if rounds[name]],
        "kicks": done,
        "kicks_improving": kept_kicks,
    }
    walks, bound, details["exact"] = flown[kept], None, "off"
    if prove:
        walks, bound, details["exact"] = _exact_stage(grid, objective, deadline, walks)
    if walks is not flown[kept]:
        details["kept"] = "exact"
    return walks, bound, details


def movable(grid: Grid) -> bool:
    """Whether a cell can move between routes: only between UAVs that share a component."""
    return len({grid.component[s] for s in grid.starts}) < grid.n_uavs


def descend(search: RouteSearch, deadline: Deadline) -> int:
    """Improving moves on ``search`` until a local optimum or the deadline; how many were made."""
    rounds = 0
    while not deadline.passed() and search.round(deadline):  # the longest route first
        rounds += 1
    return rounds


def iterate(search: RouteSearch, rng: random.Random, kicks: int, deadline: Deadline) -> tuple[RouteSearch, int, int]:
    """The iterated local search from the local optimum ``search``: up to ``kicks`` kicks of one to
    four cells, each followed by the local search, the result kept when its key is no worse (so it
    also walks along plateaus). The routes reached, the kicks done and how many improved the key."""
    current, done, improving = search, 0, 0
    while done < kicks and not deadline.passed():
        trial = current.copy()
        trial.kick(rng, rng.randint(1, 4))
        while trial.round(deadline):
            pass
        if deadline.passed():
            break  # a search cut short is not a local optimum: not counted, not kept
        done += 1
        if trial.key(trial.lengths) <= current.key(current.lengths):
            improving += trial.key(trial.lengths) < current.key(current.lengths)
            current = trial
    return current, done, improving


def polish(
    grid: Grid,
    walks: list[Walk],
    deadline: Deadline,
    objective: str = "total_actions",
    kicks: int = 1000,
    seed: int = 0,
) -> tuple[list[Walk], dict]:
    """The route local search and its kicks (no exact stage) from one given plan, ``walks``: the
    better of the improved walks and ``walks`` by ``objective`` (``walks`` on ties), and what the
    search did (``rounds``, ``kicks``, ``kicks_improving``, ``improved``: whether the walks
    returned are the search's). ``planner=policy``'s ``polish`` runs it from the policy's flight."""
    search = RouteSearch(grid, routes_of(grid, walks), by_sum=objective == "sum_of_lengths")
    rounds = descend(search, deadline)  # the reordering of each route, one UAV's too
    final, done, improving = iterate(search, random.Random(seed), kicks if movable(grid) else 0, deadline)
    found = walks_of(grid, final.routes)
    better = _value(grid, found, objective) < _value(grid, walks, objective)
    details = {"rounds": rounds, "kicks": done, "kicks_improving": improving, "improved": better}
    return (found if better else walks), details


def _exact_stage(grid: Grid, objective: str, deadline: Deadline, walks: list[Walk]) -> tuple[list[Walk], int, str]:
    """The exact stage of the module docstring: the plan, the proven bound (the combinatorial one
    of :mod:`uavswarm.planners.bounds` when the stage did not run, so that ``make_plan`` need not
    compute it again) and what it did: ``optimal``, ``bound`` (stopped before the plan's value),
    ``no OR-Tools``, ``no time left`` or ``model too large``."""
    low = Bounds(grid).lower_bound(objective)
    try:
        exact._cp_model()
    except UavswarmError:
        return walks, low, "no OR-Tools"
    if deadline.passed():  # before the model's count, which costs a search per UAV on large maps
        return walks, low, "no time left"
    if exact.model_booleans(grid, objective, low) > exact.MAX_MODEL_BOOLEANS:
        return walks, low, "model too large"
    found, low = exact.deepen(grid, objective, deadline, walks, low)
    return found, low, "optimal" if _value(grid, found, objective) <= low else "bound"
