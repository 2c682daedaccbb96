"""The paper's update: both TD targets on hand-made batches, Keras' MSE, per-seed independence,
masked optimiser steps, and the learner-side fidelity switches (1, 2, 3, 6)."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from uavswarm.config import Fidelity, ModelConfig
from uavswarm.learner import PaperLearner, keras_mse, step_rows
from uavswarm.nets import SeedBatchedMLP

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
    return PaperLearner(net, ModelConfig(**{"gamma": 0.83, **model}), fidelity)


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


def test_update_equals_two_keras_epochs_of_an_independent_torch_model():
    lrn = learner([0], Fidelity(train_map_plane="map"))
    net = lrn.mlp
    ref = nn.Sequential(nn.Linear(IN, 16), nn.ReLU(), nn.Linear(16, 4), nn.Softmax(-1))
    with torch.no_grad():
        ref[0].weight.copy_(net.weights[0][0].T)
        ref[0].bias.copy_(net.biases[0][0, 0])
        ref[2].weight.copy_(net.weights[1][0].T)
        ref[2].bias.copy_(net.biases[1][0, 0])
    b = batch(1, 10, seed=5)
    x = b["observation"][0].flatten(1)
    with torch.no_grad():  # targets fixed before the fit, as Keras' prepare_data does
        y = ref(x).clone()
        nxt = ref(b["next", "observation"][0].flatten(1)).argmax(-1).float()
        y[torch.arange(10), b["action"][0]] = b["next", "reward"][0, :, 0] + 0.83 * nxt
    opt = torch.optim.SGD(ref.parameters(), lr=0.01)
    for _ in range(2):
        opt.zero_grad()
        nn.functional.mse_loss(ref(x), y).backward()
        opt.step()
    lrn.update(b, torch.ones(1, 10, dtype=torch.bool), torch.tensor([True]))
    assert torch.allclose(net.weights[0][0].T, ref[0].weight, atol=1e-6)
    assert torch.allclose(net.weights[1][0].T, ref[2].weight, atol=1e-6)
    assert torch.allclose(net.biases[1][0, 0], ref[2].bias, atol=1e-6)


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


def test_departure_3_zeroes_the_map_plane_only_in_training_inputs():
    b = batch(1, 4)
    b["observation"][:, :, 0] = 1.0
    zeros = learner([0]).fit_inputs(b).reshape(1, 4, C, H, W)
    assert (zeros[:, :, 0] == 0).all() and torch.equal(zeros[:, :, 1:], b["observation"][:, :, 1:])
    kept = learner([0], Fidelity(train_map_plane="map")).fit_inputs(b).reshape(1, 4, C, H, W)
    assert torch.equal(kept, b["observation"])
    assert (b["observation"][:, :, 0] == 1).all()  # the stored batch itself is untouched


def test_departure_2_output_layer():
    x = torch.rand(1, 5, IN)
    soft = learner([0]).mlp(x)
    linear = learner([0], output="linear").mlp(x)
    assert torch.allclose(soft, torch.softmax(linear, -1), atol=1e-6)


def test_departure_6_recreate_draws_fresh_weights_and_forgets_optimizer_state():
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
    lrn = PaperLearner(net, ModelConfig(), Fidelity())
    # PAPER's "about 90 million multiply-adds per network update"
    assert 85e6 < lrn.multiply_adds(60) < 95e6
