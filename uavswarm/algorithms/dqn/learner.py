"""The DQN's update (``model=dqn``): TorchRL's ``DQNLoss`` with a TD(0) value estimator
(``r + gamma * max_a Q'(s', a)``, nothing after coverage) whose target is raised to the return
that actually followed the transition when that is higher (``return_bound``), Double DQN,
Huber loss, a target network moved by TorchRL's ``SoftUpdate``, Adam, gradients clipped per
network, and DQfD's large-margin loss on each seed's best covering episode (self-imitation).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, SoftUpdate, ValueEstimators
from torchrl.objectives.value import TD0Estimator

from uavswarm.algorithms.dqn.config import DQNConfig
from uavswarm.rl.nets import SwarmQNetwork
from uavswarm.rl.parts import N_ACTIONS


class LowerBoundTD0(TD0Estimator):
    """TD(0) targets raised to ``return_bound`` where that is higher.

    TorchRL's estimators have no place for a known lower bound on ``Q*``; in a deterministic
    environment an observed return is one, and clipping the target from below with it carries
    a good flight's value back to its first action at once instead of one step per update.
    """

    def value_estimate(self, tensordict, *args, **kwargs):
        target = super().value_estimate(tensordict, *args, **kwargs)
        return torch.maximum(target, tensordict["return_bound"].to(target.dtype))


class DQNLearner:
    """DQN updates for every network row at once (rows = seeds, or seeds x UAVs in local mode).

    Args:
        qnet: the swarm's networks (their MLP trains; their input features are reused).
        model: the DQN's hyperparameters.
        n_actions: size of the action set.
    """

    def __init__(self, qnet: SwarmQNetwork, model: DQNConfig, n_actions: int = N_ACTIONS):
        self.mlp = qnet.mlp
        self.model = model
        self.row_network = RowQNetwork(qnet)
        actor = QValueActor(
            self.row_network,  # [R, B, C, H, W] -> [R, B, A]
            in_keys=["observation", "uav"],
            spec=Categorical(n_actions),
            action_space="categorical",
            action_mask_key="action_mask" if model.masked else None,
        )
        self.loss = DQNLoss(
            actor, loss_function=model.loss, delay_value=True, double_dqn=model.double, reduction="none"
        )
        if model.return_bound:
            estimator = LowerBoundTD0(gamma=model.gamma, value_network=self.loss.value_network)
            keys = self.loss.tensor_keys
            estimator.set_keys(value=keys.value, reward=keys.reward, done=keys.done, terminated=keys.terminated)
            self.loss.make_value_estimator(estimator)
        else:
            self.loss.make_value_estimator(ValueEstimators.TD0, gamma=model.gamma)
        self.target_updater = SoftUpdate(self.loss, tau=model.tau)
        self.optimizer = torch.optim.Adam(self.loss.parameters(), lr=model.lr, foreach=True)

    def update(self, batch: TensorDict, best: TensorDict | None = None, have: torch.Tensor | None = None):
        """One gradient step on ``batch`` ``[R, B]`` (and the margin loss on the best episodes'
        transitions ``best`` ``[R, K]`` of the rows in ``have``); returns each row's loss ``[R]``."""
        per_row = self.loss(batch)["loss"].mean(-1)  # mean over the batch, one loss per row
        if best is not None and self.model.imitation > 0:
            # rows without a best episode get an all-masked dummy batch whose margin is NaN: select,
            # not multiply, so that the reported loss stays finite (its gradient is 0 either way)
            margin = torch.where(have, self.margin_loss(best), 0.0)
            per_row = per_row + self.model.imitation * margin
        self.optimizer.zero_grad()
        per_row.sum().backward()  # rows do not share weights: each gets its own gradient
        clip_per_row(self.mlp.parameters(), self.model.grad_clip)
        self.optimizer.step()
        self.target_updater.step()
        return per_row.detach()

    def state_dict(self) -> dict:
        """Online and target networks (the loss module's parameters) and Adam's state."""
        loss = {k: v.detach().cpu().clone() for k, v in self.loss.state_dict().items()}
        return {"loss": loss, "optimizer": self.optimizer.state_dict(), "mlp": self.mlp.checkpoint_state()}

    def load_state_dict(self, state: dict) -> None:
        self.mlp.load_checkpoint_state(state["mlp"])
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])

    def margin_loss(self, best: TensorDict) -> torch.Tensor:
        """DQfD's large-margin loss per row ``[R]``: ``max_a (Q(s, a) + margin [a != a_E]) - Q(s, a_E)``
        for the moves ``a_E`` of the best episode. TorchRL has no such term; it makes the greedy
        policy fly the best flight found so far (self-imitation) while TD learning looks for better."""
        q = self.row_network(best["observation"], best["uav"])  # [R, K, A]
        if self.model.masked:
            q = q.masked_fill(~best["action_mask"], float("-inf"))
        taken = best["action"].unsqueeze(-1)
        margins = torch.full_like(q, self.model.margin).scatter(-1, taken, 0.0)
        return ((q + margins).max(-1).values - q.gather(-1, taken).squeeze(-1)).mean(-1)


class RowQNetwork(nn.Module):
    """The swarm's networks on memory batches ``[R, B]`` already in network-row order."""

    def __init__(self, qnet: SwarmQNetwork):
        super().__init__()
        self.features = qnet.features  # holds no parameters: the loss's parameter copies are the MLP's
        self.mlp = qnet.mlp

    def forward(self, observation: torch.Tensor, uav: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.features(observation, uav))


def clip_per_row(parameters, max_norm: float) -> None:
    """Clip each row's gradient norm on its own (a global clip would couple the seeds)."""
    grads = [p.grad for p in parameters if p.grad is not None]
    norms = torch.sqrt(sum(g.pow(2).flatten(1).sum(1) for g in grads))  # [R]
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
