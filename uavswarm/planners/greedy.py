"""Greedy: every UAV, in index order, takes one step towards its nearest unvisited cell.

The target is re-chosen before every action, against the coverage left by the UAVs that acted
before it (the lock-step order of the environment). Ties are broken in a fixed order: the
nearest cell by BFS distance, then the smallest ``(row, col)``, then the first move in action
order (north, east, south, west) that gets closer to it.

Each step costs the search out to the target, not the map: an unvisited neighbour is taken at
once (the smallest index among them), and otherwise the BFS stops at the first layer holding an
unvisited cell (:meth:`~uavswarm.planners.grid.Grid.nearest`). A UAV on its way to a target
``T`` at distance ``d`` does not search again while ``T`` stays unvisited: one step along the
shortest path, every unvisited cell is still at least ``d - 1`` away, and those exactly ``d - 1``
away were ``d`` away before, among the ties of which ``T`` had the smallest index; so ``T`` is
still the target and the rest of the path is still its path. The same walks as searching before
every action, with one search per target rather than per step.
"""

from __future__ import annotations

from uavswarm.planners.flight import Walk
from uavswarm.planners.grid import Deadline, Grid, OutOfTimeError


def greedy(grid: Grid, deadline: Deadline | None = None) -> list[Walk]:
    """One walk per UAV; together they cover the map, the last step completing it.

    Raises:
        OutOfTimeError: ``deadline`` passed before the walks covered the map (checked every
            cycle); without a deadline greedy always finishes.
    """
    walks = [[s] for s in grid.starts]
    visited = [False] * len(grid)
    for s in grid.starts:
        visited[s] = True
    left = visited.count(False)
    unvisited = {cell for cell, seen in enumerate(visited) if not seen}  # ``not visited``, as a set for the searches
    neighbours = grid.neighbours
    ahead: list[list[int]] = [[] for _ in walks]  # per UAV, the rest of its path, reversed (target first)

    while left:
        if deadline is not None and deadline.passed():
            raise OutOfTimeError(f"{len(grid) - left:,} of {len(grid):,} cells covered")
        for walk, path in zip(walks, ahead):
            if path and not visited[path[0]]:
                step = path.pop()  # on the way to a target still unvisited: still the target
            else:
                here = walk[-1]
                # The nearest unvisited cell is a neighbour when there is one (the UAV's own cell
                # is visited); the only shortest path to a neighbour is the step onto it.
                near = [v for v in neighbours[here] if not visited[v]]
                if near:
                    step = min(near)
                    path.clear()
                else:
                    target = grid.nearest(here, unvisited.__contains__)
                    if target is None:
                        # Everything this UAV can reach is covered (walled in, or another
                        # component): its walk is over and the flight keeps it moving over
                        # visited cells.
                        path.clear()
                        continue
                    path[:] = grid.path(here, target)[:0:-1]
                    step = path.pop()
            walk.append(step)
            if not visited[step]:
                visited[step] = True
                unvisited.discard(step)
                left -= 1
                if not left:
                    break
    return walks
