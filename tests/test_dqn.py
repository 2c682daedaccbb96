"""The DQN system: schedule, per-row clipping, masked targets, seed independence, and learning
a covering greedy policy on a small map."""

import pytest
import torch

from uavswarm.config import DQNConfig
from uavswarm.dqn import DQNLearner, clip_per_row, epsilon_at, train_dqn
from uavswarm.errors import UavswarmError
from uavswarm.memory import SwarmMemories
from uavswarm.nets import SeedBatchedMLP
from uavswarm.replay import replay

from conftest import make_config


def test_epsilon_anneals_linearly_then_stays():
    model = DQNConfig(frames=1000, epsilon_start=1.0, epsilon_end=0.1, epsilon_fraction=0.5)
    assert epsilon_at(model, 0) == 1.0
    assert epsilon_at(model, 250) == pytest.approx(0.55)
    assert epsilon_at(model, 500) == pytest.approx(0.1) and epsilon_at(model, 900) == pytest.approx(0.1)


def test_gradient_clipping_is_per_row():
    a = torch.nn.Parameter(torch.zeros(2, 3))
    a.grad = torch.tensor([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0]])
    clip_per_row([a], 1.0)
    assert torch.allclose(a.grad[0], torch.tensor([0.6, 0.8, 0.0]), atol=1e-5)
    assert torch.allclose(a.grad[1], torch.tensor([0.3, 0.4, 0.0]))  # under the norm: untouched


def test_target_uses_the_masked_max_and_stops_at_coverage():
    mlp = SeedBatchedMLP([0], [4, 8, 4], "relu", "linear")
    learner = DQNLearner(mlp, DQNConfig(gamma=0.5, double=False))
    mem = SwarmMemories([0], 1, 10, (1, 2, 2), n_actions=4)
    from tensordict import TensorDict

    nxt = torch.rand(2, 1, 2, 2)
    mask = torch.tensor([[True, False, True, False], [True, True, True, True]])
    td = TensorDict(
        {
            "observation": torch.rand(2, 1, 2, 2),
            "action": torch.tensor([0, 2]),
            "action_mask": torch.ones(2, 4, dtype=torch.bool),
            "next": {
                "observation": nxt,
                "reward": torch.tensor([[1.0], [2.0]]),
                "terminated": torch.tensor([[False], [True]]),
                "action_mask": mask,
            },
        },
        batch_size=(2,),
    )
    mem.add(0, td[0:1], torch.tensor([True]))
    mem.add(0, td[1:2], torch.tensor([True]))
    batch, _ = mem.batch(0)
    batch = batch[:, :2]
    target = learner.loss.value_estimator.value_estimate(batch.clone(False)).squeeze(-1)
    with torch.no_grad():
        q = mlp(nxt[0].flatten()[None, None])[0, 0]
    assert target[0, 0].item() == pytest.approx(1.0 + 0.5 * max(q[0], q[2]).item(), abs=1e-5)
    assert target[0, 1].item() == pytest.approx(2.0)


def test_dqn_requires_the_default_fidelity():
    with pytest.raises(UavswarmError, match="textbook by construction"):
        make_config("model=dqn", "fidelity.td_target=max_value")


FAST = ("model=dqn", "map=5x5", "max_cycles=60", "model.learning_starts=64", "model.batch_size=32")


def test_a_seed_alone_equals_the_same_seed_in_a_batch(tmp_path):
    overrides = (*FAST, "uavs=2", "mode=local", "model.frames=200", "model.eval_every=100")
    alone = train_dqn(make_config(*overrides, "seeds=[1]"), tmp_path / "a")
    batched = train_dqn(make_config(*overrides, "seeds=[0,1]"), tmp_path / "b")
    a, b = alone["runs"][0], batched["runs"][1]
    assert [e["total_actions"] for e in a["episodes"]] == [e["total_actions"] for e in b["episodes"]]
    assert a["eval"] == b["eval"]


def test_dqn_learns_a_covering_greedy_policy_on_5x5(tmp_path):
    cfg = make_config(*FAST, "uavs=1", "mode=global", "seeds=[0]", "model.frames=2500", "model.eval_every=250")
    results = train_dqn(cfg, tmp_path / "r")
    greedy = results["runs"][0]["eval"]
    assert greedy["covered"]
    assert greedy["total_actions"] <= 1.25 * 23  # the proven optimum of 5x5 with one UAV is 23
    flown = replay(cfg.layout, greedy["actions"], max_cycles=60)
    assert flown.covered and flown.total_actions == greedy["total_actions"]
