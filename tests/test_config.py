"""Typed config: the presets carry the paper's values (docs/reproduction.md); bad values give one clear error."""

import pytest

from uavswarm.algorithms.paper.config import FIDELITY_CHOICES, Fidelity
from uavswarm.errors import UavswarmError

from conftest import make_config


def test_proposed_preset_has_the_papers_values():
    cfg = make_config("map=8x8", "uavs=2", "mode=local")
    m = cfg.model
    assert (m.hidden, m.hidden_activation, m.optimizer, m.lr, m.gamma) == ([1013], "relu", "sgd", 0.01, 0.83)
    assert (m.memory_size, m.batch_size, m.epochs) == (60, 63, 2)
    assert (m.rewards.new_cell, m.rewards.revisit, m.rewards.invalid) == (29.40, -31.66, -45.44)
    assert (m.exploration.epsilon, m.exploration.decay, m.exploration.floor) == (0.49, 0.93, 0.05)
    assert cfg.seeds == [0, 1, 2, 3, 4] and cfg.episodes == 30
    assert cfg.n_uavs == 2 and cfg.n_nets == 2 and cfg.layout.free_cells == 48


def test_puente2022_preset_has_the_papers_values():
    m = make_config("model=puente2022").model
    assert (m.hidden, m.hidden_activation, m.optimizer, m.lr) == ([167], "linear", "rmsprop", 0.001)
    assert (m.rmsprop_rho, m.rmsprop_eps) == (0.9, 1e-7)
    assert m.rewards.new_cell == 358.736076826821 and m.rewards.invalid == -225.171111437135
    assert m.exploration.epsilon == 0.468937067929711 and m.exploration.decay == 0.929049010143763
    assert m.gamma == 0.902865796260127


def test_fidelity_defaults_are_the_authors_code_and_textbook_flips_every_switch():
    assert make_config().fidelity == Fidelity()
    authors, textbook = make_config().fidelity, make_config("fidelity=textbook").fidelity
    for key, (code, alternative) in FIDELITY_CHOICES.items():
        assert getattr(authors, key) == code
        assert getattr(textbook, key) == alternative


def test_global_mode_has_one_network():
    assert make_config("mode=global", "uavs=3").n_nets == 1


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("uavs=0", "uavs must be a positive integer"),
        ("episodes=0", "episodes must be at least 1"),
        ("max_cycles=-3", "max_cycles must be at least 1"),
        ("seeds=[1,1]", "seeds must be distinct"),
        ("seeds=[]", "non-empty list"),
        ("model.gamma=1.5", r"model.gamma must be in \[0.0, 1.0\]"),
        ("model.lr=0", "model.lr must be in"),
        ("model.batch_size=10", "must be at least model.memory_size"),
        ("model.optimizer=adam", "sgd or rmsprop"),
        ("model.rewards.new_cell=abc", "model.rewards.new_cell must be a number"),
        ("fidelity.td_target=bogus", "fidelity.td_target must be argmax_index or max_value"),
        ("+model.typo=1", "unknown key"),
    ],
)
def test_bad_values_raise_one_clear_error(override, message):
    with pytest.raises(UavswarmError, match=message):
        make_config(override)


def test_a_cuda_device_without_a_gpu_is_one_clear_error(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # the same on a machine with GPUs
    with pytest.raises(UavswarmError, match="device 'cuda:7' requested but no CUDA GPU"):
        make_config("device=cuda:7")
