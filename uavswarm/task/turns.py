"""Coverage one UAV action at a time, on a batch of different maps: the generalist's environment.

Each replica holds its own map (padded with obstacles to the batch's ``height x width``) and its
own swarm of up to ``max_uavs`` UAVs. A step is one action of one UAV: UAV ``t mod n`` acts at
step ``t`` of an episode, seeing every move made before it, so an episode is exactly the
sequence of actions the paper's lock-step cycles count, and its length is the paper's metric
(total actions; the makespan is ``ceil(total / n)`` cycles). When a replica's episode ends
(coverage complete, or ``max_actions`` reached) its next map comes from ``maps(k)``, ``k``
counting the maps this environment has drawn, so a run's sequence of maps is fixed by its seed.

Reward: ``1`` for an action onto a cell nobody covered before, minus ``1`` per action: an
episode's return is ``free cells - total actions`` (``reward=coverage`` of
:class:`~uavswarm.task.env.CoverageEnv`), maximal exactly when total actions are minimal.

Observation of the acting UAV, egocentric (a ``(2r+1) x (2r+1)`` window centred on it) so that
one network reads every map size:

0. free cell; 1. not yet covered; 2. other UAVs (count); 3. cells the acting UAV is at least as
   near to as any other UAV (by path length: its share of the map);
4. distance to the nearest uncovered cell, relative to the acting UAV's own
   (``clamp(d - d_here, -r, r) / r``): the way to the nearest work;
5. the same for the target field ``T(x) = min over uncovered c of |x, c| - SPREAD d_others(c)``:
   the way to uncovered cells, each pulled nearer by how far the other UAVs are from it;
6. ``clamp(d_others - d_self, -r, r) / r``: how much nearer the acting UAV is than the others.

``teacher`` is the move a hand-written rule would take (down the target field ``T``, onto the
cell with the fewest uncovered neighbours among the moves that lower it most;
:meth:`TurnCoverageEnv.shortest_moves`), which the generalist's large-margin loss imitates.
Every action counts, an idle UAV's too, so total actions are about ``n`` times the makespan:
the rule sends each UAV to work the others reach last. ``scalars``: the acting UAV's distance to
the nearest uncovered cell over 16, ``T`` at its cell minus that distance (clamped to -64) over
16, the uncovered fraction, the fraction of it the acting UAV is nearest to (its share), and
the swarm size over 8. The distances are path lengths around obstacles over the whole map
(:mod:`~uavswarm.task.fields`), whatever the window shows.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from uavswarm.errors import UavswarmError
from uavswarm.task.fields import UNREACHABLE, DistanceGraph
from uavswarm.task.maps import MOVES, Map

N_MOVES = 4
N_PLANES = 7
N_SCALARS = 5
DEFAULT_RADIUS = 5
# the teacher's pull away from the other UAVs: an uncovered cell d steps from the nearest other
# UAV counts as SPREAD * d steps nearer (5/8, exact in float; chosen on the development maps,
# ``python -m uavswarm.planners.generalist_teacher``)
SPREAD = 0.625


def default_max_actions(free_cells: int, uavs: int, height: int, width: int) -> int:
    """Training episodes are cut after this many actions: three visits per free cell plus a
    crossing of the map per UAV (greedy planners need 1.1-1.8 actions per cell)."""
    return 3 * free_cells + uavs * (height + width)


class TurnCoverageEnv(EnvBase):
    """A batch of ``batch`` coverage problems, each stepped one UAV action at a time.

    Args:
        maps: ``k -> Map``, the ``k``-th map this environment plays (each with 1 to ``max_uavs``
            starts, at most ``height x width``).
        batch: number of replicas.
        height, width: the padded size of every replica.
        max_uavs: the largest swarm any map brings.
        radius: the observation window's half-width ``r``.
        max_actions: ``(free cells, UAVs, height, width) -> action budget`` of an episode.
        device: torch device of every tensor.
    """

    def __init__(
        self,
        maps: Callable[[int], Map],
        batch: int,
        height: int,
        width: int,
        max_uavs: int,
        *,
        radius: int = DEFAULT_RADIUS,
        max_actions: Callable[[int, int, int, int], int] = default_max_actions,
        device: str | torch.device = "cpu",
    ):
        if batch < 1 or height < 1 or width < 1 or max_uavs < 1 or radius < 1:
            raise UavswarmError("batch, height, width, max_uavs and radius must be positive")
        super().__init__(device=device, batch_size=torch.Size([batch]))
        self.maps, self.max_actions_rule = maps, max_actions
        self.height, self.width, self.max_uavs, self.radius = height, width, max_uavs, radius
        self.drawn = 0  # maps drawn so far: the next reset plays maps(drawn)
        B, H, W, N, dev = batch, height, width, max_uavs, self.device
        self.free = torch.zeros(B, H, W, dtype=torch.bool, device=dev)
        self.visited = torch.zeros(B, H, W, dtype=torch.bool, device=dev)
        self.pos = torch.zeros(B, N, dtype=torch.long, device=dev)  # flat cell of each UAV
        self.n_uavs = torch.ones(B, dtype=torch.long, device=dev)
        self.turn = torch.zeros(B, dtype=torch.long, device=dev)  # the UAV that acts next
        self.actions = torch.zeros(B, dtype=torch.long, device=dev)  # actions this episode
        self.left = torch.zeros(B, dtype=torch.long, device=dev)  # free cells not covered yet
        self.free_cells = torch.zeros(B, dtype=torch.long, device=dev)
        self.budget = torch.zeros(B, dtype=torch.long, device=dev)
        self.streak = torch.zeros(B, N, dtype=torch.long, device=dev)  # actions since the UAV last covered a cell
        self.layouts: list[Map | None] = [None] * B
        self._graph: DistanceGraph | None = None  # rebuilt when a replica gets a new map
        self._fields: dict[str, torch.Tensor] | None = None  # of the current state
        moves = torch.tensor(MOVES[:N_MOVES], device=dev)
        self._offset = moves[:, 0] * W + moves[:, 1]  # [4] flat offsets
        self._moves = moves
        k = torch.arange(-radius, radius + 1, device=dev)
        self._window = (k[:, None], k[None, :])
        self._make_specs()

    def _make_specs(self) -> None:
        B, K, dev = self.batch_size[0], 2 * self.radius + 1, self.device
        self.observation_spec = Composite(
            observation=Unbounded((B, N_PLANES, K, K), dtype=torch.float32, device=dev),
            scalars=Unbounded((B, N_SCALARS), dtype=torch.float32, device=dev),
            action_mask=Binary(n=N_MOVES, shape=(B, N_MOVES), dtype=torch.bool, device=dev),
            teacher=Categorical(N_MOVES, shape=(B,), dtype=torch.int64, device=dev),
            uav=Unbounded((B,), dtype=torch.int64, device=dev),
            total_actions=Unbounded((B, 1), dtype=torch.int64, device=dev),
            coverage=Unbounded((B, 1), dtype=torch.float32, device=dev),
            shape=(B,),
        )
        self.action_spec = Categorical(N_MOVES, shape=(B,), dtype=torch.int64, device=dev)
        self.reward_spec = Unbounded((B, 1), dtype=torch.float32, device=dev)
        self.done_spec = Composite(
            done=Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(B, 1), dtype=torch.bool, device=dev),
            shape=(B,),
        )

    # ------------------------------------------------------------------ maps
    def _load(self, b: int, layout: Map) -> None:
        H, W = layout.height, layout.width
        if max(H - self.height, W - self.width, len(layout.starts) - self.max_uavs) > 0:
            raise UavswarmError(
                f"map {layout.name!r} ({H}x{W}, {len(layout.starts)} UAVs) does not fit this environment "
                f"({self.height}x{self.width}, at most {self.max_uavs} UAVs)"
            )
        self.free[b] = False
        rows = torch.tensor([[c == "." for c in row] for row in layout.grid], dtype=torch.bool, device=self.device)
        self.free[b, :H, :W] = rows
        n = len(layout.starts)
        starts = [r * self.width + c for r, c in layout.starts]
        self.pos[b] = starts[0]
        self.pos[b, :n] = torch.tensor(starts, device=self.device)
        self.n_uavs[b] = n
        self.visited[b] = False
        self.visited[b].view(-1)[self.pos[b, :n]] = True
        self.free_cells[b] = layout.free_cells
        self.left[b] = layout.free_cells - int(self.visited[b].sum())
        self.budget[b] = self.max_actions_rule(layout.free_cells, n, H, W)
        self.layouts[b] = layout
        self._graph = None

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = None if tensordict is None else tensordict.get("_reset", None)
        rows = range(self.batch_size[0]) if reset is None else reset.view(-1).nonzero().view(-1).tolist()
        for b in rows:
            self._load(b, self.maps(self.drawn))
            self.drawn += 1
            self.turn[b] = 0
            self.actions[b] = 0
            self.streak[b] = 0
        self._fields = None
        done = torch.zeros(self.batch_size[0], 1, dtype=torch.bool, device=self.device)
        return self._observe().update({"done": done, "terminated": done.clone(), "truncated": done.clone()})

    # ------------------------------------------------------------------ dynamics
    def valid_moves(self) -> torch.Tensor:
        """``[B, 4]``: the moves of the acting UAV that stay on a free cell."""
        B, H, W = self.batch_size[0], self.height, self.width
        here = self.pos.gather(1, self.turn[:, None])[:, 0]
        row = here[:, None] // W + self._moves[:, 0]
        col = here[:, None] % W + self._moves[:, 1]
        inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
        target = row.clamp(0, H - 1) * W + col.clamp(0, W - 1)
        return inside & self.free.view(B, -1).gather(1, target)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        B, dev = self.batch_size[0], self.device
        action = tensordict.get("action").view(B)
        valid = self.valid_moves().gather(1, action[:, None])[:, 0]
        rows = torch.arange(B, device=dev)
        here = self.pos[rows, self.turn]
        there = torch.where(valid, here + self._offset[action], here)
        self.pos[rows, self.turn] = there
        flat = self.visited.view(B, -1)
        new = ~flat[rows, there]
        flat[rows, there] = True
        self.left -= new.long()
        self.actions += 1
        self.streak[rows, self.turn] = torch.where(new, 0, self.streak[rows, self.turn] + 1)
        terminated = self.left == 0
        truncated = ~terminated & (self.actions >= self.budget)
        self.turn = (self.turn + 1) % self.n_uavs
        reward = new.float() - 1.0
        self._fields = None
        out = self._observe()
        out.update(
            {
                "reward": reward[:, None],
                "done": (terminated | truncated)[:, None],
                "terminated": terminated[:, None],
                "truncated": truncated[:, None],
            }
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        pass  # nothing random: the maps come from ``maps(k)``

    # ------------------------------------------------------------------ observation
    def fields(self) -> dict[str, torch.Tensor]:
        """Fields ``[B, H, W]`` for the acting UAV: the distances ``self``, ``others``,
        ``uncovered``, the target field ``target`` (module docstring; :data:`UNREACHABLE` where no
        uncovered cell is reached) and the share mask ``mine``; cached until the next step or reset."""
        if self._fields is not None:
            return self._fields
        B, H, W, N, dev = self.batch_size[0], self.height, self.width, self.max_uavs, self.device
        if self._graph is None:
            self._graph = DistanceGraph(self.free.cpu().numpy())
        rows = torch.arange(B, device=dev)
        me = torch.zeros(B, H * W, dtype=torch.bool, device=dev)
        me[rows, self.pos[rows, self.turn]] = True
        other = (torch.arange(N, device=dev) < self.n_uavs[:, None]) & (
            torch.arange(N, device=dev) != self.turn[:, None]
        )
        others = torch.zeros(B, H * W, device=dev).scatter_add_(1, self.pos, other.float()) > 0
        uncovered = self.free & ~self.visited
        graph = self._graph

        def field(sources: torch.Tensor) -> torch.Tensor:
            return torch.from_numpy(graph.field(sources.view(B, H, W).cpu().numpy())).to(dev)

        d_self, d_others, d_unc = field(me), field(others), field(uncovered)
        # T = min |x, c| - SPREAD d_others(c), as a search from offsets SPREAD (UNREACHABLE - d_others) >= 0
        offset = SPREAD * (UNREACHABLE - d_others.cpu().numpy().astype("float64"))
        pulled = torch.from_numpy(graph.offset_field(uncovered.view(B, H, W).cpu().numpy(), offset)).to(dev)
        target = torch.where(pulled >= UNREACHABLE, UNREACHABLE, pulled - SPREAD * UNREACHABLE)
        self._fields = {
            "self": d_self,
            "others": d_others,
            "uncovered": d_unc,
            "target": target,
            "mine": self.free & (d_self <= d_others),
        }
        return self._fields

    def _observe(self) -> TensorDict:
        B, H, W, r, dev = self.batch_size[0], self.height, self.width, self.radius, self.device
        f = self.fields()
        rows = torch.arange(B, device=dev)
        here = self.pos[rows, self.turn]
        hr, hc = here // W, here % W
        d_unc_here = f["uncovered"].view(B, -1)[rows, here]
        target_here = f["target"].view(B, -1)[rows, here]
        counts = torch.zeros(B, H * W, device=dev)
        active = torch.arange(self.max_uavs, device=dev) < self.n_uavs[:, None]
        counts.scatter_add_(1, self.pos, active.float())
        counts[rows, here] -= 1.0
        uncovered = self.free & ~self.visited

        def relative(d: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
            rel = (d - ref[:, None, None]).clamp(-r, r) / r
            return torch.where(self.free, rel, 1.0)

        planes = torch.stack(
            [
                self.free.float(),
                uncovered.float(),
                counts.view(B, H, W),
                f["mine"].float(),
                relative(f["uncovered"], d_unc_here),
                relative(f["target"], target_here),
                torch.where(self.free, (f["others"] - f["self"]).clamp(-r, r) / r, 0.0),
            ],
            dim=1,
        )  # [B, C, H, W]
        # the window: pad by r (outside the map reads as obstacle: free 0, distances +1)
        fill = torch.tensor([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0], device=dev)
        padded = fill.view(1, -1, 1, 1).expand(B, N_PLANES, H + 2 * r, W + 2 * r).clone()
        padded[:, :, r : r + H, r : r + W] = planes
        wr = (hr[:, None, None] + r + self._window[0]).expand(B, 2 * r + 1, 2 * r + 1)
        wc = (hc[:, None, None] + r + self._window[1]).expand(B, 2 * r + 1, 2 * r + 1)
        window = padded[rows[:, None, None], :, wr, wc].permute(0, 3, 1, 2)  # [B, C, K, K]
        n_unc = uncovered.flatten(1).sum(1).float()
        share = (uncovered & f["mine"]).flatten(1).sum(1).float()
        scalars = torch.stack(
            [
                torch.where(d_unc_here >= UNREACHABLE, 0.0, d_unc_here).clamp(max=64.0) / 16.0,
                torch.where(target_here >= UNREACHABLE, 0.0, target_here - d_unc_here).clamp(min=-64.0) / 16.0,
                n_unc / self.free_cells.float(),
                share / n_unc.clamp(min=1.0),
                self.n_uavs.float() / 8.0,
            ],
            dim=1,
        )
        return TensorDict(
            {
                "observation": window.contiguous(),
                "scalars": scalars,
                "action_mask": self.valid_moves(),
                "teacher": self.shortest_moves("target"),
                "uav": self.turn.clone(),
                "total_actions": self.actions[:, None].clone(),
                "coverage": (1.0 - self.left.float() / self.free_cells.float())[:, None],
            },
            batch_size=self.batch_size,
            device=dev,
        )

    def shortest_moves(self, field: str = "uncovered") -> torch.Tensor:
        """``[B]``: a valid move of the acting UAV down the field ``field``. ``uncovered`` (a
        shortest path to the nearest uncovered cell: the documented fallback of ``planner=policy``):
        the first such move in action order. ``target`` (the teacher the generalist imitates):
        of the moves that lower :meth:`fields`' ``target`` most, the one onto the cell with the
        fewest uncovered neighbours, then the first, so that the UAV keeps to the edge of what is
        left and leaves no single cells behind (``python -m uavswarm.planners.generalist_teacher``
        measures the rule)."""
        B = self.batch_size[0]
        d = self.fields()[field].view(B, -1)
        rows = torch.arange(B, device=self.device)
        here = self.pos[rows, self.turn]
        target = (here[:, None] + self._offset).clamp(0, d.shape[1] - 1)
        near = d.gather(1, target).masked_fill(~self.valid_moves(), float("inf"))
        if field == "target":
            # a move changes T by a multiple of 1/8 in [-1, 1]: (T - T_here) * 32 + (at most 3) orders exactly
            step = (near - d[rows, here][:, None]) * 32
            near = step + self._uncovered_neighbours().view(B, -1).gather(1, target)
        return near.argmin(1)  # argmin takes the first of equal values

    def _uncovered_neighbours(self) -> torch.Tensor:
        """``[B, H, W]``: each cell's uncovered 4-neighbours (the acting UAV's cell is covered)."""
        uncovered = (self.free & ~self.visited).float()
        padded = torch.nn.functional.pad(uncovered, (1, 1, 1, 1))
        return padded[:, :-2, 1:-1] + padded[:, 2:, 1:-1] + padded[:, 1:-1, :-2] + padded[:, 1:-1, 2:]

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """Everything a resumed run needs (the maps in play are redrawn from their numbers)."""
        names = ("free", "visited", "pos", "n_uavs", "turn", "actions", "left", "free_cells", "budget", "streak")
        return {"drawn": self.drawn, **{k: getattr(self, k).clone() for k in names}}

    def set_state(self, state: dict) -> None:
        for key, value in state.items():
            if key == "drawn":
                self.drawn = int(value)
            else:
                getattr(self, key).copy_(value)
        self.layouts = [None] * self.batch_size[0]
        self._graph, self._fields = None, None
