"""The paper's learning update, as the authors' Keras code performs it.

After every single UAV action the network of that UAV (local) or the shared one (global) is
fitted on the whole memory: targets are the network's current outputs for the stored states,
with the taken action's entry replaced by the TD target, then ``epochs`` full-batch gradient
steps of Keras' MSE (a mean over the 4 outputs and the batch), targets held fixed meanwhile.

TorchRL's ``DQNLoss`` regresses only the taken action's value, so it cannot express this
full-vector regression; it is used here for what it does express, the textbook TD target
(``r + gamma * max_a Q(s', a)`` with the terminal case) through its TD(0) value estimator.
The authors' target ``r + gamma * argmax_a Q(s', a)`` (the action *index*, no terminal case,
departure 1) has no TorchRL counterpart and is computed directly.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, ValueEstimators

from uavswarm.config import Fidelity, ModelConfig
from uavswarm.nets import SeedBatchedMLP

MAP_PLANE = 0  # index of the map plane in the observation


def make_optimizer(net: SeedBatchedMLP, model: ModelConfig) -> torch.optim.Optimizer:
    """Keras' SGD (plain, no momentum) or RMSprop (``rho``, ``epsilon`` outside the root)."""
    if model.optimizer == "sgd":
        return torch.optim.SGD(net.parameters(), lr=model.lr)
    return torch.optim.RMSprop(net.parameters(), lr=model.lr, alpha=model.rmsprop_rho, eps=model.rmsprop_eps)


def make_textbook_target(net: SeedBatchedMLP, n_actions: int, gamma: float) -> DQNLoss:
    """A ``DQNLoss`` over flat keys whose value estimator gives the textbook TD(0) target."""
    flat_net = nn.Sequential(nn.Flatten(start_dim=2), net)  # [S, K, C, H, W] -> [S, K, A]
    actor = QValueActor(flat_net, in_keys=["observation"], spec=Categorical(n_actions), action_space="categorical")
    loss = DQNLoss(actor, delay_value=False, loss_function="l2", reduction="none")
    loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
    return loss


def step_rows(optimizer: torch.optim.Optimizer, rows: torch.Tensor) -> None:
    """``optimizer.step()`` for the seeds in ``rows`` only (the first dim of every parameter).

    Stateful optimizers (RMSprop) update their running averages even from a zero gradient, so
    the parameters and state of the other seeds are put back after the step.
    """
    if bool(rows.all()):
        optimizer.step()
        return
    keep = ~rows
    saved = []
    for group in optimizer.param_groups:
        for p in group["params"]:
            state = optimizer.state.get(p, {})
            tensors = {k: v[keep].clone() for k, v in state.items() if torch.is_tensor(v) and v.dim() > 0}
            saved.append((p, p.detach()[keep].clone(), tensors, bool(state)))
    optimizer.step()
    with torch.no_grad():
        for p, data, tensors, had_state in saved:
            p[keep] = data
            for k, v in optimizer.state.get(p, {}).items():
                if torch.is_tensor(v) and v.dim() > 0:
                    v[keep] = tensors[k] if had_state else 0.0


def forget_rows(optimizer: torch.optim.Optimizer, rows: torch.Tensor) -> None:
    """Reset the optimizer state of the seeds in ``rows`` (a network created afresh)."""
    with torch.no_grad():
        for state in optimizer.state.values():
            for v in state.values():
                if torch.is_tensor(v) and v.dim() > 0:
                    v[rows] = 0.0


class PaperLearner:
    """Fits the swarm's networks the way the authors' code does.

    Works on network rows (seed x network, see :class:`SeedBatchedMLP`): a batch ``[R, K]``
    holds the memory each row trains on.

    Args:
        mlp: the networks.
        model: the system's hyperparameters.
        fidelity: the departure switches (1, 2 and 3 act here).
        n_actions: size of the action set.
    """

    def __init__(self, mlp: SeedBatchedMLP, model: ModelConfig, fidelity: Fidelity, n_actions: int = 4):
        self.mlp = mlp
        self.model = model
        self.fidelity = fidelity
        self.optimizer = make_optimizer(mlp, model)
        self.textbook = make_textbook_target(mlp, n_actions, model.gamma) if fidelity.td_target == "max_value" else None

    @torch.no_grad()
    def targets(self, batch: TensorDictBase) -> torch.Tensor:
        """Full regression targets ``[R, K, A]``: current outputs, the taken action's replaced."""
        current = self.mlp(batch["observation"].flatten(start_dim=2))  # with the map plane
        if self.textbook is not None:
            td_target = self.textbook.value_estimator.value_estimate(batch.clone(False)).squeeze(-1)
        else:
            next_q = self.mlp(batch["next", "observation"].flatten(start_dim=2))
            td_target = batch["next", "reward"].squeeze(-1) + self.model.gamma * next_q.argmax(-1).float()
        return current.scatter(-1, batch["action"].unsqueeze(-1), td_target.unsqueeze(-1))

    def fit_inputs(self, batch: TensorDictBase) -> torch.Tensor:
        """Training inputs ``[R, K, in]``: with the map plane zeroed (departure 3) or as stored."""
        obs = batch["observation"]
        if self.fidelity.train_map_plane == "zeros":
            obs = obs.clone()
            obs[:, :, MAP_PLANE] = 0.0
        return obs.flatten(start_dim=2)

    def update(self, batch: TensorDictBase, mask: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """Fit on ``batch`` ``[R, K]`` (``mask`` marks real entries); only ``rows`` ``[R]`` change.

        Returns each row's loss, averaged over the epochs (Keras' ``history``), as ``[R]``.
        """
        targets = self.targets(batch)
        inputs = self.fit_inputs(batch)
        weight = (mask & rows[:, None]).float()
        count = weight.sum(-1).clamp_min(1.0)
        losses = []
        for _ in range(self.model.epochs):
            self.optimizer.zero_grad()
            per_row = keras_mse(self.mlp(inputs), targets, weight, count)
            per_row.sum().backward()
            step_rows(self.optimizer, rows)
            losses.append(per_row.detach())
        return torch.stack(losses).mean(0)

    def recreate(self, rows: torch.Tensor) -> None:
        """Create the networks in ``rows`` afresh (departure 6, global mode)."""
        self.mlp.reinitialise(rows)
        forget_rows(self.optimizer, rows)

    def multiply_adds(self, batch_size: int) -> int:
        """Multiply-adds of one update of one row on ``batch_size`` transitions.

        Two forward passes make the targets; each epoch is a forward pass and a backward pass
        (weight gradients of every layer, input gradients of all but the first).
        """
        layers = list(zip(self.mlp.sizes[:-1], self.mlp.sizes[1:]))
        forward = sum(a * b for a, b in layers)
        backward = forward + sum(a * b for a, b in layers[1:])
        return batch_size * (2 * forward + self.model.epochs * (forward + backward))


def keras_mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
    """Keras' ``mse``: mean over outputs and over the real samples, per seed ``[S]``."""
    per_sample = (pred - target).pow(2).mean(-1)  # [S, K]
    return (per_sample * weight).sum(-1) / count
