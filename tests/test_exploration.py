"""Per-seed epsilon-greedy: the schedule, the exploration rate, seed independence, greedy eval."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavswarm.rl.exploration import PerSeedEGreedy


def greedy_td(S, n, action=2):
    return TensorDict({"agents": {"action": torch.full((S, n), action)}}, batch_size=(S,))


def test_epsilon_decays_per_episode_to_the_floor():
    ex = PerSeedEGreedy([0, 1], 4, epsilon=0.49, decay=0.93, floor=0.05)
    for k in range(1, 40):
        ex.end_episode(torch.tensor([True, False]))
        assert ex.eps[0].item() == pytest.approx(max(0.05, 0.49 * 0.93**k))
    assert ex.eps[1].item() == 0.49
    assert ex.eps[0].item() == 0.05


def test_random_actions_are_uniform_at_rate_epsilon():
    ex = PerSeedEGreedy([0], 4, epsilon=0.4, decay=1.0, floor=0.0)
    counts = torch.zeros(4)
    changed = 0
    trials = 20000
    for _ in range(trials // 10):
        out = ex(greedy_td(1, 10))["agents", "action"][0]
        changed += (out != 2).sum().item()
        counts += torch.bincount(out, minlength=4)
    # a random action replaces the greedy one 40% of the time and equals it a quarter of those
    assert changed / trials == pytest.approx(0.4 * 0.75, abs=0.015)
    others = counts[[0, 1, 3]] / trials
    assert torch.allclose(others, torch.full((3,), 0.1), atol=0.012)


def test_a_seeds_draws_do_not_depend_on_the_batch():
    alone = PerSeedEGreedy([3], 4, 0.5, 0.9, 0.05)
    batched = PerSeedEGreedy([0, 1, 2, 3, 4], 4, 0.5, 0.9, 0.05)
    for _ in range(50):
        a = alone(greedy_td(1, 3))["agents", "action"][0]
        b = batched(greedy_td(5, 3))["agents", "action"][3]
        assert torch.equal(a, b)


def test_deterministic_exploration_type_is_greedy():
    ex = PerSeedEGreedy([0], 4, epsilon=1.0, decay=1.0, floor=1.0)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert (ex(greedy_td(1, 50))["agents", "action"] == 2).all()


def test_masked_random_actions_stay_on_allowed_moves():
    ex = PerSeedEGreedy([0], 4, epsilon=1.0, decay=1.0, floor=1.0, masked=True)
    mask = torch.tensor([[[False, True, False, True]] * 3])
    seen = set()
    for _ in range(200):
        td = greedy_td(1, 3)
        td.set(("agents", "action_mask"), mask)
        seen |= set(ex(td)["agents", "action"].flatten().tolist())
    assert seen == {1, 3}


def test_set_epsilon():
    ex = PerSeedEGreedy([0, 1], 4, epsilon=0.5, decay=0.9, floor=0.0)
    ex.set_epsilon(0.125)
    assert ex.eps.tolist() == [0.125, 0.125]


def test_several_environments_per_seed_have_their_own_epsilon():
    ex = PerSeedEGreedy([0, 1], 4, epsilon=1.0, decay=1.0, floor=0.0, envs_per_seed=3)
    ex.set_epsilon(torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0]))
    changed = torch.zeros(6, dtype=torch.bool)
    for _ in range(20):
        changed |= (ex(greedy_td(6, 4))["agents", "action"] != 2).any(-1)
    assert changed.tolist() == [False, True, False, False, True, False]
    alone = PerSeedEGreedy([1], 4, 0.5, 1.0, 0.0, envs_per_seed=3)
    batched = PerSeedEGreedy([0, 1], 4, 0.5, 1.0, 0.0, envs_per_seed=3)
    for _ in range(20):
        assert torch.equal(alone(greedy_td(3, 2))["agents", "action"], batched(greedy_td(6, 2))["agents", "action"][3:])


def test_preferred_moves_are_drawn_where_there_are_any():
    ex = PerSeedEGreedy([0], 4, epsilon=1.0, decay=1.0, floor=1.0, masked=True, prefer_key=("agents", "prefer"))
    seen = [set(), set()]
    for _ in range(200):
        td = greedy_td(1, 2)
        td.set(("agents", "action_mask"), torch.tensor([[[True, True, True, False]] * 2]))
        td.set(("agents", "prefer"), torch.tensor([[[False, True, False, False], [False, False, False, False]]]))
        action = ex(td)["agents", "action"][0]
        for i in range(2):
            seen[i].add(int(action[i]))
    assert seen == [{1}, {0, 1, 2}]  # UAV 1 has no preferred move: any allowed one
