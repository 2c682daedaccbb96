"""Boustrophedon: the lawnmower sweep, split among the UAVs, with shortest-path transfers.

The free cells are put in sweep order (row 0 left to right, row 1 right to left, ...; or the
same by columns) and each UAV sweeps one contiguous stretch of that order: it flies the shortest
path to the stretch's first cell, then to each next cell it has not yet flown over, which takes
it around obstacles. The stretches are chosen by dynamic programming to minimise the longest
estimated flight (transfer plus the sweep's shortest-path hops). Of the two orientations the
one with fewer total actions is kept (rows on a tie). UAVs whose starts are not connected share
nothing: each connected part of the map is swept by its own UAVs.
"""

from __future__ import annotations

import numpy as np

from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import Grid


def boustrophedon(grid: Grid) -> list[Walk]:
    """One walk per UAV; together they cover the map."""
    candidates = [_sweep(grid, sweep_order(grid, by_rows)) for by_rows in (True, False)]
    return min(candidates, key=lambda walks: fly(grid, walks).total_actions)


def sweep_order(grid: Grid, by_rows: bool = True) -> list[int]:
    """Free cells in lawnmower order, alternating direction on every row (or column)."""
    lines: dict[int, list[int]] = {}
    for cell, (r, c) in enumerate(grid.cells):
        lines.setdefault(r if by_rows else c, []).append(cell)
    order = []
    for k, line in enumerate(lines[key] for key in sorted(lines)):
        if not by_rows:
            line.sort(key=lambda cell: grid.cells[cell][0])
        order.extend(line if k % 2 == 0 else line[::-1])
    return order


def _sweep(grid: Grid, order: list[int]) -> list[Walk]:
    walks = [[s] for s in grid.starts]
    for component in sorted(set(grid.component[s] for s in grid.starts)):
        uavs = [i for i, s in enumerate(grid.starts) if grid.component[s] == component]
        cells = [cell for cell in order if grid.component[cell] == component]
        for i, (a, b) in zip(uavs, split(grid, cells, [grid.starts[i] for i in uavs])):
            flown = {grid.starts[i]}
            for target in cells[a:b]:
                if target not in flown:
                    leg = grid.path(walks[i][-1], target)[1:]
                    walks[i].extend(leg)
                    flown.update(leg)
    return walks


def split(grid: Grid, order: list[int], starts: list[int]) -> list[tuple[int, int]]:
    """Half-open stretches ``[a, b)`` of ``order`` (cells of one component), one per start in
    turn (maybe empty), minimising the largest of (moves from the start to the stretch + the
    shortest-path hops along it)."""
    m = len(order)
    hops = [grid.distances(order[k + 1])[order[k]] for k in range(m - 1)]
    along = np.concatenate([[0], np.cumsum(hops, dtype=np.int64)])
    best = np.zeros(m + 1)
    best[1:] = np.inf  # with no UAV yet, only the empty prefix is covered
    choices = []
    for start in starts:
        to_first = np.array(grid.distances(start))[order]
        new = np.empty(m + 1)
        choice = np.empty(m + 1, dtype=np.int64)
        for b in range(m + 1):
            # this UAV takes [a, b) for a <= b: nothing when a == b
            cost = np.zeros(b + 1)
            if b:
                cost[:b] = to_first[:b] + along[b - 1] - along[:b]
            total = np.maximum(best[: b + 1], cost)
            choice[b] = int(np.argmin(total))
            new[b] = total[choice[b]]
        choices.append(choice)
        best = new
    stretches = []
    b = m
    for choice in reversed(choices):
        a = int(choice[b])
        stretches.append((a, b))
        b = a
    return stretches[::-1]
