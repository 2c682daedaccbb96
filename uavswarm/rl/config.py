"""The typed configuration of a training run, as the experiment loop and the learners see it.

Built once from Hydra's composed config by :func:`uavswarm.config.train_config_from_dict`; the
library never sees Hydra. Every key is documented once, in ``conf/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uavswarm.task.maps import Map


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run, by concern.

    Task: ``layout`` (map and start cells, hence the swarm size) and ``max_cycles`` (the flight
    budget of an episode). Learner: ``kind`` (its package under ``uavswarm/algorithms/``),
    ``model`` (its config dataclass), ``mode`` (``local``: a network per UAV, ``global``: one
    shared) and ``fidelity`` (the paper's learner's switches; the defaults for other learners).
    Experiment: ``seeds``, ``episodes`` (the paper's learner's budget), ``device``, ``threads``,
    ``progress`` and ``checkpoint_every`` (cycles between checkpoints, 0: only on SIGINT/SIGTERM).
    """

    layout: Map
    max_cycles: int
    kind: str
    model: Any
    mode: str
    fidelity: Any
    seeds: list[int]
    episodes: int
    device: str = "cpu"
    threads: int = 1
    progress: bool = True
    checkpoint_every: int = 0

    @property
    def n_uavs(self) -> int:
        return len(self.layout.starts)

    @property
    def n_nets(self) -> int:
        return 1 if self.mode == "global" else self.n_uavs
