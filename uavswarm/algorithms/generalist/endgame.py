"""The search's endgame: the last part of a flight flown again by exact search, when that is shorter.

A policy's flight often wastes actions at its end, when a few uncovered cells are left far apart
and the UAVs fly to them one after the other. :func:`shorten` takes the flight back from its end,
one action at a time, and at each state asks :func:`finish` for a shorter way to cover what is left
there; the first one found replaces the flight's rest, and the cut goes on backwards from there.

:func:`finish` is a depth-first branch and bound over the states (UAV positions, uncovered
cells, the UAV to act): a state is dropped once its actions plus
:meth:`~uavswarm.algorithms.generalist.flight.WindowFlight.least_actions_left` (the same bound,
here in plain Python over the few cells left) reach the best known, and a state met before with
no more actions is dropped too. Moves that cover a cell are tried first. It tries valid moves
only (a UAV with none stays), so it finds the fewest actions among flights without invalid moves.
Both stop after ``nodes`` states in all, so the result is the same on every run whatever the
machine; they also stop when ``deadline()`` comes true.

TorchRL has nothing for this: it is a combinatorial search over the task's own states.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavswarm.algorithms.generalist.flight import WindowFlight

ENDGAME_CELLS = 40  # the flight is taken back at most to where this many cells were uncovered
ENDGAME_NODES = 20000  # states a call of shorten() expands at most


class _OutOfNodesError(Exception):
    pass


class Endgame:
    """Exact finishing of one map's flights (the map's tables, built once)."""

    def __init__(self, window: WindowFlight):
        self.window = window
        self.n = window.n
        index = window.index
        free = np.flatnonzero(window.free)
        # per free cell (by free-cell index): its valid moves as (action, free-cell index)
        actions = range(len(window.offset))
        self.moves = [
            [(a, int(index[cell + window.offset[a]])) for a in actions if window.valid[cell, a]]
            for cell in free.tolist()
        ]
        self._rows: dict[int, list[int]] = {}
        self.nodes = 0

    def _row(self, cell: int) -> list[int]:
        """Path lengths from ``cell`` (a free-cell index) to every free cell, as Python ints."""
        if cell not in self._rows:
            self._rows[cell] = self.window.dist[cell].tolist()
        return self._rows[cell]

    def bound(self, pos: tuple[int, ...], left: frozenset[int], turn: int) -> int:
        """:meth:`WindowFlight.least_actions_left` of the state, in plain Python."""
        if not left:
            return 0
        n = self.n
        rows = [(self._row(p), (u - turn) % n + 1 - n) for u, p in enumerate(pos)]
        earliest = sorted(min(lag + n * row[c] for row, lag in rows) for c in left)
        size = len(earliest)
        return max(e + size - 1 - j for j, e in enumerate(earliest))

    def finish(
        self, pos: tuple[int, ...], left: frozenset[int], turn: int, limit: int, deadline: Callable[[], bool]
    ) -> list[int] | None:
        """The actions of a flight from the state that covers ``left`` in fewer than ``limit``
        actions, as few as the search finds before its nodes run out, or ``None``."""
        found: list[int] | None = None
        best = limit
        seen: dict[tuple, int] = {}
        path: list[int] = []
        n = self.n

        def dfs(pos: tuple[int, ...], left: frozenset[int], turn: int, g: int) -> None:
            nonlocal found, best
            key = (pos, left, turn)
            if seen.get(key, best) <= g:
                return
            seen[key] = g
            self.nodes += 1
            if self.nodes > ENDGAME_NODES or (self.nodes % 512 == 0 and deadline()):
                raise _OutOfNodesError
            here = pos[turn]
            children = []
            for action, there in self.moves[here] or [(0, here)]:
                rest = left - {there}
                if not rest:
                    found, best = [*path, action], g + 1
                    return
                after = (*pos[:turn], there, *pos[turn + 1 :])
                estimate = g + 1 + self.bound(after, rest, (turn + 1) % n)
                if estimate < best:
                    children.append((len(rest), estimate, action, after, rest))
            for _, estimate, action, after, rest in sorted(children, key=lambda c: (c[0], c[1])):
                if estimate >= best:
                    continue
                path.append(action)
                dfs(after, rest, (turn + 1) % n, g + 1)
                path.pop()

        try:
            if self.bound(pos, left, turn) < limit:
                dfs(pos, left, turn, 0)
        except _OutOfNodesError:
            pass
        return found

    def shorten(self, actions: list[int], deadline: Callable[[], bool]) -> list[int]:
        """``actions`` (a flight that covers the map) with its end flown again by :meth:`finish`
        wherever that is shorter: from the state before its last action back to the one with
        :data:`ENDGAME_CELLS` cells uncovered, while nodes are left. Leaves the window restarted."""
        window = self.window
        window.restart()
        states = []
        index = window.index
        for action in actions:
            pos = tuple(int(index[p]) for p in window.pos)
            states.append((pos, frozenset(np.flatnonzero(window.uncovered).tolist()), window.turn))
            window.step(action)
        window.restart()
        self.nodes = 0
        best = list(actions)
        for t in range(len(actions) - 1, -1, -1):
            pos, left, turn = states[t]
            if len(left) > ENDGAME_CELLS or self.nodes >= ENDGAME_NODES or deadline():
                break
            rest = self.finish(pos, left, turn, len(best) - t, deadline)
            if rest is not None:
                best = best[:t] + rest
        return best
