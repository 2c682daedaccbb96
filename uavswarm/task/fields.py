"""Shortest-path distance fields on batches of grids.

:class:`DistanceGraph` holds the 4-neighbour graph of the free cells of a batch of maps (each
its own grid, padded with obstacles, as one block-diagonal sparse graph), and
:meth:`~DistanceGraph.field` runs one multi-source breadth-first search over the whole batch:
SciPy's compiled ``dijkstra`` with ``unweighted=True, min_only=True``, which was an order of
magnitude faster here than a relaxation in torch (thousands of small tensor operations per
step). The generalist policy reads these fields (distance to the nearest uncovered cell, to the
other UAVs, ...) as observation planes.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

# The distance of a cell no source reaches (and of obstacles): larger than any path on a map the
# environment takes, small enough that adding 1 stays exact in float32.
UNREACHABLE = 1.0e6


class DistanceGraph:
    """The free cells of ``free`` ``[B, H, W]`` (bool) and their 4-neighbourhood, as one graph."""

    def __init__(self, free: np.ndarray):
        self.shape = free.shape
        flat = free.reshape(-1)
        index = np.arange(flat.size).reshape(free.shape)
        edges = []
        for a, b in (
            (index[:, :-1, :], index[:, 1:, :]),  # vertical neighbours
            (index[:, :, :-1], index[:, :, 1:]),  # horizontal neighbours
        ):
            both = flat[a] & flat[b]
            edges.append((a[both], b[both]))
        # both directions stored, so dijkstra runs directed and need not symmetrise per call
        rows = np.concatenate([e[0] for e in edges] + [e[1] for e in edges])
        cols = np.concatenate([e[1] for e in edges] + [e[0] for e in edges])
        ones = np.ones(rows.size, dtype=np.float64)
        self.graph = coo_matrix((ones, (rows, cols)), shape=(flat.size, flat.size)).tocsr()
        self.free = flat
        self._edges = (rows, cols)

    def field(self, sources: np.ndarray) -> np.ndarray:
        """Path length ``[B, H, W]`` (float32) from every cell to the nearest free source of
        ``sources`` ``[B, H, W]`` in its own map: 0 on a source, :data:`UNREACHABLE` on obstacles
        and on cells no source reaches."""
        start = np.flatnonzero(sources.reshape(-1) & self.free)
        if start.size == 0:
            return np.full(self.shape, UNREACHABLE, dtype=np.float32)
        dist = dijkstra(self.graph, directed=True, indices=start, unweighted=True, min_only=True)
        dist[~np.isfinite(dist) | ~self.free] = UNREACHABLE
        return dist.astype(np.float32).reshape(self.shape)

    def offset_field(self, sources: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """``min`` over the free sources ``s`` of ``sources`` ``[B, H, W]`` (in a cell's own map) of
        ``|cell, s| + offset[s]``, ``offset`` ``[B, H, W]`` non-negative: float32, exact for
        multiples of 1/8 below 2**21; :data:`UNREACHABLE` where no source reaches.

        SciPy's multi-source search takes no start values, so: one Dijkstra from a virtual node
        joined to every source by an edge of weight ``offset + 1`` (an edge of weight 0 would be
        no edge), the 1 taken off after."""
        start = np.flatnonzero(sources.reshape(-1) & self.free)
        if start.size == 0:
            return np.full(self.shape, UNREACHABLE, dtype=np.float32)
        size = self.free.size
        rows, cols = self._edges
        graph = coo_matrix(
            (
                np.concatenate([np.ones(rows.size), offset.reshape(-1)[start].astype(np.float64) + 1.0]),
                (np.concatenate([rows, np.full(start.size, size)]), np.concatenate([cols, start])),
            ),
            shape=(size + 1, size + 1),
        ).tocsr()
        dist = dijkstra(graph, directed=True, indices=size)[:size] - 1.0
        dist[~np.isfinite(dist) | ~self.free] = UNREACHABLE
        return dist.astype(np.float32).reshape(self.shape)
