"""Replay memories: FIFO of 60, routing per UAV or collective, per-seed writes; the row layout."""

import pytest
import torch
from tensordict import TensorDict

from uavswarm.rl.buffers import RowLayout, SwarmMemories


def transitions(S, tag, obs_shape=(1, 2, 2)):
    """Transitions whose reward encodes ``tag`` (so the test can tell them apart)."""
    return TensorDict(
        {
            "observation": torch.full((S, *obs_shape), float(tag)),
            "action": torch.full((S,), tag % 4),
            "next": {
                "observation": torch.full((S, *obs_shape), float(tag) + 0.5),
                "reward": torch.arange(S, dtype=torch.float32)[:, None] * 1000 + tag,
                "terminated": torch.zeros(S, 1, dtype=torch.bool),
            },
        },
        batch_size=(S,),
    )


def stored_tags(mem, uav, seed):
    data, mask = mem.batch(uav)
    return sorted((data["next", "reward"][seed, mask[seed], 0] - 1000 * seed).round().int().tolist())


def test_fifo_keeps_the_last_60_transitions():
    mem = SwarmMemories([0], 1, 60, (1, 2, 2))
    for t in range(100):
        mem.add(0, transitions(1, t), torch.tensor([True]))
    assert stored_tags(mem, 0, 0) == list(range(40, 100))
    data, mask = mem.batch(0)
    assert mask.all() and data.batch_size == (1, 60)


def test_each_uavs_memory_gets_only_its_own_transitions():
    mem = SwarmMemories([0, 1], 3, 60, (1, 2, 2))
    for cycle in range(5):
        for uav in range(3):
            mem.add(uav, transitions(2, 10 * cycle + uav), torch.tensor([True, True]))
    for uav in range(3):
        assert stored_tags(mem, uav, 1) == [10 * c + uav for c in range(5)]


def test_collective_memory_gets_every_uavs_transitions_in_order():
    mem = SwarmMemories([0], 3, 7, (1, 2, 2), collective=True)
    order = []
    for cycle in range(3):
        for uav in range(3):
            tag = 10 * cycle + uav
            order.append(tag)
            mem.add(uav, transitions(1, tag), torch.tensor([True]))
    assert mem.sizes(0) == mem.sizes(2) == [7]
    assert stored_tags(mem, 1, 0) == sorted(order[-7:])  # the last 7, whichever UAV trains


def test_only_seeds_that_acted_store_and_padding_is_masked():
    mem = SwarmMemories([0, 1, 2], 1, 60, (1, 2, 2))
    mem.add(0, transitions(3, 1), torch.tensor([True, False, True]))
    mem.add(0, transitions(3, 2), torch.tensor([True, False, False]))
    assert mem.sizes(0) == [2, 0, 1]
    _, mask = mem.batch(0)
    assert mask.sum(-1).tolist() == [2, 0, 1]
    assert stored_tags(mem, 0, 2) == [1]


def test_stored_fields_round_trip():
    mem = SwarmMemories([0, 1], 1, 60, (1, 2, 2))
    tr = transitions(2, 5)
    tr["next", "terminated"][1] = True
    mem.add(0, tr, torch.tensor([True, True]))
    data, _ = mem.batch(0)
    for key in ["observation", "action", ("next", "observation"), ("next", "reward"), ("next", "terminated")]:
        assert torch.equal(data[key][:, 0], tr[key]), key


def test_row_layout_names_the_columns_and_decodes_views():
    layout = RowLayout(observation=(1, 2, 2), action=(), reward=(1,))
    assert layout.width == 6 and layout.slices["action"] == slice(4, 5) and layout.slices["reward"] == slice(5, 6)
    obs = torch.arange(12.0).reshape(3, 1, 2, 2)
    rows = layout.encode(observation=obs, action=torch.tensor([0, 1, 2]), reward=torch.ones(3, 1))
    assert rows.dtype == torch.float32 and rows.shape == (3, 6)
    assert rows[1].tolist() == [4, 5, 6, 7, 1, 1]
    fields = layout.decode(rows)
    assert torch.equal(fields["observation"], obs)
    assert fields["action"].shape == (3,) and fields["reward"].shape == (3, 1)
    fields["reward"][:, 0] = 7.0  # a view: the rows change
    assert rows[:, 5].tolist() == [7, 7, 7]


def test_row_layout_rejects_missing_or_misshapen_fields():
    layout = RowLayout(observation=(1, 2, 2), reward=(1,))
    with pytest.raises(ValueError, match="do not match"):
        layout.encode(observation=torch.zeros(3, 1, 2, 2))
    with pytest.raises(ValueError, match="reward"):
        layout.encode(observation=torch.zeros(3, 1, 2, 2), reward=torch.zeros(3))


def test_stored_row_layout_is_obs_next_obs_action_reward_terminal():
    mem = SwarmMemories([0], 1, 60, (1, 2, 2))
    assert list(mem.layout.slices.values()) == [slice(0, 4), slice(4, 8), slice(8, 9), slice(9, 10), slice(10, 11)]
    mem.add(0, transitions(1, 3), torch.tensor([True]))
    assert mem.buffers[0][0][:][0].tolist() == [3.0] * 4 + [3.5] * 4 + [3.0, 3.0, 0.0]
