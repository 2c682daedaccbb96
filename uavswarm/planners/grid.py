"""The free cells of a map as a graph: indices, neighbours, BFS distances and shortest paths.

Planners work on cell indices (free cells in row-major order) rather than ``(row, col)`` pairs,
which keeps their inner loops on plain lists. Every choice between equals is made in a fixed
order (neighbours in action order north, east, south, west; cells in row-major order) so that
the planners are deterministic.

Every search here touches only what it needs: :meth:`Grid.nearest` stops at the first layer
holding a wanted cell and :meth:`Grid.path` at the BFS layer of its source, so a planner that
steps from cell to cell pays for the distance it covers, not for the map (a full BFS per step
made the heuristics quadratic in the cells). Full distance tables (:attr:`Grid.distances`) are
kept only for the few cells that ask for them, the UAVs' starts and the partition's seeds;
:meth:`Grid.distance_block` gives the distances among a set of cells at once (compiled
breadth-first searches, cut at a radius), for the route search's reordering.

:class:`Deadline` is the one clock every planner stage reads; a stage that runs out raises
:class:`OutOfTimeError`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from functools import lru_cache

import numpy as np

from uavswarm.errors import MapError
from uavswarm.task import maps
from uavswarm.task.maps import Cell, Map

# The task's moves without hover (code 4): a planner's walk moves a UAV onto a neighbour every action.
MOVES = maps.MOVES[:4]
UNREACHABLE = -1
# Full BFS tables kept at once: one per start and seed is all the planners ask for; the bound
# keeps a map of many UAVs' starts from holding a table per cell.
DISTANCE_TABLES = 64


class OutOfTimeError(Exception):
    """A planner stage reached its :class:`Deadline` before it had a complete plan."""


class Deadline:
    """The time by which a plan is due, on ``time.monotonic``'s clock (``math.inf``: never).

    Planners call :meth:`check` in their loops; it is cheap enough for every step.
    """

    def __init__(self, seconds: float = math.inf):
        self.at = time.monotonic() + seconds

    def left(self) -> float:
        """Seconds left (negative once passed)."""
        return self.at - time.monotonic()

    def passed(self) -> bool:
        return time.monotonic() >= self.at

    def check(self) -> None:
        """:class:`OutOfTimeError` once the deadline has passed."""
        if time.monotonic() >= self.at:
            raise OutOfTimeError


class Grid:
    """The free cells of ``layout`` and their 4-neighbourhood.

    Attributes:
        layout: the map.
        cells: ``(row, col)`` of each free cell, row-major.
        index: cell -> index.
        neighbours: per cell index, the free neighbours in action order.
        starts: the cell index of each UAV's start.
        component: per cell, the lowest-indexed UAV whose start is connected to it.
        distances: ``distances(source)``, the moves from ``source`` to every cell
            (``UNREACHABLE`` where there is no path), the last ``DISTANCE_TABLES`` cached.

    Raises:
        MapError: when a free cell cannot be reached from any start (coverage is impossible).
    """

    def __init__(self, layout: Map):
        self.layout = layout
        self.cells: list[Cell] = [
            (r, c) for r in range(layout.height) for c in range(layout.width) if layout.is_free(r, c)
        ]
        self.index: dict[Cell, int] = {cell: i for i, cell in enumerate(self.cells)}
        self.neighbours: list[list[int]] = [
            [self.index[(r + dr, c + dc)] for dr, dc in MOVES if (r + dr, c + dc) in self.index] for r, c in self.cells
        ]
        missing = [tuple(s) for s in layout.starts if tuple(s) not in self.index]
        if missing:
            raise MapError(f"{layout.name}: start {missing[0]} is not a free cell")
        self.starts: list[int] = [self.index[tuple(s)] for s in layout.starts]
        self.distances = lru_cache(maxsize=DISTANCE_TABLES)(self._bfs)
        self._graph = None  # the scipy graph of distance_block, built on its first call
        # component[cell]: the first UAV whose start reaches the cell; UAVs in different
        # components never meet, so planners treat each component on its own.
        self.component: list[int] = [UNREACHABLE] * len(self.cells)
        for uav, s in enumerate(self.starts):
            if self.component[s] == UNREACHABLE:
                for cell, d in enumerate(self.distances(s)):
                    if d != UNREACHABLE:
                        self.component[cell] = uav
        lost = [self.cells[i] for i, owner in enumerate(self.component) if owner == UNREACHABLE]
        if lost:
            raise MapError(
                f"{layout.name}: coverage is impossible: {len(lost)} free cell(s) unreachable, e.g. {lost[0]}"
            )

    def __len__(self) -> int:
        return len(self.cells)

    @property
    def n_uavs(self) -> int:
        return len(self.starts)

    def colour(self, cell: int) -> int:
        """Chessboard colour (0 or 1): every move changes it, the grid graph being bipartite."""
        r, c = self.cells[cell]
        return (r + c) % 2

    def _bfs(self, source: int) -> list[int]:
        """Moves from ``source`` to every cell (``UNREACHABLE`` where there is no path)."""
        dist = [UNREACHABLE] * len(self.cells)
        dist[source] = 0
        queue = deque([source])
        while queue:
            u = queue.popleft()
            for v in self.neighbours[u]:
                if dist[v] == UNREACHABLE:
                    dist[v] = dist[u] + 1
                    queue.append(v)
        return dist

    def distance_block(self, cells: list[int], radius: int) -> np.ndarray:
        """``[k, k]`` moves between each pair of ``cells`` (float), ``inf`` where a pair is more
        than ``radius`` moves apart (or not connected): one breadth-first search per cell, in
        SciPy's compiled ``dijkstra``, each stopped at ``radius``, in blocks of sources so that
        memory stays ``O(block x cells of the map)``."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        if self._graph is None:
            rows = [u for u, near in enumerate(self.neighbours) for _ in near]
            cols = [v for near in self.neighbours for v in near]
            self._graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(self), len(self)))
        cells = np.asarray(cells, dtype=np.int64)
        block = max(1, 2_000_000 // max(1, len(self)))
        out = np.empty((len(cells), len(cells)))
        for lo in range(0, len(cells), block):
            part = dijkstra(self._graph, directed=True, indices=cells[lo : lo + block], unweighted=True, limit=radius)
            out[lo : lo + block] = part[:, cells]
        return out

    def nearest(self, source: int, wanted: Callable[[int], bool]) -> int | None:
        """The closest cell (in moves) from ``source`` for which ``wanted(cell)`` holds, the
        smallest index (row-major) among equals; None when no reachable cell is wanted.

        Breadth-first, layer by layer, stopping at the first layer that holds a wanted cell."""
        if wanted(source):
            return source
        neighbours = self.neighbours
        seen = {source}
        layer = [source]
        while layer:
            following = []
            for u in layer:
                for v in neighbours[u]:
                    if v not in seen:
                        seen.add(v)
                        following.append(v)
            hits = [cell for cell in following if wanted(cell)]
            if hits:
                return min(hits)
            layer = following
        return None

    def path(self, a: int, b: int) -> list[int]:
        """A shortest path from ``a`` to ``b``, both included; each step the first neighbour in
        action order that gets closer to ``b``.

        The distances to ``b`` come from a BFS from ``b`` that stops once it reaches ``a``: by
        then every cell nearer to ``b`` than ``a`` has its exact distance, which is all the
        steps look at (the same path as with a full table, in time for the cells within reach)."""
        if a == b:
            return [a]
        neighbours = self.neighbours
        if b in neighbours[a]:
            return [a, b]  # the one neighbour of a at distance 0 from b
        to_b = {b: 0}
        queue = deque([b])
        while queue and a not in to_b:
            u = queue.popleft()
            d = to_b[u] + 1
            for v in neighbours[u]:
                if v not in to_b:
                    to_b[v] = d
                    if v == a:
                        break
                    queue.append(v)
        if a not in to_b:
            raise ValueError(f"no path from {self.cells[a]} to {self.cells[b]}")
        path = [a]
        here, d = a, to_b[a]
        while d:
            d -= 1
            here = next(v for v in neighbours[here] if to_b.get(v, -1) == d)
            path.append(here)
        return path

    def distance(self, a: int, b: int) -> int:
        """Moves from ``a`` to ``b`` (``UNREACHABLE`` where there is no path), searching only as
        far as ``b``."""
        if a == b:
            return 0
        if b in self.neighbours[a]:
            return 1
        try:
            return len(self.path(a, b)) - 1
        except ValueError:
            return UNREACHABLE

    def action(self, a: int, b: int) -> int:
        """The action code that moves from cell ``a`` to the adjacent cell ``b``."""
        (ra, ca), (rb, cb) = self.cells[a], self.cells[b]
        return MOVES.index((rb - ra, cb - ca))
