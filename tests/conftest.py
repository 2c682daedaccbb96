"""Shared test helpers: compose the real Hydra config into a TrainConfig; every test starts from
the same global random state on one thread."""

import random
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from uavswarm.cli import register_resolvers
from uavswarm.config import TrainConfig, train_config_from_dict

register_resolvers()

CONF = Path(__file__).resolve().parent.parent / "conf"


def compose_dict(overrides: list[str], config_name: str = "config") -> dict:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=overrides)
    values = OmegaConf.to_container(cfg, resolve=False)
    values.pop("hydra", None)  # needs Hydra's runtime to resolve
    return OmegaConf.to_container(OmegaConf.create(values), resolve=True)


def make_config(*overrides: str) -> TrainConfig:
    """The TrainConfig that ``python -m uavswarm.train <overrides>`` would run."""
    values = compose_dict(["progress=false", *overrides])
    values.pop("hydra", None)
    return train_config_from_dict(values)


GLOBAL_SEED = 0


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def seeded_global_rngs():
    """Unseeded draws (``torch.randn``, ``random.random``, ``np.random``) give the same numbers in
    every run and whichever tests ran before."""
    random.seed(GLOBAL_SEED)
    np.random.seed(GLOBAL_SEED)
    torch.manual_seed(GLOBAL_SEED)
