"""``planner=policy``: the generalist policy flies the map, with an optional search at plan time.

The greedy flight of the checkpoint's policy comes first (every valid move scored, the best taken;
the fallback of :mod:`uavswarm.algorithms.generalist.policy` finishes any coverage the policy stalls
on). With ``rollouts=K`` the search flies ``K`` more flights, from the stream ``seed``, until the
``K`` are flown or the time limit passes (a flight still in the air then is dropped), and keeps the
flight with the fewest total actions (the greedy one on ties). Moves are drawn from the softmax of
the Q-values at the temperatures ``SEARCH_TEMPERATURES`` (0.05 to 1.5). On a map of up to
:data:`~uavswarm.algorithms.generalist.flight.MAX_FREE_CELLS` free cells
(:func:`~uavswarm.algorithms.generalist.policy.search_alone`) the flights fly eight at a time, from
one distance matrix, in turn of three kinds: drawn whole; the best flight so far up to a random
point, the rest drawn; the best flight with one move changed (every such change in turn, in a drawn
order), the rest greedy. With several UAVs, the greedy completions of every distinct opening come
first (``opening``, at most 256: the states reached by the first moves, as many moves deep as there
are at most that many). A flight is given up once it cannot land in fewer actions than the best (its
actions plus a lower bound on the actions it has still to fly reach the best's), and the search ends
early when the best flight reaches the lower bound from the starts, so it is optimal. When no
one-move change shortens the best flight, the endgame
(:mod:`~uavswarm.algorithms.generalist.endgame`; ``endgame=False`` leaves it out) flies its end
again by exact branch and bound where that is shorter. On a larger map they fly whole, side by side
in batches (:func:`search_batch`: fewer flights the larger the map, so that a batch ends within
seconds), flight ``i`` of a batch at temperature ``SEARCH_TEMPERATURES[i mod 8]``. Given the seed
and ``K``, and a time limit that is not reached, the plan is the same on every run.

With ``polish=K`` (``K > 0``) the search ends at :data:`POLISH_SHARE` of the time left when the
planner starts (the weights loaded), and the rest goes to ``planner=improve``'s route local search
started from the best flight (:func:`~uavswarm.planners.improve.polish`: cells moved between the
UAVs' routes and each route reordered, to a local optimum, then up to ``K`` kicks, from the stream
``seed``; no exact stage); the plan is the better of the two by the objective, and
``details.polish`` says what the local search did
(``details.fallback_moves`` and ``search_total_actions`` are then the search's best flight's). The
learned policy then chooses where the local search starts, a classical method finishes the plan:
``policy + search + polish`` in the tables, beside ``planner=improve``, which starts from the
heuristics' plans instead.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

from uavswarm.planners.flight import fly
from uavswarm.planners.grid import Deadline, Grid
from uavswarm.task.maps import MOVES, Map

SHIPPED_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "generalist.pt"
SEARCH_BATCH = 16
SEARCH_BATCH_CELLS = 4096  # free cells x flights per batch at most (at least one flight)
POLISH_SHARE = 0.5  # with polish, the search's share of the time limit; the local search has the rest


def search_batch(free_cells: int) -> int:
    """Flights flown side by side: :data:`SEARCH_BATCH`, fewer on large maps."""
    return max(1, min(SEARCH_BATCH, SEARCH_BATCH_CELLS // free_cells))


@lru_cache(maxsize=4)
def network(path: str):
    """The network saved at ``path``, loaded once per process."""
    from uavswarm.algorithms.generalist.policy import load_weights

    return load_weights(path)[0]


@contextmanager
def one_thread() -> Iterator[None]:
    """Torch on one thread inside (a ``with`` block, or a function it decorates), as it was after. A
    plan's forward passes are one window (or a few) each, which a second thread does not speed up;
    beside another busy process, torch's threads waiting on each other made the greedy 32x32 plan
    with 8 UAVs 33 s instead of 0.57 s."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


@one_thread()
def policy(
    grid: Grid,
    deadline: Deadline,
    checkpoint: str = "",
    rollouts: int = 0,
    seed: int = 0,
    endgame: bool = True,
    opening: int | None = None,
    polish: int = 0,
    objective: str = "total_actions",
) -> tuple[list[list[int]], dict]:
    """One walk per UAV from the policy's best flight (polished by the route local search with
    ``polish`` kicks, judged by ``objective``), and what the plan's ``details`` record; torch on
    one thread meanwhile (:func:`one_thread`, as a decorator). ``details.load_seconds``: importing
    torch and reading the weights, part of the time limit (seconds in a new process, none once loaded)."""
    started = time.perf_counter()
    import torch

    from uavswarm.algorithms.generalist.policy import (
        OPENING_STATES,
        SEARCH_TEMPERATURES,
        default_stall,
        flies_alone,
        fly_policy,
        search_alone,
    )

    path = str(Path(checkpoint) if checkpoint else SHIPPED_CHECKPOINT)
    net = network(path)
    load_seconds = time.perf_counter() - started
    layout = grid.layout
    generator = torch.Generator().manual_seed(seed)
    whole, deadline = deadline, Deadline(deadline.left() * POLISH_SHARE) if polish else deadline
    if flies_alone(layout):
        greedy, best, flown = search_alone(
            net,
            layout,
            rollouts,
            SEARCH_TEMPERATURES,
            generator,
            deadline.passed,
            endgame=endgame,
            opening=OPENING_STATES if opening is None else opening,
        )
    else:
        stall = default_stall(layout)  # on such a map a bound from searches: once, not per batch
        greedy = best = fly_policy(net, layout, stall=stall)[0]
        flown, attempted = 1, 0
        while attempted < rollouts and not deadline.passed():
            batch = min(search_batch(layout.free_cells), rollouts - attempted)
            attempted += batch
            ladder = torch.tensor([SEARCH_TEMPERATURES[i % len(SEARCH_TEMPERATURES)] for i in range(batch)])
            flights = fly_policy(net, layout, batch, ladder, generator, stall=stall, deadline=deadline.passed)
            for flight in flights:
                if flight.total_actions < best.total_actions:
                    best = flight
            flown += len(flights)
    details = {
        "checkpoint": path,
        "fallback_moves": best.fallback_moves,
        "flights": flown,
        "greedy_total_actions": greedy.total_actions,
        "load_seconds": round(load_seconds, 3),
    }
    walks = walks_of(grid, best.actions)
    if polish:
        from uavswarm.planners.improve import polish as route_search

        walks, details["polish"] = route_search(grid, walks, whole, objective, polish, seed)
        details["search_total_actions"] = best.total_actions
    return walks, details


def polish_flight(layout: Map, actions: list[int], kicks: int, seed: int) -> list[int]:
    """The flight ``actions`` (UAV ``t mod n``'s action ``t``) polished without a time limit by the
    route local search (:func:`~uavswarm.planners.improve.polish`, ``kicks`` kicks from the stream
    ``seed``): the polished plan's actions in the same turn order, or ``actions`` where it finds
    nothing shorter. The fine-tuning's ``tune_polish`` (the entry point hands it this function)."""
    from uavswarm.planners.improve import polish

    grid = Grid(layout)
    walks, details = polish(grid, walks_of(grid, actions), Deadline(), "total_actions", kicks, seed)
    if not details["improved"]:
        return actions
    flown = fly(grid, walks)
    return [flown.actions[t % grid.n_uavs][t // grid.n_uavs] for t in range(flown.total_actions)]


def walks_of(grid: Grid, actions: list[int]) -> list[list[int]]:
    """The cell walks of a flight whose action ``t`` is UAV ``t mod n``'s.

    Every move is valid (they are masked) except those of a UAV walled in on its start, which
    has none: it stays, as :func:`~uavswarm.planners.flight.fly` flies a walk that is over."""
    n = grid.n_uavs
    walks = [[s] for s in grid.starts]
    for t, action in enumerate(actions):
        r, c = grid.cells[walks[t % n][-1]]
        dr, dc = MOVES[action]
        target = grid.index.get((r + dr, c + dc))
        if target is not None:
            walks[t % n].append(target)
    return walks
