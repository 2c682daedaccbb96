"""Bad input to the training config: one clear UavswarmError line for each case (the entry point
prints it and exits 2); nothing reaches torch."""

import pytest

from uavswarm.config import train_config_from_dict
from uavswarm.errors import UavswarmError

from conftest import compose_dict


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("map.starts=[0]", r"map.starts must be one \[row, col\] pair or a list of them"),
        ("map.starts=5", r"map.starts must be one \[row, col\] pair or a list of them, .* got 5"),
        ("map.starts=abc", r"map.starts must be .* got 'abc'"),
        ("seeds=[true]", "seeds must be a non-empty list of non-negative integers"),
        ("+foo=1", r"unknown key\(s\): foo"),
        ("model.rewards.new_cell=nan", "model.rewards.new_cell must be a finite number"),
        ("model.rewards.invalid=-inf", "model.rewards.invalid must be a finite number"),
        ("model.lr=inf", "model.lr must be a finite number"),
        ("model.memory_size=1000000000", "model.memory_size must be at most 100000"),
        ("+model.lrr=0.1", r"unknown key\(s\) in model: lrr"),
        ("progress=maybe", "progress must be true or false"),
        ("checkpoint_every=-1", "checkpoint_every must be at least 0"),
    ],
)
def test_bad_training_input_is_one_clear_error(override, message):
    with pytest.raises(UavswarmError, match=message):
        train_config_from_dict(compose_dict(["map=5x5", override]))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("model.buffer_size=1000000000", "model.buffer_size must be at most 10000000"),
        ("model.envs_per_seed=100000", "model.envs_per_seed must be at most 4096"),
        ("fidelity.td_target=max_value", "the fidelity switches describe the authors' learner"),
    ],
)
def test_bad_dqn_input_is_one_clear_error(override, message):
    with pytest.raises(UavswarmError, match=message):
        train_config_from_dict(compose_dict(["model=dqn", "map=5x5", override]))


def test_a_good_config_passes_and_records_its_learner():
    cfg = train_config_from_dict(compose_dict(["map=5x5", "uavs=3", "checkpoint_every=7"]))
    assert (cfg.kind, cfg.n_uavs, cfg.checkpoint_every) == ("paper", 3, 7)
    assert train_config_from_dict(compose_dict(["model=dqn", "map=5x5"])).kind == "dqn"
