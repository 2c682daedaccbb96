"""The DQN's episode memories: routing, returns and their bound, n-step spans, team reward."""

import math

import pytest
import torch
from tensordict import TensorDict

from uavswarm.algorithms.dqn.memory import EpisodeMemories, discounted_returns

OBS = (1, 2, 2)


def cycle_data(B, n, cycle, reward, acted=None, terminated=None, tag=0.0):
    """One collector cycle: observation values encode (row, uav, cycle) so rows can be traced."""
    rows = torch.arange(B, dtype=torch.float32)[:, None, None, None, None]
    uavs = torch.arange(n, dtype=torch.float32)[None, :, None, None, None]
    obs = (100 * rows + 10 * uavs + cycle + tag).expand(B, n, *OBS).clone()
    acted = torch.ones(B, n, dtype=torch.bool) if acted is None else acted
    terminated = torch.zeros(B, 1, dtype=torch.bool) if terminated is None else terminated
    return TensorDict(
        {
            "agents": {
                "observation": obs,
                "action": torch.full((B, n), cycle % 4),
                "action_mask": torch.ones(B, n, 4, dtype=torch.bool),
            },
            "cycles": torch.full((B, 1), cycle),
            "next": {
                "agents": {
                    "observation": obs + 1,
                    "reward": torch.as_tensor(reward, dtype=torch.float32).expand(B, n)[..., None].clone(),
                    "acted": acted,
                    "action_mask": torch.ones(B, n, 4, dtype=torch.bool),
                },
                "terminated": terminated,
            },
        },
        batch_size=(B,),
    )


def memories(n=2, envs=2, collective=False, team=False, n_steps=1, gamma=0.5):
    return EpisodeMemories([0, 1], n, envs, 100, OBS, 4, 10, gamma, collective, team_reward=team, n_steps=n_steps)


def stored(mem, seed, memory):
    buf = mem.buffers[seed][memory]
    return mem.unflatten(buf[: len(buf)][None])[0]


def test_discounted_returns_by_hand():
    reward = torch.tensor([[1.0, 0.0], [2.0, 5.0], [3.0, 0.0]])
    acted = torch.tensor([[True, True], [True, True], [True, False]])
    g = discounted_returns(reward, acted, 0.5)
    assert g[:, 0].tolist() == [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3]
    assert g[:, 1].tolist() == [0 + 0.5 * 5, 5, 0]


def test_episodes_wait_until_they_end_then_go_to_their_seed_and_uav():
    mem = memories(n=2, envs=2)  # rows 0, 1: seed 0; rows 2, 3: seed 1
    mem.write(cycle_data(4, 2, 0, -1.0))
    assert mem.smallest() == 0
    ended = torch.tensor([False, False, True, False])
    mem.write(cycle_data(4, 2, 1, -1.0))
    mem.close(ended, torch.zeros(4, dtype=torch.bool))
    assert [len(b) for b in mem.buffers[0]] == [0, 0] and [len(b) for b in mem.buffers[1]] == [2, 2]
    for uav in range(2):
        got = stored(mem, 1, uav)
        assert got["observation"][:, 0, 0, 0].tolist() == [200 + 10 * uav, 201 + 10 * uav]  # row 2, in order
        assert (got["uav"] == uav).all()
        assert got["next", "observation"][:, 0, 0, 0].tolist() == [201 + 10 * uav, 202 + 10 * uav]
    assert (mem.length == torch.tensor([2, 2, 0, 2])).all()  # row 2 starts afresh


def test_collective_memory_takes_every_uav_in_cycle_order():
    mem = memories(n=3, envs=1, collective=True)
    for c in range(2):
        mem.write(cycle_data(2, 3, c, 0.0))
    mem.close(torch.tensor([True, False]), torch.zeros(2, dtype=torch.bool))
    got = stored(mem, 0, 0)
    assert got["observation"][:, 0, 0, 0].tolist() == [0, 10, 20, 1, 11, 21]
    assert got["uav"].tolist() == [0, 1, 2, 0, 1, 2]


def test_return_bound_only_after_coverage_and_terminal_for_all_that_acted():
    mem = memories(n=2, envs=1, gamma=0.5)
    mem.write(cycle_data(2, 2, 0, -1.0))
    last = cycle_data(2, 2, 1, 0.0, acted=torch.tensor([[True, False], [True, True]]),
                      terminated=torch.tensor([[True], [False]]))  # fmt: skip
    mem.write(last)
    mem.close(torch.tensor([True, True]), torch.tensor([True, False]))
    covered = stored(mem, 0, 0)
    assert covered["return_bound"][:, 0].tolist() == [-1.0 + 0.5 * 0.0, 0.0]
    assert covered["next", "terminated"][:, 0].tolist() == [False, True]
    assert len(mem.buffers[0][1]) == 1  # UAV 1 did not act in the completing cycle
    truncated = stored(mem, 1, 0)
    assert all(math.isinf(b) and b < 0 for b in truncated["return_bound"][:, 0].tolist())


def test_an_episode_in_which_a_local_uav_never_acts_leaves_its_memory_as_it_was():
    mem = memories(n=2, envs=1)
    # UAV 0 covers the map in the first cycle, before UAV 1's turn
    first = cycle_data(2, 2, 0, 0.0, acted=torch.tensor([[True, False], [True, False]]),
                       terminated=torch.tensor([[True], [True]]))  # fmt: skip
    mem.write(first)
    mem.close(torch.tensor([True, True]), torch.tensor([True, True]))
    assert [len(b) for b in mem.buffers[0]] == [1, 0] and [len(b) for b in mem.buffers[1]] == [1, 0]
    assert mem.smallest() == 0 and stored(mem, 0, 0)["next", "terminated"].item()
    _, have = mem.sample_best(3)
    assert have.tolist() == [True, False, True, False]  # UAV 1's share of the best episode is empty


def test_team_reward_sums_the_swarm():
    mem = memories(n=2, envs=1, team=True)
    data = cycle_data(2, 2, 0, 0.0)
    data["next", "agents", "reward"] = torch.tensor([[[1.0], [-1.0]], [[0.0], [-1.0]]])
    mem.write(data)
    mem.close(torch.tensor([True, True]), torch.zeros(2, dtype=torch.bool))
    assert stored(mem, 0, 0)["next", "reward"].item() == 0.0 and stored(mem, 0, 1)["next", "reward"].item() == 0.0
    assert stored(mem, 1, 0)["next", "reward"].item() == -1.0


def test_n_step_spans_match_an_independent_sum():
    gamma, k, T = 0.5, 3, 5
    rewards = [1.0, -1.0, 2.0, 0.5, -3.0]
    mem = memories(n=1, envs=1, n_steps=k, gamma=gamma)
    for c in range(T):
        last = c == T - 1
        mem.write(cycle_data(2, 1, c, rewards[c], terminated=torch.tensor([[last], [False]])))
    mem.close(torch.tensor([True, False]), torch.tensor([True, False]))
    got = stored(mem, 0, 0)
    for t in range(T):
        end = min(t + k, T)
        expected = sum(gamma ** (j - t) * rewards[j] for j in range(t, end))
        assert got["next", "reward"][t, 0].item() == pytest.approx(expected)
        assert got["steps_to_next_obs"][t, 0].item() == end - t
        assert got["next", "observation"][t, 0, 0, 0].item() == end  # the state after the span
        assert got["next", "terminated"][t, 0].item() == (end == T)
        bound = sum(gamma ** (j - t) * rewards[j] for j in range(t, T))
        assert got["return_bound"][t, 0].item() == pytest.approx(bound)


def test_each_seed_keeps_its_best_covering_episode():
    mem = memories(n=2, envs=2, collective=True)  # rows 0, 1: seed 0
    for c in range(3):
        mem.write(cycle_data(4, 2, c, -1.0, tag=0.5 * (c == 0)))
    mem.write(cycle_data(4, 2, 3, 0.0))  # row 0's 4-cycle episode: 8 actions
    mem.close(torch.tensor([True, False, False, False]), torch.tensor([True, False, False, False]))
    assert mem.best_total == [8, None]
    best, have = mem.sample_best(5)
    assert have.tolist() == [True, False] and best.batch_size == (2, 5)
    assert set(best["observation"][0, :, 0, 0, 0].tolist()) <= {0.5, 10.5, 1, 11, 2, 12, 3, 13}  # row 0's rows
    assert len(mem.best[0][0]) == 8
    mem.write(cycle_data(4, 2, 4, 0.0))  # row 1 covers in 5 cycles (10 actions): not better
    mem.close(torch.tensor([False, True, False, False]), torch.tensor([False, True, False, False]))
    assert mem.best_total == [8, None] and mem.best[0][0][0, 0].item() == 0.5


def test_stored_row_layout():
    mem = memories()
    o, A = 4, 4  # obs | next obs | action reward terminal bound | mask | next mask | uav steps
    assert mem.width == 2 * o + 6 + 2 * A
    assert list(mem.layout.slices) == [
        *("observation", "next_observation", "action", "reward", "terminated", "return_bound"),
        *("action_mask", "next_action_mask", "uav", "steps_to_next_obs"),
    ]
