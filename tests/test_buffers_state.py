"""Checkpoint state of the memories: a round trip through torch.save / torch.load(weights_only=True)
continues bit-identically, and a state of other shapes is refused."""

import pytest
import torch
from tensordict import TensorDict

from uavswarm.algorithms.dqn.memory import EpisodeMemories
from uavswarm.errors import UavswarmError
from uavswarm.rl.buffers import SwarmMemories

OBS = (1, 2, 2)


def round_trip(state, tmp_path):
    path = tmp_path / "memories.pt"
    torch.save(state, path)
    return torch.load(path, weights_only=True)


def same_td(a, b):
    assert a.batch_size == b.batch_size
    for key in a.keys(True, True):
        assert a[key].dtype == b[key].dtype and torch.equal(a[key], b[key]), key


def same_fifos(a, b):
    for per_seed_a, per_seed_b in zip(a.buffers, b.buffers):
        for x, y in zip(per_seed_a, per_seed_b):
            assert len(x) == len(y) and x.writer.state_dict() == y.writer.state_dict()
            assert len(x) == 0 or torch.equal(x[:], y[:])


# --- SwarmMemories -----------------------------------------------------------------------------


def swarm_transitions(g, S, obs_shape=OBS):
    return TensorDict(
        {
            "observation": torch.rand(S, *obs_shape, generator=g),
            "action": torch.randint(4, (S,), generator=g),
            "next": {
                "observation": torch.rand(S, *obs_shape, generator=g),
                "reward": torch.randn(S, 1, generator=g),
                "terminated": torch.rand(S, 1, generator=g) < 0.3,
            },
        },
        batch_size=(S,),
    )


def feed_swarm(mem, g, steps, start=0):
    for step in range(start, start + steps):
        mem.add(step % mem.n_uavs, swarm_transitions(g, mem.n_seeds), torch.rand(mem.n_seeds, generator=g) < 0.8)


def test_swarm_memories_continue_identically_after_a_round_trip(tmp_path):
    g = torch.Generator().manual_seed(0)
    mem = SwarmMemories([0, 1], 2, 5, OBS)
    feed_swarm(mem, g, 17)  # past capacity: the write cursor is not at the end
    assert mem.buffers[0][0].writer.state_dict()["_cursor"] != len(mem.buffers[0][0]) % 5
    mem.buffers[1][0].sample(3)  # the sampling generator moves on
    state = round_trip(mem.state_dict(), tmp_path)
    restored = SwarmMemories([0, 1], 2, 5, OBS)
    restored.load_state_dict(state)
    same_fifos(mem, restored)
    data_g = torch.Generator().manual_seed(1)
    feed_swarm(mem, data_g, 9, start=17)
    feed_swarm(restored, torch.Generator().manual_seed(1), 9, start=17)
    same_fifos(mem, restored)
    for uav in range(2):
        (a, mask_a), (b, mask_b) = mem.batch(uav), restored.batch(uav)
        same_td(a, b)
        assert torch.equal(mask_a, mask_b)
    assert torch.equal(mem.buffers[1][0].sample(4), restored.buffers[1][0].sample(4))


def test_swarm_memories_refuse_a_state_of_another_observation_shape():
    mem = SwarmMemories([0], 1, 5, OBS)
    feed_swarm(mem, torch.Generator().manual_seed(0), 3)
    other = SwarmMemories([0], 1, 5, (1, 3, 3))
    with pytest.raises(UavswarmError, match="checkpoint does not match this run: memory width 11, expected 21"):
        other.load_state_dict(mem.state_dict())
    assert len(other.buffers[0][0]) == 0


def test_swarm_memories_refuse_a_state_of_other_seeds_or_memories():
    state = SwarmMemories([0, 1], 2, 5, OBS).state_dict()
    with pytest.raises(UavswarmError, match=r"memories per seed \[2, 2\], expected \[2, 2, 2\]"):
        SwarmMemories([0, 1, 2], 2, 5, OBS).load_state_dict(state)
    with pytest.raises(UavswarmError, match=r"memories per seed \[2, 2\], expected \[1, 1\]"):
        SwarmMemories([0, 1], 2, 5, OBS, collective=True).load_state_dict(state)


def test_swarm_memories_refuse_more_rows_than_their_capacity():
    mem = SwarmMemories([0], 1, 5, OBS)
    feed_swarm(mem, torch.Generator().manual_seed(0), 9)
    with pytest.raises(UavswarmError, match="memory length 5, expected at most 4"):
        SwarmMemories([0], 1, 4, OBS).load_state_dict(mem.state_dict())


# --- EpisodeMemories ---------------------------------------------------------------------------

B, N, E, CYCLES = 4, 2, 2, 6  # rows 0, 1: seed 0; rows 2, 3: seed 1


def episode_memories(max_cycles=CYCLES, obs_shape=OBS, capacity=20):
    return EpisodeMemories([0, 1], N, E, capacity, obs_shape, 4, max_cycles, 0.9, collective=False, n_steps=2)


def cycle(g, cycles):
    """One collector cycle with random contents; every UAV acts in an episode's first cycle; only
    seed 0 covers the map (so seed 1 has no best episode), in 3 cycles or more (so that sampling
    its best episode draws from several rows)."""
    acted = (torch.rand(B, N, generator=g) < 0.8) | (cycles == 0)[:, None]
    return TensorDict(
        {
            "agents": {
                "observation": torch.rand(B, N, *OBS, generator=g),
                "action": torch.randint(4, (B, N), generator=g),
                "action_mask": torch.rand(B, N, 4, generator=g) < 0.7,
            },
            "cycles": cycles[:, None].clone(),
            "next": {
                "agents": {
                    "observation": torch.rand(B, N, *OBS, generator=g),
                    "reward": torch.randn(B, N, 1, generator=g),
                    "acted": acted,
                    "action_mask": torch.rand(B, N, 4, generator=g) < 0.7,
                },
                "terminated": (torch.rand(B, 1, generator=g) < 0.3)
                & (torch.arange(B) < E)[:, None]
                & (cycles >= 2)[:, None],
            },
        },
        batch_size=(B,),
    )


def run_episodes(mem, g, cycles, steps):
    """``steps`` cycles of writing, closing and sampling; returns the samples and the new cycle counters."""
    out = []
    for _ in range(steps):
        data = cycle(g, cycles)
        mem.write(data)
        covered = data["next", "terminated"][:, 0]
        ended = covered | (cycles == CYCLES - 1)
        if ended.any():
            mem.close(ended, covered)
        cycles = torch.where(ended, 0, cycles + 1)
        if mem.smallest() >= 1:
            out.append((mem.sample(3), *mem.sample_best(3)))
    return out, cycles


def test_episode_memories_continue_identically_after_a_round_trip(tmp_path):
    mem = episode_memories()
    samples, cycles = run_episodes(mem, torch.Generator().manual_seed(0), torch.zeros(B, dtype=torch.long), 25)
    fresh = episode_memories()
    assert samples and mem.length.any()  # mid-episode, having sampled
    assert mem.best_total[0] is not None and mem.best[1] == [None, None]
    assert not torch.equal(mem.best_generators[0].get_state(), fresh.best_generators[0].get_state())
    state = round_trip(mem.state_dict(), tmp_path)
    restored = episode_memories()
    restored.load_state_dict(state)
    same_fifos(mem, restored)
    for name in ["pending", "acted", "length"]:
        assert torch.equal(getattr(restored, name), getattr(mem, name)), name
    assert restored.best_total == mem.best_total and restored.best[1] == [None, None]
    assert all(torch.equal(x, y) for x, y in zip(restored.best[0], mem.best[0]))
    for x, y in zip(restored.best_generators, mem.best_generators):
        assert torch.equal(x.get_state(), y.get_state())
    a, cycles_a = run_episodes(mem, torch.Generator().manual_seed(1), cycles, 20)
    b, cycles_b = run_episodes(restored, torch.Generator().manual_seed(1), cycles, 20)
    assert len(a) == len(b) == 20 and torch.equal(cycles_a, cycles_b)
    for (sample_a, best_a, have_a), (sample_b, best_b, have_b) in zip(a, b):
        same_td(sample_a, sample_b)
        same_td(best_a, best_b)
        assert torch.equal(have_a, have_b)
    same_fifos(mem, restored)
    assert mem.best_total == restored.best_total and torch.equal(mem.pending, restored.pending)


def test_episode_memories_state_is_a_snapshot():
    mem = episode_memories()
    run_episodes(mem, torch.Generator().manual_seed(0), torch.zeros(B, dtype=torch.long), 5)
    state = mem.state_dict()
    pending = state["pending"].clone()
    run_episodes(mem, torch.Generator().manual_seed(1), torch.zeros(B, dtype=torch.long), 3)
    assert torch.equal(state["pending"], pending)


def test_episode_memories_refuse_a_state_of_another_width():
    state = episode_memories().state_dict()
    other = episode_memories(obs_shape=(1, 3, 3))
    with pytest.raises(UavswarmError, match="checkpoint does not match this run: memory width 22, expected 32"):
        other.load_state_dict(state)


def test_episode_memories_refuse_a_state_of_another_episode_length_and_change_nothing():
    mem = episode_memories()
    run_episodes(mem, torch.Generator().manual_seed(0), torch.zeros(B, dtype=torch.long), 8)
    other = episode_memories(max_cycles=CYCLES + 1)
    with pytest.raises(UavswarmError, match=r"pending episodes of shape \(4, 6, 2, 22\), expected \(4, 7, 2, 22\)"):
        other.load_state_dict(mem.state_dict())
    assert other.smallest() == 0 and not other.length.any()


def test_episode_memories_refuse_best_rows_of_another_width():
    state = episode_memories().state_dict()
    state["best"][0][1] = torch.zeros(3, 21)
    with pytest.raises(UavswarmError, match="best episode width 21, expected 22"):
        episode_memories().load_state_dict(state)
