"""The interface between the experiment loop (:class:`uavswarm.rl.experiment.Experiment`) and
a learner (a package under ``uavswarm/algorithms/``).

The loop owns the collector, the episode book, logging, checkpoints and the final outputs; a
learner owns its networks, memories and updates, and says through these hooks what to store
and when, when to update, how exploration moves and what it evaluates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import torch
from tensordict import TensorDict

from uavswarm.rl.book import EpisodeBook
from uavswarm.rl.config import TrainConfig
from uavswarm.rl.exploration import PerSeedEGreedy
from uavswarm.rl.nets import SwarmQNetwork
from uavswarm.task.env import CoverageEnv


class Algorithm(ABC):
    """A learner, built from the run's config.

    Attributes set by the constructor:
        env: the training environment, ``rows_per_seed`` replicas per seed.
        policy: the exploring policy the collector runs in ``env``.
        explorer: its epsilon-greedy module (the book records each episode's epsilon).
        qnet: the networks written to ``networks.pt``.
        rows_per_seed: environment rows per seed.
        episode_cycles: the longest training episode (the book's action table).
        episodes: a row's episode budget (``None``: the learner ends the run itself).
        steps_per_cycle: environment steps per cycle (``n`` when the env steps one UAV at a time).
        learner, memories: its update and its replay memories (checkpointed by :meth:`state_dict`).
    """

    env: CoverageEnv
    policy: torch.nn.Module
    explorer: PerSeedEGreedy
    qnet: SwarmQNetwork
    rows_per_seed: int = 1
    episode_cycles: int
    episodes: int | None
    steps_per_cycle: int = 1
    budget_cycles: int | None = None  # the progress bar's total when ``episodes`` is None
    learner: Any
    memories: Any

    def __init__(self, cfg: TrainConfig):
        self.cfg = cfg

    def acting_uavs(self, step: int) -> list[int]:
        """The UAVs whose actions environment step ``step`` (from 1) carries."""
        if self.steps_per_cycle == 1:
            return list(range(self.cfg.n_uavs))
        return [(step - 1) % self.steps_per_cycle]

    @abstractmethod
    def on_step(self, step: int, data: TensorDict, book: EpisodeBook) -> None:
        """After every environment step ``data`` ``[rows]`` (the book has its actions): store, fit."""

    @abstractmethod
    def on_episodes_end(
        self, ended: torch.Tensor, final: TensorDict, closed: list[tuple], book: EpisodeBook
    ) -> list[tuple]:
        """The rows in ``ended`` finished an episode (``closed``: the book's ``(row, record, rate)``,
        ``final``: the environment's last state of it); returns ``(seed index, record, rate)`` for
        each episode to log."""

    def on_cycle_end(self, cycle: int, book: EpisodeBook, loggers: list) -> None:  # noqa: B027
        """After every cycle (episodes closed): schedules, updates, evaluations."""

    @abstractmethod
    def finished(self, cycle: int, book: EpisodeBook) -> bool:
        """Whether training is over after ``cycle`` cycles."""

    @abstractmethod
    def final_runs(self, book: EpisodeBook) -> list[dict]:
        """Per seed ``{"seed", "episodes", "best", "eval"}`` for ``results.json``."""

    def state_dict(self) -> dict:
        """Everything the learner needs to continue exactly (weights-only loadable): by default
        its ``learner`` and ``memories`` (each with ``state_dict``) and the explorer's streams."""
        return {
            "learner": self.learner.state_dict(),
            "explorer": self.explorer.checkpoint_state(),
            "memories": self.memories.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output into a learner built from the same config."""
        self.learner.load_state_dict(state["learner"])
        self.explorer.load_checkpoint_state(state["explorer"])
        self.memories.load_state_dict(state["memories"])
