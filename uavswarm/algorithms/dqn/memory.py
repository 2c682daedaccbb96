"""The DQN's replay memories: whole episodes go in once they end, each transition with its return.

Transitions of a running episode wait in a per-environment table; when the episode ends they
are written to the FIFO memory of their seed (global mode: one memory per seed, fed by every
UAV in cycle order) or of their seed and UAV (local mode), each with ``return_bound``: the
discounted return that followed it when the episode covered the map. The environment is
deterministic, so that return is achieved by some policy and bounds ``Q*(s, a)`` from below
(the lower bound of optimality tightening, He et al. 2017, and of self-imitation learning);
after a truncated episode the bound is ``-inf``, as the flight that would have followed is unknown.

Each seed also keeps its best covering episode (the fewest total actions so far), whose moves
the network is taught to prefer (self-imitation, :class:`uavswarm.algorithms.dqn.algorithm.DQNLearner`).

Every memory is a TorchRL ``ReplayBuffer`` over a ``LazyTensorStorage`` with a
``RoundRobinWriter`` (:func:`uavswarm.rl.buffers.make_fifos`), sampled from its own stream, so no
seed depends on the others; a transition is one flat float row of :attr:`EpisodeMemories.layout`.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from uavswarm.rl.buffers import (
    RowLayout,
    check_fifos_state,
    check_generator_state,
    check_grid,
    check_keys,
    check_rows,
    check_tensor,
    fifos_state,
    load_fifos_state,
    make_fifos,
    mismatch,
)
from uavswarm.seeding import BEST_EPISODE_SAMPLING, derive_seed

NO_BOUND = float("-inf")


class EpisodeMemories:
    """Memories of ``len(seeds)`` runs with ``envs_per_seed`` environments each.

    Args:
        seeds: the run seeds (row ``b`` of the environment belongs to seed ``b // envs_per_seed``).
        n_uavs: UAVs per environment.
        envs_per_seed: environments per seed.
        capacity: transitions kept per memory.
        obs_shape: shape of one observation ``(C, H, W)``.
        n_actions: size of the action set (the action masks are stored).
        max_cycles: the longest episode.
        gamma: discount of the returns.
        collective: one memory per seed for all UAVs (global mode) instead of one per UAV.
        team_reward: every UAV's reward is the sum of all UAVs' rewards of its cycle.
        n_steps: transitions span up to this many of the UAV's steps (n-step returns: the
            discounted rewards of the span, the state after it, ``steps_to_next_obs``).
        device: where the memories live.
    """

    def __init__(
        self,
        seeds: list[int],
        n_uavs: int,
        envs_per_seed: int,
        capacity: int,
        obs_shape,
        n_actions: int,
        max_cycles: int,
        gamma: float,
        collective: bool,
        team_reward: bool = False,
        n_steps: int = 1,
        device="cpu",
    ):
        self.n_seeds, self.n_uavs, self.envs_per_seed = len(seeds), n_uavs, envs_per_seed
        self.capacity = capacity
        self.obs_shape = torch.Size(obs_shape)
        self.n_actions, self.gamma, self.collective, self.team_reward = n_actions, gamma, collective, team_reward
        self.n_steps = n_steps
        self.layout = RowLayout(
            observation=self.obs_shape,
            next_observation=self.obs_shape,
            action=(),
            reward=(1,),
            terminated=(1,),
            return_bound=(1,),
            action_mask=(n_actions,),
            next_action_mask=(n_actions,),
            uav=(),
            steps_to_next_obs=(1,),
        )
        self.width = self.layout.width
        rows = self.n_seeds * envs_per_seed
        self.pending = torch.zeros(rows, max_cycles, n_uavs, self.width, device=device)
        self.acted = torch.zeros(rows, max_cycles, n_uavs, dtype=torch.bool, device=device)
        self.length = torch.zeros(rows, dtype=torch.long, device=device)
        self.n_memories = 1 if collective else n_uavs
        self.best_total: list[int | None] = [None] * self.n_seeds  # total actions of each seed's best covering episode
        self.best: list[list[torch.Tensor | None]] = [[None] * self.n_memories for _ in seeds]  # its rows per memory
        self.best_generators = [torch.Generator().manual_seed(derive_seed(s, BEST_EPISODE_SAMPLING)) for s in seeds]
        self.buffers, self.generators = make_fifos(seeds, self.n_memories, capacity, device)

    def write(self, data: TensorDict) -> None:
        """Keep one cycle of every environment (``data`` ``[B]`` as a collector yields it).

        Each acting UAV's transition goes to the state after the cycle; a cycle that completes
        coverage is terminal for every UAV that acted in it.
        """
        nxt = data["next"]
        acted = nxt["agents", "acted"]  # [B, n]
        reward = nxt["agents", "reward"][..., 0] * acted
        if self.team_reward:
            reward = reward.sum(1, keepdim=True).expand_as(reward)
        B, n = acted.shape
        flat = self.layout.encode(
            observation=data["agents", "observation"],
            next_observation=nxt["agents", "observation"],
            action=data["agents", "action"],
            reward=reward[..., None],
            terminated=nxt["terminated"].expand(B, n)[..., None],
            return_bound=torch.full((B, n, 1), NO_BOUND, device=reward.device),
            action_mask=data["agents", "action_mask"],
            next_action_mask=nxt["agents", "action_mask"],
            uav=torch.arange(n, device=reward.device).expand(B, n),
            steps_to_next_obs=torch.ones(B, n, 1, device=reward.device),
        )
        rows = torch.arange(B, device=flat.device)
        cycle = data["cycles"].reshape(B)
        self.pending[rows, cycle] = flat
        self.acted[rows, cycle] = acted
        self.length = torch.maximum(self.length, cycle + 1)

    def close(self, ended: torch.Tensor, covered: torch.Tensor) -> None:
        """Move the episodes of the rows in ``ended`` ``[B]`` into their memories."""
        for b in ended.nonzero().flatten().tolist():
            T = int(self.length[b])
            episode, acted = self.pending[b, :T], self.acted[b, :T]  # [T, n, width], [T, n]
            if bool(covered[b]):
                f = self.layout.decode(episode)
                f["return_bound"][..., 0] = discounted_returns(f["reward"][..., 0], acted, self.gamma)
            if self.n_steps > 1:
                episode = torch.stack([self._spans(episode[:, i], acted[:, i]) for i in range(self.n_uavs)], dim=1)
            s = b // self.envs_per_seed
            if self.collective:  # every UAV's transitions in cycle order
                per_memory = [episode[acted]]
            else:
                per_memory = [episode[:, i][acted[:, i]] for i in range(self.n_uavs)]
            for m, rows in enumerate(per_memory):
                if len(rows):  # a UAV that never acted (the others covered the map first) brings none
                    self.buffers[s][m].extend(rows)
            total = int(acted.sum())
            if bool(covered[b]) and (self.best_total[s] is None or total < self.best_total[s]):
                self.best_total[s] = total
                self.best[s] = [rows.clone() for rows in per_memory]
            self.length[b] = 0  # the next episode rewrites cycles 0.. before they are read

    def _spans(self, steps: torch.Tensor, acted: torch.Tensor) -> torch.Tensor:
        """One UAV's transitions ``[T, width]`` (it acts in cycles ``0..k-1``) as n-step spans."""
        k = int(acted.sum())
        out = steps.clone()
        if k == 0:
            return out
        before, after = self.layout.decode(steps), self.layout.decode(out)  # views: writes go to ``out``
        reward = before["reward"][:k, 0]
        t = torch.arange(k, device=steps.device)
        total = torch.zeros_like(reward)
        for j in range(self.n_steps):
            inside = t + j < k
            total += torch.where(inside, self.gamma**j * reward[(t + j).clamp(max=k - 1)], 0.0)
        last = (t + self.n_steps - 1).clamp(max=k - 1)  # the span's last step
        after["next_observation"][:k] = before["next_observation"][last]  # the state after the span
        after["reward"][:k, 0] = total
        after["terminated"][:k] = before["terminated"][last]  # terminal when the span reaches coverage
        after["next_action_mask"][:k] = before["next_action_mask"][last]
        after["steps_to_next_obs"][:k, 0] = (last - t + 1).float()
        return out

    def smallest(self) -> int:
        """The fewest transitions any memory holds."""
        return min(len(buf) for per_seed in self.buffers for buf in per_seed)

    def sample(self, batch_size: int) -> TensorDict:
        """``batch_size`` transitions from every memory, ``[R, batch_size]`` in network-row order
        (seed ``s``'s memory ``m`` is row ``s * memories + m``)."""
        rows = torch.stack([buf.sample(batch_size) for per_seed in self.buffers for buf in per_seed])
        return self.unflatten(rows)

    def sample_best(self, batch_size: int) -> tuple[TensorDict, torch.Tensor]:
        """``batch_size`` transitions of each memory's share of its seed's best covering episode
        ``[R, batch_size]`` (network-row order) and which rows have one ``[R]``."""
        rows, have = [], []
        for s, per_seed in enumerate(self.best):
            for best in per_seed:
                if best is None or len(best) == 0:
                    rows.append(torch.zeros(batch_size, self.width, device=self.pending.device))
                    have.append(False)
                else:
                    pick = torch.randint(len(best), (batch_size,), generator=self.best_generators[s])
                    rows.append(best[pick.to(best.device)])
                    have.append(True)
        return self.unflatten(torch.stack(rows)), torch.tensor(have, device=self.pending.device)

    def unflatten(self, rows: torch.Tensor) -> TensorDict:
        """Flat rows ``[R, K, width]`` as the tensordict ``DQNLoss`` reads."""
        f = self.layout.decode(rows)
        terminal = f["terminated"].bool()
        uav = f["uav"].long()
        return TensorDict(
            {
                "observation": f["observation"],
                "uav": uav,
                "steps_to_next_obs": f["steps_to_next_obs"],
                "action": f["action"].long(),
                "return_bound": f["return_bound"],
                "action_mask": f["action_mask"].bool(),
                "next": {
                    "observation": f["next_observation"],
                    "uav": uav.clone(),
                    "reward": f["reward"],
                    "terminated": terminal,
                    "done": terminal.clone(),
                    "action_mask": f["next_action_mask"].bool(),
                },
            },
            batch_size=rows.shape[:2],
        )

    def state_dict(self) -> dict:
        """A snapshot of everything the memories do next depends on; ``torch.load(weights_only=True)``
        reads it back. ``"fifos"``: per ``[seed][memory]``, see :func:`uavswarm.rl.buffers.fifos_state`;
        the running episodes ``"pending"``, ``"acted"``, ``"length"``; each seed's best covering
        episode ``"best_total"``, ``"best"`` (its rows per memory, or None) and ``"best_generators"``."""
        return {
            "fifos": fifos_state(self.buffers, self.generators, self.width),
            "pending": self.pending.clone(),
            "acted": self.acted.clone(),
            "length": self.length.clone(),
            "best_total": list(self.best_total),
            "best": [[None if rows is None else rows.clone() for rows in per_seed] for per_seed in self.best],
            "best_generators": [g.get_state() for g in self.best_generators],
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output; raises :class:`UavswarmError` (and changes nothing)
        when it was saved by memories of another shape (seeds, environments, UAVs, capacity,
        observation, actions or episode length)."""
        self._check_state(state)
        load_fifos_state(self.buffers, self.generators, state["fifos"])
        self.pending.copy_(state["pending"])
        self.acted.copy_(state["acted"])
        self.length.copy_(state["length"])
        self.best_total = list(state["best_total"])
        device = self.pending.device
        self.best = [
            [None if rows is None else rows.to(device, copy=True) for rows in per_seed] for per_seed in state["best"]
        ]
        for g, saved in zip(self.best_generators, state["best_generators"]):
            g.set_state(saved)

    def _check_state(self, state) -> None:
        """Raise :class:`UavswarmError` unless ``state`` fits these memories."""
        check_keys(
            "episode memory state",
            state,
            ["fifos", "pending", "acted", "length", "best_total", "best", "best_generators"],
        )
        check_fifos_state(state["fifos"], self.n_seeds, self.n_memories, self.capacity, self.width)
        check_tensor("pending episodes", state["pending"], self.pending.shape, self.pending.dtype)
        check_tensor("pending actions", state["acted"], self.acted.shape, self.acted.dtype)
        check_tensor("pending lengths", state["length"], self.length.shape, self.length.dtype)
        totals = state["best_total"]
        if (
            not isinstance(totals, list)
            or len(totals) != self.n_seeds
            or not all(t is None or isinstance(t, int) for t in totals)
        ):
            raise mismatch("best episode totals", totals, f"one int or None per seed ({self.n_seeds})")
        check_grid("best episodes", state["best"], self.n_seeds, self.n_memories)
        for per_seed in state["best"]:
            for rows in per_seed:
                if rows is not None:
                    check_rows("best episode", rows, self.width)
        generators = state["best_generators"]
        if not isinstance(generators, list) or len(generators) != self.n_seeds:
            raise mismatch("best episode generators", type(generators).__name__, f"one per seed ({self.n_seeds})")
        for saved in generators:
            check_generator_state("best episode generator", saved)


def discounted_returns(reward: torch.Tensor, acted: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G[t, i] = sum_k gamma^k reward[t + k, i]`` over the cycles UAV ``i`` acted in ``[T, n]``."""
    out = torch.zeros_like(reward)
    running = torch.zeros_like(reward[0])
    for t in range(reward.shape[0] - 1, -1, -1):
        running = torch.where(acted[t], reward[t] + gamma * running, running)
        out[t] = running
    return out
