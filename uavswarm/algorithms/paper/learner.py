"""The paper's learning update, as the authors' Keras code performs it.

After every single UAV action the network of that UAV (local) or the shared one (global) is
fitted on the whole memory: targets are the network's current outputs for the stored states,
with the taken action's entry replaced by the TD target, then ``epochs`` full-batch gradient
steps of Keras' MSE (a mean over the 4 outputs and the batch), targets held fixed meanwhile.

TorchRL's ``DQNLoss`` regresses only the taken action's value, so it cannot express this
full-vector regression; it is used here for what it does express, the textbook TD target
(``r + gamma * max_a Q(s', a)`` with the terminal case) through its TD(0) value estimator.
The authors' target ``r + gamma * argmax_a Q(s', a)`` (the action *index*, no terminal case,
switch ``td_target``) has no TorchRL counterpart and is computed directly.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, ValueEstimators

from uavswarm.algorithms.paper.config import Fidelity, PaperConfig
from uavswarm.rl.nets import SeedBatchedMLP


def make_optimizer(net: SeedBatchedMLP, model: PaperConfig) -> torch.optim.Optimizer | None:
    """Keras' RMSprop (``rho``, ``epsilon`` outside the root); ``None`` for Keras' SGD (plain, no
    momentum), which :class:`PaperLearner` applies itself."""
    if model.optimizer == "sgd":
        return None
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

    The fit's gradients are written out by hand (:meth:`_fit_gradients`), not taken from
    autograd: at these sizes (60 samples, one 1013-unit layer) autograd's bookkeeping costs as
    much as the matmuls, and the hand-written pass skips the work that is known to be zero or
    repeated. The first layer is split into the map plane's inputs and the rest: the map plane
    is the same in every observation (``map_plane``, the environment's obstacle map), so its
    part is one row per network; with switch ``train_map_plane`` it is zero in the fit, where its weights get
    no gradient; and the targets' forward pass on the stored states shares its product with
    the first epoch's.

    Args:
        mlp: the networks.
        model: the system's hyperparameters.
        fidelity: the departure switches (1, 2 and 3 act here).
        n_actions: size of the action set.
        map_plane: the map plane ``[H * W]`` of every observation; ``None`` reads it from each
            stored observation.
    """

    def __init__(
        self,
        mlp: SeedBatchedMLP,
        model: PaperConfig,
        fidelity: Fidelity,
        n_actions: int = 4,
        map_plane: torch.Tensor | None = None,
    ):
        self.mlp = mlp
        self.model = model
        self.fidelity = fidelity
        self.map_plane = map_plane
        self.optimizer = make_optimizer(mlp, model)
        self.textbook = make_textbook_target(mlp, n_actions, model.gamma) if fidelity.td_target == "max_value" else None
        self.d_activation = ACTIVATION_GRADIENTS[mlp.activation_name]

    def _split(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(map plane [R, 1 or K, H*W], the other planes [R, K, rest])`` of observations ``[R, K, C, H, W]``."""
        x = observation.flatten(start_dim=2)
        m = observation.shape[-2] * observation.shape[-1]
        maps = x[..., :m] if self.map_plane is None else self.map_plane.to(x).expand(x.shape[0], 1, m)
        return maps, x[..., m:]

    def _map_term(self, maps: torch.Tensor) -> torch.Tensor:
        """The first layer's bias plus the map plane's part ``[R, 1 or K, hidden]``."""
        w, m = self.mlp.weights[0], maps.shape[-1]
        return torch.baddbmm(self.mlp.biases[0], maps, w[:, :m])

    def _rest_product(self, rest: torch.Tensor) -> torch.Tensor:
        """The other planes' part of the first layer ``[R, K, hidden]``."""
        w = self.mlp.weights[0]
        return torch.bmm(rest, w[:, w.shape[1] - rest.shape[-1] :])

    def _after_first(self, z: torch.Tensor) -> list[torch.Tensor]:
        """The activations after the first layer's pre-activations ``z``: hidden ones, then the output."""
        mlp, out = self.mlp, []
        last = len(mlp.weights) - 1
        for k in range(1, last + 1):
            h = ACTIVATIONS_IN_PLACE[mlp.activation_name](z)  # z is not needed again
            out.append(h)
            # [R, out, in] @ [R, in, K], transposed back: for the 4-column output layer MKL is
            # twice as fast this way round
            z = torch.bmm(mlp.weights[k].transpose(1, 2), h.transpose(1, 2)).transpose(1, 2) + mlp.biases[k]
        out.append(torch.softmax(z, dim=-1) if mlp.softmax_output else z)
        return out

    @torch.no_grad()
    def targets(self, batch: TensorDictBase, rest_product: torch.Tensor | None = None) -> torch.Tensor:
        """Full regression targets ``[R, K, A]``: current outputs, the taken action's replaced.

        ``rest_product`` is the first layer's product of the stored states without the map plane,
        when already computed."""
        maps, rest = self._split(batch["observation"])
        if rest_product is None:
            rest_product = self._rest_product(rest)
        current = self._after_first(rest_product + self._map_term(maps))[-1]  # with the map plane
        if self.textbook is not None:
            td_target = self.textbook.value_estimator.value_estimate(batch.clone(False)).squeeze(-1)
        else:
            next_maps, next_rest = self._split(batch["next", "observation"])
            next_q = self._after_first(self._rest_product(next_rest) + self._map_term(next_maps))[-1]
            td_target = batch["next", "reward"].squeeze(-1) + self.model.gamma * next_q.argmax(-1).float()
        return current.scatter(-1, batch["action"].unsqueeze(-1), td_target.unsqueeze(-1))

    def update(self, batch: TensorDictBase, mask: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """Fit on ``batch`` ``[R, K]`` (``mask`` marks real entries); only ``rows`` ``[R]`` change.

        Returns each row's loss, averaged over the epochs (Keras' ``history``), as ``[R]``.
        """
        maps, rest = self._split(batch["observation"])
        train_map = self.fidelity.train_map_plane != "zeros"  # switch ``train_map_plane`` zeroes it in the fit
        weight = (mask & rows[:, None]).to(rest.dtype)
        count = weight.sum(-1).clamp_min(1.0)
        with torch.no_grad():
            product = self._rest_product(rest)
            targets = self.targets(batch, product)
            losses = []
            for epoch in range(self.model.epochs):
                if epoch:
                    product = self._rest_product(rest)  # the weights have changed
                bias = self._map_term(maps) if train_map else self.mlp.biases[0]
                losses.append(
                    self._fit_step(maps if train_map else None, rest, product.add_(bias), targets, weight, count, rows)
                )
        return torch.stack(losses).mean(0)

    def _fit_step(self, maps, rest, z, targets, weight, count, rows) -> torch.Tensor:
        """One epoch: Keras' MSE of the outputs from first-layer pre-activations ``z``
        ``[R, K, hidden]``, back-propagated by hand. ``maps`` is ``None`` where the map plane is
        zero in the fit (its weights get no gradient). Keras' SGD (``p -= lr * grad``, no state)
        is applied as each gradient is formed, inside the matmul that forms it; other optimizers
        get the gradients in ``.grad``, then step the ``rows`` only. (Under SGD the other rows do
        not move either: their samples weigh 0, so their gradients are exactly 0.) Returns the
        loss ``[R]``."""
        mlp = self.mlp
        acts = self._after_first(z)
        pred = acts[-1]
        loss = keras_mse(pred, targets, weight, count)
        grad = (pred - targets).mul_(((2.0 / pred.shape[-1]) * weight / count[:, None])[..., None])
        if mlp.softmax_output:
            grad = pred * (grad - (grad * pred).sum(-1, keepdim=True))
        for k in range(len(mlp.weights) - 1, 0, -1):
            h, w = acts[k - 1], mlp.weights[k]
            below = self.d_activation(torch.bmm(grad, w.transpose(1, 2)), h)  # before w changes
            self._descend(w, torch.bmm(grad.transpose(1, 2), h).transpose(1, 2))  # [R, in, out]
            self._descend(mlp.biases[k], grad.sum(1, keepdim=True))
            grad = below
        w = mlp.weights[0]
        total = grad.sum(1, keepdim=True)
        self._descend_product(w, slice(w.shape[1] - rest.shape[-1], None), rest.transpose(1, 2), grad)
        if maps is not None:
            m = slice(0, maps.shape[-1])
            # one map row for all samples: its gradient is that row times the summed gradient
            self._descend_product(w, m, maps.transpose(1, 2), total if maps.shape[1] == 1 else grad)
        self._descend(mlp.biases[0], total)
        if self.optimizer is not None:
            step_rows(self.optimizer, rows)
        return loss

    def _descend(self, p: torch.Tensor, grad: torch.Tensor) -> None:
        if self.optimizer is None:
            p.sub_(grad, alpha=self.model.lr)
        else:
            _grad_of(p).copy_(grad)

    def _descend_product(self, p: torch.Tensor, inputs: slice, a: torch.Tensor, b: torch.Tensor) -> None:
        """The step for ``p[:, inputs]`` with the gradient ``a @ b``."""
        if self.optimizer is None:
            p[:, inputs].baddbmm_(a, b, alpha=-self.model.lr)
        else:
            _grad_of(p)[:, inputs].baddbmm_(a, b, beta=0.0)

    def recreate(self, rows: torch.Tensor) -> None:
        """Create the networks in ``rows`` afresh (switch ``global_net_reset``, global mode)."""
        self.mlp.reinitialise(rows)
        if self.optimizer is not None:
            forget_rows(self.optimizer, rows)

    def state_dict(self) -> dict:
        """The networks with their streams and the optimizer's state (RMSprop's averages)."""
        return {
            "mlp": self.mlp.checkpoint_state(),
            "optimizer": self.optimizer.state_dict() if self.optimizer is not None else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.mlp.load_checkpoint_state(state["mlp"])
        if self.optimizer is not None:
            self.optimizer.load_state_dict(state["optimizer"])

    def multiply_adds(self, batch_size: int) -> int:
        """Multiply-adds of one update of one row on ``batch_size`` transitions, as a dense
        implementation performs it (the work the speed figures are measured against).

        Two forward passes make the targets; each epoch is a forward pass and a backward pass
        (weight gradients of every layer, input gradients of all but the first).
        """
        layers = list(zip(self.mlp.sizes[:-1], self.mlp.sizes[1:]))
        forward = sum(a * b for a, b in layers)
        backward = forward + sum(a * b for a, b in layers[1:])
        return batch_size * (2 * forward + self.model.epochs * (forward + backward))


def _grad_of(p: torch.Tensor) -> torch.Tensor:
    """``p.grad``, allocated (zero) on first use and then reused: parts never written stay zero."""
    if p.grad is None:
        p.grad = torch.zeros_like(p)
    return p.grad


ACTIVATIONS_IN_PLACE = {"relu": torch.relu_, "tanh": torch.tanh_, "linear": lambda z: z}

ACTIVATION_GRADIENTS = {
    # the gradient through the activation, from its output h
    "relu": lambda grad, h: torch.ops.aten.threshold_backward(grad, h, 0.0),  # far faster than a bool mask here
    "tanh": lambda grad, h: grad * (1 - h * h),
    "linear": lambda grad, h: grad,
}


def keras_mse(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
    """Keras' ``mse``: mean over outputs and over the real samples, per seed ``[S]``."""
    per_sample = (pred - target).pow(2).mean(-1)  # [S, K]
    return (per_sample * weight).sum(-1) / count
