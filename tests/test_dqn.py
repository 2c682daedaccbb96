"""The DQN system: schedule, per-row clipping, masked targets, seed independence, and learning
a covering greedy policy on a small map."""

import pytest
import torch

from uavswarm.algorithms.dqn.algorithm import DQNAlgorithm, episode_limit, epsilon_at
from uavswarm.algorithms.dqn.config import preset
from uavswarm.algorithms.dqn.learner import DQNLearner, clip_per_row
from uavswarm.errors import UavswarmError
from uavswarm.rl.experiment import train
from uavswarm.rl.nets import SeedBatchedMLP, SwarmQNetwork
from uavswarm.task.replay import replay

from conftest import make_config


def test_epsilon_anneals_then_spreads_over_a_ladder_of_environments():
    model = preset(frames=1000, epsilon_start=0.5, epsilon_end=0.1, epsilon_fraction=0.5, epsilon_spread=3.0)
    eps = epsilon_at(model, 0, 4)
    assert eps.tolist() == pytest.approx([0.5, 0.5**2, 0.5**3, 0.5**4])
    assert epsilon_at(model, 250, 1).item() == pytest.approx(0.3)
    assert epsilon_at(model, 900, 2).tolist() == pytest.approx([0.1, 0.1**4])


def test_training_episodes_are_three_free_cells_per_uav_unless_set():
    assert episode_limit(make_config("model=dqn", "map=5x5", "uavs=2")) == 32  # 21 free cells: ceil(63 / 2)
    assert episode_limit(make_config("model=dqn", "map=5x5", "model.episode_cycles=7")) == 7
    assert episode_limit(make_config("model=dqn", "map=5x5", "max_cycles=10")) == 10


def test_gradient_clipping_is_per_row():
    a = torch.nn.Parameter(torch.zeros(2, 3))
    a.grad = torch.tensor([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0]])
    clip_per_row([a], 1.0)
    assert torch.allclose(a.grad[0], torch.tensor([0.6, 0.8, 0.0]), atol=1e-5)
    assert torch.allclose(a.grad[1], torch.tensor([0.3, 0.4, 0.0]))  # under the norm: untouched


def transitions(bound, steps=1.0):
    from tensordict import TensorDict

    mask = torch.tensor([[True, False, True, False], [True, True, True, True]])
    nxt = torch.rand(2, 1, 2, 2)
    return (
        nxt,
        mask,
        TensorDict(
            {
                "observation": torch.rand(2, 1, 2, 2),
                "uav": torch.zeros(2, dtype=torch.long),
                "action": torch.tensor([0, 2]),
                "action_mask": torch.ones(2, 4, dtype=torch.bool),
                "return_bound": torch.tensor([[bound], [bound]]),
                "steps_to_next_obs": torch.tensor([[steps], [steps]]),
                "next": {
                    "observation": nxt,
                    "uav": torch.zeros(2, dtype=torch.long),
                    "reward": torch.tensor([[1.0], [2.0]]),
                    "terminated": torch.tensor([[False], [True]]),
                    "done": torch.tensor([[False], [True]]),
                    "action_mask": mask,
                },
            },
            batch_size=(2,),
        )[None],
    )


@pytest.mark.parametrize("bound_on", [False, True])
def test_target_uses_the_masked_max_stops_at_coverage_and_rises_to_the_bound(bound_on):
    qnet = SwarmQNetwork(SeedBatchedMLP([0], [4, 8, 4], "relu", "linear"), 1)
    learner = DQNLearner(qnet, preset(gamma=0.5, double=False, return_bound=bound_on))
    nxt, mask, batch = transitions(bound=float("-inf"), steps=2.0)
    target = learner.loss.value_estimator.value_estimate(batch.clone(False)).squeeze(-1)
    with torch.no_grad():
        q = qnet.mlp(nxt[0].flatten()[None, None])[0, 0]
    assert target[0, 0].item() == pytest.approx(1.0 + 0.5**2 * q[mask[0]].max().item(), abs=1e-5)  # gamma ** steps
    assert target[0, 1].item() == pytest.approx(2.0)
    _, _, batch = transitions(bound=50.0)
    target = learner.loss.value_estimator.value_estimate(batch.clone(False)).squeeze(-1)
    if bound_on:
        assert target[0].tolist() == [50.0, 50.0]
    else:
        assert target[0, 1].item() == pytest.approx(2.0)


def test_dqn_requires_the_default_fidelity():
    with pytest.raises(UavswarmError, match="textbook by construction"):
        make_config("model=dqn", "fidelity.td_target=max_value")


FAST = (
    "model=dqn",
    "map=5x5",
    "max_cycles=60",
    "model.learning_starts=64",
    "model.batch_size=32",
    "model.envs_per_seed=4",
)


def test_a_seed_alone_equals_the_same_seed_in_a_batch(tmp_path):
    overrides = (*FAST, "uavs=2", "mode=local", "model.frames=200", "model.eval_every=100")
    alone = train(make_config(*overrides, "seeds=[1]"), tmp_path / "a", DQNAlgorithm)
    batched = train(make_config(*overrides, "seeds=[0,1]"), tmp_path / "b", DQNAlgorithm)
    a, b = alone["runs"][0], batched["runs"][1]
    assert len(a["episodes"]) > 10
    assert [e["total_actions"] for e in a["episodes"]] == [e["total_actions"] for e in b["episodes"]]
    assert a["eval"] == b["eval"] and a["best"] == b["best"]


def test_dqn_learns_a_covering_greedy_policy_on_5x5(tmp_path):
    cfg = make_config(
        "model=dqn",
        "map=5x5",
        "max_cycles=60",
        "uavs=1",
        "mode=global",
        "seeds=[0]",
        "model.frames=1500",
        "model.eval_every=100",
    )
    results = train(cfg, tmp_path / "r", DQNAlgorithm)
    greedy, best = results["runs"][0]["eval"], results["runs"][0]["best"]
    assert greedy["covered"]
    assert greedy["total_actions"] <= 1.25 * 23  # the proven optimum of 5x5 with one UAV is 23
    flown = replay(cfg.layout, greedy["actions"], max_cycles=60)
    assert flown.covered and flown.total_actions == greedy["total_actions"]
    assert replay(cfg.layout, best["actions"], max_cycles=60).total_actions == best["total_actions"]


def test_margin_loss_is_zero_only_when_the_best_move_leads_by_the_margin():
    qnet = SwarmQNetwork(SeedBatchedMLP([0], [4, 4], "relu", "linear"), 1)
    learner = DQNLearner(qnet, preset(margin=0.8))
    with torch.no_grad():
        qnet.mlp.weights[0].zero_()
        qnet.mlp.biases[0][0, 0] = torch.tensor([1.0, 0.5, 0.0, 3.0])  # Q for every state
    _, _, batch = transitions(bound=0.0)
    batch["action"] = torch.tensor([[0, 1]])
    batch["action_mask"] = torch.tensor([[[True, True, True, False], [True, True, True, True]]])
    loss = learner.margin_loss(batch)
    # state 0: action 3 masked, best other 0.5 + 0.8 > 1.0: 0.3; state 1: 3.0 + 0.8 - 0.5 = 3.3
    assert loss.item() == pytest.approx((0.3 + 3.3) / 2)
    before = loss.item()
    for _ in range(50):
        learner.update(batch.clone(), batch.clone(), torch.tensor([True]))
    assert learner.margin_loss(batch).item() < before
