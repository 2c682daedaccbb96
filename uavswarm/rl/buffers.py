"""Replay memories: the last ``capacity`` transitions, first in first out, per (seed, memory).

Each (seed, memory) pair owns a TorchRL ``ReplayBuffer`` over a ``LazyTensorStorage``
with a ``RoundRobinWriter``. Seeds get separate buffers (rather than riding along in one) because
a seed writes only when its UAV acted: after coverage completes mid-cycle the later UAVs store
nothing, and one shared write pointer would put gaps into that seed's memory.

Memories are indexed by UAV in local mode and in the authors' global mode (one memory per UAV
feeding the shared network); the paper's text gives the global network one collective memory
(``collective=True``, departure 8), which receives every UAV's transitions in order.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer, RoundRobinWriter

from uavswarm.seeding import MEMORY_SAMPLING, derive_seed


def make_fifo(
    capacity: int, device: str | torch.device = "cpu", generator: torch.Generator | None = None
) -> ReplayBuffer:
    """A FIFO memory of ``capacity`` transitions (``generator`` drives its sampling)."""
    return ReplayBuffer(
        storage=LazyTensorStorage(capacity, device=device), writer=RoundRobinWriter(), generator=generator
    )


class SwarmMemories:
    """FIFO memories for ``n_seeds`` runs of ``n_uavs`` UAVs.

    A transition is stored as one flat float row ``[obs | next obs | action | reward | terminal]``:
    a plain-tensor storage writes in microseconds, a nested TensorDict in a millisecond, and the
    memory is written after every single UAV action.

    Args:
        seeds: the run seeds (each memory samples from its own stream).
        n_uavs: UAVs per run.
        capacity: transitions kept per memory.
        obs_shape: shape of one observation (``(C, H, W)``).
        collective: one memory per seed for all UAVs instead of one per UAV.
    """

    def __init__(
        self,
        seeds: list[int],
        n_uavs: int,
        capacity: int,
        obs_shape,
        collective: bool = False,
        device="cpu",
    ):
        self.n_seeds, self.n_uavs, self.capacity = len(seeds), n_uavs, capacity
        self.obs_shape = torch.Size(obs_shape)
        self.obs_size = self.obs_shape.numel()
        self.collective = collective
        self.device = device
        n_memories = 1 if collective else n_uavs
        self.buffers = [
            [
                make_fifo(capacity, device, torch.Generator().manual_seed(derive_seed(s, MEMORY_SAMPLING, m)))
                for m in range(n_memories)
            ]
            for s in seeds
        ]

    def memory_of(self, uav: int) -> int:
        """Index of the memory that receives (and trains on) ``uav``'s transitions."""
        return 0 if self.collective else uav

    def add(self, uav: int, transitions: TensorDictBase, rows: torch.Tensor) -> None:
        """Store ``transitions`` ``[S]`` of ``uav`` for the seeds in ``rows`` ``[S]`` bool.

        ``transitions`` holds ``observation``, ``action`` and ``("next", "observation" |
        "reward" | "terminated")``.
        """
        parts = [
            transitions["observation"].flatten(1),
            transitions["next", "observation"].flatten(1),
            transitions["action"].float()[:, None],
            transitions["next", "reward"].reshape(-1, 1),
            transitions["next", "terminated"].float().reshape(-1, 1),
        ]
        flat = torch.cat(parts, dim=1)  # [S, width]
        m = self.memory_of(uav)
        for s in rows.nonzero().flatten().tolist():
            self.buffers[s][m].add(flat[s])

    def sizes(self, uav: int) -> list[int]:
        m = self.memory_of(uav)
        return [len(self.buffers[s][m]) for s in range(self.n_seeds)]

    @property
    def width(self) -> int:
        return 2 * self.obs_size + 3

    def batch(self, uav: int) -> tuple[TensorDict, torch.Tensor]:
        """The whole memory that trains after ``uav``'s action, for every seed.

        Returns ``(data [S, capacity], mask [S, capacity])``; a memory not yet full is padded
        and its padding masked out. The training loss is a mean over the whole memory, so the
        order of the entries does not matter.
        """
        m = self.memory_of(uav)
        rows = torch.zeros(self.n_seeds, self.capacity, self.width, device=self.device)
        mask = torch.zeros(self.n_seeds, self.capacity, dtype=torch.bool, device=self.device)
        for s in range(self.n_seeds):
            buf = self.buffers[s][m]
            count = len(buf)
            if count:
                rows[s, :count] = buf[:]
                mask[s, :count] = True
        return self._unflatten(rows), mask

    def _unflatten(self, rows: torch.Tensor) -> TensorDict:
        S, K, n = rows.shape[0], rows.shape[1], self.obs_size
        terminal = rows[..., 2 * n + 2 : 2 * n + 3].bool()
        data = TensorDict(
            {
                "observation": rows[..., :n].reshape(S, K, *self.obs_shape),
                "action": rows[..., 2 * n].long(),
                "next": {
                    "observation": rows[..., n : 2 * n].reshape(S, K, *self.obs_shape),
                    "reward": rows[..., 2 * n + 1 : 2 * n + 2],
                    "terminated": terminal,
                    "done": terminal.clone(),
                },
            },
            batch_size=(S, K),
        )
        return data
