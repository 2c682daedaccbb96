"""Region partition in the spirit of DARP (Kapoutsis et al., 2017): balanced connected regions,
one per UAV, each covered by a short tour.

Written from the published description of the method, not from any implementation. Each UAV
grows a region around a seed cell: a cell belongs to the UAV that minimises
``factor[i] * distance(seed[i], cell)``, and the factors are adjusted iteratively, raising those
of overloaded UAVs, until the loads are balanced. A UAV's load is its region's size plus the
moves from its start to the region, since in lock-step that transfer delays it as much as
cells do. Regions are kept connected by handing each cell cut off from its region's seed to the
region next to it. DARP needs distinct initial cells; UAVs that share a start (the paper's
setting) get seeds spread out by farthest-point sampling, the first keeping the start.

Each region is then toured from the UAV's start: the nearest region cell not yet flown over,
again and again, along shortest paths (which may cross other regions). Of the distinct
partitions met while balancing, the one whose tours fly in the fewest total actions is kept.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator

from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import UNREACHABLE, Grid

# Relative change of a UAV's factor per unit of relative load imbalance, per iteration.
STEP = 0.2


def partition(grid: Grid, iterations: int = 200) -> list[Walk]:
    """One walk per UAV, each touring its own region: of the distinct partitions met in at most
    ``iterations`` rounds of balancing, the one whose tours take the fewest total actions."""
    best: tuple[int, list[Walk]] | None = None
    for owner in balanced_partitions(grid, iterations):
        walks = [
            _tour(grid, start, [cell for cell, uav in enumerate(owner) if uav == i])
            for i, start in enumerate(grid.starts)
        ]
        actions = fly(grid, walks).total_actions
        if best is None or actions < best[0]:
            best = (actions, walks)
    return best[1]


def _tour(grid: Grid, start: int, region: list[int]) -> Walk:
    """From ``start``, the nearest region cell not yet flown over, again and again."""
    wanted = set(region)
    walk = [start]
    wanted.discard(start)
    while wanted:
        target = grid.nearest(walk[-1], wanted.__contains__)
        leg = grid.path(walk[-1], target)[1:]
        walk.extend(leg)
        wanted.difference_update(leg)
    return walk


def seeds(grid: Grid) -> list[int]:
    """One seed cell per UAV: its start, or for a later UAV on an already seeded start the cell
    of that start's component farthest from every seed chosen so far (lowest index on ties)."""
    chosen: list[int] = []
    for start in grid.starts:
        if start not in chosen:
            chosen.append(start)
            continue
        component = grid.component[start]
        spread = [
            (min(grid.distances(seed)[cell] for seed in chosen if grid.component[seed] == component), -cell)
            for cell in range(len(grid))
            if grid.component[cell] == component
        ]
        chosen.append(-max(spread)[1])
    return chosen


def balanced_partitions(grid: Grid, iterations: int) -> Iterator[list[int]]:
    """The distinct partitions (owner UAV of every free cell) met while balancing the loads, in
    order, until they are balanced within one cell or ``iterations`` rounds are done."""
    n = grid.n_uavs
    centres = seeds(grid)
    distance = [grid.distances(seed) for seed in centres]
    from_start = [grid.distances(start) for start in grid.starts]
    factors = [1.0] * n
    met = set()
    for _ in range(iterations):
        owner = _connected(grid, _assign(grid, distance, factors), centres)
        if tuple(owner) not in met:
            met.add(tuple(owner))
            yield owner
        sizes = [0] * n
        transfer: list[int | None] = [None] * n  # moves from the start to the nearest own cell
        for cell, uav in enumerate(owner):
            sizes[uav] += 1
            d = from_start[uav][cell]
            transfer[uav] = d if transfer[uav] is None else min(transfer[uav], d)
        loads = [size + (t or 0) for size, t in zip(sizes, transfer)]
        if max(loads) - min(loads) <= 1:
            return
        mean = sum(loads) / n
        factors = [f * (1 + STEP * (load - mean) / mean) for f, load in zip(factors, loads)]


def _assign(grid: Grid, distance: list[list[int]], factors: list[float]) -> list[int]:
    """Each cell to the UAV with the smallest weighted distance (lowest index on ties)."""
    owner = []
    for cell in range(len(grid)):
        options = [(f * d[cell], uav) for uav, (f, d) in enumerate(zip(factors, distance)) if d[cell] != UNREACHABLE]
        owner.append(min(options)[1])
    return owner


def _connected(grid: Grid, owner: list[int], centres: list[int]) -> list[int]:
    """``owner`` with every region reduced to the part connected to its seed, the cells cut off
    handed, breadth-first, to a neighbouring region."""
    kept = [UNREACHABLE] * len(grid)
    queue = deque()
    for uav, seed in enumerate(centres):
        if kept[seed] == UNREACHABLE:
            kept[seed] = uav
            queue.append(seed)
    while queue:  # grow each region from its seed over the cells assigned to it
        u = queue.popleft()
        for v in grid.neighbours[u]:
            if kept[v] == UNREACHABLE and owner[v] == kept[u]:
                kept[v] = kept[u]
                queue.append(v)
    queue = deque(cell for cell in range(len(grid)) if kept[cell] != UNREACHABLE)
    while queue:  # then hand the cells left over to the region that reaches them first
        u = queue.popleft()
        for v in grid.neighbours[u]:
            if kept[v] == UNREACHABLE:
                kept[v] = kept[u]
                queue.append(v)
    return kept
