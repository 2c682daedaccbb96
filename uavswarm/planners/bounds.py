"""Combinatorial lower bounds on the three objectives, cheap enough for any map.

Each bound is the smallest value for which the UAVs' numbers of moves pass three necessary
conditions of complete coverage:

* moves: every free cell that is no start must be entered once, and a dead-end corridor (a leaf
  cell and the chain of corridor cells leading to it) that is not where some walk ends must be
  walked in and out again, ``len(corridor)`` extra moves; at most one corridor per UAV is spared;
* colours: the grid is a chessboard and every move changes colour, so a walk of ``l`` moves
  enters at most ``ceil(l/2)`` cells of the other colour than its start and ``floor(l/2)`` of
  its own;
* distance: every cell must be within the moves of some UAV that starts far enough from it;
* release: in its first ``u`` moves a UAV stays within ``u`` moves of its start, so for every
  ``u`` up to the fewest moves of a UAV, the cells within ``u`` of some start plus the moves
  after the ``u``-th must reach the cells to enter (UAVs that share a launch cell queue up
  through its few neighbours before they can all cover a new cell per move).

With lock-step cycles the paper's total of ``z`` actions gives UAV ``i`` exactly
``ceil((z - i) / n)`` actions, so its bound is the first ``z`` whose action counts pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavswarm.planners.grid import UNREACHABLE, Grid

# Stands for "never" in the table of moves needed: more than any walk has.
_NEVER = np.iinfo(np.int64).max


class Bounds:
    """The necessary conditions above for one map, precomputed once."""

    def __init__(self, grid: Grid):
        self.grid = grid
        starts = set(grid.starts)
        self.entries = len(grid) - len(starts)
        self.corridors = sorted(_dead_end_corridors(grid, starts), reverse=True)
        self.mobile = [bool(grid.neighbours[s]) for s in grid.starts]
        self.need = [0, 0]  # non-start cells of each colour
        for cell in range(len(grid)):
            if cell not in starts:
                self.need[grid.colour(cell)] += 1
        # Per cell that is no start, per UAV, the moves needed to reach it (``_NEVER`` where it
        # cannot: walled-in UAVs reach nothing), one row per UAV.
        others = np.ones(len(grid), dtype=bool)
        others[list(starts)] = False
        reach = np.full((grid.n_uavs, int(others.sum())), _NEVER, dtype=np.int64)
        for uav, (s, mobile) in enumerate(zip(grid.starts, self.mobile)):
            if mobile:
                d = np.asarray(grid.distances(s), dtype=np.int64)[others]
                reach[uav] = np.where(d == UNREACHABLE, _NEVER, d)
        self.reach = reach
        # within[u]: the cells to enter that some UAV's start has within u moves
        earliest = reach.min(axis=0) if reach.size else np.zeros(0, dtype=np.int64)
        earliest = earliest[earliest != _NEVER]
        self.within = np.cumsum(np.bincount(earliest, minlength=1)) if earliest.size else np.zeros(1, dtype=np.int64)

    def extra_moves(self, ends: int) -> int:
        """Corridor moves that no walk end can spare, with ``ends`` walks ending somewhere."""
        return sum(self.corridors[ends:])

    def passes(self, moves: Sequence[int]) -> bool:
        """Whether UAVs with these numbers of moves could possibly cover the map."""
        moves = [m if mobile else 0 for m, mobile in zip(moves, self.mobile)]
        if sum(moves) < self.entries + self.extra_moves(len(moves)):
            return False
        for colour in (0, 1):
            room = sum(
                (m + 1) // 2 if self.grid.colour(s) != colour else m // 2 for m, s in zip(moves, self.grid.starts)
            )
            if room < self.need[colour]:
                return False
        if not self._released(moves):
            return False
        return bool((self.reach <= np.array(moves, dtype=np.int64)[:, None]).any(axis=0).all())

    def _released(self, moves: Sequence[int]) -> bool:
        active = [m for m, mobile in zip(moves, self.mobile) if mobile]
        if not active or not self.entries:
            return True
        u = np.arange(min(active) + 1)
        within = self.within[np.minimum(u, len(self.within) - 1)]
        return bool((within + sum(active) - len(active) * u >= self.entries).all())

    def lower_bound(self, objective: str) -> int:
        """The bound on ``objective``: ``total_actions``, ``makespan`` or ``sum_of_lengths``."""
        n = self.grid.n_uavs
        if objective == "total_actions":
            return self._first(lambda z: [-(-(z - i) // n) for i in range(n)])
        if objective == "makespan":
            return self._first(lambda t: [t] * n)
        if objective == "sum_of_lengths":
            return self._sum_bound()
        raise ValueError(f"unknown objective {objective!r}")

    def _first(self, moves_at) -> int:
        """The smallest value whose moves pass (the conditions only get easier with more moves),
        at least 1: coverage is checked after an action, so the first one is always taken."""
        high = 1
        while not self.passes(moves_at(high)):
            high *= 2
        low = 1
        while low < high:
            mid = (low + high) // 2
            if self.passes(moves_at(mid)):
                high = mid
            else:
                low = mid + 1
        return low

    def _sum_bound(self) -> int:
        # Free to split the moves, UAVs gain at most one cell of the colour opposite their start
        # each over half their moves, and the farthest cell needs its distance from some start.
        mobile = [s for s, m in zip(self.grid.starts, self.mobile) if m]
        if not self.entries:
            return 0
        bound = self.entries + self.extra_moves(len(mobile))
        for colour in (0, 1):
            others = sum(self.grid.colour(s) != colour for s in mobile)
            bound = max(bound, 2 * self.need[colour] - others)
        farthest = int(self.reach.min(axis=0).max())
        return max(bound, farthest)


def _dead_end_corridors(grid: Grid, starts: set[int]) -> list[int]:
    """Lengths of the chains from a leaf cell through cells of degree 2 up to a junction, none
    of their cells a start (a UAV that starts inside one may leave it for good)."""
    lengths = []
    for leaf in range(len(grid)):
        if len(grid.neighbours[leaf]) != 1 or leaf in starts:
            continue
        previous, here, length = leaf, grid.neighbours[leaf][0], 1
        while len(grid.neighbours[here]) == 2 and here not in starts:
            previous, here = here, next(v for v in grid.neighbours[here] if v != previous)
            length += 1
        if len(grid.neighbours[here]) >= 3 or here in starts:
            lengths.append(length)
    return lengths
