"""The multi-UAV coverage environment, batched over independent replicas (one per seed).

Semantics follow the authors' code as docs/reproduction.md describes them ("Episode semantics"):

* Lock-step cycles: UAV 0, 1, ..., n-1 act in index order; each decides and is rewarded against
  the snapshot of the state taken at the start of the cycle (``sequential=True`` instead lets
  each UAV see the moves made before it in the same cycle).
* Coverage is checked after every single UAV action; the episode ends at the action that
  completes it, and the UAVs after that one do not act in that cycle (they keep their position,
  get reward 0 and are not counted).
* An invalid action (off the map or into an obstacle) leaves the UAV in place and is counted.
* Rewards per UAV action: a move onto a cell not visited in the snapshot earns
  ``new_cell_reward * (1 + max(H, W) / U)`` with ``U`` the not-yet-visited cells of the snapshot;
  a move onto a visited cell earns ``revisit_reward - c / (H * W)`` with ``c`` that UAV's revisit
  count (this one included, kept across the episodes of a replica); an invalid action earns
  ``invalid_reward``.

Two quirks of the authors' code that shape what the UAVs observe are options here (the training
config's ``fidelity`` switches set them):

* ``mark_obstacles`` (switch ``obstacle_marking``): after the first cycle of an episode obstacle
  cells are marked in the visited plane, so in the first cycle ``U`` still counts them. Off: the
  visited plane holds visited free cells only and ``U`` counts free cells only.
* ``position_trail`` (switch ``positions_plane``): the positions plane becomes the OR, over the
  UAVs, of the snapshot with only that UAV's move applied, so with 2+ UAVs old positions are
  never cleared.

``per_uav_steps=True`` makes every ``step`` one UAV's action (UAV ``t mod n`` at step ``t``)
instead of a whole cycle: the authors' code trains after every single action and the next UAV
decides with the updated network, which a cycle-level step cannot express. Mid-cycle the
observation stays the cycle-start snapshot; ``done`` is reported at the end of the cycle.

``reward="coverage"`` replaces the paper's rewards by one that matches the metric: every action
costs ``step_cost`` and each free cell a UAV is the first to cover earns ``coverage_bonus``, so an
episode's return is ``coverage_bonus * (cells covered) - step_cost * (total actions)``.

``solo_observation=True`` adds ``("agents", "solo_observation")``: the snapshot with only that
UAV's move applied, the "next state" the authors' code stores (switch ``next_state``).

The module is longer than the others because these semantics are one state machine: the specs,
the per-action dynamics, the snapshot, the observation planes and the checkpointed state share
the same tensors and are easier to check together than split.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from uavswarm.errors import UavswarmError
from uavswarm.task.maps import MOVES, make_map
from uavswarm.task.rewards import PAPER_REWARDS

DEFAULT_MAX_CYCLES = 1000


# The largest map the environment takes (256 x 256), and the memory its state and the
# collector's copies of it may need: past either, one clear line instead of minutes of building
# and a failed allocation.
MAX_CELLS = 65_536
MAX_STATE_BYTES = 8 * 2**30


def check_size(height: int, width: int, n_uavs: int, replicas: int) -> None:
    """Refuse a map or batch too large to hold, before anything is allocated."""
    cells = height * width
    if cells > MAX_CELLS:
        raise UavswarmError(f"a {height}x{width} map has {cells} cells; the environment takes at most {MAX_CELLS}")
    # per replica and UAV: 4 observation planes of float32 in the observation, the next
    # observation, the solo observation and the collector's copy of each
    need = replicas * n_uavs * 4 * cells * 4 * 6
    if need > MAX_STATE_BYTES:
        raise UavswarmError(
            f"{replicas} replicas of {n_uavs} UAVs on {cells} cells need about {need / 2**30:.1f} GiB of "
            f"observations; at most {MAX_STATE_BYTES / 2**30:.0f} GiB (fewer seeds, environments or UAVs)"
        )


class CoverageEnv(EnvBase):
    """Complete-coverage path planning for ``n_uavs`` UAVs on a grid, ``batch_size[0]`` replicas.

    Args:
        grid: rows as strings, ``.`` free and ``#`` obstacle.
        n_uavs: number of UAVs.
        batch_size: ``(S,)``, the number of independent replicas.
        starts: start cells (None = all on (0,0); one cell; or one per UAV).
        max_cycles: flight budget; an episode is truncated after this many cycles.
        own_position_plane: add a fourth observation plane marking the observing UAV.
        frontier_mask: add ``("agents", "frontier_mask")`` ``[S, n, A]``: the valid moves into a
            cell not yet visited (what a frontier-seeking exploration draws from).
        hover: add action 4 (stay in place; rewarded as a revisit).
        sequential: each UAV sees the moves made before it in the same cycle.
        mark_obstacles: switch ``obstacle_marking`` (see the module docstring).
        position_trail: switch ``positions_plane`` (see the module docstring).
        solo_observation: also emit ``("agents", "solo_observation")``.
        per_uav_steps: one ``step`` per UAV action instead of per cycle.
        new_cell_reward, revisit_reward, invalid_reward: the paper's reward constants.
        reward: ``paper`` or ``coverage`` (see the module docstring).
        step_cost, coverage_bonus: the ``coverage`` reward's constants.
        device: torch device of every tensor.
    """

    def __init__(
        self,
        grid: Sequence[str],
        n_uavs: int,
        batch_size: Sequence[int] = (1,),
        *,
        starts: Sequence[Sequence[int]] | None = None,
        max_cycles: int = DEFAULT_MAX_CYCLES,
        own_position_plane: bool = False,
        frontier_mask: bool = False,
        hover: bool = False,
        sequential: bool = False,
        mark_obstacles: bool = True,
        position_trail: bool = False,
        solo_observation: bool = False,
        per_uav_steps: bool = False,
        new_cell_reward: float = PAPER_REWARDS.new_cell,
        revisit_reward: float = PAPER_REWARDS.revisit,
        invalid_reward: float = PAPER_REWARDS.invalid,
        reward: str = "paper",
        step_cost: float = 1.0,
        coverage_bonus: float = 1.0,
        device: str | torch.device = "cpu",
    ):
        batch_size = torch.Size(batch_size)
        if len(batch_size) != 1 or batch_size[0] < 1:
            raise UavswarmError(f"batch_size must be (S,) with S >= 1, got {tuple(batch_size)}")
        if reward not in ("paper", "coverage"):
            raise UavswarmError(f"reward must be paper or coverage, got {reward!r}")
        if not isinstance(max_cycles, int) or max_cycles < 1:
            raise UavswarmError(f"max_cycles must be a positive integer, got {max_cycles!r}")
        check_size(len(grid), max((len(r) for r in grid), default=0), n_uavs, batch_size[0])
        layout = make_map("grid", list(grid), n_uavs, starts)
        super().__init__(device=device, batch_size=batch_size)
        self.layout = layout
        self.n_uavs = n_uavs
        self.height, self.width = layout.height, layout.width
        self.n_cells = self.height * self.width
        self.n_free = layout.free_cells
        self.n_actions = 5 if hover else 4
        self.n_planes = 4 if own_position_plane else 3
        self.max_cycles = max_cycles
        self.own_position_plane = own_position_plane
        self.frontier_mask = frontier_mask
        self.sequential = sequential
        self.mark_obstacles = mark_obstacles
        self.position_trail = position_trail
        self.solo_observation = solo_observation
        self.per_uav_steps = per_uav_steps
        self.new_cell_reward = float(new_cell_reward)
        self.revisit_reward = float(revisit_reward)
        self.invalid_reward = float(invalid_reward)
        self.reward_kind = reward
        self.step_cost = float(step_cost)
        self.coverage_bonus = float(coverage_bonus)
        self._build_tables()
        self._make_specs()
        self._allocate_state()

    # ------------------------------------------------------------------ setup
    def _build_tables(self) -> None:
        H, W, L, A, dev = self.height, self.width, self.n_cells, self.n_actions, self.device
        free = torch.tensor([[c == "." for c in row] for row in self.layout.grid], device=dev)
        self._free = free.flatten()  # [L]
        cell = torch.arange(L, device=dev)
        moves = torch.tensor(MOVES[:A], device=dev)  # [A, 2] (row, col) offsets
        row = cell[:, None] // W + moves[:, 0]  # [L, A] target row and column
        col = cell[:, None] % W + moves[:, 1]
        inside = (row >= 0) & (row < H) & (col >= 0) & (col < W)
        target = row.clamp(0, H - 1) * W + col.clamp(0, W - 1)
        valid = inside & self._free[target] & self._free[:, None]
        nxt = torch.where(valid, target, cell[:, None])
        self._next_cell = nxt  # [L, A] flat target cell (the cell itself when invalid)
        self._valid = valid  # [L, A]
        self._starts = torch.tensor([r * W + c for r, c in self.layout.starts], device=dev)  # [n]
        self._map_plane = self._free.float()  # [L] 1 = free, 0 = obstacle (the paper's convention)
        self._size_bonus = float(max(H, W))

    @property
    def map_plane(self) -> torch.Tensor:
        """The map plane ``[H * W]`` of every observation (1 free, 0 obstacle): it never changes."""
        return self._map_plane

    def _make_specs(self) -> None:
        S, n, C, H, W, A = self.batch_size[0], self.n_uavs, self.n_planes, self.height, self.width, self.n_actions
        dev = self.device
        agents = {
            "observation": Unbounded((S, n, C, H, W), dtype=torch.float32, device=dev),
            "position": Unbounded((S, n, 2), dtype=torch.int64, device=dev),
            "action_mask": Binary(n=A, shape=(S, n, A), dtype=torch.bool, device=dev),
            "acted": Binary(n=n, shape=(S, n), dtype=torch.bool, device=dev),
            "completes": Binary(n=n, shape=(S, n), dtype=torch.bool, device=dev),
        }
        if self.frontier_mask:
            agents["frontier_mask"] = Binary(n=A, shape=(S, n, A), dtype=torch.bool, device=dev)
        if self.solo_observation:
            agents["solo_observation"] = Unbounded((S, n, C, H, W), dtype=torch.float32, device=dev)
        self.observation_spec = Composite(
            agents=Composite(agents, shape=(S, n)),
            visited=Binary(n=W, shape=(S, H, W), dtype=torch.bool, device=dev),
            total_actions=Unbounded((S, 1), dtype=torch.int64, device=dev),
            cycles=Unbounded((S, 1), dtype=torch.int64, device=dev),
            invalid_actions=Unbounded((S, 1), dtype=torch.int64, device=dev),
            coverage=Unbounded((S, 1), dtype=torch.float32, device=dev),
            shape=(S,),
        )
        self.action_spec = Composite(
            agents=Composite(action=Categorical(A, shape=(S, n), dtype=torch.int64, device=dev), shape=(S, n)),
            shape=(S,),
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((S, n, 1), dtype=torch.float32, device=dev), shape=(S, n)),
            shape=(S,),
        )
        self.done_spec = Composite(
            done=Categorical(2, shape=(S, 1), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(S, 1), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(S, 1), dtype=torch.bool, device=dev),
            shape=(S,),
        )

    def _allocate_state(self) -> None:
        S, n, L, dev = self.batch_size[0], self.n_uavs, self.n_cells, self.device
        self._pos = self._starts.expand(S, n).clone()  # [S, n] flat cell of each UAV
        self._visited = torch.zeros(S, L, dtype=torch.bool, device=dev)  # [S, L] free cells visited
        self._covered = torch.zeros(S, dtype=torch.long, device=dev)  # [S] count of visited free cells
        self._marked = torch.zeros(S, dtype=torch.bool, device=dev)  # [S] obstacles shown as visited
        self._pos_plane = torch.zeros(S, L, dtype=torch.bool, device=dev)  # [S, L] positions plane
        self._revisits = torch.zeros(S, n, dtype=torch.long, device=dev)  # [S, n] never reset
        self._cycles = torch.zeros(S, dtype=torch.long, device=dev)
        self._total = torch.zeros(S, dtype=torch.long, device=dev)
        self._invalid = torch.zeros(S, dtype=torch.long, device=dev)
        self._active = torch.ones(S, dtype=torch.bool, device=dev)  # [S] coverage not complete yet
        self._acted = torch.zeros(S, n, dtype=torch.bool, device=dev)
        self._completes = torch.zeros(S, n, dtype=torch.bool, device=dev)
        self._reward = torch.zeros(S, n, dtype=torch.float32, device=dev)
        self._solo = torch.zeros(S, n, self.n_planes, L, dtype=torch.float32, device=dev)
        self._trail = self._pos_plane.clone()  # [S, L] OR of the UAVs' own-move planes
        self._turn = 0
        self._reset_rows(torch.ones(S, dtype=torch.bool, device=dev))
        self._take_snapshot()

    # ------------------------------------------------------------------ state
    def _visited_plane(self, visited: torch.Tensor, marked: torch.Tensor) -> torch.Tensor:
        if not self.mark_obstacles:
            return visited
        return visited | (~self._free & marked[:, None])

    def _unvisited_count(self, plane: torch.Tensor) -> torch.Tensor:
        if self.mark_obstacles:
            return self.n_cells - plane.sum(-1)
        return self.n_free - plane.sum(-1)

    def _scatter_positions(self, pos: torch.Tensor) -> torch.Tensor:
        plane = torch.zeros(pos.shape[0], self.n_cells, dtype=torch.bool, device=self.device)
        return plane.scatter_(1, pos, True)

    def _reset_rows(self, rows: torch.Tensor) -> None:
        S, n = self.batch_size[0], self.n_uavs
        r = rows[:, None]
        self._pos = torch.where(r, self._starts.expand(S, n), self._pos)
        start_plane = self._scatter_positions(self._starts.expand(S, n))
        self._visited = torch.where(r, start_plane, self._visited)
        self._covered = torch.where(rows, start_plane.sum(-1), self._covered)
        self._pos_plane = torch.where(r, start_plane, self._pos_plane)
        zero = torch.zeros((), dtype=torch.long, device=self.device)
        self._marked = self._marked & ~rows
        self._cycles = torch.where(rows, zero, self._cycles)
        self._total = torch.where(rows, zero, self._total)
        self._invalid = torch.where(rows, zero, self._invalid)
        self._active = self._active | rows
        self._acted = self._acted & ~r
        self._completes = self._completes & ~r
        self._reward = self._reward.masked_fill(r, 0.0)

    def _take_snapshot(self) -> None:
        self._snap_plane = self._visited_plane(self._visited, self._marked)  # [S, L]
        self._snap_unvisited = self._unvisited_count(self._snap_plane).clamp_min(1)  # [S]
        self._snap_pos_plane = self._pos_plane.clone()  # [S, L]
        self._snap_pos = self._pos.clone()  # [S, n]

    # ------------------------------------------------------------------ checkpoints
    _STATE = (
        "_pos",
        "_visited",
        "_covered",
        "_marked",
        "_pos_plane",
        "_revisits",
        "_cycles",
        "_total",
        "_invalid",
        "_active",
        "_acted",
        "_completes",
        "_reward",
        "_solo",
        "_trail",
        "_snap_plane",
        "_snap_unvisited",
        "_snap_pos_plane",
        "_snap_pos",
    )

    def get_state(self) -> dict:
        """Every tensor of the replicas' dynamic state (revisit counts included), to resume from."""
        return {"turn": self._turn, **{name: getattr(self, name).clone() for name in self._STATE}}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state`'s output; shapes must match this environment's."""
        for name in self._STATE:
            value, mine = state[name], getattr(self, name)
            if value.shape != mine.shape or value.dtype != mine.dtype:
                raise UavswarmError(
                    f"checkpoint does not match this environment: {name} is {tuple(value.shape)}, "
                    f"expected {tuple(mine.shape)}"
                )
            setattr(self, name, value.to(mine.device).clone())
        self._turn = int(state["turn"])

    # ------------------------------------------------------------------ dynamics
    def _act(self, i: int, action: torch.Tensor) -> None:
        """Apply UAV ``i``'s action ``[S]`` against the current snapshot."""
        if self.sequential:
            self._take_snapshot()
        active = self._active
        cur = self._pos[:, i]
        target = self._next_cell[cur, action]  # [S]
        ok = self._valid[cur, action]
        seen = self._snap_plane.gather(1, target[:, None]).squeeze(1)
        new = active & ok & ~seen
        revisit = active & ok & seen
        invalid = active & ~ok
        self._revisits[:, i] += revisit
        moved = active & ok
        newly = moved & ~self._visited.gather(1, target[:, None]).squeeze(1)
        if self.reward_kind == "paper":
            reward = torch.where(new, self.new_cell_reward * (1.0 + self._size_bonus / self._snap_unvisited), 0.0)
            reward = torch.where(revisit, self.revisit_reward - self._revisits[:, i] / self.n_cells, reward)
            reward = torch.where(invalid, self.invalid_reward, reward)
        else:
            reward = torch.where(active, -self.step_cost, 0.0) + torch.where(newly, self.coverage_bonus, 0.0)
        self._reward[:, i] = reward
        self._visited.scatter_(1, target[:, None], moved[:, None] | self._visited.gather(1, target[:, None]))
        self._covered += newly
        self._pos[:, i] = torch.where(moved, target, cur)
        self._total += active
        self._invalid += invalid
        self._acted[:, i] = active
        completes = active & (self._covered == self.n_free)
        self._completes[:, i] = completes
        self._active = active & ~completes
        solo_pos = self._solo_position_plane(i, moved)
        if self.solo_observation:
            solo_visited = self._snap_plane.clone()
            solo_visited.scatter_(1, target[:, None], moved[:, None] | solo_visited.gather(1, target[:, None]))
            own = self._scatter_positions(self._pos[:, i : i + 1]) if self.own_position_plane else None
            self._solo[:, i] = self._planes(solo_visited, solo_pos, own)
        if self.position_trail:
            self._trail = solo_pos if i == 0 or self.sequential else self._trail | solo_pos
        if self.sequential:
            self._pos_plane = self._trail if self.position_trail else self._scatter_positions(self._pos)

    def _solo_position_plane(self, i: int, moved: torch.Tensor) -> torch.Tensor:
        """The snapshot's positions plane with only UAV ``i``'s move applied ``[S, L]``."""
        plane = self._snap_pos_plane.clone()
        old = self._snap_pos[:, i : i + 1]
        plane.scatter_(1, old, plane.gather(1, old) & ~moved[:, None])
        new = self._pos[:, i : i + 1]
        plane.scatter_(1, new, plane.gather(1, new) | moved[:, None])
        return plane

    def _end_cycle(self) -> None:
        if not self.sequential:
            self._pos_plane = self._trail if self.position_trail else self._scatter_positions(self._pos)
        self._marked = torch.ones_like(self._marked)
        self._cycles += 1

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get(("agents", "action"))  # [S, n]
        n = self.n_uavs
        bad = (actions < 0) | (actions >= self.n_actions)
        if bad.any():  # a negative code would index the move table from its end
            row, uav = bad.nonzero()[0].tolist()
            raise UavswarmError(
                f"UAV {uav} of replica {row}, cycle {int(self._cycles[row])}: action {int(actions[row, uav])} "
                f"is not a move (0 north, 1 east, 2 south, 3 west{', 4 hover' if self.n_actions == 5 else ''})"
            )
        if self.per_uav_steps:
            if self._turn == 0:
                self._begin_cycle()
            self._act(self._turn, actions[:, self._turn])
            self._turn = (self._turn + 1) % n
            cycle_over = self._turn == 0
        else:
            self._begin_cycle()
            for i in range(n):
                self._act(i, actions[:, i])
            cycle_over = True
        if cycle_over:
            self._end_cycle()
            terminated = ~self._active
            truncated = (self._cycles >= self.max_cycles) & ~terminated
        else:
            terminated = torch.zeros_like(self._active)
            truncated = terminated
        out = self._observe(snapshot=not cycle_over and not self.sequential)
        out.set(("agents", "reward"), self._reward.unsqueeze(-1).clone())
        out.set("terminated", terminated[:, None])
        out.set("truncated", truncated[:, None])
        out.set("done", (terminated | truncated)[:, None])
        return out

    def _begin_cycle(self) -> None:
        self._take_snapshot()
        self._acted = torch.zeros_like(self._acted)
        self._completes = torch.zeros_like(self._completes)
        self._reward = torch.zeros_like(self._reward)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        S = self.batch_size[0]
        rows = None if tensordict is None else tensordict.get("_reset", None)
        if rows is None:
            rows = torch.ones(S, dtype=torch.bool, device=self.device)
            self._turn = 0
        else:
            rows = rows.reshape(S)
            if self._turn != 0 and rows.any():
                raise UavswarmError("a per-UAV-step environment can only be reset at a cycle boundary")
        self._reset_rows(rows)
        self._take_snapshot()
        out = self._observe(snapshot=False)
        false = torch.zeros(S, 1, dtype=torch.bool, device=self.device)
        out.set("terminated", false)
        out.set("truncated", false.clone())
        out.set("done", false.clone())
        return out

    def _set_seed(self, seed: int | None) -> None:
        # The dynamics are deterministic: seeds only drive the policies' exploration.
        self._seed = seed

    # ------------------------------------------------------------------ observation
    def _planes(self, visited: torch.Tensor, positions: torch.Tensor, own: torch.Tensor | None) -> torch.Tensor:
        """Stack planes of ``[S, L]`` into ``[S, C, L]`` floats: map, visited, positions(, own)."""
        S = visited.shape[0]
        planes = [self._map_plane.expand(S, self.n_cells), visited.float(), positions.float()]
        if own is not None:
            planes.append(own.float())
        return torch.stack(planes, dim=1)

    def _observe(self, snapshot: bool) -> TensorDictBase:
        S, n, L, H, W = self.batch_size[0], self.n_uavs, self.n_cells, self.height, self.width
        if snapshot:
            visited, pos_plane, pos = self._snap_plane, self._snap_pos_plane, self._snap_pos
        else:
            visited = self._visited_plane(self._visited, self._marked)
            pos_plane, pos = self._pos_plane, self._pos
        shared = self._planes(visited, pos_plane, None)  # [S, 3, L]
        if self.own_position_plane:
            own = torch.zeros(S, n, 1, L, device=self.device)
            own.scatter_(3, pos[:, :, None, None], 1.0)
            obs = torch.cat([shared[:, None].expand(S, n, 3, L), own], dim=2)
        else:
            obs = shared[:, None].expand(S, n, 3, L).contiguous()
        agents = {
            "observation": obs.view(S, n, self.n_planes, H, W),
            "position": torch.stack([pos // W, pos % W], dim=-1),
            "action_mask": self._valid[pos],
            "acted": self._acted.clone(),
            "completes": self._completes.clone(),
        }
        if self.frontier_mask:
            unvisited = ~self._visited.gather(1, self._next_cell[pos].reshape(S, -1)).reshape(S, n, -1)
            agents["frontier_mask"] = self._valid[pos] & unvisited
        if self.solo_observation:
            agents["solo_observation"] = self._solo.view(S, n, self.n_planes, H, W).clone()
        return TensorDict(
            {
                "agents": TensorDict(agents, batch_size=(S, n), device=self.device),
                "visited": self._visited.view(S, H, W).clone(),
                "total_actions": self._total[:, None].clone(),
                "cycles": self._cycles[:, None].clone(),
                "invalid_actions": self._invalid[:, None].clone(),
                "coverage": (self._covered.float() / self.n_free)[:, None],
            },
            batch_size=(S,),
            device=self.device,
        )
