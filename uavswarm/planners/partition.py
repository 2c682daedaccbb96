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

A round of balancing is array work (weighted distances, connected regions by
``scipy.ndimage.label``, then a BFS over the few cells cut off), and a tour pays for the search
out to each next cell, not for the map; so the planner grows with the cells times the partitions
it tours.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator

import numpy as np

from uavswarm.planners.flight import Walk, fly
from uavswarm.planners.grid import UNREACHABLE, Deadline, Grid, OutOfTimeError

# Relative change of a UAV's factor per unit of relative load imbalance, per iteration.
STEP = 0.2


def partition(
    grid: Grid,
    iterations: int = 200,
    deadline: Deadline | None = None,
    tour: Callable[[Grid, int, list[int], Deadline | None], Walk] | None = None,
) -> list[Walk]:
    """One walk per UAV, each touring its own region: of the distinct partitions met in at most
    ``iterations`` rounds of balancing, the one whose tours take the fewest total actions.

    With a ``deadline``: once it passes, balancing stops and the best of the partitions toured
    so far is returned. ``tour(grid, start, region, deadline)`` covers one region from its UAV's
    start (default: the nearest region cell first, again and again; DARP+STC passes its
    spanning-tree tours).

    Raises:
        OutOfTimeError: ``deadline`` passed before the first partition was toured.
    """
    best: tuple[int, list[Walk]] | None = None
    try:
        for owner in balanced_partitions(grid, iterations, deadline):
            owner = np.asarray(owner)
            walks = [
                (tour or _tour)(grid, start, np.flatnonzero(owner == i).tolist(), deadline)
                for i, start in enumerate(grid.starts)
            ]
            actions = fly(grid, walks).total_actions
            if best is None or actions < best[0]:
                best = (actions, walks)
    except OutOfTimeError:
        if best is None:
            raise
    return best[1]


def _tour(grid: Grid, start: int, region: list[int], deadline: Deadline | None = None) -> Walk:
    """From ``start``, the nearest region cell not yet flown over, again and again."""
    wanted = set(region)
    walk = [start]
    wanted.discard(start)
    neighbours = grid.neighbours
    steps = 0
    while wanted:
        steps += 1
        if deadline is not None and steps % 1024 == 0:
            deadline.check()
        here = walk[-1]
        # A wanted neighbour is the nearest (the UAV's own cell is never wanted), reached in one step.
        near = [v for v in neighbours[here] if v in wanted]
        if near:
            target = min(near)
            walk.append(target)
            wanted.discard(target)
            continue
        target = grid.nearest(here, wanted.__contains__)
        leg = grid.path(here, target)[1:]
        walk.extend(leg)
        wanted.difference_update(leg)
    return walk


def seeds(grid: Grid, deadline: Deadline | None = None) -> list[int]:
    """One seed cell per UAV: its start, or for a later UAV on an already seeded start the cell
    of that start's component farthest from every seed chosen so far (lowest index on ties)."""
    chosen: list[int] = []
    component_of = np.asarray(grid.component)
    for start in grid.starts:
        if deadline is not None:
            deadline.check()
        if start not in chosen:
            chosen.append(start)
            continue
        component = grid.component[start]
        cells = np.flatnonzero(component_of == component)
        spread = np.min(
            [np.asarray(grid.distances(seed))[cells] for seed in chosen if grid.component[seed] == component], axis=0
        )
        chosen.append(int(cells[np.argmax(spread)]))  # argmax: the first, lowest index, of the farthest
    return chosen


def balanced_partitions(grid: Grid, iterations: int, deadline: Deadline | None = None) -> Iterator[list[int]]:
    """The distinct partitions (owner UAV of every free cell) met while balancing the loads, in
    order, until they are balanced within one cell or ``iterations`` rounds are done."""
    n = grid.n_uavs
    centres = seeds(grid, deadline)
    distance = np.array([grid.distances(seed) for seed in centres], dtype=np.int64)
    from_start = np.array([grid.distances(start) for start in grid.starts], dtype=np.int64)
    regions = _Regions(grid)
    factors = [1.0] * n
    met = set()
    for _ in range(iterations):
        if deadline is not None:
            deadline.check()
        owner = _connected(grid, _assign(grid, distance, factors), centres, regions)
        key = owner.tobytes()
        if key not in met:
            met.add(key)
            yield owner.tolist()
        sizes = np.bincount(owner, minlength=n).tolist()
        transfer = [
            int(from_start[uav][owner == uav].min()) if sizes[uav] else None for uav in range(n)
        ]  # moves from the start to the nearest own cell
        loads = [size + (t or 0) for size, t in zip(sizes, transfer)]
        if max(loads) - min(loads) <= 1:
            return
        mean = sum(loads) / n
        factors = [f * (1 + STEP * (load - mean) / mean) for f, load in zip(factors, loads)]


def _assign(grid: Grid, distance: np.ndarray, factors: list[float]) -> np.ndarray:
    """Each cell to the UAV with the smallest weighted distance (lowest index on ties)."""
    if not all(math.isfinite(f) for f in factors):
        # inf * 0 is nan, which orders unlike a number: the cell by cell comparison decides
        rows = distance.tolist()
        owner = []
        for cell in range(len(grid)):
            options = [(f * d[cell], uav) for uav, (f, d) in enumerate(zip(factors, rows)) if d[cell] != UNREACHABLE]
            owner.append(min(options)[1])
        return np.array(owner, dtype=np.int64)
    weighted = np.where(distance == UNREACHABLE, np.inf, np.array(factors)[:, None] * distance)
    return np.argmin(weighted, axis=0)  # the first, lowest-indexed, UAV on ties


class _Regions:
    """The free cells as an image (for labelling) and their neighbours as an array."""

    def __init__(self, grid: Grid):
        self.rows = np.array([r for r, _ in grid.cells], dtype=np.int64)
        self.cols = np.array([c for _, c in grid.cells], dtype=np.int64)
        self.shape = (grid.layout.height, grid.layout.width)
        self.neighbours = np.full((len(grid), 4), -1, dtype=np.int64)
        for cell, near in enumerate(grid.neighbours):
            self.neighbours[cell, : len(near)] = near


def _connected(grid: Grid, owner: np.ndarray, centres: list[int], regions: _Regions) -> np.ndarray:
    """``owner`` with every region reduced to the part connected to its seed, the cells cut off
    handed, breadth-first, to a neighbouring region."""
    from scipy import ndimage  # loaded by the first partition, not by importing the planners

    kept = np.full(len(grid), UNREACHABLE, dtype=np.int64)
    seeded = {}
    for uav, seed in enumerate(centres):
        if kept[seed] == UNREACHABLE:
            kept[seed] = uav
            seeded[uav] = seed
    others = kept != UNREACHABLE  # a seed is its UAV's whatever the assignment
    image = np.zeros(regions.shape, dtype=bool)
    for uav, seed in seeded.items():
        # grow the region from its seed over the cells assigned to it: the 4-connected part of
        # those cells (no other UAV's seed among them) that holds the seed
        mine = (owner == uav) & ~others
        mine[seed] = True
        image[:] = False
        image[regions.rows[mine], regions.cols[mine]] = True
        labels, _ = ndimage.label(image)
        kept[labels[regions.rows, regions.cols] == labels[regions.rows[seed], regions.cols[seed]]] = uav
    left = kept == UNREACHABLE
    if not left.any():
        return kept
    # then hand the cells left over to the region that reaches them first: breadth-first from
    # the kept cells, in index order, of which only those next to a cell left over do anything
    near = regions.neighbours
    touches = (near >= 0) & left[np.where(near >= 0, near, 0)]
    kept_list = kept.tolist()
    queue = deque(np.flatnonzero(~left & touches.any(axis=1)).tolist())
    neighbours = grid.neighbours
    while queue:
        u = queue.popleft()
        for v in neighbours[u]:
            if kept_list[v] == UNREACHABLE:
                kept_list[v] = kept_list[u]
                queue.append(v)
    return np.array(kept_list, dtype=np.int64)
