"""The paper's update: both TD targets on hand-made batches, Keras' MSE, per-seed independence,
masked optimiser steps, and the learner-side fidelity switches (1, 2, 3, 6)."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from uavswarm.algorithms.paper.config import Fidelity, PaperConfig
from uavswarm.algorithms.paper.learner import PaperLearner, keras_mse, step_rows
from uavswarm.rl.nets import SeedBatchedMLP

C, H, W = 3, 2, 2
IN = C * H * W


def batch(S, K, seed=0, terminal=None):
    g = torch.Generator().manual_seed(seed)
    term = torch.zeros(S, K, 1, dtype=torch.bool) if terminal is None else terminal
    return TensorDict(
        {
            "observation": torch.rand(S, K, C, H, W, generator=g).round(),
            "action": torch.randint(4, (S, K), generator=g),
            "next": {
                "observation": torch.rand(S, K, C, H, W, generator=g).round(),
                "reward": torch.randn(S, K, 1, generator=g) * 30,
                "terminated": term,
                "done": term.clone(),
            },
        },
        batch_size=(S, K),
    )


def learner(seeds, fidelity=None, output=None, **model):
    fidelity = fidelity or Fidelity()
    if output:
        fidelity = Fidelity(**{**fidelity.__dict__, "output": output})
    net = SeedBatchedMLP(seeds, [IN, 16, 4], "relu", fidelity.output)
    return PaperLearner(net, PaperConfig(**{"gamma": 0.83, **model}), fidelity)


def test_authors_target_adds_gamma_times_the_argmax_index_and_ignores_terminals():
    lrn = learner([0])
    b = batch(1, 6, terminal=torch.ones(1, 6, 1, dtype=torch.bool))
    net = lrn.mlp
    targets = lrn.targets(b)
    with torch.no_grad():
        current = net(b["observation"].flatten(2))
        index = net(b["next", "observation"].flatten(2)).argmax(-1).float()
    want = current.clone()
    for k in range(6):
        want[0, k, b["action"][0, k]] = b["next", "reward"][0, k, 0] + 0.83 * index[0, k]
    assert torch.allclose(targets, want, atol=1e-6)


def test_textbook_target_uses_the_max_value_and_the_terminal_case():
    term = torch.tensor([[[True], [False], [False], [True]]])
    lrn = learner([0], Fidelity(td_target="max_value"), output="linear")
    b = batch(1, 4, seed=3, terminal=term)
    net = lrn.mlp
    targets = lrn.targets(b)
    with torch.no_grad():
        best = net(b["next", "observation"].flatten(2)).max(-1).values
    taken = targets.gather(-1, b["action"][..., None])[..., 0]
    want = b["next", "reward"][..., 0] + 0.83 * best * (~term[..., 0])
    assert torch.allclose(taken, want, atol=1e-5)


def test_keras_mse_averages_over_outputs_and_real_samples():
    pred = torch.randn(2, 5, 4, requires_grad=True)
    target = torch.randn(2, 5, 4)
    mask = torch.tensor([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]], dtype=torch.float32)
    loss = keras_mse(pred, target, mask, mask.sum(-1))
    assert loss[1].item() == pytest.approx(nn.functional.mse_loss(pred[1], target[1]).item(), rel=1e-6)
    loss.sum().backward()
    # d loss / d pred = 2 (pred - target) / (4 K) on real samples, 0 on padding
    want = 2 * (pred - target).detach() / (4 * mask.sum(-1)[:, None, None]) * mask[..., None]
    assert torch.allclose(pred.grad, want, atol=1e-7)


def reference_model(net, activation):
    """An independent torch model with the weights of ``net``'s row 0."""
    layers = []
    for k, (w, b) in enumerate(zip(net.weights, net.biases)):
        lin = nn.Linear(*w.shape[1:])
        with torch.no_grad():
            lin.weight.copy_(w[0].T)
            lin.bias.copy_(b[0, 0])
        layers.append(lin)
        if k < len(net.weights) - 1:
            layers.append({"relu": nn.ReLU(), "tanh": nn.Tanh(), "linear": nn.Identity()}[activation])
    if net.softmax_output:
        layers.append(nn.Softmax(-1))
    return nn.Sequential(*layers)


@pytest.mark.parametrize(
    "train_map, output, activation, hidden, optimizer",
    [
        ("map", "softmax", "relu", [16], "sgd"),
        ("zeros", "softmax", "relu", [16], "sgd"),
        ("zeros", "linear", "tanh", [16, 8], "sgd"),
        ("map", "linear", "linear", [8, 8], "rmsprop"),
        ("zeros", "softmax", "relu", [16], "rmsprop"),
    ],
)
def test_update_equals_keras_epochs_of_an_independent_torch_model(train_map, output, activation, hidden, optimizer):
    # the hand-written gradients against autograd on an nn.Sequential, switch train_map_plane included
    fidelity = Fidelity(train_map_plane=train_map, output=output)
    lr = 0.01 if optimizer == "sgd" else 0.001
    net = SeedBatchedMLP([0], [IN, *hidden, 4], activation, output)
    lrn = PaperLearner(net, PaperConfig(gamma=0.83, optimizer=optimizer, lr=lr), fidelity)
    ref = reference_model(net, activation)
    b = batch(1, 10, seed=5)
    x = b["observation"][0].flatten(1)
    fit_x = x.clone()
    if train_map == "zeros":
        fit_x[:, : H * W] = 0.0
    if optimizer == "sgd":
        opt = torch.optim.SGD(ref.parameters(), lr=lr)
    else:
        opt = torch.optim.RMSprop(ref.parameters(), lr=lr, alpha=0.9, eps=1e-7)
    for _ in range(3):  # three updates of two epochs
        with torch.no_grad():  # targets fixed before the fit, as Keras' prepare_data does
            y = ref(x).clone()
            nxt = ref(b["next", "observation"][0].flatten(1)).argmax(-1).float()
            y[torch.arange(10), b["action"][0]] = b["next", "reward"][0, :, 0] + 0.83 * nxt
        for _ in range(2):
            opt.zero_grad()
            nn.functional.mse_loss(ref(fit_x), y).backward()
            opt.step()
        lrn.update(b, torch.ones(1, 10, dtype=torch.bool), torch.tensor([True]))
    linears = [m for m in ref if isinstance(m, nn.Linear)]
    for w, bias, lin in zip(net.weights, net.biases, linears):
        assert torch.allclose(w[0].T, lin.weight, atol=1e-6)
        assert torch.allclose(bias[0, 0], lin.bias, atol=1e-6)


@pytest.mark.parametrize("train_map", ["map", "zeros"])
def test_a_known_map_plane_gives_the_update_of_the_stored_one(train_map):
    # the map plane's part of the first layer computed once per row equals the per-sample one
    plane = torch.tensor([1.0, 0.0, 1.0, 1.0])
    b = batch(2, 9, seed=2)
    for key in ("observation", ("next", "observation")):
        b[key][:, :, 0] = plane.view(H, W)
    fidelity = Fidelity(train_map_plane=train_map)
    known, stored = (
        PaperLearner(SeedBatchedMLP([0, 1], [IN, 16, 4], "relu", "softmax"), PaperConfig(gamma=0.83), fidelity, 4, p)
        for p in (plane, None)
    )
    mask = torch.ones(2, 9, dtype=torch.bool)
    assert torch.allclose(known.targets(b), stored.targets(b), atol=1e-6)
    for _ in range(3):
        la = known.update(b, mask, torch.tensor([True, True]))
        lb = stored.update(b, mask, torch.tensor([True, True]))
        assert torch.allclose(la, lb, atol=1e-6)
    for p, q in zip(known.mlp.parameters(), stored.mlp.parameters()):
        assert torch.allclose(p, q, atol=1e-6)


@pytest.mark.parametrize("optimizer", ["sgd", "rmsprop"])
def test_each_seeds_update_is_independent_of_the_batch(optimizer):
    lr = 0.01 if optimizer == "sgd" else 0.001
    alone, batched = learner([1], optimizer=optimizer, lr=lr), learner([0, 1, 2], optimizer=optimizer, lr=lr)
    b3 = batch(3, 8, seed=7)
    mask = torch.ones(3, 8, dtype=torch.bool)
    mask[0, 5:] = False
    for _ in range(3):
        batched.update(b3, mask, torch.tensor([True, True, True]))
        alone.update(b3[1:2], mask[1:2], torch.tensor([True]))
    for a, b in zip(alone.mlp.parameters(), batched.mlp.parameters()):
        assert torch.allclose(a[0], b[1], atol=5e-7)


def test_masked_rows_keep_their_weights_and_rmsprop_state():
    lrn = learner([0, 1], optimizer="rmsprop", lr=0.001)
    b = batch(2, 8)
    mask = torch.ones(2, 8, dtype=torch.bool)
    lrn.update(b, mask, torch.tensor([True, True]))
    opt = lrn.optimizer
    before = [p.detach().clone() for p in lrn.mlp.parameters()]
    state = [opt.state[p]["square_avg"].clone() for p in lrn.mlp.parameters()]
    lrn.update(b, mask, torch.tensor([True, False]))
    for p, old, sq in zip(lrn.mlp.parameters(), before, state):
        assert torch.equal(p[1], old[1]) and torch.equal(opt.state[p]["square_avg"][1], sq[1])
    assert not torch.equal(lrn.mlp.weights[0][0], before[0][0])


def test_step_rows_on_a_fresh_rmsprop_leaves_masked_state_at_zero():
    p = nn.Parameter(torch.ones(2, 3))
    opt = torch.optim.RMSprop([p], lr=0.1, alpha=0.9, eps=1e-7)
    p.grad = torch.ones(2, 3)
    step_rows(opt, torch.tensor([True, False]))
    assert torch.equal(p[1], torch.ones(3)) and (p[0] < 1).all()
    assert torch.equal(opt.state[p]["square_avg"][1], torch.zeros(3))


def test_switch_output_softmax_layer():
    x = torch.rand(1, 5, IN)
    soft = learner([0]).mlp(x)
    linear = learner([0], output="linear").mlp(x)
    assert torch.allclose(soft, torch.softmax(linear, -1), atol=1e-6)


def test_switch_global_net_reset_recreate_draws_fresh_weights_and_forgets_optimizer_state():
    lrn = learner([0, 1], optimizer="rmsprop", lr=0.001)
    b = batch(2, 8)
    lrn.update(b, torch.ones(2, 8, dtype=torch.bool), torch.tensor([True, True]))
    trained = [p.detach().clone() for p in lrn.mlp.parameters()]
    lrn.recreate(torch.tensor([False, True]))
    for p, old in zip(lrn.mlp.parameters(), trained):
        assert torch.equal(p[0], old[0])
        assert torch.count_nonzero(lrn.optimizer.state[p]["square_avg"][1]) == 0
    assert torch.count_nonzero(lrn.mlp.biases[0][1]) == 0
    assert not torch.equal(lrn.mlp.weights[0][1], trained[0][1])


def test_multiply_adds_of_the_papers_update_on_9x9():
    net = SeedBatchedMLP([0], [3 * 81, 1013, 4], "relu", "softmax")
    lrn = PaperLearner(net, PaperConfig(), Fidelity())
    # PAPER's "about 90 million multiply-adds per network update"
    assert 85e6 < lrn.multiply_adds(60) < 95e6
