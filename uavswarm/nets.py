"""Q-networks with independent weights per seed, in one module each.

Every seed is an independent run, so each weight tensor carries a leading seed dimension and
is applied with a batched matmul: ``[S, B, in] @ [S, in, out]``. One :class:`SeedBatchedMLP` is
one network per seed; local mode has one per UAV, global mode one shared
(:class:`SwarmQNetwork` routes each UAV's observation to its network).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

ACTIVATIONS = {"relu": torch.relu, "linear": lambda x: x, "tanh": torch.tanh}


def derive_seed(seed: int, *tags: int) -> int:
    """A seed for the random stream ``(seed, *tags)``; independent of which other seeds run."""
    return int(np.random.SeedSequence([seed, *tags]).generate_state(1)[0])


class SeedBatchedMLP(nn.Module):
    """A dense network ``in -> hidden... -> out`` with separate weights for each of ``S`` seeds.

    Args:
        seeds: the run seeds, one weight set each; seed ``s`` initialises from its own stream.
        sizes: layer widths, input first (e.g. ``[243, 1013, 4]``).
        hidden_activation: ``relu``, ``linear`` or ``tanh`` between layers.
        output: ``softmax`` (the authors' output layer, departure 2) or ``linear``.
        stream: a tag that separates this network's initialisation stream from others'.
    """

    def __init__(
        self,
        seeds: Sequence[int],
        sizes: Sequence[int],
        hidden_activation: str = "relu",
        output: str = "linear",
        stream: int = 0,
    ):
        super().__init__()
        self.seeds = list(seeds)
        self.sizes = list(sizes)
        self.hidden_activation = ACTIVATIONS[hidden_activation]
        self.softmax_output = output == "softmax"
        S = len(self.seeds)
        self.weights = nn.ParameterList(
            nn.Parameter(torch.empty(S, a, b)) for a, b in zip(self.sizes[:-1], self.sizes[1:])
        )  # each [S, in, out]
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(S, 1, b)) for b in self.sizes[1:])  # [S, 1, out]
        self.generators = [torch.Generator().manual_seed(derive_seed(s, 1, stream)) for s in self.seeds]
        self.reinitialise(torch.ones(S, dtype=torch.bool))

    @torch.no_grad()
    def reinitialise(self, rows: torch.Tensor) -> None:
        """Keras defaults for the seeds in ``rows``: Glorot-uniform weights, zero biases.

        Each seed draws from its own generator, so its weights do not depend on the batch.
        """
        for s in rows.nonzero().flatten().tolist():
            for w, b in zip(self.weights, self.biases):
                fan_in, fan_out = w.shape[1:]
                limit = math.sqrt(6.0 / (fan_in + fan_out))
                sample = torch.rand(fan_in, fan_out, generator=self.generators[s]) * (2 * limit) - limit
                w[s].copy_(sample.to(w.device))
                b[s].zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` ``[S, ..., in]`` -> ``[S, ..., out]``."""
        lead = x.shape[:-1]
        h = x.reshape(x.shape[0], -1, x.shape[-1])
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if k < last:
                h = self.hidden_activation(h)
        if self.softmax_output:
            h = torch.softmax(h, dim=-1)
        return h.reshape(*lead, h.shape[-1])

    def multiply_adds(self, batch: int) -> int:
        """Multiply-adds of one forward pass of ``batch`` samples for one seed."""
        return batch * sum(a * b for a, b in zip(self.sizes[:-1], self.sizes[1:]))


class SwarmQNetwork(nn.Module):
    """Q-values for every UAV: ``[S, n, C, H, W]`` observations -> ``[S, n, A]``.

    ``nets`` holds one network (global mode: every UAV uses it) or one per UAV (local mode).
    """

    def __init__(self, nets: Sequence[SeedBatchedMLP], n_uavs: int):
        super().__init__()
        if len(nets) not in (1, n_uavs):
            raise ValueError(f"need 1 or {n_uavs} networks, got {len(nets)}")
        self.nets = nn.ModuleList(nets)
        self.n_uavs = n_uavs

    def net_of(self, uav: int) -> SeedBatchedMLP:
        return self.nets[0] if len(self.nets) == 1 else self.nets[uav]

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = observation.flatten(start_dim=2)  # [S, n, in]
        if len(self.nets) == 1:
            return self.nets[0](x)
        return torch.cat([net(x[:, i : i + 1]) for i, net in enumerate(self.nets)], dim=1)


def save_swarm(qnet: SwarmQNetwork, path, mode: str, n_uavs: int) -> None:
    """Save the swarm's networks with what :func:`load_swarm` needs to rebuild them."""
    first = qnet.nets[0]
    torch.save(
        {
            "mode": mode,
            "n_uavs": n_uavs,
            "seeds": first.seeds,
            "sizes": first.sizes,
            "hidden_activation": next(k for k, v in ACTIVATIONS.items() if v is first.hidden_activation),
            "output": "softmax" if first.softmax_output else "linear",
            "state_dict": {k: v.cpu() for k, v in qnet.state_dict().items()},
        },
        path,
    )


def load_swarm(path) -> tuple[SwarmQNetwork, dict]:
    """Rebuild the networks saved by :func:`save_swarm`; returns ``(network, metadata)``."""
    saved = torch.load(path, map_location="cpu", weights_only=True)
    n_nets = 1 if saved["mode"] == "global" else saved["n_uavs"]
    nets = [
        SeedBatchedMLP(saved["seeds"], saved["sizes"], saved["hidden_activation"], saved["output"], stream=m)
        for m in range(n_nets)
    ]
    qnet = SwarmQNetwork(nets, saved["n_uavs"])
    qnet.load_state_dict(saved["state_dict"])
    return qnet, {k: v for k, v in saved.items() if k != "state_dict"}
