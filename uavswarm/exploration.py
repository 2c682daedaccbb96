"""Epsilon-greedy exploration with one epsilon and one random stream per seed.

TorchRL's ``EGreedyModule`` anneals one epsilon linearly with frames; the paper multiplies each
run's epsilon by a decay after every episode (with a floor), and runs must not share random
numbers, so this subclass keeps an epsilon per seed and draws from per-seed generators.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import EGreedyModule

from uavswarm.nets import derive_seed


class PerSeedEGreedy(EGreedyModule):
    """Replace each UAV's greedy action, with probability epsilon of its seed, by a uniform one.

    Random actions are uniform over all ``n_actions`` (invalid ones included, as in the paper),
    or with ``masked=True`` uniform over the moves that ``("agents", "action_mask")`` allows.

    Args:
        seeds: the run seeds, one per batch row.
        n_actions: size of the action set.
        epsilon, decay, floor: initial epsilon, per-episode factor, lower bound.
        masked: draw random actions among the valid moves only.
        action_key: where the greedy action is read and the final action written.
    """

    def __init__(
        self,
        seeds: Sequence[int],
        n_actions: int,
        epsilon: float,
        decay: float,
        floor: float,
        masked: bool = False,
        action_key=("agents", "action"),
    ):
        mask_key = ("agents", "action_mask") if masked else None
        super().__init__(
            spec=None, eps_init=float(epsilon), eps_end=0.0, action_key=action_key, action_mask_key=mask_key
        )
        self.masked = masked
        self.n_actions = n_actions
        self.decay, self.floor = float(decay), float(floor)
        self.register_buffer("eps", torch.full((len(seeds),), float(epsilon), dtype=torch.float64))  # [S]
        self.generators = [torch.Generator().manual_seed(derive_seed(s, 2)) for s in seeds]

    def end_episode(self, rows: torch.Tensor) -> None:
        """Decay the epsilon of the seeds whose episode just ended (``rows`` ``[S]`` bool)."""
        decayed = torch.clamp(self.eps * self.decay, min=self.floor)
        self.eps.copy_(torch.where(rows.to(self.eps.device), decayed, self.eps))

    def set_epsilon(self, value: float) -> None:
        """Set every seed's epsilon (schedules driven by the training loop)."""
        self.eps.fill_(value)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        action = tensordict.get(self.action_key)  # [S, n]
        n, A = action.shape[1], self.n_actions
        # The same draws per seed and step whatever the batch: a seed's stream is its own.
        explore = torch.stack([torch.rand(n, generator=g) for g in self.generators]).to(action.device)
        if self.masked:
            scores = torch.stack([torch.rand(n, A, generator=g) for g in self.generators]).to(action.device)
            mask = tensordict.get(self.action_mask_key)
            random_action = scores.masked_fill(~mask, -1.0).argmax(-1)  # uniform over the allowed moves
        else:
            random_action = torch.stack([torch.randint(A, (n,), generator=g) for g in self.generators])
            random_action = random_action.to(action.device)
        tensordict.set(self.action_key, torch.where(explore < self.eps[:, None], random_action, action))
        return tensordict
