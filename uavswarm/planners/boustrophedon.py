"""Boustrophedon: the lawnmower sweep, split among the UAVs, with shortest-path transfers.

The free cells are put in sweep order (row 0 left to right, row 1 right to left, ...; or the
same by columns) and each UAV sweeps one contiguous stretch of that order: it flies the shortest
path to the stretch's first cell, then to each next cell it has not yet flown over, which takes
it around obstacles. The stretches are chosen by dynamic programming to minimise the longest
estimated flight (transfer plus the sweep's shortest-path hops). Of the two orientations the
one with fewer total actions is kept (rows on a tie). UAVs whose starts are not connected share
nothing: each connected part of the map is swept by its own UAVs.

The planner grows with the cells, not their square: the hops along the order are searched only
as far as they go (most are one move), and the split's dynamic programme finds each stretch's
best start by binary search (:func:`split`).
"""

from __future__ import annotations

import numpy as np

from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import Deadline, Grid, OutOfTimeError


def boustrophedon(grid: Grid, deadline: Deadline | None = None) -> list[Walk]:
    """One walk per UAV; together they cover the map.

    With a ``deadline``: once it passes after the sweep by rows is complete, the sweep by
    columns is abandoned and the one by rows returned.

    Raises:
        OutOfTimeError: ``deadline`` passed before the sweep by rows was complete.
    """
    candidates = []
    for by_rows in (True, False):
        try:
            candidates.append(sweep(grid, sweep_order(grid, by_rows), deadline))
        except OutOfTimeError:
            if not candidates:
                raise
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


def sweep(grid: Grid, order: list[int], deadline: Deadline | None = None, by_position: bool = False) -> list[Walk]:
    """``order`` split into one stretch per UAV of each component (:func:`split`); each UAV flies
    to its stretch and along it by shortest paths, skipping cells it has flown over.

    The UAVs take the stretches in their index order, or with ``by_position`` in the order in
    which ``order`` passes their starts (a UAV then takes a stretch that begins near it).
    """
    position = {cell: k for k, cell in enumerate(order)} if by_position else {}
    walks = [[s] for s in grid.starts]
    for component in sorted(set(grid.component[s] for s in grid.starts)):
        uavs = [i for i, s in enumerate(grid.starts) if grid.component[s] == component]
        uavs.sort(key=lambda i: (position.get(grid.starts[i], 0), i))
        cells = [cell for cell in order if grid.component[cell] == component]
        for i, (a, b) in zip(uavs, split(grid, cells, [grid.starts[i] for i in uavs], deadline)):
            flown = {grid.starts[i]}
            for k, target in enumerate(cells[a:b]):
                if deadline is not None and k % 1024 == 0:
                    deadline.check()
                if target not in flown:
                    leg = grid.path(walks[i][-1], target)[1:]
                    walks[i].extend(leg)
                    flown.update(leg)
    return walks


def split(grid: Grid, order: list[int], starts: list[int], deadline: Deadline | None = None) -> list[tuple[int, int]]:
    """Half-open stretches ``[a, b)`` of ``order`` (cells of one component), one per start in
    turn (maybe empty), minimising the largest of (moves from the start to the stretch + the
    shortest-path hops along it).

    The programme: ``best[b]``, the least such largest cost for the prefix ``[0, b)`` with the
    UAVs so far; the next UAV takes ``[a, b)`` at ``max(best[a], cost(a, b))``, the first ``a``
    of least value (the empty stretch ``a == b`` last). ``best`` never decreases in ``b``, and
    ``cost(a, b) = g[a] + along[b - 1]`` with ``g[a] = to_first[a] - along[a]``; against ``g``'s
    running minimum ``low`` (which never increases) the least value is where ``best`` crosses
    ``low + along[b - 1]``, found by binary search for every ``b`` at once, and its first ``a``
    is the first with ``g[a]`` small enough. The same stretches as trying every ``a``, exactly
    (every figure is an integer), in ``O(m log m)`` rather than ``O(m^2)``.
    """
    m = len(order)
    hops = []
    for k in range(m - 1):
        if deadline is not None and k % 1024 == 0:
            deadline.check()
        hops.append(grid.distance(order[k + 1], order[k]))
    along = np.concatenate([[0], np.cumsum(hops, dtype=np.int64)])
    best = np.zeros(m + 1)
    best[1:] = np.inf  # with no UAV yet, only the empty prefix is covered
    bs = np.arange(1, m + 1)  # the prefixes [0, b) a UAV can take a stretch of
    choices = []
    for start in starts:
        if deadline is not None:
            deadline.check()
        to_first = np.array(grid.distances(start))[order]
        g = (to_first - along[:m]).astype(np.float64)  # cost(a, b) = g[a] + reach[b]
        low = np.minimum.accumulate(g)
        reach = along[bs - 1].astype(np.float64)
        # best[a] - low[a] never decreases: the first a with best[a] >= low[a] + reach[b],
        # at most b (the a < b below it take low + reach, those from it best).
        cross = np.minimum(np.searchsorted(best[:m] - low, reach, side="left"), bs)
        from_cross = np.where(cross < bs, best[np.minimum(cross, m - 1)], np.inf)
        below = np.where(cross > 0, low[np.maximum(cross - 1, 0)] + reach, np.inf)
        value = np.minimum(from_cross, below)  # the least over a < b
        # its first a: the first whose g is at most value - reach (best is then small enough too)
        first = np.searchsorted(-low, reach - value, side="left")
        take = value <= best[1:]  # a stretch [a, b), a < b, unless the empty one is better
        choice = np.empty(m + 1, dtype=np.int64)
        choice[0] = 0
        choice[1:] = np.where(take, first, bs)
        new = np.empty(m + 1)
        new[0] = best[0]
        new[1:] = np.where(take, value, best[1:])
        choices.append(choice)
        best = new
    stretches = []
    b = m
    for choice in reversed(choices):
        a = int(choice[b])
        stretches.append((a, b))
        b = a
    return stretches[::-1]
