"""The generalist's Q-network: a small CNN over the acting UAV's window, any map, any swarm.

Input: the ``[B, C, K, K]`` window and ``[B, S]`` scalars of :mod:`uavswarm.task.turns`;
output: ``[B, 4]`` Q-values of the four moves. The window has the same size on every map, so the
weights of :class:`WindowQNet` do not depend on the map's size or the number of UAVs; what lies
beyond the window reaches the network through the distance planes. :class:`LocalQNets` holds one
such network per UAV of one swarm (fine-tuning's ``tune_mode=local``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import nn
from torch.nn import functional

from uavswarm.task.turns import N_MOVES, N_PLANES, N_SCALARS

Scorer = Callable[[torch.Tensor, torch.Tensor, "torch.Tensor | None"], torch.Tensor]


def q_values(weights: tuple[torch.Tensor, ...], observation: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
    """:class:`WindowQNet`'s forward pass with its ``weights`` (:meth:`WindowQNet.weights`).

    The layers' functional forms, the same operations as calling the modules (the ReLUs in
    place, on fresh outputs), at about half the per-call cost: the Python around the kernels is
    most of a one-window forward pass (each action of a plan's greedy flight)."""
    w1, b1, w2, b2, w3, b3, l1, c1, l2, c2 = weights
    lead = observation.shape[:-3]
    x = observation if observation.dim() == 4 else observation.reshape(-1, *observation.shape[-3:])
    x = functional.conv2d(x, w1, b1, padding=1).relu_()
    x = functional.conv2d(x, w2, b2, padding=1).relu_()
    x = functional.conv2d(x, w3, b3, stride=2).relu_().flatten(1)
    x = torch.cat([x, scalars if scalars.dim() == 2 else scalars.reshape(-1, scalars.shape[-1])], dim=-1)
    q = functional.linear(functional.linear(x, l1, c1).relu_(), l2, c2)
    return q if len(lead) == 1 else q.reshape(*lead, N_MOVES)


class WindowQNet(nn.Module):
    """Two 3x3 convolutions, a strided one, then an MLP with the scalars.

    Args:
        radius: the window's half-width ``r`` (window ``2r + 1``).
        channels: convolution channels.
        hidden: width of the MLP's hidden layer.
    """

    per_uav = False  # one set of weights for every UAV: forward ignores which UAV acts

    def __init__(self, radius: int, channels: int, hidden: int):
        super().__init__()
        self.radius, self.channels, self.hidden = radius, channels, hidden
        k = 2 * radius + 1
        self.conv = nn.Sequential(
            nn.Conv2d(N_PLANES, channels, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3, stride=2),
            nn.ReLU(),
            nn.Flatten(),
        )
        flat = channels * ((k - 3) // 2 + 1) ** 2
        self.head = nn.Sequential(nn.Linear(flat + N_SCALARS, hidden), nn.ReLU(), nn.Linear(hidden, N_MOVES))
        # the weighted layers, for forward (a plain tuple: not registered twice in the state dict)
        self.layers = (self.conv[0], self.conv[2], self.conv[4], self.head[0], self.head[2])

    def forward(
        self, observation: torch.Tensor, scalars: torch.Tensor, uav: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Q-values ``[..., 4]``; ``uav`` (which UAV acts) is ignored: every UAV shares these weights."""
        return q_values(self.weights(), observation, scalars)

    def weights(self) -> tuple[torch.Tensor, ...]:
        """The layers' weights and biases, in :func:`q_values`'s order."""
        return tuple(t for layer in self.layers for t in (layer.weight, layer.bias))

    def frozen(self) -> Scorer:
        """:meth:`forward` with the weights read now, for many calls while they stay as they are
        (a flight): reading them through the modules is a third of a one-window call."""
        weights = self.weights()
        return lambda observation, scalars, uav=None: q_values(weights, observation, scalars)

    def settings(self) -> dict:
        """The constructor's arguments, saved beside the weights."""
        return {"radius": self.radius, "channels": self.channels, "hidden": self.hidden}


class LocalQNets(nn.Module):
    """One :class:`WindowQNet` per UAV: the paper's local mode, for fine-tuning on one map.

    Row ``i`` of a batch is scored by the network of UAV ``uav[i]``. :meth:`from_shared` makes
    every UAV's network a copy of the generalist, so before any update it flies as the generalist.

    Args:
        uavs: the number of UAVs (networks).
        radius, channels, hidden: as :class:`WindowQNet`'s.
    """

    per_uav = True  # forward needs the acting UAV of every row

    def __init__(self, uavs: int, radius: int, channels: int, hidden: int):
        super().__init__()
        self.uavs, self.radius = uavs, radius
        self.nets = nn.ModuleList(WindowQNet(radius, channels, hidden) for _ in range(uavs))

    @classmethod
    def from_shared(cls, shared: WindowQNet, uavs: int) -> LocalQNets:
        """``uavs`` copies of ``shared``'s weights."""
        local = cls(uavs, **shared.settings()).to(next(shared.parameters()).device)
        for net in local.nets:
            net.load_state_dict(shared.state_dict())
        return local

    def forward(
        self, observation: torch.Tensor, scalars: torch.Tensor, uav: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Q-values ``[B, 4]`` of a batch ``[B, ...]``, each row by its UAV's network."""
        return self._score(self.nets, observation, scalars, uav)

    def frozen(self) -> Scorer:
        """:meth:`forward` with every UAV's weights read now (see :meth:`WindowQNet.frozen`)."""
        scorers = [net.frozen() for net in self.nets]
        return lambda observation, scalars, uav=None: self._score(scorers, observation, scalars, uav)

    def _score(
        self, scorers: Sequence[Scorer], observation: torch.Tensor, scalars: torch.Tensor, uav: torch.Tensor | None
    ) -> torch.Tensor:
        if uav is None:
            raise ValueError("LocalQNets scores a batch only with the acting UAV of every row")
        uav = uav.reshape(-1)
        if uav.numel() == 0 or int(uav.min()) < 0 or int(uav.max()) >= self.uavs:
            raise ValueError(f"acting UAVs must lie in 0..{self.uavs - 1}, got {uav.tolist()}")
        first = int(uav[0])
        if bool((uav == first).all()):  # one UAV's moves (as every flight asks)
            return scorers[first](observation, scalars, None)
        q = observation.new_empty(uav.numel(), N_MOVES)
        for u in uav.unique().tolist():
            rows = uav == u
            q[rows] = scorers[u](observation[rows], scalars[rows], None)
        return q

    def settings(self) -> dict:
        """The constructor's arguments, saved beside the weights."""
        return {"uavs": self.uavs, **self.nets[0].settings()}
