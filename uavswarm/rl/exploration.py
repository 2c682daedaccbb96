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

from uavswarm.errors import UavswarmError
from uavswarm.rl.checkpoint import generator_states, set_generator_states
from uavswarm.seeding import EXPLORATION, derive_seed


class PerSeedEGreedy(EGreedyModule):
    """Replace each UAV's greedy action, with probability epsilon of its seed, by a uniform one.

    Random actions are uniform over all ``n_actions`` (invalid ones included, as in the paper),
    or with ``masked=True`` uniform over the moves that ``("agents", "action_mask")`` allows.

    Args:
        seeds: the run seeds.
        n_actions: size of the action set.
        epsilon, decay, floor: initial epsilon, per-episode factor, lower bound.
        masked: draw random actions among the valid moves only.
        action_key: where the greedy action is read and the final action written.
        envs_per_seed: environments per seed; batch row ``b`` belongs to seed ``b // envs_per_seed``
            and has its own epsilon, the seed's stream serving all its rows.
        prefer_key: with ``masked``, random actions are drawn among the moves this mask allows
            (e.g. ``("agents", "frontier_mask")``) wherever it allows any.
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
        envs_per_seed: int = 1,
        prefer_key=None,
    ):
        mask_key = ("agents", "action_mask") if masked else None
        super().__init__(
            spec=None, eps_init=float(epsilon), eps_end=0.0, action_key=action_key, action_mask_key=mask_key
        )
        self.masked = masked
        self.n_actions = n_actions
        self.decay, self.floor = float(decay), float(floor)
        self.envs_per_seed = envs_per_seed
        self.prefer_key = prefer_key
        rows = len(seeds) * envs_per_seed
        self.register_buffer("eps", torch.full((rows,), float(epsilon), dtype=torch.float64))  # [S * E]
        self.generators = [torch.Generator().manual_seed(derive_seed(s, EXPLORATION)) for s in seeds]

    def end_episode(self, rows: torch.Tensor) -> None:
        """Decay the epsilon of the rows whose episode just ended (``rows`` ``[S * E]`` bool)."""
        decayed = torch.clamp(self.eps * self.decay, min=self.floor)
        self.eps.copy_(torch.where(rows.to(self.eps.device), decayed, self.eps))

    def set_epsilon(self, value: float | torch.Tensor) -> None:
        """Set the epsilon of every row (one value, or one per row ``[S * E]``)."""
        self.eps.copy_(torch.as_tensor(value, dtype=self.eps.dtype).expand_as(self.eps))

    def checkpoint_state(self) -> dict:
        """Epsilons and random streams, to continue exactly (see :mod:`uavswarm.rl.checkpoint`)."""
        return {"eps": self.eps.detach().cpu().clone(), "streams": generator_states(self.generators)}

    def load_checkpoint_state(self, state: dict) -> None:
        if state["eps"].shape != self.eps.shape:
            raise UavswarmError(
                f"checkpoint does not match this run: {state['eps'].shape[0]} exploring rows, "
                f"expected {self.eps.shape[0]}"
            )
        self.eps.copy_(state["eps"])
        set_generator_states(self.generators, state["streams"])

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        action = tensordict.get(self.action_key)  # [S * E, n]
        n, A, k = action.shape[1], self.n_actions, self.envs_per_seed * action.shape[1]
        # The same draws per seed and step whatever the batch: a seed's stream is its own.
        explore = torch.stack([torch.rand(k, generator=g) for g in self.generators]).reshape(-1, n)
        if self.masked:
            scores = torch.stack([torch.rand(k, A, generator=g) for g in self.generators]).reshape(-1, n, A)
            mask = tensordict.get(self.action_mask_key)
            if self.prefer_key is not None:
                prefer = tensordict.get(self.prefer_key)
                mask = torch.where(prefer.any(-1, keepdim=True), prefer, mask)
            random_action = scores.to(action.device).masked_fill(~mask, -1.0).argmax(-1)  # uniform over allowed moves
        else:
            random_action = torch.stack([torch.randint(A, (k,), generator=g) for g in self.generators]).reshape(-1, n)
            random_action = random_action.to(action.device)
        explore = explore.to(action.device) < self.eps[:, None]
        tensordict.set(self.action_key, torch.where(explore, random_action, action))
        return tensordict
