"""The generalist's flights without the environment: the same observations, faster.

:class:`~uavswarm.task.turns.TurnCoverageEnv` recomputes four whole-map distance fields (one
breadth-first search each) and seven whole-map planes at every action, for a batch of replicas,
through a TensorDict step. A single flight needs none of that: the network reads only the
``(2r+1) x (2r+1)`` window around the acting UAV and five scalars. :class:`WindowFlight`
takes the all-pairs path lengths of the map's free cells, computed once per map
(:func:`~uavswarm.algorithms.generalist.paths.distances`), then per action the distance fields on
the window's cells alone, in NumPy, as minima over one gather of that matrix (the sources that
cannot change the clipped window left out). Its observations are the environment's, value for
value (float32, the same values by exact arithmetic; ``tests/test_generalist_flight.py``
compares them at every step), so a greedy flight is the environment's, action for action.

The matrix holds ``free_cells**2`` int16 entries; maps above :data:`MAX_FREE_CELLS` free cells
(512 MiB) fly in the environment instead.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
import torch

from uavswarm.algorithms.generalist.paths import FAR, distances
from uavswarm.task.maps import MOVES, Map
from uavswarm.task.turns import N_MOVES, N_PLANES, SPREAD

# larger maps fly in the environment: their matrix would pass 512 MiB. The environment is slower
# (TurnCoverageEnv's whole-map searches at every action): the greedy flight of the scale
# benchmark's 128x128 map with 32 UAVs, 14,746 free cells, took 262 s there and 45 s here
MAX_FREE_CELLS = 16384


class WindowFlight:
    """The state of one flight over ``layout`` and the observation of its acting UAV.

    ``observe()`` gives what :class:`~uavswarm.task.turns.TurnCoverageEnv` gives a replica
    holding this map (unpadded): the window ``[7, K, K]``, the scalars ``[5]`` and the valid
    moves ``[4]``; :meth:`shortest_move` the fallback's move; ``step(action)`` moves the acting
    UAV as the environment does.
    """

    def __init__(self, layout: Map, radius: int):
        H, W, r = layout.height, layout.width, radius
        self.H, self.W, self.r, self.n = H, W, r, len(layout.starts)
        self.dist, self.index = distances(layout)
        self.free = self.index >= 0  # [H * W]
        self.starts = np.array([row * W + col for row, col in layout.starts], dtype=np.int64)
        self.free_cells = int(self.free.sum())
        self.restart()
        self.others = [np.array([k for k in range(self.n) if k != u], dtype=np.int64) for u in range(self.n)]
        self.uav_ids = np.arange(self.n)
        self.countdown = np.arange(self.free_cells)[::-1].copy()  # its last k entries: k - 1 down to 0
        moves = np.array(MOVES[:N_MOVES], dtype=np.int64)
        self.offset = moves[:, 0] * W + moves[:, 1]
        cell_row, cell_col = np.divmod(np.arange(H * W)[:, None], W)
        row, col = cell_row + moves[:, 0], cell_col + moves[:, 1]
        inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
        self.valid = inside & self.free[np.clip(row, 0, H - 1) * W + np.clip(col, 0, W - 1)]  # [HW, 4]
        # every cell's window, row-major as the environment's: on the map? which cell?
        k = np.arange(-r, r + 1)
        wr, wc = cell_row + np.repeat(k, 2 * r + 1), cell_col + np.tile(k, 2 * r + 1)
        inside = (wr >= 0) & (wr < H) & (wc >= 0) & (wc < W)  # [HW, K*K]
        self.win_flat = np.where(inside, wr * W + wc, 0)
        self.win_on_free = inside & self.free[self.win_flat]
        # what the window shows of the map alone: off the map and on obstacles, free 0 and
        # relative distances 1 (the environment's padding), the rest filled in per action
        self.templates = np.zeros((H * W, N_PLANES, inside.shape[1]), dtype=np.float32)
        self.templates[:, 4:6] = 1.0
        self.templates[:, 0] = self.win_on_free
        # every cell's queries, the cells whose distance fields its observation needs (free-cell
        # indices, -1 for none): its window's, its four neighbours', its own, last
        beside = np.clip(np.arange(H * W)[:, None] + self.offset, 0, H * W - 1)
        neighbours = np.where(self.valid, self.index[beside], -1)
        self.queries = np.concatenate(
            [np.where(self.win_on_free, self.index[self.win_flat], -1), neighbours, self.index[:, None]], axis=1
        )
        self.has_query = self.queries >= 0
        self.window_cells = self.win_on_free.sum(axis=1)
        self._near: tuple[int, np.ndarray] | None = None

    def twin(self) -> WindowFlight:
        """Another flight of the same map, restarted, sharing this one's distance matrix and
        window tables (they never change)."""
        other = copy.copy(self)
        other.restart()
        return other

    # ------------------------------------------------------------------ dynamics
    def restart(self) -> None:
        """Every UAV back on its start, only the starts covered."""
        self.pos = self.starts.copy()
        self.uncovered = np.ones(self.free_cells, dtype=bool)  # by free-cell index
        self.uncovered[self.index[self.pos]] = False
        self.left = int(self.uncovered.sum())
        self.turn, self.actions = 0, 0
        self.streak = np.zeros(self.n, dtype=np.int64)
        self._near = None

    def step(self, action: int) -> bool:
        """Move the acting UAV (an invalid move stays); true when the map is covered."""
        u, here = self.turn, self.pos[self.turn]
        there = here + self.offset[action] if self.valid[here, action] else here
        self.pos[u] = there
        cell = self.index[there]
        new = bool(self.uncovered[cell])
        self.uncovered[cell] = False
        self.left -= int(new)
        self.actions += 1
        self.streak[u] = 0 if new else self.streak[u] + 1
        self.turn = (self.turn + 1) % self.n
        self._near = None
        return self.left == 0

    def least_actions_left(self) -> int:
        """A lower bound on the actions still to fly before the map is covered.

        UAV ``u`` makes its ``k``-th move from now at action ``(u - turn) mod n + 1 + (k - 1) n``
        and reaches a cell ``d`` path steps away at its ``d``-th move at the earliest, so each
        uncovered cell has an earliest action ``e``; an action covers at most one cell, so if
        ``i`` cells have ``e >= x`` the last of them is covered at action ``x + i - 1`` at the
        earliest: the bound is the largest such figure (at least the cells left)."""
        uncovered = np.flatnonzero(self.uncovered)
        if uncovered.size == 0:
            return 0
        reach = self.dist[self.index[self.pos][:, None], uncovered].astype(np.int64)  # [n, left]
        lag = (self.uav_ids - self.turn) % self.n + 1 - self.n
        earliest = np.sort((reach * self.n + lag[:, None]).min(axis=0))  # ascending: the i-th largest is at -i
        return int((earliest + self.countdown[-earliest.size :]).max())

    def shortest_move(self) -> int:
        """The first valid move along a shortest path to the nearest uncovered cell (the
        environment's ``shortest_moves()``); :meth:`observe` must have been called."""
        assert self._near is not None
        here, lengths = self._near  # (observe leaves the neighbours' lengths, for the rare call)
        near = np.full(N_MOVES, np.inf)
        near[self.valid[here]] = lengths
        return int(np.argmin(near))

    # ------------------------------------------------------------------ observation
    def _fields(
        self, queries: np.ndarray, sources: np.ndarray, d_self: np.ndarray, d_others: np.ndarray, reach: int
    ) -> np.ndarray:
        """On the cells ``queries`` (free-cell indices: the window's cells, the acting UAV's own
        last), ``[2, queries]`` float32: the path length to the nearest of the uncovered
        ``sources``, and the environment's target field ``min |x, c| - SPREAD d_others(c)``
        over them (multiples of 1/8, exact). :data:`FAR` stands for the environment's
        unreachable, which enters the observation only through clipped differences and the
        clamped scalar.

        Exact where the observation needs the value: at the UAV's own cell, and wherever the
        field is at most ``r`` above it there (the window clips the differences to ``r``; the
        UAV's neighbours are among those). A source ``s`` nearest to such a query ``x`` has
        ``|here, s| <= |here, x| + |x, s| <= reach + d + r``, where ``d`` is the UAV's own
        distance to the sources and ``reach`` the farthest query from it, and a source best
        for ``x`` in the target field lies as near to the best value at the UAV's own cell. The
        sources beyond both bounds are left out of both minima, which elsewhere may come out
        higher (still above ``r`` past the UAV's own value, so the window is the same). Both are
        taken over one gather of the matrix (its rows, then its columns: the fastest way NumPy
        has; most of an observation's time)."""
        fields = np.empty((2, queries.size), dtype=np.float32)
        if sources.size == 0:
            fields.fill(FAR)
            return fields
        to_sources = d_self[sources]
        pull = d_others[sources] * np.float32(SPREAD)  # float32, exact
        at_self = to_sources - pull
        # the bounds in Python integers and floats: FAR + anything overflows int16
        slack = reach + self.r
        near = (to_sources <= int(to_sources.min()) + slack) | (at_self <= float(at_self.min()) + slack)
        lengths = self.dist.take(queries, axis=0).take(sources[near], axis=1)
        fields[0] = lengths.min(axis=1)
        fields[1] = (lengths - pull[near]).min(axis=1)
        return fields

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The acting UAV's window ``[7, K, K]``, scalars ``[5]`` and valid moves ``[4]``."""
        W, r, n, u = self.W, self.r, self.n, self.turn
        here = int(self.pos[u])
        me = self.index[here]
        others = self.pos[self.others[u]]
        d_self = self.dist[me]  # [F], by free-cell index
        d_others = self.dist[self.index[others]].min(axis=0) if others.size else np.full_like(d_self, FAR)
        mine = d_self <= d_others
        uncovered = np.flatnonzero(self.uncovered)

        on_free, nt = self.win_on_free[here], self.window_cells[here]
        queries = self.queries[here][self.has_query[here]]
        targets = queries[:nt]
        reach = int(d_self[targets].max())  # the window's neighbours and the UAV's own cell are among them
        fields = self._fields(queries, uncovered, d_self, d_others, reach)
        d_unc_here, target_here = fields[:, -1].tolist()
        self._near = (here, fields[0, nt:-1])

        # planes 1-6 on the window's free cells, in one block: uncovered, the other UAVs (added
        # below), mine, and the three relative distances, clipped to the radius
        block = np.empty((6, nt), dtype=np.float32)
        block[0] = self.uncovered[targets]
        block[1] = 0.0
        block[2] = mine[targets]
        np.subtract(fields[:, :nt], fields[:, -1:], out=block[3:5])
        np.subtract(d_others[targets], d_self[targets], out=block[5], casting="unsafe")
        relative, rf = block[3:], np.float32(r)
        np.divide(np.minimum(np.maximum(relative, -rf, out=relative), rf, out=relative), rf, out=relative)
        planes = self.templates[here].copy()
        planes[1:, on_free] = block
        hr, hc = divmod(here, W)
        for cell in others.tolist():  # plane 2: the other UAVs in the window
            dr, dc = cell // W - hr, cell % W - hc
            if abs(dr) <= r and abs(dc) <= r:
                planes[2, (dr + r) * (2 * r + 1) + dc + r] += 1.0

        # the environment's scalars, float32 divisions of float32-exact integers: a division in
        # float64 rounded to float32 gives the same value (53 >= 2 * 24 + 2 bits)
        n_unc = uncovered.size
        unreached = d_unc_here >= FAR
        scalars = np.array(
            [
                (0.0 if unreached else min(d_unc_here, 64.0)) / 16.0,
                (0.0 if unreached else max(target_here - d_unc_here, -64.0)) / 16.0,
                n_unc / self.free_cells,
                np.count_nonzero(mine & self.uncovered) / max(n_unc, 1),
                n / 8.0,
            ],
            dtype=np.float32,
        )
        return planes.reshape(N_PLANES, 2 * r + 1, 2 * r + 1), scalars, self.valid[here]


def fly_prefix(flight: WindowFlight, actions: list[int], stall: int) -> int:
    """Restart ``flight`` and make the moves ``actions``, leaving it after them; the fallback's
    moves among them, those made by a UAV that had flown ``stall`` actions without a new cell
    (the fallback takes exactly those)."""
    flight.restart()
    count = 0
    for action in actions:
        count += int(flight.streak[flight.turn] >= stall)
        flight.step(action)
    return count


def fly(
    net: torch.nn.Module,
    flight: WindowFlight,
    stall: int,
    budget: int,
    temperature: float = 0.0,
    generator: torch.Generator | None = None,
    deadline: Callable[[], bool] | None = None,
    prefix: list[int] | None = None,
) -> tuple[list[int], int] | None:
    """One flight of ``net`` from ``flight``'s starts: :func:`fly_many` of one."""
    return fly_many(net, [flight], stall, budget, [temperature], generator, deadline, [prefix])[0]


def fly_many(
    net: torch.nn.Module,
    flights: list[WindowFlight],
    stall: int,
    budget: int,
    temperatures: list[float],
    generator: torch.Generator | None = None,
    deadline: Callable[[], bool] | None = None,
    prefixes: list[list[int] | None] | None = None,
    bound: int | None = None,
) -> list[tuple[list[int], int] | None]:
    """Flights of ``net`` side by side, one per :class:`WindowFlight` of the same map (see
    :meth:`WindowFlight.twin`), each restarted first and beginning with the actions of its prefix
    (the start of an earlier flight, shorter than it) if given: greedy (temperature 0) or each
    move drawn from the softmax of the valid moves' Q-values over the flight's temperature, with
    the fallback after ``stall`` actions without a new cell. The network scores the acting UAV of
    every flight still in the air in one call (a network per UAV: of every flight where the same
    UAV acts). Per flight its actions and fallback moves, or ``None`` when ``budget`` actions do
    not cover the map, when ``deadline()`` comes true first, or, given a ``bound``, as soon as
    its actions and :meth:`WindowFlight.least_actions_left` (at least the cells it has yet to
    cover) add up to ``bound``: it cannot land in fewer actions (a search's best flight so far
    is its bound)."""
    prefixes = [list(prefix or []) for prefix in prefixes or [None] * len(flights)]
    fallback = [fly_prefix(one, prefix, stall) for one, prefix in zip(flights, prefixes, strict=True)]
    actions = prefixes

    def hopeless(k: int) -> bool:
        flown = len(actions[k])
        if flown >= budget:
            return True
        if bound is None:
            return False
        # the cells left are a weaker bound, but free: the full one only when they do not decide
        return flown + flights[k].left >= bound or flown + flights[k].least_actions_left() >= bound

    results: list[tuple[list[int], int] | None] = [None] * len(flights)
    for k, one in enumerate(flights):
        if one.left == 0 and not hopeless(k):  # a prefix that covers the map has landed: no move after it
            results[k] = (actions[k], fallback[k])
    flying = [k for k in range(len(flights)) if flights[k].left and not hopeless(k)]
    phase = 0
    # the weights do not change during the flights (a network without frozen(), any module that
    # gives Q-values, is called as it is)
    score = net.frozen() if hasattr(net, "frozen") else net
    with torch.inference_mode():
        while flying:
            if deadline is not None and deadline():
                return results
            acting, uav = flying, None
            if net.per_uav:
                # a network per UAV: only the flights where UAV `phase` acts move, so that after
                # one round of phases all of them act in step and each step is one network call
                acting = [k for k in flying if flights[k].turn == phase]
                uav = torch.full((len(acting),), phase)
                phase = (phase + 1) % flights[0].n
                if not acting:
                    continue
            seen = [flights[k].observe() for k in acting]
            if len(seen) == 1:  # a greedy plan's one flight, whose every action counts: views, no copies
                window, scalar, valid = seen[0]
                windows, scalars, valid = torch.from_numpy(window[None]), torch.from_numpy(scalar[None]), valid[None]
            else:
                windows = torch.from_numpy(np.stack([w for w, _, _ in seen]))
                scalars = torch.from_numpy(np.stack([s for _, s, _ in seen]))
                valid = np.stack([v for _, _, v in seen])
            q = score(windows, scalars, uav).numpy().astype(np.float32)  # a copy: not the network's memory
            q[~valid] = -np.inf
            chosen = q.argmax(axis=1)  # the first best, as torch's argmax
            hot = [j for j, k in enumerate(acting) if temperatures[k] > 0]
            if hot:
                scale = torch.tensor([temperatures[acting[j]] for j in hot]).reshape(-1, 1)
                probs = torch.softmax(torch.from_numpy(q[hot]) / scale, -1)
                chosen[hot] = torch.multinomial(probs, 1, generator=generator)[:, 0].numpy()
            ended = set()
            for j, k in enumerate(acting):
                one, action = flights[k], int(chosen[j])
                if one.streak[one.turn] >= stall:
                    action = one.shortest_move()
                    fallback[k] += 1
                actions[k].append(action)
                if one.step(action):
                    results[k] = (actions[k], fallback[k])
                    ended.add(k)
                elif hopeless(k):
                    ended.add(k)
            flying = [k for k in flying if k not in ended]
    return results
