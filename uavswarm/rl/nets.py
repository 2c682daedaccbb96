"""Q-networks with independent weights per seed (and per UAV in local mode), in one module.

Every seed is an independent run, so each weight tensor carries a leading row dimension (seed x
network) and is applied with a batched matmul ``[R, B, in] @ [R, in, out]``: local mode updates
the networks of all UAVs of all seeds in one call.
"""

from __future__ import annotations

import itertools
import math
import pickle
from collections.abc import Sequence

import torch
from torch import nn

from uavswarm.errors import UavswarmError
from uavswarm.rl.checkpoint import generator_states, set_generator_states
from uavswarm.seeding import NETWORK_INIT, derive_seed

ACTIVATIONS = {"relu": torch.relu, "linear": lambda x: x, "tanh": torch.tanh}


class SeedBatchedMLP(nn.Module):
    """A dense network ``in -> hidden... -> out`` with separate weights for every (seed, net) row.

    Row ``r = s * nets_per_seed + m`` holds network ``m`` of seed ``s``: local mode has one
    network per UAV, global mode one per seed. Each row initialises from its own random stream,
    so a seed's weights do not depend on which other seeds share the batch.

    Args:
        seeds: the run seeds.
        sizes: layer widths, input first (e.g. ``[243, 1013, 4]``).
        hidden_activation: ``relu``, ``linear`` or ``tanh`` between layers.
        output: ``softmax`` (the authors' output layer, switch ``output``) or ``linear``.
        nets_per_seed: networks per seed.
    """

    def __init__(
        self,
        seeds: Sequence[int],
        sizes: Sequence[int],
        hidden_activation: str = "relu",
        output: str = "linear",
        nets_per_seed: int = 1,
    ):
        super().__init__()
        self.seeds = list(seeds)
        self.sizes = list(sizes)
        self.nets_per_seed = nets_per_seed
        self.activation_name = hidden_activation
        self.hidden_activation = ACTIVATIONS[hidden_activation]
        self.softmax_output = output == "softmax"
        R = len(self.seeds) * nets_per_seed
        self.weights = nn.ParameterList(
            nn.Parameter(torch.empty(R, a, b)) for a, b in zip(self.sizes[:-1], self.sizes[1:])
        )  # each [R, in, out]
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(R, 1, b)) for b in self.sizes[1:])  # [R, 1, out]
        self.generators = [
            torch.Generator().manual_seed(derive_seed(s, NETWORK_INIT, m))
            for s in self.seeds
            for m in range(nets_per_seed)
        ]
        self.reinitialise(torch.ones(R, dtype=torch.bool))

    @property
    def rows(self) -> int:
        return len(self.generators)

    @torch.no_grad()
    def reinitialise(self, rows: torch.Tensor) -> None:
        """Keras defaults for the rows in ``rows`` ``[R]``: Glorot-uniform weights, zero biases."""
        for r in rows.nonzero().flatten().tolist():
            for w, b in zip(self.weights, self.biases):
                fan_in, fan_out = w.shape[1:]
                limit = math.sqrt(6.0 / (fan_in + fan_out))
                sample = torch.rand(fan_in, fan_out, generator=self.generators[r]) * (2 * limit) - limit
                w[r].copy_(sample.to(w.device))
                b[r].zero_()

    def checkpoint_state(self) -> dict:
        """Weights and the initialisation streams (the paper's global network is created afresh
        each episode), to continue exactly."""
        parameters = {k: v.detach().cpu().clone() for k, v in self.state_dict().items()}
        return {"parameters": parameters, "streams": generator_states(self.generators)}

    def load_checkpoint_state(self, state: dict) -> None:
        for key, value in self.state_dict().items():
            saved = state["parameters"].get(key)
            if saved is None or saved.shape != value.shape:
                got = "nothing" if saved is None else tuple(saved.shape)
                raise UavswarmError(
                    f"checkpoint does not match this run: network {key} is {got}, expected {tuple(value.shape)}"
                )
        self.load_state_dict(state["parameters"])
        set_generator_states(self.generators, state["streams"])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` ``[R, ..., in]`` -> ``[R, ..., out]``."""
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


class EgocentricView(nn.Module):
    """Observations re-centred on the observing UAV: ``[..., C, H, W]`` -> ``[..., (C-1) * (2H-1) * (2W-1)]``.

    The last plane marks the observing UAV; the other planes are shifted so that it sits at the
    centre of a ``(2H-1) x (2W-1)`` window (which holds the whole map from any cell), the outside
    reading 0 (no free cell, nothing visited, no UAV). Directions to unvisited cells then become
    the same input features wherever the UAV is, which a dense network learns far more easily.

    Args:
        height, width: the map's size.
    """

    def __init__(self, height: int, width: int):
        super().__init__()
        self.height, self.width = height, width
        H, W = height, width
        r = torch.arange(H)[:, None, None, None] + torch.arange(2 * H - 1)[None, None, :, None] - (H - 1)
        c = torch.arange(W)[None, :, None, None] + torch.arange(2 * W - 1)[None, None, None, :] - (W - 1)
        inside = (r >= 0) & (r < H) & (c >= 0) & (c < W)  # [H, W, 2H-1, 2W-1]
        index = torch.where(inside, r * W + c, H * W)  # H * W: the outside cell
        # a plain tensor, not a buffer: TorchRL's target-network copies would otherwise blend it
        self.index = index.reshape(H * W, -1)  # [cell, window]

    def out_features(self, planes: int) -> int:
        return (planes - 1) * (2 * self.height - 1) * (2 * self.width - 1)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        lead, C = observation.shape[:-3], observation.shape[-3]
        flat = observation.reshape(-1, C, self.height * self.width)
        own = flat[:, -1].argmax(-1)  # [N] the observing UAV's cell
        padded = torch.cat([flat[:, :-1], flat.new_zeros(flat.shape[0], C - 1, 1)], dim=-1)
        if self.index.device != observation.device:
            self.index = self.index.to(observation.device)
        window = self.index[own][:, None, :].expand(-1, C - 1, -1)
        return padded.gather(2, window).reshape(*lead, -1)


class SwarmQNetwork(nn.Module):
    """Q-values for every UAV: ``[B, n, C, H, W]`` observations -> ``[B, n, A]``.

    ``B = S * envs_per_seed`` environment rows, row ``b`` belonging to seed ``b // envs_per_seed``
    (the DQN runs several environments per seed; the paper's learners one).
    Global mode (``mlp.nets_per_seed == 1``): every UAV of a seed uses that seed's network.
    Local mode (``nets_per_seed == n``): UAV ``i`` of seed ``s`` uses row ``s * n + i``.
    """

    def __init__(
        self,
        mlp: SeedBatchedMLP,
        n_uavs: int,
        envs_per_seed: int = 1,
        view: EgocentricView | None = None,
        identity: bool = False,
    ):
        super().__init__()
        if mlp.nets_per_seed not in (1, n_uavs):
            raise ValueError(f"need 1 or {n_uavs} networks per seed, got {mlp.nets_per_seed}")
        self.mlp = mlp
        self.n_uavs = n_uavs
        self.envs_per_seed = envs_per_seed
        self.view = view
        self.identity = identity

    def features(self, observation: torch.Tensor, uav: torch.Tensor) -> torch.Tensor:
        """The network inputs of observations ``[..., C, H, W]`` of UAVs ``uav`` ``[...]``: flattened
        or the egocentric view, then (with ``identity``) the one-hot UAV index, without which a
        shared network gives UAVs on the same cell the same action for ever."""
        x = self.view(observation) if self.view is not None else observation.flatten(start_dim=-3)
        if self.identity:
            x = torch.cat([x, nn.functional.one_hot(uav, self.n_uavs).to(x.dtype)], dim=-1)
        return x

    @property
    def local(self) -> bool:
        return self.mlp.nets_per_seed > 1

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        B, n = observation.shape[:2]
        E = self.envs_per_seed
        S = B // E
        uav = torch.arange(n, device=observation.device).expand(B, n)
        x = self.features(observation, uav).reshape(S, E, n, -1)
        if self.local:  # rows s * n + i, the seed's environments along the batch
            q = self.mlp(x.transpose(1, 2).reshape(S * n, E, -1))
            return q.reshape(S, n, E, -1).transpose(1, 2).reshape(B, n, -1)
        return self.mlp(x.reshape(S, E * n, -1)).reshape(B, n, -1)


def save_swarm(qnet: SwarmQNetwork, path) -> None:
    """Save the swarm's networks with what :func:`load_swarm` needs to rebuild them."""
    mlp = qnet.mlp
    torch.save(
        {
            "n_uavs": qnet.n_uavs,
            "nets_per_seed": mlp.nets_per_seed,
            "seeds": mlp.seeds,
            "sizes": mlp.sizes,
            "hidden_activation": mlp.activation_name,
            "output": "softmax" if mlp.softmax_output else "linear",
            "view": [qnet.view.height, qnet.view.width] if qnet.view is not None else None,
            "identity": qnet.identity,
            "state_dict": {k: v.cpu() for k, v in qnet.state_dict().items()},
        },
        path,
    )


def load_swarm(path) -> tuple[SwarmQNetwork, dict]:
    """Rebuild the networks saved by :func:`save_swarm`; returns ``(network, metadata)``.

    Read with ``weights_only=True`` (a crafted file runs no code), and the declared layer sizes
    are checked against the saved tensors before anything is allocated from them."""
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
        seeds, sizes, per_seed = saved["seeds"], saved["sizes"], saved["nets_per_seed"]
        state = saved["state_dict"]
        rows = len(seeds) * per_seed
        expected = {}
        for k, (a, b) in enumerate(itertools.pairwise(sizes)):
            expected[f"mlp.weights.{k}"] = (rows, a, b)
            expected[f"mlp.biases.{k}"] = (rows, 1, b)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, KeyError, TypeError) as error:
        raise UavswarmError(f"{path}: not a networks file of uavswarm ({type(error).__name__})") from None
    found = {k: tuple(v.shape) for k, v in state.items() if torch.is_tensor(v)}
    if found != expected:
        raise UavswarmError(f"{path}: its tensors do not match the layer sizes it declares ({sizes})")
    mlp = SeedBatchedMLP(seeds, sizes, saved["hidden_activation"], saved["output"], per_seed)
    view = EgocentricView(*saved["view"]) if saved.get("view") else None
    qnet = SwarmQNetwork(mlp, saved["n_uavs"], view=view, identity=saved.get("identity", False))
    qnet.load_state_dict(state)
    return qnet, {k: v for k, v in saved.items() if k != "state_dict"}
