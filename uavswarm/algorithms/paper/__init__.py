"""The paper's learner, faithful to the authors' code (docs/reproduction.md): presets
``model=proposed`` and ``model=puente2022``."""

from uavswarm.algorithms.paper.config import PaperConfig, config_from_dict

KIND = "paper"
CONFIG = PaperConfig


def algorithm_class():
    from uavswarm.algorithms.paper.algorithm import PaperAlgorithm

    return PaperAlgorithm


__all__ = ["CONFIG", "KIND", "algorithm_class", "config_from_dict"]
