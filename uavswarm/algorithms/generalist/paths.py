"""Path lengths between a map's free cells, for the generalist's flights and its fallback's stall.

:func:`distances` is the matrix of path lengths between every two free cells (SciPy's compiled
breadth-first search from every cell), computed once per map and shared read-only by every flight
of it; :func:`diameter` is the longest of them (or, on a map too large for the matrix, an upper
bound from a few searches).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import shortest_path

from uavswarm.task.maps import Map

# "no path" in the int16 distance matrix. The environment's UNREACHABLE (1e6) only ever enters
# its observation through differences clipped to the window's radius, and through scalars that
# test for it, and a path on a map of at most flight.MAX_FREE_CELLS cells is shorter than
# FAR - radius, so FAR gives the same observation.
FAR = 32767
EXACT_DIAMETER_CELLS = 4096  # above this many free cells diameter() is a bound (the fallback's stall)
SOURCES_PER_BLOCK = 2_000_000  # all_pairs: float64 entries of one block of searches (16 MB)
DIAMETER_CENTRES = 16  # ... from the best of this many cells halfway along a long path


def free_graph(free: np.ndarray) -> tuple[csr_matrix, np.ndarray]:
    """The grid graph of the free cells of ``free`` ``[H, W]`` (SciPy CSR, one edge per pair of
    free neighbours) and the free-cell index of every cell (``-1`` on obstacles)."""
    H, W = free.shape
    index = np.full(H * W, -1, dtype=np.int64)
    cells = np.flatnonzero(free)
    index[cells] = np.arange(cells.size)
    grid = index.reshape(H, W)
    pairs = []
    for a, b in ((grid[:-1, :], grid[1:, :]), (grid[:, :-1], grid[:, 1:])):
        both = (a >= 0) & (b >= 0)
        pairs.append((a[both], b[both]))
    rows = np.concatenate([p[0] for p in pairs])
    cols = np.concatenate([p[1] for p in pairs])
    return coo_matrix((np.ones(rows.size), (rows, cols)), shape=(cells.size, cells.size)).tocsr(), index


def all_pairs(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Path lengths ``[F, F]`` (int16, :data:`FAR` where unreachable) between the ``F`` free cells of
    ``free`` ``[H, W]``, and the free-cell index of every cell (``-1`` on obstacles).

    SciPy's searches return float64: they run from :data:`SOURCES_PER_BLOCK` cells at a time, each
    block rounded into the int16 matrix, so that the peak stays near the matrix itself (the whole
    float64 matrix of 14,746 cells is 1.7 GiB, the int16 one 0.4)."""
    graph, index = free_graph(free)
    cells = graph.shape[0]
    dist = np.empty((cells, cells), dtype=np.int16)
    step = max(1, SOURCES_PER_BLOCK // max(1, cells))
    for lo in range(0, cells, step):
        block = shortest_path(graph, directed=False, unweighted=True, indices=np.arange(lo, min(cells, lo + step)))
        block[~np.isfinite(block)] = FAR
        dist[lo : lo + step] = block
    return dist, index


def free_mask(grid: Sequence[str]) -> np.ndarray:
    """``[H, W]``: true on the free cells of a map's rows ``grid``."""
    return np.array([[c == "." for c in row] for row in grid], dtype=bool)


@lru_cache(maxsize=2)
def _distances(grid: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    dist, index = all_pairs(free_mask(grid))
    dist.flags.writeable = index.flags.writeable = False  # shared by every flight of the map
    return dist, index


def distances(layout: Map) -> tuple[np.ndarray, np.ndarray]:
    """:func:`all_pairs` of ``layout``'s free cells, read-only, computed once for the last two maps
    asked for (a plan's stall and its flights, and every plan of a table's row, share it)."""
    return _distances(tuple(layout.grid))


def forget_distances() -> None:
    """Drop the kept matrices, so that the next flight of a map computes its own (benchmarks)."""
    _distances.cache_clear()


def diameter(layout: Map) -> int:
    """The longest shortest path between two free cells of ``layout`` that a path joins (0 for
    one free cell), from the distance matrix, on a map of up to :data:`EXACT_DIAMETER_CELLS` free
    cells. On a larger one (the matrix would hold ``free_cells**2`` entries) an upper bound, from
    breadth-first searches in each part of the map that holds a start: every cell's farthest
    cell is at least half the longest path away (the triangle inequality), so twice that distance
    bounds it; from the best of :data:`DIAMETER_CENTRES` cells halfway along a long path (from
    the cell farthest from a start to the cell farthest from that one) the bound is close."""
    if layout.free_cells <= EXACT_DIAMETER_CELLS:
        dist = distances(layout)[0]
        return int(dist[dist < FAR].max())
    graph, index = free_graph(free_mask(layout.grid))

    def reach(cell: int) -> np.ndarray:
        return shortest_path(graph, directed=False, unweighted=True, indices=cell)

    longest = 0
    done = np.zeros(graph.shape[0], dtype=bool)  # the parts already bounded
    for row, col in layout.starts:
        start = int(index[row * layout.width + col])
        if done[start]:
            continue
        to_start = reach(start)
        far = int(np.argmax(np.where(np.isfinite(to_start), to_start, -1)))
        from_far = reach(far)
        part = np.isfinite(from_far)
        done |= part
        length = int(from_far[part].max())
        # halfway between far and the cell farthest from it, on a shortest path; on a grid many cells
        # are (in an open square, a whole diagonal, its ends in corners): the best of a few
        halfway = from_far + reach(int(np.argmax(np.where(part, from_far, -1)))) == length
        layer = np.flatnonzero(halfway & (np.abs(from_far - length / 2) <= 0.5))
        tried = layer[np.unique(np.linspace(0, layer.size - 1, DIAMETER_CENTRES).astype(int))]
        longest = max(longest, 2 * min(int(reach(int(c))[part].max()) for c in tried))
    return longest
