"""Beyond the paper: a DQN that learns short coverage paths (``model=dqn``)."""

from uavswarm.algorithms.dqn.config import DQNConfig, config_from_dict

KIND = "dqn"
CONFIG = DQNConfig


def algorithm_class():
    from uavswarm.algorithms.dqn.algorithm import DQNAlgorithm

    return DQNAlgorithm


__all__ = ["CONFIG", "KIND", "algorithm_class", "config_from_dict"]
