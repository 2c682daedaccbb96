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
``RoundRobinWriter``, sampled from its own stream, so no seed depends on the others.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from uavswarm.rl.buffers import make_fifo
from uavswarm.seeding import BEST_EPISODE_SAMPLING, MEMORY_SAMPLING, derive_seed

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
        self.obs_shape = torch.Size(obs_shape)
        self.obs_size = self.obs_shape.numel()
        self.n_actions, self.gamma, self.collective, self.team_reward = n_actions, gamma, collective, team_reward
        self.n_steps = n_steps
        # obs | next obs | action reward terminal bound | mask | next mask | uav steps
        self.width = 2 * self.obs_size + 6 + 2 * n_actions
        rows = self.n_seeds * envs_per_seed
        self.pending = torch.zeros(rows, max_cycles, n_uavs, self.width, device=device)
        self.acted = torch.zeros(rows, max_cycles, n_uavs, dtype=torch.bool, device=device)
        self.length = torch.zeros(rows, dtype=torch.long, device=device)
        n_memories = 1 if collective else n_uavs
        self.best_total = [None] * self.n_seeds  # total actions of each seed's best covering episode
        self.best: list[list[torch.Tensor | None]] = [[None] * n_memories for _ in seeds]  # its rows per memory
        self.best_generators = [torch.Generator().manual_seed(derive_seed(s, BEST_EPISODE_SAMPLING)) for s in seeds]
        self.buffers = [
            [
                make_fifo(capacity, device, torch.Generator().manual_seed(derive_seed(s, MEMORY_SAMPLING, m)))
                for m in range(n_memories)
            ]
            for s in seeds
        ]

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
        terminal = nxt["terminated"].float().expand(B, n)
        flat = torch.cat(
            [
                data["agents", "observation"].reshape(B, n, -1),
                nxt["agents", "observation"].reshape(B, n, -1),
                data["agents", "action"].float()[..., None],
                reward[..., None],
                terminal[..., None],
                torch.full((B, n, 1), NO_BOUND, device=reward.device),
                data["agents", "action_mask"].float(),
                nxt["agents", "action_mask"].float(),
                torch.arange(n, device=reward.device, dtype=torch.float32).expand(B, n)[..., None],
                torch.ones(B, n, 1, device=reward.device),
            ],
            dim=-1,
        )
        rows = torch.arange(B, device=flat.device)
        cycle = data["cycles"].reshape(B)
        self.pending[rows, cycle] = flat
        self.acted[rows, cycle] = acted
        self.length = torch.maximum(self.length, cycle + 1)

    def close(self, ended: torch.Tensor, covered: torch.Tensor) -> None:
        """Move the episodes of the rows in ``ended`` ``[B]`` into their memories."""
        col = 2 * self.obs_size + 3  # the bound's column
        reward_col = 2 * self.obs_size + 1
        for b in ended.nonzero().flatten().tolist():
            T = int(self.length[b])
            episode, acted = self.pending[b, :T], self.acted[b, :T]  # [T, n, width], [T, n]
            if bool(covered[b]):
                episode[..., col] = discounted_returns(episode[..., reward_col], acted, self.gamma)
            if self.n_steps > 1:
                episode = torch.stack([self._spans(episode[:, i], acted[:, i]) for i in range(self.n_uavs)], dim=1)
            s = b // self.envs_per_seed
            if self.collective:  # every UAV's transitions in cycle order
                per_memory = [episode[acted]]
            else:
                per_memory = [episode[:, i][acted[:, i]] for i in range(self.n_uavs)]
            for m, rows in enumerate(per_memory):
                self.buffers[s][m].extend(rows)
            total = int(acted.sum())
            if bool(covered[b]) and (self.best_total[s] is None or total < self.best_total[s]):
                self.best_total[s] = total
                self.best[s] = [rows.clone() for rows in per_memory]
            self.length[b] = 0  # the next episode rewrites cycles 0.. before they are read

    def _spans(self, steps: torch.Tensor, acted: torch.Tensor) -> torch.Tensor:
        """One UAV's transitions ``[T, width]`` (it acts in cycles ``0..k-1``) as n-step spans."""
        o, A = self.obs_size, self.n_actions
        k = int(acted.sum())
        out = steps.clone()
        if k == 0:
            return out
        reward = steps[:k, 2 * o + 1]
        t = torch.arange(k, device=steps.device)
        total = torch.zeros_like(reward)
        for j in range(self.n_steps):
            inside = t + j < k
            total += torch.where(inside, self.gamma**j * reward[(t + j).clamp(max=k - 1)], 0.0)
        last = (t + self.n_steps - 1).clamp(max=k - 1)  # the span's last step
        out[:k, o : 2 * o] = steps[last, o : 2 * o]  # the state after the span
        out[:k, 2 * o + 1] = total
        out[:k, 2 * o + 2] = steps[last, 2 * o + 2]  # terminal when the span reaches coverage
        out[:k, 2 * o + 4 + A : 2 * o + 4 + 2 * A] = steps[last, 2 * o + 4 + A : 2 * o + 4 + 2 * A]
        out[:k, -1] = (last - t + 1).float()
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
        R, K, o, A = rows.shape[0], rows.shape[1], self.obs_size, self.n_actions
        terminal = rows[..., 2 * o + 2 : 2 * o + 3].bool()
        uav = rows[..., -2].long()
        return TensorDict(
            {
                "observation": rows[..., :o].reshape(R, K, *self.obs_shape),
                "uav": uav,
                "steps_to_next_obs": rows[..., -1:],
                "action": rows[..., 2 * o].long(),
                "return_bound": rows[..., 2 * o + 3 : 2 * o + 4],
                "action_mask": rows[..., 2 * o + 4 : 2 * o + 4 + A].bool(),
                "next": {
                    "observation": rows[..., o : 2 * o].reshape(R, K, *self.obs_shape),
                    "uav": uav.clone(),
                    "reward": rows[..., 2 * o + 1 : 2 * o + 2],
                    "terminated": terminal,
                    "done": terminal.clone(),
                    "action_mask": rows[..., 2 * o + 4 + A : 2 * o + 4 + 2 * A].bool(),
                },
            },
            batch_size=(R, K),
        )


def discounted_returns(reward: torch.Tensor, acted: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G[t, i] = sum_k gamma^k reward[t + k, i]`` over the cycles UAV ``i`` acted in ``[T, n]``."""
    out = torch.zeros_like(reward)
    running = torch.zeros_like(reward[0])
    for t in range(reward.shape[0] - 1, -1, -1):
        running = torch.where(acted[t], reward[t] + gamma * running, running)
        out[t] = running
    return out
