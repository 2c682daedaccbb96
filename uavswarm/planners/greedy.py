"""Greedy: every UAV, in index order, takes one step towards its nearest unvisited cell.

The target is re-chosen before every action, against the coverage left by the UAVs that acted
before it (the lock-step order of the environment). Ties are broken in a fixed order: the
nearest cell by BFS distance, then the smallest ``(row, col)``, then the first move in action
order (north, east, south, west) that gets closer to it.
"""

from __future__ import annotations

from uavswarm.planners.flight import Walk
from uavswarm.planners.grid import Grid


def greedy(grid: Grid) -> list[Walk]:
    """One walk per UAV; together they cover the map, the last step completing it."""
    walks = [[s] for s in grid.starts]
    visited = [False] * len(grid)
    for s in grid.starts:
        visited[s] = True
    left = visited.count(False)
    while left:
        for walk in walks:
            target = grid.nearest(walk[-1], lambda cell: not visited[cell])
            if target is None:
                # Everything this UAV can reach is covered (walled in, or another component):
                # its walk is over and the flight keeps it moving over visited cells.
                continue
            step = grid.path(walk[-1], target)[1]
            walk.append(step)
            if not visited[step]:
                visited[step] = True
                left -= 1
                if not left:
                    break
    return walks
