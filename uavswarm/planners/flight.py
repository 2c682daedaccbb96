"""Flying planned walks in lock-step: the paper's action lists and figures.

A planner proposes one walk per UAV (a list of cell indices from its start, each adjacent to the
one before). :func:`fly` turns the walks into what :class:`~uavswarm.task.env.CoverageEnv` would do
with them: cycles in which UAV 0, 1, ..., n-1 each take one action, ending at the single action
that completes coverage. The paper's action set has no hover, so a UAV whose walk is over keeps
moving: it steps to an already visited neighbour (back and forth), which never changes coverage.
A UAV walled in on its start cell can only make invalid moves, which count like any action.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from uavswarm.planners.grid import Grid

Walk = list[int]

# The action a UAV with no free neighbour takes: every action is invalid there, north is one.
BLOCKED_ACTION = 0

# The objectives a plan can be judged by, and the figure of a flight (or plan) each one reads.
OBJECTIVES = {"total_actions": "total_actions", "makespan": "cycles", "sum_of_lengths": "sum_path_lengths"}


@dataclass(frozen=True)
class Flight:
    """What a set of walks does when flown in lock-step.

    Attributes:
        actions: one list of action codes per UAV in cycle order (``uavswarm.task.replay`` format).
        total_actions: the paper's metric, every UAV's actions up to the completing one.
        cycles: cycles begun, the last one possibly partial.
        sum_path_lengths: sum over UAVs of the actions up to and including the UAV's last move
            onto a cell no UAV had visited before; the rest of a UAV's actions only keep it
            flying, so these prefixes alone cover the map.
        covered: whether every free cell was visited.
        invalid_actions: actions that left a UAV in place (only a walled-in UAV makes them).
    """

    actions: list[list[int]]
    total_actions: int
    cycles: int
    sum_path_lengths: int
    covered: bool
    invalid_actions: int


def fly(grid: Grid, walks: Sequence[Walk]) -> Flight:
    """Fly ``walks`` (one per UAV, each starting on its start cell) until coverage is complete,
    or until the longest walk is over (moves after that never reach a new cell).

    As in the environment, coverage is checked after each action: on a map its starts already
    cover, the first action completes it.
    """
    n = grid.n_uavs
    if len(walks) != n or any(not w or w[0] != s for w, s in zip(walks, grid.starts)):
        raise ValueError("each UAV's walk must begin on its start cell")
    position = list(grid.starts)
    visited = [False] * len(grid)
    for s in position:
        visited[s] = True
    left = visited.count(False)
    actions: list[list[int]] = [[] for _ in range(n)]
    useful = [0] * n
    invalid = 0
    cycles = max(max(len(w) for w in walks) - 1, 1)
    cycle = 0
    complete = False
    while not complete and cycle < cycles:
        for i in range(n):
            here = position[i]
            nxt = walks[i][cycle + 1] if cycle + 1 < len(walks[i]) else _keep_flying(grid, here, visited)
            if nxt is None:
                actions[i].append(BLOCKED_ACTION)
                invalid += 1
            else:
                actions[i].append(grid.action(here, nxt))
                position[i] = nxt
                if not visited[nxt]:
                    visited[nxt] = True
                    left -= 1
                    useful[i] = len(actions[i])
            if not left:
                complete = True
                break
        cycle += 1
    total = sum(len(a) for a in actions)
    return Flight(actions, total, cycle, sum(useful), complete, invalid)


def _keep_flying(grid: Grid, here: int, visited: list[bool]) -> int | None:
    """The move of a UAV with nothing left to do: a visited neighbour, else any neighbour."""
    options = grid.neighbours[here]
    if not options:
        return None
    return next((v for v in options if visited[v]), options[0])


def objective_value(figures: Flight, objective: str) -> int:
    """The figure ``objective`` judges a flight by (anything with a flight's figures will do)."""
    return getattr(figures, OBJECTIVES[objective])
