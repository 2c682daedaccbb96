"""Spanning-tree coverage (STC) for a swarm: one tour around spanning trees, split among the UAVs.

Written from the published descriptions, not from any implementation: STC (Gabriely and Rimon,
2001) groups the map into 2x2 blocks, builds a spanning tree over the blocks whose four cells are
all free, and circumnavigates the tree, which visits every cell of those blocks exactly once
(a Hamiltonian cycle). Multi-robot STC (Hazon and Kaminka, 2005) splits one such tour among the
robots. Here:

- the block grid is laid at whichever of the four offsets puts the most cells into full blocks;
- each connected set of full blocks gets a breadth-first spanning tree, and the cycle around it
  is built edge by edge (every block's four cells form a square; a tree edge between two blocks
  swaps the two facing square sides for two edges across, which joins the blocks' cycles);
- the cycles are chained into one order from the first UAV's start, each opened where the
  chain reaches it first (the nearest of its cells);
- cells outside full blocks (beside obstacles and odd borders, where STC's 2x2 assumption fails)
  are inserted next to an adjacent cell of the order, where they lengthen it least;
- the order is split into one contiguous stretch per UAV by the boustrophedon planner's dynamic
  programme (:func:`uavswarm.planners.boustrophedon.sweep`: the least longest transfer plus
  stretch), the UAVs taken in the order in which the tour passes their starts.

Of the four offsets and both directions of the order, the plan with the fewest total actions is
kept. On maps of up to :data:`EITHER_END_WORK` free cells squared x UAVs, that order is split once more
with each UAV free to enter its stretch at either end (a UAV that starts inside a stretch then
sweeps it from the nearer end); the better of the two splits is kept. Otherwise the planner
grows with the cells (a few searches of a cell's surroundings per inserted cell), so it plans
256x256 maps with 100 UAVs.
"""

from __future__ import annotations

from collections import deque
from itertools import pairwise

import numpy as np

from uavswarm.planners.boustrophedon import sweep
from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import Deadline, Grid, OutOfTimeError
from uavswarm.planners.partition import partition

OFFSETS = ((0, 0), (0, 1), (1, 0), (1, 1))
# Free cells squared x UAVs up to which the best order is also split with stretches entered from
# either end (:func:`sweep_either_end`: about 1.5 s at 64x64 with 16 UAVs, 2.2e8).
EITHER_END_WORK = 250_000_000


def stc(grid: Grid, deadline: Deadline | None = None) -> list[Walk]:
    """One walk per UAV; together they cover the map (see the module docstring).

    With a ``deadline``: once it passes after the first complete plan, the best so far is returned.

    Raises:
        OutOfTimeError: ``deadline`` passed before the first plan was complete.
    """
    ranked = sorted(OFFSETS, key=lambda offset: (-len(full_blocks(grid, offset)), offset))
    best: tuple[int, list[Walk], list[int]] | None = None
    try:
        for offset in ranked:
            order = stc_order(grid, offset, deadline)
            for candidate in (order, order[::-1]):
                walks = sweep(grid, candidate, deadline, by_position=True)
                total = fly(grid, walks).total_actions
                if best is None or total < best[0]:
                    best = (total, walks, candidate)
        if len(grid) ** 2 * grid.n_uavs <= EITHER_END_WORK:
            walks = sweep_either_end(grid, best[2], deadline)
            total = fly(grid, walks).total_actions
            if total < best[0]:
                best = (total, walks, best[2])
    except OutOfTimeError:
        if best is None:
            raise
    assert best is not None
    return best[1]


def full_blocks(
    grid: Grid, offset: tuple[int, int], region: set[int] | None = None
) -> dict[tuple[int, int], list[int]]:
    """The 2x2 blocks whose four cells are free (and in ``region``, if given), keyed by block
    position, with the cells in the order top-left, top-right, bottom-right, bottom-left (the
    block's square, clockwise)."""
    dr, dc = offset
    blocks = {}
    for r, c in grid.cells if region is None else (grid.cells[v] for v in sorted(region)):
        if (r - dr) % 2 or (c - dc) % 2:
            continue
        square = [grid.index.get(cell) for cell in ((r, c), (r, c + 1), (r + 1, c + 1), (r + 1, c))]
        if all(v is not None and (region is None or v in region) for v in square):
            blocks[((r - dr) // 2, (c - dc) // 2)] = square
    return blocks


def tree_cycles(grid: Grid, blocks: dict[tuple[int, int], list[int]]) -> list[list[int]]:
    """Per connected set of blocks, the cycle around a breadth-first spanning tree: every cell of
    those blocks once, each next to the one before (and the last next to the first)."""
    link: dict[int, set[int]] = {}
    for tl, tr, br, bl in blocks.values():
        for a, b in ((tl, tr), (tr, br), (br, bl), (bl, tl)):
            link.setdefault(a, set()).add(b)
            link.setdefault(b, set()).add(a)
    seen: set[tuple[int, int]] = set()
    for root in sorted(blocks):
        if root in seen:
            continue
        seen.add(root)
        queue = deque([root])
        while queue:
            R, C = queue.popleft()
            for nb, across in (
                ((R, C + 1), "east"),
                ((R + 1, C), "south"),
                ((R, C - 1), "west"),
                ((R - 1, C), "north"),
            ):
                if nb in blocks and nb not in seen:
                    seen.add(nb)
                    queue.append(nb)
                    _join(link, blocks[(R, C)], blocks[nb], across)
    cycles = []
    done: set[int] = set()
    for first in sorted(link):
        if first in done:
            continue
        cycle, previous, here = [first], None, first
        done.add(first)
        while True:
            nxt = min(v for v in link[here] if v != previous) if previous is not None else min(link[here])
            if nxt == first:
                break
            cycle.append(nxt)
            done.add(nxt)
            previous, here = here, nxt
        cycles.append(cycle)
    return cycles


def _join(link: dict[int, set[int]], a: list[int], b: list[int], direction: str) -> None:
    """Join the cycles of block ``a`` and its neighbour ``b`` (``direction`` from ``a``): drop the
    facing sides of their squares and link their ends across."""
    a_tl, a_tr, a_br, a_bl = a
    b_tl, b_tr, b_br, b_bl = b
    if direction == "east":
        drop, add = ((a_tr, a_br), (b_tl, b_bl)), ((a_tr, b_tl), (a_br, b_bl))
    elif direction == "west":
        drop, add = ((a_tl, a_bl), (b_tr, b_br)), ((a_tl, b_tr), (a_bl, b_br))
    elif direction == "south":
        drop, add = ((a_bl, a_br), (b_tl, b_tr)), ((a_bl, b_tl), (a_br, b_tr))
    else:  # north
        drop, add = ((a_tl, a_tr), (b_bl, b_br)), ((a_tl, b_bl), (a_tr, b_br))
    for x, y in drop:
        link[x].discard(y)
        link[y].discard(x)
    for x, y in add:
        link[x].add(y)
        link[y].add(x)


def stc_order(
    grid: Grid,
    offset: tuple[int, int] = (0, 0),
    deadline: Deadline | None = None,
    region: set[int] | None = None,
    start: int | None = None,
) -> list[int]:
    """Every free cell (of ``region``, if given) once: the spanning-tree cycles chained from
    ``start`` (default the first UAV's), the cells outside full blocks inserted beside a
    neighbour where they lengthen the order least."""
    if region is not None and not region:
        return []
    cycles = tree_cycles(grid, full_blocks(grid, offset, region))
    where = {cell: k for k, cycle in enumerate(cycles) for cell in cycle}
    order: list[int] = []
    left = set(range(len(cycles)))
    here = grid.starts[0] if start is None else start
    while left:
        if deadline is not None:
            deadline.check()
        cell = grid.nearest(here, lambda v: where.get(v, -1) in left)
        if cell is None:  # the rest lie in other components: start there
            cell = min(c for k in left for c in cycles[k])
        k = where[cell]
        left.discard(k)
        cycle = cycles[k]
        i = cycle.index(cell)
        order += cycle[i:] + cycle[:i]
        here = order[-1]
    if region is None:  # a component without a full block: its first UAV's start seeds it
        reached = {grid.component[cell] for cell in order}
        order += [s for uav, s in enumerate(grid.starts) if grid.component[s] == uav and uav not in reached]
    elif not order:  # a region without a full block: its cell nearest the start seeds it
        order = [here if here in region else grid.nearest(here, region.__contains__)]
    return _insert_rest(grid, order, deadline, region)


def _insert_rest(grid: Grid, order: list[int], deadline: Deadline | None, region: set[int] | None) -> list[int]:
    """``order`` with every other free cell (of ``region``) inserted (a doubly linked list;
    breadth-first from the order, so each cell has a neighbour in it when its turn comes)."""
    nxt = dict(pairwise(order))
    prv = {b: a for a, b in pairwise(order)}
    first, last = order[0], order[-1]
    placed = set(order)

    def wanted(v: int) -> bool:
        return v not in placed and (region is None or v in region)

    queue = deque(dict.fromkeys(v for cell in order for v in grid.neighbours[cell] if wanted(v)))
    queued = set(queue)
    count = 0
    while queue:
        cell = queue.popleft()
        count += 1
        if deadline is not None and count % 256 == 0:
            deadline.check()
        best = None  # (added moves, the cell it follows, or None: before the first)
        for a in grid.neighbours[cell]:
            if a not in placed:
                continue
            b = nxt.get(a)
            after = 1 + (grid.distance(cell, b) - grid.distance(a, b) if b is not None else 0)
            p = prv.get(a)
            before = 1 + (grid.distance(p, cell) - grid.distance(p, a) if p is not None else 0)
            for added, follows in ((after, a), (before, p)):
                if best is None or added < best[0]:
                    best = (added, follows)
        assert best is not None  # a queued cell neighbours a placed one
        follows = best[1]
        if follows is None:
            nxt[cell], prv[first] = first, cell
            first = cell
        else:
            b = nxt.get(follows)
            nxt[follows], prv[cell] = cell, follows
            if b is None:
                last = cell
            else:
                nxt[cell], prv[b] = b, cell
        placed.add(cell)
        for v in grid.neighbours[cell]:
            if wanted(v) and v not in queued:
                queued.add(v)
                queue.append(v)
    out, here = [first], first
    while here != last:
        here = nxt[here]
        out.append(here)
    return out


def darp_stc(grid: Grid, iterations: int = 200, deadline: Deadline | None = None) -> list[Walk]:
    """DARP+STC: the balanced connected regions of :func:`uavswarm.planners.partition.balanced_partitions`
    (one per UAV, loads counting the transfer from the start), each covered by its own STC order
    from the UAV's start; of the partitions met, the one flown in the fewest total actions.

    Raises:
        OutOfTimeError: ``deadline`` passed before the first partition was toured.
    """
    return partition(grid, iterations, deadline, tour=_region_walk)


def _region_walk(grid: Grid, start: int, cells: list[int], deadline: Deadline | None) -> Walk:
    region = set(cells)
    walk = [start]
    if not region - {start}:
        return walk
    offset = max(OFFSETS, key=lambda o: (len(full_blocks(grid, o, region)), [-x for x in o]))
    flown = {start}
    for target in stc_order(grid, offset, deadline, region, start):
        if target not in flown:
            leg = grid.path(walk[-1], target)[1:]
            walk.extend(leg)
            flown.update(leg)
    return walk


def split_either_end(
    grid: Grid, order: list[int], starts: list[int], deadline: Deadline | None = None
) -> list[tuple[int, int, bool]]:
    """Stretches ``[a, b)`` of ``order`` (cells of one component), one per start in turn (maybe
    empty), each entered at its first cell or, when the third value is True, at its last,
    minimising the largest of (moves from the start to the entry + the shortest-path hops along
    the stretch). A dynamic programme over every stretch: ``O(len(order)^2)`` per UAV."""
    m = len(order)
    hops = [grid.distance(a, b) for a, b in pairwise(order)]
    along = np.concatenate([[0], np.cumsum(hops, dtype=np.int64)])
    best = np.full(m + 1, np.inf)
    best[0] = 0.0  # with no UAV yet, only the empty prefix is covered
    choices = []
    for start in starts:
        to = np.asarray(grid.distances(start), dtype=np.int64)[order]
        new, choice, backwards = best.copy(), np.arange(m + 1), np.zeros(m + 1, dtype=bool)
        for b in range(1, m + 1):
            if deadline is not None and b % 1024 == 0:
                deadline.check()
            span = along[b - 1] - along[:b]
            forwards, from_last = span + to[:b], span + to[b - 1]
            value = np.maximum(best[:b], np.minimum(forwards, from_last))
            a = int(np.argmin(value))  # the first a of least value
            if value[a] < new[b]:  # else the empty stretch: this UAV adds nothing to [0, b)
                new[b], choice[b], backwards[b] = value[a], a, from_last[a] < forwards[a]
        choices.append((choice, backwards))
        best = new
    stretches = []
    b = m
    for choice, backwards in reversed(choices):
        a = int(choice[b])
        stretches.append((a, b, bool(backwards[b])))
        b = a
    return stretches[::-1]


def sweep_either_end(grid: Grid, order: list[int], deadline: Deadline | None = None) -> list[Walk]:
    """:func:`uavswarm.planners.boustrophedon.sweep` by position, with :func:`split_either_end`'s
    stretches: a stretch entered at its last cell is flown backwards."""
    position = {cell: k for k, cell in enumerate(order)}
    walks = [[s] for s in grid.starts]
    for component in sorted(set(grid.component[s] for s in grid.starts)):
        uavs = sorted((i for i, s in enumerate(grid.starts) if grid.component[s] == component),
                      key=lambda i: (position[grid.starts[i]], i))  # fmt: skip
        cells = [cell for cell in order if grid.component[cell] == component]
        for i, (a, b, backwards) in zip(uavs, split_either_end(grid, cells, [grid.starts[i] for i in uavs], deadline)):
            flown = {grid.starts[i]}
            for target in cells[a:b][::-1] if backwards else cells[a:b]:
                if target not in flown:
                    leg = grid.path(walks[i][-1], target)[1:]
                    walks[i].extend(leg)
                    flown.update(leg)
    return walks
