"""The experiment loop every learner runs through: build the parts, then loop.

One process trains every seed at once: the environment, the networks, exploration and memories
carry a seed dimension, and no seed's numbers depend on which others share the batch. The loop
owns TorchRL's ``Collector`` over the learner's environment and policy, the episode book,
TensorBoard, checkpoints and the final outputs; the learner's hooks
(:class:`~uavswarm.rl.algorithm.Algorithm`) store, update, explore and evaluate.

Checkpoints are taken at cycle boundaries, every ``checkpoint_every`` cycles and when SIGINT or
SIGTERM arrives; they hold the whole state (environment replicas and the collector's next
input, the book, the learner's networks, optimisers, memories and random streams), so that a
resumed run's ``results.json`` is identical to an uninterrupted one's.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from tqdm import tqdm

from uavswarm.errors import UavswarmError
from uavswarm.results import config_differences
from uavswarm.rl.algorithm import Algorithm
from uavswarm.rl.book import EpisodeBook
from uavswarm.rl.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from uavswarm.rl.config import TrainConfig
from uavswarm.rl.outputs import config_record, finish_run, log_episode, make_loggers
from uavswarm.rl.stopping import StopsOnSignal


class Experiment(StopsOnSignal):
    """One training run of ``algorithm`` into ``out_dir`` (resumed from its checkpoint if any).

    Args:
        cfg: the run's configuration.
        algorithm: the learner, built from ``cfg``.
        out_dir: the run directory (``results.json``, ``checkpoint.pt``, TensorBoard, ...).
    """

    def __init__(self, cfg: TrainConfig, algorithm: Algorithm, out_dir: Path):
        self.cfg, self.algorithm, self.out_dir = cfg, algorithm, Path(out_dir)
        rows = len(cfg.seeds) * algorithm.rows_per_seed
        self.book = EpisodeBook(rows, cfg.n_uavs, algorithm.episode_cycles, algorithm.episodes, cfg.device)
        self.collector = Collector(
            algorithm.env,
            algorithm.policy,
            frames_per_batch=rows,
            total_frames=-1,
            auto_register_policy_transforms=False,
        )
        self.step = 0
        self.checkpoint_path = self.out_dir / CHECKPOINT_FILE
        state = load_checkpoint(self.checkpoint_path) if self.checkpoint_path.exists() else None
        if state is not None:
            self.check_config(state)  # before anything in the folder is touched
        # events of an attempt that was killed: a resume logs the checkpoint's history again, a
        # fresh start has none, so no step is ever doubled
        shutil.rmtree(self.out_dir / "tensorboard", ignore_errors=True)
        self.loggers = make_loggers(cfg, self.out_dir)
        if state is not None:
            self.load(state)

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        return {
            "config": config_record(self.cfg),
            "step": self.step,
            "env": self.algorithm.env.get_state(),
            # the collector's next input (the observation after the last step, resets applied):
            # TorchRL's collector state_dict does not hold it
            "carrier": self.collector._carrier.to_dict(),
            "book": self.book.state_dict(),
            "algorithm": self.algorithm.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "logged": [logger.history for logger in self.loggers],
        }

    def check_config(self, state: dict) -> None:
        """Refuse a checkpoint written by another configuration."""
        differ = [key for key, _, _ in config_differences(state["config"], config_record(self.cfg))]
        if differ:
            raise UavswarmError(
                f"{self.checkpoint_path} was written by another configuration (differs in {', '.join(differ)}); "
                "use another run directory or delete the checkpoint"
            )

    def load(self, state: dict) -> None:
        """Continue from a checkpoint of the same configuration (see :meth:`check_config`)."""
        self.step = int(state["step"])
        self.algorithm.env.set_state(state["env"])
        carrier = self.collector._carrier
        self.collector._carrier = carrier.update(TensorDict(state["carrier"], batch_size=carrier.batch_size))
        self.book.load_state_dict(state["book"])
        self.algorithm.load_state_dict(state["algorithm"])
        torch.set_rng_state(state["torch_rng"])
        for logger, history in zip(self.loggers, state["logged"]):
            logger.log_history(history)

    def save(self) -> None:
        save_checkpoint(self.checkpoint_path, self.state_dict())

    # ------------------------------------------------------------------ the loop
    def run(self, max_steps: int | None = None) -> int:
        """Train until the learner is done (or ``max_steps`` more env steps); returns the steps."""
        cfg, algo, book = self.cfg, self.algorithm, self.book
        per_cycle = algo.steps_per_cycle
        if self.step and algo.finished(self.step // per_cycle, book):
            return self.step
        # the paper's learners count episodes, the others cycles of their budget
        by_episode = algo.episodes is not None
        progress = tqdm(
            total=len(cfg.seeds) * algo.episodes if by_episode else algo.budget_cycles,
            initial=sum(book.episode) if by_episode else self.step // per_cycle,
            desc="episodes" if by_episode else "cycles",
            disable=not cfg.progress,
            dynamic_ncols=True,
        )
        first = self.step
        with self.stop_signals(), progress:
            for data in self.collector:
                self.step += 1
                data = data[:, 0]  # [rows]: one UAV action (the paper's global mode) or one cycle
                nxt = data["next"]
                for i in algo.acting_uavs(self.step):
                    book.record_action(
                        i,
                        data["cycles"][:, 0],
                        data["agents", "action"][:, i],
                        nxt["agents", "reward"][:, i, 0],
                        nxt["agents", "acted"][:, i] & ~book.finished,
                    )
                algo.on_step(self.step, data, book)
                if self.step % per_cycle:
                    continue
                cycle = self.step // per_cycle
                ended = nxt["done"][:, 0] & ~book.finished
                if ended.any():
                    closed = book.end_episodes(ended, nxt, algo.explorer.eps)
                    for s, record, rate in algo.on_episodes_end(ended, nxt, closed, book):
                        log_episode(self.loggers[s], record, rate)
                    if by_episode:
                        progress.update(len(closed))
                algo.on_cycle_end(cycle, book, self.loggers)
                if not by_episode:
                    progress.update(1)
                done = algo.finished(cycle, book) or (max_steps is not None and self.step - first >= max_steps)
                if done:
                    break
                if self.stop_signal is not None:  # acted on here, at a cycle boundary
                    self.save()
                    raise self.interrupted(
                        f"at cycle {cycle}",
                        self.checkpoint_path,
                        "run the same command into the same run directory to resume",
                    )
                if cfg.checkpoint_every and cycle % cfg.checkpoint_every == 0:
                    self.save()
        return self.step

    def finish(self) -> dict:
        """Write the run's outputs; the checkpoint goes once ``results.json`` is there."""
        self.collector.shutdown()
        runs = self.algorithm.final_runs(self.book)
        results = finish_run(self.cfg, self.out_dir, self.algorithm.qnet, runs, self.loggers)
        self.checkpoint_path.unlink(missing_ok=True)
        return results


def train(cfg: TrainConfig, out_dir: Path, algorithm_class) -> dict:
    """Train every seed of ``cfg`` with the learner ``algorithm_class``; write results, logs,
    weights and figures into ``out_dir`` (resuming from its checkpoint if one is there)."""
    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    experiment = Experiment(cfg, algorithm_class(cfg), out_dir)
    experiment.run()
    return experiment.finish()
